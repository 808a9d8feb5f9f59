"""The run display (vfexact.progress.RunDisplay) and the commands' --progress option.

Expected lines are derived by hand from the events fed in: a stage starts when the one before
it last reported (the display's start for the first), its ETA is (total - done) / rate with the
rate done / elapsed.
"""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import pytest

import vfexact
from vfexact.progress import RunDisplay, stage_name

ROOT = Path(vfexact.__file__).resolve().parent.parent
STAMP = datetime(2026, 1, 2, 3, 4, 5, tzinfo=timezone.utc)


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_stage_names():
    assert stage_name("propagate (outer)") == ("propagation, outer sets", "cells")
    assert stage_name("propagate (inner)") == ("propagation, inner sets", "cells")
    assert stage_name("classify samples") == ("samples", "samples")
    assert stage_name("prove cells (round 2)") == ("proofs, round 2", "sets")
    assert stage_name("figures") == ("report figures", "figures")
    assert stage_name("something else") == ("something else", "")


def test_plain_lines_name_each_stage_with_counts_and_an_eta():
    clock, out = Clock(), io.StringIO()
    with RunDisplay("verify", "plain", stream=out, interval=10, heartbeat=None, clock=clock,
                    wallclock=lambda: STAMP) as show:
        clock.t = 5
        show("propagate (outer)", 10, 100)   # 5 s for 10 cells: 2 cells/s, 90 left: ETA 45 s
        clock.t = 6
        show("propagate (outer)", 50, 100)   # within the 10 s interval: no line
        clock.t = 20
        show("propagate (outer)", 80, 100)   # 80 in 20 s: 4 cells/s, 20 left: ETA 5 s
        clock.t = 21
        show("propagate (outer)", 100, 100)  # the last state is always shown
        clock.t = 22
        show("classify samples", 0, 1000)    # the stage began at 21 s, when the previous one last reported
        clock.t = 30
        show("classify samples", 400, 1000)  # 8 s after the last line: not due
    lines = out.getvalue().splitlines()
    stamp = "2026-01-02T03:04:05Z"
    assert lines == [
        f"{stamp} verify: propagation, outer sets: 10/100 cells (10%), 5 s elapsed, ETA 45 s",
        f"{stamp} verify: propagation, outer sets: 80/100 cells (80%), 20 s elapsed, ETA 5 s",
        f"{stamp} verify: propagation, outer sets: 100/100 cells (100%), 21 s elapsed, done",
        f"{stamp} verify: samples: 0/1000 samples (0%), 1 s elapsed",
        # closing the display shows the last state that was not shown yet
        f"{stamp} verify: samples: 400/1000 samples (40%), 9 s elapsed, done",
    ]


def test_a_stage_left_unfinished_is_closed_when_the_next_begins():
    clock, out = Clock(), io.StringIO()
    with RunDisplay("raster", "plain", stream=out, heartbeat=None, clock=clock, wallclock=lambda: STAMP) as show:
        clock.t = 1
        show("propagate (outer)", 1, 10)
        clock.t = 2
        show("propagate (outer)", 7, 10)
        clock.t = 3
        update = show.stage("Monte Carlo", "samples")
        update(5, 50)
    lines = [line.split(" ", 1)[1] for line in out.getvalue().splitlines()]
    assert lines == [
        "raster: propagation, outer sets: 1/10 cells (10%), 1 s elapsed, ETA 9 s",
        "raster: propagation, outer sets: 7/10 cells (70%), 3 s elapsed, done",
        "raster: Monte Carlo: 5/50 samples (10%), 1 s elapsed, ETA 9 s",
    ]


def test_short_runs_show_nothing_and_none_shows_nothing():
    clock, out = Clock(), io.StringIO()
    with RunDisplay("verify", "auto", stream=out, clock=clock) as show:  # not a terminal: plain after 2 s
        clock.t = 1.5
        show("propagate (outer)", 5, 10)
    assert out.getvalue() == ""
    with RunDisplay("verify", "none", stream=out, delay=0) as show:
        show("propagate (outer)", 5, 10)
    assert out.getvalue() == ""
    with pytest.raises(ValueError, match="mode"):
        RunDisplay("verify", "loud")


def test_auto_is_plain_off_a_terminal_and_bars_on_one():
    assert RunDisplay("v", "auto", stream=io.StringIO()).mode == "plain"
    assert RunDisplay("v", "auto", stream=FakeTerminal()).mode == "bar"


def test_heartbeat_when_a_stage_reports_nothing():
    out = io.StringIO()
    with RunDisplay("verify", "plain", stream=out, delay=0, heartbeat=0.05) as show:
        show("classify samples", 10, 10)
        time.sleep(0.5)
    text = out.getvalue()
    assert re.search(r"verify: still working after samples \(\d+ s since the last report, \d+ s in all\)", text), text


def test_bar_without_rich_is_one_rewritten_line_per_stage(monkeypatch):
    for mod in ("rich", "rich.console", "rich.progress"):
        monkeypatch.setitem(sys.modules, mod, None)
    clock, term = Clock(), FakeTerminal()
    with RunDisplay("verify", "bar", stream=term, delay=0, clock=clock) as show:
        clock.t = 2
        show("propagate (outer)", 1, 4)   # 1 cell in 2 s, 3 left: ETA 6 s
        clock.t = 3
        show("figures", 1, 5)
    text = term.getvalue()
    assert "\rverify: propagation, outer sets: 1/4 cells (25%), ETA 6 s" in text
    assert "\n\rverify: report figures: 1/5 figures (20%)" in text
    assert text.endswith("\n")


def test_bar_with_rich_names_the_stages():
    pytest.importorskip("rich")
    term = FakeTerminal()
    with RunDisplay("verify", "bar", stream=term, delay=0) as show:
        show("propagate (outer)", 3, 4)
        show("classify samples", 2, 2)
    text = term.getvalue()
    assert "verify: propagation, outer sets" in text and "verify: samples" in text and "ETA" in text


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vfexact", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=300, stdin=subprocess.DEVNULL)


def test_cli_progress_plain_prints_timestamped_lines_on_stderr_only():
    plain = run("montecarlo", "examples/corridor.json", "--samples", "50", "--seed", "3", "--json", "--progress")
    assert plain.returncode == 0, plain.stderr
    lines = plain.stderr.splitlines()
    assert lines and all(re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ montecarlo: Monte Carlo: .*", x) for x in lines)
    assert lines[-1].endswith("done") and "100/100 samples (100%)" in lines[-1]
    quiet = run("montecarlo", "examples/corridor.json", "--samples", "50", "--seed", "3", "--json", "--quiet")
    assert quiet.stderr == "" and json.loads(plain.stdout) == json.loads(quiet.stdout)
    bad = run("montecarlo", "examples/corridor.json", "--samples", "5", "--seed", "3", "--progress=loud")
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
