"""Exact Boolean formulas over closed-form atoms: the 2-D regions (and line parts) of border sets.

A formula is a frozen, interned node: structurally equal formulas are the
same Python object, so ``==`` and ``hash`` are identity and cost nothing.
Formulas are kept in negation normal form and canonicalised on
construction (:func:`conj`, :func:`disj`, :func:`neg`):

* ``And``/``Or`` are flattened, their children a set (order-free,
  deduplicated); ``FULL``/``EMPTY`` are absorbed;
* range atoms (``s`` in a rational interval set, heading in a rational
  degree interval set) are merged exactly into one range atom per node and
  complemented exactly;
* preimage atoms of the same piece are merged through the identities
  ``Pre(P, A) ∪ Pre(P, B) = Pre(P, A ∪ B)``, ``Pre(P, A) ∩ Pre(P, B) =
  Pre(P, A ∩ B)``, ``Pre(P, A) ∖ Pre(P, B) = Pre(P, A ∖ B)``;
  ``Pre(P, ∅) = ∅``; preimage atoms of two different pieces of one cell and
  entry side are disjoint (and so their conjunction is empty) except for a
  left and a right piece under ``tie = "both"``, which share the tie line;
* ``x ∧ ¬x = ∅``, ``x ∨ ¬x = Full``, ``{g > 0} ∧ {g < 0} = ∅``;
* absorption: ``x ∨ (x ∧ y) = x``, ``x ∧ (x ∨ y) = x``.

Every rule is an exact set identity: canonicalisation never changes the
point set a formula denotes.

Atoms and what they denote (a configuration ``q = (s, θ)`` on the border):

``SRange(I)``        ``s ∈ I`` (``I`` a portion interval set of rationals, metres)
``HRange(J)``        ``θ ∈ J`` (``J`` a portion interval set of rationals, degrees)
``Pre(P, A)``        ``q`` continues through piece ``P`` (as :meth:`CellMap.forward
                     <vfexact.cellmaps.CellMap.forward>` decides, ties by the cell's
                     tie policy) and ``P``'s exit of ``q`` lies in the border set ``A``
``Sign(g, ±)``       ``g(q) > 0`` (``+``) or ``g(q) < 0`` (``-``) for a closed-form
                     implicit curve ``g``

Evaluation (:meth:`Node.ev`) is interval evaluation on a rigorous backend:
three-valued, never wrong.
"""

from __future__ import annotations

import itertools
import weakref
from fractions import Fraction
from typing import Any, Iterable

import portion as P

from ..arith import Tri
from ..cellmaps import CellMap, Piece, PieceKey
from ..geometry import HEADING_RANGE_DEG, Side
from ..scenario import Tie

__all__ = [
    "Node", "FULL", "EMPTY", "SRange", "HRange", "Pre", "Sign", "Not", "And", "Or",
    "CellRef", "PieceRef", "CurveRef", "conj", "disj", "neg", "srange", "hrange", "pre", "sign", "Boxes", "boxes",
    "atoms", "node_count",
]

_TABLE: "weakref.WeakValueDictionary[Any, Any]" = weakref.WeakValueDictionary()
_SERIAL = itertools.count()


def _intern(cls, key, init):
    full = (cls, key)
    obj = _TABLE.get(full)
    if obj is None:
        obj = object.__new__(cls)
        object.__setattr__(obj, "serial", next(_SERIAL))
        object.__setattr__(obj, "_neg", None)
        init(obj)
        _TABLE[full] = obj
    return obj


class _Frozen:
    __slots__ = ()

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __delattr__(self, name):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __reduce__(self):
        raise TypeError(f"{type(self).__name__} holds closed-form evaluators and cannot be pickled")


# ---------------------------------------------------------------------------
# references to cells, pieces and curves (interned by their exact data)
# ---------------------------------------------------------------------------

class CellRef(_Frozen):
    """A free cell's map, identified by its exact data ``(d, r, theta_c, tie)``."""

    __slots__ = ("d", "r", "theta_c", "tie", "cell", "serial", "_neg", "_pieces", "__weakref__")

    def __new__(cls, cell: CellMap):
        key = (cell.d, cell.r, cell.theta_c, cell.tie)

        def init(o):
            for k, v in zip(("d", "r", "theta_c", "tie"), key):
                object.__setattr__(o, k, v)
            object.__setattr__(o, "cell", cell)
            object.__setattr__(o, "_pieces", {})

        return _intern(cls, key, init)

    def piece(self, key: PieceKey) -> Piece:
        if key not in self._pieces:
            for p in self.cell.pieces(key.entry):
                self._pieces.setdefault(p.key, p)
        return self._pieces[key]

    def __repr__(self):
        return f"cell(d={self.d}, r={self.r}, θc={self.theta_c}, tie={self.tie.value})"


