"""Hand-solved scenarios (``tests/data/handsolved``): answers derived by hand.

Each scenario ``NAME.json`` comes with ``NAME.md`` (the derivation) and
``NAME.expected.json`` (every free cell's status, probe configurations well
away from the boundary of the unsafe set, and some exact unsafe volume
fractions).  Checked here:

* the data files themselves (complete, consistent);
* every probe against the reference simulator at 50 digits (runs today);
* the quoted quadrature values against ``quadrature.py``, and the safe cells
  and unsafe fractions against sampling with the vectorised simulator;
* the exact verifier, once ``vfexact.verify`` exists: every free cell's
  status, every probe's classification, and that each given unsafe fraction
  lies within the verifier's bounds, which are at most 0.05 wide.

Scenarios with opposing neighbours (ties on sets of positive measure) are
sampled and verified in the slow tier.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

import vfexact as vf
from vfexact.montecarlo import cell_samples
from vfexact.vecsim import BUDGET, OBSTACLE, run

DATA = Path(__file__).parent / "data" / "handsolved"
NAMES = sorted(p.name[: -len(".expected.json")] for p in DATA.glob("*.expected.json"))
STATUSES = {"safe", "unsafe"}
MAX_BOUND_WIDTH = 0.05


@functools.cache
def _expected(name: str) -> dict:
    return json.loads((DATA / f"{name}.expected.json").read_text(encoding="utf-8"))


@functools.cache
def _scenario(name: str) -> vf.Scenario:
    return vf.load_scenario(DATA / f"{name}.json")


def _cell(key: str) -> tuple[int, int]:
    i, j = key.split(",")
    return int(i), int(j)


def _probe_id(name: str, k: int) -> str:
    p = _expected(name)["probes"][k]
    return f"{name}-({p['x']},{p['y']},{p['theta_deg']})"


PROBES = [(name, k) for name in NAMES for k in range(len(_expected(name)["probes"]))]
PROBE_IDS = [_probe_id(name, k) for name, k in PROBES]
FRACTIONS = [(name, key) for name in NAMES for key in _expected(name).get("unsafe_fraction", {})]


def _has_opposing_neighbours(sc: vf.Scenario) -> bool:
    """Two free neighbours commanding exactly opposite headings (every arrival is a tie)."""
    for i, j in sc.free_cells():
        for ni, nj in ((i + 1, j), (i, j + 1)):
            if sc.in_map(ni, nj) and sc.kind(ni, nj) is vf.CellKind.FREE:
                if (sc.heading(i, j) - sc.heading(ni, nj)) % 360 == 180:
                    return True
    return False


# Where opposing neighbours make ties on sets of positive measure, sampling
# (about 20 s per scenario) and, as the verifier stands, verification (many
# minutes) are slow: those scenarios run in the slow tier.  Everything else
# takes a few seconds at most.
_TIE_MAPS = {name for name in NAMES if _has_opposing_neighbours(_scenario(name))}


def _tier(name: str, *rest):
    values = (name, *rest)
    return pytest.param(*values, marks=pytest.mark.slow) if name in _TIE_MAPS else pytest.param(*values)


def _verify_tier(name: str, *rest):
    """The verifier on the tie maps (every arrival a tie, loops between the opposing cells) takes
    half a minute to a minute and a half each at the resolution below: the slow tier."""
    return _tier(name, *rest)


TIERED_NAMES = [_tier(name) for name in NAMES]
VERIFY_NAMES = [_verify_tier(name) for name in NAMES]
VERIFY_FRACTIONS = [_verify_tier(name, key) for name, key in FRACTIONS]


# ---------------------------------------------------------------------------
# the data files
# ---------------------------------------------------------------------------


def test_every_scenario_has_its_files():
    scenarios = sorted(p.stem for p in DATA.glob("*.json") if not p.name.endswith(".expected.json"))
    assert scenarios == NAMES
    assert len(NAMES) >= 6
    for name in NAMES:
        assert (DATA / f"{name}.md").is_file(), name
        assert _expected(name)["scenario"] == f"{name}.json"


@pytest.mark.parametrize("name", NAMES)
def test_expected_file_is_complete_and_consistent(name):
    sc, exp = _scenario(name), _expected(name)
    d = float(sc.d)
    status = exp["cell_status"]
    assert {_cell(k) for k in status} == set(sc.free_cells())
    assert set(status.values()) <= STATUSES
    assert exp["probes"], "every scenario has probes"
    for p in exp["probes"]:
        assert set(p) == {"cell", "x", "y", "theta_deg", "expected", "why"}, p
        assert p["expected"] in STATUSES and p["why"].strip()
        i, j = p["cell"]
        assert sc.kind(i, j) is vf.CellKind.FREE, p
        # strictly inside its cell, at least 2% of d from every border
        for v, k in ((p["x"], i), (p["y"], j)):
            assert k * d + 0.02 * d <= v <= (k + 1) * d - 0.02 * d, p
        if status[f"{i},{j}"] == "safe":
            assert p["expected"] == "safe", f"unsafe probe in a cell expected safe: {p}"
    for key, f in exp.get("unsafe_fraction", {}).items():
        assert set(f) == {"value", "tolerance", "derivation"}, key
        assert 0.0 <= f["value"] <= 1.0 and 0.0 <= f["tolerance"] <= 1e-6 and f["derivation"].strip()
        # a cell is safe exactly when none of its volume is unsafe (every unsafe
        # cell here is unsafe on an open set of configurations)
        assert (f["value"] == 0.0) == (status[key] == "safe"), key


# ---------------------------------------------------------------------------
# the reference simulator (independent of the verifier)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name,k", PROBES, ids=PROBE_IDS)
def test_probe_agrees_with_reference_simulator(name, k):
    """Reaching the obstacle (worst continuation over ties) <=> expected unsafe."""
    p = _expected(name)["probes"][k]
    res = vf.simulate(_scenario(name), p["x"], p["y"], theta_deg=str(p["theta_deg"]), digits=50)
    assert res.outcome.decided, res.reason
    assert (res.outcome is vf.Outcome.OBSTACLE) == (p["expected"] == "unsafe"), (p["why"], res.reason)


def _quadrature():
    spec = importlib.util.spec_from_file_location("handsolved_quadrature", DATA / "quadrature.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quadrature_values_are_those_quoted():
    q = _quadrature()
    fast = {"panels": 60}  # converged to ~1e-7 already
    computed = {
        ("corridor-exit", "0,0"): q.corridor_exit_fraction(0, **fast),
        ("corridor-exit", "0,1"): q.corridor_exit_fraction(1, **fast),
        ("single-cell", "0,0"): q.single_cell_fraction(**fast),
        ("eastflow-wide", "2,1"): q.eastflow_wide_fraction_21(**fast),
    }
    for (name, key), value in computed.items():
        f = _expected(name)["unsafe_fraction"][key]
        assert abs(f["value"] - value) <= 1e-6, (name, key, value)
    # every value that is not a closed form comes from quadrature.py
    for name, key in FRACTIONS:
        if _expected(name)["unsafe_fraction"][key]["tolerance"] > 1e-12:
            assert (name, key) in computed, (name, key)


def _sample_outcomes(name: str, i: int, j: int, n: int, seed: int) -> np.ndarray:
    sc = _scenario(name)
    pts = cell_samples(sc, i, j, n, seed)
    return run(sc, np.full(n, i), np.full(n, j), pts[:, 0], pts[:, 1], pts[:, 2], max_steps=5000)


def _check_sampling(name: str, n: int) -> None:
    exp = _expected(name)
    fractions = exp.get("unsafe_fraction", {})
    for key, status in exp["cell_status"].items():
        i, j = _cell(key)
        codes = _sample_outcomes(name, i, j, n, seed=2024)
        assert not (codes == BUDGET).any(), key
        share = float((codes == OBSTACLE).mean())
        if status == "safe":
            assert share == 0.0, f"{name} {key}: a sample of a cell expected safe reaches the obstacle"
        if key in fractions:
            v = fractions[key]["value"]
            se = math.sqrt(max(v * (1 - v), 1.0 / n) / n)
            assert abs(share - v) <= 5 * se, (name, key, share, v)


@pytest.mark.parametrize("name", TIERED_NAMES)
def test_sampling_agrees_with_statuses_and_fractions(name):
    _check_sampling(name, 400 if name in _TIE_MAPS else 20_000)


# ---------------------------------------------------------------------------
# the exact verifier (skipped until vfexact.verify exists)
# ---------------------------------------------------------------------------


#: the resolution at which the hand-solved answers are checked: at the default 1/32 the boxes of
#: eastflow-wide column 2 that pass within 0.4 m of the obstacle's corner are not decided, and the
#: cells east of them stay undecided (sound, but not the hand-solved answer); 1/64 decides them
TOLERANCE = 1 / 64
#: uniform samples per cell for the unsafe-fraction bounds (their width shrinks as 1/sqrt(n))
SAMPLES = 4096


@functools.cache
def _verified(name: str):
    from vfexact.verify import VerifySettings, verify

    return verify(_scenario(name), VerifySettings.from_tolerance(TOLERANCE, samples_per_cell=SAMPLES))


def _result(name: str):
    pytest.importorskip("vfexact.verify")
    return _verified(name)


@pytest.mark.parametrize("name", VERIFY_NAMES)
def test_verify_cell_status(name):
    res = _result(name)
    expected = _expected(name)["cell_status"]
    got = {key: res.cell_status(*_cell(key)) for key in expected}
    assert got == expected


@pytest.mark.parametrize("name", VERIFY_NAMES)
def test_verify_classify_probes(name):
    res = _result(name)
    probes = _expected(name)["probes"]
    pts = np.array([[p["x"], p["y"], math.radians(p["theta_deg"])] for p in probes], dtype=float)
    got = [str(v) for v in np.asarray(res.classify(pts))]
    wrong = [(p["x"], p["y"], p["theta_deg"], p["expected"], g) for p, g in zip(probes, got) if g != p["expected"]]
    assert not wrong, wrong


@pytest.mark.parametrize("name,key", VERIFY_FRACTIONS, ids=[f"{n}-{k}" for n, k in FRACTIONS])
def test_verify_unsafe_fraction_bounds(name, key):
    res = _result(name)
    f = _expected(name)["unsafe_fraction"][key]
    est, lo, hi = (float(v) for v in res.unsafe_fraction(*_cell(key)))
    assert lo <= est <= hi
    assert lo - f["tolerance"] <= f["value"] <= hi + f["tolerance"], (f["value"], lo, hi)
    assert hi - lo <= MAX_BOUND_WIDTH, (lo, hi)
