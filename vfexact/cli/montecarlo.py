"""``vfexact montecarlo``: the Monte Carlo baseline."""

from __future__ import annotations

import argparse
import json
from typing import Any, TextIO

from ..scenario import Scenario, load_scenario
from .args import EXIT_OK, add_progress_options, non_negative_int, positive_int, progress_display, reports_errors
from .text import MAP_LEGEND, render_map, scenario_line

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register ``montecarlo`` on an argparse subparsers object; return its parser."""
    mc = sub.add_parser(
        "montecarlo",
        help="sample every free cell and report where unsafe samples were found",
        description=(
            "Monte Carlo baseline: draw N uniform configurations in every free cell, follow each "
            "to its end, and report the cells where some sample reaches the obstacle. Sampling "
            "finds unsafe cells; it never proves a cell safe."
        ),
    )
    mc.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    mc.add_argument("--samples", required=True, type=positive_int, metavar="N", help="samples per free cell")
    mc.add_argument("--seed", required=True, type=non_negative_int, metavar="S", help="random seed (reproducible)")
    mc.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        metavar="N",
        help="cell passages per sample before it counts as undecided (default: the library's)",
    )
    mc.add_argument("--json", action="store_true", help="print the JSON report instead of a summary")
    add_progress_options(mc)
    mc.set_defaults(run=run)
    return mc


def _text(path: str, scenario: Scenario, res: Any) -> str:
    free = len(scenario.free_cells())
    unsafe = res.unsafe_cells()
    undecided = [c for c in scenario.free_cells() if res.cell_status(*c) == "undecided"]
    lines = [
        scenario_line(path, scenario),
        f"samples:   {res.samples_per_cell} per free cell, {res.trajectories} in all, "
        f"seed {res.seed}, at most {res.max_steps} cell passages each",
        f"unsafe:    {len(unsafe)} of {free} free cells have an unsafe sample",
    ]
    if undecided:
        lines.append(f"undecided: {len(undecided)} free cells have no unsafe sample but samples that ran out of steps")
    lines.append("")
    lines.append("map (north at the top, row j on the left):")
    lines.extend(render_map(scenario, res.cell_status))
    lines.append(f"legend: {MAP_LEGEND}")
    lines.append("")
    lines.append("Sampling finds unsafe cells; it never proves a cell safe.")
    return "\n".join(lines) + "\n"


@reports_errors("montecarlo")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..montecarlo import montecarlo

    scenario = load_scenario(args.scenario)
    kwargs: dict[str, Any] = {}
    if args.max_steps is not None:
        kwargs["max_steps"] = args.max_steps
    with progress_display(args, "montecarlo", err) as display:
        res = montecarlo(scenario, samples_per_cell=args.samples, seed=args.seed,
                         progress=display.stage("Monte Carlo", "samples"), **kwargs)
    if args.json:
        out.write(json.dumps(res.to_dict(), indent=2, allow_nan=False) + "\n")
    else:
        out.write(_text(args.scenario, scenario, res))
    return EXIT_OK
