"""The paper's examples under examples/ (index: examples/README.md).

* Every console block of examples/README.md is run as written, in a
  temporary directory that links ``examples/`` (so ``--out`` directories land
  there), and prints what the block shows.  The ``time:`` line of
  ``vfexact verify`` varies and is not compared, and for ``vfexact verify``
  the shown lines must appear in order (the summary may gain lines).
* The answers of each example are checked against their derivations
  (examples/*/README.md), which are independent of vfexact.  The reference
  simulator at 50 digits and Monte Carlo cross-check them.
* The campus scenario (examples/campus/) is verified in the slow tier only.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vfexact as vf
from vfexact.verify import verify

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
README = (EXAMPLES / "README.md").read_text(encoding="utf-8")
TIME_LINE = re.compile(r"^time:\s+\d+(\.\d+)? s$")

SINGLE = EXAMPLES / "single-cell" / "scenario.json"
MULTI = EXAMPLES / "multi-border" / "scenario.json"
CORRIDOR = EXAMPLES / "corridor.json"


# -- the console blocks of examples/README.md ------------------------------------------------------


def _console_blocks() -> list[tuple[str, str]]:
    out = []
    for block in re.findall(r"```console\n(.*?)```", README, flags=re.S):
        lines = block.splitlines()
        assert lines and lines[0].startswith("$ "), block
        assert not any(line.startswith("$ ") for line in lines[1:]), f"one command per console block: {block}"
        out.append((lines[0][2:], "\n".join(lines[1:]).rstrip()))
    return out


BLOCKS = _console_blocks()


def _argv(command: str) -> list[str]:
    argv = shlex.split(command)
    if argv[0] == "vfexact":
        return [sys.executable, "-m", "vfexact", *argv[1:]]
    assert argv[0] == "python", command
    return [sys.executable, *argv[1:]]


def _out_dir(command: str) -> str | None:
    argv = shlex.split(command)
    return argv[argv.index("--out") + 1] if "--out" in argv else None


def _run(command: str, cwd: Path) -> str:
    proc = subprocess.run(_argv(command), cwd=cwd, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "COLUMNS": "100"})
    assert proc.returncode == 0, f"{command}: exit {proc.returncode}\n{proc.stderr}"
    return proc.stdout.rstrip()


def _normalise(lines: list[str]) -> list[str]:
    return ["time: (varies)" if TIME_LINE.match(line) else line for line in lines]


def _is_subsequence(want: list[str], got: list[str]) -> bool:
    it = iter(got)
    return all(any(w == g for g in it) for w in want)


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    (tmp_path / "examples").symlink_to(EXAMPLES, target_is_directory=True)
    return tmp_path


def test_readme_runs_every_example():
    commands = [c for c, _ in BLOCKS]
    text = " ".join(commands)
    for path in ("examples/corridor.json", "examples/single-cell/scenario.json", "examples/multi-border/scenario.json"):
        assert f"vfexact verify {path} --out " in text, path
    for script in ("examples/single_cell_tube.py", "examples/witnesses.py"):
        assert f"python {script}" in text, script
    for d in ("single-cell", "multi-border"):
        assert (EXAMPLES / d / "scenario.json").is_file() and (EXAMPLES / d / "README.md").is_file()
        assert f"]({d}/" in README or f"`{d}/`" in README
    # campus belongs to its own README: a pointer here, no command
    assert "(campus/README.md)" in README
    assert "campus" not in text
    # every --out directory is relative, so the commands write where they are run
    assert all(not Path(o).is_absolute() for o in map(_out_dir, commands) if o)


@pytest.mark.parametrize("command,expected", BLOCKS, ids=[c for c, _ in BLOCKS])
def test_console_block_prints_what_the_readme_shows(command, expected, workdir):
    # outputs of earlier blocks that this one reads (e.g. DIR/report.json) are made first
    argv = shlex.split(command)
    for earlier, _ in BLOCKS[: [c for c, _ in BLOCKS].index(command)]:
        out = _out_dir(earlier)
        if out and any(a.split("/")[0] == out for a in argv[1:]) and not (workdir / out).exists():
            _run(earlier, workdir)
    got = _normalise(_run(command, workdir).splitlines())
    want = _normalise(expected.splitlines())
    if argv[:2] == ["vfexact", "verify"]:
        assert _is_subsequence(want, got), "\n".join(got)
        assert sum(line.startswith("time:") for line in got) == sum(line.startswith("time:") for line in want)
    else:
        assert got == want


# -- shared results ---------------------------------------------------------------------------------


@functools.cache
def _verified(path: str):
    sc = vf.load_scenario(path)
    return sc, verify(sc)


@functools.cache
def _tube_module():
    spec = importlib.util.spec_from_file_location("single_cell_tube", EXAMPLES / "single_cell_tube.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _check_border_set(t, lo, hi, *, flat=(), s_max=None, samples=2000, seed=0):
    """Compare a BorderTube's 2-D part with the region lo(s) <= theta <= hi(s) (radians).

    ``lo`` and ``hi`` must be monotone in ``s``, so a box lies inside the
    region when its corners do, strictly.  Where a bound takes one of the
    constant headings in ``flat`` (an end of the border's heading range, or an
    exact heading included in the region), boxes may reach it (up to the
    rounding of the box edges).  Returns (inner boxes not strictly inside,
    sampled region points in no outer box).
    """
    se, he = t.s_edges, t.heading_edges
    d = float(se[-1])
    bad = 0
    for a, b in zip(*np.nonzero(t.inner2)):
        s0, s1 = float(se[a]), min(float(se[a + 1]), d)
        lo_max, hi_min = max(lo(s0), lo(s1)), min(hi(s0), hi(s1))
        is_flat = lambda v: any(abs(v - f) < 1e-12 for f in flat)  # noqa: E731
        below = he[b] >= lo_max - 1e-12 if is_flat(lo_max) else he[b] > lo_max
        above = he[b + 1] <= hi_min + 1e-12 if is_flat(hi_min) else he[b + 1] < hi_min
        bad += not (below and above)
    rng = np.random.default_rng(seed)
    missed = 0
    top = d if s_max is None else s_max
    for s in rng.uniform(0, top, samples):
        h = rng.uniform(lo(s), hi(s))
        a = min(int(np.searchsorted(se, s, side="right")) - 1, len(se) - 2)
        b = min(int(np.searchsorted(he, h, side="right")) - 1, len(he) - 2)
        missed += not t.outer2[a, b]
    return bad, missed


# -- single cell (Figs. 6-7) -----------------------------------------------------------------------


def test_single_cell_closed_form_is_consistent():
    m = _tube_module()
    # the two branches of the west curve meet at s1, where the turn completes exactly on x = d
    assert m.theta_max_west(m.S1) == pytest.approx(math.asin(1 / 5), abs=1e-12)
    assert m.theta_max_west(m.S1 - 1e-12) == pytest.approx(math.asin(1 / 5), abs=1e-9)
    # the corner (0, 0) lies on both the west and the south border: the circle centred at (4, -3)
    assert m.theta_max_west(0) == pytest.approx(math.atan2(4, 3), abs=1e-12)
    assert m.theta_max_south(0) == pytest.approx(math.atan2(4, 3), abs=1e-12)
    assert m.theta_max_west(1) == 0
    for s in np.linspace(0, 1, 21):
        assert m.theta_min_west(s) == -m.theta_max_west(1 - s)
        assert m.theta_min_north(s) == 2 * math.pi - m.theta_max_south(s)


@pytest.mark.parametrize("s", [0.05, 0.25, 0.5, 0.75, 0.85, 0.95])
def test_single_cell_curves_against_the_50_digit_simulator(s):
    """Just inside a boundary curve the trajectory reaches the obstacle; just outside it leaves the map."""
    m = _tube_module()
    sc = vf.load_scenario(SINGLE)
    eps = math.radians(0.3)
    cases = [  # (x, y, heading inside the tube, heading outside)
        (0.0, s, m.theta_max_west(s) - eps, m.theta_max_west(s) + eps),
        (0.0, s, m.theta_min_west(s) + eps, m.theta_min_west(s) - eps),
        (s, 0.0, m.theta_max_south(s) - eps, m.theta_max_south(s) + eps),
        (s, 1.0, m.theta_min_north(s) + eps, m.theta_min_north(s) - eps),
    ]
    for x, y, inside, outside in cases:
        assert vf.simulate(sc, x, y, theta=inside, digits=50).outcome is vf.Outcome.OBSTACLE, (x, y, inside)
        assert vf.simulate(sc, x, y, theta=outside, digits=50).outcome is vf.Outcome.EXIT, (x, y, outside)


def test_single_cell_verifier_sets_match_the_closed_form():
    m = _tube_module()
    sc, res = _verified(str(SINGLE))
    assert res.cell_status(0, 0) == "unsafe"
    cmp = m.compare(res, samples=1000)
    for side, c in cmp.items():
        assert c["inner_boxes"] > 0 and c["inner_outside"] == 0, (side, c)
        assert c["region_points_not_in_outer"] == 0, (side, c)
        assert c["undecided"] == 0 and c["disagreements"] == 0, (side, c)
        assert c["unsafe_expected"] > 100 and c["classified"] - c["unsafe_expected"] > 100, (side, c)
        assert c["area_inner"] <= c["area"] <= c["area_outer"], (side, c)
    # an independent check of the area of the west set: 2 * integral of Theta_max
    s = np.linspace(0, 1, 20001)
    f = np.array([m.theta_max_west(v) for v in s])
    trapezoid = float(((f[1:] + f[:-1]) / 2 * np.diff(s)).sum())
    assert cmp["W"]["area"] == pytest.approx(2 * trapezoid, abs=1e-6)
    # the east border lies on the obstacle: unsafe as a configuration
    ys = np.linspace(0.05, 0.95, 7)
    pts = np.array([(1.0, y, h) for y in ys for h in np.radians([100, 150, 180, 210, 260])])
    assert set(res.classify(pts)) == {"unsafe"}


# -- multi-border (Fig. 15) ------------------------------------------------------------------------

MULTI_STATUS = {  # examples/multi-border/README.md
    (0, 2): "safe", (1, 2): "safe", (2, 2): "safe", (3, 2): "safe",
    (0, 1): "unsafe", (1, 1): "unsafe", (2, 1): "unsafe", (3, 1): "unsafe",
    (0, 0): "unsafe", (1, 0): "unsafe", (2, 0): "unsafe",
}
NOT_TOUCHING = [(0, 0), (0, 1), (1, 1)]  # at least two borders from the obstacle


def test_multi_border_verdicts():
    sc, res = _verified(str(MULTI))
    assert {c: res.cell_status(*c) for c in MULTI_STATUS} == MULTI_STATUS


@pytest.mark.parametrize("cell", NOT_TOUCHING)
def test_multi_border_witness_crosses_several_borders(cell):
    sc, res = _verified(str(MULTI))
    w = res.witness(*cell)
    assert w is not None and w.confirmed
    d = float(sc.d)
    i, j = cell
    assert i * d <= w.x <= (i + 1) * d and j * d <= w.y <= (j + 1) * d
    pieces = w.trajectory.pieces
    assert w.trajectory.outcome is vf.Outcome.OBSTACLE
    assert len(pieces) >= 3, [(p.kind, p.cell) for p in pieces]  # two borders or more
    assert tuple(pieces[0].cell) == cell
    again = vf.simulate(sc, w.x, w.y, theta=w.theta, digits=50)
    assert again.outcome is vf.Outcome.OBSTACLE
    assert len({tuple(p.cell) for p in again.pieces}) >= 3


@pytest.mark.parametrize("start,path", [
    ((5, 10.5, "270"), [("R", (0, 1)), ("LS", (0, 0)), ("S", (1, 0)), ("S", (2, 0))]),
    ((15, 10.5, "270"), [("R", (1, 1)), ("LS", (1, 0)), ("S", (2, 0))]),
    ((5, 5, "0"), [("S", (0, 0)), ("S", (1, 0)), ("S", (2, 0))]),
])
def test_multi_border_hand_witnesses_at_50_digits(start, path):
    sc = vf.load_scenario(MULTI)
    x, y, deg = start
    res = vf.simulate(sc, x, y, theta_deg=deg, digits=50)
    assert res.outcome is vf.Outcome.OBSTACLE
    assert [(p.kind, tuple(p.cell)) for p in res.pieces] == path
    assert "obstacle cell (3, 0)" in res.reason


def test_multi_border_set_one_border_away():
    """B on the west border of (1, 1): -90 deg < theta <= 0, s < 3 (1 + cos theta)."""
    sc, res = _verified(str(MULTI))
    t = res.border_set(1, 1, "W")

    def lo(s):
        return -min(math.pi / 2, math.acos(min(1.0, s / 3 - 1))) if s < 6 else 0.0

    bad, missed = _check_border_set(t, lo, lambda s: 0.0, flat=(-math.pi / 2, 0.0), s_max=6.0)
    assert int(t.inner2.sum()) > 100 and bad == 0 and missed == 0
    # nothing with a positive heading (left turns rise)
    assert not t.outer2[:, t.heading_edges[:-1] >= math.radians(6)].any()
    # the tie at exactly 0 deg: unsafe iff s < 6 (s = 0 is the grid vertex (10, 10))
    (h, (outer, inner)), = t.lines.items()
    assert h == 0
    le = t.line_edges
    assert outer[le[:-1] < 6].all() and not inner[le[1:] > 6].any() and inner[(le[:-1] > 0.1) & (le[1:] < 5.9)].all()


def test_multi_border_monte_carlo_agrees():
    sc = vf.load_scenario(MULTI)
    mc = vf.montecarlo(sc, samples_per_cell=400, seed=1)
    assert set(mc.unsafe_cells()) == {c for c, s in MULTI_STATUS.items() if s == "unsafe"}


# -- corridor (Figs. 13-14) ------------------------------------------------------------------------


def test_corridor_verdicts_set_and_witness():
    sc, res = _verified(str(CORRIDOR))
    assert res.unsafe_cells() == [(0, 0), (0, 1)]
    for cell in ((0, 0), (0, 1)):
        w = res.witness(*cell)
        assert w.confirmed and w.trajectory.outcome is vf.Outcome.OBSTACLE
        assert vf.simulate(sc, w.x, w.y, theta=w.theta, digits=50).outcome is vf.Outcome.OBSTACLE
    # the bottom border of the lower cell is the map edge: the whole set, proved
    t = res.border_set(0, 0, "S")
    assert t.outer2.all() and t.inner2.all()


def _corridor_exit(tmp_path: Path) -> Path:
    doc = json.loads(CORRIDOR.read_text(encoding="utf-8"))
    doc["outside"] = "exit"
    path = tmp_path / "corridor-exit.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _fig13_bounds(s: float) -> tuple[float, float]:
    """The paper's set on the bottom border (tests/data/handsolved/corridor-exit.md, step 5), radians."""
    return math.asin((8 + s) / 18), math.pi - math.asin((18 - s) / 18)


