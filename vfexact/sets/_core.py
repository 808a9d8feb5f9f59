"""Border sets: the type, its exact algebra, preimages and certified membership."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Iterable, Mapping

import portion as P

from ..arith import Tri
from ..arith._base import Ops
from ..cellmaps import Piece, Undecided
from ..errors import InputError
from ..geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from . import _formula as F
from . import _num as N
from ._formula import EMPTY, FULL, Node, PieceRef

__all__ = ["Border", "BorderSet", "Membership", "entry_border", "exit_border"]


@dataclass(frozen=True)
class Border:
    """The geometry of a directed border: the side of the cell it leads into, and the cell size.

    Configurations are ``(s, θ)`` with ``s`` in ``[0, d]`` (metres) and ``θ`` in the
    open heading range ``HEADING_RANGE_DEG[side]`` (docs/model.md, "Border coordinates").
    """

    side: Side
    d: Fraction

    def __post_init__(self):
        object.__setattr__(self, "side", Side(self.side))
        object.__setattr__(self, "d", Fraction(self.d))
        if self.d <= 0:
            raise InputError("cell size must be > 0")

    @property
    def heading_range(self) -> tuple[Fraction, Fraction]:
        """Open heading range (degrees, exact)."""
        lo, hi = HEADING_RANGE_DEG[self.side]
        return Fraction(lo), Fraction(hi)

    @property
    def heading_range_rad(self) -> tuple[float, float]:
        lo, hi = HEADING_RANGE_DEG[self.side]
        return math.radians(lo), math.radians(hi)

    def exact_heading(self, theta) -> Fraction:
        """An exact heading (degrees) normalised into this side's range (strictly inside)."""
        h = normalise_on_side(self.side, Fraction(theta))
        lo, hi = self.heading_range
        if not lo < h < hi:
            raise InputError(f"heading {theta} does not point into the cell across side {self.side.value}")
        return h

    def __repr__(self):
        return f"Border({self.side.value}, d={self.d})"


@dataclass(frozen=True)
class Membership:
    """Three-valued membership of one configuration.

    ``truth``: ``Tri.YES`` (certainly in the set), ``Tri.NO`` (certainly not),
    ``Tri.UNKNOWN``.  ``band``: for an undecided answer, ``(ds, dtheta)``
    (metres, radians) such that a configuration certainly in the set *and* one
    certainly not in it were both found within ``ds`` in ``s`` and ``dtheta``
    in ``θ`` of the query (a certified band around the set's boundary), or
    ``None`` when no such pair was found (the point lies on a measure-zero
    feature the enclosures do not resolve: a tangency, a vertex passage).
    ``prec``: the working precision (bits) of the answer.
    """

    truth: Tri
    band: tuple[float, float] | None = None
    prec: int = 0


def _reflect(side: Side, h: Fraction) -> Fraction:
    """Exit heading (exact, next cell's range) of a chord back through the entry side ``side``."""
    r = 180 - h if side in (Side.W, Side.E) else -h
    return normalise_on_side(side.opposite, r)


