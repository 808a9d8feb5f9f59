"""The raster baseline (the paper's Algorithm 1): closed forms, cross-checks, file format, CLI."""

from __future__ import annotations

import argparse
import io
import math
import random
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest

import vfexact as vf
from vfexact import fields
from vfexact.errors import InputError
from vfexact.geometry import Side, border_xy
from vfexact.montecarlo import montecarlo
from vfexact.cli.raster import add_cli
from vfexact.raster import FORMAT, SIDE_NAMES, RasterResult, from_exact, load_npz, rasterize

LOW = {"W": -90, "S": 0, "E": 90, "N": 180}


def _centres(edges: np.ndarray) -> np.ndarray:
    return (edges[:-1] + edges[1:]) / 2


def _turn_to_north_margin(s: float, th_deg: float, d: float, r: float, top: float) -> float:
    """Closed form for a column of cells commanding 90 degrees, entered from the south at (s, 0).

    The bang-bang path turns toward north on a circle of radius r, then flies
    north.  x and y are monotone along the path, so it reaches the line
    y = top (the obstacle) inside the column iff its x there is <= d (for
    headings east of north; the others are the mirror image).  Returns
    d - x(top): >= 0 unsafe, < 0 safe (it leaves east first).
    """
    if th_deg > 90:
        return _turn_to_north_margin(d - s, 180 - th_deg, d, r, top)
    if th_deg == 90:
        return min(s, d - s)
    th = math.radians(th_deg)
    if r * math.cos(th) >= top:  # reaches y = top while still turning
        phi = math.acos(math.cos(th) - top / r)
        x = s - r * math.sin(th) + r * math.sin(phi)
    else:  # completes the turn at x = s + r (1 - sin th), then straight north
        x = s + r * (1 - math.sin(th))
    return d - x


def _column(n: int) -> vf.Scenario:
    return vf.Scenario.from_rows([["#"]] + [[90]] * n, cell_size=10, turn_radius=18, outside="exit")


# ---------------------------------------------------------------------------
# bins
# ---------------------------------------------------------------------------


def test_bin_edges_are_exact_and_uniform():
    sc = vf.load_scenario("examples/corridor.json")  # d = 10
    res = rasterize(sc, 0.2, 3.6)
    assert (res.n_s, res.n_theta) == (50, 50)  # 10 / 0.2 and 180 / 3.6 exactly, not 51
    np.testing.assert_array_equal(res.s_edges, np.array([float(Fraction(10 * k, 50)) for k in range(51)]))
    for a, side in enumerate(SIDE_NAMES):
        assert res.theta_edges[a, 0] == LOW[side] and res.theta_edges[a, -1] == LOW[side] + 180
        np.testing.assert_allclose(np.diff(res.theta_edges[a]), 3.6, rtol=1e-12)
    res = rasterize(sc, 0.3, 7)  # bins no wider than requested: ceil(10 / 0.3) = 34, ceil(180 / 7) = 26
    assert (res.n_s, res.n_theta) == (34, 26)
    np.testing.assert_allclose(np.diff(res.s_edges), 10 / 34)
    assert res.border(0, 0, "S").shape == (34, 26)


@pytest.mark.parametrize(
    "kwargs",
    [{"ds": 0}, {"ds": -1}, {"ds": float("nan")}, {"ds": "0.2"}, {"ds": True}, {"dtheta_deg": 0},
     {"dtheta_deg": 181}, {"dtheta_deg": float("inf")}, {"samples_per_bin": 0}, {"samples_per_bin": 1.5},
     {"chunk": 0}, {"ds": 1e-7}],
)
def test_bad_arguments_are_refused(kwargs):
    sc = vf.load_scenario("examples/corridor.json")
    with pytest.raises(InputError):
        rasterize(sc, **{"ds": 2.0, "dtheta_deg": 18, **kwargs})


def test_not_a_scenario_is_refused():
    with pytest.raises(InputError, match="Scenario"):
        rasterize("examples/corridor.json")


# ---------------------------------------------------------------------------
# closed-form cases
# ---------------------------------------------------------------------------


def test_corridor_is_unsafe_everywhere():
    """examples/corridor.json: a one-cell-wide corridor under a geofence: every bin of every border is unsafe."""
    sc = vf.load_scenario("examples/corridor.json")
    res = rasterize(sc, 1.0, 9)
    assert res.unsafe_cells() == [(0, 0), (0, 1)]
    assert len(res.borders) == 8
    assert all(b.all() for b in res.borders.values())


