#!/usr/bin/python3
"""Plot of the thermal profiles for docs/thermal.md.

Usage:
    build/bin/make_profiles --csv /tmp/thermal_profiles.csv
    /usr/bin/python3 docs/scripts/plot_profiles.py /tmp/thermal_profiles.csv docs/img/thermal_profiles.png

The CSV comes from `make_profiles --csv`, which samples the fields through the
ThermalField interface (registry -> factory -> evaluate) along x = X - x_front.
Needs matplotlib (Debian: apt-get install -y python3-matplotlib).
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(src, dst):
    with open(src) as f:
        rows = list(csv.reader(f))
    head, data = rows[0], [[float(v) for v in r] for r in rows[1:]]
    cols = {h: [r[k] for r in data] for k, h in enumerate(head)}
    x = cols["x_mm"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=120)
    ax.axvspan(0, 5, color="0.92", zorder=0)
    ax.text(-7.5, 145, "bath", ha="center")
    ax.text(2.5, 145, "gap h", ha="center")
    ax.text(12, 145, "oven", ha="center")
    ax.plot(x, cols["analytical_degC"], "k-", lw=2, label="analytical, Eq. A1 (continuous form)")
    styles = {"0.05": "C0", "0.3": "C1", "0.5": "C3"}
    for v, c in styles.items():
        ax.plot(x, cols[f"tabulated_v{v}_degC"], color=c, lw=1.8,
                label=f"tabulated v = {v} mm/s (computed, 1D moving fin)")
    for v in ("0.1", "0.2", "0.4"):
        ax.plot(x, cols[f"tabulated_v{v}_degC"], color="0.45", lw=0.9, ls="--",
                label="Eq. 15 at v = 0.1, 0.2, 0.4 mm/s" if v == "0.1" else None)
    ax.set_xlabel("x = X - x_front (mm); x < 0 in the water bath")
    ax.set_ylabel("T (degC)")
    ax.set_xlim(min(x), max(x))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Thermal fields of Peritherm (T0 = 20 degC, T_gap = 135 K)", fontsize=10)
    fig.tight_layout()
    fig.savefig(dst)
    print("wrote", dst)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
