"""The hostile-input tier (slow): seeded maps and starts where exactness matters, checked against the simulator.

``N_MAPS`` maps (``tests/hostile/generate.py``) with about ``STARTS_PER_MAP``
starts each, split into ``CHUNKS`` test cases so that ``pytest -n 2`` runs
them in parallel.  Each map is verified in its own process
(``tests/hostile/check.py``); the test fails on any contradiction between a
verdict and the reference simulator, a crash, a witness that does not hold,
or a run over 60 s or 500 MB.  A subset of maps also goes through the
``vfexact verify`` command line.

Counts per chunk are written as JSON to ``$VFEXACT_HOSTILE_OUT`` (default: a
``vfexact-hostile`` directory in the system's temporary directory);
``python -m hostile.summary DIR`` (from ``tests/``) adds them up.
``docs/hostile-tier.md`` says how to reproduce a failure from its message.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hostile.check import check_map_isolated, run_cli  # noqa: E402
from hostile.generate import generate_map, map_features  # noqa: E402

N_MAPS = 160
STARTS_PER_MAP = 400
CHUNKS = 16
#: maps also run through ``vfexact verify``: the first ones with 30-digit headings, and a spread of others
CLI_MAPS = 6


def _out_dir() -> Path:
    out = Path(os.environ.get("VFEXACT_HOSTILE_OUT") or Path(tempfile.gettempdir()) / "vfexact-hostile")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _cli_seeds() -> list[int]:
    d30 = [s for s in range(N_MAPS) if map_features(generate_map(s))["style"] == "d30"][: CLI_MAPS // 2]
    others = [s for s in range(0, N_MAPS, N_MAPS // CLI_MAPS) if s not in d30]
    return sorted(d30 + others[: CLI_MAPS - len(d30)])


def _report(problems) -> str:
    shown = "\n\n".join(p.message() for p in problems[:8])
    more = f"\n\n... and {len(problems) - 8} more" if len(problems) > 8 else ""
    return f"{len(problems)} problem(s):\n\n{shown}{more}"


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(CHUNKS))
def test_hostile_maps(chunk):
    seeds = range(chunk, N_MAPS, CHUNKS)
    reports = [check_map_isolated(seed, STARTS_PER_MAP) for seed in seeds]
    records = []
    for rep in reports:
        rec = asdict(rep)
        rec["problems"] = [{"kind": p.kind, "message": p.message()} for p in rep.problems]
        records.append(rec)
    path = _out_dir() / f"chunk-{chunk:02d}.json"
    path.write_text(json.dumps(records, indent=1), encoding="utf-8")
    starts = sum(r.starts for r in reports)
    slowest = max(reports, key=lambda r: r.seconds_run)
    print(f"chunk {chunk}: {len(reports)} maps, {starts} starts; slowest map {slowest.seed} "
          f"({slowest.seconds_run:.1f} s), largest memory {max(r.peak_mb for r in reports):.0f} MB; {path}")
    assert all(r.starts >= STARTS_PER_MAP for r in reports if not r.problems)
    problems = [p for r in reports for p in r.problems]
    assert not problems, _report(problems)


@pytest.mark.slow
@pytest.mark.parametrize("seed", _cli_seeds())
def test_hostile_cli(seed, tmp_path):
    problems, seconds, mb = run_cli(seed, tmp_path)
    print(f"vfexact verify on map {seed}: {seconds:.1f} s, {mb:.0f} MB")
    assert not problems, _report(problems)