def test_single_cell_heading_into_obstacle_matches_closed_form_at_every_bin():
    """One cell commanding north, obstacle to the north, safe outside: with one sample per bin
    (the centre) and every exit terminal, each bin is True exactly when its centre is unsafe."""
    sc = _column(1)
    res = rasterize(sc, 0.5, 4.5)
    got = res.border(0, 0, "S")
    want = np.array([[_turn_to_north_margin(s, t, 10, 18, 10) for t in _centres(res.theta_edges[1])]
                     for s in _centres(res.s_edges)])
    assert np.abs(want).min() > 1e-6  # no centre on the boundary of the unsafe set
    np.testing.assert_array_equal(got, want >= 0)
    # flying due north is unsafe from every position; near-east headings leave east first
    q90 = int(np.searchsorted(res.theta_edges[1], 90.0)) - 1
    assert got[:, q90].all() and got[:, q90 + 1].all()  # 90 is a bin edge: both neighbours
    assert not got[:, 0].any() and not got[:, -1].any()
    assert res.unsafe_cells() == [(0, 0)]


def test_two_cell_column_errs_only_next_to_the_boundary():
    """Through one interior border the raster can err both ways (bin blow-up, missed samples),
    but only in bins next to the boundary of the true unsafe set."""
    from numpy.lib.stride_tricks import sliding_window_view

    sc = _column(2)
    res = rasterize(sc, 0.5, 4.5)
    got = res.border(0, 0, "S")
    want = np.array([[_turn_to_north_margin(s, t, 10, 18, 20) >= 0 for t in _centres(res.theta_edges[1])]
                     for s in _centres(res.s_edges)])
    wrong = got != want
    assert 0 < wrong.sum() <= 0.02 * got.size
    win = sliding_window_view(np.pad(want, 1, mode="edge"), (3, 3))
    near_boundary = win.any(axis=(2, 3)) & ~win.all(axis=(2, 3))
    assert not (wrong & ~near_boundary).any()


def test_goal_and_exit_are_safe_sinks():
    sc = vf.Scenario.from_rows([["G"], [90]], cell_size=10, turn_radius=18, outside="exit")
    res = rasterize(sc, 1.0, 9)
    assert res.unsafe_cells() == [] and res.unsafe_bins() == 0
    assert res.border(0, 1, "S").shape == (10, 20) and not res.border(0, 1, "S").any()  # into the goal
    assert not res.border(0, -1, "N").any()  # beyond the edge under "exit"
    fenced = vf.Scenario.from_rows([["G"], [90]], cell_size=10, turn_radius=18, outside="obstacle")
    res = rasterize(fenced, 1.0, 9)
    assert res.unsafe_cells() == [(0, 0)]  # touches the map edge
    assert res.border(-1, 0, "E").all()  # beyond the edge under "obstacle"


def test_vertex_contact_makes_a_cell_unsafe():
    """A cell touching an obstacle only at a corner is unsafe (docs/model.md) even with no True bin."""
    sc = vf.Scenario.from_rows([["#", "G"], ["G", 0]], cell_size=10, turn_radius=5, outside="exit")
    res = rasterize(sc, 1.0, 9)
    assert res.unsafe_bins() == 0  # every exit is a goal or the safe outside
    assert res.unsafe_cells() == [(1, 0)]  # it touches the obstacle (0, 1) at the vertex (1, 1)
    assert res.border(0, 1, "E").all()  # into the obstacle cell


