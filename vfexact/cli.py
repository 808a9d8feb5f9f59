"""The ``vfexact`` command line.

Subcommands:

* ``vfexact simulate SCENARIO --x X --y Y --theta-deg DEG`` follows one
  trajectory with the reference simulator and prints how it ends and the
  pieces (one per cell) that show it;
* ``vfexact montecarlo SCENARIO --samples N --seed S`` runs the Monte Carlo
  baseline and prints a summary with a text map of the grid.

Both take ``--json`` for a machine-readable report on standard output.

Exit status: 0 when the command ran (whatever it found), 2 on bad input (a
scenario the format refuses, an unreadable file, an argument out of range),
with one message on standard error and no traceback.  This module only
parses arguments, calls the library and writes reports.
"""

from __future__ import annotations

import argparse
import decimal
import json
import math
import os
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any, Sequence, TextIO

from . import __version__
from .errors import InputError, VfexactError
from .progress import progress_bar
from .scenario import CellKind, Scenario, exact_text, fraction_to_decimal_text, load_scenario

__all__ = ["main", "build_parser", "render_map"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2

# Numbers on the command line are decimals; more digits than this after the
# point (or an exponent this large) is refused rather than expanded exactly.
_MAX_EXPONENT = 1000


# ---------------------------------------------------------------------------
# argument types
# ---------------------------------------------------------------------------


def _decimal_text(text: str) -> str:
    """A finite decimal number such as ``90``, ``-22.5`` or ``1e2``; returned unchanged."""
    try:
        value = decimal.Decimal(text.strip())
    except decimal.InvalidOperation:
        raise argparse.ArgumentTypeError(f"expected a decimal number, got {text!r}") from None
    if not value.is_finite():
        raise argparse.ArgumentTypeError(f"expected a finite decimal number, got {text!r}")
    exponent = value.as_tuple().exponent
    assert isinstance(exponent, int)
    if abs(exponent) > _MAX_EXPONENT:
        raise argparse.ArgumentTypeError(
            f"expected a decimal number with an exponent of at most {_MAX_EXPONENT} in size, got {text!r}"
        )
    return text.strip()


def _int_at_least(low: int, what: str):
    """An argparse type: an integer >= ``low``, refused with "expected {what}"."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


_positive_int = _int_at_least(1, "a positive integer")
_non_negative_int = _int_at_least(0, "a non-negative integer")
_digits = _int_at_least(10, "an integer >= 10")


# ---------------------------------------------------------------------------
# parser
# ---------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors name the subcommand and exit with status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``vfexact`` command."""
    parser = _Parser(
        prog="vfexact",
        description=(
            "Safety verification of vector-field navigation policies for fixed-wing aircraft: "
            "which configurations (x, y, heading) following a grid of commanded headings "
            "can reach restricted airspace."
        ),
        epilog="Exit status: 0 on success, 2 on bad input (the message says what and where).",
    )
    parser.add_argument("--version", action="version", version=f"vfexact {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)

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
    sim.add_argument("--x", required=True, type=_decimal_text, metavar="X", help="start x in metres (east)")
    sim.add_argument("--y", required=True, type=_decimal_text, metavar="Y", help="start y in metres (north)")
    sim.add_argument(
        "--theta-deg",
        required=True,
        type=_decimal_text,
        metavar="DEG",
        help="start heading in degrees counter-clockwise from east, an exact decimal (e.g. 90, 22.5)",
    )
    sim.add_argument(
        "--digits",
        type=_digits,
        default=None,
        metavar="N",
        help="compute with N significant decimal digits (mpmath, N >= 10) instead of float64",
    )
    sim.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        metavar="N",
        help="budget of cell passages before the run ends undecided (default: the simulator's)",
    )
    sim.add_argument("--json", action="store_true", help="print a JSON report instead of a table")
    sim.set_defaults(run=_cmd_simulate)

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
    mc.add_argument("--samples", required=True, type=_positive_int, metavar="N", help="samples per free cell")
    mc.add_argument("--seed", required=True, type=_non_negative_int, metavar="S", help="random seed (reproducible)")
    mc.add_argument(
        "--max-steps",
        type=_positive_int,
        default=None,
        metavar="N",
        help="cell passages per sample before it counts as undecided (default: the library's)",
    )
    mc.add_argument("--json", action="store_true", help="print the JSON report instead of a summary")
    mc.add_argument("--quiet", action="store_true", help="no progress display on standard error")
    mc.set_defaults(run=_cmd_montecarlo)

    ver = sub.add_parser(
        "verify",
        help="prove which cells are safe and which unsafe (the exact verifier)",
        description=(
            "Exact verification: compute certified enclosures of the backward reachable tube on "
            "every directed border, prove cells safe or unsafe (with a witness trajectory, "
            "re-checked by the 50-digit simulator), and write DIR/report.json, and a self-contained "
            "DIR/report.html with its figures in DIR/figures/."
        ),
    )
    ver.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    ver.add_argument("--out", required=True, metavar="DIR",
                     help="directory for report.json, report.html and figures/ (created if missing)")
    ver.add_argument(
        "--tol",
        type=_tolerance,
        default=None,
        metavar="T",
        help="box size as a fraction of the cell size (and of 180 degrees in heading); default 1/32",
    )
    ver.add_argument("--samples", type=_non_negative_int, default=None, metavar="N",
                     help="uniform samples per cell for the unsafe-fraction estimate (default 256)")
    ver.add_argument("--seed", type=_non_negative_int, default=0, metavar="S", help="seed of those samples (default 0)")
    ver.add_argument("--fail-on-unsafe", action="store_true",
                     help="exit with status 1 when a free cell is unsafe or undecided (for pipelines)")
    ver.add_argument("--mc-samples", type=_non_negative_int, default=100, metavar="N",
                     help="Monte Carlo samples per free cell for the report's overlay figure (default 100; 0 skips it)")
    ver.add_argument("--mc-seed", type=_non_negative_int, default=0, metavar="S",
                     help="seed of the Monte Carlo samples (default 0)")
    ver.add_argument("--no-html", action="store_true",
                     help="write report.json only: no report.html, no figures, no Monte Carlo run")
    ver.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                     help="processes for the propagation and the samples (default: $VFEXACT_WORKERS, else "
                          "every usable CPU on maps of 150 free cells or more); the report does not depend on it")
    ver.add_argument("--quiet", action="store_true", help="no progress display on standard error")
    ver.set_defaults(run=_cmd_verify)
    _add_check_parser(sub)

    from . import compare, mccompare, plan, raster

    raster.add_cli(sub)
    plan.add_cli(sub)
    compare.add_cli(sub)
    mccompare.add_cli(sub)
    return parser


