"""Raster validation (vfexact.compare): categories against independently computed sets, explanations, CLI."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from fractions import Fraction

import numpy as np
import pytest

import vfexact as vf
from vfexact import cli
from vfexact.compare import CATEGORIES, SCHEMA, RasterComparison, compare_raster, plot_comparison
from vfexact.errors import InputError
from vfexact.raster import from_exact, load_npz, rasterize
from vfexact.scenario import exact_text
from vfexact.verify import verify

HS = "tests/data/handsolved/"
LOW = {"W": -90, "S": 0, "E": 90, "N": 180}


@pytest.fixture(scope="module")
def corridor_exit():
    sc = vf.load_scenario(HS + "corridor-exit.json")
    return sc, verify(sc)


@pytest.fixture(scope="module")
def eastflow_exit():
    sc = vf.load_scenario(HS + "eastflow-exit.json")
    return sc, verify(sc)


@pytest.fixture(scope="module")
def smooth10():
    sc = vf.load_scenario("examples/smooth-10x10.json")
    return sc, verify(sc)


def _with_borders(res, borders):
    return dataclasses.replace(res, borders={k: np.asarray(v, dtype=bool) for k, v in borders.items()})


# -- independent geometry: how much of a bin an exact set covers -------------------------------------


def _bin_rect(res, side, p, q):
    """Bin (p, q) of side as exact (s0, s1) metres and (t0, t1) degrees, from the exact uniform layout."""
    d = Fraction(res.scenario.d)
    n_s, n_t = res.n_s, res.n_theta
    return (d * p / n_s, d * (p + 1) / n_s), (LOW[side] + Fraction(180 * q, n_t), LOW[side] + Fraction(180 * (q + 1), n_t))


def _inner_overlap(tube, res, side, p, q) -> float:
    """The largest overlap of one inner box (area, m*rad) or one inner line segment (length, m) with the open bin."""
    (s0, s1), (t0, t1) = _bin_rect(res, side, p, q)
    s0, s1 = float(s0), float(s1)
    r0, r1 = math.radians(float(t0)), math.radians(float(t1))
    best = 0.0
    for a, b in zip(*np.nonzero(tube.inner2)):
        ls = min(s1, tube.s_edges[a + 1]) - max(s0, tube.s_edges[a])
        lh = min(r1, tube.heading_edges[b + 1]) - max(r0, tube.heading_edges[b])
        if ls > 0 and lh > 0:
            best = max(best, ls * lh)
    for h, (_o, inner) in tube.lines.items():
        if not (t0 < Fraction(h) < t1):
            continue
        for n in np.nonzero(inner)[0]:
            ls = min(s1, tube.line_edges[n + 1]) - max(s0, tube.line_edges[n])
            if ls > 0:
                best = max(best, ls)
    return best


def _outer_distance(tube, res, side, p, q) -> float:
    """How far (max of the s gap in metres and the heading gap in radians) the nearest outer piece is from the
    closed bin; 0 when one meets it."""
    (s0, s1), (t0, t1) = _bin_rect(res, side, p, q)
    s0, s1 = float(s0), float(s1)
    r0, r1 = math.radians(float(t0)), math.radians(float(t1))
    best = math.inf
    for a, b in zip(*np.nonzero(tube.outer2)):
        gs = max(0.0, tube.s_edges[a] - s1, s0 - tube.s_edges[a + 1])
        gh = max(0.0, tube.heading_edges[b] - r1, r0 - tube.heading_edges[b + 1])
        best = min(best, max(gs, gh))
    for h, (outer, _i) in tube.lines.items():
        hr = math.radians(float(h))
        gh = max(0.0, hr - r1, r0 - hr)
        for n in np.nonzero(outer)[0]:
            gs = max(0.0, tube.line_edges[n] - s1, s0 - tube.line_edges[n + 1])
            best = min(best, max(gs, gh))
    return best


# ---------------------------------------------------------------------------
# the exact rasters and the categories
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("ds, dtheta", [(0.2, 3.6), (1.0, 10.0), (0.7, 7.0)])
def test_from_exact_against_itself_agrees_everywhere(corridor_exit, eastflow_exit, ds, dtheta):
    for sc, vres in (corridor_exit, eastflow_exit):
        fe = from_exact(vres, ds, dtheta)
        cmp = compare_raster(vres, fe)
        assert cmp.counts["missed"] == 0 and cmp.counts["spurious"] == 0
        assert cmp.counts["possibly_missed"] == 0
        assert sum(cmp.counts.values()) == fe.total_bins()
        for key, arr in fe.borders.items():
            # the outer raster is from_exact's, and the inner raster lies inside it
            np.testing.assert_array_equal(cmp.outer[key], arr)
            assert not (cmp.inner[key] & ~cmp.outer[key]).any()
        assert cmp.missed_bins == ()
        assert all(c.category in ("agree_safe", "agree_unsafe", "possibly_spurious") for c in cmp.cells)
        assert cmp.explanation()["missed_bins"] == 0


def test_cleared_inner_bins_are_missed_proved(corridor_exit):
    sc, vres = corridor_exit
    fe = from_exact(vres, 1.0, 10.0)
    borders = {k: np.array(v) for k, v in fe.borders.items()}
    cleared, cleared_band = set(), set()
    for (i, j, side), arr in borders.items():
        tube = vres.border_set(i, j, side)
        for p in range(fe.n_s):
            for q in range(fe.n_theta):
                if not arr[p, q]:
                    continue
                ov = _inner_overlap(tube, fe, side, p, q)
                if ov > 1e-6:
                    cleared.add((i, j, side, p, q))
                    arr[p, q] = False
                elif ov == 0 and (p + q) % 3 == 0:
                    cleared_band.add((i, j, side, p, q))  # outer only: the verifier cannot prove it unsafe
                    arr[p, q] = False
    assert cleared and cleared_band
    cmp = compare_raster(vres, _with_borders(fe, borders))
    missed = {(*m["border"], *m["bin"]) for m in cmp.missed_bins}
    assert missed == cleared
    assert cmp.counts["missed"] == len(cleared)
    assert cmp.counts["possibly_missed"] == len(cleared_band)
    for (i, j, side, p, q) in cleared_band:
        assert cmp.border(i, j, side)[p, q] == CATEGORIES.index("possibly_missed")
    # a from_exact raster records no samples: its misses are not sampling effects
    ex = cmp.explanation()
    assert ex["no_samples"] == len(cleared) and ex["explained"] == 0 and ex["not_explained"] == len(cleared)
    assert cmp.any_missed()
    # the worst cells are ranked by missed bins
    ranked = [cmp.cell(*c).bins["missed"] for c in cmp.worst_cells]
    assert ranked == sorted(ranked, reverse=True) and ranked[0] > 0


def test_every_missed_bin_has_an_inner_overlap(corridor_exit, eastflow_exit):
    """Soundness of "missed": checked against the inner boxes directly, for a sampled raster."""
    for sc, vres in (corridor_exit, eastflow_exit):
        res = rasterize(sc, 0.5, 5.0)
        cmp = compare_raster(vres, res)
        for m in cmp.missed_bins:
            (i, j, side), (p, q) = m["border"], m["bin"]
            assert not res.border(i, j, side)[p, q]
            assert _inner_overlap(vres.border_set(i, j, side), res, side, p, q) > 0
        for key, arr in cmp.categories.items():
            tube = vres.border_set(*key)
            for p, q in zip(*np.nonzero(arr == CATEGORIES.index("spurious"))):
                assert _outer_distance(tube, res, key[2], p, q) > 0


def test_bins_set_where_the_outer_set_is_empty_are_spurious(eastflow_exit):
    sc, vres = eastflow_exit
    fe = from_exact(vres, 1.0, 10.0)
    borders = {k: np.array(v) for k, v in fe.borders.items()}
    planted, planted_band = set(), set()
    for (i, j, side), arr in borders.items():
        tube = vres.border_set(i, j, side)
        for p in range(fe.n_s):
            for q in range(fe.n_theta):
                if arr[p, q] or (p + q) % 5:
                    continue
                dist = _outer_distance(tube, fe, side, p, q)
                if dist > 1e-6:
                    planted.add((i, j, side, p, q))
                    arr[p, q] = True
    # and bins in the undecided band (outer meets, inner not) that the raster already has: possibly spurious
    for (i, j, side), arr in borders.items():
        tube = vres.border_set(i, j, side)
        for p, q in zip(*np.nonzero(arr)):
            if (i, j, side, p, q) not in planted and _inner_overlap(tube, fe, side, p, q) == 0 \
                    and _outer_distance(tube, fe, side, p, q) == 0:
                planted_band.add((i, j, side, int(p), int(q)))
    assert planted and planted_band
    cmp = compare_raster(vres, _with_borders(fe, borders))
    got = {(*k, int(p), int(q)) for k, arr in cmp.categories.items()
           for p, q in zip(*np.nonzero(arr == CATEGORIES.index("spurious")))}
    assert got == planted
    band = {(*k, int(p), int(q)) for k, arr in cmp.categories.items()
            for p, q in zip(*np.nonzero(arr == CATEGORIES.index("possibly_spurious")))}
    assert planted_band <= band
    assert cmp.counts["missed"] == 0 and not cmp.any_missed()
    per_cell = sum(c.bins["spurious"] for c in cmp.cells)
    assert per_cell == len(planted)


# ---------------------------------------------------------------------------
# the sampled raster: every miss is a sampling effect
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["corridor", "corridor-exit", "single-cell", "eastflow-exit", "goal-shield"])
def test_sampled_raster_misses_are_explained_by_sampling_handsolved(name):
    sc = vf.load_scenario(HS + name + ".json")
    vres = verify(sc)
    for ds, dtheta in ((0.2, 3.6), (1.0, 10.0)):
        res = rasterize(sc, ds, dtheta)
        cmp = compare_raster(vres, res)
        ex = cmp.explanation()
        assert ex["not_explained"] == 0, [m for m in cmp.missed_bins if not m["explained"]]
        for m in cmp.missed_bins:
            assert m["verdicts"] and len(m["samples"]) == 1
            if m["explanation"] == "sampling":
                assert set(m["verdicts"]) == {"safe"}


def _check_cells(cmp, vres, res):
    for c in cmp.cells:
        i, j = c.cell
        ru, st = bool(res.cell_unsafe[j, i]), vres.cell_status(i, j)
        want = {(False, "unsafe"): "missed", (True, "safe"): "spurious", (True, "unsafe"): "agree_unsafe",
                (False, "safe"): "agree_safe", (True, "undecided"): "possibly_spurious",
                (False, "undecided"): "possibly_missed"}[(ru, st)]
        assert c.category == want
        entry = sum(np.bincount(cmp.categories[(i, j, s)].ravel(), minlength=6) for s in "WSEN")
        assert [c.bins[k] for k in CATEGORIES] == list(entry)


def test_sampled_raster_misses_are_explained_by_sampling_smooth_coarse(smooth10):
    sc, vres = smooth10
    for ds, dtheta, k in ((1.0, 10.0, 1), (2.0, 18.0, 1), (1.0, 10.0, 2)):
        res = rasterize(sc, ds, dtheta, samples_per_bin=k)
        cmp = compare_raster(vres, res)
        ex = cmp.explanation()
        assert ex["missed_bins"] > 0
        assert ex["not_explained"] == 0, [m for m in cmp.missed_bins if not m["explained"]][:5]
        assert ex["sampling"] + ex["propagation"] == ex["missed_bins"]
        for m in cmp.missed_bins:
            assert len(m["samples"]) == k * k
            if m["explanation"] == "propagation":
                assert "unsafe" in m["verdicts"] and m["via"]
                # every bin its unsafe samples land in holds a 0 in the raster
                assert all(not res.border(*b[:3])[b[3], b[4]] for b in m["via"])
        _check_cells(cmp, vres, res)
    # at 2 m x 18 degrees the raster calls cells safe that the verifier proves unsafe
    res = rasterize(sc, 2.0, 18.0)
    cmp = compare_raster(vres, res)
    missed_cells = [c.cell for c in cmp.cells if c.category == "missed"]
    assert missed_cells and all(not res.is_unsafe(i, j) and vres.cell_status(i, j) == "unsafe"
                                for i, j in missed_cells)


@pytest.mark.slow
def test_sampled_raster_misses_are_explained_by_sampling_smooth_paper_resolution(smooth10):
    sc, vres = smooth10
    res = rasterize(sc, 0.2, 3.6)
    cmp = compare_raster(vres, res)
    ex = cmp.explanation()
    assert ex["missed_bins"] > 0 and ex["not_explained"] == 0
    assert cmp.counts["spurious"] == 0
    _check_cells(cmp, vres, res)


def test_a_raster_that_contradicts_its_own_algorithm_is_not_explained(corridor_exit):
    """A bin set to 0 while its own sample's passage lands in an unsafe bin of the raster is listed."""
    sc, vres = corridor_exit
    res = rasterize(sc, 1.0, 10.0)
    cmp = compare_raster(vres, res)
    # clear a bin the raster and the verifier both call unsafe, whose sample does not reach the obstacle itself
    target = None
    for key, arr in cmp.categories.items():
        for p, q in zip(*np.nonzero(arr == CATEGORIES.index("agree_unsafe"))):
            bad = dataclasses.replace(res, borders={**res.borders, key: _cleared(res.borders[key], p, q)})
            c2 = compare_raster(vres, bad)
            m = [x for x in c2.missed_bins if x["border"] == key and x["bin"] == (p, q)]
            if m and m[0]["explanation"] == "raster_inconsistent":
                target = (c2, m[0])
                break
        if target:
            break
    assert target is not None
    c2, m = target
    assert not m["explained"] and m["verdicts"] == ("unsafe",) and m["detail"]
    assert c2.explanation()["raster_inconsistent"] >= 1
    listed = c2.to_dict()["explanation"]["bins"]
    assert {"i": m["border"][0], "j": m["border"][1], "side": m["border"][2], "p": int(m["bin"][0]),
            "q": int(m["bin"][1])}.items() <= next(b for b in listed if (b["p"], b["q"]) == tuple(m["bin"])
                                                   and b["side"] == m["border"][2]).items()


