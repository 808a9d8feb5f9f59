"""Border sets (vfexact.sets): exact algebra, certified queries, against brute force.

The reference for membership is independent of ``vfexact.sets``: a set is
built from a *spec* (a small tree: boxes, piece domains, preimages under
pieces and under whole cells, unions, intersections, differences), and the
reference evaluates the spec by following the points forward through the
composed maps in floats (``CellMap.forward_batch``) or, for points with an
exact heading, with the reference simulator ``vfexact.sim.cell_exit``
(exact ties, straight flight, chords back through the entry side).  Points
whose float answer changes under a perturbation of ``1e-6`` (relative) are
"band" points, where floats cannot decide: they are counted and excluded,
and their share is bounded.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import portion as P
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from mpmath import mp

from vfexact import sets as S
from vfexact.arith import IntervalOps, Tri, ball_ops
from vfexact.cellmaps import CellMap
from vfexact.geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from vfexact.scenario import Tie
from vfexact.sets import Border, BorderSet
from vfexact.sets import _formula as Fm
from vfexact.sim import cell_exit

SIDES = (Side.W, Side.S, Side.E, Side.N)
D = Fraction(10)
OPS = ball_ops(113) or IntervalOps(113)
DELTA = 1e-6  # band detection: relative perturbation of the reference
MAX_BAND_SHARE = 0.02

# ---------------------------------------------------------------------------
# a pool of cells (r below and above d, commands with ties on some sides)
# ---------------------------------------------------------------------------

POOL = [
    CellMap(D, 8, 90),
    CellMap(D, 18, Fraction(333, 10)),
    CellMap(D, 4, 270),
    CellMap(D, Fraction(65, 10), Fraction(1573, 10)),
    CellMap(D, 30, Fraction(2125, 10)),
    CellMap(D, 3, 0, Tie.LEFT),
    CellMap(D, 12, Fraction(3341, 10)),
]


def _rad_range(side):
    lo, hi = HEADING_RANGE_DEG[side]
    return math.radians(lo), math.radians(hi)


_LIVE: dict = {}


def live_pieces(ci: int, side: Side):
    """C and CS pieces of pool cell ``ci`` on ``side`` that hold at least 5% of the side (floats)."""
    key = (ci, side)
    if key not in _LIVE:
        cm = POOL[ci]
        lo, hi = _rad_range(side)
        rng = np.random.default_rng(0)
        s, th = rng.uniform(0, float(D), 4000), rng.uniform(lo, hi, 4000)
        g = cm.forward_batch(side, s, th)
        out = []
        for p in cm.pieces(side):
            if p.key.kind == "S":
                continue
            m = (g["turn"] == p.key.turn) & (g["kind"] == p.key.kind) & (g["exit"] == p.key.exit.value)
            if m.mean() > 0.05:
                out.append(p)
        _LIVE[key] = out
    return _LIVE[key]


def _piece(ci, key):
    return next(p for p in POOL[ci].pieces(key.entry) if p.key == key)


# ---------------------------------------------------------------------------
# specs, their sets, and the brute-force reference
# ---------------------------------------------------------------------------

def build(spec) -> BorderSet:
    kind, side = spec[0], spec[1]
    border = Border(side, D)
    if kind == "box":
        return BorderSet.box(border, *spec[2:])
    if kind == "seg":
        return BorderSet.segment(border, spec[2], spec[3], spec[4])
    if kind == "dom":
        return S.piece_domain(_piece(spec[2], spec[3]))
    if kind == "pre":
        return S.preimage(_piece(spec[2], spec[3]), build(spec[4]))
    if kind == "cell":
        return S.preimage_cell(POOL[spec[2]], side, {Side(x): build(t) for x, t in spec[3]})
    a, b = build(spec[2]), build(spec[3])
    return {"or": a | b, "and": a & b, "diff": a - b}[kind]


def _norm(side, th):
    lo, _ = _rad_range(side)
    return lo + np.mod(np.asarray(th, float) - lo, 2 * np.pi)


def ref_float(spec, s, th) -> np.ndarray:
    """Reference membership at float points (numeric headings, radians): forward_batch."""
    kind, side = spec[0], spec[1]
    s, th = np.asarray(s, float), np.asarray(th, float)
    if kind == "box":
        a, b, c, e = (float(x) for x in spec[2:])
        return (s >= a) & (s <= b) & (th >= math.radians(c)) & (th <= math.radians(e))
    if kind == "seg":
        return np.zeros(s.shape, bool)  # a line: measure zero, never hit by a numeric heading
    if kind in ("or", "and", "diff"):
        x, y = ref_float(spec[2], s, th), ref_float(spec[3], s, th)
        return {"or": x | y, "and": x & y, "diff": x & ~y}[kind]
    cm = POOL[spec[2]]
    g = cm.forward_batch(side, s, th)
    out = np.zeros(s.shape, bool)
    if kind == "cell":
        rules = [(Side(x), t) for x, t in spec[3]]
        for x, t in rules:
            m = np.nonzero((g["exit"] == x.value) & (g["kind"] != ""))[0]
            if m.size:
                out[m] = ref_float_any(t, g["s"][m], g["heading"][m], g["kind"][m], cm, x)
        return out
    key = spec[3]
    m = (g["turn"] == key.turn) & (g["kind"] == key.kind) & (g["exit"] == key.exit.value)
    if kind == "dom":
        return m
    idx = np.nonzero(m)[0]
    if idx.size:
        xs = key.exit.opposite
        if key.kind == "CS":
            h = cm.exit_heading_exact(key.exit)
            out[idx] = [ref_exact(spec[4], float(v), h) for v in g["s"][idx]]
        else:
            out[idx] = ref_float(spec[4], g["s"][idx], _norm(xs, g["heading"][idx]))
    return out


def ref_float_any(t, s1, h1, kinds, cm, exit_side):
    """Target membership of float-map exits: CS exits carry the exact command."""
    out = np.zeros(s1.shape, bool)
    cs = kinds == "CS"
    if np.any(~cs):
        out[~cs] = ref_float(t, s1[~cs], _norm(exit_side.opposite, h1[~cs]))
    if np.any(cs):
        h = cm.exit_heading_exact(exit_side)
        out[cs] = [ref_exact(t, float(v), h) for v in s1[cs]]
    return out


class Vertex(Exception):
    """The reference path passed through a vertex (measure zero): no verdict."""


def _passages(cm, side, s, h):
    x, y = ((s, 0.0) if side is Side.S else (s, float(D)) if side is Side.N else (0.0, s) if side is Side.W
            else (float(D), s))
    out = cell_exit(cm.d, cm.r, cm.theta_c, cm.tie, x, y, h)
    for c in out:
        if c.exit_side is None:
            raise Vertex
    return out


def _exit_point(c, exit_side):
    s1 = float(c.x if exit_side.horizontal else c.y)
    if isinstance(c.heading, Fraction):
        return s1, normalise_on_side(exit_side.opposite, c.heading)
    return s1, float(_norm(exit_side.opposite, c.heading))


def ref_exact(spec, s: float, h: Fraction) -> bool:
    """Reference membership of one point with an exact heading (degrees): the simulator."""
    kind, side = spec[0], spec[1]
    h = normalise_on_side(side, h)
    if kind == "box":
        return spec[2] <= Fraction(s) <= spec[3] and spec[4] <= h <= spec[5]
    if kind == "seg":
        return h == normalise_on_side(side, spec[2]) and spec[3] <= Fraction(s) <= spec[4]
    if kind in ("or", "and", "diff"):
        x, y = ref_exact(spec[2], s, h), ref_exact(spec[3], s, h)
        return {"or": x or y, "and": x and y, "diff": x and not y}[kind]
    cm = POOL[spec[2]]
    passages = _passages(cm, side, s, h)
    if kind == "cell":
        rules = {Side(x): t for x, t in spec[3]}
        for c in passages:
            t = rules.get(c.exit_side)
            if t is not None and _ref_point(t, *_exit_point(c, c.exit_side)):
                return True
        return False
    key = spec[3]
    for c in passages:
        if c.path_type == key.path_type and c.exit_side is key.exit:
            return True if kind == "dom" else _ref_point(spec[4], *_exit_point(c, key.exit))
    return False


def _ref_point(spec, s, h):
    if isinstance(h, Fraction):
        return ref_exact(spec, s, h)
    return bool(ref_float(spec, np.array([s]), np.array([h]))[0])


def _band_float(spec, s, th, ref):
    """Points whose reference changes under a perturbation of DELTA (relative) in any of 8 directions."""
    side = spec[1]
    lo, hi = _rad_range(side)
    band = np.zeros(s.shape, bool)
    for a in np.linspace(0, 2 * np.pi, 8, endpoint=False) + np.pi / 8:
        ss = np.clip(s + float(D) * DELTA * np.cos(a), 0, float(D))
        tt = np.clip(th + DELTA * np.sin(a), lo + 1e-12, hi - 1e-12)
        band |= ref_float(spec, ss, tt) != ref
    return band


def _ref_exact_band(spec, s, h):
    """(reference, band) at an exact heading; perturbations along the line."""
    try:
        r0 = ref_exact(spec, s, h)
        for ds in (-DELTA, DELTA):
            s2 = min(max(s + float(D) * ds, 0.0), float(D))
            if ref_exact(spec, s2, h) != r0:
                return r0, True
        return r0, False
    except Vertex:
        return None, True


# ---------------------------------------------------------------------------
# hypothesis strategies
# ---------------------------------------------------------------------------

def _box(draw, side):
    lo, hi = HEADING_RANGE_DEG[side]
    a = draw(st.integers(0, 70))
    b = a + draw(st.integers(20, 100 - a))
    c = draw(st.integers(lo * 10 + 1, hi * 10 - 400))
    e = c + draw(st.integers(300, hi * 10 - 1 - c))
    return ("box", side, Fraction(a, 10), Fraction(b, 10), Fraction(c, 10), Fraction(e, 10))


def _live(draw, side):
    """A random live piece (pool index, piece) entering through ``side``, or None."""
    ci = draw(st.integers(0, len(POOL) - 1))
    ps = live_pieces(ci, side)
    return (ci, draw(st.sampled_from(ps))) if ps else None


@st.composite
def set_specs(draw, side, depth):
    """Random specs: preimages under pieces and whole cells of random targets, unions,
    intersections, differences; leaves are piece domains and boxes."""
    kinds = ["pre", "cell", "or", "dom", "and", "diff", "box"] if depth > 0 else ["dom", "box"]
    kind = draw(st.sampled_from(kinds))
    if kind == "box":
        return _box(draw, side)
    if kind in ("dom", "pre"):
        got = _live(draw, side)
        if got is None:
            return _box(draw, side)
        ci, p = got
        if kind == "dom":
            return ("dom", side, ci, p.key)
        return ("pre", side, ci, p.key, draw(set_specs(p.key.exit.opposite, depth - 1)))
    if kind == "cell":
        ci = draw(st.integers(0, len(POOL) - 1))
        exits = draw(st.lists(st.sampled_from(SIDES), min_size=1, max_size=4, unique=True))
        return ("cell", side, ci, tuple((x.value, draw(set_specs(x.opposite, depth - 1))) for x in exits))
    return (kind, side, draw(set_specs(side, depth - 1)), draw(set_specs(side, depth - 1)))


sides = st.sampled_from(SIDES)


def _special_headings(side):
    """Exact headings on ``side`` where the pool's cells are special: commands and ties."""
    lo, hi = HEADING_RANGE_DEG[side]
    out = set()
    for cm in POOL:
        for h in (cm.theta_c, cm.theta_c + 180, 360 - cm.theta_c, 180 - cm.theta_c):
            h = normalise_on_side(side, Fraction(h))
            if lo < h < hi:
                out.add(h)
    return sorted(out)


