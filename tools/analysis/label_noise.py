#!/usr/bin/env python3
"""Macroparticle noise in a scan's labels: the validation error a perfect surrogate would still have.

A scan point's eight outputs are computed from a finite number of macroparticles, so they carry sampling noise:
the same setting tracked with another emission seed gives other numbers. A surrogate is scored against these
noisy labels, so its validation MAE cannot go below E|e|, the mean absolute noise of one label. With two
independent labels y1, y2 of the same setting, e = y1 - y_true has E|y1 - y2| = sqrt(2) E|e| when the noise is
Gaussian (the difference of two iid normals has sqrt(2) times the spread; the mean absolute value scales the same
way), so the floor is estimated as mean|y1 - y2| / sqrt(2), in the units of the label and as % of the dataset's
range (the paper's Tables 2 and 3 measure).

This script draws K points at random (seeded) among the points of DATA that pass the paper's 20% transmission
filter at SCREEN, re-tracks each with `photoinj track` under a different emission seed (same particles, charge,
laser, phase, solenoid, beamline, energy window), optionally also with more particles, and prints the floor per parameter.
The dataset's own label is one of the pair. With --particles-high N it also reports the floor at N particles
(two fresh runs at N) so the 1/sqrt(N) scaling can be checked.

--reuse OUT.json recomputes the table from an earlier run's JSON without tracking again: its runs of the points that
pass the filter (with a stricter --transmission-min, the table of the stricter filter from the same runs).

--pairs-from OTHER.h5 takes the second label of each pair from another scan of the same physics instead of
tracking (e.g. examples/scans/cc2_fine.toml, whose grid holds every point of examples/scans/cc2_window.toml, with another seed):
every setting (laser, phase, solenoid) that passes the filter in DATA and is done in OTHER is a pair. The two
configs must agree on everything but the seed, the grid and the description.

Usage:
  tools/analysis/label_noise.py --photoinj build/release/bin/photoinj --data cc2_coarse.h5 --screen cc2_exit \
      --points 48 --jobs 2 --out noise_cc2.json [--particles-high 20000 --points-high 16]
  tools/analysis/label_noise.py --data cc2_window.h5 --pairs-from cc2_fine_s0of2.h5 --out noise_pairs.json
"""
import argparse
import json
import math
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np

from scan_data import PARAMS, passing


def track(photoinj, beamline, laser, phase, sol, particles, charge, sc, seed, screens, screen, window):
    cmd = [photoinj, "track", "--beamline", beamline, "--laser", laser, "--phase", repr(phase), "--solenoid",
           repr(sol), "--particles", str(particles), "--charge", repr(charge), "--space-charge",
           "on" if sc else "off", "--seed", str(seed), "--screens", ",".join(screens), "--json"]
    if window > 0:
        cmd += ["--energy-window", repr(window)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env={"OMP_NUM_THREADS": "1"}).stdout
    j = json.loads(out)
    for s in j["screens"]:
        if s["name"] == screen:
            return {p: s[p] for p in PARAMS}, j["wall_s"]
    raise RuntimeError(f"screen {screen} missing in track output")


def physics_lines(config):
    """The lines of a resolved scan config that fix a point's physics (what `photoinj combine` compares)."""
    keep = []
    for line in config.splitlines():
        t = line.strip()
        if not t or t.startswith("#") or t.split("=")[0].strip() in ("description", "seed", "phase_deg", "solenoid"):
            continue
        keep.append(line)
    return keep


