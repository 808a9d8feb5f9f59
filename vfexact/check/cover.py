"""The cover C: closed rational boxes on directed borders, and the check that C is closed under one crossing."""

from __future__ import annotations

from fractions import Fraction

from .flight import BASE
from .step import Map

MAX_DEPTH = 10  # a box is bisected at most this many times to tighten its image


class Cover:
    def __init__(self, boxes: list[tuple]):
        """``boxes``: (border (i, j, side), s_lo, s_hi, h_lo, h_hi) with Fraction bounds."""
        self.boxes = boxes
        self.dead: set[int] = set()  # parts left out (the producer drops the parts that do not close)
        self.by_border: dict[tuple, list[int]] = {}
        for k, (b, *_rest) in enumerate(boxes):
            self.by_border.setdefault(b, []).append(k)

    def add(self, box: tuple) -> int:
        self.boxes.append(box)
        k = len(self.boxes) - 1
        self.by_border.setdefault(box[0], []).append(k)
        return k

    def covered(self, border, s_lo, s_hi, h_lo, h_hi) -> list[int] | None:
        """Indices of boxes whose union contains the closed box, or None if it is not contained."""
        ids = self.by_border.get(border, [])
        near = []
        for k in ids:
            if k in self.dead:
                continue
            _, a, b, c, e = self.boxes[k]
            if a <= s_lo and s_hi <= b and c <= h_lo and h_hi <= e:
                return [k]
            if a <= s_hi and s_lo <= b and c <= h_hi and h_lo <= e:
                near.append(k)
        if not near:
            return None
        # the union of closed boxes contains the closed query exactly when every cell of the grid cut by the
        # boxes' edges (within the query) lies in one box
        ss = sorted({s_lo, s_hi} | {x for k in near for x in self.boxes[k][1:3] if s_lo < x < s_hi})
        hs = sorted({h_lo, h_hi} | {x for k in near for x in self.boxes[k][3:5] if h_lo < x < h_hi})
        used = set()
        s_cells = list(zip(ss, ss[1:])) or [(s_lo, s_hi)]
        h_cells = list(zip(hs, hs[1:])) or [(h_lo, h_hi)]
        for a0, a1 in s_cells:
            for c0, c1 in h_cells:
                for k in near:
                    _, a, b, c, e = self.boxes[k]
                    if a <= a0 and a1 <= b and c <= c0 and c1 <= e:
                        used.add(k)
                        break
                else:
                    return None
        return sorted(used)


def check_box(m: Map, cover: Cover, k: int, max_depth: int = MAX_DEPTH) -> tuple[str | None, set[int]]:
    """Check that box k of the cover, flown through its cell, lands in the cover, a goal or out of the map
    (outside = exit) without touching an obstacle.  Returns (reason or None, boxes its image was covered by)."""
    border, s_lo, s_hi, h_lo, h_hi = cover.boxes[k]
    i, j, side = border
    d = m.d
    base = BASE[side]
    if not (0 <= s_lo <= s_hi <= d and base <= h_lo <= h_hi <= base + 180):
        return "lies outside its border's rectangle [0, d] x [base, base + 180]", set()
    kind = m.kinds.get((i, j))
    if kind is None or kind[0] != "free":
        return f"lies on a border into cell ({i}, {j}), which is not free", set()
    behind = {"S": (i, j - 1), "N": (i, j + 1), "W": (i - 1, j), "E": (i + 1, j)}[side]
    h = m.harmful(*behind)
    if h:
        return f"lies on a border of {h}: its configurations touch it", set()
    used: set[int] = set()
    reason = _check(m, cover, border, s_lo, s_hi, h_lo, h_hi, 0, max_depth, used)
    return reason, used


def _check(m, cover, border, s_lo, s_hi, h_lo, h_hi, depth, max_depth, used) -> str | None:
    reason = None
    got: set[int] = set()
    for o in m.cross(border, s_lo, s_hi, h_lo, h_hi):
        if o.bad:
            reason = f"the {o.how} part {o.bad}"
            break
        if o.target is None:
            continue
        ids = cover.covered(o.target, o.s_lo, o.s_hi, o.h_lo, o.h_hi)
        if ids is None:
            ti, tj, ts = o.target
            hd = f"heading {_num(o.h_lo)}" if o.h_lo == o.h_hi else f"headings [{_num(o.h_lo)}, {_num(o.h_hi)}]"
            reason = (f"the {o.how} part leaves into border ({ti}, {tj}, {ts}) at s in "
                      f"[{_num(o.s_lo)}, {_num(o.s_hi)}], {hd} deg, not covered")
            break
        got.update(ids)
    if reason is None:
        used.update(got)
        return None
    if depth >= max_depth:
        return reason
    d = m.d
    if h_lo == h_hi or (s_hi - s_lo) / d >= (h_hi - h_lo) / 180:
        if s_lo == s_hi:
            return reason
        c = (s_lo + s_hi) / 2
        halves = ((s_lo, c, h_lo, h_hi), (c, s_hi, h_lo, h_hi))
    else:
        c = (h_lo + h_hi) / 2
        halves = ((s_lo, s_hi, h_lo, c), (s_lo, s_hi, c, h_hi))
    for hb in halves:
        r = _check(m, cover, border, *hb, depth + 1, max_depth, used)
        if r:
            return r
    return None


def _num(q: Fraction) -> str:
    return f"{float(q):.6g}"