class Stats:
    def __init__(self):
        self.points = self.band = self.unknown_in_band = self.exact_points = self.coincidences = 0
        self.inside = self.sets = self.nonempty_sets = self.exact_inside = 0
        self.checked = 0  # points whose certified answer was compared with the reference
        # undecided answers away from the reference's band: sound (never a wrong answer) but they
        # must stay rare (the slow tier's intersection property met one at s = 9.0288, th = 1.6041 rad)
        self.unknown_outside = 0

    def __repr__(self):
        return (f"points={self.points} checked={self.checked} band={self.band} (undecided there: {self.unknown_in_band}) "
                f"exact-heading points={self.exact_points} (undecided coincidences: {self.coincidences}) "
                f"inside={self.inside} (exact-heading: {self.exact_inside}) sets={self.sets} "
                f"(with a point inside: {self.nonempty_sets}) undecided outside the band={self.unknown_outside}")


def check_membership(spec, X: BorderSet, n: int, seed: int, stats: Stats, exact_share: float = 0.1):
    """Certified membership of X at ``n`` random points vs the brute-force reference of ``spec``."""
    side = spec[1]
    lo, hi = _rad_range(side)
    rng = np.random.default_rng(seed)
    n_exact = int(n * exact_share)
    n_float = n - n_exact
    s = rng.uniform(0, float(D), n_float)
    th = rng.uniform(lo + 1e-9, hi - 1e-9, n_float)
    ref = ref_float(spec, s, th)
    band = _band_float(spec, s, th, ref)
    stats.sets += 1
    stats.nonempty_sets += bool(np.any(ref))
    stats.inside += int(np.sum(ref))
    for i in range(n_float):
        m = X.contains(float(s[i]), float(th[i]), ops=OPS, band=False)
        stats.points += 1
        if band[i]:
            stats.band += 1
            stats.unknown_in_band += m.truth is Tri.UNKNOWN
            continue
        if m.truth is Tri.UNKNOWN:
            stats.unknown_outside += 1
            continue
        assert (m.truth is Tri.YES) == bool(ref[i]), (spec, X, s[i], th[i], m, ref[i])
        stats.checked += 1
    hs = _special_headings(side)
    for i in range(n_exact):
        h = hs[int(rng.integers(len(hs)))]
        sv = float(rng.uniform(0, float(D)))
        r0, inband = _ref_exact_band(spec, sv, h)
        m = X.contains(sv, h, ops=OPS, band=False)
        stats.points += 1
        stats.exact_points += 1
        if inband:
            stats.band += 1
            stats.unknown_in_band += m.truth is Tri.UNKNOWN
            continue
        if m.truth is Tri.UNKNOWN:
            # an exact heading can carry a whole line of measure-zero coincidences (a turn that
            # ends exactly on the side it entered through, at the reflection of the command),
            # which CellMap.forward leaves undecided and the simulator snaps: counted, bounded
            stats.coincidences += 1
            continue
        assert (m.truth is Tri.YES) == r0, (spec, X, sv, h, m, r0)
        stats.exact_inside += r0
        stats.checked += 1


