"""The certificate (docs/certificate.md): the independent checker confirms true claims and rejects tampered ones.

The hand-made certificate is for a one-row map ``0 0 G 0 0 #`` (d = 10, r = 2, outside = exit): the two
cells west of the goal are safe (they fly east into the goal, or off the map), the two east of it unsafe
((4, 0) touches the obstacle; (3, 0) flies straight east into it).  Its cover is the two full rectangles on
the border between the two safe cells.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import io
import json
import re
from pathlib import Path

import pytest

from vfexact.check import check
from vfexact.cli import main

ROOT = Path(__file__).resolve().parents[1]
TEXT = """{
  "vfexact": 1,
  "name": "certificate-test",
  "cell_size": 10,
  "turn_radius": 2,
  "tie": "both",
  "outside": "exit",
  "rows": [
    [0, 0, "G", 0, 0, "#"]
  ]
}
"""


def certificate(text: str = TEXT) -> dict:
    return {
        "format": "vfexact.certificate/1", "model_version": 1,
        "scenario": {"sha256": hashlib.sha256(text.encode()).hexdigest(), "text": text},
        "claims": [{"cell": [0, 0], "status": "safe", "witness": None, "note": None},
                   {"cell": [1, 0], "status": "safe", "witness": None, "note": None},
                   {"cell": [3, 0], "status": "unsafe", "witness": {"x": "35", "y": "5", "heading_deg": "0"},
                    "note": None},
                   {"cell": [4, 0], "status": "unsafe", "witness": None, "note": None}],
        "cover": [[1, 0, "W", "0", "10", "-90", "90"], [0, 0, "E", "0", "10", "90", "270"]],
        "producer": {"safe_claims_withheld": 0, "cover_parts": 2},
    }


def run(tmp_path, doc, *extra, raw: str | None = None):
    p = tmp_path / "certificate.json"
    p.write_text(raw if raw is not None else json.dumps(doc), encoding="utf-8")
    out, err = io.StringIO(), io.StringIO()
    rc = check(str(p), *extra, out=out, err=err)
    return rc, out.getvalue(), err.getvalue()


def test_true_certificate_is_confirmed(tmp_path):
    rc, out, _ = run(tmp_path, certificate())
    assert rc == 0
    for cell in ("(0, 0) safe", "(1, 0) safe", "(3, 0) unsafe", "(4, 0) unsafe"):
        assert f"cell {cell}: confirmed" in out


def test_the_verifier_agrees_with_the_hand_made_claims():
    from vfexact.scenario import loads_scenario
    from vfexact.verify import VerifySettings, verify

    res = verify(loads_scenario(TEXT), VerifySettings(s_boxes=8, heading_boxes=8, line_boxes=32, samples_per_cell=8))
    assert res.cell_status(3, 0) == "unsafe" and res.cell_status(4, 0) == "unsafe"
    assert res.cell_status(0, 0) != "unsafe" and res.cell_status(1, 0) != "unsafe"


def test_removed_cover_part_is_rejected(tmp_path):
    doc = certificate()
    del doc["cover"][0]  # the rectangle (0, 0) flies into
    rc, out, _ = run(tmp_path, doc)
    assert rc == 1
    assert "cell (0, 0) safe: REJECTED:" in out and "border (1, 0, W)" in out


def test_part_moved_onto_an_obstacle_is_rejected(tmp_path):
    doc = certificate()
    doc["cover"][0] = [4, 0, "W", "0", "10", "-90", "90"]  # on the border into (4, 0), next to the obstacle
    doc["claims"][2] = {"cell": [3, 0], "status": "safe", "witness": None, "note": None}
    rc, out, _ = run(tmp_path, doc)
    assert rc == 1
    line = next(l for l in out.splitlines() if l.startswith("cell (3, 0)"))
    assert "REJECTED" in line and "cover part 0 on border (4, 0, W)" in line and "obstacle cell (5, 0)" in line


def test_planted_safe_claim_is_rejected(tmp_path):
    doc = certificate()
    doc["claims"][2]["status"] = "safe"
    rc, out, _ = run(tmp_path, doc)
    assert rc == 1
    assert "cell (3, 0) safe: REJECTED:" in out and "(4, 0, W)" in out
    doc["claims"][3]["status"] = "safe"  # touches the obstacle
    rc, out, _ = run(tmp_path, doc)
    assert "cell (4, 0) safe: REJECTED: the cell touches obstacle cell (5, 0)" in out


def test_command_changed_in_the_embedded_scenario_is_rejected(tmp_path):
    text = TEXT.replace('"G", 0, 0', '"G", 180, 0')  # (3, 0) now turns back into the goal
    rc, out, _ = run(tmp_path, certificate(text))
    assert rc == 1
    assert "cell (3, 0) unsafe: REJECTED: witness" in out
    # changed without its hash: bad input
    doc = certificate()
    doc["scenario"]["text"] = text
    rc, _, err = run(tmp_path, doc)
    assert rc == 2 and "SHA-256" in err


def test_witness_moved_is_rejected(tmp_path):
    doc = certificate()
    doc["claims"][2]["witness"] = {"x": "35", "y": "9", "heading_deg": "90"}  # turns right, leaves north
    rc, out, _ = run(tmp_path, doc)
    assert rc == 1
    assert "cell (3, 0) unsafe: REJECTED: witness (35, 9, 90 deg) not confirmed" in out


def test_truncated_file_is_bad_input(tmp_path):
    raw = json.dumps(certificate())
    rc, out, err = run(tmp_path, None, raw=raw[: len(raw) // 2])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "certificate.json" in err and "truncated" in err


def test_certificate_for_another_scenario_is_refused(tmp_path):
    rc, _, err = run(tmp_path, certificate(), str(ROOT / "examples" / "corridor.json"))
    assert rc == 2 and "another scenario" in err and "corridor.json" in err
    other = tmp_path / "same.json"
    other.write_text(TEXT, encoding="utf-8")
    assert run(tmp_path, certificate(), str(other))[0] == 0


def test_wrong_format_version_is_bad_input(tmp_path):
    doc = certificate()
    doc["format"] = "vfexact.certificate/2"
    rc, _, err = run(tmp_path, doc)
    assert rc == 2 and "vfexact.certificate/1" in err


def test_checker_imports_nothing_of_the_verifier():
    allowed = {"__future__", "decimal", "hashlib", "json", "math", "time", "fractions", "dataclasses", "sys", "flint"}
    for path in sorted((ROOT / "vfexact" / "check").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative: must stay inside vfexact.check
                    assert node.level == 1, f"{path.name} imports from outside vfexact.check"
                    continue
                names = [node.module]
            else:
                continue
            for n in names:
                assert n.split(".")[0] in allowed, f"{path.name} imports {n}"


def test_verify_out_writes_a_certificate_that_checks(tmp_path):
    scen = tmp_path / "s.json"
    scen.write_text(TEXT, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["verify", str(scen), "--out", str(out), "--no-html", "--quiet", "--tol", "0.125",
                 "--samples", "8"]) == 0
    doc = json.loads((out / "certificate.json").read_text(encoding="utf-8"))
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    verdicts = {(c["i"], c["j"]): c["status"] for c in report["cells"]}
    for c in doc["claims"]:
        # the certificate never claims more than the verifier proved
        if c["status"] != "undecided":
            assert c["status"] == verdicts[tuple(c["cell"])]
    assert main(["check", str(out / "certificate.json"), "--scenario", str(scen)]) == 0


def test_every_key_is_documented():
    doc_text = (ROOT / "docs" / "certificate.md").read_text(encoding="utf-8")
    rows = set(re.findall(r"^\| `([^`]+)` \|", doc_text, flags=re.M))

    def paths(v, prefix=""):
        found = set()
        if isinstance(v, dict):
            for k, sub in v.items():
                p = f"{prefix}.{k}" if prefix else k
                found.add(p)
                found |= paths(sub, p)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                found |= paths(item, prefix + "[]")
        return found

    keys = paths(certificate())
    assert keys <= rows, f"undocumented: {sorted(keys - rows)}"
    assert rows <= keys, f"documented but absent: {sorted(rows - keys)}"




def test_malformed_entries_are_bad_input(tmp_path):
    doc = certificate()
    doc["claims"][0]["cell"] = ["0", 0]
    rc, out, err = run(tmp_path, doc)
    assert rc == 2 and "claims[0]" in err and out == ""
    doc = certificate()
    doc["cover"][1][3] = "nan"
    rc, _, err = run(tmp_path, doc)
    assert rc == 2 and "cover[1]" in err
