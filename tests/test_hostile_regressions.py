"""The four cases of issue 17 ("hostile input"), with their scenarios inline.

1. A tie at the start under ``tie = "both"`` (heading 0.0 in a cell commanding
   180 degrees) must not be proved safe when one of the two turns reaches the
   obstacle.
2. A start whose both tie continuations leave the map under ``outside =
   "exit"`` must not be proved unsafe.
3. Headings with 24 or more decimal places are valid: ``vfexact verify`` runs
   through (exit 0, no traceback), Monte Carlo overlay included.
4. A near-tie map (commands 210 +- 1e-10 degrees opposite 30) finishes within
   a time and memory budget, or stops cleanly with a partial report.

Each expected answer is derived by hand below and also confirmed with the
reference simulator, which is independent of the verifier.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import vfexact
from vfexact import Outcome, simulate
from vfexact.cli import main
from vfexact.scenario import loads_scenario
from vfexact.verify import VerifySettings, verify

REPO = Path(vfexact.__file__).resolve().parent.parent
FAST = VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=16)

# 1 x 2 map, d = 10, r = 4: the north cell is an obstacle, the south cell (0, 0) commands 180.
# From (x0, 5), x0 = 5 or 2, with heading 0 the error is exactly 180 degrees: a tie.  The left
# turn runs on (x0 + 4 sin t, 9 - 4 cos t) and reaches y = 10, the obstacle's border, at
# cos t = -1/4 (t = 104.5 degrees, x = x0 + 3.87), before it could leave the map (x >= x0 for
# t <= 180 degrees); under tie = "both" the start is unsafe.
MIN_TIE_BOTH = ('{"vfexact":1,"name":"min_tie_both","cell_size":10,"turn_radius":4,"tie":"both",'
                '"outside":"exit","rows":[["#"],[180]]}')
MIN_TIE_STARTS = [(5.0, 5.0, 0.0), (2.0, 5.0, 0.0)]

# 3 x 3 map, d = 0.001, r = 0.0004.  Cell (2, 0) commands 180; the start has heading 0 (a tie),
# 0.0000146 from the map's east edge and 0.00016 above its south edge.  The left turn (centre
# 0.0004 above the start) and the right turn (centre 0.0004 below) both reach x = 0.003 before
# their heading passes 90 degrees, so both leave the map across E: under "exit", safe.
TINY_EXIT = ('{"vfexact":1,"name":"tiny_exit","cell_size":0.001,"turn_radius":0.0004,"tie":"both",'
             '"outside":"exit","rows":[["#",0,270],[90,"#",270],[90,180,180]]}')
TINY_EXIT_START = (0.0029854876454862137, 0.0001576773314157025, 0.0)

# 2 x 2 map with headings of 24 and 30 decimal places (valid by the scenario format).
MANY_DECIMALS = ('{"vfexact":1,"name":"many_decimals","cell_size":10,"turn_radius":4,"tie":"both",'
                 '"outside":"exit","rows":[["#",90.123456789012345678901234],'
                 '[45.000000000000000000000001,270.123456789012345678901234567890]]}')

# 3 x 4 map, north row obstacles; the middle column commands 210 + 1e-10, 210, 210 - 1e-10 against
# 30 on both sides: every completed turn meets a tie or a near-tie in the next cell.
NEARTIE_LEFT = ('{"vfexact":1,"name":"neartie_left","cell_size":10,"turn_radius":4,"tie":"left",'
                '"outside":"exit","rows":[["#","#","#"],[30,210.0000000001,30],[30,210,30],'
                '[30,209.9999999999,30]]}')
NEARTIE_SECONDS = 60.0
NEARTIE_MB = 500.0


def test_min_tie_both_reference():
    """The simulator (independent of the verifier) finds the left turn into the obstacle."""
    sc = loads_scenario(MIN_TIE_BOTH)
    for x, y, th in MIN_TIE_STARTS:
        r = simulate(sc, x, y, th, digits=50)
        assert r.outcome is Outcome.OBSTACLE, (x, y, r.reason)


def test_min_tie_both_not_safe():
    sc = loads_scenario(MIN_TIE_BOTH)
    verdicts = verify(sc, FAST, workers=1).classify(np.array(MIN_TIE_STARTS), workers=1)
    assert "safe" not in list(verdicts), dict(zip(map(str, MIN_TIE_STARTS), verdicts))


def test_min_tie_both_unsafe():
    """Stronger: the tie is an OR of both turns, and the left one is proved to reach the obstacle."""
    sc = loads_scenario(MIN_TIE_BOTH)
    verdicts = verify(sc, FAST, workers=1).classify(np.array(MIN_TIE_STARTS), workers=1)
    assert list(verdicts) == ["unsafe", "unsafe"], dict(zip(map(str, MIN_TIE_STARTS), verdicts))


def test_tiny_exit_reference():
    sc = loads_scenario(TINY_EXIT)
    r = simulate(sc, *TINY_EXIT_START, digits=50)
    assert r.outcome is Outcome.EXIT and r.outcomes == {Outcome.EXIT}, r.reason


def test_tiny_exit_not_unsafe():
    sc = loads_scenario(TINY_EXIT)
    verdict = verify(sc, FAST, workers=1).classify(np.array([TINY_EXIT_START]), workers=1)[0]
    assert verdict != "unsafe"


def test_many_decimals_cli(tmp_path, capsys):
    """``vfexact verify`` with the Monte Carlo overlay on headings of 24 and 30 decimal places."""
    path = tmp_path / "many_decimals.json"
    path.write_text(MANY_DECIMALS, encoding="utf-8")
    loads_scenario(MANY_DECIMALS)  # valid by the format
    out = tmp_path / "out"
    code = main(["verify", str(path), "--out", str(out), "--tol", "0.25", "--samples", "8",
                 "--mc-samples", "10", "--quiet", "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err
    doc = json.loads((out / "report.json").read_text())
    assert {c["status"] for c in doc["cells"]} <= {"safe", "unsafe", "undecided"}
    assert (out / "report.html").exists()


def _run_limited(cmd: list[str], seconds: float) -> tuple[int | None, str, float, float]:
    """Run ``python -m MODULE ARGS`` (``cmd`` without the interpreter and ``-m``) through ``hostile.peak``;
    kill it after ``seconds``.  (exit code or None if killed, stderr, wall seconds, the process's own peak MB)."""
    cmd = [sys.executable, "-m", "hostile.peak", *cmd]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "tests")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL, env=env)
        killed = threading.Event()

        def kill():
            killed.set()
            p.kill()

        timer = threading.Timer(seconds, kill)
        timer.start()
        try:
            _, status, _ = os.wait4(p.pid, 0)
        finally:
            timer.cancel()
        p.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        err.seek(0)
        stderr = err.read().decode("utf-8", "replace")
    from hostile.peak import parse

    return (None if killed.is_set() else p.returncode), stderr, wall, parse(stderr) or 0.0


