#!/usr/bin/env python3
"""The dynamic initiation study (docs/validation.md, "Quasi-static assumption at initiation").

    build/bin/peritherm run inputs/dynamic/fig5c_initiation.yaml -o out/dyn_verlet
    build/bin/peritherm run inputs/dynamic/fig5c_initiation.yaml -o out/dyn_qs \
        --set 'solver={type: linear_pcg, preconditioner: amg}'
    /usr/bin/python3 docs/scripts/dynamic_initiation.py out/dyn_qs out/dyn_verlet

Prints the crack tip of both runs against the front, the dynamic run's tip speed (tip advance
per load step over the load step's simulated duration, and over windows of several load
steps), relative to the Rayleigh speed of the model, and the path distance (compare_results).
"""
import math
import os
import subprocess
import sys

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CMP = os.path.join(os.environ.get("PERITHERM_BUILD", os.path.join(ROOT, "build")), "bin", "compare_results")
NAME = "fig5c_initiation"


def summary(d):
    out = {}
    for line in open(os.path.join(d, NAME + ".summary.yaml")):
        k, _, v = line.partition(":")
        out[k.strip()] = v.strip().strip('"')
    return out


def tips(d):
    g = h5py.File(os.path.join(d, NAME + ".h5"), "r")["crack/tip_history"]
    return g["step"][...], g["front"][...], g["tip_x"][...], g["tip_y"][...]


def main():
    qs, dyn = sys.argv[1], sys.argv[2]
    sd = summary(dyn)
    dt = float(sd["solver.time_step_seconds"]) * float(sd["solver.time_steps_per_load_step"])
    E, rho, nu = 72e9, 2440.0, 1.0 / 3.0  # Table 1; bond-based 2D: nu = 1/3
    cs = math.sqrt(E / (2 * (1 + nu)) / rho)
    # Rayleigh speed, plane stress: root of (2 - x)^2 = 4 sqrt(1 - x k) sqrt(1 - x), x = (cR/cs)^2
    k = (1 - nu) / 2  # (cs/cd)^2 with cd^2 = E / (rho (1 - nu^2))
    lo, hi = 0.5, 0.99
    f = lambda x: (2 - x) ** 2 - 4 * math.sqrt(1 - x * k) * math.sqrt(1 - x)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
    cR = cs * math.sqrt(lo)
    s, fr, tq, yq = tips(qs)
    s2, fr2, td, yd = tips(dyn)
    print("load step: %.3e s simulated (front speed %.2f m/s); c_s %.0f m/s, c_R %.0f m/s" % (dt, (fr[1] - fr[0]) / dt, cs, cR))
    print("step  front(mm)  tip_qs x,y (mm)   tip_dyn x,y (mm)")
    for i in range(0, len(s), 5):
        print("%4d  %7.3f   %6.3f %6.3f     %6.3f %6.3f" % (s[i], fr[i] * 1e3, tq[i] * 1e3, yq[i] * 1e3, td[i] * 1e3, yd[i] * 1e3))
    adv = np.diff(td)
    v1 = adv / dt
    i = int(np.argmax(v1))
    print("dynamic: largest tip advance in one load step %.3f mm at step %d: %.1f m/s = %.4f c_R" % (adv[i] * 1e3, s2[i + 1], v1[i], v1[i] / cR))
    for w in (5, 20):
        vw = (td[w:] - td[:-w]) / (w * dt)
        j = int(np.argmax(vw))
        print("  over %d load steps: max %.2f m/s = %.5f c_R (steps %d-%d)" % (w, vw[j], vw[j] / cR, s2[j], s2[j + w]))
    first_q = next((s[i] for i in range(1, len(s)) if tq[i] > tq[0] + 1e-9), None)
    first_d = next((s2[i] for i in range(1, len(s2)) if td[i] > td[0] + 1e-9), None)
    print("initiation (tip leaves the notch): quasi-static step %s, dynamic step %s" % (first_q, first_d))
    print("final tip: qs (%.3f, %.3f) mm, dyn (%.3f, %.3f) mm" % (tq[-1] * 1e3, yq[-1] * 1e3, td[-1] * 1e3, yd[-1] * 1e3))
    if os.path.exists(CMP):
        ks = [sorted(h5py.File(os.path.join(d, NAME + ".h5"), "r")["steps"].keys()) for d in (qs, dyn)]
        steps = ",".join(str(int(k)) for k in ks[0] if k in ks[1])
        out = subprocess.run([CMP, os.path.join(qs, NAME + ".h5"), os.path.join(dyn, NAME + ".h5"), "--ref-steps", steps,
                              "--steps", steps], capture_output=True, text=True).stdout
        print("compare_results (reference = quasi-static):", out.strip())


if __name__ == "__main__":
    main()
