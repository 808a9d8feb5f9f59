"""Following configurations: circles carried across cells, and cycle leaves that inherit "unsafe".

The points in ``tests/data/follow_points.json`` are configurations of two random scenarios of the
deep tier (``random_scenario`` from the generator seed) that ``classify`` once left undecided:

- ``circling``: the aircraft turns right for ever on one circle through a dozen cells (the
  50-digit simulator reports a loop).  Recomputed crossing by crossing, the product enclosures grew
  about a thousandfold per lap and never closed a cycle; with the circle's centre carried from cell to
  cell they stay tight, the lap closes, and the configuration is proved safe.
- ``merging``: a turn that may end exactly on a border gives two candidates (turn completed, on the
  exact-heading line; not completed, with a numeric heading) that continue into the same state.  The
  second was closed as a cycle leaf inside the first and counted "safe", which made the AND node
  undecided although the first is proved unsafe.  A cycle leaf now inherits a proved "unsafe".

The expected verdicts come from the 50-digit reference simulator, not from the verifier.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import vfexact.engine as E
from vfexact import Outcome, Scenario, simulate
from vfexact.fields import random_scenario
from vfexact.geometry import Side
from vfexact.verify import SIDE_INDEX, SIDES, VerifySettings, verify
from vfexact.verify.branches import Tree, _circle_within
from vfexact.verify.codes import _SAFE, _UNDECIDED, _UNSAFE
from vfexact.verify.follower import Follower, FollowerRules
from vfexact.verify.layout import Layout
from vfexact.verify.propagation import Propagator

DATA = json.loads((Path(__file__).parent / "data" / "follow_points.json").read_text())


def _scenario(case):
    c = DATA[case]
    return random_scenario(np.random.default_rng(c["generator_seed"]), min_size=6, max_size=12, kinds=(c["kind"],))


@pytest.mark.parametrize("case, verdict, outcome", [("circling", "safe", Outcome.LOOP),
                                                    ("merging", "unsafe", Outcome.OBSTACLE)])
def test_formerly_undecided_configurations_are_decided(case, verdict, outcome):
    sc = _scenario(case)
    pts = np.asarray(DATA[case]["points"])
    for p in pts:
        assert simulate(sc, *p, digits=50).outcome is outcome
    res = verify(sc, VerifySettings(samples_per_cell=16))
    assert list(res.classify(pts)) == [verdict] * len(pts)


def test_circle_knowledge_must_cover_the_recorded_node():
    """A branch closes a cycle inside a recorded node only if its circle knowledge is at least the
    node's: the node's subtree was followed under its centre enclosure."""
    none = (-1, np.nan, np.nan, np.nan, np.nan, -1, -1)
    rec = (1, 0.0, 1.0, 5.0, 6.0, -1, -1)
    assert _circle_within(none, none) and _circle_within(rec, none)
    assert not _circle_within(none, rec)
    assert _circle_within((1, 0.2, 0.8, 5.1, 5.9, -1, -1), rec)
    assert not _circle_within((0, 0.2, 0.8, 5.1, 5.9, -1, -1), rec)  # the other turn: another circle
    assert not _circle_within((1, -0.1, 0.8, 5.1, 5.9, -1, -1), rec)
    # a node followed with an exact centre coordinate covers only branches with the same one
    exact = (1, 0.0, 1.0, 5.0, 6.0, 7, -1)
    assert _circle_within((1, 0.2, 0.8, 5.1, 5.9, 7, -1), exact)
    assert _circle_within((1, 0.2, 0.8, 5.1, 5.9, 7, 3), exact)
    assert not _circle_within((1, 0.2, 0.8, 5.1, 5.9, -1, -1), exact)
    assert not _circle_within((1, 0.2, 0.8, 5.1, 5.9, 8, -1), exact)
    assert _circle_within((1, 0.2, 0.8, 5.1, 5.9, 7, 3), rec)  # more knowledge than the node: covered
    # the same for the centre's offset on a heading's normal
    offset = (1, 0.0, 1.0, 5.0, 6.0, -1, -1, 4)
    assert _circle_within((1, 0.2, 0.8, 5.1, 5.9, -1, -1, 4), offset)
    assert not _circle_within((1, 0.2, 0.8, 5.1, 5.9, -1, -1, -1), offset)
    assert not _circle_within((1, 0.2, 0.8, 5.1, 5.9, -1, -1, 5), offset)


def test_cycle_leaf_inherits_unsafe_only_from_its_reference():
    # root 0: AND of leaf 1 (proved unsafe) and leaf 2 (a cycle leaf inside node 1)
    t = Tree(1)
    a, b = t.split(0, 1, 2)
    t.value[a] = _UNSAFE
    t.value[b] = _SAFE
    assert t.evaluate(0) == _UNDECIDED  # as a plain "safe" leaf, the AND disagrees
    t.refs[0] = [(b, a)]
    assert t.evaluate(0) == _UNSAFE
    # a cycle leaf whose reference is safe stays safe; the root is safe only if everything is
    t2 = Tree(1)
    a, b = t2.split(0, 1, 2)
    t2.value[a] = _SAFE
    t2.value[b] = _SAFE
    t2.refs[0] = [(b, a)]
    assert t2.evaluate(0) == _SAFE
    # a reference left undecided gives the leaf nothing
    t3 = Tree(1)
    a, b = t3.split(0, 1, 2)
    t3.value[b] = _SAFE
    t3.refs[0] = [(b, a)]
    assert t3.evaluate(0) == _UNDECIDED


# A 4 x 4 part of a deep-tier field (seed 29: d = 5/2, r = 6/5, tie "left"), north row first.  The
# map edge is the obstacle.  Around the grid point (12.5, 15) of the full map (here (5, 5)): cells
# commanding 0, 270 / 90, 135, so a turn may end exactly on a border, and a trajectory entering the
# 270 cell from the west at heading 0 leaves it at exactly r from the grid line.
_RING = [["G", Fraction(733, 10), 180, 180],
         [270, 0, 270, Fraction(439, 2)],
         [Fraction(381, 10), 0, 90, 135],
         [Fraction(2181, 10), Fraction(2499, 10), 270, 315]]
# configurations that circle for ever (the 50-digit simulator reports a loop):
_RING_LOOPS = [
    # through the turn that ends exactly on the border y = 5 (its centre, (7.4, 5), lies on it):
    # the exit position is exactly r = 6/5 each lap, so the lap returns to the same exact state
    (3.3263630114009715, 6.882340791830998, -0.022506033590641294),
    # round a circle whose centre is on the same line at an unknown x: each lap returns exactly to
    # the position it started from (an affine form S + 0 in the unknown position S)
    (6.697930032305116, 3.1730193093498933, 1.8939611559947922),
    (2.14445243464227, 3.6585075258507533, 3.1227838814744713),
]


def _follower_without_sets(sc, **rules):
    """A follower whose border sets are undecided everywhere: every configuration is followed until
    its branches reach the map edge, a goal, or close a cycle."""
    L = Layout(sc, VerifySettings(s_boxes=8, heading_boxes=8, line_boxes=16))
    P = Propagator(L)
    P.S2o[:] = True
    P.S1o[:] = True
    return Follower(P, FollowerRules(**rules))


def test_exact_centres_close_cycles_through_coincidences():
    sc = Scenario.from_rows(_RING, cell_size=Fraction(5, 2), turn_radius=Fraction(6, 5), tie="left",
                            outside="obstacle")
    pts = np.array(_RING_LOOPS)
    for p in pts:
        assert simulate(sc, *p, digits=50).outcome is Outcome.LOOP
    assert _follower_without_sets(sc).classify(pts, 400).tolist() == [_SAFE] * len(pts)
    # the same follower without the exact values: the enclosures grow each lap and never close
    assert _follower_without_sets(sc, exact_states=False).classify(pts, 400).tolist() == [_UNDECIDED] * len(pts)


def test_affine_forms():
    lin = Follower._lin
    s = (0, Fraction(1), Fraction(0))
    assert lin([(1, s)], Fraction(3, 2)) == (0, 1, Fraction(3, 2))
    assert lin([(2, (0, Fraction(1), Fraction(1))), (-1, (0, Fraction(1), Fraction(5)))], 0) == (0, 1, -3)
    assert lin([(1, s), (-1, s)], 7) == (-1, 0, 7)  # the unknown cancels: a rational
    assert lin([(1, s), (1, (1, Fraction(1), Fraction(0)))], 0) is None  # two unknowns
    assert lin([(1, None)], 0) is None


def test_exact_perpendicular_crossing_takes_the_tie_rule():
    """Deep-tier seed 2 (adversarial, d = 1, r = 4.82, tie "both"): a circle centred exactly on the
    grid line y = 5 crosses it perpendicularly, at exactly 270 degrees, into a cell commanding 90: a
    tie, and under "both" one of the two turns reaches the obstacle.  The branch knows the heading
    exactly (no exact-heading line exists for it there) and is stepped with the tie's OR."""
    sc = random_scenario(np.random.default_rng(2002), min_size=6, max_size=12, kinds=("adversarial",))
    pts = np.array([(3.543430003478348, 11.303077730141622, -1.6309664744168213),
                    (3.4760709952568947, 11.5538940844725, -1.551479145592307),
                    (3.505474647410402, 9.689348759572304, -1.3687406183969038)])
    for p in pts:
        assert simulate(sc, *p, digits=50).outcome is Outcome.OBSTACLE
    assert _follower_without_sets(sc).classify(pts, 400).tolist() == [_UNSAFE] * len(pts)
    # with the heading only as an enclosure, the two turns are an AND (which is true is unknown)
    assert _follower_without_sets(sc, exact_headings=False).classify(pts, 400).tolist() == [_UNDECIDED] * len(pts)