def _cleared(arr, p, q):
    out = np.array(arr)
    out[p, q] = False
    return out


# ---------------------------------------------------------------------------
# refusals
# ---------------------------------------------------------------------------


def test_mismatching_rasters_are_refused(corridor_exit, tmp_path):
    sc, vres = corridor_exit
    res = rasterize(sc, 1.0, 10.0)
    other = vf.Scenario.from_rows([["#"], [90], [80]], cell_size=10, turn_radius=18, outside="exit")
    with pytest.raises(InputError, match=r"cell \(0, 0\) is heading 80 in the raster's scenario, heading 90"):
        compare_raster(vres, dataclasses.replace(res, scenario=other))
    wider = vf.Scenario.from_rows([["#"], [90], [90]], cell_size=12, turn_radius=18, outside="exit")
    with pytest.raises(InputError, match="cell size"):
        compare_raster(vres, dataclasses.replace(res, scenario=wider))
    fenced = vf.Scenario.from_rows([["#"], [90], [90]], cell_size=10, turn_radius=18, outside="obstacle")
    with pytest.raises(InputError, match="outside"):
        compare_raster(vres, dataclasses.replace(res, scenario=fenced))
    key = next(iter(res.borders))
    with pytest.raises(InputError, match=r"must be a bool array of shape \(10, 18\)"):
        compare_raster(vres, dataclasses.replace(res, borders={**res.borders, key: np.zeros((10, 17), dtype=bool)}))
    less = dict(res.borders)
    del less[key]
    with pytest.raises(InputError, match="no border array"):
        compare_raster(vres, dataclasses.replace(res, borders=less))
    with pytest.raises(InputError, match="theta_edges"):
        compare_raster(vres, dataclasses.replace(res, theta_edges=res.theta_edges[:, ::-1].copy()))
    with pytest.raises(InputError, match="RasterResult"):
        compare_raster(vres, "raster.npz")
    with pytest.raises(InputError, match="VerifyResult"):
        compare_raster(res, res)
    # another map shape is refused by the file reader already
    path = tmp_path / "smooth.npz"
    rasterize(vf.load_scenario("examples/corridor.json"), 2.0, 30.0).save_npz(path)
    big = vf.Scenario.from_rows([["#", "#"], [90, 90], [90, 90]], cell_size=10, turn_radius=18, outside="exit")
    with pytest.raises(InputError, match="map"):
        load_npz(path, big)


