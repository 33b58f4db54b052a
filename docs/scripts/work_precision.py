#!/usr/bin/python3
"""Work-precision study on the CPU (docs/performance.md, "Work-precision (CPU)").

    /usr/bin/python3 docs/scripts/work_precision.py run   [--only NAME,...]   # runs into out/wp/
    /usr/bin/python3 docs/scripts/work_precision.py table                     # compares, writes out/wp/results.csv
    /usr/bin/python3 docs/scripts/work_precision.py plot                      # docs/img/work_precision_*.png

Every case is inputs/quick/quench_quick.yaml with --set overrides; the reference is
the same deck at eps_cg = eps_ls = 1e-7. Errors come from build-wp/bin/compare_results
(tests/bench/compare_results.cpp) and the summary YAML; cost from the summary
(solver.force_evaluations, run.wall_seconds).
Needs only the standard library (matplotlib for `plot`).
"""
import csv
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.environ.get("PERITHERM_BUILD", os.path.join(ROOT, "build-wp"))
EXE = os.path.join(BUILD, "bin", "peritherm")
CMP = os.path.join(BUILD, "bin", "compare_results")
DECK = os.path.join(ROOT, "inputs", "quick", "quench_quick.yaml")
OUT = os.environ.get("WP_OUT", os.path.join(ROOT, "out", "wp"))
# a second timing pass (same cases, run again later: WP_OUT=out/wp_t2 ... run) gives the
# "s (2nd)" column; seconds on the shared machine vary with the other jobs' load
OUT2 = os.path.join(ROOT, "out", "wp_t2")

# name, knob (curve), knob value (label), overrides, step scale (run step = scale * reference step)
CASES = [
    ("ref", "reference", "eps 1e-7", ["solver.eps_cg=1e-7", "solver.eps_ls=1e-7"], 1.0),
    ("base", "default", "paper 5e-5/1e-5", [], 1.0),
    ("eps_2e-4", "eps", "2e-4/4e-5", ["solver.eps_cg=2e-4", "solver.eps_ls=4e-5"], 1.0),
    ("eps_1e-5", "eps", "1e-5/2e-6", ["solver.eps_cg=1e-5", "solver.eps_ls=2e-6"], 1.0),
    ("eps_1e-6", "eps", "1e-6/2e-7", ["solver.eps_cg=1e-6", "solver.eps_ls=2e-7"], 1.0),
    ("reuse", "reuse_first_eta", "true", ["solver.reuse_first_eta=true"], 1.0),
    ("reset_0", "n_reset", "0", ["solver.n_reset=0"], 1.0),
    ("reset_200", "n_reset", "200", ["solver.n_reset=200"], 1.0),
    ("warm_pt", "warm_start", "previous_plus_thermal", ["run.warm_start=previous_plus_thermal"], 1.0),
    ("resolve", "resolve", "true", ["run.resolve=true"], 1.0),
    ("inc_0.12", "increment", "0.12 mm", ["cold_front.increment=0.12e-3", "run.steps=30", "run.output_every=5"], 0.5),
    ("inc_0.03", "increment", "0.03 mm", ["cold_front.increment=0.03e-3", "run.steps=120", "run.output_every=20"], 2.0),
    ("all", "active_region", "all", ["active_region.mode=all"], 1.0),
    ("m2", "m", "2", ["domain.m=2"], 1.0),
    ("m4", "m", "4", ["domain.m=4"], 1.0),
    ("fast", "combined", "reuse+n_reset 0+warm pt", ["solver.reuse_first_eta=true", "solver.n_reset=0",
                                                    "run.warm_start=previous_plus_thermal"], 1.0),
    ("m6", "m", "6", ["domain.m=6"], 1.0),
    # the fast solver (linear_pcg) with its preconditioners (run with PERITHERM_BUILD=build: amg
    # is newer than the build-wp binaries of the rows above)
    ("pcg_ic", "solver", "linear_pcg ic", ["solver.type=linear_pcg", "solver.preconditioner=ic"], 1.0),
    ("pcg_amg", "solver", "linear_pcg amg", ["solver.type=linear_pcg", "solver.preconditioner=amg"], 1.0),
    ("pcg_amg_lag", "solver", "linear_pcg amg lag 20", ["solver.type=linear_pcg", "solver.preconditioner=amg",
                                                        "solver.amg_lag=20"], 1.0),
    # adaptive dynamic relaxation (solver_dynamic, issue 22), Eq. 13b as ncg
    ("adr", "solver", "adr", ["solver={type: adr}"], 1.0),
    ("adr_1e-5", "solver", "adr eps 1e-5", ["solver={type: adr, eps_cg: 1e-5}"], 1.0),
    # the reference again on one thread: its seconds are comparable with the rows above
    ("ref_t1", "reference", "eps 1e-7", ["solver.eps_cg=1e-7", "solver.eps_ls=1e-7"], 1.0),
]

