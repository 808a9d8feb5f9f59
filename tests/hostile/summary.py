"""Add up the per-chunk records of the hostile tier: ``python -m hostile.summary [DIR]`` (from ``tests/``).

DIR defaults to ``$VFEXACT_HOSTILE_OUT`` or ``vfexact-hostile`` in the system's
temporary directory, where ``tests/test_hostile.py`` writes ``chunk-NN.json``.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections import Counter
from pathlib import Path


def summarise(records: list[dict]) -> dict:
    verdicts, outcomes, cells, problems, features = Counter(), Counter(), Counter(), Counter(), Counter()
    for r in records:
        verdicts.update(r["verdicts"])
        outcomes.update(r["sim_outcomes"])
        cells.update(r["cell_status"])
        problems.update(p["kind"] for p in r["problems"])
        for k, v in r["features"].items():
            features[f"{k}={v}"] += 1
    run = lambda r: r["seconds_verify"] + r["seconds_classify"]  # noqa: E731
    slowest = max(records, key=run)
    biggest = max(records, key=lambda r: r["peak_mb"])
    return {
        "maps": len(records),
        "starts": sum(r["starts"] for r in records),
        "verdicts": dict(verdicts),
        "simulator_outcomes": dict(outcomes),
        "cell_status": dict(cells),
        "sim_escalated": sum(r["sim_escalated"] for r in records),
        "sim_rechecked_50_digits": sum(r["sim_rechecked"] for r in records),
        "sim_overruled_at_50_digits": sum(r["sim_overruled"] for r in records),
        "witnesses_checked": sum(r["witnesses_checked"] for r in records),
        "problems": dict(problems),
        "maps_with_problems": sorted(r["seed"] for r in records if r["problems"]),
        "slowest_map": {"seed": slowest["seed"], "name": slowest["name"], "cells": slowest["cells"],
                        "seconds": round(run(slowest), 2)},
        "largest_memory": {"seed": biggest["seed"], "name": biggest["name"], "mb": round(biggest["peak_mb"], 1)},
        "seconds_verify_classify_total": round(sum(run(r) for r in records), 1),
        "seconds_checking_total": round(sum(r["seconds_check"] for r in records), 1),
        "features": dict(sorted(features.items())),
    }


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    default = os.environ.get("VFEXACT_HOSTILE_OUT") or Path(tempfile.gettempdir()) / "vfexact-hostile"
    folder = Path(argv[0] if argv else default)
    records = [r for p in sorted(folder.glob("chunk-*.json")) for r in json.loads(p.read_text())]
    if not records:
        print(f"no records in {folder}", file=sys.stderr)
        return 1
    print(json.dumps(summarise(records), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