def _settings(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much])


def _check_stats(stats: Stats, want: int):
    assert stats.checked >= want, stats
    assert stats.band <= MAX_BAND_SHARE * stats.points, stats
    assert stats.coincidences <= 0.25 * max(stats.exact_points, 1), stats
    assert stats.unknown_outside <= 2 + 0.001 * stats.points, stats


# ---------------------------------------------------------------------------
# properties (hypothesis); fast tier ~1,000 points per property, slow tier >= 10,000 compared
# ---------------------------------------------------------------------------

FAST = dict(examples=8, points=125)
SLOW = dict(examples=40, points=255)  # 10,200 points: >= 10,000 compared after band / coincidence points


def _is_subset(X, Y):
    """Certified X ⊆ Y (canonical form first, then subdivision); never NO for a true inclusion."""
    v = S.is_subset(X, Y, tol=2.0**-6, max_evals=3000)
    return v


def _prop_intersection(examples, points):
    stats = Stats()

    @_settings(examples)
    @given(st.data())
    def run(data):
        side = data.draw(sides)
        # unions of two random sets each; B shares A's first part, so that A ∩ B is not empty
        # whenever that part is not (independent draws left most intersections empty)
        sa = ("or", side, data.draw(set_specs(side, 2)), data.draw(set_specs(side, 2)))
        sb = ("or", side, sa[2], data.draw(set_specs(side, 2)))
        A, B = build(sa), build(sb)
        AB = A & B
        assert _is_subset(AB, A).truth is Tri.YES and _is_subset(AB, B).truth is Tri.YES
        seed = data.draw(st.integers(0, 2**31))
        check_membership(("and", side, sa, sb), AB, points, seed, stats)
        # pointwise: A∩B YES implies A YES; A NO implies A∩B NO
        rng = np.random.default_rng(seed + 1)
        lo, hi = _rad_range(side)
        for s, th in zip(rng.uniform(0, 10, 20), rng.uniform(lo + 1e-9, hi - 1e-9, 20)):
            a, ab = A.contains(s, th, ops=OPS).truth, AB.contains(s, th, ops=OPS).truth
            assert not (ab is Tri.YES and a is Tri.NO)

    run()
    return stats


def _prop_union(examples, points):
    stats = Stats()

    @_settings(examples)
    @given(st.data())
    def run(data):
        side = data.draw(sides)
        sa, sb = data.draw(set_specs(side, 3)), data.draw(set_specs(side, 3))
        A, B = build(sa), build(sb)
        U = A | B
        assert _is_subset(A, U).truth is Tri.YES and _is_subset(B, U).truth is Tri.YES
        check_membership(("or", side, sa, sb), U, points, data.draw(st.integers(0, 2**31)), stats)

    run()
    return stats