def pairs_from(f, other_path, screen, lasers, passed):
    """Runs (as the tracking mode makes them) from another scan's points at the settings of DATA's passing points."""
    g = h5py.File(other_path, "r")
    cf, cg = (x.attrs["config"] for x in (f, g))
    cf, cg = (c.decode() if isinstance(c, bytes) else c for c in (cf, cg))
    if physics_lines(cf) != physics_lines(cg):
        sys.exit(f"{other_path}: not the same physics as the data (its config differs beyond seed, grid and description)")
    other_lasers = [x.decode() if isinstance(x, bytes) else x for x in g["lasers"][:]]
    key = lambda laser, ph, so: (laser, round(float(ph) * 1e6), round(float(so) * 1e9))
    st, li, ph, so = (g[f"points/{k}"][:] for k in ("status", "laser_index", "phase_deg", "solenoid"))
    seeds = g["points/seed"][:]
    other = {key(other_lasers[li[j]], ph[j], so[j]): j for j in range(len(st)) if st[j] == 1}
    outs = {p: g[f"outputs/{screen}/{p}"][:] for p in PARAMS}
    fli, fph, fso = f["points/laser_index"][:], f["points/phase_deg"][:], f["points/solenoid"][:]
    fseeds = f["points/seed"][:]
    runs, same_run = [], 0
    for i in passed:
        j = other.get(key(lasers[fli[i]], fph[i], fso[i]))
        # The same emission seed is the same run (DATA made by `photoinj combine` holds OTHER's own points):
        # its two labels agree exactly and are no sample of the noise.
        if j is not None and seeds[j] == fseeds[i]:
            same_run += 1
        elif j is not None:
            runs.append({"index": int(i), "particles": int(g.attrs["particles"]), "seed": int(seeds[j]),
                         "other_index": int(j), "wall_s": 0.0, **{p: float(outs[p][j]) for p in PARAMS}})
    print(f"{other_path}: {len(runs)} settings of the data's passing points are done there with another seed"
          + (f" ({same_run} more are the same runs, left out)" if same_run else ""), file=sys.stderr)
    return runs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--photoinj", help="the photoinj executable (not needed with --pairs-from)")
    ap.add_argument("--data", required=True)
    ap.add_argument("--screen", default="cc2_exit")
    ap.add_argument("--points", type=int, default=48)
    ap.add_argument("--points-high", type=int, default=0)
    ap.add_argument("--particles-high", type=int, default=0)
    ap.add_argument("--transmission-min", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=1, help="selects the points and the new emission seeds")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", required=True, help="JSON with every run and the table")
    ap.add_argument("--reuse", help="take the runs from this earlier --out instead of tracking (same selection)")
    ap.add_argument("--pairs-from", help="take the second labels from this scan of the same physics (no tracking)")
    a = ap.parse_args()
    if not a.photoinj and not a.pairs_from:
        ap.error("--photoinj is needed unless --pairs-from is given")

    f = h5py.File(a.data, "r")
    cfg = f.attrs["config"]
    cfg = cfg.decode() if isinstance(cfg, bytes) else cfg
    # The scan's settings, from the resolved config the dataset records (docs/dataset.md).
    c = tomllib.loads(cfg)
    lasers = [x.decode() if isinstance(x, bytes) else x for x in f["lasers"][:]]
    screens = list(c["screens"])
    particles, charge, sc, beamline = int(c["particles"]), float(c["charge_C"]), bool(c["space_charge"]), c["beamline"]
    window = float(c.get("energy_window", 0.0))  # the scan's energy acceptance, if it had one
    out, passed, ranges = passing(f, a.screen, a.transmission_min)
    rng = np.random.default_rng(a.seed)
    pick = rng.choice(passed, size=min(a.points, len(passed)), replace=False)
    pick_high = pick[: min(a.points_high, len(pick))] if a.particles_high else []
    li, ph, so = f["points/laser_index"][:], f["points/phase_deg"][:], f["points/solenoid"][:]

    def job(spec):
        i, n, seed = spec
        y, wall = track(a.photoinj, beamline, lasers[li[i]], float(ph[i]), float(so[i]), n, charge, sc, seed,
                        screens, a.screen, window)
        return {"index": int(i), "particles": n, "seed": seed, "wall_s": wall, **y}

    specs = [(i, particles, 1_000_003 * a.seed + int(i)) for i in pick]
    for i in pick_high:
        specs += [(i, a.particles_high, 2_000_003 * a.seed + int(i)), (i, a.particles_high, 3_000_017 * a.seed + int(i))]
    runs = []
    if a.pairs_from:
        runs, specs, pick_high, a.particles_high = pairs_from(f, a.pairs_from, a.screen, lasers, passed), [], [], 0
    elif a.reuse:
        # Every earlier run whose point passes this filter: the same selection with the same arguments, and with a
        # stricter --transmission-min the subset of it that passes (a random sample of the stricter set too).
        old = json.load(open(a.reuse))["runs"]
        keep = set(int(i) for i in passed)
        runs = [r for r in old if r["index"] in keep]
        if not runs:
            sys.exit(f"{a.reuse}: none of its runs is of a point of {a.data} that passes the filter")
        print(f"{a.reuse}: {len(runs)} of its {len(old)} runs are of points that pass the filter", file=sys.stderr)
        specs = []
    with ThreadPoolExecutor(a.jobs) as ex:
        for k, r in enumerate(ex.map(job, specs)):
            runs.append(r)
            print(f"  run {k + 1}/{len(specs)}: point {r['index']} N={r['particles']} {r['wall_s']:.1f} s",
                  file=sys.stderr, flush=True)

    def floor(pairs, scale_count=1.0):
        # scale_count puts a count from another launched number into the dataset's units (n_particles only).
        return {p: float(np.mean([abs(u[p] - v[p]) for u, v in pairs]) / math.sqrt(2)) *
                (scale_count if p == "n_particles" else 1.0) for p in PARAMS}

    # A point must transmit (>= the filter) in both labels of a pair, as a validation point would.
    low = []
    for r in runs:
        if r["particles"] != particles:
            continue
        ds = {p: float(out[p][r["index"]]) for p in PARAMS}
        if r["n_particles"] >= a.transmission_min * particles:
            low.append((ds, r))
    # Uncertainty of the floor from the finite sample of pairs: the 5-95% band of a seeded bootstrap.
    boot = np.random.default_rng(a.seed + 1)
    band = {p: [] for p in PARAMS}
    for _ in range(2000):
        fb = floor([low[k] for k in boot.integers(0, len(low), len(low))])
        for p in PARAMS:
            band[p].append(fb[p])
    band = {p: [float(np.percentile(v, 5)), float(np.percentile(v, 95))] for p, v in band.items()}
    # How heavy the noise's tail is: the median pair against the mean (for Gaussian noise median|d| = 0.67 sigma_d,
    # mean|d| = 0.80 sigma_d, so their ratio is 0.85), and the share of sum|d| that the worst 5% of the pairs carry
    # (about 16% for Gaussian noise). A few settings whose labels flip with the seed show as a median far below the
    # mean and a share far above 16%.
    def median(pairs):
        return {p: float(np.median([abs(u[p] - v[p]) for u, v in pairs]) / math.sqrt(2)) for p in PARAMS}

    def worst_share(pairs, fraction=0.05):
        out = {}
        for p in PARAMS:
            d = np.sort([abs(u[p] - v[p]) for u, v in pairs])[::-1]
            k = max(1, int(round(fraction * len(d))))
            out[p] = float(d[:k].sum() / d.sum()) if d.sum() > 0 else 0.0
        return out

    table = {"data": a.data, "pairs_from": a.pairs_from, "screen": a.screen, "particles": particles,
             "transmission_min": a.transmission_min, "pairs": len(low), "ranges": ranges,
             "floor": floor(low) if low else None, "floor_band_5_95": band,
             "median": median(low) if low else None, "worst_5pct_share": worst_share(low) if low else None}
    if a.particles_high:
        hi = {}
        for r in runs:
            if r["particles"] == a.particles_high:
                hi.setdefault(r["index"], []).append(r)
        pairs = [(u, v) for u, v in hi.values() if min(u["n_particles"], v["n_particles"]) >= a.transmission_min * a.particles_high]
        # The same points at the scan's particle count, for a like-for-like ratio.
        idx = {u["index"] for u, _ in pairs}
        low_same = [(d, r) for d, r in low if r["index"] in idx]
        table["high"] = {"particles": a.particles_high, "pairs": len(pairs), "floor": floor(pairs, particles / a.particles_high) if pairs else None,
                         "floor_low_same_points": floor(low_same) if low_same else None}
    with open(a.out, "w") as fo:
        json.dump({"table": table, "runs": runs}, fo, indent=1)

    how = f"points paired with {a.pairs_from}" if a.pairs_from else "re-seeded points"
    print(f"Label noise at {a.screen} ({a.data}): mean |y1 - y2| / sqrt(2) over {len(low)} {how}, "
          f"{particles} particles")
    if a.particles_high:
        print(f"(N={a.particles_high}: {table['high']['pairs']} points, two fresh runs each; n_particles scaled to "
              f"{particles} launched)")
    print(f"{'param':<12} {'floor':>11} {'% range':>8} {'5-95% band':>14} {'median %':>9} {'worst 5%':>9}"
          + (f" | N={a.particles_high}: {'floor':>9} {'% range':>8}" f" (N={particles} same pts)" if a.particles_high else ""))
    for p in PARAMS:
        fl = table["floor"][p]
        lo5, hi95 = (100 * v / ranges[p] for v in band[p])
        line = (f"{p:<12} {fl:11.4g} {100 * fl / ranges[p]:7.2f}% {lo5:6.2f}-{hi95:5.2f}% "
                f"{100 * table['median'][p] / ranges[p]:8.3f}% {100 * table['worst_5pct_share'][p]:8.0f}%")
        if a.particles_high and table["high"]["floor"]:
            h, hl = table["high"]["floor"][p], table["high"]["floor_low_same_points"][p]
            line += f" | {h:16.4g} {100 * h / ranges[p]:7.2f}% ({100 * hl / ranges[p]:.2f}%)"
        print(line)


if __name__ == "__main__":
    main()