class PieceRef(_Frozen):
    """A piece of a cell map, identified by its cell's exact data and its :class:`PieceKey`."""

    __slots__ = ("cell", "key", "piece", "serial", "_neg", "_empty", "__weakref__")

    def __new__(cls, piece: Piece):
        cref = CellRef(piece.cell)

        def init(o):
            object.__setattr__(o, "cell", cref)
            object.__setattr__(o, "key", piece.key)
            object.__setattr__(o, "piece", cref.piece(piece.key))
            object.__setattr__(o, "_empty", None)

        return _intern(cls, (cref, piece.key), init)

    @property
    def entry(self) -> Side:
        return self.key.entry

    @property
    def exit_border_side(self) -> Side:
        return self.key.exit.opposite

    def disjoint_from(self, other: "PieceRef") -> bool:
        """Exact: the continuation domains of two pieces of one cell and entry side never meet,
        except a left and a right piece under ``tie = "both"`` (the tie line)."""
        if other.cell is not self.cell or other.key.entry is not self.key.entry or other.key == self.key:
            return False
        turns = {self.key.turn, other.key.turn}
        return not (turns == {"L", "R"} and self.cell.tie is Tie.BOTH)

    def __repr__(self):
        return f"{self.key}@{self.cell!r}"


class CurveRef(_Frozen):
    """An implicit closed-form curve ``g(ops, s, theta) = 0`` on one directed border side.

    ``key`` identifies the curve (two refs with equal keys are the same curve);
    ``side`` is the border side whose ``(s, θ)`` plane it lives in.
    """

    __slots__ = ("key", "side", "implicit", "name", "curve", "serial", "_neg", "__weakref__")

    def __new__(cls, key, side: Side, implicit, name: str = "", curve=None):
        def init(o):
            object.__setattr__(o, "key", key)
            object.__setattr__(o, "side", side)
            object.__setattr__(o, "implicit", implicit)
            object.__setattr__(o, "name", name or str(key))
            object.__setattr__(o, "curve", curve)

        return _intern(cls, (key, side), init)

    def __repr__(self):
        return f"curve({self.name})"


# ---------------------------------------------------------------------------
# nodes
# ---------------------------------------------------------------------------

class Node(_Frozen):
    """Base class of formula nodes (interned; compare with ``is`` / ``==``)."""

    __slots__ = ()
    is_atom = True
    cost = 0

    def ev(self, ctx, s, th) -> Tri:  # pragma: no cover - interface
        raise NotImplementedError

    def __lt__(self, other):  # deterministic order inside one process
        return self.serial < other.serial


class _Const(Node):
    __slots__ = ("value", "serial", "_neg", "__weakref__")

    def ev(self, ctx, s, th):
        return self.value

    def __repr__(self):
        return "Full" if self.value is Tri.YES else "Empty"


FULL = _intern(_Const, True, lambda o: object.__setattr__(o, "value", Tri.YES))
EMPTY = _intern(_Const, False, lambda o: object.__setattr__(o, "value", Tri.NO))
_KEEP = (FULL, EMPTY)  # strong references: the constants are never collected


def _ivkey(iv: P.Interval):
    return tuple((a.left is P.CLOSED, a.lower, a.upper, a.right is P.CLOSED) for a in iv if not a.empty)


class SRange(Node):
    """``s ∈ I``: a rational interval set of border positions (metres) within ``[0, d]``."""

    __slots__ = ("d", "iv", "serial", "_neg", "__weakref__")

    @property
    def universe(self):
        return P.closed(Fraction(0), self.d)

    def ev(self, ctx, s, th):
        qb = ctx.sbounds(s)
        if qb is None:
            return Tri.UNKNOWN
        return _range_test(self.iv, qb, ctx.ae)

    def __repr__(self):
        return f"s∈{self.iv}"


