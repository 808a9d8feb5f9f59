"""Hand-solved tests of the reference simulator (``vfexact.sim``).

Every expected value below is derived on paper from ``docs/model.md``;
the derivation is written beside each case.  Conventions used throughout:

* heading ``θ`` counter-clockwise from east; velocity ``(cos θ, sin θ)``;
* a turn with ``σ = +1`` (left) or ``σ = -1`` (right) of radius ``r`` from
  position ``p`` and heading ``θ0`` has centre ``c = p + σ r (-sin θ0, cos θ0)``
  and passes through ``c + σ r (sin φ, -cos φ)`` when the heading is ``φ``;
* tangent-chord: a circle that leaves a line at angle ``u`` to it comes back
  to the line after turning ``2u``.

Unless a case says otherwise ``d = 10`` and ``r = 2`` (so ``r <= d``), and the
map is ``outside = "exit"``.
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

import pytest

from vfexact.errors import InputError
from vfexact.geometry import Side
from vfexact.scenario import Scenario
from vfexact.sim import Outcome, cell_exit, simulate

TOL = 1e-12
SQ2 = math.sqrt(2.0)
SQ3 = math.sqrt(3.0)
TWO_PI = 2.0 * math.pi


def rad(deg: float) -> float:
    return math.radians(deg)


def sind(deg: float) -> float:
    return math.sin(math.radians(deg))


def cosd(deg: float) -> float:
    return math.cos(math.radians(deg))


def tand(deg: float) -> float:
    return math.tan(math.radians(deg))


def sc(rows, *, d=10, r=2, tie="both", outside="exit") -> Scenario:
    return Scenario.from_rows(rows, cell_size=d, turn_radius=r, tie=tie, outside=outside)


def close(a, b, tol=TOL) -> bool:
    return abs(float(a) - float(b)) <= tol


def ang_close(a, b, tol=TOL) -> bool:
    """Angles (radians) equal modulo 2π."""
    diff = math.fmod(float(a) - float(b), TWO_PI)
    return min(abs(diff), TWO_PI - abs(diff)) <= tol


def assert_xy(got, want, tol=TOL):
    assert close(got[0], want[0], tol) and close(got[1], want[1], tol), (got, want)


def assert_end(piece, x, y, theta, tol=TOL):
    assert_xy(piece.end, (x, y), tol)
    assert ang_close(piece.end[2], theta, tol), (piece.end[2], theta)


# ---------------------------------------------------------------------------
# single-cell path types in a 1x1 map (outside="exit")
# ---------------------------------------------------------------------------
#
# Each entry: (name, command, r, start x, start y, start heading (exact deg),
#              kind, sigma, exit side, exit x, exit y, exit heading rad,
#              exact exit heading or None, centre or None, switch or None)


def _single_cell_cases():
    cases = []

    # S: command 0, heading 0 -> e = 0, straight east from (2, 3) to x = 10.
    cases.append(("S", 0, 2, 2, 3, 0, "S", 0, Side.E, 10, 3, 0.0, Fraction(0), None, None))

    # L with r > d (r = 20): command 90, start (2, 1) heading 0, e = +90 -> left.
    # Centre (2, 21); point (2 + 20 sin φ, 21 - 20 cos φ).  x = 10 at
    # sin φ = 2/5 (φ ≈ 0.41 rad), where y = 21 - 20·sqrt(21)/5 = 21 - 4√21 ≈ 2.67;
    # y = 10 would need cos φ = 11/20 (φ ≈ 0.99, later), x >= 2, y >= 1.
    # The turn (90°) is not completed: exit heading asin(2/5), not exact.
    cases.append(
        ("L_r_gt_d", 90, 20, 2, 1, 0, "L", 1, Side.E, 10, 21 - 4 * math.sqrt(21), math.asin(0.4),
         None, (2, 21), None)
    )

    # R with r > d: mirror image in y = 5 of the L case: command 270, start
    # (2, 9) heading 0, e = -90 -> right.  Centre (2, -11); exit E at
    # y = -11 + 4√21 ≈ 7.33, heading -asin(2/5).
    cases.append(
        ("R_r_gt_d", 270, 20, 2, 9, 0, "R", -1, Side.E, 10, -11 + 4 * math.sqrt(21), -math.asin(0.4),
         None, (2, -11), None)
    )

    # LS with r <= d: command 90, start (2, 1) heading 0 -> left, centre (2, 3).
    # Quarter turn ends at (4, 3) (arc inside x in [2, 4], y in [1, 3]), then
    # north to (4, 10), heading exactly 90.
    cases.append(("LS_90", 90, 2, 2, 1, 0, "LS", 1, Side.N, 4, 10, rad(90), Fraction(90), (2, 3), (4, 3)))

    # RS with r <= d: command 90, start (8, 3) heading 180: e = wrap(90 - 180) = -90
    # -> right.  Centre (8, 3) - 2·(-sin 180, cos 180) = (8, 5).  Quarter turn
    # (clockwise from the bottom of the circle, moving west) ends at (6, 5)
    # heading 90, then north to (6, 10).
    cases.append(("RS_90", 90, 2, 8, 3, 180, "RS", -1, Side.N, 6, 10, rad(90), Fraction(90), (8, 5), (6, 5)))

    # LS to 45°: start (1, 1) heading 0, centre (1, 3), switch (1 + √2, 3 - √2).
    # Straight at 45° keeps x - y = 2√2 - 2 ≈ 0.83 > 0, so x = 10 comes first,
    # at y = 12 - 2√2 ≈ 9.17.
    cases.append(
        ("LS_45", 45, 2, 1, 1, 0, "LS", 1, Side.E, 10, 12 - 2 * SQ2, rad(45), Fraction(45),
         (1, 3), (1 + SQ2, 3 - SQ2))
    )

    # LS to the exact decimal heading 33.3 (= 333/10 degrees): start (1, 1)
    # heading 0, centre (1, 3), switch (1 + 2 sin θc, 3 - 2 cos θc) ≈ (2.10, 1.33);
    # exit E at y = wy + (10 - wx) tan θc ≈ 6.52 < 10.
    tc = 33.3
    wx, wy = 1 + 2 * sind(tc), 3 - 2 * cosd(tc)
    cases.append(
        ("LS_33.3", Decimal("33.3"), 2, 1, 1, 0, "LS", 1, Side.E, 10, wy + (10 - wx) * tand(tc), rad(tc),
         Fraction(333, 10), (1, 3), (wx, wy))
    )

    # A nearly full turn that fits in the cell: command 170, start (5, 1)
    # heading 0, centre (5, 3); the arc (0 -> 170°) stays in x <= 7, 1 <= y < 5.
    # Switch (5 + 2 sin 170°, 3 - 2 cos 170°) ≈ (5.35, 4.97); straight at 170°
    # reaches x = 0 at y = wy + wx tan 10° ≈ 5.91.
    wx, wy = 5 + 2 * sind(170), 3 - 2 * cosd(170)
    cases.append(
        ("LS_170", 170, 2, 5, 1, 0, "LS", 1, Side.W, 0, wy + wx * tand(10), rad(170), Fraction(170),
         (5, 3), (wx, wy))
    )

    # LS with r > d (r = 20): start on the west border (0, 5) heading 0,
    # command 10 -> left by 10°.  Centre (0, 25); switch (20 sin 10°, 25 - 20 cos 10°)
    # ≈ (3.47, 5.30); exit E at y = wy + (10 - wx) tan 10° ≈ 6.46, heading exactly 10.
    wx, wy = 20 * sind(10), 25 - 20 * cosd(10)
    cases.append(
        ("LS_r_gt_d", 10, 20, 0, 5, 0, "LS", 1, Side.E, 10, wy + (10 - wx) * tand(10), rad(10), Fraction(10),
         (0, 25), (wx, wy))
    )

    # RS with r > d: mirror of the previous case in y = 5, command 350.
    wx, wy = 20 * sind(10), -15 + 20 * cosd(10)
    cases.append(
        ("RS_r_gt_d", 350, 20, 0, 5, 0, "RS", -1, Side.E, 10, wy - (10 - wx) * tand(10), rad(350),
         Fraction(350), (0, -15), (wx, wy))
    )

    # Leaves through the side it entered (r <= d): start on the west border
    # (0, 5) heading 30, command 200: e = 170 -> left.  Centre
    # (0 - 2 sin 30, 5 + 2 cos 30) = (-1, 5 + √3).  Back on x = 0 when
    # sin φ = 1/2 again, φ = 150° (tangent-chord: 2·(90 - 30) = 120° turned < 170°).
    # There y = 5 + √3 - 2 cos 150° = 5 + 2√3 ≈ 8.46 (the highest point so far,
    # < 10); x <= -1 + 2 = 1.  Exit W, heading 150° (turn not complete).
    cases.append(
        # (a chord back through the entry line reflects the heading in that line:
        # 180 - 30 = 150 degrees, exactly, since the entry heading is exact)
        ("L_back_west", 200, 2, 0, 5, 30, "L", 1, Side.W, 0, 5 + 2 * SQ3, rad(150), Fraction(150),
         (-1, 5 + SQ3), None)
    )

    # Leaves through the side it entered with r > d (r = 20): start on the
    # south border (1, 0) heading 5, command 270: e = wrap(265) = -95 -> right.
    # Centre (1 + 20 sin 5°, -20 cos 5°).  Tangent-chord: back on y = 0 after
    # turning 2·5° = 10° < 95°, chord 2·20·sin 5° ≈ 3.49, so exit S at
    # (1 + 40 sin 5°, 0) with heading -5°; the arc rises only to 20(1 - cos 5°) ≈ 0.08.
    cases.append(
        # (reflected in the south line: -5 = 355 degrees, exactly)
        ("R_back_south", 270, 20, 1, 0, 5, "R", -1, Side.S, 1 + 40 * sind(5), 0, rad(-5), Fraction(355),
         (1 + 20 * sind(5), -20 * cosd(5)), None)
    )
    return cases


SINGLE = _single_cell_cases()
SINGLE_IDS = [c[0] for c in SINGLE]


@pytest.mark.parametrize("case", SINGLE, ids=SINGLE_IDS)
def test_single_cell_simulate(case):
    (_, cmd, r, x, y, th, kind, sigma, side, ex, ey, eth, eexact, centre, switch) = case
    res = simulate(sc([[cmd]], r=r), x, y, theta_deg=th)
    assert res.outcome is Outcome.EXIT
    assert res.outcome.decided
    assert not res.unsafe
    assert len(res.pieces) == 1
    p = res.pieces[0]
    assert p.cell == (0, 0)
    assert p.kind == kind
    assert p.sigma == sigma
    assert p.start_exact == Fraction(th)
    assert_xy(p.start, (x, y))
    assert_end(p, ex, ey, eth)
    if eexact is None:
        assert p.end_exact is None
    else:
        assert p.end_exact == eexact
        assert type(p.end_exact) is Fraction
    if centre is not None:
        assert_xy(p.center, centre)
    if switch is not None:
        assert_xy(p.switch, switch)


@pytest.mark.parametrize("case", SINGLE, ids=SINGLE_IDS)
def test_single_cell_cell_exit(case):
    (_, cmd, r, x, y, th, kind, sigma, side, ex, ey, eth, eexact, centre, switch) = case
    out = cell_exit(10, r, Fraction(cmd), "both", x, y, Fraction(th))
    assert len(out) == 1
    c = out[0]
    assert c.path_type == kind
    assert c.exit_side is side
    assert c.exit_sides == (side,)
    assert not c.tie
    assert_xy((c.x, c.y), (ex, ey))
    if eexact is None:
        assert not isinstance(c.heading, Fraction)
        assert ang_close(c.heading, eth)
        assert 0.0 <= float(c.heading) < TWO_PI
    else:
        assert c.heading == eexact and isinstance(c.heading, Fraction)


@pytest.mark.parametrize("case", SINGLE, ids=SINGLE_IDS)
def test_single_cell_cell_exit_mpmath(case):
    (_, cmd, r, x, y, th, kind, sigma, side, ex, ey, eth, eexact, centre, switch) = case
    out = cell_exit(10, r, Fraction(cmd), "both", x, y, Fraction(th), digits=50)
    assert len(out) == 1
    c = out[0]
    assert c.path_type == kind and c.exit_side is side
    assert_xy((c.x, c.y), (ex, ey))
    if eexact is None:
        assert ang_close(c.heading, eth)
    else:
        assert c.heading == eexact


def test_single_cell_float_start_heading():
    # The LS_90 case started with a float heading (radians) of exactly 0.0:
    # same path, and the completed turn still leaves with the exact command.
    res = simulate(sc([[90]]), 2, 1, 0.0)
    p = res.pieces[0]
    assert p.kind == "LS" and p.start_exact is None
    assert p.end_exact == Fraction(90)
    assert_end(p, 4, 10, rad(90))


# ---------------------------------------------------------------------------
# outside rules and goals
# ---------------------------------------------------------------------------


def test_outside_rules_same_trajectory():
    # 1x1, command 0, start (2, 3) heading 0: straight to the map edge at (10, 3).
    for outside, want in (("obstacle", Outcome.OBSTACLE), ("exit", Outcome.EXIT)):
        res = simulate(sc([[0]], outside=outside), 2, 3, theta_deg=0)
        assert res.outcome is want, outside
        assert res.unsafe is (want is Outcome.OBSTACLE)
        assert [p.kind for p in res.pieces] == ["S"]
        assert_end(res.pieces[0], 10, 3, 0.0)


def test_outside_obstacle_after_turn():
    # LS_90 under outside="obstacle": leaves at (4, 10) through the north edge -> obstacle.
    res = simulate(sc([[90]], outside="obstacle"), 2, 1, theta_deg=0)
    assert res.outcome is Outcome.OBSTACLE
    assert [p.kind for p in res.pieces] == ["LS"]
    assert_end(res.pieces[0], 4, 10, rad(90))


def test_goal_straight_and_goal_beats_later_obstacle():
    # [0, G, #]: straight east from (2, 3) enters the goal at (10, 3); the
    # obstacle beyond is never reached because the goal absorbs.
    res = simulate(sc([[0, "G", "#"]], outside="obstacle"), 2, 3, theta_deg=0)
    assert res.outcome is Outcome.GOAL
    assert not res.unsafe and res.outcome.decided
    assert [p.cell for p in res.pieces] == [(0, 0)]
    assert_end(res.pieces[0], 10, 3, 0.0)


def test_goal_after_turn():
    # Goal north of an LS_90 cell: the LS path leaves through (4, 10) into the goal.
    res = simulate(sc([["G"], [90]], outside="obstacle"), 2, 1, theta_deg=0)
    assert res.outcome is Outcome.GOAL
    assert [p.kind for p in res.pieces] == ["LS"]
    assert_end(res.pieces[0], 4, 10, rad(90))


def test_multi_cell_straight_then_turn():
    # [0, 90] in one row, outside obstacle, start (2, 5) heading 0: S to (10, 5);
    # east cell: left, centre (10, 7), switch (12, 7), north edge at (12, 10) -> obstacle.
    res = simulate(sc([[0, 90]], outside="obstacle"), 2, 5, theta_deg=0)
    assert res.outcome is Outcome.OBSTACLE
    assert [(p.cell, p.kind) for p in res.pieces] == [((0, 0), "S"), ((1, 0), "LS")]
    assert_end(res.pieces[0], 10, 5, 0.0)
    p = res.pieces[1]
    assert p.start_exact == Fraction(0)
    assert_xy(p.center, (10, 7))
    assert_xy(p.switch, (12, 7))
    assert_end(p, 12, 10, rad(90))
    assert p.end_exact == Fraction(90)


# ---------------------------------------------------------------------------
# ties
# ---------------------------------------------------------------------------
#
# Two designs on a 2x3 map, d = 10, r = 2, outside = "exit".  Middle row j = 1:
# west cell (0, 1) commands 0, east cell (1, 1) commands 180, so every CS path
# from the west cell arrives in the east cell with heading exactly 0: a tie.
#
# Design A (obstacle north-east, (1, 2)):
#   start (3, 15) heading 90 in (0, 1): e = -90 -> right, centre (5, 15), quarter
#   turn to (5, 17) heading exactly 0 (RS), straight to (10, 17).  East cell at
#   (10, 17) heading 0, e = 180:
#   - left: centre (10, 19); y = 19 - 2 cos φ = 20 at φ = 120° (turned 120° < 180°),
#     x = 10 + 2 sin 120° = 10 + √3 -> north into obstacle (1, 2): OBSTACLE.
#   - right: centre (10, 15); half turn to (10, 13) heading exactly 180
#     (tangent-chord: back on x = 10 after 2·90°), y >= 13.  West cell again,
#     command 0, heading 180: tie again; right: centre (10, 15), half turn to
#     (10, 17) heading 0: the same east-cell state -> LOOP (a circle of radius 2
#     about (10, 15), never touching a border other than x = 10).
#
# Design B (mirror in y = 15, obstacle south-east, (1, 0)):
#   start (3, 15) heading 270: e = wrap(0 - 270) = 90 -> left, centre (5, 15),
#   quarter turn to (5, 13) heading 0, straight to (10, 13).  East cell, tie:
#   - left: centre (10, 15), half turn to (10, 17) heading 180; west cell tie,
#     left: centre (10, 15), back to (10, 13) heading 0 -> LOOP.
#   - right: centre (10, 11); y = 11 + 2 cos ψ = 10 at ψ = 120°, x = 10 + √3,
#     heading -120° -> south into obstacle (1, 0): OBSTACLE.
# Under "both" the first design finds the obstacle on the first branch tried
# whichever order; the second one only on the right branch, so "both" must
# explore beyond a safe (looping) left branch.

TIE_A = [[0, "#"], [0, 180], [0, 0]]
TIE_B = [[0, 0], [0, 180], [0, "#"]]


def test_tie_design_a_left_obstacle():
    res = simulate(sc(TIE_A, tie="left"), 3, 15, theta_deg=90)
    assert res.outcome is Outcome.OBSTACLE
    assert "tie" in res.events
    p0, p1 = res.pieces
    assert p0.cell == (0, 1) and p0.kind == "RS" and p0.sigma == -1
    assert_xy(p0.center, (5, 15))
    assert_xy(p0.switch, (5, 17))
    assert_end(p0, 10, 17, 0.0)
    assert p0.end_exact == Fraction(0)
    assert p1.cell == (1, 1) and p1.kind == "L" and p1.sigma == 1
    assert p1.start_exact == Fraction(0)
    assert_xy(p1.center, (10, 19))
    assert_end(p1, 10 + SQ3, 20, rad(120))


def test_tie_design_a_right_loop():
    res = simulate(sc(TIE_A, tie="right"), 3, 15, theta_deg=90)
    assert res.outcome is Outcome.LOOP
    assert not res.unsafe and res.outcome.decided
    assert "tie" in res.events
    cells = [p.cell for p in res.pieces]
    assert cells[:3] == [(0, 1), (1, 1), (0, 1)]
    p1, p2 = res.pieces[1], res.pieces[2]
    assert p1.sigma == -1 and p2.sigma == -1
    assert_xy(p1.center, (10, 15))
    assert_end(p1, 10, 13, rad(180))
    assert_xy(p2.center, (10, 15))
    assert_end(p2, 10, 17, 0.0)
    # the half turns end on x = 10 with the turn complete: exact commanded headings
    assert p1.end_exact == Fraction(180)
    assert p2.end_exact == Fraction(0)


def test_tie_design_a_both_obstacle():
    res = simulate(sc(TIE_A, tie="both"), 3, 15, theta_deg=90)
    assert res.outcome is Outcome.OBSTACLE
    assert Outcome.OBSTACLE in res.outcomes
    last = res.pieces[-1]
    assert last.cell == (1, 1) and last.kind == "L" and last.sigma == 1
    assert_end(last, 10 + SQ3, 20, rad(120))


def test_tie_design_b_left_loop():
    res = simulate(sc(TIE_B, tie="left"), 3, 15, theta_deg=270)
    assert res.outcome is Outcome.LOOP
    assert not res.unsafe
    p0, p1, p2 = res.pieces[:3]
    assert p0.kind == "LS" and p0.sigma == 1
    assert_xy(p0.center, (5, 15))
    assert_xy(p0.switch, (5, 13))
    assert_end(p0, 10, 13, 0.0)
    assert p0.end_exact == Fraction(0)
    assert p1.cell == (1, 1) and p1.sigma == 1
    assert_xy(p1.center, (10, 15))
    assert_end(p1, 10, 17, rad(180))
    assert p2.cell == (0, 1) and p2.sigma == 1
    assert_end(p2, 10, 13, 0.0)


def test_tie_design_b_right_obstacle():
    res = simulate(sc(TIE_B, tie="right"), 3, 15, theta_deg=270)
    assert res.outcome is Outcome.OBSTACLE
    p1 = res.pieces[-1]
    assert p1.cell == (1, 1) and p1.kind == "R" and p1.sigma == -1
    assert_xy(p1.center, (10, 11))
    assert_end(p1, 10 + SQ3, 10, rad(-120))


def test_tie_design_b_both_obstacle_shows_obstacle_branch():
    res = simulate(sc(TIE_B, tie="both"), 3, 15, theta_deg=270)
    assert res.outcome is Outcome.OBSTACLE
    assert res.unsafe
    assert "tie" in res.events
    kinds = [(p.cell, p.kind, p.sigma) for p in res.pieces]
    assert kinds[0] == ((0, 1), "LS", 1)
    assert kinds[-1] == ((1, 1), "R", -1)
    assert_end(res.pieces[-1], 10 + SQ3, 10, rad(-120))
    # the pieces form one connected trajectory
    for a, b in zip(res.pieces, res.pieces[1:]):
        assert_xy(a.end, b.start)


def test_tie_exact_start_in_east_cell():
    # Design A, start inside the east cell at (11, 17) with heading exactly 0:
    # e = 180 exactly, a tie.  tie="right": centre (11, 15), half turn to
    # (11, 13) heading 180 exactly, west to (10, 13) -> the loop about (10, 15)
    # of design A.  tie="left": centre (11, 19), y = 20 at φ = 120°,
    # x = 11 + √3 -> obstacle.
    res = simulate(sc(TIE_A, tie="right"), 11, 17, theta_deg=0)
    assert res.outcome is Outcome.LOOP
    p = res.pieces[0]
    assert p.kind == "RS" and p.sigma == -1
    assert_xy(p.switch, (11, 13))
    assert_end(p, 10, 13, rad(180))
    assert p.end_exact == Fraction(180)
    res = simulate(sc(TIE_A, tie="left"), 11, 17, theta_deg=0)
    assert res.outcome is Outcome.OBSTACLE
    assert res.pieces[0].kind == "L"
    assert_end(res.pieces[0], 11 + SQ3, 20, rad(120))


def test_float_heading_near_tie_is_not_a_tie():
    # Design A, start (11, 17) in the east cell (command 180).
    # theta = +1e-12 rad: e = 180° - tiny in (0, 180): a plain left turn even
    # under tie="right"; centre ≈ (11, 19), exit N at ≈ (11 + √3, 20) -> obstacle.
    res = simulate(sc(TIE_A, tie="right"), 11, 17, 1e-12)
    assert res.outcome is Outcome.OBSTACLE
    assert "tie" not in res.events
    p = res.pieces[0]
    assert p.kind == "L" and p.sigma == 1 and p.start_exact is None
    assert_end(p, 11 + SQ3, 20, rad(120), tol=1e-9)
    # theta = -1e-12 rad: e = -180° + tiny: a plain right turn even under
    # tie="left"; it completes at ≈ (11, 13) with heading exactly 180.
    res = simulate(sc(TIE_A, tie="left"), 11, 17, -1e-12)
    p = res.pieces[0]
    assert p.kind == "RS" and p.sigma == -1
    assert p.end_exact == Fraction(180)
    assert_end(p, 10, 13, rad(180), tol=1e-9)


# A turn that completes exactly on a border, followed by a tie.
#
# 2x2 map, d = 10, r = 2, outside "exit":  NW (0,1) 270 | NE (1,1) 0
#                                          SW (0,0) 90  | SE (1,0) obstacle
# Start (10, 12) on the border x = 10 with heading exactly 180: it moves into
# (0, 1) (command 270, e = +90, left).  Centre (10, 12) + 2(-sin 180, cos 180) =
# (10, 10); the quarter arc x = 10 + 2 sin φ, y = 10 - 2 cos φ (φ: 180 -> 270)
# stays in (0, 1) and reaches y = 10 at (8, 10) exactly when the turn completes,
# moving south: heading exactly 270 into (0, 0), which commands 90 -> a tie.
#   - left: centre (8, 10) + 2(1, 0) = (10, 10); after 90° it is at (10, 8)
#     moving east, into the obstacle (1, 0): OBSTACLE.
#   - right: centre (6, 10); half turn below y = 10 to (4, 10) heading exactly 90,
#     back into (0, 1) (command 270): a tie again; right: centre (6, 10), half
#     turn above y = 10 back to (8, 10) heading 270: the same state -> LOOP.
# So tie="right" -> LOOP, tie="left" -> OBSTACLE, tie="both" -> OBSTACLE.

BORDER_TURN_ROWS = [[270, 0], [90, "#"]]
# Regression: a turn that completes exactly on a border must keep its exact
# heading at every precision (the arc-exit angle equals the turn amount; the
# simulator decides that equality in higher precision).
_BT_EXPECT = {"right": Outcome.LOOP, "left": Outcome.OBSTACLE, "both": Outcome.OBSTACLE}


def _bt_params():
    return [
        pytest.param(tie, digits, id=f"{tie}-{digits or 'float64'}")
        for digits in (None, 17, 40, 50)
        for tie in ("right", "left", "both")
    ]


@pytest.mark.parametrize("tie,digits", _bt_params())
def test_turn_completing_on_border_then_tie(tie, digits):
    res = simulate(sc(BORDER_TURN_ROWS, tie=tie), 10, 12, theta_deg=180, digits=digits)
    assert res.outcome is _BT_EXPECT[tie]
    p0 = res.pieces[0]
    assert p0.cell == (0, 1) and p0.sigma == 1
    assert_xy(p0.center, (10, 10))
    assert_end(p0, 8, 10, rad(270))
    assert p0.end_exact == Fraction(270)
    if tie == "right":
        cells = [(p.cell, p.sigma) for p in res.pieces]
        assert cells[:3] == [((0, 1), 1), ((0, 0), -1), ((0, 1), -1)]
        assert_xy(res.pieces[1].center, (6, 10))
        assert_end(res.pieces[1], 4, 10, rad(90))
        assert_end(res.pieces[2], 8, 10, rad(270))
    else:
        last = res.pieces[-1]
        assert last.cell == (0, 0) and last.sigma == 1
        assert_xy(last.center, (10, 10))
        assert_end(last, 10, 8, 0.0)


# Regression: theta = math.pi is a binary number below pi, so its error against
# a command of 0 is just over -180 degrees: a right turn, not a tie.


@pytest.mark.parametrize(
    "digits",
    [None, 50],
    ids=["float64", "mp50"],
)
def test_float_pi_heading_is_not_a_tie(digits):
    # 1x2 column: obstacle north of a cell commanding 0; start (5, 7) with the
    # float heading math.pi = 3.14159265358979311... < π.  The error
    # e = wrap(0 - θ) = -θ lies in (-180°, 0): a right turn, not a tie, so
    # tie="left" does not apply.  Right: centre ≈ (5, 9); the circle reaches
    # y = 10 at x ≈ 5 - √3, heading ≈ 60° -> obstacle.  (A left turn would go
    # round below, to (5, 3) heading 0, and leave east: safe.)
    res = simulate(sc([["#"], [0]], tie="left"), 5, 7, math.pi, digits=digits)
    assert "tie" not in res.events
    assert res.outcome is Outcome.OBSTACLE
    p = res.pieces[0]
    assert p.kind == "R" and p.sigma == -1
    assert_end(p, 5 - SQ3, 10, rad(60), tol=1e-9)


@pytest.mark.parametrize("digits", [None, 50], ids=["float64", "mp50"])
def test_float_zero_heading_is_a_true_tie(digits):
    # Float heading 0.0 is exactly 0: with command 180 the error is exactly 180°,
    # a real tie.  Design A east cell, start (11, 17): tie="left" -> the
    # obstacle arc (x = 11 + √3 at y = 20), tie="right" -> the loop.
    res = simulate(sc(TIE_A, tie="left"), 11, 17, 0.0, digits=digits)
    assert res.outcome is Outcome.OBSTACLE and "tie" in res.events
    assert_end(res.pieces[0], 11 + SQ3, 20, rad(120))
    assert simulate(sc(TIE_A, tie="right"), 11, 17, 0.0, digits=digits).outcome is Outcome.LOOP


# ---------------------------------------------------------------------------
# grazes and flying along a grid line (closed obstacles)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("digits", [None, 50], ids=["float64", "mp50"])
def test_graze_obstacle_border(digits):
    # Command 300, start (2, 8) heading 90: e = wrap(210) = -150 -> right.
    # Centre (4, 8); the top of the circle (4, 10) is reached at heading 0:
    # a tangential touch of y = 10, then on to heading 300 at (4 + √3, 9).
    # Obstacle north (or the map edge under "obstacle"): touched -> OBSTACLE.
    res = simulate(sc([["#"], [300]]), 2, 8, theta_deg=90, digits=digits)
    assert res.outcome is Outcome.OBSTACLE
    res = simulate(sc([[300]], outside="obstacle"), 2, 8, theta_deg=90, digits=digits)
    assert res.outcome is Outcome.OBSTACLE
    # Under "exit" the same start leaves through the east side: straight at
    # -60° from (4 + √3, 9) meets x = 10 at y = 9 - (6 - √3)√3 = 12 - 6√3 ≈ 1.61.
    res = simulate(sc([[300]]), 2, 8, theta_deg=90, digits=digits)
    assert res.outcome is Outcome.EXIT
    (p,) = res.pieces
    assert p.kind == "RS" and p.sigma == -1
    assert_xy(p.center, (4, 8))
    assert_xy(p.switch, (4 + SQ3, 9))
    assert_end(p, 10, 12 - 6 * SQ3, rad(300))
    assert p.end_exact == Fraction(300)


@pytest.mark.parametrize("digits", [None, 50], ids=["float64", "mp50"])
def test_along_grid_line_touches_obstacle(digits):
    # r = 4, command 0, start (2, 6) heading 90: e = -90, right, centre (6, 6);
    # the turn completes at (6, 10) heading exactly 0 and the straight part runs
    # along y = 10, the obstacle's south border -> OBSTACLE.
    res = simulate(sc([["#"], [0]], r=4), 2, 6, theta_deg=90, digits=digits)
    assert res.outcome is Outcome.OBSTACLE
    assert res.pieces[0].kind == "RS"
    assert_xy(res.pieces[0].switch, (6, 10))
    res = simulate(sc([[0]], r=4, outside="obstacle"), 2, 6, theta_deg=90, digits=digits)
    assert res.outcome is Outcome.OBSTACLE


def test_cell_exit_tie():
    # East cell of design A in local coordinates: (0, 7) heading exactly 0,
    # command 180.  Left: centre (0, 9), exit N at (√3, 10), heading 120°.
    # Right: centre (0, 5), half turn back to x = 0 at (0, 3), completed, heading 180.
    both = cell_exit(10, 2, Fraction(180), "both", 0, 7, Fraction(0))
    assert len(both) == 2
    left, right = both
    assert left.tie and right.tie
    assert left.path_type == "L" and left.exit_side is Side.N
    assert_xy((left.x, left.y), (SQ3, 10))
    assert ang_close(left.heading, rad(120))
    assert right.exit_side is Side.W
    assert_xy((right.x, right.y), (0, 3))
    assert right.heading == Fraction(180)
    (only_left,) = cell_exit(10, 2, Fraction(180), "left", 0, 7, Fraction(0))
    assert only_left.path_type == "L" and only_left.exit_side is Side.N and only_left.tie
    (only_right,) = cell_exit(10, 2, Fraction(180), "right", 0, 7, Fraction(0))
    assert only_right.exit_side is Side.W and only_right.heading == Fraction(180)
    # a float heading near the tie is no tie: one passage, the left one
    (near,) = cell_exit(10, 2, Fraction(180), "right", 0, 7, 1e-12)
    assert near.path_type == "L" and not near.tie


# ---------------------------------------------------------------------------
# vertices
# ---------------------------------------------------------------------------
#
# 2x2 map, all free commanding 45 (e = 0 everywhere for heading 45: straight).
# Start (2, 2) heading exactly 45: on the diagonal y = x, through the vertex
# (10, 10) into the diagonal cell (1, 1), then to the map corner (20, 20).
#
# Regression: sin and cos of an exact 45-degree heading must be equal numbers
# (rounded independently, float64 gives sin(pi/4) = 0.7071067811865475 and
# cos(pi/4) = 0.7071067811865476, and the exact vertex passage is missed by
# 2e-15 m), at every precision.


@pytest.mark.parametrize("digits", [None, 50], ids=["float64", "mp50"])
def test_vertex_passage_exact_diagonal(digits):
    res = simulate(sc([[45, 45], [45, 45]]), 2, 2, theta_deg=45, digits=digits)
    assert res.outcome is Outcome.EXIT
    assert [(p.cell, p.kind) for p in res.pieces] == [((0, 0), "S"), ((1, 1), "S")]
    assert_end(res.pieces[0], 10, 10, rad(45))
    assert_end(res.pieces[1], 20, 20, rad(45))
    assert "vertex" in res.events


@pytest.mark.parametrize("digits", [None, 50], ids=["float64", "mp50"])
def test_vertex_passage_antidiagonal(digits):
    # Heading 135 from (18, 2) on x + y = 20: through (10, 10) from (1, 0) into (0, 1).
    res = simulate(sc([[135, 135], [135, 135]]), 18, 2, theta_deg=135, digits=digits)
    assert res.outcome is Outcome.EXIT
    assert [(p.cell, p.kind) for p in res.pieces] == [((1, 0), "S"), ((0, 1), "S")]
    assert_end(res.pieces[0], 10, 10, rad(135))
    assert_end(res.pieces[1], 0, 20, rad(135))


# (rows, start x, start y, heading, start cell)
VERTEX_OBSTACLE = [
    # diagonal y = x from (2, 2): (10, 10) is the SE corner of (0, 1) ...
    ("diag_obstacle_NW", [["#", 45], [45, 45]], 2, 2, 45, (0, 0)),
    # ... and the NW corner of (1, 0)
    ("diag_obstacle_SE", [[45, 45], [45, "#"]], 2, 2, 45, (0, 0)),
    # anti-diagonal x + y = 20 from (18, 2) in (1, 0): (10, 10) is the NE corner of (0, 0) ...
    ("anti_obstacle_SW", [[135, 135], ["#", 135]], 18, 2, 135, (1, 0)),
    # ... and the SW corner of (1, 1)
    ("anti_obstacle_NE", [[135, "#"], [135, 135]], 18, 2, 135, (1, 0)),
]


@pytest.mark.parametrize(
    "case,digits",
    [
        pytest.param(c, dg, id=f"{c[0]}-{'float64' if dg is None else 'mp50'}")
        for c in VERTEX_OBSTACLE
        for dg in (None, 50)
    ],
)
def test_vertex_touching_obstacle(case, digits):
    # The straight path passes exactly through (10, 10), a vertex of the
    # obstacle cell (closed): OBSTACLE, whichever free cell it moves into.
    _, rows, x, y, th, cell = case
    res = simulate(sc(rows), x, y, theta_deg=th, digits=digits)
    assert res.outcome is Outcome.OBSTACLE
    assert res.unsafe
    assert res.pieces[0].cell == cell and res.pieces[0].kind == "S"
    assert_end(res.pieces[-1], 10, 10, rad(th))


def test_vertex_missed_by_offset_is_safe():
    # Control for the previous test, obstacle (0, 1): start (2, 1.9) heading 45,
    # y = x - 0.1: crosses x = 10 at y = 9.9 into (1, 0), y = 10 at x = 10.1 into
    # (1, 1), x = 20 at y = 19.9 out of the map.  The obstacle is never touched.
    res = simulate(sc([["#", 45], [45, 45]]), 2, Fraction(19, 10), theta_deg=45)
    assert res.outcome is Outcome.EXIT
    assert [p.cell for p in res.pieces] == [(0, 0), (1, 0), (1, 1)]
    assert_end(res.pieces[0], 10, 9.9, rad(45))
    assert_end(res.pieces[1], 10.1, 10, rad(45))
    assert_end(res.pieces[2], 20, 19.9, rad(45))


def test_cell_exit_vertex():
    # Local (2, 2) heading exactly 45, command 45: straight to the corner (10, 10).
    (c,) = cell_exit(10, 2, Fraction(45), "both", 2, 2, Fraction(45))
    assert c.path_type == "S"
    assert c.exit_side is None
    assert set(c.exit_sides) == {Side.E, Side.N}
    assert_xy((c.x, c.y), (10, 10))
    assert c.heading == Fraction(45)


# ---------------------------------------------------------------------------
# loops and the step budget
# ---------------------------------------------------------------------------
#
# 2x2 block, commands rotating counter-clockwise about the centre (10, 10):
# SW (0,0) 0, SE (1,0) 90, NE (1,1) 180, NW (0,1) 270; r = 2, outside "exit".
# Start (2, 5) heading exactly 0:
#   (0,0) S to (10, 5);
#   (1,0) e = 90: centre (10, 7), switch (12, 7), north to (12, 10), heading 90;
#   (1,1) e = 90: centre (12, 10) + 2(-1, 0) = (10, 10), quarter turn to (10, 12);
#   (0,1) heading 180, e = 90: centre (10, 12) + 2(0, -1) = (10, 10), to (8, 10);
#   (0,0) heading 270, e = 90: centre (10, 10), to (10, 8);
#   (1,0) heading 0, e = 90: centre (10, 10), to (12, 10), heading 90:
#   the same state as the first entry into (1,1) -> LOOP, a circle of radius 2
#   about (10, 10) that reaches no obstacle and never leaves the map.

LOOP_ROWS = [[270, 180], [0, 90]]


def test_loop_circulates_forever():
    res = simulate(sc(LOOP_ROWS), 2, 5, theta_deg=0)
    assert res.outcome is Outcome.LOOP
    assert res.outcome.decided and not res.unsafe
    ps = res.pieces
    assert len(ps) >= 6
    assert [p.cell for p in ps[:6]] == [(0, 0), (1, 0), (1, 1), (0, 1), (0, 0), (1, 0)]
    assert ps[0].kind == "S"
    assert_end(ps[0], 10, 5, 0.0)
    assert ps[1].kind == "LS"
    assert_xy(ps[1].center, (10, 7))
    assert_end(ps[1], 12, 10, rad(90))
    ends = [(10, 12, 180), (8, 10, 270), (10, 8, 0), (12, 10, 90)]
    for p, (x, y, th) in zip(ps[2:6], ends):
        assert p.sigma == 1
        assert_xy(p.center, (10, 10))
        assert_end(p, x, y, rad(th))


def test_loop_also_under_obstacle_rule():
    # The loop never touches the map edge, so outside="obstacle" changes nothing.
    res = simulate(sc(LOOP_ROWS, outside="obstacle"), 2, 5, theta_deg=0)
    assert res.outcome is Outcome.LOOP


def test_budget_on_loop():
    res = simulate(sc(LOOP_ROWS), 2, 5, theta_deg=0, max_steps=3)
    assert res.outcome is Outcome.BUDGET
    assert not res.outcome.decided
    assert res.outcome not in (Outcome.LOOP, Outcome.EXIT, Outcome.GOAL)


def test_budget_before_distant_obstacle():
    # A 1x8 corridor commanding 0 with a geofence: the true outcome is OBSTACLE
    # (at x = 80) but 2 cell passages are not enough: BUDGET, never safe.
    rows = [[0] * 8]
    res = simulate(sc(rows, outside="obstacle"), 2, 5, theta_deg=0, max_steps=2)
    assert res.outcome is Outcome.BUDGET and not res.outcome.decided
    res = simulate(sc(rows, outside="obstacle"), 2, 5, theta_deg=0)
    assert res.outcome is Outcome.OBSTACLE
    assert len(res.pieces) == 8
    assert_end(res.pieces[-1], 80, 5, 0.0)


def test_budget_never_reported_safe_on_exit_map():
    # Same corridor under "exit": 2 passages -> BUDGET, not EXIT.
    res = simulate(sc([[0] * 8]), 2, 5, theta_deg=0, max_steps=2)
    assert res.outcome is Outcome.BUDGET


# ---------------------------------------------------------------------------
# starts
# ---------------------------------------------------------------------------


def test_start_on_border_moves_into_cell():
    # [90, 0]: start on the shared border x = 10 at (10, 5).
    rows = [[90, 0]]
    # heading 0 -> in the east cell (command 0): S to (20, 5).
    res = simulate(sc(rows), 10, 5, theta_deg=0)
    assert res.outcome is Outcome.EXIT
    assert [(p.cell, p.kind) for p in res.pieces] == [((1, 0), "S")]
    assert_end(res.pieces[0], 20, 5, 0.0)
    # heading 180 -> in the west cell (command 90): e = -90, right, centre
    # (10, 5) - 2(-sin 180, cos 180) = (10, 7), switch (8, 7), north to (8, 10).
    res = simulate(sc(rows), 10, 5, theta_deg=180)
    assert res.outcome is Outcome.EXIT
    assert [(p.cell, p.kind) for p in res.pieces] == [((0, 0), "RS")]
    assert_xy(res.pieces[0].center, (10, 7))
    assert_xy(res.pieces[0].switch, (8, 7))
    assert_end(res.pieces[0], 8, 10, rad(90))


def test_start_a_hair_below_a_grid_line_is_in_the_cell_below_it():
    # d = 0.0026 is not a binary float: the float 0.0026 lies 2.4e-20 m west of the line x = d, so at
    # 50 digits the start is in column 0 (command 0), although float(x / d) rounds to 1.0
    rows = [[0, 180]]
    scen = Scenario.from_rows(rows, cell_size=Fraction("0.0026"), turn_radius=Fraction("0.0001911"), tie="left",
                              outside="exit")
    assert Fraction(0.0026) < Fraction("0.0026")
    res = simulate(scen, 0.0026, 0.0013, 0.0, digits=50)
    assert res.pieces[0].cell == (0, 0) and res.pieces[0].kind == "S"
    # then the tie of (1, 0) under "left" turns about a centre exactly on the line x = d, completes
    # exactly on it with heading 180, and (0, 0)'s tie turns back on the same circle: a loop
    assert res.outcome is Outcome.LOOP


def test_a_start_float64_cannot_place_is_placed_in_high_precision():
    # d = 8.7: float64's map width 7 * 8.7 = 60.89999999999999 is below the float 60.9, which lies in
    # the map (60.9 as a float is 60.8999999999999985...)
    wide = Scenario.from_rows([[0] * 7], cell_size=Fraction("8.7"), turn_radius=3, outside="exit")
    res = simulate(wide, 60.9, 5.0, 3.0)
    assert res.outcome is Outcome.EXIT and "mpmath" in res.precision
    with pytest.raises(InputError, match="outside the map"):
        simulate(wide, 60.91, 5.0, 3.0)
    # d = 0.3: the float 0.3 is float64's line x = d, but exactly it lies west of it, in the free cell,
    # not touching the obstacle east of it; the start on the south map edge leaves the map at once
    edge = Scenario.from_rows([[Fraction("274.5"), "#"]], cell_size=Fraction("0.3"), turn_radius=Fraction("2.844"),
                              tie="right", outside="exit")
    res = simulate(edge, 0.3, 0.0, 4.790928796724434)
    assert res.outcome is Outcome.EXIT and "mpmath" in res.precision


def test_start_on_vertex_moves_into_cell():
    # 2x2: NW 180, NE 90 / SW 0, SE 270; start at the centre vertex (10, 10).
    rows = [[180, 90], [0, 270]]
    # heading 45 -> NE (1, 1), command 90, left by 45: centre (10 - √2, 10 + √2),
    # switch (10 - √2 + 2, 10 + √2), north to y = 20 at x = 12 - √2.
    res = simulate(sc(rows), 10, 10, theta_deg=45)
    assert res.outcome is Outcome.EXIT
    p = res.pieces[0]
    assert p.cell == (1, 1) and p.kind == "LS" and p.sigma == 1
    assert_xy(p.center, (10 - SQ2, 10 + SQ2))
    assert_xy(p.switch, (12 - SQ2, 10 + SQ2))
    assert_end(p, 12 - SQ2, 20, rad(90))
    assert len(res.pieces) == 1
    # heading 225 -> SW (0, 0), command 0: e = wrap(-225) = 135, left; centre
    # (10 + √2, 10 - √2), the circle meets x = 10 again at φ = 315° (turned 90°,
    # tangent-chord 2·45°) at y = 10 - 2√2 -> exit E, an L path.
    res = simulate(sc(rows), 10, 10, theta_deg=225)
    p = res.pieces[0]
    assert p.cell == (0, 0) and p.kind == "L" and p.sigma == 1
    assert_xy(p.center, (10 + SQ2, 10 - SQ2))
    assert_end(p, 10, 10 - 2 * SQ2, rad(315))
    # then SE (1, 0), command 270, heading 315: e = -45, right; centre
    # (10, 10 - 2√2) - 2(-sin 315, cos 315) = (10 - √2, 10 - 3√2); switch at heading
    # 270: (12 - √2, 10 - 3√2); south to the map edge y = 0.
    q = res.pieces[1]
    assert q.cell == (1, 0) and q.kind == "RS" and q.sigma == -1
    assert_xy(q.center, (10 - SQ2, 10 - 3 * SQ2))
    assert_end(q, 12 - SQ2, 0, rad(270))
    assert res.outcome is Outcome.EXIT


def test_start_touching_obstacle_border():
    # [0, #]: on the obstacle's west border, moving away west: touching at t = 0.
    res = simulate(sc([[0, "#"]]), 10, 5, theta_deg=180)
    assert res.outcome is Outcome.OBSTACLE
    assert res.pieces == ()


def test_start_on_vertex_touching_diagonal_obstacle():
    # obstacle NW (0, 1); start at (10, 10) heading 315 (into SE, away from it).
    res = simulate(sc([["#", 0], [0, 0]]), 10, 10, theta_deg=315)
    assert res.outcome is Outcome.OBSTACLE


def test_start_on_map_edge():
    # (0, 5) on the west edge of a 1x1 map commanding 0, heading 0.
    assert simulate(sc([[0]], outside="obstacle"), 0, 5, theta_deg=0).outcome is Outcome.OBSTACLE
    res = simulate(sc([[0]], outside="exit"), 0, 5, theta_deg=0)
    assert res.outcome is Outcome.EXIT
    assert_end(res.pieces[0], 10, 5, 0.0)


@pytest.mark.parametrize("xy", [(-1, 5), (5, -0.001), (10.000001, 5), (5, 11), (20, 20)])
def test_start_outside_map(xy):
    with pytest.raises(InputError):
        simulate(sc([[0]]), *xy, theta_deg=0)


def test_heading_arguments():
    s = sc([[0]])
    with pytest.raises(InputError):
        simulate(s, 2, 3, 0.0, theta_deg=0)
    with pytest.raises(InputError):
        simulate(s, 2, 3)


def test_bad_digits_and_theta_deg():
    s = sc([[0]])
    with pytest.raises(InputError):
        simulate(s, 2, 3, theta_deg=0, digits=5)
    with pytest.raises(InputError):
        simulate(s, 2, 3, theta_deg="north")
    with pytest.raises(InputError):
        simulate(s, 2, 3, theta_deg=0, max_steps=0)


def test_theta_deg_wraps():
    # 360 and -360 are heading 0: in design A's east cell they are exact ties.
    for th in (360, -360, 720):
        res = simulate(sc(TIE_A, tie="left"), 11, 17, theta_deg=th)
        assert res.outcome is Outcome.OBSTACLE and "tie" in res.events
        assert res.pieces[0].start_exact == 0


def test_theta_deg_as_string_and_decimal():
    # "33.3" and Decimal("33.3") are the same exact heading: in a cell commanding
    # 33.3 the error is exactly 0, a straight path.
    s = sc([[Decimal("33.3")]])
    for th in ("33.3", Decimal("33.3"), Fraction(333, 10)):
        res = simulate(s, 1, 1, theta_deg=th)
        assert res.pieces[0].kind == "S"
        assert res.pieces[0].start_exact == Fraction(333, 10)


# ---------------------------------------------------------------------------
# mpmath (digits=50) against float64 on every case above
# ---------------------------------------------------------------------------


def _precision_cases():
    out = []
    for c in SINGLE:
        (name, cmd, r, x, y, th) = c[:6]
        out.append((name, lambda cmd=cmd, r=r: sc([[cmd]], r=r), x, y, dict(theta_deg=th)))
    out += [
        ("outside_obstacle", lambda: sc([[0]], outside="obstacle"), 2, 3, dict(theta_deg=0)),
        ("goal", lambda: sc([[0, "G", "#"]], outside="obstacle"), 2, 3, dict(theta_deg=0)),
        ("goal_after_turn", lambda: sc([["G"], [90]]), 2, 1, dict(theta_deg=0)),
        ("multi", lambda: sc([[0, 90]], outside="obstacle"), 2, 5, dict(theta_deg=0)),
        ("tieA_left", lambda: sc(TIE_A, tie="left"), 3, 15, dict(theta_deg=90)),
        ("tieA_right", lambda: sc(TIE_A, tie="right"), 3, 15, dict(theta_deg=90)),
        ("tieA_both", lambda: sc(TIE_A), 3, 15, dict(theta_deg=90)),
        ("tieB_left", lambda: sc(TIE_B, tie="left"), 3, 15, dict(theta_deg=270)),
        ("tieB_right", lambda: sc(TIE_B, tie="right"), 3, 15, dict(theta_deg=270)),
        ("tieB_both", lambda: sc(TIE_B), 3, 15, dict(theta_deg=270)),
        ("tie_east_right", lambda: sc(TIE_A, tie="right"), 11, 17, dict(theta_deg=0)),
        ("near_tie_plus", lambda: sc(TIE_A, tie="right"), 11, 17, dict(theta=1e-12)),
        ("near_tie_minus", lambda: sc(TIE_A, tie="left"), 11, 17, dict(theta=-1e-12)),
        ("vertex", lambda: sc([[45, 45], [45, 45]]), 2, 2, dict(theta_deg=45)),
        ("vertex_anti", lambda: sc([[135, 135], [135, 135]]), 18, 2, dict(theta_deg=135)),
        ("vertex_obstacle", lambda: sc([["#", 45], [45, 45]]), 2, 2, dict(theta_deg=45)),
        ("vertex_missed", lambda: sc([["#", 45], [45, 45]]), 2, Fraction(19, 10), dict(theta_deg=45)),
        ("loop", lambda: sc(LOOP_ROWS), 2, 5, dict(theta_deg=0)),
        ("budget", lambda: sc(LOOP_ROWS), 2, 5, dict(theta_deg=0, max_steps=3)),
        ("border_start", lambda: sc([[90, 0]]), 10, 5, dict(theta_deg=180)),
        ("vertex_start", lambda: sc([[180, 90], [0, 270]]), 10, 10, dict(theta_deg=225)),
        ("start_touch", lambda: sc([[0, "#"]]), 10, 5, dict(theta_deg=180)),
    ]
    return out


PREC = _precision_cases()



def _prec_params():
    return [pytest.param(c, id=c[0]) for c in PREC]


@pytest.mark.parametrize("case", _prec_params())
def test_mpmath_agrees_with_float(case):
    _, make, x, y, kw = case
    s = make()
    f = simulate(s, x, y, **kw)
    m = simulate(s, x, y, digits=50, **kw)
    assert m.precision != f.precision
    assert m.outcome is f.outcome
    assert [(p.cell, p.kind, p.sigma) for p in m.pieces] == [(p.cell, p.kind, p.sigma) for p in f.pieces]
    for pf, pm in zip(f.pieces, m.pieces):
        assert_xy(pm.end, pf.end)
        assert ang_close(pm.end[2], pf.end[2])
        assert pm.end_exact == pf.end_exact


def test_mpmath_hand_values():
    # A few of the hand-derived values, directly at 50 digits.
    res = simulate(sc([[90]], r=20), 2, 1, theta_deg=0, digits=50)
    assert_end(res.pieces[0], 10, 21 - 4 * math.sqrt(21), math.asin(0.4))
    res = simulate(sc(TIE_B), 3, 15, theta_deg=270, digits=50)
    assert res.outcome is Outcome.OBSTACLE
    assert_end(res.pieces[-1], 10 + SQ3, 10, rad(-120))
    import mpmath

    with mpmath.workdps(50):
        want = 12 - 2 * mpmath.sqrt(2)
        (c,) = cell_exit(10, 2, Fraction(45), "both", 1, 1, Fraction(0), digits=50)
        assert abs(c.y - want) < mpmath.mpf(10) ** -40
