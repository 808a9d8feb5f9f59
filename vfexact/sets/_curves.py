"""Boundary curves of border sets (closed form) and certified crossings of two curves.

:func:`boundary_curves` lists curves whose union contains the boundary of a
set's region (a superset: not every listed curve bounds it everywhere):

* ``s``-range ends (``s = a``) and heading-range ends (``θ = b``), exact;
* the Θ curves of every piece in a preimage atom (``Piece.boundary``);
* under a C piece, the preimage of each boundary curve ``c`` of the target:
  implicit ``c(P(q)) = 0`` (composition with the closed-form exit map) and
  parametric ``t -> P.inverse(c(t))`` (composition with the closed-form
  inverse), both closed form, no root finding;
* under a CS piece, the level curves ``level(q) = level_of_exit(e)`` through
  the ends ``e`` of the target's part on the exit heading ``θc`` (the ends
  are computed by certified bisection on that line when they are not exact
  data, and then known only as enclosures ``[e0, e1]``: the level curves of
  both ``e0`` and ``e1`` are listed, and the boundary lies *between* them,
  not on either -- for such ends the list brackets the boundary);
* ``Sign`` atoms: their curve.

Not listed: curves that carry only measure-zero parts of the set (e.g. the
preimage under a C piece of a target's exact-heading line part).

:func:`crossings` encloses the common points of two curves' implicit forms
in a box with the Krawczyk operator (derivatives by forward-mode dual
numbers over the rigorous backend) and bisection: every common point lies in
a returned box; a box flagged ``unique`` contains exactly one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable

from ..arith._base import Ops
from ..geometry import HEADING_RANGE_DEG, Side
from . import _formula as F
from . import _num as N
from ._core import BorderSet, exit_border

__all__ = ["SetCurve", "boundary_curves", "Crossing", "crossings", "DualOps", "Dual"]


@dataclass(frozen=True)
class SetCurve:
    """A closed-form curve in the ``(s, θ)`` plane of one border side (metres, radians).

    ``implicit(ops, s, th)`` is zero on the curve (it may vanish on companion
    curves as well: a superset).  ``parametric(ops, t)``, when not None,
    returns a tuple of points ``(s, th)`` (one per branch) at parameter ``t``
    in ``t_range`` (headings up to multiples of 2 pi; branches may not exist
    for every ``t``).  ``origin`` says where it comes from.
    """

    name: str
    side: Side
    implicit: Callable[..., Any]
    parametric: Callable[..., Any] | None
    parameter: str
    t_range: tuple[float, float]
    origin: str

    def points(self, n: int = 200):
        """Float samples of the parametric form inside the border rectangle (for plots)."""
        import numpy as np

        from ..arith import FLOAT

        if self.parametric is None:
            return []
        t = np.linspace(*self.t_range, n)
        out = []
        lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[self.side])
        with np.errstate(all="ignore"):
            for s, th in self.parametric(FLOAT, t):
                s, th = np.broadcast_arrays(np.asarray(s, float), np.asarray(th, float))
                th = lo + np.mod(th - lo, 2 * np.pi)
                g = np.abs(np.asarray(self.implicit(FLOAT, s, th), float))
                ok = np.isfinite(s) & np.isfinite(th) & (th > lo) & (th < hi) & (g < 1e-6 * (1 + np.abs(s)))
                out.append(np.stack([s[ok], th[ok]], axis=1))
        return out


def _norm_shift(ops, th, side: Side):
    """``th`` (value or Dual) shifted by the multiple of 2 pi that puts its midpoint in ``side``'s range."""
    lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
    v = th.v if isinstance(th, Dual) else th
    base = ops.base if isinstance(ops, DualOps) else ops
    try:
        m = float(base.mid(v))
    except Exception:
        return th
    if not math.isfinite(m):
        return th
    k = round((m - (lo + hi) / 2) / (2 * math.pi))
    if k == 0:
        return th
    return th - ops.rational(2 * k, 1) * ops.pi


