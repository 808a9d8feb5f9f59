"""Certified adaptive subdivision: lines (1-D) and the ``(s, θ)`` rectangle (2-D).

Boxes are dyadic in normalised coordinates ``u = s / d`` and ``v = (θ - lo) / 180°``
(``lo`` the low end of the border's heading range), so their corners are exact
rationals (degrees) and their areas exact multiples of ``d π``.  Each box is
classified by interval evaluation of the formula over the whole box: YES (every
configuration in it is in the set), NO (none is), UNKNOWN; UNKNOWN boxes are
split into four and re-evaluated, down to the tolerance or the budget.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import portion as P

from ..arith import Tri
from ..arith._base import Ops
from ..errors import InputError
from . import _formula as F
from . import _num as N
from ._core import BorderSet, _Ctx
from ._formula import EMPTY, FULL

__all__ = ["Segments", "AreaEnclosure", "Verdict", "Polygons", "segments", "area", "is_empty",
           "is_subset", "is_equal", "polygons", "classify_boxes", "certify_piece_empty", "approximate"]


def _float_down(q: Fraction) -> float:
    f = float(q)
    if Fraction(f) > q:
        f = math.nextafter(f, -math.inf)
    return f


def _float_up(q: Fraction) -> float:
    f = float(q)
    if Fraction(f) < q:
        f = math.nextafter(f, math.inf)
    return f


# ---------------------------------------------------------------------------
# lines
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Segments:
    """The set on the line ``θ = heading`` as a pair of portion interval sets of ``s``.

    ``inner ⊆ true set ⊆ outer`` (certified).  Endpoints are exact rationals:
    where an endpoint of the set is itself an exact rational datum of the
    formula (an ``s``-range end) and decided there, it appears exactly in
    both; elsewhere (crossings with closed-form curves) ``inner`` is rounded
    inward and ``outer`` outward: undecided pieces are bisected down to
    ``tol d``, which at a transversal crossing typically leaves one or two
    such pieces (about ``2 tol d`` per endpoint) -- more at a tangency or when
    the evaluation budget ran out.  An undecided isolated point makes
    ``outer`` larger than ``inner`` with ``gap`` 0.
    """

    heading: Fraction
    inner: P.Interval
    outer: P.Interval

    @property
    def exact(self) -> bool:
        return self.inner == self.outer

    @property
    def gap(self) -> Fraction:
        """Total length of ``outer - inner`` (the undecided part)."""
        return _length(self.outer - self.inner)


def _length(iv: P.Interval) -> Fraction:
    return sum((Fraction(a.upper) - Fraction(a.lower) for a in iv if not a.empty), Fraction(0))


def _restrict_line(node, a: Fraction, b: Fraction, h: Fraction, memo: dict):
    """``node`` on the open segment ``(a, b) x {h}``, with every s-range atom and box union (no
    end inside) and every heading-range atom replaced by its exact constant value there."""
    out = memo.get(node)
    if out is not None:
        return out
    if isinstance(node, F.SRange):
        out = FULL if node.iv.contains(P.open(a, b)) else EMPTY
    elif isinstance(node, F.HRange):
        out = FULL if h in node.iv else EMPTY
    elif isinstance(node, F.Boxes):
        out = FULL if any(h0 <= h <= h1 and s0 <= a and b <= s1 for s0, s1, h0, h1 in node.boxes) else \
            (EMPTY if not any(h0 <= h <= h1 and s0 < b and a < s1 for s0, s1, h0, h1 in node.boxes) else node)
    elif isinstance(node, F.And):
        out = F.conj([_restrict_line(c, a, b, h, memo) for c in node.children])
    elif isinstance(node, F.Or):
        out = F.disj([_restrict_line(c, a, b, h, memo) for c in node.children])
    else:
        out = node
    memo[node] = out
    return out


def _breakpoints(node, d: Fraction, h: Fraction) -> list[Fraction]:
    pts = {Fraction(0), d}
    for at in F.atoms(node):
        if isinstance(at, F.SRange):
            for x in at.iv:
                for e in (x.lower, x.upper):
                    if e not in (P.inf, -P.inf) and 0 <= e <= d:
                        pts.add(Fraction(e))
        elif isinstance(at, F.Boxes):
            for s0, s1, h0, h1 in at.boxes:
                if h0 <= h <= h1:
                    pts.update(x for x in (s0, s1) if 0 <= x <= d)
    return sorted(pts)


def segments(X: BorderSet, heading, tol: float = 2.0**-60, ops: Ops | None = None,
             max_evals: int = 20000) -> Segments:
    """The explicit portion sets (inner, outer) of ``X`` on the exact line ``θ = heading``.

    Certified 1-D subdivision with interval evaluation at the exact heading;
    undecided pieces are bisected down to ``tol * d`` (or until ``max_evals``
    evaluations).  Exact where the line formula is made of ``s``-ranges only.
    """
    h = X.border.exact_heading(heading)
    node = X.line(h)
    d = X.border.d
    if isinstance(node, F.SRange):
        return Segments(h, node.iv, node.iv)
    if node is FULL or node is EMPTY:
        iv = P.closed(Fraction(0), d) if node is FULL else P.empty()
        return Segments(h, iv, iv)
    ops = N.scalar(ops)
    inner = P.empty()
    outer = P.empty()
    bps = _breakpoints(node, d, h)
    width = Fraction(tol) * d
    evals = 0
    with ops.scope():
        ctx = _Ctx(ops)
        for c in bps:
            cv = ops.value(c)
            ctx.set_box(cv, (c, c), None, None)  # exact data: s-ranges compare the point exactly
            v = node.ev(ctx, cv, h)
            ctx.clear()
            evals += 1
            if v is Tri.YES:
                inner |= P.singleton(c)
            if v is not Tri.NO:
                outer |= P.singleton(c)
        for a, b in zip(bps, bps[1:]):
            sub = _restrict_line(node, a, b, h, {})
            cell = P.open(a, b)
            if sub is FULL:
                inner |= cell
                outer |= cell
                continue
            if sub is EMPTY:
                continue
            stack = [(a, b)]
            while stack:
                x0, x1 = stack.pop()
                if evals < max_evals:
                    sv = N.hull(ops, x0, x1)
                    ctx.set_box(sv, (x0, x1), None, None)
                    v = sub.ev(ctx, sv, h)
                else:
                    v = Tri.UNKNOWN
                ctx.clear()
                evals += 1
                piece = P.closed(x0, x1) & cell
                if v is Tri.YES:
                    inner |= piece
                    outer |= piece
                elif v is Tri.UNKNOWN:
                    if x1 - x0 <= width or evals >= max_evals:
                        outer |= piece
                    else:
                        m = (x0 + x1) / 2
                        stack.append((m, x1))
                        stack.append((x0, m))
    return Segments(h, inner, outer)


# ---------------------------------------------------------------------------
# the 2-D rectangle
# ---------------------------------------------------------------------------

class Lattice:
    """The initial grid cells (exact Fractions, normalised) and dyadic boxes inside them.

    A box is ``(cell, k, a, b)``: the ``(a, b)``-th of the ``2^k x 2^k`` sub-boxes of ``cell``.
    """

    def __init__(self, ub, vb):
        self.cells = [(u0, u1, v0, v1) for u0, u1 in zip(ub, ub[1:]) for v0, v1 in zip(vb, vb[1:])]
        self.area_q = [(c[1] - c[0]) * (c[3] - c[2]) for c in self.cells]
        self.cf = np.array([[float(x) for x in c] for c in self.cells], dtype=float).reshape(-1, 4)
        self.area_f = self.cf[:, 1] - self.cf[:, 0]
        self.area_f = self.area_f * (self.cf[:, 3] - self.cf[:, 2])
        self.size_f = np.maximum(self.cf[:, 1] - self.cf[:, 0], self.cf[:, 3] - self.cf[:, 2])
        self.cache: dict = {}

    def exact(self, box) -> tuple[Fraction, Fraction, Fraction, Fraction]:
        c, k, a, b = box
        u0, u1, v0, v1 = self.cells[c]
        n = 1 << k
        du, dv = (u1 - u0) / n, (v1 - v0) / n
        return (u0 + a * du, u0 + (a + 1) * du, v0 + b * dv, v0 + (b + 1) * dv)

    def floats(self, boxes):
        """Approximate float corners (u0, u1, v0, v1) arrays of boxes, and an absolute error bound."""
        arr = np.array(boxes, dtype=np.int64).reshape(-1, 4)
        c, k, a, b = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]
        cf = self.cf[c]
        scale = np.ldexp(1.0, -k)
        wu, wv = cf[:, 1] - cf[:, 0], cf[:, 3] - cf[:, 2]
        u0 = cf[:, 0] + wu * (a * scale)
        u1 = cf[:, 0] + wu * ((a + 1) * scale)
        v0 = cf[:, 2] + wv * (b * scale)
        v1 = cf[:, 2] + wv * ((b + 1) * scale)
        return u0, u1, v0, v1

    def measure(self, boxes) -> Fraction:
        counts: dict = {}
        for c, k, _, _ in boxes:
            counts[(c, k)] = counts.get((c, k), 0) + 1
        return sum((self.area_q[c] * Fraction(n, 4**k) for (c, k), n in counts.items()), Fraction(0))


@dataclass
class BoxClassification:
    """Boxes of the normalised rectangle ``[0, 1]^2`` by verdict, as lattice boxes ``(cell, k, a, b)``."""

    lattice: Lattice | None
    yes: list
    unknown: list
    evals: int
    exhausted: bool

    def measure(self, which) -> Fraction:
        """Exact normalised measure of a list of boxes."""
        if self.lattice is None:
            return Fraction(len(which))
        return self.lattice.measure(which)

    def exact(self, which):
        """The boxes as exact ``(u0, u1, v0, v1)`` Fractions."""
        if self.lattice is None:
            return [(Fraction(0), Fraction(1), Fraction(0), Fraction(1)) for _ in which]
        return [self.lattice.exact(b) for b in which]


def _box_eval(X: BorderSet, ctx: _Ctx, ex, node=None) -> Tri:
    ops = ctx.ops
    d = X.border.d
    lo = X.border.heading_range[0]
    u0, u1, v0, v1 = ex
    s = N.hull(ops, d * u0, d * u1)
    h0, h1 = lo + 180 * v0, lo + 180 * v1
    th = N.hull(ops, ctx.rad(h0)[0], ctx.rad(h1)[1])
    ctx.set_box(s, (d * u0, d * u1), th, (h0, h1))
    node = X.region if node is None else node
    v = node.ev(ctx, s, th)
    ctx.clear()
    return v


def _grid(X: BorderSet, n: int):
    """Initial grid lines (normalised): a uniform n x n grid plus the ends of the region's own
    s-ranges and heading ranges (and of small box unions), so that boxes never straddle an
    exact range end."""
    d = X.border.d
    lo = X.border.heading_range[0]
    us = {Fraction(i, n) for i in range(n + 1)}
    vs = set(us)
    for at in F.atoms(X.region):
        if isinstance(at, F.SRange):
            for a in at.iv:
                us.update(Fraction(e) / d for e in (a.lower, a.upper) if 0 <= e <= d)
        elif isinstance(at, F.HRange):
            for a in at.iv:
                vs.update((Fraction(e) - lo) / 180 for e in (a.lower, a.upper) if lo <= e <= lo + 180)
        elif isinstance(at, F.Boxes) and len(at.boxes) <= 32:
            for s0, s1, h0, h1 in at.boxes:
                us.update(x / d for x in (s0, s1) if 0 <= x <= d)
                vs.update((x - lo) / 180 for x in (h0, h1) if lo <= x <= lo + 180)
    return sorted(us), sorted(vs)


def _vectorised(ops) -> bool:
    return ops is None or getattr(ops, "name", "") == "vecinterval"


def _scalar(ops) -> Ops:
    """The scalar rigorous backend for point and line work (the default one when ``ops`` is
    None or the vectorised backend)."""
    return N.scalar(ops)


def classify_boxes(X: BorderSet, *, ops: Ops | None = None, ae: bool = True, min_size: float = 2.0**-8,
                   max_evals: int = 50_000, stop_at_yes: bool = False, unknown_budget: float = 0.0,
                   start: int = 4, batch: int = 2048) -> BoxClassification:
    """Classify the region of ``X`` on boxes (largest undecided box refined first).

    ``ops=None`` (default) or ``VECINT``: boxes are evaluated in batches of
    ``batch`` on the vectorised interval backend (:mod:`vfexact.sets._vector`),
    with scalar fallbacks on the default scalar backend; a scalar rigorous
    backend (``ball_ops()``, ``IntervalOps``) evaluates one box at a time.
    Stops when every undecided box is at most ``min_size`` (normalised), when
    the undecided measure is at most ``unknown_budget`` (normalised), after
    ``max_evals`` box evaluations, or (``stop_at_yes``) at the first YES box.
    """
    node = X.region
    if node is EMPTY or node is FULL:
        lat = Lattice([Fraction(0), Fraction(1)], [Fraction(0), Fraction(1)])
        return BoxClassification(lat, [(0, 0, 0, 0)] if node is FULL else [], [], 0, False)
    vector = _vectorised(ops)
    sops = N.default_ops() if vector else ops
    lat = Lattice(*_grid(X, 2**start))
    yes: list = []
    small: list = []
    heap: list = []
    seq = 0
    for c in range(len(lat.cells)):
        heap.append((-lat.area_f[c], seq, (c, 0, 0, 0)))
        seq += 1
    heapq.heapify(heap)
    unknown_measure = 1.0
    budget = float(unknown_budget)
    minf = float(min_size)
    evals = 0
    exhausted = False
    with sops.scope():
        ctx = _Ctx(sops, ae=ae)
        while heap:
            if evals >= max_evals:
                exhausted = True
                break
            if unknown_measure <= budget:
                break
            k = min(len(heap), batch if vector else 1, max_evals - evals)
            todo = [heapq.heappop(heap) for _ in range(k)]
            boxes = [t[2] for t in todo]
            if vector:
                from ._vector import eval_boxes

                vals = eval_boxes(X, lat, boxes, sops, ae)
            else:
                vals = [_box_eval(X, ctx, lat.exact(b)) for b in boxes]
            evals += k
            found = False
            for (prio, _, b), v in zip(todo, vals):
                if v is Tri.YES:
                    yes.append(b)
                    unknown_measure += prio
                    found = True
                elif v is Tri.NO:
                    unknown_measure += prio
                else:
                    c, kk, a, bb = b
                    if lat.size_f[c] / (1 << kk) <= minf:
                        small.append(b)
                        continue
                    q = prio / 4
                    for i in (0, 1):
                        for j in (0, 1):
                            heapq.heappush(heap, (q, seq, (c, kk + 1, 2 * a + i, 2 * bb + j)))
                            seq += 1
            if found and stop_at_yes:
                break
    unknown = small + [t[2] for t in heap]
    return BoxClassification(lat, yes, unknown, evals, exhausted)


# ---------------------------------------------------------------------------
# area
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class AreaEnclosure:
    """Certified enclosure of the 2-D measure (metres x radians): ``lower <= area <= upper``.

    ``undecided`` is the measure of the boxes left undecided (``upper - lower``
    up to rounding); ``evals`` the box evaluations used.  Lines have measure zero.
    """

    lower: float
    upper: float
    undecided: float
    evals: int

    def __contains__(self, x: float) -> bool:
        return self.lower <= x <= self.upper


def area(X: BorderSet, rel_tol: float = 1e-3, ops: Ops | None = None, max_evals: int = 400_000,
         min_size: float = 2.0**-30) -> AreaEnclosure:
    """Certified enclosure of the area of ``X`` (``d π`` is the whole border), refined until the
    undecided measure is at most ``rel_tol`` of the whole (or the budget is spent)."""
    bc = classify_boxes(X, ops=ops, ae=True, min_size=min_size, max_evals=max_evals,
                        unknown_budget=Fraction(rel_tol))
    y = bc.measure(bc.yes)
    u = bc.measure(bc.unknown)
    sops = _scalar(ops)
    with sops.scope():
        plo, phi = N.qbounds(sops, sops.pi)
    d = X.border.d
    return AreaEnclosure(_float_down(y * d * plo), _float_up((y + u) * d * phi), _float_up(u * d * phi), bc.evals)


# ---------------------------------------------------------------------------
# emptiness and subset
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Verdict:
    """Three-valued answer of :func:`is_empty` / :func:`is_subset`.

    ``truth``: YES (certainly empty / certainly a subset), NO (certainly not,
    with ``witness``: an exact configuration ``(s, θ°)`` -- ``s`` a Fraction
    in metres, ``θ`` a Fraction in degrees -- certainly in the set / in the
    difference), UNKNOWN.  ``undecided_area`` (metres x radians) and
    ``undecided_length`` (metres, on exact-heading lines) measure what was
    left undecided (both may be 0 for an UNKNOWN answer: isolated undecided
    points on a line have no length).
    """

    truth: Tri
    witness: tuple[Fraction, Fraction] | None = None
    undecided_area: float = 0.0
    undecided_length: float = 0.0


def _special_headings(X: BorderSet) -> set:
    """Exact headings of the region's measure-zero features that may carry points of the set
    without any 2-D neighbourhood: the tie lines of the preimage atoms' cells."""
    from ..geometry import normalise_on_side

    out = set()
    lo, hi = X.border.heading_range
    for at in F.atoms(X.region):
        if isinstance(at, F.Pre):
            h = normalise_on_side(X.border.side, at.piece.cell.theta_c + 180)
            if lo < h < hi:
                out.add(h)
    return out - set(X.headings)