def test_non_uniform_bins_are_compared_on_their_own_edges(corridor_exit):
    sc, vres = corridor_exit
    res = rasterize(sc, 1.0, 10.0)
    se = np.array(res.s_edges)
    se[1:-1] += 0.05  # shifted edges: another writer's layout
    shifted = dataclasses.replace(res, s_edges=se)
    cmp = compare_raster(vres, shifted)
    assert cmp.n_s == res.n_s and np.array_equal(cmp.s_edges, se)
    for m in cmp.missed_bins:
        (i, j, side), (p, _q) = m["border"], m["bin"]
        tube = vres.border_set(i, j, side)
        s0, s1 = se[p], se[p + 1]
        assert any(min(s1, tube.s_edges[a + 1]) > max(s0, tube.s_edges[a]) for a in np.nonzero(tube.inner2.any(axis=1))[0]) \
            or any(inner.any() for _, (_o, inner) in tube.lines.items())


# ---------------------------------------------------------------------------
# report, picture, command line
# ---------------------------------------------------------------------------


def test_report_keys_and_picture(corridor_exit, tmp_path):
    sc, vres = corridor_exit
    cmp = compare_raster(vres, rasterize(sc, 1.0, 10.0))
    assert isinstance(cmp, RasterComparison)
    doc = cmp.to_dict()
    assert doc["schema"] == SCHEMA == "vfexact.compare-raster/2"
    assert doc["scenario"]["cell_size"] == float(sc.d) and doc["scenario"]["cell_size_exact"] == exact_text(sc.d)
    assert doc["scenario"]["turn_radius"] == float(sc.r) and doc["scenario"]["turn_radius_exact"] == exact_text(sc.r)
    assert set(doc) == {"schema", "scenario", "raster", "verifier", "bins", "cells", "explanation", "worst_cells",
                        "worst_border", "cell_table", "borders"}
    assert doc["bins"]["total"] == sum(doc["bins"][c] for c in CATEGORIES)
    assert set(doc["cells"]) == set(CATEGORIES)
    json.dumps(doc, allow_nan=False)
    assert json.dumps(doc, sort_keys=True) == json.dumps(compare_raster(vres, rasterize(sc, 1.0, 10.0)).to_dict(),
                                                         sort_keys=True)
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    plot_comparison(cmp, a)
    plot_comparison(cmp, b)
    data = a.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data == b.read_bytes()
    plot_comparison(cmp, tmp_path / "c.png", border=(0, 0, "S"))
    with pytest.raises(InputError):
        plot_comparison(cmp, tmp_path / "d.png", border=(5, 5, "S"))


