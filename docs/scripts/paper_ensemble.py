#!/usr/bin/env python3
"""Figs. 6, 7, 8 of the paper run in pieces across device sessions, kept in data/, plotted.

usage:
  paper_ensemble.py jobs --figure 6|7|8 [--max N] [--budget-seconds S] [--pending JOBFILE] [-o JOBFILE]
  paper_ensemble.py ingest [--as LABEL=FIG ...] [--replace] [--allow-preconditioner] [--force-deck] TARBALL|DIR ...
  paper_ensemble.py csv                      (rebuild data/fig6|7|8/sweep.csv)
  paper_ensemble.py check                    (every stored case's deck against the reference)
  paper_ensemble.py plot --figure 6|7|8 [--figures DIR]
common options: --data DIR (default: data/ of the repository), --reference DECK.resolved.yaml

One deck family. The decks inputs/paper/fig6_phase_diagram.yaml, fig7_wavelength.yaml and
fig8_tip_location.yaml are the same deck except for cold_front.speed and domain.width (their
non-comment lines differ in nothing else), and fig13_delta0.2.yaml is Fig. 6's deck at v = 0.05
mm/s, w = 15 mm. So a case is a point (v, w): whichever figure's label it ran under, it is the
same run. `ingest` checks every case's resolved deck against data/fig6/reference.resolved.yaml
(the Fig. 6 deck resolved by `peritherm check` with the device jobs' solver options) in every
key that changes the physics or the solver (list IGNORED below), stores it under the figure of
its label (data/fig6/v0.05_w15/ ...), and `jobs`, `csv` and `plot` pool data/fig6, fig7, fig8.

Stored per case (folder v<V>_w<W>, V in mm/s, W in mm): summary.yaml (the run's own),
resolved.yaml (the resolved deck), log_tail.txt (the last 30 lines of the log), origin.txt
(tarball, label, exit code, batch wall time, ingest time, deck check). No HDF5.

Python 3 standard library for jobs, csv and the fits; PyYAML for ingest (resolved decks);
numpy and matplotlib for plot. Debian's /usr/bin/python3 has all of them.
"""
import argparse
import datetime
import io
import math
import os
import re
import shutil
import sys
import tarfile
import tempfile

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))

# ---------------------------------------------------------------------------
# The grids (paper Sect. 4.3-4.5)

SPEEDS = [0.05, 0.1, 0.2, 0.3, 0.4, 0.5]          # mm/s, Fig. 6 (six speeds)
WIDTHS = list(range(5, 19))                        # mm, 14 widths: 5..18
EXTRA_W4_SPEED = 0.5  # "84 + 1 = 85 (one extra for w = 4 mm)": the paper does not say at which
#                       speed; ours: the highest, where the experiments' w_c is smallest.
GRIDS = {
    6: [(v, float(w)) for v in SPEEDS for w in WIDTHS] + [(EXTRA_W4_SPEED, 4.0)],
    7: [(v, float(w)) for v in (0.1, 0.2, 0.3) for w in range(13, 18)],   # fig7_wavelength.yaml's sweep
    8: [(0.1, float(w)) for w in range(10, 14)],                          # Sect. 4.5: w = 10-13 mm
}
DECKS = {6: "inputs/paper/fig6_phase_diagram.yaml", 7: "inputs/paper/fig7_wavelength.yaml",
         8: "inputs/paper/fig8_tip_location.yaml"}

# What the paper's text states (family of the paper's four markers). (v, w): (family, where)
PAPER_POINTS = {
    (0.05, 6.0): ("none", "Sect. 4.3: no crack at w = 6 mm, v = 0.05 mm/s (Fig. 6 inset)"),
    (0.05, 10.0): ("straight", "Sect. 4.3: straight at 10 mm"),
    (0.05, 15.0): ("oscillating", "Sect. 4.3 and Fig. 13: oscillating at 15 mm"),
    (0.05, 18.0): ("branched", "Sect. 4.3: branching at 18 mm"),
    (0.2, 15.0): ("oscillating", "Sect. 4.4: lambda = 5.7 mm (experiment 5.6 mm)"),
    (0.1, 10.0): ("straight", "Sect. 4.5: straight for w = 10-13 mm at v = 0.1 mm/s"),
    (0.1, 11.0): ("straight", "Sect. 4.5"),
    (0.1, 12.0): ("straight", "Sect. 4.5"),
    (0.1, 13.0): ("straight", "Sect. 4.5"),
    # Sect. 4.6 (added in session 16, before (0.5, 16) ran; Fig. 6's T_gap 135 degC): Fig. 9a/b/c are
    # v = 0.2 mm/s at w = 10, 13, 16 mm, straight at 10 and 13 by the text, "a constantly undulating
    # crack path" at 16; Fig. 11a branches at v = 0.5, w = 16. (0.2, 13) is left out: the text calls
    # it straight (Fig. 9b), Fig. 10's caption an oscillation at v = 0.2, w = 13 mm.
    (0.2, 10.0): ("straight", "Sect. 4.6, Fig. 9a: straight at w = 10 mm, v = 0.2 mm/s"),
    (0.2, 16.0): ("oscillating", "Sect. 4.6, Figs. 9c/10: undulating at w = 16 mm, v = 0.2 mm/s"),
    (0.5, 16.0): ("branched", "Sect. 4.6, Fig. 11a: branched at w = 16 mm, v = 0.5 mm/s"),
}
PAPER_W_OSC_005 = 14.0     # Sect. A3: w = 15 mm is "only 1 mm above" w_osc(0.05 mm/s)
PAPER_LAMBDA_02_15 = 5.7   # mm, Sect. 4.4 (experiment 5.6 mm)
OVEN_GAP_H = 5.0           # mm, the gap h between bath and oven (Sect. 4.5)

# Priority of `jobs`: first the points the paper states in its text, then coarse to fine.
STATED_ORDER = [(0.05, 6.0), (0.05, 10.0), (0.05, 15.0), (0.05, 18.0),   # Sect. 4.3 inset column
                (0.05, 14.0), (0.05, 13.0),                              # w_osc(0.05) about 14 mm
                (0.2, 15.0),                                             # Fig. 7's 5.7 mm
                (0.1, 11.0), (0.1, 12.0), (0.1, 10.0), (0.1, 13.0),      # Fig. 8's straight range
                (0.2, 10.0), (0.2, 16.0), (0.5, 16.0)]                   # Sect. 4.6 (Figs. 9-11)
FILL_SPEED_ORDER = [0.05, 0.5, 0.2, 0.1, 0.3, 0.4]   # ends first, then the middle, then the rest
FILL_WIDTH_LEVELS = [[6, 10, 14, 18], [8, 12, 16], [5, 7, 9, 11, 13, 15, 17]]   # 4, 2, 1 mm apart

