#!/usr/bin/env python3
"""Tests of docs/scripts/paper_ensemble.py on synthetic summaries in a temporary folder.

usage: test_paper_ensemble.py jobs|csv|fit|ingest|plot|cpu_batch
cpu_batch runs docs/scripts/cpu_batch.sh with the peritherm of $PERITHERM_APP (SKIP without it).
Each group exits 0 (passed), 1 (failed) or 77 (SKIP: a module it needs is missing; CTest's
SKIP_RETURN_CODE, so it never shows as Passed).
"""
import importlib.util
import io
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
SCRIPT = os.path.join(REPO, "docs", "scripts", "paper_ensemble.py")
REFERENCE = os.path.join(REPO, "data", "fig6", "reference.resolved.yaml")
SKIP = 77

spec = importlib.util.spec_from_file_location("paper_ensemble", SCRIPT)
pe = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pe)


def need(*modules):
    for m in modules:
        try:
            __import__(m)
        except ImportError:
            print("SKIP: python module %s missing (%s)" % (m, sys.executable))
            sys.exit(SKIP)


def summary_text(v, w, cls="straight", status="completed", wavelength=".nan", tip_z=0.004, extra="", steps=1600,
                 wall=50.5):
    return ("# Peritherm run summary (SI units)\ncrack.type: \"%s\"\ncrack.wavelength: %s\ncrack.amplitude: .nan\n"
            "crack.tip_x: 0.02\ncrack.branches: 1\ncrack.tip_z: %r\ncrack.tip_z_equilibrium: %r\n"
            "crack.class: \"%s\"\ncrack.edge_cracks: 0\nrun.status: \"%s\"\nrun.steps: %d\n"
            "run.wall_seconds: %r\ncold_front.speed: %r\ncold_front.increment: 1.5e-05\n"
            "domain.width: %r\n%s" % (pe.FAMILY.get(cls, cls), wavelength, tip_z, tip_z, cls, status, steps,
                                      wall, v * 1e-3, w * 1e-3, extra))


def store(root, fig, v, w, **kw):
    d = os.path.join(root, "fig%d" % fig, pe.case_name(v, w))
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "summary.yaml"), "w") as fh:
        fh.write(summary_text(v, w, **kw))
    return d


