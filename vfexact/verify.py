"""Exact, certified verification of a whole policy: ``vfexact.verify``.

What is computed
----------------
For every directed border ``b`` into a free cell (docs/model.md, "Border
coordinates") the set ``B_b`` of configurations ``(s, θ)`` whose continuation
reaches the obstacle is enclosed by two certified sets of boxes
(:class:`BorderTube`):

* the **outer** set ``O_b`` (every configuration of ``B_b`` lies in a box of
  ``O_b``: a configuration in no outer box is *proved safe*), and
* the **inner** set ``I_b`` (every configuration in a box of ``I_b`` is *proved
  unsafe*).

Boxes are a ``s_boxes x heading_boxes`` grid of the border's ``(s, θ)``
rectangle (2-D part) and, for each of the at most two exact headings that can
arrive on the border (the command of the cell behind it, after a completed
turn, and the reflection of the command of the cell ahead, after a chord back
through the border), ``line_boxes`` segments of that line (1-D part): paths
that complete their turn carry the command exactly, so those sets are kept on
their lines, never as thin slabs, and ties and straight flight on them are
decided exactly.

Propagation
-----------
The image of every box under its cell is enclosed with the closed-form
kernels on outward-rounded intervals (:mod:`vfexact.engine`): a list of
candidate continuations, each with its exit border and an enclosure of the
exit, covering every configuration in the box.  Then

* ``O`` is the **least fixed point** of ``O_b = {box : some candidate reaches
  the obstacle (or may touch it at a vertex), or its exit enclosure meets
  O}``, computed by a worklist from the cells next to the obstacle, each cell
  re-evaluated only when a set on one of its exit borders grew.  The box
  lattice is finite, so the iteration stops after finitely many steps; its
  result satisfies ``Obs ∪ pre(O) ⊆ O`` (it is an inductive
  over-approximation: a configuration that reaches the obstacle after ``n``
  crossings lies in ``O`` by induction on ``n``), which a final pass checks
  explicitly.  Trajectories that circulate forever without reaching the
  obstacle never enter ``O`` unless the boxes are too coarse to separate them,
  so loops are safe, not undecided, wherever the resolution allows.
* ``I`` is the least fixed point of ``I_b = {box : every candidate certainly
  reaches the obstacle, or its exit enclosure lies in I}`` (for a tie under
  ``tie = "both"`` on an exact heading: every candidate of one of the two
  turns).  ``I ⊆ B``.

Verdicts and queries
--------------------
``classify`` follows each configuration forward on point intervals, crossing
after crossing, until it reaches the obstacle (unsafe), a goal or the exit
(safe), or a border where its enclosure lies outside ``O`` (safe) or inside
``I`` (unsafe); only configurations that stay in the band ``O \\ I`` for
``max_crossings`` crossings, or meet a measure-zero event (a tangency, a
vertex) that the enclosures cannot decide, are "undecided".  A cell is
*unsafe* when it has a witness: a configuration in it that ``classify``
proves unsafe, re-checked by the 50-digit reference simulator; *safe* when
it does not touch the obstacle and ``O`` is empty on every directed border
leading out of it, or every outer box and segment there is proved safe by
following it as a set (the box proof, :func:`_box_proofs`); otherwise
*undecided* (never reported safe).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from fractions import Fraction
from pathlib import Path
from typing import Callable, Iterable, NamedTuple

import numpy as np

from . import engine as E
from .errors import InputError
from .budget import Budget
from .turnrule import reflect_deg
from .geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from .scenario import CellKind, Outside, Scenario, Tie, exact_text
from .verdicts import Verdict, as_points, cell_table, kind_grid, predecide, result_html, result_repr

__all__ = ["VerifySettings", "VerifyResult", "Witness", "BorderTube", "CellReport", "UnsafeFraction", "Verdict",
           "verify", "SCHEMA"]

SCHEMA = "vfexact.verify/2"

SIDES = E.SIDES
SIDE_INDEX = E.SIDE_INDEX
# target codes of an edge
T_UNSAFE, T_SAFE, T_UNKNOWN, T_RECT2, T_RECT1 = 0, 1, 2, 3, 4
GROUP_VERTEX = 3


@dataclass(frozen=True)
class VerifySettings:
    """Resolution and budgets of :func:`verify`.

    ``s_boxes`` x ``heading_boxes``: the grid of the 2-D part on every border;
    ``line_boxes``: segments per exact-heading line.  Finer grids tighten the
    outer set (fewer undecided cells and samples) at a quadratic cost.
    ``image_split``: every 2-D box is mapped as ``image_split`` x
    ``image_split`` sub-boxes, each with its own exit enclosure (the union of
    their images is a much tighter cover of the box's image than one product
    enclosure, which loses the correlation between exit position and heading);
    the sets keep the box grid.  ``max_crossings``: border crossings :meth:`VerifyResult.classify` follows
    before it answers "undecided".  ``samples_per_cell``: uniform samples per
    free cell for the unsafe-fraction estimate and the witness search
    (reproducible from ``seed``).  ``confidence``: of the unsafe-fraction
    bounds (Clopper–Pearson).  ``max_seconds`` (wall time) and ``max_memory_mb`` (resident memory of
    each process, MB): budgets of the run (``None``: unbounded); a run that reaches one stops cleanly
    and reports what it has proved so far (:attr:`VerifyResult.stopped`), leaving the rest undecided.
    """

    s_boxes: int = 32
    heading_boxes: int = 32
    line_boxes: int = 256
    image_split: int = 2
    max_crossings: int = 400
    samples_per_cell: int = 256
    seed: int = 0
    confidence: float = 0.99
    max_seconds: float | None = 3600.0
    max_memory_mb: float | None = 8000.0

    def __post_init__(self):
        for name in ("s_boxes", "heading_boxes", "line_boxes", "image_split", "max_crossings"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{name} must be a positive integer, got {v!r}")
        if isinstance(self.samples_per_cell, bool) or not isinstance(self.samples_per_cell, int) or self.samples_per_cell < 0:
            raise InputError(f"samples_per_cell must be a non-negative integer, got {self.samples_per_cell!r}")
        if not (0 < self.confidence < 1):
            raise InputError(f"confidence must lie in (0, 1), got {self.confidence!r}")
        for name in ("max_seconds", "max_memory_mb"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < math.inf):
                raise InputError(f"{name} must be a positive number or None, got {v!r}")

    @classmethod
    def from_tolerance(cls, tol: float, **kw) -> "VerifySettings":
        """Boxes no wider than ``tol`` times the cell size in position and ``tol`` times 180 degrees in heading."""
        if not (isinstance(tol, (int, float)) and 0 < tol <= 1):
            raise InputError(f"tolerance must be a number in (0, 1], got {tol!r}")
        n = max(1, math.ceil(1 / tol - 1e-12))
        return cls(s_boxes=n, heading_boxes=n, line_boxes=8 * n, **kw)


@dataclass
class Witness:
    """A configuration in an unsafe cell and its trajectory to the obstacle."""

    cell: tuple[int, int]
    x: float
    y: float
    theta: float  # radians
    trajectory: object  # vfexact.sim.SimResult at 50 digits
    confirmed: bool
    theta_deg_exact: Fraction | None = None  # the exact heading, when the witness lies on an exact-heading line
    on_border: str | None = None  # the side of the cell the witness lies on (None: strictly inside)

    @property
    def theta_deg(self) -> float:
        """The heading in degrees in [0, 360) (``theta`` is the same heading in radians, not reduced)."""
        if self.theta_deg_exact is not None:
            return float(Fraction(self.theta_deg_exact) % 360)
        return _deg_0_360(self.theta)

    def __repr__(self) -> str:
        traj = self.trajectory
        outcome = traj.outcome.value if traj is not None else None
        exact = f" (exact {exact_text(Fraction(self.theta_deg_exact) % 360)} deg)" if self.theta_deg_exact is not None else ""
        where = f", on_border={self.on_border!r}" if self.on_border else ""
        passages = len(traj.pieces) if traj is not None else 0
        return (f"Witness(cell={self.cell}, x={self.x!r}, y={self.y!r}, theta={self.theta!r} rad = "
                f"{self.theta_deg:.6g} deg{exact}{where}, confirmed={self.confirmed}, outcome={outcome!r}, "
                f"passages={passages})")

    def to_dict(self) -> dict:
        traj = self.trajectory
        exact = Fraction(self.theta_deg_exact) % 360 if self.theta_deg_exact is not None else None
        return {
            "cell": list(self.cell),
            "x": self.x,
            "y": self.y,
            "theta_rad": self.theta,
            "theta_deg": self.theta_deg,
            "theta_deg_exact": exact_text(exact),
            "heading_exact": self.theta_deg_exact is not None,
            "on_border": self.on_border,
            "confirmed_by_simulation": self.confirmed,
            "outcome": traj.outcome.value if traj is not None else None,
            "trajectory": [p.to_dict() for p in traj.pieces] if traj is not None else [],
        }


# -- border layout ----------------------------------------------------------------------


class _Layout:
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
            self.head_lo[bid, :len(hs)], self.head_hi[bid, :len(hs)] = T.ops.bounds(E._deg_enclosure(T.ops, hs))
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


# -- edges: enclosed images of every box -------------------------------------------------------------


#: storage types of the edge arrays (the edges of every mapped cell are kept: most of verify's memory)
_EDGE_DTYPES = {"src": np.int32, "group": np.int8, "code": np.int8}


@dataclass
class _Edges:
    """The edges of one cell: every box of its four entry borders (entry side ``a``'s box ``q`` is
    source ``a * L.nbox() + q``) with its exit candidates.

    A RECT edge's exit range is stored as the flat indices, into the exit border's summed-area
    table (RECT2) or prefix sums (RECT1) in :attr:`_Propagator.sums`, of the range's lower and upper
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
    def build(cat: dict, or_box: np.ndarray, nbox: int, st: "VerifySettings", n_borders: int) -> "_Edges":
        """From the arrays of :meth:`_Propagator._compute` (exit border ``tgt``, box ranges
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
        return _Edges(**arrs, i0=i0, i1=i1, w=w, area=area, or_box=or_box, n_r2=n_r2, n_rect=n_rect,
                      outer_base=outer_base, inner_open=(have > 0) & (bad == 0))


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


#: per entry side, (left turn, right turn): +1 if a chord back to that side moves to larger s, else -1
_CHORD_DIRECTION = {Side.S: (-1, 1), Side.N: (1, -1), Side.W: (1, -1), Side.E: (-1, 1)}


# -- worker processes -------------------------------------------------------------------------------

#: fewest cells (images) or points (classify) worth sending to a worker process
_MIN_CHUNK_CELLS = 8
_MIN_CHUNK_POINTS = 4096
_MIN_CHUNK_SIMULATIONS = 16
#: what forked workers compute with: the parent's propagator, inherited at fork time
_FORKED: dict = {}


def _checked_points(points) -> np.ndarray:
    """``points`` as an ``(N, 3)`` float array of finite (x, y, theta), or :class:`InputError`."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError("points must be an (N, 3) array of numbers (x, y, theta)") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array of (x, y, theta), got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError("points must be finite numbers")
    return pts


def _usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _resolve_workers(workers: int | None, n_items: int, threshold: int = 150) -> int:
    """The number of processes: ``workers`` if given, else ``VFEXACT_WORKERS`` if set, else every
    usable CPU (at most 8) from ``threshold`` items (free cells, points) up and one below."""
    if workers is None:
        env = os.environ.get("VFEXACT_WORKERS")
        if env:
            try:
                workers = int(env)
            except ValueError:
                raise InputError(f"VFEXACT_WORKERS must be a positive integer, got {env!r}") from None
        else:
            # small maps are faster in one process than the fork and the transfer of the results
            return min(_usable_cpus(), 8) if n_items >= threshold else 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    return workers


class _Pool:
    """Forked worker processes that see the parent's propagator as it was when they started.

    Only where the ``fork`` start method exists; elsewhere :func:`_open_pool` enters as ``None`` and
    everything runs in the calling process.  Results do not depend on the split: every cell's
    images and every configuration's verdict are computed independently of the others.
    """

    def __init__(self, prop: "_Propagator", workers: int):
        import multiprocessing as mp

        _FORKED["prop"] = prop
        self.workers = workers
        self._pool = mp.get_context("fork").Pool(workers)

    def map(self, fn, chunks):
        return self._pool.map(fn, chunks, chunksize=1)

    def imap(self, fn, chunks):
        """Like :meth:`map`, results in order, each as soon as it and those before it are done."""
        return self._pool.imap(fn, chunks, chunksize=1)

    def __enter__(self) -> "_Pool":
        return self

    def __exit__(self, exc_type, exc, tb):
        # on an error (or an interrupt) the workers are stopped at once, else they finish and exit
        if exc_type is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()
        _FORKED.pop("prop", None)


def _open_pool(prop: "_Propagator", workers: int):
    """A :class:`_Pool` of ``workers`` processes, or ``contextlib.nullcontext()`` (entered as ``None``)
    for fewer than two or where ``fork`` does not exist."""
    import multiprocessing as mp

    if workers < 2 or "fork" not in mp.get_all_start_methods():
        return contextlib.nullcontext()
    return _Pool(prop, workers)


def _pool_images(cells: list[int]):
    P = _FORKED["prop"]
    P.edges, P.counts = {}, {}
    P._images(cells)
    return P.edges, P.counts


def _simulate_jobs(sc: Scenario, jobs: list) -> list:
    """The 50-digit trajectories of witness candidates ``(k, x, y, th, exact, on_border)`` (from the
    exact heading ``exact`` in degrees where it is given, else from ``th`` in radians)."""
    from .sim import simulate

    return [simulate(sc, x, y, theta_deg=exact, digits=50) if exact is not None else simulate(sc, x, y, th, digits=50)
            for (_, x, y, th, exact, _) in jobs]


def _pool_simulate(jobs):
    return _simulate_jobs(_FORKED["prop"].L.sc, jobs)


def _pool_classify(points, max_crossings: int):
    return _Follower(_FORKED["prop"]).classify(points, max_crossings)


def _classify_set_rows(F: "_Follower", rows: np.ndarray, max_crossings: int) -> np.ndarray:
    """:meth:`_Follower.classify_sets` of rows ``(bid, s_lo, s_hi, h_lo, h_hi, hidx)``: per row its
    verdict code and its work (:meth:`_Follower.follow`), as an ``(n, 2)`` array."""
    work = np.zeros(len(rows), dtype=np.int64)
    codes = F.classify_sets(rows[:, 0].astype(np.int64), rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4],
                            rows[:, 5].astype(np.int64), max_crossings, work)
    return np.column_stack([codes, work])


def _pool_classify_sets(rows, max_crossings: int):
    return _classify_set_rows(_Follower(_FORKED["prop"]), rows, max_crossings)


class _Propagator:
    def __init__(self, L: _Layout, progress: Callable | None = None, budget: Budget | None = None):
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
        self.edges: dict[int, _Edges] = {}  # per mapped cell
        # per mapped border: (rows mapped, candidates); cells the propagation asked for
        self.counts: dict[int, tuple[int, int]] = {}
        self.needed: set[int] = set()
        self.stats = {"rounds_outer": 0, "rounds_inner": 0, "cell_evaluations": 0, "boxes_mapped": 0, "candidates": 0}
        # boxes_mapped and candidates: filled in from the needed cells (mapped_stats)
        self.progress = progress
        self.pool: _Pool | None = None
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
        """The edges of the cells ``todo``: one :class:`_Edges` per cell, its four entry borders together
        (a cell's borders are evaluated together, against the same exit sets)."""
        nbox = self.L.nbox()
        per_side = [self._compute(side, [4 * k + a for k in todo]) for a, side in enumerate(SIDES)]
        for k in todo:
            cats = [per_side[a][4 * k + a] for a in range(4)]
            cat = {key: np.concatenate([c[0][key] + (a * nbox if key == "src" else 0) for a, c in enumerate(cats)])
                   for key in cats[0][0]}
            self.edges[k] = _Edges.build(cat, np.concatenate([c[1] for c in cats]), 4 * nbox, self.L.st, self.L.nb)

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
        direction fixed by the side and the turn (:data:`_CHORD_DIRECTION`): its exit position is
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
        direction = np.where(c.turn == E.TURN_L, _CHORD_DIRECTION[side][0], _CHORD_DIRECTION[side][1])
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
    def _edge_counts(self, ed: _Edges, which: str) -> np.ndarray:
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
            sat, pre = self.sums[which]
            sat[bid, 1:, 1:] = S2[bid].cumsum(axis=0).cumsum(axis=1)
            pre[bid, :, 1:] = S1[bid].cumsum(axis=1)
        return grew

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


# -- following configurations (classify) ---------------------------------------------------------

_UNSAFE, _SAFE, _UNDECIDED = 0, 1, 2
#: open continuations followed per configuration before the rest count as undecided
MAX_BRANCHES = 64
VERDICTS = ("unsafe", "safe", "undecided")


