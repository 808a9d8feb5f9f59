"""The directed borders of a scenario: their box grids, exact-heading lines and neighbourhoods."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .. import engine as E
from ..turnrule import reflect_deg
from ..geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from ..scenario import CellKind, Outside, Scenario

from .codes import SIDES, SIDE_INDEX, T_SAFE, T_UNSAFE, _AXIS_OUT

if TYPE_CHECKING:
    from .settings import VerifySettings


class Layout:
    """Directed borders (4 per free cell), their box grids and exact headings, and neighbourhoods."""

    def __init__(self, sc: Scenario, st: VerifySettings):
        self.sc = sc
        self.st = st
        self.T = E.CellTable(sc)
        T = self.T
        self.nc = len(T.cells)
        self.nb = 4 * self.nc
        d = T.d_exact
        df = float(d)
        self.s_edges = np.linspace(0.0, df, st.s_boxes + 1)
        self.s_edges[-1] = df if Fraction(df) >= d else np.nextafter(df, np.inf)
        self.line_edges = np.linspace(0.0, df, st.line_boxes + 1)
        self.line_edges[-1] = self.s_edges[-1]
        self.h_edges = {}
        for side in SIDES:
            lo, hi = HEADING_RANGE_DEG[side]
            a, b = lo * math.pi / 180, hi * math.pi / 180
            e = np.linspace(a, b, st.heading_boxes + 1)
            e[0] = np.nextafter(a, -np.inf)
            e[-1] = np.nextafter(b, np.inf)
            self.h_edges[side] = e
        # exact headings per directed border
        self.heads: list[list[Fraction]] = []
        for k, (i, j) in enumerate(T.cells):
            for side in SIDES:
                self.heads.append(self._exact_headings(i, j, side))
        # the same, tabulated for the follower: radian enclosures, turn masks, tie under "both"
        self.head_lo = np.zeros((self.nb, 2))
        self.head_hi = np.zeros((self.nb, 2))
        self.head_mask = np.zeros((self.nb, 2), dtype=np.int64)
        for bid, hs in enumerate(self.heads):
            if not hs:
                continue
            self.head_lo[bid, :len(hs)], self.head_hi[bid, :len(hs)] = T.ops.bounds(E.deg_enclosure(T.ops, hs))
            for h, q in enumerate(hs):
                self.head_mask[bid, h] = E.exact_turn_mask(T, bid // 4, q)
        # both turns at once: a tie under "both" (the only rule that admits two)
        self.head_or = self.head_mask == (1 << E.TURN_L) | (1 << E.TURN_R)
        # neighbours: target code and border per (cell, exit side); vertex danger per (cell, side, end)
        self.target = np.zeros((self.nc, 4), dtype=np.int64)  # T_UNSAFE / T_SAFE / -1 (free)
        self.target_bid = np.full((self.nc, 4), -1, dtype=np.int64)
        self.vertex = np.zeros((self.nc, 4, 2), dtype=bool)
        self.touches = np.zeros(self.nc, dtype=bool)
        for k, (i, j) in enumerate(T.cells):
            for a, side in enumerate(SIDES):
                di, dj = side.outward
                kind = self._kind(i + di, j + dj)
                if kind == "free":
                    self.target[k, a] = -1
                    self.target_bid[k, a] = 4 * T.index[(i + di, j + dj)] + SIDE_INDEX[side.opposite]
                else:
                    self.target[k, a] = T_UNSAFE if kind == "bad" else T_SAFE
                    if kind == "bad":
                        self.touches[k] = True
                for end in (0, 1):
                    vx, vy = _vertex(i, j, side, end)
                    bad = any(self._kind(ci, cj) == "bad" for ci, cj in ((vx - 1, vy - 1), (vx, vy - 1), (vx - 1, vy), (vx, vy)))
                    self.vertex[k, a, end] = bad
                    self.touches[k] |= bad

        # index of the command of cell k on the exact-heading lines of the border it leaves through side a
        self.cmd_hidx = np.full((self.nc, 4), -1, dtype=np.int64)
        for k in range(self.nc):
            for a, side in enumerate(SIDES):
                tb = self.target_bid[k, a]
                if tb >= 0:
                    h = normalise_on_side(side.opposite, T.theta_c[k])
                    if h in self.heads[tb]:
                        self.cmd_hidx[k, a] = self.heads[tb].index(h)
        # per (cell, exit side): whether the command is the side's outward normal, and the side's line
        # (x = i d or (i + 1) d, y = j d or (j + 1) d) as floats rounded outward
        self.cmd_out = np.zeros((self.nc, 4), dtype=bool)
        self.side_line = np.zeros((self.nc, 4, 2))
        for k, (i, j) in enumerate(T.cells):
            for a, side in enumerate(SIDES):
                self.cmd_out[k, a] = T.theta_c[k] == _AXIS_OUT[side]
                base, far = (i, side is Side.E) if side in (Side.W, Side.E) else (j, side is Side.N)
                self.side_line[k, a] = _enclose((base + far) * d)
        self._chord: dict = {}

    def _kind(self, i, j) -> str:
        sc = self.sc
        if not (0 <= i < sc.nx and 0 <= j < sc.ny):
            return "bad" if sc.outside is Outside.OBSTACLE else "safe"
        kd = sc.kind(i, j)
        if kd is CellKind.FREE:
            return "free"
        return "bad" if kd is CellKind.OBSTACLE else "safe"

    def _exact_headings(self, i, j, side: Side) -> list[Fraction]:
        sc = self.sc
        lo, hi = HEADING_RANGE_DEG[side]
        out: list[Fraction] = []
        di, dj = side.outward
        ui, uj = i + di, j + dj
        if 0 <= ui < sc.nx and 0 <= uj < sc.ny and sc.kind(ui, uj) is CellKind.FREE:
            h = normalise_on_side(side, Fraction(sc.heading(ui, uj)))
            if lo < h < hi:
                out.append(h)
        q = Fraction(sc.heading(i, j))
        h = normalise_on_side(side, reflect_deg(q, side.horizontal))
        if lo < h < hi and h not in out:
            out.append(h)
        return out


    def chord_hidx(self, bid: int, q: Fraction) -> int:
        """Index of the reflection of exact heading ``q`` (entering across border ``bid``) on the border back out."""
        key = (bid, q)
        hit = self._chord.get(key)
        if hit is None:
            k, a = divmod(bid, 4)
            side = SIDES[a]
            tb = int(self.target_bid[k, a])
            hit = -1
            if tb >= 0:
                h = normalise_on_side(side.opposite, reflect_deg(q, side.horizontal))
                hit = self.heads[tb].index(h) if h in self.heads[tb] else -1
            self._chord[key] = hit
        return hit

    def n2(self) -> int:
        return self.st.s_boxes * self.st.heading_boxes

    def nbox(self) -> int:
        return self.n2() + 2 * self.st.line_boxes


def _enclose(q: Fraction) -> tuple[float, float]:
    """The tightest float interval containing the rational ``q``."""
    f = float(q)
    fq = Fraction(f)
    if fq == q:
        return (f, f)
    return (f, float(np.nextafter(f, np.inf))) if fq < q else (float(np.nextafter(f, -np.inf)), f)


def _vertex(i, j, side: Side, end: int) -> tuple[int, int]:
    """Grid point of end 0 (west/south) or 1 of a cell's side."""
    if side is Side.W:
        return (i, j + end)
    if side is Side.E:
        return (i + 1, j + end)
    if side is Side.S:
        return (i + end, j)
    return (i + end, j + 1)


