#!/usr/bin/env python3
"""Validation error against the number of training points: is a surrogate limited by its data?

Reads `photoinj evaluate --json` files of models that share one validation split and differ only in how many
training points they saw (`[split] train = N` with a fixed `validation` share: the trainer draws the validation
points first from the shuffled pool, so they do not change with N, and the N training points are a random subset of
the full training split). For each beam parameter it prints the validation MAE (% of range) per N, averaged over the
files given for the same N (e.g. several seeds, each with its own split), and fits MAE = a * N^-p by least squares
in log-log. The exponent says how much more data would buy: p = 0 means the network, not the data, sets the error;
p = 0.5 is the rate of a sampled average; interpolation of a smooth function on a grid of spacing h ~ N^-1/2 (two
settings) converges with p = 1 for linear interpolation.

With --target the paper's numbers are given (8 values, % of range) and the script prints, for each parameter, the N
at which the fitted power law reaches it. That is an extrapolation of a fit over a factor of a few in N; a guide to
what a scan should size, not a prediction. Its CC2 learning curve is in docs/results.md as of commit 20210d2
(`git show 20210d2:docs/results.md`, "How much data CC2 needs").

Usage:
  tools/analysis/learning_curve.py 136:lc_136_s1.json 136:lc_136_s2.json 408:lc_rest_s1.json ... \
      [--target 3.08 3.0 3.0 2.06 2.00 1.79 1.75 1.05]
"""
import argparse
import json
import math
import sys

from scan_data import PARAMS


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="N:EVAL.json, N = the model's training-point count")
    ap.add_argument("--target", nargs=8, type=float, help="validation MAE to reach, % of range, in PARAMS order")
    args = ap.parse_args()

    by_n = {}
    for run in args.runs:
        n_text, _, path = run.partition(":")
        if not path:
            sys.exit(f"learning_curve.py: '{run}': expected N:EVAL.json")
        with open(path) as f:
            j = json.load(f)
        val = j["splits"]["validation"]
        train_count = j["splits"]["train"]["count"]
        if int(n_text) != train_count:
            sys.exit(f"learning_curve.py: {path}: the model trained on {train_count} points, not {n_text}")
        by_n.setdefault(train_count, []).append([val[p]["mae_pct_of_range"] for p in PARAMS])

    ns = sorted(by_n)
    if len(ns) < 2:
        sys.exit("learning_curve.py: need at least two training-set sizes")
    mean = {n: [sum(r[k] for r in by_n[n]) / len(by_n[n]) for k in range(len(PARAMS))] for n in ns}
    print("validation MAE, % of range (mean over " + ", ".join(f"{len(by_n[n])} at N={n}" for n in ns) + ")")
    print(f"{'param':13s} " + " ".join(f"{'N=' + str(n):>8s}" for n in ns) + f" {'p':>6s}" +
          (f" {'target':>7s} {'N at target':>12s}" if args.target else ""))
    for k, p in enumerate(PARAMS):
        xs = [math.log(n) for n in ns]
        ys = [math.log(mean[n][k]) for n in ns]
        xm, ym = sum(xs) / len(xs), sum(ys) / len(ys)
        slope = sum((x - xm) * (y - ym) for x, y in zip(xs, ys)) / sum((x - xm) ** 2 for x in xs)
        line = f"{p:13s} " + " ".join(f"{mean[n][k]:8.2f}" for n in ns) + f" {-slope:6.2f}"
        if args.target:
            t = args.target[k]
            # ln MAE = ym + slope (ln N - xm)  ->  N at MAE = t
            n_at = math.exp(xm + (math.log(t) - ym) / slope) if slope < 0 else float("inf")
            line += f" {t:7.2f} {n_at:12.0f}"
        print(line)


if __name__ == "__main__":
    main()
