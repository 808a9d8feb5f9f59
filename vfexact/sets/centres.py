"""Turning-circle centre coordinates of border configurations.

A configuration ``(s, θ)`` on a directed border that its cell turns in
direction ``σ`` (``+1`` left, ``-1`` right) has the turn circle of radius
``r`` with centre ``c = p(s) + σ r n(θ)``, ``n(θ) = (-sin θ, cos θ)``.  While
the vehicle keeps turning the same way the centre does not move, so in these
coordinates a chain of same-direction arcs is the identity.  This module holds
the transforms (``docs/design-exact-sets.md``, lemmas 1-6):

* :func:`centre` and :func:`from_centre`: the chart ``(s, θ) <-> c`` of one
  border and one turn direction, and :func:`in_chart`, its image;
* :func:`reverse`: the centre of the opposite turn at the same border point,
  ``c' = 2p - c`` (a turn reversal), as a closed-form function of ``c``;
* :func:`heading_segment`: the centres of one exact heading along a border;
* :func:`completion_point`, :func:`cs_level`, :func:`cs_exit_position`: the
  turn-then-straight map, affine in ``c``;
* :func:`arrangement`: the lines and radius-``r`` circles that cut one cell's
  centre space into pieces, and :func:`segment_crossings`, where a segment
  (a heading segment) meets one of them.

Arithmetic.  Every function takes ``ctx``: ``None`` for exact
:class:`~fractions.Fraction` arithmetic (it raises :class:`ValueError` where
the result is not rational: a sine of a heading that is not a multiple of 90
degrees, a square root of a non-square), or an mpmath context --
``mpmath.iv`` (outward-rounded intervals: every result encloses the exact
value), ``mpmath.mp`` or ``mpmath.fp``.  Headings are exact ``Fraction``
degrees, or radians as a ``ctx`` number.  Coordinates are cell-local
(``origin = (0, 0)``, the cell ``[0, d]²``) unless ``origin`` names the
cell's south-west corner; centres are then global, which is what makes the
chain identity hold across cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..geometry import HEADING_RANGE_DEG, Side

__all__ = [
    "Frame", "frame", "exact_sincos", "sincos", "centre", "from_centre", "in_chart", "reverse",
    "heading_segment", "completion_point", "cs_level", "cs_exit_position", "Line", "Circle", "arrangement",
    "segment_crossings",
]


@dataclass(frozen=True)
class Frame:
    """A side of a cell as a frame: start point ``o`` (s = 0), unit tangent ``t`` (s grows), inward normal ``m``.

    ``eps = det(t, m)``: ``+1`` for S and E, ``-1`` for N and W; it gives the
    rotation by +90 degrees as ``R t = eps m``, ``R m = -eps t``.
    """

    side: Side
    o: tuple[Any, Any]
    t: tuple[int, int]
    m: tuple[int, int]
    eps: int


def frame(side: Side, d, origin=(0, 0)) -> Frame:
    """The frame of ``side`` of the cell with south-west corner ``origin`` and size ``d`` (exact values stay exact)."""
    x0, y0 = origin
    side = Side(side)
    if side is Side.S:
        return Frame(side, (x0, y0), (1, 0), (0, 1), 1)
    if side is Side.N:
        return Frame(side, (x0, y0 + d), (1, 0), (0, -1), -1)
    if side is Side.W:
        return Frame(side, (x0, y0), (0, 1), (1, 0), -1)
    return Frame(side, (x0 + d, y0), (0, 1), (-1, 0), 1)


def _sigma(turn) -> int:
    if turn in ("L", 1):
        return 1
    if turn in ("R", -1):
        return -1
    raise ValueError(f"turn must be 'L', 'R', +1 or -1, got {turn!r}")


def _num(ctx, v):
    """``v`` in the arithmetic ``ctx`` (exact rationals stay exact for ``ctx=None``)."""
    if ctx is None:
        if isinstance(v, (int, Fraction)):
            return Fraction(v)
        raise ValueError(f"exact arithmetic needs rational data, got {v!r}")
    if isinstance(v, Fraction):
        return ctx.mpf(v.numerator) / v.denominator
    if isinstance(v, int):
        return ctx.mpf(v)
    return v if not isinstance(v, float) else ctx.mpf(v)


def exact_sincos(theta_deg: Fraction) -> tuple[Fraction, Fraction] | None:
    """``(sin, cos)`` of a heading in degrees when both are rational (multiples of 90 degrees), else ``None``.

    By Niven's theorem these are the only rational headings (in degrees) with
    rational sine and cosine.
    """
    q = Fraction(theta_deg) % 360
    return {Fraction(0): (Fraction(0), Fraction(1)), Fraction(90): (Fraction(1), Fraction(0)),
            Fraction(180): (Fraction(0), Fraction(-1)), Fraction(270): (Fraction(-1), Fraction(0))}.get(q)


def sincos(theta, ctx):
    """``(sin θ, cos θ)``: ``θ`` exact degrees (``Fraction``/``int``) or radians in ``ctx``."""
    if isinstance(theta, (Fraction, int)):
        ex = exact_sincos(Fraction(theta))
        if ex is not None:
            return (ex if ctx is None else (_num(ctx, ex[0]), _num(ctx, ex[1])))
        if ctx is None:
            raise ValueError(f"sin and cos of {theta} degrees are not rational; pass an mpmath context")
        q = Fraction(theta) % 360
        rad = ctx.pi * q.numerator / (180 * q.denominator)
        return ctx.sin(rad), ctx.cos(rad)
    if ctx is None:
        raise ValueError("a heading in radians needs an mpmath context")
    return ctx.sin(theta), ctx.cos(theta)


def _sqrt(ctx, v):
    if ctx is not None:
        return ctx.sqrt(v)
    v = Fraction(v)
    if v < 0:
        raise ValueError("square root of a negative number")
    n, m = _isqrt(v.numerator), _isqrt(v.denominator)
    if n is None or m is None:
        raise ValueError(f"sqrt({v}) is not rational; pass an mpmath context")
    return Fraction(n, m)


def _isqrt(n: int) -> int | None:
    k = math.isqrt(n)
    return k if k * k == n else None


def centre(side: Side, s, theta, turn, d, r, *, origin=(0, 0), ctx=None):
    """Centre ``p(s) + σ r n(θ)`` of the turn circle of ``(s, θ)`` on ``side`` (lemma 1)."""
    F = frame(side, d, origin)
    sg = _sigma(turn)
    sn, cs = sincos(theta, ctx)
    s, r = _num(ctx, s), _num(ctx, r)
    ox, oy = (_num(ctx, v) for v in F.o)
    px, py = ox + s * F.t[0], oy + s * F.t[1]
    return px - sg * r * sn, py + sg * r * cs


def _coords(F: Frame, cx, cy):
    """Frame coordinates ``(a, b)`` with ``c - o = a t + b m`` (``(α, ν)`` in docs/design-exact-sets.md)."""
    ax, ay = cx - F.o[0], cy - F.o[1]
    return ax * F.t[0] + ay * F.t[1], ax * F.m[0] + ay * F.m[1]


def in_chart(side: Side, cx, cy, turn, d, r, *, origin=(0, 0), ctx=None):
    """Whether ``c`` is the centre of some configuration of the border (the chart's image).

    The image is ``{|b| < r, 0 <= a + σ ε sqrt(r² - b²) <= d}`` in the
    side's frame: the open band of width ``2r`` about the side line, between
    the two radius-``r`` arcs through the side's ends.  Exact for ``ctx=None``
    (decided on squares, no square root is taken); on ``mpmath.iv`` the
    answer is ``None`` where the intervals do not decide it.
    """
    F = frame(side, d, origin)
    F = Frame(F.side, tuple(_num(ctx, v) for v in F.o), F.t, F.m, F.eps)
    k = _sigma(turn) * F.eps  # s = a + k sqrt(w)
    r, d = _num(ctx, r), _num(ctx, d)
    a, b = _coords(F, _num(ctx, cx), _num(ctx, cy))
    w = r * r - b * b
    if ctx is None:
        if w <= 0:
            return False
        lo = (a >= 0 or w >= a * a) if k > 0 else (a >= 0 and w <= a * a)  # s >= 0
        hi = (d - a >= 0 and w <= (d - a) ** 2) if k > 0 else (d - a >= 0 or w >= (d - a) ** 2)  # s <= d
        return bool(lo and hi)
    conds = [_tri_pos(w)]
    if conds[0] is not False:
        if conds[0] is None:  # an interval reaching below 0: its square root from the part >= 0
            w = ctx.mpf([0, w.b])
        s = a + k * ctx.sqrt(w)
        conds += [_tri_pos(s, strict=False), _tri_pos(d - s, strict=False)]
    if any(c is False for c in conds):
        return False
    return True if all(c is True for c in conds) else None


def _tri_pos(x, strict=True):
    """``x > 0`` (``x >= 0`` when not ``strict``): ``True``/``False``, ``None`` when an interval straddles."""
    lo, hi = (x.a, x.b) if hasattr(x, "a") else (x, x)
    if lo > 0 or (not strict and lo >= 0):
        return True
    if hi < 0 or (strict and hi <= 0):
        return False
    return None


def from_centre(side: Side, cx, cy, turn, d, r, *, origin=(0, 0), ctx=None):
    """The configuration ``(s, θ)`` (metres, radians) whose ``turn`` circle has centre ``c`` (lemma 1).

    ``p`` is the point of the circle on the side line at which the turn moves
    into the cell, ``θ`` the tangent heading there:
    ``s = a + σ ε sqrt(r² - b²)`` and ``θ = low + acos(b / (σ r))``, ``low``
    the low end of the side's heading range, ``(a, b)`` the frame coordinates
    of ``c``.  Needs ``c`` in the chart's image (:func:`in_chart`); ``θ`` is
    returned in ``HEADING_RANGE_DEG[side]`` (radians).  ``ctx=None`` returns
    ``s`` exactly (when the square root is rational) and ``θ`` as ``None``.
    """
    F = frame(side, d, origin)
    F = Frame(F.side, tuple(_num(ctx, v) for v in F.o), F.t, F.m, F.eps)
    sg = _sigma(turn)
    r = _num(ctx, r)
    a, b = _coords(F, _num(ctx, cx), _num(ctx, cy))
    root = _sqrt(ctx, r * r - b * b)
    s = a + sg * F.eps * root
    if ctx is None:
        return s, None
    # u = alpha t + beta m with b = σ ε r alpha; the heading `low` of the side's range points
    # along ε t, and m is ε t turned by +90 degrees, so θ = low + acos(ε alpha) = low + acos(b / (σ r))
    low = Fraction(HEADING_RANGE_DEG[F.side][0])
    return s, ctx.pi * low.numerator / (180 * low.denominator) + ctx.acos(b / (sg * r))


def reverse(side: Side, cx, cy, turn, d, r, *, origin=(0, 0), ctx=None):
    """The centre of the opposite turn at the border point of the ``turn`` circle ``c``: ``2p - c`` (lemma 6).

    Closed form in ``c``: ``c' = c + 2 σ ε sqrt(r² - b²) t - 2 b m`` in the
    side's frame (reflection of the normal component, shift along the side).
    """
    F = frame(side, d, origin)
    F = Frame(F.side, tuple(_num(ctx, v) for v in F.o), F.t, F.m, F.eps)
    sg = _sigma(turn)
    r = _num(ctx, r)
    cx, cy = _num(ctx, cx), _num(ctx, cy)
    _, b = _coords(F, cx, cy)
    k = 2 * sg * F.eps * _sqrt(ctx, r * r - b * b)
    return cx + k * F.t[0] - 2 * b * F.m[0], cy + k * F.t[1] - 2 * b * F.m[1]


def heading_segment(side: Side, theta, turn, d, r, *, origin=(0, 0), ctx=None):
    """Endpoints (``s = 0`` and ``s = d``) of the centres of heading ``θ`` along ``side`` (lemma 5).

    ``c(s) = p(s) + σ r n(θ)``: a segment parallel to the side, of length ``d``.
    """
    return (centre(side, 0, theta, turn, d, r, origin=origin, ctx=ctx),
            centre(side, d, theta, turn, d, r, origin=origin, ctx=ctx))


def completion_point(cx, cy, turn, theta_c, r, *, ctx=None):
    """Where the turn with centre ``c`` reaches heading ``θc``: ``q = c - σ r n(θc)`` (independent of the entry)."""
    sg = _sigma(turn)
    sn, cs = sincos(theta_c, ctx)
    r = _num(ctx, r)
    return _num(ctx, cx) + sg * r * sn, _num(ctx, cy) - sg * r * cs


def cs_level(cx, cy, turn, theta_c, r, *, ctx=None):
    """The level ``q_x sin θc - q_y cos θc`` of the straight part (``CellMap`` ``Piece.level``), affine in ``c``.

    ``= c_x sin θc - c_y cos θc + σ r``: constant on lines of direction ``θc`` in centre space (lemma 4).
    """
    sg = _sigma(turn)
    sn, cs = sincos(theta_c, ctx)
    return _num(ctx, cx) * sn - _num(ctx, cy) * cs + sg * _num(ctx, r)


def cs_exit_position(exit_side: Side, cx, cy, turn, theta_c, d, r, *, origin=(0, 0), ctx=None):
    """Border coordinate ``s''`` at which the straight part after the turn meets the line of ``exit_side``.

    ``s'' = cross(q - o_X, u) / cross(t_X, u)`` with ``u = (cos θc, sin θc)``:
    affine in ``c`` (lemma 4).  For the east side of the local cell this is
    ``s'' = -tan θc c_x + c_y + d tan θc - σ r sec θc``.  Whether the ray
    leaves through ``exit_side`` first is the piece's condition, not tested here.
    """
    F = frame(exit_side, d, origin)
    qx, qy = completion_point(cx, cy, turn, theta_c, r, ctx=ctx)
    sn, cs = sincos(theta_c, ctx)
    ox, oy = (_num(ctx, v) for v in F.o)
    num = (qx - ox) * sn - (qy - oy) * cs
    den = F.t[0] * sn - F.t[1] * cs
    if den == 0:
        raise ValueError("the straight part is parallel to the exit side")
    return num / den


@dataclass(frozen=True)
class Line:
    """The line ``a x + b y = k`` in centre space; ``label`` says which event it is."""

    a: Any
    b: Any
    k: Any
    label: str

    def value(self, x, y):
        return self.a * x + self.b * y - self.k


@dataclass(frozen=True)
class Circle:
    """The circle ``(x - vx)² + (y - vy)² = rad²``: centres whose circle passes through the vertex ``(vx, vy)``."""

    vx: Any
    vy: Any
    rad: Any
    label: str

    def value(self, x, y):
        return (x - self.vx) ** 2 + (y - self.vy) ** 2 - self.rad ** 2


def arrangement(entry: Side, turn, theta_c, d, r, *, origin=(0, 0), ctx=None) -> list[Line | Circle]:
    """Every curve on which the piece (first event, exit side, turn direction) of an entry can change (lemma 3).

    For entries across ``entry`` turning ``turn`` in the cell with command
    ``θc``: the 8 tangency lines (distance ``r`` from a side line, either
    side), the 4 completion lines (``q`` on a side line), the 2 lines of the
    exact headings ``θc`` and ``θc + 180`` along the entry side (heading
    error 0 and the tie), the 4 lines of direction ``θc`` whose straight
    part passes through a corner, and the 4 circles about the corners.
    Coefficients are exact ``Fraction`` for ``ctx=None`` (then ``θc`` must
    be a multiple of 90 degrees).
    """
    sg = _sigma(turn)
    d, r = _num(ctx, d), _num(ctx, r)
    x0, y0 = (_num(ctx, v) for v in origin)
    one, zero = _num(ctx, 1), _num(ctx, 0)
    sn, cs = sincos(theta_c, ctx)
    out: list[Line | Circle] = []
    for name, vertical, base in (("W", True, x0), ("E", True, x0 + d), ("S", False, y0), ("N", False, y0 + d)):
        a, b = (one, zero) if vertical else (zero, one)
        out.append(Line(a, b, base - r, f"tangent to side line {name} (centre on the low side)"))
        out.append(Line(a, b, base + r, f"tangent to side line {name} (centre on the high side)"))
        # q = c + σ r (sin θc, -cos θc) on the side line
        shift = sg * r * sn if vertical else -sg * r * cs
        out.append(Line(a, b, base - shift, f"turn completes on side line {name}"))
    F = frame(entry, d, (x0, y0))
    for h, lab in ((Fraction(theta_c), "heading error 0"), (Fraction(theta_c) + 180, "tie (heading error 180)")):
        (px, py), _ = heading_segment(entry, h, turn, d, r, origin=(x0, y0), ctx=ctx)
        # the line through (px, py) along t: normal (-t_y, t_x)
        a, b = -F.t[1], F.t[0]
        out.append(Line(_num(ctx, a), _num(ctx, b), a * px + b * py, f"{lab} along side {entry.value}"))
    for vx, vy in ((x0, y0), (x0 + d, y0), (x0, y0 + d), (x0 + d, y0 + d)):
        # straight part through the corner: cs_level(c) = vx sin θc - vy cos θc
        out.append(Line(sn, -cs, vx * sn - vy * cs - sg * r, f"straight part through corner ({vx}, {vy})"))
        out.append(Circle(vx, vy, r, f"arc through corner ({vx}, {vy})"))
    return out


def segment_crossings(curve: Line | Circle, p0, p1, *, ctx=None):
    """Parameters ``t`` in ``[0, 1]`` at which ``p0 + t (p1 - p0)`` lies on ``curve`` (lemma 5), sorted.

    Lines give at most one root (linear), circles at most two (quadratic).
    Returns ``None`` when the segment lies on the line.  With ``ctx=None``
    the data must be rational and a circle's discriminant a rational square
    (else :class:`ValueError`); on ``mpmath.iv`` every root is an enclosure
    and a root is kept when its enclosure meets ``[0, 1]``.
    """
    x0, y0 = (_num(ctx, v) for v in p0)
    x1, y1 = (_num(ctx, v) for v in p1)
    dx, dy = x1 - x0, y1 - y0
    if isinstance(curve, Line):
        den = curve.a * dx + curve.b * dy
        val = curve.value(x0, y0)
        if _is_zero(den):
            return None if _is_zero(val) else []
        roots = [-val / den]
    else:
        ex, ey = x0 - _num(ctx, curve.vx), y0 - _num(ctx, curve.vy)
        qa = dx * dx + dy * dy
        qb = 2 * (dx * ex + dy * ey)
        qc = ex * ex + ey * ey - _num(ctx, curve.rad) ** 2
        disc = qb * qb - 4 * qa * qc
        if _tri_pos(disc, strict=False) is False:
            return []
        if ctx is not None and _tri_pos(disc) is None:  # an enclosure reaching below 0
            disc = ctx.mpf([0, disc.b]) if hasattr(disc, "b") else max(disc, 0)
        root = _sqrt(ctx, disc)
        roots = [(-qb - root) / (2 * qa), (-qb + root) / (2 * qa)]
    out = []
    for t in roots:
        lo, hi = (t.a, t.b) if hasattr(t, "a") else (t, t)
        if hi >= 0 and lo <= 1:
            out.append(t)
    return sorted(out, key=lambda t: t.a if hasattr(t, "a") else t)


def _is_zero(x) -> bool:
    if hasattr(x, "a"):
        return bool(x.a == 0 and x.b == 0)
    return x == 0