def boundary_curves(X: BorderSet, _seen=None) -> list[SetCurve]:
    """Closed-form curves containing the boundary of ``X``'s 2-D region, or bracketing it where a
    CS preimage's target end is known only as an enclosure (see the module docstring)."""
    from ._subdiv import segments

    border = X.border
    side = border.side
    d = border.d
    lo_r, hi_r = border.heading_range_rad
    out: dict = {}

    def add(c: SetCurve):
        out.setdefault((c.name, c.origin), c)

    for at in F.atoms(X.region):
        if isinstance(at, F.SRange):
            for a in at.iv:
                for e in (a.lower, a.upper):
                    e = Fraction(e)
                    if 0 < e < d:
                        add(SetCurve(f"s = {e}", side, lambda ops, s, th, e=e: s - ops.value(e),
                                     lambda ops, t, e=e: ((ops.value(e) + 0 * t, t),), "theta", (lo_r, hi_r), "range"))
        elif isinstance(at, F.HRange):
            lo, hi = border.heading_range
            for a in at.iv:
                for e in (a.lower, a.upper):
                    e = Fraction(e)
                    if lo < e < hi:
                        add(SetCurve(f"θ = {e}°", side, lambda ops, s, th, e=e: th - ops.radians(e),
                                     lambda ops, t, e=e: ((t, ops.radians(e) + 0 * t),), "s", (0.0, float(d)), "range"))
        elif isinstance(at, F.Sign):
            c = at.curve.curve
            par = getattr(c, "parametric", None)
            add(SetCurve(at.curve.name, side, at.curve.implicit, par, getattr(c, "parameter", "s"),
                         (0.0, float(d)) if getattr(c, "parameter", "s") == "s" else (lo_r, hi_r), "sign"))
        elif isinstance(at, F.Pre):
            pref = at.piece
            piece = pref.piece
            if pref.key.kind == "S":
                continue
            for c in piece.boundary:
                add(SetCurve(f"{pref.key}: {c.name}", side, c.implicit, c.parametric, c.parameter,
                             (0.0, float(d)) if c.parameter == "s" else (lo_r, hi_r), "domain"))
            A = at.target
            eb = exit_border(pref)
            if pref.key.kind == "C":
                for c in boundary_curves(A):
                    add(_compose_c(pref, c, side, eb.side))
            else:
                h1 = pref.cell.cell.exit_heading_exact(pref.key.exit)
                seg = segments(A, h1, tol=2.0**-50)
                ends = set()
                for iv in (seg.inner, seg.outer):
                    for a in iv:
                        if a.empty:
                            continue
                        for e in (a.lower, a.upper):
                            if 0 < e < eb.d:
                                ends.add(Fraction(e))
                for e in sorted(ends):
                    add(_level_curve(pref, e, side, d))
    return list(out.values())


def _compose_c(pref, c: SetCurve, side: Side, exit_side: Side) -> SetCurve:
    piece = pref.piece

    def implicit(ops, s, th):
        s1, th1 = piece.exit(s, th, ops)
        return c.implicit(ops, s1, _norm_shift(ops, th1, exit_side))

    def par(ops, t):
        return tuple(piece.inverse(s1, th1, ops) for s1, th1 in c.parametric(ops, t))

    return SetCurve(f"{pref.key}⁻¹[{c.name}]", side, implicit, par if c.parametric is not None else None,
                    c.parameter, c.t_range, "preimage")


def _level_curve(pref, e: Fraction, side: Side, d: Fraction) -> SetCurve:
    piece = pref.piece

    def lam(ops):
        return piece.level_of_exit(ops.value(e), ops)

    def implicit(ops, s, th):
        return piece.level(s, th, ops) - lam(ops)

    def par(ops, t):
        return ((t, piece.level_curve_theta(lam(ops), t, ops)),)

    return SetCurve(f"{pref.key}: level of exit {e}", side, implicit, par, "s", (0.0, float(d)), "level")


# ---------------------------------------------------------------------------
# forward-mode dual numbers over a rigorous backend
# ---------------------------------------------------------------------------

class Dual:
    """``v + a ds + b dθ``: a backend value with its two partial derivatives (backend values)."""

    __slots__ = ("v", "a", "b")

    def __init__(self, v, a, b):
        self.v, self.a, self.b = v, a, b

    def _lift(self, o):
        return o if isinstance(o, Dual) else Dual(o, 0, 0)

    def __add__(self, o):
        o = self._lift(o)
        return Dual(self.v + o.v, self.a + o.a, self.b + o.b)

    __radd__ = __add__

    def __sub__(self, o):
        o = self._lift(o)
        return Dual(self.v - o.v, self.a - o.a, self.b - o.b)

    def __rsub__(self, o):
        return self._lift(o) - self

    def __neg__(self):
        return Dual(-self.v, -self.a, -self.b)

    def __mul__(self, o):
        if not isinstance(o, Dual):
            return Dual(self.v * o, self.a * o, self.b * o)
        return Dual(self.v * o.v, self.a * o.v + self.v * o.a, self.b * o.v + self.v * o.b)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if not isinstance(o, Dual):
            return Dual(self.v / o, self.a / o, self.b / o)
        q = self.v / o.v
        return Dual(q, (self.a - q * o.a) / o.v, (self.b - q * o.b) / o.v)

    def __rtruediv__(self, o):
        return self._lift(o) / self