# The study deck is quench_quick shortened: the front starts 0.5 mm left of the notch
# (the crack leaves the notch after about 10 steps instead of 76) and runs 60 steps
# (3.6 mm of front travel); fields every 10 steps; one OpenMP thread (on the shared
# 2-core machine two spinning threads cost more wall time than one). The full 400-step deck at the
# reference tolerance did not fit the shared 2-core machine (> 40 min).
# The quick deck runs linear_pcg; this is a study of ncg (Algorithm 1): solver={type: ncg} first
# (the linear_pcg rows set their type again after it).
SHORT = ["solver={type: ncg}", "cold_front.start=-0.5e-3", "run.steps=60", "run.output_every=10", "execution.threads=1"]
REF_STEPS = list(range(0, 61, 10))
EARLY = 30


def summary(name, out=None):
    p = os.path.join(out or OUT, name, "quench_quick.summary.yaml")
    d = {}
    if not os.path.exists(p):
        return None
    with open(p) as f:
        sect = ""
        for line in f:
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            ind = len(line) - len(line.lstrip())
            k, _, v = line.strip().partition(":")
            v = v.strip().strip('"')
            if ind == 0 and v == "":
                sect = k
                continue
            key = (sect + "." + k) if ind > 0 and sect else k
            d[key] = v
    return d


def run(only):
    os.makedirs(OUT, exist_ok=True)
    for name, _, _, sets, _ in CASES:
        if only and name not in only:
            continue
        if summary(name) is not None:
            print("skip", name, "(done)", flush=True)
            continue
        cmd = [EXE, "run", DECK, "-o", os.path.join(OUT, name)]
        for s in SHORT + sets:  # later --set wins
            cmd += ["--set", s]
        print(" ".join(cmd), flush=True)
        with open(os.path.join(OUT, name + ".log"), "w") as log:
            subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT)


def compare(name, scale, steps=None):
    ref = os.path.join(OUT, "ref", "quench_quick.h5")
    h5 = os.path.join(OUT, name, "quench_quick.h5")
    cmd = [CMP, ref, h5]
    rs = steps if steps is not None else REF_STEPS
    cmd += ["--ref-steps", ",".join(str(k) for k in rs), "--steps", ",".join(str(int(round(k * scale))) for k in rs)]
    out = subprocess.run(cmd, capture_output=True, text=True).stdout
    r = {}
    for tok in out.split():
        k, _, v = tok.partition("=")
        r[k] = v
    return r


def fnum(s, default=float("nan")):
    try:
        return float(s)
    except (TypeError, ValueError):
        return default


