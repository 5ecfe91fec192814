#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""A model's validation MAE against the paper's Table 2 (gun exit) or Table 3 (CC2 exit), with its sampling
uncertainty, over one or more trainings (seeds) of the same recipe.

    /usr/bin/python3 tools/analysis/paper_tables.py --table 3 POINTS.csv [POINTS2.csv ...]
        [--split validation] [--resamples 4000] [--seed 1] [--json OUT.json]

Each POINTS.csv is `photoinj evaluate --points-out` of one trained model (every filtered point of its dataset, with
its split). Per parameter it prints the MAE of the split as % of the parameter's range (the range over every row
of the file, i.e. over the points that pass the filter, as `evaluate` computes it), the 5-95% band of a seeded
bootstrap of that MAE over the split's points (the validation set is a finite sample: its MAE is uncertain by
about STD/sqrt(n)), and the share of bootstrap resamples above the paper's value. For Table 2 it also prints the
project's second gun target, test MAE <= 2x validation MAE, when the file has a test split.

Over several files (the same recipe with other seeds: other weights, shuffles and validation split) it prints
the mean and the worst over the seeds, and how many seeds meet each target. Reading it: a target that some seeds
meet and others miss, with the paper's value inside their bootstrap bands, is met *at* the target within the
sampling uncertainty, not robustly below it.

