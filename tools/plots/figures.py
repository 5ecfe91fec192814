#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""photoinj figures (the paper's Figures 1, 2 and 4, and the training curve) from photoinj's HDF5 files.

Uses only Debian's python3-h5py, python3-numpy and python3-matplotlib (run with /usr/bin/python3).

  figures.py cathode  DATA.h5            OUT.png   virtual-cathode images of every distribution (Figure 1)
  figures.py emittance DATA.h5 SCREEN    OUT.png   emittance x/y vs solenoid, three phases, tophat + asym. Gaussian (Fig. 2)
  figures.py compare  COMPARE.h5 OUT.png [LASER]  surrogate against tracker vs solenoid at the phase nearest 0
                                                  (Figure 4), for LASER (a spec of /lasers or its index; default 0)
  figures.py loss     MODEL.h5           OUT.png   training and validation loss against epoch
  figures.py reliability POINTS.csv      OUT.png [SPLIT]  reliability diagram of an ensemble's uncertainty from
                                                  `photoinj evaluate --points-out` (default split: test if any)

Every bad input (missing file, missing dataset, nothing to plot) is a one-line error and exit status 1.
"""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


class FigureError(Exception):
    pass


def open_h5(path):
    try:
        return h5py.File(path, "r")
    except (OSError, FileNotFoundError) as err:
        raise FigureError(f"{path}: cannot open as HDF5 ({err})")


def need(f, name):
    if name not in f:
        raise FigureError(f"{f.filename}: missing dataset '{name}'")
    return f[name][()]


def decode(values):
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def fig_cathode(data_path, out):
    with open_h5(data_path) as f:
        images = need(f, "/images")
        lasers = decode(need(f, "/lasers"))
        fov = None
        cfg = f.attrs.get("config", b"")
        cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
        for line in cfg.splitlines():
            if line.strip().startswith("fov_m"):
                try:
                    fov = float(line.split("=")[1].split("#")[0])
                except ValueError:
                    pass
    if images.ndim != 3 or images.shape[0] == 0:
        raise FigureError(f"{data_path}: /images must be [L, H, W] with L > 0, is {images.shape}")
    n = images.shape[0]
    cols = min(n, 5)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 3.0 * rows), squeeze=False)
    half = 0.5e3 * fov if fov else None
    for i, ax in enumerate(axes.flat):
        if i >= n:
            ax.axis("off")
            continue
        extent = [-half, half, -half, half] if half else None
        im = ax.imshow(images[i], cmap="inferno", extent=extent, origin="upper")
        ax.set_title(lasers[i], fontsize=8)
        ax.set_xlabel("x [mm]" if half else "x [px]")
        ax.set_ylabel("y [mm]" if half else "y [px]")
        fig.colorbar(im, ax=ax, fraction=0.046, label="intensity [arb.]")
    fig.suptitle("Virtual-cathode images of the laser distributions")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def pick_distributions(lasers):
    """A top-hat and the most asymmetric Gaussian (the paper's Figure 2 pair)."""
    picks = []
    tophats = [i for i, s in enumerate(lasers) if s.startswith("tophat")]
    if tophats:
        picks.append(tophats[len(tophats) // 2])
    best, best_ratio = None, 1.0
    for i, s in enumerate(lasers):
        if not s.startswith("gaussian"):
            continue
        parts = dict(p.split("=") for p in s.split(":", 1)[1].split(",") if "=" in p)
        try:
            sx, sy = (float(parts[k].rstrip("mu")) for k in ("sx", "sy"))
        except (KeyError, ValueError):
            continue
        ratio = max(sx, sy) / max(min(sx, sy), 1e-30)
        if ratio > best_ratio:
            best, best_ratio = i, ratio
    if best is not None:
        picks.append(best)
    if not picks:
        picks = [0]
    return picks


def fig_emittance(data_path, screen, out):
    with open_h5(data_path) as f:
        lasers = decode(need(f, "/lasers"))
        li = need(f, "/points/laser_index")
        ph = need(f, "/points/phase_deg")
        so = need(f, "/points/solenoid")
        st = need(f, "/points/status")
        ex = need(f, f"/outputs/{screen}/emit_nx_m")
        ey = need(f, f"/outputs/{screen}/emit_ny_m")
    done = st == 1
    if not done.any():
        raise FigureError(f"{data_path}: no completed points to plot")
    picks = pick_distributions(lasers)
    fig, axes = plt.subplots(len(picks), 1, figsize=(7, 3.6 * len(picks)), squeeze=False)
    for ax, l in zip(axes[:, 0], picks):
        sel = done & (li == l)
        phases = np.unique(ph[sel])
        if len(phases) > 3:  # three phases around crest, as the paper's Figure 2
            order = np.argsort(np.abs(phases))
            phases = np.sort(phases[order[:3]])
        for k, p in enumerate(phases):
            m = sel & (ph == p)
            o = np.argsort(so[m])
            color = f"C{k}"
            ax.plot(so[m][o], 1e6 * ex[m][o], "--", color=color, label=f"x, phase {p:+.0f} deg")
            ax.plot(so[m][o], 1e6 * ey[m][o], "-", color=color, label=f"y, phase {p:+.0f} deg")
        ax.set_xlabel("solenoid strength [relative to nominal 0.18 T]")
        ax.set_ylabel("normalized emittance [mm mrad]")
        ax.set_title(f"{screen}: {lasers[l]}")
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    fig.suptitle("Transverse emittance against solenoid strength (dashed x, solid y)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def fig_compare(compare_path, out, laser=None):
    with open_h5(compare_path) as f:
        lasers = decode(need(f, "/lasers"))
        li = need(f, "/points/laser_index")
        ph = need(f, "/points/phase_deg")
        so = need(f, "/points/solenoid")
        tr = {k: need(f, f"/tracker/{k}") for k in ("beta_x_m", "beta_y_m", "emit_nx_m", "emit_ny_m")}
        sg = {k: need(f, f"/surrogate/{k}") for k in tr}
        screen = f.attrs.get("screen", b"")
        screen = screen.decode() if isinstance(screen, bytes) else str(screen)
    if len(li) == 0:
        raise FigureError(f"{compare_path}: no comparison points")
    if laser is None:
        l = li[0]
    elif laser in lasers:
        l = lasers.index(laser)
    elif laser.isdigit() and int(laser) < len(lasers):
        l = int(laser)
    else:
        raise FigureError(f"{compare_path}: no laser '{laser}' (known: {', '.join(lasers)})")
    if not np.any(li == l):
        raise FigureError(f"{compare_path}: no comparison points for laser '{lasers[l]}'")
    ph = np.where(li == l, ph, np.inf)
    phase = ph[np.argmin(np.abs(ph))]
    m = (li == l) & (ph == phase)
    o = np.argsort(so[m])
    fig, axes = plt.subplots(2, 1, figsize=(7, 7.2))
    for ax, (keys, label, scale) in zip(axes, [(("beta_x_m", "beta_y_m"), "beta [m]", 1.0),
                                                (("emit_nx_m", "emit_ny_m"), "normalized emittance [mm mrad]", 1e6)]):
        for k, key in enumerate(keys):
            c = f"C{k}"
            axis = key.split("_")[1][-1]
            ax.plot(so[m][o], scale * tr[key][m][o], "-", color=c, marker="o", ms=3, label=f"{axis}: tracker")
            ax.plot(so[m][o], scale * sg[key][m][o], "--", color=c, label=f"{axis}: surrogate")
        ax.set_xlabel("solenoid strength [relative to nominal]")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Surrogate against tracker at {screen}, phase {phase:+.0f} deg\n{lasers[l]} (not trained on)",
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def fig_loss(model_path, out):
    with open_h5(model_path) as f:
        grp = None
        for name in ("/training_log", "/training/log", "/log"):
            if name in f:
                grp = f[name]
                break
        if grp is None:
            raise FigureError(f"{model_path}: no training log (looked for /training_log)")
        epoch = grp["epoch"][()] if "epoch" in grp else None
        train = grp["train_loss"][()]
        val = grp["validation_loss"][()] if "validation_loss" in grp else None
    if epoch is None:
        epoch = np.arange(1, len(train) + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(epoch, train, label="training")
    if val is not None:
        ax.semilogy(epoch, val, label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (MSE of standardized outputs)")
    ax.set_title("Training curve")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


KEYS = ("n_particles", "emit_nx_m", "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV")


def fig_reliability(points_path, out, split=None):
    """Observed share of |prediction - label| <= z * sigma against the share a normal error of sd sigma would have,
    erf(z / sqrt 2), for z in 0..3, per beam parameter: sigma the members' spread (dashed) and, for a calibrated
    ensemble, the calibrated uncertainty u (solid). A calibrated sigma lies on the diagonal; below it the
    uncertainty is too small. Prints the share at z = 2 per parameter (what `evaluate` calls within_2_spread and
    within_2_uncertainty)."""
    try:
        with open(points_path, newline="") as fi:
            rows = list(csv.DictReader(fi))
    except OSError as err:
        raise FigureError(f"{points_path}: cannot read ({err})")
    if not rows:
        raise FigureError(f"{points_path}: no points")
    missing = [c for k in KEYS for c in (k, f"{k}_pred", f"{k}_spread") if c not in rows[0]]
    if missing or "split" not in rows[0]:
        raise FigureError(f"{points_path}: not an `evaluate --points-out` file (no column {(missing or ['split'])[0]})")
    splits = sorted({r["split"] for r in rows})
    if split is None:
        split = "test" if "test" in splits else ("validation" if "validation" in splits else splits[0])
    rows = [r for r in rows if r["split"] == split]
    if not rows:
        raise FigureError(f"{points_path}: no points in split '{split}' (has: {', '.join(splits)})")
    if any(r[f"{KEYS[0]}_spread"] == "" for r in rows):
        raise FigureError(f"{points_path}: no ensemble spread (a single network has no uncertainty to check)")
    calibrated = all(r.get(f"{KEYS[0]}_uncertainty", "") != "" for r in rows)
    z = np.linspace(0.0, 3.0, 61)
    nominal = np.array([math.erf(v / math.sqrt(2.0)) for v in z])
    fig, ax = plt.subplots(figsize=(6.4, 6))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1)
    print(f"{points_path}, split {split}, {len(rows)} points: share of |error| <= 2 sigma")
    for i, k in enumerate(KEYS):
        err = np.array([abs(float(r[f"{k}_pred"]) - float(r[k])) for r in rows])
        kinds = [("spread", "--")] + ([("uncertainty", "-")] if calibrated else [])
        shares = []
        for kind, style in kinds:
            sigma = np.array([float(r[f"{k}_{kind}"]) for r in rows])
            observed = np.array([np.mean(err <= v * sigma) for v in z])
            ax.plot(nominal, observed, style, color=f"C{i}", lw=1.3, label=k if style == kinds[-1][1] else None)
            shares.append(f"{kind} {np.mean(err <= 2.0 * sigma):.3f}")
        print(f"  {k:12s} " + "  ".join(shares))
    ax.axvline(math.erf(2.0 / math.sqrt(2.0)), color="0.8", lw=0.8, ls=":")
    ax.set_xlabel("share of a normal error within z sigma, erf(z / sqrt 2)")
    ax.set_ylabel("observed share of |error| within z sigma")
    what = "dashed: members' spread; solid: calibrated uncertainty" if calibrated else "members' spread"
    ax.set_title(f"Reliability of the ensemble's uncertainty, {split} ({len(rows)} points)\n{what}", fontsize=10)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main(argv):
    usage = __doc__.strip().splitlines()[2:11]
    if len(argv) < 2:
        raise FigureError("usage:\n" + "\n".join(usage))
    kind, args = argv[1], argv[2:]
    table = {"cathode": (fig_cathode, (2,)), "emittance": (fig_emittance, (3,)), "compare": (fig_compare, (2, 3)),
             "loss": (fig_loss, (2,)), "reliability": (fig_reliability, (2, 3))}
    if kind not in table:
        raise FigureError(f"unknown figure '{kind}' (known: {', '.join(table)})")
    fn, nargs = table[kind]
    if len(args) not in nargs:
        raise FigureError(f"figure '{kind}' takes {' or '.join(map(str, nargs))} arguments, got {len(args)}")
    fn(*args)


if __name__ == "__main__":
    try:
        main(sys.argv)
    except FigureError as err:
        print(f"figures.py: error: {err}", file=sys.stderr)
        sys.exit(1)
