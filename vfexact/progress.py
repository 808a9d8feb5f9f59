"""Progress display for long command-line runs.

:class:`RunDisplay` is the one display of a whole run: it takes the events
``(stage, done, total)`` that :func:`vfexact.verify.verify` and the other long
computations report, names each stage for people (propagation, samples,
proofs, Monte Carlo, report figures) with its counts, elapsed time and an
estimate of the time left, and draws them

* as bars, one line per stage, with ``rich`` on a terminal (``mode="bar"``;
  without rich, one ``\\r``-rewritten line per stage);
* as plain timestamped lines for logs and CI (``mode="plain"``), at most one
  line per stage every ``interval`` seconds plus each stage's last state;
* not at all (``mode="none"``).

``mode="auto"`` is bars on a terminal and plain lines otherwise; in both, a
run that finishes within ``delay`` seconds shows nothing.

:func:`progress_bar`, the older single-bar display, gives a computation a
callback ``update(done, total)``.  What the user sees:

* nothing when ``enabled`` is false (``--quiet``) or the stream (standard
  error by default) is not a terminal, so pipes, logs and CI stay clean;
* nothing for runs that finish within ``delay`` seconds;
* otherwise a bar drawn with ``rich`` when it is installed (the ``progress``
  extra), else a single ``\\r``-rewritten percentage line.

The display never goes to standard output, so it cannot mix with reports.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from datetime import datetime, timezone
from contextlib import contextmanager
from typing import Any, Callable, Iterator, TextIO

__all__ = ["progress_bar", "ProgressCallback", "RunDisplay", "MODES", "stage_name"]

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


# ---------------------------------------------------------------------------
# one display per run
# ---------------------------------------------------------------------------

#: Values of ``--progress``: ``auto`` (bars on a terminal, plain lines otherwise), ``plain``, ``bar``, ``none``.
MODES = ("auto", "plain", "bar", "none")


def stage_name(stage: str) -> tuple[str, str]:
    """A reported stage as people read it, and the unit of its counts.

    ``"propagate (outer)"`` is ``("propagation, outer sets", "cells")``,
    ``"classify samples"`` ``("samples", "samples")``, ``"prove cells (round
    2)"`` ``("proofs, round 2", "sets")``, ``"figures"`` ``("report
    figures", "figures")``; any other stage keeps its name, without a unit.
    """
    if stage.startswith("propagate (") and stage.endswith(")"):
        return f"propagation, {stage[len('propagate ('):-1]} sets", "cells"
    if stage == "classify samples":
        return "samples", "samples"
    if stage.startswith("prove cells (") and stage.endswith(")"):
        return f"proofs, {stage[len('prove cells ('):-1]}", "sets"
    if stage == "figures":
        return "report figures", "figures"
    if stage == "witnesses":
        return "witnesses", "cells"
    return stage, ""


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    m, s = divmod(s, 60)
    if m < 60:
        return f"{m} min {s:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


class _Stage:
    def __init__(self, name: str, unit: str, now: float):
        self.name = name
        self.unit = unit
        self.start = now
        self.done = 0
        self.total = 0
        self.printed_at: float | None = None
        self.printed: tuple[int, int] | None = None
        self.task: Any = None

    def eta(self, now: float) -> float | None:
        """Seconds left at the stage's mean rate so far (None before any progress)."""
        if self.done <= 0 or self.total <= 0 or self.done >= self.total:
            return None
        rate = self.done / max(now - self.start, 1e-9)
        return (self.total - self.done) / rate

    def counts(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        pct = 100.0 * self.done / self.total if self.total > 0 else 100.0
        return f"{self.done}/{self.total}{unit} ({pct:.0f}%)"


class RunDisplay:
    """The progress display of one run; call it as ``display(stage, done, total)``.

    Parameters
    ----------
    label:
        What runs, e.g. ``"verify"``: the prefix of plain lines.
    mode:
        One of :data:`MODES`.
    stream:
        Where to draw (standard error by default); never standard output.
    delay:
        Seconds from the start of the run before anything is shown (short
        runs stay silent).  Default 0.5 for bars, 2 for plain lines in
        ``auto`` mode, 0 for an explicit ``mode="plain"``.
    interval:
        Plain lines: at most one line per stage every this many seconds,
        besides the stage's first and last state.
    heartbeat:
        Plain lines: when nothing was reported for this many seconds (a
        stage that reports no counts), a line says the run is still working;
        ``None`` for none.
    use_rich:
        Bars with rich when it can be imported.
    clock, wallclock:
        The monotonic clock for rates and the clock of the timestamps
        (replaceable in tests).

    Use it as a context manager: leaving it closes the display, and a stage
    whose last state was not shown yet is shown then.  :meth:`stage` gives a
    two-argument callback ``update(done, total)`` for one named stage.
    """

    def __init__(
        self,
        label: str,
        mode: str = "auto",
        *,
        stream: TextIO | None = None,
        delay: float | None = None,
        interval: float = 10.0,
        heartbeat: float | None = 60.0,
        use_rich: bool = True,
        clock: Callable[[], float] = time.monotonic,
        wallclock: Callable[[], datetime] = lambda: datetime.now(timezone.utc),
    ):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        if mode == "auto":
            mode = "bar" if _is_terminal(self.stream) else "plain"
            default_delay = 0.5 if mode == "bar" else 2.0
        else:
            default_delay = 0.5 if mode == "bar" else 0.0
        self.mode = mode
        self.delay = default_delay if delay is None else delay
        self.interval = interval
        self.use_rich = use_rich
        self.clock = clock
        self.wallclock = wallclock
        self.t0 = clock()
        self.last_event = self.t0
        self.current: _Stage | None = None
        self.shown = False
        self._rich: Any = None
        self._line_open = False
        self._lock = threading.RLock()
        self._last_line = self.t0
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None
        if self.mode == "plain" and heartbeat is not None:
            self.heartbeat = heartbeat
            self._beat = threading.Thread(target=self._beating, name="vfexact-progress", daemon=True)
            self._beat.start()

    def _beating(self) -> None:
        while not self._stop.wait(min(1.0, self.heartbeat)):
            with self._lock:
                now = self.clock()
                st = self.current
                if st is None or not self.shown or now - self._last_line < self.heartbeat:
                    continue
                stamp = self.wallclock().strftime("%Y-%m-%dT%H:%M:%SZ")
                self.stream.write(f"{stamp} {self.label}: still working after {st.name} "
                                  f"({_duration(now - self.last_event)} since the last report, "
                                  f"{_duration(now - self.t0)} in all)\n")
                self.stream.flush()
                self._last_line = now

    # -- the callbacks
    def __call__(self, stage: str, done: int, total: int) -> None:
        name, unit = stage_name(stage)
        self.update(name, unit, done, total)

    def stage(self, name: str, unit: str = "") -> Callable[[int, int], None]:
        """A callback ``update(done, total)`` for the stage ``name`` (counts in ``unit``)."""
        return lambda done, total: self.update(name, unit, done, total)

    def update(self, name: str, unit: str, done: int, total: int) -> None:
        if self.mode == "none":
            return
        with self._lock:
            self._update(name, unit, done, total)

    def _update(self, name: str, unit: str, done: int, total: int) -> None:
        now = self.clock()
        st = self.current
        if st is None or st.name != name:
            if st is not None:
                self._finish(st, now)
            # the stage began when the one before it last reported (its first event comes after some work)
            st = self.current = _Stage(name, unit, self.last_event)
        self.last_event = now
        st.done, st.total = int(done), int(total)
        if not self.shown and now - self.t0 < self.delay:
            return
        self.shown = True
        if self.mode == "plain":
            last = st.done >= st.total
            due = st.printed_at is None or now - st.printed_at >= self.interval
            if (due or last) and st.printed != (st.done, st.total):
                self._plain(st, now)
        else:
            self._bar(st, now)

    # -- plain lines
    def _plain(self, st: _Stage, now: float, final: bool = False) -> None:
        stamp = self.wallclock().strftime("%Y-%m-%dT%H:%M:%SZ")
        parts = [f"{stamp} {self.label}: {st.name}: {st.counts()}", f"{_duration(now - st.start)} elapsed"]
        eta = st.eta(now)
        if final or st.done >= st.total:
            parts.append("done")
        elif eta is not None and math.isfinite(eta):
            parts.append(f"ETA {_duration(eta)}")
        self.stream.write(", ".join(parts) + "\n")
        self.stream.flush()
        self._last_line = now
        st.printed_at = now
        st.printed = (st.done, st.total)

    # -- bars
    def _bar(self, st: _Stage, now: float) -> None:
        if self.use_rich and self._rich is None:
            try:
                from rich.console import Console
                from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
            except ImportError:
                self.use_rich = False
            else:
                self._rich = Progress(
                    TextColumn("{task.description}"),
                    BarColumn(),
                    TextColumn("{task.completed}/{task.total} {task.fields[unit]}"),
                    TextColumn("{task.percentage:>5.1f}%"),
                    TimeElapsedColumn(),
                    TextColumn("ETA"),
                    TimeRemainingColumn(),
                    console=Console(file=self.stream),
                )
                self._rich.start()
        if self._rich is not None:
            if st.task is None:
                st.task = self._rich.add_task(f"{self.label}: {st.name}", total=st.total, unit=st.unit)
            self._rich.update(st.task, completed=st.done, total=st.total)
            return
        eta = st.eta(now)
        tail = f", ETA {_duration(eta)}" if eta is not None else ""
        self.stream.write(f"\r{self.label}: {st.name}: {st.counts()}{tail}\x1b[K")
        self.stream.flush()
        self._line_open = True

    # -- ends
    def _finish(self, st: _Stage, now: float) -> None:
        if not self.shown:
            return
        if self.mode == "plain":
            if st.printed != (st.done, st.total):
                self._plain(st, now, final=True)
        elif self._rich is not None:
            if st.task is not None:
                self._rich.update(st.task, completed=st.done, total=st.total)
                self._rich.stop_task(st.task)
        elif self._line_open:
            self.stream.write("\n")
            self.stream.flush()
            self._line_open = False

    def close(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
            self._beat = None
        with self._lock:
            self._close()

    def _close(self) -> None:
        if self.current is not None:
            self._finish(self.current, self.clock())
            self.current = None
        if self._rich is not None:
            self._rich.stop()
            self._rich = None

    def __enter__(self) -> "RunDisplay":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