def _range_test(iv: P.Interval, qb, ae: bool) -> Tri:
    """Whether the values in the enclosure ``[a, b]`` lie in ``iv``.  In "almost everywhere" mode
    a proper enclosure is tested by its interior: its ends are attained only on a set of measure
    zero of the configurations it encloses (the maps are analytic and non-constant)."""
    a, b = qb
    box = P.open(a, b) if ae and a < b else P.closed(a, b)
    if iv.contains(box):
        return Tri.YES
    if not iv.overlaps(box):
        return Tri.NO
    return Tri.UNKNOWN


class HRange(Node):
    """``θ ∈ J``: a rational interval set of headings (degrees) within the side's open range."""

    __slots__ = ("side", "iv", "serial", "_neg", "__weakref__")

    @property
    def universe(self):
        lo, hi = HEADING_RANGE_DEG[self.side]
        return P.open(Fraction(lo), Fraction(hi))

    def ev(self, ctx, s, th):
        if isinstance(th, Fraction):
            return Tri.YES if th in self.iv else Tri.NO
        qb = ctx.degbounds(th)
        if qb is None:
            return Tri.UNKNOWN
        return _range_test(self.iv, qb, ctx.ae)

    def __repr__(self):
        return f"θ°∈{self.iv}"


class Boxes(Node):
    """A finite union of closed rational boxes ``[s0, s1] x [h0, h1]`` (metres, degrees).

    The result of :func:`vfexact.sets.approximate` (outer and inner approximations of a region by
    certified boxes).  Evaluation is conservative: YES when the query lies in one box.
    """

    __slots__ = ("side", "d", "boxes", "_arr", "serial", "_neg", "__weakref__")
    cost = 1

    def ev(self, ctx, s, th):
        qb = ctx.sbounds(s)
        if qb is None:
            return Tri.UNKNOWN
        if isinstance(th, Fraction):
            tb = (th, th)
        else:
            tb = ctx.degbounds(th)
            if tb is None:
                return Tri.UNKNOWN
        a, b = qb
        c, e = tb
        hit = False
        for s0, s1, h0, h1 in self.boxes:
            if b < s0 or a > s1 or e < h0 or c > h1:
                continue
            if s0 <= a and b <= s1 and h0 <= c and e <= h1:
                return Tri.YES
            hit = True
        return Tri.UNKNOWN if hit else Tri.NO

    def __repr__(self):
        return f"boxes[{len(self.boxes)}]"


def boxes(side: Side, d: Fraction, items) -> Node:
    """The union of closed boxes ``(s0, s1, h0, h1)`` (exact rationals; degrees) on one side."""
    items = tuple(sorted({tuple(Fraction(x) for x in b) for b in items}))
    if not items:
        return EMPTY

    def init(o):
        object.__setattr__(o, "side", side)
        object.__setattr__(o, "d", Fraction(d))
        object.__setattr__(o, "boxes", items)
        object.__setattr__(o, "_arr", None)

    return _intern(Boxes, (side, Fraction(d), items), init)


class Sign(Node):
    """``g > 0`` (positive) or ``g < 0`` (negative) for a closed-form implicit curve ``g``."""

    __slots__ = ("curve", "positive", "serial", "_neg", "__weakref__")
    cost = 1

    def ev(self, ctx, s, th):
        ops = ctx.ops
        thv = ops.radians(th) if isinstance(th, Fraction) else th
        g = self.curve.implicit(ops, s, thv)
        return ops.gt0(g) if self.positive else ops.gt0(-g)

    def __repr__(self):
        return f"{self.curve.name}{'>' if self.positive else '<'}0"


class Pre(Node):
    """``{q : q continues through piece P and P(q) ∈ A}`` (``A`` a border set on P's exit border)."""

    __slots__ = ("piece", "target", "cost", "serial", "_neg", "__weakref__")

    def ev(self, ctx, s, th):
        return ctx.eval_pre(self, s, th)

    def __repr__(self):
        return f"Pre[{self.piece.key}]({self.target!r})"


class Not(Node):
    """Complement of a ``Pre``, ``Sign`` or ``Boxes`` atom."""

    __slots__ = ("child", "cost", "serial", "_neg", "__weakref__")

    def ev(self, ctx, s, th):
        return ~self.child.ev(ctx, s, th)

    def __repr__(self):
        return f"¬{self.child!r}"


class _NAry(Node):
    __slots__ = ("children", "order", "cost", "serial", "_neg", "__weakref__")
    is_atom = False