def _witness_heading(X: BorderSet, t: Fraction) -> Fraction:
    """A heading near ``t`` (degrees) that is not one of X's line headings."""
    hs = set(X.headings)
    k = 1
    while t in hs:
        t = t + Fraction(1, 2**(40 + k))
        k += 1
    return t


def is_empty(X: BorderSet, tol: float = 2.0**-12, ops: Ops | None = None, max_evals: int = 50_000,
             line_tol: float = 2.0**-40) -> Verdict:
    """Certified emptiness (pointwise, including measure-zero parts).

    YES: the set is certainly empty; NO: a witness configuration certainly in
    it; UNKNOWN: neither was established with boxes down to ``tol``
    (normalised) and line pieces down to ``line_tol * d``.
    """
    if X.is_trivially_empty():
        return Verdict(Tri.YES)
    sops = _scalar(ops)
    d = X.border.d
    und_len = Fraction(0)
    lines_open = False  # some line point is undecided (possibly isolated points: length 0)
    for h in X.headings:
        seg = segments(X, h, tol=line_tol, ops=sops)
        if not seg.inner.empty:
            a = next(iter(seg.inner))
            s = a.lower if a.lower == a.upper else (Fraction(a.lower) + Fraction(a.upper)) / 2
            return Verdict(Tri.NO, (Fraction(s), h))
        und_len += seg.gap
        lines_open |= not seg.outer.empty
    bc = classify_boxes(X, ops=ops, ae=False, min_size=tol, max_evals=max_evals, stop_at_yes=True)
    lo = X.border.heading_range[0]
    if bc.yes:
        u0, u1, v0, v1 = bc.lattice.exact(bc.yes[0])
        t = _witness_heading(X, lo + 180 * (v0 + v1) / 2)
        return Verdict(Tri.NO, (d * (u0 + u1) / 2, t))
    if bc.unknown:
        for h in _special_headings(X):
            seg = segments(X, h, tol=line_tol, ops=sops)
            if not seg.inner.empty:
                a = next(iter(seg.inner))
                s = a.lower if a.lower == a.upper else (Fraction(a.lower) + Fraction(a.upper)) / 2
                return Verdict(Tri.NO, (Fraction(s), h))
    u = bc.measure(bc.unknown)
    if not bc.unknown and not lines_open:
        return Verdict(Tri.YES)
    with sops.scope():
        phi = N.qbounds(sops, sops.pi)[1]
    return Verdict(Tri.UNKNOWN, None, _float_up(u * d * phi), _float_up(und_len))


