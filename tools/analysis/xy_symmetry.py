#!/usr/bin/env python3
"""Is a scan's beamline symmetric under a quarter turn about the axis? The check behind `[augment] quarter_turn`.

An axisymmetric beamline (round apertures, TM010 cavities, coaxial solenoids) turns the whole beam by 90 degrees
when the cathode image is turned by 90 degrees, (x, y) -> (-y, x): the x and y emittances, alphas and betas
exchange, N_p and E stay. A scan holds such pairs when it has a laser and its turn, e.g. gaussian:sx=0.6mm,sy=1.2mm
and gaussian:sx=1.2mm,sy=0.6mm (their images are compared pixel by pixel after numpy.rot90), and every rotationally
symmetric image (a top-hat) is its own turn, so its x and y labels must agree.

Each point of a pair carries its own emission seed, so the two labels differ by macroparticle noise even where the
symmetry is exact. The script prints, per parameter, mean |y_a - T(y_b)| / sqrt(2) over the settings where both
pass the training filter, as % of the filtered range: with the exchange T (the symmetry) this is the label noise
of one point (two iid labels: sqrt(2) times one's spread, as in label_noise.py); without the exchange it is what
a model that ignored the turn would be told. For self-symmetric images the x label is compared with the y label.

Usage:
  /usr/bin/python3 tools/analysis/xy_symmetry.py --data data/cc2_fine_window.h5 --screen cc2_exit [--json OUT.json]
"""
import argparse
import json
import math
import sys

import h5py
import numpy as np

from paper_tables import KEYS  # the eight beam parameters

TURN = {"emit_nx_m": "emit_ny_m", "emit_ny_m": "emit_nx_m", "alpha_x": "alpha_y", "alpha_y": "alpha_x",
        "beta_x_m": "beta_y_m", "beta_y_m": "beta_x_m"}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--screen", required=True)
    ap.add_argument("--min-transmission", type=float, default=None,
                    help="default: the dataset's min_transmission attribute, else 0.2")
    ap.add_argument("--json")
    a = ap.parse_args()
    with h5py.File(a.data, "r") as f:
        if f"outputs/{a.screen}" not in f:
            sys.exit(f"xy_symmetry.py: {a.data}: no screen '{a.screen}' (has {list(f['outputs'])})")
        images = f["images"][:]
        lasers = [s.decode() for s in f["lasers"][:]]
        li = f["points/laser_index"][:]
        ph = f["points/phase_deg"][:]
        so = f["points/solenoid"][:]
        st = f["points/status"][:]
        out = {k: f[f"outputs/{a.screen}/{k}"][:] for k in KEYS}
        particles = int(f.attrs["particles"])
        tmin = a.min_transmission if a.min_transmission is not None else float(f.attrs.get("min_transmission", 0.2))
    if images.shape[1] != images.shape[2]:
        sys.exit(f"xy_symmetry.py: {a.data}: {images.shape[1]}x{images.shape[2]} images are not square")
    ok = (st == 1) & (out["n_particles"] >= tmin * particles)
    for k in KEYS:
        ok &= np.isfinite(out[k])
    ranges = {k: float(np.ptp(out[k][ok])) for k in KEYS}
    at = {(int(li[i]), round(float(ph[i]), 6), round(float(so[i]), 6)): i for i in range(len(li)) if ok[i]}

    # Laser pairs (a, b) with rot90(image a) == image b exactly; a == b for images that are their own turn.
    pairs = []
    for a_ in range(len(lasers)):
        turned = np.rot90(images[a_])
        for b in range(a_, len(lasers)):
            if np.array_equal(turned, images[b]):
                pairs.append((a_, b))
    report = {"data": a.data, "screen": a.screen, "min_transmission": tmin, "pairs": []}
    for a_, b in pairs:
        idx = [(i, at[(b, key[1], key[2])]) for key, i in at.items() if key[0] == a_ and (b, key[1], key[2]) in at]
        if not idx:
            continue
        I = np.array([i for i, _ in idx])
        J = np.array([j for _, j in idx])
        row = {"a": lasers[a_], "b": lasers[b], "settings": len(idx), "exchanged_pct": {}, "unexchanged_pct": {}}
        for k in KEYS:
            if a_ == b and k not in TURN:
                continue  # a point against itself: N_p and E are the same number
            ex = np.abs(out[k][I] - out[TURN.get(k, k)][J]).mean() / math.sqrt(2) / ranges[k] * 100
            row["exchanged_pct"][k] = float(ex)
            if a_ != b:
                row["unexchanged_pct"][k] = float(np.abs(out[k][I] - out[k][J]).mean() / math.sqrt(2) / ranges[k] * 100)
        report["pairs"].append(row)
    print(f"{a.data} at {a.screen}: mean |y_a - T(y_b)| / sqrt(2), % of the filtered range "
          f"({int(ok.sum())} points pass {tmin:g} of {particles}); T exchanges x and y")
    print(f"{'a':28s} {'b (its quarter turn)':28s} {'n':>4s}  " + " ".join(f"{k[:10]:>10s}" for k in KEYS))
    for r in report["pairs"]:
        cells = [f"{r['exchanged_pct'][k]:10.2f}" if k in r["exchanged_pct"] else f"{'':>10s}" for k in KEYS]
        print(f"{r['a']:28s} {r['b']:28s} {r['settings']:4d}  " + " ".join(cells))
        if r["unexchanged_pct"]:
            cells = [f"{r['unexchanged_pct'][k]:10.2f}" for k in KEYS]
            print(f"{'  without the exchange':28s} {'':28s} {'':4s}  " + " ".join(cells))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(report, fh, indent=1)


if __name__ == "__main__":
    main()
