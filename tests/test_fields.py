"""Quick tests of the synthetic scenario generators (vfexact.fields)."""

from __future__ import annotations

from collections import Counter, deque
from fractions import Fraction

import numpy as np
import pytest

from vfexact import fields
from vfexact.scenario import CellKind, Outside, Scenario, Tie, loads_scenario

GENERATORS = {
    "smooth": fields.smooth,
    "planner_like": fields.planner_like,
    "adversarial": fields.adversarial,
}


def _check_valid(sc: Scenario) -> None:
    assert isinstance(sc, Scenario)
    assert sc.free_cells(), "at least one free cell"
    for (i, j) in sc.free_cells():
        q = sc.heading(i, j)
        assert isinstance(q, Fraction) and 0 <= q < 360
        assert (q * 10).denominator == 1, f"heading {q} is not a multiple of 0.1 degree"
    # exact decimals: the JSON text reads back to an equal scenario
    assert loads_scenario(sc.to_json()) == sc


def _angle(a: Fraction, b: Fraction) -> float:
    e = float((a - b) % 360)
    return min(e, 360 - e)


def _neighbour_differences(sc: Scenario) -> list[float]:
    out = []
    for (i, j) in sc.free_cells():
        for di, dj in ((1, 0), (0, 1)):
            if sc.in_map(i + di, j + dj) and sc.kind(i + di, j + dj) is CellKind.FREE:
                out.append(_angle(sc.heading(i + di, j + dj), sc.heading(i, j)))
    return out


def _opposing_pairs(sc: Scenario) -> int:
    n = 0
    for (i, j) in sc.free_cells():
        for di, dj in ((1, 0), (0, 1)):
            if sc.in_map(i + di, j + dj) and sc.kind(i + di, j + dj) is CellKind.FREE:
                n += (sc.heading(i + di, j + dj) - sc.heading(i, j)) % 360 == 180
    return n


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_deterministic_from_seed(kind):
    gen = GENERATORS[kind]
    a = gen(6, 5, seed=123)
    b = gen(6, 5, seed=123)
    assert a == b and a.to_json() == b.to_json()
    assert gen(6, 5, seed=np.random.default_rng(123)) == a  # a Generator works too
    others = {gen(6, 5, seed=s).to_json() for s in range(124, 130)}
    assert a.to_json() not in others


@pytest.mark.parametrize("kind", sorted(GENERATORS))
@pytest.mark.parametrize("size", [(1, 1), (1, 2), (2, 1), (3, 3), (8, 5), (12, 12)])
def test_valid_for_many_seeds(kind, size):
    nx, ny = size
    for seed in range(15):
        sc = GENERATORS[kind](nx, ny, seed=seed, tie="left", outside="exit")
        assert (sc.nx, sc.ny) == (nx, ny)
        assert sc.tie is Tie.LEFT and sc.outside is Outside.EXIT
        _check_valid(sc)


def test_parameters_are_passed_through():
    sc = fields.smooth(4, 3, seed=1, d=2.5, r=7)
    assert sc.d == Fraction(5, 2) and sc.r == 7
    sc = fields.adversarial(4, 3, seed=1, d=1, r=Fraction(3, 10))
    assert sc.r == Fraction(3, 10)


def test_smooth_is_smooth_and_obstacles_follow_fraction():
    smooth = [np.mean(_neighbour_differences(fields.smooth(8, 8, seed=s))) for s in range(20)]
    rough = [np.mean(_neighbour_differences(fields.adversarial(8, 8, seed=s, obstacle_fraction=0.0))) for s in range(20)]
    assert np.mean(smooth) < 30 < np.mean(rough)
    for mode in ("waves", "vortex"):
        assert fields.smooth(5, 5, seed=3, mode=mode).name == f"smooth-{mode}"
    sc = fields.smooth(5, 4, seed=2)
    assert all(sc.kind(i, j) is CellKind.FREE for (i, j) in sc.cells())
    sc = fields.smooth(10, 10, seed=2, obstacle_fraction=0.3)
    assert sum(sc.kind(i, j) is CellKind.OBSTACLE for (i, j) in sc.cells()) == 30
    sc = fields.smooth(2, 2, seed=2, obstacle_fraction=1.0)
    assert len(sc.free_cells()) == 1
    with pytest.raises(ValueError):
        fields.smooth(3, 3, seed=1, mode="spiral")
    with pytest.raises(ValueError):
        fields.smooth(0, 3, seed=1)


