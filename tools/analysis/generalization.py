#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""How a surrogate generalizes to laser images it never saw: per beam parameter, the mean absolute error on each
test set as % of the training set's range, against the paper's validation figures, the calibrated uncertainty's
coverage, and what the guards say of frames outside the family.

    /usr/bin/python3 tools/analysis/generalization.py --model MODEL.h5 --train TRAIN.h5 --table 2|3 \\
        --test NAME=DATA.h5 [--test NAME=DATA.h5 ...] [--factor NAME=F ...] [--photoinj EXE] [--json OUT.json]

For every test set it runs `photoinj evaluate --model MODEL --data DATA --range-of TRAIN --json` (each point of a
test set that passes the filter is a test point; % of the training set's range, so that test and validation
figures are of the same range) and, for the model's own validation split, the same on TRAIN. A test set NAME's
target is `factor` x the paper's validation MAE (Table 2 at gun_exit, Table 3 at cc2_exit, as % of the range):
1 by default (new members of the training family: validation-level errors), `--factor idealized=2` for the paper's
idealized distributions, which the family does not contain. Coverage: the share of test errors within twice the
calibrated uncertainty, asked in [0.90, 0.98].

Out-of-family frames: `photoinj predict` on a saturated frame (a top-hat wider than the field of view), a spot at the
edge of the field of view and a blank frame, at phase 0 and solenoid 1. Each must be refused or flagged (a setting
or an image statistic outside the training range, or an impossible value), never predicted silently.

Exit status: 0 whatever the targets (the table says which are met); 1 with a one-line error on bad input.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

from paper_tables import KEYS, PAPER, SHORT  # the eight parameters and the paper's Tables 2 and 3


class InputError(Exception):
    pass


def run_json(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise InputError(f"{' '.join(cmd)}: exit {r.returncode}: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout)


def evaluate(exe, model, data, train):
    return run_json([exe, "evaluate", "--model", model, "--data", data, "--range-of", train, "--json"])


def split_row(j, split):
    s = j["splits"][split]
    if s.get("count", 0) == 0:
        return None
    return {
        "count": s["count"],
        "mae_pct": [s[k]["mae_pct_of_range"] for k in KEYS],
        "coverage": [s[k].get("within_2_uncertainty", float("nan")) for k in KEYS],
    }


def out_of_family(exe, model, fov_m):
    """predict on frames no family member looks like; returns [(what, verdict, detail)]."""
    half_mm = 0.5e3 * fov_m
    cases = [
        ("saturated (a top-hat wider than the field of view)", f"tophat:r={3 * half_mm:.3f}mm"),
        ("a spot at the edge of the field of view", f"shaped:r=0.4mm,dx={0.85 * half_mm:.3f}mm"),
    ]
    tmp = tempfile.mkdtemp(prefix="generalization_")
    blank = os.path.join(tmp, "blank.pgm")
    with open(blank, "wb") as f:  # a binary PGM of zeros, 64 x 64
        f.write(b"P5\n64 64\n255\n" + bytes(64 * 64))
    cases.append(("a blank frame", f"image:{blank},pixel={1e6 * fov_m / 64:.3f}um"))
    out = []
    for what, spec in cases:
        r = subprocess.run([exe, "predict", "--model", model, "--laser", spec, "--phase", "0", "--solenoid", "1",
                            "--json"], capture_output=True, text=True)
        if r.returncode != 0:
            out.append((what, "refused", r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""))
            continue
        j = json.loads(r.stdout)
        flags = [o["key"] for o in j.get("outside_training_range", [])] + list(j.get("impossible", {}).keys())
        out.append((what, "flagged" if flags else "PREDICTED SILENTLY", ", ".join(flags)))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--train", required=True, help="the training dataset (its ranges; the validation split)")
    ap.add_argument("--table", type=int, choices=[2, 3], required=True)
    ap.add_argument("--test", action="append", default=[], metavar="NAME=DATA.h5")
    ap.add_argument("--factor", action="append", default=[], metavar="NAME=F")
    ap.add_argument("--photoinj", default="build/release/bin/photoinj")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--no-frames", action="store_true", help="skip the out-of-family frames")
    a = ap.parse_args()
    for path in [a.model, a.train, a.photoinj]:
        if not os.path.exists(path):
            raise InputError(f"{path}: not found")
    tests = []
    for t in a.test:
        if "=" not in t:
            raise InputError(f"--test {t}: expected NAME=DATA.h5")
        name, path = t.split("=", 1)
        if not os.path.exists(path):
            raise InputError(f"--test {t}: {path} not found")
        tests.append((name, path))
    factors = {}
    for f in a.factor:
        name, _, v = f.partition("=")
        try:
            factors[name] = float(v)
        except ValueError:
            raise InputError(f"--factor {f}: expected NAME=NUMBER")
    paper = PAPER[a.table]

    own = evaluate(a.photoinj, a.model, a.train, a.train)
    results = {"model": a.model, "train": a.train, "table": a.table, "paper": paper, "sets": {}}
    val = split_row(own, "validation")
    if val:
        results["sets"]["validation"] = dict(val, data=a.train, factor=1.0)
    for name, path in tests:
        row = split_row(evaluate(a.photoinj, a.model, path, a.train), "test")
        if row is None:
            raise InputError(f"{path}: no point passes the filter")
        results["sets"][name] = dict(row, data=path, factor=factors.get(name, 1.0))

    print(f"{a.model}: MAE as % of the training range of {a.train}; target = factor x the paper's Table {a.table}")
    print(f"{'set':<14}{'points':>7} " + " ".join(f"{s:>6}" for s in SHORT) + "   met   coverage(2u)")
    print(f"{'paper':<14}{'':>7} " + " ".join(f"{v:6.2f}" for v in paper))
    for name, r in results["sets"].items():
        target = [r["factor"] * p for p in paper]
        met = [m <= t for m, t in zip(r["mae_pct"], target)]
        r["target"], r["met"] = target, met
        cov = [c for c in r["coverage"] if c == c]
        cov_txt = f"{min(cov):.2f}-{max(cov):.2f}" if cov else "n/a"
        print(f"{name:<14}{r['count']:>7} " + " ".join(f"{m:6.2f}" for m in r["mae_pct"]) +
              f"   {sum(met)}/8   {cov_txt}" + (f"   (x{r['factor']:g})" if r["factor"] != 1.0 else ""))
    if not a.no_frames:
        import h5py  # the training images' field of view

        with h5py.File(a.train, "r") as f:
            fov = float(f["images"].attrs["fov_m"])
        frames = out_of_family(a.photoinj, a.model, fov)
        results["frames"] = [{"frame": w, "verdict": v, "detail": d} for w, v, d in frames]
        print("frames outside the family (predict at phase 0, solenoid 1):")
        for w, v, d in frames:
            print(f"  {w}: {v}" + (f" ({d})" if d else ""))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    try:
        main()
    except InputError as e:
        print(f"generalization.py: {e}", file=sys.stderr)
        sys.exit(1)