# Another 4 x 4 part of the same field, one row higher: cells commanding 73.3 and 253.3 degrees
# (opposite, so every arrival from one into the other is a tie), with 180 and 0 around them.
_UTURNS = [[180, Fraction(346, 5), 0, 0],
           [90, Fraction(2533, 10), 180, 135],
           ["G", Fraction(733, 10), 180, 180],
           [270, 0, 270, Fraction(439, 2)]]


def test_line_offsets_close_cycles_of_u_turns():
    """Loops of two U-turns (at the tie, and a half circle over three cells) joined by straight
    flights at 73.3 and 253.3 degrees: the position along a border is an irrational function of
    the line flown, but the line's offset is an affine form that returns exactly to itself."""
    sc = Scenario.from_rows(_UTURNS, cell_size=Fraction(5, 2), turn_radius=Fraction(6, 5), tie="left",
                            outside="obstacle")
    pts = np.array([(3.80309027, 6.46162317, -3.06437728), (3.47934988, 6.15385537, -2.20247578)])
    for p in pts:
        assert simulate(sc, *p, digits=50).outcome is Outcome.LOOP
    assert _follower_without_sets(sc).classify(pts, 400).tolist() == [_SAFE] * len(pts)
    # without unknowns for the line offsets the enclosures grow each lap and never close
    assert _follower_without_sets(sc, line_offsets=False).classify(pts, 400).tolist() == [_UNDECIDED] * len(pts)


