#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Several figures side by side in one PNG (a grid of `--columns` columns), e.g. the per-spot landscapes that
tools/analysis/controller_targets.py draws:

  montage.py OUT.png IN1.png IN2.png ... [--columns 5] [--width-in 20]

Uses Debian's python3-matplotlib (run with /usr/bin/python3).
"""
import argparse
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--columns", type=int, default=5)
    ap.add_argument("--width-in", type=float, default=20.0, help="width of the whole figure, inches")
    a = ap.parse_args()
    if a.columns < 1:
        raise SystemExit("montage.py: --columns must be >= 1")
    images = []
    for path in a.inputs:
        try:
            images.append(mpimg.imread(path))
        except (OSError, ValueError) as e:
            raise SystemExit(f"montage.py: {path}: {e}")
    cols = min(a.columns, len(images))
    rows = math.ceil(len(images) / cols)
    h, w = images[0].shape[:2]
    fig, axes = plt.subplots(rows, cols, figsize=(a.width_in, a.width_in * rows * h / (cols * w)), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, img in zip(axes.flat, images):
        ax.imshow(img)
    fig.subplots_adjust(left=0, right=1, top=1, bottom=0, wspace=0.01, hspace=0.01)
    fig.savefig(a.out, dpi=100)


if __name__ == "__main__":
    sys.exit(main())
