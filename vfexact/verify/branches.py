"""The branches a set follower carries, and the tree of their subdivisions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import engine as E

from .codes import _SAFE, _UNDECIDED, _UNSAFE


#: open continuations followed per configuration before the rest count as undecided
MAX_BRANCHES = 64


class Tree:
    """AND/OR tree of continuations: AND where the enclosures do not decide which candidate is the
    true one (all must agree), OR at a tie under ``tie = "both"`` (either continuation may happen)."""

    def __init__(self, n: int):
        self.kind = [0] * n  # 0 leaf, 1 and, 2 or
        self.children: list[list[int] | None] = [None] * n
        self.value = [-1] * n
        self.root = list(range(n))
        # cycle leaves per root: (leaf, the node whose enclosure contains the leaf's)
        self.refs: dict[int, list[tuple[int, int]]] = {}
        self._root_np = np.zeros(0, dtype=np.int64)  # self.root as an array, extended as it grows

    def roots(self, nodes: np.ndarray) -> np.ndarray:
        """The roots of ``nodes`` (converting only the entries added since the last call)."""
        if len(self._root_np) < len(self.root):
            self._root_np = np.concatenate([self._root_np, np.asarray(self.root[len(self._root_np):], dtype=np.int64)])
        return self._root_np[nodes]

    def split(self, node: int, kind: int, m: int) -> list[int]:
        """Make leaf ``node`` a ``kind`` node (1 AND, 2 OR) with ``m`` new leaves; returns them."""
        self.split_many([node], kind, [m])
        return self.children[node]

    def split_many(self, nodes: list[int], kind: int, counts: list[int]) -> list[int]:
        """:meth:`split` of every node of ``nodes`` into ``counts`` children; returns each one's first
        child (its children are consecutive)."""
        first = []
        base = len(self.kind)
        for n, c in zip(nodes, counts):
            first.append(base)
            self.root.extend([self.root[n]] * c)
            self.kind[n] = kind
            self.children[n] = list(range(base, base + c))
            base += c
        total = base - len(self.kind)
        self.kind.extend([0] * total)
        self.children.extend([None] * total)
        self.value.extend([-1] * total)
        return first

    def evaluate(self, node: int) -> int:
        """The verdict of root ``node``.

        A cycle leaf (``refs``) starts as safe, which only ever counts when every node of the tree is
        safe (:meth:`Follower._cycles`).  A leaf whose reference node is proved unsafe is unsafe: an
        unsafe value never rests on a cycle leaf's tentative "safe" (safe children cannot make an AND
        or an OR unsafe), so it holds for every configuration in the reference's enclosure, which
        contains the leaf's.  Repeated until no leaf changes; each unsafe value so derived rests on
        values derived before it.
        """
        res = self._values(node)
        refs = self.refs.get(node)
        while refs:
            changed = False
            for leaf, ref in refs:
                if res.get(ref) == _UNSAFE and self.value[leaf] != _UNSAFE:
                    self.value[leaf] = _UNSAFE
                    changed = True
            if not changed:
                break
            res = self._values(node)
        return res[node]

    def _values(self, node: int) -> dict[int, int]:
        stack = [(node, False)]
        res: dict[int, int] = {}
        while stack:
            nd, done = stack.pop()
            if self.kind[nd] == 0:
                v = self.value[nd]
                res[nd] = _UNDECIDED if v < 0 else v
                continue
            ch = self.children[nd]
            if not done:
                stack.append((nd, True))
                stack.extend((c, False) for c in ch)
                continue
            vals = [res[c] for c in ch]
            if self.kind[nd] == 1:
                v = vals[0] if all(x == vals[0] for x in vals) else _UNDECIDED
            else:
                v = _UNSAFE if _UNSAFE in vals else (_SAFE if all(x == _SAFE for x in vals) else _UNDECIDED)
            res[nd] = v
        return res


@dataclass
class Branches:
    node: np.ndarray
    bid: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    h_lo: np.ndarray
    h_hi: np.ndarray
    hidx: np.ndarray  # -1: numeric heading
    # the circle the branch arrived on: turn (-1: none, e.g. after a completed turn) and an enclosure
    # of its centre in map coordinates (NaN when there is none)
    g: np.ndarray
    cx_lo: np.ndarray
    cx_hi: np.ndarray
    cy_lo: np.ndarray
    cy_hi: np.ndarray
    # exact values known under the branch's hypotheses, as indices into the follower's table of
    # rationals (-1: not known exactly): the centre's coordinates and the position ``s``
    qcx: np.ndarray
    qcy: np.ndarray
    qs: np.ndarray
    # a numeric-heading branch whose heading is known exactly although it has no exact-heading line
    # on its border: index into the follower's table of headings (Fraction degrees, on the side), -1 none
    qh: np.ndarray
    # on an exact heading th off the axes: the form of the line's offset -sin(th) x + cos(th) y (qn);
    # on a circle: the form of its centre's offset on the normal of a heading, (th, form) (qcn)
    qn: np.ndarray
    qcn: np.ndarray

    FIELDS = ("node", "bid", "s_lo", "s_hi", "h_lo", "h_hi", "hidx", "g", "cx_lo", "cx_hi", "cy_lo", "cy_hi",
              "qcx", "qcy", "qs", "qh", "qn", "qcn")
    INT_FIELDS = ("node", "bid", "hidx", "g", "qcx", "qcy", "qs", "qh", "qn", "qcn")

    @staticmethod
    def make(parts: list[dict]) -> "Branches":
        parts = [p for p in parts if len(p["node"])]
        if not parts:
            return Branches(*(np.zeros(0, dtype=np.int64 if f in Branches.INT_FIELDS else float) for f in Branches.FIELDS))
        cols = []
        for f in Branches.FIELDS:
            col = []
            for p in parts:
                v = p.get(f)
                col.append(np.asarray(v) if v is not None else _no_circles(len(p["node"]))[f])
            cols.append(np.concatenate(col))
        return Branches(*cols)

    def take(self, idx) -> "Branches":
        return Branches(*(getattr(self, f)[idx] for f in self.FIELDS))

    def __len__(self):
        return len(self.node)


def _merge_same_target(idx, code, nb, hidx, cands, h_lo, h_hi, qs, qn):
    """Candidates of one row (only one of which is the true continuation) that continue on the same
    border with the same exact heading and overlapping positions are replaced by one with the hull
    of their enclosures: the true state lies in it (coincidences such as a turn that completes
    exactly on a border give two candidates for one state).  An exact position ``qs`` (or line
    offset ``qn``) survives a merge only when every merged candidate has it."""
    keep, hull, seen = [], {}, {}
    for m in idx:
        m = int(m)
        if code[m] != 3:
            keep.append(m)
            continue
        key = (int(nb[m]), int(hidx[m]))
        first = seen.get(key)
        if hidx[m] >= 0 and first is not None and cands.s_lo[m] <= hull[first][1] and hull[first][0] <= cands.s_hi[m]:
            a = hull[first]
            hull[first] = (min(a[0], cands.s_lo[m]), max(a[1], cands.s_hi[m]), np.fmin(a[2], h_lo[m]),
                           np.fmax(a[3], h_hi[m]), a[4] if a[4] == qs[m] else -1, a[5] if a[5] == qn[m] else -1)
            continue
        # numeric headings, a first candidate, or disjoint positions: separate continuations
        if first is None:
            seen[key] = m
        hull[m] = (cands.s_lo[m], cands.s_hi[m], h_lo[m], h_hi[m], int(qs[m]), int(qn[m]))
        keep.append(m)
    return np.array(keep, dtype=np.int64), hull


def _two_diff(a: np.ndarray, b: np.ndarray):
    """``a - b`` rounded to nearest and its exact rounding error (Knuth's TwoSum, exact without overflow)."""
    s = a - b
    bv = s - a
    av = s - bv
    err = (a - av) - (b + bv)
    return s, err


_CIRCLE_FIELDS = ("cx_lo", "cx_hi", "cy_lo", "cy_hi")


_EXACT_FIELDS = ("qcx", "qcy", "qs", "qh", "qn", "qcn")


_EXTRA_FIELDS = ("g",) + _CIRCLE_FIELDS + _EXACT_FIELDS


def _drop_ruled_out(circ: dict, cands: E.Candidates, code, nb, hidx, h_lo, h_hi):
    """The candidates :meth:`Follower._circles` did not rule out (``circ["drop"]``), with their arrays
    (``circ`` is filtered in place)."""
    drop = circ.pop("drop", None)
    if drop is None or not drop.any():
        return cands, code, nb, hidx, h_lo, h_hi
    keep = np.nonzero(~drop)[0]
    for f in list(circ):
        circ[f] = circ[f][keep]
    cands = E.Candidates(*(getattr(cands, f)[keep] for f in E.CAND_FIELDS))
    return cands, code[keep], nb[keep], hidx[keep], h_lo[keep], h_hi[keep]


def _no_circles(n: int) -> dict:
    """Circle and exact fields of ``n`` rows that know no circle (turn -1, centre NaN) and no exact value."""
    return {"g": np.full(n, -1, dtype=np.int64), **{f: np.full(n, np.nan) for f in _CIRCLE_FIELDS},
            **{f: np.full(n, -1, dtype=np.int64) for f in _EXACT_FIELDS}}


def _interned(values: list, index: dict, key) -> int:
    """The index of ``key`` in the table ``values`` (appended if new; ``index`` maps keys to indices)."""
    hit = index.get(key)
    if hit is None:
        hit = index[key] = len(values)
        values.append(key)
    return hit


def _circle_within(c, ref) -> bool:
    """Whether the circle knowledge ``c`` of a branch is at least that of a recorded node ``ref``:
    the node's subtree was followed with its centre enclosure (for its turn), so its verdict holds for
    the configurations of its enclosure whose centre for that turn lies in it, and only for those with
    the same exact values (centre coordinates ``qcx``, ``qcy``, centre offset ``qcn``) where it had any."""
    if ref[0] < 0:
        return True
    return (c[0] == ref[0] and ref[1] <= c[1] and c[2] <= ref[2] and ref[3] <= c[3] and c[4] <= ref[4]
            and all(r < 0 or x == r for x, r in zip(c[5:], ref[5:])))