def test_neartie_left_bounded(tmp_path):
    """``vfexact verify`` with budgets of 30 s and 450 MB ends within 60 s and 500 MB (it took 124 s and
    1 GB without them): either it completes, or it stops at its budget with a message and a partial
    report.  Cells the report calls safe are checked with the reference simulator from a grid of starts."""
    path = tmp_path / "neartie_left.json"
    path.write_text(NEARTIE_LEFT, encoding="utf-8")
    out = tmp_path / "out"
    code, stderr, wall, mb = _run_limited(
        ["vfexact", "verify", str(path), "--out", str(out), "--no-html", "--quiet",
         "--workers", "1", "--max-seconds", "30", "--max-memory", "450"], NEARTIE_SECONDS)
    assert code is not None, f"still running after {NEARTIE_SECONDS:.0f} s (killed)"
    assert "Traceback" not in stderr, stderr
    assert mb <= NEARTIE_MB, f"peak memory {mb:.0f} MB"
    assert code in (0, 3), stderr
    assert code == 0 or "stopped during" in stderr, "a run stopped by its budget says so"
    doc = json.loads((out / "report.json").read_text())
    sc = loads_scenario(NEARTIE_LEFT)
    d = float(sc.d)
    rng = np.random.default_rng(17)
    for cell in doc["cells"]:
        if cell["status"] != "safe":
            continue
        i, j = cell["cell"]
        for x, y, th in rng.random((40, 3)):
            r = simulate(sc, (i + x) * d, (j + y) * d, (th * 2 - 1) * np.pi, max_steps=5000)
            assert r.outcome is not Outcome.OBSTACLE, (cell["cell"], r.reason)
