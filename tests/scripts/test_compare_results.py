#!/usr/bin/env python3
"""compare_results (tests/bench/compare_results.cpp) on results files of the quick deck: a file compared
with itself gives path_dist 0 exactly; one written with output.fields [damage] (no displacement, as the
device batches write them) gives disp_rel nan and still its path distances, with exit code 0
(before session 21 it stopped at the first missing displacement)."""
import os
import subprocess
import sys
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def check(cond, what):
    if not cond:
        raise AssertionError(what)


def fields(line):
    return dict(kv.split("=", 1) for kv in line.split())


def main():
    app, cmp = sys.argv[1], sys.argv[2]
    deck = os.path.join(REPO, "inputs", "quick", "quench_quick.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        out = {}
        for name, flds in (("damage", "[damage]"), ("full", "[damage,displacement]")):
            d = os.path.join(tmp, name)
            subprocess.run([app, "run", deck, "-q", "--set", "output.fields=" + flds, "--set", "execution.threads=1",
                            "-o", d], check=True)
            out[name] = os.path.join(d, "quench_quick.h5")
        env = dict(os.environ, HDF5_USE_FILE_LOCKING="FALSE")
        for name, disp_nan in (("damage", True), ("full", False)):
            r = subprocess.run([cmp, out[name], out[name]], capture_output=True, text=True, env=env)
            print(name, r.returncode, r.stdout.strip(), r.stderr.strip())
            check(r.returncode == 0, name + ": exit code 0")
            f = fields(r.stdout)
            check(f["path_dist"] == "0" and f["path_dist_max"] == "0", name + ": a file against itself, path_dist 0")
            if disp_nan:
                check(f["disp_rel"] == "nan", "no displacement in the file: disp_rel nan")
            else:
                check(f["disp_rel"] == "0", "the same displacement: disp_rel 0")
        # the damage-only file against the full one: the same run, so the same path
        r = subprocess.run([cmp, out["full"], out["damage"]], capture_output=True, text=True, env=env)
        print("mixed", r.returncode, r.stdout.strip(), r.stderr.strip())
        check(r.returncode == 0 and fields(r.stdout)["disp_rel"] == "nan", "mixed: exit 0, disp_rel nan")
        check(fields(r.stdout)["path_dist"] == "0", "mixed: the same run's path")
    print("compare_results: passed")


if __name__ == "__main__":
    main()