def is_subset(X: BorderSet, Y: BorderSet, **kw) -> Verdict:
    """Certified ``X ⊆ Y``: emptiness of ``X ∖ Y`` (structural when the canonical form decides it)."""
    return is_empty(X.difference(Y), **kw)


def is_equal(X: BorderSet, Y: BorderSet, **kw) -> Verdict:
    """Certified ``X = Y`` (identity of canonical forms, else both inclusions)."""
    if X is Y:
        return Verdict(Tri.YES)
    a = is_subset(X, Y, **kw)
    if a.truth is Tri.NO:
        return a
    b = is_subset(Y, X, **kw)
    if b.truth is Tri.NO:
        return b
    if a.truth is Tri.YES and b.truth is Tri.YES:
        return Verdict(Tri.YES)
    return Verdict(Tri.UNKNOWN, None, a.undecided_area + b.undecided_area, a.undecided_length + b.undecided_length)


# ---------------------------------------------------------------------------
# polygons
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Polygons:
    """shapely approximations of the 2-D region in the ``(s, θ)`` plane (metres, radians).

    ``inner`` ⊆ region ⊆ ``outer`` up to a set of measure zero (the region's
    own measure-zero features are not drawn); ``outer - inner`` is covered by
    boxes of at most ``tol`` (normalised: ``tol * d`` metres by ``tol * π``
    radians).  Coordinates are moved inward (inner) / outward (outer) by
    ``2**-40`` of the border's extent to absorb float rounding.  ``lines``:
    per exact heading, the (inner, outer) segments as shapely MultiLineStrings
    at ``θ = heading`` in radians.
    """

    inner: Any
    outer: Any
    tol: float
    lines: dict
    evals: int