def test_single_free_cell_matches_the_reference_simulator_at_bin_centres():
    """Maps with one free cell, so that every exit is terminal: each bin is True exactly when the
    reference simulator finds its centre unsafe (random commands, radii, ties, neighbours).  With
    18-degree bins the centres are whole degrees 9 (2 r + 1) from each side's low end, so a command
    of 45 degrees meets straight flight and ties at bin centres on every side."""
    rng = random.Random(7)
    checked = 0
    for n in range(10):
        nbrs = [[rng.choice(["#", "G", "G"]) for _ in range(3)] for _ in range(3)]
        if n < 3:
            nbrs[1][1] = 45
        else:
            nbrs[1][1] = Decimal(rng.randint(0, 3599)) / 10 if rng.random() < 0.6 else rng.choice([0, 90, 135, 180, 270])
        sc = vf.Scenario.from_rows(nbrs, cell_size=10, turn_radius=rng.choice([4, 10, 18]),
                                   tie=rng.choice(["both", "left", "right"]), outside=rng.choice(["exit", "obstacle"]))
        res = rasterize(sc, 2.0, 18)
        for side in SIDE_NAMES:
            di, dj = Side(side).outward
            if sc.kind(1 + di, 1 + dj) is vf.CellKind.OBSTACLE:
                continue  # the border is on the obstacle: the simulator's start touches it
            b = res.border(1, 1, side)
            for p, s in enumerate(_centres(res.s_edges)):
                for q in range(res.n_theta):
                    t = LOW[side] + 9 * (2 * q + 1)  # the exact centre heading, degrees
                    x, y = border_xy(1, 1, Side(side), s, 10.0)
                    ref = vf.simulate(sc, x, y, theta_deg=t)
                    assert b[p, q] == (ref.outcome is vf.Outcome.OBSTACLE), (sc.to_rows(), side, s, t, ref.reason)
                    checked += 1
    assert checked > 1000


# ---------------------------------------------------------------------------
# properties
# ---------------------------------------------------------------------------


def test_more_samples_per_bin_only_add_unsafe_bins():
    """3 x 3 samples include the centre, so the fixed point can only grow (monotonicity)."""
    sc = fields.smooth(5, 5, seed=1, obstacle_fraction=0.1, outside="exit", r=12)
    one = rasterize(sc, 1.0, 9)
    three = rasterize(sc, 1.0, 9, samples_per_bin=3)
    assert three.samples_per_bin == 3 and three.stats["samples"] == 9 * one.stats["samples"]
    for key, b in one.borders.items():
        assert not (b & ~three.borders[key]).any()
    assert set(one.unsafe_cells()) <= set(three.unsafe_cells())


def test_result_does_not_depend_on_chunking():
    sc = fields.smooth(5, 5, seed=2, obstacle_fraction=0.1, outside="exit")
    a = rasterize(sc, 1.0, 9)
    b = rasterize(sc, 1.0, 9, chunk=1000)
    assert all(np.array_equal(a.borders[k], b.borders[k]) for k in a.borders)
    np.testing.assert_array_equal(a.cell_unsafe, b.cell_unsafe)


def test_ties_at_bin_centres_follow_the_tie_rule():
    """A cell commanding west with the obstacle to the north.  Entering from the west, the bin
    centres of heading 0 (n_θ = 9 bins of 20 degrees) are exact ties: "left" turns north and
    reaches the obstacle when it is high enough, "right" turns south into a goal, and "both" is
    unsafe where either is.  All other bins do not depend on the tie rule."""
    rows = [["G", "#", "G"], ["G", 180, "G"], ["G", "G", "G"]]
    got = {t: rasterize(vf.Scenario.from_rows(rows, cell_size=10, turn_radius=18, tie=t, outside="exit"), 1.0, 20)
           for t in ("left", "right", "both")}
    res = got["both"]
    q0 = 4  # heading bin [-10, 10] of side W: its centre is exactly 0, the tie
    assert _centres(res.theta_edges[0])[q0] == 0
    # left turn from (0, s): the circle reaches y = 10 before x = 10 iff s >= 10 - r (1 - cos(asin(d / r)))
    s_min = 10 - 18 * (1 - math.sqrt(1 - (10 / 18) ** 2))
    want_left = _centres(res.s_edges) >= s_min
    np.testing.assert_array_equal(got["left"].border(1, 1, "W")[:, q0], want_left)
    assert not got["right"].border(1, 1, "W")[:, q0].any()
    np.testing.assert_array_equal(got["both"].border(1, 1, "W")[:, q0], want_left)
    for key, b in res.borders.items():
        assert not ((got["left"].borders[key] | got["right"].borders[key]) & ~b).any()
        rest = np.ones(b.shape, dtype=bool)
        if key == (1, 1, "W"):
            rest[:, q0] = False
        assert np.array_equal(got["left"].borders[key][rest], got["right"].borders[key][rest])
    # the samples at the tie (side W) and at the command itself (side E, heading 180) are decided exactly
    assert res.stats["samples_redone_by_reference"] >= 2 * res.n_s


