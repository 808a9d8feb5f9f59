"""The box proof of cells (the last stage of ``verify``) and the set follower it rests on.

A cell whose exit borders carry outer boxes but no witness is proved safe when every one of those
boxes, followed as a set of configurations (``Follower.classify_sets``, subdivided where needed),
is proved safe.  Ground truth: the vectorised engine and the reference simulator (at 50 digits for
every configuration the faster ones call unsafe or cannot decide).
"""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

from vfexact import Outcome, load_scenario, simulate
from vfexact.fields import adversarial, random_scenario, smooth
from vfexact.geometry import HEADING_RANGE_DEG
from vfexact.vecsim import BUDGET, OBSTACLE, run
from vfexact.verify.codes import _SAFE
from vfexact.verify.follower import Follower
from vfexact.verify.workers import _classify_set_rows

V = importlib.import_module("vfexact.verify")  # the module (vfexact.verify is the function)

BOX_REASON = "proved safe by following it as a set"


@pytest.fixture(scope="module")
def smooth10():
    sc = load_scenario("examples/smooth-10x10.json")
    return sc, V.verify(sc)


def _box_proved(res):
    return [c for c in res.safe_cells() if BOX_REASON in res._cell(*c).reason]


def test_box_proof_only_turns_undecided_cells_into_safe_ones(smooth10):
    sc, res = smooth10
    proved = _box_proved(res)
    assert proved and res.stats["box_proof_proved"] == len(proved) <= res.stats["box_proof_cells"]
    base = V.verify(sc, V.VerifySettings(box_proof=False))
    assert base.stats["box_proof_proved"] == 0 and not _box_proved(base)
    assert base.unsafe_cells() == res.unsafe_cells()
    assert set(base.safe_cells()) | set(proved) == set(res.safe_cells())
    assert set(proved) <= set(base.undecided_cells())
    assert len(res.undecided_cells()) == len(base.undecided_cells()) - len(proved)
    for c in proved:
        rep = res._cell(*c)
        assert rep.witness is None and rep.unsafe_fraction == (0.0, 0.0, 0.0)
        assert rep.samples["unsafe"] == 0 and rep.samples["undecided"] == 0


def test_box_proved_cells_are_safe_under_the_simulators(smooth10):
    """Uniform configurations in every box-proved cell: the engine finds none unsafe (and the 50-digit
    simulator confirms every case the engine calls unsafe or cannot decide); classify calls them all
    safe, with the cells as proved sinks."""
    sc, res = smooth10
    proved = _box_proved(res)
    rng = np.random.default_rng(5)
    n = 2000
    d = float(sc.d)
    for (i, j) in proved:
        u = rng.random((n, 3))
        x, y, th = (i + u[:, 0]) * d, (j + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi
        codes = run(sc, np.full(n, i), np.full(n, j), x, y, th, max_steps=20_000)
        for m in np.nonzero((codes == OBSTACLE) | (codes == BUDGET))[0]:
            assert simulate(sc, x[m], y[m], th[m], digits=50).outcome is not Outcome.OBSTACLE, ((i, j), m)
        assert set(res.classify(np.column_stack([x, y, th]))) == {"safe"}


def _random_sets(L, rng, n):
    """``n`` random sets on random directed borders: boxes of several sizes in (s, heading), and
    segments of the exact-heading lines."""
    d = float(L.s_edges[-1])
    rows = []
    for _ in range(n):
        bid = int(rng.integers(L.nb))
        w = d / float(rng.choice([256, 64, 16, 4]))
        s0 = float(rng.uniform(0, d - w))
        if L.heads[bid] and rng.random() < 0.3:
            rows.append((bid, s0, s0 + w, np.nan, np.nan, int(rng.integers(len(L.heads[bid])))))
            continue
        he = L.h_edges[V.SIDES[bid % 4]]
        wh = float(he[-1] - he[0]) * w / d
        h0 = float(rng.uniform(he[0], he[-1] - wh))
        rows.append((bid, s0, s0 + w, h0, h0 + wh, -1))
    return np.asarray(rows, dtype=float)


def _border_start(L, bid, s, sc):
    i, j = L.T.cells[bid // 4]
    side = V.SIDES[bid % 4]
    d = float(sc.d)
    x0, y0 = i * d, j * d
    return {"W": (x0, y0 + s), "E": (x0 + d, y0 + s), "S": (x0 + s, y0), "N": (x0 + s, y0 + d)}[side.value]


def _check_sets(sc, n_sets, seed):
    res = V.verify(sc, V.VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=0,
                                        max_crossings=60))
    L, F = res._L, Follower(res._P)
    rng = np.random.default_rng(seed)
    rows = _random_sets(L, rng, n_sets)
    codes = _classify_set_rows(F, rows, 60)[:, 0]
    safe = np.nonzero(codes == _SAFE)[0]
    checked = 0
    for m in safe:
        bid, s0, s1, h0, h1, h = rows[m]
        bid, h = int(bid), int(h)
        for t in (0.0, 1.0, *rng.random(4)):
            s = s0 + t * (s1 - s0)
            x, y = _border_start(L, bid, s, sc)
            if h >= 0:
                kw = {"theta_deg": L.heads[bid][h]}
            else:
                lo, hi = HEADING_RANGE_DEG[V.SIDES[bid % 4]]
                th = h0 + rng.random() * (h1 - h0)
                kw = {"theta": float(np.clip(th, math.radians(lo) + 1e-9, math.radians(hi) - 1e-9))}
            out = simulate(sc, x, y, max_steps=5_000, **kw).outcome
            if out is Outcome.OBSTACLE:
                out = simulate(sc, x, y, digits=50, max_steps=5_000, **kw).outcome
            assert out is not Outcome.OBSTACLE, (sc.name, rows[m], s)
            checked += out is not Outcome.BUDGET
    return len(safe), checked


@pytest.mark.parametrize("make", [
    lambda: adversarial(5, 5, seed=11, r=2, tie="both", outside="exit"),
    lambda: adversarial(6, 6, seed=4, r=1.5, tie="left", outside="obstacle"),
    lambda: adversarial(6, 6, seed=7, r=3, tie="right", outside="exit"),
    lambda: smooth(7, 7, seed=3, r=4, obstacle_fraction=0.1, outside="exit"),
], ids=["adversarial-both", "adversarial-left", "adversarial-right", "smooth"])
def test_sets_proved_safe_hold_no_unsafe_configuration(make):
    """Random boxes and segments on random borders, followed as sets: where the follower says
    "safe", no configuration sampled in the set (its ends included) reaches the obstacle in the
    reference simulator (float, then 50 digits for every obstacle it reports; runs that exhaust the
    step budget under "both" decide nothing and are skipped)."""
    n_safe, checked = _check_sets(make(), 160, 2)
    assert n_safe >= 10  # the follower does prove sets safe
    assert checked >= 50


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_sets_proved_safe_on_random_scenarios(seed):
    """The same check on the deep tier's random scenarios (every kind, tie and outside rule)."""
    kinds = ("smooth", "planner_like", "adversarial")
    sc = random_scenario(np.random.default_rng(2000 + seed), min_size=6, max_size=12, kinds=(kinds[seed % 3],))
    _check_sets(sc, 300, seed)