def polygons(X: BorderSet, tol: float = 2.0**-7, ops: Ops | None = None, max_evals: int = 200_000,
             line_tol: float = 2.0**-40) -> Polygons:
    """Inner and outer shapely polygons of ``X``'s region within ``tol`` (see :class:`Polygons`)."""
    import shapely
    from shapely import affinity, geometry

    bc = classify_boxes(X, ops=ops, ae=True, min_size=tol, max_evals=max_evals)
    eps = 2.0**-40

    def union(boxes):
        if not boxes:
            return geometry.Polygon()
        u0, u1, v0, v1 = bc.lattice.floats(boxes)
        return shapely.union_all(shapely.box(u0, v0, u1, v1))

    inner_uv = union(bc.yes)
    outer_uv = union(bc.yes + bc.unknown)
    if not inner_uv.is_empty:
        inner_uv = inner_uv.buffer(-eps, join_style="mitre")
    if not outer_uv.is_empty:
        outer_uv = outer_uv.buffer(eps, join_style="mitre")
    d = float(X.border.d)
    lo = math.radians(float(X.border.heading_range[0]))
    m = [d, 0.0, 0.0, math.pi, 0.0, lo]
    lines = {}
    for h in X.headings:
        seg = segments(X, h, tol=line_tol, ops=_scalar(ops))
        th = math.radians(float(h))

        def mls(iv):
            return geometry.MultiLineString([[(float(a.lower), th), (float(a.upper), th)] for a in iv if not a.empty])

        lines[h] = (mls(seg.inner), mls(seg.outer))
    return Polygons(affinity.affine_transform(inner_uv, m), affinity.affine_transform(outer_uv, m), tol, lines, bc.evals)


