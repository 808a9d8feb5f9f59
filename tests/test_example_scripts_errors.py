"""The example scripts report a missing file, a wrong file and a closed pipe as ``vfexact`` does.

One line on standard error naming the script and the file, no traceback, exit status 2; a closed
standard output ends the script quietly with status 1 (``vfexact``'s own behaviour, see ``vfexact.cli``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vfexact import load_scenario
from vfexact.script_errors import EXIT_PIPE
from vfexact.verify import VerifySettings, verify

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(script: str | Path, *args: str, stdout=subprocess.PIPE, cwd=None) -> subprocess.CompletedProcess:
    """Run ``examples/SCRIPT`` (or the script at a path) with this checkout's vfexact."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    path = script if isinstance(script, Path) else EXAMPLES / script
    return subprocess.run([sys.executable, str(path), *args], stdout=stdout, stderr=subprocess.PIPE,
                          text=True, timeout=300, env=env, cwd=cwd)


def _closed_pipe(script: str | Path, *args: str) -> subprocess.CompletedProcess:
    """Run with standard output a pipe nobody reads: the first write fails with EPIPE."""
    r, w = os.pipe()
    os.close(r)
    try:
        return _run(script, *args, stdout=w)
    finally:
        os.close(w)


def _copy(script: str, where: Path) -> Path:
    """A copy of ``examples/SCRIPT`` in ``where``: the scripts read and write files next to themselves."""
    dst = where / script
    shutil.copyfile(EXAMPLES / script, dst)
    return dst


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
    proc = _closed_pipe("witnesses.py", str(path))
    assert proc.returncode == EXIT_PIPE == 1, proc.stderr
    assert proc.stderr == "", proc.stderr


def test_the_cli_stops_on_a_closed_pipe_with_the_same_status(report):
    cmd = ["-m", "vfexact", "simulate", str(EXAMPLES / "corridor.json"), "--x", "5", "--y", "5", "--theta-deg", "0"]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    r, w = os.pipe()
    os.close(r)
    try:
        proc = subprocess.run([sys.executable, *cmd], stdout=w, stderr=subprocess.PIPE, text=True, timeout=300,
                              env=env)
    finally:
        os.close(w)
    assert proc.returncode == EXIT_PIPE, proc.stderr
    assert proc.stderr == "", proc.stderr


def test_single_cell_tube_unwritable_plot(tmp_path):
    proc = _run("single_cell_tube.py", "--samples", "20", "--plot", str(tmp_path / "no" / "dir" / "x.png"))
    _one_line_error(proc, "single_cell_tube.py", "x.png", "No such file or directory")


def test_single_cell_tube_closed_pipe():
    proc = _closed_pipe("single_cell_tube.py", "--samples", "20")
    assert proc.returncode == EXIT_PIPE, proc.stderr
    assert proc.stderr == "", proc.stderr


def test_single_cell_tube_missing_scenario(tmp_path):
    script = _copy("single_cell_tube.py", tmp_path)  # without single-cell/scenario.json beside it
    _one_line_error(_run(script, "--samples", "20"), "single_cell_tube.py", "scenario.json",
                    "No such file or directory")


@pytest.mark.parametrize("content, needle", [
    ("not json\n", "not valid JSON"),
    ("[1, 2]\n", "expected a JSON object"),
    ('{"schema": "vfexact.verify/2"}\n', "unknown key"),  # JSON of another kind
])
def test_single_cell_tube_wrong_scenario(tmp_path, content, needle):
    script = _copy("single_cell_tube.py", tmp_path)
    (tmp_path / "single-cell").mkdir()
    (tmp_path / "single-cell" / "scenario.json").write_text(content, encoding="utf-8")
    _one_line_error(_run(script, "--samples", "20"), "single_cell_tube.py", "scenario.json", needle)


def test_make_smooth_check_of_a_missing_file(tmp_path):
    script = _copy("make_smooth.py", tmp_path)  # smooth-20x20.json is written and checked beside the script
    _one_line_error(_run(script, "--check"), "make_smooth.py", "smooth-20x20.json", "No such file or directory")


@pytest.mark.parametrize("content", [b"not json\n", b"\xff\xfe\x00binary", b'{"vfexact": 1}\n'])
def test_make_smooth_check_of_a_wrong_file_says_it_differs(tmp_path, content):
    script = _copy("make_smooth.py", tmp_path)
    (tmp_path / "smooth-20x20.json").write_bytes(content)
    proc = _run(script, "--check")
    assert proc.returncode == 1, proc.stderr  # --check's documented status for a file that differs
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "smooth-20x20.json differs" in proc.stderr
    # writing it replaces it with the right file
    assert _run(script).returncode == 0
    assert (tmp_path / "smooth-20x20.json").read_bytes() == (EXAMPLES / "smooth-20x20.json").read_bytes()
    assert _run(script, "--check").returncode == 0


def test_make_smooth_onto_a_directory(tmp_path):
    script = _copy("make_smooth.py", tmp_path)
    (tmp_path / "smooth-20x20.json").mkdir()
    for args in ((), ("--check",)):
        _one_line_error(_run(script, *args), "make_smooth.py", "smooth-20x20.json", "Is a directory")


def test_make_smooth_writes_nothing_to_standard_output(tmp_path):
    # so a closed pipe on standard output does not concern it: it runs as usual
    script = _copy("make_smooth.py", tmp_path)
    proc = _closed_pipe(script)
    assert (proc.returncode, proc.stderr) == (0, "")
    assert (tmp_path / "smooth-20x20.json").is_file()
