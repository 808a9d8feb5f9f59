"""Monte Carlo throughput: the vectorised engine beside the reference simulator, in one run.

    python benchmarks/bench_montecarlo.py [--samples 1000] [--seed 1] [--scalar 3000]

The field is the 20x20 smooth example (``examples/smooth-20x20.json``).  The
vectorised engine runs the full Monte Carlo (``samples`` per free cell); the
reference simulator (:func:`vfexact.simulate`, one trajectory at a time) runs
the first ``scalar`` of the same samples.  Both are timed in this process,
one after the other, and the ratio is printed: this machine is noisy, so
compare ratios, not absolute numbers, across runs.  Single-threaded numpy is
enforced (OMP/OPENBLAS threads = 1) so the figure is per core.
"""

from __future__ import annotations

import argparse
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import pathlib  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import vfexact as vf  # noqa: E402
from vfexact.montecarlo import cell_samples, montecarlo  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
EXAMPLE = HERE.parent / "examples" / "smooth-20x20.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1000, help="samples per free cell (default 1000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scalar", type=int, default=3000, help="trajectories for the reference simulator")
    ap.add_argument("--scenario", default=str(EXAMPLE))
    args = ap.parse_args()

    sc = vf.load_scenario(args.scenario)
    cells = sc.free_cells()
    print(f"scenario {args.scenario}: {sc.nx}x{sc.ny}, {len(cells)} free cells, d={sc.d}, r={sc.r}")

    t = time.perf_counter()
    res = montecarlo(sc, args.samples, args.seed)
    t_vec = time.perf_counter() - t
    vec_rate = res.trajectories / t_vec

    pts = np.concatenate([cell_samples(sc, i, j, args.samples, args.seed) for (i, j) in cells])
    take = np.linspace(0, len(pts) - 1, min(args.scalar, len(pts))).astype(int)
    t = time.perf_counter()
    for k in take:
        vf.simulate(sc, *pts[k], max_steps=10_000)
    t_sc = time.perf_counter() - t
    sc_rate = len(take) / t_sc

    print(f"{'engine':<34}{'trajectories':>14}{'seconds':>10}{'traj/s':>12}")
    print(f"{'montecarlo (vectorised float64)':<34}{res.trajectories:>14}{t_vec:>10.2f}{vec_rate:>12.0f}")
    print(f"{'simulate (reference, one by one)':<34}{len(take):>14}{t_sc:>10.2f}{sc_rate:>12.0f}")
    print(f"ratio vectorised / reference: {vec_rate / sc_rate:.1f}x")
    print(f"unsafe cells found: {len(res.unsafe_cells())} of {len(cells)}; "
          f"budget-exhausted samples: {int(res.budget.sum())}")


if __name__ == "__main__":
    main()