# Three by two cells of the same field (north row first): a figure of eight round the grid point (5, 2.5).
# The left-turning circle of radius r centred at (x_c, 2.5), x_c = 5 + r sin 39.5 deg, runs through cells
# (1, 0), (2, 0), (2, 1), (1, 1).  Its turn in (2, 1) ends exactly on x = 5 at the command 219.5 deg
# (the point at heading 219.5 is x_c - r sin 39.5), and its turn in (1, 1) ends exactly on y = 2.5 at
# 270 deg, the tie of (1, 0)'s command 90 deg, which under "left" turns left again: a limit cycle,
# and every circle centred on y = 2.5 a little left of x_c repeats exactly as well.  A centre at
# x_c + e (e > 0) flies straight for e / cos 39.5 deg after the turn in (2, 1), which moves the centre
# to (x_c, 2.5 - e tan 39.5 deg); the turn in (1, 1) then crosses y = 2.5 before completing, (1, 0)
# turns right (the shorter way), and the right-hand lobe through (0, 0) and (0, 1) completes its turn
# at 270 deg and comes back to y = 2.5 at x* + 2 (r - sqrt(r^2 - (e tan 39.5 deg)^2)), about
# x* + 0.57 e^2, x* = x_c - r: lap after lap the offset shrinks quadratically and never reaches 0, so
# no lap repeats exactly, and once it is below the enclosures' width a box holds both the limit
# (ending exactly on the borders) and the lobe (crossing them first).
_EIGHT = [[0, 270, Fraction(439, 2)], [0, 90, 135]]
_EIGHT_LOOPS = [
    (5.992046182223505, 1.6062944618307584, 0.11015971430913352),
    (0.10902210272859952, 3.203803868144429, -1.429035719941507),
    (2.3795838020753677, 2.9496082495581715, 1.0564204176290621),
    (5.0429011380845905, 3.4317539596554396, -2.3533877676524737),
]