def _prop_difference(examples, points):
    stats = Stats()

    @_settings(examples)
    @given(st.data())
    def run(data):
        side = data.draw(sides)
        sa, sb = data.draw(set_specs(side, 3)), data.draw(set_specs(side, 3))
        A, B = build(sa), build(sb)
        Dd = A - B
        assert S.is_empty(Dd & B).truth is Tri.YES
        assert (Dd & B).is_trivially_empty()
        check_membership(("diff", side, sa, sb), Dd, points, data.draw(st.integers(0, 2**31)), stats)

    run()
    return stats


def _prop_idempotence(examples, points):
    stats = Stats()

    @_settings(examples)
    @given(st.data())
    def run(data):
        side = data.draw(sides)
        sa, sb = data.draw(set_specs(side, 3)), data.draw(set_specs(side, 3))
        A, B = build(sa), build(sb)
        assert (A | A) is A and (A & A) is A and (A - A).is_trivially_empty()
        # absorption: structural in the canonical form, or certified by subdivision (never refuted)
        for X in (A | (A & B), A & (A | B)):
            if X is not A:
                assert S.is_equal(X, A, tol=2.0**-6, max_evals=3000).truth is not Tri.NO
        assert ~~A is A
        assert build(sa) is A  # canonical and interned: rebuilding gives the same object
        check_membership(("or", side, sa, sa), A | A, points, data.draw(st.integers(0, 2**31)), stats)

    run()
    return stats


def _prop_preimage(examples, points):
    """Membership of random sets (preimages under pieces and whole cells, of unions, ...)
    against forward evaluation of the composed maps."""
    stats = Stats()

    @_settings(examples)
    @given(st.data())
    def run(data):
        side = data.draw(sides)
        spec = data.draw(set_specs(side, 3))
        check_membership(spec, build(spec), points, data.draw(st.integers(0, 2**31)), stats, exact_share=0.2)

    run()
    return stats


PROPS = {"intersection": _prop_intersection, "union": _prop_union, "difference": _prop_difference,
         "idempotence": _prop_idempotence, "preimage": _prop_preimage}


@pytest.mark.parametrize("name", sorted(PROPS))
def test_property_fast(name):
    stats = PROPS[name](**FAST)
    _check_stats(stats, int(0.98 * FAST["examples"] * FAST["points"]))
    print(name, stats)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PROPS))
def test_property_10k(name):
    stats = PROPS[name](**SLOW)
    _check_stats(stats, 10_000)
    print(name, stats)
    assert stats.inside >= 0.03 * stats.points and stats.nonempty_sets >= stats.sets // 2, stats


# ---------------------------------------------------------------------------
# canonical form and the exact algebra
# ---------------------------------------------------------------------------

def test_frozen_interned_and_merges():
    cm = POOL[1]
    p = live_pieces(1, Side.S)[0]
    eb = S.exit_border(p)
    A = BorderSet.box(eb, 1, 5, 10, 40)
    B = BorderSet.box(eb, 3, 8, 20, 60)
    pa, pb = S.preimage(p, A), S.preimage(p, B)
    # preimages under one piece merge exactly: Pre(P, A) ∪ Pre(P, B) = Pre(P, A ∪ B)
    assert (pa | pb) is S.preimage(p, A | B)
    assert (pa & pb) is S.preimage(p, A & B)
    assert (pa - pb) is S.preimage(p, A - B)
    # boxes: exact range merges
    assert (A & B) is BorderSet.box(eb, 3, 5, 20, 40)
    with pytest.raises(AttributeError):
        A.region = None
    # two pieces of one cell and side are disjoint (same turn)
    ps = [q for q in cm.pieces(Side.S) if q.key.turn == "R" and q.key.kind != "S"]
    assert (S.piece_domain(ps[0]) & S.piece_domain(ps[1])).is_trivially_empty()


def test_left_and_right_pieces_meet_on_the_tie_line():
    """Under tie = "both" a left and a right piece share the tie line: their intersection is not
    empty (a witness on the tie line), though of measure zero."""
    cm = CellMap(D, 2, 300)  # entry S: heading 120 is a tie; left: chord back south, right: RS south
    L = next(p for p in cm.pieces(Side.S) if str(p.key) == "S:L->S")
    R = next(p for p in cm.pieces(Side.S) if str(p.key) == "S:RS->S")
    X = S.piece_domain(L) & S.piece_domain(R)
    assert not X.is_trivially_empty()
    v = S.is_empty(X, tol=2.0**-8, max_evals=4000)
    assert v.truth is Tri.NO and v.witness[1] == 120 and 2 * math.sqrt(3) < v.witness[0] < 5.4
    s, h = v.witness
    assert X.contains(s, h).truth is Tri.YES
    assert S.area(X, rel_tol=2e-3).upper <= 2e-3 * 10 * math.pi * 1.01  # measure zero
    # under tie = "left" they are disjoint, structurally
    cm2 = CellMap(D, 2, 300, Tie.LEFT)
    L2, R2 = (next(p for p in cm2.pieces(Side.S) if p.key == q.key) for q in (L, R))
    assert (S.piece_domain(L2) & S.piece_domain(R2)).is_trivially_empty()


# ---------------------------------------------------------------------------
# 1-D parts: exact intersections with closed-form answers
# ---------------------------------------------------------------------------

B_S = Border(Side.S, D)


def test_segments_intersect_exactly():
    a = BorderSet.segment(B_S, 60, Fraction(1, 3), 7)
    b = BorderSet.segment(B_S, 60, 2, Fraction(95, 10))
    c = BorderSet.segment(B_S, Fraction(601, 10), 0, 10)
    ab = a & b
    seg = S.segments(ab, 60)
    assert seg.exact and seg.inner == P.closed(Fraction(2), Fraction(7))
    assert (a | b).line(60) is Fm.srange(D, P.closed(Fraction(1, 3), Fraction(95, 10)))
    assert (a & c).is_trivially_empty()  # different headings
    assert S.segments(a - b, 60).inner == P.closedopen(Fraction(1, 3), Fraction(2))
    # a segment against a box: exact, closed boxes keep their ends
    box = BorderSet.box(B_S, 3, 8, 50, 70)
    seg = S.segments(a & box, 60)
    assert seg.exact and seg.inner == P.closed(Fraction(3), Fraction(7))
    assert (a & BorderSet.box(B_S, 3, 8, 61, 70)).is_trivially_empty()
    # membership: on the line exactly, nothing at a numeric heading next to it
    assert (a & box).contains(5, 60).truth is Tri.YES
    assert (a & box).contains(5, math.radians(60.0000001)).truth is Tri.NO
    assert (a & box).contains(Fraction(7) + Fraction(1, 10**30), 60).truth is Tri.NO
    # complement of a line set keeps the line exact
    na = ~a
    assert na.contains(5, 60).truth is Tri.NO and na.contains(8, 60).truth is Tri.YES
    assert na.contains(5, math.radians(60.5)).truth is Tri.YES


