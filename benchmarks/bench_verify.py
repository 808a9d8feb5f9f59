"""Time and peak memory of ``vfexact.verify`` on smooth fields with 5% obstacles, by size.

Each size runs in its own process (peak resident memory from ``getrusage``).
Usage: ``python benchmarks/bench_verify.py [SIZE ...]`` (default 10 20 30 50).
"""

from __future__ import annotations

import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, time
from vfexact.fields import smooth
from vfexact.verify import verify
n = int(sys.argv[1])
sc = smooth(n, n, seed=7, d=10, r=12, obstacle_fraction=0.05, outside="exit")
t = time.perf_counter()
res = verify(sc)
dt = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"n": n, "free": len(sc.free_cells()), "seconds": dt, "propagation_s": res.seconds["propagation"],
                  "peak_mib": rss, "unsafe": len(res.unsafe_cells()), "safe": len(res.safe_cells()),
                  "undecided": len(res.undecided_cells()), "cells_mapped": res.stats["cells_mapped"]}))
"""


def main(argv):
    sizes = [int(a) for a in argv] or [10, 20, 30, 50]
    print(f"{'size':>6} {'free':>6} {'time s':>8} {'prop s':>8} {'peak MiB':>9} {'unsafe':>7} {'safe':>6} {'undec':>6}")
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", CHILD, str(n)], capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        print(f"{n:>3}x{n:<3} {r['free']:>6} {r['seconds']:>8.1f} {r['propagation_s']:>8.1f} {r['peak_mib']:>9.0f} "
              f"{r['unsafe']:>7} {r['safe']:>6} {r['undecided']:>6}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