def _reachable_from_goal(sc: Scenario) -> set[tuple[int, int]]:
    """8-connected, no diagonal move past an obstacle corner (as the generator's wavefront)."""
    goals = [(i, j) for (i, j) in sc.cells() if sc.kind(i, j) is CellKind.GOAL]
    seen = set(goals)
    todo = deque(goals)

    def blocked(i, j):
        return not sc.in_map(i, j) or sc.kind(i, j) is CellKind.OBSTACLE

    while todo:
        i, j = todo.popleft()
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                ni, nj = i + di, j + dj
                if (di, dj) == (0, 0) or blocked(ni, nj) or (ni, nj) in seen:
                    continue
                if di and dj and (blocked(ni, j) or blocked(i, nj)):
                    continue
                seen.add((ni, nj))
                todo.append((ni, nj))
    return seen


_DIRS = {0: (1, 0), 45: (1, 1), 90: (0, 1), 135: (-1, 1), 180: (-1, 0), 225: (-1, -1), 270: (0, -1), 315: (1, -1)}


def test_planner_like_points_down_the_wavefront():
    for seed in range(25):
        sc = fields.planner_like(7, 6, seed=seed)
        _check_valid(sc)
        goals = [c for c in sc.cells() if sc.kind(*c) is CellKind.GOAL]
        assert len(goals) == 1
        reach = _reachable_from_goal(sc)
        for cell in sc.free_cells():
            if cell not in reach:
                continue
            # following the headings from a cell that can reach the goal gets there
            seen = set()
            c = cell
            while sc.kind(*c) is CellKind.FREE:
                assert c not in seen, f"seed {seed}: the policy cycles through {c}"
                seen.add(c)
                q = sc.heading(*c)
                assert q.denominator == 1 and int(q) in _DIRS, f"seed {seed}: heading {q} is not a multiple of 45"
                di, dj = _DIRS[int(q)]
                c = (c[0] + di, c[1] + dj)
                assert sc.in_map(*c) and sc.kind(*c) is not CellKind.OBSTACLE
            assert sc.kind(*c) is CellKind.GOAL


def test_planner_like_jitter_keeps_tenths():
    sc = fields.planner_like(8, 8, seed=4, jitter=7.5)
    _check_valid(sc)
    assert any(sc.heading(*c) % 45 != 0 for c in sc.free_cells())


def test_adversarial_has_opposing_pairs_and_special_headings():
    counts = Counter()
    for seed in range(30):
        sc = fields.adversarial(6, 6, seed=seed)
        _check_valid(sc)
        assert _opposing_pairs(sc) >= 1, f"seed {seed}: no opposing pair"
        for c in sc.free_cells():
            q = sc.heading(*c)
            counts["90"] += q % 90 == 0
            counts["45"] += q % 45 == 0 and q % 90 != 0
            counts["other"] += q % 45 != 0
    assert counts["90"] and counts["45"] and counts["other"]
    # the smallest maps with two adjacent free cells still get a pair
    for seed in range(10):
        sc = fields.adversarial(2, 1, seed=seed, obstacle_fraction=0.0, goal_fraction=0.0)
        assert _opposing_pairs(sc) == 1


def test_random_scenario_ranges_and_determinism():
    rng = np.random.default_rng(99)
    kinds, ties, outs = Counter(), Counter(), Counter()
    for _ in range(90):
        sc = fields.random_scenario(rng)
        _check_valid(sc)
        assert 3 <= sc.nx <= 8 and 3 <= sc.ny <= 8
        assert Fraction(3, 10) <= sc.r / sc.d <= 5
        kinds[sc.name.split("-")[0]] += 1
        ties[sc.tie] += 1
        outs[sc.outside] += 1
    assert set(kinds) == set(fields.KINDS)
    assert set(ties) == set(Tie) and set(outs) == set(Outside)
    a = [fields.random_scenario(np.random.default_rng(5)) for _ in range(2)]
    assert a[0] == a[1] and a[0].name == a[1].name
    sc = fields.random_scenario(np.random.default_rng(5), min_size=2, max_size=2, kinds=("adversarial",))
    assert (sc.nx, sc.ny) == (2, 2) and sc.name.startswith("adversarial-")