def _tolerance(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}") from None
    if not (0 < v <= 1):
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return v


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------


def _heading_text(exact: Fraction | None, rad: Any) -> str:
    """A heading in degrees: the exact decimal when known, else 6 decimals."""
    if exact is not None:
        try:
            return fraction_to_decimal_text(exact)
        except ValueError:
            return _num_text(float(exact))
    return _num_text(_rad_to_deg(rad))


def _rad_to_deg(rad: Any) -> float:
    return (float(rad) * 180.0 / math.pi) % 360.0


def _num_text(v: Any) -> str:
    f = float(v)
    text = f"{f:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _sim_report(path: str, args: argparse.Namespace, res: Any) -> dict[str, Any]:
    return {
        "schema": "vfexact.simulate/1",
        "scenario": path,
        "start": {"x": args.x, "y": args.y, "theta_deg": args.theta_deg},
        **res.to_dict(),
    }


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], right: set[int]) -> list[str]:
    widths = [len(h) for h in headers]
    for row in rows:
        widths = [max(w, len(c)) for w, c in zip(widths, row)]

    def line(cells: Sequence[str]) -> str:
        parts = [c.rjust(w) if k in right else c.ljust(w) for k, (c, w) in enumerate(zip(cells, widths))]
        return "  ".join(parts).rstrip()

    return [line(headers), line(["-" * w for w in widths])] + [line(r) for r in rows]


def _sim_text(path: str, args: argparse.Namespace, res: Any) -> str:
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
                _num_text(p.start[0]),
                _num_text(p.start[1]),
                _heading_text(p.start_exact, p.start[2]),
                _num_text(p.end[0]),
                _num_text(p.end[1]),
                _heading_text(p.end_exact, p.end[2]),
            ]
        )
    if rows:
        lines.extend(_table(headers, rows, right={0, 3, 4, 5, 6, 7, 8}))
    else:
        lines.append("(no cell passage: the run ended at the start point)")
    return "\n".join(lines) + "\n"


