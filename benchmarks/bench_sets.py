"""Border sets: representation size under repeated union, and query timings.

    python benchmarks/bench_sets.py [--seed 4] [--pieces 100] [--loop 8]

1. **Union of overlapping random pieces.**  ``--pieces`` random sets on the
   south border of a cell of side 10 m, each the preimage of a random box
   (4 m wide, 170 degrees high) under a random C or CS piece of one of 7 cells
   (turning radii 3 to 30 m, commands including ties), are united -- once
   with :meth:`BorderSet.union_all` and once by folding ``|`` one set at a
   time.  The table gives the size of the canonical form (distinct formula
   nodes, counted through the preimage targets, and top-level atoms) beside
   the total size of the inputs and the number of distinct pieces, and, for
   scale, the vertex count of the outer polygon approximation at tolerance
   ``2**-7`` (what a polygon representation would have to store).
   The same is done for piece domains alone (no target boxes).
2. **A propagation loop.**  Two cells facing each other (commands east and
   west: every straight continuation of one arrives at a tie in the other);
   ``S <- S0 ∪ pre_A(pre_B(S))`` for ``--loop`` rounds, kept exact (the
   formula grows linearly, but box evaluation through the nested preimages
   costs more each round) and widened each round to its certified outer box
   approximation (:func:`vfexact.sets.approximate`: constant cost).
3. **Timings** of the queries on the union of step 1: membership (scalar
   python-flint balls, per point), area to 1e-3 (vectorised boxes), polygons,
   emptiness, an explicit segment on an exact heading.

Single-threaded numpy is enforced so the figures are per core; this machine
is noisy, compare orders of magnitude.
"""

from __future__ import annotations

import argparse
import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import math  # noqa: E402
import random  # noqa: E402
import time  # noqa: E402
from fractions import Fraction  # noqa: E402

import numpy as np  # noqa: E402

from vfexact import sets as S  # noqa: E402
from vfexact.cellmaps import CellMap  # noqa: E402
from vfexact.geometry import HEADING_RANGE_DEG, Side  # noqa: E402
from vfexact.scenario import Tie  # noqa: E402
from vfexact.sets import Border, BorderSet  # noqa: E402

D = Fraction(10)
POOL = [
    CellMap(D, 8, 90),
    CellMap(D, 18, Fraction(333, 10)),
    CellMap(D, 4, 270),
    CellMap(D, Fraction(65, 10), Fraction(1573, 10)),
    CellMap(D, 30, Fraction(2125, 10)),
    CellMap(D, 3, 0, Tie.LEFT),
    CellMap(D, 12, Fraction(3341, 10)),
]


def live_pieces(cm, side, rng_seed=0):
    lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
    r = np.random.default_rng(rng_seed)
    s, th = r.uniform(0, 10, 4000), r.uniform(lo, hi, 4000)
    g = cm.forward_batch(side, s, th)
    out = []
    for p in cm.pieces(side):
        if p.key.kind == "S":
            continue
        m = (g["turn"] == p.key.turn) & (g["kind"] == p.key.kind) & (g["exit"] == p.key.exit.value)
        if m.mean() > 0.02:
            out.append(p)
    return out


def random_sets(n, seed, with_boxes=True):
    rng = random.Random(seed)
    live = [(cm, live_pieces(cm, Side.S)) for cm in POOL]
    live = [(cm, ps) for cm, ps in live if ps]
    out = []
    for _ in range(n):
        cm, ps = rng.choice(live)
        p = rng.choice(ps)
        if not with_boxes:
            out.append(S.piece_domain(p))
            continue
        eb = S.exit_border(p)
        lo, _ = HEADING_RANGE_DEG[eb.side]
        a = rng.randrange(0, 60)
        out.append(S.preimage(p, BorderSet.box(eb, Fraction(a, 10), Fraction(a + 40, 10), lo + 5, lo + 175)))
    return out


def polygon_vertices(X, tol=2.0**-7):
    pg = S.polygons(X, tol=tol)
    geoms = getattr(pg.outer, "geoms", [pg.outer])
    n = 0
    for g in geoms:
        if g.is_empty:
            continue
        n += len(g.exterior.coords) + sum(len(i.coords) for i in g.interiors)
    return n, pg.evals


def row(*cells, widths=(34, 10, 10, 12, 10, 14, 10)):
    return "  ".join(str(c).rjust(w) if i else str(c).ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))


