"""Time and peak memory of ``vfexact.verify`` on smooth fields with 5% obstacles, by size.

Each size runs in its own process.  Peak resident memory is read from ``getrusage``: of the main
process, and of the largest worker process (the workers run beside the main one, so the machine's
peak is at most main + workers x worker).

Usage: ``python benchmarks/bench_verify.py [--workers 1,2] [--baseline DIR] [SIZE ...]`` (default sizes
10 20 30 50 80, default workers: verify's own choice).  With several worker counts, each size runs once
per count, one after the other, and the table gives the time ratio to the first count.  With
``--baseline DIR`` (a source tree holding another ``vfexact``, e.g. ``git worktree add DIR REV``),
each run is preceded by the same run of that tree, and the ratio is to it: side by side, so that the
machine's load affects both alike.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

#: the source tree this script belongs to: "this" runs there
ROOT = str(Path(__file__).resolve().parents[1])

CHILD = r"""
import json, resource, sys, time
from vfexact.fields import smooth
from vfexact.verify import verify
n = int(sys.argv[1])
workers = None if sys.argv[2] == "auto" else int(sys.argv[2])
sc = smooth(n, n, seed=7, d=10, r=12, obstacle_fraction=0.05, outside="exit")
t = time.perf_counter()
res = verify(sc, workers=workers)
dt = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
rss_w = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
print(json.dumps({"n": n, "free": len(sc.free_cells()), "seconds": dt, "propagation_s": res.seconds["propagation"],
                  "peak_mib": rss, "worker_peak_mib": rss_w, "unsafe": len(res.unsafe_cells()),
                  "safe": len(res.safe_cells()), "undecided": len(res.undecided_cells()),
                  "cells_mapped": res.stats["cells_mapped"]}))
"""


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sizes", nargs="*", type=int, default=[10, 20, 30, 50, 80])
    ap.add_argument("--workers", default="auto", help="comma-separated worker counts, or 'auto' (default)")
    ap.add_argument("--baseline", metavar="DIR", help="a source tree whose vfexact runs first, for the ratio")
    a = ap.parse_args(argv)
    counts = a.workers.split(",")
    print(f"{'size':>7} {'free':>6} {'workers':>7} {'code':>8} {'time s':>8} {'ratio':>6} {'prop s':>8} {'main MiB':>9} "
          f"{'worker MiB':>10} {'unsafe':>7} {'safe':>6} {'undec':>6}", flush=True)
    trees = ([("baseline", os.path.abspath(a.baseline))] if a.baseline else []) + [("this", None)]
    for n in a.sizes:
        first = None
        for w in counts:
            for label, tree in trees:
                env = dict(os.environ)
                if tree:
                    env["PYTHONPATH"] = tree + os.pathsep + env.get("PYTHONPATH", "")
                # run in the tree itself: ``python -c`` puts the working directory first on sys.path,
                # ahead of PYTHONPATH, so a child started in another checkout would import that one
                out = subprocess.run([sys.executable, "-c", CHILD, str(n), w], capture_output=True, text=True,
                                     check=True, env=env, cwd=tree or ROOT).stdout
                r = json.loads(out.strip().splitlines()[-1])
                first = first or r["seconds"]
                print(f"{n:>3}x{n:<3} {r['free']:>6} {w:>7} {label:>8} {r['seconds']:>8.1f} {r['seconds'] / first:>6.2f} "
                      f"{r['propagation_s']:>8.1f} {r['peak_mib']:>9.0f} {r['worker_peak_mib']:>10.0f} "
                      f"{r['unsafe']:>7} {r['safe']:>6} {r['undecided']:>6}", flush=True)

if __name__ == "__main__":
    main(sys.argv[1:])
