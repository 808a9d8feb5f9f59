"""One cell of flight, on intervals: where a set of configurations leaves a cell.

Written from the model alone (docs/certificate.md, "The one-cell map").  All
geometry is done in a frame rotated by a multiple of 90 degrees so that the
side the configurations enter across is the south side ``w = 0`` of the cell
``[0, d] x [0, d]``; headings are in degrees (exact ``Fraction``) where the
model keeps them exact, and in radians as python-flint ``arb`` balls (outward
rounded) elsewhere.

:func:`fly` returns *candidates*: a list of ``Exit`` whose union contains,
for every configuration of the input, the configuration where its path first
meets the boundary of the cell (its side, position along the side, heading),
plus the ``Touch`` of every grid line the path may run along.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from flint import arb, ctx, fmpq

ctx.prec = 128

PI = arb.pi()
# the outward normal of each side, in degrees, and the closed half circle of headings leaving across it
NORMAL = {"E": 0, "N": 90, "W": 180, "S": 270}
SIDE_OF_NORMAL = {0: "E", 90: "N", 180: "W", 270: "S"}
# directed border entered across side X: headings in [base, base + 180]
BASE = {"S": 0, "W": -90, "N": 180, "E": 90}
# rotation (degrees, counter-clockwise) that takes an entry side to the south
ROT = {"S": 0, "W": 90, "N": 180, "E": 270}


def A(q) -> arb:
    """An arb ball containing the rational (or int) q."""
    if isinstance(q, arb):
        return q
    q = Fraction(q)
    return arb(fmpq(q.numerator, q.denominator))


def hull(lo, hi) -> arb:
    return arb.union(A(lo), A(hi))


def bounds(x: arb) -> tuple[Fraction, Fraction]:
    """Exact rational bounds of a ball (outward: every point of the ball lies between them)."""
    m, e = x.mid().man_exp()
    rm, re = x.rad().man_exp()
    mid = Fraction(int(m)) * Fraction(2) ** int(e)
    rad = Fraction(int(rm)) * Fraction(2) ** int(re)
    return mid - rad, mid + rad


def rad(deg) -> arb:
    return A(deg) * PI / 180


def deg_bounds(x: arb) -> tuple[Fraction, Fraction]:
    return bounds(x * 180 / PI)


@dataclass
class Exit:
    side: str  # side of the cell (rotated frame) the path leaves across
    p_lo: Fraction  # position along that side's line: u for S/N, w for E/W (rotated frame)
    p_hi: Fraction
    h_lo: Fraction  # heading, degrees (equal bounds: exact)
    h_hi: Fraction
    exact: bool
    how: str  # "arc", "chord", "straight": which part of the path (for messages)
    # the ends of the entry side this exit can meet only at time 0 (a configuration that starts at that vertex
    # and leaves at once): the touches there are those of the configuration's own arrival, checked on arrival
    start_only_ends: tuple = ()  # the ends (u = 0 or u = d, rotated frame) of the entry side meant


@dataclass
class Touch:
    side: str  # the path runs along this side's line (rotated frame)


def _mod360(q: Fraction) -> Fraction:
    return q - 360 * (q // 360)


def parts(h_lo: Fraction, h_hi: Fraction, cmd: Fraction, tie: str) -> list[tuple[int, Fraction, Fraction, Fraction]]:
    """Split [h_lo, h_hi] (degrees) by turn: (sigma, lo, hi, end) with sigma +1 left / -1 right, and ``end`` the
    command unwrapped so that the turn from every heading of [lo, hi] sweeps ``sigma * (end - heading)`` in
    [0, 180].  Closed pieces: a piece's ends may be the command (no turn: straight) or the tie heading; the tie
    heading alone is added as a piece for each turn the tie rule allows."""
    cuts = set()
    for p in (cmd, cmd + 180):
        k = (h_lo - p) // 360
        q = p + 360 * k
        while q <= h_hi:
            if q >= h_lo:
                cuts.add(q)
            q += 360
    pts = sorted({h_lo, h_hi} | cuts)
    out = []

    def piece(lo, hi, m):
        e = _mod360(cmd - m)
        if e == 0:
            out.append((1, lo, hi, m))
        elif e < 180:
            out.append((1, lo, hi, m + e))
        elif e > 180:
            out.append((-1, lo, hi, m - (360 - e)))
        else:  # the tie heading itself
            if tie in ("left", "both"):
                out.append((1, lo, hi, m + 180))
            if tie in ("right", "both"):
                out.append((-1, lo, hi, m - 180))

    if len(pts) == 1:
        piece(h_lo, h_lo, h_lo)
        return out
    for a, b in zip(pts, pts[1:]):
        piece(a, b, (a + b) / 2)
    for q in cuts:
        if _mod360(cmd - q) == 180:
            piece(q, q, q)
    return out


def _sin_cos_sign(q: Fraction) -> tuple[int, int]:
    """Exact signs of (cos, sin) of q degrees."""
    m = _mod360(q)
    c = 0 if m in (90, 270) else (1 if (m < 90 or m > 270) else -1)
    s = 0 if m in (0, 180) else (1 if m < 180 else -1)
    return c, s


def _outward(side: str, h: arb) -> tuple[Fraction, Fraction] | None:
    """The part of heading ball h (radians) in the closed half circle leaving across ``side``, in degrees,
    unwrapped to [normal - 90, normal + 90]; None if empty."""
    lo, hi = deg_bounds(h)
    n = NORMAL[side]
    if hi - lo >= 180:
        return Fraction(n - 90), Fraction(n + 90)
    c = (lo + hi) / 2
    k = (c - (n - 180)) // 360  # shift the centre into [n - 180, n + 180)
    lo, hi = lo - 360 * k, hi - 360 * k
    a, b = max(lo, Fraction(n - 90)), min(hi, Fraction(n + 90))
    return (a, b) if a <= b else None


class Flight:
    """The one-cell map of a cell of side d under command ``cmd`` (degrees, rotated frame), turn radius r."""

    def __init__(self, d: Fraction, r: Fraction, tie: str, min_step: float = 1e-4):
        self.d, self.r, self.tie = Fraction(d), Fraction(r), tie
        self.D, self.R = A(d), A(r)
        self.min_step = min_step  # radians: the finest piece of turn the sweep refines to

    def _on_side(self, side: str, u: arb, w: arb) -> tuple[Fraction, Fraction] | None:
        """Where the position ball (u, w) meets the closed side segment: the coordinate along it, or None."""
        d = self.d
        if side in ("S", "N"):
            line, along = (Fraction(0) if side == "S" else d), u
            c = w
        else:
            line, along = (Fraction(0) if side == "W" else d), w
            c = u
        clo, chi = bounds(c)
        if not (clo <= line <= chi):
            return None
        lo, hi = bounds(along)
        lo, hi = max(lo, Fraction(0)), min(hi, d)
        return (lo, hi) if lo <= hi else None

    def fly(self, u_lo, u_hi, w_lo, w_hi, h_lo: Fraction, h_hi: Fraction, cmd: Fraction, entry_south: bool,
            point: bool = False, part: int | None = None) -> tuple[list, list]:
        """Candidates for configurations at (u, w) in the given box, heading in [h_lo, h_hi] degrees.
        ``part``: only that piece of :func:`parts` (the witness check follows tie turns one at a time)."""
        exits: list[Exit] = []
        touches: list[Touch] = []
        ps = parts(h_lo, h_hi, cmd, self.tie)
        if part is not None:
            ps = [ps[part]]
        # refine the sweep no finer than the spread the box itself gives the path
        spread = float(h_hi - h_lo) * math.pi / 180 + float(max(u_hi - u_lo, w_hi - w_lo) / self.r)
        step = max(self.min_step, spread / 2)
        for sigma, lo, hi, end in ps:
            self._part(sigma, lo, hi, end, u_lo, u_hi, w_lo, w_hi, entry_south, point, exits, touches, step)
        return exits, touches

    def _part(self, sigma, lo, hi, end, u_lo, u_hi, w_lo, w_hi, entry_south, point, exits, touches, min_step):
        r2 = 2 * self.R
        U, W = hull(u_lo, u_hi), hull(w_lo, w_hi)
        amax = sigma * (end - lo) if sigma > 0 else sigma * (end - hi)  # largest turn of the piece, degrees
        amin = sigma * (end - hi) if sigma > 0 else sigma * (end - lo)
        sides = ("E", "N", "W") if entry_south else ("S", "E", "N", "W")
        definite_exit_before = None  # point mode: a turned angle by which the path has surely left
        # entering across the south side, a turn whose every heading lies in [0, 180] rises (w > 0 after time 0)
        ends = (Fraction(0), self.d) if entry_south and 0 <= end <= 180 else ()

        # 1. the turn, swept in pieces of turned angle
        def present(a0: Fraction):
            # headings of the piece whose turn is at least a0
            if sigma > 0:
                return lo, min(hi, end - a0)
            return max(lo, end + a0), hi

        def visit(a0: Fraction, a1: Fraction) -> bool:
            """Sweep turned angles [a0, a1] (degrees); False once every configuration has left."""
            nonlocal definite_exit_before
            tl, th = present(a0)
            if tl > th:
                return False
            T = rad(hull(tl, th))
            Ah = rad(hull(a0, a1)) / 2
            ch = r2 * Ah.sin()
            dirn = T + sigma * Ah
            u, w = U + ch * dirn.cos(), W + ch * dirn.sin()
            ulo, uhi = bounds(u)
            wlo, whi = bounds(w)
            d = self.d
            if uhi < 0 or ulo > d or whi < 0 or wlo > d:
                return False  # all of it outside the cell: every configuration has left before
            inside = ulo > 0 and uhi < d and whi < d and (wlo > 0 or entry_south)
            if inside:
                return True
            if float(a1 - a0) * math.pi / 180 > min_step:
                m = (a0 + a1) / 2
                return visit(a0, m) and visit(m, a1)
            phi = T + sigma * rad(hull(a0, a1))
            # the heading never passes the command: clip
            plo, phi_hi = deg_bounds(phi)
            if sigma > 0:
                phi = hull(max(plo, min(tl, end)), min(phi_hi, end)) * PI / 180
            else:
                phi = hull(max(plo, end), min(phi_hi, max(th, end))) * PI / 180
            for s in sides:
                at = self._on_side(s, u, w)
                if at is None:
                    continue
                hd = _outward(s, phi)
                if hd is None:
                    continue
                exits.append(Exit(s, at[0], at[1], hd[0], hd[1], False, "arc", ends))
            if point:
                # the end of the piece strictly outside the closed cell: the path has surely left by a1
                ae = rad(A(a1)) / 2
                ue = U + r2 * ae.sin() * (T + sigma * ae).cos()
                we = W + r2 * ae.sin() * (T + sigma * ae).sin()
                eul, euh = bounds(ue)
                ewl, ewh = bounds(we)
                if euh < 0 or eul > d or ewh < 0 or ewl > d:
                    definite_exit_before = a1
                    return False
            return True

        # a heading along the entry side, turning out of the cell: for every time after 0 the path is outside the
        # closed cell; its only exit is the chord of length zero (below), at the start point
        outward = entry_south and lo == hi and ((sigma > 0 and lo == 180) or (sigma < 0 and lo == 0))
        if amax > 0 and not outward:
            n0 = max(1, int(amax // 15) + 1)
            step = amax / n0
            for k in range(n0):
                if not visit(step * k, step * (k + 1)):
                    break

        # 2. a chord back through the entry side (south): the circle meets the line w = 0 again at the reflected
        # heading, after turning 2 * (180 - h) (left, h >= 90) or 2 * h (right, h <= 90)
        if entry_south:
            if sigma > 0:
                cl, chh = max(lo, Fraction(90), 360 - end), hi
            else:
                cl, chh = lo, min(hi, Fraction(90), -end)
            if cl <= chh:
                T = rad(hull(cl, chh))
                u = U - sigma * r2 * T.sin()
                ulo, uhi = bounds(u)
                ulo, uhi = max(ulo, Fraction(0)), min(uhi, self.d)
                if ulo <= uhi:
                    only = (Fraction(0),) if sigma < 0 else (self.d,)
                    if cl == chh and cl in (0, 180):  # a chord of length zero: it ends where it starts
                        only = (Fraction(0), self.d)
                    if cl == chh:
                        h = _mod360(-cl)
                        exits.append(Exit("S", ulo, uhi, h, h, True, "chord", only))
                    else:
                        hd = _outward("S", -T)
                        if hd is not None:
                            exits.append(Exit("S", ulo, uhi, hd[0], hd[1], False, "chord", only))

        # 3. the turn completed inside the cell, then straight flight at the command heading (exact)
        if outward or definite_exit_before is not None and definite_exit_before <= amin:
            return
        T = rad(hull(lo, hi))
        E = rad(end)
        half = (sigma * (E - T)) / 2
        ch = r2 * half.sin()
        mid = (T + E) / 2
        qu, qw = U + ch * mid.cos(), W + ch * mid.sin()
        qul, quh = bounds(qu)
        qwl, qwh = bounds(qw)
        d = self.d
        qul, quh, qwl, qwh = max(qul, 0), min(quh, d), max(qwl, 0), min(qwh, d)
        if qul > quh or qwl > qwh:
            return
        qu, qw = hull(qul, quh), hull(qwl, qwh)
        c, s = _sin_cos_sign(end)
        if c != 0 and s != 0:
            tn = E.tan()
        h = _mod360(end)
        for side in ("E", "N", "W", "S"):
            if side in ("E", "W"):
                sign, want = c, (1 if side == "E" else -1)
                line = d if side == "E" else Fraction(0)
                if sign == 0:
                    if qul <= line <= quh:
                        touches.append(Touch(side))
                    continue
                if sign != want:
                    continue
                hit = qw if s == 0 else qw + (A(line) - qu) * tn
            else:
                sign, want = s, (1 if side == "N" else -1)
                line = d if side == "N" else Fraction(0)
                if sign == 0:
                    if qwl <= line <= qwh:
                        touches.append(Touch(side))
                    continue
                if sign != want:
                    continue
                hit = qu if c == 0 else qu + (A(line) - qw) / tn
            lo_, hi_ = bounds(hit)
            lo_, hi_ = max(lo_, Fraction(0)), min(hi_, d)
            if lo_ <= hi_:
                exits.append(Exit(side, lo_, hi_, h, h, True, "straight",
                                  (Fraction(0), d) if entry_south and 0 < end < 180 else ()))