def _run(argv):
    parser = cli.build_parser()
    args = parser.parse_args(argv)
    out, err = io.StringIO(), io.StringIO()
    return args.run(args, out, err), out.getvalue(), err.getvalue()


def test_cli_exit_codes_and_files(corridor_exit, tmp_path):
    sc, vres = corridor_exit
    scen = HS + "corridor-exit.json"
    good = tmp_path / "fe.npz"
    from_exact(vres, 1.0, 10.0).save_npz(good)
    rc, out, err = _run(["compare-raster", scen, str(good), "--out", str(tmp_path / "o1"), "--quiet",
                         "--fail-on-missed"])
    assert rc == 0 and err == ""
    assert "missed (proved):            0" in out and "map (north at the top" in out
    assert (tmp_path / "o1" / "compare-raster.json").is_file() and (tmp_path / "o1" / "compare-raster.png").is_file()
    # a raster with cleared bins: 0 without the flag, 1 with it
    fe = from_exact(vres, 1.0, 10.0)
    key = (0, 0, "S")
    arr = np.array(fe.borders[key])
    arr[:, :] = False
    bad = tmp_path / "bad.npz"
    cleared = dataclasses.replace(fe, borders={**fe.borders, key: arr})
    cleared.save_npz(bad)
    rc, out, _ = _run(["compare-raster", scen, str(bad), "--quiet"])
    assert rc == 0 and "not explained" in out
    rc, out, _ = _run(["compare-raster", scen, str(bad), "--quiet", "--fail-on-missed", "--json"])
    assert rc == 1
    doc = json.loads(out)
    assert doc["bins"]["missed"] > 0 and doc["raster"]["file"] == "bad.npz"
    # bad input: exit 2 with one message
    doc = json.loads(open(scen).read())
    doc["cell_size"] = 12
    wide = tmp_path / "wide.json"
    wide.write_text(json.dumps(doc))
    for argv, msg in (
        ([scen, str(tmp_path / "none.npz")], "no such file"),
        ([scen, scen], "not a readable .npz file"),
        ([str(wide), str(good)], "cell size"),
        (["examples/smooth-10x10.json", str(good)], "map"),
        ([str(tmp_path / "none.json"), str(good)], "none.json"),
    ):
        rc, out, err = _run(["compare-raster", *argv, "--quiet"])
        assert rc == 2 and out == ""
        assert err.startswith("vfexact compare-raster: error: ") and msg in err and err.count("\n") == 1


def test_cli_bad_tolerance_is_a_usage_error(capsys):
    assert cli.main(["compare-raster", "examples/corridor.json", "x.npz", "--tol", "2"]) == 2
    assert "expected a number in (0, 1]" in capsys.readouterr().err


def test_cli_json_report_is_deterministic(tmp_path):
    scen = HS + "eastflow-exit.json"
    path = tmp_path / "r.npz"
    assert cli.main(["raster", scen, "--ds", "1", "--dtheta", "10", "--out", str(path), "--quiet"]) == 0
    outs = []
    for n in range(2):
        rc, out, _ = _run(["compare-raster", scen, str(path), "--out", str(tmp_path / f"o{n}"), "--quiet",
                           "--tol", "0.0625"])
        assert rc == 0
        outs.append(out)
    a, b = (tmp_path / "o0" / "compare-raster.json").read_bytes(), (tmp_path / "o1" / "compare-raster.json").read_bytes()
    assert a == b
    assert (tmp_path / "o0" / "compare-raster.png").read_bytes() == (tmp_path / "o1" / "compare-raster.png").read_bytes()
    doc = json.loads(a)
    assert doc["verifier"]["settings"]["s_boxes"] == 16
    assert doc["explanation"]["not_explained"] == 0