@pytest.mark.parametrize("seed", [1, 4])
def test_monte_carlo_unsafe_cells_are_raster_unsafe(seed):
    """Smooth fields whose unsafe sets are fat (no thin slivers the bin centres could miss):
    every cell where Monte Carlo finds an unsafe sample is raster-unsafe, and the raster
    adds only few cells."""
    sc = fields.smooth(6, 6, seed=seed, obstacle_fraction=0.08, outside="exit", r=12)
    res = rasterize(sc, 1.0, 6)
    mc = montecarlo(sc, 400, seed)
    assert 0 < len(mc.unsafe_cells()) < len(sc.free_cells())  # a case with both kinds of cells
    assert set(mc.unsafe_cells()) <= set(res.unsafe_cells())
    assert len(set(res.unsafe_cells()) - set(mc.unsafe_cells())) <= 3


def test_progress_is_reported_up_to_the_total():
    sc = fields.smooth(4, 4, seed=3, outside="exit")
    calls = []
    res = rasterize(sc, 1.0, 9, progress=lambda done, total: calls.append((done, total)), chunk=2000)
    n = len(sc.free_cells())
    assert len(calls) > 2
    assert all(t == n for _, t in calls)
    assert [c for c, _ in calls] == sorted(c for c, _ in calls)
    assert calls[-1] == (n, n)
    assert res.stats["samples"] == n * 4 * 10 * 20


def test_border_queries():
    sc = vf.load_scenario("examples/smooth-10x10.json")
    res = rasterize(sc, 2.0, 18)
    assert res.border(3, 7, "W").shape == (5, 10)  # (3, 8) and (4, 8) are obstacles; (3, 7) is free
    assert res.border(3, 8, "S").all()  # into an obstacle
    assert not res.border(3, 8, "S").flags.writeable
    assert not res.border(-1, 0, "E").any()  # beyond the edge under outside = "exit"
    for bad in (("X",), ("w",)):
        with pytest.raises(InputError, match="side"):
            res.border(0, 0, *bad)
    with pytest.raises(InputError, match="not a directed border"):
        res.border(-1, -1, "N")
    with pytest.raises(InputError, match="not a free cell"):
        res.is_unsafe(3, 8)
    assert res.cell_unsafe.shape == (sc.ny, sc.nx)
    assert not res.cell_unsafe[8, 3]  # [j, i]: the obstacle (3, 8)


# ---------------------------------------------------------------------------
# npz
# ---------------------------------------------------------------------------


def _small():
    sc = fields.smooth(3, 3, seed=5, obstacle_fraction=0.12, outside="exit")
    return sc, rasterize(sc, 2.0, 18)


def test_npz_round_trip(tmp_path):
    sc, res = _small()
    path = tmp_path / "r.npz"
    res.save_npz(path)
    with np.load(path, allow_pickle=False) as z:
        assert str(z["format"]) == FORMAT
        keys = set(z.files)
    assert {f"b_{i}_{j}_{s}" for (i, j) in sc.free_cells() for s in SIDE_NAMES} <= keys
    back = load_npz(path, sc)
    assert isinstance(back, RasterResult)
    assert (back.n_s, back.n_theta, back.method, back.samples_per_bin) == (res.n_s, res.n_theta, "sample", 1)
    assert back.ds == res.ds and back.dtheta_deg == res.dtheta_deg
    np.testing.assert_array_equal(back.s_edges, res.s_edges)
    np.testing.assert_array_equal(back.theta_edges, res.theta_edges)
    np.testing.assert_array_equal(back.cell_unsafe, res.cell_unsafe)
    assert back.borders.keys() == res.borders.keys()
    assert all(np.array_equal(back.borders[k], res.borders[k]) for k in res.borders)


def _rewrite(src, dst, change):
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    change(data)
    np.savez(dst, **data)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.__setitem__("format", np.array("vfexact.raster/2")), "format"),
        (lambda d: d.pop("format"), "missing key 'format'"),
        (lambda d: d.pop("s_edges"), "missing key 's_edges'"),
        (lambda d: d.pop(sorted(k for k in d if k.startswith("b_"))[0]), "missing key 'b_"),
        (lambda d: d.__setitem__("b_0_0_W", np.zeros((3, 3), dtype=bool)), "shape"),
        (lambda d: d.__setitem__("b_0_0_W", d["b_0_0_W"].astype(np.uint8)), "bool"),
        (lambda d: d.__setitem__("b_9_9_W", d["b_0_0_W"]), "unknown key 'b_9_9_W'"),
        (lambda d: d.__setitem__("nx", np.array(4)), "4x3 map"),
        (lambda d: d.__setitem__("d", np.array(11.0)), "cell size"),
        (lambda d: d.__setitem__("theta_edges", d["theta_edges"][:, ::-1].copy()), "theta_edges"),
        (lambda d: d.__setitem__("s_edges", d["s_edges"][:-1].copy()), "s_edges"),
        (lambda d: d.__setitem__("method", np.array("guess")), "method"),
        (lambda d: d.__setitem__("cell_unsafe", ~d["cell_unsafe"]), "disagrees"),
    ],
)
def test_npz_errors(tmp_path, change, message):
    sc, res = _small()
    assert sc.kind(0, 0) is vf.CellKind.FREE
    good = tmp_path / "good.npz"
    res.save_npz(good)
    bad = tmp_path / "bad.npz"
    _rewrite(good, bad, change)
    with pytest.raises(InputError, match=message):
        load_npz(bad, sc)


