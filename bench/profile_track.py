#!/usr/bin/env python3
"""Where one `photoinj track` spends its time: a `perf record` of the run, its samples grouped by what the code does.

Usage: bench/profile_track.py --photoinj build/release/bin/photoinj [--space-charge on|off] [--screens cc2_exit]
                              [--out DIR]
One thread (OMP_NUM_THREADS=1, --threads 1), the FAST nominal case (the command's defaults: 5000 particles, 1 nC,
tophat:r=1.2mm). Prints a table of categories (self time, % of the samples) and the top symbols of each. Needs
Debian's linux-perf and permission to profile (kernel.perf_event_paranoid <= 2 for user space).
"""
import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile

# Category by symbol (first match wins), then by shared object. Self time only: a category is the code that ran.
CATEGORIES = [
    ("space charge: deposit, solve, interpolation", r"SpaceCharge|sc_detail|deposit|integrated_green|SelfField|"
                                                    r"image_green|gather|fftw|dft_|n1_|t1_|r2cf|r2cb|hc2c|apply_"),
    ("field evaluation (RF, solenoid)", r"fieldmaps::(?!Aperture)|sincos|__sin|__cos|__atan|__exp|__ieee754_exp"),
    ("losses and screens (apertures, crossings)", r"Aperture|find_loss|aperture_excess|cross_screens|crossing|"
                                                 r"hermite|illinois"),
    ("equations of motion (Lorentz force, per particle)", r"GroupRhs|lorentz|rhs_"),
    ("integrator (ARKODE steps, vector ops, error norms)", r"erkStep|ark|N_V|linear_combination|wrms|Butcher|"
                                                          r"GroupIntegrator::(load|store|advance)|cvode|CV"),
    ("emission and sampling", r"emit|sobol|Sobol|quasirandom|inverse_cdf|LaserDensity"),
    ("auto-phasing and the reference particle", r"autophase|brent|track_one|reference"),
]
DSO_CATEGORIES = [("space charge: deposit, solve, interpolation", r"libfftw3"),
                  ("integrator (ARKODE steps, vector ops, error norms)", r"libsundials"),
                  ("start-up (dynamic loader)", r"ld-linux"),
                  ("kernel (page faults, memory)", r"kernel"),
                  ("C library (memcpy, memset, malloc)", r"libc\.so")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--photoinj", default="build/release/bin/photoinj")
    ap.add_argument("--space-charge", default="on")
    ap.add_argument("--screens", default="cc2_exit")
    ap.add_argument("--out", default=None, help="folder for perf.data (default: a temporary one)")
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="photoinj_profile_")
    os.makedirs(out, exist_ok=True)
    data = os.path.join(out, "perf.data")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [a.photoinj, "--threads", "1", "track", "--space-charge", a.space_charge, "--screens", a.screens, "--json"]
    r = subprocess.run(["perf", "record", "-q", "-F", "2000", "-o", data, "--"] + cmd, env=env,
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"perf record -o {data} failed (exit {r.returncode}): {(r.stderr or r.stdout).strip()}")
    rep = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "dso,sym", "--stdio", "-g", "none",
                          "--percent-limit", "0"], capture_output=True, text=True, check=True).stdout
    totals, tops = collections.Counter(), collections.defaultdict(list)
    for line in rep.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S+)\s+\[[.k]\]\s+(.*)", line)
        if not m:
            continue
        pct, dso, sym = float(m.group(1)), m.group(2), m.group(3).strip()
        cat = next((c for c, pat in CATEGORIES if re.search(pat, sym)), None)
        if cat is None:
            cat = next((c for c, pat in DSO_CATEGORIES if re.search(pat, dso)), "other")
        totals[cat] += pct
        tops[cat].append((pct, sym if not sym.startswith("0x") else f"{dso} {sym}"))
    print(f"`{' '.join(cmd[1:])}`, one thread, perf at 2 kHz")
    print()
    print("| where | share of the samples | largest symbols |")
    print("| --- | --- | --- |")
    for cat, pct in totals.most_common():
        top = ", ".join(f"{s[:60]} {p:.1f}%" for p, s in sorted(tops[cat], reverse=True)[:3])
        print(f"| {cat} | {pct:.1f}% | {top} |")


if __name__ == "__main__":
    main()
