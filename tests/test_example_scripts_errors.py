"""The example scripts report a missing file, a wrong file and a closed pipe as ``vfexact`` does.

One line on standard error naming the script and the file, no traceback, exit status 2; a closed
standard output ends the script quietly with status 1 (``vfexact``'s own behaviour, see ``vfexact.cli``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vfexact import load_scenario
from vfexact.verify import VerifySettings, verify

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(script: str, *args: str, stdout=subprocess.PIPE, cwd=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, str(EXAMPLES / script), *args], stdout=stdout, stderr=subprocess.PIPE,
                          text=True, timeout=300, env=env, cwd=cwd)


def _one_line_error(proc: subprocess.CompletedProcess, script: str, *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith(f"{script}: error: "), lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    res = verify(load_scenario(EXAMPLES / "corridor.json"), VerifySettings.from_tolerance(1 / 8, samples_per_cell=8))
    path = tmp_path_factory.mktemp("witnesses") / "report.json"
    res.to_json(path)
    return res, path


def test_witnesses_prints_one_line_per_unsafe_cell(report):
    res, path = report
    proc = _run("witnesses.py", str(path))
    assert proc.returncode == 0, proc.stderr
    rows = [ln for ln in proc.stdout.splitlines() if ln.startswith("(")]
    assert [tuple(int(v) for v in r[1:r.index(")")].split(",")) for r in rows] == res.unsafe_cells()


def test_witnesses_missing_file(tmp_path):
    _one_line_error(_run("witnesses.py", str(tmp_path / "nope.json")), "witnesses.py", "nope.json",
                    "No such file or directory")


def test_witnesses_a_directory(tmp_path):
    _one_line_error(_run("witnesses.py", str(tmp_path)), "witnesses.py", "Is a directory")


@pytest.mark.parametrize("content, needle", [
    (b"not json at all\n", "not JSON"),
    (b"\xff\xfe\x00binary", "not UTF-8"),
    (b"[1, 2, 3]\n", "not a vfexact verify report"),
    ((EXAMPLES / "corridor.json").read_bytes(), "expected 'vfexact.verify/2'"),  # a scenario, not a report
])
def test_witnesses_wrong_file(tmp_path, content, needle):
    bad = tmp_path / "bad.json"
    bad.write_bytes(content)
    _one_line_error(_run("witnesses.py", str(bad)), "witnesses.py", "bad.json", needle)


def test_witnesses_closed_pipe(report):
    _, path = report
    r, w = os.pipe()
    os.close(r)  # nobody reads: the first write fails with EPIPE
    try:
        proc = _run("witnesses.py", str(path), stdout=w)
    finally:
        os.close(w)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr == "", proc.stderr


def test_single_cell_tube_unwritable_plot(tmp_path):
    proc = _run("single_cell_tube.py", "--samples", "20", "--plot", str(tmp_path / "no" / "dir" / "x.png"))
    _one_line_error(proc, "single_cell_tube.py", "x.png", "No such file or directory")
