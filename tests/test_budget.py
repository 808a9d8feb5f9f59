"""Time and memory budgets: a run that reaches one stops cleanly, and calls nothing safe it has not proved."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from vfexact import load_scenario
from vfexact.budget import Budget, resident_mb
from vfexact.cli import main
from vfexact.errors import InputError
from vfexact.sim import Outcome, simulate
from vfexact.verify import VerifySettings, verify

ROOT = Path(__file__).resolve().parents[1]
SMOOTH = ROOT / "examples" / "smooth-10x10.json"
COARSE = dict(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=16)


def test_budget_is_sticky_and_says_where_it_stopped():
    b = Budget(max_seconds=0.05)
    assert not b.exceeded("first")
    time.sleep(0.06)
    assert b.exceeded("second")
    assert b.exceeded("third")  # stays exceeded, keeps the first stage that found it
    assert b.stop.reason == "time" and b.stop.stage == "second"
    assert "0.05 s" in b.message() and "second" in b.message()


def test_memory_budget_counts_resident_memory():
    assert resident_mb() > 1.0  # a Python process with numpy holds more than a megabyte
    b = Budget(max_memory_mb=1.0)
    assert b.exceeded("stage")
    assert b.stop.reason == "memory" and b.stop.memory_mb > 1.0
    assert not Budget(max_memory_mb=1e9).exceeded("stage")


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), "10", True])
def test_budgets_must_be_positive_numbers(bad):
    with pytest.raises(InputError, match="max_seconds"):
        VerifySettings(max_seconds=bad)
    with pytest.raises(InputError, match="max_memory_mb"):
        VerifySettings(max_memory_mb=bad)


def test_a_run_stopped_in_the_propagation_proves_nothing_safe():
    sc = load_scenario(SMOOTH)
    full = verify(sc, VerifySettings(**COARSE))
    stopped = verify(sc, VerifySettings(**COARSE, max_seconds=1e-6))
    assert full.stopped is None
    assert stopped.stopped is not None and stopped.stopped.stage.startswith("propagation")
    assert stopped.inductive is False
    # every free cell of this map has a free neighbour: without the fixed point none is safe
    assert stopped.safe_cells() == []
    assert set(stopped.unsafe_cells()) <= set(full.unsafe_cells())
    doc = stopped.to_dict()
    assert doc["summary"]["stopped"]["reason"] == "time"
    assert all("stopped" in c["reason"] for c in doc["cells"] if c["status"] == "undecided")
    # every key of a stopped report is documented (docs/report-schema.md)
    from test_report_schema import documented, key_paths

    assert key_paths(doc) <= set(documented()[0])
    # classify on the stopped result: safe only where the trajectory provably arrives or leaves
    free = set(sc.free_cells())
    pts = [(x + 0.37, y + 0.61, th) for x in range(0, 100, 17) for y in range(0, 100, 23) for th in (0.3, 2.0, -1.1)
           if (int(x // 10), int(y // 10)) in free]
    for p, v in zip(pts, stopped.classify(pts)):
        if v == "safe":
            assert simulate(sc, *p, digits=50).outcome is not Outcome.OBSTACLE


def test_cli_stops_at_its_budget_with_a_partial_report(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["verify", str(SMOOTH), "--out", str(out), "--max-seconds", "0.000001", "--no-html", "--quiet",
                 "--samples", "8"])
    err = capsys.readouterr().err
    assert code == 3
    assert "stopped during propagation" in err and "partial" in err
    doc = json.loads((out / "report.json").read_text())
    assert doc["summary"]["stopped"]["stage"].startswith("propagation")
    assert doc["summary"]["safe"] == 0
    assert doc["settings"]["max_seconds"] == 1e-6


def test_cli_refuses_a_budget_that_is_not_a_positive_number(tmp_path, capsys):
    assert main(["verify", str(SMOOTH), "--out", str(tmp_path), "--max-seconds", "0"]) == 2
    assert "positive number" in capsys.readouterr().err
