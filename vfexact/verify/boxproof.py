"""The box proof: outer boxes and segments out of a cell followed as sets until decided safe."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Callable

import numpy as np

from .codes import SIDES, _SAFE, _UNSAFE
from .workers import _MIN_CHUNK_SETS, _classify_set_rows, _interleaved, _pool_classify_sets

if TYPE_CHECKING:
    from .follower import Follower
    from .layout import Layout
    from .propagation import Propagator


#: the box proof of a cell (:func:`_box_proofs`): cells with at most BOX_PROOF_CELL_SETS outer boxes
#: and segments on the borders out of them are tried; each box is followed as its parts after
#: BOX_PROOF_FIRST levels of subdivision (a box into 2 x 2, a segment into 2 per level), a part left
#: undecided is split again, down to BOX_PROOF_DEPTH levels; each set for at most BOX_PROOF_CROSSINGS
#: crossings (a set that closes a loop does so within a few laps).  Cells with more sets, up to
#: BOX_PROOF_LARGE, are tried with their sets as they are (no first subdivision), within a budget of
#: work (see _box_proofs): where the outer set spreads along trajectories that loop (circles the
#: policy keeps, :meth:`Follower.invariant_circle`), the sets are decided whole and cheaply
BOX_PROOF_CELL_SETS = 64


BOX_PROOF_FIRST = 2


BOX_PROOF_DEPTH = 4


BOX_PROOF_CROSSINGS = 32


BOX_PROOF_LARGE = 16384


BOX_PROOF_LARGE_WORK = 100_000


BOX_PROOF_LARGE_CHUNK = 512


BOX_PROOF_LARGE_PROBE = 8


BOX_PROOF_LARGE_STEPS = 16


def _border_sets_out(L: Layout, P: Propagator, k: int) -> np.ndarray:
    """The outer boxes and segments on the directed borders out of cell ``k``, as rows
    ``(bid, s_lo, s_hi, h_lo, h_hi, hidx)`` (``h_*`` NaN on a segment, ``hidx`` -1 on a box)."""
    se, le = L.s_edges, L.line_edges
    rows = []
    for a in range(4):
        tb = int(L.target_bid[k, a])
        if tb < 0:
            continue
        he = L.h_edges[SIDES[tb % 4]]
        u, v = np.nonzero(P.S2o[tb])
        if len(u):
            rows.append(np.column_stack([np.full(len(u), tb), se[u], se[u + 1], he[v], he[v + 1], np.full(len(u), -1)]))
        h, seg = np.nonzero(P.S1o[tb])
        if len(h):
            nan = np.full(len(h), np.nan)
            rows.append(np.column_stack([np.full(len(h), tb), le[seg], le[seg + 1], nan, nan, h]))
    return np.concatenate(rows).astype(float) if rows else np.zeros((0, 6))


def _split_sets(rows: np.ndarray) -> np.ndarray:
    """Every box of ``rows`` as its 2 x 2 sub-boxes, every segment as its two halves (shared float
    midpoints: the parts cover the whole)."""
    out = []
    for r in rows:
        bid, s0, s1, h0, h1, h = r
        sm = (s0 + s1) / 2
        if h >= 0:
            out += [(bid, s0, sm, h0, h1, h), (bid, sm, s1, h0, h1, h)]
        else:
            hm = (h0 + h1) / 2
            out += [(bid, a, b, c, e, h) for a, b in ((s0, sm), (sm, s1)) for c, e in ((h0, hm), (hm, h1))]
    return np.asarray(out, dtype=float).reshape(-1, 6)


def _box_proofs(L: Layout, P: Propagator, F: "Follower", cells: list[int], max_crossings: int, workers: int,
                progress: Callable | None = None) -> tuple[set[int], dict]:
    """The cells of ``cells`` proved safe by following, as sets, every outer box and segment on every
    border out of them (:meth:`Follower.classify_sets`), subdivided (:data:`BOX_PROOF_DEPTH`).

    Why a proved cell is safe: it does not touch the obstacle, and every configuration in it either
    stays in it, leaves into a goal or off the map under "exit", or crosses a border out of it at a
    configuration that lies in no outer box (safe: the outer set encloses ``B_b``) or in a set proved
    safe.  Where this succeeds, the outer set was larger than ``B_b`` by its halo: boxes of the grid
    that only touch ``B_b``'s boundary, or whose images were rounded outward into it, or a spread
    along loops that the box lattice cannot separate from the trajectories next to them.  Cells with
    an inner box on such a border (part of ``B_b`` there is proved) are not tried.
    """
    crossings = min(max_crossings, BOX_PROOF_CROSSINGS)
    todo: dict[int, tuple[np.ndarray, int]] = {}  # per cell: its open sets and their level
    large = []
    for k in cells:
        if L.touches[k]:
            continue
        tbs = [int(b) for b in L.target_bid[k] if b >= 0]
        if any(P.S2i[b].any() or P.S1i[b].any() for b in tbs):
            continue
        rows = _border_sets_out(L, P, k)
        if len(rows) > BOX_PROOF_CELL_SETS:
            if len(rows) <= BOX_PROOF_LARGE:
                large.append((len(rows), k, rows))
            continue
        for _ in range(BOX_PROOF_FIRST):
            rows = _split_sets(rows)
        todo[k] = (rows, BOX_PROOF_FIRST)
    tried = len(todo)
    proved: set[int] = set()
    followed = 0
    rnd = 0
    spent = 0  # work on the large cells (branches stepped, :meth:`Follower.follow`)

    def run(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nonlocal followed, rnd
        rnd += 1
        if progress:
            progress(f"prove cells (round {rnd})", 0, len(rows))
        out = np.asarray(_interleaved(P, rows, workers, _MIN_CHUNK_SETS, lambda r: _classify_set_rows(F, r, crossings),
                                      functools.partial(_pool_classify_sets, max_crossings=crossings)),
                         dtype=np.int64).reshape(-1, 2)
        followed += len(rows)
        if progress:
            progress(f"prove cells (round {rnd})", len(rows), len(rows))
        return out[:, 0], out[:, 1]

    # the large cells, fewest sets first, their sets whole, in an order spread over the borders: first
    # BOX_PROOF_LARGE_PROBE of them, then BOX_PROOF_LARGE_CHUNK at a time; a cell is given up at a set
    # proved unsafe, when most sets followed so far stay open, when its sets so far cost more than
    # BOX_PROOF_LARGE_STEPS branch steps each on average, or once the work on large cells exceeds
    # BOX_PROOF_LARGE_WORK (the sets that loops decide close within a few steps; long chains of
    # outer boxes cost a hundred and more, and are seldom decided)
    pending: dict[int, list] = {}  # per large cell: its sets in spread order, next index, work, open sets
    for n, k, rows in sorted(large, key=lambda t: (t[0], t[1])):
        pending[k] = [rows[np.argsort((np.arange(n) * 0.6180339887498949) % 1.0, kind="stable")], 0, 0, []]
    tried += len(pending)
    while pending and spent < BOX_PROOF_LARGE_WORK and not P.budget.exceeded("box proofs"):
        take = {}
        for k, (rows, pos, _, _) in pending.items():
            take[k] = (pos, min(len(rows), pos + (BOX_PROOF_LARGE_PROBE if pos == 0 else BOX_PROOF_LARGE_CHUNK)))
        batch = np.concatenate([pending[k][0][a:b] for k, (a, b) in take.items()])
        owner = np.concatenate([np.full(b - a, k) for k, (a, b) in take.items()])
        codes, work = run(batch)
        spent += int(work.sum())
        for k, (a, b) in take.items():
            sel = owner == k
            st_ = pending[k]
            st_[1] = b
            st_[2] += int(work[sel].sum())
            st_[3].append(batch[sel][codes[sel] != _SAFE])
            n_open = sum(len(v) for v in st_[3])
            if (codes[sel] == _UNSAFE).any() or 2 * n_open > b or st_[2] > BOX_PROOF_LARGE_STEPS * b:
                del pending[k]  # given up
            elif b == len(st_[0]):
                del pending[k]
                rest = np.concatenate(st_[3])
                todo[k] = (_split_sets(rest) if len(rest) else rest, BOX_PROOF_DEPTH)  # one split more
    while True:
        proved |= {k for k in todo if not len(todo[k][0])}
        live = [k for k in todo if len(todo[k][0])]
        if not live or P.budget.exceeded("box proofs"):
            break
        rows = np.concatenate([todo[k][0] for k in live])
        owner = np.concatenate([np.full(len(todo[k][0]), k) for k in live])
        codes, _ = run(rows)
        nxt = {}
        for k in live:
            sel = owner == k
            left = codes[sel] != _SAFE
            level = todo[k][1]
            if not left.any():
                proved.add(k)
                continue
            if (codes[sel] == _UNSAFE).any() or level >= BOX_PROOF_DEPTH or 2 * left.sum() > len(left):
                # a set proved unsafe, no level left, or most parts still open (finer parts rarely
                # help then: the sets meet B_b, or a measure-zero event): the cell stays undecided
                continue
            nxt[k] = (_split_sets(rows[sel][left]), level + 1)
        todo = nxt
    proved |= {k for k in todo if not len(todo[k][0])}
    return proved, {"box_proof_cells": tried, "box_proof_proved": len(proved), "box_proof_sets": followed}