def union_table(args):
    print("1. union of overlapping random pieces (south border, d = 10 m)\n")
    print(row("sets", "nodes", "atoms", "input nodes", "pieces", "polygon verts"))
    print(row("-" * 34, "-" * 10, "-" * 10, "-" * 12, "-" * 10, "-" * 14))
    results = {}
    for label, with_boxes in (("preimages of random boxes", True), ("piece domains", False)):
        sets = random_sets(args.pieces, args.seed, with_boxes)
        t = time.perf_counter()
        U = BorderSet.union_all(sets)
        t_all = time.perf_counter() - t
        t = time.perf_counter()
        F = sets[0]
        for x in sets[1:]:
            F = F | x
        t_fold = time.perf_counter() - t
        assert F is U or F.size()["atoms"] == U.size()["atoms"]
        size = U.size()
        inputs = sum(x.size()["nodes"] for x in sets)
        pieces = len({a.piece for a in S._formula.atoms(U.region)})
        verts, _ = polygon_vertices(U)
        print(row(f"{args.pieces} {label}", size["nodes"], size["atoms"], inputs, pieces, verts))
        print(row(f"  (fold by |: nodes {F.size()['nodes']}; union_all {t_all * 1e3:.1f} ms, fold {t_fold * 1e3:.1f} ms)", "", "", "", "", ""))
        results[label] = U
    print()
    return results


def loop_table(args):
    print("2. propagation loop between two facing cells (A commands east, B west; r = 3 m):")
    print("   S <- S0 ∪ pre_A(pre_B(S)), exact (lazy formulas) and widened (outer boxes, tol 2^-7)\n")
    A = CellMap(D, 3, 0)
    B = CellMap(D, 3, 180)
    bA = Border(Side.E, D)  # configurations entering A from its east side (moving west)
    S0 = BorderSet.box(bA, 4, 6, 170, 190)

    def step(X):
        # A's exits through its east side enter B from the west; B's exits through its west
        # side enter A from the east
        into_B = S.preimage_cell(B, Side.W, {Side.W: X})
        return S0 | S.preimage_cell(A, Side.E, {Side.E: into_B})

    w = (8, 8, 8, 12, 12, 10, 8, 12, 12, 10)
    print(row("round", "nodes", "atoms", "area lo", "area hi", "time", "boxes", "area lo", "area hi", "time",
              widths=w))
    print(row("", "exact", "", "", "", "", "widened", "", "", "", widths=w))
    print(row(*["-" * k for k in w], widths=w))
    X = Xw = S0
    for k in range(args.loop + 1):
        cells = [k]
        if k <= args.exact_rounds:
            t = time.perf_counter()
            a = S.area(X, rel_tol=2e-3, max_evals=200_000)
            size = X.size()
            cells += [size["nodes"], size["atoms"], f"{a.lower:.4f}", f"{a.upper:.4f}", f"{time.perf_counter() - t:.2f} s"]
            X = step(X)
        else:
            cells += ["", "", "", "", "(skipped)"]
        t = time.perf_counter()
        a = S.area(Xw, rel_tol=2e-3, max_evals=200_000)
        cells += [Xw.size()["boxes"], f"{a.lower:.4f}", f"{a.upper:.4f}"]
        Xw = S.approximate(step(Xw), "outer", tol=2.0**-7)
        cells.append(f"{time.perf_counter() - t:.2f} s")
        print(row(*cells, widths=w))
    print("   (time: area of the round's set; widened also includes the next step and its boxes)\n")


def timing_table(U):
    print("3. query timings on the union of 100 preimages\n")
    rng = np.random.default_rng(0)
    pts = list(zip(rng.uniform(0, 10, 400), rng.uniform(0.01, math.pi - 0.01, 400)))
    t = time.perf_counter()
    for s, th in pts:
        U.contains(float(s), float(th))
    t_mem = (time.perf_counter() - t) / len(pts)
    t = time.perf_counter()
    a = S.area(U, rel_tol=1e-3)
    t_area = time.perf_counter() - t
    t = time.perf_counter()
    pg = S.polygons(U, tol=2.0**-7)
    t_poly = time.perf_counter() - t
    t = time.perf_counter()
    v = S.is_empty(U)
    t_empty = time.perf_counter() - t
    t = time.perf_counter()
    seg = S.segments(U, 60)
    t_seg = time.perf_counter() - t
    w = (28, 14, 40)
    print(row("query", "time", "result", widths=w))
    print(row("-" * 28, "-" * 14, "-" * 40, widths=w))
    print(row("membership (per point)", f"{t_mem * 1e3:.2f} ms", "python-flint balls, 113 bits", widths=w))
    print(row("area to 1e-3", f"{t_area:.2f} s", f"[{a.lower:.4f}, {a.upper:.4f}], {a.evals} boxes", widths=w))
    print(row("polygons, tol 2^-7", f"{t_poly:.2f} s", f"inner {pg.inner.area:.4f}, outer {pg.outer.area:.4f}", widths=w))
    print(row("is_empty", f"{t_empty * 1e3:.1f} ms", f"{v.truth.name}, witness {tuple(map(float, v.witness or ()))}", widths=w))
    print(row("segments at 60 deg", f"{t_seg:.2f} s", f"gap {float(seg.gap):.1e} m", widths=w))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--pieces", type=int, default=100)
    ap.add_argument("--loop", type=int, default=8)
    ap.add_argument("--exact-rounds", type=int, default=5, help="rounds of the exact loop (its cost grows fast)")
    args = ap.parse_args()
    res = union_table(args)
    loop_table(args)
    timing_table(res["preimages of random boxes"])


if __name__ == "__main__":
    main()
