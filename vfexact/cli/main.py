"""The ``vfexact`` command: the parser of every subcommand and the entry point :func:`main`."""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from .. import __version__
from ..errors import VfexactError
from ..script_errors import EXIT_PIPE, quiet_closed_stdout
from . import check, compare_mc, compare_raster, export, montecarlo, plan, raster, simulate, verify
from .args import EXIT_BAD_INPUT, EXIT_OK, Parser

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: The subcommands in the order ``--help`` lists them; each module has ``add_cli(sub)`` and ``run``.
SUBCOMMANDS = (simulate, montecarlo, verify, check, raster, plan, compare_raster, compare_mc, export)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``vfexact`` command."""
    parser = Parser(
        prog="vfexact",
        description=(
            "Safety verification of vector-field navigation policies for fixed-wing aircraft: "
            "which configurations (x, y, heading) following a grid of commanded headings "
            "can reach restricted airspace."
        ),
        epilog="Exit status: 0 on success; 1 when check rejects a claim, when --fail-on-unsafe or "
               "--fail-on-missed finds what it looks for, and on a closed output pipe; 2 on bad input (the "
               "message says what and where); 3 when verify stopped at its --max-seconds or --max-memory "
               "budget (its report is partial).",
    )
    parser.add_argument("--version", action="version", version=f"vfexact {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=Parser)
    for module in SUBCOMMANDS:
        module.add_cli(sub)
    return parser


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
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for the report
    try:
        return args.run(args, out, err)
    except VfexactError as exc:  # pragma: no cover - every run reports its own errors
        err.write(f"vfexact {args.command}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        err.write("vfexact: interrupted\n")
        return 130
    except BrokenPipeError:
        # the reader of standard output went away (e.g. `| head`): stop quietly, as the example scripts do
        quiet_closed_stdout()
        return EXIT_PIPE