def test_loops_converging_to_a_coincidence_are_proved_safe():
    """Configurations that converge to the limit cycle of ``_EIGHT`` (the 50-digit simulator reports
    loops), and the segments of the 270 deg line on y = 2.5 round x*, followed as sets: all safe.
    What decides them: a turn still turning at an exit has a heading that still needs the turn, its
    completion is inside the cell, and a circle cannot cross a side before it reaches the side's
    outward normal unless its centre lies beyond the side, so the lobe's centres are cut to y <= 2.5
    and, mirrored at the reversal, to y >= 2.5 on the right-hand lobe, which then cannot cross
    y = 2.5 before completing (docs/verifier.md, "Verdicts")."""

    sc = Scenario.from_rows(_EIGHT, cell_size=Fraction(5, 2), turn_radius=Fraction(6, 5), tie="left",
                            outside="obstacle")
    pts = np.array(_EIGHT_LOOPS)
    for p in pts:
        assert simulate(sc, *p, digits=50).outcome is Outcome.LOOP
    F = _follower_without_sets(sc)
    assert F.classify(pts, 400).tolist() == [_SAFE] * len(pts)
    # the segment [x* - w, x* + w] of the exact heading 270 deg into (1, 0) across its north side
    L = F.L
    bid = 4 * L.T.index[(1, 0)] + SIDE_INDEX[Side.N]
    h = L.heads[bid].index(Fraction(270))
    s_star = 2.5 + 1.2 * math.sin(math.radians(39.5)) - 1.2  # x* - 2.5, along the border
    for w in (1e-9, 1e-6, 1e-3, 1e-2):
        got = F.classify_sets([bid], [s_star - w], [s_star + w], [np.nan], [np.nan], [h], 64)
        assert got.tolist() == [_SAFE], w
        for x in (s_star - w, s_star, s_star + w):
            assert simulate(sc, 2.5 + x, 2.5, theta_deg=270, digits=50).outcome is Outcome.LOOP


