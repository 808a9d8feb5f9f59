"""The map as the checker reads it, and one crossing of a cell in map terms (directed borders, touches)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from .flight import BASE, NORMAL, ROT, SIDE_OF_NORMAL, Flight

SIDES = ("S", "W", "N", "E")
OPPOSITE = {"S": "N", "N": "S", "E": "W", "W": "E"}
STEP = {"E": (1, 0), "N": (0, 1), "W": (-1, 0), "S": (0, -1)}


@dataclass
class Outcome:
    """One candidate of a crossing: ``bad`` names what is touched; else ``target`` is the directed border
    entered (None: a goal, or out of the map under outside = exit) with the configurations' enclosure."""

    bad: str | None
    target: tuple | None
    s_lo: Fraction = Fraction(0)
    s_hi: Fraction = Fraction(0)
    h_lo: Fraction = Fraction(0)
    h_hi: Fraction = Fraction(0)
    exact: bool = False
    how: str = ""


class Map:
    def __init__(self, nx: int, ny: int, d: Fraction, r: Fraction, tie: str, outside: str, kinds: dict):
        self.nx, self.ny, self.d, self.r, self.tie, self.outside = nx, ny, d, r, tie, outside
        self.kinds = kinds  # (i, j) -> ("free", command degrees) | ("obstacle",) | ("goal",)
        self.flight = Flight(d, r, tie)
        self.point_flight = Flight(d, r, tie, min_step=1e-30)

    def kind(self, i: int, j: int) -> str:
        if not (0 <= i < self.nx and 0 <= j < self.ny):
            return "edge"
        return self.kinds[(i, j)][0]

    def harmful(self, i: int, j: int) -> str | None:
        """What touching cell (i, j) reaches, or None when touching it is harmless."""
        k = self.kind(i, j)
        if k == "obstacle":
            return f"obstacle cell ({i}, {j})"
        if k == "edge" and self.outside == "obstacle":
            return "the map edge"
        return None

    def touches_obstacle(self, i: int, j: int) -> str | None:
        """What the closed cell (i, j) touches (edge or vertex), or None."""
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di or dj:
                    h = self.harmful(i + di, j + dj)
                    if h:
                        return h
        return None

    def vertex_harm(self, vi: int, vj: int) -> str | None:
        for ci, cj in ((vi - 1, vj - 1), (vi, vj - 1), (vi - 1, vj), (vi, vj)):
            h = self.harmful(ci, cj)
            if h:
                return h + f" at the vertex ({vi}, {vj})"
        return None

    # -- one crossing -------------------------------------------------------------------------------------------
    def cross(self, border: tuple, s_lo: Fraction, s_hi: Fraction, h_lo: Fraction, h_hi: Fraction,
              point: bool = False, part: int | None = None) -> list[Outcome]:
        """Candidates for the configurations (s, h) on directed border ``border = (i, j, side)`` flown through
        cell (i, j).  ``part``: only that turn piece (an index into :func:`flight.parts`)."""
        i, j, side = border
        d = self.d
        rot = ROT[side]
        if side in ("S", "E"):
            u_lo, u_hi = s_lo, s_hi
        else:
            u_lo, u_hi = d - s_hi, d - s_lo
        shift = rot - (360 if side in ("N", "E") else 0)
        return self._fly(i, j, rot, u_lo, u_hi, Fraction(0), Fraction(0), h_lo + shift, h_hi + shift, True,
                         point, part)

    def start(self, i: int, j: int, u: Fraction, w: Fraction, h: Fraction, part: int | None = None) -> list[Outcome]:
        """Candidates for one configuration at local position (u, w) of cell (i, j), heading h degrees."""
        return self._fly(i, j, 0, u, u, w, w, h, h, False, True, part)

    def _fly(self, i, j, rot, u_lo, u_hi, w_lo, w_hi, h_lo, h_hi, entry_south, point, part):
        kind = self.kinds.get((i, j))
        if kind is None or kind[0] != "free":
            return [Outcome(f"cell ({i}, {j}) is not free", None)]
        cmd = kind[1] + rot
        fl = self.point_flight if point else self.flight
        exits, touches = fl.fly(u_lo, u_hi, w_lo, w_hi, h_lo, h_hi, cmd, entry_south, point, part)
        out = []
        for t in touches:
            oside = SIDE_OF_NORMAL[(NORMAL[t.side] - rot) % 360]
            di, dj = STEP[oside]
            h = self.harmful(i + di, j + dj)
            if h:
                out.append(Outcome(f"flies along the {oside} side and touches {h}", None, how="straight"))
        for e in exits:
            out.append(self._exit(i, j, rot, e))
        return out

    def _exit(self, i, j, rot, e) -> Outcome:
        d = self.d
        oside = SIDE_OF_NORMAL[(NORMAL[e.side] - rot) % 360]
        # the exit points in the rotated frame, mapped back to the cell's own frame
        pts = []
        for p in (e.p_lo, e.p_hi):
            u, w = {"S": (p, 0), "N": (p, d), "E": (d, p), "W": (0, p)}[e.side]
            u, w = {0: (u, w), 90: (w, d - u), 180: (d - u, d - w), 270: (d - w, u)}[rot]
            pts.append(u if oside in ("S", "N") else w)
        s_lo, s_hi = min(pts), max(pts)
        base = BASE[OPPOSITE[oside]]
        h_lo, h_hi = e.h_lo - rot, e.h_hi - rot
        k = (h_lo - base) // 360
        if h_lo - 360 * k > base + 180:  # only the wrap-around end can lie below base
            k += 1
        h_lo, h_hi = h_lo - 360 * k, h_hi - 360 * k
        h_lo, h_hi = max(h_lo, Fraction(base)), min(h_hi, Fraction(base + 180))
        di, dj = STEP[oside]
        ni, nj = i + di, j + dj
        vert = {"E": ((i + 1, j), (i + 1, j + 1)), "N": ((i, j + 1), (i + 1, j + 1)),
                "W": ((i, j), (i, j + 1)), "S": ((i, j), (i + 1, j))}[oside]
        # the two ends of the entry side (rotated (0, 0) and (d, 0)), in the cell's own frame
        inv = {0: lambda u, w: (u, w), 90: lambda u, w: (w, d - u), 180: lambda u, w: (d - u, d - w),
               270: lambda u, w: (d - w, u)}[rot]
        entry_ends = {inv(u0, 0) for u0 in e.start_only_ends}
        for s_end, v in ((0, vert[0]), (d, vert[1])):
            if (v[0] - i) * d in (0, d) and ((v[0] - i) * d, (v[1] - j) * d) in entry_ends:
                continue  # reached only at time 0, from the vertex itself: touched on arrival, checked there
            if s_lo <= s_end <= s_hi:
                h = self.vertex_harm(*v)
                if h:
                    return Outcome(f"leaves across the {oside} side and touches {h}", None, how=e.how)
        if h_lo > h_hi:
            h_lo, h_hi = Fraction(base), Fraction(base + 180)  # cannot happen for a true exit; stay conservative
        h = self.harmful(ni, nj)
        if h:
            return Outcome(f"leaves across the {oside} side into {h}", None, how=e.how)
        if self.kind(ni, nj) in ("goal", "edge"):
            return Outcome(None, None, how=e.how)
        return Outcome(None, (ni, nj, OPPOSITE[oside]), s_lo, s_hi, h_lo, h_hi, e.exact, e.how)
