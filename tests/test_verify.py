"""The exact verifier against the simulators, on random scenarios; report, settings and CLI.

Ground truth per configuration: the vectorised engine (``vfexact.vecsim.run``,
which re-runs every measure-zero or too-close case with the reference
simulator), and the reference simulator at 50 digits for every configuration
where the verifier's verdict and the engine's outcome disagree and for a
sample of the others.  A verdict that disagrees with the 50-digit simulator
fails the test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vfexact import InputError, Outcome, load_scenario, simulate
from vfexact.cli import main
from vfexact.fields import random_scenario, adversarial, smooth
from vfexact.vecsim import BUDGET, OBSTACLE, run
from vfexact.verify import VerifySettings, verify
from vfexact.verify.follower import Follower
from vfexact.verify.layout import Layout, _enclose
from vfexact.verify.propagation import Propagator

FAST = VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=32)


def _uniform_points(sc, rng, n):
    free = sc.free_cells()
    d = float(sc.d)
    c = rng.integers(len(free), size=n)
    u = rng.random((n, 3))
    ci = np.array([free[k][0] for k in c])
    cj = np.array([free[k][1] for k in c])
    pts = np.column_stack([(ci + u[:, 0]) * d, (cj + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi])
    return pts, ci, cj


#: cell passages the simulators follow before they answer "budget" (undecided) in these checks
SIM_STEPS = 20_000


def _check_scenario(sc, n_points, seed, settings, recheck=50):
    rng = np.random.default_rng(seed)
    res = verify(sc, settings)
    pts, ci, cj = _uniform_points(sc, rng, n_points)
    verdict = res.classify(pts)
    codes = run(sc, ci, cj, pts[:, 0], pts[:, 1], pts[:, 2], max_steps=SIM_STEPS)
    truth = np.where(codes == OBSTACLE, "unsafe", np.where(codes == BUDGET, "?", "safe"))
    decided = verdict != "undecided"
    disagree = np.nonzero(decided & (truth != "?") & (verdict != truth))[0]
    # every disagreement, every budget case and a sample of the rest: the 50-digit simulator decides
    sample = rng.choice(np.nonzero(decided)[0], size=min(recheck, int(decided.sum())), replace=False)
    check = sorted(set(disagree.tolist()) | set(np.nonzero(truth == "?")[0].tolist()) | set(sample.tolist()))
    wrong = []
    for m in check:
        if not decided[m]:
            continue
        # the same step budget as the float64 run: a 50-digit trajectory that circulates without closing
        # exactly would otherwise run its default 100,000 steps (over a minute) only to answer "budget"
        o = simulate(sc, pts[m, 0], pts[m, 1], pts[m, 2], digits=50, max_steps=SIM_STEPS).outcome
        if o is Outcome.BUDGET:
            continue
        expected = "unsafe" if o is Outcome.OBSTACLE else "safe"
        if verdict[m] != expected:
            wrong.append((m, tuple(pts[m]), verdict[m], o.value))
    assert not wrong, f"{sc.name}: verdicts contradicted by the 50-digit simulator: {wrong[:5]}"
    n_und = int((~decided).sum())
    # every cell holding an unsafe configuration is unsafe; witnesses are confirmed and lie in their cells
    for m in np.nonzero(verdict == "unsafe")[0]:
        assert res.cell_status(int(ci[m]), int(cj[m])) == "unsafe", (sc.name, ci[m], cj[m])
    d = float(sc.d)
    for (i, j) in res.unsafe_cells():
        w = res.witness(i, j)
        assert w is not None and w.confirmed
        assert i * d <= w.x <= (i + 1) * d and j * d <= w.y <= (j + 1) * d
        assert w.trajectory.outcome is Outcome.OBSTACLE
    for (i, j) in res.safe_cells():
        assert res.witness(i, j) is None
        assert res.unsafe_fraction(i, j) == (0.0, 0.0, 0.0)
    return res, n_und, len(pts)


@pytest.mark.parametrize("seed", range(6))
def test_random_scenarios_fast(seed):
    sc = random_scenario(np.random.default_rng(1000 + seed), min_size=6, max_size=8)
    _, n_und, n = _check_scenario(sc, 1500, seed, FAST)
    assert n_und * 10_000 <= n, f"{n_und} undecided of {n}"


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(30))
def test_random_scenarios_deep(seed):
    """>= 30 scenarios 6x6..12x12 of every kind, 20,000 uniform configurations each."""
    kinds = ("smooth", "planner_like", "adversarial")
    sc = random_scenario(np.random.default_rng(2000 + seed), min_size=6, max_size=12, kinds=(kinds[seed % 3],))
    _, n_und, n = _check_scenario(sc, 20_000, seed, VerifySettings(samples_per_cell=64), recheck=200)
    assert n_und * 10_000 < n, f"{n_und} undecided of {n}"


def test_safe_cells_are_safe_under_monte_carlo():
    """A field flowing away from the obstacles: cells proved safe get no unsafe sample."""
    from vfexact.montecarlo import montecarlo

    sc = smooth(7, 7, seed=3, r=4, obstacle_fraction=0.1, outside="exit")
    res = verify(sc, FAST)
    mc = montecarlo(sc, 400, 5)
    for (i, j) in res.safe_cells():
        assert mc.unsafe[j, i] == 0
    for (i, j) in mc.unsafe_cells():
        assert res.cell_status(i, j) == "unsafe"


@pytest.mark.slow
@pytest.mark.parametrize("tie", ["left", "right", "both"])
def test_ties_on_exact_lines(tie):
    """Opposing neighbours force exact ties on CS paths: the three tie rules are all sound.

    Trajectories there circulate between opposing cells and split at every tie under "both";
    40 crossings bound the work per configuration (what is still open then is undecided, which
    this test allows: it checks soundness, witnesses and cell verdicts)."""
    sc = adversarial(6, 6, seed=11, r=2, tie=tie, outside="exit")
    _check_scenario(sc, 200, 7, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=0,
                                               max_crossings=40))


def test_report_is_deterministic(tmp_path):
    sc = load_scenario("examples/corridor.json")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    verify(sc, FAST).to_json(a, scenario_path="examples/corridor.json")
    verify(sc, FAST).to_json(b, scenario_path="examples/corridor.json")
    assert a.read_bytes() == b.read_bytes()
    doc = json.loads(a.read_text())
    assert doc["schema"] == "vfexact.verify/2"
    assert doc["summary"]["inductive_check"] is True
    assert {c["status"] for c in doc["cells"]} <= {"safe", "unsafe", "undecided"}
    assert len(doc["scenario"]["file_sha256"]) == 64


def test_report_without_samples(tmp_path):
    """``samples_per_cell = 0``: no estimate of the unsafe fraction (null in the report, n/a in the page);
    the verdicts and witnesses do not need the samples."""
    sc = load_scenario("examples/corridor.json")
    res = verify(sc, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=0))
    res.to_json(tmp_path / "r.json")
    doc = json.loads((tmp_path / "r.json").read_text())
    assert {c["status"] for c in doc["cells"]} == {"unsafe"}
    assert all(c["unsafe_fraction"] == {"estimate": None, "lower": 0.0, "upper": 1.0} for c in doc["cells"])
    assert main(["verify", "examples/corridor.json", "--out", str(tmp_path / "out"), "--samples", "0", "--quiet",
                 "--mc-samples", "0"]) == 0
    assert "n/a" in (tmp_path / "out" / "report.html").read_text()


def test_settings_and_inputs_are_checked():
    with pytest.raises(InputError):
        VerifySettings(s_boxes=0)
    with pytest.raises(InputError):
        VerifySettings.from_tolerance(0)
    with pytest.raises(InputError):
        verify("examples/corridor.json")
    res = verify(load_scenario("examples/corridor.json"), FAST)
    with pytest.raises(InputError):
        res.classify(np.zeros((2, 2)))
    # inside the obstacle row: unsafe (it touches the obstacle at time 0); outside the map: an error
    assert list(res.classify(np.array([[5.0, 25.0, 0.0]]))) == ["unsafe"]
    with pytest.raises(InputError, match="point 0"):
        res.classify(np.array([[5.0, 35.0, 0.0]]))
    with pytest.raises(InputError):
        res.classify([[5.0, 5.0, 0.0], [5.0, 5.0]])  # ragged
    with pytest.raises(InputError):
        res.classify([[5.0, 5.0, 0.0]], workers=0)
    with pytest.raises(InputError):
        res.cell_status(0, 2)


def test_cli_verify(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["verify", "examples/corridor.json", "--out", str(out), "--quiet", "--tol", "0.125"]) == 0
    text = capsys.readouterr().out
    assert "unsafe:    2 of 2 free cells" in text
    assert (out / "report.json").exists()
    assert main(["verify", "examples/corridor.json", "--out", str(out), "--quiet", "--tol", "0.125", "--fail-on-unsafe"]) == 1
    assert main(["verify", "examples/corridor.json", "--out", str(out), "--quiet", "--tol", "0.125", "--workers", "2",
                 "--no-html"]) == 0
    assert main(["verify", "examples/corridor.json", "--out", str(out), "--quiet", "--workers", "0"]) == 2
    assert main(["verify", "no-such-file.json", "--out", str(out), "--quiet"]) == 2
    assert main(["verify", "examples/corridor.json", "--out", str(out), "--tol", "3"]) == 2
    err = capsys.readouterr().err
    assert "no-such-file.json" in err


def test_chords_move_the_way_the_propagation_assumes():
    """A chord (a turn back through its entry side) moves along the side in the direction of
    ``_CHORD_DIRECTION``; the propagation drops the neighbour box behind it on that fact."""
    from vfexact import engine as E
    from vfexact.geometry import Side
    from vfexact.geometry import HEADING_RANGE_DEG
    from vfexact.turnrule import CHORD_DIRECTION as _CHORD_DIRECTION

    rng = np.random.default_rng(0)
    chords = 0
    for trial, r in enumerate((0.5, 2, 4, 8, 12, 30)):
        sc = smooth(3, 3, seed=trial, r=r, d=10, obstacle_fraction=0.0, outside="exit")
        T = E.CellTable(sc)
        for side in (Side.W, Side.S, Side.E, Side.N):
            n = 2000
            k = rng.integers(len(T.cells), size=n)
            lo, hi = HEADING_RANGE_DEG[side]
            s = rng.random(n) * 10
            th = np.radians(float(lo) + float(hi - lo) * rng.random(n))
            c = E.border_candidates(T, side, k, s, s, th, th)
            # the exit enclosures of point configurations (checked against the simulator in test_vecint)
            for m in np.nonzero((c.kind == E.KIND_C) & (c.exit == E.SIDE_INDEX[side]))[0]:
                row = c.row[m]
                direction = _CHORD_DIRECTION[side][0 if c.turn[m] == E.TURN_L else 1]
                moved = (c.s_lo[m] + c.s_hi[m]) / 2 - s[row]
                assert moved * direction > 0, (side, c.turn[m], s[row], math.degrees(th[row]))
                chords += 1
    assert chords > 1000


@pytest.mark.parametrize("side", ["W", "S", "E", "N"])
def test_chords_only_where_the_command_points_out(side):
    """A turn leaves through the side it entered by before it completes only when the cell's command
    points out through that side, or runs along it and the turn starts at the tie (the opposite
    heading along the side), which the engine keeps wherever the heading box reaches that end of the
    range (``engine._chord_possible``).  Checked against the float forward map of every command in
    steps of 15 degrees, with entries crowded at the ends of the heading range."""

    from vfexact import Scenario
    from vfexact import engine as E
    from vfexact.cellmaps import CellMap
    from vfexact.geometry import HEADING_RANGE_DEG, Side

    side = Side(side)
    rng = np.random.default_rng(1)
    lo, hi = HEADING_RANGE_DEG[side]
    seen = {E.CHORD_OUT: 0, E.CHORD_NONE: 0, E.CHORD_AT_LO: 0, E.CHORD_AT_HI: 0}
    chords = 0
    for cmd in range(0, 360, 15):
        for r in (1, 4, 9, 25):
            T = E.CellTable(Scenario.from_rows([[cmd]], cell_size=10, turn_radius=r, tie="left", outside="exit"))
            rule = int(T.chord_rule[side][0])
            seen[rule] += 1
            n = 3000
            u = np.concatenate([rng.random(n), rng.random(n) ** 8, 1 - rng.random(n) ** 8])
            th = np.radians(lo + (hi - lo) * u)
            s = rng.random(len(th)) * 10
            out = CellMap(10, r, cmd, tie="left").forward_batch(side, s, th)
            chord = (out["kind"] == "C") & (out["exit"] == side.value)
            possible = E._chord_possible(T, side, np.zeros(len(th), dtype=np.int64), th, th)
            assert not (chord & ~possible).any(), (cmd, r, np.degrees(th[chord & ~possible])[:5])
            if rule == E.CHORD_NONE:
                assert not possible.any()
            chords += int(chord.sum())
    assert all(seen.values()) and chords > 1000, (seen, chords)


def _without_times(doc):
    if isinstance(doc, dict):
        return {k: _without_times(v) for k, v in doc.items() if k != "seconds"}
    if isinstance(doc, list):
        return [_without_times(v) for v in doc]
    return doc


def test_workers_do_not_change_the_result():
    """Images of cells mapped in worker processes (with neighbours mapped ahead), samples classified
    in interleaved chunks: the same report as in one process, statistics included."""
    sc = load_scenario("examples/smooth-10x10.json")
    st = VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=128)
    one = verify(sc, st, workers=1)
    two = verify(sc, st, workers=2)
    assert len(one.unsafe_cells()) > 20 and one.stats["samples_classified"] >= 2 * 4096  # both paths are used
    assert _without_times(two.to_dict()) == _without_times(one.to_dict())


def test_classify_with_workers_gives_the_same_verdicts():
    """Points split over worker processes in interleaved chunks: every verdict as in one process."""
    sc = load_scenario("examples/smooth-10x10.json")
    res = verify(sc, FAST, workers=1)
    pts, _, _ = _uniform_points(sc, np.random.default_rng(3), 9000)
    one = res.classify(pts, workers=1)
    assert set(one) >= {"safe", "unsafe"}
    assert list(res.classify(pts, workers=2)) == list(one)


def test_workers_are_checked(monkeypatch):
    sc = load_scenario("examples/corridor.json")
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError):
            verify(sc, FAST, workers=bad)
    monkeypatch.setenv("VFEXACT_WORKERS", "two")
    with pytest.raises(InputError, match="VFEXACT_WORKERS"):
        verify(sc, FAST)
    monkeypatch.setenv("VFEXACT_WORKERS", "1")
    assert verify(sc, FAST).cell_status(0, 0) == "unsafe"


@pytest.mark.parametrize("d", ["10", "2.5", "0.3"])
def test_vectorised_cell_lookup_matches_exact_arithmetic(d):
    """The vectorised lookup of interior points gives the cell and the tightest enclosures of the
    cell-local coordinates that exact rational arithmetic gives, and leaves every point near a grid
    line (or outside the map, or in no free cell) to the exact path."""
    import importlib
    from fractions import Fraction

    V = importlib.import_module("vfexact.verify")  # the module (vfexact.verify is the function)

    sc = smooth(6, 5, seed=2, d=float(d), r=float(d), obstacle_fraction=0.2, outside="exit")
    dq = Fraction(d)
    F = Follower(Propagator(Layout(sc, FAST)))
    rng = np.random.default_rng(4)
    n = 20_000
    df = float(dq)
    pts = np.column_stack([rng.uniform(-df, 7 * df, n), rng.uniform(-df, 6 * df, n), rng.uniform(-4, 4, n)])
    on = np.round(pts[:2000, :2] / df) * df
    pts[:1000, 0] = on[:1000, 0]  # on grid lines
    pts[1000:2000, 1] = np.nextafter(on[1000:2000, 1], np.inf)  # one ulp beside them
    fast = F._interior_fast(pts)
    if Fraction(df) != dq:
        assert fast is None  # 0.3 is not a float: everything takes the exact path
        return
    rows, k, xe, ye = fast
    assert 0.25 * n < len(rows) < n
    taken = set(rows.tolist())
    T = F.L.T
    for r in range(n):
        fx, fy = Fraction(pts[r, 0]), Fraction(pts[r, 1])
        i, j = math.floor(fx / dq), math.floor(fy / dq)
        interior = fx != i * dq and fy != j * dq and (i, j) in T.index
        if r not in taken:
            continue
        assert interior
    for t, r in enumerate(rows.tolist()):
        fx, fy = Fraction(pts[r, 0]), Fraction(pts[r, 1])
        i, j = math.floor(fx / dq), math.floor(fy / dq)
        assert T.index[(i, j)] == k[t]
        assert tuple(xe[t]) == _enclose(fx - i * dq) and tuple(ye[t]) == _enclose(fy - j * dq)
    # and classify answers the same with or without the vectorised lookup
    sub = pts[np.isin(np.arange(n), rows)][:3000]
    with_fast = F.classify(sub, 40)
    F._d_float = None
    assert (F.classify(sub, 40) == with_fast).all()


def test_workers_are_stopped_when_verify_fails():
    """An error during the propagation (here from the progress callback) stops the worker processes."""
    import multiprocessing

    def fail(stage, done, total):
        raise RuntimeError("stop here")

    sc = load_scenario("examples/smooth-20x20.json")
    with pytest.raises(RuntimeError, match="stop here"):
        verify(sc, FAST, progress=fail, workers=2)
    assert multiprocessing.active_children() == []


def test_edge_counts_match_direct_counts_of_the_sets():
    """The corner indices every edge keeps give, for random sets, the number of set boxes in its
    exit range as counted directly from the ranges ``_compute`` produced."""
    from vfexact.verify import SIDES
    from vfexact.verify.codes import T_RECT1, T_RECT2
    from vfexact.verify.propagation import Edges

    sc = smooth(5, 4, seed=11, r=6, obstacle_fraction=0.1, outside="exit")
    st = VerifySettings(s_boxes=6, heading_boxes=5, line_boxes=9)
    L = Layout(sc, st)
    P = Propagator(L)
    rng = np.random.default_rng(5)
    P.S2o[:] = rng.random(P.S2o.shape) < 0.3
    P.S1o[:] = rng.random(P.S1o.shape) < 0.3
    sat, pre = P.sums["outer"]
    sat[:, 1:, 1:] = P.S2o.cumsum(axis=1).cumsum(axis=2)
    pre[:, :, 1:] = P.S1o.cumsum(axis=2)
    nbox = L.nbox()
    checked = 0
    for a, side in enumerate(SIDES):
        for bid, (cat, or_box) in P._compute(side, [4 * k + a for k in range(L.nc)]).items():
            ed = Edges.build(cat, or_box, nbox, st, L.nb)
            cnt = P._edge_counts(ed, "outer")
            rect = np.nonzero(np.isin(cat["code"], [T_RECT2, T_RECT1]))[0]
            # build() orders RECT2 rows, then RECT1 rows, each by source box (stable): the same here
            rank = np.where(cat["code"][rect] == T_RECT2, 0, 1)
            rect = rect[np.lexsort((cat["src"][rect], rank))]
            want, area = [], []
            for m in rect:
                t, k0, k1 = cat["tgt"][m], cat["k0"][m], cat["k1"][m]
                if cat["code"][m] == T_RECT2:
                    t0, t1 = cat["t0"][m], cat["t1"][m]
                    want.append(int(P.S2o[t, k0:k1 + 1, t0:t1 + 1].sum()))
                    area.append((k1 + 1 - k0) * (t1 + 1 - t0))
                else:
                    want.append(int(P.S1o[t, cat["hidx"][m], k0:k1 + 1].sum()))
                    area.append(k1 + 1 - k0)
            assert cnt.tolist() == want
            assert ed.area.tolist() == area
            checked += len(want)
    assert checked > 1000
