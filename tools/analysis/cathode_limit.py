#!/usr/bin/env python3
"""Space-charge-limited emission in the FAST gun: the tracker against the 1-D sheet model, and its convergence.

Two tables, from `photoinj track --json` (its "lost" counts: "cathode" is the charge turned back by the field of the
emitted bunch and its image) and `photoinj sheet-model --json` (the 1-D limit: exact for a spot much wider than the
distance the bunch moves during emission; on the axis, and with --rings over the disc, each ring of equal area in
the gun's field at its radius):

  1. the returned fraction against the gun phase, -40 .. +20 deg from crest, for FAST's spot (tophat:r=1.2mm, 1 nC)
     and a wide disc of the same charge per area (tophat:r=20mm, 277.8 nC), at 5000 and 20000 macroparticles;
  2. convergence at -30, -20 and -10 deg: 2000 / 5000 / 20000 macroparticles, grids 16^3, 32^3, 64^3, the
     space-charge intervals (the schedule and its emission cap) halved and doubled, for the FAST spot and discs of 10
     and 20 mm radius.

Every run is tracked to z = 5 cm (the returns happen within the first millimetre) with OMP_NUM_THREADS=1; runs are
appended to OUT/runs.jsonl, so an interrupted study resumes. The markdown goes to --report (default stdout).

Usage:
  tools/analysis/cathode_limit.py --photoinj build/release/bin/photoinj --out limit/ --jobs 2 [--report FILE]
                                  [--convergence-only]
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from runlog import RunLog, run_all

REPO = Path(__file__).resolve().parent.parent.parent
SPOTS = {"fast": ("tophat:r=1.2mm", 1e-9), "disc10": ("tophat:r=10mm", 69.44e-9),
         "disc20": ("tophat:r=20mm", 277.8e-9)}
VARIANTS = {  # name: (particles, [space_charge] / [tracking] lines)
    "2000": (2000, ""), "5000": (5000, ""), "20000": (20000, ""),
    "16^3": (5000, "[space_charge]\nnx = 16\nny = 16\nnz = 16\n"),
    "64^3": (5000, "[space_charge]\nnx = 64\nny = 64\nnz = 64\n"),
    "64^3, 20000": (20000, "[space_charge]\nnx = 64\nny = 64\nnz = 64\n"),
    "intervals / 2": (5000, "[tracking]\nsc_interval_s = 0.5e-12\nsc_interval_max_s = 20e-12\n"
                            "sc_emission_interval_s = 0.125e-12\n"),
    "intervals x 2": (5000, "[tracking]\nsc_interval_s = 2e-12\nsc_interval_max_s = 80e-12\n"
                            "sc_emission_interval_s = 0.5e-12\n"),
}
PHASES = [-40, -35, -30, -25, -20, -15, -10, -5, 0, 5, 10, 15, 20]
CONVERGENCE_PHASES = [-30, -20, -10]


def beamline(out: Path, name: str, extra: str) -> str:
    if not extra:
        return "fast"
    path = out / f"fast_{name.replace(' ', '').replace('/', 'half').replace('^', '')}.toml"
    if not path.exists():
        tmp = path.with_suffix(".tmp")
        tmp.write_text((REPO / "examples" / "beamlines" / "fast.toml").read_text() + "\n" + extra)
        tmp.replace(path)
    return str(path)


def run(cmd):
    p = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.strip()}")
    return json.loads(p.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--photoinj", default=str(REPO / "build/release/bin/photoinj"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--report")
    ap.add_argument("--convergence-only", action="store_true", help="only the convergence tables (table 2)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = RunLog(out / "runs.jsonl")
    runs = log.runs
    todo = []
    if not args.convergence_only:
        for spot in ("fast", "disc20"):
            for ph in PHASES:
                for v in ("5000", "20000"):
                    todo.append(("track", spot, ph, v))
                todo.append(("sheet", spot, ph, ""))
                todo.append(("sheetdisc", "disc20", ph, ""))
    for ph in CONVERGENCE_PHASES:
        for spot in SPOTS:
            for v in VARIANTS:
                todo.append(("track", spot, ph, v))
            todo.append(("sheet", spot, ph, ""))
            todo.append(("sheetdisc", spot, ph, ""))
    todo = [t for t in dict.fromkeys(todo) if "|".join(map(str, t)) not in log]

    def one(item):
        kind, spot, ph, v = item
        laser, q = SPOTS[spot]
        if kind == "sheet":
            res = run([args.photoinj, "sheet-model", "--phase", str(ph), "--laser", laser, "--charge", str(q),
                       "--json"])
            value = res["returned_fraction"]
        elif kind == "sheetdisc":  # 1000 sheets per ring: 0.05 points from 4000
            res = run([args.photoinj, "sheet-model", "--phase", str(ph), "--laser", laser, "--charge", str(q),
                       "--rings", "8", "--sheets", "1000", "--json"])
            value = res["returned_fraction_over_disc"]
        else:
            n, extra = VARIANTS[v]
            res = run([args.photoinj, "track", "--beamline", beamline(out, v, extra), "--phase", str(ph), "--laser",
                       laser, "--charge", str(q), "--particles", str(n), "--seed", str(args.seed),
                       "--screens", "near@5cm", "--json"])
            value = res["lost"].get("cathode", 0) / n
        log.add({"key": "|".join(map(str, item)), "returned": value, "wall_s": res.get("wall_s")},
                f": {100 * value:.2f}%")

    run_all(todo, one, args.jobs)

    def pct(key):
        r = runs.get(key)
        return "-" if r is None else f"{100 * r['returned']:.1f}%"

    lines = []
    if not args.convergence_only:
        lines += ["| phase from crest [deg] | FAST spot, 5000 | FAST spot, 20000 | FAST spot, sheet model (1-D) | "
                  "20 mm disc, 5000 | 20 mm disc, 20000 | 20 mm disc, sheet model | 20 mm disc, sheet model over "
                  "the disc |", "|---" * 8 + "|"]
        for ph in PHASES:
            lines.append(f"| {ph:+d} | " + " | ".join(
                pct(k) for k in (f"track|fast|{ph}|5000", f"track|fast|{ph}|20000", f"sheet|fast|{ph}|",
                                 f"track|disc20|{ph}|5000", f"track|disc20|{ph}|20000", f"sheet|disc20|{ph}|",
                                 f"sheetdisc|disc20|{ph}|")) + " |")
        lines.append("")
    # One table: the variants down, (phase, spot) across.
    cols = [(ph, s) for ph in CONVERGENCE_PHASES for s in SPOTS]
    lines += ["| | " + " | ".join(f"{s} {ph:+d}" for ph, s in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for v in VARIANTS:
        lines.append(f"| {v} (32^3, default intervals) | " if v == "5000" else f"| {v} | ")
        lines[-1] += " | ".join(pct(f"track|{s}|{ph}|{v}") for ph, s in cols) + " |"
    lines.append("| sheet model (1-D) | " + " | ".join(pct(f"sheet|{s}|{ph}|") for ph, s in cols) + " |")
    lines.append("| sheet model over the disc | " + " | ".join(pct(f"sheetdisc|{s}|{ph}|") for ph, s in cols) + " |")
    text = "\n".join(lines) + "\n"
    if args.report:
        Path(args.report).write_text(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
