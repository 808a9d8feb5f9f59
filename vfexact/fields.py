"""Deterministic synthetic scenarios for tests and benchmarks.

Every generator takes a ``seed`` (an ``int`` or a :class:`numpy.random.Generator`)
and returns a :class:`~vfexact.scenario.Scenario`; the same seed gives the same
scenario.  Commanded headings are exact decimals: each is built as an integer
number of tenths of a degree and handed to the scenario as a
:class:`decimal.Decimal` (``Decimal("33.3")``), so that :meth:`Scenario.to_json`
writes it back exactly and equalities of headings (errors of exactly 0 and
180 degrees, docs/model.md "ties") are meant, not accidents of rounding.

Every generated scenario has at least one free cell.

Generators
----------
:func:`smooth`
    a smooth heading field (low-frequency waves, or a vortex around a point);
:func:`planner_like`
    obstacle blobs, a goal, and headings down a wavefront cost-to-go;
:func:`adversarial`
    cardinal, diagonal and random headings mixed with opposing neighbours
    (adjacent cells commanding exactly opposite headings, so CS paths from one
    arrive at exact ties in the other);
:func:`random_scenario`
    one of the above with random size, ``r/d``, ``tie`` and ``outside``.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from decimal import Decimal
from typing import Any

import numpy as np

from .scenario import Scenario

__all__ = ["smooth", "planner_like", "adversarial", "random_scenario", "KINDS"]

#: Names of the generator kinds :func:`random_scenario` picks from.
KINDS = ("smooth", "planner_like", "adversarial")

_TENTHS = 3600  # tenths of a degree in a full turn

# the 8 neighbour steps (di, dj) and their exact directions in tenths of a degree
_STEPS8 = (
    (1, 0, 0),
    (1, 1, 450),
    (0, 1, 900),
    (-1, 1, 1350),
    (-1, 0, 1800),
    (-1, -1, 2250),
    (0, -1, 2700),
    (1, -1, 3150),
)


def _rng(seed: Any) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int or a numpy Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def _check_size(nx: int, ny: int) -> None:
    for name, n in (("nx", nx), ("ny", ny)):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"{name} must be a positive integer, got {n!r}")


def _tenths_to_decimal(t: int) -> Decimal:
    """The heading ``t`` tenths of a degree as an exact Decimal in [0, 360)."""
    t = int(t) % _TENTHS
    return Decimal(t // 10) if t % 10 == 0 else Decimal(t).scaleb(-1)


def _deg_to_tenths(deg: float) -> int:
    """Round a float angle in degrees to the nearest tenth, as an integer in [0, 3600)."""
    return int(round(float(deg) * 10.0)) % _TENTHS


def _build(
    cells: list[list[Any]],
    nx: int,
    ny: int,
    *,
    d: Any,
    r: Any,
    tie: str,
    outside: str,
    name: str,
) -> Scenario:
    """``cells[j][i]`` (south to north) of tenths ints, "#" or "G" -> Scenario."""
    rows = []
    for j in reversed(range(ny)):
        row = []
        for i in range(nx):
            c = cells[j][i]
            row.append(c if isinstance(c, str) else _tenths_to_decimal(c))
        rows.append(row)
    return Scenario.from_rows(
        rows, cell_size=_exact(d), turn_radius=_exact(r), tie=tie, outside=outside, name=name
    )


def _exact(v: Any) -> Any:
    """Lengths: ints and Decimals pass; a float is taken at its shortest decimal text."""
    if isinstance(v, float):
        return Decimal(repr(v))
    return v


def _ensure_free(cells: list[list[Any]], rng: np.random.Generator, default_tenths: int = 0) -> None:
    """Turn one obstacle/goal cell into a free cell if the map has none."""
    if any(not isinstance(c, str) for row in cells for c in row):
        return
    ny, nx = len(cells), len(cells[0])
    j, i = int(rng.integers(ny)), int(rng.integers(nx))
    cells[j][i] = default_tenths


def _place_obstacles(
    cells: list[list[Any]], rng: np.random.Generator, fraction: float, keep_free: int = 1
) -> None:
    """Make ``round(fraction * n)`` random free cells obstacles, keeping ``keep_free`` free."""
    if not (0.0 <= fraction <= 1.0):
        raise ValueError(f"obstacle_fraction must be in [0, 1], got {fraction!r}")
    free = [(j, i) for j, row in enumerate(cells) for i, c in enumerate(row) if not isinstance(c, str)]
    k = min(int(round(fraction * (len(cells) * len(cells[0])))), max(len(free) - keep_free, 0))
    if k <= 0:
        return
    for idx in rng.choice(len(free), size=k, replace=False):
        j, i = free[int(idx)]
        cells[j][i] = "#"


# ---------------------------------------------------------------------------
# smooth
# ---------------------------------------------------------------------------


def smooth(
    nx: int,
    ny: int,
    *,
    seed: Any,
    d: Any = 10,
    r: Any = 18,
    obstacle_fraction: float = 0.0,
    tie: str = "both",
    outside: str = "obstacle",
    mode: str = "auto",
    waves: int = 3,
    length_scale: float = 8.0,
) -> Scenario:
    """A smooth heading field on an ``nx`` by ``ny`` map.

    ``mode="waves"``: the heading at cell centre ``(u, v)`` (in units of
    ``length_scale`` cells) is ``θ0 + Σ a_k sin(2π (f_k · (u, v)) + φ_k)`` with
    ``waves`` terms of random spatial frequency ``f_k`` in ``[-1, 1]²`` and
    amplitude 10 to 50 degrees.  ``mode="vortex"``: a rotation about a random
    point (inside or near the map), clockwise or counter-clockwise, with an
    inward or outward spiral angle up to 30 degrees and one low-frequency wave
    on top.
    ``mode="auto"`` picks one of the two from the seed.

    Headings are rounded to 0.1 degree (exact Decimals).  With
    ``obstacle_fraction > 0`` that fraction of cells (rounded, at least one cell
    stays free) becomes obstacles, at random.
    """
    _check_size(nx, ny)
    rng = _rng(seed)
    if mode == "auto":
        mode = "waves" if rng.random() < 0.5 else "vortex"
    if mode not in ("waves", "vortex"):
        raise ValueError(f"mode must be 'auto', 'waves' or 'vortex', got {mode!r}")
    if not length_scale > 0:
        raise ValueError(f"length_scale must be > 0, got {length_scale!r}")
    u = (np.arange(nx) + 0.5) / length_scale
    v = (np.arange(ny) + 0.5) / length_scale
    U, V = np.meshgrid(u, v)  # V[j, i], U[j, i]
    if mode == "waves":
        theta = np.full(U.shape, rng.uniform(0.0, 360.0))
        for _ in range(max(int(waves), 0)):
            f = rng.uniform(-1.0, 1.0, size=2)
            a = rng.uniform(10.0, 50.0)
            ph = rng.uniform(0.0, 2.0 * math.pi)
            theta = theta + a * np.sin(2.0 * math.pi * (f[0] * U + f[1] * V) + ph)
    else:
        px, py = rng.uniform(-0.2, 1.2, size=2) * np.array([nx, ny]) / length_scale
        turn = 90.0 if rng.random() < 0.5 else -90.0
        spiral = rng.uniform(-30.0, 30.0)
        radial = np.degrees(np.arctan2(V - py, U - px))
        f = rng.uniform(-1.0, 1.0, size=2)
        a = rng.uniform(0.0, 20.0)
        ph = rng.uniform(0.0, 2.0 * math.pi)
        theta = radial + turn + spiral + a * np.sin(2.0 * math.pi * (f[0] * U + f[1] * V) + ph)
    cells: list[list[Any]] = [[_deg_to_tenths(theta[j, i]) for i in range(nx)] for j in range(ny)]
    _place_obstacles(cells, rng, obstacle_fraction)
    return _build(cells, nx, ny, d=d, r=r, tie=tie, outside=outside, name=f"smooth-{mode}")


# ---------------------------------------------------------------------------
# planner-like
# ---------------------------------------------------------------------------


def _wavefront(cells: list[list[Any]], goal: tuple[int, int]) -> np.ndarray:
    """8-connected cost-to-go from ``goal`` over non-obstacle cells (no corner cutting)."""
    ny, nx = len(cells), len(cells[0])
    cost = np.full((ny, nx), np.inf)
    gi, gj = goal
    cost[gj, gi] = 0.0
    heap = [(0.0, gi, gj)]
    while heap:
        c, i, j = heapq.heappop(heap)
        if c > cost[j, i]:
            continue
        for di, dj, _ in _STEPS8:
            ni, nj = i + di, j + dj
            if not (0 <= ni < nx and 0 <= nj < ny) or cells[nj][ni] == "#":
                continue
            if di and dj and (cells[j][ni] == "#" or cells[nj][i] == "#"):
                continue  # no cutting past an obstacle corner
            nc = c + (math.sqrt(2.0) if di and dj else 1.0)
            if nc < cost[nj, ni] - 1e-12:
                cost[nj, ni] = nc
                heapq.heappush(heap, (nc, ni, nj))
    return cost


def planner_like(
    nx: int,
    ny: int,
    *,
    seed: Any,
    d: Any = 10,
    r: Any = 18,
    blobs: int | None = None,
    blob_radius: tuple[float, float] = (0.4, 1.4),
    tie: str = "both",
    outside: str = "obstacle",
    jitter: float = 0.0,
) -> Scenario:
    """Obstacle blobs, one goal, and headings down a wavefront cost-to-go.

    ``blobs`` discs (default: about one per 12 cells, at least one) with random
    centres in the map and radii drawn from ``blob_radius`` (in cells) make the
    cells whose centres they cover obstacles.  A random free cell becomes the
    goal ``"G"``.  The cost-to-go is Dijkstra over 8-connected moves (cost 1
    orthogonal, √2 diagonal; a diagonal move is not allowed past an obstacle
    corner).  Each free cell points at its lowest-cost neighbour, so headings
    are multiples of 45 degrees; with ``jitter > 0`` a uniform error in
    ``[-jitter, jitter]`` degrees is added, rounded to 0.1 degree.  Cells that
    cannot reach the goal get a random heading (a multiple of 0.1 degree).
    At least one free cell always remains.
    """
    _check_size(nx, ny)
    rng = _rng(seed)
    n = nx * ny
    if blobs is None:
        blobs = max(1, int(round(n / 12)))
    lo, hi = blob_radius
    cells: list[list[Any]] = [[0 for _ in range(nx)] for _ in range(ny)]
    for _ in range(int(blobs)):
        cx, cy = rng.uniform(0.0, nx), rng.uniform(0.0, ny)
        rad = rng.uniform(lo, hi)
        for j in range(ny):
            for i in range(nx):
                if (i + 0.5 - cx) ** 2 + (j + 0.5 - cy) ** 2 <= rad * rad:
                    cells[j][i] = "#"
    # keep at least two non-obstacle cells (a goal and a free cell) when the map allows
    open_cells = [(j, i) for j in range(ny) for i in range(nx) if cells[j][i] != "#"]
    need = min(2, n)
    while len(open_cells) < need:
        blocked = [(j, i) for j in range(ny) for i in range(nx) if cells[j][i] == "#"]
        j, i = blocked[int(rng.integers(len(blocked)))]
        cells[j][i] = 0
        open_cells.append((j, i))
    goal = None
    if n >= 2:
        gj, gi = open_cells[int(rng.integers(len(open_cells)))]
        cells[gj][gi] = "G"
        goal = (gi, gj)
    cost = _wavefront(cells, goal) if goal is not None else np.full((ny, nx), np.inf)
    for j in range(ny):
        for i in range(nx):
            if isinstance(cells[j][i], str):
                continue
            best = None
            for di, dj, t in _STEPS8:
                ni, nj = i + di, j + dj
                if not (0 <= ni < nx and 0 <= nj < ny) or cells[nj][ni] == "#":
                    continue
                if di and dj and (cells[j][ni] == "#" or cells[nj][i] == "#"):
                    continue
                c = cost[nj, ni]
                if math.isfinite(c) and (best is None or c < best[0] - 1e-12):
                    best = (c, t)
            if best is None or not math.isfinite(cost[j, i]):
                t = int(rng.integers(_TENTHS))
            else:
                t = best[1]
            if jitter > 0:
                t += int(round(rng.uniform(-jitter, jitter) * 10.0))
            cells[j][i] = t % _TENTHS
    _ensure_free(cells, rng)
    return _build(cells, nx, ny, d=d, r=r, tie=tie, outside=outside, name="planner-like")


# ---------------------------------------------------------------------------
# adversarial
# ---------------------------------------------------------------------------


def adversarial(
    nx: int,
    ny: int,
    *,
    seed: Any,
    d: Any = 10,
    r: Any = 18,
    tie: str = "both",
    outside: str = "obstacle",
    obstacle_fraction: float | None = None,
    goal_fraction: float | None = None,
    pair_fraction: float = 0.35,
    mix: tuple[float, float, float] = (0.4, 0.3, 0.3),
) -> Scenario:
    """Headings chosen to hit the model's exact cases.

    Each free cell's heading is, with the probabilities ``mix``, a multiple of
    90 degrees, a multiple of 45 degrees, or a random multiple of 0.1 degree.
    Then about ``pair_fraction`` of the cells are made into **opposing pairs**:
    an adjacent (edge-sharing) free neighbour is set to exactly the opposite
    heading, so that every CS path from one cell arrives at an exact tie
    (heading error exactly 180 degrees) in the other.  At least one opposing
    pair is made whenever the map has two adjacent free cells.  A random
    ``obstacle_fraction`` (default: drawn in [0, 0.25]) of cells become
    obstacles and ``goal_fraction`` (default: drawn in [0, 0.1]) goals; at
    least one free cell (two when the map has room) always remains.
    """
    _check_size(nx, ny)
    rng = _rng(seed)
    if obstacle_fraction is None:
        obstacle_fraction = float(rng.uniform(0.0, 0.25))
    if goal_fraction is None:
        goal_fraction = float(rng.uniform(0.0, 0.1))
    p = np.asarray(mix, dtype=float)
    if p.shape != (3,) or np.any(p < 0) or p.sum() <= 0:
        raise ValueError(f"mix must be three non-negative weights, got {mix!r}")
    p = p / p.sum()
    cells: list[list[Any]] = []
    for j in range(ny):
        row: list[Any] = []
        for i in range(nx):
            k = rng.choice(3, p=p)
            if k == 0:
                t = 900 * int(rng.integers(4))
            elif k == 1:
                t = 450 * int(rng.integers(8))
            else:
                t = int(rng.integers(_TENTHS))
            row.append(t)
        cells.append(row)
    n = nx * ny
    keep = min(2, n)
    _place_obstacles(cells, rng, obstacle_fraction, keep_free=keep)
    free = [(j, i) for j in range(ny) for i in range(nx) if not isinstance(cells[j][i], str)]
    n_goal = min(int(round(goal_fraction * n)), max(len(free) - keep, 0))
    if n_goal > 0:
        for idx in rng.choice(len(free), size=n_goal, replace=False):
            j, i = free[int(idx)]
            cells[j][i] = "G"

    def free_pairs() -> list[tuple[tuple[int, int], tuple[int, int]]]:
        out = []
        for j in range(ny):
            for i in range(nx):
                if isinstance(cells[j][i], str):
                    continue
                for di, dj in ((1, 0), (0, 1)):
                    ni, nj = i + di, j + dj
                    if ni < nx and nj < ny and not isinstance(cells[nj][ni], str):
                        out.append(((j, i), (nj, ni)))
        return out

    pairs = free_pairs()
    if pairs:
        n_pairs = max(1, int(round(pair_fraction * n / 2)))
        order = rng.permutation(len(pairs))
        used: set[tuple[int, int]] = set()
        made = 0
        for idx in order:
            a, b = pairs[int(idx)]
            if a in used or b in used:
                continue
            if rng.random() < 0.5:
                a, b = b, a
            cells[b[0]][b[1]] = (cells[a[0]][a[1]] + 1800) % _TENTHS
            used.update((a, b))
            made += 1
            if made >= n_pairs:
                break
    _ensure_free(cells, rng)
    return _build(cells, nx, ny, d=d, r=r, tie=tie, outside=outside, name="adversarial")


# ---------------------------------------------------------------------------
# random mixture
# ---------------------------------------------------------------------------

_CELL_SIZES = (Decimal("1"), Decimal("2.5"), Decimal("10"), Decimal("40"))


def random_scenario(
    rng: Any,
    *,
    min_size: int = 3,
    max_size: int = 8,
    kinds: tuple[str, ...] = KINDS,
) -> Scenario:
    """A scenario of a random kind, size, ``r/d``, ``tie`` and ``outside``.

    ``rng`` is a :class:`numpy.random.Generator` (or an int seed).  The kind is
    drawn from ``kinds``; ``nx`` and ``ny`` uniformly from
    ``[min_size, max_size]``; ``d`` from a few exact sizes; ``r/d`` uniformly
    in ``[0.3, 5]`` and rounded to 0.01 (so ``r`` is an exact decimal);
    ``tie`` from left/right/both and ``outside`` from obstacle/exit, uniformly.
    The generator's own parameters (obstacle fraction, mode, jitter) are drawn
    too.  The scenario's ``name`` records the kind and the sub-seed.
    """
    rng = _rng(rng)
    if min_size < 1 or max_size < min_size:
        raise ValueError(f"need 1 <= min_size <= max_size, got {min_size}, {max_size}")
    kind = str(kinds[int(rng.integers(len(kinds)))])
    nx = int(rng.integers(min_size, max_size + 1))
    ny = int(rng.integers(min_size, max_size + 1))
    d = _CELL_SIZES[int(rng.integers(len(_CELL_SIZES)))]
    ratio = Decimal(int(rng.integers(30, 501))).scaleb(-2)
    r = (d * ratio).normalize()
    tie = ("left", "right", "both")[int(rng.integers(3))]
    outside = ("obstacle", "exit")[int(rng.integers(2))]
    sub = int(rng.integers(2**62))
    if kind == "smooth":
        frac = float(rng.choice([0.0, 0.0, 0.1, 0.2]))
        sc = smooth(nx, ny, seed=sub, d=d, r=r, obstacle_fraction=frac, tie=tie, outside=outside)
    elif kind == "planner_like":
        jitter = float(rng.choice([0.0, 0.0, 5.0, 20.0]))
        sc = planner_like(nx, ny, seed=sub, d=d, r=r, tie=tie, outside=outside, jitter=jitter)
    elif kind == "adversarial":
        sc = adversarial(nx, ny, seed=sub, d=d, r=r, tie=tie, outside=outside)
    else:
        raise ValueError(f"unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    return dataclasses.replace(sc, name=f"{kind}-{sub}")
