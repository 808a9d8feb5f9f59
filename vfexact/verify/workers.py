"""The classification and the simulations split over forked worker processes (:mod:`.pool`)."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..scenario import Scenario

from .follower import Follower
from .pool import _FORKED, _open_pool

if TYPE_CHECKING:
    from .propagation import Propagator


#: fewest points (classify) and simulations worth sending to a worker process
_MIN_CHUNK_POINTS = 4096
_MIN_CHUNK_SIMULATIONS = 16


def _simulate_jobs(sc: Scenario, jobs: list) -> list:
    """The 50-digit trajectories of witness candidates ``(k, x, y, th, exact, on_border)`` (from the
    exact heading ``exact`` in degrees where it is given, else from ``th`` in radians)."""
    from ..sim import simulate

    return [simulate(sc, x, y, theta_deg=exact, digits=50) if exact is not None else simulate(sc, x, y, th, digits=50)
            for (_, x, y, th, exact, _) in jobs]


def _pool_simulate(jobs):
    return _simulate_jobs(_FORKED["prop"].L.sc, jobs)


def _pool_classify(points, max_crossings: int):
    return Follower(_FORKED["prop"]).classify(points, max_crossings)


def _classify_set_rows(F: "Follower", rows: np.ndarray, max_crossings: int) -> np.ndarray:
    """:meth:`Follower.classify_sets` of rows ``(bid, s_lo, s_hi, h_lo, h_hi, hidx)``: per row its
    verdict code and its work (:meth:`Follower.follow`), as an ``(n, 2)`` array."""
    work = np.zeros(len(rows), dtype=np.int64)
    codes = F.classify_sets(rows[:, 0].astype(np.int64), rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4],
                            rows[:, 5].astype(np.int64), max_crossings, work)
    return np.column_stack([codes, work])


def _pool_classify_sets(rows, max_crossings: int):
    return _classify_set_rows(Follower(_FORKED["prop"]), rows, max_crossings)


def _interleaved(P: Propagator, items, workers: int, min_chunk: int, here: Callable, there: Callable) -> list:
    """``here(items)``, one result per item, or with at least ``2 * min_chunk`` items and two workers
    the same results from ``there`` (a module-level function of one chunk) on the interleaved chunks
    ``items[w::n]`` in ``n`` forked processes.  Every item's result is independent of the others, so
    the split does not change them; interleaved, every worker gets a share of every cell's items."""
    n = min(workers, len(items) // min_chunk)
    with _open_pool(P, n) as pool:
        if pool is None:
            return list(here(items))
        res = pool.map(there, [items[w::n] for w in range(n)])
    out = [None] * len(items)
    for w in range(n):
        out[w::n] = list(res[w])
    return out


_MIN_CHUNK_SETS = 256


def _classify_parallel(P: Propagator, F: "Follower", pts: np.ndarray, max_crossings: int, workers: int) -> np.ndarray:
    """``F.classify(pts)``, split over ``workers`` forked processes when there are enough points."""
    if not len(pts):
        return np.zeros(0, dtype=np.int64)
    return np.asarray(_interleaved(P, pts, workers, _MIN_CHUNK_POINTS, lambda p: F.classify(p, max_crossings),
                                   functools.partial(_pool_classify, max_crossings=max_crossings)), dtype=np.int64)


def _simulate_parallel(P: Propagator, jobs: list, workers: int) -> list:
    """:func:`_simulate_jobs`, split over ``workers`` forked processes when there are enough jobs."""
    return _interleaved(P, jobs, workers, _MIN_CHUNK_SIMULATIONS, lambda j: _simulate_jobs(P.L.sc, j), _pool_simulate)
