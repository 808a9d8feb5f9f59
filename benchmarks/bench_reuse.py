"""What a finished verification saves: ``--from DIR`` against verifying again, and ``vfexact check`` against ``verify``.

    python benchmarks/bench_reuse.py [--repeats K] [SCENARIO ...]

For each scenario (default: ``examples/smooth-10x10.json`` and the campus
``examples/campus/scenario-exit-poor.json``) it runs, as separate processes of
the ``vfexact`` command line:

* ``verify SCENARIO --out DIR --no-html`` once, to make ``DIR`` (its
  ``certificate.json`` and ``verification.npz``), and reports their sizes;
* then ``K`` rounds (default 3), each with the commands in turn:
  ``compare-mc SCENARIO --samples 10`` with and without ``--from DIR``,
  ``raster SCENARIO --from-exact`` and ``raster SCENARIO --from DIR``,
  ``verify SCENARIO --out DIR2 --no-html`` and ``check DIR/certificate.json``.

Each row gives the median wall seconds over the rounds, and the median of the
ratios of the two commands of a pair taken round by round (this machine is
shared and its speed drifts; compare ratios, not absolute times).  Peak
memory is the largest resident set of any one child process
(``getrusage(RUSAGE_CHILDREN)``, so it only grows: it is reported once per
scenario).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT = [ROOT / "examples" / "smooth-10x10.json", ROOT / "examples" / "campus" / "scenario-exit-poor.json"]


def run(args: list[str]) -> float:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "vfexact", *args], cwd=ROOT, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t
    if p.returncode not in (0, 1):
        raise SystemExit(f"vfexact {' '.join(args)} failed ({p.returncode}): {p.stderr.strip()}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", type=pathlib.Path, default=DEFAULT)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    for sc in a.scenarios:
        with tempfile.TemporaryDirectory() as tmp:
            out = pathlib.Path(tmp) / "v"
            first = run(["verify", str(sc), "--out", str(out), "--no-html", "--quiet"])
            cert, saved = out / "certificate.json", out / "verification.npz"
            print(f"{sc.relative_to(ROOT) if sc.is_relative_to(ROOT) else sc}: verify {first:.1f} s; "
                  f"certificate.json {cert.stat().st_size / 1e3:.1f} kB, verification.npz "
                  f"{saved.stat().st_size / 1e3:.1f} kB")
            mc = ["compare-mc", str(sc), "--samples", "10", "--quiet", "--out", str(pathlib.Path(tmp) / "mc")]
            ras = ["raster", str(sc), "--out", str(pathlib.Path(tmp) / "r.npz"), "--quiet"]
            pairs = {
                "compare-mc: new verification / --from DIR": (mc, mc + ["--from", str(out)]),
                "raster: --from-exact / --from DIR": (ras + ["--from-exact"], ras + ["--from", str(out)]),
                "verify / check": (["verify", str(sc), "--out", str(pathlib.Path(tmp) / "v2"), "--no-html", "--quiet"],
                                   ["check", str(cert), "--scenario", str(sc)]),
            }
            times = {k: ([], []) for k in pairs}
            for _ in range(a.repeats):
                for k, (ca, cb) in pairs.items():
                    times[k][0].append(run(ca))
                    times[k][1].append(run(cb))
            for k, (ta, tb) in times.items():
                ratio = statistics.median(x / y for x, y in zip(ta, tb))
                print(f"  {k:45s} {statistics.median(ta):7.2f} s / {statistics.median(tb):7.2f} s   "
                      f"ratio {ratio:6.1f}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"largest child process: {peak:.0f} MB")


if __name__ == "__main__":
    main()
