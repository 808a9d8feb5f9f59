"""Turning-circle centre coordinates (docs/design-exact-sets.md, lemmas 1-6) against the reference simulator.

Every lemma is checked against ``vfexact.sim`` (closed-form arcs and
segments, float64 and mpmath) and, where it names a cell-map quantity,
against ``vfexact.cellmaps``: random cells with ``r < d``, ``r = d`` and
``r > d``, entries on all four sides, turns that complete inside the cell and
turns that leave still turning.  The counterexamples that limit the lemmas
as first stated are encoded as tests too (lemma 6: what a reversal does to
lines and circles).
"""

from __future__ import annotations

import math
import random
from fractions import Fraction

import mpmath
import pytest

from vfexact.arith import FLOAT
from vfexact.cellmaps import CellMap
from vfexact.geometry import HEADING_RANGE_DEG, Side, border_xy
from vfexact.scenario import CellKind, Scenario
from vfexact.sets import centres as C
from vfexact.sim import cell_exit, simulate

FP = mpmath.fp
SIDES = (Side.W, Side.S, Side.E, Side.N)
RATIOS = (Fraction(3, 10), Fraction(1, 2), Fraction(1), Fraction(8, 5), Fraction(4))  # r / d: < 1, = 1, > 1


def _report(what, **numbers):
    """The measured numbers of a lemma (shown with ``pytest -s``; docs/design-exact-sets.md quotes them)."""
    parts = (f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in numbers.items())
    print(f"\n[{what}] " + ", ".join(parts))


def _cells(rng, n):
    """n random cells (d, r, θc): every ratio of RATIOS, round and arbitrary commands."""
    out = []
    for k in range(n):
        d = Fraction(rng.choice([1, 10]))
        r = RATIOS[k % len(RATIOS)] * d
        tc = Fraction(rng.randrange(24) * 15) if rng.random() < 0.3 else Fraction(rng.randrange(360000), 1000)
        out.append((d, r, tc))
    return out


def _entry(rng, side, d):
    lo, hi = HEADING_RANGE_DEG[side]
    s = rng.uniform(0, float(d))
    th = math.radians(rng.uniform(lo, hi))
    return s, th


def _turn_of(tc, th):
    """'L' or 'R' for a float heading (radians) under command tc (degrees)."""
    e = (math.radians(float(tc)) - th) % (2 * math.pi)
    return "L" if e < math.pi else "R"


def _sg(turn):
    return 1 if turn == "L" else -1


def _raw_centre(x, y, th, turn, r):
    sg = _sg(turn)
    return x - sg * r * math.sin(th), y + sg * r * math.cos(th)


# ---------------------------------------------------------------------------
# Lemma 1: the chart (s, θ) -> c of one border and one turn is a bijection onto in_chart, inverse closed form
# ---------------------------------------------------------------------------


def test_chart_round_trip_all_sides_and_radii():
    rng = random.Random(1)
    worst, n = 0.0, 0
    for d, r, _ in _cells(rng, 10):
        for side in SIDES:
            for turn in "LR":
                for _ in range(40):
                    s, th = _entry(rng, side, d)
                    c = C.centre(side, s, th, turn, d, r, ctx=FP)
                    assert C.in_chart(side, *c, turn, d, r, ctx=FP)
                    s2, th2 = C.from_centre(side, *c, turn, d, r, ctx=FP)
                    worst = max(worst, abs(s2 - s) / float(d), abs(th2 - th))
                    n += 1
    _report("lemma 1: chart round trip", cases=n, max_err=worst)
    assert n == 3200 and worst < 1e-12, worst


def test_chart_image_is_exactly_in_chart():
    """Points of the band |b| < r between the end arcs are centres, points outside are not (exact, rational)."""
    rng = random.Random(2)
    for _ in range(400):
        d = Fraction(rng.choice([1, 10]))
        r = rng.choice(RATIOS) * d
        side, turn = rng.choice(SIDES), rng.choice("LR")
        cx = Fraction(rng.randrange(-3000, 3000), 100) * d / 10
        cy = Fraction(rng.randrange(-3000, 3000), 100) * d / 10
        exact = C.in_chart(side, cx, cy, turn, d, r)
        inter = C.in_chart(side, cx, cy, turn, d, r, ctx=mpmath.iv)
        assert inter in (exact, None)
        if exact:
            s, th = C.from_centre(side, cx, cy, turn, d, r, ctx=mpmath.mp)
            lo, hi = HEADING_RANGE_DEG[side]
            assert 0 <= s <= float(d) and math.radians(lo) < th < math.radians(hi)
            back = C.centre(side, s, th, turn, d, r, ctx=mpmath.mp)
            assert abs(back[0] - cx) + abs(back[1] - cy) < 1e-12 * (1 + float(r))


def test_chart_exact_at_axis_headings():
    """Headings on the axes give rational centres, and from_centre returns s exactly."""
    c = C.centre(Side.S, Fraction(7, 3), Fraction(90), "L", 10, 6)
    assert c == (Fraction(7, 3) - 6, Fraction(0))
    assert C.from_centre(Side.S, *c, "L", 10, 6) == (Fraction(7, 3), None)
    c = C.centre(Side.E, Fraction(2), Fraction(180), "R", 10, 4)  # entering west across the east side, turning right
    assert c == (Fraction(10), Fraction(6))
    assert C.from_centre(Side.E, *c, "R", 10, 4)[0] == 2


def test_segment_crossings_exact():
    seg = ((0, 0), (10, 0))
    F = Fraction
    assert C.segment_crossings(C.Circle(F(5), F(3), F(5), "c"), *seg) == [F(1, 10), F(9, 10)]
    assert C.segment_crossings(C.Line(F(1), F(0), F(7, 2), "x = 7/2"), *seg) == [F(7, 20)]
    assert C.segment_crossings(C.Line(F(0), F(1), F(0), "y = 0"), *seg) is None  # the segment lies on it
    assert C.segment_crossings(C.Line(F(0), F(1), F(1), "y = 1"), *seg) == []
    assert C.segment_crossings(C.Circle(F(5), F(6), F(5), "far"), *seg) == []
    with pytest.raises(ValueError):
        C.segment_crossings(C.Circle(F(5), F(1), F(2), "irrational"), *seg)  # t = (5 ± sqrt 3) / 10
    (t0, t1) = C.segment_crossings(C.Circle(F(5), F(1), F(2), "irrational"), *seg, ctx=mpmath.iv)
    assert (5 - mpmath.sqrt(3)) / 10 in t0 and (5 + mpmath.sqrt(3)) / 10 in t1