def _ls_cell():
    """d = 10, r = 8, command north: from the south side at 60 deg a left turn of 30 deg, which
    ends at x = s + r (1 - sin 60) -- inside the cell (then north, LS->N) while
    s < s* = d - r + r sin 60 = 2 + 4 sqrt(3), else the path leaves east first (L->E)."""
    cm = CellMap(D, 8, 90)
    ls_n = next(p for p in cm.pieces(Side.S) if str(p.key) == "S:LS->N")
    l_e = next(p for p in cm.pieces(Side.S) if str(p.key) == "S:L->E")
    with mp.workdps(50):
        s_star = 2 + 4 * mp.sqrt(3)
    return cm, ls_n, l_e, s_star


def test_segment_against_piece_domain_closed_form():
    cm, ls_n, l_e, s_star = _ls_cell()
    line = BorderSet.segment(B_S, 60, 1, 10)
    for piece, inside_is_low in ((ls_n, True), (l_e, False)):
        X = line & S.piece_domain(piece)
        seg = S.segments(X, 60, tol=2.0**-80)
        gap = seg.outer - seg.inner
        assert len(list(gap)) == 1
        g = next(iter(gap))
        with mp.workdps(50):
            assert mp.mpf(g.lower.numerator) / g.lower.denominator <= s_star <= mp.mpf(g.upper.numerator) / g.upper.denominator
        assert float(g.upper - g.lower) <= 2 * 2.0**-80 * 10 * 1.01
        # the exact data end stays exact
        if inside_is_low:
            assert Fraction(1) in seg.inner and seg.inner.lower == 1
        else:
            assert seg.inner.upper == 10 and seg.inner.right is P.CLOSED
        # membership on both sides of s*, 1e-20 away
        with mp.workdps(50):
            lo_pt, hi_pt = (Fraction(int(s_star * 10**25) + k, 10**25) for k in (-10**5, 10**5))
        a, b = X.contains(lo_pt, 60).truth, X.contains(hi_pt, 60).truth
        assert (a, b) == ((Tri.YES, Tri.NO) if inside_is_low else (Tri.NO, Tri.YES))


def test_straight_line_preimage_and_line_intersection():
    """The straight piece: {90} x [2, 5] on the next border pulls back to {90} x [2, 5] (north,
    same s); intersected with {90} x [3, 7] it is {90} x [3, 5] -- the 3 exact (a datum), the 5
    known to the bisection tolerance."""
    cm = CellMap(D, 8, 90)
    nxt = Border(Side.S, D)  # exit N leads into the next cell's south side
    T = BorderSet.segment(nxt, 90, 2, 5)
    X = S.preimage_cell(cm, Side.S, {Side.N: T})
    assert X.headings == (Fraction(90),)
    seg = S.segments(X, 90, tol=2.0**-60)
    assert seg.inner.lower >= 2 and seg.inner.upper <= 5 and seg.outer.lower <= 2 and seg.outer.upper >= 5
    assert float(seg.gap) <= 4 * 2.0**-60 * 10 * 1.01  # at most 2 tol d per end
    Y = X & BorderSet.segment(B_S, 90, 3, 7)
    seg = S.segments(Y, 90)
    assert seg.inner.lower == 3 and seg.inner.left is P.CLOSED and seg.outer.lower == 3
    assert abs(float(seg.inner.upper) - 5) < 1e-15 and abs(float(seg.outer.upper) - 5) < 1e-15
    assert Y.contains(4, 90).truth is Tri.YES and Y.contains(Fraction(29, 10), 90).truth is Tri.NO
    assert Y.contains(4, math.radians(90.0) + 1e-9).truth is Tri.NO
    assert S.is_empty(Y).truth is Tri.NO



def test_isolated_point_on_a_line_is_not_called_empty():
    """{90} x [5, 5] ∩ pre_S({90} x [2, 5]) is the single configuration (5, 90°): straight north
    from x = 5 leaves at x = 5, the closed end of the target segment.  Its computed exit is only
    an enclosure of 5, so the point stays undecided -- and an undecided point of length 0 must
    not let is_empty answer YES."""
    cm = CellMap(D, 8, 90)
    X = S.preimage_cell(cm, Side.S, {Side.N: BorderSet.segment(Border(Side.S, D), 90, 2, 5)})
    Y = X & BorderSet.segment(B_S, 90, 5, 5)
    (c,) = _passages(cm, Side.S, 5.0, Fraction(90))
    assert c.exit_side is Side.N and c.x == 5 and c.heading == 90  # the reference: in the set
    assert Y.contains(5, 90).truth is not Tri.NO
    seg = S.segments(Y, 90)
    assert Fraction(5) in seg.outer and seg.inner.empty
    assert S.is_empty(Y).truth is not Tri.YES
    assert S.is_subset(Y, BorderSet.empty(B_S)).truth is not Tri.YES