class DualOps(Ops):
    """The kernels' arithmetic interface on :class:`Dual` numbers over a rigorous ``base`` backend."""

    rigorous = True

    def __init__(self, base: Ops):
        self.base = base
        self.name = "dual-" + base.name
        self.prec = getattr(base, "prec", 53)

    def scope(self):
        return self.base.scope()

    @property
    def pi(self):
        return Dual(self.base.pi, 0, 0)

    def rational(self, p, q):
        return Dual(self.base.rational(p, q), 0, 0)

    def value(self, x):
        return x if isinstance(x, Dual) else Dual(self.base.value(x), 0, 0)

    def _chain(self, x, fv, dv):
        x = self.value(x)
        return Dual(fv, dv * x.a, dv * x.b)

    def sin(self, x):
        x = self.value(x)
        return self._chain(x, self.base.sin(x.v), self.base.cos(x.v))

    def cos(self, x):
        x = self.value(x)
        return self._chain(x, self.base.cos(x.v), -self.base.sin(x.v))

    def sqrt(self, x):
        x = self.value(x)
        r = self.base.sqrt(x.v)
        return self._chain(x, r, 1 / (2 * r))

    def asin(self, x):
        x = self.value(x)
        one = self.base.rational(1, 1)
        return self._chain(x, self.base.asin(x.v), 1 / self.base.sqrt((one - x.v) * (one + x.v)))

    def acos(self, x):
        x = self.value(x)
        one = self.base.rational(1, 1)
        return self._chain(x, self.base.acos(x.v), -1 / self.base.sqrt((one - x.v) * (one + x.v)))

    def atan(self, x):
        x = self.value(x)
        return self._chain(x, self.base.atan(x.v), 1 / (1 + x.v * x.v))

    def atan2(self, y, x):
        y, x = self.value(y), self.value(x)
        den = x.v * x.v + y.v * y.v
        return Dual(self.base.atan2(y.v, x.v), (x.v * y.a - y.v * x.a) / den, (x.v * y.b - y.v * x.b) / den)

    def sqr(self, x):
        x = self.value(x)
        return x * x

    def gt0(self, x):
        return self.base.gt0(self.value(x).v)

    def ge0(self, x):
        return self.base.ge0(self.value(x).v)

    def lt(self, a, b):
        return self.base.lt(self.value(a).v, self.value(b).v)

    def mid(self, x):
        return self.base.mid(self.value(x).v)


# ---------------------------------------------------------------------------
# crossings
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Crossing:
    """A box ``s in [s_lo, s_hi]`` (metres), ``θ in [th_lo, th_hi]`` (radians), exact rationals,
    that contains a common point of the two curves (``unique``: exactly one, certified by
    the Krawczyk test) or that could not be resolved further (``unique`` False: it may
    contain zero, one or more common points -- a tangency, coincident curves)."""

    s: tuple[Fraction, Fraction]
    theta: tuple[Fraction, Fraction]
    unique: bool

    @property
    def mid(self) -> tuple[float, float]:
        return float(sum(self.s) / 2), float(sum(self.theta) / 2)

    @property
    def width(self) -> float:
        return float(max(self.s[1] - self.s[0], self.theta[1] - self.theta[0]))


def _fvals(fa, fb, ops, s, th):
    return fa(ops, s, th), fb(ops, s, th)


def crossings(a, b, box, ops: Ops | None = None, tol: float = 1e-25, min_size: float = 1e-12,
              max_boxes: int = 20000) -> list[Crossing]:
    """Certified enclosures of the common points of two curves in ``box``.

    ``a``, ``b``: anything with ``implicit(ops, s, th)`` (:class:`SetCurve`,
    :class:`vfexact.cellmaps.Curve`) or such a function itself.  ``box``:
    ``(s_lo, s_hi, th_lo, th_hi)`` (metres, radians; numbers or Fractions).
    Unique roots are refined until their enclosure is narrower than ``tol``;
    boxes that neither exclude nor isolate a root are bisected down to
    ``min_size`` and then returned with ``unique=False``.
    """
    fa = getattr(a, "implicit", a)
    fb = getattr(b, "implicit", b)
    ops = N.scalar(ops)
    dops = DualOps(ops)
    s0, s1, t0, t1 = (Fraction(x) for x in box)
    out: list[Crossing] = []
    stack = [(s0, s1, t0, t1)]
    n = 0
    with ops.scope():
        while stack and n < max_boxes:
            X = stack.pop()
            n += 1
            kind, Y = _krawczyk(fa, fb, ops, dops, X)
            if kind == "none":
                continue
            if kind == "unique":
                out.append(_refine(fa, fb, ops, dops, Y, tol))
                continue
            xs0, xs1, xt0, xt1 = X
            if max(xs1 - xs0, xt1 - xt0) <= min_size:
                out.append(Crossing((xs0, xs1), (xt0, xt1), False))
                continue
            if (xs1 - xs0) >= (xt1 - xt0):
                m = (xs0 + xs1) / 2
                stack += [(xs0, m, xt0, xt1), (m, xs1, xt0, xt1)]
            else:
                m = (xt0 + xt1) / 2
                stack += [(xs0, xs1, xt0, m), (xs0, xs1, m, xt1)]
        for X in stack:
            out.append(Crossing((X[0], X[1]), (X[2], X[3]), False))
    return _merge_unique(out)


