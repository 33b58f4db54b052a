#!/usr/bin/python3
"""Centre-line temperature of two thermal fields (CSV files from
`peritherm field DECK --step K -o FILE.csv`) on one plot.

usage: plot_field_compare.py OUT.png LABEL1 FILE1.csv [LABEL2 FILE2.csv ...]
"""
import csv
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def read(path):
    xs, ts, front = [], [], None
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                if "cold front at x =" in line:
                    front = float(line.split("cold front at x =")[1].split()[0])
                continue
            if line.startswith("x_m"):
                continue
            x, t, c = line.strip().split(",")
            xs.append(float(x) * 1e3)
            ts.append(float(c))
    return xs, ts, front


def main():
    out = sys.argv[1]
    pairs = sys.argv[2:]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, path in zip(pairs[0::2], pairs[1::2]):
        xs, ts, front = read(path)
        ax.plot(xs, ts, label=label)
        if front is not None:
            ax.axvline(front * 1e3, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("x along the plate (mm); dotted: cold front")
    ax.set_ylabel("T on the centre line (degC)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