def test_rational_positions_at_range_ends_are_exact():
    """A non-dyadic s-range end (1/3) is exact data: membership there is decided, and segments()
    keeps it exactly even when the line formula also has a preimage atom."""
    _, ls_n, _, _ = _ls_cell()
    third = Fraction(1, 3)
    a = BorderSet.segment(B_S, 60, third, 7)
    assert a.contains(third, 60).truth is Tri.YES
    assert a.contains(third - Fraction(1, 10**40), 60).truth is Tri.NO
    box = BorderSet.box(B_S, third, 7, Fraction(100, 3), 70)
    assert box.contains(third, 50).truth is Tri.YES and box.contains(5, Fraction(100, 3)).truth is Tri.YES
    assert box.contains(third - Fraction(1, 10**40), 50).truth is Tri.NO
    # s* = 2 + 4 sqrt 3 lies in (1/3, 10): on the line the set is [1/3, s*), the 1/3 exact
    seg = S.segments(BorderSet.segment(B_S, 60, third, 10) & S.piece_domain(ls_n), 60, tol=2.0**-40)
    assert seg.inner.lower == third and seg.inner.left is P.CLOSED
    assert seg.outer.lower == third and seg.outer.left is P.CLOSED
    s_star = 2 + 4 * math.sqrt(3)
    assert len(list(seg.inner)) == 1 and abs(float(seg.inner.upper) - s_star) < 1e-9
    assert abs(float(seg.outer.upper) - s_star) < 1e-9 and float(seg.gap) <= 2 * 2.0**-40 * 10 * 1.01

def test_cs_preimage_is_the_band_between_level_curves():
    """LS->N with command north exits at x = s + r (1 - sin θ) with heading exactly 90; the
    preimage of the segment {90} x [4, 6] of the next border is {4 <= s + r (1 - sin θ) <= 6}
    inside the piece."""
    cm, ls_n, _, _ = _ls_cell()
    T = BorderSet.segment(Border(Side.S, D), 90, 4, 6)
    X = S.preimage(ls_n, T)
    dom = S.piece_domain(ls_n)
    rng = np.random.default_rng(3)
    lo, hi = _rad_range(Side.S)
    n = checked = 0
    for s, th in zip(rng.uniform(0, 10, 1500), rng.uniform(lo, hi, 1500)):
        x_exit = s + 8 * (1 - math.sin(th))
        in_dom = dom.contains(float(s), float(th)).truth
        if in_dom is not Tri.YES or min(abs(x_exit - 4), abs(x_exit - 6)) < 1e-9:
            continue
        want = 4 <= x_exit <= 6
        assert (X.contains(float(s), float(th)).truth is Tri.YES) == want
        n += want
        checked += 1
    assert checked > 200 and n > 20
    # the boundary curves of the band are the level curves of the ends 4 and 6
    names = {c.name for c in S.boundary_curves(X) if c.origin == "level"}
    assert names == {"S:LS->N: level of exit 4", "S:LS->N: level of exit 6"}
    for c in S.boundary_curves(X):
        if c.origin == "level":
            e = 4 if c.name.endswith("4") else 6
            for pts in c.points(50):
                for s, th in pts:
                    assert abs(s + 8 * (1 - math.sin(th)) - e) < 1e-9


def test_ties_straight_and_chords_against_the_simulator():
    """Exact headings: a tie (command 270 entering from the south at 90, both turns), straight
    flight, and a chord back through the entry side (exact reflected heading) against the
    reference simulator on the exact line."""
    cases = []
    # tie: command 300 entering from the south at 120; left: a chord back south (exact heading
    # 240 there), right: a turn to 300 then straight, south or east
    tie_cell = CellMap(D, 2, 300)
    targets = {Side.E: BorderSet.full(Border(Side.W, D)), Side.S: BorderSet.box(Border(Side.N, D), 0, 3, 181, 359)}
    cases.append((tie_cell, targets, Fraction(120)))
    tie_left = CellMap(D, 2, 300, Tie.LEFT)
    cases.append((tie_left, targets, Fraction(120)))
    # chord: command 250, r = 2: from 60 deg the right turn returns to the south side at 300 deg
    chord = CellMap(D, 2, 250)
    cases.append((chord, {Side.S: BorderSet.segment(Border(Side.N, D), 300, 5, 9)}, Fraction(60)))
    # straight: command 90 from the south, target box on the next border
    straight = CellMap(D, 8, 90)
    cases.append((straight, {Side.N: BorderSet.box(Border(Side.S, D), 2, 6, 80, 100)}, Fraction(90)))
    rng = np.random.default_rng(7)
    for cm, tg, h in cases:
        X = S.preimage_cell(cm, Side.S, tg)
        yes = no = 0
        for s in rng.uniform(0, 10, 150):
            s = float(s)
            passages = _passages(cm, Side.S, s, h)
            want = False
            for c in passages:
                t = tg.get(c.exit_side)
                if t is None:
                    continue
                s1, h1 = _exit_point(c, c.exit_side)
                m = t.contains(min(max(s1, 0.0), 10.0), h1 if isinstance(h1, Fraction) else float(h1)).truth
                want |= m is Tri.YES
            got = X.contains(s, h).truth
            if got is Tri.UNKNOWN:
                continue
            assert (got is Tri.YES) == want, (cm, s, h, passages)
            yes += want
            no += not want
        assert yes > 10 and no > 10, (cm, yes, no)


# ---------------------------------------------------------------------------
# area, polygons, membership bands, crossings
# ---------------------------------------------------------------------------

#: z-score bound of the Monte Carlo check: P(|Z| > 4.5) < 7e-6 per comparison
Z = 4.5


def _area_vs_mc(spec, n_mc, rel_tol, seed):
    X = build(spec)
    side = spec[1]
    lo, hi = _rad_range(side)
    a = S.area(X, rel_tol=rel_tol)  # vectorised box classification (VECINT)
    rng = np.random.default_rng(seed)
    s, th = rng.uniform(0, 10, n_mc), rng.uniform(lo, hi, n_mc)
    p = float(np.mean(ref_float(spec, s, th)))
    total = 10 * math.pi
    est = p * total
    sigma = total * math.sqrt(max(p * (1 - p), 1 / n_mc) / n_mc)
    assert a.lower - Z * sigma <= est <= a.upper + Z * sigma, (spec, a, est, sigma)
    assert a.upper - a.lower <= rel_tol * total * 1.01 + 1e-12 or a.evals >= 400_000
    return a, est, sigma


