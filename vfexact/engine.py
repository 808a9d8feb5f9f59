"""Certified one-cell steps for many configurations at once.

The exact verifier asks, for whole batches of boxes of border
configurations (and for single configurations given as point intervals),
*which* cell-map pieces they can be in and *where* those pieces send them.
This module answers with the generated closed-form kernels evaluated on the
vectorised, outward-rounded interval backend
(:mod:`vfexact.arith.vecint`), batched across cells: the command of each
row's cell is an argument of the kernels, so one kernel call serves every
row that enters its cell through the same side with the same turn.

For every input row the result lists its **candidates**: one per
(turn, path type, exit side) that the enclosures do not exclude, with the
exit position ``s'`` (an enclosure, in the next cell's border coordinate),
the exit heading (an enclosure in radians for turn-only exits, the exact
command otherwise) and whether the candidate is *certain* (its selecting
conditions are all certainly true on the whole row box).  The candidates of
a row cover every configuration of the row: a configuration's true
continuation is one of them and its exit lies in that candidate's
enclosures.  That is the only property the verifier relies on.

Exact headings (``Fraction`` degrees) select their turn exactly, as
:meth:`vfexact.cellmaps.CellMap.forward` does: an error of exactly 0 flies
straight, exactly 180 degrees is a tie and follows the scenario's tie rule.
A box of numeric headings that may contain the command or the tie heading
also gets the straight candidate and both turns, so that the exact
configurations inside it are covered too.

The kernels are evaluated through a memo (:class:`_SharedOps`): each
distinct operation of a case once, and where it involves only the entry box
(or only the cell's command) once per distinct box (or cell) of the batch.
The floats are those of a plain evaluation on every row, bit for bit: the
same operations on the same operands, computed fewer times.

Interior starts (a configuration strictly inside a cell) are handled by
:func:`interior_candidates`: the turn circle's first crossing with each of
the four side lines, in closed form on the same backend.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ._generated import kernels as _k
from .arith.vecint import IA, VECINT, TriArray
from .cellmaps import ROTATION, from_canonical_deg, to_canonical_deg, first_events
from .geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from .scenario import Scenario, Tie
from .turnrule import LEFT, RIGHT, is_tie, turn_sigmas

__all__ = ["SIDES", "SIDE_INDEX", "CellTable", "Candidates", "CAND_FIELDS", "border_candidates", "interior_candidates",
           "deg_enclosure"]

SIDES = (Side.W, Side.S, Side.E, Side.N)
SIDE_INDEX = {s: k for k, s in enumerate(SIDES)}
#: turn codes of a candidate
TURN_L, TURN_R, TURN_S = 0, 1, 2
#: kinds of a candidate
KIND_C, KIND_CS, KIND_S = 0, 1, 2
#: the command's direction on an entry side (CellTable.chord_rule)
CHORD_OUT, CHORD_NONE, CHORD_AT_LO, CHORD_AT_HI = 0, 1, 2, 3


_RAD_CACHE: dict[Fraction, tuple[float, float]] = {}


def deg_enclosure(ops, values):
    """Enclosure (radians) of an array of exact headings in degrees."""
    lo = np.empty(len(values))
    hi = np.empty(len(values))
    for n, q in enumerate(values):
        hit = _RAD_CACHE.get(q)
        if hit is None:
            a, b = ops.bounds(ops.radians(Fraction(q)))
            hit = _RAD_CACHE[q] = (float(np.min(a)), float(np.max(b)))
        lo[n], hi[n] = hit
    return ops.interval(lo, hi)


class CellTable:
    """Per-scenario arrays of the free cells' commands, as the kernels need them.

    Free cells are numbered ``k = 0 .. n-1`` in ``scenario.free_cells()``
    order; ``index[(i, j)]`` gives ``k``.
    """

    def __init__(self, scenario: Scenario, ops=VECINT):
        self.scenario = scenario
        self.ops = ops
        self.cells = list(scenario.free_cells())
        self.index = {c: k for k, c in enumerate(self.cells)}
        self.theta_c = [Fraction(scenario.heading(i, j)) % 360 for (i, j) in self.cells]
        self.tie = Tie(scenario.tie)
        self._turn_cache: dict = {}
        n = len(self.cells)
        self.d_exact = Fraction(scenario.d)
        self.r_exact = Fraction(scenario.r)
        self.d = ops.value(self.d_exact)
        self.r = ops.value(self.r_exact)
        self.d_float = float(self.d_exact)
        # canonical command (degrees) and the representative passed to each case's kernels
        self.tcc_l: dict[Side, object] = {}
        self.tc_rep: dict[tuple[Side, str], object] = {}
        self.tcc_exact: dict[tuple[Side, str], list[Fraction]] = {}
        for side in SIDES:
            for turn in ("L", "R"):
                tcc = [to_canonical_deg(side, turn, q) % 360 for q in self.theta_c]
                self.tcc_exact[side, turn] = tcc
                self.tc_rep[side, turn] = deg_enclosure(ops, [from_canonical_deg(side, turn, t) for t in tcc])
            self.tcc_l[side] = deg_enclosure(ops, self.tcc_exact[side, "L"])
        self.tc_ray = deg_enclosure(ops, self.theta_c)
        # exact signs of sin / cos of the command: which sides a straight flight can leave through
        ok = np.zeros((n, 4), dtype=bool)
        for k, q in enumerate(self.theta_c):
            sin_sign = 0 if q in (0, 180) else (1 if q < 180 else -1)
            cos_sign = 0 if q in (90, 270) else (1 if (q < 90 or q > 270) else -1)
            ok[k, SIDE_INDEX[Side.N]] = sin_sign > 0
            ok[k, SIDE_INDEX[Side.S]] = sin_sign < 0
            ok[k, SIDE_INDEX[Side.E]] = cos_sign > 0
            ok[k, SIDE_INDEX[Side.W]] = cos_sign < 0
        self.ray_ok = ok
        # the exact signs of the command's (cos, sin) per cell: a straight flight moves that way
        self.ray_sign = np.array([[0 if q in (90, 270) else (1 if (q < 90 or q > 270) else -1),
                                   0 if q in (0, 180) else (1 if q < 180 else -1)] for q in self.theta_c],
                                 dtype=np.int64).reshape(-1, 2)
        # the command and the tie heading on each entry side (degrees, exact) and their enclosures
        self.cmd_on_side: dict[Side, list[Fraction]] = {}
        self.tie_on_side: dict[Side, list[Fraction]] = {}
        self.cmd_rad: dict[Side, object] = {}
        self.tie_rad: dict[Side, object] = {}
        for side in SIDES:
            c = [normalise_on_side(side, q) for q in self.theta_c]
            t = [normalise_on_side(side, q + 180) for q in self.theta_c]
            self.cmd_on_side[side], self.tie_on_side[side] = c, t
            self.cmd_rad[side] = deg_enclosure(ops, c)
            self.tie_rad[side] = deg_enclosure(ops, t)

        # per entry side: whether a turn can leave through the side it entered by before it completes
        # (a chord), by the command's direction on that side (see _turn): CHORD_OUT the command points
        # out through it; CHORD_NONE strictly in; CHORD_AT_LO / CHORD_AT_HI along it, at the low or
        # the high end of the side's heading range
        # ``side_rad``: the upper bound of the range's low end and the lower bound of its high end, in
        # radians (a heading box beyond them certainly excludes that end)
        self.chord_rule: dict[Side, np.ndarray] = {}
        self.side_rad: dict[Side, tuple[float, float]] = {}
        for side in SIDES:
            lo, hi = HEADING_RANGE_DEG[side]
            self.chord_rule[side] = np.array([CHORD_NONE if lo < c < hi else CHORD_AT_LO if c == lo
                                              else CHORD_AT_HI if c == hi else CHORD_OUT
                                              for c in self.cmd_on_side[side]], dtype=np.int64)
            (_, lo_b), (hi_a, _) = (ops.bounds(deg_enclosure(ops, [Fraction(v)])) for v in (lo, hi))
            self.side_rad[side] = (float(np.max(lo_b)), float(np.min(hi_a)))

    def turns_exact(self, k: int, heading: Fraction) -> tuple[int, ...]:
        """Turn codes for an exact heading (degrees) in cell ``k``: straight, one turn, or both at a tie."""
        key = (k, heading)
        hit = self._turn_cache.get(key)
        if hit is None:
            hit = self._turn_cache[key] = self._turns_exact(k, heading)
        return hit

    def _turns_exact(self, k: int, heading: Fraction) -> tuple[int, ...]:
        return tuple({LEFT: TURN_L, RIGHT: TURN_R}.get(s, TURN_S) for s in turn_sigmas(self.theta_c[k], heading, self.tie))


@dataclass
class Candidates:
    """Struct of arrays, one entry per candidate continuation (see module docstring).

    ``row`` indexes the input rows; ``turn`` is ``TURN_L``/``TURN_R``/``TURN_S``;
    ``kind`` ``KIND_C``/``KIND_CS``/``KIND_S``; ``exit`` the index in
    :data:`SIDES` of the side the path leaves through; ``certain`` whether the
    row box certainly follows this candidate; ``s_lo``/``s_hi`` the exit
    position enclosure; ``h_lo``/``h_hi`` the exit heading enclosure in radians
    (next cell's convention) for turn-only exits, NaN where the exit heading is
    the exact command of the row's cell.
    """

    row: np.ndarray
    turn: np.ndarray
    kind: np.ndarray
    exit: np.ndarray
    certain: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    h_lo: np.ndarray
    h_hi: np.ndarray

    @staticmethod
    def empty() -> "Candidates":
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.int64)
        return Candidates(zi, zi.astype(np.int8), zi.astype(np.int8), zi.astype(np.int8), z.astype(bool), z, z, z, z)

    @staticmethod
    def concat(parts: list["Candidates"]) -> "Candidates":
        parts = [p for p in parts if len(p.row)]
        if not parts:
            return Candidates.empty()
        return Candidates(*(np.concatenate([getattr(p, f) for p in parts]) for f in CAND_FIELDS))

    def __len__(self) -> int:
        return len(self.row)


CAND_FIELDS = ("row", "turn", "kind", "exit", "certain", "s_lo", "s_hi", "h_lo", "h_hi")


def _make(rows, turn, kind, exit_idx, certain, s, h=None) -> Candidates:
    ops = VECINT
    n = len(rows)
    s_lo, s_hi = ops.bounds(s)
    s_lo = np.broadcast_to(np.asarray(s_lo, dtype=float), (n,)).copy()
    s_hi = np.broadcast_to(np.asarray(s_hi, dtype=float), (n,)).copy()
    if h is None:
        h_lo = np.full(n, np.nan)
        h_hi = np.full(n, np.nan)
    else:
        a, b = ops.bounds(h)
        h_lo = np.broadcast_to(np.asarray(a, dtype=float), (n,)).copy()
        h_hi = np.broadcast_to(np.asarray(b, dtype=float), (n,)).copy()
    bad = ~(np.isfinite(s_lo) & np.isfinite(s_hi))
    s_lo[bad], s_hi[bad] = -np.inf, np.inf
    if h is not None:
        badh = ~(np.isfinite(h_lo) & np.isfinite(h_hi))
        h_lo[badh], h_hi[badh] = -np.inf, np.inf
    return Candidates(
        np.asarray(rows, dtype=np.int64),
        np.full(n, turn, dtype=np.int8),
        np.full(n, kind, dtype=np.int8),
        np.full(n, exit_idx, dtype=np.int8),
        np.broadcast_to(np.asarray(certain, dtype=bool), (n,)).copy(),
        s_lo,
        s_hi,
        h_lo,
        h_hi,
    )


def _tri(mask) -> TriArray:
    mask = np.asarray(mask, dtype=bool)
    return TriArray(mask, ~mask)


def _take(x, idx):
    """Rows ``idx`` of a per-row value; 0-d values (the cell size, the radius) are shared by all rows."""
    if np.ndim(VECINT.bounds(x)[0]) == 0:
        return x
    return x[idx]


# -- batched versions of CellMap's decisions -----------------------------------------


def turn_headings(T: CellTable, side: Side, k, turn: int, h_lo, h_hi):
    """The headings of boxes ``[h_lo, h_hi]`` (radians, ``side``'s representation) that turn ``turn``
    (``TURN_L`` or ``TURN_R``, or an array of them) in cells ``k``: ``(lo, hi, ok)``, the box cut to the closure of the
    turn's domain (left: a heading error in ``(0, pi)``, right: in ``(-pi, 0)``; the tie at ``pi`` is
    in both closures), rounded outward; ``ok`` is False where nothing is left.  A turn's candidates
    then come from the configurations that can take it, not from the whole box."""
    ops = T.ops
    h_lo, h_hi = np.asarray(h_lo, dtype=float), np.asarray(h_hi, dtype=float)
    n = len(h_lo)
    c_lo, c_hi = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in ops.bounds(_take(T.cmd_rad[side], k)))
    pi_lo, pi_hi = (float(v) for v in ops.bounds(ops.pi))
    down, up = (lambda v: np.nextafter(v, -np.inf)), (lambda v: np.nextafter(v, np.inf))
    left = np.broadcast_to(np.asarray(turn) == TURN_L, (n,))
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    for w in (-1, 0, 1):  # the domain repeats every whole turn; these copies cover the side's range
        turns_lo = 2 * w * (pi_lo if w > 0 else pi_hi)  # 2 pi w rounded down (exact: a power of 2 times)
        turns_hi = 2 * w * (pi_hi if w > 0 else pi_lo)  # and up
        # left: (c - pi, c); right: (c, c + pi)
        a = np.where(left, down(down(c_lo - pi_hi) + turns_lo), down(c_lo + turns_lo))
        b = np.where(left, up(c_hi + turns_hi), up(up(c_hi + pi_hi) + turns_hi))
        p_lo, p_hi = np.maximum(h_lo, a), np.minimum(h_hi, b)
        hit = p_lo <= p_hi
        lo = np.where(hit, np.minimum(lo, p_lo), lo)
        hi = np.where(hit, np.maximum(hi, p_hi), hi)
    return lo, hi, lo <= hi


def _turn_conditions(T: CellTable, side: Side, k, th):
    ops = T.ops
    phi = th - ops.rational(ROTATION[side], 2) * ops.pi
    tcc = _take(T.tcc_l[side], k)
    pi = ops.pi
    left = ops.lt(tcc - pi, phi) & ops.lt(phi, tcc)
    right = (ops.lt(tcc, phi) & ops.lt(phi, tcc + pi)) | ops.lt(phi, tcc - pi)
    return left, right


def _swapped(fn):
    def call(a, b):
        return fn(b, a)

    return call


_ADD, _SUB, _MUL, _DIV, _POW = operator.add, operator.sub, operator.mul, operator.truediv, operator.pow
_RADD, _RSUB, _RMUL, _RDIV = _swapped(_ADD), _swapped(_SUB), _swapped(_MUL), _swapped(_DIV)

#: what a :class:`_Node`'s value is indexed by
_SCALAR, _KEY, _CELL, _ROW = 0, 1, 2, 3


def _node_op(name: str, fn):
    """A binary operator of :class:`_Node`, evaluated through its proxy's memo under ``name``."""

    def op(self, o):
        return self.sh.apply(name, fn, (self, o))

    return op


class _Node:
    """A value computed through :class:`_SharedOps`; its operators go through the same memo.

    ``dom`` says what the value is indexed by: ``_SCALAR`` a 0-d value shared
    by all rows, ``_KEY`` the distinct ``(s, th)`` boxes of the batch,
    ``_CELL`` the distinct cells, ``_ROW`` the current rows.
    """

    __slots__ = ("v", "sh", "dom")

    def __init__(self, v, sh, dom):
        self.v = v
        self.sh = sh
        self.dom = dom

    __add__ = _node_op("add", _ADD)
    __radd__ = _node_op("radd", _RADD)
    __sub__ = _node_op("sub", _SUB)
    __rsub__ = _node_op("rsub", _RSUB)
    __mul__ = _node_op("mul", _MUL)
    __rmul__ = _node_op("rmul", _RMUL)
    __truediv__ = _node_op("div", _DIV)
    __rtruediv__ = _node_op("rdiv", _RDIV)
    __pow__ = _node_op("pow", _POW)

    def __neg__(self):
        return self.sh.apply("neg", operator.neg, (self,))


class _Truth:
    """A truth value computed through :class:`_SharedOps` on a domain other than the rows.

    Kleene ``&``, ``|``, ``~`` as :class:`~vfexact.arith.vecint.TriArray`'s;
    combined with a value of another domain (or a TriArray, which is on the
    rows), both are gathered to the rows first and the result is a TriArray.
    Combining on the small domain first gathers once what would otherwise be
    gathered for every condition.
    """

    __slots__ = ("yes", "no", "dom", "sh")

    def __init__(self, yes, no, dom, sh):
        self.yes = yes
        self.no = no
        self.dom = dom
        self.sh = sh

    def __and__(self, o):
        if isinstance(o, _Truth) and o.dom == self.dom:
            return _Truth(self.yes & o.yes, self.no | o.no, self.dom, self.sh)
        return self.sh.truth_rows(self) & self.sh.truth_rows(o)

    def __or__(self, o):
        if isinstance(o, _Truth) and o.dom == self.dom:
            return _Truth(self.yes | o.yes, self.no & o.no, self.dom, self.sh)
        return self.sh.truth_rows(self) | self.sh.truth_rows(o)

    def __rand__(self, o):
        return self.sh.truth_rows(o) & self.sh.truth_rows(self)

    def __ror__(self, o):
        return self.sh.truth_rows(o) | self.sh.truth_rows(self)

    def __invert__(self):
        return _Truth(self.no, self.yes, self.dom, self.sh)


class _SharedOps:
    """The backend ``ops`` with every distinct operation evaluated once, on distinct operands only.

    The generated kernels of one case repeat many subexpressions across
    their functions (``ops.cos(th)``, ``r*ops.cos(th)``, ``s + r*ops.cos(th)``,
    the same ``asin``, ``ops.pi``), and the rows of a batch repeat the same
    ``(s, th)`` boxes in many cells and the same cells for many boxes: most
    operations involve only ``s`` and ``th``, a few only the cell's command
    ``tc``.  Evaluated on :class:`_Node` arguments through this proxy, an
    operation (operator or backend function) applied again to the same
    operand nodes and constants returns the node computed the first time;
    a value whose operands are all indexed by the same domain (the distinct
    ``(s, th)`` keys, the distinct cells) is computed on that domain only,
    and gathered to the rows where it meets an operand of another domain.
    Each element is computed by the very same backend
    operation on the very same operand floats as without the proxy (the
    operations are elementwise and deterministic, gathering copies floats),
    so every result is bit for bit the same; the proxy only skips the
    repetitions.  Truth values (``ge0``, ``gt0``, ``lt``) come back as the
    backend's own TriArrays on the rows, or as :class:`_Truth` on their
    domain (:meth:`truth_rows` gathers them); everything else as nodes.

    :meth:`start_chunk` sets the current rows (each row's index in every
    domain) and empties the memo of per-row values, which bounds its
    memory; the memo of the other domains lives as long as the proxy.
    """

    _TRUTH = frozenset(("ge0", "gt0", "lt"))

    def __init__(self, ops):
        self._ops = ops
        self._memo: dict = {}
        self._row_memo: dict = {}
        self._maps: dict = {}
        self._pi = None

    def node(self, v, dom: int) -> _Node:
        return _Node(v, self, dom)

    def row_node(self, v) -> _Node:
        """A value given on the current rows (or 0-d)."""
        return _Node(v, self, _ROW if np.ndim(self._ops.bounds(v)[0]) else _SCALAR)

    def start_chunk(self, **maps) -> None:
        """The next rows: ``maps[name][i]`` is row ``i``'s index in domain ``key`` / ``cell``."""
        self._maps = {_KEY: maps.get("key"), _CELL: maps.get("cell")}
        self._row_memo = {}

    def rows(self, x):
        """The backend value of ``x`` (a node or a plain kernel result) on the current rows (or 0-d)."""
        if not isinstance(x, _Node):
            return x
        if x.dom in (_ROW, _SCALAR):
            return x.v
        return self._lift(x).v

    @property
    def pi(self) -> _Node:
        if self._pi is None:
            self._pi = _Node(self._ops.pi, self, _SCALAR)
        return self._pi

    def _lift(self, x: _Node) -> _Node:
        key = ("lift", x)
        hit = self._row_memo.get(key)
        if hit is None:
            m = self._maps[x.dom]
            lo, hi = self._ops.bounds(x.v)
            hit = self._row_memo[key] = _Node(IA._make(np.take(lo, m), np.take(hi, m)), self, _ROW)
        return hit

    def truth_rows(self, t):
        """A truth value (:class:`_Truth`, TriArray or Tri) on the current rows."""
        if not isinstance(t, _Truth):
            return t
        m = self._maps[t.dom]
        return TriArray._make(np.take(t.yes, m), np.take(t.no, m))

    def apply(self, name, fn, operands):
        """``fn(*operands)`` on the operands' values, in their common domain, through its memo."""
        dom = None
        shared = True
        for o in operands:
            if isinstance(o, _Node):
                if o.dom != _SCALAR:
                    dom = o.dom if dom is None or dom == o.dom else _ROW
            elif not isinstance(o, (int, float)):
                shared = False  # anything else (never in the kernels): computed, not shared
        if dom is None:
            if not any(isinstance(o, _Node) for o in operands):
                return fn(*operands)
            dom = _SCALAR
        elif dom == _ROW:
            operands = tuple(self._lift(o) if isinstance(o, _Node) and o.dom not in (_ROW, _SCALAR) else o
                             for o in operands)
        vals = tuple(o.v if isinstance(o, _Node) else o for o in operands)
        truth = name in self._TRUTH
        if not shared:
            out = fn(*vals)
            return out if truth else _Node(out, self, dom)
        # constants by type and repr: 0.0 and -0.0 are equal as keys but not as operands
        key = (name,) + tuple(o if isinstance(o, _Node) else (type(o), repr(o)) for o in operands)
        memo = self._row_memo if dom == _ROW else self._memo
        hit = memo.get(key)
        if hit is None:
            out = fn(*vals)
            if truth:
                if dom in (_KEY, _CELL):
                    out = _Truth(np.asarray(out.yes), np.asarray(out.no), dom, self)
            else:
                out = _Node(out, self, dom)
            hit = memo[key] = out
        return hit

    def __getattr__(self, name):
        fn = getattr(self._ops, name)
        return lambda *args: self.apply(name, fn, args)


def _factorize(bits):
    """``(code, rep)`` of an int64 array: equal entries have equal codes ``0 .. m-1``; ``rep[c]`` is an
    index holding code ``c``."""
    _, code = np.unique(bits, return_inverse=True)
    code = code.reshape(-1)
    rep = np.empty(int(code.max()) + 1 if len(code) else 0, dtype=np.int64)
    rep[code] = np.arange(len(code))
    return code, rep


def _interval_codes(x):
    """:func:`_factorize` of the intervals ``x`` (bit patterns of both ends); the upper ends are
    factorized only where they are not already a function of the lower ends (as on a grid of boxes)."""
    lo, hi = (np.ascontiguousarray(a, dtype=np.float64).view(np.int64) for a in VECINT.bounds(x))
    code, rep = _factorize(lo)
    if np.array_equal(hi[rep][code], hi):
        return code, rep
    c2, _ = _factorize(hi)
    return _factorize(code * (int(c2.max()) + 1) + c2)


def _box_keys(s, th):
    """The distinct ``(s, th)`` boxes of a batch as ``(inv, s_u, th_u)``: row ``i`` is box ``inv[i]``.

    Equal means the same floats, bit for bit.  Where the product of the
    distinct ``s`` and ``th`` counts is no more than the rows, every pair of
    them is a box (some not among the rows), which saves sorting the pairs.
    """
    cs, rs = _interval_codes(s)
    ct, rt = _interval_codes(th)
    ms, mt = len(rs), len(rt)
    code = cs * mt + ct
    if ms * mt <= len(code):
        grid = np.arange(ms * mt)
        return code, s[rs[grid // mt]], th[rt[grid % mt]]
    inv, rep = _factorize(code)
    return inv, s[rep], th[rep]


def _cell_domain(sh: _SharedOps, table, k):
    """``(node, index)``: the per-cell ``table`` (an IA over all cells) as a cell-domain node and each
    row's index into it; the table itself where it is no longer than the rows, else its cells in ``k``."""
    if len(table) <= len(k):
        return sh.node(table, _CELL), k
    uk, kinv = np.unique(k, return_inverse=True)
    return sh.node(table[uk], _CELL), kinv.reshape(-1)


#: rows per chunk of the first-event evaluation (bounds the memo of per-row values)
_FIRST_CHUNK = 1 << 16


class _Arc:
    """The kernel arguments ``(d, r, tc, s, th)`` of the rows of one case, as nodes of one
    :class:`_SharedOps`: ``s``, ``th`` on the distinct boxes, ``tc`` on the distinct cells."""

    def __init__(self, T: CellTable, side: Side, turn: str, k, s, th, keys=None):
        self.case = side.value + turn
        self.n = len(k)
        inv, s_u, th_u = _box_keys(s, th) if keys is None else keys
        sh = self.sh = _SharedOps(T.ops)
        self.inv = inv
        self.tc, self.cmap = _cell_domain(sh, T.tc_rep[side, turn], k)
        self.d, self.r = sh.row_node(T.d), sh.row_node(T.r)
        self.s, self.th = sh.node(s_u, _KEY), sh.node(th_u, _KEY)

    def _args(self):
        return (self.d, self.r, self.tc, self.s, self.th)

    def first(self) -> dict:
        """Condition per exit side letter (and 'T': the turn completes first) that it is the first event.

        In chunks of at most :data:`_FIRST_CHUNK` rows; every operation is
        elementwise, so the conditions are those of one evaluation on all rows.
        """
        sh, n = self.sh, self.n
        parts = []
        for a in range(0, n, _FIRST_CHUNK):
            b = min(a + _FIRST_CHUNK, n)
            sh.start_chunk(key=self.inv[a:b], cell=self.cmap[a:b])
            conds = first_events(sh, self.case, self._args())
            parts.append((b - a, {key: sh.truth_rows(c) for key, c in conds.items()}))
        if len(parts) == 1:
            return parts[0][1]
        out = {}
        for key in parts[0][1]:
            yes = [np.broadcast_to(p[key].yes, (m,)) for m, p in parts]
            no = [np.broadcast_to(p[key].no, (m,)) for m, p in parts]
            out[key] = TriArray._make(np.concatenate(yes), np.concatenate(no))
        return out

    def evaluate(self, fn, idx) -> tuple:
        """The kernel ``fn``'s tuple of results on rows ``idx`` (backend values)."""
        sh = self.sh
        sh.start_chunk(key=self.inv[idx], cell=self.cmap[idx])
        return tuple(sh.rows(v) for v in fn(sh, *self._args()))


class _Rays:
    """Straight flights with each row's cell command from ``(x, y)``: the command on the distinct cells
    and the positions on the rows, as nodes of one :class:`_SharedOps`."""

    def __init__(self, T: CellTable, k, x, y):
        sh = self.sh = _SharedOps(T.ops)
        self.tc, self.cmap = _cell_domain(sh, T.tc_ray, k)
        self.d = sh.row_node(T.d)
        self.x, self.y = x, y

    def times(self, sides) -> dict:
        """Ray time to the line of each side in ``sides`` (side indices), as nodes on all rows."""
        sh = self.sh
        sh.start_chunk(cell=self.cmap)
        x, y = sh.row_node(self.x), sh.row_node(self.y)
        return {a: getattr(_k, f"ray_time_{SIDES[a].value}")(sh, self.d, self.tc, x, y) for a in sides}

    def exit(self, a: int, idx):
        """Exit position through side ``a`` of rows ``idx``."""
        sh = self.sh
        sh.start_chunk(cell=self.cmap[idx])
        lam = _k.point_level(sh, self.tc, sh.row_node(self.x[idx]), sh.row_node(self.y[idx]))
        return sh.rows(getattr(_k, f"level_to_exit_{SIDES[a].value}")(sh, self.d, self.tc, lam))


def _ray_first(T: CellTable, k, x, y, exclude: int | None = None):
    """Per side index: condition that the ray with the cell's command from (x, y) leaves through it
    first; and the :class:`_Rays` to compute the exits with."""
    rays = _Rays(T, k, x, y)
    ok = T.ray_ok[k].copy()
    if exclude is not None:
        ok[:, exclude] = False
    sh = rays.sh
    times = rays.times([a for a in range(len(SIDES)) if ok[:, a].any()])  # on all rows: the current chunk
    first = {}
    for a in times:
        cond = _tri(ok[:, a])
        for b in times:
            if b == a:
                continue
            cond = cond & (sh.truth_rows(sh.lt(times[a], times[b])) | _tri(~ok[:, b]))
        first[a] = cond
    return first, rays


def _straight(T: CellTable, rows, k, x, y, exclude, certain_base) -> list[Candidates]:
    out = []
    first, rays = _ray_first(T, k, x, y, exclude)
    for a, cond in first.items():
        m = cond.maybe
        if not m.any():
            continue
        idx = np.nonzero(m)[0]
        s1 = rays.exit(a, idx)
        out.append(_make(rows[idx], TURN_S, KIND_S, a, cond.yes[idx] & certain_base[idx], s1))
    return out


def _turn(T: CellTable, side: Side, turn: str, rows, k, s, th, certain_base, keys=None) -> list[Candidates]:
    """Candidates of the rows that turn ``turn`` (each row's own condition already in ``certain_base``).

    ``keys``: the rows' distinct boxes ``(inv, s_u, th_u)`` (:func:`_box_keys`), computed when not given.
    """
    out = []
    if not len(rows):
        return out
    code = TURN_L if turn == "L" else TURN_R
    arc = _Arc(T, side, turn, k, s, th, keys)
    first = arc.first()
    K = _k.KERNELS[side.value + turn]
    for A, cond in first.items():
        m = cond.maybe
        if not m.any():
            continue
        idx = np.nonzero(m)[0]
        if A == side.value:
            t_lo, t_hi = (np.asarray(v, dtype=float)[idx] for v in T.ops.bounds(th))
            idx = idx[_chord_possible(T, side, k[idx], t_lo, t_hi)]
            if not len(idx):
                continue
        base = cond.yes[idx] & certain_base[idx]
        if A != "T":
            s1, h1 = arc.evaluate(K["exit"][A], idx)
            out.append(_make(rows[idx], code, KIND_C, SIDE_INDEX[Side(A)], base, s1, h1))
            continue
        x, y = arc.evaluate(K["turn_end"], idx)
        out += _after_turn(T, rows[idx], code, k[idx], x, y, base)
    return out


def _chord_possible(T: CellTable, side: Side, k, t_lo, t_hi) -> np.ndarray:
    """Per row: whether a turn entered across ``side`` into cell ``k`` with a heading in
    ``[t_lo, t_hi]`` (radians) may leave through ``side`` again before it completes (a chord).

    A turn sweeps the headings from the entry heading to the command the short way.  When the command
    points into the cell (strictly inside the side's heading range), both ends lie in that range, so
    does every heading swept, and the distance from the side's line grows for as long as the turn
    lasts: no chord.  When the command runs along the side, the same holds for every entry heading
    but the opposite one along the side, the tie, whose turn may sweep outward; it holds where the
    heading box excludes that end of the range.  A chord needs a command that points out."""
    rule = T.chord_rule[side][k]
    lo_hi, hi_lo = T.side_rad[side]
    never = (rule == CHORD_NONE) | ((rule == CHORD_AT_LO) & (t_hi < hi_lo)) | ((rule == CHORD_AT_HI) & (t_lo > lo_hi))
    return ~never


def _after_turn(T: CellTable, rows, code, k, x, y, base) -> list[Candidates]:
    """CS candidates of rows whose turn completed at ``(x, y)``: the straight part with the cell's command.

    A turn that completes does so in the closed cell, so the enclosure of its end is cut to the cell
    first (rows where nothing is left cannot complete).  The exit lies ahead of the end along the
    command: its position is cut to the half-line, ``>=`` the end's lower bound along the border where
    the flight moves up it, ``<=`` the upper bound where it moves down (both where it moves across).
    Without the cuts a box that straddles the line where the turn completes exactly on a border gives
    exit positions of ends outside the cell, which no configuration reaches."""
    out = []
    ops = T.ops
    x_lo, x_hi = (np.asarray(v, dtype=float) for v in ops.bounds(x))
    y_lo, y_hi = (np.asarray(v, dtype=float) for v in ops.bounds(y))
    d_hi = float(ops.bounds(T.d)[1])
    x_lo, x_hi = np.maximum(x_lo, 0.0), np.minimum(x_hi, d_hi)
    y_lo, y_hi = np.maximum(y_lo, 0.0), np.minimum(y_hi, d_hi)
    inside = (x_lo <= x_hi) & (y_lo <= y_hi)
    if not inside.all():
        keep = np.nonzero(inside)[0]
        rows, k, base = rows[keep], k[keep], base[keep]
        x_lo, x_hi, y_lo, y_hi = x_lo[keep], x_hi[keep], y_lo[keep], y_hi[keep]
        if not len(rows):
            return out
    x, y = ops.interval(x_lo, x_hi), ops.interval(y_lo, y_hi)
    rfirst, rays = _ray_first(T, k, x, y)
    sign = T.ray_sign[k]
    for b, rc in rfirst.items():
        m2 = rc.maybe
        if not m2.any():
            continue
        i2 = np.nonzero(m2)[0]
        s1 = rays.exit(b, i2)
        lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (len(i2),)).copy() for v in ops.bounds(s1))
        # the coordinate along the exit border and the direction the flight moves along it
        along_y = SIDES[b] in (Side.W, Side.E)
        e_lo, e_hi = (y_lo[i2], y_hi[i2]) if along_y else (x_lo[i2], x_hi[i2])
        sg = sign[i2, 1] if along_y else sign[i2, 0]
        lo = np.where(sg >= 0, np.maximum(lo, e_lo), lo)
        hi = np.where(sg <= 0, np.minimum(hi, e_hi), hi)
        ok = lo <= hi
        if not ok.any():
            continue
        i3 = np.nonzero(ok)[0]
        out.append(_make(rows[i2][i3], code, KIND_CS, b, (base[i2] & rc.yes[i2])[i3], ops.interval(lo[i3], hi[i3])))
    return out


def _entry_point(T: CellTable, side: Side, s):
    ops = T.ops
    zero = ops.value(np.zeros(s.shape))
    dd = ops.value(np.full(s.shape, 0.0)) + T.d
    return {Side.S: (s, zero), Side.N: (s, dd), Side.W: (zero, s), Side.E: (dd, s)}[side]


def exact_turn_mask(T: CellTable, k: int, heading: Fraction) -> int:
    """The turns of an exact heading in cell ``k`` as a bit mask (bit ``TURN_L``, ``TURN_R``, ``TURN_S``)."""
    return sum(1 << code for code in T.turns_exact(k, heading))


def border_candidates(T: CellTable, side: Side, k, s_lo, s_hi, h_lo=None, h_hi=None, exact=None,
                      exact_info=None) -> Candidates:
    """Candidates of rows entering cells ``k`` across ``side``.

    Each row is the box ``[s_lo, s_hi] x [h_lo, h_hi]`` (metres, radians;
    float endpoints taken exactly) or, when ``exact`` is given (a sequence of
    ``Fraction`` degrees, one per row), the segment ``[s_lo, s_hi] x {exact}``.
    ``exact_info = (th_lo, th_hi, mask)``, when given with ``exact``, is what
    this function would derive from the exact headings: their radian
    enclosures and :func:`exact_turn_mask` per row (a caller that has them
    tabulated saves the per-row exact arithmetic).
    """
    ops = T.ops
    side = Side(side)
    k = np.asarray(k, dtype=np.int64)
    n = len(k)
    rows = np.arange(n)
    s = ops.interval(np.asarray(s_lo, dtype=float), np.asarray(s_hi, dtype=float))
    parts: list[Candidates] = []
    if exact is None:
        th = ops.interval(np.asarray(h_lo, dtype=float), np.asarray(h_hi, dtype=float))
        left, right = _turn_conditions(T, side, k, th)
        hl, hh = np.asarray(h_lo, dtype=float), np.asarray(h_hi, dtype=float)
        c_lo, c_hi = ops.bounds(_take(T.cmd_rad[side], k))
        t_lo, t_hi = ops.bounds(_take(T.tie_rad[side], k))
        may_straight = (hl <= c_hi) & (c_lo <= hh)
        may_tie = (hl <= t_hi) & (t_lo <= hh)
        inv, s_u, th_u = _box_keys(s, th)  # shared by both turns
        for turn, cond in (("L", left), ("R", right)):
            m = cond.maybe | may_straight | may_tie
            idx = np.nonzero(m)[0]
            # each turn from the part of the box that can take it
            c_lo, c_hi, ok = turn_headings(T, side, k[idx], TURN_L if turn == "L" else TURN_R, hl[idx], hh[idx])
            idx, c_lo, c_hi = idx[ok], c_lo[ok], c_hi[ok]
            if ((c_lo > hl[idx]) | (c_hi < hh[idx])).any():  # some boxes cut: their keys are new
                th_t, keys = ops.interval(c_lo, c_hi), None
            else:
                th_t, keys = th[idx], (inv[idx], s_u, th_u)
            parts += _turn(T, side, turn, rows[idx], k[idx], s[idx], th_t, cond.yes[idx], keys)
        idx = np.nonzero(may_straight)[0]
        if len(idx):
            x, y = _entry_point(T, side, s[idx])
            parts += _straight(T, rows[idx], k[idx], x, y, SIDE_INDEX[side], np.zeros(len(idx), dtype=bool))
        return Candidates.concat(parts)
    if exact_info is None:
        exact = [Fraction(q) for q in exact]
        mask = np.array([exact_turn_mask(T, int(kk), q) for kk, q in zip(k, exact)], dtype=np.int64)
        th = deg_enclosure(ops, exact) if n else ops.interval(np.zeros(0), np.zeros(0))
    else:
        th_lo, th_hi, mask = exact_info
        th = ops.interval(np.asarray(th_lo, dtype=float), np.asarray(th_hi, dtype=float))
        mask = np.asarray(mask, dtype=np.int64)
    keys = _box_keys(s, th) if n else None  # shared by both turns
    for code, turn in ((TURN_L, "L"), (TURN_R, "R")):
        idx = np.nonzero(mask & (1 << code))[0]
        if len(idx):
            inv, s_u, th_u = keys
            parts += _turn(T, side, turn, rows[idx], k[idx], s[idx], th[idx], np.ones(len(idx), dtype=bool),
                           (inv[idx], s_u, th_u))
    idx = np.nonzero(mask & (1 << TURN_S))[0]
    if len(idx):
        x, y = _entry_point(T, side, s[idx])
        parts += _straight(T, rows[idx], k[idx], x, y, SIDE_INDEX[side], np.ones(len(idx), dtype=bool))
    return Candidates.concat(parts)


# -- interior starts -------------------------------------------------------------------

_LINES = (  # (side index, axis 0 = x / 1 = y, value as multiple of d)
    (SIDE_INDEX[Side.W], 0, 0),
    (SIDE_INDEX[Side.S], 1, 0),
    (SIDE_INDEX[Side.E], 0, 1),
    (SIDE_INDEX[Side.N], 1, 1),
)


def interior_candidates(T: CellTable, k, x, y, theta, x_hi=None, y_hi=None) -> tuple[Candidates, np.ndarray]:
    """Candidates of configurations strictly inside cells ``k`` (cell-local ``x``, ``y``; ``theta`` radians).

    ``x_hi``/``y_hi``, when given, make ``[x, x_hi] x [y, y_hi]`` the
    position enclosure.  ``theta`` is a float taken exactly (an irrational number of degrees
    unless it is 0, which is treated as the exact heading 0).  Returns the
    candidates and a boolean array of rows that could not be decided (the
    start lies within the enclosure width of a side line, a tangency, or the
    turn direction is undecided); those rows have no candidates.
    """
    ops = T.ops
    k = np.asarray(k, dtype=np.int64)
    n = len(k)
    rows = np.arange(n)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    xv = ops.interval(x, x if x_hi is None else np.asarray(x_hi, dtype=float))
    yv = ops.interval(y, y if y_hi is None else np.asarray(y_hi, dtype=float))
    thf = np.asarray(theta, dtype=float)
    th = ops.value(thf)
    tc = _take(T.tc_ray, k)
    # heading error e = theta_c - theta, wrapped to (-pi, pi]: decide its sign
    e = tc - th
    twopi = ops.pi * 2
    # shift by a multiple of 2 pi chosen in floats, then decide the sign rigorously
    m = np.round(((np.asarray(ops.mid(e)) + np.pi) // (2 * np.pi)))
    e = e - twopi * ops.value(m.astype(float))
    e_lo, e_hi = ops.bounds(e)
    undecided = np.zeros(n, dtype=bool)
    exact_zero = thf == 0.0
    parts: list[Candidates] = []
    left = (e_lo > 0) & (e_hi < np.pi * (1 - 1e-12))
    right = (e_hi < 0) & (e_lo > -np.pi * (1 - 1e-12))
    # exact heading 0: decide straight / tie exactly
    straight_rows = []
    tie_rows = {TURN_L: [], TURN_R: []}
    for r in np.nonzero(exact_zero)[0]:
        t = T.turns_exact(int(k[r]), Fraction(0))
        if t == (TURN_S,):
            straight_rows.append(r)
            left[r] = right[r] = False
        elif is_tie(T.theta_c[int(k[r])], Fraction(0)):  # a tie: the turns the tie rule allows
            left[r] = right[r] = False
            for code in t:
                tie_rows[code].append(r)
        else:  # one turn, by the enclosed error where its enclosure agrees with the exact turn
            left[r] &= t == (TURN_L,)
            right[r] &= t == (TURN_R,)
            undecided[r] = not (left[r] or right[r])
    undecided |= ~(left | right) & ~exact_zero
    for code, mask in ((TURN_L, left), (TURN_R, right)):
        sigma = 1.0 if code == TURN_L else -1.0
        # a tie turns by exactly pi either way; the wrapped error is pi or -pi, right for one turn only
        tie_idx = np.array(tie_rows[code], dtype=np.int64)
        for idx, err in ((np.nonzero(mask)[0], None), (tie_idx, ops.pi * sigma)):
            if not len(idx):
                continue
            e_idx = e[idx] if err is None else ops.value(np.zeros(len(idx))) + err
            parts_c, und = _interior_turn(T, code, sigma, rows[idx], k[idx], xv[idx], yv[idx], th[idx], e_idx)
            parts += parts_c
            undecided[idx[und]] = True
    if straight_rows:
        idx = np.array(straight_rows, dtype=np.int64)
        parts += _straight(T, rows[idx], k[idx], xv[idx], yv[idx], None, np.ones(len(idx), dtype=bool))
    cands = Candidates.concat(parts)
    if len(cands):
        keep = ~undecided[cands.row]
        cands = Candidates(*(getattr(cands, f)[keep] for f in CAND_FIELDS))
    return cands, undecided


def _interior_turn(T: CellTable, code, sigma, rows, k, x, y, th, e):
    """Turn (left sigma=+1, right -1) from interior points: first crossing of a side line, else the ray."""
    ops = T.ops
    n = len(rows)
    r = T.r
    d = T.d
    phi_t = e * sigma  # turn needed, in (0, pi]
    sin_t, cos_t = ops.sin(th), ops.cos(th)
    # centre of the turn circle; position after turning by phi: centre + r (sigma sin(th + sigma phi), -sigma cos(th + sigma phi))
    cx = x - r * sin_t * sigma
    cy = y + r * cos_t * sigma
    und = np.zeros(n, dtype=bool)
    hits = []
    for a, axis, at in _LINES:
        line = d * at if at else ops.value(np.zeros(n))
        # x-lines: cx + sigma r sin(psi) = line  ->  sin(psi) = sigma (line - cx) / r, psi = th + sigma phi
        # y-lines: cy - sigma r cos(psi) = line  ->  cos(psi) = sigma (cy - line) / r
        if axis == 0:
            u = (line - cx) * sigma / r
        else:
            u = (cy - line) * sigma / r
        u_lo, u_hi = ops.bounds(u)
        u_lo, u_hi = np.asarray(u_lo, dtype=float), np.asarray(u_hi, dtype=float)
        nohit = (u_lo > 1) | (u_hi < -1)
        ok = (u_lo > -1) & (u_hi < 1)
        und |= ~nohit & ~ok  # the circle may be tangent to the line: a measure-zero case
        if not ok.any():
            hits.append(None)
            continue
        idx = np.nonzero(ok)[0]
        uu = u[idx]
        if axis == 0:
            base = ops.asin(uu)
            roots = (base, ops.pi - base)
        else:
            base = ops.acos(uu)
            roots = (base, -base)
        thi = th[idx]
        cand = []
        for psi in roots:
            # phi = sigma (psi - th) mod 2 pi, smallest positive
            raw = (psi - thi) * sigma
            mid = np.asarray(ops.mid(raw), dtype=float)
            kk = np.floor(mid / (2 * np.pi))
            phi = raw - ops.pi * 2 * ops.value(kk)
            p_lo, p_hi = ops.bounds(phi)
            # enclosure touching 0 or 2 pi: the start is within the enclosure width of the line
            bad = (p_lo <= 0) | (p_hi >= 2 * np.pi)
            und[idx[bad]] = True
            cand.append((phi, np.asarray(p_lo, dtype=float), np.asarray(p_hi, dtype=float)))
        # earlier of the two roots
        (pa, la, ha), (pb, lb, hb) = cand
        a_first = ha < lb
        b_first = hb < la
        und[idx[~(a_first | b_first)]] = True
        phi_lo = np.where(a_first, la, lb)
        phi_hi = np.where(a_first, ha, hb)
        hits.append((idx, a_first, pa, pb, phi_lo, phi_hi))
    # the first event: a line hit before the turn completes, or the turn completing
    t_lo, t_hi = ops.bounds(phi_t)
    t_lo = np.asarray(t_lo, dtype=float)
    t_hi = np.asarray(t_hi, dtype=float)
    events_lo = [t_lo]
    events_hi = [t_hi]
    for h in hits:
        lo = np.full(n, np.inf)
        hi = np.full(n, np.inf)
        if h is not None:
            idx, _, _, _, plo, phi_ = h
            lo[idx], hi[idx] = plo, phi_
        events_lo.append(lo)
        events_hi.append(hi)
    E_lo = np.stack(events_lo)  # (5, n): 0 = turn completes, 1..4 = sides
    E_hi = np.stack(events_hi)
    winner = np.full(n, -1)
    for ev in range(5):
        others = [o for o in range(5) if o != ev]
        win = np.all(E_hi[ev][None, :] < E_lo[others], axis=0) & np.isfinite(E_hi[ev])
        winner[win] = ev
    und |= winner < 0
    out = []
    for ev in range(1, 5):
        h = hits[ev - 1]
        sel = np.nonzero((winner == ev) & ~und)[0]
        if h is None or not len(sel):
            continue
        idx, a_first, pa, pb, _, _ = h
        pos = np.searchsorted(idx, sel)
        a_idx = np.nonzero(a_first[pos])[0]
        b_idx = np.nonzero(~a_first[pos])[0]
        a, axis, at = _LINES[ev - 1]
        for sub, phis in ((a_idx, pa), (b_idx, pb)):
            if not len(sub):
                continue
            rr = sel[sub]
            phi = phis[pos[sub]]
            psi = th[rr] + phi * sigma
            if axis == 0:
                s1 = cy[rr] - r * ops.cos(psi) * sigma
            else:
                s1 = cx[rr] + r * ops.sin(psi) * sigma
            lo_deg, _ = HEADING_RANGE_DEG[SIDES[a].opposite]
            # heading in the next cell's convention: shift by a multiple of 2 pi chosen in floats
            base = lo_deg * np.pi / 180
            mid = np.asarray(ops.mid(psi), dtype=float)
            kk = np.floor((mid - base) / (2 * np.pi))
            h1 = psi - ops.pi * 2 * ops.value(kk)
            out.append(_make(rows[rr], code, KIND_C, a, np.ones(len(rr), dtype=bool), s1, h1))
    sel = np.nonzero((winner == 0) & ~und)[0]
    if len(sel):
        psi = th[sel] + phi_t[sel] * sigma
        xt = cx[sel] + r * ops.sin(psi) * sigma
        yt = cy[sel] - r * ops.cos(psi) * sigma
        out += _after_turn(T, rows[sel], code, k[sel], xt, yt, np.ones(len(sel), dtype=bool))
    return out, und