class And(_NAry):
    __slots__ = ()

    def ev(self, ctx, s, th):
        out = Tri.YES
        for c in self.order:
            v = c.ev(ctx, s, th)
            if v is Tri.NO:
                return Tri.NO
            if v is Tri.UNKNOWN:
                out = Tri.UNKNOWN
        return out

    def __repr__(self):
        return "(" + " ∧ ".join(map(repr, self.order)) + ")"


class Or(_NAry):
    __slots__ = ()

    def ev(self, ctx, s, th):
        out = Tri.NO
        for c in self.order:
            v = c.ev(ctx, s, th)
            if v is Tri.YES:
                return Tri.YES
            if v is Tri.UNKNOWN:
                out = Tri.UNKNOWN
        return out

    def __repr__(self):
        return "(" + " ∨ ".join(map(repr, self.order)) + ")"


# ---------------------------------------------------------------------------
# constructors (canonical)
# ---------------------------------------------------------------------------

def srange(d: Fraction, iv: P.Interval) -> Node:
    """``s ∈ iv ∩ [0, d]`` (exact rationals)."""
    d = Fraction(d)
    iv = _rational_iv(iv) & P.closed(Fraction(0), d)
    if iv.empty:
        return EMPTY
    if iv == P.closed(Fraction(0), d):
        return FULL

    def init(o):
        object.__setattr__(o, "d", d)
        object.__setattr__(o, "iv", iv)

    return _intern(SRange, (d, _ivkey(iv)), init)


def hrange(side: Side, iv: P.Interval) -> Node:
    """``θ ∈ iv`` (degrees, exact rationals) within the side's open heading range."""
    lo, hi = HEADING_RANGE_DEG[side]
    uni = P.open(Fraction(lo), Fraction(hi))
    iv = _rational_iv(iv) & uni
    if iv.empty:
        return EMPTY
    if iv == uni:
        return FULL

    def init(o):
        object.__setattr__(o, "side", side)
        object.__setattr__(o, "iv", iv)

    return _intern(HRange, (side, _ivkey(iv)), init)


def _rational_iv(iv: P.Interval) -> P.Interval:
    out = P.empty()
    for a in iv:
        if a.empty:
            continue
        lo = a.lower if a.lower in (P.inf, -P.inf) else Fraction(a.lower)
        hi = a.upper if a.upper in (P.inf, -P.inf) else Fraction(a.upper)
        out |= P.Interval.from_atomic(a.left, lo, hi, a.right)
    return out


def sign(curve: CurveRef, positive: bool = True) -> Node:
    def init(o):
        object.__setattr__(o, "curve", curve)
        object.__setattr__(o, "positive", bool(positive))

    return _intern(Sign, (curve, bool(positive)), init)


def pre(piece: PieceRef, target) -> Node:
    """The preimage atom; ``Empty`` when the target set is (structurally) empty or the
    piece's domain is certified empty."""
    if target.is_trivially_empty() or piece._empty is True:
        return EMPTY

    def init(o):
        object.__setattr__(o, "piece", piece)
        object.__setattr__(o, "target", target)
        object.__setattr__(o, "cost", 2 + target.cost)

    return _intern(Pre, (piece, target), init)


def _not(atom: Node) -> Node:
    def init(o):
        object.__setattr__(o, "child", atom)
        object.__setattr__(o, "cost", atom.cost)

    return _intern(Not, (atom,), init)


def neg(x: Node) -> Node:
    """The complement (exact; negation normal form)."""
    if x._neg is not None:
        return x._neg
    if x is FULL:
        out = EMPTY
    elif x is EMPTY:
        out = FULL
    elif isinstance(x, SRange):
        out = srange(x.d, x.universe - x.iv)
    elif isinstance(x, HRange):
        out = hrange(x.side, x.universe - x.iv)
    elif isinstance(x, (Pre, Sign, Boxes)):
        out = _not(x)
    elif isinstance(x, Not):
        out = x.child
    elif isinstance(x, And):
        out = disj([neg(c) for c in x.children])
    elif isinstance(x, Or):
        out = conj([neg(c) for c in x.children])
    else:  # pragma: no cover
        raise TypeError(x)
    object.__setattr__(x, "_neg", out)
    if out._neg is None:
        object.__setattr__(out, "_neg", x)
    return out