def _area_specs(n, seed):
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        side = rng.choice(SIDES)
        ci = rng.randrange(len(POOL))
        ps = live_pieces(ci, side)
        if not ps:
            continue
        p = rng.choice(ps)
        kind = rng.choice(["dom", "pre", "or"])
        if kind == "dom":
            out.append(("dom", side, ci, p.key))
        elif kind == "pre":
            ex = p.key.exit.opposite
            cj = rng.randrange(len(POOL))
            qs = live_pieces(cj, ex)
            if not qs:
                continue
            out.append(("pre", side, ci, p.key, ("dom", ex, cj, rng.choice(qs).key)))
        else:
            lo, hi = HEADING_RANGE_DEG[side]
            out.append(("or", side, ("dom", side, ci, p.key),
                        ("box", side, Fraction(rng.randrange(50), 10), Fraction(50 + rng.randrange(50), 10),
                         Fraction(lo + 10), Fraction(lo + 90))))
    return out


def test_area_vs_monte_carlo_fast():
    for spec in _area_specs(2, seed=1):
        _area_vs_mc(spec, 20_000, 2e-2, seed=5)


@pytest.mark.slow
def test_area_vs_monte_carlo_slow():
    for k, spec in enumerate(_area_specs(10, seed=2)):
        _area_vs_mc(spec, 200_000, 5e-3, seed=10 + k)


def test_area_of_a_box_is_exact_up_to_the_tolerance():
    X = BorderSet.box(B_S, 2, 7, 30, 75)  # 5 m x 45 deg
    a = S.area(X, rel_tol=1e-6)
    assert a.lower <= 5 * math.radians(45) <= a.upper and a.upper - a.lower < 1e-4


def test_polygons_inner_outer_and_raster():
    shapely = pytest.importorskip("shapely")
    spec = ("or", Side.S, ("dom", Side.S, 1, live_pieces(1, Side.S)[0].key),
            ("box", Side.S, Fraction(2), Fraction(6), Fraction(30), Fraction(120)))
    X = build(spec)
    pg = S.polygons(X, tol=2.0**-7)
    assert pg.inner.within(pg.outer)
    a = S.area(X, rel_tol=1e-2)
    # the scalar rigorous backend (flint balls / mpmath) gives a consistent enclosure
    b = S.area(X, rel_tol=5e-2, ops=OPS)
    assert max(a.lower, b.lower) <= min(a.upper, b.upper)
    assert pg.inner.area <= a.upper + 1e-9 and pg.outer.area >= a.lower - 1e-9
    rng = np.random.default_rng(1)
    lo, hi = _rad_range(Side.S)
    s, th = rng.uniform(0, 10, 5000), rng.uniform(lo, hi, 5000)
    ref = ref_float(spec, s, th)
    band = _band_float(spec, s, th, ref)
    pts = shapely.points(s, th)
    in_inner = shapely.contains(pg.inner, pts)
    in_outer = shapely.intersects(pg.outer, pts)
    assert not np.any(in_inner & ~ref & ~band)
    assert not np.any(~in_outer & ref & ~band)
    assert (pg.outer.area - pg.inner.area) < 0.2 * pg.outer.area


def test_membership_band_is_certified():
    """At low precision a point 1e-17 from the boundary is undecided; the band reported is
    certified (a member and a non-member were found within it) and small."""
    _, ls_n, _, s_star = _ls_cell()
    X = S.piece_domain(ls_n)
    s = float(s_star)
    th = math.radians(60)
    low = IntervalOps(53)
    m = X.contains(s, th, ops=low, escalate=0)
    assert m.truth is Tri.UNKNOWN and m.band is not None and m.band[0] <= 10 * 2.0**-30, m
    hi = X.contains(s, th, ops=OPS)
    assert hi.truth is not Tri.UNKNOWN


def test_crossings_closed_form():
    """turn_on_E (u = d + r sin θ - r) meets tangent_N (cos θ = (d - r)/r) at
    (2 + 2 sqrt 15, acos 1/4) for d = 10, r = 8 (entry south, command north, left turns)."""
    _, ls_n, _, _ = _ls_cell()
    fam = {c.family: c for c in ls_n.boundary}
    out = S.crossings(fam["turn_on_E"], fam["tangent_N"], (0, 10, 0.01, math.pi - 0.01), ops=OPS)
    uniq = [c for c in out if c.unique]
    assert len(uniq) == 1 and not [c for c in out if not c.unique]
    c = uniq[0]
    with mp.workdps(60):
        s_true, t_true = 2 + 2 * mp.sqrt(15), mp.acos(mp.mpf(1) / 4)
        assert mp.mpf(c.s[0].numerator) / c.s[0].denominator <= s_true <= mp.mpf(c.s[1].numerator) / c.s[1].denominator
        assert mp.mpf(c.theta[0].numerator) / c.theta[0].denominator <= t_true <= mp.mpf(c.theta[1].numerator) / c.theta[1].denominator
    assert c.width < 1e-24
    # a vertical line s = 3 against turn_on_E: sin θ = 1/8, two crossings
    X = BorderSet.box(B_S, 3, 9, 1, 179) & S.piece_domain(ls_n)
    line = next(k for k in S.boundary_curves(X) if k.name == "s = 3")
    out = [k for k in S.crossings(line, fam["turn_on_E"], (0, 10, 0.01, math.pi - 0.01), ops=OPS) if k.unique]
    got = sorted(k.mid[1] for k in out)
    assert len(got) == 2 and abs(got[0] - math.asin(1 / 8)) < 1e-14 and abs(got[1] - (math.pi - math.asin(1 / 8))) < 1e-14


