#!/usr/bin/env python3
"""The space-charge coupling's convergence in the solve interval: the FAST case tracked with variants of the
[tracking] schedule (coupling, interval cap, interval at gamma = 1, emission cap) and the same seeds, beam parameters
per screen and each variant's difference from a reference variant (the finest schedule).

Usage: bench/sc_coupling_study.py --photoinj build/release/bin/photoinj [--phase 0] [--seeds 1,2]
                                  [--screens gun_exit,cc1_exit,cc2_exit] [--particles 5000] [--variants NAMES]
One thread per run (OMP_NUM_THREADS=1); the runs go one after another. The same seed gives every variant the same
cathode sample, so a difference between variants is the schedule's, not sampling noise. Prints a markdown table:
per variant the seed-mean of eps_nx and beta_x at each screen, the transmitted count at the first screen, the mean
user CPU time, the seed-to-seed rms spread of eps_nx at the first screen (relative), and the largest relative
difference from the reference over those parameters.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

# name: [tracking] keys. "ref" is the finest schedule (intervals a quarter of the former default, linear coupling).
VARIANTS = {
    "ref": {"sc_coupling": "linear", "sc_interval_s": 0.5e-12, "sc_interval_max_s": 10e-12,
            "sc_emission_interval_s": 0.125e-12},
    "constant-10": {"sc_coupling": "constant", "sc_interval_s": 0.25e-12, "sc_interval_max_s": 10e-12,
                    "sc_emission_interval_s": 0.0625e-12},
    "constant-40": {"sc_coupling": "constant", "sc_interval_max_s": 40e-12, "sc_emission_interval_s": 0.25e-12},
    "constant-80": {"sc_coupling": "constant", "sc_interval_max_s": 80e-12, "sc_emission_interval_s": 0.25e-12},
    "linear-40": {"sc_coupling": "linear", "sc_interval_max_s": 40e-12, "sc_emission_interval_s": 0.25e-12},
    "linear-160": {"sc_coupling": "linear", "sc_interval_max_s": 160e-12, "sc_emission_interval_s": 0.25e-12},
    "linear-160-e0.5": {"sc_coupling": "linear", "sc_interval_max_s": 160e-12, "sc_emission_interval_s": 0.5e-12},
    "linear-320": {"sc_coupling": "linear", "sc_interval_max_s": 320e-12, "sc_emission_interval_s": 0.25e-12},
    # The emission cap alone, at the default's other intervals (the space-charge limit's study, --phase -20).
    "linear-160-e0.125": {"sc_coupling": "linear", "sc_interval_max_s": 160e-12, "sc_emission_interval_s": 0.125e-12},
    "linear-160-e0.0625": {"sc_coupling": "linear", "sc_interval_max_s": 160e-12,
                           "sc_emission_interval_s": 0.0625e-12},
    "linear-160-e0.03125": {"sc_coupling": "linear", "sc_interval_max_s": 160e-12,
                            "sc_emission_interval_s": 0.03125e-12},
    "linear-160-e0.015625": {"sc_coupling": "linear", "sc_interval_max_s": 160e-12,
                             "sc_emission_interval_s": 0.015625e-12},
    # The finer cap near the space-charge limit: off (equal caps), and switched on at other ratios of net to applied
    # field at the cathode.
    "default": {},
    "limit-off": {"sc_emission_limit_interval_s": 0.25e-12},
    "limit-0.5": {"sc_emission_limit_ratio": 0.5},
    "limit-0.25": {"sc_emission_limit_ratio": 0.25},
    "limit-0.05": {"sc_emission_limit_ratio": 0.05},
    "limit-0.25-e0.0625": {"sc_emission_limit_ratio": 0.25, "sc_emission_limit_interval_s": 0.0625e-12},
}


def beamline_with(base_text, keys):
    # A variant that names an emission cap uses it throughout the emission (the finer cap near the space-charge
    # limit set equal to it), so that each row is one uniform schedule; the "limit-" variants keep the default rule.
    keys = dict(keys)
    if "sc_emission_interval_s" in keys:
        keys.setdefault("sc_emission_limit_interval_s", keys["sc_emission_interval_s"])
    lines = ["[tracking]"] + [f"{k} = {json.dumps(v) if isinstance(v, str) else repr(v)}" for k, v in keys.items()]
    if any(line.strip().startswith("[tracking]") for line in base_text.splitlines()):
        sys.exit("the base beamline already has a [tracking] table; give one without it")
    return base_text.rstrip() + "\n\n" + "\n".join(lines) + "\n"


def run(photoinj, beamline, args, seed):
    cmd = [photoinj, "track", "--beamline", str(beamline), "--phase", str(args.phase), "--particles",
           str(args.particles), "--seed", str(seed), "--screens", args.screens, "--json"]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    user = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return json.loads(out.stdout), user


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--photoinj", default="build/release/bin/photoinj")
    ap.add_argument("--beamline", default=str(Path(__file__).resolve().parent.parent / "examples/beamlines/fast.toml"))
    ap.add_argument("--phase", type=float, default=0.0)
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--screens", default="gun_exit,cc1_exit,cc2_exit")
    ap.add_argument("--particles", type=int, default=5000)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--reference", default="ref")
    args = ap.parse_args()
    base = Path(args.beamline).read_text()
    seeds = [int(s) for s in args.seeds.split(",")]
    names = args.variants.split(",")
    if args.reference not in names:
        names.insert(0, args.reference)
    screens = args.screens.split(",")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            bl = Path(tmp) / f"{name}.toml"
            bl.write_text(beamline_with(base, VARIANTS[name]))
            rows, users = [], []
            for seed in seeds:
                d, user = run(args.photoinj, bl, args, seed)
                rows.append({s["name"]: s for s in d["screens"]})
                users.append(user)
            mean, spread = {}, {}
            for sc in screens:
                for key in ("emit_nx_m", "beta_x_m", "n_particles"):
                    v = [r[sc][key] for r in rows]
                    mean[(sc, key)] = sum(v) / len(v)
                    # The seed-to-seed rms spread, relative: the sampling noise one seed carries.
                    var = sum((x - mean[(sc, key)]) ** 2 for x in v) / max(1, len(v) - 1)
                    spread[(sc, key)] = var ** 0.5 / abs(mean[(sc, key)]) if mean[(sc, key)] else 0.0
            results[name] = (mean, sum(users) / len(users), spread)
            print(f"{name}: done", file=sys.stderr)
    ref = results[args.reference][0]
    head = ["variant"] + [f"{sc} eps_nx [um]" for sc in screens] + [f"{sc} beta_x [m]" for sc in screens] + [
        f"{screens[0]} n", f"{screens[0]} eps_nx seed spread", "CPU [s]", "largest diff. from ref."]
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for name in names:
        mean, user, spread = results[name]
        worst = max(abs(mean[(sc, k)] / ref[(sc, k)] - 1.0) for sc in screens for k in ("emit_nx_m", "beta_x_m"))
        cells = [name] + [f"{mean[(sc, 'emit_nx_m')] * 1e6:.4f}" for sc in screens] + [
            f"{mean[(sc, 'beta_x_m')]:.3f}" for sc in screens] + [
            f"{mean[(screens[0], 'n_particles')]:.1f}", f"{100 * spread[(screens[0], 'emit_nx_m')]:.2f}%",
            f"{user:.2f}", f"{100 * worst:.2f}%"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