def test_chart_injective_counterexample_needs_inward_headings():
    """The injectivity proof needs the open inward half circle: with an outward heading it fails."""
    d, r = 10, 3
    c_in = C.centre(Side.S, 5, math.pi / 3, "L", d, r, ctx=FP)
    # the same circle crosses y = 0 a second time, moving out of the cell (heading -60 deg): same centre
    c_out = C.centre(Side.S, 5 - 2 * r * math.sin(math.pi / 3), -math.pi / 3, "L", d, r, ctx=FP)
    assert math.dist(c_in, c_out) < 1e-12


# ---------------------------------------------------------------------------
# Lemma 2: a C piece keeps the centre; lemma 6: a reversal maps it to 2p - c
# ---------------------------------------------------------------------------


def _exit_border(side_out, x, y, d):
    """(side, s, origin) of the directed border into the neighbour across ``side_out`` (local exit point)."""
    ox, oy = {Side.E: (d, 0), Side.W: (-d, 0), Side.N: (0, d), Side.S: (0, -d)}[side_out]
    s = y if side_out in (Side.E, Side.W) else x
    return side_out.opposite, s, (ox, oy)


def test_c_piece_keeps_the_centre_single_cells():
    """Entry centre = exit centre (same turn, neighbour's border chart, global coordinates) for every C exit."""
    rng = random.Random(3)
    worst, n, kinds = 0.0, 0, set()
    for d, r, tc in _cells(rng, 20):
        for side in SIDES:
            for _ in range(25):
                s, th = _entry(rng, side, d)
                x, y = border_xy(0, 0, side, s, float(d))
                (p,) = cell_exit(d, r, tc, "both", x, y, th)
                kinds.add((p.path_type, float(r / d) < 1, float(r / d) > 1))
                if p.path_type not in ("L", "R") or p.exit_side is None:
                    continue
                turn = p.path_type
                c0 = C.centre(side, s, th, turn, d, r, ctx=FP)
                side2, s2, org = _exit_border(p.exit_side, p.x, p.y, float(d))
                h2 = math.radians(float(p.heading)) if isinstance(p.heading, Fraction) else p.heading
                c1 = C.centre(side2, s2, h2, turn, d, r, origin=org, ctx=FP)
                worst = max(worst, math.dist(c0, c1) / float(d))
                n += 1
    # C and CS paths, left and right, with r < d and r > d all occurred
    assert {k[0] for k in kinds} == {"L", "R", "LS", "RS"}
    _report("lemma 2: C piece keeps the centre (float64)", cases=n, max_dist_over_d=worst)
    assert n > 600 and worst < 1e-12, (n, worst)


def test_c_piece_keeps_the_centre_at_50_digits():
    rng = random.Random(4)
    mp = mpmath.mp
    worst, n = mp.mpf(0), 0
    with mp.workdps(50):
        for d, r, tc in _cells(rng, 10):
            for side in SIDES:
                s = Fraction(rng.randrange(1, 1000), 1000) * d
                lo, hi = HEADING_RANGE_DEG[side]
                th = mp.radians(mp.mpf(rng.uniform(lo + 1, hi - 1)))
                x, y = border_xy(0, 0, side, mp.mpf(s.numerator) / s.denominator, mp.mpf(int(d)))
                (p,) = cell_exit(d, r, tc, "both", x, y, th, digits=50)
                if p.path_type not in ("L", "R") or p.exit_side is None:
                    continue
                c0 = C.centre(side, s, th, p.path_type, d, r, ctx=mp)
                side2, s2, org = _exit_border(p.exit_side, p.x, p.y, mp.mpf(int(d)))
                h2 = mp.radians(mp.mpf(p.heading.numerator) / p.heading.denominator) \
                    if isinstance(p.heading, Fraction) else p.heading
                c1 = C.centre(side2, s2, h2, p.path_type, d, r, origin=org, ctx=mp)
                worst = max(worst, abs(c0[0] - c1[0]) + abs(c0[1] - c1[1]))
                n += 1
    _report("lemma 2: C piece keeps the centre (50 digits)", cases=n, max_dist=float(worst))
    assert n >= 15 and worst < mp.mpf(10) ** -40, (n, worst)


def _random_map(rng, nx, ny, d, r):
    rows = []
    for j in range(ny):
        row = []
        for i in range(nx):
            if rng.random() < 0.08:
                row.append("#")
            else:
                row.append(Fraction(rng.randrange(3600), 10))
        rows.append(row)
    return Scenario.from_rows(rows, cell_size=d, turn_radius=r, outside="exit")


def _entry_side(piece, d):
    """The side of piece.cell its start point lies on (the border it entered through)."""
    i, j = piece.cell
    x, y = float(piece.start[0]) - i * d, float(piece.start[1]) - j * d
    for side, v in ((Side.W, x), (Side.E, d - x), (Side.S, y), (Side.N, d - y)):
        if abs(v) < 1e-12 * d:
            return side
    return None


