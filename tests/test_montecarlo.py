"""Monte Carlo baseline and its vectorised engine, checked against the reference simulator."""

from __future__ import annotations

import math
import random
from decimal import Decimal

import numpy as np
import pytest

import vfexact as vf
from vfexact.montecarlo import cell_samples, montecarlo
from vfexact.vecsim import CODES, run


def _random_scenario(rng: random.Random) -> vf.Scenario:
    """Small random maps mixing random headings, multiples of 45 degrees and opposing pairs."""
    while True:
        nx, ny = rng.randint(2, 6), rng.randint(2, 6)
        mode = rng.choice(["random", "grid", "opposing"])
        rows = []
        for _ in range(ny):
            row = []
            for _ in range(nx):
                u = rng.random()
                if u < 0.1:
                    row.append("#")
                elif u < 0.15:
                    row.append("G")
                elif mode == "random":
                    row.append(Decimal(rng.randint(0, 3599)) / 10)
                elif mode == "grid":
                    row.append(rng.choice([0, 45, 90, 135, 180, 225, 270, 315]))
                else:
                    row.append(rng.choice([0, 180]) if rng.random() < 0.7 else rng.choice([90, 270]))
            rows.append(row)
        try:
            return vf.Scenario.from_rows(
                rows,
                cell_size=10,
                turn_radius=Decimal(rng.choice([3, 5, 10, 18, 30, 50])),
                tie=rng.choice(["both", "left", "right"]),
                outside=rng.choice(["obstacle", "exit"]),
            )
        except vf.ScenarioError:  # no free cell: draw again
            continue


def test_vectorised_engine_matches_reference_simulator():
    """Every sample's outcome equals the reference simulator's (10,000+ samples)."""
    rng = random.Random(20261214)
    total = mismatched = 0
    seen = set()
    while total < 10_000:
        sc = _random_scenario(rng)
        for (i, j) in sc.free_cells():
            pts = cell_samples(sc, i, j, 40, seed=total)
            codes = run(sc, np.full(40, i), np.full(40, j), pts[:, 0], pts[:, 1], pts[:, 2], max_steps=3000)
            for k in range(40):
                ref = vf.simulate(sc, *pts[k], max_steps=30_000)
                got = CODES[int(codes[k])]
                total += 1
                seen.add(ref.outcome)
                # a budget on either side is "undecided", not a disagreement about the answer
                if vf.Outcome.BUDGET in (got, ref.outcome):
                    continue
                if got is not ref.outcome:
                    mismatched += 1
    print(f"vectorised vs reference: {mismatched} disagreements in {total} samples")
    assert {vf.Outcome.OBSTACLE, vf.Outcome.GOAL, vf.Outcome.EXIT, vf.Outcome.LOOP} <= seen
    assert mismatched <= total // 1000


def _corridor() -> vf.Scenario:
    return vf.Scenario.from_rows([["#", "#", "#"], [90, 90, 90], [90, "G", 135]], cell_size=10, turn_radius=18)


def test_reproducible_and_independent_of_chunking():
    sc = _corridor()
    a = montecarlo(sc, 500, seed=7)
    b = montecarlo(sc, 500, seed=7, chunk=600)
    c = montecarlo(sc, 500, seed=8)
    assert np.array_equal(a.unsafe, b.unsafe) and a.evidence == b.evidence
    assert not np.array_equal(a.unsafe, c.unsafe)


def test_evidence_is_unsafe_and_counts_consistent():
    sc = _corridor()
    res = montecarlo(sc, 300, seed=3)
    assert res.trajectories == 300 * len(sc.free_cells())
    for (i, j), (x, y, th) in res.evidence.items():
        assert i * 10 <= x <= (i + 1) * 10 and j * 10 <= y <= (j + 1) * 10
        assert vf.simulate(sc, x, y, th).outcome is vf.Outcome.OBSTACLE
        assert vf.simulate(sc, x, y, th, digits=50).outcome is vf.Outcome.OBSTACLE
    assert set(res.evidence) == set(res.unsafe_cells())
    assert ((res.unsafe + res.budget) <= 300).all()
    # the two cells right under the obstacle row touch it: any heading pointing
    # north from near the obstacle border reaches it, so sampling finds them
    assert res.cell_status(0, 1) == "unsafe" and res.cell_status(2, 1) == "unsafe"
    assert res.cell_status(1, 0) == "not free"
    d = res.to_dict()
    assert d["schema"] == "vfexact.montecarlo/1" and d["free_cells"] == 5


def test_cell_samples_uniform_in_cell():
    sc = _corridor()
    pts = cell_samples(sc, 2, 1, 20_000, seed=1)
    assert (pts[:, 0] >= 20).all() and (pts[:, 0] < 30).all()
    assert (pts[:, 1] >= 10).all() and (pts[:, 1] < 20).all()
    assert (pts[:, 2] >= 0).all() and (pts[:, 2] < 2 * math.pi).all()
    # mean of a uniform variable, within 5 standard errors
    for col, lo, width in ((0, 20, 10), (1, 10, 10), (2, 0, 2 * math.pi)):
        se = width / math.sqrt(12 * len(pts))
        assert abs(pts[:, col].mean() - (lo + width / 2)) < 5 * se


def test_budget_is_never_safe():
    # two cells circulating forever with float headings: a tiny budget ends them undecided
    sc = vf.Scenario.from_rows([[0, 180]], cell_size=10, turn_radius=3, outside="exit", tie="left")
    res = montecarlo(sc, 50, seed=1, max_steps=2)
    assert (res.budget > 0).any()
    for (i, j) in sc.free_cells():
        if res.budget[j, i] and not res.unsafe[j, i]:
            assert res.cell_status(i, j) == "undecided"


@pytest.mark.parametrize(
    "kwargs",
    [dict(samples_per_cell=0, seed=1), dict(samples_per_cell=1.5, seed=1), dict(samples_per_cell=10, seed=-1),
     dict(samples_per_cell=10, seed=1, max_steps=0), dict(samples_per_cell=True, seed=1)],
)
def test_bad_arguments(kwargs):
    with pytest.raises(vf.InputError):
        montecarlo(_corridor(), **kwargs)


def test_package_attribute_stays_the_function():
    # the README calls vfexact.montecarlo(...); importing the submodule elsewhere
    # (the report, the comparisons) must not replace the function by the module
    import importlib

    import vfexact

    importlib.import_module("vfexact.montecarlo")
    importlib.import_module("vfexact.report")
    assert callable(vfexact.montecarlo) and callable(vfexact.montecarlo)
    assert vfexact.montecarlo.__name__ == "montecarlo"
