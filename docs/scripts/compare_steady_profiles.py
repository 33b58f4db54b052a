#!/usr/bin/env python3
"""Computed steady profiles (peritherm thermal-profile) against Eq. 15 and the shipped files.

usage: compare_steady_profiles.py TABULATED.csv DIR [PLOT.png]
  TABULATED.csv: make_profiles --csv (the tabulated field through the registry: the shipped
                 files at 0.05/0.3/0.5 mm/s, Eq. 15 between them at 0.1/0.2/0.4 mm/s)
  DIR: prof_fin_v<v>.dat (thermal-profile of inputs/quick/quench_quick_pd_heat.yaml, the shipped
       files' physics) and prof_def_v<v>.dat (thermal-profile with pd_heat's defaults)
Prints a Markdown table of max and RMS differences over -5 <= x <= 15 mm (the samples of the
computed file in that window; the tabulated CSV is interpolated linearly at 0.02 mm).
"""
import csv
import sys

import numpy as np


def read_dat(path):
    xs, ts = [], []
    for line in open(path):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        a, b = s.split()[:2]
        xs.append(float(a))
        ts.append(float(b))
    return np.array(xs), np.array(ts)


def main():
    tab, d = sys.argv[1], sys.argv[2]
    rows = list(csv.DictReader(open(tab)))
    x = np.array([float(r["x_mm"]) for r in rows])
    print("| v (mm/s) | tabulated at v | computed (shipped physics) - tabulated: max / RMS (K) "
          "| computed (pd_heat defaults) - tabulated: max / RMS (K) |")
    print("|---|---|---|---|")
    curves = {}
    for v in ["0.05", "0.1", "0.2", "0.3", "0.4", "0.5"]:
        T = np.array([float(r["tabulated_v%s_degC" % v]) for r in rows])
        kind = "shipped file" if v in ("0.05", "0.3", "0.5") else "Eq. 15"
        cells = []
        for tag in ("fin", "def"):
            xc, Tc = read_dat("%s/prof_%s_v%s.dat" % (d, tag, v))
            m = (xc >= -5) & (xc <= 15)
            diff = Tc[m] - np.interp(xc[m], x, T)
            k = np.argmax(np.abs(diff))
            cells.append("%.2f (x = %.2f mm) / %.2f" % (diff[k], xc[m][k], np.sqrt(np.mean(diff ** 2))))
            curves[(v, tag)] = (xc, Tc)
        curves[(v, "tab")] = (x, T)
        print("| %s | %s | %s | %s |" % (v, kind, cells[0], cells[1]))
    if len(sys.argv) > 3:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for i, v in enumerate(["0.1", "0.2", "0.4"]):
            c = "C%d" % i
            xc, Tc = curves[(v, "fin")]
            ax.plot(xc, Tc, color=c, label="computed v = %s mm/s" % v)
            xt, Tt = curves[(v, "tab")]
            ax.plot(xt, Tt, color=c, ls="--", label="Eq. 15 v = %s mm/s" % v)
        ax.set_xlim(-5, 15)
        ax.set_xlabel("x - x_front (mm)")
        ax.set_ylabel("T (degC)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(sys.argv[3], dpi=120)


if __name__ == "__main__":
    main()