def run(*args):
    p = subprocess.run([sys.executable, SCRIPT] + list(args), capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def job_labels(text):
    return [l.split()[0] for l in text.splitlines() if l.strip() and not l.startswith("#")]


def check(cond, what):
    if not cond:
        raise AssertionError(what)


# ---------------------------------------------------------------------------

def test_jobs(tmp):
    root = os.path.join(tmp, "data")
    os.makedirs(root)
    # empty store: the stated points first, in the stated order, then the coarse fill
    rc, out = run("--data", root, "jobs", "--figure", "6")
    check(rc == 0, "jobs failed: " + out)
    labels = job_labels(out)
    check(len(labels) == 85, "85 cases on an empty store, got %d" % len(labels))
    check(len(set(labels)) == 85, "no case twice")
    first = ["fig6_v0.05_w6", "fig6_v0.05_w10", "fig6_v0.05_w15", "fig6_v0.05_w18", "fig6_v0.05_w14",
             "fig6_v0.05_w13", "fig6_v0.2_w15", "fig6_v0.1_w11", "fig6_v0.1_w12", "fig6_v0.1_w10",
             "fig6_v0.1_w13", "fig6_v0.2_w10", "fig6_v0.2_w16", "fig6_v0.5_w16"]
    check(labels[:14] == first, "stated points first: %s" % labels[:14])
    check(labels[14:18] == ["fig6_v0.5_w6", "fig6_v0.5_w10", "fig6_v0.5_w14", "fig6_v0.5_w18"],
          "then the 4-mm fill, v = 0.5 first after 0.05: %s" % labels[14:18])
    check(labels[-1] == "fig6_v0.5_w4", "w = 4 mm last")
    # every width level before the next: all 4-mm-spaced widths come before any odd width
    lev = [int(re.search(r"_w(\d+)", l).group(1)) for l in labels[14:]]
    odd_first = min(i for i, w in enumerate(lev) if w % 2 == 1)
    check(all(w % 2 == 0 for w in lev[:odd_first]), "even widths before odd ones")
    # the line itself: deck, coordinates, the device jobs' solver options
    line = [l for l in out.splitlines() if l.startswith("fig6_v0.2_w15 ")][0]
    check(line == "fig6_v0.2_w15 inputs/paper/fig6_phase_diagram.yaml --set cold_front.speed=0.2mm/s "
          "--set domain.width=15mm --set solver.type=linear_pcg --set solver.preconditioner=block_jacobi "
          "--set run.output_every=0 --set output.fields=[damage,temperature]", "job line: " + line)
    # the cost estimate: 10 s + 113.0 s for the 405,000-node case (session 7, mode all)
    check(pe.nodes(15) == 405000 and pe.nodes(10) == 270000, "node counts")
    check(abs(pe.estimate_seconds(15) - 123.0) < 1e-9, "estimate(15 mm) = 10 s + 113.0 s")
    check("est 123 s" in out.split("fig6_v0.2_w15")[0].splitlines()[-1], "estimate printed per case")
    # --preconditioner gmg: the GPU multigrid's job line (V-cycle, gmg_lag 10) and its rate (65.3 s at 405k)
    rc, out_g = run("--data", root, "jobs", "--figure", "6", "--preconditioner", "gmg")
    check(rc == 0, out_g)
    line_g = [l for l in out_g.splitlines() if l.startswith("fig6_v0.2_w15 ")][0]
    check(line_g == "fig6_v0.2_w15 inputs/paper/fig6_phase_diagram.yaml --set cold_front.speed=0.2mm/s "
          "--set domain.width=15mm --set solver.type=linear_pcg --set solver.preconditioner=gmg "
          "--set solver.gmg_cycle=1 --set solver.gmg_lag=10 --set run.output_every=0 "
          "--set output.fields=[damage,temperature]", "gmg job line: " + line_g)
    check(abs(pe.estimate_seconds(15, preconditioner="gmg") - 65.3) < 1e-9, "gmg estimate(15 mm) = 65.3 s")
    check("est 65 s" in out_g.split("fig6_v0.2_w15")[0].splitlines()[-1], "gmg estimate printed per case")
    check("--preconditioner gmg" in out_g.splitlines()[0] and "--allow-preconditioner" in out_g, out_g[:600])
    check(job_labels(out_g) == labels, "the same cases in the same order whatever the preconditioner")
    # done cases are skipped, wherever they are stored (one deck family); not completed ones are retried
    store(root, 6, 0.05, 6, cls="no_growth")
    store(root, 8, 0.1, 11)                               # a Fig. 8 run is the Fig. 6 point (0.1, 11)
    store(root, 6, 0.05, 10, status="interrupted", steps=800, wall=300.0)  # slower than its estimate
    store(root, 6, 0.05, 18, status="failed: solver diverged")
    rc, out = run("--data", root, "jobs", "--figure", "6")
    labels = job_labels(out)
    check(len(labels) == 83, "83 left, got %d" % len(labels))
    check("fig6_v0.05_w6" not in labels and "fig6_v0.1_w11" not in labels, "done cases skipped")
    check(labels[:3] == ["fig6_v0.05_w10", "fig6_v0.05_w15", "fig6_v0.05_w18"], "retries keep their place")
    check("retry: stored fig6/v0.05_w10 as interrupted" in out, "retry noted")
    # a retry's estimate: at least its stored run's wall scaled to 1600 steps (300 s x 1600 / 800)
    check(re.search(r"est 600 s;.*retry: stored fig6/v0\.05_w10", out), "retry estimate from the stored run: " +
          [l for l in out.splitlines() if "fig6/v0.05_w10" in l][0])
    # a stored run that shared the card with three others (origin.txt's batch_jobs: 4, written by ingest
    # from the batch's table.txt): its wall counts a quarter (800 s / 4 x 1600 / 800 = 400 s)
    d = store(root, 6, 0.05, 15, status="interrupted", steps=800, wall=800.0)
    with open(os.path.join(d, "origin.txt"), "w") as fh:
        fh.write("batch: b\nbatch_jobs: 4\n")
    rc, out = run("--data", root, "jobs", "--figure", "6")
    check(re.search(r"est 400 s;.*retry: stored fig6/v0\.05_w15", out), "retry estimate of a 4-at-once run: " +
          [l for l in out.splitlines() if "fig6/v0.05_w15" in l][0])
    shutil.rmtree(d)
    # a neighbour (same speed, w within 2 mm) that branched: x3 (session 16: 185-190 s against 52-58 s)
    d = store(root, 6, 0.3, 16, cls="branched")
    rc, out = run("--data", root, "jobs", "--figure", "6")
    note = lambda lab: out.split("\n" + lab + " ")[0].splitlines()[-1]
    base18 = pe.estimate_seconds(18)
    check("est %.0f s" % (3 * base18) in note("fig6_v0.3_w18") and "x3: neighbour w 16 branched" in note("fig6_v0.3_w18"),
          "w 18 next to a branched w 16: " + note("fig6_v0.3_w18"))
    check("x3: neighbour w 16 branched" in note("fig6_v0.3_w14"), "w 14 too: " + note("fig6_v0.3_w14"))
    check("neighbour" not in note("fig6_v0.3_w10") and "neighbour" not in note("fig6_v0.4_w16"),
          "not 6 mm away, nor at another speed")
    shutil.rmtree(d)
    # --max and --budget-seconds
    rc, out = run("--data", root, "jobs", "--figure", "6", "--max", "3")
    check(job_labels(out) == ["fig6_v0.05_w10", "fig6_v0.05_w15", "fig6_v0.05_w18"], "--max 3")
    rc, out = run("--data", root, "jobs", "--figure", "6", "--budget-seconds", "800")
    labels = job_labels(out)
    total = sum(float(x) for x in re.findall(r"(?m)^#.*\best (\d+) s", out))  # the printed estimates
    check(total <= 800 - 15 and labels, "budget 800 s: %.1f s of estimates" % total)
    check(labels[:2] == ["fig6_v0.05_w10", "fig6_v0.05_w15"], "budget keeps the order: %s" % labels)
    # Fig. 8 jobs: the lead's label form, the Fig. 8 deck
    rc, out = run("--data", root, "jobs", "--figure", "8")
    check(job_labels(out) == ["fig8_w12", "fig8_w10", "fig8_w13"], "fig 8 jobs: %s" % job_labels(out))
    check("inputs/paper/fig8_tip_location.yaml --set domain.width=12mm --set solver.type=linear_pcg" in out, "fig8 line")
    # --pending: the points queued in another job file (the family's decks, their defaults, --set)
    pend = os.path.join(tmp, "queued.txt")
    with open(pend, "w") as fh:
        fh.write("# fig6_v0.05_w10 inputs/paper/fig6_phase_diagram.yaml --set domain.width=10mm\n"
                 "fig8_w12 inputs/paper/fig8_tip_location.yaml --set domain.width=12mm --set solver.type=linear_pcg\n"
                 "fig13_d0.2 inputs/paper/fig13_delta0.2.yaml --set solver.type=linear_pcg\n"
                 "fig13_d0.3 inputs/paper/fig13_delta0.3.yaml\n")
    rc, out = run("--data", root, "jobs", "--figure", "6", "--pending", pend)
    labels = job_labels(out)
    check("fig6_v0.1_w12" not in labels and "fig6_v0.05_w15" not in labels, "queued points left out")
    check("fig6_v0.05_w10" in labels and len(labels) == 81, "a comment queues nothing; 81 left: %d" % len(labels))
    check("# 2 cases left out as queued in" in out, "queued count")
    # -o writes the file
    jf = os.path.join(tmp, "next.txt")
    rc, out = run("--data", root, "jobs", "--figure", "7", "-o", jf)
    check(rc == 0 and os.path.isfile(jf) and job_labels(open(jf).read())[0] == "fig7_v0.2_w15", "fig 7 -o")


def test_csv(tmp):
    root = os.path.join(tmp, "data")
    store(root, 6, 0.05, 15, cls="stable_oscillation", wavelength="0.0052")
    store(root, 8, 0.1, 13)
    store(root, 6, 0.2, 9, status="failed: solver diverged")
    store(root, 6, 0.3, 15.5)                     # off the grid: appended
    rc, out = run("--data", root, "csv")
    check(rc == 0, out)
    # the columns of `peritherm sweep`'s table, read from its source, then two of provenance
    # (the cases come from CPU and GPU runs with different preconditioners)
    src = open(os.path.join(REPO, "framework", "app", "sweep.cpp")).read()
    m = re.search(r'f << "(crack\.type,[^"]*)"\s*"([^"]*)\\n"', src)
    check(m, "sweep.cpp's header literal not found")
    sweep_cols = ["cold_front.speed", "domain.width"] + (m.group(1) + m.group(2)).split(",") + [
        "solver.preconditioner", "execution.device"]
    import csv
    rows = list(csv.reader(open(os.path.join(root, "fig6", "sweep.csv"))))
    check(rows[0] == sweep_cols, "columns %s != sweep's + provenance %s" % (rows[0], sweep_cols))
    check(len(rows) == 1 + 85 + 1, "85 grid rows + 1 off the grid, got %d" % (len(rows) - 1))
    byk = {(r[0], r[1]): dict(zip(rows[0], r)) for r in rows[1:]}
    r = byk[("0.05 mm/s", "15 mm")]
    check(r["run.status"] == "completed" and r["crack.class"] == "stable_oscillation"
          and r["crack.wavelength"] == "0.0052" and r["case"] == "fig6/v0.05_w15", "completed row: %s" % r)
    r = byk[("0.1 mm/s", "13 mm")]
    check(r["case"] == "fig8/v0.1_w13" and r["run.status"] == "completed", "pooled fig8 row")
    r = byk[("0.2 mm/s", "9 mm")]
    check(r["run.status"] == "failed" and r["run.error"] == "solver diverged", "failed row: %s" % r)
    check(byk[("0.4 mm/s", "12 mm")]["run.status"] == "not_run", "not_run row")
    check(byk[("0.3 mm/s", "15.5 mm")]["run.status"] == "completed", "off-grid row")
    rows8 = list(csv.reader(open(os.path.join(root, "fig8", "sweep.csv"))))
    check([r[1] for r in rows8[1:]] == ["10 mm", "11 mm", "12 mm", "13 mm"], "fig 8 table")


def test_fit(tmp):
    a, b = pe.linear_fit([13, 14, 15, 16, 17], [0.35 * w + 0.4 for w in (13, 14, 15, 16, 17)])
    check(abs(a - 0.35) < 1e-12 and abs(b - 0.4) < 1e-12, "exact line: %r %r" % (a, b))
    for bad in (([1.0], [2.0]), ([2.0, 2.0], [1.0, 3.0])):
        try:
            pe.linear_fit(*bad)
            raise AssertionError("a line through %s" % (bad,))
        except ValueError:
            pass
    root = os.path.join(tmp, "data")
    for w in (13, 14, 15, 16, 17):
        store(root, 7, 0.2, w, cls="stable_oscillation", wavelength=repr(1e-3 * (0.35 * w + 0.4)))
        store(root, 6, 0.3, w, cls="dying_oscillation" if w < 15 else "hybrid", wavelength=repr(1e-3 * (0.5 * w - 1.0)))
    store(root, 6, 0.1, 15, cls="branched", wavelength="0.009")       # not oscillating: left out
    store(root, 6, 0.1, 16, cls="straight", wavelength=".nan")
    store(root, 6, 0.1, 17, cls="stable_oscillation", wavelength="0.006", status="interrupted")  # not completed
    pool = pe.load_pool(root)
    fits = pe.fig7_fits(pool)
    check(set(fits) == {0.2, 0.3}, "fits for 0.2 and 0.3 only: %s" % sorted(fits))
    check(abs(fits[0.2][0] - 0.35) < 1e-9 and abs(fits[0.2][1] - 0.4) < 1e-9, "fit 0.2: %r" % (fits[0.2],))
    check(abs(fits[0.3][0] - 0.5) < 1e-9 and abs(fits[0.3][1] + 1.0) < 1e-9, "fit 0.3: %r" % (fits[0.3],))
    check(0.1 not in pe.fig7_points(pool), "branched/straight/interrupted cases are not Fig. 7 points")
    buf = io.StringIO()
    old, sys.stdout = sys.stdout, buf
    try:
        pe.print_table(pool, 7)
    finally:
        sys.stdout = old
    out = buf.getvalue()
    check("lambda(v 0.2, w 15): measured 5.65 mm, fit 5.65 mm; paper 5.7 mm" in out, "lambda line: " + out)
    check("fit v = 0.2 mm/s: lambda = 0.3500 w + 0.400 mm (5 points)" in out, "fit line: " + out)


def batch(tmp, name, cases):
    """A device_batch.sh tarball: cases = [(label, summary text or None, resolved text, rc)]."""
    d = os.path.join(tmp, "batch_" + name)
    os.makedirs(d)
    for label, summ, resolved, rc in cases:
        with open(os.path.join(d, label + ".log"), "w") as fh:
            fh.write("".join("line %d\n" % i for i in range(100)))
        with open(os.path.join(d, label + ".rc"), "w") as fh:
            fh.write("%s\n" % rc)
        if summ is not None:
            with open(os.path.join(d, label + ".summary.yaml"), "w") as fh:
                fh.write(summ)
            with open(os.path.join(d, label + ".resolved.yaml"), "w") as fh:
                fh.write(resolved)
            with open(os.path.join(d, label + ".wall"), "w") as fh:
                fh.write("51.0\n")
    with open(os.path.join(d, "table.txt"), "w") as fh:
        fh.write("batch %s  JOBS=2  wall 51s  card\n" % name)
    tgz = os.path.join(tmp, name + ".tgz")
    with tarfile.open(tgz, "w:gz") as t:
        t.add(d, arcname=".")
    return tgz


def deck(v, w, alpha=None, amg=False):
    text = open(REFERENCE).read()
    if amg:  # the CPU jobs' preconditioner (cpu_batch.sh), a preconditioner-only difference
        text = text.replace("preconditioner: block_jacobi", "preconditioner: amg").replace("amg_lag: 0", "amg_lag: 20")
    text = re.sub(r"(?m)^  width: .*$", "  width: %r" % (w * 1e-3), text, count=1)
    text = re.sub(r"(?m)^  speed: .*$", "  speed: %r" % (v * 1e-3), text, count=1)
    text = text.replace("backend: cpu", "backend: cuda").replace("  output_every: 0", "  output_every: 50")
    if alpha:
        text = text.replace("thermal_expansion: 9e-06", "thermal_expansion: %r" % alpha)
    return text


def test_ingest(tmp):
    root = os.path.join(tmp, "data")
    os.makedirs(os.path.join(root, "fig6"))
    shutil.copy(REFERENCE, os.path.join(root, "fig6", "reference.resolved.yaml"))
    t1 = batch(tmp, "b1", [
        ("fig6_v0.05_w10", summary_text(0.05, 10), deck(0.05, 10), 0),
        ("fig6_v0.05_w6", summary_text(0.05, 6, status="interrupted"), deck(0.05, 6), 124),
        ("fig6_v0.05_w18", summary_text(0.05, 18), deck(0.05, 18, alpha=8e-6), 0),     # another alpha_T
        ("fig6_v0.2_w15", summary_text(0.1, 15), deck(0.1, 15), 0),                    # label says 0.2
        ("fig8_w11", summary_text(0.1, 11), deck(0.1, 11), 0),
        ("fig6_v0.3_w9", None, None, "skip"),
        ("fig13_d0.2", summary_text(0.05, 15), deck(0.05, 15), 0),
    ])
    rc, out = run("--data", root, "ingest", t1, "--as", "fig13_d0.2=6")
    check(rc == 1, "refusals give exit 1: %d\n%s" % (rc, out))
    check("fig6_v0.05_w10 -> fig6/v0.05_w10: completed" in out, out)
    check(re.search(r"fig6_v0.05_w6 -> fig6/v0.05_w6: interrupted.*WARNING: not completed", out), out)
    check(re.search(r"fig6_v0.05_w18: REFUSED: .*material.thermal_expansion", out), out)
    check(re.search(r"fig6_v0.2_w15: REFUSED: the label says", out), out)
    check("fig8_w11 -> fig8/v0.1_w11: completed" in out, out)
    check("fig6_v0.3_w9: skipped by the batch" in out, out)
    check("fig13_d0.2 -> fig6/v0.05_w15: completed" in out, out)
    stored = sorted(os.path.relpath(os.path.join(dp, f), root) for dp, _, fs in os.walk(root) for f in fs)
    for c in ("fig6/v0.05_w10", "fig6/v0.05_w6", "fig8/v0.1_w11", "fig6/v0.05_w15"):
        for f in ("summary.yaml", "resolved.yaml", "log_tail.txt", "origin.txt"):
            check("%s/%s" % (c, f) in stored, "%s/%s stored: %s" % (c, f, stored))
    check(not any(s.endswith(".h5") for s in stored), "no HDF5")
    check(not os.path.exists(os.path.join(root, "fig6", "v0.05_w18")), "a refused case leaves nothing")
    check(not os.path.exists(os.path.join(root, "fig6", "v0.3_w9")), "a skipped case is not recorded")
    check(len(open(os.path.join(root, "fig6", "v0.05_w10", "log_tail.txt")).readlines()) == 30, "30-line log tail")
    origin = open(os.path.join(root, "fig6", "v0.05_w10", "origin.txt")).read()
    check("label: fig6_v0.05_w10" in origin and "deck_check: same as" in origin, origin)
    check("\nbatch_jobs: 2\n" in origin, "batch_jobs from the batch's table.txt: " + origin)
    import csv
    rows = {(r["cold_front.speed"], r["domain.width"]): r
            for r in csv.DictReader(open(os.path.join(root, "fig6", "sweep.csv")))}
    check(rows[("0.05 mm/s", "6 mm")]["run.status"] == "interrupted", "interrupted row")
    check(rows[("0.05 mm/s", "10 mm")]["run.status"] == "completed", "completed row")
    # a second ingest: identical -> no-op; a differing completed run -> refused, kept; --replace replaces
    t2 = batch(tmp, "b2", [
        ("fig6_v0.05_w10", summary_text(0.05, 10), deck(0.05, 10), 0),
        ("fig6_v0.05_w6", summary_text(0.05, 6, cls="no_growth"), deck(0.05, 6), 0),
        ("fig6_v0.1_w11", summary_text(0.1, 11, cls="irregular"), deck(0.1, 11), 0),
    ])
    before = open(os.path.join(root, "fig8", "v0.1_w11", "summary.yaml")).read()
    rc, out = run("--data", root, "ingest", t2)
    check("fig6_v0.05_w10: already stored as fig6/v0.05_w10 (identical summary)" in out, out)
    check("fig6_v0.05_w6 -> fig6/v0.05_w6: completed, class no_growth (replaces fig6/v0.05_w6 (interrupted))" in out, out)
    check(re.search(r"fig6_v0.1_w11: REFUSED: \(v 0.1, w 11\) is stored as fig8/v0.1_w11, completed", out), out)
    check(open(os.path.join(root, "fig8", "v0.1_w11", "summary.yaml")).read() == before, "never overwritten silently")
    check(rc == 1, "exit 1 after a refusal")
    # a run that did not complete never replaces a completed one, even with --replace
    t3 = batch(tmp, "b3", [("fig6_v0.05_w10", summary_text(0.05, 10, status="interrupted"), deck(0.05, 10), 124)])
    rc, out = run("--data", root, "ingest", "--replace", t3)
    check("REFUSED: a run with status interrupted never replaces the completed fig6/v0.05_w10" in out, out)
    rc, out = run("--data", root, "ingest", "--replace", t2)
    check("fig6_v0.1_w11 -> fig6/v0.1_w11: completed, class irregular (replaces fig8/v0.1_w11 (completed))" in out, out)
    check(not os.path.exists(os.path.join(root, "fig8", "v0.1_w11")), "replaced case moved")
    check(rc == 0, "no refusal: exit 0\n" + out)
    # a preconditioner-only difference: refused without --allow-preconditioner, stored and
    # recorded with it; a physics difference stays refused with it
    t4 = batch(tmp, "b4", [("fig6_v0.5_w6", summary_text(0.5, 6, cls="no_growth",
                                                         extra='solver.preconditioner: "amg"\n'), deck(0.5, 6, amg=True), 0),
                           ("fig6_v0.5_w7", summary_text(0.5, 7), deck(0.5, 7, alpha=8e-6, amg=True), 0)])
    rc, out = run("--data", root, "ingest", t4)
    check(rc == 1 and re.search(r"fig6_v0.5_w6: REFUSED: .*solver.preconditioner: 'amg' \(reference 'block_jacobi'\)", out), out)
    rc, out = run("--data", root, "ingest", "--allow-preconditioner", t4)
    check(re.search(r"fig6_v0.5_w6 -> fig6/v0.5_w6: completed, class no_growth \(new\); preconditioner differs "
                    r"from the reference \(allowed\): .*solver.amg_lag: 20 \(reference 0\)", out), out)
    check(rc == 1 and re.search(r"fig6_v0.5_w7: REFUSED: .*material.thermal_expansion", out)
          and "preconditioner" not in out.split("fig6_v0.5_w7: REFUSED:")[1].split("\n")[0], out)
    origin = open(os.path.join(root, "fig6", "v0.5_w6", "origin.txt")).read()
    check("but the preconditioner" in origin and "deck_preconditioner: solver.amg_lag: 20" in origin, origin)
    rows = {(r["cold_front.speed"], r["domain.width"]): r
            for r in csv.DictReader(open(os.path.join(root, "fig6", "sweep.csv")))}
    check(rows[("0.5 mm/s", "6 mm")]["solver.preconditioner"] == "amg", str(rows[("0.5 mm/s", "6 mm")]))
    # check: every stored deck against the reference; a changed reference flags them
    rc, out = run("--data", root, "check")
    check(rc == 0 and "fig6/v0.05_w10: same deck" in out, out)
    ref2 = os.path.join(tmp, "ref2.yaml")
    with open(ref2, "w") as fh:
        fh.write(open(REFERENCE).read().replace("inactive_beyond: 0.01", "inactive_beyond: 0.02"))
    rc, out = run("--data", root, "--reference", ref2, "check")
    check(rc == 1 and "fig6/v0.05_w10: DIFFERS: active_region.inactive_beyond: 0.01 (reference 0.02)" in out, out)


def test_plot(tmp):
    root = os.path.join(tmp, "data")
    figs = os.path.join(tmp, "figs")
    store(root, 6, 0.05, 6, cls="no_growth")
    store(root, 6, 0.05, 10, cls="straight")
    store(root, 6, 0.05, 15, cls="stable_oscillation", wavelength="0.0055")
    store(root, 6, 0.05, 16, cls="stable_oscillation", wavelength="0.0058")
    store(root, 6, 0.05, 18, cls="branched")
    store(root, 6, 0.3, 12, cls="irregular")
    store(root, 6, 0.4, 12, status="failed: x")
    for w, z in ((10, None), (11, 0.004), (12, 0.0045), (13, 0.0052)):
        d = store(root, 8, 0.1, w, cls="no_growth" if z is None else "straight", tip_z=z if z else float("nan"))
        with open(os.path.join(d, "resolved.yaml"), "w") as fh:
            fh.write(deck(0.1, w))
    for f, name in ((6, "fig6_phase_diagram.png"), (7, "fig7_wavelength.png"), (8, "fig8_tip_location.png")):
        rc, out = run("--data", root, "plot", "--figure", str(f), "--figures", figs)
        check(rc == 0, "plot %d: %s" % (f, out))
        png = os.path.join(figs, name)
        check(os.path.isfile(png) and open(png, "rb").read(8) == b"\x89PNG\r\n\x1a\n" and os.path.getsize(png) > 10000,
              "%s written" % png)
        if f == 6:
            check("| 0.05 | 15 | stable_oscillation | oscillating | completed |" in out, out)
            check("| 0.2 | 15 | - | oscillating | not_run |" in out, out)
        if f == 7:
            check("fit v = 0.05 mm/s: lambda = 0.3000 w + 1.000 mm (2 points)" in out, out)
        if f == 8:
            # z from the summary and from the deck (tip_x 20 mm - (-4.5 + 1600 x 0.015) = 0.5 mm)
            check("| 12 | straight | 4.50 | 4.50 | 0.50 |" in out, out)
            check("| 10 | no_growth | nan |" in out, out)


def test_cpu_batch(tmp):
    """docs/scripts/cpu_batch.sh: a list of two short runs of the quick deck; SIGTERM to the
    batch during the first case stops that case with a checkpoint (exit 3) and ends the list
    before the second; a second call resumes the first (--resume) and runs the second; a third
    skips both. The resumed case ends with the uninterrupted run's crack and bonds (the restart
    contract of docs/output.md), and the collect folder is what `ingest` reads."""
    import signal
    import time
    app = os.environ.get("PERITHERM_APP", "")
    if not (app and os.access(app, os.X_OK)):
        print("SKIP: PERITHERM_APP not set to a peritherm executable")
        sys.exit(SKIP)
    batch = os.path.join(REPO, "docs", "scripts", "cpu_batch.sh")
    opts = ("--set run.steps=150 --set run.output_every=0 --set run.checkpoint_every=5 "
            "--set run.checkpoint_minutes=0 --set output.fields=[damage]")
    jobs = os.path.join(tmp, "jobs.txt")
    with open(jobs, "w") as fh:
        fh.write("# two cases\nqa inputs/quick/quench_quick.yaml %s\n\nqb inputs/quick/quench_quick.yaml %s "
                 "--set run.steps=20  # a comment\n" % (opts, opts))
    d = os.path.join(tmp, "batch")
    env = dict(os.environ, APP=app, THREADS="1")

    def call(kill_after_checkpoint=False):
        p = subprocess.Popen(["bash", batch, jobs, d], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             universal_newlines=True)
        if kill_after_checkpoint:
            ck = os.path.join(d, "runs", "qa", "quench_quick.checkpoint.h5")
            t0 = time.time()
            while not os.path.isfile(ck) and time.time() - t0 < 120 and p.poll() is None:
                time.sleep(0.05)
            check(p.poll() is None, "the first case ended before its first checkpoint")
            p.send_signal(signal.SIGTERM)
        out, _ = p.communicate(timeout=600)
        return p.returncode, out

    def summary(label):
        return pe.read_summary(os.path.join(d, "collect", label + ".summary.yaml"))

    rc, out = call(kill_after_checkpoint=True)
    check(rc == 0, out)
    check(open(os.path.join(d, "collect", "qa.rc")).read().strip() == "3", "interrupted case: exit 3\n" + out)
    check(summary("qa").get("run.status") == "interrupted", str(summary("qa")))
    check(not os.path.exists(os.path.join(d, "collect", "qb.log")), "the list ended after the interrupt\n" + out)
    rc, out = call()
    check(rc == 0 and "qa: start --resume" in out and "qb: start" in out, out)
    for label in ("qa", "qb"):
        check(open(os.path.join(d, "collect", label + ".rc")).read().strip() == "0", out)
        check(summary(label).get("run.status") == "completed", str(summary(label)))
        check(os.path.isfile(os.path.join(d, "collect", label + ".resolved.yaml")), label)
    rc, out = call()
    check(rc == 0 and "qa: completed before, skipped" in out and "qb: completed before, skipped" in out, out)
    # the uninterrupted run of case qa
    ref = os.path.join(tmp, "ref")
    r = subprocess.run([app, "run", "inputs/quick/quench_quick.yaml"] + opts.split() +
                       ["--set", "execution.threads=1", "-o", ref], cwd=REPO, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, universal_newlines=True)
    check(r.returncode == 0, r.stdout)
    want = pe.read_summary(os.path.join(ref, "quench_quick.summary.yaml"))
    got = summary("qa")
    check(int(want.get("bonds.broken", "0")) > 0, "the reference breaks bonds (a crack to compare)")
    for k in ("bonds.broken", "crack.tip_x", "crack.class", "run.steps"):
        check(got.get(k) == want.get(k), "%s: resumed %r, uninterrupted %r" % (k, got.get(k), want.get(k)))


def test_device_batch(tmp):
    """tests/gpu/device_batch.sh on the CPU (BACKEND=cpu, APP = the built peritherm), JOBS=1: a
    case whose comment line gives an estimate that does not fit what is left of BATCH_BUDGET
    (est 500 s x 1 x 1.15 > 95 s) is skipped and named so; the cases after it run one after the
    other (the first ends before the second starts) and their summaries are in the tarball that
    `ingest` reads."""
    import tarfile
    app = os.environ.get("PERITHERM_APP", "")
    if not (app and os.access(app, os.X_OK)):
        print("SKIP: PERITHERM_APP not set to a peritherm executable")
        sys.exit(SKIP)
    batch = os.path.join(REPO, "tests", "gpu", "device_batch.sh")
    opts = "--set run.steps=3 --set run.output_every=0 --set output.fields=[damage]"
    jobs = os.path.join(tmp, "dbatch.txt")
    with open(jobs, "w") as fh:
        fh.write("# too long for the budget: est 500 s\nbig inputs/quick/quench_quick.yaml %s\n"
                 "# stated, est 5 s\nsmall inputs/quick/quench_quick.yaml %s\n"
                 "plain inputs/quick/quench_quick.yaml %s --set run.steps=2\n" % (opts, opts, opts))
    out_dir = os.path.join(tmp, "out")
    env = dict(os.environ, APP=app, BACKEND="cpu", JOBS="1", BATCH_BUDGET="110", OUT=out_dir,
               WORK_OUT=os.path.join(tmp, "work"), RUN_DIR=os.path.join(tmp, "runs"))
    r = subprocess.run(["bash", batch, jobs], cwd=REPO, env=env, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, universal_newlines=True, timeout=240)
    check(r.returncode == 0, r.stdout)
    check("big skipped (estimate 500 s x 1 x 1.15 >" in r.stdout, r.stdout)
    check("--- start big" not in r.stdout, r.stdout)
    # sequential: small ends before plain starts
    lines = r.stdout.splitlines()
    end_small = [k for k, l in enumerate(lines) if l.startswith("--- end small rc=0")]
    start_plain = [k for k, l in enumerate(lines) if l.startswith("--- start plain")]
    check(end_small and start_plain and end_small[0] < start_plain[0], r.stdout)
    with tarfile.open(os.path.join(out_dir, "dbatch.tgz")) as t:
        names = set(os.path.normpath(n) for n in t.getnames())
        rc_big = t.extractfile("./big.rc").read().decode().strip()
    check(rc_big == "skip", rc_big)
    for label in ("small", "plain"):
        check(label + ".summary.yaml" in names, sorted(names))


def test_device_batch_resume(tmp):
    """A case cut by its limit goes on in the next batch on the same machine: device_batch.sh
    runs each case in RUN_DIR/cases/LABEL.KEY, the next call with the same job line passes
    --resume and completes it (the summary says completed, run.steps 400); a third call does not
    run it again and still packs its summary; a changed job line (another KEY) starts afresh."""
    import tarfile
    app = os.environ.get("PERITHERM_APP", "")
    if not (app and os.access(app, os.X_OK)):
        print("SKIP: PERITHERM_APP not set to a peritherm executable")
        sys.exit(SKIP)
    batch = os.path.join(REPO, "tests", "gpu", "device_batch.sh")
    jobs = os.path.join(tmp, "rbatch.txt")
    with open(jobs, "w") as fh:
        # m = 4: about 19 s on one core of the 2-core VM, so that a 3 s limit cuts it with a wide margin
        fh.write("quick inputs/quick/quench_quick.yaml --set domain.m=4 --set run.output_every=0"
                 " --set output.fields=[damage]\n")

    def call(n, timeout_s):
        out_dir = os.path.join(tmp, "out%d" % n)
        env = dict(os.environ, APP=app, BACKEND="cpu", JOBS="1", BATCH_BUDGET="200", JOB_TIMEOUT=str(timeout_s),
                   OUT=out_dir, WORK_OUT=os.path.join(tmp, "work"), RUN_DIR=os.path.join(tmp, "runs"))
        r = subprocess.run(["bash", batch, jobs], cwd=REPO, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, universal_newlines=True, timeout=240)
        check(r.returncode == 0, r.stdout)
        with tarfile.open(os.path.join(out_dir, "rbatch.tgz")) as t:
            summ = t.extractfile("./quick.summary.yaml").read().decode()
            rc = t.extractfile("./quick.rc").read().decode().strip()
        return r.stdout, summ, rc

    # 1: cut after 3 s: interrupted, with a checkpoint
    out, summ, rc = call(1, 3)
    check(rc == "124", "cut by its limit: rc %s\n%s" % (rc, out))
    check('run.status: "interrupted"' in summ, summ)
    # 2: the same job line resumes it and completes it
    out, summ, rc = call(2, 150)
    check("quick: resuming from its checkpoint" in out, out)
    check(rc == "0", "resumed: rc %s\n%s" % (rc, out))
    check('run.status: "completed"' in summ and "run.steps: 400" in summ, summ)
    # 3: completed: not run again, its summary still packed
    out, summ, rc = call(3, 150)
    check("quick: completed in an earlier call on this machine" in out, out)
    check("--- start quick" not in out, out)
    check('run.status: "completed"' in summ, summ)
    # FRESH=1 (benchmarks): run again from step 0
    os.environ["FRESH"] = "1"
    try:
        out, summ, rc = call(5, 150)
    finally:
        del os.environ["FRESH"]
    check("--- start quick" in out and "resuming" not in out and "earlier call" not in out, out)
    check('run.status: "completed"' in summ and "run.steps: 400" in summ, summ)
    # another job line (another KEY): a fresh folder, no resume
    with open(jobs, "w") as fh:
        fh.write("quick inputs/quick/quench_quick.yaml --set domain.m=4 --set run.output_every=0"
                 " --set output.fields=[damage] --set run.steps=3\n")
    out, summ, rc = call(4, 150)
    check("resuming" not in out and "--- start quick" in out, out)
    check('run.status: "completed"' in summ and "run.steps: 3" in summ, summ)


def test_compare(tmp):
    # the rule pre-registered in docs/validation.md (session 26): at least 76 of the 84 classes as stored,
    # every other on a stored class boundary (a stored neighbour in w at the same speed of another class)
    root = os.path.join(tmp, "data")
    def stored_cls(w):
        return "no_growth" if w < 10 else "irregular"
    for v in pe.FIG6_SPEEDS:
        for w in pe.FIG6_WIDTHS:
            store(root, 6, v, w, cls=stored_cls(w))
    def sweep_csv(name, change=None, drop=()):
        path = os.path.join(tmp, name)
        with open(path, "w") as f:
            f.write("cold_front.speed,domain.width,crack.type,crack.wavelength,crack.amplitude,crack.tip_x,"
                    "crack.branches,run.wall_seconds,run.status,run.error,case,crack.class,crack.edge_cracks\n")
            for v in pe.FIG6_SPEEDS:
                for w in pe.FIG6_WIDTHS:
                    if (v, w) in drop:
                        continue
                    cls = (change or {}).get((v, w), stored_cls(w))
                    f.write("%s mm/s,%d mm,x,,,0.0205,1,12.5,completed,,c,%s,0\n" % (pe.fmt(v), w, cls))
        return path
    rc, out = run("--data", root, "compare", sweep_csv("same.csv"))
    check(rc == 0 and "same class: 84; different: 0" in out and "FIT for Fig. 6-scale scans: 84 of 84" in out, out)
    check("mean |d| 0.500 mm, largest 0.500 mm" in out, "tip x difference: " + out)   # 20.5 - 20.0 mm
    # w 9 and 10 sit on the stored boundary (no growth | irregular): 8 of them differ -> 76 of 84, fit
    chg = {(v, w): ("irregular" if w == 9 else "no_growth") for v in pe.FIG6_SPEEDS[:4] for w in (9, 10)}
    rc, out = run("--data", root, "compare", sweep_csv("edge.csv", chg))
    check("FIT for Fig. 6-scale scans: 76 of 84" in out and out.count("on a stored class boundary") == 8, out)
    chg[(0.5, 9)] = "irregular"   # a ninth: 75 of 84, not fit
    rc, out = run("--data", root, "compare", sweep_csv("nine.csv", chg))
    check("NOT FIT: 75 of 84" in out, out)
    # one point off a boundary (w 15: both neighbours irregular as stored) -> not fit
    rc, out = run("--data", root, "compare", sweep_csv("off.csv", {(0.2, 15): "stable_oscillation"}))
    check("NOT FIT: 83 of 84 same class (rule: 76), 1 differing off a stored boundary" in out
          and "v 0.2 w 15: stored irregular, new stable_oscillation (NOT on a stored boundary)" in out, out)
    # a sweep cut short: no verdict while the rule can still go either way
    rc, out = run("--data", root, "compare", sweep_csv("cut.csv", drop={(0.5, w) for w in range(5, 19)}))
    check("incomplete: 70 of 84 compared; at most 84 could agree (the rule needs 76) -- no verdict" in out, out)


GROUPS = {"device_batch": ((), test_device_batch), "device_batch_resume": ((), test_device_batch_resume), "jobs": ((), test_jobs), "csv": ((), test_csv), "fit": ((), test_fit), "compare": ((), test_compare),
          "ingest": (("yaml",), test_ingest), "plot": (("yaml", "numpy", "matplotlib"), test_plot),
          "cpu_batch": ((), test_cpu_batch)}


def main():
    if len(sys.argv) != 2 or sys.argv[1] not in GROUPS:
        print(__doc__)
        return 2
    mods, fn = GROUPS[sys.argv[1]]
    need(*mods)
    tmp = tempfile.mkdtemp(prefix="test_paper_ensemble.")
    try:
        fn(tmp)
    except AssertionError as e:
        print("FAILED: %s" % e)
        traceback.print_exc()
        return 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("passed: %s" % sys.argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
