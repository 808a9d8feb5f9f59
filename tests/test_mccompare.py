"""Monte Carlo against the exact verifier (vfexact.mccompare, vfexact compare-mc).

Quick tier: the hand-solved ``eastflow-wide`` map (tests/data/handsolved),
whose cell (2, 1) has the unsafe fraction 0.0255249706 by quadrature, so a
few samples per cell miss it.  Slow tier: the campus example's done-when
criterion (examples/campus/README.md).
"""

from __future__ import annotations

import io
import json
import math
import warnings
from fractions import Fraction
from pathlib import Path

import pytest

from vfexact import cli
from vfexact.errors import InputError
from vfexact.mccompare import (
    SCHEMA,
    compare_montecarlo,
    detection_probability,
    plot_comparison,
)
from vfexact.montecarlo import montecarlo
from vfexact.scenario import load_scenario
from vfexact.sim import Outcome, simulate
from vfexact.verify import verify

ROOT = Path(__file__).resolve().parent.parent
EASTFLOW = ROOT / "tests" / "data" / "handsolved" / "eastflow-wide.json"
CAMPUS = ROOT / "examples" / "campus"
CAMPUS_SCENARIO = CAMPUS / "scenario-exit-poor.json"
CAMPUS_SEED = 0  # the seed of examples/campus/README.md
P_21 = 0.0255249706  # eastflow-wide.expected.json: unsafe fraction of cell (2, 1), by quadrature


def run_cli(argv):
    args = cli.build_parser().parse_args(argv)
    out, err = io.StringIO(), io.StringIO()
    rc = args.run(args, out, err)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def eastflow():
    sc = load_scenario(EASTFLOW)
    vr = verify(sc)
    mcs = [montecarlo(sc, n, 0) for n in (3, 10, 100)] + [montecarlo(sc, 10, s) for s in (1, 2)]
    return sc, vr, mcs, compare_montecarlo(vr, mcs)


def _resimulate_50(sc, w):
    """The witness's trajectory recomputed at 50 digits, independently of the verifier's flag."""
    if w.theta_deg_exact is not None:
        return simulate(sc, w.x, w.y, theta_deg=w.theta_deg_exact, digits=50)
    return simulate(sc, w.x, w.y, w.theta, digits=50)


# ---------------------------------------------------------------------------
# probability
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("p", [Fraction(0), Fraction(1, 3), Fraction(1, 1000), Fraction(7, 10**6), Fraction(1)])
@pytest.mark.parametrize("n", [0, 1, 10, 100, 1000])
def test_detection_probability_matches_the_exact_closed_form(p, n):
    exact = 1 - (1 - p) ** n  # rational arithmetic, no rounding
    assert detection_probability(float(p), n) == pytest.approx(float(exact), rel=1e-12, abs=1e-300)


def test_detection_probability_is_accurate_for_tiny_p_and_refuses_bad_input():
    # 1 - (1 - 1e-12)^10 = 1e-11 - 45e-24 + ...: the naive formula loses most digits here
    assert detection_probability(1e-12, 10) == pytest.approx(1e-11 - 4.5e-23, rel=1e-12)
    assert detection_probability(0.5, 1000) == 1.0
    from vfexact.errors import InputError

    for bad in ((-0.1, 3), (1.5, 3), (0.5, -1), (0.5, 2.5)):
        with pytest.raises(InputError):
            detection_probability(*bad)


def test_handsolved_fraction_lies_in_the_refined_bounds(eastflow):
    sc, vr, mcs, cmp = eastflow
    pr = cmp.probabilities[(2, 1)]
    assert pr.source == "refined" and pr.n == 4096
    assert pr.lower <= P_21 <= pr.upper
    assert pr.upper - pr.lower < 0.02  # informative, unlike the verifier's 256 samples
    for n in (3, 10, 100):
        est, lo, hi = pr.detection(n)
        assert lo <= 1 - (1 - P_21) ** n <= hi
        assert lo <= est <= hi


# ---------------------------------------------------------------------------
# the comparison
# ---------------------------------------------------------------------------


