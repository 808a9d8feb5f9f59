"""Throughput of one exit kernel: vectorised intervals (VECINT) beside floats and scalar intervals.

    python benchmarks/bench_vecint.py [--boxes 100000] [--scalar 1000] [--repeat 3] [--kernel SL:N]

The kernel (``KERNELS[case]['exit'][side]``, default the south-entry left
turn leaving through the north side) is evaluated on random boxes of one cell
(``s`` and ``theta`` intervals of width up to 1e-3): by
:data:`vfexact.arith.VECINT` on all ``--boxes`` boxes in one vectorised
call, by :data:`vfexact.arith.FLOAT` on the boxes' lower corners (one
vectorised call, not rigorous), and by :data:`vfexact.arith.INTERVAL`
(mpmath, 113 bits) one box at a time on the first ``--scalar`` boxes.  Each
timing is the best of ``--repeat`` runs in this process; the machine may be
noisy, so compare the printed ratios (per box), not absolute numbers, across
runs.  Single-threaded numpy is enforced so the figure is per core.
"""

from __future__ import annotations

import argparse
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import math  # noqa: E402
import time  # noqa: E402
from fractions import Fraction  # noqa: E402

import numpy as np  # noqa: E402

from vfexact._generated import kernels as K  # noqa: E402
from vfexact.arith import FLOAT, INTERVAL, VECINT  # noqa: E402
from vfexact.cellmaps import CellMap  # noqa: E402
from vfexact.geometry import HEADING_RANGE_DEG, Side  # noqa: E402


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--boxes", type=int, default=100_000, help="boxes for VECINT and FLOAT (default 100000)")
    ap.add_argument("--scalar", type=int, default=1000, help="boxes for scalar INTERVAL (default 1000)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--kernel", default="SL:N", help="case:exit side (default SL:N)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    case, exit_side = args.kernel.split(":")
    side, turn = Side(case[0]), case[1]
    cm = CellMap(1, Fraction(3, 2), Fraction(75))
    f = K.KERNELS[case]["exit"][exit_side]
    rng = np.random.default_rng(args.seed)
    n = args.boxes
    lo_deg, hi_deg = HEADING_RANGE_DEG[side]
    s_lo = rng.uniform(0, float(cm.d), n)
    s_hi = np.minimum(s_lo + rng.uniform(0, 1e-3, n), float(cm.d))
    t_lo = np.radians(lo_deg + (hi_deg - lo_deg) * rng.uniform(0.01, 0.98, n))
    t_hi = t_lo + rng.uniform(0, 1e-3, n)
    print(f"kernel {case} exit {exit_side}, cell {cm}, {n} boxes, {args.scalar} scalar boxes, best of {args.repeat}")

    S, TH = VECINT.interval(s_lo, s_hi), VECINT.interval(t_lo, t_hi)
    pv = cm._params(VECINT, side, turn)
    t_vec = _best(lambda: f(VECINT, *pv, S, TH), args.repeat)

    pf = cm._params(FLOAT, side, turn)
    t_float = _best(lambda: f(FLOAT, *pf, s_lo, t_lo), args.repeat)

    m = min(args.scalar, n)

    def scalar():
        with INTERVAL.scope():
            pi_ = cm._params(INTERVAL, side, turn)
            for i in range(m):
                f(INTERVAL, *pi_, INTERVAL.value((s_lo[i], s_hi[i])), INTERVAL.value((t_lo[i], t_hi[i])))

    t_iv = _best(scalar, max(1, min(args.repeat, 2)))

    per_vec, per_float, per_iv = t_vec / n, t_float / n, t_iv / m
    w = VECINT.width(f(VECINT, *pv, S, TH)[0])
    print(f"VECINT   {t_vec * 1e3:9.1f} ms  {per_vec * 1e9:9.0f} ns/box  (median width of s': {np.median(w):.3g})")
    print(f"FLOAT    {t_float * 1e3:9.1f} ms  {per_float * 1e9:9.0f} ns/box")
    print(f"INTERVAL {t_iv * 1e3:9.1f} ms  {per_iv * 1e9:9.0f} ns/box  ({m} boxes, mpmath, one at a time)")
    print(f"ratio VECINT / FLOAT     per box: {per_vec / per_float:7.1f}x slower")
    print(f"ratio INTERVAL / VECINT  per box: {per_iv / per_vec:7.0f}x slower")


if __name__ == "__main__":
    main()