# Cost model (H100, cuda backend, linear_pcg block-Jacobi, failure rounds on the device), decks
# with active_region.mode all (the session-7 clamp rule): data/device/session7/call2/
# fig13_d0.2_all: 405,000 nodes, 1600 steps, run.wall_seconds 113.0 s  ->  113.0 / (405000 * 1600)
# = 1.744e-7 s per node-step (session 6's clamped deck: 87.8 s); plus START_SECONDS per case
# (process start and the set-up: Fig. 5c's 67,500 nodes took 21.5 s in the same call where the
# per-node-step rate alone gives 14.6 s).
SECONDS_PER_NODE_STEP = 113.0 / (405000 * 1600)
START_SECONDS = 10.0
HORIZON_MM, M, LENGTH_MM, STEPS = 0.2, 6, 30.0, 1600
BATCH_PACK_SECONDS = 15    # device_batch.sh keeps 15 s of BATCH_BUDGET for packing
JOB_OPTIONS = ("--set solver.type=linear_pcg --set solver.preconditioner=block_jacobi "
               "--set run.output_every=0 --set output.fields=[damage,temperature]")
# `jobs --preconditioner gmg`: the GPU multigrid, V-cycle, coarse levels kept over up to 10 setups
# (session 14, Fig. 6 v 0.2 w 15 on an H100: V-cycle 65.3 s, gmg_lag 10 65.5 s, each alone, against
# block-Jacobi's 99.6 s in the same call; the two together not yet measured). Its rate: the V-cycle's
# 65.3 s less START_SECONDS over 405,000 x 1600 node-steps. Such runs differ from the reference deck
# in the preconditioner keys only: `ingest --allow-preconditioner` (the same solver and Eq. 13b).
GMG_JOB_OPTIONS = ("--set solver.type=linear_pcg --set solver.preconditioner=gmg --set solver.gmg_cycle=1 "
                   "--set solver.gmg_lag=10 --set run.output_every=0 --set output.fields=[damage,temperature]")
GMG_SECONDS_PER_NODE_STEP = (65.3 - START_SECONDS) / (405000 * 1600)
PRECONDITIONERS = {"block_jacobi": (JOB_OPTIONS, SECONDS_PER_NODE_STEP),
                   "gmg": (GMG_JOB_OPTIONS, GMG_SECONDS_PER_NODE_STEP)}

# Resolved-deck keys that do not change the result (output, checkpoints, progress, where it
# runs: the parity tests show the device and host failure rounds break the same bonds), and
# the two coordinates of a case.
IGNORED = ("output.", "run.output_every", "run.checkpoint_every", "run.checkpoint_minutes",
           "run.progress_seconds", "execution.backend", "execution.threads",
           "execution.failure_rounds", "domain.max_nodes", "mechanics.cuda_threads_per_node")
COORDINATES = ("domain.width", "cold_front.speed")
# How linear_pcg's linear systems are preconditioned: the same solver, the same stopping rule
# (Eq. 13b), other iterates. Accepted only with `ingest --allow-preconditioner` (CPU runs use amg,
# the device jobs block_jacobi); what differed is written to origin.txt and the CSV column.
PRECONDITIONER_KEYS = ("solver.preconditioner", "solver.amg_", "solver.gmg_", "solver.ic_shift")

# crack.class -> the family of the paper's four markers (irregular: none of them)
FAMILY = {"no_growth": "none", "straight": "straight", "dying_oscillation": "oscillating",
          "stable_oscillation": "oscillating", "branched": "branched", "hybrid": "branched",
          "multiple_branching": "branched", "irregular": "irregular"}
OSCILLATING_CLASSES = ("dying_oscillation", "stable_oscillation", "hybrid")

CSV_COLUMNS = ["cold_front.speed", "domain.width", "crack.type", "crack.wavelength",
               "crack.amplitude", "crack.tip_x", "crack.branches", "run.wall_seconds",
               "run.status", "run.error", "case", "crack.class", "crack.edge_cracks",
               "solver.preconditioner", "execution.device"]


class Failure(Exception):
    pass


def fmt(x):
    """0.05 -> '0.05', 15.0 -> '15', 15.5 -> '15.5'."""
    s = ("%.6f" % x).rstrip("0").rstrip(".")
    return s if s else "0"


def case_name(v, w):
    return "v%s_w%s" % (fmt(v), fmt(w))


def nodes(w_mm, horizon_mm=HORIZON_MM, m=M, length_mm=LENGTH_MM):
    dx = horizon_mm / m
    return int(round(length_mm / dx)) * int(round(w_mm / dx))


def estimate_seconds(w_mm, steps=STEPS, preconditioner="block_jacobi"):
    return START_SECONDS + PRECONDITIONERS[preconditioner][1] * nodes(w_mm) * steps


# A case next to a branched one (or to an oscillation of 1 mm or more) costs more than the
# node-based estimate: its solves after the bond breaks need more iterations. Session 16 (gmg, H100,
# 432k-486k nodes): branched, hybrid and 2-mm oscillations 185-190 s against 52-58 s for straight
# cracks (3.3-3.6x); session 13's v 0.5 w 18: 2.0x. So x HARD_FACTOR where a completed neighbour at
# the same speed, within HARD_RADIUS_MM in w, is such a case: the batch's budget then skips it
# rather than cutting it at its limit (session 16: v 0.3 w 18 cut at 119 s, estimated 76 s).
HARD_FACTOR = 3.0
HARD_RADIUS_MM = 2.0
HARD_CLASSES = ("branched", "hybrid", "multiple_branching")


def hard_neighbour(pool, v, w):
    """'w W CLASS' of a completed neighbour at speed v that makes (v, w) costly, or ''."""
    for (vv, ww), c in sorted(pool.items()):
        if abs(vv - v) > 1e-9 or ww == w or abs(ww - w) > HARD_RADIUS_MM + 1e-9:
            continue
        if c["status"][0] != "completed":
            continue
        cls = c["summary"].get("crack.class", "")
        amp = 1e3 * num(c["summary"].get("crack.amplitude"))
        if cls in HARD_CLASSES or (cls in OSCILLATING_CLASSES and math.isfinite(amp) and amp >= 1.0):
            return "w %s %s" % (fmt(ww), cls)
    return ""


def read_summary(path):
    """The summary's `key: value` lines as strings (quotes removed)."""
    d = {}
    with open(path) as fh:
        for line in fh:
            if line.startswith("#") or ":" not in line:
                continue
            k, v = line.split(":", 1)
            v = v.strip()
            if len(v) >= 2 and v[0] == '"' and v[-1] == '"':
                v = v[1:-1]
            d[k.strip()] = v
    return d


def num(s):
    try:
        x = float(s)
    except (TypeError, ValueError):
        return float("nan")
    return x


