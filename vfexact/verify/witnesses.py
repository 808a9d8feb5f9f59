"""Witnesses of unsafe cells: candidates, back-ups from the border sets, the :class:`Witness` record."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .. import engine as E
from ..geometry import Side
from ..scenario import exact_text

from .codes import SIDES, T_UNSAFE

if TYPE_CHECKING:
    from .layout import Layout
    from .propagation import Propagator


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


def _witness_candidates(L: Layout, P: Propagator, k: int, per_border: int = 6) -> list[tuple[float, float, float]]:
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


def _outer_backups(L: Layout, P: Propagator, k: int, per_border: int = 24):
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


def _outer_backup_points(L: Layout, P: Propagator, cells: list[int], per_border: int = 24):
    """:func:`_outer_backups` of every cell of ``cells`` in map coordinates: ``(points, cell)`` arrays."""
    d = L.T.d_float
    pts, owner = [], []
    for k in cells:
        i, j = L.T.cells[k]
        for p in _outer_backups(L, P, k, per_border):
            pts.append((i * d + p[0], j * d + p[1], p[2]))
            owner.append(k)
    return np.asarray(pts, dtype=float).reshape(-1, 3), np.asarray(owner, dtype=np.int64)


def _outer_border_configs(L: Layout, P: Propagator, bid: int, per_part: int = 24):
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


#: outer boxes per exit border backed up to candidate witnesses in a cell that has none after the samples
WITNESS_MORE_BACKUPS = 128


def _deg_0_360(rad: float) -> float:
    """``rad`` in degrees, reduced to [0, 360) (a value that rounds to 360 is 0)."""
    deg = math.degrees(float(rad)) % 360.0
    return 0.0 if deg >= 360.0 else deg
