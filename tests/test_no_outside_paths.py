"""No tracked file cites a path outside the repository (the model lives in ``docs/model.md``)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# spelled in pieces so that this file does not match itself
NEEDLES = ("shared" + "/spec", "shared" + "/paper", "../" + "shared")


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout")
    return [ROOT / name for name in out.stdout.decode("utf-8").split("\0") if name]


def test_no_tracked_file_cites_a_path_outside_the_repository():
    files = _tracked()
    assert len(files) > 50, "git ls-files listed almost nothing"
    hits = []
    for path in files:
        if not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if any(needle in line for needle in NEEDLES):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:120]}")
    assert not hits, "paths outside the repository are cited:\n" + "\n".join(hits)


def test_the_model_page_exists_and_is_linked():
    model = ROOT / "docs" / "model.md"
    assert model.is_file()
    text = model.read_text(encoding="utf-8")
    for heading in ("## The world and the grid", "## Ties and the `tie` setting", "## `outside`",
                    "## Border coordinates", "## Measure-zero cases", "## What is assumed", "## The guarantees"):
        assert heading in text, heading
    assert "(model-decisions.md)" in text
    assert "docs/model.md" in (ROOT / "README.md").read_text(encoding="utf-8")