def status_of(summary):
    """(status for the table, error) as `peritherm sweep` writes them."""
    st = summary.get("run.status", "")
    if st == "completed":
        return "completed", ""
    if st.startswith("failed"):
        return "failed", st[8:] if st.startswith("failed: ") else st
    if st in ("interrupted", "stopped"):
        return "interrupted", "run.status: %s (a device batch brings no checkpoint back; a CPU batch resumes from its own)" % st
    return "failed", "summary says run.status: %s" % (st or "(none)")


# ---------------------------------------------------------------------------
# The pool of stored cases

def data_root(args):
    return os.path.abspath(args.data or os.path.join(REPO, "data"))


def fig_dir(root, fig):
    return os.path.join(root, "fig%d" % fig)


def batch_jobs(folder):
    """How many cases the batch ran at once (device_batch.sh's table.txt: "batch NAME  JOBS=N ..."); "?"."""
    m = re.search(r"\bJOBS=(\d+)", read_text(os.path.join(folder, "table.txt"), ""))
    return m.group(1) if m else "?"


def origin_jobs(case_dir):
    """batch_jobs of a stored case's origin.txt: an int >= 1, or None (not recorded: ingested before it was)."""
    m = re.search(r"(?m)^batch_jobs: (\d+)\b", read_text(os.path.join(case_dir, "origin.txt"), ""))
    return int(m.group(1)) if m and int(m.group(1)) >= 1 else None


def load_pool(root):
    """{(v, w): case} over data/fig6, fig7, fig8; case = dict(dir, rel, fig, summary)."""
    pool = {}
    for fig in (6, 7, 8):
        d = fig_dir(root, fig)
        if not os.path.isdir(d):
            continue
        for name in sorted(os.listdir(d)):
            s = os.path.join(d, name, "summary.yaml")
            if not os.path.isfile(s):
                continue
            summ = read_summary(s)
            v = 1e3 * num(summ.get("cold_front.speed"))
            w = 1e3 * num(summ.get("domain.width"))
            key = (round(v, 6), round(w, 6))
            case = dict(dir=os.path.join(d, name), rel="fig%d/%s" % (fig, name), fig=fig,
                        summary=summ, status=status_of(summ))
            if key in pool:   # two stored runs of one point: keep the completed one, say so
                other = pool[key]
                sys.stderr.write("note: (v %s, w %s) is stored twice: %s and %s\n"
                                 % (fmt(v), fmt(w), other["rel"], case["rel"]))
                if other["status"][0] == "completed":
                    continue
            pool[key] = case
    return pool


def key_of(v, w):
    return (round(float(v), 6), round(float(w), 6))


# ---------------------------------------------------------------------------
# jobs

def priority(fig):
    grid = GRIDS[fig]
    inset = set(key_of(*p) for p in grid)
    order = []
    seen = set()

    def add(p, why):
        k = key_of(*p)
        if k in inset and k not in seen:
            seen.add(k)
            order.append((p[0], p[1], why))

    for p in STATED_ORDER:
        add(p, "stated" if p in PAPER_POINTS else "w_osc")
    for lev, widths in enumerate(FILL_WIDTH_LEVELS):
        for v in FILL_SPEED_ORDER:
            for w in widths:
                add((v, float(w)), "fill%d" % (lev + 1))
    for p in grid:   # whatever is left (w = 4 mm)
        add(p, "extra")
    return order


def job_line(fig, v, w, preconditioner="block_jacobi"):
    if fig == 8:
        label = "fig8_w%s" % fmt(w)
        sets = "--set domain.width=%smm" % fmt(w)
    else:
        label = "fig%d_v%s_w%s" % (fig, fmt(v), fmt(w))
        sets = "--set cold_front.speed=%smm/s --set domain.width=%smm" % (fmt(v), fmt(w))
    return label, "%s %s %s %s" % (label, DECKS[fig], sets, PRECONDITIONERS[preconditioner][0])


DECK_POINTS = {"fig6_phase_diagram.yaml": (0.05, 15.0), "fig7_wavelength.yaml": (0.2, 15.0),
               "fig8_tip_location.yaml": (0.1, 12.0), "fig13_delta0.2.yaml": (0.05, 15.0)}


def pending_points(paths):
    """(v, w) of the job lines of other job files (queued, not yet back): the decks of the family
    with their defaults, then --set cold_front.speed=Xmm/s and --set domain.width=Ymm."""
    out = set()
    for path in paths:
        with open(path) as fh:
            for line in fh:
                line = line.split("#", 1)[0].split()
                if len(line) < 2 or os.path.basename(line[1]) not in DECK_POINTS:
                    continue
                v, w = DECK_POINTS[os.path.basename(line[1])]
                text = " ".join(line[2:])
                mv = re.search(r"cold_front\.speed=([0-9.eE+-]+)mm/s", text)
                mw = re.search(r"domain\.width=([0-9.eE+-]+)mm", text)
                if mv:
                    v = float(mv.group(1))
                if mw:
                    w = float(mw.group(1))
                out.add(key_of(v, w))
    return out