The paper's values are its Tables 2 and 3 as % of the parameter ranges of its Table 1 (Edelen et al.; the
conversion is in docs/results.md). Exit status 1 with a one-line error on bad input.
"""
import argparse
import csv
import json
import sys

import numpy as np

KEYS = ["n_particles", "emit_nx_m", "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV"]
SHORT = ["N_p", "e_nx", "e_ny", "a_x", "a_y", "b_x", "b_y", "E"]
# Validation MAE as % of range: Table 2 (gun exit) and Table 3 (CC2 exit) of the paper.
PAPER = {
    2: [1.77, 0.97, 1.01, 1.38, 1.33, 1.56, 1.59, 0.39],
    3: [3.08, 3.0, 3.0, 2.06, 2.00, 1.79, 1.75, 1.05],
}


class InputError(Exception):
    pass


def read_points(path):
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})")
    if not rows:
        raise InputError(f"{path}: no points")
    missing = [c for k in KEYS for c in (k, f"{k}_pred") if c not in rows[0]] + (["split"] if "split" not in rows[0] else [])
    if missing:
        raise InputError(f"{path}: not an `evaluate --points-out` file (no column '{missing[0]}')")
    label = np.empty((len(rows), len(KEYS)))
    pred = np.empty_like(label)
    for i, r in enumerate(rows):
        for k, key in enumerate(KEYS):
            try:
                label[i, k] = float(r[key])
                pred[i, k] = float(r[f"{key}_pred"])
            except (TypeError, ValueError):  # TypeError: a short row (csv gives None for its missing cells)
                raise InputError(f"{path}: row {i + 2}: '{key}' or '{key}_pred' is not a number")
    if not (np.isfinite(label).all() and np.isfinite(pred).all()):
        raise InputError(f"{path}: non-finite label or prediction")
    split = np.array([r["split"] for r in rows])
    rng = label.max(axis=0) - label.min(axis=0)
    if (rng <= 0).any():
        raise InputError(f"{path}: parameter '{KEYS[int(np.argmin(rng))]}' has zero range")
    return label, pred, split, rng


def analyse(path, split_name, table, resamples, seed):
    label, pred, split, rng = read_points(path)
    sel = split == split_name
    n = int(sel.sum())
    if n == 0:
        raise InputError(f"{path}: no points in split '{split_name}' (has: {', '.join(sorted(set(split)))})")
    err = np.abs(pred[sel] - label[sel]) / rng * 100.0  # % of range, per point and parameter
    mae = err.mean(axis=0)
    # Seeded bootstrap over the split's points: the resampled MAE's 5-95% band and the share above the paper.
    g = np.random.default_rng(seed)
    idx = g.integers(0, n, size=(resamples, n))
    boot = err[idx].mean(axis=1)  # resamples x parameters
    paper = np.array(PAPER[table])
    out = {
        "file": path, "split": split_name, "points": n,
        "mae_pct": mae.tolist(),
        "band_5_95_pct": np.percentile(boot, [5, 95], axis=0).T.tolist(),
        "share_above_paper": (boot > paper).mean(axis=0).tolist(),
        "meets": (mae <= paper).tolist(),
    }
    test = split == "test"
    if table == 2 and test.any():
        tmae = (np.abs(pred[test] - label[test]) / rng * 100.0).mean(axis=0)
        out["test_points"] = int(test.sum())
        out["test_mae_pct"] = tmae.tolist()
        out["test_over_validation"] = (tmae / mae).tolist()
    return out


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("points", nargs="+", help="evaluate --points-out CSV files, one per trained model")
    ap.add_argument("--table", type=int, choices=(2, 3), required=True, help="2: gun exit, 3: CC2 exit")
    ap.add_argument("--split", default="validation")
    ap.add_argument("--resamples", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=1, help="bootstrap seed")
    ap.add_argument("--json", help="also write the results as JSON")
    a = ap.parse_args(argv[1:])
    if a.resamples < 100:
        raise InputError(f"--resamples {a.resamples}: at least 100 for a 5-95% band")
    runs = [analyse(p, a.split, a.table, a.resamples, a.seed) for p in a.points]
    paper = PAPER[a.table]
    head = "".join(f"{s:>12}" for s in SHORT)
    print(f"{a.split} MAE, % of range, against the paper's Table {a.table}")
    print(f"{'':24}{head}")
    print(f"{'paper':24}" + "".join(f"{v:>12.2f}" for v in paper))
    for r in runs:
        name = r["file"].rsplit("/", 1)[-1][:22]
        print(f"{name:24}" + "".join(f"{v:>11.2f}{' ' if ok else '*'}" for v, ok in zip(r["mae_pct"], r["meets"])))
        print(f"{'  bootstrap 5-95%':24}" + "".join(f"{lo:>6.2f}-{hi:<5.2f}" for lo, hi in r["band_5_95_pct"]))
        print(f"{'  resamples above paper':24}" + "".join(f"{100 * v:>11.0f}%" for v in r["share_above_paper"]))
        print(f"  {r['points']} points; meets {sum(r['meets'])} of 8 (* = above the paper)")
        if "test_over_validation" in r:
            print(f"{'  test / validation':24}" + "".join(
                f"{v:>11.2f}{' ' if v <= 2.0 else '*'}" for v in r["test_over_validation"]))
            print(f"  {r['test_points']} test points; test <= 2x validation for "
                  f"{sum(v <= 2.0 for v in r['test_over_validation'])} of 8")
    summary = None
    if len(runs) > 1:
        m = np.array([r["mae_pct"] for r in runs])
        seeds_meeting = (m <= np.array(paper)).sum(axis=0)
        summary = {"runs": len(runs), "mean_mae_pct": m.mean(axis=0).tolist(), "worst_mae_pct": m.max(axis=0).tolist(),
                   "runs_meeting": seeds_meeting.tolist()}
        print(f"{'mean over ' + str(len(runs)) + ' runs':24}" + "".join(f"{v:>12.2f}" for v in summary["mean_mae_pct"]))
        print(f"{'worst run':24}" + "".join(f"{v:>12.2f}" for v in summary["worst_mae_pct"]))
        print(f"{'runs meeting':24}" + "".join(f"{int(v):>10d}/{len(runs)}" for v in seeds_meeting))
        print(f"every run meets {int((seeds_meeting == len(runs)).sum())} of 8 parameters")
    if a.json:
        try:
            with open(a.json, "w") as f:
                json.dump({"table": a.table, "paper_mae_pct": paper, "parameters": KEYS, "runs": runs,
                           "summary": summary}, f, indent=1)
        except OSError as err:
            raise InputError(f"--json {a.json}: cannot write ({err.strerror})")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv))
    except InputError as err:
        print(f"paper_tables.py: error: {err}", file=sys.stderr)
        sys.exit(1)
