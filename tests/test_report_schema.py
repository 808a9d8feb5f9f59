"""``docs/report-schema.md`` documents every field of ``report.json`` and nothing else.

Two real reports are built (the corridor, and a coarse run of the 10 x 10 smooth field that has
witnesses, undecided cells, a cell proved safe by the box proof and exact-heading lines) and
written with ``VerifyResult.to_json``. Every key path in them (``a.b``, ``[]`` for the entries of
an array) must be a row of the document's tables, and every row must occur in a report unless the
document marks it optional.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from vfexact import load_scenario
from vfexact.verify import SCHEMA, VerifySettings, verify

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "report-schema.md"

RUNS = {
    "corridor": ("examples/corridor.json", lambda: VerifySettings.from_tolerance(1 / 8, samples_per_cell=16)),
    "smooth": ("examples/smooth-10x10.json",
               lambda: VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=32)),
    # the corridor placed on the Earth: a scenario with a frame
    "framed": ("tests/data/corridor-framed.json", lambda: VerifySettings.from_tolerance(1 / 8, samples_per_cell=16)),
}


@pytest.fixture(scope="module")
def results():
    return {name: verify(load_scenario(ROOT / path), make()) for name, (path, make) in RUNS.items()}


@pytest.fixture(scope="module")
def reports(results, tmp_path_factory):
    out = {}
    tmp = tmp_path_factory.mktemp("report-schema")
    for name, res in results.items():
        target = tmp / f"{name}.json"
        res.to_json(target, ROOT / RUNS[name][0])
        out[name] = (target.read_text(encoding="utf-8"), json.loads(target.read_text(encoding="utf-8")))
    return out


def key_paths(value, prefix: str = "") -> set[str]:
    """Every key path in ``value``: object keys joined by ``.``, ``[]`` for each entry of an array."""
    found: set[str] = set()
    if isinstance(value, dict):
        for key, sub in value.items():
            path = f"{prefix}.{key}" if prefix else key
            found.add(path)
            found |= key_paths(sub, path)
    elif isinstance(value, list):
        for item in value:
            found |= key_paths(item, prefix + "[]")
    return found


def documented() -> tuple[dict[str, list[str]], str]:
    """The document's table rows by field path (first column, in backticks), and its text."""
    text = DOC.read_text(encoding="utf-8")
    rows: dict[str, list[str]] = {}
    for line in text.splitlines():
        if not line.startswith("|"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        m = re.fullmatch(r"`([^`]+)`", cells[0])
        if m:
            assert m.group(1) not in rows, f"{m.group(1)} has two rows in {DOC.name}"
            rows[m.group(1)] = cells
    return rows, text


def is_optional(cells: list[str]) -> bool:
    return len(cells) > 1 and "optional" in cells[1].lower()


def test_schema_string(reports):
    _, text = documented()
    assert SCHEMA == "vfexact.verify/2"
    for _, doc in reports.values():
        assert doc["schema"] == "vfexact.verify/2"
    assert "vfexact.verify/2" in text


def test_reports_cover_the_cases_the_document_describes(reports):
    _, smooth = reports["smooth"]
    statuses = {c["status"] for c in smooth["cells"]}
    assert {"unsafe", "undecided", "safe"} <= statuses
    assert smooth["statistics"]["box_proof_proved"] >= 1
    assert any(c["witness"] and c["witness"]["trajectory"] for c in smooth["cells"])
    assert any(b["lines"] for b in smooth["borders"])


def test_every_key_in_a_report_is_documented(reports):
    rows, _ = documented()
    seen = set().union(*(key_paths(doc) for _, doc in reports.values()))
    missing = sorted(seen - set(rows))
    assert not missing, f"keys written but not documented in {DOC.name}: {missing}"


def test_every_documented_field_occurs_or_is_optional(reports):
    rows, _ = documented()
    seen = set().union(*(key_paths(doc) for _, doc in reports.values()))
    absent = sorted(p for p, cells in rows.items() if p not in seen and not is_optional(cells))
    assert not absent, f"documented in {DOC.name} but in no generated report, and not marked optional: {absent}"


def test_optional_fields_only_with_a_scenario_path(results, reports, tmp_path):
    rows, _ = documented()
    optional = {p for p, cells in rows.items() if is_optional(cells)}
    # the keys of a run stopped at its budget (tests/test_budget.py) are the other optional ones
    stopped = {f"summary.stopped.{k}" for k in ("reason", "stage", "seconds", "memory_mb")}
    assert stopped <= optional
    optional -= stopped
    assert optional == {"scenario.file", "scenario.file_sha256"}
    res = results["corridor"]
    target = tmp_path / "no-path.json"
    res.to_json(target)
    bare = key_paths(json.loads(target.read_text(encoding="utf-8")))
    assert not (optional & bare)
    assert optional <= key_paths(reports["corridor"][1])
    assert reports["corridor"][1]["scenario"]["file"] == "corridor.json"


def test_fixed_strings_are_quoted_in_the_document(reports):
    _, text = documented()
    for _, doc in reports.values():
        assert doc["measure_zero_policy"] in text
        for cell in doc["cells"]:
            assert f"`{cell['status']}`" in text
            assert f"`{cell['reason']}`" in text, cell["reason"]
            w = cell["witness"]
            if w is not None:
                assert f"`{w['outcome']}`" in text
                for piece in w["trajectory"]:
                    assert f"`{piece['type']}`" in text
                    for event in piece["events"]:
                        assert f"`{event}`" in text
        for b in doc["borders"]:
            assert f"`{b['side']}`" in text
        assert f"`{doc['scenario']['tie']}`" in text
        assert f"`{doc['scenario']['outside']}`" in text


def test_file_is_deterministic_and_in_the_documented_format(results, reports, tmp_path):
    text, doc = reports["corridor"]
    assert text == json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"
    again = verify(load_scenario(ROOT / RUNS["corridor"][0]), RUNS["corridor"][1]())
    target = tmp_path / "again.json"
    again.to_json(target, ROOT / RUNS["corridor"][0])
    assert target.read_text(encoding="utf-8") == text
    assert str(ROOT) not in text