class _Tree:
    """AND/OR tree of continuations: AND where the enclosures do not decide which candidate is the
    true one (all must agree), OR at a tie under ``tie = "both"`` (either continuation may happen)."""

    def __init__(self, n: int):
        self.kind = [0] * n  # 0 leaf, 1 and, 2 or
        self.children: list[list[int] | None] = [None] * n
        self.value = [-1] * n
        self.root = list(range(n))
        # cycle leaves per root: (leaf, the node whose enclosure contains the leaf's)
        self.refs: dict[int, list[tuple[int, int]]] = {}
        self._root_np = np.zeros(0, dtype=np.int64)  # self.root as an array, extended as it grows

    def roots(self, nodes: np.ndarray) -> np.ndarray:
        """The roots of ``nodes`` (converting only the entries added since the last call)."""
        if len(self._root_np) < len(self.root):
            self._root_np = np.concatenate([self._root_np, np.asarray(self.root[len(self._root_np):], dtype=np.int64)])
        return self._root_np[nodes]

    def split(self, node: int, kind: int, m: int) -> list[int]:
        """Make leaf ``node`` a ``kind`` node (1 AND, 2 OR) with ``m`` new leaves; returns them."""
        self.split_many([node], kind, [m])
        return self.children[node]

    def split_many(self, nodes: list[int], kind: int, counts: list[int]) -> list[int]:
        """:meth:`split` of every node of ``nodes`` into ``counts`` children; returns each one's first
        child (its children are consecutive)."""
        first = []
        base = len(self.kind)
        for n, c in zip(nodes, counts):
            first.append(base)
            self.root.extend([self.root[n]] * c)
            self.kind[n] = kind
            self.children[n] = list(range(base, base + c))
            base += c
        total = base - len(self.kind)
        self.kind.extend([0] * total)
        self.children.extend([None] * total)
        self.value.extend([-1] * total)
        return first

    def evaluate(self, node: int) -> int:
        """The verdict of root ``node``.

        A cycle leaf (``refs``) starts as safe, which only ever counts when every node of the tree is
        safe (:meth:`_Follower._cycles`).  A leaf whose reference node is proved unsafe is unsafe: an
        unsafe value never rests on a cycle leaf's tentative "safe" (safe children cannot make an AND
        or an OR unsafe), so it holds for every configuration in the reference's enclosure, which
        contains the leaf's.  Repeated until no leaf changes; each unsafe value so derived rests on
        values derived before it.
        """
        res = self._values(node)
        refs = self.refs.get(node)
        while refs:
            changed = False
            for leaf, ref in refs:
                if res.get(ref) == _UNSAFE and self.value[leaf] != _UNSAFE:
                    self.value[leaf] = _UNSAFE
                    changed = True
            if not changed:
                break
            res = self._values(node)
        return res[node]

    def _values(self, node: int) -> dict[int, int]:
        stack = [(node, False)]
        res: dict[int, int] = {}
        while stack:
            nd, done = stack.pop()
            if self.kind[nd] == 0:
                v = self.value[nd]
                res[nd] = _UNDECIDED if v < 0 else v
                continue
            ch = self.children[nd]
            if not done:
                stack.append((nd, True))
                stack.extend((c, False) for c in ch)
                continue
            vals = [res[c] for c in ch]
            if self.kind[nd] == 1:
                v = vals[0] if all(x == vals[0] for x in vals) else _UNDECIDED
            else:
                v = _UNSAFE if _UNSAFE in vals else (_SAFE if all(x == _SAFE for x in vals) else _UNDECIDED)
            res[nd] = v
        return res


@dataclass
class _Branches:
    node: np.ndarray
    bid: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    h_lo: np.ndarray
    h_hi: np.ndarray
    hidx: np.ndarray  # -1: numeric heading
    # the circle the branch arrived on: turn (-1: none, e.g. after a completed turn) and an enclosure
    # of its centre in map coordinates (NaN when there is none)
    g: np.ndarray
    cx_lo: np.ndarray
    cx_hi: np.ndarray
    cy_lo: np.ndarray
    cy_hi: np.ndarray
    # exact values known under the branch's hypotheses, as indices into the follower's table of
    # rationals (-1: not known exactly): the centre's coordinates and the position ``s``
    qcx: np.ndarray
    qcy: np.ndarray
    qs: np.ndarray
    # a numeric-heading branch whose heading is known exactly although it has no exact-heading line
    # on its border: index into the follower's table of headings (Fraction degrees, on the side), -1 none
    qh: np.ndarray
    # on an exact heading th off the axes: the form of the line's offset -sin(th) x + cos(th) y (qn);
    # on a circle: the form of its centre's offset on the normal of a heading, (th, form) (qcn)
    qn: np.ndarray
    qcn: np.ndarray

    FIELDS = ("node", "bid", "s_lo", "s_hi", "h_lo", "h_hi", "hidx", "g", "cx_lo", "cx_hi", "cy_lo", "cy_hi",
              "qcx", "qcy", "qs", "qh", "qn", "qcn")
    INT_FIELDS = ("node", "bid", "hidx", "g", "qcx", "qcy", "qs", "qh", "qn", "qcn")

    @staticmethod
    def make(parts: list[dict]) -> "_Branches":
        parts = [p for p in parts if len(p["node"])]
        if not parts:
            return _Branches(*(np.zeros(0, dtype=np.int64 if f in _Branches.INT_FIELDS else float) for f in _Branches.FIELDS))
        cols = []
        for f in _Branches.FIELDS:
            col = []
            for p in parts:
                v = p.get(f)
                col.append(np.asarray(v) if v is not None else _no_circles(len(p["node"]))[f])
            cols.append(np.concatenate(col))
        return _Branches(*cols)

    def take(self, idx) -> "_Branches":
        return _Branches(*(getattr(self, f)[idx] for f in self.FIELDS))

    def __len__(self):
        return len(self.node)


def _merge_same_target(idx, code, nb, hidx, cands, h_lo, h_hi, qs, qn):
    """Candidates of one row (only one of which is the true continuation) that continue on the same
    border with the same exact heading and overlapping positions are replaced by one with the hull
    of their enclosures: the true state lies in it (coincidences such as a turn that completes
    exactly on a border give two candidates for one state).  An exact position ``qs`` (or line
    offset ``qn``) survives a merge only when every merged candidate has it."""
    keep, hull, seen = [], {}, {}
    for m in idx:
        m = int(m)
        if code[m] != 3:
            keep.append(m)
            continue
        key = (int(nb[m]), int(hidx[m]))
        first = seen.get(key)
        if hidx[m] >= 0 and first is not None and cands.s_lo[m] <= hull[first][1] and hull[first][0] <= cands.s_hi[m]:
            a = hull[first]
            hull[first] = (min(a[0], cands.s_lo[m]), max(a[1], cands.s_hi[m]), np.fmin(a[2], h_lo[m]),
                           np.fmax(a[3], h_hi[m]), a[4] if a[4] == qs[m] else -1, a[5] if a[5] == qn[m] else -1)
            continue
        # numeric headings, a first candidate, or disjoint positions: separate continuations
        if first is None:
            seen[key] = m
        hull[m] = (cands.s_lo[m], cands.s_hi[m], h_lo[m], h_hi[m], int(qs[m]), int(qn[m]))
        keep.append(m)
    return np.array(keep, dtype=np.int64), hull


def _two_diff(a: np.ndarray, b: np.ndarray):
    """``a - b`` rounded to nearest and its exact rounding error (Knuth's TwoSum, exact without overflow)."""
    s = a - b
    bv = s - a
    av = s - bv
    err = (a - av) - (b + bv)
    return s, err


_CIRCLE_FIELDS = ("cx_lo", "cx_hi", "cy_lo", "cy_hi")


_EXACT_FIELDS = ("qcx", "qcy", "qs", "qh", "qn", "qcn")
# crossings followed before new unknowns are introduced for exact headings off the axes (loops are long)
_OFFSET_UNKNOWNS_AFTER = 6
# exact (sin, cos) of the headings on the axes, degrees
_AXIS_SINCOS = {Fraction(0): (0, 1), Fraction(90): (1, 0), Fraction(180): (0, -1), Fraction(270): (-1, 0)}
# the heading (degrees) of a perpendicular exit through each side
_AXIS_OUT = {Side.E: Fraction(0), Side.N: Fraction(90), Side.W: Fraction(180), Side.S: Fraction(270)}
_EXTRA_FIELDS = ("g",) + _CIRCLE_FIELDS + _EXACT_FIELDS


def _drop_ruled_out(circ: dict, cands: E.Candidates, code, nb, hidx, h_lo, h_hi):
    """The candidates :meth:`_Follower._circles` did not rule out (``circ["drop"]``), with their arrays
    (``circ`` is filtered in place)."""
    drop = circ.pop("drop", None)
    if drop is None or not drop.any():
        return cands, code, nb, hidx, h_lo, h_hi
    keep = np.nonzero(~drop)[0]
    for f in list(circ):
        circ[f] = circ[f][keep]
    cands = E.Candidates(*(getattr(cands, f)[keep] for f in E._CAND_FIELDS))
    return cands, code[keep], nb[keep], hidx[keep], h_lo[keep], h_hi[keep]


def _no_circles(n: int) -> dict:
    """Circle and exact fields of ``n`` rows that know no circle (turn -1, centre NaN) and no exact value."""
    return {"g": np.full(n, -1, dtype=np.int64), **{f: np.full(n, np.nan) for f in _CIRCLE_FIELDS},
            **{f: np.full(n, -1, dtype=np.int64) for f in _EXACT_FIELDS}}


def _interned(values: list, index: dict, key) -> int:
    """The index of ``key`` in the table ``values`` (appended if new; ``index`` maps keys to indices)."""
    hit = index.get(key)
    if hit is None:
        hit = index[key] = len(values)
        values.append(key)
    return hit


def _circle_within(c, ref) -> bool:
    """Whether the circle knowledge ``c`` of a branch is at least that of a recorded node ``ref``:
    the node's subtree was followed with its centre enclosure (for its turn), so its verdict holds for
    the configurations of its enclosure whose centre for that turn lies in it, and only for those with
    the same exact values (centre coordinates ``qcx``, ``qcy``, centre offset ``qcn``) where it had any."""
    if ref[0] < 0:
        return True
    return (c[0] == ref[0] and ref[1] <= c[1] and c[2] <= ref[2] and ref[3] <= c[3] and c[4] <= ref[4]
            and all(r < 0 or x == r for x, r in zip(c[5:], ref[5:])))