def test_npz_unreadable_files(tmp_path):
    sc, _ = _small()
    with pytest.raises(InputError, match="no such file"):
        load_npz(tmp_path / "missing.npz", sc)
    junk = tmp_path / "junk.npz"
    junk.write_text("not an archive")
    with pytest.raises(InputError, match="not a readable"):
        load_npz(junk, sc)
    with pytest.raises(InputError, match="Scenario"):
        load_npz(junk, None)


# ---------------------------------------------------------------------------
# from the exact verifier
# ---------------------------------------------------------------------------


def test_from_exact_covers_every_unsafe_border_configuration():
    """Random border configurations that the reference simulator finds unsafe all lie in True bins
    of the conservative raster; cells are raster-safe exactly where the verifier proved them safe."""
    from vfexact.verify import VerifySettings, verify

    sc = fields.smooth(4, 4, seed=2, obstacle_fraction=0.15, outside="exit", r=12)
    vres = verify(sc, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=16))
    fe = from_exact(vres, 1.0, 9)
    assert fe.method == "from_exact" and fe.samples_per_bin == 0
    for (i, j) in sc.free_cells():
        assert fe.is_unsafe(i, j) == (vres.cell_status(i, j) != "safe")
    rng = np.random.default_rng(11)
    cells = sc.free_cells()
    d = float(sc.d)
    unsafe = 0
    for _ in range(400):
        i, j = cells[rng.integers(len(cells))]
        side = SIDE_NAMES[rng.integers(4)]
        di, dj = Side(side).outward
        if sc.in_map(i + di, j + dj) and sc.kind(i + di, j + dj) is vf.CellKind.OBSTACLE:
            continue  # on the obstacle's border the start itself touches it; B_b is about the continuation
        s = rng.uniform(0, d)
        t = LOW[side] + rng.uniform(0, 180)
        x, y = border_xy(i, j, Side(side), s, d)
        if vf.simulate(sc, x, y, math.radians(t)).outcome is vf.Outcome.OBSTACLE:
            unsafe += 1
            p = min(int(s / d * fe.n_s), fe.n_s - 1)
            q = min(int((t - LOW[side]) / 180 * fe.n_theta), fe.n_theta - 1)
            assert fe.border(i, j, side)[p, q], (i, j, side, s, t)
    assert unsafe > 50
    # the sampled raster of the same bins is not certified, but here it lies inside the outer sets
    ra = rasterize(sc, 1.0, 9)
    assert all(not (ra.borders[k] & ~fe.borders[k]).any() for k in ra.borders)


def test_from_exact_exact_lines_on_bin_edges():
    """In a column commanding north, every CS path arrives on the border between the two cells
    heading exactly 90 degrees, a heading-bin edge: the exact-heading line alone makes both
    neighbouring bins True, and no others."""
    from vfexact.verify import VerifySettings, verify

    sc = _column(2)
    vres = verify(sc, VerifySettings(s_boxes=8, heading_boxes=8, line_boxes=32, samples_per_cell=8))
    tube = vres.border_set(0, 1, "S")
    assert list(tube.lines) == [Fraction(90)] and tube.lines[Fraction(90)][0].all()
    original = vres.border_set

    def lines_only(i, j, side):  # drop the 2-D part: what is left comes from the lines
        t = original(i, j, side)
        t.outer2[:] = False
        return t

    vres.border_set = lines_only
    fe = from_exact(vres, 1.0, 18)
    b = fe.border(0, 1, "S")
    assert b[:, 4].all() and b[:, 5].all()  # bins [72, 90] and [90, 108]
    assert not b[:, :4].any() and not b[:, 6:].any()
    assert not fe.border(0, 0, "S").any()  # no exact heading arrives from the map edge
    with pytest.raises(InputError, match="VerifyResult"):
        from_exact(rasterize(sc, 1.0, 18), 1.0, 18)


