"""Turning circles the policy keeps: the follower's rules for trajectories that loop."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .. import engine as E
from ..scenario import CellKind, Outside, Tie

if TYPE_CHECKING:
    from .branches import Branches


class CircleRules:
    """Rules of :class:`~vfexact.verify.follower.Follower` for circles the policy keeps (a mixin: it
    uses the follower's layout ``self.L`` and propagator ``self.P``)."""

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

    def _kept_on_circles(self, br: "Branches") -> np.ndarray:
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
