"""Forked worker processes for the propagation, the classification and the simulations."""

from __future__ import annotations

import contextlib
import functools
import os
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import InputError
from ..scenario import Scenario

from .follower import Follower

if TYPE_CHECKING:
    from .propagation import Propagator


#: fewest cells (images) or points (classify) worth sending to a worker process
_MIN_CHUNK_CELLS = 8


_MIN_CHUNK_POINTS = 4096


_MIN_CHUNK_SIMULATIONS = 16


#: what forked workers compute with: the parent's propagator, inherited at fork time
_FORKED: dict = {}


def _usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _resolve_workers(workers: int | None, n_items: int, threshold: int = 150) -> int:
    """The number of processes: ``workers`` if given, else ``VFEXACT_WORKERS`` if set, else every
    usable CPU (at most 8) from ``threshold`` items (free cells, points) up and one below."""
    if workers is None:
        env = os.environ.get("VFEXACT_WORKERS")
        if env:
            try:
                workers = int(env)
            except ValueError:
                raise InputError(f"VFEXACT_WORKERS must be a positive integer, got {env!r}") from None
        else:
            # small maps are faster in one process than the fork and the transfer of the results
            return min(_usable_cpus(), 8) if n_items >= threshold else 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    return workers


class Pool:
    """Forked worker processes that see the parent's propagator as it was when they started.

    Only where the ``fork`` start method exists; elsewhere :func:`_open_pool` enters as ``None`` and
    everything runs in the calling process.  Results do not depend on the split: every cell's
    images and every configuration's verdict are computed independently of the others.
    """

    def __init__(self, prop: "Propagator", workers: int):
        import multiprocessing as mp

        _FORKED["prop"] = prop
        self.workers = workers
        self._pool = mp.get_context("fork").Pool(workers)

    def map(self, fn, chunks):
        return self._pool.map(fn, chunks, chunksize=1)

    def imap(self, fn, chunks):
        """Like :meth:`map`, results in order, each as soon as it and those before it are done."""
        return self._pool.imap(fn, chunks, chunksize=1)

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, exc_type, exc, tb):
        # on an error (or an interrupt) the workers are stopped at once, else they finish and exit
        if exc_type is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()
        _FORKED.pop("prop", None)


def _open_pool(prop: "Propagator", workers: int):
    """A :class:`Pool` of ``workers`` processes, or ``contextlib.nullcontext()`` (entered as ``None``)
    for fewer than two or where ``fork`` does not exist."""
    import multiprocessing as mp

    if workers < 2 or "fork" not in mp.get_all_start_methods():
        return contextlib.nullcontext()
    return Pool(prop, workers)


def _pool_images(cells: list[int]):
    P = _FORKED["prop"]
    P.edges, P.counts = {}, {}
    P._images(cells)
    return P.edges, P.counts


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