def _nary(cls, items: set) -> Node:
    if not items:
        return FULL if cls is And else EMPTY
    if len(items) == 1:
        return next(iter(items))
    key = frozenset(items)

    def init(o):
        object.__setattr__(o, "children", key)
        order = tuple(sorted(key, key=lambda c: (c.cost, c.serial)))
        object.__setattr__(o, "order", order)
        object.__setattr__(o, "cost", sum(c.cost for c in order))

    return _intern(cls, key, init)


def conj(children: Iterable[Node]) -> Node:
    """Canonical intersection."""
    return _combine(And, children)


def disj(children: Iterable[Node]) -> Node:
    """Canonical union."""
    return _combine(Or, children)


def _combine(cls, children) -> Node:
    is_and = cls is And
    unit, zero = (FULL, EMPTY) if is_and else (EMPTY, FULL)
    items: set = set()
    stack = list(children)
    while stack:
        c = stack.pop()
        if c is unit:
            continue
        if c is zero:
            return zero
        if type(c) is cls:
            stack.extend(c.children)
        else:
            items.add(c)
    if len(items) <= 1:
        return _nary(cls, items)

    # exact range merges
    for rcls, make, key in ((SRange, srange, "d"), (HRange, hrange, "side")):
        rs = [c for c in items if type(c) is rcls]
        if len(rs) > 1:
            iv = rs[0].iv
            for r_ in rs[1:]:
                iv = (iv & r_.iv) if is_and else (iv | r_.iv)
            merged = make(getattr(rs[0], key), iv)
            items.difference_update(rs)
            if merged is zero:
                return zero
            if merged is not unit:
                items.add(merged)

    # preimage atoms of one piece
    groups: dict = {}
    for c in items:
        if type(c) is Pre:
            groups.setdefault(c.piece, ([], []))[0].append(c)
        elif type(c) is Not and type(c.child) is Pre:
            groups.setdefault(c.child.piece, ([], []))[1].append(c)
    for piece, (pos, negs) in groups.items():
        if len(pos) + len(negs) < 2:
            continue
        A = [c.target for c in pos]
        B = [c.child.target for c in negs]
        if is_and:
            if pos:
                T = A[0]
                for x in A[1:]:
                    T = T.intersection(x)
                for x in B:
                    T = T.difference(x)
                merged = pre(piece, T)
            else:
                T = B[0]
                for x in B[1:]:
                    T = T.union(x)
                merged = neg(pre(piece, T))
        else:
            if negs:
                T = B[0]
                for x in B[1:]:
                    T = T.intersection(x)
                for x in A:
                    T = T.difference(x)
                merged = neg(pre(piece, T))
            else:
                T = A[0]
                for x in A[1:]:
                    T = T.union(x)
                merged = pre(piece, T)
        items.difference_update(pos)
        items.difference_update(negs)
        if merged is zero:
            return zero
        if merged is not unit:
            items.add(merged)

    # rectangles with a common rest: (R1 ∧ rest) ∨ (R2 ∧ rest) = (R1 ∪ R2) ∧ rest, for ranges
    # R1, R2 of one kind (dually in an And): the union of boxes that share a side merges
    other = Or if is_and else And
    for rcls in (SRange, HRange):
        groups2: dict = {}
        for c in items:
            if type(c) is other:
                rs = [x for x in c.children if type(x) is rcls]
                if len(rs) == 1:
                    groups2.setdefault(c.children - {rs[0]}, []).append((c, rs[0]))
        for rest, members in groups2.items():
            if len(members) < 2:
                continue
            iv = members[0][1].iv
            for _, r_ in members[1:]:
                iv = (iv & r_.iv) if is_and else (iv | r_.iv)
            r0 = members[0][1]
            merged_range = srange(r0.d, iv) if rcls is SRange else hrange(r0.side, iv)
            items.difference_update(c for c, _ in members)
            merged = (disj if is_and else conj)(list(rest) + [merged_range])
            if merged is zero:
                return zero
            if merged is unit:
                continue
            return _combine(cls, list(items) + [merged])

    # disjoint pieces of one cell: Pre(P) ∧ Pre(Q) = ∅ (dually ¬Pre(P) ∨ ¬Pre(Q) = Full)
    lits = [c.piece for c in items if type(c) is Pre] if is_and else \
        [c.child.piece for c in items if type(c) is Not and type(c.child) is Pre]
    if len(lits) > 1:
        for a, b in itertools.combinations(lits, 2):
            if a.disjoint_from(b):
                return zero

    # complementary pairs
    if is_and:
        signs = {}
        for c in items:
            if type(c) is Sign:
                if signs.get(c.curve) is (not c.positive):
                    return zero
                signs[c.curve] = c.positive
    for c in list(items):
        if not isinstance(c, (SRange, HRange)) and neg(c) in items:
            return zero

    # absorption and unit propagation, under the assumption that the other items hold (And)
    # or fail (Or): in an And, a child x of an Or-child that is implied true makes the Or-child
    # redundant (x ∧ (x ∨ y) = x), one implied false is dropped (x ∧ (¬x ∨ y) = x ∧ y); dually
    # in an Or.  "Implied" by an item (x or ¬x among the items), by the node's range atoms, or
    # (one level down) by the children of x.
    other = Or if is_and else And
    ctx_iv = {}
    for c in items:
        if type(c) in (SRange, HRange):
            ctx_iv[type(c)] = c.iv if is_and else c.universe - c.iv

    def truth(x, depth=0):
        if x in items:
            return is_and
        if neg(x) in items:
            return not is_and
        tx = type(x)
        if tx in ctx_iv:
            iv = ctx_iv[tx]
            return True if x.iv.contains(iv) else (False if not x.iv.overlaps(iv) else None)
        if depth < 1 and (tx is And or tx is Or):
            vals = [truth(y, depth + 1) for y in x.children]
            if tx is Or:
                return True if True in vals else (False if all(v is False for v in vals) else None)
            return False if False in vals else (True if all(v is True for v in vals) else None)
        return None

    changed = False
    subs = [c for c in items if type(c) is other]
    # subsumption: (a ∧ b) ∨ (a ∧ b ∧ c) = a ∧ b ; (a ∨ b) ∧ (a ∨ b ∨ c) = a ∨ b
    if len(subs) > 1:
        subs.sort(key=lambda c: (len(c.children), c.serial))
        kept: list = []
        for c in subs:
            if any(_covers(k, c, is_and) for k in kept):
                items.discard(c)
                changed = True
            else:
                kept.append(c)
        subs = kept
    for c in subs:
        keep = []
        dominated = False
        for x in c.children:
            tv = truth(x)
            if tv is None:
                keep.append(x)
            elif tv is is_and:  # decides c: true in an And's Or-child, false in an Or's And-child
                dominated = True
                break
            # otherwise x drops out of c
        if dominated:
            items.discard(c)
            changed = True
        elif len(keep) < len(c.children):
            items.discard(c)
            items.add((disj if is_and else conj)(keep))
            changed = True
    if changed:
        return _combine(cls, items)
    return _nary(cls, items)