def test_chains_same_direction_identity_and_reversal_reflection():
    """Along simulated trajectories: consecutive same-direction turning pieces share the centre exactly;
    after a reversal the new centre is reverse() of the old one (= 2p - c)."""
    rng = random.Random(5)
    worst_same, worst_rev, n_same, n_rev = 0.0, 0.0, 0, 0
    for k in range(10):
        d = 10
        r = float(RATIOS[k % len(RATIOS)]) * d
        sc = _random_map(rng, 6, 6, d, Fraction(r).limit_denominator(10))
        r = float(sc.r)
        for _ in range(18):
            x, y = rng.uniform(0, 60), rng.uniform(0, 60)
            if sc.kind(int(x // d), int(y // d)) is not CellKind.FREE:
                continue
            res = simulate(sc, x, y, rng.uniform(0, 2 * math.pi), max_steps=200)
            for a, b in zip(res.pieces, res.pieces[1:]):
                if a.kind not in ("L", "R") or b.sigma == 0:
                    continue  # the centre is only carried over from a turn that leaves still turning
                ta, tb = a.kind, "L" if b.sigma > 0 else "R"
                ca = _raw_centre(float(a.start[0]), float(a.start[1]), float(a.start[2]), ta, r)
                cb = _raw_centre(float(b.start[0]), float(b.start[1]), float(b.start[2]), tb, r)
                if ta == tb:
                    worst_same = max(worst_same, math.dist(ca, cb) / d)
                    n_same += 1
                else:
                    side = _entry_side(b, d)
                    if side is None:
                        continue  # through a vertex
                    i, j = b.cell
                    cr = C.reverse(side, *ca, ta, d, r, origin=(i * d, j * d), ctx=FP)
                    worst_rev = max(worst_rev, math.dist(cr, cb) / d)
                    n_rev += 1
    _report("lemmas 2 and 6: chains in simulated trajectories", same_direction=n_same, reversals=n_rev,
            max_same_over_d=worst_same, max_reversal_over_d=worst_rev)
    assert n_same > 100 and n_rev > 100, (n_same, n_rev)
    assert worst_same < 1e-12 and worst_rev < 1e-9, (worst_same, worst_rev)


def test_same_direction_loop_has_the_identity_return_map():
    """A 2 x 2 block whose commands stay ahead of a circle about its centre vertex: circles near it are periodic
    orbits of one turn direction (LOOP, safe); every piece of the orbit has the same centre (lemma 2)."""
    sc = Scenario.from_rows([[315, 225], [45, 135]], cell_size=10, turn_radius=6, outside="exit")
    rng = random.Random(17)
    n, worst, kinds = 0, 0.0, set()
    for _ in range(60):
        cx, cy = 10 + rng.uniform(-1, 1), 10 + rng.uniform(-1, 1)
        sg = rng.choice((1, -1))
        phi = rng.uniform(0, 2 * math.pi)
        res = simulate(sc, cx + sg * 6 * math.sin(phi), cy - sg * 6 * math.cos(phi), phi)
        assert res.outcome.value == "loop"
        kinds |= {p.kind for p in res.pieces}
        worst = max(worst, max(math.dist((cx, cy), (float(p.center[0]), float(p.center[1]))) for p in res.pieces))
        n += 1
    _report("lemma 2: same-direction loops", orbits=n, max_centre_drift=worst, kinds=sorted(kinds))
    assert kinds == {"L", "R"} and worst < 1e-12


# ---------------------------------------------------------------------------
# Lemma 3: inside one cell, the piece changes only on the lines and corner circles of arrangement()
# ---------------------------------------------------------------------------


def _label(side, c, turn, d, r, tc):
    """What happens to the entry with centre c: 'outside' the chart, else (turn kind, path types, exit sides)."""
    if not C.in_chart(side, *c, turn, d, r, ctx=FP):
        return "outside"
    s, th = C.from_centre(side, *c, turn, d, r, ctx=FP)
    x, y = border_xy(0, 0, side, min(max(s, 0.0), float(d)), float(d))
    out = cell_exit(d, r, tc, "both", x, y, th)
    if any(p.path_type[0] != turn for p in out):
        return "the cell turns the other way"  # this chart describes the other turn's entries
    return tuple((p.path_type, p.exit_sides) for p in out)


def _dist(curve, x, y):
    if isinstance(curve, C.Line):
        return abs(curve.value(x, y)) / math.hypot(curve.a, curve.b)
    return abs(math.hypot(x - curve.vx, y - curve.vy) - curve.rad)


def _change_points(rng, d, r, tc, side, turn, n_pairs, step):
    """Bisected points where the label changes between nearby centres; each with its label pair."""
    F = C.frame(side, float(d))
    out = []
    for _ in range(n_pairs):
        s, th = _entry(rng, side, d)
        c1 = C.centre(side, s, th, turn, d, r, ctx=FP)
        ang = rng.uniform(0, 2 * math.pi)
        c2 = (c1[0] + step * math.cos(ang), c1[1] + step * math.sin(ang))
        l1, l2 = _label(side, c1, turn, d, r, tc), _label(side, c2, turn, d, r, tc)
        if l1 == l2:
            continue
        a, b = 0.0, 1.0
        for _ in range(36):
            m = (a + b) / 2
            cm = (c1[0] + m * (c2[0] - c1[0]), c1[1] + m * (c2[1] - c1[1]))
            if _label(side, cm, turn, d, r, tc) == l1:
                a = m
            else:
                b = m
        m = (a + b) / 2
        out.append(((c1[0] + m * (c2[0] - c1[0]), c1[1] + m * (c2[1] - c1[1])), l1, l2))
    del F
    return out


@pytest.mark.parametrize("ratio", [Fraction(1, 2), Fraction(1), Fraction(8, 5)])
def test_piece_boundaries_are_arrangement_curves(ratio):
    rng = random.Random(int(ratio * 10))
    d = Fraction(10)
    r = ratio * d
    worst, n, labels = 0.0, 0, set()
    for tc in (Fraction(37), Fraction(90), Fraction(2005, 10), Fraction(3333, 10)):
        for side in SIDES:
            for turn in "LR":
                curves = C.arrangement(side, turn, tc, d, r, ctx=FP)
                for cstar, l1, l2 in _change_points(rng, d, r, tc, side, turn, 11, 0.08 * float(d)):
                    dist = min(_dist(cv, *cstar) for cv in curves)
                    best = min(curves, key=lambda cv: _dist(cv, *cstar))
                    labels.add(best.label.split(" (")[0].split(" along")[0])
                    worst = max(worst, dist / float(d))
                    n += 1
    _report(f"lemma 3: piece change points, r/d = {ratio}", cases=n, max_dist_over_d=worst, curves=sorted(labels))
    assert n > 60 and worst < 1e-9, (n, worst)
    # several kinds of curve carry changes (tangency, completion, corner circles, corner rays)
    assert len(labels) >= 4, labels


def _on_arrangement(curves, c, tol):
    return min(_dist(cv, *c) for cv in curves) < tol


def test_cellmaps_theta_curves_lie_on_the_arrangement():
    """Every Θ curve of vfexact.cellmaps (independently derived), mapped to centres, lies on arrangement()."""
    rng = random.Random(7)
    n, worst = 0, 0.0
    for d, r, tc in [(10, 5, Fraction(37)), (10, 10, Fraction(200)), (10, 16, Fraction(3333, 10)),
                     (1, Fraction(3, 10), Fraction(90)), (1, 4, Fraction(125))]:
        cell = CellMap(d, r, tc)
        for side in SIDES:
            for piece in cell.pieces(side):
                if piece.key.kind == "S":
                    continue
                curves = C.arrangement(side, piece.key.turn, tc, d, r, ctx=FP)
                lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
                for cv in piece.boundary:
                    if cv.parametric is None:
                        continue
                    for _ in range(6):
                        t = rng.uniform(0, float(d)) if cv.parameter == "s" else rng.uniform(lo, hi)
                        for s, th in cv.parametric(FLOAT, t):
                            s, th = float(s), float(th)
                            if not (math.isfinite(s) and math.isfinite(th)):
                                continue
                            th = lo + (th - lo) % (2 * math.pi)
                            if not (0 <= s <= d and lo < th < hi):
                                continue
                            if abs(float(cv.implicit(FLOAT, s, th))) > 1e-9:
                                continue  # not on the curve (a branch that does not exist there)
                            c = C.centre(side, s, th, piece.key.turn, d, r, ctx=FP)
                            worst = max(worst, min(_dist(k, *c) for k in curves) / float(d))
                            n += 1
    _report("lemma 3: cellmaps Theta curves in centre space", points=n, max_dist_over_d=worst)
    assert n > 500 and worst < 1e-9, (n, worst)


def test_interval_arrangement_and_chart_enclose_high_precision_values():
    """On mpmath.iv every coefficient of arrangement() and every centre encloses the 40-digit value."""
    mp, iv = mpmath.mp, mpmath.iv
    with mp.workdps(40):
        for side in SIDES:
            for turn in "LR":
                for tc in (Fraction(37), Fraction(3333, 10)):
                    hi = C.arrangement(side, turn, tc, 10, Fraction(32, 5), ctx=mp)
                    lo = C.arrangement(side, turn, tc, 10, Fraction(32, 5), ctx=iv)
                    for a, b in zip(hi, lo):
                        names = ("a", "b", "k") if isinstance(a, C.Line) else ("vx", "vy", "rad")
                        for nm in names:
                            assert getattr(a, nm) in iv.mpf(getattr(b, nm)), (a.label, nm)
                    c_hi = C.centre(side, Fraction(13, 7), tc + 90, turn, 10, Fraction(32, 5), ctx=mp)
                    c_lo = C.centre(side, Fraction(13, 7), tc + 90, turn, 10, Fraction(32, 5), ctx=iv)
                    assert c_hi[0] in c_lo[0] and c_hi[1] in c_lo[1]
                    assert c_lo[0].delta < 1e-12


# ---------------------------------------------------------------------------
# Lemma 4: the CS exit is affine in the centre; the preimage of an exit interval is a strip
# ---------------------------------------------------------------------------


def test_cs_exit_affine_against_sim_and_cellmaps():
    rng = random.Random(8)
    worst_sim, worst_level, n = 0.0, 0.0, 0
    for d, r, tc in _cells(rng, 25):
        cell = CellMap(d, r, tc)
        pieces = {str(p.key): p for side in SIDES for p in cell.pieces(side)}
        for side in SIDES:
            for _ in range(20):
                s, th = _entry(rng, side, d)
                x, y = border_xy(0, 0, side, s, float(d))
                (p,) = cell_exit(d, r, tc, "both", x, y, th)
                if p.path_type not in ("LS", "RS") or p.exit_side is None:
                    continue
                turn = p.path_type[0]
                c = C.centre(side, s, th, turn, d, r, ctx=FP)
                s2 = C.cs_exit_position(p.exit_side, *c, turn, tc, d, r, ctx=FP)
                s_sim = p.y if p.exit_side in (Side.E, Side.W) else p.x
                worst_sim = max(worst_sim, abs(s2 - s_sim) / float(d))
                piece = pieces[f"{side.value}:{p.path_type}->{p.exit_side.value}"]
                lev = float(piece.level(s, th, FLOAT))
                worst_level = max(worst_level, abs(lev - C.cs_level(*c, turn, tc, r, ctx=FP)) / float(d))
                n += 1
    _report("lemma 4: CS exit affine", cases=n, max_vs_sim_over_d=worst_sim, max_vs_cellmaps_level_over_d=worst_level)
    assert n > 400 and worst_sim < 1e-12 and worst_level < 1e-12, (n, worst_sim, worst_level)


def test_cs_exit_constant_of_the_design_note():
    """d = 10, r = 6, θc = 37°, left, east exit: s'' = -tan θc c_x + c_y + (d tan θc - r sec θc), const 0.0227."""
    k = C.cs_exit_position(Side.E, 0, 0, "L", Fraction(37), 10, 6, ctx=mpmath.mp)
    t = mpmath.tan(mpmath.radians(37))
    assert abs(k - (10 * t - 6 / mpmath.cos(mpmath.radians(37)))) < 1e-14
    assert abs(float(k) - 0.0227) < 5e-5
    # the slope in c_x is -tan θc and in c_y is 1
    k1 = C.cs_exit_position(Side.E, 1, 0, "L", Fraction(37), 10, 6, ctx=mpmath.mp)
    k2 = C.cs_exit_position(Side.E, 0, 1, "L", Fraction(37), 10, 6, ctx=mpmath.mp)
    assert abs((k1 - k) + t) < 1e-14 and abs((k2 - k) - 1) < 1e-14


def test_cs_exact_for_axis_commands():
    # θc = 90 (north), right turn from a centre, exit north: q = c + r n(θc) = (cx - r, cy), s'' = q_x
    assert C.cs_exit_position(Side.N, Fraction(7), Fraction(2), "R", 90, 10, 3) == 4
    assert C.cs_level(Fraction(7), Fraction(2), "R", 90, 3) == 4


# ---------------------------------------------------------------------------
# Lemma 5: exact-heading arrivals: centres on a segment; their fate changes at arrangement points
# ---------------------------------------------------------------------------


def test_exact_heading_segments_and_their_change_points():
    rng = random.Random(9)
    n, worst, n_tie, worst_t, n_inner = 0, 0.0, 0, 0.0, 0
    for d, r, tc in [(10, 6, Fraction(37)), (10, 10, Fraction(90)), (10, 16, Fraction(200)), (1, Fraction(1, 2), 300)]:
        for side in SIDES:
            lo, hi = HEADING_RANGE_DEG[side]
            for h in [Fraction(rng.randrange(lo * 10 + 1, hi * 10), 10) for _ in range(3)] + [Fraction(tc) + 180]:
                from vfexact.geometry import normalise_on_side
                h = normalise_on_side(side, Fraction(h))
                if not lo < h < hi or (tc - h) % 360 == 0:
                    continue
                e = (tc - h) % 360
                turns = "LR" if e == 180 else ("L" if e < 180 else "R")
                n_tie += e == 180
                for turn in turns:
                    (a0, a1) = C.heading_segment(side, h, turn, d, r, ctx=FP)
                    # the lines that contain the segment (its own heading line) say nothing about where on it
                    curves = [k for k in C.arrangement(side, turn, tc, d, r, ctx=FP)
                              if C.segment_crossings(k, a0, a1, ctx=FP) is not None]

                    def lab(s):
                        x, y = border_xy(0, 0, side, s, float(d))
                        out = cell_exit(d, r, tc, "both", x, y, h)
                        return tuple((p.path_type, p.exit_sides) for p in out if p.path_type[0] == turn)

                    grid = [float(d) * k / 28 for k in range(29)]
                    labs = [lab(u) for u in grid]
                    for u, v, la, lb in zip(grid, grid[1:], labs, labs[1:]):
                        if la == lb:
                            continue
                        a, b = u, v
                        for _ in range(30):
                            m = (a + b) / 2
                            if lab(m) == la:
                                a = m
                            else:
                                b = m
                        sm = (a + b) / 2
                        c = C.centre(side, sm, math.radians(float(h)), turn, d, r, ctx=FP)
                        t = sm / float(d)  # the centre lies on the segment a0 + t (a1 - a0)
                        seg = (a0[0] + t * (a1[0] - a0[0]), a0[1] + t * (a1[1] - a0[1]))
                        assert math.dist(c, seg) < 1e-12 * float(d)
                        worst = max(worst, min(_dist(k, *c) for k in curves) / float(d))
                        # and it is one of the segment's crossings with the arrangement (segment_crossings)
                        # (or an end of the segment: an entry at a corner, on the circles about the side's ends,
                        # which float64 may put just outside [0, 1])
                        ts = [0.0, 1.0] + [t for k in curves for t in (C.segment_crossings(k, a0, a1, ctx=FP) or [])]
                        worst_t = max(worst_t, min(abs(t - sm / float(d)) for t in ts))
                        n_inner += 0 < sm < float(d) * (1 - 1e-6) and sm > 1e-6 * float(d)
                        n += 1
    _report("lemma 5: change points at segment_crossings", inside_the_segment=n_inner, max_param_err=worst_t)
    assert worst_t < 1e-7 and n_inner > 20, (worst_t, n_inner)
    _report("lemma 5: exact-heading change points", cases=n, ties=n_tie, max_dist_over_d=worst)
    assert n > 20 and n_tie >= 4 and worst < 1e-7, (n, n_tie, worst)


# ---------------------------------------------------------------------------
# Lemma 6: what a reversal does to the curves of the next cell (refines "quartic")
# ---------------------------------------------------------------------------


def _reversal_setup(rng):
    d, r = 10.0, rng.choice([4.0, 10.0, 16.0])
    side = rng.choice(SIDES)
    turn = rng.choice("LR")  # the turn of the cell the vehicle comes from
    return d, r, side, turn


def _frame_ab(F, c):
    ax, ay = c[0] - F.o[0], c[1] - F.o[1]
    return ax * F.t[0] + ay * F.t[1], ax * F.m[0] + ay * F.m[1]


def test_reversal_is_an_involution_and_keeps_heading_segments():
    rng = random.Random(10)
    worst = 0.0
    for _ in range(300):
        d, r, side, turn = _reversal_setup(rng)
        s, th = _entry(rng, side, d)
        c = C.centre(side, s, th, turn, d, r, ctx=FP)
        other = "R" if turn == "L" else "L"
        c2 = C.reverse(side, *c, turn, d, r, ctx=FP)
        worst = max(worst, math.dist(c2, C.centre(side, s, th, other, d, r, ctx=FP)))
        worst = max(worst, math.dist(C.reverse(side, *c2, other, d, r, ctx=FP), c))
    assert worst < 1e-11


def test_reversal_pulls_lines_back_to_ellipse_arcs_not_quartics():
    """A line l.c' = k of the next chart pulls back through a reversal to the conic
    (l.c - k - 2 b (l.m))² = 4 (l.t)² (r² - b²): an ellipse when the line is not parallel to the side,
    the same line family when it is.  (The design note says quartic: too pessimistic for lines.)"""
    rng = random.Random(11)
    worst_conic, n_not_line = 0.0, 0
    for _ in range(200):
        d, r, side, turn = _reversal_setup(rng)
        other = "R" if turn == "L" else "L"
        F = C.frame(side, d)
        ang = rng.uniform(0, math.pi)
        l = (math.cos(ang), math.sin(ang))
        pts = []
        for _ in range(12):  # points of a line through a random centre of the next (reversed) chart
            s, th = _entry(rng, side, d)
            cp0 = C.centre(side, s, th, other, d, r, ctx=FP)
            break
        k = l[0] * cp0[0] + l[1] * cp0[1]
        dirv = (-l[1], l[0])
        for tt in [x * r / 6 for x in range(-12, 13)]:
            cp = (cp0[0] + tt * dirv[0], cp0[1] + tt * dirv[1])
            if C.in_chart(side, *cp, other, d, r, ctx=FP):
                pts.append(C.reverse(side, *cp, other, d, r, ctx=FP))
        lt = l[0] * F.t[0] + l[1] * F.t[1]
        lm = l[0] * F.m[0] + l[1] * F.m[1]
        for c in pts:
            _, b = _frame_ab(F, c)
            q = (l[0] * c[0] + l[1] * c[1] - k - 2 * b * lm) ** 2 - 4 * lt * lt * (r * r - b * b)
            worst_conic = max(worst_conic, abs(q) / (r * r))
        if len(pts) >= 3 and abs(lt) > 0.2:
            (x0, y0), (x1, y1), (x2, y2) = pts[0], pts[len(pts) // 2], pts[-1]
            if abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)) > 1e-6 * r * r:
                n_not_line += 1
    _report("lemma 6: lines through a reversal", max_conic_residual=worst_conic, lines_not_straight=n_not_line)
    assert worst_conic < 1e-9 and n_not_line > 50, (worst_conic, n_not_line)


def test_reversal_of_corner_circles():
    """A corner circle |c' - v| = r of the next chart pulls back to: for v an end of the reversal side, the
    circle |c - v| = r or the ellipse (a - a_v)² = 9 (r² - b²); for other corners a quartic that is no conic
    (five pulled-back points fix a conic; the sixth is off it)."""
    rng = random.Random(12)
    worst, n_end, n_quartic = 0.0, 0, 0
    for _ in range(60):
        d, r, side, turn = _reversal_setup(rng)
        other = "R" if turn == "L" else "L"
        F = C.frame(side, d)
        ends = [F.o, (F.o[0] + d * F.t[0], F.o[1] + d * F.t[1])]
        far = [(F.o[0] + d * F.m[0], F.o[1] + d * F.m[1])]
        for v in ends + far:
            pts = []
            for k in range(160):
                phi = 2 * math.pi * k / 160
                cp = (v[0] + r * math.cos(phi), v[1] + r * math.sin(phi))
                if C.in_chart(side, *cp, other, d, r, ctx=FP):
                    pts.append(C.reverse(side, *cp, other, d, r, ctx=FP))
            if len(pts) < 6:
                continue
            if v in ends:
                av, _ = _frame_ab(F, v)
                for c in pts:
                    a, b = _frame_ab(F, c)
                    on_circle = abs(math.dist(c, v) - r)
                    on_ellipse = abs((a - av) ** 2 - 9 * (r * r - b * b)) / (r * r)
                    worst = max(worst, min(on_circle / r, on_ellipse))
                n_end += 1
            else:
                sel = [pts[i * (len(pts) - 1) // 5] for i in range(6)]
                if _conic_residual(sel) > 1e-6:
                    n_quartic += 1
    _report("lemma 6: corner circles through a reversal", max_residual=worst, end_circles=n_end,
            not_conics=n_quartic)
    assert worst < 1e-9 and n_end > 40 and n_quartic > 10, (worst, n_end, n_quartic)


def _conic_residual(pts):
    """Relative residual of the 6th point in the conic through the first five (0 when all six are on a conic)."""
    import numpy as np

    sc = max(max(abs(x), abs(y)) for x, y in pts) or 1.0
    rows = [[(x / sc) ** 2, (x / sc) * (y / sc), (y / sc) ** 2, x / sc, y / sc, 1.0] for x, y in pts]
    M = np.array(rows)
    sv = np.linalg.svd(M, compute_uv=False)
    return sv[-1] / sv[0]


def test_vertical_reversal_chains_are_shears():
    """Reversals across vertical borders only: c_x is reflected, c_y shifted by a function of c_x alone, so a
    chain of them maps every curve to an explicit graph c_y = f(c_x) (checked on two-reversal chains)."""
    rng = random.Random(13)
    worst = 0.0
    d, r = 10.0, 16.0
    for _ in range(200):
        cx = rng.uniform(4, 6)  # circles crossing x = 10 and (after the first reversal) x = 20
        cy1, cy2 = rng.uniform(0, 10), rng.uniform(0, 10)
        out = []
        for cy in (cy1, cy2):
            c = (cx, cy)
            if not C.in_chart(Side.W, *c, "L", d, r, origin=(d, 0), ctx=FP):
                break
            c = C.reverse(Side.W, *c, "L", d, r, origin=(d, 0), ctx=FP)
            if not C.in_chart(Side.W, *c, "R", d, r, origin=(2 * d, 0), ctx=FP):
                break
            c = C.reverse(Side.W, *c, "R", d, r, origin=(2 * d, 0), ctx=FP)
            out.append((c, cy))
        if len(out) < 2:
            continue
        (c1, y1), (c2, y2) = out
        worst = max(worst, abs(c1[0] - c2[0]), abs((c1[1] - y1) - (c2[1] - y2)))
    assert worst < 1e-12


# ---------------------------------------------------------------------------
# Areas: ds dθ = dA(c) / sqrt(r² - b²), b the centre's distance coordinate from the side line
# ---------------------------------------------------------------------------


def test_chart_area_element():
    """|det ∂c/∂(s, θ)| = r sin(θ - low) = sqrt(r² - b²): areas in m·rad are ∫∫ dA / sqrt(r² - b²) in centre
    space."""
    rng = random.Random(14)
    worst = 0.0
    h = 1e-6
    for d, r, _ in _cells(rng, 10):
        for side in SIDES:
            F = C.frame(side, float(d))
            for turn in "LR":
                s, th = _entry(rng, side, d)
                c0 = C.centre(side, s, th, turn, d, r, ctx=FP)
                cs = C.centre(side, s + h, th, turn, d, r, ctx=FP)
                ct = C.centre(side, s, th + h, turn, d, r, ctx=FP)
                det = ((cs[0] - c0[0]) * (ct[1] - c0[1]) - (cs[1] - c0[1]) * (ct[0] - c0[0])) / (h * h)
                _, b = _frame_ab(F, c0)
                worst = max(worst, abs(abs(det) - math.sqrt(float(r) ** 2 - b * b)) / float(r))
    _report("areas: chart Jacobian", max_rel_err=worst)
    assert worst < 1e-5


def test_heading_error_zero_line_is_the_entry_sides_completion_line():
    """Exact: the centres of entries with heading θc are those whose turn completes at once, on the entry
    side's line (q = p), so the two arrangement lines coincide; the tie line does not coincide with any."""
    for tc in (0, 90, 180, 270):
        for side in SIDES:
            for turn in "LR":
                curves = C.arrangement(side, turn, tc, 10, 4)
                assert len(curves) == 22
                zero = next(c for c in curves if c.label.startswith("heading error 0"))
                done = next(c for c in curves if c.label == f"turn completes on side line {side.value}")
                assert zero.a * done.k == done.a * zero.k and zero.b * done.k == done.b * zero.k
                assert (zero.a, zero.b) in ((done.a, done.b), (-done.a, -done.b))


# ---------------------------------------------------------------------------
# The single-cell example (examples/single-cell): its west border set in centre coordinates
# ---------------------------------------------------------------------------


def _single_cell_west_unsafe(c, turn):
    """B on the west border of examples/single-cell (d = 1, r = 5, θc = 0, obstacle east) in centre coordinates.

    Right turns (θ in (0°, 90°)): the arc reaches x = 1 still turning (c_x >= 1) at height
    c_y + sqrt(r² - (c_x - 1)²) <= 1, i.e. outside the corner circle about (1, 1), below y = 1; or the
    turn completes first (c_x < 1: the completion line x = 1) and the straight part runs at height c_y + r
    <= 1 (the line through the corner).  Left turns are the mirror image in y = 1/2.
    """
    cx, cy = c
    if turn == "L":
        cy = 1 - cy
    if cx >= 1:
        return cy <= 1 and (cx - 1) ** 2 + (cy - 1) ** 2 >= 25
    return cy <= 1 - 5


def test_single_cell_west_border_in_centre_coordinates():
    import pathlib

    from vfexact.scenario import loads_scenario

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "single-cell" / "scenario.json"
    sc = loads_scenario(path.read_text())
    rng = random.Random(15)
    n, unsafe = 0, 0
    for _ in range(1500):
        s, th = rng.uniform(0, 1), math.radians(rng.uniform(-89.9, 89.9))
        if abs(th) < 1e-6:
            continue
        turn = "R" if th > 0 else "L"
        c = C.centre(Side.W, s, th, turn, 1, 5, ctx=FP)
        want = simulate(sc, 0.0, s, th).unsafe
        assert _single_cell_west_unsafe(c, turn) == want, (s, th, c)
        n += 1
        unsafe += want

    # its area in m·rad: ∫∫ dA / sqrt(r² - c_x²) (lemma 1, area element), twice the right-turn part
    mp = mpmath.mp
    with mp.workdps(20):
        r = mp.mpf(5)

        def length(cx):
            S = mp.sqrt(r * r - cx * cx)
            up = 1 - r if cx < 1 else 1 - mp.sqrt(r * r - (cx - 1) ** 2)
            return max(mp.mpf(0), min(1 - S, up) + S) / S

        area = 2 * mp.quad(length, [0, 1, 2, 3, 4, 5])
    _report("single-cell west border", configurations=n, unsafe=unsafe, area=float(area))
    assert 100 < unsafe < n - 100
    assert abs(area - mp.mpf("1.1044")) < 5e-5  # the closed form of examples/single-cell/README.md


def _west_unsafe(c, turn, d, r):
    """The single-cell west border set for any d, r (cell-local centre; see _single_cell_west_unsafe)."""
    cx, cy = c
    if turn == "L":
        cy = d - cy
    if cx >= d:
        return cy <= d and (cx - d) ** 2 + (cy - d) ** 2 >= r * r
    return cy + r <= d


@pytest.mark.parametrize("r", [Fraction(2, 5), Fraction(1), Fraction(5)])
def test_one_backward_step_in_centre_coordinates(r):
    """B into cell (0, 0) of the map [θA, 0, #] (d = 1, outside = exit), computed from B into (1, 0) by the
    centre-coordinate rules only: a C piece to the east keeps the centre when (1, 0) turns the same way and
    reverses it (reverse()) otherwise; a CS piece maps the centre affinely (cs_exit_position) to an exact
    heading θA on the next border.  Checked against simulate on the whole map, entries on all four sides."""
    from vfexact.geometry import normalise_on_side

    d = 1
    rng = random.Random(int(r * 10))
    n, seen = 0, {}
    for tA in (Fraction(30), Fraction(135), Fraction(200), Fraction(3171, 10), Fraction(0)):
        sc = Scenario.from_rows([[tA, 0, "#"]], cell_size=d, turn_radius=r, outside="exit")
        cell = CellMap(d, r, tA)
        for side in SIDES:
            for _ in range(30):
                s, th = _entry(rng, side, d)
                (br,) = cell.forward(side, s, th, FLOAT)
                key = br.piece
                c1 = None
                if key.exit is not Side.E:
                    kind, want = "leaves the map", False
                else:
                    turn = key.turn
                    c = C.centre(side, s, th, turn, d, r, ctx=FP)
                    if key.kind == "C":
                        turn1 = "R" if float(br.heading) > 0 else "L"  # (1, 0) commands 0
                        same = turn1 == turn
                        kind = "C, same turn" if same else "C, reversal"
                        c1 = c if same else C.reverse(Side.W, *c, turn, d, r, origin=(d, 0), ctx=FP)
                    else:
                        h = normalise_on_side(Side.W, tA)
                        s1 = C.cs_exit_position(Side.E, *c, turn, tA, d, r, ctx=FP)
                        if h == 0:
                            kind, want = "CS, then straight", True  # straight east into the obstacle
                        else:
                            kind, turn1 = "CS, then a turn", "R" if h > 0 else "L"
                            c1 = C.centre(Side.W, s1, h, turn1, d, r, origin=(d, 0), ctx=FP)
                    if c1 is not None:
                        want = _west_unsafe((c1[0] - d, c1[1]), turn1, d, float(r))
                x, y = border_xy(0, 0, side, s, float(d))
                got = simulate(sc, x, y, th).unsafe
                assert got == want, (tA, side, s, th, key)
                n += 1
                tot, uns = seen.get(kind, (0, 0))
                seen[kind] = (tot + 1, uns + got)
    _report(f"one backward step, r/d = {r}", configurations=n,
            pieces="; ".join(f"{k}: {t} ({u} unsafe)" for k, (t, u) in sorted(seen.items())))
    for k in ("C, same turn", "C, reversal", "CS, then a turn"):
        assert seen[k][1] > 0, (k, seen)


# ---------------------------------------------------------------------------
# Slow tier: implicit degrees after reversal chains; a larger arrangement sample
# ---------------------------------------------------------------------------


def _implicit_degree(pts, maxdeg, mp):
    """Least degree of a nonzero polynomial vanishing at all ``pts`` (numerically, at mp's precision)."""
    sc = max(max(abs(x), abs(y)) for x, y in pts)
    for deg in range(1, maxdeg + 1):
        ms = [(i, j) for i in range(deg + 1) for j in range(deg + 1 - i)]
        M = mp.matrix([[(x / sc) ** i * (y / sc) ** j for i, j in ms] for x, y in pts])
        sv = sorted(abs(v) for v in mp.svd_r(M, compute_uv=False))
        if sv[0] / sv[-1] < mp.mpf(10) ** -(mp.dps // 2):
            return deg
    return None


@pytest.mark.slow
def test_reversal_chains_double_the_implicit_degree():
    """One reversal: line -> 2, vertex circle -> 4; two reversals (parallel or crossed borders): 4 and 8."""
    mp = mpmath.mp
    rng = random.Random(16)
    R = 16
    borders = {"V": (Side.W, (10, 0)), "V2": (Side.W, (20, 0)), "H": (Side.S, (0, 10))}
    with mp.workdps(40):
        line = lambda u: (12 + (u - 0.5) * 40 * mp.cos(0.7), 8 + (u - 0.5) * 40 * mp.sin(0.7))  # noqa: E731
        circ = lambda u: (20 + R * mp.cos(2 * mp.pi * u), 20 + R * mp.sin(2 * mp.pi * u))  # noqa: E731
        found = {}
        for name, curve, chains in (("line", line, (["V"], ["H"], ["V", "V2"], ["V", "H"])),
                                    ("circle", circ, (["V"], ["V", "H"]))):
            for chain in chains:
                pts = []
                while len(pts) < 70:
                    c, turn = curve(mp.mpf(rng.random())), "R"
                    for b in reversed(chain):
                        side, org = borders[b]
                        F = C.frame(side, 10, org)
                        if abs((c[0] - F.o[0]) * F.m[0] + (c[1] - F.o[1]) * F.m[1]) >= R:
                            break
                        c = C.reverse(side, *c, turn, 10, R, origin=org, ctx=mp)
                        turn = "L" if turn == "R" else "R"
                    else:
                        pts.append(c)
                found[f"{name} {'->'.join(chain)}"] = _implicit_degree(pts, 8, mp)
    _report("lemma 6: implicit degree after reversals", **found)
    assert found == {"line V": 2, "line H": 2, "line V->V2": 4, "line V->H": 4, "circle V": 4, "circle V->H": 8}


@pytest.mark.slow
@pytest.mark.parametrize("ratio", RATIOS)
def test_piece_boundaries_are_arrangement_curves_deep(ratio):
    """Lemma 3 on the axis commands and on 30° / 45° multiples as well, every ratio of RATIOS."""
    rng = random.Random(100 + int(ratio * 10))
    d = Fraction(10)
    r = ratio * d
    worst, n = 0.0, 0
    for tc in (0, 45, 90, 120, 180, 225, 270, 300, Fraction(1234, 10), Fraction(35917, 100)):
        for side in SIDES:
            for turn in "LR":
                curves = C.arrangement(side, turn, tc, d, r, ctx=FP)
                for cstar, _, _ in _change_points(rng, d, r, Fraction(tc), side, turn, 20, 0.08 * float(d)):
                    worst = max(worst, min(_dist(cv, *cstar) for cv in curves) / float(d))
                    n += 1
    _report(f"lemma 3 (deep): piece change points, r/d = {ratio}", cases=n, max_dist_over_d=worst)
    assert n > 200 and worst < 1e-9, (n, worst)


def test_single_cell_south_border_in_centre_coordinates():
    """The south border of examples/single-cell: every entry turns right (θc = 0, θ in (0°, 180°)).  In centre
    coordinates B is the west-border set plus one tangency line: an entry heading west of north (c_y > 0) must
    not reach the map's west edge first (c_x >= r, the circle clears x = 0).  Area 1.2470 m·rad by the README."""
    import pathlib

    from vfexact.scenario import loads_scenario

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "single-cell" / "scenario.json"
    sc = loads_scenario(path.read_text())

    def unsafe(c):
        return (c[1] <= 0 or c[0] >= 5) and _west_unsafe(c, "R", 1, 5)

    rng = random.Random(18)
    n_unsafe = 0
    for _ in range(1500):
        s, th = rng.uniform(0, 1), math.radians(rng.uniform(0.1, 179.9))
        c = C.centre(Side.S, s, th, "R", 1, 5, ctx=FP)
        want = simulate(sc, s, 0.0, th).unsafe
        assert unsafe(c) == want, (s, th, c)
        n_unsafe += want
    mp = mpmath.mp
    with mp.workdps(20):
        r = mp.mpf(5)

        def length(cy):  # the c_x-length of B at height c_y, over S(c_y) (lemma 1's area element)
            S = mp.sqrt(r * r - cy * cy)
            lo, hi = (max(S, r) if cy > 0 else S), 1 + S  # the chart: c_x in [S, 1 + S]
            tot = mp.mpf(0)
            if cy + r <= 1:  # completes first (c_x < 1), straight part below the corner
                tot += max(mp.mpf(0), min(hi, 1) - lo)
            if cy <= 1:  # reaches x = 1 turning, outside the corner circle
                w = r * r - (cy - 1) ** 2
                tot += max(mp.mpf(0), hi - max(lo, 1 + mp.sqrt(w) if w > 0 else mp.mpf(1)))
            return tot / S

        area = mp.quad(length, list(range(-5, 6)))
    _report("single-cell south border", configurations=1500, unsafe=n_unsafe, area=float(area))
    assert 100 < n_unsafe < 1400
    assert abs(area - mp.mpf("1.2470")) < 5e-5  # the closed form of examples/single-cell/README.md