# ---------------------------------------------------------------------------
# certified emptiness of a piece's domain (used to prune empty pieces on construction)
# ---------------------------------------------------------------------------

def certify_piece_empty(pref: F.PieceRef, ops: Ops | None = None, max_evals: int = 256) -> bool:
    """True when the piece's continuation domain is certified empty (cached on the piece ref).

    The pruning changes the exact algebra (``Pre(P, A)`` becomes ``Empty``), so by default
    (``ops=None``) it runs on the proven scalar backend (:func:`default_ops
    <vfexact.sets._num.default_ops>`), not on the vectorised one whose rigour rests on an
    accuracy assumption; pass ``ops=VECINT`` to use that one."""
    if pref._empty is not None:
        return pref._empty
    if pref.key.kind == "S":
        object.__setattr__(pref, "_empty", False)
        return False
    from ._core import Border

    X = BorderSet(Border(pref.key.entry, pref.cell.d), _DomainProbe.make(pref))
    bc = classify_boxes(X, ops=N.default_ops() if ops is None else ops, ae=False, min_size=Fraction(1, 64), max_evals=max_evals, stop_at_yes=True,
                        start=2)
    empty = not bc.yes and not bc.unknown and not bc.exhausted
    object.__setattr__(pref, "_empty", empty)
    return empty


