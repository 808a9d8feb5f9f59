"""Errors of small scripts (``examples/*.py``) reported the way the ``vfexact`` command reports them.

:func:`run_main` runs a script's ``main(argv)`` and turns what a user can
cause into one line on standard error and an exit status, never a
traceback:

* a refusal of bad input (:class:`~vfexact.errors.VfexactError`: a file that
  is not what the script reads, an argument out of range) — ``PROG: error:
  MESSAGE``, exit status 2;
* a file that cannot be read or written (``OSError``: missing, a directory,
  no permission) — ``PROG: error: cannot use 'FILE': REASON``, exit status 2;
* a closed pipe on standard output (``script | head``) — nothing more is
  written, exit status :data:`EXIT_PIPE` (1); the ``vfexact`` command stops
  the same way with the same helper (:func:`quiet_closed_stdout`);
* Ctrl-C — ``PROG: interrupted``, exit status 130.

Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Callable, Sequence

from .errors import VfexactError

__all__ = ["run_main", "quiet_closed_stdout", "EXIT_BAD_INPUT", "EXIT_PIPE"]

#: Exit status of bad input: a file that is not what was expected, an argument out of range.
EXIT_BAD_INPUT = 2
#: Exit status when the reader of standard output went away (``| head``).
EXIT_PIPE = 1


def quiet_closed_stdout() -> None:
    """After a ``BrokenPipeError`` on standard output: point it at ``os.devnull``, so that flushing what is
    left at exit does not fail again (and Python prints no "Exception ignored" message)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def run_main(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None = None,
             prog: str | None = None) -> int:
    """Run ``main(argv)`` and return its exit status, with user errors as one line on stderr."""
    prog = prog or Path(sys.argv[0]).name
    try:
        status = main(argv)
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        quiet_closed_stdout()
        return EXIT_PIPE
    except VfexactError as exc:
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except OSError as exc:
        reason = exc.strerror or str(exc)
        where = f"cannot use {str(exc.filename)!r}: " if exc.filename else ""
        sys.stderr.write(f"{prog}: error: {where}{reason}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        return 130