class _Ctx:
    """One evaluation: backend, mode, caches.

    ``ae``: "almost everywhere" mode, used for area and polygons only: a
    continuation whose exit heading is known only as a number is not tested
    against the exact-heading lines of the target (that happens on a set of
    measure zero); every other answer is pointwise.
    """

    __slots__ = ("ops", "ae", "_fwd", "_rad", "_range", "_exact_s", "_exact_th")

    def __init__(self, ops: Ops, ae: bool = False):
        self.ops = ops
        self.ae = ae
        self._fwd: dict = {}
        self._rad: dict = {}
        self._range: dict = {}
        self._exact_s = self._exact_th = (None, None)

    def clear(self):
        self._fwd.clear()
        self._exact_s = self._exact_th = (None, None)

    def set_box(self, s, s_bounds, th, deg_bounds):
        """Declare the enclosures ``s``, ``th`` of the query box together with its exact bounds
        (metres, degrees): range atoms compare the box itself, not its rounded enclosure."""
        self._exact_s = (s, s_bounds)
        self._exact_th = (th, deg_bounds)

    def sbounds(self, s):
        if s is self._exact_s[0]:
            return self._exact_s[1]
        return N.qbounds(self.ops, s)

    def degbounds(self, th):
        if th is self._exact_th[0]:
            return self._exact_th[1]
        return N.degrees_bounds(self.ops, th)

    def rad(self, h: Fraction):
        out = self._rad.get(h)
        if out is None:
            out = self._rad[h] = N.radians_bounds(self.ops, h)
        return out

    def heading_may_be(self, th, h: Fraction) -> bool:
        qb = N.qbounds(self.ops, th)
        if qb is None:
            return True
        a, b = self.rad(h)
        return not (qb[1] < a or qb[0] > b)

    def range_bounds(self, side: Side):
        out = self._range.get(side)
        if out is None:
            lo, hi = HEADING_RANGE_DEG[side]
            out = self._range[side] = (self.rad(Fraction(lo))[0], self.rad(Fraction(hi))[1])
        return out

    def norm_heading(self, side: Side, th):
        """The enclosure ``th`` (radians) shifted by a multiple of 2 pi into ``side``'s range and
        clipped to it, or None when it certainly misses the (closed) range."""
        ops = self.ops
        lo, hi = self.range_bounds(side)
        qb = N.qbounds(ops, th)
        if qb is None or qb[1] - qb[0] >= 3:
            return N.hull(ops, lo, hi)
        m = float((qb[0] + qb[1]) / 2)
        c = float((lo + hi) / 2)
        k = round((m - c) / (2 * math.pi))
        if k:
            th = th - ops.rational(2 * k, 1) * ops.pi
            qb = N.qbounds(ops, th)
            if qb is None:
                return N.hull(ops, lo, hi)
        a, b = qb
        if b < lo or a > hi:
            return None
        if a >= lo and b <= hi:
            return th
        return N.hull(ops, max(a, lo), min(b, hi))

    def forward(self, cref, side: Side, s, h: Fraction):
        qb = N.qbounds(self.ops, s)
        key = (cref, side, qb, h)
        out = self._fwd.get(key)
        if out is None:
            out = self._fwd[key] = cref.cell.forward(side, s, h, self.ops)
        return out

    # -- the preimage atom ------------------------------------------------------
    def eval_pre(self, node, s, th) -> Tri:
        pref: PieceRef = node.piece
        key = pref.key
        piece: Piece = pref.piece
        A: BorderSet = node.target
        ops = self.ops
        if isinstance(th, Fraction):
            e = (pref.cell.theta_c - th) % 360
            if key.kind != "S" and e not in (0, 180):
                # the turn is decided exactly; the piece's own conditions on the (point) heading
                if key.turn != ("L" if e < 180 else "R"):
                    return Tri.NO
                thv = ops.radians(th)
                c = piece.contains(s, thv, ops)
                if c is Tri.NO:
                    return Tri.NO
                s1, h1 = piece.exit(s, thv, ops)
                if key.kind == "C":
                    h1 = _reflect(key.entry, th) if key.exit is key.entry else self.norm_heading(A.border.side, h1)
                    if h1 is None:
                        return Tri.NO
                return c & A._member(self, s1, h1)
            # straight flight and ties: CellMap.forward decides them exactly
            undecided = False
            for b in self.forward(pref.cell, key.entry, s, th):
                if isinstance(b, Undecided):
                    if b.turn is None or b.turn == key.turn:
                        undecided = True
                    continue
                if b.piece != key:
                    continue
                h1 = b.heading
                if key.kind == "C":
                    if key.exit is key.entry:
                        h1 = _reflect(key.entry, th)
                    else:
                        h1 = self.norm_heading(A.border.side, h1)
                        if h1 is None:
                            return Tri.UNKNOWN
                return A._member(self, b.s, h1)
            if not undecided:
                return Tri.NO
            if key.kind == "S":
                return Tri.UNKNOWN
            s1, h1 = piece.exit(s, ops.radians(th), ops)
            if key.kind == "C":
                h1 = _reflect(key.entry, th) if key.exit is key.entry else self.norm_heading(A.border.side, h1)
                if h1 is None:
                    return Tri.NO
            return Tri.UNKNOWN & A._member(self, s1, h1)
        # numeric heading (an enclosure, radians)
        if key.kind == "S":
            h0 = normalise_on_side(key.entry, pref.cell.theta_c)
            if self.ae or not self.heading_may_be(th, h0):
                return Tri.NO
            return Tri.UNKNOWN & self.eval_pre(node, s, h0)
        c = piece.contains(s, th, ops)
        if c is Tri.NO:
            return Tri.NO
        s1, h1 = piece.exit(s, th, ops)
        if key.kind == "C":
            h1 = self.norm_heading(A.border.side, h1)
            if h1 is None:
                return Tri.NO
        return c & A._member(self, s1, h1)