def cmd_jobs(args):
    root = data_root(args)
    pool = load_pool(root)
    budget = None if args.budget_seconds is None else args.budget_seconds - BATCH_PACK_SECONDS
    pending = pending_points(args.pending)
    chosen, left_out, total, queued = [], 0, 0.0, 0
    for v, w, why in priority(args.figure):
        c = pool.get(key_of(v, w))
        if key_of(v, w) in pending and (c is None or c["status"][0] != "completed"):
            queued += 1
            continue
        retry = ""
        if c is not None:
            if c["status"][0] == "completed":
                continue
            retry = "retry: stored %s as %s (%s)" % (c["rel"], c["status"][0], c["status"][1])
        est = estimate_seconds(w, preconditioner=args.preconditioner)
        hard = hard_neighbour(pool, v, w)
        if hard:
            est *= HARD_FACTOR
            retry = ("%s; " % retry if retry else "") + "x%g: neighbour %s" % (HARD_FACTOR, hard)
        if c is not None:
            # a retry costs at least what the stored run took, scaled to the whole run (a branched
            # case takes 2-4x the node-based estimate: session 13's v 0.5 w 18 needed 299 s for 1577
            # of 1600 steps against 146 s estimated). A run that shared the card with N - 1 others
            # (origin.txt's batch_jobs) took about N times its time alone (session 14: four cases at
            # once did 0.96x the solver work a second of one), so its wall counts divided by N.
            try:
                done = float(c["summary"].get("run.steps", "nan"))
                wall = float(c["summary"].get("run.wall_seconds", "nan"))
                if done > 0 and wall > 0:
                    est = max(est, wall / (origin_jobs(c["dir"]) or 1) * STEPS / done)
            except ValueError:
                pass
        if args.max is not None and len(chosen) >= args.max:
            left_out += 1
            continue
        if budget is not None and total + est > budget:
            left_out += 1     # a later, smaller case may still fit: keep looking
            continue
        chosen.append((v, w, why, est, retry))
        total += est
    out = io.StringIO()
    longest = max([c[3] for c in chosen], default=0.0)
    job_timeout = int(min(420, max(120, math.ceil(2.0 * longest))))
    bb = args.budget_seconds or int(math.ceil(total + BATCH_PACK_SECONDS + 30))
    out.write("# Fig. %d cases not yet in data/fig6|7|8 (docs/scripts/paper_ensemble.py jobs --figure %d%s%s%s)\n"
              % (args.figure, args.figure, "" if args.max is None else " --max %d" % args.max,
                 "" if args.budget_seconds is None else " --budget-seconds %d" % args.budget_seconds,
                 "" if args.preconditioner == "block_jacobi" else " --preconditioner " + args.preconditioner))
    out.write("# JOBS=1 BATCH_BUDGET=%d JOB_TIMEOUT=%d bash tests/gpu/device_batch.sh THIS_FILE\n" % (bb, job_timeout))
    out.write("# estimate: %.0f s + %.4g s per node-step x nodes x %d steps (H100, %s); "
              "%d cases, %.0f s in all%s\n"
              % (START_SECONDS, PRECONDITIONERS[args.preconditioner][1], STEPS,
                 "session 7 call 2: 113.0 s for 405,000 nodes" if args.preconditioner == "block_jacobi"
                 else "session 14 call 2: 65.3 s for 405,000 nodes with gmg's V-cycle; ingest these with "
                      "--allow-preconditioner",
                 len(chosen), total,
                 "" if not left_out else "; %d more not listed (--max/--budget-seconds)" % left_out))
    if args.pending:
        out.write("# %d cases left out as queued in %s\n" % (queued, ", ".join(args.pending)))
    for v, w, why, est, retry in chosen:
        label, line = job_line(args.figure, v, w, args.preconditioner)
        paper = PAPER_POINTS.get((v, w))
        note = "%s, %d nodes, est %.0f s" % (why, nodes(w), est)
        if paper:
            note += "; paper: %s" % paper[0]
        if retry:
            note += "; " + retry
        out.write("# %s\n%s\n" % (note, line))
    text = out.getvalue()
    if args.output:
        with open(args.output, "w") as fh:
            fh.write(text)
        print("wrote %s: %d cases, %.0f s estimated" % (args.output, len(chosen), total))
    else:
        sys.stdout.write(text)
    return 0


# ---------------------------------------------------------------------------
# ingest

def flatten(node, prefix=""):
    out = {}
    if isinstance(node, dict):
        for k, v in node.items():
            out.update(flatten(v, "%s%s." % (prefix, k)))
    elif isinstance(node, list) and any(isinstance(x, (dict, list)) for x in node):
        for i, v in enumerate(node):
            out.update(flatten(v, "%s%d." % (prefix, i)))
    else:
        out[prefix[:-1]] = node
    return out