def table():
    ref = summary("ref")
    rows = []
    for name, knob, label, sets, scale in CASES:
        s = summary(name)
        if s is None:
            continue
        c = compare(name, scale)
        early = compare(name, scale, [EARLY])
        row = {
            "case": name, "knob": knob, "value": label, "status": s.get("run.status", "?"),
            "force_evals": s.get("solver.force_evaluations"), "ncg_iters": s.get("solver.ncg_iterations"),
            "seconds": s.get("run.wall_seconds"),
            "seconds2": (summary(name, OUT2) or {}).get("run.wall_seconds"),
            "disp_rel_mid": early.get("disp_rel"), "disp_rel_max": c.get("disp_rel"),
            "disp_rel_last": c.get("disp_rel_last"),
            "path_dist_mm": fnum(c.get("path_dist")) * 1e3, "path_dist_max_mm": fnum(c.get("path_dist_max")) * 1e3,
            "type": s.get("crack.type"), "wavelength_mm": fnum(s.get("crack.wavelength")) * 1e3,
            "amplitude_mm": fnum(s.get("crack.amplitude")) * 1e3, "tip_x_mm": fnum(s.get("crack.tip_x")) * 1e3,
            "branches": s.get("crack.branches"),
        }
        if ref:
            row["tip_err_mm"] = abs(fnum(s.get("crack.tip_x")) - fnum(ref.get("crack.tip_x"))) * 1e3
        rows.append(row)
    keys = list(rows[0].keys()) if rows else []
    with open(os.path.join(OUT, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys + ["tip_err_mm"], extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)

    def g(v, fmt):
        if v is None:
            return "-"
        try:
            return fmt % float(v)
        except (TypeError, ValueError):
            return str(v)

    print("| case | knob = value | F evals | s | s (2nd) | ||du||/||u|| step 30 | max over steps | path dist (mm) | "
          "max (mm) | type | wavelength (mm) | tip x (mm) | branches |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|")
    for r in rows:
        print("| %s | %s = %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            r["case"], r["knob"], r["value"], r["force_evals"], g(r["seconds"], "%.1f"), g(r["seconds2"], "%.1f"),
            g(r["disp_rel_mid"], "%.2e"), g(r["disp_rel_max"], "%.2e"), g(r["path_dist_mm"], "%.3f"),
            g(r["path_dist_max_mm"], "%.3f"), r["type"], g(r["wavelength_mm"], "%.2f"), g(r["tip_x_mm"], "%.2f"),
            r["branches"]))


def plot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = list(csv.DictReader(open(os.path.join(OUT, "results.csv"))))
    base = next((r for r in rows if r["case"] == "base"), None)
    curves = {}
    for r in rows:
        if r["knob"] == "reference":
            continue
        curves.setdefault(r["knob"], []).append(r)
    for metric, ylabel, fname, floor in [
        ("disp_rel_mid", "relative displacement error at step 30", "work_precision_disp.png", 1e-9),
        ("path_dist_mm", "mean crack-path distance to reference (mm)", "work_precision_path.png", 1e-3),
    ]:
        fig, axes = plt.subplots(1, 2, figsize=(12, 5))
        for ax, xkey, xlabel in [(axes[0], "force_evals", "force evaluations (whole run)"),
                                 (axes[1], "seconds", "wall seconds (1 thread, shared 2-core VM)")]:
            for knob, rs in sorted(curves.items()):
                pts = []
                if base is not None and knob not in ("default", "combined"):
                    pts.append((float(base[xkey]), max(fnum(base[metric], floor), floor), "paper"))
                for r in rs:
                    v = fnum(r[metric])
                    if v != v:  # nan (e.g. grid differs)
                        continue
                    pts.append((float(r[xkey]), max(v, floor), r["value"]))
                if not pts:
                    continue
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=knob)
                for p in pts:
                    ax.annotate(p[2], (p[0], p[1]), fontsize=6, xytext=(3, 3), textcoords="offset points")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel + " (floored at %g)" % floor)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle("work-precision, quench_quick (CPU); reference eps_cg = eps_ls = 1e-7")
        fig.tight_layout()
        os.makedirs(os.path.join(ROOT, "docs", "img"), exist_ok=True)
        fig.savefig(os.path.join(ROOT, "docs", "img", fname), dpi=110)
        print("wrote docs/img/" + fname)


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "table"
    only = []
    if "--only" in sys.argv:
        only = sys.argv[sys.argv.index("--only") + 1].split(",")
    {"run": lambda: run(only), "table": table, "plot": plot}[what]()