def test_small_samples_miss_a_proved_unsafe_cell_with_a_confirmed_witness(eastflow):
    sc, vr, mcs, cmp = eastflow
    run3 = cmp.runs[0]
    assert run3.samples_per_cell == 3 and run3.seed == 0
    assert (2, 1) in run3.missed
    for run in cmp.runs:
        assert set(run.missed) == set(vr.unsafe_cells()) - set(run.found)
        assert set(run.found) == set(mcs[cmp.runs.index(run)].unsafe_cells())
        assert not run.contradictions
        for c in run.missed:
            assert vr.cell_status(*c) == "unsafe"
            w = vr.witness(*c)
            assert w is not None and w.confirmed
            assert _resimulate_50(sc, w).outcome is Outcome.OBSTACLE
    # found-but-undecided cells are listed apart and never counted as missed or contradictions
    und = set(vr.undecided_cells())
    for run in cmp.runs:
        assert set(run.found_undecided) == set(run.found) & und


def test_expected_found_is_the_sum_of_detection_probabilities(eastflow):
    sc, vr, mcs, cmp = eastflow
    for run in cmp.runs:
        n = run.samples_per_cell
        tot = sum(detection_probability(cmp.probabilities[c].estimate, n) for c in vr.unsafe_cells())
        assert run.expected_found[0] == pytest.approx(tot)
        assert run.expected_found[1] <= run.expected_found[0] <= run.expected_found[2] <= len(vr.unsafe_cells())
    e = [cmp.expected_found(n) for n in (3, 10, 100)]
    assert e[0][0] < e[1][0] < e[2][0]


def test_runs_with_different_seeds_find_different_rare_cells(eastflow):
    sc, vr, mcs, cmp = eastflow
    tens = cmp.runs_with(10)
    assert len(tens) == 3
    assert len({tuple(r.found) for r in tens}) > 1


def test_contradiction_is_reported_loudly(eastflow):
    sc, vr, mcs, cmp = eastflow
    m = mcs[2]
    safe = vr.safe_cells()[0]
    unsafe = m.unsafe.copy()
    unsafe[safe[1], safe[0]] = 1
    import dataclasses

    fake = dataclasses.replace(m, unsafe=unsafe)
    with pytest.warns(RuntimeWarning, match="CONTRADICTION"):
        c2 = compare_montecarlo(vr, fake, refine_samples=0)
    assert c2.runs[0].contradictions == [safe]
    assert c2.to_dict()["contradictions"] == [list(safe)]


def test_to_dict_is_deterministic_and_json(eastflow):
    sc, vr, mcs, cmp = eastflow
    again = compare_montecarlo(vr, mcs)
    a = json.dumps(cmp.to_dict(), sort_keys=True, allow_nan=False)
    b = json.dumps(again.to_dict(), sort_keys=True, allow_nan=False)
    assert a == b
    doc = json.loads(a)
    assert doc["schema"] == SCHEMA == "vfexact.compare-mc/1"
    assert [r["samples_per_cell"] for r in doc["runs"]] == [3, 10, 100, 10, 10]
    missed = doc["runs"][0]["missed"]
    assert any(m["cell"] == [2, 1] for m in missed)
    for m in missed:
        assert m["witness"]["confirmed_by_simulation"] is True
        assert m["witness"]["outcome"] == "obstacle"
        assert m["detection_probability"]["lower"] <= m["detection_probability"]["upper"]


def test_bad_inputs_are_refused(eastflow):
    from vfexact.errors import InputError

    sc, vr, mcs, cmp = eastflow
    with pytest.raises(InputError):
        compare_montecarlo(vr, [])
    with pytest.raises(InputError):
        compare_montecarlo("not a result", mcs)
    other = montecarlo(load_scenario(ROOT / "examples" / "corridor.json"), 3, 0)
    with pytest.raises(InputError, match="does not belong"):
        compare_montecarlo(vr, other)
    with pytest.raises(InputError):
        compare_montecarlo(vr, mcs, refine_samples=-1)


def test_plot_is_a_deterministic_png(eastflow, tmp_path):
    sc, vr, mcs, cmp = eastflow
    a = plot_comparison(cmp, tmp_path / "a.png", run=cmp.runs[0])
    b = plot_comparison(cmp, run=cmp.runs[0])
    assert a[:8] == b"\x89PNG\r\n\x1a\n" and a == b == (tmp_path / "a.png").read_bytes()