def _covers(k: Node, c: Node, is_and: bool) -> bool:
    """Inside an Or (``is_and`` False): the And-node ``c`` is a subset of the And-node ``k``
    (every child of ``k`` is a child of ``c`` or contains a range child of ``c``).  Inside an
    And: the Or-node ``c`` contains the Or-node ``k`` (every child of ``k`` is a child of ``c``
    or is contained in a range child of ``c``).  Either way ``c`` is redundant."""
    ranges = {type(x): x for x in c.children if type(x) in (SRange, HRange)}
    for x in k.children:
        if x in c.children:
            continue
        r = ranges.get(type(x))
        if r is None:
            return False
        if is_and:
            if not r.iv.contains(x.iv):
                return False
        elif not x.iv.contains(r.iv):
            return False
    return True


# ---------------------------------------------------------------------------
# inspection
# ---------------------------------------------------------------------------

def atoms(x: Node) -> set:
    """The atoms of a formula (not descending into preimage targets); ``Not`` unwrapped."""
    out = set()
    stack = [x]
    while stack:
        c = stack.pop()
        if isinstance(c, _NAry):
            stack.extend(c.children)
        elif isinstance(c, Not):
            out.add(c.child)
        elif c not in _KEEP:
            out.add(c)
    return out


def node_count(x: Node, seen: set | None = None, deep: bool = True) -> int:
    """Number of distinct formula nodes, descending into preimage targets when ``deep``."""
    seen = set() if seen is None else seen
    stack = [x]
    n = 0
    while stack:
        c = stack.pop()
        if c in seen:
            continue
        seen.add(c)
        n += 1
        if isinstance(c, _NAry):
            stack.extend(c.children)
        elif isinstance(c, Not):
            stack.append(c.child)
        elif isinstance(c, Pre) and deep:
            n += c.target._node_count(seen)
    return n