def same_value(a, b):
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or abs(a - b) <= 1e-9 * max(abs(a), abs(b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    return a == b


def deck_check(reference_path, resolved_path):
    """(differences, notes): the keys that matter and differ; keys in one deck only."""
    import yaml
    with open(reference_path) as fh:
        ref = flatten(yaml.safe_load(fh))
    with open(resolved_path) as fh:
        got = flatten(yaml.safe_load(fh))
    diffs, notes = [], []

    def ignored(k):
        return k in COORDINATES or any(k == p or (p.endswith(".") and k.startswith(p)) for p in IGNORED)

    for k in sorted(set(ref) | set(got)):
        if ignored(k):
            continue
        if k not in got:
            notes.append("%s not in the case's deck (reference: %r)" % (k, ref[k]))
        elif k not in ref:
            notes.append("%s not in the reference (case: %r)" % (k, got[k]))
        elif not same_value(ref[k], got[k]):
            diffs.append("%s: %r (reference %r)" % (k, got[k], ref[k]))
    return diffs, notes


def label_figure(label, mapping):
    if label in mapping:
        return mapping[label]
    m = re.match(r"fig([678])_", label)
    return int(m.group(1)) if m else None


def label_coordinates(label):
    """(v or None, w or None) written in the label (fig6_v0.05_w10, fig8_w11)."""
    v = re.search(r"_v([0-9.]+)", label)
    w = re.search(r"_w([0-9.]+)", label)
    return (float(v.group(1)) if v else None), (float(w.group(1)) if w else None)


def unpack(src, tmp):
    """A batch tarball (NAME.tgz) or an unpacked folder -> (folder, name)."""
    if os.path.isdir(src):
        return src, os.path.basename(os.path.normpath(src))
    if not tarfile.is_tarfile(src):
        raise Failure("%s: neither a folder nor a tarball" % src)
    d = tempfile.mkdtemp(dir=tmp)
    with tarfile.open(src) as t:
        members = [m for m in t.getmembers() if m.isfile() and not m.name.startswith("/") and ".." not in m.name.split("/")]
        t.extractall(d, members=members)
    name = os.path.basename(src)
    for ext in (".tgz", ".tar.gz", ".tar"):
        if name.endswith(ext):
            name = name[: -len(ext)]
    return d, name


def read_text(path, default=""):
    try:
        with open(path) as fh:
            return fh.read().strip()
    except OSError:
        return default


def ingest_case(root, ref, folder, src_name, src, label, fig, args, pool):
    """One case of a batch; returns a one-line report."""
    summ_path = os.path.join(folder, label + ".summary.yaml")
    rc = read_text(os.path.join(folder, label + ".rc"), "?")
    if rc == "skip":
        return "%s: skipped by the batch (not run): not recorded" % label
    if not os.path.isfile(summ_path):
        return "%s: no summary (exit %s): not recorded; it stays on the job list" % (label, rc)
    summ = read_summary(summ_path)
    v = 1e3 * num(summ.get("cold_front.speed"))
    w = 1e3 * num(summ.get("domain.width"))
    if not (math.isfinite(v) and math.isfinite(w)):
        return "%s: REFUSED: the summary has no cold_front.speed / domain.width" % label
    lv, lw = label_coordinates(label) if label_figure(label, {}) else (None, None)
    if (lv is not None and abs(lv - v) > 1e-9) or (lw is not None and abs(lw - w) > 1e-9):
        return "%s: REFUSED: the label says v %s, w %s but the summary v %s mm/s, w %s mm" % (
            label, lv, lw, fmt(v), fmt(w))
    resolved = os.path.join(folder, label + ".resolved.yaml")
    if not os.path.isfile(resolved):
        return "%s: REFUSED: no resolved deck to check against the reference" % label
    diffs, notes = deck_check(ref, resolved)
    precond = [d for d in diffs if d.startswith(PRECONDITIONER_KEYS)]
    if args.allow_preconditioner:
        diffs = [d for d in diffs if not d.startswith(PRECONDITIONER_KEYS)]
    else:
        precond = []
    if diffs and not args.force_deck:
        return "%s: REFUSED: its deck differs from the Fig. 6 reference in %s" % (label, "; ".join(diffs))
    status, error = status_of(summ)
    name = case_name(v, w)
    dest = os.path.join(fig_dir(root, fig), name)
    old = pool.get(key_of(v, w))
    action = "new"
    if old is not None:
        same = read_text(os.path.join(old["dir"], "summary.yaml")) == read_text(summ_path)
        if same:
            return "%s: already stored as %s (identical summary)" % (label, old["rel"])
        if old["status"][0] == "completed" and status != "completed":
            return "%s: REFUSED: a run with status %s never replaces the completed %s" % (label, status, old["rel"])
        if old["status"][0] == "completed" and not args.replace:
            return ("%s: REFUSED: (v %s, w %s) is stored as %s, completed; this completed run differs; "
                    "--replace to replace it" % (label, fmt(v), fmt(w), old["rel"]))
        action = "replaces %s (%s)" % (old["rel"], old["status"][0])
        shutil.rmtree(old["dir"])
    os.makedirs(dest, exist_ok=True)
    shutil.copyfile(summ_path, os.path.join(dest, "summary.yaml"))
    shutil.copyfile(resolved, os.path.join(dest, "resolved.yaml"))
    log = os.path.join(folder, label + ".log")
    tail = []
    if os.path.isfile(log):
        with open(log, errors="replace") as fh:
            tail = fh.readlines()[-30:]
    with open(os.path.join(dest, "log_tail.txt"), "w") as fh:
        fh.writelines(tail)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    with open(os.path.join(dest, "origin.txt"), "w") as fh:
        where = os.path.abspath(src)
        if where.startswith(REPO + os.sep):
            where = os.path.relpath(where, REPO)
        fh.write("source: %s\nbatch: %s\nlabel: %s\nexit: %s\nbatch_wall_seconds: %s\nbatch_jobs: %s\ningested: %s\n"
                 % (where, src_name, label, rc, read_text(os.path.join(folder, label + ".wall"), "?"),
                    batch_jobs(folder), now))
        fh.write("deck_check: %s\n" % ("same as data/fig6/reference.resolved.yaml in every key that matters"
                                       + (" but the preconditioner" if precond else "")
                                       if not diffs else "FORCED despite: " + "; ".join(diffs)))
        if precond:
            fh.write("deck_preconditioner: %s (allowed: --allow-preconditioner)\n" % "; ".join(precond))
        for n in notes:
            fh.write("deck_note: %s\n" % n)
    pool[key_of(v, w)] = dict(dir=dest, rel="fig%d/%s" % (fig, name), fig=fig, summary=summ,
                              status=(status, error))
    msg = "%s -> fig%d/%s: %s, class %s (%s)" % (label, fig, name, status, summ.get("crack.class", "?"), action)
    if precond:
        msg += "; preconditioner differs from the reference (allowed): " + "; ".join(precond)
    if status != "completed":
        msg += "; WARNING: not completed (%s): recorded as %s, stays on the job list" % (error, status)
    if notes:
        msg += "; deck notes: %d (origin.txt)" % len(notes)
    return msg


def cmd_ingest(args):
    try:
        import yaml  # noqa: F401
    except ImportError:
        raise Failure("ingest needs PyYAML (python3-yaml; Debian's /usr/bin/python3 has it)")
    root = data_root(args)
    ref = args.reference or os.path.join(root, "fig6", "reference.resolved.yaml")
    if not os.path.isfile(ref):
        raise Failure("no reference deck %s" % ref)
    mapping = {}
    for m in args.as_:
        lab, _, f = m.partition("=")
        if f not in ("6", "7", "8"):
            raise Failure("--as expects LABEL=6|7|8, got %r" % m)
        mapping[lab] = int(f)
    pool = load_pool(root)
    refused = 0
    tmp = tempfile.mkdtemp(prefix="paper_ensemble.")
    try:
        for src in args.sources:
            folder, name = unpack(src, tmp)
            labels = sorted({f[: -len(ext)] for f in os.listdir(folder)
                             for ext in (".rc", ".summary.yaml", ".log") if f.endswith(ext)})
            for label in labels:
                fig = label_figure(label, mapping)
                if fig is None:
                    continue
                line = ingest_case(root, ref, folder, name, src, label, fig, args, pool)
                refused += "REFUSED" in line
                print(line)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_tables(root)
    return 1 if refused else 0


def cmd_check(args):
    """Every stored case's resolved deck against the reference (after a deck change: which of
    the stored cases no longer belong to the figure)."""
    try:
        import yaml  # noqa: F401
    except ImportError:
        raise Failure("check needs PyYAML (python3-yaml)")
    root = data_root(args)
    ref = args.reference or os.path.join(root, "fig6", "reference.resolved.yaml")
    bad = 0
    for key, c in sorted(load_pool(root).items()):
        diffs, notes = deck_check(ref, os.path.join(c["dir"], "resolved.yaml"))
        precond = [d for d in diffs if d.startswith(PRECONDITIONER_KEYS)]
        diffs = [d for d in diffs if not d.startswith(PRECONDITIONER_KEYS)]
        bad += bool(diffs)
        print("%s: %s%s%s" % (c["rel"], "DIFFERS: " + "; ".join(diffs) if diffs else "same deck",
                              "" if not precond else " (preconditioner: %s)" % "; ".join(precond),
                              "" if not notes else " (%d notes)" % len(notes)))
    return 1 if bad else 0


# ---------------------------------------------------------------------------
# csv

def csv_field(s):
    s = str(s)
    if not any(c in s for c in ',"\n\r'):
        return s
    return '"' + s.replace('"', '""').replace("\n", " ").replace("\r", " ") + '"'


def table_rows(pool, fig):
    rows = []
    keys = [key_of(*p) for p in GRIDS[fig]]
    extra = sorted(k for k, c in pool.items() if k not in keys and (fig == 6 or c["fig"] == fig))
    for k in keys + extra:
        c = pool.get(k)
        row = {"cold_front.speed": "%s mm/s" % fmt(k[0]), "domain.width": "%s mm" % fmt(k[1])}
        if c is None:
            row.update({"run.status": "not_run"})
        else:
            s = c["summary"]
            st, err = c["status"]
            have = st in ("completed", "failed")
            for col in CSV_COLUMNS:
                if col.startswith("crack.") or col == "run.wall_seconds":
                    row[col] = s.get(col, "") if have else ""
                elif col.startswith(("solver.", "execution.")):
                    row[col] = s.get(col, "")  # older summaries lack them: empty
            row.update({"run.status": st, "run.error": err, "case": c["rel"]})
        rows.append(row)
    return rows


def write_tables(root):
    pool = load_pool(root)
    for fig in (6, 7, 8):
        d = fig_dir(root, fig)
        os.makedirs(d, exist_ok=True)
        path = os.path.join(d, "sweep.csv")
        with open(path + ".tmp", "w") as fh:
            fh.write(",".join(CSV_COLUMNS) + "\n")
            for r in table_rows(pool, fig):
                fh.write(",".join(csv_field(r.get(c, "")) for c in CSV_COLUMNS) + "\n")
        os.replace(path + ".tmp", path)
        rows = table_rows(pool, fig)
        done = sum(r["run.status"] == "completed" for r in rows)
        print("wrote %s: %d of %d cases completed" % (os.path.relpath(path, os.getcwd()), done, len(rows)))


def cmd_csv(args):
    write_tables(data_root(args))
    return 0


# ---------------------------------------------------------------------------
# fits and plots

def linear_fit(xs, ys):
    """Least squares y = a x + b: (a, b); needs two distinct x."""
    n = len(xs)
    if n < 2:
        raise ValueError("a line needs two points")
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    if sxx == 0:
        raise ValueError("a line needs two distinct x")
    a = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    return a, my - a * mx


def fig7_points(pool):
    """{v: [(w, lambda mm, class)]} of the completed oscillating cases."""
    pts = {}
    for (v, w), c in sorted(pool.items()):
        s = c["summary"]
        lam = 1e3 * num(s.get("crack.wavelength"))
        if c["status"][0] == "completed" and s.get("crack.class") in OSCILLATING_CLASSES and math.isfinite(lam):
            pts.setdefault(v, []).append((w, lam, s.get("crack.class")))
    return pts


def fig7_fits(pool):
    out = {}
    for v, p in fig7_points(pool).items():
        if len({w for w, _, _ in p}) >= 2:
            out[v] = linear_fit([w for w, _, _ in p], [lam for _, lam, _ in p])
    return out


def fig8_points(pool, v=0.1):
    """[(w, z_eq mm, z_last mm, z_deck mm, class)] for the completed cases at speed v.
    z_deck = tip_x - (cold_front.start + run.steps x increment) from the stored resolved deck."""
    out = []
    for (vv, w), c in sorted(pool.items()):
        if abs(vv - v) > 1e-9 or c["status"][0] != "completed":
            continue
        s = c["summary"]
        z_deck = float("nan")
        try:
            import yaml
            with open(os.path.join(c["dir"], "resolved.yaml")) as fh:
                d = yaml.safe_load(fh)
            front = d["cold_front"]["start"] + int(s.get("run.steps", d["run"]["steps"])) * d["cold_front"]["increment"]
            z_deck = 1e3 * (num(s.get("crack.tip_x")) - front)
        except (ImportError, OSError, KeyError, TypeError):
            pass
        out.append((w, 1e3 * num(s.get("crack.tip_z_equilibrium")), 1e3 * num(s.get("crack.tip_z")),
                    z_deck, s.get("crack.class", "?")))
    return out


def _paper_markers():
    """family -> (marker, colour, filled, label): peritherm_plot.py's Fig. 6 markers (one table for
    both pictures), plus this script's two states of a case that has no class."""
    sys.path.insert(0, os.path.join(REPO, "framework", "app"))
    try:
        from peritherm_plot import MARKERS as base
    finally:
        sys.path.pop(0)
    m = {k: v for k, v in base.items() if k}
    m["irregular"] = m["irregular"][:3] + ("irregular (no paper class)",)
    m["failed"] = ("s", "#b000b0", False, "failed / interrupted")
    m["not_run"] = ("$?$", "#b0b0b0", False, "not run")
    return m




PAPER_OFFSET = 0.017   # mm/s: the paper's open markers sit this far left of the grid point


def plot_fig6(pool, out, plt):
    MARKERS = _paper_markers()
    fig, ax = plt.subplots(figsize=(7.5, 6.0), dpi=150, layout="constrained")
    groups = {}
    for v, w in GRIDS[6]:
        c = pool.get(key_of(v, w))
        if c is None:
            fam = "not_run"
        elif c["status"][0] != "completed":
            fam = "failed"
        else:
            fam = FAMILY.get(c["summary"].get("crack.class"), "irregular")
        groups.setdefault(fam, []).append((v, w))
    for fam in MARKERS:
        sel = groups.get(fam, [])
        if not sel:
            continue
        mk, col, filled, lab = MARKERS[fam]
        kw = dict(marker=mk, label="%s (%d)" % (lab, len(sel)), zorder=3)
        if fam == "not_run":
            kw.update(color=col, s=40)
        elif filled:
            kw.update(color=col, s=70)
        elif mk in ("+", "x"):
            kw.update(color=col, linewidths=2.2, s=110)
        else:
            kw.update(facecolors="none", edgecolors=col, linewidths=1.5, s=70)
        ax.scatter([p[0] for p in sel], [p[1] for p in sel], **kw)
    # The paper's stated points: open markers of the class's shape (P, X: the outlined plus and
    # cross), drawn just left of the grid point so that our marker stays visible.
    open_shape = {"none": "v", "straight": "D", "oscillating": "P", "branched": "X"}
    for fam in ("none", "straight", "oscillating", "branched"):
        sel = [p for p, (f, _) in PAPER_POINTS.items() if f == fam]
        if sel:
            ax.scatter([p[0] - PAPER_OFFSET for p in sel], [p[1] for p in sel], marker=open_shape[fam], s=80,
                       facecolors="none", edgecolors=MARKERS[fam][1], linewidths=1.2, zorder=2,
                       label="paper's text: %s (%d)" % (MARKERS[fam][3], len(sel)))
    ax.plot([0.035, 0.065], [PAPER_W_OSC_005] * 2, color="#1a9641", ls=":", lw=2,
            label="paper: w_osc(0.05 mm/s) about 14 mm")
    ax.set_xlabel("immersion speed v (mm/s)")
    ax.set_ylabel("plate width w (mm)")
    ax.set_xticks(SPEEDS)
    ax.set_yticks(range(4, 19, 2))
    ax.set_xlim(0.0, 0.54)
    ax.set_ylim(3, 19.5)
    ax.grid(alpha=0.3)
    done = sum(1 for p in GRIDS[6] if key_of(*p) in pool and pool[key_of(*p)]["status"][0] == "completed")
    ax.set_title("Fig. 6: crack class (crack.class), %d of %d cases run; T_gap 135 degC, delta 0.2 mm"
                 % (done, len(GRIDS[6])), fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9)
    fig.savefig(out)
    plt.close(fig)


def plot_fig7(pool, out, plt):
    fig, ax = plt.subplots(figsize=(6.5, 4.8), dpi=150, layout="constrained")
    pts = fig7_points(pool)
    fits = fig7_fits(pool)
    colours = dict(zip(SPEEDS, ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02"]))
    for v in sorted(pts):
        p = pts[v]
        col = colours.get(v, "k")
        # the hybrid's (oscillating arms that branch) open: its wavelength is the arms' before the branch
        osc = [q for q in p if q[2] != "hybrid"]
        hyb = [q for q in p if q[2] == "hybrid"]
        if osc:
            ax.plot([q[0] for q in osc], [q[1] for q in osc], "o", color=col, label="v = %s mm/s" % fmt(v))
        if hyb:
            ax.plot([q[0] for q in hyb], [q[1] for q in hyb], "o", mfc="none", mec=col, mew=1.5,
                    label="v = %s mm/s, hybrid" % fmt(v))
        if v in fits:
            a, b = fits[v]
            ws = [min(q[0] for q in p), max(q[0] for q in p)]
            ax.plot(ws, [a * x + b for x in ws], "-", color=col, lw=1,
                    label="fit %s: %.3f w %+.2f mm" % (fmt(v), a, b))
    ax.plot([15], [PAPER_LAMBDA_02_15], "*", ms=14, mfc="none", mec="k", label="paper: 5.7 mm (v 0.2, w 15)")
    ax.set_xlabel("plate width w (mm)")
    ax.set_ylabel("wavelength (mm)")
    ax.set_xlim(12, 19)
    top = max([q[1] for p in pts.values() for q in p] + [9.0])
    ax.set_ylim(0, math.ceil(top + 1.0))  # every point on the plot (session 16: a hybrid at 13.4 mm)
    ax.grid(alpha=0.3)
    n = sum(len(p) for p in pts.values())
    ax.set_title("Fig. 7: wavelength of the oscillating cases (%d)%s" % (n, "" if n else ": none run yet"), fontsize=9)
    ax.legend(fontsize=7)
    fig.savefig(out)
    plt.close(fig)


def plot_fig8(pool, out, plt):
    fig, ax = plt.subplots(figsize=(6.5, 4.8), dpi=150, layout="constrained")
    widths = sorted(w for _, w in GRIDS[8])
    pts = [p for p in fig8_points(pool) if widths[0] <= p[0] <= widths[-1]]   # Fig. 8's widths only
    grown = [p for p in pts if p[4] != "no_growth" and math.isfinite(p[1])]
    ax.plot([p[0] for p in grown], [p[1] for p in grown], "D", color="#1f4e9c",
            label="z_tip (crack.tip_z_equilibrium)")
    ax.plot([p[0] for p in grown], [p[2] for p in grown], "_", ms=14, color="k", label="tip - front at the last step")
    for p in pts:
        if p[4] == "no_growth":
            ax.annotate("no growth", (p[0], 0.5), ha="center", fontsize=8, color="#404040")
            ax.plot([p[0]], [0.2], "v", color="#404040")
    ax.axhline(OVEN_GAP_H, color="#d7301f", ls="--", lw=1, label="oven entrance (h = 5 mm)")
    ax.axhline(0, color="#2c7bb6", ls=":", lw=1, label="cold front (water)")
    ax.set_xlabel("plate width w (mm)")
    ax.set_ylabel("z_tip = x_tip - x_front (mm)")
    ax.set_xlim(9.5, 13.5)
    # a crack that stopped behind the front (z < 0) stays in the picture
    z_low = min([p[v] for p in grown for v in (1, 2) if math.isfinite(p[v])] + [-1.0])
    ax.set_ylim(min(-1.0, math.floor(z_low) - 1.0), 7)
    for p in grown:
        if math.isfinite(p[2]) and p[2] < 0:
            ax.annotate("tip behind the front", (p[0], p[2]), xytext=(6, -3), textcoords="offset points",
                        fontsize=7, color="#404040")
    ax.grid(alpha=0.3)
    ax.set_title("Fig. 8: tip relative to the cold front, v = 0.1 mm/s (%d of %d widths run)"
                 % (len(pts), len(widths)), fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.savefig(out)
    plt.close(fig)


def print_table(pool, figure):
    if figure == 6:
        print("| v (mm/s) | w (mm) | class | paper (text) | status | wall (s) | case |")
        print("|---|---|---|---|---|---|---|")
        for v, w in GRIDS[6]:
            c = pool.get(key_of(v, w))
            paper = PAPER_POINTS.get((v, w), ("", ""))[0]
            if c is None:
                if paper:
                    print("| %s | %s | - | %s | not_run | - | - |" % (fmt(v), fmt(w), paper))
                continue
            s = c["summary"]
            print("| %s | %s | %s | %s | %s | %.1f | %s |" % (fmt(v), fmt(w), s.get("crack.class", "?"), paper,
                                                          c["status"][0], num(s.get("run.wall_seconds")), c["rel"]))
    elif figure == 7:
        pts, fits = fig7_points(pool), fig7_fits(pool)
        print("| v (mm/s) | w (mm) | wavelength (mm) | class |")
        print("|---|---|---|---|")
        for v in sorted(pts):
            for w, lam, cl in pts[v]:
                print("| %s | %s | %.2f | %s |" % (fmt(v), fmt(w), lam, cl))
        for v in sorted(fits):
            a, b = fits[v]
            print("fit v = %s mm/s: lambda = %.4f w + %.3f mm (%d points)" % (fmt(v), a, b, len(pts[v])))
        meas = [lam for w, lam, _ in pts.get(0.2, []) if abs(w - 15) < 1e-9]
        fit = fits.get(0.2)
        print("lambda(v 0.2, w 15): measured %s, fit %s; paper 5.7 mm (experiment 5.6)"
              % ("%.2f mm" % meas[0] if meas else "not run / not oscillating",
                 "%.2f mm" % (fit[0] * 15 + fit[1]) if fit else "none (fewer than 2 widths)"))
        if not pts:
            print("(no completed oscillating case yet)")
    else:
        print("| w (mm) | class | z_tip eq (mm) | tip - front, last step (mm) | from the deck (mm) |")
        print("|---|---|---|---|---|")
        for w, zeq, zl, zd, cl in fig8_points(pool):
            print("| %s | %s | %.2f | %.2f | %.2f |" % (fmt(w), cl, zeq, zl, zd))


def cmd_plot(args):
    pool = load_pool(data_root(args))
    print_table(pool, args.figure)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise Failure("plot needs matplotlib (python3-matplotlib; Debian's /usr/bin/python3 has it); "
                      "the table above is printed all the same")
    outdir = args.figures or os.path.join(REPO, "docs", "img", "validation")
    os.makedirs(outdir, exist_ok=True)
    name = {6: "fig6_phase_diagram.png", 7: "fig7_wavelength.png", 8: "fig8_tip_location.png"}[args.figure]
    out = os.path.join(outdir, name)
    {6: plot_fig6, 7: plot_fig7, 8: plot_fig8}[args.figure](pool, out, plt)
    print("wrote %s" % out)
    return 0


# ---------------------------------------------------------------------------
# compare: another sweep of the Fig. 6 grid against the stored points (the rule pre-registered in
# docs/validation.md, "Pre-registered: Fig. 6 as one sweep of the fast path (session 26)")

FIG6_SPEEDS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5)
FIG6_WIDTHS = tuple(range(5, 19))


def read_sweep_csv(path):
    """{(v mm/s, w mm): row} of a `peritherm sweep` table (sweep.csv)."""
    import csv
    rows = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            v = num(r.get("cold_front.speed", "").replace("mm/s", "").strip())
            w = num(r.get("domain.width", "").replace("mm", "").strip())
            rows[key_of(v, w)] = r
    return rows


def cmd_compare(args):
    pool = load_pool(data_root(args))
    new = read_sweep_csv(args.sweep_csv)
    grid = [key_of(v, w) for v in FIG6_SPEEDS for w in FIG6_WIDTHS]
    stored_class = {}
    for k in grid:
        c = pool.get(k)
        if c and c["status"][0] == "completed":
            stored_class[k] = c["summary"].get("crack.class", "")
    same, differ, missing, tips, walls = [], [], [], [], []
    for k in grid:
        r = new.get(k)
        if not r or r.get("run.status") != "completed":
            missing.append((k, (r or {}).get("run.status", "absent")))
            continue
        walls.append(num(r.get("run.wall_seconds")))
        if k not in stored_class:
            missing.append((k, "no stored point"))
            continue
        a, b = stored_class[k], r.get("crack.class", "")
        if a == b:
            same.append(k)
        else:
            v, w = k
            nb = [stored_class.get(key_of(v, w + d)) for d in (-1, 1)]
            boundary = any(x is not None and x != a for x in nb)
            differ.append((k, a, b, boundary))
        if a != "no_growth" and b != "no_growth":
            tn = 1e3 * num(r.get("crack.tip_x"))
            ts = 1e3 * num(pool[k]["summary"].get("crack.tip_x"))
            if math.isfinite(tn) and math.isfinite(ts):
                tips.append((k, tn - ts))
    n = len(grid)
    print("Fig. 6 grid: %d points; %d completed in %s; %d stored" % (n, n - len([m for m in missing if m[1] != "no stored point"]),
                                                                  args.sweep_csv, len(stored_class)))
    print("same class: %d; different: %d; not compared: %d" % (len(same), len(differ), len(missing)))
    for (v, w), a, b, boundary in differ:
        print("  v %s w %s: stored %s, new %s (%s)" % (fmt(v), fmt(w), a, b,
                                                       "on a stored class boundary" if boundary else "NOT on a stored boundary"))
    for (v, w), st in missing:
        print("  v %s w %s: not compared (%s)" % (fmt(v), fmt(w), st))
    if tips:
        d = [abs(t) for _, t in tips]
        worst = max(tips, key=lambda t: abs(t[1]))
        print("tip x, new - stored, over %d points that grow in both: mean |d| %.3f mm, largest %.3f mm (v %s w %s)"
              % (len(d), sum(d) / len(d), worst[1], fmt(worst[0][0]), fmt(worst[0][1])))
    if walls:
        print("case walls: %.1f-%.1f s (sum %.0f s)" % (min(walls), max(walls), sum(walls)))
    need = int(math.ceil(0.9 * n))
    off_boundary = [x for x in differ if not x[3]]
    if missing:
        best = len(same) + len(missing)
        verdict = ("incomplete: %d of %d compared; at most %d could agree (the rule needs %d) -- no verdict"
                   % (n - len(missing), n, best, need))
        if best < need or off_boundary:
            verdict = "NOT FIT already: " + ("%d points off a stored boundary" % len(off_boundary) if off_boundary
                                             else "at most %d of %d can agree (rule: %d)" % (best, n, need))
    elif len(same) >= need and not off_boundary:
        verdict = "FIT for Fig. 6-scale scans: %d of %d same class (rule: %d), every other on a stored boundary" % (
            len(same), n, need)
    else:
        verdict = "NOT FIT: %d of %d same class (rule: %d), %d differing off a stored boundary" % (
            len(same), n, need, len(off_boundary))
    print("rule (docs/validation.md, session 26): " + verdict)
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", help="folder holding fig6/, fig7/, fig8/ (default: the repository's data/)")
    p.add_argument("--reference", help="reference resolved deck (default: DATA/fig6/reference.resolved.yaml)")
    sub = p.add_subparsers(dest="cmd", required=True)
    j = sub.add_parser("jobs", help="device job lines for the cases not yet stored")
    j.add_argument("--figure", type=int, choices=(6, 7, 8), required=True)
    j.add_argument("--max", type=int)
    j.add_argument("--budget-seconds", type=int)
    j.add_argument("-o", "--output")
    j.add_argument("--preconditioner", choices=sorted(PRECONDITIONERS), default="block_jacobi",
                   help="linear_pcg's preconditioner of the job lines: block_jacobi (the reference deck's "
                        "family) or gmg (the GPU multigrid, V-cycle, gmg_lag 10; ingest --allow-preconditioner)")
    j.add_argument("--pending", action="append", default=[], metavar="JOBFILE",
                   help="leave out the (v, w) points queued in another job file (not yet ingested)")
    i = sub.add_parser("ingest", help="store the Fig. 6/7/8 cases of batch tarballs or folders")
    i.add_argument("sources", nargs="+")
    i.add_argument("--as", dest="as_", action="append", default=[], metavar="LABEL=FIG",
                   help="take a case of another label (e.g. fig13_d0.2_devfail=6)")
    i.add_argument("--replace", action="store_true", help="replace a stored completed case that differs")
    i.add_argument("--force-deck", action="store_true", help="store a case whose deck differs (recorded)")
    i.add_argument("--allow-preconditioner", action="store_true",
                   help="accept a case whose deck differs from the reference only in linear_pcg's preconditioner "
                        "keys (recorded in origin.txt and the CSV)")
    sub.add_parser("csv", help="rebuild data/fig6|7|8/sweep.csv")
    c = sub.add_parser("compare", help="another sweep of the Fig. 6 grid (its sweep.csv) against the stored points")
    c.add_argument("sweep_csv")
    sub.add_parser("check", help="every stored case's resolved deck against the reference")
    q = sub.add_parser("plot", help="draw Fig. 6, 7 or 8 and print its table")
    q.add_argument("--figure", type=int, choices=(6, 7, 8), required=True)
    q.add_argument("--figures", help="folder for the PNG (default docs/img/validation)")
    args = p.parse_args(argv)
    try:
        return {"jobs": cmd_jobs, "ingest": cmd_ingest, "csv": cmd_csv, "check": cmd_check,
                "plot": cmd_plot, "compare": cmd_compare}[args.cmd](args)
    except Failure as e:
        sys.stderr.write("paper_ensemble: %s\n" % e)
        return 2


if __name__ == "__main__":
    sys.exit(main())
