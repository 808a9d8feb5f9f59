"""The propagation of the outer and inner border sets to their least fixed points."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from .. import engine as E
from ..budget import Budget
from ..geometry import Side
from ..turnrule import CHORD_DIRECTION

from .codes import GROUP_VERTEX, SIDES, SIDE_INDEX, T_RECT1, T_RECT2, T_SAFE, T_UNKNOWN, T_UNSAFE
from .layout import _index_range, _into_range, _sub_edges
from .pool import _FORKED

if TYPE_CHECKING:
    from .layout import Layout
    from .settings import VerifySettings
    from .pool import Pool


#: storage types of the edge arrays (the edges of every mapped cell are kept: most of verify's memory)
_EDGE_DTYPES = {"src": np.int32, "group": np.int8, "code": np.int8}


@dataclass
class Edges:
    """The edges of one cell: every box of its four entry borders (entry side ``a``'s box ``q`` is
    source ``a * L.nbox() + q``) with its exit candidates.

    A RECT edge's exit range is stored as the flat indices, into the exit border's summed-area
    table (RECT2) or prefix sums (RECT1) in :attr:`Propagator.sums`, of the range's lower and upper
    corners: ``i0`` and ``i1``, with ``w`` the range's width in heading boxes (RECT2; 0 for RECT1)
    and ``area`` its number of boxes.  Its box count is then ``S[i1] - S[i0 + w] - S[i1 - w] + S[i0]``
    (RECT2) or ``S[i1] - S[i0]`` (RECT1).
    """

    src: np.ndarray
    group: np.ndarray
    code: np.ndarray
    i0: np.ndarray  # RECT rows only, as the three below
    i1: np.ndarray
    w: np.ndarray
    area: np.ndarray
    or_box: np.ndarray  # per box: tie under "both" on an exact line
    # the rows are ordered: RECT2 edges [0, n_r2), then RECT1 edges [n_r2, n_rect), then the sinks.
    # The sinks' part of an evaluation never changes and is kept per box:
    n_r2: int = 0
    n_rect: int = 0
    outer_base: np.ndarray | None = None  # an edge into the obstacle, or unknown
    inner_open: np.ndarray | None = None  # has edges, and none into a safe sink or unknown

    @staticmethod
    def build(cat: dict, or_box: np.ndarray, nbox: int, st: "VerifySettings", n_borders: int) -> "Edges":
        """From the arrays of :meth:`Propagator._compute` (exit border ``tgt``, box ranges
        ``k0..k1`` x ``t0..t1`` or ``k0..k1`` on line ``hidx``), sources already per cell."""
        code, src = cat["code"], cat["src"]
        rank = np.where(code == T_RECT2, 0, np.where(code == T_RECT1, 1, 2))
        order = np.lexsort((src, rank))
        arrs = {key: cat[key][order].astype(_EDGE_DTYPES[key]) for key in _EDGE_DTYPES}
        n_r2 = int((rank == 0).sum())
        n_rect = n_r2 + int((rank == 1).sum())
        # flat indices of the range corners (64-bit only where the tables are that large)
        wide = n_borders * max((st.s_boxes + 1) * (st.heading_boxes + 1), 2 * (st.line_boxes + 1)) >= 2**31
        idt = np.int64 if wide else np.int32
        r2, r1 = order[:n_r2], order[n_r2:n_rect]
        tg2, k0, k1, t0, t1 = (cat[key][r2].astype(np.int64) for key in ("tgt", "k0", "k1", "t0", "t1"))
        W = st.heading_boxes + 1
        plane2 = (st.s_boxes + 1) * W
        tg1, h, l0, l1 = (cat[key][r1].astype(np.int64) for key in ("tgt", "hidx", "k0", "k1"))
        row1 = tg1 * (2 * (st.line_boxes + 1)) + h * (st.line_boxes + 1)
        i0 = np.concatenate([tg2 * plane2 + k0 * W + t0, row1 + l0]).astype(idt)
        i1 = np.concatenate([tg2 * plane2 + (k1 + 1) * W + t1 + 1, row1 + l1 + 1]).astype(idt)
        w = np.concatenate([t1 + 1 - t0, np.zeros(len(r1), dtype=np.int64)]).astype(np.int16 if W < 2**15 else np.int32)
        area = np.concatenate([(k1 + 1 - k0) * (t1 + 1 - t0), l1 + 1 - l0]).astype(np.int32)
        code_s, src_s = arrs["code"][n_rect:], arrs["src"][n_rect:]
        real = arrs["group"][n_rect:] != GROUP_VERTEX
        outer_base = np.bincount(src_s[(code_s == T_UNSAFE) | (code_s == T_UNKNOWN)], minlength=nbox) > 0
        have = np.bincount(arrs["src"][:n_rect], minlength=nbox) + np.bincount(src_s[real], minlength=nbox)
        bad = np.bincount(src_s[real & (code_s != T_UNSAFE)], minlength=nbox)
        return Edges(**arrs, i0=i0, i1=i1, w=w, area=area, or_box=or_box, n_r2=n_r2, n_rect=n_rect,
                      outer_base=outer_base, inner_open=(have > 0) & (bad == 0))


#: fewest cells worth sending to a worker process for their images
_MIN_CHUNK_CELLS = 8


def _pool_images(cells: list[int]):
    P = _FORKED["prop"]
    P.edges, P.counts = {}, {}
    P._images(cells)
    return P.edges, P.counts


class Propagator:
    def __init__(self, L: Layout, progress: Callable | None = None, budget: Budget | None = None):
        self.L = L
        st = L.st
        self.S2o = np.zeros((L.nb, st.s_boxes, st.heading_boxes), dtype=bool)
        self.S1o = np.zeros((L.nb, 2, st.line_boxes), dtype=bool)
        self.S2i = np.zeros_like(self.S2o)
        self.S1i = np.zeros_like(self.S1o)
        # cells proved safe by the box proof (:func:`_box_proofs`), set once it is complete: every
        # configuration in them is safe, so the follower stops there (the proofs never use it)
        self.proved = np.zeros(L.nc, dtype=bool)
        # summed-area tables of the sets (2-D) and prefix sums along the lines (1-D), kept up to date
        # by _store: the box count of any exit range is then four (two) lookups
        self.sums = {
            which: (np.zeros((L.nb, st.s_boxes + 1, st.heading_boxes + 1), dtype=np.int32),
                    np.zeros((L.nb, 2, st.line_boxes + 1), dtype=np.int32))
            for which in ("outer", "inner")
        }
        self.edges: dict[int, Edges] = {}  # per mapped cell
        # per mapped border: (rows mapped, candidates); cells the propagation asked for
        self.counts: dict[int, tuple[int, int]] = {}
        self.needed: set[int] = set()
        self.stats = {"rounds_outer": 0, "rounds_inner": 0, "cell_evaluations": 0, "boxes_mapped": 0, "candidates": 0}
        # boxes_mapped and candidates: filled in from the needed cells (mapped_stats)
        self.progress = progress
        self.pool: Pool | None = None
        # the run's budget (forked workers inherit it); False in complete once a propagation stopped
        # at it before its fixed point
        self.budget = budget if budget is not None else Budget(None, None)
        self.complete = True

    # ---- images
    def ensure(self, cells: Iterable[int]):
        cells = list(cells)
        self.needed.update(cells)
        todo = [k for k in cells if k not in self.edges]
        if not todo:
            return
        pool = self.pool
        if pool is not None:
            # with workers, also the free neighbours: the cells a change of these sets will wake next.
            # A cell mapped ahead and never needed costs time only: statistics and checks count the
            # needed cells, so the result is the same as without workers.
            ahead = set()
            for k in todo:
                ahead.update(int(b) // 4 for b in self.L.target_bid[k] if b >= 0)
            todo += sorted(c for c in ahead - set(todo) if c not in self.edges)
        if pool is not None and len(todo) >= 2 * _MIN_CHUNK_CELLS:
            # the images of one cell do not depend on the others: the same edges in any split
            # a few chunks per worker, so that they finish together and the transfer of the results
            # overlaps with the work on the others
            n = min(4 * pool.workers, len(todo) // _MIN_CHUNK_CELLS)
            for edges, counts in pool.imap(_pool_images, [todo[w::n] for w in range(n)]):
                self.edges.update(edges)
                self.counts.update(counts)
            return
        self._images(todo)

    def mapped_stats(self) -> dict:
        """Cells, rows and candidates mapped for the needed cells (what the propagation used)."""
        rows = sum(self.counts[4 * k + a][0] for k in self.needed for a in range(4))
        cands = sum(self.counts[4 * k + a][1] for k in self.needed for a in range(4))
        return {"cells_mapped": len(self.needed), "boxes_mapped": rows, "candidates": cands}

    def _images(self, todo: list[int]):
        """The edges of the cells ``todo``: one :class:`Edges` per cell, its four entry borders together
        (a cell's borders are evaluated together, against the same exit sets)."""
        nbox = self.L.nbox()
        per_side = [self._compute(side, [4 * k + a for k in todo]) for a, side in enumerate(SIDES)]
        for k in todo:
            cats = [per_side[a][4 * k + a] for a in range(4)]
            cat = {key: np.concatenate([c[0][key] + (a * nbox if key == "src" else 0) for a, c in enumerate(cats)])
                   for key in cats[0][0]}
            self.edges[k] = Edges.build(cat, np.concatenate([c[1] for c in cats]), 4 * nbox, self.L.st, self.L.nb)

    def _compute(self, side: Side, bids: list[int]) -> dict:
        """Per directed border ``bid`` of ``bids`` (all entered across ``side``): its edges as arrays
        (sources are its own box indices) and its boxes that are ties under "both"."""
        L, st, T = self.L, self.L.st, self.L.T
        ns, nh, nl = st.s_boxes, st.heading_boxes, st.line_boxes
        n2 = ns * nh
        se, he = L.s_edges, L.h_edges[side]
        # 2-D rows: every box as m x m sub-boxes whose edges are shared floats, so that they cover it
        m = st.image_split
        bi, bk, bt, bu, bv = np.meshgrid(np.arange(len(bids)), np.arange(ns), np.arange(nh), np.arange(m),
                                         np.arange(m), indexing="ij")
        bi, bk, bt, bu, bv = bi.ravel(), bk.ravel(), bt.ravel(), bu.ravel(), bv.ravel()
        s_sub = _sub_edges(se, m)
        h_sub = _sub_edges(he, m)
        bid2 = np.asarray(bids)[bi]
        k2 = bid2 // 4
        c2 = E.border_candidates(T, side, k2, s_sub[bk, bu], s_sub[bk, bu + 1], h_sub[bt, bv], h_sub[bt, bv + 1])
        src2 = bk * nh + bt
        sub_lo, sub_hi = s_sub[bk, bu], s_sub[bk, bu + 1]
        # 1-D rows
        r_bid, r_bi, r_loc, r_lo, r_hi, r_h, r_hidx = [], [], [], [], [], [], []
        for n_b, bid in enumerate(bids):
            for hidx, h in enumerate(L.heads[bid]):
                r_bid.append(np.full(nl, bid))
                r_bi.append(np.full(nl, n_b))
                r_loc.append(n2 + hidx * nl + np.arange(nl))
                r_lo.append(L.line_edges[:-1])
                r_hi.append(L.line_edges[1:])
                r_h.extend([h] * nl)
                r_hidx.append(np.full(nl, hidx))
        if r_bid:
            bid1 = np.concatenate(r_bid)
            loc1 = np.concatenate(r_loc)
            hidx1 = np.concatenate(r_hidx)
            # the layout's tables of the exact headings: radian enclosures and turn masks
            info = (L.head_lo[bid1, hidx1], L.head_hi[bid1, hidx1], L.head_mask[bid1, hidx1])
            c1 = E.border_candidates(T, side, bid1 // 4, np.concatenate(r_lo), np.concatenate(r_hi), exact=r_h,
                                     exact_info=info)
        else:
            bid1 = np.zeros(0, dtype=np.int64)
            loc1 = np.zeros(0, dtype=np.int64)
            c1 = E.Candidates.empty()
        # rows and candidates per border (the statistics count only the cells the propagation needed)
        bi1 = np.concatenate(r_bi) if r_bi else np.zeros(0, dtype=np.int64)
        n_rows = np.bincount(bi, minlength=len(bids)) + np.bincount(bi1, minlength=len(bids))
        n_cands = np.bincount(bi[c2.row], minlength=len(bids)) + np.bincount(bi1[c1.row], minlength=len(bids))
        for b, nr, ncd in zip(bids, n_rows.tolist(), n_cands.tolist()):
            self.counts[int(b)] = (nr, ncd)
        parts = {bid: [] for bid in bids}
        src_s = {False: (sub_lo, sub_hi)}
        if r_bid:
            src_s[True] = (np.concatenate(r_lo), np.concatenate(r_hi))
        for cands, rbid, rloc, exact_rows in ((c2, bid2, src2, False), (c1, bid1, loc1, True)):
            if not len(cands):
                continue
            ed = self._targets(side, cands, rbid, rloc, exact_rows, r_h if exact_rows else None, src_s[exact_rows])
            order = np.argsort(ed["bid"], kind="stable")
            for key in ed:
                ed[key] = ed[key][order]
            ub, starts = np.unique(ed["bid"], return_index=True)
            ends = list(starts[1:]) + [len(order)]
            for b, s0, s1 in zip(ub, starts, ends):
                parts[int(b)].append({key: v[s0:s1] for key, v in ed.items()})
        nbox = L.nbox()
        out = {}
        for bid in bids:
            ps = parts[bid]
            cat = {key: np.concatenate([p[key] for p in ps]) for key in ps[0]} if ps else None
            or_box = np.zeros(nbox, dtype=bool)
            for hidx in range(len(L.heads[bid])):
                if L.head_or[bid, hidx]:
                    or_box[n2 + hidx * nl: n2 + (hidx + 1) * nl] = True
            if cat is None:
                cat = {key: np.zeros(0, dtype=np.int64) for key in ("src", "group", "code", "tgt", "hidx", "k0", "k1", "t0", "t1")}
            # a box without any candidate (never expected): treat as unknown, conservatively
            have = np.zeros(nbox, dtype=bool)
            have[cat["src"]] = True
            valid = np.zeros(nbox, dtype=bool)
            valid[:n2] = True
            for hidx in range(len(L.heads[bid])):
                valid[n2 + hidx * nl: n2 + (hidx + 1) * nl] = True
            missing = np.nonzero(valid & ~have)[0]
            if len(missing):
                z = np.zeros(len(missing), dtype=np.int64)
                extra = {"src": missing, "group": z, "code": z + T_UNKNOWN, "tgt": z - 1, "hidx": z, "k0": z, "k1": z, "t0": z, "t1": z}
                cat = {key: np.concatenate([cat[key], extra[key]]) for key in extra}
            out[bid] = (cat, or_box)
        return out

    def _targets(self, side: Side, c: E.Candidates, rbid, rloc, exact_rows: bool, heads, src_s):
        """Translate candidates into edges: exit border and box ranges, or a sink.

        ``src_s``: the position range ``(lo, hi)`` of every source row.  A chord (a turn whose circle
        returns to the entry side before it completes) moves strictly along that side, in the
        direction fixed by the side and the turn (:data:`vfexact.turnrule.CHORD_DIRECTION`): its exit position is
        ``s + 2 r sin(alpha)`` or ``s - 2 r sin(alpha)`` with ``alpha`` in ``(0, pi)`` the angle
        between heading and side.  So a chord from ``[lo, hi]`` never meets the neighbouring box that
        only touches it at ``lo`` (moving up) or ``hi`` (moving down), nor the vertex behind it.
        Without this exact fact, the closed boxes of nearly tangent headings would chain along a
        side one box per crossing, through contact points that no trajectory attains.
        """
        L, st = self.L, self.L.st
        bid = rbid[c.row]
        k = bid // 4
        a = c.exit.astype(np.int64)
        n = len(c)
        code = np.full(n, T_RECT2, dtype=np.int64)
        tgt = L.target_bid[k, a]
        tcode = L.target[k, a]
        code[tcode == T_UNSAFE] = T_UNSAFE
        code[tcode == T_SAFE] = T_SAFE
        free = tcode == -1
        hidx = np.zeros(n, dtype=np.int64)
        k0 = np.zeros(n, dtype=np.int64)
        k1 = np.zeros(n, dtype=np.int64)
        t0 = np.zeros(n, dtype=np.int64)
        t1 = np.zeros(n, dtype=np.int64)
        unknown = ~(np.isfinite(c.s_lo) & np.isfinite(c.s_hi))
        # exact exit heading: CS and S paths carry the command; a chord of an exact row reflects it
        line = c.kind != E.KIND_C
        chord = np.zeros(n, dtype=bool)
        if exact_rows:
            chord = (c.kind == E.KIND_C) & (a == SIDE_INDEX[side])
        lm = np.nonzero(free & line)[0]
        hidx[lm] = L.cmd_hidx[k[lm], a[lm]]
        for m in np.nonzero(free & chord)[0]:
            hidx[m] = L.chord_hidx(int(rbid[c.row[m]]), heads[c.row[m]])
        sel_ex = free & (line | chord)
        code[sel_ex] = np.where(hidx[sel_ex] >= 0, T_RECT1, T_UNKNOWN)  # -1 never expected: the headings are closed
        hidx[hidx < 0] = 0
        # chords: the exit lies strictly beyond the source range's trailing end
        back = (c.kind == E.KIND_C) & (a == SIDE_INDEX[side])
        direction = np.where(c.turn == E.TURN_L, CHORD_DIRECTION[side][0], CHORD_DIRECTION[side][1])
        up = back & (direction > 0)
        down = back & (direction < 0)
        row_lo, row_hi = src_s[0][c.row], src_s[1][c.row]

        def clip_chords(edges, sel):
            i_up = np.nonzero(sel & up)[0]
            k0[i_up] = np.maximum(k0[i_up], np.searchsorted(edges[1:], row_lo[i_up], side="right"))
            i_dn = np.nonzero(sel & down)[0]
            k1[i_dn] = np.minimum(k1[i_dn], np.searchsorted(edges[:-1], row_hi[i_dn], side="left") - 1)
            # an empty range (never expected: the row itself lies there) keeps the row's own box
            bad = np.nonzero(sel & back & (k1 < k0))[0]
            if len(bad):
                k0[bad], k1[bad] = _index_range(edges, row_lo[bad], row_hi[bad])

        sel = free & (code == T_RECT1)
        if sel.any():
            k0[sel], k1[sel] = _index_range(L.line_edges, c.s_lo[sel], c.s_hi[sel])
            clip_chords(L.line_edges, sel & ~unknown)
        sel2 = free & (code == T_RECT2)
        if sel2.any():
            idx = np.nonzero(sel2)[0]
            k0[idx], k1[idx] = _index_range(L.s_edges, c.s_lo[idx], c.s_hi[idx])
            clip_chords(L.s_edges, sel2 & ~unknown)
            hl, hh = c.h_lo[idx].copy(), c.h_hi[idx].copy()
            bad = ~(np.isfinite(hl) & np.isfinite(hh)) | (hh - hl >= 2 * np.pi)
            for aa in range(4):
                sub = np.nonzero(a[idx] == aa)[0]
                if not len(sub):
                    continue
                tside = SIDES[aa].opposite
                he = L.h_edges[tside]
                lo_r, hi_r = he[0], he[-1]
                hl[sub], hh[sub] = _into_range(hl[sub], hh[sub], lo_r)
                t0[idx[sub]], t1[idx[sub]] = _index_range(he, hl[sub], hh[sub])
                full = bad[sub] | (hh[sub] < lo_r) | (hl[sub] > hi_r)
                t0[idx[sub][full]] = 0
                t1[idx[sub][full]] = st.heading_boxes - 1
            k0[idx[bad]] = 0
            k1[idx[bad]] = st.s_boxes - 1
        # an unbounded position enclosure: every box of the exit border (the exit side itself is known)
        u1 = unknown & (code == T_RECT1)
        k0[u1], k1[u1] = 0, st.line_boxes - 1
        u2 = unknown & (code == T_RECT2)
        k0[u2], k1[u2], t0[u2], t1[u2] = 0, st.s_boxes - 1, 0, st.heading_boxes - 1
        out = {
            "bid": bid, "src": rloc[c.row], "group": c.turn.astype(np.int64), "code": code, "tgt": np.where(free, tgt, -1),
            "hidx": hidx, "k0": k0, "k1": k1, "t0": t0, "t1": t1,
        }
        # possible touch of an obstacle vertex at an end of the exit side
        v0 = L.vertex[k, a, 0] & (c.s_lo <= 0) & ~(up & ~unknown)
        v1 = L.vertex[k, a, 1] & (c.s_hi >= L.T.d_float) & ~(down & ~unknown)
        vm = np.nonzero((v0 | v1 | (unknown & (L.vertex[k, a].any(axis=1)))) & (code != T_UNSAFE))[0]
        if len(vm):
            z = np.zeros(len(vm), dtype=np.int64)
            extra = {"bid": bid[vm], "src": rloc[c.row[vm]], "group": z + GROUP_VERTEX, "code": z + T_UNSAFE, "tgt": z - 1,
                     "hidx": z, "k0": z, "k1": z, "t0": z, "t1": z}
            out = {key: np.concatenate([out[key], extra[key]]) for key in out}
        return out

    # ---- evaluation of one cell's boxes (its four entry borders) against the current sets
    def _edge_counts(self, ed: Edges, which: str) -> np.ndarray:
        """Per RECT edge (rows ``[0, n_rect)``): how many boxes of its exit range are in the ``which``
        sets (compare with ``ed.area``)."""
        sat, pre = self.sums[which]
        S2, S1 = sat.reshape(-1), pre.reshape(-1)  # views: the tables as _store keeps them
        n2, n = ed.n_r2, ed.n_rect
        i0, i1, w = ed.i0[:n2], ed.i1[:n2], ed.w[:n2]
        c2 = S2.take(i1) - S2.take(i0 + w) - S2.take(i1 - w) + S2.take(i0)
        c1 = S1.take(ed.i1[n2:n]) - S1.take(ed.i0[n2:n])
        return np.concatenate([c2, c1])

    def _eval_outer(self, k: int) -> np.ndarray:
        """Boxes with an edge into the obstacle, unknown, or meeting the outer sets: ``(4, nbox)``, per
        entry side of cell ``k``."""
        ed = self.edges[k]
        cnt = self._edge_counts(ed, "outer")
        hit = np.bincount(ed.src[:ed.n_rect][cnt > 0], minlength=len(ed.or_box)) > 0
        return (hit | ed.outer_base).reshape(4, -1)

    def _eval_inner(self, k: int) -> np.ndarray:
        """Boxes with edges, all of which (all of one turn, for a tie under "both") lead into the obstacle
        or lie inside the inner sets: ``(4, nbox)``, per entry side of cell ``k``."""
        ed = self.edges[k]
        cnt = self._edge_counts(ed, "inner")
        area = ed.area
        nbox = len(ed.or_box)
        src_r = ed.src[:ed.n_rect]
        inner = ed.inner_open & (np.bincount(src_r[cnt != area], minlength=nbox) == 0)
        if ed.or_box.any():
            ok = np.ones(len(ed.src), dtype=bool)
            ok[:ed.n_rect] = cnt == area
            code_s = ed.code[ed.n_rect:]
            ok[ed.n_rect:] = code_s == T_UNSAFE
            real = ed.group != GROUP_VERTEX
            out = inner & ~ed.or_box
            for g in (E.TURN_L, E.TURN_R):
                sel = real & (ed.group == g)
                bg = np.bincount(ed.src[sel & ~ok], minlength=nbox)
                hg = np.bincount(ed.src[sel], minlength=nbox)
                out |= ed.or_box & (hg > 0) & (bg == 0)
            inner = out
        return inner.reshape(4, -1)

    def _store(self, bid: int, flat: np.ndarray, which: str) -> bool:
        st = self.L.st
        S2, S1 = (self.S2o, self.S1o) if which == "outer" else (self.S2i, self.S1i)
        n2 = st.s_boxes * st.heading_boxes
        new2 = flat[:n2].reshape(st.s_boxes, st.heading_boxes)
        new1 = flat[n2:].reshape(2, st.line_boxes)
        grew = bool((new2 & ~S2[bid]).any() or (new1 & ~S1[bid]).any())
        if grew:
            S2[bid] |= new2
            S1[bid] |= new1
            self._refresh_sums(which, bid)
        return grew

    def _refresh_sums(self, which: str, bid) -> None:
        """Recompute the summed-area tables and line prefix sums of set ``which`` on border ``bid`` (an
        index, or ``slice(None)`` for every border) from the sets."""
        S2, S1 = (self.S2o, self.S1o) if which == "outer" else (self.S2i, self.S1i)
        sat, pre = self.sums[which]
        sat[bid, 1:, 1:] = S2[bid].cumsum(axis=-2).cumsum(axis=-1)
        pre[bid, :, 1:] = S1[bid].cumsum(axis=-1)

    def load_sets(self, outer2, outer1, inner2, inner1, proved) -> None:
        """Put saved sets back (:mod:`vfexact.verify.saved`): the outer and inner sets of every border,
        their sums, and the cells the box proof proved safe."""
        self.S2o[:], self.S1o[:], self.S2i[:], self.S1i[:] = outer2, outer1, inner2, inner1
        self.proved[:] = proved
        for which in ("outer", "inner"):
            self._refresh_sums(which, slice(None))

    def _upstream(self, bid: int) -> int | None:
        """The free cell whose exit is directed border ``bid`` (the cell behind it), or None."""
        L = self.L
        k, a = divmod(bid, 4)
        i, j = L.T.cells[k]
        di, dj = SIDES[a].outward
        return L.T.index.get((i + di, j + dj))

    def run(self, which: str, seeds: set[int]):
        """Iterate the ``which`` sets to their fixed point from the cells ``seeds``: a worklist of
        cells, in rounds; a border that grew wakes the cell behind it."""
        ev = self._eval_outer if which == "outer" else self._eval_inner
        work = set(seeds)
        rounds = 0
        while work:
            if self.budget.exceeded(f"propagation ({which})"):
                self.complete = False  # the sets are not a fixed point: they prove nothing safe
                break
            rounds += 1
            batch = sorted(work)
            work.clear()
            self.ensure(batch)
            for k in batch:
                self.stats["cell_evaluations"] += 1
                new = ev(k)
                for a in range(4):
                    bid = 4 * k + a
                    if self._store(bid, new[a], which):
                        u = self._upstream(bid)
                        if u is not None:
                            work.add(u)
            if self.progress:
                self.progress(which, rounds, len(self.needed), len(work))
        self.stats["rounds_" + which] = rounds

    def check_inductive(self) -> bool:
        """Re-evaluate every mapped border: the outer sets must not grow (Obs ∪ pre(O) ⊆ O)."""
        st = self.L.st
        n2 = st.s_boxes * st.heading_boxes
        for k in sorted(c for c in self.edges if c in self.needed):
            new = self._eval_outer(k)
            for a in range(4):
                bid = 4 * k + a
                if (new[a, :n2].reshape(st.s_boxes, st.heading_boxes) & ~self.S2o[bid]).any():
                    return False
                if (new[a, n2:].reshape(2, st.line_boxes) & ~self.S1o[bid]).any():
                    return False
        # borders never mapped: all their exits lead to empty outer sets and touch nothing
        L = self.L
        for k in range(L.nc):
            if k in self.needed:
                continue
            if L.touches[k]:
                return False
            for a in range(4):
                tb = L.target_bid[k, a]
                if tb >= 0 and (self.S2o[tb].any() or self.S1o[tb].any()):
                    return False
        return True
