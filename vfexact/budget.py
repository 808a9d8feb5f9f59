"""Time and memory budgets of a run: a run that would exceed one stops cleanly.

A :class:`Budget` is checked at the points where a long computation can stop without losing
soundness (between propagation rounds, between the crossings the follower steps, between the
verifier's stages).  Once exceeded it stays exceeded, and it records where and why, so that the
result can say so.  What a stopped run has not proved stays undecided: nothing is called safe
because the run stopped.

The deadline is a wall-clock time (``time.time()``), so forked worker processes that inherit the
budget stop at the same moment as the parent.  Memory is the resident set size of the process that
checks (each worker checks its own), read from ``/proc`` where it exists, else the peak from
``resource``.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

__all__ = ["Budget", "BudgetStop", "resident_mb"]

#: how often the resident set size is read (seconds): reading /proc costs a system call
_MEMORY_EVERY = 0.25


def resident_mb() -> float:
    """The resident set size of this process in MB (10^6 bytes)."""
    try:
        with open("/proc/self/statm", "rb") as fh:
            pages = int(fh.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError, AttributeError):  # pragma: no cover - not Linux
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6


@dataclass(frozen=True)
class BudgetStop:
    """Why and where a run stopped: ``reason`` (``"time"`` or ``"memory"``), the ``stage`` it was in,
    the seconds since the start and the resident memory in MB when it stopped."""

    reason: str
    stage: str
    seconds: float
    memory_mb: float

    def message(self, max_seconds: float | None, max_memory_mb: float | None) -> str:
        if self.reason == "time":
            what = f"the time budget of {max_seconds:g} s"
        else:
            what = f"the memory budget of {max_memory_mb:g} MB ({self.memory_mb:.0f} MB in use)"
        return f"stopped during {self.stage} after {self.seconds:.1f} s: {what} was reached"

    def to_dict(self) -> dict:
        return {"reason": self.reason, "stage": self.stage, "seconds": self.seconds, "memory_mb": self.memory_mb}


@dataclass
class Budget:
    """``max_seconds`` of wall time from ``start`` and ``max_memory_mb`` of resident memory per process
    (``None``: unbounded)."""

    max_seconds: float | None = None
    max_memory_mb: float | None = None
    start: float = field(default_factory=time.time)
    stop: BudgetStop | None = None
    _next_memory: float = 0.0

    @property
    def deadline(self) -> float:
        return self.start + self.max_seconds if self.max_seconds is not None else math.inf

    def exceeded(self, stage: str) -> bool:
        """True once the budget is exceeded (and from then on); the first call that finds it so
        records ``stage``."""
        if self.stop is not None:
            return True
        now = time.time()
        if now > self.deadline:
            self.stop = BudgetStop("time", stage, now - self.start, resident_mb())
            return True
        if self.max_memory_mb is not None and now >= self._next_memory:
            self._next_memory = now + _MEMORY_EVERY
            mem = resident_mb()
            if mem > self.max_memory_mb:
                self.stop = BudgetStop("memory", stage, now - self.start, mem)
                return True
        return False

    def message(self) -> str | None:
        return None if self.stop is None else self.stop.message(self.max_seconds, self.max_memory_mb)