def test_corridor_fig13_set_against_the_verifier(tmp_path):
    sc = vf.load_scenario(_corridor_exit(tmp_path))
    res = verify(sc)
    assert res.unsafe_cells() == [(0, 0), (0, 1)]
    t = res.border_set(0, 0, "S")
    bad, missed = _check_border_set(t, lambda s: _fig13_bounds(s)[0], lambda s: _fig13_bounds(s)[1])
    assert int(t.inner2.sum()) > 100 and bad == 0 and missed == 0


@pytest.mark.parametrize("s", [0.5, 2.0, 5.0, 8.0])
def test_corridor_fig13_full_turn_paths(tmp_path, s):
    """From the bottom border into the red cell: C in cell 1 below 56.25 deg (mirror: above 123.75), else CS."""
    sc = vf.load_scenario(_corridor_exit(tmp_path))
    lo, hi = (math.degrees(v) for v in _fig13_bounds(s))
    split = math.degrees(math.acos(5 / 9))
    m = 0.5
    cases = []
    for deg in np.linspace(lo + m, hi - m, 9):
        if abs(deg - split) < m or abs(deg - (180 - split)) < m or abs(deg - 90) < m:
            continue
        if deg < split:
            kinds = ["L", "LS"]
        elif deg < 90:
            kinds = ["LS", "S"]
        elif deg <= 180 - split:
            kinds = ["RS", "S"]
        else:
            kinds = ["R", "RS"]
        cases.append((deg, kinds))
    assert cases
    for deg, kinds in cases:
        r = vf.simulate(sc, s, 0.0, theta=math.radians(deg), digits=50)
        assert r.outcome is vf.Outcome.OBSTACLE, (s, deg)
        assert "obstacle cell (0, 2)" in r.reason
        assert [p.kind for p in r.pieces] == kinds and [tuple(p.cell) for p in r.pieces] == [(0, 0), (0, 1)], (s, deg)
    # just outside the set the aircraft leaves the corridor instead
    for deg in (lo - m, hi + m):
        assert vf.simulate(sc, s, 0.0, theta=math.radians(deg), digits=50).outcome is vf.Outcome.EXIT, (s, deg)


# -- campus (Fig. 19): owned by examples/campus/README.md -------------------------------------------


@pytest.mark.slow
def test_campus_scenario_verifies(tmp_path):
    path = EXAMPLES / "campus" / "scenario.json"
    if not path.exists():
        pytest.skip("examples/campus/scenario.json does not exist")
    out = _run(f"vfexact verify {path} --out {tmp_path / 'campus-out'} --quiet", ROOT)
    assert "unsafe:" in out
    doc = json.loads((tmp_path / "campus-out" / "report.json").read_text())
    summary = doc["summary"]
    assert summary["safe"] + summary["unsafe"] + summary["undecided"] == summary["free_cells"] == 820
    assert summary["inductive_check"] is True
    unsafe = [c for c in doc["cells"] if c["status"] == "unsafe"]
    assert unsafe and all(c["witness"]["confirmed_by_simulation"] for c in unsafe)
    html = (tmp_path / "campus-out" / "report.html").read_text(encoding="utf-8")
    assert '<table id="unsafe-cells"' in html and 'id="safety-map"' in html