# ---------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------


def _parser():
    parser = argparse.ArgumentParser(prog="vfexact")
    sub = parser.add_subparsers(dest="command", required=True)
    add_cli(sub)
    return parser


def _run(argv):
    args = _parser().parse_args(argv)
    out, err = io.StringIO(), io.StringIO()
    return args.run(args, out, err), out.getvalue(), err.getvalue()


def test_cli_writes_the_raster(tmp_path):
    path = tmp_path / "c.npz"
    rc, out, err = _run(["raster", "examples/corridor.json", "--ds", "2", "--dtheta", "18", "--out", str(path), "--quiet"])
    assert rc == 0 and err == ""
    assert "2 of 2 free cells raster-unsafe" in out and str(path) in out
    res = load_npz(path, vf.load_scenario("examples/corridor.json"))
    assert (res.n_s, res.n_theta, res.ds, res.dtheta_deg) == (5, 10, 2.0, 18.0)
    assert res.unsafe_cells() == [(0, 0), (0, 1)]


def test_cli_defaults_are_the_paper_resolution():
    args = _parser().parse_args(["raster", "x.json", "--out", "x.npz"])
    assert (args.ds, args.dtheta, args.from_exact, args.quiet) == (0.2, 3.6, False, False)


def test_cli_from_exact(tmp_path):
    path = tmp_path / "e.npz"
    rc, out, _ = _run(["raster", "examples/corridor.json", "--ds", "2", "--dtheta", "18", "--out", str(path),
                       "--from-exact", "--quiet"])
    assert rc == 0 and "certified outer sets" in out
    res = load_npz(path, vf.load_scenario("examples/corridor.json"))
    assert res.method == "from_exact" and res.unsafe_cells() == [(0, 0), (0, 1)]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["raster", "examples/missing.json", "--out", "{tmp}/x.npz"], "cannot read"),
        (["raster", "examples/corridor.json", "--dtheta", "200", "--out", "{tmp}/x.npz"], "at most 180"),
        (["raster", "examples/corridor.json", "--out", "{tmp}/no/such/dir/x.npz"], "does not exist"),
        (["raster", "examples/corridor.json", "--out", "{tmp}/x.npz", "--from-exact", "--samples-per-bin", "2"],
         "samples-per-bin"),
    ],
)
def test_cli_bad_input_exits_2(tmp_path, argv, message):
    rc, out, err = _run([a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert rc == 2 and out == ""
    assert err.startswith("vfexact raster: error:") and message in err and err.count("\n") == 1
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("bad", [["--ds", "0"], ["--ds", "-1"], ["--ds", "nan"], ["--dtheta", "x"], ["--samples-per-bin", "0"]])
def test_cli_bad_numbers_are_usage_errors(bad, capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["raster", "examples/corridor.json", "--out", "x.npz", *bad])
    assert exc.value.code == 2
    assert "expected" in capsys.readouterr().err


def test_exact_tie_at_a_bin_centre_off_the_axes():
    """Command 225 degrees; entering from the west, the bin centre of heading 45 (18-degree bins) is
    an exact tie.  Its float value is a hair below 45 and would turn right only; taken exactly it
    follows the tie rule, as the reference simulator does with the exact heading."""
    rows = [["G", "#", "G"], ["G", 225, "G"], ["G", "G", "G"]]
    want, got = {}, {}
    for tie in ("left", "right", "both"):
        sc = vf.Scenario.from_rows(rows, cell_size=10, turn_radius=18, tie=tie, outside="exit")
        res = rasterize(sc, 1.0, 18)
        q = 7  # [36, 54] on side W, centre 45
        got[tie] = res.border(1, 1, "W")[:, q]
        want[tie] = np.array([vf.simulate(sc, 10.0, 10.0 + s, theta_deg=45).outcome is vf.Outcome.OBSTACLE
                              for s in _centres(res.s_edges)])
        np.testing.assert_array_equal(got[tie], want[tie])
    np.testing.assert_array_equal(want["both"], want["left"] | want["right"])
    assert (want["both"] != want["right"]).any()  # the right turn alone would miss unsafe centres