def _cmd_simulate(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .sim import simulate

    scenario = load_scenario(args.scenario)
    kwargs: dict[str, Any] = {"theta_deg": args.theta_deg, "digits": args.digits}
    if args.max_steps is not None:
        kwargs["max_steps"] = args.max_steps
    res = simulate(scenario, args.x, args.y, **kwargs)
    if args.json:
        out.write(json.dumps(_sim_report(args.scenario, args, res), indent=2, allow_nan=False) + "\n")
    else:
        out.write(_sim_text(args.scenario, args, res))
    return EXIT_OK


# ---------------------------------------------------------------------------
# montecarlo
# ---------------------------------------------------------------------------

MAP_LEGEND = (
    "# obstacle, G goal, X unsafe sample found, . no unsafe sample, "
    "? no unsafe sample but some samples ran out of steps"
)


def map_rows(scenario: Scenario, char) -> list[str]:
    """The grid as text, north row first, one character per cell, without row labels.

    Obstacles are ``#``, goals ``G`` and free cell ``(i, j)`` is ``char(i, j)``.
    """
    rows = []
    for j in reversed(range(scenario.ny)):
        chars = []
        for i in range(scenario.nx):
            kind = scenario.kind(i, j)
            chars.append("#" if kind is CellKind.OBSTACLE else "G" if kind is CellKind.GOAL else char(i, j))
        rows.append("".join(chars))
    return rows


def render_map(scenario: Scenario, status) -> list[str]:
    """The grid as text, north row first, one character per cell.

    ``status(i, j)`` is the status of free cell ``(i, j)``: ``"unsafe"``
    (drawn ``X``), ``"undecided"`` (``?``) or anything else (``.``).
    Obstacles are ``#`` and goals ``G``.  Each line starts with its row
    index ``j``.
    """
    def char(i: int, j: int) -> str:
        s = status(i, j)
        return "X" if s == "unsafe" else "?" if s == "undecided" else "."

    width = len(str(scenario.ny - 1))
    return [f"{j:>{width}} {row}" for j, row in zip(reversed(range(scenario.ny)), map_rows(scenario, char))]


def _mc_text(path: str, scenario: Scenario, res: Any) -> str:
    free = len(scenario.free_cells())
    unsafe = res.unsafe_cells()
    undecided = [c for c in scenario.free_cells() if res.cell_status(*c) == "undecided"]
    name = f" ({scenario.name})" if scenario.name else ""
    lines = [
        f"scenario:  {path}{name}: {scenario.nx} x {scenario.ny} cells, "
        f"d = {exact_text(scenario.d)} m, r = {exact_text(scenario.r)} m, "
        f"tie = {scenario.tie.value}, outside = {scenario.outside.value}",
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


def _cmd_montecarlo(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .montecarlo import montecarlo

    scenario = load_scenario(args.scenario)
    kwargs: dict[str, Any] = {}
    if args.max_steps is not None:
        kwargs["max_steps"] = args.max_steps
    with progress_bar("montecarlo", enabled=not args.quiet, stream=err) as update:
        res = montecarlo(scenario, samples_per_cell=args.samples, seed=args.seed, progress=update, **kwargs)
    if args.json:
        out.write(json.dumps(res.to_dict(), indent=2, allow_nan=False) + "\n")
    else:
        out.write(_mc_text(args.scenario, scenario, res))
    return EXIT_OK


# ---------------------------------------------------------------------------
# verify
# ---------------------------------------------------------------------------


def _verify_text(path: str, scenario: Scenario, res: Any, report: str, html: str | None = None,
                 mc: Any = None) -> str:
    free = len(scenario.free_cells())
    unsafe, safe, und = res.unsafe_cells(), res.safe_cells(), res.undecided_cells()
    name = f" ({scenario.name})" if scenario.name else ""
    st = res.settings
    band = res.band()
    lines = [
        f"scenario:  {path}{name}: {scenario.nx} x {scenario.ny} cells, "
        f"d = {exact_text(scenario.d)} m, r = {exact_text(scenario.r)} m, "
        f"tie = {scenario.tie.value}, outside = {scenario.outside.value}",
        f"boxes:     {st.s_boxes} x {st.heading_boxes} per border ({band['box_width_m']:.4g} m x "
        f"{math.degrees(band['box_height_rad']):.4g} deg), {st.line_boxes} segments per exact-heading line",
        f"unsafe:    {len(unsafe)} of {free} free cells (each with a witness confirmed by simulation)",
        f"safe:      {len(safe)} of {free} free cells (proved)",
    ]
    if und:
        lines.append(f"undecided: {len(und)} free cells (neither proved; not safe) -- a smaller --tol may decide them")
    lines.append(f"time:      {res.seconds['total']:.1f} s")
    lines.append("")
    lines.append("map (north at the top, row j on the left):")
    lines.extend(render_map(scenario, res.cell_status))
    lines.append("legend: X unsafe (proved), . safe (proved), ? undecided, # obstacle, G goal")
    lines.append("")
    if mc is not None:
        missed = [c for c in unsafe if not mc.unsafe[c[1], c[0]]]
        lines.append(f"sampling:  Monte Carlo ({mc.samples_per_cell} per free cell, seed {mc.seed}) found "
                     f"{len(mc.unsafe_cells())} unsafe cells and missed {len(missed)} of the {len(unsafe)} proved unsafe")
    lines.append(f"report:    {report}")
    if html is not None:
        lines.append(f"html:      {html} (figures in {str(Path(html).parent / 'figures')})")
    return "\n".join(lines) + "\n"


def run_verify(scenario: Scenario, tol: float | None, *, label: str, quiet: bool, err: TextIO,
               workers: int | None = None, **settings):
    """``verify`` with the settings of ``--tol`` (and ``settings``), behind a progress bar on ``err``."""
    from .verify import VerifySettings, verify

    st = VerifySettings.from_tolerance(tol, **settings) if tol is not None else VerifySettings(**settings)
    with progress_bar(label, enabled=not quiet, stream=err) as update:
        return verify(scenario, st, progress=lambda stage, done, total: update(done, total), workers=workers)


def _cmd_verify(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    scenario = load_scenario(args.scenario)
    kw: dict[str, Any] = {"seed": args.seed}
    if args.samples is not None:
        kw["samples_per_cell"] = args.samples
    outdir = Path(args.out)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output directory {str(outdir)!r}: {exc.strerror}") from None
    res = run_verify(scenario, args.tol, label="verify", quiet=args.quiet, err=err, workers=args.workers, **kw)
    report = outdir / "report.json"
    res.to_json(report, scenario_path=args.scenario)
    from .certify import write as write_certificate

    cert = write_certificate(res, outdir / "certificate.json")
    html, mc = None, None
    if not args.no_html:
        from .report import write_report

        if args.mc_samples:
            from .montecarlo import montecarlo

            with progress_bar("montecarlo", enabled=not args.quiet, stream=err) as update:
                mc = montecarlo(scenario, samples_per_cell=args.mc_samples, seed=args.mc_seed, progress=update)
        with progress_bar("report", enabled=not args.quiet, stream=err) as update:
            html = str(write_report(res, outdir, scenario_path=args.scenario, montecarlo=mc, json_path=report,
                                    progress=lambda stage, done, total: update(done, total)))
    out.write(_verify_text(args.scenario, scenario, res, str(report), html, mc))
    out.write(f"certificate: {outdir / 'certificate.json'} ({cert['cover_parts']} cover parts; "
              f"{cert['safe_claims_withheld']} safe claims withheld as undecided)\n")
    if args.fail_on_unsafe and (res.unsafe_cells() or res.undecided_cells()):
        return 1
    return EXIT_OK


# ---------------------------------------------------------------------------
# check (self-contained: the parser and the command)
# ---------------------------------------------------------------------------


def _add_check_parser(sub) -> None:
    chk = sub.add_parser(
        "check",
        help="re-check a certificate written by verify, independently of the verifier",
        description="Re-check every claim of DIR/certificate.json (docs/certificate.md) with the independent "
                    "checker: exit 0 when every claim is confirmed, 1 when one is rejected, 2 on bad input.",
    )
    chk.add_argument("certificate", metavar="CERTIFICATE", help="certificate.json written by vfexact verify --out")
    chk.add_argument("--scenario", metavar="FILE", default=None,
                     help="refuse the certificate unless it is for this scenario")
    chk.set_defaults(run=_cmd_check)


def _cmd_check(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from .check import check

    return check(args.certificate, args.scenario, out=out, err=err)


# ---------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``vfexact`` command with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    0: the command ran.  2: bad input — a :class:`~vfexact.errors.VfexactError`
    (scenario refused, file unreadable, argument out of range) or a bad
    command-line argument — reported as one line on standard error.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or an argument error
        if exc.code is None:
            return EXIT_OK
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    out, err = sys.stdout, sys.stderr
    try:
        return args.run(args, out, err)
    except VfexactError as exc:
        err.write(f"vfexact {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        err.write("vfexact: interrupted\n")
        return 130
    except BrokenPipeError:
        # the reader of standard output went away (e.g. `| head`): stop quietly
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 1
