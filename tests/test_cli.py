"""The ``vfexact`` command line, end to end in a subprocess (``python -m vfexact ...``).

Expected outcomes come from small scenarios solved by hand; the derivation
is written next to each.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

import vfexact
from vfexact import cli
from vfexact.progress import progress_bar
from vfexact.scenario import Scenario

REPO = Path(vfexact.__file__).resolve().parent.parent  # the vfexact under test; subprocesses use it too
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m vfexact ARGS`` with the vfexact this test imported."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return subprocess.run(
        [sys.executable, "-m", "vfexact", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def scenario_file(tmp_path: Path, rows, name: str = "s.json", **keys) -> Path:
    doc = {"vfexact": 1, "cell_size": 10, "turn_radius": 18, **keys, "rows": rows}
    path = tmp_path / name
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def assert_bad_input(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    assert proc.stderr.strip(), "an error message is expected on stderr"
    for needle in needles:
        assert needle in proc.stderr


# 3 x 3 cells of d = 10 m, the north row (j = 2) obstacles, every free cell commanding 90 deg.
NORTH_WALL = [["#", "#", "#"], [90, 90, 90], [90, 90, 90]]


# ---------------------------------------------------------------------------
# help
# ---------------------------------------------------------------------------


def test_top_level_help():
    proc = run("--help")
    assert proc.returncode == 0
    assert proc.stdout.startswith("usage: vfexact")
    assert "simulate" in proc.stdout and "montecarlo" in proc.stdout
    assert proc.stderr == ""


@pytest.mark.parametrize(
    "command, options",
    [
        ("simulate", ["SCENARIO", "--x", "--y", "--theta-deg", "--digits", "--max-steps", "--json"]),
        ("montecarlo", ["SCENARIO", "--samples", "--seed", "--max-steps", "--json", "--quiet"]),
    ],
)
def test_subcommand_help(command, options):
    proc = run(command, "--help")
    assert proc.returncode == 0
    assert proc.stdout.startswith(f"usage: vfexact {command}")
    for option in options:
        assert option in proc.stdout
    assert proc.stderr == ""


def test_version():
    proc = run("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"vfexact {vfexact.__version__}"


def test_console_script():
    # the `vfexact` script that `pip install` puts next to the interpreter
    script = Path(sys.executable).with_name("vfexact")
    if not script.exists():
        pytest.skip("vfexact is not installed next to this interpreter")
    proc = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"vfexact {vfexact.__version__}"


def test_no_subcommand_is_bad_input():
    proc = run()
    assert proc.returncode == 2
    assert "usage: vfexact" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_unknown_subcommand_is_bad_input():
    proc = run("verify-everything")
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr


# ---------------------------------------------------------------------------
# simulate: hand-solved runs
# ---------------------------------------------------------------------------


def test_simulate_straight_into_the_north_wall(tmp_path):
    # Start at the centre (15, 15) of cell (1, 1) heading exactly 90 = its command:
    # error 0, fly straight north (S) to the cell's north side y = 20, where cell
    # (1, 2) is an obstacle.
    path = scenario_file(tmp_path, NORTH_WALL)
    proc = run("simulate", str(path), "--x", "15", "--y", "15", "--theta-deg", "90", "--json")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "obstacle"
    assert rep["unsafe"] is True
    assert "(1, 2)" in rep["reason"]
    assert [p["type"] for p in rep["pieces"]] == ["S"]
    (piece,) = rep["pieces"]
    assert piece["cell"] == [1, 1]
    assert (piece["start"]["x"], piece["start"]["y"], piece["start"]["theta_deg_exact"]) == (15, 15, "90")
    assert (piece["end"]["x"], piece["end"]["y"], piece["end"]["theta_deg_exact"]) == (15, 20, "90")


def test_simulate_table_output(tmp_path):
    # From (15, 5) in cell (1, 0) heading 90: S to (15, 10), S through cell (1, 1) to (15, 20), obstacle.
    path = scenario_file(tmp_path, NORTH_WALL)
    proc = run("simulate", str(path), "--x", "15", "--y", "5", "--theta-deg", "90")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert any(line.startswith("outcome:") and "obstacle" in line for line in lines)
    assert any(line.startswith("reason:") and "(1, 2)" in line for line in lines)
    rows = [line.split() for line in lines if line[:1].isdigit()]
    assert rows == [
        ["1", "S", "(1,", "0)", "15", "5", "90", "15", "10", "90"],
        ["2", "S", "(1,", "1)", "15", "10", "90", "15", "20", "90"],
    ]


def test_simulate_left_turns_across_two_cells(tmp_path):
    # 2 x 2 map, north row obstacles, commands 90; start (5, 5) heading 0 (east).
    # Error +90: turn left on the circle of radius 18 centred at (5, 23):
    # x = 5 + 18 sin(a), y = 23 - 18 cos(a), heading a.
    # It reaches x = 10 when sin a = 5/18 (y = 23 - sqrt(299) = 5.708 < 10): piece L in (0, 0).
    # In (1, 0) the error is still positive, so the same circle continues; y = 10
    # when cos a = 13/18, at x = 5 + sqrt(155) = 17.45 < 20 (x = 20 would need
    # sin a = 15/18, a later angle), before the turn completes at a = 90:
    # piece L in (1, 0), then the obstacle cell (1, 1).
    path = scenario_file(tmp_path, [["#", "#"], [90, 90]])
    proc = run("simulate", str(path), "--x", "5", "--y", "5", "--theta-deg", "0", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "obstacle"
    assert "(1, 1)" in rep["reason"]
    first, second = rep["pieces"]
    assert (first["type"], first["cell"], second["type"], second["cell"]) == ("L", [0, 0], "L", [1, 0])
    assert first["center"] == pytest.approx([5, 23])
    assert first["end"]["x"] == pytest.approx(10, abs=1e-9)
    assert first["end"]["y"] == pytest.approx(23 - math.sqrt(299), abs=1e-9)
    assert first["end"]["theta_deg"] == pytest.approx(math.degrees(math.asin(5 / 18)), abs=1e-9)
    assert first["end"]["theta_deg_exact"] is None
    assert second["end"]["x"] == pytest.approx(5 + math.sqrt(155), abs=1e-9)
    assert second["end"]["y"] == pytest.approx(10, abs=1e-9)
    assert second["end"]["theta_deg"] == pytest.approx(math.degrees(math.acos(13 / 18)), abs=1e-9)


def test_simulate_with_high_precision(tmp_path):
    # the same run as above with 30 digits: same pieces, same exit points
    path = scenario_file(tmp_path, [["#", "#"], [90, 90]])
    proc = run("simulate", str(path), "--x", "5", "--y", "5", "--theta-deg", "0", "--digits", "30", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["precision"] == "mpmath-30"
    assert [p["type"] for p in rep["pieces"]] == ["L", "L"]
    assert rep["pieces"][1]["end"]["x"] == pytest.approx(5 + math.sqrt(155), abs=1e-12)


def test_simulate_into_a_goal(tmp_path):
    # 1 x 2: goal north of a free cell commanding 90; straight north from (5, 5) enters the goal.
    path = scenario_file(tmp_path, [["G"], [90]])
    proc = run("simulate", str(path), "--x", "5", "--y", "5", "--theta-deg", "90", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert (rep["outcome"], rep["unsafe"]) == ("goal", False)
    assert [p["type"] for p in rep["pieces"]] == ["S"]


@pytest.mark.parametrize("outside, outcome", [("exit", "exit"), ("obstacle", "obstacle")])
def test_simulate_off_the_map_edge(tmp_path, outside, outcome):
    # one free cell commanding 90; straight north from (5, 5) to the map edge y = 10
    path = scenario_file(tmp_path, [[90]], outside=outside)
    proc = run("simulate", str(path), "--x", "5", "--y", "5", "--theta-deg", "90", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["outcome"] == outcome


def test_simulate_exact_decimal_heading_makes_a_tie(tmp_path):
    # Corridor 1 x 3, commands 90.  Heading exactly 270 (given as -90) is an error of
    # exactly 180 degrees: a tie, and tie = "both" explores both turns.  Either circle
    # (radius 18, centre 13 m from the start, beyond a side of the 10 m wide corridor)
    # reaches a side of the map, which is the geofence.
    path = scenario_file(tmp_path, [["#"], [90], [90]])
    proc = run("simulate", str(path), "--x", "5", "--y", "15", "--theta-deg", "-90", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "obstacle"
    assert "tie" in rep["events"]
    assert rep["pieces"][0]["start"]["theta_deg_exact"] == "270"


def test_simulate_budget(tmp_path):
    # the run of test_simulate_table_output needs 2 cell passages; a budget of 1 leaves it undecided
    path = scenario_file(tmp_path, NORTH_WALL)
    proc = run("simulate", str(path), "--x", "15", "--y", "5", "--theta-deg", "90", "--max-steps", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["outcome"] == "budget"


def test_simulate_corridor_example():
    # examples/corridor.json: start (5, 5) heading 90 flies straight through both free cells into the obstacle
    proc = run("simulate", str(EXAMPLES / "corridor.json"), "--x", "5", "--y", "5", "--theta-deg", "90", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "obstacle"
    assert [(p["type"], p["cell"]) for p in rep["pieces"]] == [("S", [0, 0]), ("S", [0, 1])]
    assert rep["pieces"][-1]["end"]["y"] == 20


# ---------------------------------------------------------------------------
# simulate: bad input
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("theta", ["abc", "nan", "NaN", "inf", "-Infinity", "", "1/3", "90deg", "1e100000000"])
def test_simulate_bad_theta_deg(tmp_path, theta):
    path = scenario_file(tmp_path, NORTH_WALL)
    proc = run("simulate", str(path), "--x", "15", "--y", "15", f"--theta-deg={theta}")
    assert_bad_input(proc, "--theta-deg")


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--x", "abc", "--y", "5", "--theta-deg", "90"], "--x"),
        (["--x", "5", "--y", "nan", "--theta-deg", "90"], "--y"),
        (["--x", "55", "--y", "5", "--theta-deg", "90"], "outside the map"),
        (["--x", "5", "--y", "-1", "--theta-deg", "90"], "outside the map"),
        (["--x", "5", "--y", "1e999", "--theta-deg", "90"], "finite"),
        (["--x", "5", "--y", "5", "--theta-deg", "90", "--digits", "5"], "--digits"),
        (["--x", "5", "--y", "5", "--theta-deg", "90", "--digits", "many"], "--digits"),
        (["--x", "5", "--y", "5", "--theta-deg", "90", "--max-steps", "0"], "--max-steps"),
        (["--x", "5", "--y", "5"], "--theta-deg"),
    ],
)
def test_simulate_bad_arguments(tmp_path, args, needle):
    path = scenario_file(tmp_path, NORTH_WALL)
    assert_bad_input(run("simulate", str(path), *args), needle)


def test_simulate_start_inside_an_obstacle_is_reported_not_refused(tmp_path):
    # (15, 25) is in obstacle cell (1, 2): the start point already touches the obstacle
    path = scenario_file(tmp_path, NORTH_WALL)
    proc = run("simulate", str(path), "--x", "15", "--y", "25", "--theta-deg", "90", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["outcome"] == "obstacle"
    assert rep["pieces"] == []


BAD_SCENARIOS = [
    ('{"vfexact": 1, "cell_size": 0, "turn_radius": 18, "rows": [[90]]}', "cell_size"),
    ('{"vfexact": 1, "cell_size": 10, "turn_radius": 18, "rows": [[90, 90], [90]]}', "rows[1]"),
    ('{"vfexact": 1, "cell_size": 10, "turn_radius": 18, "rows": [[90, "g"]]}', "rows[0][1]"),
    ('{"vfexact": 2, "cell_size": 10, "turn_radius": 18, "rows": [[90]]}', "vfexact"),
    ('{"vfexact": 1, "cell_size": 10, "turn_radius": 18, "rows": [[90]], "extra": 1}', "extra"),
    ("{not json", "not valid JSON"),
]


@pytest.mark.parametrize("command", ["simulate", "montecarlo"])
@pytest.mark.parametrize("text, where", BAD_SCENARIOS)
def test_bad_scenario_is_exit_2_with_one_message(tmp_path, command, text, where):
    path = tmp_path / "bad.json"
    path.write_text(text, encoding="utf-8")
    args = ["--x", "5", "--y", "5", "--theta-deg", "90"] if command == "simulate" else ["--samples", "5", "--seed", "1"]
    proc = run(command, str(path), *args)
    assert_bad_input(proc, str(path), where)
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["simulate", "montecarlo"])
def test_unreadable_scenario_is_exit_2(tmp_path, command):
    args = ["--x", "5", "--y", "5", "--theta-deg", "90"] if command == "simulate" else ["--samples", "5", "--seed", "1"]
    missing = tmp_path / "missing.json"
    assert_bad_input(run(command, str(missing), *args), str(missing), "cannot read")
    folder = tmp_path / "folder.json"
    folder.mkdir()
    assert_bad_input(run(command, str(folder), *args), str(folder))
    latin1 = tmp_path / "latin1.json"
    latin1.write_bytes('{"vfexact": 1, "name": "caf\u00e9"}'.encode("latin-1"))
    assert_bad_input(run(command, str(latin1), *args), str(latin1), "UTF-8")


# ---------------------------------------------------------------------------
# montecarlo
# ---------------------------------------------------------------------------
#
# examples/corridor.json: one column, obstacle on top, two free cells commanding 90,
# outside = "obstacle", no goal.  Every trajectory reaches the obstacle: a trajectory
# either touches a side of the map (the geofence) while turning, or completes its turn
# to exactly 90 and then flies straight north into the obstacle cell; there is no goal
# and no exit, and it cannot circulate (after the turn it only flies north).  So every
# sample is unsafe and both free cells are X.


def test_montecarlo_corridor_json():
    proc = run("montecarlo", str(EXAMPLES / "corridor.json"), "--samples", "50", "--seed", "3", "--json")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # no progress display when stderr is not a terminal
    rep = json.loads(proc.stdout)
    assert rep["samples_per_cell"] == 50
    assert rep["seed"] == 3
    assert sorted(map(tuple, rep["unsafe_cells"])) == [(0, 0), (0, 1)]
    assert {tuple(c["cell"]): c["unsafe_samples"] for c in rep["cells"]} == {(0, 0): 50, (0, 1): 50}


def test_montecarlo_corridor_summary():
    proc = run("montecarlo", str(EXAMPLES / "corridor.json"), "--samples", "20", "--seed", "1")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    lines = proc.stdout.splitlines()
    assert "2 #" in lines and "1 X" in lines and "0 X" in lines
    assert lines.index("2 #") + 1 == lines.index("1 X") == lines.index("0 X") - 1  # north to south
    assert any(line.startswith("unsafe:") and "2 of 2 free cells" in line for line in lines)
    assert any(line.startswith("samples:") and "20 per free cell" in line for line in lines)


def test_montecarlo_safe_map(tmp_path):
    # No obstacle cell and outside = "exit": nothing can reach the obstacle, so no sample
    # is unsafe.  A sample of cell (0, 0) either enters the goal to the north or leaves the map.
    path = scenario_file(tmp_path, [["G"], [90]], outside="exit")
    proc = run("montecarlo", str(path), "--samples", "30", "--seed", "7")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "1 G" in lines and "0 ." in lines
    assert any(line.startswith("unsafe:") and "0 of 1 free cells" in line for line in lines)


def test_montecarlo_same_seed_same_report():
    a = run("montecarlo", str(EXAMPLES / "corridor.json"), "--samples", "10", "--seed", "5", "--json")
    b = run("montecarlo", str(EXAMPLES / "corridor.json"), "--samples", "10", "--seed", "5", "--json")
    assert a.returncode == b.returncode == 0
    ra, rb = json.loads(a.stdout), json.loads(b.stdout)
    assert ra["cells"] == rb["cells"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--samples", "0", "--seed", "1"], "--samples"),
        (["--samples", "-3", "--seed", "1"], "--samples"),
        (["--samples", "ten", "--seed", "1"], "--samples"),
        (["--samples", "5", "--seed", "-1"], "--seed"),
        (["--samples", "5", "--seed", "1.5"], "--seed"),
        (["--samples", "5", "--seed", "1", "--max-steps", "0"], "--max-steps"),
        (["--seed", "1"], "--samples"),
        (["--samples", "5"], "--seed"),
    ],
)
def test_montecarlo_bad_arguments(args, needle):
    assert_bad_input(run("montecarlo", str(EXAMPLES / "corridor.json"), *args), needle)


# ---------------------------------------------------------------------------
# examples
# ---------------------------------------------------------------------------


def test_corridor_example_is_the_papers_corridor():
    sc = vfexact.load_scenario(EXAMPLES / "corridor.json")
    assert (sc.nx, sc.ny, sc.d, sc.r, sc.name) == (1, 3, 10, 18, "corridor")
    assert sc.kind(0, 2) is vfexact.CellKind.OBSTACLE
    assert sc.heading(0, 1) == sc.heading(0, 0) == 90


def test_smooth_example_matches_its_generator():
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "make_smooth.py"), "--check"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    sc = vfexact.load_scenario(EXAMPLES / "smooth-20x20.json")
    assert (sc.nx, sc.ny, sc.name) == (20, 20, "smooth-20x20")
    for i, j in sc.free_cells():
        assert (sc.heading(i, j) * 10).denominator == 1  # at most one decimal place


# ---------------------------------------------------------------------------
# in-process: main(), the map, progress
# ---------------------------------------------------------------------------


def test_main_returns_exit_codes(capsys, tmp_path):
    path = scenario_file(tmp_path, NORTH_WALL)
    assert cli.main(["simulate", str(path), "--x", "15", "--y", "15", "--theta-deg", "90"]) == 0
    assert "obstacle" in capsys.readouterr().out
    assert cli.main(["--help"]) == 0
    capsys.readouterr()
    assert cli.main([]) == 2
    assert cli.main(["simulate", str(tmp_path / "nope.json"), "--x", "1", "--y", "1", "--theta-deg", "0"]) == 2
    err = capsys.readouterr().err
    assert "nope.json" in err and "Traceback" not in err


def test_render_map_symbols():
    # 3 x 2 map: north row ["#", 0, "G"], south row [0, 0, 0]
    sc = Scenario.from_rows([["#", 0, "G"], [0, 0, 0]], cell_size=10, turn_radius=18)
    status = {(1, 1): "unsafe", (0, 0): "undecided", (1, 0): "no unsafe sample", (2, 0): "unsafe"}
    assert cli.render_map(sc, lambda i, j: status[(i, j)]) == ["1 #XG", "0 ?.X"]


def test_render_map_labels_align_from_row_10():
    sc = Scenario.from_rows([[0]] * 11, cell_size=10, turn_radius=18)
    lines = cli.render_map(sc, lambda i, j: "no unsafe sample")
    assert lines[0] == "10 ." and lines[-1] == " 0 ."


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_silent_when_not_a_terminal():
    stream = io.StringIO()
    with progress_bar("work", stream=stream, delay=0) as update:
        update(1, 2)
        update(2, 2)
    assert stream.getvalue() == ""


def test_progress_silent_when_quiet():
    stream = FakeTerminal()
    with progress_bar("work", enabled=False, stream=stream, delay=0) as update:
        update(1, 2)
    assert stream.getvalue() == ""


def test_progress_silent_for_short_runs():
    stream = FakeTerminal()
    with progress_bar("work", stream=stream, delay=3600) as update:
        update(1, 2)
    assert stream.getvalue() == ""


def test_progress_plain_line():
    stream = FakeTerminal()
    with progress_bar("work", stream=stream, delay=0, use_rich=False) as update:
        update(1, 4)
        update(4, 4)
    assert stream.getvalue() == "\rwork:  25.0% (1/4)\rwork: 100.0% (4/4)\n"


def test_progress_falls_back_without_rich(monkeypatch):
    monkeypatch.setitem(sys.modules, "rich", None)  # makes `import rich...` fail
    monkeypatch.setitem(sys.modules, "rich.console", None)
    monkeypatch.setitem(sys.modules, "rich.progress", None)
    stream = FakeTerminal()
    with progress_bar("work", stream=stream, delay=0) as update:
        update(1, 2)
    assert stream.getvalue() == "\rwork:  50.0% (1/2)\n"


def test_progress_with_rich():
    pytest.importorskip("rich")
    stream = FakeTerminal()
    with progress_bar("work", stream=stream, delay=0) as update:
        update(1, 2)
        update(2, 2)
    out = stream.getvalue()
    assert "work" in out and "2/2" in out