def test_flight_along_a_line_through_a_vertex_is_never_safe():
    """A turn from an exact 120° ends exactly on its cell's north line with the command (0°) along it;
    the flight along the line reaches a vertex, where both cells ahead are explored (docs/model-decisions.md,
    4): only the diagonal one leads on, along the next line, to an obstacle vertex.  The 50-digit simulator
    reaches the obstacle; the follower, which continues a corner exit into the side's neighbour only,
    must not call the configuration safe (it answers "undecided")."""
    from vfexact.scenario import loads_scenario

    sc = loads_scenario(json.dumps({
        "vfexact": 1, "name": "line-through-vertex", "cell_size": 3, "turn_radius": 2, "tie": "left",
        "outside": "exit", "rows": [[90, 0, "#"], [0, 270, 270], [120, 270, 270]],
    }))
    sim = simulate(sc, 1, 3, theta_deg=120, digits=50)
    assert sim.outcome is Outcome.OBSTACLE and "along_line" in sim.events and "vertex" in sim.events
    res = verify(sc, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=16))
    L = res._L
    bid = 4 * L.T.index[(0, 1)] + 1  # the south border of cell (0, 1)
    assert SIDES[bid % 4].value == "S"
    h = L.heads[bid].index(Fraction(120))
    code = Follower(res._P).classify_border([bid], [1.0], [0.0], [h], 400)[0]
    assert code != _SAFE
    assert res.cell_status(0, 1) != "safe"


# ---------------------------------------------------------------------------
# circles the policy keeps the vehicle on (Follower.invariant_circle)
# ---------------------------------------------------------------------------

#: tests/data/handsolved/tie-left.json: columns 0-1 command 0 deg, column 2 180 deg, obstacle row on top
_TIE_ROWS = [["#", "#", "#"], [0, 0, 180], [0, 0, 180], [0, 0, 180]]


def _axis_points(g, cx, cy, r):
    """The four points of the circle where the heading is on an axis, with that heading (degrees): exact
    rationals, so that the simulator starts exactly on the circle."""
    sgn = 1 if g == E.TURN_L else -1  # counter-clockwise: p = c + r (sin th, -cos th)
    out = []
    for th, (sx, cx_) in ((0, (0, 1)), (90, (1, 0)), (180, (0, -1)), (270, (-1, 0))):
        out.append((cx + sgn * r * sx, cy - sgn * r * cx_, th))
    return out


@pytest.mark.parametrize("tie, g, centre, kept", [
    ("left", E.TURN_L, (20, 6), True),  # Lemma 4 (b) of tie-both.md: circles for ever, through (20, 10)
    ("left", E.TURN_L, (20, 14), True),  # through the vertices (20, 10) and (20, 18)
    ("left", E.TURN_L, (20, 26), False),  # reaches y = 30: the obstacle row
    ("left", E.TURN_R, (20, 6), False),  # clockwise at the tie points: the tie turns left
    ("right", E.TURN_R, (20, 6), True),
    ("both", E.TURN_L, (20, 6), False),  # either turn may happen at the tie
])
def test_circles_centred_on_the_interface_are_kept(tie, g, centre, kept):
    """On the tie map, a circle centred exactly on x = 20 is flown for ever, the turn ending exactly on
    the interface and the tie starting it again; the lemma proves it, and the 50-digit simulator
    agrees from the four exact points of the circle where the heading is on an axis."""
    sc = Scenario.from_rows(_TIE_ROWS, cell_size=10, turn_radius=4, tie=tie, outside="exit")
    F = _follower_without_sets(sc)
    c = tuple(Fraction(v) for v in centre)
    assert F.invariant_circle(g, (c[0], c[0]), (c[1], c[1])) is kept
    if kept:
        for x, y, th in _axis_points(g, c[0], c[1], Fraction(4)):
            assert simulate(sc, x, y, theta_deg=th, digits=50).outcome is Outcome.LOOP