class _DomainProbe(F.Node):
    """A transient node: the strict domain test ``Piece.contains`` on boxes (used only above)."""

    __slots__ = ("pref", "serial", "_neg", "__weakref__")
    cost = 1

    @classmethod
    def make(cls, pref):
        return F._intern(cls, (pref,), lambda o: object.__setattr__(o, "pref", pref))

    def ev(self, ctx, s, th):
        return self.pref.piece.contains(s, th, ctx.ops)

    def vev(self, vc, s, th):
        from ..arith.vecint import VECINT
        from ._vector import _n, _tri

        return _tri(self.pref.piece.contains(s, th, VECINT), _n(s))


# ---------------------------------------------------------------------------
# approximation by certified boxes (widening)
# ---------------------------------------------------------------------------

def _merge_boxes(items: list) -> list:
    """Merge closed boxes that share a side exactly (the union is unchanged)."""
    cur = sorted(set(items))
    for _ in range(4):
        before = len(cur)
        for axis in (0, 1):
            groups: dict = {}
            for b in cur:
                key = (b[2], b[3]) if axis == 0 else (b[0], b[1])
                groups.setdefault(key, []).append(b)
            out = []
            for key, bs in groups.items():
                bs.sort(key=lambda b: (b[0], b[1]) if axis == 0 else (b[2], b[3]))
                lo, hi = None, None
                for b in bs:
                    a0, a1 = (b[0], b[1]) if axis == 0 else (b[2], b[3])
                    if lo is not None and a0 <= hi:
                        hi = max(hi, a1)
                        continue
                    if lo is not None:
                        out.append((lo, hi) + key if axis == 0 else key + (lo, hi))
                    lo, hi = a0, a1
                out.append((lo, hi) + key if axis == 0 else key + (lo, hi))
            cur = sorted(set(out))
        if len(cur) == before:
            break
    return cur


