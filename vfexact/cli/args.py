"""What every subcommand shares: argument types, the parser class, exit codes and error handling.

Argument types raise :class:`argparse.ArgumentTypeError`, which argparse
turns into one usage line and exit status 2.  :func:`reports_errors` wraps a
subcommand's ``run(args, out, err)`` so that a
:class:`~vfexact.errors.VfexactError` becomes one line
``vfexact COMMAND: error: MESSAGE`` on ``err`` and exit status 2.
"""

from __future__ import annotations

import argparse
import decimal
import functools
import math
import sys
from pathlib import Path
from typing import Callable, TextIO

from ..errors import InputError, VfexactError

__all__ = [
    "EXIT_OK",
    "EXIT_FOUND",
    "EXIT_BAD_INPUT",
    "EXIT_STOPPED",
    "Parser",
    "decimal_text",
    "positive_decimal",
    "non_negative_decimal",
    "int_at_least",
    "positive_int",
    "non_negative_int",
    "digits",
    "tolerance",
    "positive_number",
    "sample_list",
    "reports_errors",
    "make_dir",
    "add_progress_options",
    "progress_display",
]

EXIT_OK = 0
#: ``--fail-on-unsafe`` / ``--fail-on-missed``: the command ran and found what the option asks about.
EXIT_FOUND = 1
EXIT_BAD_INPUT = 2
#: verify reached its time or memory budget (--max-seconds, --max-memory): its report is partial
EXIT_STOPPED = 3

# Numbers on the command line are decimals; more digits than this after the
# point (or an exponent this large) is refused rather than expanded exactly.
MAX_EXPONENT = 1000

RunFunction = Callable[[argparse.Namespace, TextIO, TextIO], int]


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors name the subcommand and exit with status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


# ---------------------------------------------------------------------------
# argument types
# ---------------------------------------------------------------------------


def decimal_text(text: str) -> str:
    """A finite decimal number such as ``90``, ``-22.5`` or ``1e2``; returned stripped, as text."""
    try:
        value = decimal.Decimal(text.strip())
    except decimal.InvalidOperation:
        raise argparse.ArgumentTypeError(f"expected a decimal number, got {text!r}") from None
    if not value.is_finite():
        raise argparse.ArgumentTypeError(f"expected a finite decimal number, got {text!r}")
    exponent = value.as_tuple().exponent
    assert isinstance(exponent, int)
    if abs(exponent) > MAX_EXPONENT:
        raise argparse.ArgumentTypeError(
            f"expected a decimal number with an exponent of at most {MAX_EXPONENT} in size, got {text!r}"
        )
    return text.strip()


def positive_decimal(text: str) -> str:
    """A decimal number > 0, as text."""
    text = decimal_text(text)
    if decimal.Decimal(text) <= 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return text


def non_negative_decimal(text: str) -> str:
    """A decimal number >= 0, as text."""
    text = decimal_text(text)
    if decimal.Decimal(text) < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return text


def int_at_least(low: int, what: str) -> Callable[[str], int]:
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


positive_int = int_at_least(1, "a positive integer")
non_negative_int = int_at_least(0, "a non-negative integer")
digits = int_at_least(10, "an integer >= 10")


def tolerance(text: str) -> float:
    """``--tol``: a number in (0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}") from None
    if not (0 < v <= 1):
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text!r}")
    return v


def positive_number(what: str) -> Callable[[str], float]:
    """An argparse type: a finite float > 0, refused with "expected {what}"."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v

    return parse


def sample_list(text: str) -> list[int]:
    """``10,100,1000``: positive integers, distinct."""
    out = []
    for t in (t.strip() for t in text.split(",")):
        try:
            v = int(t)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"expected comma-separated positive integers, got {text!r}")
        out.append(v)
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"sample counts must be distinct, got {text!r}")
    return out


# ---------------------------------------------------------------------------
# errors and output directories
# ---------------------------------------------------------------------------


def reports_errors(command: str) -> Callable[[RunFunction], RunFunction]:
    """Decorate a subcommand's ``run``: a VfexactError becomes one line on ``err`` and exit status 2."""

    def wrap(run: RunFunction) -> RunFunction:
        @functools.wraps(run)
        def wrapped(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
            try:
                return run(args, out, err)
            except VfexactError as exc:
                err.write(f"vfexact {command}: error: {exc}\n")
                return EXIT_BAD_INPUT

        return wrapped

    return wrap


def make_dir(path: str | Path) -> Path:
    """Create the output directory ``path`` (and its parents); InputError when that fails."""
    outdir = Path(path)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output directory {str(outdir)!r}: {exc.strerror}") from None
    return outdir


# ---------------------------------------------------------------------------
# progress options
# ---------------------------------------------------------------------------


def add_from_option(p: argparse.ArgumentParser, what: str = "") -> None:
    """``--from DIR``: reuse the verification a ``vfexact verify --out DIR`` saved, instead of verifying again."""
    p.add_argument("--from", dest="from_dir", default=None, metavar="DIR",
                   help="reuse the finished verification in DIR (written by vfexact verify --out DIR as "
                        "DIR/verification.npz) instead of verifying the scenario again; refused when it is of "
                        f"another scenario{what}")


def add_progress_options(p: argparse.ArgumentParser) -> None:
    """``--progress [MODE]`` and ``--quiet`` (no display), on standard error."""
    from ..progress import MODES

    p.add_argument("--progress", nargs="?", const="plain", default="auto", choices=MODES, metavar="MODE",
                   help="progress on standard error: auto (default: bars on a terminal, plain timestamped lines "
                        "otherwise, nothing for runs under 2 s), plain (timestamped lines, for logs; the "
                        "default of a bare --progress), bar, none. Write --progress=MODE, or a bare --progress "
                        "after the positional arguments")
    p.add_argument("--quiet", action="store_true", help="no progress display (the same as --progress none)")


def progress_display(args: argparse.Namespace, label: str, err: TextIO):
    """The run's :class:`~vfexact.progress.RunDisplay` from ``--progress`` / ``--quiet``."""
    from ..progress import RunDisplay

    mode = "none" if getattr(args, "quiet", False) else getattr(args, "progress", "auto")
    return RunDisplay(label, mode, stream=err)
