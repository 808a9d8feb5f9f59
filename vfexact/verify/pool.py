"""Forked worker processes that see the parent's state as it was when they started (:class:`Pool`)."""

from __future__ import annotations

import contextlib
import os

from ..errors import InputError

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
    """Forked worker processes that see the parent's propagator ``prop`` as it was when they started.

    Only where the ``fork`` start method exists; elsewhere :func:`_open_pool` enters as ``None`` and
    everything runs in the calling process.  Results do not depend on the split: every cell's
    images and every configuration's verdict are computed independently of the others.
    """

    def __init__(self, prop, workers: int):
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


def _open_pool(prop, workers: int):
    """A :class:`Pool` of ``workers`` processes, or ``contextlib.nullcontext()`` (entered as ``None``)
    for fewer than two or where ``fork`` does not exist."""
    import multiprocessing as mp

    if workers < 2 or "fork" not in mp.get_all_start_methods():
        return contextlib.nullcontext()
    return Pool(prop, workers)
