"""The README's console examples and Python snippet run and print what the README shows."""

from __future__ import annotations

import os
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _console_examples() -> list[tuple[str, str]]:
    out = []
    for block in re.findall(r"```console\n(.*?)```", README, flags=re.S):
        lines = block.splitlines()
        assert lines and lines[0].startswith("$ "), block
        out.append((lines[0][2:], "\n".join(lines[1:]).rstrip()))
    return out


EXAMPLES = _console_examples()


def test_readme_has_console_examples():
    assert len(EXAMPLES) >= 2


@pytest.mark.parametrize("command,expected", EXAMPLES, ids=[c for c, _ in EXAMPLES])
def test_console_example_prints_what_the_readme_shows(command, expected):
    argv = shlex.split(command)
    assert argv[0] == "vfexact"
    proc = subprocess.run(
        [sys.executable, "-m", "vfexact", *argv[1:]],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
        env={**os.environ, "COLUMNS": "100"},
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.rstrip() == expected


def test_python_snippet_prints_what_its_comments_say():
    """Each ``print(...)  # value`` line of the README's Python block prints ``value``."""
    block = re.search(r"```python\n(.*?)```", README, flags=re.S).group(1)
    code, expected = [], []
    for line in block.splitlines():
        if "print(" in line and "#" in line:
            statement, comment = line.split("#", 1)
            code.append(statement.rstrip())
            expected.append(comment.strip())
        else:
            code.append(line)
    assert expected
    proc = subprocess.run([sys.executable, "-c", "\n".join(code)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == expected