def _on_line(node: Node, h: Fraction, memo: dict) -> Node:
    """``node`` restricted to the line ``θ = h``: heading-range atoms replaced by their exact
    value there (the same set on that line)."""
    out = memo.get(node)
    if out is not None:
        return out
    if isinstance(node, F.HRange):
        out = FULL if h in node.iv else EMPTY
    elif isinstance(node, F.And):
        out = F.conj([_on_line(c, h, memo) for c in node.children])
    elif isinstance(node, F.Or):
        out = F.disj([_on_line(c, h, memo) for c in node.children])
    else:
        out = node
    memo[node] = out
    return out


def _pieceref(piece) -> PieceRef:
    if isinstance(piece, PieceRef):
        return piece
    if not isinstance(piece, Piece):
        raise InputError(f"expected a cell-map Piece, got {piece!r}")
    return PieceRef(piece)


class BorderSet(F._Frozen):
    """A set of configurations ``(s, θ)`` on one directed border (immutable, interned).

    Representation: a 2-D region ``region`` (a canonical formula, see
    :mod:`vfexact.sets._formula`) and line parts ``lines``: pairs
    ``(h, formula)`` for finitely many exact headings ``h`` (``Fraction``
    degrees in the border's range).  The set is

        ``{(s, θ) : θ not a line heading, (s, θ) in region}
        ∪ {(s, h) : h a line heading, s in lines[h]}``

    -- each line ``θ = h`` is described by its own formula alone (evaluated
    at the exact heading ``h``); the region describes every other heading.
    Line formulas are built from the same atoms (in practice ``s``-ranges and
    preimages under straight pieces); a segment ``{h} × [a, b]`` is the line
    formula ``s ∈ [a, b]``, exact.  Every operation of the algebra (union,
    intersection, difference, complement, preimage) is exact: it builds
    formulas, it does not approximate.  Structurally equal sets are the same
    object (``==`` is identity).
    """

    __slots__ = ("border", "region", "lines", "_lines_map", "cost", "serial", "_neg", "__weakref__")

    def __new__(cls, border: Border, region: Node = EMPTY, lines: Mapping[Fraction, Node] | None = None):
        lm: dict[Fraction, Node] = {}
        for h, f in (lines or {}).items():
            h = border.exact_heading(h)
            f = _on_line(f, h, {})
            if f is not region:
                lm[h] = f
        items = tuple(sorted(lm.items()))

        def init(o):
            object.__setattr__(o, "border", border)
            object.__setattr__(o, "region", region)
            object.__setattr__(o, "lines", items)
            object.__setattr__(o, "_lines_map", dict(items))
            object.__setattr__(o, "cost", region.cost + sum(f.cost for _, f in items))

        return F._intern(cls, (border, region, items), init)

    # -- constructors -----------------------------------------------------------
    @classmethod
    def empty(cls, border: Border) -> "BorderSet":
        return cls(border, EMPTY)

    @classmethod
    def full(cls, border: Border) -> "BorderSet":
        return cls(border, FULL)

    @classmethod
    def box(cls, border: Border, s_lo, s_hi, theta_lo_deg, theta_hi_deg) -> "BorderSet":
        """The closed box ``[s_lo, s_hi] x [theta_lo, theta_hi]`` (exact; headings in degrees)."""
        sl, sh = Fraction(s_lo), Fraction(s_hi)
        tl, th = Fraction(theta_lo_deg), Fraction(theta_hi_deg)
        return cls(border, F.conj([F.srange(border.d, P.closed(sl, sh)), F.hrange(border.side, P.closed(tl, th))]))

    @classmethod
    def s_range(cls, border: Border, iv: P.Interval) -> "BorderSet":
        """``{(s, θ) : s in iv}`` (a portion interval set of exact rationals)."""
        return cls(border, F.srange(border.d, iv))

    @classmethod
    def heading_range(cls, border: Border, iv: P.Interval) -> "BorderSet":
        """``{(s, θ) : θ in iv}`` (degrees, a portion interval set of exact rationals)."""
        return cls(border, F.hrange(border.side, iv))

    @classmethod
    def segment(cls, border: Border, heading, s_lo, s_hi=None) -> "BorderSet":
        """The 1-D set ``{heading} x [s_lo, s_hi]`` (exact); ``s_lo`` may instead be a portion interval set."""
        iv = s_lo if isinstance(s_lo, P.Interval) else P.closed(Fraction(s_lo), Fraction(s_hi))
        return cls(border, EMPTY, {border.exact_heading(heading): F.srange(border.d, iv)})

    @classmethod
    def curve_side(cls, border: Border, curve: F.CurveRef, positive: bool = True) -> "BorderSet":
        """``{g > 0}`` (or ``{g < 0}``) for an implicit curve ``g`` on this border."""
        if curve.side is not border.side:
            raise InputError(f"{curve!r} lives on side {curve.side.value}, not {border.side.value}")
        return cls(border, F.sign(curve, positive))

    # -- inspection ---------------------------------------------------------------
    @property
    def headings(self) -> tuple[Fraction, ...]:
        """The exact headings with their own line part."""
        return tuple(h for h, _ in self.lines)

    def line(self, h) -> Node:
        """The formula that describes the line ``θ = h`` (its own, or the region's)."""
        return self._lines_map.get(self.border.exact_heading(h), self.region)

    def is_trivially_empty(self) -> bool:
        """Structurally empty (the formulas are ``Empty``): exact, no computation."""
        return self.region is EMPTY and all(f is EMPTY for _, f in self.lines)

    def is_trivially_full(self) -> bool:
        return self.region is FULL and all(f is FULL for _, f in self.lines)

    def _node_count(self, seen: set) -> int:
        n = F.node_count(self.region, seen)
        for _, f in self.lines:
            n += F.node_count(f, seen)
        return n

    def size(self) -> dict:
        """Representation size: distinct formula nodes (deep, through preimage targets),
        atoms of the top level, exact-heading lines, boxes of box-union atoms (top level)."""
        ats = F.atoms(self.region)
        for _, f in self.lines:
            ats |= F.atoms(f)
        nboxes = sum(len(a.boxes) for a in ats if isinstance(a, F.Boxes))
        return {"nodes": self._node_count(set()), "atoms": len(ats), "lines": len(self.lines), "boxes": nboxes}

    def __repr__(self):
        parts = [repr(self.region)] + [f"θ={h}°: {f!r}" for h, f in self.lines]
        return f"BorderSet({self.border.side.value}; " + "; ".join(parts) + ")"

    # -- algebra (exact) ------------------------------------------------------------
    def _check(self, other: "BorderSet"):
        if not isinstance(other, BorderSet):
            raise TypeError(f"expected a BorderSet, got {type(other).__name__}")
        if other.border != self.border:
            raise InputError(f"sets on different borders: {self.border} and {other.border}")

    def _combine(self, other: "BorderSet", fn) -> "BorderSet":
        self._check(other)
        keys = set(self._lines_map) | set(other._lines_map)
        region = fn(self.region, other.region)
        lines = {h: fn(self._lines_map.get(h, self.region), other._lines_map.get(h, other.region)) for h in keys}
        return BorderSet(self.border, region, lines)

    def union(self, other: "BorderSet") -> "BorderSet":
        return self._combine(other, lambda a, b: F.disj([a, b]))

    def intersection(self, other: "BorderSet") -> "BorderSet":
        return self._combine(other, lambda a, b: F.conj([a, b]))

    def difference(self, other: "BorderSet") -> "BorderSet":
        return self._combine(other, lambda a, b: F.conj([a, F.neg(b)]))

    def complement(self) -> "BorderSet":
        return BorderSet(self.border, F.neg(self.region), {h: F.neg(f) for h, f in self.lines})

    __or__ = union
    __and__ = intersection
    __sub__ = difference
    __invert__ = complement

    @staticmethod
    def union_all(sets: Iterable["BorderSet"]) -> "BorderSet":
        """Union of many sets on one border, built in one canonicalisation."""
        sets = list(sets)
        if not sets:
            raise InputError("union_all needs at least one set")
        border = sets[0].border
        for x in sets[1:]:
            sets[0]._check(x)
        keys = set().union(*(x._lines_map for x in sets))
        region = F.disj([x.region for x in sets])
        lines = {h: F.disj([x._lines_map.get(h, x.region) for x in sets]) for h in keys}
        return BorderSet(border, region, lines)

    # -- membership ------------------------------------------------------------------
    def _member(self, ctx: _Ctx, s, th) -> Tri:
        """Membership of the point/box ``(s, th)``: ``th`` exact (Fraction degrees) or an enclosure (radians)."""
        if isinstance(th, Fraction):
            f = self._lines_map.get(th)
            return (self.region if f is None else f).ev(ctx, s, th)
        v = self.region.ev(ctx, s, th)
        if self.lines and not ctx.ae:
            for h, f in self.lines:
                if v is Tri.UNKNOWN:
                    break
                if ctx.heading_may_be(th, h):
                    if f.ev(ctx, s, h) is not v:
                        v = Tri.UNKNOWN
        return v

    def _point(self, s, theta):
        """Validated exact ``s`` (Fraction) and heading: Fraction degrees (exact) or float radians."""
        if isinstance(s, bool) or not isinstance(s, (int, float, Fraction)):
            raise InputError(f"position must be a number, got {s!r}")
        sq = Fraction(s)
        if not 0 <= sq <= self.border.d:
            raise InputError(f"position {s} is outside [0, {self.border.d}]")
        if isinstance(theta, (int, Fraction)) and not isinstance(theta, bool):
            return sq, self.border.exact_heading(theta)
        if isinstance(theta, float):
            lo, hi = self.border.heading_range_rad
            if not (lo - 1e-12 <= theta <= hi + 1e-12):
                raise InputError(f"heading {theta} rad is outside the range of side {self.border.side.value}")
            return sq, theta
        raise InputError(f"heading must be a Fraction/int (degrees) or a float (radians), got {theta!r}")

    def _eval_point(self, ops: Ops, s: Fraction, theta) -> Tri:
        with ops.scope():
            ctx = _Ctx(ops)
            sv = ops.value(s)
            # the position is exact data: s-range atoms compare it exactly (a rational end such
            # as 1/3 is decided, though its binary enclosure is not a point)
            ctx.set_box(sv, (s, s), None, None)
            th = theta if isinstance(theta, Fraction) else ops.value(theta)
            return self._member(ctx, sv, th)

    def contains(self, s, theta, ops: Ops | None = None, escalate: int = 1, band: bool = True) -> Membership:
        """Certified three-valued membership of the configuration ``(s, theta)``.

        ``s`` in metres (exact: int, Fraction, or a float at its binary value);
        ``theta`` an exact heading (Fraction/int, **degrees**) or a float
        (**radians**), as in :meth:`CellMap.forward <vfexact.cellmaps.CellMap.forward>`.
        Exact headings are decided exactly (straight flight, ties, lines).
        An undecided answer is retried ``escalate`` times at twice the
        precision; if still undecided and ``band`` is set, a certified band
        is searched for (see :class:`Membership`).
        """
        s, theta = self._point(s, theta)
        ops = N.scalar(ops)
        cur = ops
        for k in range(escalate + 1):
            v = self._eval_point(cur, s, theta)
            if v is not Tri.UNKNOWN:
                return Membership(v, None, cur.prec)
            if k < escalate:
                cur = N.higher(cur)
        return Membership(Tri.UNKNOWN, self._band(cur, s, theta) if band else None, cur.prec)

    def _band(self, ops: Ops, s: Fraction, theta):
        d = self.border.d
        lo, hi = self.border.heading_range_rad
        for e in (40, 30, 20, 12, 6):
            w = Fraction(1, 2**e)
            ds = d * w
            seen = set()
            probes = [(s - ds, theta), (s + ds, theta)]
            if not isinstance(theta, Fraction):
                dt = math.pi * float(w)
                probes += [(s, theta - dt), (s, theta + dt), (s - ds, theta - dt), (s + ds, theta + dt),
                           (s - ds, theta + dt), (s + ds, theta - dt)]
            for ps, pt in probes:
                if not 0 <= ps <= d:
                    continue
                if not isinstance(pt, Fraction) and not lo < pt < hi:
                    continue
                seen.add(self._eval_point(ops, ps, pt))
                if Tri.YES in seen and Tri.NO in seen:
                    return (float(ds), 0.0 if isinstance(theta, Fraction) else math.pi * float(w))
        return None


# ---------------------------------------------------------------------------
# preimages
# ---------------------------------------------------------------------------

def exit_border(piece) -> Border:
    """The border a piece's exits lie on (the next cell's entry side)."""
    pref = _pieceref(piece)
    return Border(pref.key.exit.opposite, pref.cell.d)


def entry_border(piece) -> Border:
    pref = _pieceref(piece)
    return Border(pref.key.entry, pref.cell.d)
