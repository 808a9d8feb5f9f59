"""Progress display for long command-line runs.

One function, :func:`progress_bar`, gives a long computation a callback
``update(done, total)`` to call as it goes.  What the user sees:

* nothing when ``enabled`` is false (``--quiet``) or the stream (standard
  error by default) is not a terminal, so pipes, logs and CI stay clean;
* nothing for runs that finish within ``delay`` seconds;
* otherwise a bar drawn with ``rich`` when it is installed (the ``progress``
  extra), else a single ``\\r``-rewritten percentage line.

The display never goes to standard output, so it cannot mix with reports.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import Callable, Iterator, TextIO

__all__ = ["progress_bar", "ProgressCallback"]

ProgressCallback = Callable[[int, int], None]


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class _Line:
    """A ``\\r`` percentage line: ``label:  42.0% (420/1000)``."""

    def __init__(self, stream: TextIO, label: str):
        self.stream = stream
        self.label = label
        self.shown = False
        self.last = ""

    def update(self, done: int, total: int) -> None:
        pct = 100.0 * done / total if total > 0 else 100.0
        text = f"\r{self.label}: {pct:5.1f}% ({done}/{total})"
        if text != self.last:
            self.stream.write(text)
            self.stream.flush()
            self.last = text
            self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


class _Rich:
    """A rich progress bar on ``stream``."""

    def __init__(self, stream: TextIO, label: str):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.percentage:>5.1f}%"),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=Console(file=stream),
            transient=False,
        )
        self.label = label
        self.task = None

    def update(self, done: int, total: int) -> None:
        if self.task is None:
            self.progress.start()
            self.task = self.progress.add_task(self.label, total=total)
        self.progress.update(self.task, completed=done, total=total)

    def close(self) -> None:
        if self.task is not None:
            self.progress.stop()


def _make_display(stream: TextIO, label: str, use_rich: bool):
    if use_rich:
        try:
            return _Rich(stream, label)
        except ImportError:
            pass
    return _Line(stream, label)


@contextmanager
def progress_bar(
    label: str,
    *,
    enabled: bool = True,
    stream: TextIO | None = None,
    delay: float = 0.5,
    use_rich: bool = True,
) -> Iterator[ProgressCallback]:
    """Yield a callback ``update(done, total)`` that shows progress on ``stream``.

    Parameters
    ----------
    label:
        Text in front of the bar, e.g. ``"montecarlo"``.
    enabled:
        False (``--quiet``) shows nothing.
    stream:
        Where to draw; standard error by default.  Nothing is drawn unless it
        is a terminal.
    delay:
        Seconds from entering the context before anything is drawn, so short
        runs stay silent.
    use_rich:
        Draw with ``rich`` when it can be imported; the plain line otherwise.

    The callback is always safe to call; on leaving the context the display
    is finished with a newline (only if anything was drawn).
    """
    out = sys.stderr if stream is None else stream
    if not enabled or not _is_terminal(out):
        yield lambda done, total: None
        return
    start = time.monotonic()
    display = None

    def update(done: int, total: int) -> None:
        nonlocal display
        if display is None:
            if time.monotonic() - start < delay:
                return
            display = _make_display(out, label, use_rich)
        display.update(done, total)

    try:
        yield update
    finally:
        if display is not None:
            display.close()