class _Follower:
    def __init__(self, prop: _Propagator):
        self.P = prop
        self.L = prop.L
        sc, T = self.L.sc, self.L.T
        # free-cell index per grid cell (-1: not free), for the vectorised interior lookup
        self._kgrid = np.full((sc.nx, sc.ny), -1, dtype=np.int64)
        for (i, j), k in T.index.items():
            self._kgrid[i, j] = k
        # i * d is exact in float for every grid index when d is a float M * 2**e with |M| * n < 2**53
        d = T.d_exact
        df = float(d)
        self._d_float = None
        if Fraction(df) == d and df > 0:
            mant = Fraction(df)
            while mant.denominator > 1:
                mant *= 2
            while mant.numerator % 2 == 0:
                mant /= 2
            if abs(mant.numerator) * (max(sc.nx, sc.ny) + 2) < 2**53:
                self._d_float = df
        # the exact values the branches carry (qcx, qcy, qs index this table): affine forms
        # (sym, coef, off) = coef * S + off in one unknown S, the true position of the branch that
        # introduced symbol ``sym`` (sym -1: the rational ``off``)
        self._qv: list[tuple] = []
        self._qi: dict[tuple, int] = {}
        # per unknown: the enclosure of its value (None for line offsets, which are not enclosed) and
        # its home, the (bid, hidx, node) of the branch whose true position (or line offset) it is
        self._syms: list[tuple[float, float] | None] = []
        self._sym_home: list[tuple[int, int, int]] = []
        self._qcn: list[tuple] = []  # (heading, form) of centre offsets, indexed by qcn
        self._qcn_i: dict[tuple, int] = {}
        self._hv: list[Fraction] = []  # exact headings of branches off the exact-heading lines (qh)
        self._hi: dict[Fraction, int] = {}
        self._hv_enc: list[tuple[float, float]] = []  # their radian enclosures
        # the commands' (cos, sin) as rational intervals, and the verdicts of invariant_circle
        self._cmd_vec: dict = {}
        self._inv_cache: dict = {}
        # which exact-heading lines are on an axis (0, 90, 180, 270 degrees), per border and index
        self._head_axis = np.zeros((self.L.nb, 2), dtype=bool)
        for bid, hs in enumerate(self.L.heads):
            for h, q in enumerate(hs):
                self._head_axis[bid, h] = q % 90 == 0

    def _intern(self, form: tuple) -> int:
        return _interned(self._qv, self._qi, form)

    def _intern_centre_offset(self, th: Fraction, form: tuple) -> int:
        return _interned(self._qcn, self._qcn_i, (th, form))

    def _intern_heading(self, q: Fraction, enclosure: tuple[float, float]) -> int:
        hit = _interned(self._hv, self._hi, q)
        if hit == len(self._hv_enc):
            self._hv_enc.append(enclosure)
        return hit

    def _new_unknown(self, enclosure, bid: int, hidx: int, node: int) -> tuple:
        self._syms.append(enclosure)
        self._sym_home.append((bid, hidx, node))
        return (len(self._syms) - 1, Fraction(1), Fraction(0))

    @staticmethod
    def _lin(terms, const: Fraction):
        """``sum(c * form) + const`` for (c, form) in ``terms``, or None when a form is unknown or two
        forms are in different unknowns."""
        sym, coef, off = -1, Fraction(0), Fraction(const)
        for c, f in terms:
            if f is None:
                return None
            if f[0] >= 0:
                if sym >= 0 and f[0] != sym:
                    return None
                sym = f[0]
                coef += c * f[1]
            off += c * f[2]
        if coef == 0:
            sym = -1
        return (sym, coef, off)

    def _heading_enclosure(self, q: Fraction) -> tuple[float, float]:
        """Radian enclosure of the exact heading ``q`` (degrees)."""
        lo, hi = self.L.T.ops.bounds(E._deg_enclosure(self.L.T.ops, [q]))
        return float(np.min(lo)), float(np.max(hi))

    def _enclosure(self, f: tuple) -> tuple[float, float]:
        """Float enclosure of the value of form ``f``."""
        if f[0] < 0:
            return _enclose(f[2])
        enc = self._syms[f[0]]
        if enc is None:
            return -np.inf, np.inf
        lo, hi = enc
        a, b = f[1] * Fraction(lo) + f[2], f[1] * Fraction(hi) + f[2]
        if a > b:
            a, b = b, a
        return _enclose(a)[0], _enclose(b)[1]

    # -- circles that the policy keeps the vehicle on
    def _command_vector(self, k: int) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
        """``(cos, sin)`` of cell ``k``'s command as rational intervals: exact on the axes, else the
        outward-rounded enclosures."""
        hit = self._cmd_vec.get(k)
        if hit is None:
            T = self.L.T
            if T.theta_c[k] % 90 == 0:  # on an axis: (cos, sin) are the signs the table holds
                c, s_ = (Fraction(int(v)) for v in T.ray_sign[k])
                hit = ((c, c), (s_, s_))
            else:
                th = E._deg_enclosure(T.ops, [T.theta_c[k]])
                hit = tuple((Fraction(float(np.min(lo))), Fraction(float(np.max(hi))))
                            for lo, hi in (T.ops.bounds(f(th)) for f in (T.ops.cos, T.ops.sin)))
            self._cmd_vec[k] = hit
        return hit

    def invariant_circle(self, g: int, cx: tuple[Fraction, Fraction], cy: tuple[Fraction, Fraction]) -> bool:
        """Whether every circle of radius ``r`` centred in the box ``cx x cy`` (rational intervals),
        flown in direction ``g`` (``E.TURN_L`` counter-clockwise, ``E.TURN_R`` clockwise), is one the
        policy keeps the vehicle on and that never reaches the obstacle: then every configuration on
        such a circle, heading along it in that direction, is safe.

        The lemma (docs/verifier.md, "Circles the policy keeps"): in a cell with command ``v`` the
        controller turns towards ``v``; at a point ``p`` of a circle ``C`` centred at ``c`` its error is
        in ``[0, 180]`` degrees in the turn direction exactly when ``(p - c) . v <= 0`` (the half of the
        circle behind the centre, seen along ``v``): 0 at the point where the heading is ``v``, 180 at
        the opposite one.  So if, for every free cell ``Q`` whose closure meets ``C``,
        ``closure(Q)`` lies in the half-plane ``(p - c) . v_Q <= 0``, the vehicle on ``C`` keeps
        turning the same way in the cell it moves into (docs/model.md: across a border, and through a
        vertex, into the cell it moves into, here the cell that holds the arc ahead of it):

        * inside the half-plane it turns towards ``v_Q`` along ``C``;
        * at the point of heading ``v_Q`` (error 0) a straight flight would start, but it moves
          into ``(p - c) . v_Q > 0``, out of ``closure(Q)``, at once, so it has length zero and the
          next cell's command applies there;
        * at the opposite point the error is exactly 180 degrees: the tie rule must turn the same
          way, or that point must lie outside ``closure(Q)``.

        Besides, no circle of the box may meet a closed obstacle cell, nor, under ``outside =
        "obstacle"``, the map's edge; goal cells and, under ``"exit"``, the outside end the flight
        safely and need nothing.  Every comparison is exact in rationals (the centre as given, the
        command exactly on the axes); off the axes the command's enclosure only proves strict
        inequalities.  Circles centred exactly on a grid line whose turn ends exactly on it, and
        that pass through grid vertices, are decided this way, where the enclosures of one cell
        step at a time cannot separate the vertex.
        """
        key = (g, cx, cy)
        hit = self._inv_cache.get(key)
        if hit is not None:
            return hit
        hit = self._invariant_circle(g, cx, cy)
        self._inv_cache[key] = hit
        return hit

    def _invariant_circle(self, g: int, cx, cy) -> bool:
        L = self.L
        sc, T = L.sc, L.T
        d, r = T.d_exact, T.r_exact
        if g not in (E.TURN_L, E.TURN_R) or cx[0] > cx[1] or cy[0] > cy[1]:
            return False
        # the cells whose closure a circle of the box may meet
        # (cell m's closure [m d, (m + 1) d] meets [a, b] iff a / d - 1 <= m <= b / d)
        i0, i1 = math.ceil((cx[0] - r) / d) - 1, math.floor((cx[1] + r) / d)
        j0, j1 = math.ceil((cy[0] - r) / d) - 1, math.floor((cy[1] + r) / d)
        if (i1 - i0 + 1) * (j1 - j0 + 1) > 64:
            return False
        r2 = r * r
        tie_ok = T.tie is (Tie.LEFT if g == E.TURN_L else Tie.RIGHT)
        sigma = 1 if g == E.TURN_L else -1
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                qx0, qx1, qy0, qy1 = i * d, (i + 1) * d, j * d, (j + 1) * d
                # squared distances between the centre box and the closed cell: nearest and farthest
                dx = max(Fraction(0), qx0 - cx[1], cx[0] - qx1)
                dy = max(Fraction(0), qy0 - cy[1], cy[0] - qy1)
                near = dx * dx + dy * dy
                fx = max(qx1 - cx[0], cx[1] - qx0)
                fy = max(qy1 - cy[0], cy[1] - qy0)
                far = fx * fx + fy * fy
                on_map = 0 <= i < sc.nx and 0 <= j < sc.ny
                kind = sc.kind(i, j) if on_map else None
                if not on_map or kind is CellKind.OBSTACLE:
                    if on_map or sc.outside is Outside.OBSTACLE:
                        if not (r2 < near or far < r2):
                            return False  # a circle may touch the obstacle (or the geofence)
                    continue
                if kind is CellKind.GOAL or not (near <= r2 <= far):
                    continue
                (vc0, vc1), (vs0, vs1) = self._command_vector(T.index[(i, j)])
                # max of (p - c) . v over the cell, the centres and the command's enclosure
                ux, uy = (qx0 - cx[1], qx1 - cx[0]), (qy0 - cy[1], qy1 - cy[0])
                top = max(a * b for a in ux for b in (vc0, vc1)) + max(a * b for a in uy for b in (vs0, vs1))
                if top > 0:
                    return False
                if not tie_ok:
                    # the point of error 180: c + r sigma (-sin, cos) of the command, outside the cell
                    px = (cx[0] + r * min(-sigma * vs0, -sigma * vs1), cx[1] + r * max(-sigma * vs0, -sigma * vs1))
                    py = (cy[0] + r * min(sigma * vc0, sigma * vc1), cy[1] + r * max(sigma * vc0, sigma * vc1))
                    if not (px[1] < qx0 or px[0] > qx1 or py[1] < qy0 or py[0] > qy1):
                        return False
        return True

    def _centre_box(self, q: int, lo: float, hi: float) -> tuple[Fraction, Fraction] | None:
        """A centre coordinate as a rational interval: the exact value of its form ``q`` when that is
        a constant, else the enclosure ``[lo, hi]`` intersected with the form's."""
        if q >= 0:
            f = self._qv[q]
            if f[0] < 0:
                return (f[2], f[2])
            a, b = self._enclosure(f)
            lo, hi = max(lo, a), min(hi, b)
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
            return None
        return (Fraction(lo), Fraction(hi))

    def _kept_on_circles(self, br: "_Branches") -> np.ndarray:
        """Per branch: whether it is on a circle the policy keeps it on, away from the obstacle
        (:meth:`invariant_circle`), so that it is safe.

        Only branches that know a coordinate of their centre exactly are tried: the half-planes of
        the cells next to the centre meet in it, so a box of centres around a grid line or vertex
        fails where the exact centre on it succeeds, and trying every circle at every step costs
        more than the rest of the run (on the bundled 20 x 20 field, 222 s against 88 s, for no
        cell decided more)."""
        out = np.zeros(len(br), dtype=bool)
        for m in np.nonzero((br.g >= 0) & ((br.qcx >= 0) | (br.qcy >= 0)))[0].tolist():
            cx = self._centre_box(int(br.qcx[m]), float(br.cx_lo[m]), float(br.cx_hi[m]))
            cy = self._centre_box(int(br.qcy[m]), float(br.cy_lo[m]), float(br.cy_hi[m]))
            if cx is not None and cy is not None:
                out[m] = self.invariant_circle(int(br.g[m]), cx, cy)
        return out

    def _interior_fast(self, pts: np.ndarray):
        """The rows of ``pts`` that lie clearly inside a free cell, with their cell and local coordinates.

        Returns ``(rows, k, x_enc, y_enc)`` (``*_enc``: (n, 2) tightest float enclosures of ``x - i d``,
        ``y - j d``, as ``_enclose`` gives them), or ``None`` when ``d`` does not allow it.  Every other
        row (near a grid line, outside the map, not in a free cell) is left to the exact per-point path.
        """
        df = self._d_float
        if df is None or not len(pts):
            return None
        x, y = pts[:, 0], pts[:, 1]
        i = np.floor(x / df)
        j = np.floor(y / df)
        nx, ny = self._kgrid.shape
        ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        i = np.where(ok, i, 0.0)
        j = np.where(ok, j, 0.0)
        # i * df is exact (see __init__); the difference and its error are exact by TwoSum
        sx, ex = _two_diff(x, i * df)
        sy, ey = _two_diff(y, j * df)
        margin = 1e-9 * df
        ok &= (sx > margin) & (sx < df - margin) & (sy > margin) & (sy < df - margin)
        ii, jj = i.astype(np.int64), j.astype(np.int64)
        k = np.where(ok, self._kgrid[ii, jj], -1)
        ok &= k >= 0
        rows = np.nonzero(ok)[0]

        def enc(s_, e_):
            lo = np.where(e_ < 0, np.nextafter(s_, -np.inf), s_)
            hi = np.where(e_ > 0, np.nextafter(s_, np.inf), s_)
            return np.stack([lo, hi], axis=1)

        return rows, k[rows], enc(sx[rows], ex[rows]), enc(sy[rows], ey[rows])

    # -- the border sets at a row's enclosure
    def _lookup(self, br: _Branches):
        L, P = self.L, self.P
        n = len(br)
        safe = np.zeros(n, dtype=bool)
        unsafe = np.zeros(n, dtype=bool)
        if not n:
            return safe, unsafe
        k0, k1 = _index_range(L.s_edges, br.s_lo, br.s_hi)
        side = br.bid % 4
        t0 = np.zeros(n, dtype=np.int64)
        t1 = np.zeros(n, dtype=np.int64)
        num = br.hidx < 0
        for a in range(4):
            m = np.nonzero((side == a) & num)[0]
            if len(m):
                t0[m], t1[m] = _index_range(L.h_edges[SIDES[a]], br.h_lo[m], br.h_hi[m])
        small = (k1 - k0 <= 1) & (t1 - t0 <= 1) & num
        corners = [(k0, t0), (k0, t1), (k1, t0), (k1, t1)]
        o = np.zeros(n, dtype=bool)
        i_all = np.ones(n, dtype=bool)
        for kk, tt in corners:
            o |= P.S2o[br.bid, kk, tt]
            i_all &= P.S2i[br.bid, kk, tt]
        safe |= small & ~o
        unsafe |= small & i_all
        ex = ~num
        if ex.any():
            l0, l1 = _index_range(L.line_edges, br.s_lo, br.s_hi)
            h = np.where(ex, br.hidx, 0)
            sm = (l1 - l0 <= 1) & ex
            o1 = P.S1o[br.bid, h, l0] | P.S1o[br.bid, h, l1]
            i1 = P.S1i[br.bid, h, l0] & P.S1i[br.bid, h, l1]
            safe |= sm & ~o1
            unsafe |= sm & i1 & ~safe
        safe |= P.proved[br.bid // 4]  # into a cell whose every configuration is proved safe
        unsafe &= ~safe  # cannot both hold (I ⊆ O); keep the proof of safety if enclosures overlap
        return safe, unsafe

    def _outcomes(self, cands: E.Candidates, k: np.ndarray, entry_side: Side | None, exact_heads):
        """Per candidate: (code, next bid, hidx) with code 0 unsafe, 1 safe, 2 undecided, 3 continue."""
        L = self.L
        a = cands.exit.astype(np.int64)
        kk = k[cands.row]
        n = len(cands)
        code = np.full(n, 3, dtype=np.int64)
        tcode = L.target[kk, a]
        code[tcode == T_UNSAFE] = _UNSAFE
        code[tcode == T_SAFE] = _SAFE
        unknown = ~(np.isfinite(cands.s_lo) & np.isfinite(cands.s_hi))
        v = (L.vertex[kk, a, 0] & (cands.s_lo <= 0)) | (L.vertex[kk, a, 1] & (cands.s_hi >= L.T.d_float))
        code[(v | unknown) & (code != _UNSAFE)] = _UNDECIDED
        nb = np.where(tcode == -1, L.target_bid[kk, a], -1)
        hidx = np.full(n, -1, dtype=np.int64)
        cont = code == 3
        lm = np.nonzero(cont & (cands.kind != E.KIND_C))[0]
        hidx[lm] = L.cmd_hidx[kk[lm], a[lm]]
        code[lm[hidx[lm] < 0]] = _UNDECIDED
        if exact_heads is not None and entry_side is not None:
            for m in np.nonzero(cont & (cands.kind == E.KIND_C) & (a == SIDE_INDEX[entry_side]))[0]:
                src_bid = 4 * int(kk[m]) + SIDE_INDEX[entry_side]
                hidx[m] = L.chord_hidx(src_bid, exact_heads[cands.row[m]])
                if hidx[m] < 0:
                    code[m] = _UNDECIDED
        # numeric exit headings into the next side's range
        h_lo, h_hi = cands.h_lo.copy(), cands.h_hi.copy()
        for aa in range(4):
            sub = np.nonzero((a == aa) & (hidx < 0) & (code == 3))[0]
            if not len(sub):
                continue
            code[sub[~np.isfinite(h_lo[sub] + h_hi[sub])]] = _UNDECIDED
            h_lo[sub], h_hi[sub] = _into_range(h_lo[sub], h_hi[sub], L.h_edges[SIDES[aa].opposite][0])
        return code, nb, hidx, h_lo, h_hi

    def _entry(self, side: Side, br: "_Branches", exact: bool) -> dict:
        """Cell-local entry point and heading enclosures of border branches (for :meth:`_circles`)."""
        L = self.L
        d_lo, d_hi = L.T.ops.bounds(L.T.d)
        n = len(br)
        zero, dlo, dhi = np.zeros(n), np.full(n, float(d_lo)), np.full(n, float(d_hi))
        if side in (Side.W, Side.E):
            x_lo, x_hi = (zero, zero) if side is Side.W else (dlo, dhi)
            y_lo, y_hi = br.s_lo, br.s_hi
        else:
            y_lo, y_hi = (zero, zero) if side is Side.S else (dlo, dhi)
            x_lo, x_hi = br.s_lo, br.s_hi
        if exact:
            th_lo, th_hi = L.head_lo[br.bid, br.hidx], L.head_hi[br.bid, br.hidx]
        else:
            th_lo, th_hi = br.h_lo, br.h_hi
        return {"x_lo": x_lo, "x_hi": x_hi, "y_lo": y_lo, "y_hi": y_hi, "th_lo": th_lo, "th_hi": th_hi}

    def _circles(self, cands: E.Candidates, krow: np.ndarray, code, hidx, h_lo, h_hi, ent: dict, par: dict | None,
                 side: Side | None = None) -> dict:
        """The circle of every candidate that leaves its cell still turning, and the exit tightened by it.

        A turn that does not complete in a cell leaves it on its circle, and the next cell's turn, if it
        is in the same direction, continues on the same circle.  So the centre is carried from cell to
        cell, as the intersection of the parent's centre (same turn only) with the centre computed from
        the entry enclosure (``ent``: per row ``x``, ``y`` cell-local and ``th`` radians, as ``*_lo``,
        ``*_hi``), and the exit on the side line is recomputed from the centre, intersected with the
        kernel's exit enclosure.  Without it, the product enclosures of a trajectory that circles for
        ever grow by orders of magnitude at each lap and never close a cycle.  Each refinement is an
        intersection of two enclosures of the same point under the candidate's hypothesis (it is the
        true continuation); where an intersection would be empty, the kernel's enclosure is kept.
        With ``side`` (the entry side of border branches), the entry headings of each candidate are
        first cut to those that take its turn (:func:`engine.turn_headings`).
        ``h_lo``, ``h_hi`` are updated in place and ``cands.s_lo``, ``cands.s_hi`` replaced.
        """
        out = _no_circles(len(cands))
        sel = np.nonzero((cands.kind == E.KIND_C) & (code == 3) & (hidx < 0)
                         & np.isfinite(cands.s_lo) & np.isfinite(cands.s_hi) & np.isfinite(h_lo) & np.isfinite(h_hi))[0]
        if not len(sel):
            return out
        T = self.L.T
        ops = T.ops
        row = cands.row[sel]
        g = cands.turn[sel].astype(np.int64)
        k = krow[row]
        cells = np.asarray(T.cells, dtype=np.int64)[k]
        ox = ops.value(cells[:, 0].astype(float)) * T.d
        oy = ops.value(cells[:, 1].astype(float)) * T.d
        px = ox + ops.interval(ent["x_lo"][row], ent["x_hi"][row])
        py = oy + ops.interval(ent["y_lo"][row], ent["y_hi"][row])
        t_lo, t_hi = ent["th_lo"][row], ent["th_hi"][row]
        if side is not None:
            t_lo, t_hi = np.array(t_lo, dtype=float), np.array(t_hi, dtype=float)
            for turn in (E.TURN_L, E.TURN_R):
                m = np.nonzero(g == turn)[0]
                if len(m):
                    c_lo, c_hi, c_ok = E.turn_headings(T, side, k[m], turn, t_lo[m], t_hi[m])
                    t_lo[m], t_hi[m] = np.where(c_ok, c_lo, t_lo[m]), np.where(c_ok, c_hi, t_hi[m])
        th = ops.interval(t_lo, t_hi)
        sgn = np.where(g == E.TURN_R, 1.0, -1.0)  # clockwise: centre at p + r (sin th, -cos th)
        rs = T.r * ops.value(sgn)
        cx = px + rs * ops.sin(th)
        cy = py - rs * ops.cos(th)
        cx_lo, cx_hi = ops.bounds(cx)
        cy_lo, cy_hi = ops.bounds(cy)
        cx_lo, cx_hi, cy_lo, cy_hi = (np.array(v, dtype=float, copy=True) for v in (cx_lo, cx_hi, cy_lo, cy_hi))
        if par is not None:
            same = (par["g"][row] == g) & np.isfinite(par["cx_lo"][row])
            a_lo, a_hi = np.fmax(cx_lo, par["cx_lo"][row]), np.fmin(cx_hi, par["cx_hi"][row])
            b_lo, b_hi = np.fmax(cy_lo, par["cy_lo"][row]), np.fmin(cy_hi, par["cy_hi"][row])
            use = same & (a_lo <= a_hi) & (b_lo <= b_hi)
            cx_lo, cx_hi = np.where(use, a_lo, cx_lo), np.where(use, a_hi, cx_hi)
            cy_lo, cy_hi = np.where(use, b_lo, cy_lo), np.where(use, b_hi, cy_hi)
            # a turn that reverses the parent's is centred at 2 p - c (the circles are tangent at p)
            rev = (par["g"][row] >= 0) & (par["g"][row] != g) & np.isfinite(par["cx_lo"][row] + par["cx_hi"][row]
                                                                            + par["cy_lo"][row] + par["cy_hi"][row])
            if rev.any():
                # in rationals (few rows): a centre on a grid line stays exactly on it
                ri = np.nonzero(rev)[0]
                d = T.d_exact
                rx_lo, rx_hi, ry_lo, ry_hi = (np.zeros(len(ri)) for _ in range(4))
                for n_, m in enumerate(ri.tolist()):
                    rr = int(row[m])
                    ci, cj = cells[m]
                    for (o, e_lo, e_hi, c_lo, c_hi, out_lo, out_hi) in (
                            (ci * d, ent["x_lo"][rr], ent["x_hi"][rr], par["cx_lo"][rr], par["cx_hi"][rr], rx_lo, rx_hi),
                            (cj * d, ent["y_lo"][rr], ent["y_hi"][rr], par["cy_lo"][rr], par["cy_hi"][rr], ry_lo, ry_hi)):
                        out_lo[n_] = _enclose(2 * (o + Fraction(float(e_lo))) - Fraction(float(c_hi)))[0]
                        out_hi[n_] = _enclose(2 * (o + Fraction(float(e_hi))) - Fraction(float(c_lo)))[1]
                a_lo, a_hi = np.fmax(cx_lo[ri], rx_lo), np.fmin(cx_hi[ri], rx_hi)
                b_lo, b_hi = np.fmax(cy_lo[ri], ry_lo), np.fmin(cy_hi[ri], ry_hi)
                use = (a_lo <= a_hi) & (b_lo <= b_hi)
                cx_lo[ri], cx_hi[ri] = np.where(use, a_lo, cx_lo[ri]), np.where(use, a_hi, cx_hi[ri])
                cy_lo[ri], cy_hi[ri] = np.where(use, b_lo, cy_lo[ri]), np.where(use, b_hi, cy_hi[ri])
        ok = np.isfinite(cx_lo) & np.isfinite(cx_hi) & np.isfinite(cy_lo) & np.isfinite(cy_hi)
        cxv, cyv = ops.interval(np.where(ok, cx_lo, 0.0), np.where(ok, cx_hi, 0.0)), ops.interval(np.where(ok, cy_lo, 0.0), np.where(ok, cy_hi, 0.0))
        # the exit on the side line: u = (p' - c) / r, the outgoing one of the two intersections
        a = cands.exit[sel].astype(np.int64)
        vertical = (a == SIDE_INDEX[Side.W]) | (a == SIDE_INDEX[Side.E])
        far = (a == SIDE_INDEX[Side.E]) | (a == SIDE_INDEX[Side.N])
        def pick(a, b):  # per row: a where the exit side is vertical, else b
            (a_lo, a_hi), (b_lo, b_hi) = ops.bounds(a), ops.bounds(b)
            return ops.interval(np.where(vertical, a_lo, b_lo), np.where(vertical, a_hi, b_hi))

        line = pick(ox, oy) + T.d * ops.value(far.astype(float))  # the exit side's line
        c_fixed, c_free, o_free = pick(cxv, cyv), pick(cyv, cxv), pick(oy, ox)
        u_fix = (line - c_fixed) / T.r
        w = ops.value(1.0) - u_fix * u_fix
        w_lo, w_hi = ops.bounds(w)
        w = ops.interval(np.maximum(w_lo, 0.0), np.maximum(w_hi, 0.0))  # the true point lies on the circle: w >= 0
        # sign of the free component: clockwise leaves E with u_y >= 0, W u_y <= 0, N u_x <= 0, S u_x >= 0
        plus_cw = (a == SIDE_INDEX[Side.E]) | (a == SIDE_INDEX[Side.S])
        sigma = np.where(plus_cw == (g == E.TURN_R), 1.0, -1.0)
        u_free = ops.sqrt(w) * ops.value(sigma)
        s_new = c_free + T.r * u_free - o_free
        # angle of u: vertical sides know u_x = u_fix, horizontal ones u_y = u_fix
        ac = ops.acos(u_fix)
        asn = ops.asin(u_fix)
        ac_lo, ac_hi = ops.bounds(ac)
        as_lo, as_hi = ops.bounds(asn)
        pi_lo, pi_hi = ops.bounds(ops.pi)
        # vertical: phi = sigma * acos(u_x); horizontal: phi = asin(u_y) (sigma > 0) or pi - asin(u_y)
        ph_lo = np.where(vertical, np.where(sigma > 0, ac_lo, -ac_hi), np.where(sigma > 0, as_lo, np.nextafter(pi_lo - as_hi, -np.inf)))
        ph_hi = np.where(vertical, np.where(sigma > 0, ac_hi, -ac_lo), np.where(sigma > 0, as_hi, np.nextafter(pi_hi - as_lo, np.inf)))
        # heading: phi - pi/2 clockwise, phi + pi/2 counter-clockwise
        half = ops.pi * 0.5
        hv = ops.interval(ph_lo, ph_hi) - half * ops.value(sgn)
        hv_lo, hv_hi = ops.bounds(hv)
        # shift by whole turns towards the kernel's enclosure (decided in floats, shifted with rounding)
        k_lo, k_hi = h_lo[sel], h_hi[sel]
        with np.errstate(invalid="ignore"):  # unbounded enclosures give NaN here; they are not used (below)
            turns = np.round(((k_lo + k_hi) / 2 - (hv_lo + hv_hi) / 2) / (2 * np.pi))
        fin = np.isfinite(hv_lo) & np.isfinite(hv_hi) & np.isfinite(turns)
        turns = np.where(fin, turns, 0.0)
        hv = hv + ops.pi * 2 * ops.value(turns)
        hv_lo, hv_hi = ops.bounds(hv)
        sn_lo, sn_hi = ops.bounds(s_new)
        ns_lo, ns_hi = np.fmax(cands.s_lo[sel], sn_lo), np.fmin(cands.s_hi[sel], sn_hi)
        nh_lo, nh_hi = np.fmax(k_lo, hv_lo), np.fmin(k_hi, hv_hi)
        # the turn has not completed at the exit: the heading there still needs this turn in this cell
        for b in range(4):
            m = np.nonzero(a == b)[0]
            if len(m):
                t_lo, t_hi, t_ok = E.turn_headings(T, SIDES[b].opposite, k[m], g[m], nh_lo[m], nh_hi[m])
                t_ok &= np.isin(g[m], (E.TURN_L, E.TURN_R))
                nh_lo[m], nh_hi[m] = np.where(t_ok, t_lo, nh_lo[m]), np.where(t_ok, t_hi, nh_hi[m])
        good = (ok & fin & np.isfinite(sn_lo) & np.isfinite(sn_hi) & (ns_lo <= ns_hi) & (nh_lo <= nh_hi)
                & np.isfinite(ns_lo + ns_hi + nh_lo + nh_hi))
        if good.any():
            # the centre once more, from the exit point and heading: intersected with the carried one
            gi = np.nonzero(good)[0]
            sv = ops.interval(ns_lo[gi], ns_hi[gi])
            lv, of = line[gi], o_free[gi]
            free = of + sv
            vg = vertical[gi]
            ex_x = ops.interval(np.where(vg, ops.bounds(lv)[0], ops.bounds(free)[0]), np.where(vg, ops.bounds(lv)[1], ops.bounds(free)[1]))
            ex_y = ops.interval(np.where(vg, ops.bounds(free)[0], ops.bounds(lv)[0]), np.where(vg, ops.bounds(free)[1], ops.bounds(lv)[1]))
            hx = ops.interval(nh_lo[gi], nh_hi[gi])
            r2 = T.r * ops.value(sgn[gi])
            e_lo, e_hi = ops.bounds(ex_x + r2 * ops.sin(hx))
            f_lo, f_hi = ops.bounds(ex_y - r2 * ops.cos(hx))
            a_lo, a_hi = np.fmax(cx_lo[gi], e_lo), np.fmin(cx_hi[gi], e_hi)
            b_lo, b_hi = np.fmax(cy_lo[gi], f_lo), np.fmin(cy_hi[gi], f_hi)
            use = (a_lo <= a_hi) & (b_lo <= b_hi) & np.isfinite(a_lo + a_hi + b_lo + b_hi)
            cx_lo[gi] = np.where(use, a_lo, cx_lo[gi])
            cx_hi[gi] = np.where(use, a_hi, cx_hi[gi])
            cy_lo[gi] = np.where(use, b_lo, cy_lo[gi])
            cy_hi[gi] = np.where(use, b_hi, cy_hi[gi])
        s_lo_all, s_hi_all = cands.s_lo.copy(), cands.s_hi.copy()
        s_lo_all[sel[good]], s_hi_all[sel[good]] = ns_lo[good], ns_hi[good]
        cands.s_lo, cands.s_hi = s_lo_all, s_hi_all
        h_lo[sel[good]], h_hi[sel[good]] = nh_lo[good], nh_hi[good]
        # a turn whose command is the exit side's outward normal reaches it at the circle's extreme point
        # that way: it crosses the side's line before completing only when the centre lies strictly
        # beyond the line; a centre proved on or inside the line rules the candidate out (a centre on
        # it is the completion exactly on the border, which the completed-turn candidate covers)
        perp = self.L.cmd_out[k, a]
        if perp.any():
            l_lo, l_hi = self.L.side_line[k, a, 0], self.L.side_line[k, a, 1]
            f_lo = np.where(vertical, cx_lo, cy_lo)
            f_hi = np.where(vertical, cx_hi, cy_hi)
            inside = np.where(far, f_hi <= l_lo, f_lo >= l_hi)
            out["drop"] = np.zeros(len(cands), dtype=bool)
            out["drop"][sel[perp & inside & ok]] = True
            # and the centre of one that is not ruled out lies beyond the line: cut it there
            up, down = perp & ~inside & far, perp & ~inside & ~far
            cx_lo = np.where(up & vertical, np.maximum(cx_lo, l_lo), cx_lo)
            cx_hi = np.where(down & vertical, np.minimum(cx_hi, l_hi), cx_hi)
            cy_lo = np.where(up & ~vertical, np.maximum(cy_lo, l_lo), cy_lo)
            cy_hi = np.where(down & ~vertical, np.minimum(cy_hi, l_hi), cy_hi)
        keep = sel[ok]
        out["g"][keep] = g[ok]
        out["cx_lo"][keep], out["cx_hi"][keep] = cx_lo[ok], cx_hi[ok]
        out["cy_lo"][keep], out["cy_hi"][keep] = cy_lo[ok], cy_hi[ok]
        return out

    def _exact_state(self, cands: E.Candidates, krow: np.ndarray, code, hidx, h_lo, h_hi, circ: dict, side: Side,
                     br: "_Branches", exact_heads, steps: int = 0):
        """Exact values of the candidates of border branches ``br`` (entering across ``side``), where the
        branch knows enough: the centre of the turn circle, the exit position, and the exit heading of
        a turn whose circle is centred exactly on the exit line.

        Every value is exact under the candidate's hypothesis (that it is the true continuation): an
        affine form ``coef * S + off`` with rational coefficients in at most one unknown ``S``, the
        true position of a branch on an exact heading along an axis (0, 90, 180 or 270 degrees).
        The entry point's coordinate across the border is the grid line; the other one is the
        branch's position, a form when it carries one (``qs``), else a new unknown.  A turn that
        starts on entry at an exact heading on an axis is centred at ``p + r (sin th, -cos th)``
        (clockwise; the opposite sign counter-clockwise); one that continues in the same direction
        keeps the parent's circle, and one that reverses is centred at ``2 p - c``.  A turn completed
        at a heading on an axis, or a straight flight along an axis, leaves with the free coordinate
        of its completion point.  A turn whose centre lies exactly on the exit line (a rational equal
        to it) leaves it perpendicularly: when that is the cell's command the turn completes exactly
        on the border (docs/model.md), and the candidate continues on the command's exact-heading line as
        the completed-turn candidate of the same state does.

        Two things follow that the enclosures alone cannot give.  A circle centred on a grid line
        whose turn ends exactly on a border is followed as the one state it is.  And a trajectory
        that comes back to the same exact heading line at the position form ``S`` itself (a
        periodic orbit through a continuum of positions, such as a circle around a point between
        cells) comes back with exactly the enclosure it started from, so its cycle closes.  The
        enclosures are intersected with the exact values; where an intersection would be empty the
        value is not used.  ``circ``, ``hidx``, ``h_lo``, ``h_hi`` and the candidates' positions are
        updated in place.
        """
        n = len(br)
        if not len(cands) or not n:
            return
        if exact_heads is None:
            axis_row = np.zeros(n, dtype=bool)
        elif (br.hidx >= 0).all():  # on the exact-heading lines: tabulated
            axis_row = self._head_axis[br.bid, br.hidx]
        else:  # exact headings off the lines (qh): few
            axis_row = np.array([q % 90 == 0 for q in exact_heads], dtype=bool)
        rel = (br.qs >= 0) | (br.qcx >= 0) | (br.qcy >= 0) | (br.qn >= 0) | (br.qcn >= 0) | axis_row
        if exact_heads is not None and steps >= _OFFSET_UNKNOWNS_AFTER:
            rel |= ~axis_row
        sel = np.nonzero((code == 3) & rel[cands.row])[0]
        if not len(sel):
            return
        L, T = self.L, self.L.T
        Q, lin = self._qv, self._lin
        d, r = T.d_exact, T.r_exact
        cands.s_lo, cands.s_hi = cands.s_lo.copy(), cands.s_hi.copy()
        vertical_entry = side in (Side.W, Side.E)
        new_sym: dict = {}  # the unknowns introduced here, per row (and kind)
        for m in sel.tolist():
            row = int(cands.row[m])
            k = int(krow[row])
            i, j = T.cells[k]
            ox, oy = i * d, j * d
            qs = int(br.qs[row])
            if qs >= 0:
                s_in = Q[qs]
            elif axis_row[row]:
                s_in = new_sym.get(row)
                if s_in is None:
                    s_in = new_sym[row] = self._new_unknown((float(br.s_lo[row]), float(br.s_hi[row])),
                                                            int(br.bid[row]), int(br.hidx[row]), int(br.node[row]))
            else:
                s_in = None
            if exact_heads is not None and not axis_row[row]:
                # an exact heading off the axes: follow the line's offset instead
                self._offset_step(m, row, cands, k, exact_heads[row] % 360, circ, hidx, br, new_sym, steps)
                continue
            # the entry point: the grid line across the border, the position along it
            if vertical_entry:
                px = (-1, Fraction(0), ox if side is Side.W else ox + d)
                py = lin([(1, s_in)], oy)
            else:
                py = (-1, Fraction(0), oy if side is Side.S else oy + d)
                px = lin([(1, s_in)], ox)
            t = int(cands.turn[m])
            kind = int(cands.kind[m])
            a = int(cands.exit[m])
            exit_side = SIDES[a]
            cmd = T.theta_c[k]
            ex_vertical = exit_side in (Side.W, Side.E)
            o_free = oy if ex_vertical else ox
            s_out = None
            if t == E.TURN_S:
                # straight from entry, along the command exactly; on an axis the free coordinate stays
                if cmd % 90 == 0 and a == SIDE_INDEX[side.opposite]:
                    s_out = s_in
            else:
                sg = 1 if t == E.TURN_R else -1
                pg = int(br.g[row])
                pcx = Q[int(br.qcx[row])] if br.qcx[row] >= 0 else None
                pcy = Q[int(br.qcy[row])] if br.qcy[row] >= 0 else None
                if pg == t:
                    cx, cy = pcx, pcy
                elif exact_heads is not None and axis_row[row]:
                    sn, cs = _AXIS_SINCOS[exact_heads[row] % 360]
                    cx, cy = lin([(1, px)], sg * r * sn), lin([(1, py)], -sg * r * cs)
                elif pg >= 0:
                    cx, cy = lin([(2, px), (-1, pcx)], 0), lin([(2, py), (-1, pcy)], 0)
                else:
                    cx = cy = None
                if pg == t and br.qcn[row] >= 0:
                    self._offset_circle(m, row, cands, k, circ, hidx, br, sg)
                if cx is None and cy is None:
                    continue
                if kind == E.KIND_C:
                    if hidx[m] < 0 and circ["g"][m] == t:
                        # leaves still turning on this circle: carry the exact centre, tighten its enclosure
                        for f, lo_f, hi_f in (("qcx", "cx_lo", "cx_hi"), ("qcy", "cy_lo", "cy_hi")):
                            q = cx if f == "qcx" else cy
                            if q is None:
                                continue
                            lo, hi = self._enclosure(q)
                            nl, nh = max(circ[lo_f][m], lo), min(circ[hi_f][m], hi)
                            if nl <= nh:
                                circ[f][m] = self._intern(q)
                                circ[lo_f][m], circ[hi_f][m] = nl, nh
                        if circ["qcx"][m] < 0:
                            cx = None
                        if circ["qcy"][m] < 0:
                            cy = None
                    line = (ox if exit_side is Side.W else ox + d) if ex_vertical else (oy if exit_side is Side.S else oy + d)
                    c_fixed, c_free = (cx, cy) if ex_vertical else (cy, cx)
                    if c_fixed is None or c_fixed[0] >= 0 or c_fixed[2] != line:
                        continue
                    # centred on the exit line: the exit is perpendicular to it, at c_free +- r (also a
                    # chord back out through the entry side, a half circle, on its exact heading)
                    plus_cw = exit_side in (Side.E, Side.S)
                    sigma = 1 if plus_cw == (t == E.TURN_R) else -1
                    s_out = lin([(1, c_free)], sigma * r - o_free)
                    if hidx[m] >= 0:
                        pass  # a chord: its heading is exact already, the position is what is new
                    elif _AXIS_OUT[exit_side] == cmd and L.cmd_hidx[k, a] >= 0:
                        # the turn completes exactly on the border: the command's exact-heading line
                        hidx[m] = L.cmd_hidx[k, a]
                        h_lo[m] = h_hi[m] = np.nan
                        circ["g"][m] = -1
                        for f in _CIRCLE_FIELDS:
                            circ[f][m] = np.nan
                        circ["qcx"][m] = circ["qcy"][m] = circ["qcn"][m] = -1
                    else:
                        # the heading is exactly the perpendicular one, which has no line on the next
                        # border: the branch stays numeric (a tight enclosure) and knows it exactly
                        hq = normalise_on_side(exit_side.opposite, _AXIS_OUT[exit_side])
                        lo, hi = self._heading_enclosure(hq)
                        nl, nh = max(h_lo[m], lo), min(h_hi[m], hi)
                        if nl <= nh:
                            h_lo[m], h_hi[m] = nl, nh
                            circ["qh"][m] = self._intern_heading(hq, (lo, hi))
                elif kind == E.KIND_CS and cmd % 90 == 0 and _AXIS_OUT[exit_side] == cmd:
                    # completes at the command on an axis, then flies straight out along it
                    sn, cs = _AXIS_SINCOS[cmd]
                    s_out = lin([(1, cy)], sg * r * cs - o_free) if ex_vertical else lin([(1, cx)], -sg * r * sn - o_free)
            if s_out is not None:
                self._exit_position(m, cands, circ, s_out)

    def _on_side(self, cands: E.Candidates, code, nb, hidx, h_lo, h_hi, circ: dict):
        """Continuing candidates with their exit positions cut to the exit side, ``[0, d]``.

        A candidate's hypothesis is that the configuration leaves through that side, so its position
        there lies on the side; an enclosure that reaches beyond an end (a branch whose exact form or
        circle puts it at a vertex, with rounding on either side) would otherwise carry positions of
        the neighbouring side into the next cell, where they are followed as if they were real.  A
        candidate whose enclosure lies wholly beyond an end is ruled out."""
        cont = np.nonzero(code == 3)[0]
        if not len(cont):
            return cands, code, nb, hidx, h_lo, h_hi
        d_hi = float(self.L.T.ops.bounds(self.L.T.d)[1])
        lo, hi = cands.s_lo[cont], cands.s_hi[cont]
        nl, nh = np.maximum(lo, 0.0), np.minimum(hi, d_hi)
        cands.s_lo, cands.s_hi = cands.s_lo.copy(), cands.s_hi.copy()
        cands.s_lo[cont], cands.s_hi[cont] = nl, nh
        gone = ~(nl <= nh)
        if not gone.any():
            return cands, code, nb, hidx, h_lo, h_hi
        circ["drop"] = np.zeros(len(cands), dtype=bool)
        circ["drop"][cont[gone]] = True
        return _drop_ruled_out(circ, cands, code, nb, hidx, h_lo, h_hi)

    def _exit_position(self, m, cands, circ, s_out: tuple):
        """Candidate ``m`` leaves at the exact position form ``s_out``: tighten its enclosure with it and
        carry it, unless the two are disjoint."""
        lo, hi = self._enclosure(s_out)
        nl, nh = max(cands.s_lo[m], lo), min(cands.s_hi[m], hi)
        if nl <= nh:
            cands.s_lo[m], cands.s_hi[m] = nl, nh
            circ["qs"][m] = self._intern(s_out)

    def _offset_step(self, m, row, cands, k, th, circ, hidx, br, new_sym, steps):
        """:meth:`_exact_state` for candidate ``m`` of a branch on the exact heading ``th`` (degrees,
        off the axes).  Its line offset ``n = -sin(th) x + cos(th) y`` is a form (``qn``), or a new
        unknown once the branch has been followed for a while.  A turn that starts on the line is
        centred at offset ``n - sg r`` on the same normal (``sg`` +1 clockwise, -1 counter-clockwise);
        a straight flight keeps the line."""
        qn = int(br.qn[row])
        if qn >= 0:
            n_in = self._qv[qn]
        elif steps >= _OFFSET_UNKNOWNS_AFTER:
            n_in = new_sym.get(("n", row))
            if n_in is None:
                n_in = new_sym[("n", row)] = self._new_unknown(None, int(br.bid[row]), int(br.hidx[row]), int(br.node[row]))
        else:
            return
        t = int(cands.turn[m])
        if t == E.TURN_S:
            if hidx[m] >= 0:
                circ["qn"][m] = self._intern(n_in)
            return
        sg = 1 if t == E.TURN_R else -1
        centre = self._lin([(1, n_in)], -sg * self.L.T.r_exact)
        if int(cands.kind[m]) == E.KIND_C and hidx[m] < 0 and circ["g"][m] == t:
            circ["qcn"][m] = self._intern_centre_offset(th, centre)
        elif int(cands.kind[m]) == E.KIND_CS:
            self._offset_complete(m, cands, k, th, centre, circ, hidx, sg)

    def _offset_circle(self, m, row, cands, k, circ, hidx, br, sg):
        """A branch on a circle whose centre offset is known (``qcn``), turning on the same circle."""
        th, centre = self._qcn[int(br.qcn[row])]
        if int(cands.kind[m]) == E.KIND_C and hidx[m] < 0 and circ["g"][m] >= 0:
            circ["qcn"][m] = int(br.qcn[row])
        elif int(cands.kind[m]) == E.KIND_CS:
            self._offset_complete(m, cands, k, th, centre, circ, hidx, sg)

    def _offset_complete(self, m, cands, k, th, centre, circ, hidx, sg):
        """A turn with centre offset ``centre`` on the normal of ``th`` that completes at the command
        ``phi`` and leaves straight: when ``phi`` is ``th`` or ``th + 180`` degrees, the centre's offset
        on phi's normal is known, and the line flown out has offset ``n_phi(c) + sg r``.  On an axis
        that is the position along the exit border."""
        if hidx[m] < 0:
            return
        T = self.L.T
        phi = T.theta_c[k]
        dth = (phi - th) % 360
        if dth not in (0, 180):
            return
        n_out = self._lin([(1 if dth == 0 else -1, centre)], sg * T.r_exact)
        if phi % 90 == 0:
            # n = y, -x, -y, x for 0, 90, 180, 270 degrees; the position is the free coordinate
            i, j = T.cells[k]
            o_free = (j if phi in (0, 180) else i) * T.d_exact
            sign = 1 if phi in (0, 270) else -1
            self._exit_position(m, cands, circ, self._lin([(sign, n_out)], -o_free))
        else:
            circ["qn"][m] = self._intern(n_out)

    def _expand(self, tree: _Tree, nodes: np.ndarray, cands: E.Candidates, code, nb, hidx, h_lo, h_hi, or_rows: np.ndarray,
                circ: dict | None = None):
        """Attach each row's candidates to its tree node; return the continuing branches.

        ``circ`` (from :meth:`_circles`): per candidate, the circle it leaves on.  A row with one
        candidate keeps its node; a row with several becomes an AND node over them, or, at a tie under
        "both" with both turns among them, an OR node over the turns (each an AND over its
        candidates).  Candidates of one row that continue on the same border with the same exact
        heading are merged first (:func:`_merge_same_target`).  The rows that need neither the OR nor a
        merge, nearly all, are attached with array operations; the others one by one.  The branches
        come out in row order, each row's in the order of its children."""
        if circ is None:
            circ = _no_circles(len(cands))
        n_rows = len(nodes)
        order = np.argsort(cands.row, kind="stable")
        rows = cands.row[order]
        cnt = np.bincount(cands.row, minlength=n_rows)
        start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        for r in np.nonzero(cnt == 0)[0]:  # no candidate at all: cannot decide
            tree.value[int(nodes[r])] = _UNDECIDED
        # rows needing the one-by-one path: an OR over both turns, or a possible merge
        multi = cnt > 1
        hard = np.zeros(n_rows, dtype=bool)
        if multi.any():
            nz = np.nonzero(cnt)[0]
            turn_o = cands.turn[order].astype(np.int64)
            tmin = np.minimum.reduceat(turn_o, start[nz])
            tmax = np.maximum.reduceat(turn_o, start[nz])
            hard[nz] = multi[nz] & or_rows[nz] & (tmin != tmax)
            line = np.nonzero((code == 3) & (hidx >= 0) & multi[cands.row])[0]
            if len(line):
                o2 = np.lexsort((hidx[line], nb[line], cands.row[line]))
                lr, lb, lh = cands.row[line][o2], nb[line][o2], hidx[line][o2]
                dup = (lr[1:] == lr[:-1]) & (lb[1:] == lb[:-1]) & (lh[1:] == lh[:-1])
                hard[lr[1:][dup]] = True
        # rows attached with array operations: their candidates' leaves
        easy_c = ~hard[rows]  # over the candidates in row order
        pos = np.arange(len(rows)) - start[rows]  # index of the candidate within its row
        leaf = np.zeros(len(rows), dtype=np.int64)
        single = easy_c & (cnt[rows] == 1)
        leaf[single] = nodes[rows[single]]
        split_rows = np.nonzero(multi & ~hard)[0]
        if len(split_rows):
            first = tree.split_many(nodes[split_rows].tolist(), 1, cnt[split_rows].tolist())
            base = np.zeros(n_rows, dtype=np.int64)
            base[split_rows] = first
            sm = easy_c & (cnt[rows] > 1)
            leaf[sm] = base[rows[sm]] + pos[sm]
        ci = order[easy_c]  # candidate index of each easy row's candidate, in row order
        c_code = code[ci]
        for lf, c in zip(leaf[easy_c][c_code != 3].tolist(), c_code[c_code != 3].tolist()):
            tree.value[lf] = c
        go = c_code == 3
        parts = [{
            "key": np.stack([rows[easy_c][go], pos[easy_c][go]], axis=1),
            "node": leaf[easy_c][go], "bid": nb[ci[go]], "s_lo": cands.s_lo[ci[go]], "s_hi": cands.s_hi[ci[go]],
            "h_lo": h_lo[ci[go]], "h_hi": h_hi[ci[go]], "hidx": hidx[ci[go]],
            **{f: circ[f][ci[go]] for f in _EXTRA_FIELDS},
        }]
        # the others, one by one
        out = {f: [] for f in ("key",) + _Branches.FIELDS}
        for r in np.nonzero(hard)[0]:
            idx = order[start[r]:start[r] + cnt[r]]
            node = int(nodes[r])
            groups = None
            hull: dict[int, tuple] = {}
            if or_rows[r] and len(set(cands.turn[idx].tolist())) > 1:
                turns = sorted(set(cands.turn[idx].tolist()))
                gnodes = tree.split(node, 2, len(turns))
                leaves = []
                for g, gn in zip(turns, gnodes):
                    sub = [m for m in idx if cands.turn[m] == g]
                    leaves += [gn] if len(sub) == 1 else tree.split(gn, 1, len(sub))
                idx = np.array([m for g in turns for m in idx if cands.turn[m] == g])
                groups = turns
            else:
                idx, hull = _merge_same_target(idx, code, nb, hidx, cands, h_lo, h_hi, circ["qs"], circ["qn"])
                leaves = [node] if len(idx) == 1 else tree.split(node, 1, len(idx))
            for p, (lf, m) in enumerate(zip(leaves, idx)):
                c = int(code[m])
                if c != 3:
                    tree.value[lf] = c
                    continue
                out["key"].append((r, p))
                out["node"].append(lf)
                out["bid"].append(int(nb[m]))
                raw = (cands.s_lo[m], cands.s_hi[m], h_lo[m], h_hi[m], int(circ["qs"][m]), int(circ["qn"][m]))
                sl, sh, hl, hh, q, qn = hull.get(int(m), raw) if groups is None else raw
                out["s_lo"].append(sl)
                out["s_hi"].append(sh)
                out["h_lo"].append(hl)
                out["h_hi"].append(hh)
                out["qs"].append(q)
                out["qn"].append(qn)
                out["hidx"].append(int(hidx[m]))
                for f in ("g", "qcx", "qcy", "qh", "qcn"):
                    out[f].append(int(circ[f][m]))
                for f in _CIRCLE_FIELDS:
                    out[f].append(circ[f][m])
        if out["node"]:
            parts.append({f: np.asarray(v, dtype=(np.int64 if f in _Branches.INT_FIELDS or f == "key" else float))
                          for f, v in out.items()})
        key = np.concatenate([p["key"].reshape(-1, 2) for p in parts])
        sel = np.lexsort((key[:, 1], key[:, 0]))
        return _Branches.make([{f: np.concatenate([np.asarray(p[f]) for p in parts])[sel] for f in _Branches.FIELDS}])

    def _cycles(self, tree: _Tree, br: _Branches, seen: dict) -> _Branches:
        """Close cycles: a branch whose enclosure lies inside one already followed for the same
        configuration (same directed border and exact line) is safe *if* that configuration is.

        Why this is sound: a configuration's verdict is "safe" only when every node of its tree is
        (AND and OR nodes alike need all children safe).  Then the union of the enclosures of all
        nodes is a set that every trajectory from it leaves only into proved-safe sinks, or that it
        re-enters: an invariant set avoiding the obstacle.  The tentative "safe" of a cycle leaf is
        never used to prove "unsafe".  A cycle leaf is unsafe when the node whose enclosure contains
        it is proved unsafe (:meth:`_Tree.evaluate`); this decides, for example, a branch that
        merges into a sibling's state after a coincidence the enclosures cannot resolve (a turn that
        may end on the border or just before it).  A branch on an exact-heading line whose position
        (or line offset) is exactly an unknown ``S``, on the line where ``S`` was introduced, is in
        that branch's state (:meth:`_exact_state`) and closes with it as reference, whatever the
        enclosures.
        """
        if not len(br):
            return br
        keep = np.ones(len(br), dtype=bool)
        # Python scalars (exactly the floats of the arrays): the loop compares them one by one
        roots, bids, hidxs, nodes = (a.tolist() for a in (tree.roots(br.node), br.bid, br.hidx, br.node))
        exact = (br.hidx >= 0)
        s_lo, s_hi = br.s_lo.tolist(), br.s_hi.tolist()
        h_lo, h_hi = np.where(exact, 0.0, br.h_lo).tolist(), np.where(exact, 0.0, br.h_hi).tolist()
        circles = list(zip(br.g.tolist(), br.cx_lo.tolist(), br.cx_hi.tolist(), br.cy_lo.tolist(), br.cy_hi.tolist(),
                           br.qcx.tolist(), br.qcy.tolist(), br.qcn.tolist()))
        qss = br.qs.tolist()
        qhs = br.qh.tolist()
        qns = br.qn.tolist()
        Q, home = self._qv, self._sym_home
        for m in range(len(br)):
            key = (roots[m], bids[m], hidxs[m])
            lo, hi, hl, hh = s_lo[m], s_hi[m], h_lo[m], h_hi[m]
            recs = seen.get(key)
            node = nodes[m]
            circle = circles[m]
            qs = qss[m]
            qh = qhs[m]
            ref = -1
            if hidxs[m] >= 0:
                # back on the line of an unknown's home at exactly that unknown: the home's state
                for f in (qs, qns[m]):
                    if f >= 0:
                        form = Q[f]
                        if form[0] >= 0 and form[1] == 1 and form[2] == 0:
                            h = home[form[0]]
                            if h[0] == bids[m] and h[1] == hidxs[m]:
                                ref = h[2]
                                break
            for rec in (recs or []) if ref < 0 else []:
                # a node followed with an exact value (position, heading, line offset, centre) proves
                # nothing about configurations without that value
                if (rec[0] <= lo and hi <= rec[1] and rec[2] <= hl and hh <= rec[3] and (rec[6] < 0 or qs == rec[6])
                        and (rec[7] < 0 or qh == rec[7]) and (rec[8] < 0 or qns[m] == rec[8])
                        and _circle_within(circle, rec[5])):
                    ref = rec[4]
                    break
            if ref >= 0:
                tree.value[node] = _SAFE
                tree.refs.setdefault(roots[m], []).append((node, ref))
                keep[m] = False
                continue
            seen.setdefault(key, []).append([lo, hi, hl, hh, node, circle, qs, qh, qns[m]])
        return br.take(np.nonzero(keep)[0])

    def follow(self, tree: _Tree, br: _Branches, max_crossings: int, work: np.ndarray | None = None):
        """Step the branches ``br`` crossing after crossing, up to ``max_crossings``, valuing the
        leaves of ``tree``.  ``work``, if given (one entry per root), counts each root's branches over
        the steps: a measure of the cost that does not depend on which roots are followed together
        (each root's branches, cycles and budget are its own)."""
        L, T = self.L, self.L.T
        steps = 0
        seen: dict = {}
        while len(br):
            if work is not None:
                work += np.bincount(tree.roots(br.node), minlength=len(work))[:len(work)]
            safe, unsafe = self._lookup(br)
            for m in np.nonzero(safe)[0]:
                tree.value[int(br.node[m])] = _SAFE
            for m in np.nonzero(unsafe)[0]:
                tree.value[int(br.node[m])] = _UNSAFE
            br = br.take(np.nonzero(~(safe | unsafe))[0])
            kept = self._kept_on_circles(br)
            for m in np.nonzero(kept)[0]:
                tree.value[int(br.node[m])] = _SAFE
            br = br.take(np.nonzero(~kept)[0])
            br = self._cycles(tree, br, seen)
            if not len(br):
                break
            if steps >= max_crossings or self.P.budget.exceeded("following configurations"):
                break  # leaves stay undecided
            steps += 1
            nxt = []
            side = br.bid % 4
            group = np.where(br.hidx >= 0, 1, np.where(br.qh >= 0, 2, 0))
            for a in range(4):
                for kind in (0, 1, 2):  # numeric heading, on an exact-heading line, exact off the lines
                    m = np.nonzero((side == a) & (group == kind))[0]
                    if not len(m):
                        continue
                    sub = br.take(m)
                    k = sub.bid // 4
                    exact = kind == 1
                    if kind == 1:
                        heads = [L.heads[int(b)][int(h)] for b, h in zip(sub.bid, sub.hidx)]
                        info = (L.head_lo[sub.bid, sub.hidx], L.head_hi[sub.bid, sub.hidx], L.head_mask[sub.bid, sub.hidx])
                        cands = E.border_candidates(T, SIDES[a], k, sub.s_lo, sub.s_hi, exact=heads, exact_info=info)
                        or_rows = L.head_or[sub.bid, sub.hidx]
                    elif kind == 2:
                        heads = [self._hv[int(q)] for q in sub.qh]
                        enc = np.array([self._hv_enc[int(q)] for q in sub.qh], dtype=float).reshape(-1, 2)
                        mask = np.array([E.exact_turn_mask(T, int(kk), q) for kk, q in zip(k, heads)], dtype=np.int64)
                        cands = E.border_candidates(T, SIDES[a], k, sub.s_lo, sub.s_hi, exact=heads,
                                                    exact_info=(enc[:, 0], enc[:, 1], mask))
                        or_rows = mask == (1 << E.TURN_L) | (1 << E.TURN_R)
                    else:
                        heads = None
                        cands = E.border_candidates(T, SIDES[a], k, sub.s_lo, sub.s_hi, sub.h_lo, sub.h_hi)
                        or_rows = np.zeros(len(m), dtype=bool)
                    # chords of headings off the lines stay numeric: there is no line to continue on
                    code, nb, hidx, h_lo, h_hi = self._outcomes(cands, k, SIDES[a], heads if exact else None)
                    circ = self._circles(cands, k, code, hidx, h_lo, h_hi, self._entry(SIDES[a], sub, exact),
                                         {f: getattr(sub, f) for f in _EXTRA_FIELDS}, SIDES[a])
                    cands, code, nb, hidx, h_lo, h_hi = _drop_ruled_out(circ, cands, code, nb, hidx, h_lo, h_hi)
                    self._exact_state(cands, k, code, hidx, h_lo, h_hi, circ, SIDES[a], sub, heads, steps)
                    cands, code, nb, hidx, h_lo, h_hi = self._on_side(cands, code, nb, hidx, h_lo, h_hi, circ)
                    nxt.append(self._expand(tree, sub.node, cands, code, nb, hidx, h_lo, h_hi, or_rows, circ))
            br = _Branches.make([{f: getattr(b, f) for f in _Branches.FIELDS} for b in nxt])
            if len(br):
                # ties under "both" may double the branches of one configuration at every crossing:
                # beyond MAX_BRANCHES a configuration's open branches stay undecided
                roots = tree.roots(br.node)
                count = np.bincount(roots)
                over = count[roots] > MAX_BRANCHES
                if over.any():
                    br = br.take(np.nonzero(~over)[0])

    def classify_border(self, bids, s, theta, hidx, max_crossings: int) -> np.ndarray:
        """Verdict codes of border configurations: directed border ``bids``, position ``s`` (float, exact),
        heading ``theta`` (radians float, taken exactly) where ``hidx < 0``, else the exact heading
        ``heads[bid][hidx]``."""
        n = len(bids)
        tree = _Tree(n)
        s = np.asarray(s, dtype=float)
        th = np.asarray(theta, dtype=float)
        hidx = np.asarray(hidx, dtype=np.int64)
        extra = _no_circles(n)
        extra["qs"] = np.array([self._intern((-1, Fraction(0), Fraction(v))) for v in s.tolist()], dtype=np.int64)
        br = _Branches(np.arange(n, dtype=np.int64), np.asarray(bids, dtype=np.int64), s.copy(), s.copy(),
                       np.where(hidx < 0, th, np.nan), np.where(hidx < 0, th, np.nan), hidx, **extra)
        self.follow(tree, br, max_crossings)
        return np.array([tree.evaluate(r) for r in range(n)], dtype=np.int64)

    def classify_sets(self, bids, s_lo, s_hi, h_lo, h_hi, hidx, max_crossings: int,
                      work: np.ndarray | None = None) -> np.ndarray:
        """Verdict codes of sets of border configurations: on directed border ``bids[m]``, the box
        ``[s_lo, s_hi] x [h_lo, h_hi]`` (radians, in the side's heading range) of headings off the
        border's exact-heading lines where ``hidx[m] < 0``, else the segment ``[s_lo, s_hi]`` of the
        line ``heads[bid][hidx]``.

        "safe" means every configuration of the set is safe: the follower steps enclosures, each
        candidate enclosing the continuation of every configuration of its branch's enclosure, and
        the exact values it carries are identities that hold for each configuration of a branch (its
        unknowns are the configuration's own position on a line), so the argument of
        :meth:`_cycles` holds configuration by configuration.  A set on a border whose cell behind
        is the obstacle or the geofence, or that reaches an end of the border at a vertex of one,
        touches it at time 0: "unsafe".  Only "safe" is used (by :func:`verify`).  ``work``: see
        :meth:`follow` (one entry per set)."""
        L = self.L
        n = len(bids)
        tree = _Tree(n)
        bids = np.asarray(bids, dtype=np.int64)
        s_lo, s_hi = np.asarray(s_lo, dtype=float), np.asarray(s_hi, dtype=float)
        hidx = np.asarray(hidx, dtype=np.int64)
        k, a = bids // 4, bids % 4
        touch = ((L.target[k, a] == T_UNSAFE) | (L.vertex[k, a, 0] & (s_lo <= 0))
                 | (L.vertex[k, a, 1] & (s_hi >= L.T.d_float)))
        for r in np.nonzero(touch)[0].tolist():
            tree.value[r] = _UNSAFE
        go = np.nonzero(~touch)[0]
        num = hidx[go] < 0
        br = _Branches(go, bids[go], s_lo[go], s_hi[go], np.where(num, np.asarray(h_lo, dtype=float)[go], np.nan),
                       np.where(num, np.asarray(h_hi, dtype=float)[go], np.nan), hidx[go], **_no_circles(len(go)))
        self.follow(tree, br, max_crossings, work)
        return np.array([tree.evaluate(r) for r in range(n)], dtype=np.int64)

    def classify(self, points: np.ndarray, max_crossings: int) -> np.ndarray:
        T, sc = self.L.T, self.L.sc
        pts = _checked_points(points)
        n = len(pts)
        tree = _Tree(n)
        d = T.d_exact
        interior = {"row": [], "k": [], "x": [], "y": [], "th": []}
        border = {f: [] for f in _Branches.FIELDS}
        fast = self._interior_fast(pts)
        if fast is not None:
            f_rows, f_k, f_x, f_y = fast
            slow_rows = np.setdiff1d(np.arange(n), f_rows, assume_unique=True)
        else:
            slow_rows = range(n)
        for r in slow_rows:
            r = int(r)
            x, y, th = (float(v) for v in pts[r])
            fx, fy = Fraction(x), Fraction(y)
            i, j = math.floor(fx / d), math.floor(fy / d)
            on_x = fx == i * d
            on_y = fy == j * d
            # the closed cells containing the point
            ci = [i - 1, i] if on_x else [i]
            cj = [j - 1, j] if on_y else [j]
            cells = [(a, b) for a in ci for b in cj]
            inside = [(a, b) for (a, b) in cells if 0 <= a < sc.nx and 0 <= b < sc.ny]
            if not inside:
                raise InputError(f"point {r} ({x}, {y}) lies outside the map")
            kinds = [sc.kind(a, b) for (a, b) in inside]
            if CellKind.FREE not in kinds:
                raise InputError(f"point {r} ({x}, {y}) does not lie in a free cell")
            if CellKind.OBSTACLE in kinds or (len(inside) < len(cells) and sc.outside is Outside.OBSTACLE):
                tree.value[r] = _UNSAFE  # touches the obstacle (or the geofence) at time 0
                continue
            if not (on_x or on_y):
                interior["row"].append(r)
                interior["k"].append(T.index[(i, j)])
                interior["x"].append(_enclose(fx - i * d))
                interior["y"].append(_enclose(fy - j * d))
                interior["th"].append(th)
                continue
            if on_x and on_y:
                tree.value[r] = _UNDECIDED  # a grid vertex: measure zero (docs/model-decisions.md)
                continue
            # on one border line: the cell the motion goes into (MODEL decision 3)
            c, s_ = math.cos(th), math.sin(th)
            if on_x:
                comp, s_val = c, fy - j * d
                into = (i, j) if comp > 0 else (i - 1, j)
                side = Side.W if comp > 0 else Side.E
            else:
                comp, s_val = s_, fx - i * d
                into = (i, j) if comp > 0 else (i, j - 1)
                side = Side.S if comp > 0 else Side.N
            if abs(comp) < 1e-12:
                tree.value[r] = _UNDECIDED  # along the grid line: measure zero
                continue
            if (not (0 <= into[0] < sc.nx and 0 <= into[1] < sc.ny) or sc.kind(*into) is CellKind.GOAL
                    or self.P.proved[T.index[into]]):
                tree.value[r] = _SAFE  # leaves the analysed area under "exit", arrives, or into a proved cell
                continue
            lo, _ = HEADING_RANGE_DEG[side]
            base = lo * math.pi / 180
            (h_lo_,), (h_hi_,) = _into_range(np.array([th]), np.array([th]), base)
            sv = float(s_val)
            border["node"].append(r)
            border["bid"].append(4 * T.index[into] + SIDE_INDEX[side])
            s_lo_ = sv if Fraction(sv) == s_val else np.nextafter(sv, -np.inf)
            s_hi_ = sv if Fraction(sv) == s_val else np.nextafter(sv, np.inf)
            border["s_lo"].append(s_lo_)
            border["s_hi"].append(s_hi_)
            border["h_lo"].append(h_lo_)
            border["h_hi"].append(h_hi_)
            bid = border["bid"][-1]
            # heading 0.0 is the one exact number of degrees a float in radians can state: decide the
            # turn, the straight flight and the tie on it exactly (on the border's line, or as a heading
            # known exactly off the lines)
            q0 = normalise_on_side(side, Fraction(0)) if th == 0.0 else None
            on_line = q0 is not None and q0 in self.L.heads[bid]
            border["hidx"].append(self.L.heads[bid].index(q0) if on_line else -1)
            border["qh"].append(self._intern_heading(q0, self._heading_enclosure(q0))
                                if q0 is not None and not on_line else -1)
            border["qs"].append(self._intern((-1, Fraction(0), s_val)))
        starts = []
        rows = np.asarray(interior["row"], dtype=np.int64)
        k = np.asarray(interior["k"], dtype=np.int64)
        # cell-local coordinates: the subtraction above is exact in Fractions; enclose the float
        xs = np.asarray(interior["x"], dtype=float).reshape(-1, 2)
        ys = np.asarray(interior["y"], dtype=float).reshape(-1, 2)
        ths = np.asarray(interior["th"], dtype=float)
        if fast is not None and len(f_rows):
            rows = np.concatenate([rows, f_rows])
            k = np.concatenate([k, f_k])
            xs = np.concatenate([xs, f_x])
            ys = np.concatenate([ys, f_y])
            ths = np.concatenate([ths, pts[f_rows, 2]])
            order = np.argsort(rows, kind="stable")
            rows, k, xs, ys, ths = rows[order], k[order], xs[order], ys[order], ths[order]
        in_proved = self.P.proved[k] if len(rows) else np.zeros(0, dtype=bool)
        if in_proved.any():  # inside a cell whose every configuration is proved safe
            for r in rows[in_proved].tolist():
                tree.value[r] = _SAFE
            keep = ~in_proved
            rows, k, xs, ys, ths = rows[keep], k[keep], xs[keep], ys[keep], ths[keep]
        if len(rows):
            cands, und = E.interior_candidates(T, k, xs[:, 0], ys[:, 0], ths, xs[:, 1], ys[:, 1])
            for r in rows[und]:
                tree.value[int(r)] = _UNDECIDED
            code, nb, hidx, h_lo, h_hi = self._outcomes(cands, k, None, None)
            or_rows = np.zeros(len(rows), dtype=bool)
            if T.tie is Tie.BOTH:
                for r0 in np.nonzero(ths == 0.0)[0]:
                    or_rows[r0] = T.turns_exact(int(k[r0]), Fraction(0)) == (E.TURN_L, E.TURN_R)
            ent = {"x_lo": xs[:, 0], "x_hi": xs[:, 1], "y_lo": ys[:, 0], "y_hi": ys[:, 1], "th_lo": ths, "th_hi": ths}
            circ = self._circles(cands, k, code, hidx, h_lo, h_hi, ent, None) if len(cands) else None
            if circ is not None:
                cands, code, nb, hidx, h_lo, h_hi = _drop_ruled_out(circ, cands, code, nb, hidx, h_lo, h_hi)
            starts.append(self._expand(tree, rows, cands, code, nb, hidx, h_lo, h_hi, or_rows, circ) if len(cands) else _Branches.make([]))
            # rows without candidates that were not undecided cannot occur; _expand marks them undecided
        if border["node"]:
            starts.append(_Branches.make([{f: np.asarray(border[f], dtype=(np.int64 if f in _Branches.INT_FIELDS else float))
                                           for f in border if border[f]}]))
        br = _Branches.make([{f: getattr(b, f) for f in _Branches.FIELDS} for b in starts])
        self.follow(tree, br, max_crossings)
        return np.array([tree.evaluate(r) for r in range(n)], dtype=np.int64)


# -- statistics -------------------------------------------------------------------------------------


class UnsafeFraction(NamedTuple):
    """A cell's sampled unsafe fraction: ``estimate`` and the Clopper–Pearson bounds ``low``, ``high``.

    A tuple, so ``est, lo, hi = result.unsafe_fraction(i, j)`` keeps working."""

    estimate: float
    low: float
    high: float

    def __repr__(self) -> str:
        return f"UnsafeFraction(estimate={self.estimate:.4g}, low={self.low:.4g}, high={self.high:.4g})"


#: relative widening of the Clopper–Pearson quantiles, far above the error of ``scipy.special.betaincinv``
_CP_WIDEN = 1e-12


def _beta_quantile(a: int, b: int, q: float) -> float:
    from scipy.special import betaincinv

    return float(betaincinv(a, b, q))


@functools.lru_cache(maxsize=4096)
def clopper_pearson(k: int, n: int, confidence: float) -> tuple[float, float]:
    """Two-sided Clopper–Pearson interval for ``k`` successes in ``n`` trials (rounded outward).

    The lower end is the ``(1 - confidence) / 2`` quantile of Beta(k, n - k + 1), the upper end the
    ``(1 + confidence) / 2`` quantile of Beta(k + 1, n - k) (``scipy.special.betaincinv``), each
    widened by a relative ``1e-12``; an upper end above 1/2 is computed as one minus the lower end
    for ``n - k`` (the interval's symmetry), so that the widening is relative to its distance from 1."""
    if n == 0:
        return (0.0, 1.0)
    alpha2 = (1 - confidence) / 2
    lower = 0.0 if k == 0 else _beta_quantile(k, n - k + 1, alpha2) * (1 - _CP_WIDEN)
    if k == n:
        upper = 1.0
    else:
        upper = _beta_quantile(k + 1, n - k, 1 - alpha2) * (1 + _CP_WIDEN)
        if upper > 0.5:
            upper = float(np.nextafter(1.0 - _beta_quantile(n - k, k + 1, alpha2) * (1 - _CP_WIDEN), np.inf))
    return (max(0.0, lower), min(1.0, upper))


# -- the result ---------------------------------------------------------------------------------------


@dataclass
class CellReport:
    """What :func:`verify` found about one free cell (:meth:`VerifyResult.cell_report`)."""

    cell: tuple[int, int]
    status: str  # "unsafe" / "safe" / "undecided"
    reason: str
    unsafe_fraction: UnsafeFraction  # estimate, low, high (a tuple given here is converted)
    samples: dict
    witness: Witness | None = None

    def __post_init__(self):
        self.unsafe_fraction = UnsafeFraction(*self.unsafe_fraction)

    @property
    def verdict(self) -> Verdict:
        return Verdict.of(self.status)


class VerifyResult:
    """What :func:`verify` proved about a scenario (see the module docstring).

    ``cell_status(i, j)`` is ``"safe"`` (proved: no configuration in the cell
    reaches the obstacle), ``"unsafe"`` (proved, with a witness) or
    ``"undecided"`` (neither could be proved at the chosen resolution; never
    counted as safe).  ``cell_verdict(i, j)`` is the same as a :class:`Verdict`
    for every cell of the map (``OBSTACLE`` and ``GOAL`` for the others);
    ``verdicts()`` is the grid of those codes as an ``(ny, nx)`` array indexed
    ``[j, i]`` (row 0 is the southern row) and ``cells()`` the same per cell as
    a list of dicts (docs/api.md).
    """

    def __init__(self, scenario: Scenario, settings: VerifySettings, layout: _Layout, prop: _Propagator,
                 cells: dict, stats: dict, inductive: bool):
        self.scenario = scenario
        self.settings = settings
        self._L = layout
        self._P = prop
        self._F = _Follower(prop)
        self._cells: dict[tuple[int, int], CellReport] = cells
        self.stats = stats
        self.inductive = inductive
        # set by verify when the run reached its budget (a BudgetStop)
        self.stopped = None

    @property
    def stopped_message(self) -> str | None:
        """Which budget the run reached, in which stage and when; None for a complete run."""
        st = self.settings
        return None if self.stopped is None else self.stopped.message(st.max_seconds, st.max_memory_mb)

    # -- verdicts
    def cell_status(self, i: int, j: int) -> str:
        """``"unsafe"``, ``"safe"`` or ``"undecided"`` for free cell ``(i, j)`` (:class:`InputError` otherwise)."""
        return self._cell(i, j).status

    def cell_verdict(self, i: int, j: int) -> Verdict:
        """The :class:`Verdict` of any cell ``(i, j)`` of the map: the free cell's verdict, or
        ``Verdict.OBSTACLE`` / ``Verdict.GOAL``; :class:`InputError` outside the map."""
        sc = self.scenario
        if not (isinstance(i, (int, np.integer)) and isinstance(j, (int, np.integer)) and sc.in_map(int(i), int(j))):
            raise InputError(f"cell ({i}, {j}) is not a cell of the {sc.nx}x{sc.ny} map")
        kind = sc.kind(int(i), int(j))
        if kind is CellKind.OBSTACLE:
            return Verdict.OBSTACLE
        if kind is CellKind.GOAL:
            return Verdict.GOAL
        return self._cell(i, j).verdict

    def cell_report(self, i: int, j: int) -> CellReport:
        """Everything :func:`verify` found about free cell ``(i, j)``: status, reason, unsafe fraction,
        sample counts, witness."""
        return self._cell(i, j)

    def verdicts(self) -> np.ndarray:
        """The verdict of every cell as an ``(ny, nx)`` ``int8`` array of :class:`Verdict` codes.

        Indexed ``[j, i]``: ``verdicts()[j, i] == cell_verdict(i, j)``; row ``j = 0`` is the southern
        row, so ``matplotlib.pyplot.imshow(result.verdicts(), origin="lower")`` draws north up."""
        g = kind_grid(self.scenario)
        for (i, j), rep in self._cells.items():
            g[j, i] = rep.verdict
        return g

    def cells(self) -> list[dict]:
        """One dict of plain values per cell of the map (pandas-free; ``pandas.DataFrame(result.cells())``
        works): ``i``, ``j``, ``verdict``, ``status``, ``reason``, ``estimate``, ``low``, ``high``,
        sample counts and the witness's ``witness_x``, ``witness_y``, ``witness_theta`` (radians),
        ``witness_theta_deg`` (degrees in [0, 360)); see :func:`vfexact.verdicts.cell_table`."""
        return cell_table(self)

    def __repr__(self) -> str:
        return result_repr(self)

    def _repr_html_(self) -> str:
        return result_html(self)

    def _cell(self, i, j) -> CellReport:
        try:
            return self._cells[(int(i), int(j))]
        except KeyError:
            raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario") from None

    def unsafe_cells(self) -> list[tuple[int, int]]:
        return [c for c, r in sorted(self._cells.items()) if r.status == "unsafe"]

    def safe_cells(self) -> list[tuple[int, int]]:
        return [c for c, r in sorted(self._cells.items()) if r.status == "safe"]

    def undecided_cells(self) -> list[tuple[int, int]]:
        return [c for c, r in sorted(self._cells.items()) if r.status == "undecided"]

    def witness(self, i: int, j: int) -> Witness | None:
        return self._cell(i, j).witness

    def unsafe_fraction(self, i: int, j: int) -> UnsafeFraction:
        """``(estimate, low, high)`` of the unsafe fraction of the cell's configuration volume (a named tuple).

        Exactly 0 for a proved-safe cell.  Otherwise from ``samples_per_cell``
        uniform samples classified exactly; the bounds are Clopper–Pearson at
        ``settings.confidence`` with undecided samples counted against both
        bounds (a statistical statement, not a proof).
        """
        return self._cell(i, j).unsafe_fraction

    # -- queries
    def classify(self, points, *, workers: int | None = None, codes: bool = False) -> np.ndarray:
        """``"unsafe"`` / ``"safe"`` / ``"undecided"`` for each row (x, y, theta radians) of ``points``.

        Every point of the map has an answer: a point in or touching an obstacle cell (or, under
        ``outside = "obstacle"``, on the map edge) is unsafe, a point in a goal cell that touches no
        obstacle is safe, and a point in a free cell is followed.  A point outside the map raises
        :class:`InputError` naming its row in ``points``.  ``codes=True`` returns the
        :class:`Verdict` codes (``int64``) instead of the strings.

        ``workers``: processes to split the points over (``None``: ``VFEXACT_WORKERS`` if set, else
        every usable CPU from 8,192 points up).  The verdicts do not depend on it; input errors are
        found before any process starts."""
        pts = as_points(points)
        out = predecide(self.scenario, pts)
        rest = np.nonzero(out < 0)[0]
        if len(rest):
            n = _resolve_workers(workers, len(rest), threshold=2 * _MIN_CHUNK_POINTS)
            out[rest] = _classify_parallel(self._P, self._F, pts[rest], self.settings.max_crossings, n)
        elif workers is not None:
            _resolve_workers(workers, 0)  # the argument is still checked
        if codes:
            return out
        return np.array(VERDICTS, dtype=object)[out].astype(str) if len(out) else np.zeros(0, dtype="<U9")

    def border_set(self, i: int, j: int, side: str | Side) -> "BorderTube":
        """The enclosure of ``B_b`` on the directed border into free cell ``(i, j)`` across ``side``."""
        side = Side(side)
        k = self._L.T.index.get((int(i), int(j)))
        if k is None:
            raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario")
        return BorderTube(self._L, self._P, 4 * k + SIDE_INDEX[side])

    def band(self) -> dict:
        """The undecided band ``O \\ I``: box sizes and its total measure over all borders."""
        L, P, st = self._L, self._P, self.settings
        ds = float(L.s_edges[1] - L.s_edges[0])
        dh = math.pi / st.heading_boxes
        gap2 = int((P.S2o & ~P.S2i).sum())
        gap1 = int((P.S1o & ~P.S1i).sum())
        return {
            "box_width_m": ds,
            "box_height_rad": dh,
            "line_box_width_m": float(L.line_edges[1] - L.line_edges[0]),
            "band_boxes_2d": gap2,
            "band_area_m_rad": gap2 * ds * dh,
            "band_boxes_1d": gap1,
            "band_length_m": gap1 * float(L.line_edges[1] - L.line_edges[0]),
        }

    # -- report
    def to_dict(self) -> dict:
        sc = self.scenario
        cells = []
        for (i, j), rep in sorted(self._cells.items()):
            est, lo, hi = rep.unsafe_fraction
            cells.append({
                "i": i, "j": j, "status": rep.status, "reason": rep.reason,
                # no samples (samples_per_cell = 0): no estimate, null in the report
                "unsafe_fraction": {"estimate": est if math.isfinite(est) else None, "lower": lo, "upper": hi},
                "samples": rep.samples,
                "witness": rep.witness.to_dict() if rep.witness is not None else None,
            })
        borders = []
        L, P = self._L, self._P
        for bid in range(L.nb):
            if not (P.S2o[bid].any() or P.S1o[bid].any()):
                continue
            t = BorderTube(L, P, bid)
            borders.append(t.summary())
        counts = {s: sum(1 for r in self._cells.values() if r.status == s) for s in ("safe", "unsafe", "undecided")}
        return {
            "schema": SCHEMA,
            "scenario": {
                "name": sc.name if hasattr(sc, "name") else None,
                "sha256": self.stats.get("scenario_sha256"),
                "nx": sc.nx, "ny": sc.ny,
                "cell_size": float(sc.d), "cell_size_exact": exact_text(Fraction(sc.d)),
                "turn_radius": float(sc.r), "turn_radius_exact": exact_text(Fraction(sc.r)),
                "tie": Tie(sc.tie).value, "outside": Outside(sc.outside).value,
                "obstacles": [[i, j] for i, j in sc.cells() if sc.kind(i, j) is CellKind.OBSTACLE],
                "goals": [[i, j] for i, j in sc.cells() if sc.kind(i, j) is CellKind.GOAL],
                "frame": sc.frame.to_dict() if getattr(sc, "frame", None) is not None else None,
            },
            "settings": asdict(self.settings),
            "summary": {**counts, "free_cells": len(self._cells), "inductive_check": self.inductive,
                        "stopped": self.stopped.to_dict() if self.stopped is not None else None},
            "band": self.band(),
            "statistics": {k: v for k, v in self.stats.items() if k not in ("seconds", "scenario_sha256")},
            "cells": cells,
            "borders": borders,
            "model": "docs/model.md",
            "measure_zero_policy": "grazes, vertex passages and flight along grid lines that the enclosures cannot decide are "
                                   "counted as possibly unsafe in the outer sets and answered 'undecided' by classify",
        }

    def to_json(self, path, scenario_path=None) -> None:
        """Write the report (schema ``vfexact.verify/2``, ``docs/report-schema.md``).

        The same scenario and settings give a byte-identical file (no times,
        no absolute paths).  ``scenario_path``, if given, adds the input
        file's name and SHA-256.
        """
        doc = self.to_dict()
        if scenario_path is not None:
            data = Path(scenario_path).read_bytes()
            doc["scenario"]["file"] = Path(scenario_path).name
            doc["scenario"]["file_sha256"] = hashlib.sha256(data).hexdigest()
        text = json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"
        Path(path).write_text(text, encoding="utf-8")


class BorderTube:
    """The certified enclosure of ``B_b`` on one directed border: outer and inner box sets.

    ``outer2``/``inner2``: boolean ``(s_boxes, heading_boxes)`` arrays of the
    2-D part; ``lines``: ``{exact heading (Fraction degrees): (outer, inner)}``
    boolean arrays of ``line_boxes`` segments; ``s_edges``, ``heading_edges``
    (radians), ``line_edges``: the box edges.
    """

    def __init__(self, L: _Layout, P: _Propagator, bid: int):
        self.cell = L.T.cells[bid // 4]
        self.side = SIDES[bid % 4]
        self.s_edges = L.s_edges
        self.heading_edges = L.h_edges[self.side]
        self.line_edges = L.line_edges
        self.outer2 = P.S2o[bid].copy()
        self.inner2 = P.S2i[bid].copy()
        self.lines = {h: (P.S1o[bid, n].copy(), P.S1i[bid, n].copy()) for n, h in enumerate(L.heads[bid])}

    def is_empty(self) -> bool:
        """True when the outer set is empty: no configuration on this border reaches the obstacle (proved)."""
        return not (self.outer2.any() or any(o.any() for o, _ in self.lines.values()))

    def area(self) -> tuple[float, float]:
        """Certified enclosure (m·rad) of the 2-D measure of ``B_b``: [inner area, outer area]."""
        ds = np.diff(self.s_edges)[:, None]
        dh = np.diff(self.heading_edges)[None, :]
        a = ds * dh
        return float((a * self.inner2).sum()), float((a * self.outer2).sum())

    def summary(self) -> dict:
        """The border's entry of report.json (``borders[]``); line headings in degrees in [0, 360)."""
        ai, ao = self.area()
        return {
            "cell": list(self.cell), "side": self.side.value,
            "area_inner": ai, "area_outer": ao,
            "boxes_outer": int(self.outer2.sum()), "boxes_inner": int(self.inner2.sum()),
            "lines": [
                {"heading_deg": float(Fraction(h) % 360), "heading_deg_exact": exact_text(Fraction(h) % 360),
                 "segments_outer": int(o.sum()), "segments_inner": int(i.sum())}
                for h, (o, i) in self.lines.items()
            ],
        }

    def __repr__(self) -> str:
        lines = ", ".join(f"{exact_text(Fraction(h) % 360)} deg: {int(o.sum())}/{len(o)} outer, {int(i.sum())} inner"
                          for h, (o, i) in self.lines.items())
        return (f"<BorderTube cell={self.cell} side={self.side.value}: 2-D {int(self.outer2.sum())}/{self.outer2.size} "
                f"boxes outer, {int(self.inner2.sum())} inner; lines [{lines}]"
                f"{' (empty: proved safe)' if self.is_empty() else ''}>")

    def polygons(self, which: str = "outer"):
        """The 2-D part as a shapely (Multi)Polygon in (s, heading radians): union of the outer or inner boxes."""
        from shapely.geometry import box as _box
        from shapely.ops import unary_union

        arr = self.outer2 if which == "outer" else self.inner2
        se, he = self.s_edges, self.heading_edges
        return unary_union([_box(se[a], he[b], se[a + 1], he[b + 1]) for a, b in zip(*np.nonzero(arr))])


# -- the main job ---------------------------------------------------------------------------------


def _backed_up(T: E.CellTable, k: int, side: Side, s: float, theta: float, exact: Fraction | None, eps: float):
    """A point strictly inside cell ``k`` whose path reaches ``(side, s)`` with heading ``theta`` (candidate witness)."""
    d = T.d_float
    r = float(T.r_exact)
    px, py = {Side.W: (0.0, s), Side.E: (d, s), Side.S: (s, 0.0), Side.N: (s, d)}[side]
    tc = T.theta_c[k]
    if exact is not None and (tc - exact) % 360 == 0:
        return px - eps * math.cos(theta), py - eps * math.sin(theta), theta
    e = (float(tc) * math.pi / 180 - theta + math.pi) % (2 * math.pi) - math.pi
    if abs(abs(e) - math.pi) < 1e-9 or abs(e) < 1e-9:
        return None
    a = eps / r
    if e > 0:  # turning left onto the border
        cx, cy = px - r * math.sin(theta), py + r * math.cos(theta)
        t0 = theta - a
        return cx + r * math.sin(t0), cy - r * math.cos(t0), t0
    cx, cy = px + r * math.sin(theta), py - r * math.cos(theta)
    t0 = theta + a
    return cx - r * math.sin(t0), cy + r * math.cos(t0), t0


def _witness_candidates(L: _Layout, P: _Propagator, k: int, per_border: int = 6) -> list[tuple[float, float, float]]:
    """Candidate witnesses (cell-local x, y, theta): backed up from inner boxes, and probes at obstacle sides and vertices."""
    T = L.T
    d = T.d_float
    out = []
    eps = min(d, float(T.r_exact)) / 256
    for a, side in enumerate(SIDES):
        tb = int(L.target_bid[k, a])
        if tb >= 0:
            tside = side.opposite
            he = L.h_edges[tside]
            boxes = np.argwhere(P.S2i[tb])
            if len(boxes):
                pick = boxes[np.linspace(0, len(boxes) - 1, min(per_border, len(boxes))).astype(int)]
                for bk, bt in pick:
                    s = (L.s_edges[bk] + L.s_edges[bk + 1]) / 2
                    th = (he[bt] + he[bt + 1]) / 2
                    p = _backed_up(T, k, side, s, th, None, eps)
                    if p is not None:
                        out.append(p)
            for hidx, h in enumerate(L.heads[tb]):
                segs = np.nonzero(P.S1i[tb, hidx])[0]
                if len(segs):
                    pick = segs[np.linspace(0, len(segs) - 1, min(per_border, len(segs))).astype(int)]
                    for bk in pick:
                        s = (L.line_edges[bk] + L.line_edges[bk + 1]) / 2
                        p = _backed_up(T, k, side, s, float(h) * math.pi / 180, h, eps)
                        if p is not None:
                            out.append(p)
        # straight at an obstacle side or vertex from just inside
        out_dir = {Side.W: math.pi, Side.E: 0.0, Side.S: -math.pi / 2, Side.N: math.pi / 2}[side]
        delta = d / 512
        if L.target[k, a] == T_UNSAFE and tb < 0:
            for f in (0.5, 0.25, 0.75):
                px, py = {Side.W: (delta, f * d), Side.E: (d - delta, f * d), Side.S: (f * d, delta), Side.N: (f * d, d - delta)}[side]
                for dt in (0.0, 0.3, -0.3):
                    out.append((px, py, out_dir + dt))
        for end in (0, 1):
            if L.vertex[k, a, end]:
                vx, vy = {Side.W: (0.0, end * d), Side.E: (d, end * d), Side.S: (end * d, 0.0), Side.N: (end * d, d)}[side]
                px = vx + (delta if vx == 0 else -delta)
                py = vy + (delta if vy == 0 else -delta)
                out.append((px, py, math.atan2(vy - py, vx - px)))
    return [p for p in out if 0 < p[0] < d and 0 < p[1] < d]


def _border_point(i: int, j: int, side: Side, s: float, d: float) -> tuple[float, float]:
    x0, y0 = i * d, j * d
    return {Side.W: (x0, y0 + s), Side.E: (x0 + d, y0 + s), Side.S: (x0 + s, y0), Side.N: (x0 + s, y0 + d)}[side]


def _spread(idx: np.ndarray, m: int) -> np.ndarray:
    if len(idx) <= m:
        return idx
    return idx[np.linspace(0, len(idx) - 1, m).astype(int)]


def _outer_backups(L: _Layout, P: _Propagator, k: int, per_border: int = 24):
    """Interior points backed up from the centres of outer boxes on the borders leading out of cell ``k``."""
    T = L.T
    d = T.d_float
    eps = min(d, float(T.r_exact)) / 256
    out = []
    for a, side in enumerate(SIDES):
        tb = int(L.target_bid[k, a])
        if tb < 0:
            continue
        he = L.h_edges[side.opposite]
        for bk, bt in _spread(np.argwhere(P.S2o[tb] & ~P.S2i[tb]), per_border):
            p = _backed_up(T, k, side, (L.s_edges[bk] + L.s_edges[bk + 1]) / 2, (he[bt] + he[bt + 1]) / 2, None, eps)
            if p is not None and 0 < p[0] < d and 0 < p[1] < d:
                out.append(p)
    return out


def _outer_backup_points(L: _Layout, P: _Propagator, cells: list[int], per_border: int = 24):
    """:func:`_outer_backups` of every cell of ``cells`` in map coordinates: ``(points, cell)`` arrays."""
    d = L.T.d_float
    pts, owner = [], []
    for k in cells:
        i, j = L.T.cells[k]
        for p in _outer_backups(L, P, k, per_border):
            pts.append((i * d + p[0], j * d + p[1], p[2]))
            owner.append(k)
    return np.asarray(pts, dtype=float).reshape(-1, 3), np.asarray(owner, dtype=np.int64)


def _outer_border_configs(L: _Layout, P: _Propagator, bid: int, per_part: int = 24):
    """(s, theta, hidx) at the centres of outer boxes and segments of directed border ``bid`` (into its cell)."""
    side = SIDES[bid % 4]
    he = L.h_edges[side]
    out = []
    for bk, bt in _spread(np.argwhere(P.S2o[bid]), per_part):
        out.append((float((L.s_edges[bk] + L.s_edges[bk + 1]) / 2), float((he[bt] + he[bt + 1]) / 2), -1))
    for h in range(len(L.heads[bid])):
        for bk in _spread(np.nonzero(P.S1o[bid, h])[0], per_part):
            out.append((float((L.line_edges[bk] + L.line_edges[bk + 1]) / 2), 0.0, h))
    return out


def _sha256_scenario(sc: Scenario) -> str:
    return hashlib.sha256(sc.to_json().encode("utf-8")).hexdigest()


def _interleaved(P: _Propagator, items, workers: int, min_chunk: int, here: Callable, there: Callable) -> list:
    """``here(items)``, one result per item, or with at least ``2 * min_chunk`` items and two workers
    the same results from ``there`` (a module-level function of one chunk) on the interleaved chunks
    ``items[w::n]`` in ``n`` forked processes.  Every item's result is independent of the others, so
    the split does not change them; interleaved, every worker gets a share of every cell's items."""
    n = min(workers, len(items) // min_chunk)
    with _open_pool(P, n) as pool:
        if pool is None:
            return list(here(items))
        res = pool.map(there, [items[w::n] for w in range(n)])
    out = [None] * len(items)
    for w in range(n):
        out[w::n] = list(res[w])
    return out


#: outer boxes per exit border backed up to candidate witnesses in a cell that has none after the samples
WITNESS_MORE_BACKUPS = 128
#: the box proof of a cell (:func:`_box_proofs`): cells with at most BOX_PROOF_CELL_SETS outer boxes
#: and segments on the borders out of them are tried; each box is followed as its parts after
#: BOX_PROOF_FIRST levels of subdivision (a box into 2 x 2, a segment into 2 per level), a part left
#: undecided is split again, down to BOX_PROOF_DEPTH levels; each set for at most BOX_PROOF_CROSSINGS
#: crossings (a set that closes a loop does so within a few laps).  Cells with more sets, up to
#: BOX_PROOF_LARGE, are tried with their sets as they are (no first subdivision), within a budget of
#: work (see _box_proofs): where the outer set spreads along trajectories that loop (circles the
#: policy keeps, :meth:`_Follower.invariant_circle`), the sets are decided whole and cheaply
BOX_PROOF_CELL_SETS = 64
BOX_PROOF_FIRST = 2
BOX_PROOF_DEPTH = 4
BOX_PROOF_CROSSINGS = 32
BOX_PROOF_LARGE = 16384
BOX_PROOF_LARGE_WORK = 100_000
BOX_PROOF_LARGE_CHUNK = 512
BOX_PROOF_LARGE_PROBE = 8
BOX_PROOF_LARGE_STEPS = 16
_MIN_CHUNK_SETS = 256


def _border_sets_out(L: _Layout, P: _Propagator, k: int) -> np.ndarray:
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


def _box_proofs(L: _Layout, P: _Propagator, F: "_Follower", cells: list[int], max_crossings: int, workers: int,
                progress: Callable | None = None) -> tuple[set[int], dict]:
    """The cells of ``cells`` proved safe by following, as sets, every outer box and segment on every
    border out of them (:meth:`_Follower.classify_sets`), subdivided (:data:`BOX_PROOF_DEPTH`).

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
    spent = 0  # work on the large cells (branches stepped, :meth:`_Follower.follow`)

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


def _classify_parallel(P: _Propagator, F: "_Follower", pts: np.ndarray, max_crossings: int, workers: int) -> np.ndarray:
    """``F.classify(pts)``, split over ``workers`` forked processes when there are enough points."""
    if not len(pts):
        return np.zeros(0, dtype=np.int64)
    return np.asarray(_interleaved(P, pts, workers, _MIN_CHUNK_POINTS, lambda p: F.classify(p, max_crossings),
                                   functools.partial(_pool_classify, max_crossings=max_crossings)), dtype=np.int64)


def _simulate_parallel(P: _Propagator, jobs: list, workers: int) -> list:
    """:func:`_simulate_jobs`, split over ``workers`` forked processes when there are enough jobs."""
    return _interleaved(P, jobs, workers, _MIN_CHUNK_SIMULATIONS, lambda j: _simulate_jobs(P.L.sc, j), _pool_simulate)


def verify(scenario: Scenario, settings: VerifySettings | None = None, *, progress: Callable | None = None,
           workers: int | None = None) -> VerifyResult:
    """Compute the certified border sets of ``scenario`` and a verdict per free cell (module docstring).

    ``progress``, if given, is called as ``progress(stage, done, total)``.  ``workers``: processes
    for the images of the cells and the classification of the samples (``None``: the
    ``VFEXACT_WORKERS`` environment variable if set, else every usable CPU on maps of 150 free
    cells or more and one process below).  The result does not depend on it.
    """
    from .sim import Outcome

    if not isinstance(scenario, Scenario):
        raise InputError(f"verify needs a Scenario (see vfexact.load_scenario), got {type(scenario).__name__}")
    st = settings or VerifySettings()
    if not isinstance(st, VerifySettings):
        raise InputError(f"settings must be a VerifySettings, got {type(st).__name__}")
    t0 = time.perf_counter()
    L = _Layout(scenario, st)

    def prog_prop(which, rounds, mapped, pending):
        if progress:
            progress(f"propagate ({which})", mapped, L.nc)

    budget = Budget(st.max_seconds, st.max_memory_mb)
    P = _Propagator(L, prog_prop, budget)
    seeds = {k for k in range(L.nc) if L.touches[k]}
    n_workers = _resolve_workers(workers, L.nc)
    with _open_pool(P, n_workers) as P.pool:
        try:
            P.run("outer", seeds)
            if P.complete:
                P.run("inner", seeds)
        finally:
            P.pool = None
    if P.complete:
        inductive = P.check_inductive()
        if not inductive:  # pragma: no cover - a failure of the construction, never of the input
            raise AssertionError("the outer sets are not inductive; refusing to report")
    else:
        # stopped before the outer fixed point: its sets enclose nothing, so every border set is taken
        # to be the whole border (nothing is safe by the sets; goals and exits still are); the inner
        # sets are kept empty (an unfinished inner iteration would still be sound, but is not needed)
        inductive = False
        P.S2o[:] = True
        P.S1o[:] = True
        P.S2i[:] = False
        P.S1i[:] = False
    t_prop = time.perf_counter() - t0
    F = _Follower(P)
    T = L.T
    # status candidates per cell
    maybe = np.zeros(L.nc, dtype=bool)
    for k in range(L.nc):
        if L.touches[k]:
            maybe[k] = True
            continue
        for a in range(4):
            tb = int(L.target_bid[k, a])
            if tb >= 0 and (P.S2o[tb].any() or P.S1o[tb].any()):
                maybe[k] = True
    # uniform samples of the not-proved-safe cells
    d = T.d_float
    ns = st.samples_per_cell
    sample_rows, sample_cell = [], []
    for k in np.nonzero(maybe)[0]:
        i, j = T.cells[k]
        rng = np.random.default_rng([st.seed, i, j])
        u = rng.random((ns, 3))
        sample_rows.append(np.column_stack([(i + u[:, 0]) * d, (j + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi]))
        sample_cell.append(np.full(ns, k))
    pts = np.concatenate(sample_rows) if sample_rows else np.zeros((0, 3))
    pcell = np.concatenate(sample_cell) if sample_cell else np.zeros(0, dtype=np.int64)
    # witness candidates; progress counts the cells that may be unsafe and those with a witness so far
    n_maybe = int(maybe.sum())

    def prog_witnesses():
        if progress:
            progress("witnesses", len(witnesses), n_maybe)

    witnesses: dict[int, Witness] = {}
    prog_witnesses()
    wc_rows, wc_cell = [], []
    for k in np.nonzero(maybe)[0]:
        i, j = T.cells[k]
        for (x, y, th) in _witness_candidates(L, P, int(k)):
            wc_rows.append((i * d + x, j * d + y, th))
            wc_cell.append(k)
    wpts = np.asarray(wc_rows, dtype=float).reshape(-1, 3)
    wcell = np.asarray(wc_cell, dtype=np.int64)
    wcodes = _classify_parallel(P, F, wpts, st.max_crossings, n_workers)
    # witnesses: certified candidates, confirmed by the 50-digit simulator
    n_confirm_fail = 0
    unconfirmed: dict[int, Witness] = {}

    def confirm_first(jobs, limit=4):
        """Per cell, the first of its (at most ``limit``) candidates ``(k, x, y, th, exact, on_border)``,
        in the order given, that the 50-digit simulator confirms: the same witnesses, failures and
        counts as trying them one after the other, with the simulations run in waves across workers."""
        nonlocal n_confirm_fail
        per_cell: dict[int, list] = {}
        for job in jobs:
            k = job[0]
            if k not in witnesses and len(per_cell.setdefault(k, [])) < limit:
                per_cell[k].append(job)
        for t in range(limit):
            wave = [c[t] for c in per_cell.values() if len(c) > t and c[0][0] not in witnesses]
            if not wave or budget.exceeded("witnesses"):
                break
            for (k, x, y, th, exact, on_border), traj in zip(wave, _simulate_parallel(P, wave, n_workers)):
                i, j = T.cells[k]
                w = Witness((i, j), float(x), float(y), float(th), traj, traj.outcome is Outcome.OBSTACLE, exact, on_border)
                if w.confirmed:
                    witnesses[k] = w
                    prog_witnesses()
                else:
                    n_confirm_fail += 1
                    unconfirmed.setdefault(k, w)

    def take_interior(pts_, cell_, codes_, limit=4):
        sel = codes_ == _UNSAFE
        confirm_first([(int(k), x, y, th, None, None) for (x, y, th), k in zip(pts_[sel], cell_[sel])], limit)

    take_interior(wpts, wcell, wcodes)
    # the uniform samples after the witness candidates (a run stopped at its budget while classifying
    # them has its witnesses already); the verdicts do not depend on the order
    if progress:
        progress("classify samples", 0, len(pts))
    codes = _classify_parallel(P, F, pts, st.max_crossings, n_workers)
    if progress:
        progress("classify samples", len(pts), len(pts))
    take_interior(pts, pcell, codes)
    # stage 2: outer boxes of the cell's exits (backed up inside) and of its entries (border configurations)
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses]
    if need and not budget.exceeded("witnesses"):
        p2, c2 = _outer_backup_points(L, P, need)
        b_bid, b_s, b_th, b_h, b_cell = [], [], [], [], []
        for k in need:
            for a in range(4):
                bid = 4 * k + a
                for s, th, h in _outer_border_configs(L, P, bid):
                    b_bid.append(bid), b_s.append(s), b_th.append(th), b_h.append(h), b_cell.append(k)
        if len(p2):
            take_interior(p2, c2, F.classify(p2, st.max_crossings))
        if b_bid:
            bc = F.classify_border(b_bid, b_s, b_th, b_h, st.max_crossings)
            jobs = []
            for m in np.nonzero(bc == _UNSAFE)[0]:
                k = b_cell[m]
                side = SIDES[b_bid[m] % 4]
                i, j = T.cells[k]
                x, y = _border_point(i, j, side, b_s[m], d)
                h = b_h[m]
                exact = L.heads[b_bid[m]][h] if h >= 0 else None
                th = float(exact) * math.pi / 180 if exact is not None else b_th[m]
                jobs.append((k, x, y, th, exact, side.value))
            confirm_first(jobs)
    # stage 3: more uniform samples where no witness is known yet
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses]
    if need and st.samples_per_cell and not budget.exceeded("witnesses"):
        extra, ecell = [], []
        for k in need:
            i, j = T.cells[k]
            rng = np.random.default_rng([st.seed, i, j, 1])
            u = rng.random((max(4096, 16 * ns), 3))
            extra.append(np.column_stack([(i + u[:, 0]) * d, (j + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi]))
            ecell.append(np.full(len(u), k))
        ep = np.concatenate(extra)
        ec = np.concatenate(ecell)
        take_interior(ep, ec, F.classify(ep, st.max_crossings))
    # stage 3b: more outer boxes backed up where no witness is known yet (the unsafe part of a cell may
    # be a thin sliver along a border that a spread of a few boxes misses)
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses]
    if need and not budget.exceeded("witnesses"):
        p3, c3 = _outer_backup_points(L, P, need, WITNESS_MORE_BACKUPS)
        if len(p3):
            take_interior(p3, c3, _classify_parallel(P, F, p3, st.max_crossings, n_workers))
    # stage 4: the cells still without a witness, proved safe by following their exits' outer boxes
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses and int(k) not in unconfirmed]
    proved, box_stats = (_box_proofs(L, P, F, need, st.max_crossings, n_workers, progress)
                         if need and not budget.exceeded("box proofs") else (set(), {}))
    if proved:
        P.proved[sorted(proved)] = True
        # the samples in a proved cell are safe (their paths start inside it)
        codes[np.isin(pcell, sorted(proved)) & (codes == _UNDECIDED)] = _SAFE
    cells: dict[tuple[int, int], CellReport] = {}
    for k, (i, j) in enumerate(T.cells):
        if not maybe[k]:
            cells[(i, j)] = CellReport((i, j), "safe", "the outer set is empty on every border leading out of the cell",
                                       (0.0, 0.0, 0.0), {"n": 0, "unsafe": 0, "undecided": 0})
            continue
        sel = pcell == k
        cu = int((codes[sel] == _UNSAFE).sum())
        cd = int((codes[sel] == _UNDECIDED).sum())
        if k in proved:
            cells[(i, j)] = CellReport((i, j), "safe", "every outer box on the borders leading out of the cell is "
                                       "proved safe by following it as a set", (0.0, 0.0, 0.0),
                                       {"n": ns, "unsafe": cu, "undecided": cd})
            continue
        lo = clopper_pearson(cu, ns, st.confidence)[0]
        hi = clopper_pearson(cu + cd, ns, st.confidence)[1]
        frac = (cu / ns if ns else float("nan"), lo, hi)
        samples = {"n": ns, "unsafe": cu, "undecided": cd}
        wit = witnesses.get(k)
        if wit is not None:
            status, reason = "unsafe", "a configuration in the cell is proved to reach the obstacle"
        else:
            wit = unconfirmed.get(k)
            status = "undecided"
            reason = ("the outer set meets a border leading out of the cell, and no witness was found"
                      if wit is None else "a certified witness was not confirmed by the 50-digit simulator")
            if budget.stop is not None:
                reason = f"the run {budget.message()}, before it decided the cell"
        cells[(i, j)] = CellReport((i, j), status, reason, frac, samples, wit)
    stats = dict(P.stats)
    stats.update(P.mapped_stats())
    stats.update({
        "free_cells": L.nc,
        "directed_borders": L.nb,
        "boxes_outer": int(P.S2o.sum()), "boxes_inner": int(P.S2i.sum()),
        "segments_outer": int(P.S1o.sum()), "segments_inner": int(P.S1i.sum()),
        "samples_classified": int(len(pts)), "samples_undecided": int((codes == _UNDECIDED).sum()),
        "witness_candidates": int(len(wpts)), "witness_rechecks_failed": n_confirm_fail,
        "box_proof_cells": 0, "box_proof_proved": 0, "box_proof_sets": 0, **box_stats,
        "scenario_sha256": _sha256_scenario(scenario),
    })
    res = VerifyResult(scenario, st, L, P, cells, stats, inductive)
    res.seconds = {"propagation": t_prop, "total": time.perf_counter() - t0}
    res.stopped = budget.stop
    return res


# -- small helpers of the public classes --------------------------------------------------------------


def _deg_0_360(rad: float) -> float:
    """``rad`` in degrees, reduced to [0, 360) (a value that rounds to 360 is 0)."""
    deg = math.degrees(float(rad)) % 360.0
    return 0.0 if deg >= 360.0 else deg