# ---------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------


def test_cli_writes_report_and_figure(tmp_path):
    rc, out, err = run_cli(["compare-mc", str(EASTFLOW), "--samples", "3,10", "--seed", "0", "--out",
                            str(tmp_path / "o"), "--refine", "512", "--quiet"])
    assert rc == 0, err
    assert "missed with N=10 (proved unsafe; witness confirmed by the 50-digit simulator" in out
    assert "  (2, 1)  " in out
    doc = json.loads((tmp_path / "o" / "compare-mc.json").read_text())
    assert doc["schema"] == SCHEMA and doc["refine"]["samples_per_cell"] == 512
    assert (tmp_path / "o" / "compare-mc.png").read_bytes()[:4] == b"\x89PNG"
    rc, out, err = run_cli(["compare-mc", str(EASTFLOW), "--samples", "3", "--out", str(tmp_path / "j"),
                            "--refine", "0", "--json", "--quiet"])
    assert rc == 0 and json.loads(out)["schema"] == SCHEMA


@pytest.mark.parametrize("argv, what", [
    (["--samples", "0"], "positive integers"),
    (["--samples", "10,x"], "positive integers"),
    (["--samples", "10,10"], "distinct"),
    (["--seed", "-1"], "non-negative"),
    (["--repeats", "0"], "positive integer"),
    (["--tol", "2"], "(0, 1]"),
])
def test_cli_bad_arguments_exit_2(argv, what, capsys):
    rc = cli.main(["compare-mc", str(EASTFLOW), *argv])
    assert rc == 2
    err = capsys.readouterr().err
    assert "vfexact compare-mc: error:" in err and what in err


def test_cli_bad_scenario_exits_2(tmp_path, capsys):
    rc = cli.main(["compare-mc", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 2
    assert "vfexact compare-mc: error:" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{\"vfexact\": 1}")
    rc, out, err = run_cli(["compare-mc", str(bad), "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 2 and err.startswith("vfexact compare-mc: error:")


# ---------------------------------------------------------------------------
# slow tier: the campus example
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_campus_monte_carlo_1000_misses_a_proved_unsafe_cell():
    """The done-when criterion of the campus example (examples/campus/README.md)."""
    sc = load_scenario(CAMPUS_SCENARIO)
    vr = verify(sc)
    mc = montecarlo(sc, 1000, CAMPUS_SEED)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a contradiction fails the test
        cmp = compare_montecarlo(vr, mc, refine_samples=0)
    run = cmp.runs[0]
    assert not run.contradictions
    assert len(run.missed) >= 1
    d = float(sc.d)
    for c in run.missed:
        i, j = c
        assert mc.unsafe[j, i] == 0
        assert vr.cell_status(i, j) == "unsafe"
        w = vr.witness(i, j)
        assert w.confirmed
        assert i * d <= w.x <= (i + 1) * d and j * d <= w.y <= (j + 1) * d
        res = _resimulate_50(sc, w)  # independent of the verifier's flag
        assert res.outcome is Outcome.OBSTACLE
    # the run recorded in the example is the one reproduced here
    recorded = json.loads((CAMPUS / "compare-mc" / "compare-mc.json").read_text())
    rec = next(r for r in recorded["runs"] if r["samples_per_cell"] == 1000 and r["seed"] == CAMPUS_SEED)
    assert sorted(tuple(m["cell"]) for m in rec["missed"]) == sorted(run.missed)


def test_samples_needed_is_the_inverse_of_the_detection_probability():
    from vfexact.mccompare import samples_needed

    # by hand: ln 0.05 / ln 0.5 = 4.3219, ln 0.05 / ln 0.95 = 58.404
    assert samples_needed(0.5) == pytest.approx(4.321928, rel=1e-6)
    assert samples_needed(0.05) == pytest.approx(58.40397, rel=1e-6)
    assert samples_needed(0.0) == math.inf and samples_needed(1.0) == 1.0
    for p in (1e-7, 3e-4, 0.02, 0.3):
        n = samples_needed(p)
        assert detection_probability(p, math.ceil(n)) >= 0.95 > detection_probability(p, math.floor(n))
    with pytest.raises(InputError):
        samples_needed(1.5)