def _into_range(lo: np.ndarray, hi: np.ndarray, base: float):
    """Shift heading enclosures (radians) by whole turns so that their midpoints lie in [base, base + 2 pi).

    The shift ``k * 2 pi`` is formed in floats, so where ``k != 0`` the ends
    are moved outward by a margin that covers the error of ``fl(2 pi) * k``
    and of the subtraction (``|shift| * 2**-48`` plus two ulps); where no
    shift is needed the enclosure is returned unchanged.  Unbounded
    enclosures are left as they are.
    """
    mid = (lo + hi) / 2
    ok = np.isfinite(mid)
    shift = np.where(ok, np.floor((np.where(ok, mid, base) - base) / (2 * np.pi)), 0) * 2 * np.pi
    moved = shift != 0
    pad = np.where(moved, np.abs(shift) * 2.0**-48, 0.0)
    new_lo = np.where(moved, np.nextafter(np.nextafter(lo - shift - pad, -np.inf), -np.inf), lo)
    new_hi = np.where(moved, np.nextafter(np.nextafter(hi - shift + pad, np.inf), np.inf), hi)
    return new_lo, new_hi


def _sub_edges(edges: np.ndarray, m: int) -> np.ndarray:
    """``(n, m + 1)`` edges of every interval ``[edges[k], edges[k+1]]`` cut into ``m`` parts; the ends
    are the interval's own (so the parts cover it exactly) and inner cuts are shared by neighbours."""
    lo, hi = edges[:-1, None], edges[1:, None]
    out = lo + (hi - lo) * (np.arange(m + 1)[None, :] / m)
    out[:, 0] = edges[:-1]
    out[:, -1] = edges[1:]
    return out


def _index_range(edges: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Boxes [edges[k], edges[k+1]] meeting [lo, hi] (closed), clipped to the grid."""
    n = len(edges) - 1
    k0 = np.searchsorted(edges[1:], lo, side="left")
    k1 = np.searchsorted(edges[:-1], hi, side="right") - 1
    k0 = np.clip(k0, 0, n - 1)
    k1 = np.clip(k1, 0, n - 1)
    return k0, np.maximum(k1, k0)
