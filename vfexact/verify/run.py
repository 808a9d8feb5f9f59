"""The verification of a whole policy: :func:`verify`."""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from ..errors import InputError
from ..budget import Budget
from ..scenario import Scenario

from .boxproof import _box_proofs
from .codes import SIDES, _SAFE, _UNDECIDED, _UNSAFE
from .follower import Follower
from .layout import Layout
from .propagation import Propagator
from .result import CellReport, VerifyResult, _sha256_scenario
from .settings import VerifySettings
from .statistics import clopper_pearson
from .witnesses import (
    WITNESS_MORE_BACKUPS, Witness, _border_point, _outer_backup_points, _outer_border_configs, _witness_candidates,
)
from .pool import _open_pool, _resolve_workers
from .workers import _classify_parallel, _simulate_parallel


def verify(scenario: Scenario, settings: VerifySettings | None = None, *, progress: Callable | None = None,
           workers: int | None = None) -> VerifyResult:
    """Compute the certified border sets of ``scenario`` and a verdict per free cell (module docstring).

    ``progress``, if given, is called as ``progress(stage, done, total)``.  ``workers``: processes
    for the images of the cells and the classification of the samples (``None``: the
    ``VFEXACT_WORKERS`` environment variable if set, else every usable CPU on maps of 150 free
    cells or more and one process below).  The result does not depend on it.
    """
    from ..sim import Outcome

    if not isinstance(scenario, Scenario):
        raise InputError(f"verify needs a Scenario (see vfexact.load_scenario), got {type(scenario).__name__}")
    st = settings or VerifySettings()
    if not isinstance(st, VerifySettings):
        raise InputError(f"settings must be a VerifySettings, got {type(st).__name__}")
    t0 = time.perf_counter()
    L = Layout(scenario, st)

    def prog_prop(which, rounds, mapped, pending):
        if progress:
            progress(f"propagate ({which})", mapped, L.nc)

    budget = Budget(st.max_seconds, st.max_memory_mb)
    P = Propagator(L, prog_prop, budget)
    seeds = {k for k in range(L.nc) if L.touches[k]}
    n_workers = _resolve_workers(workers, L.nc)
    with _open_pool(P, n_workers) as P.pool:
        try:
            P.run("outer", seeds)
            if P.complete:
                P.run("inner", seeds)
        finally:
            P.pool = None
    if P.complete:
        inductive = P.check_inductive()
        if not inductive:  # pragma: no cover - a failure of the construction, never of the input
            raise AssertionError("the outer sets are not inductive; refusing to report")
    else:
        # stopped before the outer fixed point: its sets enclose nothing, so every border set is taken
        # to be the whole border (nothing is safe by the sets; goals and exits still are); the inner
        # sets are kept empty (an unfinished inner iteration would still be sound, but is not needed)
        inductive = False
        P.S2o[:] = True
        P.S1o[:] = True
        P.S2i[:] = False
        P.S1i[:] = False
    t_prop = time.perf_counter() - t0
    F = Follower(P)
    T = L.T
    # status candidates per cell
    maybe = np.zeros(L.nc, dtype=bool)
    for k in range(L.nc):
        if L.touches[k]:
            maybe[k] = True
            continue
        for a in range(4):
            tb = int(L.target_bid[k, a])
            if tb >= 0 and (P.S2o[tb].any() or P.S1o[tb].any()):
                maybe[k] = True
    # uniform samples of the not-proved-safe cells
    d = T.d_float
    ns = st.samples_per_cell
    sample_rows, sample_cell = [], []
    for k in np.nonzero(maybe)[0]:
        i, j = T.cells[k]
        rng = np.random.default_rng([st.seed, i, j])
        u = rng.random((ns, 3))
        sample_rows.append(np.column_stack([(i + u[:, 0]) * d, (j + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi]))
        sample_cell.append(np.full(ns, k))
    pts = np.concatenate(sample_rows) if sample_rows else np.zeros((0, 3))
    pcell = np.concatenate(sample_cell) if sample_cell else np.zeros(0, dtype=np.int64)
    # witness candidates; progress counts the cells that may be unsafe and those with a witness so far
    n_maybe = int(maybe.sum())

    def prog_witnesses():
        if progress:
            progress("witnesses", len(witnesses), n_maybe)

    witnesses: dict[int, Witness] = {}
    prog_witnesses()
    wc_rows, wc_cell = [], []
    for k in np.nonzero(maybe)[0]:
        i, j = T.cells[k]
        for (x, y, th) in _witness_candidates(L, P, int(k)):
            wc_rows.append((i * d + x, j * d + y, th))
            wc_cell.append(k)
    wpts = np.asarray(wc_rows, dtype=float).reshape(-1, 3)
    wcell = np.asarray(wc_cell, dtype=np.int64)
    wcodes = _classify_parallel(P, F, wpts, st.max_crossings, n_workers)
    # witnesses: certified candidates, confirmed by the 50-digit simulator
    n_confirm_fail = 0
    unconfirmed: dict[int, Witness] = {}

    def confirm_first(jobs, limit=4):
        """Per cell, the first of its (at most ``limit``) candidates ``(k, x, y, th, exact, on_border)``,
        in the order given, that the 50-digit simulator confirms: the same witnesses, failures and
        counts as trying them one after the other, with the simulations run in waves across workers."""
        nonlocal n_confirm_fail
        per_cell: dict[int, list] = {}
        for job in jobs:
            k = job[0]
            if k not in witnesses and len(per_cell.setdefault(k, [])) < limit:
                per_cell[k].append(job)
        for t in range(limit):
            wave = [c[t] for c in per_cell.values() if len(c) > t and c[0][0] not in witnesses]
            if not wave or budget.exceeded("witnesses"):
                break
            for (k, x, y, th, exact, on_border), traj in zip(wave, _simulate_parallel(P, wave, n_workers)):
                i, j = T.cells[k]
                w = Witness((i, j), float(x), float(y), float(th), traj, traj.outcome is Outcome.OBSTACLE, exact, on_border)
                if w.confirmed:
                    witnesses[k] = w
                    prog_witnesses()
                else:
                    n_confirm_fail += 1
                    unconfirmed.setdefault(k, w)

    def take_interior(pts_, cell_, codes_, limit=4):
        sel = codes_ == _UNSAFE
        confirm_first([(int(k), x, y, th, None, None) for (x, y, th), k in zip(pts_[sel], cell_[sel])], limit)

    take_interior(wpts, wcell, wcodes)
    # the uniform samples after the witness candidates (a run stopped at its budget while classifying
    # them has its witnesses already); the verdicts do not depend on the order
    if progress:
        progress("classify samples", 0, len(pts))
    codes = _classify_parallel(P, F, pts, st.max_crossings, n_workers)
    if progress:
        progress("classify samples", len(pts), len(pts))
    take_interior(pts, pcell, codes)
    # stage 2: outer boxes of the cell's exits (backed up inside) and of its entries (border configurations)
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses]
    if need and not budget.exceeded("witnesses"):
        p2, c2 = _outer_backup_points(L, P, need)
        b_bid, b_s, b_th, b_h, b_cell = [], [], [], [], []
        for k in need:
            for a in range(4):
                bid = 4 * k + a
                for s, th, h in _outer_border_configs(L, P, bid):
                    b_bid.append(bid), b_s.append(s), b_th.append(th), b_h.append(h), b_cell.append(k)
        if len(p2):
            take_interior(p2, c2, F.classify(p2, st.max_crossings))
        if b_bid:
            bc = F.classify_border(b_bid, b_s, b_th, b_h, st.max_crossings)
            jobs = []
            for m in np.nonzero(bc == _UNSAFE)[0]:
                k = b_cell[m]
                side = SIDES[b_bid[m] % 4]
                i, j = T.cells[k]
                x, y = _border_point(i, j, side, b_s[m], d)
                h = b_h[m]
                exact = L.heads[b_bid[m]][h] if h >= 0 else None
                th = float(exact) * math.pi / 180 if exact is not None else b_th[m]
                jobs.append((k, x, y, th, exact, side.value))
            confirm_first(jobs)
    # stage 3: more uniform samples where no witness is known yet
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses]
    if need and st.samples_per_cell and not budget.exceeded("witnesses"):
        extra, ecell = [], []
        for k in need:
            i, j = T.cells[k]
            rng = np.random.default_rng([st.seed, i, j, 1])
            u = rng.random((max(4096, 16 * ns), 3))
            extra.append(np.column_stack([(i + u[:, 0]) * d, (j + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi]))
            ecell.append(np.full(len(u), k))
        ep = np.concatenate(extra)
        ec = np.concatenate(ecell)
        take_interior(ep, ec, F.classify(ep, st.max_crossings))
    # stage 3b: more outer boxes backed up where no witness is known yet (the unsafe part of a cell may
    # be a thin sliver along a border that a spread of a few boxes misses)
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses]
    if need and not budget.exceeded("witnesses"):
        p3, c3 = _outer_backup_points(L, P, need, WITNESS_MORE_BACKUPS)
        if len(p3):
            take_interior(p3, c3, _classify_parallel(P, F, p3, st.max_crossings, n_workers))
    # stage 4: the cells still without a witness, proved safe by following their exits' outer boxes
    need = [int(k) for k in np.nonzero(maybe)[0] if int(k) not in witnesses and int(k) not in unconfirmed]
    proved, box_stats = (_box_proofs(L, P, F, need, st.max_crossings, n_workers, progress)
                         if need and st.box_proof and not budget.exceeded("box proofs") else (set(), {}))
    if proved:
        P.proved[sorted(proved)] = True
        # the samples in a proved cell are safe (their paths start inside it)
        codes[np.isin(pcell, sorted(proved)) & (codes == _UNDECIDED)] = _SAFE
    cells: dict[tuple[int, int], CellReport] = {}
    for k, (i, j) in enumerate(T.cells):
        if not maybe[k]:
            cells[(i, j)] = CellReport((i, j), "safe", "the outer set is empty on every border leading out of the cell",
                                       (0.0, 0.0, 0.0), {"n": 0, "unsafe": 0, "undecided": 0})
            continue
        sel = pcell == k
        cu = int((codes[sel] == _UNSAFE).sum())
        cd = int((codes[sel] == _UNDECIDED).sum())
        if k in proved:
            cells[(i, j)] = CellReport((i, j), "safe", "every outer box on the borders leading out of the cell is "
                                       "proved safe by following it as a set", (0.0, 0.0, 0.0),
                                       {"n": ns, "unsafe": cu, "undecided": cd})
            continue
        lo = clopper_pearson(cu, ns, st.confidence)[0]
        hi = clopper_pearson(cu + cd, ns, st.confidence)[1]
        frac = (cu / ns if ns else float("nan"), lo, hi)
        samples = {"n": ns, "unsafe": cu, "undecided": cd}
        wit = witnesses.get(k)
        if wit is not None:
            status, reason = "unsafe", "a configuration in the cell is proved to reach the obstacle"
        else:
            wit = unconfirmed.get(k)
            status = "undecided"
            reason = ("the outer set meets a border leading out of the cell, and no witness was found"
                      if wit is None else "a certified witness was not confirmed by the 50-digit simulator")
            if budget.stop is not None:
                reason = f"the run {budget.message()}, before it decided the cell"
        cells[(i, j)] = CellReport((i, j), status, reason, frac, samples, wit)
    stats = dict(P.stats)
    stats.update(P.mapped_stats())
    stats.update({
        "free_cells": L.nc,
        "directed_borders": L.nb,
        "boxes_outer": int(P.S2o.sum()), "boxes_inner": int(P.S2i.sum()),
        "segments_outer": int(P.S1o.sum()), "segments_inner": int(P.S1i.sum()),
        "samples_classified": int(len(pts)), "samples_undecided": int((codes == _UNDECIDED).sum()),
        "witness_candidates": int(len(wpts)), "witness_rechecks_failed": n_confirm_fail,
        "box_proof_cells": 0, "box_proof_proved": 0, "box_proof_sets": 0, **box_stats,
        "scenario_sha256": _sha256_scenario(scenario),
    })
    res = VerifyResult(scenario, st, L, P, cells, stats, inductive)
    res.seconds = {"propagation": t_prop, "total": time.perf_counter() - t0}
    res.stopped = budget.stop
    return res