def approximate(X: BorderSet, which: str = "outer", tol: float = 2.0**-7, ops: Ops | None = None,
                max_evals: int = 200_000, line_tol: float = 2.0**-40) -> BorderSet:
    """A set of certified boxes that contains ``X`` (``which="outer"``) or lies in it (``"inner"``).

    The region is classified pointwise on closed boxes down to ``tol``
    (normalised); the outer approximation is the union of the boxes not
    certified outside, the inner one the union of the boxes certified inside
    (merged where they share a side).  Each exact-heading line becomes its
    explicit segments (:func:`segments`, ``outer`` or ``inner``).  This is the
    widening step of a fixed-point iteration: its formula has constant
    depth, whatever the depth of preimages in ``X``.  Errs outward (outer) or
    inward (inner), by at most the undecided boxes.
    """
    if which not in ("outer", "inner"):
        raise InputError("which must be 'outer' or 'inner'")
    inner = which == "inner"
    border = X.border
    d = border.d
    lo = border.heading_range[0]
    bc = classify_boxes(X, ops=ops, ae=False, min_size=tol, max_evals=max_evals)
    pick = bc.yes if inner else bc.yes + bc.unknown
    items = [(d * u0, d * u1, lo + 180 * v0, lo + 180 * v1) for u0, u1, v0, v1 in bc.exact(pick)]
    region = F.boxes(border.side, d, _merge_boxes(items))
    lines = {}
    for h in X.headings:
        seg = segments(X, h, tol=line_tol, ops=_scalar(ops))
        lines[h] = F.srange(d, seg.inner if inner else seg.outer)
    return BorderSet(border, region, lines)
