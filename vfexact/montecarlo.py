"""Monte Carlo baseline: uniform random configurations in every free cell.

For each free cell, ``samples_per_cell`` configurations ``(x, y, θ)`` are
drawn uniformly from the cell times the circle of headings, and each is
followed to its end with the vectorised engine (:mod:`vfexact.vecsim`, the
reference simulator's rules in float64).  Per cell the result counts the
unsafe samples and keeps the first unsafe one as evidence.

Sampling finds unsafe cells; it never proves a cell safe.  Samples whose
trajectory exhausts the step budget are counted apart (``budget``), never as
safe.

Reproducibility: the samples of cell ``(i, j)`` come from
``numpy.random.default_rng(SeedSequence([seed, i, j]))`` — the same seed
gives the same samples in every cell, however the work is chunked.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError
from .scenario import Scenario
from .vecsim import BUDGET, OBSTACLE, cell_tables, run

__all__ = ["MonteCarloResult", "montecarlo", "cell_samples"]

SCHEMA = "vfexact.montecarlo/1"


def cell_samples(scenario: Scenario, i: int, j: int, n: int, seed: int) -> np.ndarray:
    """The ``(n, 3)`` array of samples ``(x, y, θ)`` Monte Carlo draws in cell ``(i, j)``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, i, j]))
    u = rng.random((n, 3))
    d = float(scenario.d)
    out = np.empty((n, 3))
    out[:, 0] = (i + u[:, 0]) * d
    out[:, 1] = (j + u[:, 1]) * d
    out[:, 2] = u[:, 2] * (2.0 * math.pi)
    return out


@dataclass(frozen=True)
class MonteCarloResult:
    """Per-cell counts of a Monte Carlo run.

    ``unsafe[j, i]`` and ``budget[j, i]`` count the samples of cell ``(i, j)``
    that reached the obstacle and that exhausted the step budget (arrays of
    shape ``(ny, nx)``, zero outside free cells).  ``evidence[(i, j)]`` is the
    first unsafe sample ``(x, y, θ)`` of each cell with one.
    """

    scenario_name: str | None
    nx: int
    ny: int
    samples_per_cell: int
    seed: int
    max_steps: int
    free: np.ndarray
    unsafe: np.ndarray
    budget: np.ndarray
    evidence: dict[tuple[int, int], tuple[float, float, float]]
    seconds: float
    trajectories: int = field(default=0)
    # how the vectorised engine compared exact headings (vecsim: "int64", or "python-int" when the
    # commands have too many decimal places for 64-bit integers)
    exact_arithmetic: str = field(default="int64")

    def unsafe_cells(self) -> list[tuple[int, int]]:
        """Cells with at least one unsafe sample, as ``(i, j)`` in row order from the south-west."""
        js, is_ = np.nonzero(self.unsafe)
        return sorted(((int(i), int(j)) for i, j in zip(is_, js)), key=lambda c: (c[1], c[0]))

    def cell_status(self, i: int, j: int) -> str:
        """``"unsafe"`` (an unsafe sample was found), ``"undecided"`` (none found, but
        some samples exhausted the budget), ``"no unsafe sample"``, or the cell kind."""
        if not self.free[j, i]:
            return "not free"
        if self.unsafe[j, i]:
            return "unsafe"
        if self.budget[j, i]:
            return "undecided"
        return "no unsafe sample"

    @property
    def throughput(self) -> float:
        """Trajectories per second of wall time."""
        return self.trajectories / self.seconds if self.seconds > 0 else float("inf")

    def to_dict(self) -> dict:
        """JSON-ready summary (schema ``vfexact.montecarlo/1``)."""
        cells = []
        for j in range(self.ny):
            for i in range(self.nx):
                if not self.free[j, i]:
                    continue
                entry = {
                    "cell": [i, j],
                    "unsafe_samples": int(self.unsafe[j, i]),
                    "budget_samples": int(self.budget[j, i]),
                }
                if (i, j) in self.evidence:
                    x, y, th = self.evidence[(i, j)]
                    entry["evidence"] = {"x": x, "y": y, "theta": th, "theta_deg": math.degrees(th)}
                cells.append(entry)
        return {
            "schema": SCHEMA,
            "scenario": self.scenario_name,
            "samples_per_cell": self.samples_per_cell,
            "seed": self.seed,
            "max_steps": self.max_steps,
            "free_cells": int(self.free.sum()),
            "trajectories": self.trajectories,
            "exact_arithmetic": self.exact_arithmetic,
            "unsafe_cells": [list(c) for c in self.unsafe_cells()],
            "cells": cells,
        }


def _require_int(name: str, value, low: int, what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InputError(f"{name} must be {what}, got {value!r}")


def montecarlo(
    scenario: Scenario,
    samples_per_cell: int,
    seed: int,
    *,
    max_steps: int = 10_000,
    chunk: int = 200_000,
    progress: Callable[[int, int], None] | None = None,
) -> MonteCarloResult:
    """Run the Monte Carlo baseline.

    Parameters
    ----------
    scenario:
        The scenario.
    samples_per_cell:
        Number of uniform samples in each free cell (>= 1).
    seed:
        Integer seed (>= 0); the run is reproducible from it.
    max_steps:
        Cell passages allowed per trajectory before it counts as ``budget``.
    chunk:
        Samples processed together (memory bound; results do not depend on it).
    progress:
        Called as ``progress(done, total)`` (samples) after each chunk.
    """
    _require_int("samples_per_cell", samples_per_cell, 1, "a positive integer")
    _require_int("seed", seed, 0, "a non-negative integer")
    _require_int("max_steps", max_steps, 1, "a positive integer")
    t0 = time.perf_counter()
    tb = cell_tables(scenario)
    cells = scenario.free_cells()
    n = samples_per_cell
    total = len(cells) * n
    free = np.zeros((scenario.ny, scenario.nx), dtype=bool)
    unsafe = np.zeros((scenario.ny, scenario.nx), dtype=np.int64)
    budget = np.zeros((scenario.ny, scenario.nx), dtype=np.int64)
    evidence: dict[tuple[int, int], tuple[float, float, float]] = {}
    per_chunk = max(1, chunk // n)
    done = 0
    for c0 in range(0, len(cells), per_chunk):
        part = cells[c0 : c0 + per_chunk]
        pts = np.concatenate([cell_samples(scenario, i, j, n, seed) for (i, j) in part])
        ci = np.repeat(np.array([c[0] for c in part], dtype=np.int64), n)
        cj = np.repeat(np.array([c[1] for c in part], dtype=np.int64), n)
        codes = run(scenario, ci, cj, pts[:, 0], pts[:, 1], pts[:, 2], max_steps=max_steps, tables=tb)
        codes = codes.reshape(len(part), n)
        for k, (i, j) in enumerate(part):
            free[j, i] = True
            row = codes[k]
            bad = np.nonzero(row == OBSTACLE)[0]
            unsafe[j, i] = len(bad)
            budget[j, i] = int((row == BUDGET).sum())
            if len(bad):
                x, y, th = pts[k * n + bad[0]]
                evidence[(i, j)] = (float(x), float(y), float(th))
        done += len(part) * n
        if progress is not None:
            progress(done, total)
    seconds = time.perf_counter() - t0
    return MonteCarloResult(
        scenario.name, scenario.nx, scenario.ny, n, seed, max_steps, free, unsafe, budget,
        evidence, seconds, trajectories=total, exact_arithmetic=tb.exact_arithmetic,
    )
