#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""The objective's landscape over phase x solenoid for one laser image, from the surrogate, with the optima marked.

  optimize_landscape.py LANDSCAPE.csv OUT.png --surrogate OPT.json [--tracker TRACKER.json]
      [--controller CONTROL.json] [--title TEXT]

LANDSCAPE.csv is `photoinj optimize ... --landscape LANDSCAPE.csv` (every sweep point: phase_deg, solenoid, the
objective's value and its calibrated uncertainty, feasible 0/1); OPT.json that run's `--json` (its optimum). The
tracker's optimum is the `--json` of `photoinj optimize --on tracker` with the same request, the controller's
setting the `--json` of `photoinj control`. The colour is the objective's value (infeasible settings hatched
out), the contours its calibrated uncertainty relative to the value. Uses Debian's python3-matplotlib and numpy
(run with /usr/bin/python3).
"""
import argparse
import csv
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_landscape(path):
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        rows = [[float(x) for x in row] for row in r]
    if len(header) != 5 or header[:2] != ["phase_deg", "solenoid"] or not rows:
        raise SystemExit(f"optimize_landscape.py: {path}: not a landscape file of photoinj optimize --landscape")
    a = np.array(rows)
    phases, sols = np.unique(a[:, 0]), np.unique(a[:, 1])
    if len(phases) * len(sols) != len(a):
        raise SystemExit(f"optimize_landscape.py: {path}: the points are not a full grid")
    shape = (len(phases), len(sols))  # phase slowest, solenoid fastest
    return header[2], phases, sols, a[:, 2].reshape(shape), a[:, 3].reshape(shape), a[:, 4].reshape(shape) > 0.5


def optimum_of(path, key):
    with open(path) as f:
        j = json.load(f)
    if key in j and "phase_deg" in j[key]:
        return j[key]["phase_deg"], j[key]["solenoid"]
    raise SystemExit(f"optimize_landscape.py: {path}: no '{key}' with phase_deg and solenoid")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("landscape")
    ap.add_argument("out")
    ap.add_argument("--surrogate", required=True, help="photoinj optimize --json of the landscape's run")
    ap.add_argument("--tracker", help="photoinj optimize --on tracker --json")
    ap.add_argument("--controller", help="photoinj control --json")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    key, phases, sols, value, unc, feasible = read_landscape(a.landscape)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    shown = np.where(feasible, value, np.nan)
    scale, unit = (1e6, " [um]") if key.startswith("emit") else (1.0, "")
    positive = np.nanmin(shown) > 0 if np.isfinite(shown).any() else False
    norm = matplotlib.colors.LogNorm() if positive else None  # a minimum's basin shows on a log scale
    mesh = ax.pcolormesh(phases, sols, (shown * scale).T, shading="auto", cmap="viridis", norm=norm)
    fig.colorbar(mesh, ax=ax, label=f"{key}{unit} (surrogate)")
    if (~feasible).any():
        ax.contourf(phases, sols, (~feasible).T.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
    rel = np.where(np.abs(value) > 0, unc / np.abs(value), np.nan)
    if np.isfinite(rel).any():
        cs = ax.contour(phases, sols, rel.T, levels=[0.1, 0.25, 0.5], colors="white", linewidths=0.7)
        ax.clabel(cs, fmt=lambda v: f"u/{key} = {v:g}", fontsize=7)
    marks = [(optimum_of(a.surrogate, "optimum"), "surrogate", "o", "red")]
    if a.tracker:
        marks.append((optimum_of(a.tracker, "optimum"), "tracker", "s", "white"))
    if a.controller:
        marks.append((optimum_of(a.controller, "settings"), "controller", "^", "orange"))
    for (p, s), label, m, c in marks:
        ax.plot([p], [s], m, color=c, markeredgecolor="black", markersize=9, label=label)
    ax.set_xlabel("gun phase from crest [deg]")
    ax.set_ylabel("solenoid (relative)")
    ax.legend(loc="upper right", fontsize=8)
    if a.title:
        ax.set_title(a.title, fontsize=9)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)


if __name__ == "__main__":
    sys.exit(main())
