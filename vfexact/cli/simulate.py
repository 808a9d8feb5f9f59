"""``vfexact simulate``: follow one trajectory with the reference simulator."""

from __future__ import annotations

import argparse
import json
import math
import decimal
from fractions import Fraction
from typing import Any, TextIO

from ..scenario import exact_text, fraction_to_decimal_text, load_scenario
from .args import EXIT_OK, decimal_text, digits, positive_int, reports_errors
from .text import num_text, table

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register ``simulate`` on an argparse subparsers object; return its parser."""
    sim = sub.add_parser(
        "simulate",
        help="follow one trajectory with the reference simulator",
        description=(
            "Follow the trajectory from one configuration (x, y, heading) with the closed-form "
            "reference simulator and print how it ends (obstacle, goal, exit, loop, or budget) "
            "and its pieces, one per cell passage."
        ),
    )
    sim.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    sim.add_argument("--x", required=True, type=decimal_text, metavar="X", help="start x in metres (east)")
    sim.add_argument("--y", required=True, type=decimal_text, metavar="Y", help="start y in metres (north)")
    sim.add_argument(
        "--theta-deg",
        required=True,
        type=decimal_text,
        metavar="DEG",
        help="start heading in degrees counter-clockwise from east, an exact decimal (e.g. 90, 22.5)",
    )
    sim.add_argument(
        "--digits",
        type=digits,
        default=None,
        metavar="N",
        help="compute with N significant decimal digits (mpmath, N >= 10) instead of float64",
    )
    sim.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        metavar="N",
        help="budget of cell passages before the run ends undecided (default: the simulator's)",
    )
    sim.add_argument("--json", action="store_true", help="print a JSON report instead of a table")
    sim.set_defaults(run=run)
    return sim


def _heading_text(exact: Fraction | None, rad: Any) -> str:
    """A heading in degrees: the exact decimal when known, else 6 decimals."""
    if exact is not None:
        try:
            return fraction_to_decimal_text(exact)
        except ValueError:
            return num_text(float(exact))
    return num_text((float(rad) * 180.0 / math.pi) % 360.0)


def _report(path: str, args: argparse.Namespace, res: Any) -> dict[str, Any]:
    """The ``--json`` document; the start as numbers (heading in degrees in [0, 360)) and its exact heading."""
    heading = Fraction(decimal.Decimal(args.theta_deg)) % 360
    return {
        "schema": "vfexact.simulate/1",
        "scenario": path,
        "start": {"x": float(decimal.Decimal(args.x)), "y": float(decimal.Decimal(args.y)),
                  "theta_deg": float(heading), "theta_deg_exact": exact_text(heading)},
        **res.to_dict(),
    }


def _text(path: str, args: argparse.Namespace, res: Any) -> str:
    verdict = {
        "obstacle": "unsafe: reaches the obstacle",
        "goal": "safe: reaches a goal cell first",
        "exit": "safe: leaves the map (outside = exit)",
        "loop": "safe: circulates forever without reaching the obstacle",
        "budget": "undecided: the step budget ran out",
    }.get(res.outcome.value, res.outcome.value)
    lines = [
        f"scenario:  {path}",
        f"start:     x = {args.x}, y = {args.y}, heading = {args.theta_deg} deg",
        f"outcome:   {res.outcome.value} ({verdict})",
        f"reason:    {res.reason}",
        f"steps:     {res.steps} cell passage(s), precision {res.precision}",
    ]
    if res.events:
        lines.append(f"events:    {', '.join(sorted(set(res.events)))}")
    if len(res.outcomes) > 1:
        lines.append(f"outcomes:  {', '.join(sorted(o.value for o in res.outcomes))} (tie continuations)")
    lines.append("")
    headers = ["#", "type", "cell", "start x", "start y", "start deg", "end x", "end y", "end deg"]
    rows = []
    for k, p in enumerate(res.pieces, 1):
        rows.append(
            [
                str(k),
                p.kind,
                f"({p.cell[0]}, {p.cell[1]})",
                num_text(p.start[0]),
                num_text(p.start[1]),
                _heading_text(p.start_exact, p.start[2]),
                num_text(p.end[0]),
                num_text(p.end[1]),
                _heading_text(p.end_exact, p.end[2]),
            ]
        )
    if rows:
        lines.extend(table(headers, rows, right={0, 3, 4, 5, 6, 7, 8}))
    else:
        lines.append("(no cell passage: the run ended at the start point)")
    return "\n".join(lines) + "\n"


@reports_errors("simulate")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..sim import simulate

    scenario = load_scenario(args.scenario)
    kwargs: dict[str, Any] = {"theta_deg": args.theta_deg, "digits": args.digits}
    if args.max_steps is not None:
        kwargs["max_steps"] = args.max_steps
    res = simulate(scenario, args.x, args.y, **kwargs)
    if args.json:
        out.write(json.dumps(_report(args.scenario, args, res), indent=2, allow_nan=False) + "\n")
    else:
        out.write(_text(args.scenario, args, res))
    return EXIT_OK
