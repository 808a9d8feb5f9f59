"""The scientific-Python API of the verifier: exports, classify on every point of the map, verdict
grids and tables, named tuples, reprs, the heading convention and numbers in JSON.

Expected answers come from the model (MODEL.md: touching an obstacle cell is unsafe, a goal cell
is arrival), from the 50-digit reference simulator, or from closed forms (Clopper–Pearson).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from fractions import Fraction
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import vfexact
from vfexact import (BorderTube, InputError, Outcome, Scenario, UnsafeFraction, Verdict, VerifyResult, VerifySettings,
                     Witness, load_scenario, simulate, verify)
from vfexact.cli import main
from vfexact.verify import clopper_pearson

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = VerifySettings(s_boxes=8, heading_boxes=8, line_boxes=32, samples_per_cell=16)

# 4 x 3 cells of 10 m, north row first: an obstacle in the north-west corner, two goal cells on the
# east side, headings east (0) and north (90); leaving the map is safe.
ROWS = [
    ["#", 0, 0, "G"],
    [0, 0, 0, "G"],
    [90, 0, 0, 0],
]


@pytest.fixture(scope="module")
def sc() -> Scenario:
    return Scenario.from_rows(ROWS, cell_size=10, turn_radius=15, outside="exit", name="api-map")


@pytest.fixture(scope="module")
def res(sc) -> VerifyResult:
    return verify(sc, SETTINGS)


@pytest.fixture(scope="module")
def corridor() -> VerifyResult:
    return verify(load_scenario(ROOT / "examples" / "corridor.json"), SETTINGS)


# -- exports ----------------------------------------------------------------------------------------


def test_the_verifier_is_exported_from_the_package():
    import importlib

    module = importlib.import_module("vfexact.verify")
    assert callable(vfexact.verify) and vfexact.verify is verify is module.verify
    # the package attribute is the function; the module stays importable by name (see docs/api.md)
    assert sys.modules["vfexact.verify"] is module
    for name in ("verify", "VerifySettings", "VerifyResult", "Witness", "BorderTube", "Verdict", "UnsafeFraction",
                 "CellReport"):
        assert name in vfexact.__all__ and hasattr(vfexact, name)
    # the exports that were there before stay
    for name in ("CellKind", "CellMap", "InputError", "Outcome", "Outside", "Scenario", "ScenarioError", "SimResult",
                 "Tie", "Tri", "VfexactError", "load_scenario", "montecarlo", "simulate", "__version__"):
        assert hasattr(vfexact, name)


def test_verdict_codes_are_the_engine_codes_and_the_labels_the_statuses():
    import importlib

    from vfexact.verify import codes
    assert (Verdict.UNSAFE, Verdict.SAFE, Verdict.UNDECIDED) == (codes._UNSAFE, codes._SAFE, codes._UNDECIDED)
    assert [v.label for v in Verdict] == ["unsafe", "safe", "undecided", "obstacle", "goal"]
    assert all(Verdict.of(v.label) is v for v in Verdict)
    with pytest.raises(InputError):
        Verdict.of("maybe")


# -- classify answers every point of the map ------------------------------------------------------------


def test_points_in_or_touching_an_obstacle_cell_are_unsafe(res):
    pts = [
        [5.0, 25.0, 0.3],    # inside the obstacle cell (0, 2)
        [10.0, 25.0, 0.0],   # on its east side, heading away from it
        [5.0, 20.0, -1.0],   # on its south side
        [10.0, 20.0, 2.0],   # its south-east vertex
        [0.0, 30.0, 0.0],    # its north-west corner, the map's corner
    ]
    assert list(res.classify(pts)) == ["unsafe"] * len(pts)
    assert res.classify(pts, codes=True).tolist() == [Verdict.UNSAFE] * len(pts)


def test_points_in_goal_cells_are_safe(res):
    pts = [
        [35.0, 25.0, 1.0],   # inside goal cell (3, 2)
        [35.0, 20.0, 3.0],   # on the side between the two goal cells
        [40.0, 15.0, 0.0],   # on the map's east edge (outside = exit)
        [39.5, 29.9, -2.0],
    ]
    assert list(res.classify(pts)) == ["safe"] * len(pts)


def test_the_map_edge_is_unsafe_under_a_geofence(corridor):
    # corridor.json: outside = obstacle; (0, 5) lies on the west map edge, (5, 0) on the south edge
    assert corridor.scenario.outside.value == "obstacle"
    assert list(corridor.classify([[0.0, 5.0, 0.0], [5.0, 0.0, 1.5]])) == ["unsafe", "unsafe"]


def test_points_in_free_cells_agree_with_the_reference_simulator(res, sc):
    rng = np.random.default_rng(7)
    free = sc.free_cells()
    pts = []
    for k in rng.integers(len(free), size=40):
        i, j = free[k]
        u = rng.random(3)
        pts.append([(i + u[0]) * 10, (j + u[1]) * 10, u[2] * 2 * math.pi - math.pi])
    pts += [[30.0, 25.0, 0.0], [30.0, 25.0, math.pi], [20.0, 5.0, 0.5]]  # on borders (goal | free, free | free)
    got = res.classify(pts)
    decided = 0
    for p, v in zip(pts, got):
        if v == "undecided":
            continue
        decided += 1
        o = simulate(sc, p[0], p[1], p[2], digits=50).outcome
        assert o is not Outcome.BUDGET
        assert v == ("unsafe" if o is Outcome.OBSTACLE else "safe"), (p, v, o)
    assert decided >= 30


def test_a_point_outside_the_map_names_the_users_row(res):
    pts = [[5.0, 5.0, 0.0], [15.0, 5.0, 0.0], [-1.0, 5.0, 0.0], [50.0, 5.0, 0.0]]
    with pytest.raises(InputError, match=r"point 2 \(x = -1\.0, y = 5\.0\) lies outside the map"):
        res.classify(pts)
    with pytest.raises(InputError, match=r"point 0 \(x = 5\.0, y = 30\.000001\)"):
        res.classify([[5.0, 30.000001, 0.0]])
    with pytest.raises(InputError, match=r"point 1 .* not finite"):
        res.classify([[5.0, 5.0, 0.0], [5.0, math.nan, 0.0]])
    with pytest.raises(InputError):
        res.classify([5.0, 5.0, 0.0])  # one point, not an (N, 3) array


def test_with_workers_the_same_answers_and_the_users_row_in_the_parent(res, sc):
    rng = np.random.default_rng(11)
    n = 12000
    pts = np.column_stack([rng.random(n) * 40, rng.random(n) * 30, rng.random(n) * 2 * math.pi - math.pi])
    in_free = sum(sc.kind(int(x // 10), int(y // 10)).value == "free" for x, y, _ in pts)
    assert in_free >= 2 * 4096  # two chunks of 4096 points to follow: two forked processes
    pts[17] = [5.0, 25.0, 0.0]   # obstacle
    pts[4000] = [35.0, 15.0, 0.0]  # goal
    one = res.classify(pts, workers=1)
    two = res.classify(pts, workers=2)
    assert list(two) == list(one)
    assert (one[17], one[4000]) == ("unsafe", "safe")
    bad = pts.copy()
    bad[8500] = [5.0, -3.0, 0.0]
    with pytest.raises(InputError) as info:
        res.classify(bad, workers=2)
    assert "point 8500 (x = 5.0, y = -3.0)" in str(info.value)
    # raised in this process, not re-raised from a worker
    assert info.value.__cause__ is None and "RemoteTraceback" not in repr(info.value.__context__)


# -- grids and tables ----------------------------------------------------------------------------------


def test_verdicts_is_an_ny_by_nx_grid_indexed_j_i(res, sc):
    g = res.verdicts()
    assert g.shape == (sc.ny, sc.nx) == (3, 4)
    assert g[2, 0] == Verdict.OBSTACLE          # north-west: rows are listed north first in ROWS
    assert g[2, 3] == g[1, 3] == Verdict.GOAL
    # every free cell that touches the obstacle cell (0, 2) is unsafe (MODEL.md)
    assert g[1, 0] == g[1, 1] == g[2, 1] == Verdict.UNSAFE
    for (i, j) in sc.free_cells():
        assert g[j, i] == res.cell_verdict(i, j) == Verdict.of(res.cell_status(i, j))
    assert {Verdict(int(v)) for v in g.ravel()} <= set(Verdict)


def test_cell_verdict_covers_the_map_and_cell_status_stays_a_string(res):
    assert res.cell_verdict(0, 2) is Verdict.OBSTACLE and res.cell_verdict(3, 1) is Verdict.GOAL
    assert type(res.cell_status(0, 1)) is str and res.cell_status(0, 1) == "unsafe"
    with pytest.raises(InputError):
        res.cell_verdict(4, 0)
    with pytest.raises(InputError):
        res.cell_status(0, 2)  # not a free cell


def test_cells_is_a_plain_table_of_every_cell(res, sc):
    rows = res.cells()
    assert [(r["i"], r["j"]) for r in rows] == list(sc.cells())
    g = res.verdicts()
    plain = (int, float, str, type(None))
    for r in rows:
        assert r["verdict"] == g[r["j"], r["i"]] and r["status"] == Verdict(r["verdict"]).label
        assert all(isinstance(v, plain) for k, v in r.items() if k != "verdict")
        if r["verdict"] in (Verdict.OBSTACLE, Verdict.GOAL):
            assert r["reason"] is None and r["estimate"] is None
            continue
        uf = res.unsafe_fraction(r["i"], r["j"])
        assert (r["low"], r["high"]) == (uf.low, uf.high)
        w = res.witness(r["i"], r["j"])
        if w is not None:
            assert r["witness_theta_deg"] == pytest.approx(math.degrees(w.theta) % 360, abs=1e-9)
    # a structured array (or a data frame) from the same rows
    arr = np.array([(r["i"], r["j"], int(r["verdict"])) for r in rows], dtype=[("i", int), ("j", int), ("v", int)])
    assert (arr["v"].reshape(sc.ny, sc.nx) == g).all()


def test_unsafe_fraction_is_a_named_tuple(res):
    uf = res.unsafe_fraction(0, 1)
    assert isinstance(uf, tuple) and isinstance(uf, UnsafeFraction)
    est, lo, hi = uf
    assert (uf.estimate, uf.low, uf.high) == (est, lo, hi)
    assert 0.0 <= lo <= est <= hi <= 1.0
    rep = res.cell_report(0, 1)
    n, k = rep.samples["n"], rep.samples["unsafe"]
    assert est == k / n
    assert lo == clopper_pearson(k, n, res.settings.confidence)[0]
    assert "estimate=" in repr(uf)


# -- Clopper–Pearson (mpmath) against closed forms and the exact binomial sum -----------------------------


def _binom_tail_ge(k: int, n: int, p: Fraction) -> Fraction:
    return sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k, n + 1))


@pytest.mark.parametrize("n", [1, 7, 30])
def test_clopper_pearson_closed_forms(n):
    a2 = (1 - 0.95) / 2
    lo0, hi0 = clopper_pearson(0, n, 0.95)
    assert lo0 == 0.0 and hi0 >= 1 - a2 ** (1 / n) and hi0 == pytest.approx(1 - a2 ** (1 / n), rel=1e-12)
    lon, hin = clopper_pearson(n, n, 0.95)
    assert hin == 1.0 and lon <= a2 ** (1 / n) and lon == pytest.approx(a2 ** (1 / n), rel=1e-12)


@pytest.mark.parametrize("k, n", [(1, 20), (3, 20), (10, 20), (19, 20), (2, 45)])
def test_clopper_pearson_bounds_are_outward_and_tight(k, n):
    conf = 0.99
    a2 = Fraction((1 - conf) / 2)
    lo, hi = clopper_pearson(k, n, conf)
    # lower end: P(X >= k | p) = alpha/2, increasing in p; the float is at or below it, and close
    assert _binom_tail_ge(k, n, Fraction(lo)) <= a2
    assert _binom_tail_ge(k, n, Fraction(lo) * (1 + Fraction(1, 10 ** 10))) > a2
    # upper end: P(X <= k | p) = alpha/2, decreasing in p; the float is at or above it, and close
    assert 1 - _binom_tail_ge(k + 1, n, Fraction(hi)) <= a2
    assert 1 - _binom_tail_ge(k + 1, n, Fraction(hi) * (1 - Fraction(1, 10 ** 10))) > a2


@pytest.mark.parametrize("k, n", [(110, 4096), (1, 4096), (4095, 4096), (0, 100000)])
def test_clopper_pearson_on_large_samples(k, n):
    """Against the binomial sums at 60 digits (mpmath, an independent formula)."""
    import mpmath

    conf = 0.99
    with mpmath.workdps(60):
        a2 = mpmath.mpf((1 - conf) / 2)

        def cdf_le(kk, p):  # P(X <= kk | n, p)
            p = mpmath.mpf(p)
            return mpmath.fsum(mpmath.binomial(n, i) * p ** i * (1 - p) ** (n - i) for i in range(kk + 1))

        lo, hi = clopper_pearson(k, n, conf)
        if k > 0:
            assert 1 - cdf_le(k - 1, lo) <= a2 < 1 - cdf_le(k - 1, lo * (1 + 1e-10))
        else:
            assert lo == 0.0
        assert cdf_le(k, hi) <= a2 < cdf_le(k, hi * (1 - 1e-10))
        assert hi - lo < 0.02 if n == 4096 and 0 < k < n else True


def test_no_hand_written_incomplete_beta():
    import importlib

    from vfexact.verify import statistics
    assert not hasattr(statistics, "_betacf") and not hasattr(statistics, "_betainc")


# -- reprs --------------------------------------------------------------------------------------------


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.open: list[str] = []
        self.cells: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.open.append(tag)

    def handle_endtag(self, tag):
        assert self.open and self.open[-1] == tag, (self.open, tag)
        self.open.pop()

    def handle_data(self, data):
        if self.open and self.open[-1] in ("td", "code"):
            self.cells.append(data.strip())


def test_reprs(res, sc):
    st = res.settings
    assert eval(repr(st), {"VerifySettings": VerifySettings}) == st
    text = repr(res)
    c = (len(res.unsafe_cells()), len(res.safe_cells()), len(res.undecided_cells()))
    assert f"{c[0]} unsafe, {c[1]} safe, {c[2]} undecided" in text and "'api-map'" in text and "4x3" in text
    assert "object at 0x" not in text
    page = res._repr_html_()
    p = _Tags()
    p.feed(page)
    assert not p.open  # every tag closed
    for label, n in zip(("unsafe (proved)", "safe (proved)", "undecided"), c):
        assert p.cells[p.cells.index(label) + 1] == str(n)
    assert p.cells[p.cells.index("s_boxes") + 1] == str(st.s_boxes)
    tube = res.border_set(0, 1, "N")
    t = repr(tube)
    assert isinstance(tube, BorderTube) and t.startswith("<BorderTube cell=(0, 1) side=N")
    assert f"{int(tube.outer2.sum())}/{tube.outer2.size} boxes outer" in t
    w = res.witness(0, 1)
    assert isinstance(w, Witness)
    wt = repr(w)
    assert wt.startswith("Witness(cell=(0, 1)") and f"{w.theta!r} rad" in wt and "confirmed=True" in wt
    assert len(wt) < 400  # the trajectory is summarised, not printed


# -- one heading convention -------------------------------------------------------------------------------


def test_witness_heading_in_radians_and_degrees_in_0_360():
    w = Witness((0, 0), 1.0, 1.0, -0.15049, None, True)
    assert w.theta_deg == pytest.approx(360 - math.degrees(0.15049)) and 0 <= w.theta_deg < 360
    assert Witness((0, 0), 1.0, 1.0, -1e-17, None, True).theta_deg == 0.0  # not 360
    assert Witness((0, 0), 1.0, 1.0, 7.0, None, True).theta_deg == pytest.approx(math.degrees(7.0) - 360)
    e = Witness((0, 0), 0.0, 1.0, -math.pi / 4, None, True, Fraction(-45), "W")
    assert e.theta_deg == 315.0
    d = e.to_dict()
    assert (d["theta_rad"], d["theta_deg"], d["theta_deg_exact"], d["heading_exact"]) == (-math.pi / 4, 315.0, "315", True)


def _string_numbers(value, path=""):
    """Paths of string values that parse as numbers, outside keys ending in ``_exact``."""
    out = []
    if isinstance(value, dict):
        for k, v in value.items():
            if not k.endswith("_exact"):
                out += _string_numbers(v, f"{path}.{k}")
    elif isinstance(value, list):
        for v in value:
            out += _string_numbers(v, path + "[]")
    elif isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return []
        return [path]
    return out


def test_report_json_writes_numbers_and_headings_in_0_360(res, corridor, tmp_path):
    for r in (res, corridor):
        target = tmp_path / "report.json"
        r.to_json(target)
        doc = json.loads(target.read_text(encoding="utf-8"))
        assert _string_numbers(doc) == []
        assert doc["schema"] == "vfexact.verify/2"
        assert doc["scenario"]["cell_size"] == 10.0 and doc["scenario"]["cell_size_exact"] == "10"
        for c in doc["cells"]:
            w = c["witness"]
            if w is None:
                continue
            assert isinstance(w["theta_deg"], float) and 0 <= w["theta_deg"] < 360
            assert w["theta_deg"] == pytest.approx(math.degrees(w["theta_rad"]) % 360, abs=1e-9)
            assert w["theta_deg"] == r.witness(c["i"], c["j"]).theta_deg
        for b in doc["borders"]:
            for line in b["lines"]:
                assert 0 <= line["heading_deg"] < 360
                assert line["heading_deg"] == float(Fraction(line["heading_deg_exact"]))


def test_simulate_json_writes_the_start_as_numbers(capsys):
    path = str(ROOT / "examples" / "corridor.json")
    assert main(["simulate", path, "--x", "2", "--y", "5", "--theta-deg", "-45", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["start"] == {"x": 2.0, "y": 5.0, "theta_deg": 315.0, "theta_deg_exact": "315"}
    assert all(isinstance(rep["start"][k], float) for k in ("x", "y", "theta_deg"))
    assert _string_numbers(rep) == []


# -- sympy is not a runtime dependency -------------------------------------------------------------------


def test_the_package_runs_without_sympy():
    for path in (ROOT / "vfexact").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"^\s*(import sympy|from sympy)", text, re.M), path
    code = (
        "import sys; sys.modules['sympy'] = None\n"  # any import of sympy fails
        "import vfexact, vfexact.cli, vfexact.report, vfexact.figures, vfexact.compare, vfexact.mccompare\n"
        "import vfexact.plan, vfexact.raster, vfexact.sets\n"
        "sc = vfexact.load_scenario('examples/corridor.json')\n"
        "r = vfexact.verify(sc, vfexact.VerifySettings(s_boxes=4, heading_boxes=4, line_boxes=8, samples_per_cell=4))\n"
        "assert r.unsafe_cells() == [(0, 0), (0, 1)]\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    deps = text.split("dependencies = [", 1)[1].split("]", 1)[0]
    assert "sympy" not in deps and re.search(r'^derivations = \["sympy', text, re.M)


def test_the_api_page_example_prints_what_its_comments_say():
    """Each ``print(...)  # value`` line of docs/api.md's first Python block prints ``value``."""
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    code, expected = [], []
    for line in block.splitlines():
        if line.startswith("print(") and "  # " in line:
            statement, comment = line.split("  # ", 1)
            code.append(statement.rstrip())
            expected.append(comment.strip())
        else:
            code.append(line)
    assert len(expected) >= 6
    proc = subprocess.run([sys.executable, "-c", "\n".join(code)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == expected
    assert "docs/api.md" in (ROOT / "README.md").read_text(encoding="utf-8")