def _merge_unique(cs: list[Crossing]) -> list[Crossing]:
    """Drop unique-root boxes that lie inside another unique-root box (the same root found twice
    from adjacent boxes is kept once when their enclosures overlap)."""
    out: list[Crossing] = []
    for c in sorted(cs, key=lambda c: (not c.unique, c.s, c.theta)):
        if c.unique and any(o.unique and not (c.s[1] < o.s[0] or c.s[0] > o.s[1] or c.theta[1] < o.theta[0]
                                               or c.theta[0] > o.theta[1]) for o in out):
            continue
        out.append(c)
    return out


def _krawczyk(fa, fb, ops, dops, X):
    """One Krawczyk step on the box X: ('none', None), ('unique', K ∩ X) or ('split', None)."""
    s0, s1, t0, t1 = X
    S, T = N.hull(ops, s0, s1), N.hull(ops, t0, t1)
    ga, gb = _fvals(fa, fb, ops, S, T)
    for g in (ga, gb):
        qb = N.qbounds(ops, g)
        if qb is not None and (qb[0] > 0 or qb[1] < 0):
            return "none", None
    ms, mt = (s0 + s1) / 2, (t0 + t1) / 2
    Ms, Mt = ops.value(ms), ops.value(mt)
    fa_m, fb_m = _fvals(fa, fb, ops, Ms, Mt)
    Ja = fa(dops, Dual(S, 1, 0), Dual(T, 0, 1))
    Jb = fb(dops, Dual(S, 1, 0), Dual(T, 0, 1))
    J = [[Ja.a, Ja.b], [Jb.a, Jb.b]]
    if any(N.qbounds(ops, ops.value(x)) is None for row in J for x in row):
        return "split", None
    if any(N.qbounds(ops, x) is None for x in (fa_m, fb_m)):
        return "split", None
    m = [[float(ops.mid(ops.value(x))) for x in row] for row in J]
    det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    if not math.isfinite(det) or det == 0:
        return "split", None
    Yf = [[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]]
    if not all(math.isfinite(y) for row in Yf for y in row):
        return "split", None
    Y = [[ops.value(y) for y in row] for row in Yf]
    one, zero = ops.rational(1, 1), ops.rational(0, 1)
    Jv = [[ops.value(x) for x in row] for row in J]
    # C = I - Y J
    C = [[(one if i == j else zero) - (Y[i][0] * Jv[0][j] + Y[i][1] * Jv[1][j]) for j in range(2)] for i in range(2)]
    D = (S - Ms, T - Mt)
    Fm = (fa_m, fb_m)
    K = [(Ms, Mt)[i] - (Y[i][0] * Fm[0] + Y[i][1] * Fm[1]) + C[i][0] * D[0] + C[i][1] * D[1] for i in range(2)]
    kb = [N.qbounds(ops, k) for k in K]
    if any(q is None for q in kb):
        return "split", None
    (ka0, ka1), (kt0, kt1) = kb
    K = (ka0, ka1, kt0, kt1)
    if ka1 < s0 or ka0 > s1 or kt1 < t0 or kt0 > t1:
        return "none", None
    if s0 < ka0 and ka1 < s1 and t0 < kt0 and kt1 < t1:
        return "unique", K
    return "split", K


def _refine(fa, fb, ops, dops, Y, tol):
    """Shrink a box known to hold exactly one common point: every common point of a box lies in
    its Krawczyk image, so ``X <- K(X) ∩ X`` keeps the root (no inclusion test needed)."""
    X = Y
    for _ in range(80):
        if max(X[1] - X[0], X[3] - X[2]) <= tol:
            break
        kind, K = _krawczyk(fa, fb, ops, dops, X)
        if K is None:
            break
        nx = (max(X[0], K[0]), min(X[1], K[1]), max(X[2], K[2]), min(X[3], K[3]))
        if nx[0] > nx[1] or nx[2] > nx[3] or nx == X:
            break
        X = nx
    return Crossing((X[0], X[1]), (X[2], X[3]), True)