def test_preimage_curves_compose_inverse_and_exit():
    """The parametric preimage of a target boundary curve under a C piece maps forward onto it."""
    from vfexact.arith import FLOAT

    p = next(q for q in live_pieces(1, Side.S) if q.key.kind == "C")
    eb = S.exit_border(p)
    T = BorderSet.box(eb, 3, 8, -60, 60)
    X = S.preimage(p, T)
    curves = [c for c in S.boundary_curves(X) if c.origin == "preimage"]
    assert {c.name.split("[")[1].rstrip("]") for c in curves} >= {"s = 3", "s = 8"}
    checked = 0
    for c in curves:
        for pts in c.points(80):
            if not len(pts):
                continue
            s1, th1 = p.exit(pts[:, 0], pts[:, 1], FLOAT)
            g = np.asarray(c.implicit(FLOAT, pts[:, 0], pts[:, 1]))
            assert np.all(np.abs(g) < 1e-6)
            checked += len(pts)
    assert checked > 20
    # a crossing of a preimage curve with a line θ = c is certified too, and maps onto s' = 3
    k = next(c for c in curves if c.name.endswith("[s = 3]"))
    pts = np.concatenate([q for q in k.points(200) if len(q)])
    s_mid, th_mid = pts[len(pts) // 2]
    c_deg = Fraction(round(math.degrees(th_mid) * 10), 10)
    lo = BorderSet.box(S.entry_border(p), 0, 10, c_deg, c_deg + 5)
    hline = next(c for c in S.boundary_curves(lo) if c.name == f"θ = {c_deg}°")
    box = (max(0.0, s_mid - 1), min(10.0, s_mid + 1), math.radians(float(c_deg)) - 0.05, math.radians(float(c_deg)) + 0.05)
    found = [cr for cr in S.crossings(k, hline, box, ops=OPS) if cr.unique]
    assert found
    for cr in found:
        s1, _ = p.exit(cr.mid[0], cr.mid[1], FLOAT)
        assert abs(float(s1) - 3) < 1e-9 and abs(cr.mid[1] - math.radians(float(c_deg))) < 1e-12
        assert cr.width < 1e-20


def test_union_of_100_random_pieces_stays_small():
    rng = random.Random(4)
    sets = []
    for _ in range(100):
        ci = rng.randrange(len(POOL))
        ps = live_pieces(ci, Side.S)
        if ps:
            p = rng.choice(ps)
            eb = S.exit_border(p)
            lo, _ = HEADING_RANGE_DEG[eb.side]
            a = rng.randrange(0, 60)
            sets.append(S.preimage(p, BorderSet.box(eb, Fraction(a, 10), Fraction(a + 40, 10), lo + 5, lo + 175)))
    U = BorderSet.union_all(sets)
    size = U.size()
    distinct = len({s.region.piece for s in sets})
    # one preimage atom per distinct piece, each over one merged box: at most 4 nodes per piece
    assert size["atoms"] <= distinct and size["nodes"] <= 4 * distinct + 1, size
    assert size["nodes"] < sum(x.size()["nodes"] for x in sets) / 3


def test_outer_and_inner_box_approximations():
    """approximate(): certified boxes around (outer) and inside (inner) a set, lines included."""
    spec = ("or", Side.S, ("pre", Side.S, 1, live_pieces(1, Side.S)[0].key,
                           ("box", live_pieces(1, Side.S)[0].key.exit.opposite, Fraction(1), Fraction(8),
                            *(Fraction(HEADING_RANGE_DEG[live_pieces(1, Side.S)[0].key.exit.opposite][0] + k)
                              for k in (20, 150)))),
            ("dom", Side.S, 3, live_pieces(3, Side.S)[0].key))
    X = build(spec) | BorderSet.segment(B_S, 60, 2, 5)
    outer = S.approximate(X, "outer", tol=2.0**-6)
    inner = S.approximate(X, "inner", tol=2.0**-6)
    assert outer.size()["boxes"] > 0 and inner.headings == outer.headings == (Fraction(60),)
    rng = np.random.default_rng(2)
    lo, hi = _rad_range(Side.S)
    s, th = rng.uniform(0, 10, 1500), rng.uniform(lo, hi, 1500)
    ref = ref_float(spec, s, th)
    band = _band_float(spec, s, th, ref)
    for i in range(len(s)):
        if band[i]:
            continue
        o = outer.contains(float(s[i]), float(th[i])).truth
        n = inner.contains(float(s[i]), float(th[i])).truth
        if ref[i]:
            assert o is Tri.YES
        else:
            assert n is Tri.NO
    assert outer.contains(3, 60).truth is Tri.YES and inner.contains(3, 60).truth is Tri.YES
    assert outer.contains(6, 60).truth is Tri.NO
    a_x, a_out, a_in = S.area(X, rel_tol=1e-2), S.area(outer, rel_tol=1e-2), S.area(inner, rel_tol=1e-2)
    assert a_in.lower - 1e-9 <= a_x.upper and a_x.lower <= a_out.upper + 1e-9


def test_side_of_a_boundary_curve():
    """{g > 0} for a piece's Θ curve (tangent_N: cos θ = (d - r)/r = 1/4 for d = 10, r = 8)."""
    _, ls_n, _, _ = _ls_cell()
    idx = next(i for i, c in enumerate(ls_n.boundary) if c.family == "tangent_N")
    ref = S.curve_ref(ls_n, idx)
    pos, negs = BorderSet.curve_side(B_S, ref, True), BorderSet.curve_side(B_S, ref, False)
    assert (pos & negs).is_trivially_empty()
    t_star = math.acos(0.25)  # g = -d + r cos θ + r: positive for θ < t_star
    assert pos.contains(5, t_star - 1e-9).truth is Tri.YES and pos.contains(5, t_star + 1e-9).truth is Tri.NO
    assert negs.contains(5, t_star + 1e-9).truth is Tri.YES
    a = S.area(pos, rel_tol=1e-4)
    assert a.lower <= 10 * t_star <= a.upper
    cr = [c for c in S.boundary_curves(pos)]
    assert len(cr) == 1 and cr[0].origin == "sign"