def test_circles_off_the_interface_are_not_kept():
    """A centre 1 mm west of the interface: the turn crosses x = 20 before it ends, the next cell turns
    the other way, and the vehicle zigzags up the interface into the obstacle (Lemma 4 (c)).  A box
    of centres that contains such a centre is not proved either."""
    sc = Scenario.from_rows(_TIE_ROWS, cell_size=10, turn_radius=4, tie="left", outside="exit")
    F = _follower_without_sets(sc)
    w = Fraction(1, 1000)
    assert simulate(sc, 24 - w, 6, theta_deg=90, digits=50).outcome is Outcome.OBSTACLE
    assert not F.invariant_circle(E.TURN_L, (20 - w, 20 - w), (Fraction(6), Fraction(6)))
    assert not F.invariant_circle(E.TURN_L, (20 - w, Fraction(20)), (Fraction(6), Fraction(6)))
    # a box of centres on the interface is proved as a whole
    assert F.invariant_circle(E.TURN_L, (Fraction(20), Fraction(20)), (Fraction(5), Fraction(13)))


def _rotation_map(rng, n):
    """A random n x n map of axis commands, obstacles and goals, with 2 x 2 blocks that circulate round
    their middle vertex planted in it (counter-clockwise or clockwise); and those vertices (i, j)."""
    kinds = [0, 90, 180, 270, 0, 90, 180, 270, "#", "G"]
    rows = [[kinds[int(rng.integers(len(kinds)))] for _ in range(n)] for _ in range(n)]
    middles = []
    for _ in range(rng.integers(1, 3)):
        i, j = (int(v) for v in rng.integers(0, n - 1, size=2))  # the block's south-west cell (i, j)
        middles.append((i + 1, j + 1))
        ccw = rng.random() < 0.5
        block = {(0, 0): 0, (1, 0): 90, (1, 1): 180, (0, 1): 270} if ccw else {(0, 0): 90, (0, 1): 0, (1, 1): 270, (1, 0): 180}
        for (di, dj), h in block.items():
            rows[n - 1 - (j + dj)][i + di] = h
    return rows, middles


def test_kept_circles_never_reach_the_obstacle_under_the_simulator():
    """Random maps with circulating blocks; random circles centred on grid vertices, on grid lines and
    off them, of random radius and direction.  Wherever the lemma says the circle is kept, the
    50-digit simulator started at the circle's four exact axis points never reaches the obstacle."""
    rng = np.random.default_rng(5)
    kept = 0
    for _ in range(100):
        n = int(rng.integers(3, 6))
        d = Fraction(int(rng.integers(2, 11)), int(rng.integers(1, 3)))
        rows, middles = _rotation_map(rng, n)
        sc = Scenario.from_rows(rows, cell_size=d, turn_radius=d * Fraction(int(rng.integers(1, 12)), 8),
                                tie=str(rng.choice(["left", "right", "both"])), outside=str(rng.choice(["exit", "obstacle"])))
        F = _follower_without_sets(sc)
        r = sc.r
        for _ in range(16):
            u, v = (Fraction(int(rng.integers(0, 4 * n + 1)), 4) * d for _ in range(2))
            if rng.random() < 0.3:  # the middle of a circulating block
                u, v = (m * d for m in middles[int(rng.integers(len(middles)))])
            elif rng.random() < 0.6:  # on a vertex or a grid line
                u = Fraction(round(u / d)) * d
                if rng.random() < 0.5:
                    v = Fraction(round(v / d)) * d
            g = int(rng.choice([E.TURN_L, E.TURN_R]))
            if not F.invariant_circle(g, (u, u), (v, v)):
                continue
            kept += 1
            for x, y, th in _axis_points(g, u, v, r):
                if not (0 <= x <= n * d and 0 <= y <= n * d):
                    continue
                cells = [(i, j) for i in {math.floor(x / d), math.ceil(x / d) - 1} for j in {math.floor(y / d), math.ceil(y / d) - 1}
                         if 0 <= i < n and 0 <= j < n]
                if not any(sc.kind(i, j).value == "free" for i, j in cells):
                    continue
                out = simulate(sc, x, y, theta_deg=th, digits=50).outcome
                assert out is not Outcome.OBSTACLE, (sc, g, u, v, x, y, th)
    assert kept >= 100, kept
