"""Exact verifier against the raster and Monte Carlo baselines on the campus example, side by side.

    python benchmarks/bench_baselines.py [--scenario FILE] [--seed S] [--samples 10,100,1000]
                                         [--ds 0.2] [--dtheta 3.6]

Methods: the exact verifier (``vfexact.verify``, default settings), the raster
baseline at the paper's resolution (``vfexact.raster.rasterize``, 0.2 m x
3.6 degrees, one sample per bin), and Monte Carlo with 10, 100 and 1000
samples per free cell (``vfexact.montecarlo``).  Each method runs in its own
process, one after the other, so that its peak resident memory is its own
(``getrusage(RUSAGE_SELF).ru_maxrss`` in the child, which includes
importing vfexact and loading the scenario).  Single-threaded numpy is
enforced (OMP/OPENBLAS/MKL threads = 1).  Times are wall-clock seconds of the
method call alone; this machine is shared, so compare ratios, not absolute
numbers, across runs.

Agreement is measured against the exact result, cell by cell:

* *missed*: cells the verifier proves unsafe that the method does not call unsafe;
* *false alarms*: cells the method calls unsafe that the verifier proves safe
  (for Monte Carlo this would be a contradiction: it must be 0);
* *on undecided*: cells the method calls unsafe that the verifier left undecided
  (neither proved safe nor unsafe: not a disagreement).

The default scenario is the campus example of ``examples/campus/README.md``
(``scenario-exit-poor.json``) and the default seed the one that example uses.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
DEFAULT_SCENARIO = ROOT / "examples" / "campus" / "scenario-exit-poor.json"

CHILD = r"""
import json, resource, sys, time
import vfexact as vf
method, path, arg, seed, ds, dtheta, out = sys.argv[1:8]
sc = vf.load_scenario(path)
res = {"method": method}
if method == "exact":
    from vfexact.verify import verify
    t = time.perf_counter()
    r = verify(sc)
    res["seconds"] = time.perf_counter() - t
    res["unsafe"] = r.unsafe_cells()
    res["safe"] = r.safe_cells()
    res["undecided"] = r.undecided_cells()
elif method == "raster":
    from vfexact.raster import rasterize
    t = time.perf_counter()
    r = rasterize(sc, float(ds), float(dtheta))
    res["seconds"] = time.perf_counter() - t
    res["unsafe"] = r.unsafe_cells()
else:
    from vfexact.montecarlo import montecarlo
    t = time.perf_counter()
    r = montecarlo(sc, int(arg), int(seed))
    res["seconds"] = time.perf_counter() - t
    res["unsafe"] = r.unsafe_cells()
res["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
res["free"] = len(sc.free_cells())
with open(out, "w") as f:
    json.dump(res, f)
"""


def run_child(method: str, scenario: str, arg: str, seed: int, ds: str, dtheta: str) -> dict:
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[var] = "1"
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "result.json"
        subprocess.run([sys.executable, "-c", CHILD, method, scenario, arg, str(seed), ds, dtheta, str(out)],
                       check=True, env=env)
        res = json.loads(out.read_text())
    for key in ("unsafe", "safe", "undecided"):
        if key in res:
            res[key] = {tuple(c) for c in res[key]}
    return res


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(DEFAULT_SCENARIO))
    ap.add_argument("--seed", type=int, default=0, help="Monte Carlo seed (default 0)")
    ap.add_argument("--samples", default="10,100,1000", help="Monte Carlo samples per cell (default 10,100,1000)")
    ap.add_argument("--ds", default="0.2", help="raster position bin in metres (default 0.2)")
    ap.add_argument("--dtheta", default="3.6", help="raster heading bin in degrees (default 3.6)")
    args = ap.parse_args(argv)

    plan = [("exact", "exact verifier", "-"), ("raster", f"raster {args.ds} m x {args.dtheta} deg", "-")]
    plan += [("mc", f"Monte Carlo {n}/cell, seed {args.seed}", n.strip()) for n in args.samples.split(",")]
    results = []
    for method, label, arg in plan:
        print(f"running {label} ...", file=sys.stderr, flush=True)
        results.append((label, run_child(method, args.scenario, arg, args.seed, args.ds, args.dtheta)))
    exact = results[0][1]
    unsafe, safe, und = exact["unsafe"], exact["safe"], exact["undecided"]
    print(f"scenario: {args.scenario}: {exact['free']} free cells; exact: {len(unsafe)} unsafe (proved), "
          f"{len(safe)} safe (proved), {len(und)} undecided")
    print()
    print("| method | seconds | peak RSS MB | cells unsafe | missed (exact unsafe, method not) "
          "| false alarms (method unsafe, exact safe) | on exact-undecided |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for label, r in results:
        cu = r["unsafe"]
        print(f"| {label} | {r['seconds']:.1f} | {r['peak_mb']:.0f} | {len(cu)} | {len(unsafe - cu)} "
              f"| {len(cu & safe)} | {len(cu & und)} |")


if __name__ == "__main__":
    main()
