"""Raster baseline: the paper's Algorithm 1, iterative propagation of rasterised border sets.

What it computes
----------------
Every directed border ``b = (i, j, side)`` into a free cell (docs/model.md,
"Border coordinates": the cell entered and the side of that cell the border
lies on) gets a boolean raster of its configurations ``(s, θ)``: ``n_s`` bins
in position times ``n_θ`` bins in heading, ``True`` meaning "the raster says
this bin is unsafe".  The bins (:class:`RasterResult`, ``docs/raster.md``):

* position: ``n_s = ceil(d / ds)`` equal bins, edges ``s_k = k d / n_s``
  (``k = 0 .. n_s``), so each bin is at most ``ds`` wide;
* heading: ``n_θ = ceil(180 / dθ)`` equal bins over the side's open half
  circle ``(lo, lo + 180)`` (degrees; ``lo`` = -90 for W, 0 for S, 90 for E,
  180 for N), edges ``θ_k = lo + 180 k / n_θ``, each at most ``dθ`` wide.

``ds`` and ``dθ`` are read as exact decimals (``0.2`` is 1/5), so
``ceil(10 / 0.2)`` is 50, not 51.

The propagation (Algorithm 1 with a worklist)
---------------------------------------------
1. Sampling.  In every bin of every directed border into a free cell,
   ``samples_per_bin`` x ``samples_per_bin`` configurations are taken: the
   centres of an equal sub-grid of the bin (one sample, the bin centre, by
   default, as in the paper).  A sample's heading is the exact rational
   ``lo + 90 (2 r + 1) / (n_θ k)`` degrees (``r`` its heading sub-row);
   where that is exactly the cell's command (straight flight) or its
   opposite (a tie), the sample is decided exactly.  Each sample is mapped
   through its cell (one cell passage: S, L, R, LS or RS, docs/model.md) with the
   vectorised float64 engine :mod:`vfexact.vecsim`; the samples at those
   exact coincidences and the measure-zero events that engine hands back
   (exits within rounding of a vertex, tangential grazes, errors within
   rounding of 0 or 180 degrees) are redone with the reference simulator
   :mod:`vfexact.sim`, one passage, escalating to 60 digits where float64
   cannot decide.  A tie follows the scenario's ``tie`` rule; under
   ``"both"`` it has two continuations, and both count.
2. Outcomes of one sample's continuation: it reaches the obstacle within the
   cell passage (it leaves into an obstacle cell, onto the map edge under
   ``outside = "obstacle"``, or touches an obstacle cell's border or vertex,
   e.g. when it leaves through a grid vertex); it enters a goal cell or
   leaves the map under ``outside = "exit"`` (safe, absorbing); or it enters
   a free neighbour at a configuration ``(s', θ')`` of that directed border.
   That configuration is looked up in the **closed** bins that contain it:
   one bin, or two (four) when it lies exactly on a bin edge (exact headings
   after a completed turn are located exactly, with fractions).
3. Fixed point.  A bin is ``True`` when one of its samples has a continuation
   that reaches the obstacle, or lands in a ``True`` bin.  Starting from the
   bins whose samples reach the obstacle directly, the least fixed point is
   computed by a worklist over cells: a cell is re-evaluated (all its edges
   at once) only when a bin on one of its exit borders changed.  The bins
   only ever change from ``False`` to ``True``, so the iteration ends.

Borders into obstacle cells (and the map edge under ``"obstacle"``) are all
``True``; borders into goal cells (and the map edge under ``"exit"``) are all
``False``; they are not stored, :meth:`RasterResult.border` returns them.

A free cell is raster-unsafe (:attr:`RasterResult.cell_unsafe`) when a
directed border leading out of it has a ``True`` bin, or when it touches an
obstacle cell at an edge or a vertex (or the map edge under ``"obstacle"``),
which docs/model.md makes unsafe whatever the raster says.

What it is not
--------------
This is a baseline, computed in floating point: it is not certified.
Sampling one point per bin misses unsafe sets thinner than a bin, and the
bin-to-bin propagation blows a single unsafe sample up to a whole bin, so
its answer errs both ways (``docs/raster.md``, "Error modes").  The exact,
certified method is :func:`vfexact.verify.verify`; :func:`from_exact` turns
its certified outer sets into a conservative raster on the same bins.
"""

from __future__ import annotations

import decimal
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .errors import InputError
from .geometry import HEADING_RANGE_DEG, Side
from .scenario import CellKind, Outside, Scenario

__all__ = [
    "FORMAT",
    "SIDE_NAMES",
    "RasterResult",
    "rasterize",
    "from_exact",
    "load_npz",
    "bin_counts",
]

#: The ``format`` entry of a raster ``.npz`` file.
FORMAT = "vfexact.raster/1"
#: Sides in the order of the project's directed-border numbering (``vfexact.engine.SIDES``).
SIDE_NAMES = ("W", "S", "E", "N")
_SIDES = tuple(Side(s) for s in SIDE_NAMES)
_SIDE_INDEX = {s: a for a, s in enumerate(_SIDES)}
_LOW_DEG = tuple(HEADING_RANGE_DEG[s][0] for s in _SIDES)  # -90, 0, 90, 180
#: a cap on the number of sampled configurations, far beyond the paper's resolution
MAX_SAMPLES = 200_000_000

ProgressCallback = Callable[[int, int], None]


# ---------------------------------------------------------------------------
# arguments
# ---------------------------------------------------------------------------


def _exact_positive(name: str, value: Any) -> Fraction:
    """A finite number > 0 as an exact fraction; a float is read as the decimal it prints as."""
    if isinstance(value, bool) or not isinstance(value, (int, float, Fraction, decimal.Decimal, np.integer, np.floating)):
        raise InputError(f"{name} must be a number, got {value!r}")
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        q = Fraction(decimal.Decimal(repr(float(value))))
    elif isinstance(value, decimal.Decimal):
        if not value.is_finite():
            raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        q = Fraction(value)
    else:
        q = Fraction(int(value)) if isinstance(value, (int, np.integer)) else Fraction(value)
    if q <= 0:
        raise InputError(f"{name} must be a number > 0, got {value!r}")
    return q


def bin_counts(d: Fraction, ds: Any, dtheta_deg: Any) -> tuple[int, int]:
    """``(n_s, n_θ)`` for requested bin sizes, by exact arithmetic."""
    ds_q = _exact_positive("ds", ds)
    dt_q = _exact_positive("dtheta_deg", dtheta_deg)
    if dt_q > 180:
        raise InputError(f"dtheta_deg must be at most 180 degrees, got {dtheta_deg!r}")
    n_s = math.ceil(Fraction(d) / ds_q)
    n_t = math.ceil(Fraction(180) / dt_q)
    return n_s, n_t


def _closed_bins(t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """First and last index of the closed unit bins ``[k, k+1]`` (``k = 0 .. n-1``) that contain ``t``.

    ``t`` is a position in units of bins; on an edge (an integer) both
    neighbouring bins contain it.  Outside ``[0, n]`` it is clipped to the
    first or last bin.
    """
    lo = np.clip(np.ceil(t) - 1, 0, n - 1).astype(np.int64)
    hi = np.clip(np.floor(t), 0, n - 1).astype(np.int64)
    return lo, np.maximum(hi, lo)


def _closed_bins_exact(t: Fraction, n: int) -> tuple[int, int]:
    lo = min(max(math.ceil(t) - 1, 0), n - 1)
    hi = min(max(math.floor(t), 0), n - 1)
    return lo, max(lo, hi)


def _heading_bins_exact(q: Fraction, a: int, n_t: int) -> tuple[int, int]:
    """Closed heading bins of side ``a`` containing the exact heading ``q`` (degrees)."""
    u = (Fraction(q) - _LOW_DEG[a]) % 360
    if u > 270:  # just below the half circle: clip to its first bin
        u -= 360
    return _closed_bins_exact(u * n_t / 180, n_t)


def _heading_position(theta_rad: np.ndarray, a: np.ndarray, n_t: int) -> np.ndarray:
    """Float headings (radians) as positions in units of heading bins on sides ``a``."""
    deg = np.degrees(theta_rad) - np.asarray(_LOW_DEG, dtype=float)[a]
    u = np.mod(deg + 90.0, 360.0) - 90.0  # in [-90, 270): the half circle is [0, 180]
    return u * (n_t / 180.0)


# ---------------------------------------------------------------------------
# the map's layout: free cells, directed borders, neighbours
# ---------------------------------------------------------------------------


class BorderLayout:
    """Free cells ``k`` (``scenario.free_cells()`` order), directed borders ``bid = 4 k + a``."""

    def __init__(self, sc: Scenario):
        self.sc = sc
        self.cells = sc.free_cells()
        self.nc = len(self.cells)
        self.nb = 4 * self.nc
        self.index = {c: k for k, c in enumerate(self.cells)}
        # per (cell, exit side a): the directed border it leads into (-1 if none) and
        # whether leaving through it reaches the obstacle
        self.target = np.full((self.nc, 4), -1, dtype=np.int64)
        self.exit_bad = np.zeros((self.nc, 4), dtype=bool)
        self.upstream = np.full(self.nb, -1, dtype=np.int64)  # the free cell whose exit is border bid
        self.touches = np.zeros(self.nc, dtype=bool)
        for k, (i, j) in enumerate(self.cells):
            for a, side in enumerate(_SIDES):
                di, dj = side.outward
                kind = self.kind(i + di, j + dj)
                if kind == "free":
                    kk = self.index[(i + di, j + dj)]
                    self.target[k, a] = 4 * kk + _SIDE_INDEX[side.opposite]
                    self.upstream[4 * k + a] = kk
                elif kind == "bad":
                    self.exit_bad[k, a] = True
            self.touches[k] = any(
                self.kind(i + di, j + dj) == "bad" for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)
            )

    def kind(self, i: int, j: int) -> str:
        """``"free"``, ``"bad"`` (obstacle, or the map edge under outside="obstacle") or ``"safe"``."""
        sc = self.sc
        if not sc.in_map(i, j):
            return "bad" if sc.outside is Outside.OBSTACLE else "safe"
        kd = sc.kind(i, j)
        if kd is CellKind.FREE:
            return "free"
        return "bad" if kd is CellKind.OBSTACLE else "safe"

    def cell_unsafe(self, border_any: np.ndarray) -> np.ndarray:
        """``(ny, nx)`` raster-unsafe cells from ``border_any[bid]`` (some bin of border ``bid`` is True)."""
        out = np.zeros((self.sc.ny, self.sc.nx), dtype=bool)
        for k, (i, j) in enumerate(self.cells):
            bad = bool(self.touches[k] or self.exit_bad[k].any())
            if not bad:
                tg = self.target[k]
                bad = bool(border_any[tg[tg >= 0]].any())
            out[j, i] = bad
        return out


# ---------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RasterResult:
    """Rasterised border sets of a scenario (see the module docstring and ``docs/raster.md``).

    Attributes
    ----------
    scenario:
        The scenario the raster is about.
    ds, dtheta_deg:
        The requested bin sizes (metres, degrees).
    s_edges:
        ``(n_s + 1,)`` float64 position edges in metres, ``0 .. d``.
    theta_edges:
        ``(4, n_θ + 1)`` float64 heading edges in degrees, one row per side in
        :data:`SIDE_NAMES` order (W, S, E, N), each spanning the side's half
        circle ``lo .. lo + 180``.
    method:
        ``"sample"`` (:func:`rasterize`) or ``"from_exact"`` (:func:`from_exact`).
    samples_per_bin:
        ``k`` of the ``k x k`` samples per bin (0 for ``"from_exact"``).
    borders:
        ``{(i, j, side): (n_s, n_θ) bool array}`` for every directed border
        into a free cell ``(i, j)``; index ``[p, q]`` is position bin ``p``,
        heading bin ``q``.  Read with :meth:`border`.
    cell_unsafe:
        ``(ny, nx)`` bool, indexed ``[j, i]`` (row, column) like a map drawn
        south to north: ``cell_unsafe[j, i]`` is free cell ``(i, j)``; False
        for obstacle and goal cells.  Use :meth:`is_unsafe` for ``(i, j)``.
    stats:
        Counts and timings of the run (samples, edges, rounds, seconds).
    """

    scenario: Scenario
    ds: float
    dtheta_deg: float
    s_edges: np.ndarray
    theta_edges: np.ndarray
    method: str
    samples_per_bin: int
    borders: dict[tuple[int, int, str], np.ndarray]
    cell_unsafe: np.ndarray
    stats: dict = field(default_factory=dict, compare=False)

    @property
    def n_s(self) -> int:
        """Number of position bins per border."""
        return len(self.s_edges) - 1

    @property
    def n_theta(self) -> int:
        """Number of heading bins per border."""
        return self.theta_edges.shape[1] - 1

    def border(self, i: int, j: int, side: str | Side) -> np.ndarray:
        """The ``(n_s, n_θ)`` raster of the directed border into cell ``(i, j)`` across ``side``.

        ``side`` (``"W"``, ``"S"``, ``"E"``, ``"N"``) is the side of cell
        ``(i, j)`` through which the vehicle enters it.  For an obstacle cell,
        or a cell beyond the map edge under ``outside = "obstacle"``, every bin
        is True; for a goal cell, or beyond the edge under ``"exit"``, every
        bin is False.  The returned array is read-only.
        """
        try:
            sd = Side(side.value if isinstance(side, Side) else side)
        except ValueError:
            raise InputError(f"side must be one of {', '.join(SIDE_NAMES)}, got {side!r}") from None
        i, j = int(i), int(j)
        key = (i, j, sd.value)
        if key in self.borders:
            return self.borders[key]
        sc = self.scenario
        di, dj = sd.outward
        if not (sc.in_map(i, j) or sc.in_map(i + di, j + dj)):
            raise InputError(f"({i}, {j}, {sd.value}) is not a directed border of the {sc.nx}x{sc.ny} map")
        if sc.in_map(i, j):
            bad = sc.kind(i, j) is CellKind.OBSTACLE
        else:
            bad = sc.outside is Outside.OBSTACLE
        out = np.full((self.n_s, self.n_theta), bad, dtype=bool)
        out.flags.writeable = False
        return out

    def is_unsafe(self, i: int, j: int) -> bool:
        """Whether free cell ``(i, j)`` is raster-unsafe."""
        if not self.scenario.in_map(i, j) or self.scenario.kind(i, j) is not CellKind.FREE:
            raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario")
        return bool(self.cell_unsafe[j, i])

    def unsafe_cells(self) -> list[tuple[int, int]]:
        """Raster-unsafe free cells ``(i, j)``, row by row from the south-west."""
        js, is_ = np.nonzero(self.cell_unsafe)
        return sorted(((int(i), int(j)) for i, j in zip(is_, js)), key=lambda c: (c[1], c[0]))

    def cell_status(self, i: int, j: int) -> str:
        """``"unsafe"`` (raster-unsafe), ``"no unsafe bin"``, or ``"not free"``."""
        if self.scenario.kind(i, j) is not CellKind.FREE:
            return "not free"
        return "unsafe" if self.cell_unsafe[j, i] else "no unsafe bin"

    def unsafe_bins(self) -> int:
        """Number of True bins over all stored borders."""
        return int(sum(int(b.sum()) for b in self.borders.values()))

    def total_bins(self) -> int:
        """Number of bins over all stored borders."""
        return len(self.borders) * self.n_s * self.n_theta

    def save_npz(self, path: str | Path) -> None:
        """Write the raster as a ``.npz`` file of format ``vfexact.raster/1`` (``docs/raster.md``)."""
        sc = self.scenario
        arrays: dict[str, np.ndarray] = {
            "format": np.array(FORMAT),
            "method": np.array(self.method),
            "nx": np.array(sc.nx, dtype=np.int64),
            "ny": np.array(sc.ny, dtype=np.int64),
            "d": np.array(float(sc.d)),
            "ds": np.array(float(self.ds)),
            "dtheta_deg": np.array(float(self.dtheta_deg)),
            "n_s": np.array(self.n_s, dtype=np.int64),
            "n_theta": np.array(self.n_theta, dtype=np.int64),
            "samples_per_bin": np.array(self.samples_per_bin, dtype=np.int64),
            "s_edges": np.asarray(self.s_edges, dtype=np.float64),
            "theta_edges": np.asarray(self.theta_edges, dtype=np.float64),
            "sides": np.array(SIDE_NAMES),
            "cell_unsafe": np.asarray(self.cell_unsafe, dtype=bool),
        }
        for (i, j, side), arr in self.borders.items():
            arrays[f"b_{i}_{j}_{side}"] = np.asarray(arr, dtype=bool)
        try:
            with open(path, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        except OSError as exc:
            raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


_META_KEYS = (
    "format", "method", "nx", "ny", "d", "ds", "dtheta_deg", "n_s", "n_theta", "samples_per_bin",
    "s_edges", "theta_edges", "sides", "cell_unsafe",
)


def load_npz(path: str | Path, scenario: Scenario) -> RasterResult:
    """Read a raster written by :meth:`RasterResult.save_npz` (or any writer of ``docs/raster.md``).

    The file must be of format ``vfexact.raster/1`` and match ``scenario``
    (its size, cell size and free cells).  Every key is checked for presence,
    shape and type; a missing, unknown or malformed key, or a ``cell_unsafe``
    that disagrees with the borders, raises :class:`~vfexact.errors.InputError`
    naming the file and the key.
    """
    name = str(path)

    def fail(msg: str) -> InputError:
        return InputError(f"{name}: {msg}")

    if not isinstance(scenario, Scenario):
        raise InputError(f"load_npz needs the Scenario the raster is about, got {type(scenario).__name__}")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise fail("no such file") from None
    except (OSError, ValueError, EOFError) as exc:
        raise fail(f"not a readable .npz file ({exc})") from None
    except Exception as exc:  # zipfile.BadZipFile and similar: not an npz archive
        raise fail(f"not a readable .npz file ({type(exc).__name__}: {exc})") from None

    if "format" not in data:
        raise fail("missing key 'format'; expected the format string 'vfexact.raster/1'")
    fmt = data["format"]
    if fmt.shape != () or fmt.dtype.kind != "U" or str(fmt) != FORMAT:
        raise fail(f"key 'format' is {fmt!r}; expected the string {FORMAT!r} (this reader knows only that version)")
    for k in _META_KEYS:
        if k not in data:
            raise fail(f"missing key {k!r}")

    def scalar_int(k: str) -> int:
        v = data[k]
        if v.shape != () or v.dtype.kind not in "iu":
            raise fail(f"key {k!r} must be a 0-d integer array, found shape {v.shape} dtype {v.dtype}")
        return int(v)

    def scalar_float(k: str) -> float:
        v = data[k]
        if v.shape != () or v.dtype.kind not in "fiu" or not math.isfinite(float(v)):
            raise fail(f"key {k!r} must be a 0-d finite number, found shape {v.shape} dtype {v.dtype}")
        return float(v)

    method = data["method"]
    if method.shape != () or method.dtype.kind != "U" or str(method) not in ("sample", "from_exact"):
        raise fail(f"key 'method' must be the string 'sample' or 'from_exact', found {method!r}")
    nx, ny = scalar_int("nx"), scalar_int("ny")
    if (nx, ny) != (scenario.nx, scenario.ny):
        raise fail(f"the raster is of a {nx}x{ny} map, the scenario is {scenario.nx}x{scenario.ny}")
    d = scalar_float("d")
    if d != float(scenario.d):
        raise fail(f"the raster has cell size d = {d}, the scenario {float(scenario.d)}")
    ds, dtheta = scalar_float("ds"), scalar_float("dtheta_deg")
    if not (ds > 0 and dtheta > 0):
        raise fail(f"keys 'ds' and 'dtheta_deg' must be > 0, found {ds} and {dtheta}")
    n_s, n_t = scalar_int("n_s"), scalar_int("n_theta")
    if n_s < 1 or n_t < 1:
        raise fail(f"keys 'n_s' and 'n_theta' must be >= 1, found {n_s} and {n_t}")
    spb = scalar_int("samples_per_bin")
    if spb < 0:
        raise fail(f"key 'samples_per_bin' must be >= 0, found {spb}")
    se = data["s_edges"]
    if se.shape != (n_s + 1,) or se.dtype.kind != "f":
        raise fail(f"key 's_edges' must be a float array of shape ({n_s + 1},), found shape {se.shape} dtype {se.dtype}")
    if not (se[0] == 0 and se[-1] == d and np.all(np.diff(se) > 0)):
        raise fail("key 's_edges' must increase strictly from 0 to d")
    te = data["theta_edges"]
    if te.shape != (4, n_t + 1) or te.dtype.kind != "f":
        raise fail(f"key 'theta_edges' must be a float array of shape (4, {n_t + 1}), found shape {te.shape} dtype {te.dtype}")
    for a, lo in enumerate(_LOW_DEG):
        if not (te[a, 0] == lo and te[a, -1] == lo + 180 and np.all(np.diff(te[a]) > 0)):
            raise fail(f"key 'theta_edges' row {a} (side {SIDE_NAMES[a]}) must increase strictly from {lo} to {lo + 180}")
    sides = data["sides"]
    if sides.shape != (4,) or sides.dtype.kind != "U" or tuple(str(s) for s in sides) != SIDE_NAMES:
        raise fail(f"key 'sides' must be the strings {list(SIDE_NAMES)}, found {sides!r}")

    L = BorderLayout(scenario)
    expected = {f"b_{i}_{j}_{s}" for (i, j) in L.cells for s in SIDE_NAMES}
    unknown = sorted(k for k in data if k not in expected and k not in _META_KEYS)
    if unknown:
        raise fail(f"unknown key {unknown[0]!r}" + (" (not a directed border into a free cell of the scenario)"
                                                    if unknown[0].startswith("b_") else ""))
    borders: dict[tuple[int, int, str], np.ndarray] = {}
    border_any = np.zeros(L.nb, dtype=bool)
    for k, (i, j) in enumerate(L.cells):
        for a, s in enumerate(SIDE_NAMES):
            key = f"b_{i}_{j}_{s}"
            if key not in data:
                raise fail(f"missing key {key!r} (the border into free cell ({i}, {j}) across side {s})")
            arr = data[key]
            if arr.shape != (n_s, n_t) or arr.dtype != np.bool_:
                raise fail(f"key {key!r} must be a bool array of shape ({n_s}, {n_t}), found shape {arr.shape} dtype {arr.dtype}")
            arr = np.array(arr, dtype=bool)
            arr.flags.writeable = False
            borders[(i, j, s)] = arr
            border_any[4 * k + a] = bool(arr.any())
    cu = data["cell_unsafe"]
    if cu.shape != (ny, nx) or cu.dtype != np.bool_:
        raise fail(f"key 'cell_unsafe' must be a bool array of shape ({ny}, {nx}), found shape {cu.shape} dtype {cu.dtype}")
    want = L.cell_unsafe(border_any)
    if not np.array_equal(cu, want):
        js, is_ = np.nonzero(cu != want)
        raise fail(f"key 'cell_unsafe' disagrees with the borders at cell ({int(is_[0])}, {int(js[0])}) "
                   f"(docs/raster.md, 'Cells')")
    cu = want
    cu.flags.writeable = False
    return RasterResult(scenario, ds, dtheta, se.astype(np.float64), te.astype(np.float64), str(method), spb,
                        borders, cu, {"source": name})


def border_bin_edges(d: Fraction, n_s: int, n_t: int) -> tuple[np.ndarray, np.ndarray]:
    s_edges = np.array([float(Fraction(d) * k / n_s) for k in range(n_s + 1)])
    rel = np.array([float(Fraction(180 * k, n_t)) for k in range(n_t + 1)])
    theta_edges = np.asarray(_LOW_DEG, dtype=float)[:, None] + rel[None, :]
    return s_edges, theta_edges


def _result(sc: Scenario, L: BorderLayout, U: np.ndarray, n_s: int, n_t: int, ds, dtheta, method: str,
            spb: int, stats: dict) -> RasterResult:
    """Assemble a result from the flat bin array ``U`` (``nb * n_s * n_t``)."""
    nbin = n_s * n_t
    per = U.reshape(L.nb, n_s, n_t)
    borders: dict[tuple[int, int, str], np.ndarray] = {}
    for k, (i, j) in enumerate(L.cells):
        for a, s in enumerate(SIDE_NAMES):
            arr = per[4 * k + a].copy()
            arr.flags.writeable = False
            borders[(i, j, s)] = arr
    border_any = U.reshape(L.nb, nbin).any(axis=1) if L.nb else np.zeros(0, dtype=bool)
    cu = L.cell_unsafe(border_any)
    cu.flags.writeable = False
    s_edges, theta_edges = border_bin_edges(sc.d, n_s, n_t)
    return RasterResult(sc, float(ds), float(dtheta), s_edges, theta_edges, method, spb, borders, cu, stats)


# ---------------------------------------------------------------------------
# one cell passage for many border configurations
# ---------------------------------------------------------------------------


class BinMapper:
    """Maps border samples through their cells: terminal-unsafe samples and edges to exit bins."""

    def __init__(self, sc: Scenario, L: BorderLayout, n_s: int, n_t: int, m: int):
        from .vecsim import cell_tables

        self.sc, self.L = sc, L
        self.n_s, self.n_t, self.m = n_s, n_t, m
        self.nbin = n_s * n_t
        self.d = float(sc.d)
        self.r = float(sc.r)
        self.tb = cell_tables(sc)
        self.outside_obstacle = sc.outside is Outside.OBSTACLE
        # index grid of free cells, padded by one so that neighbours off the map look up -1
        self.kgrid = np.full((sc.nx + 2, sc.ny + 2), -1, dtype=np.int64)
        for k, (i, j) in enumerate(L.cells):
            self.kgrid[i + 1, j + 1] = k
        # closed heading bins of every exact heading the engine can carry, on every side
        K = len(self.tb.cmd_int)
        self.exact_bins = np.zeros((K, 4, 2), dtype=np.int64)
        for h in range(K):
            q = Fraction(int(self.tb.cmd_int[h]), self.tb.den)
            for a in range(4):
                self.exact_bins[h, a] = _heading_bins_exact(q, a, n_t)
        # the heading sub-row of each (cell, side) whose exact heading is the cell's command or its
        # opposite (-1: none): those samples fly straight or meet a tie, decided exactly
        N = n_t * m
        self.coincide = np.full((L.nc, 4), -1, dtype=np.int64)
        for k, (i, j) in enumerate(L.cells):
            qc = Fraction(sc.heading(i, j))
            for a in range(4):
                for h in (qc, qc + 180):
                    u = ((h - _LOW_DEG[a]) % 360) * N / 90
                    if u.denominator == 1 and u.numerator % 2 == 1 and u < 2 * N:
                        self.coincide[k, a] = (u.numerator - 1) // 2
        self._runners = None

    # -- samples
    def samples(self, ks: np.ndarray):
        """Border samples of free cells ``ks``.

        Returns ``(src, k, a, lx, ly, theta, hrow)``: flat source bin, cell,
        entry side, cell-local position, heading in radians, and the index of
        the heading sub-row ``0 .. n_θ m - 1`` (its exact heading is
        ``lo + 90 (2 hrow + 1) / (n_θ m)`` degrees).
        """
        n_s, n_t, m, d = self.n_s, self.n_t, self.m, self.d
        sub = (np.arange(m) + 0.5) / m
        s_val = (np.arange(n_s)[:, None] + sub[None, :]).ravel() * (d / n_s)  # (n_s m,) metres
        q_val = (np.arange(n_t)[:, None] + sub[None, :]).ravel()  # (n_t m,) in bin units
        p_idx, q_idx = np.meshgrid(np.repeat(np.arange(n_s), m), np.repeat(np.arange(n_t), m), indexing="ij")
        S, Q = np.meshgrid(s_val, q_val, indexing="ij")
        _, R = np.meshgrid(s_val, np.arange(n_t * m), indexing="ij")
        flat_bin = (p_idx * n_t + q_idx).ravel()
        per_border = len(flat_bin)
        nk = len(ks)
        k_rep = np.repeat(ks, 4 * per_border)
        a_rep = np.tile(np.repeat(np.arange(4), per_border), nk)
        s_rep = np.tile(S.ravel(), 4 * nk)
        th_deg = np.asarray(_LOW_DEG, dtype=float)[a_rep] + np.tile(Q.ravel(), 4 * nk) * (180.0 / n_t)
        src = (4 * k_rep + a_rep) * self.nbin + np.tile(flat_bin, 4 * nk)
        zero = np.zeros_like(s_rep)
        full = np.full_like(s_rep, d)
        lx = np.select([a_rep == 0, a_rep == 2], [zero, full], s_rep)
        ly = np.select([a_rep == 1, a_rep == 3], [zero, full], s_rep)
        theta = np.mod(np.radians(th_deg), 2.0 * math.pi)
        hrow = np.tile(R.ravel(), 4 * nk)
        return src, k_rep, a_rep, lx, ly, theta, hrow

    def sample_heading(self, a: int, hrow: int) -> Fraction:
        """The exact heading (degrees) of heading sub-row ``hrow`` on side ``a``."""
        return _LOW_DEG[a] + Fraction(90 * (2 * hrow + 1), self.n_t * self.m)

    # -- vectorised passage
    def map_chunk(self, ks: np.ndarray):
        """(unsafe source bins, edges (src, tgt base, fs, ft), number of samples, number redone)."""
        from .vecsim import ACTIVE, FALLBACK, OBSTACLE, Rows, step_rows

        src, k_rep, a_rep, lx, ly, theta, hrow = self.samples(ks)
        n = len(src)
        cells = np.asarray(self.L.cells, dtype=np.int64).reshape(-1, 2)
        ci = cells[k_rep, 0]
        cj = cells[k_rep, 1]
        exact_rows = hrow == self.coincide[k_rep, a_rep]
        z = np.zeros(n)
        zi = np.zeros(n, dtype=np.int64)
        rows = Rows(
            sid=np.arange(n), ci=ci.copy(), cj=cj.copy(), lx=lx, ly=ly, ex=np.zeros(n, dtype=bool), hk=zi.copy(),
            hr=theta, steps=zi.copy(), s_ci=np.full(n, -10, dtype=np.int64), s_cj=zi.copy(), s_lx=z.copy(),
            s_ly=z.copy(), s_ex=np.zeros(n, dtype=bool), s_hk=zi.copy(), s_hr=z.copy(),
            power=np.ones(n, dtype=np.int64), lam=zi.copy(),
        )
        rows, codes = step_rows(rows, self.tb, self.sc.tie, self.d, self.r, self.outside_obstacle, 1 << 40)
        sid = rows.sid
        redo = exact_rows.copy()
        redo[sid[codes == FALLBACK]] = True
        ok = ~redo[sid]
        unsafe = np.zeros(n, dtype=bool)
        unsafe[sid[ok & (codes == OBSTACLE)]] = True
        act = np.nonzero(ok & (codes == ACTIVE))[0]
        e_src, e_tgt, e_fs, e_ft = [], [], [], []
        if len(act):
            s0 = sid[act]
            ni, nj = rows.ci[act], rows.cj[act]
            di = ni - ci[s0]
            dj = nj - cj[s0]
            # the side of the new cell it enters through: moving east enters across W, etc.
            a_new = np.select([di == 1, dj == 1, di == -1], [0, 1, 2], 3)
            s_new = np.where((a_new == 0) | (a_new == 2), rows.ly[act], rows.lx[act])
            ps0, ps1 = _closed_bins(s_new * (self.n_s / self.d), self.n_s)
            ex = rows.ex[act]
            pt = _heading_position(rows.hr[act], a_new, self.n_t)
            pt0, pt1 = _closed_bins(pt, self.n_t)
            if ex.any():
                hk = rows.hk[act][ex]
                pt0[ex] = self.exact_bins[hk, a_new[ex], 0]
                pt1[ex] = self.exact_bins[hk, a_new[ex], 1]
            kk = self.kgrid[ni + 1, nj + 1]
            tbid = 4 * kk + a_new
            e_src.append(src[s0])
            e_tgt.append(tbid * self.nbin + ps0 * self.n_t + pt0)
            e_fs.append(ps1 > ps0)
            e_ft.append(pt1 > pt0)
        redone = np.nonzero(redo)[0]
        if len(redone):
            exact = [self.sample_heading(int(a_rep[r]), int(hrow[r])) if exact_rows[r] else None for r in redone]
            u_ref, edges_ref = self._reference(src[redone], k_rep[redone], lx[redone], ly[redone], theta[redone], exact)
            unsafe[redone[u_ref]] = True
            for part, lst in zip(edges_ref, (e_src, e_tgt, e_fs, e_ft)):
                lst.append(part)
        cat = [np.concatenate(x) if x else np.zeros(0, dtype=t) for x, t in
               zip((e_src, e_tgt, e_fs, e_ft), (np.int64, np.int64, bool, bool))]
        return src[unsafe], cat, n, len(redone)

    # -- reference simulator for measure-zero events
    def _reference(self, src, k_rep, lx, ly, theta, exact):
        """One passage per sample with the reference simulator (float64, escalating to 60 digits).

        ``exact[n]`` is the sample's exact heading in degrees where it must be
        decided exactly (a coincidence with the command or its opposite), else None.
        """
        from .sim import (ESCALATE_DIGITS, Outcome, Escalate, exact_heading, FloatOps, Heading, MpOps,
                          Runner, snap_heading)

        if self._runners is None:
            self._runners = []
            for ops in (FloatOps(), MpOps(ESCALATE_DIGITS)):
                with ops.context():
                    self._runners.append((ops, Runner(self.sc, ops, 1)))
        unsafe = np.zeros(len(src), dtype=bool)
        e_src, e_tgt, e_fs, e_ft = [], [], [], []
        for n in range(len(src)):
            i, j = self.L.cells[int(k_rep[n])]
            theta_c = self.sc.heading(i, j)
            succs = None
            for ops, runner in self._runners:
                try:
                    with ops.context():
                        if exact[n] is not None:
                            h = exact_heading(ops, exact[n])
                        else:
                            h = snap_heading(ops, theta_c, Heading(None, ops.mod2pi(ops.num(float(theta[n])))))
                        succs = [nxt for _, nxt in runner.expand((i, j, ops.num(float(lx[n])), ops.num(float(ly[n])), h))]
                    break
                except Escalate:
                    continue
            assert succs is not None  # the 60-digit runner never escalates
            for nxt in succs:
                if nxt[0] == "end":
                    if nxt[1] is Outcome.OBSTACLE:
                        unsafe[n] = True
                    continue
                ni, nj, x1, y1, h1 = nxt[1]
                for tbid, b0, fs, ft in self._lookup(ni, nj, float(x1), float(y1), h1):
                    e_src.append(int(src[n]))
                    e_tgt.append(b0)
                    e_fs.append(fs)
                    e_ft.append(ft)
        return unsafe, (np.asarray(e_src, dtype=np.int64), np.asarray(e_tgt, dtype=np.int64),
                        np.asarray(e_fs, dtype=bool), np.asarray(e_ft, dtype=bool))

    def _lookup(self, i, j, x, y, h):
        """Closed bins of the configuration at local ``(x, y)`` with heading ``h`` entering free cell ``(i, j)``."""
        d, tol = self.d, 1e-9 * self.d
        k = self.L.index[(i, j)]
        on = [a for a, v in ((0, x), (1, y)) if abs(v) <= tol] + [a for a, v in ((2, x), (3, y)) if abs(v - d) <= tol]
        if not on:  # not on a side line: cannot happen after a passage; be conservative and use the nearest
            dist = (x, y, d - x, d - y)
            on = [int(np.argmin(dist))]
        exact = h.exact
        rad = float(h.rad)
        inside = []
        for a in on:
            if exact is not None:
                u = (Fraction(exact) - _LOW_DEG[a]) % 360
                into = 0 < u < 180
            else:
                u = (math.degrees(rad) - _LOW_DEG[a]) % 360.0
                into = 0.0 < u < 180.0
            if into:
                inside.append(a)
        out = []
        for a in inside or on:  # heading along the side line: the nearest (closed) bins of each side it is on
            s = y if a in (0, 2) else x
            ps0, ps1 = _closed_bins(np.array([s * self.n_s / d]), self.n_s)
            if exact is not None:
                pt0, pt1 = _heading_bins_exact(Fraction(exact), a, self.n_t)
            else:
                t0, t1 = _closed_bins(_heading_position(np.array([rad]), np.array([a]), self.n_t), self.n_t)
                pt0, pt1 = int(t0[0]), int(t1[0])
            tbid = 4 * k + a
            out.append((tbid, tbid * self.nbin + int(ps0[0]) * self.n_t + pt0, bool(ps1[0] > ps0[0]), pt1 > pt0))
        return out


# ---------------------------------------------------------------------------
# rasterize
# ---------------------------------------------------------------------------


def rasterize(
    scenario: Scenario,
    ds: float = 0.2,
    dtheta_deg: float = 3.6,
    progress: ProgressCallback | None = None,
    *,
    samples_per_bin: int = 1,
    chunk: int = 250_000,
) -> RasterResult:
    """Run the raster baseline (the paper's Algorithm 1) on ``scenario``.

    Parameters
    ----------
    scenario:
        The scenario.
    ds:
        Requested position bin size in metres (> 0): ``n_s = ceil(d / ds)``
        equal bins of width ``d / n_s`` per border.
    dtheta_deg:
        Requested heading bin size in degrees (in ``(0, 180]``):
        ``n_θ = ceil(180 / dθ)`` equal bins of ``180 / n_θ`` degrees per
        border.  ``ds`` and ``dtheta_deg`` are read as exact decimals.
    progress:
        Called as ``progress(done, total)``: free cells whose border samples
        have been mapped, out of all free cells, then once more at the end of
        the propagation with ``done == total``.
    samples_per_bin:
        ``k``: each bin is sampled at the centres of a ``k x k`` sub-grid
        (``k = 1``, the default as in the paper: the bin centre).
    chunk:
        Samples mapped together (a memory bound; the result does not depend on it).

    Returns
    -------
    RasterResult
        The bins of every directed border into a free cell and the
        raster-unsafe cells.  Floating point throughout (with the reference
        simulator for measure-zero events): a baseline, not a certificate.
    """
    if not isinstance(scenario, Scenario):
        raise InputError(f"rasterize needs a Scenario (see vfexact.load_scenario), got {type(scenario).__name__}")
    n_s, n_t = bin_counts(scenario.d, ds, dtheta_deg)
    if isinstance(samples_per_bin, bool) or not isinstance(samples_per_bin, int) or samples_per_bin < 1:
        raise InputError(f"samples_per_bin must be a positive integer, got {samples_per_bin!r}")
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError(f"chunk must be a positive integer, got {chunk!r}")
    t0 = time.perf_counter()
    L = BorderLayout(scenario)
    m = samples_per_bin
    nbin = n_s * n_t
    per_cell = 4 * nbin * m * m
    if per_cell * L.nc > MAX_SAMPLES:
        raise InputError(
            f"{per_cell * L.nc} samples ({L.nc} free cells x 4 borders x {n_s} x {n_t} bins x {m * m} per bin) "
            f"exceed the limit of {MAX_SAMPLES}; choose coarser bins"
        )
    M = BinMapper(scenario, L, n_s, n_t, m)
    U = np.zeros(L.nb * nbin, dtype=bool)
    parts = []
    n_samples = n_redone = 0
    per_chunk = max(1, chunk // per_cell)
    for c0 in range(0, L.nc, per_chunk):
        ks = np.arange(c0, min(L.nc, c0 + per_chunk), dtype=np.int64)
        bad_src, edges, n, r = M.map_chunk(ks)
        U[bad_src] = True
        parts.append(edges)
        n_samples += n
        n_redone += r
        if progress is not None:
            progress(int(ks[-1]) + 1, L.nc)
    t_map = time.perf_counter() - t0
    if parts:
        src, tgt, fs, ft = (np.concatenate([p[f] for p in parts]) for f in range(4))
    else:  # pragma: no cover - a scenario has at least one free cell
        src = tgt = np.zeros(0, dtype=np.int64)
        fs = ft = np.zeros(0, dtype=bool)
    rounds, evaluations = _propagate(L, U, nbin, n_t, src, tgt, fs, ft)
    if progress is not None:
        progress(L.nc, L.nc)
    stats = {
        "free_cells": L.nc,
        "directed_borders": L.nb,
        "samples": n_samples,
        "samples_redone_by_reference": n_redone,
        "edges": int(len(src)),
        "rounds": rounds,
        "cell_evaluations": evaluations,
        "seconds_mapping": t_map,
        "seconds_total": time.perf_counter() - t0,
    }
    stats["seconds_propagation"] = stats["seconds_total"] - t_map
    return _result(scenario, L, U, n_s, n_t, ds, dtheta_deg, "sample", m, stats)


def _propagate(L: BorderLayout, U: np.ndarray, nbin: int, n_t: int, src, tgt, fs, ft) -> tuple[int, int]:
    """Least fixed point of ``U[src] |= U[any closed bin of tgt]``, by a worklist over cells (in place)."""
    order = np.argsort(src, kind="stable")
    src, tgt, fs, ft = src[order], tgt[order], fs[order], ft[order]
    t1 = tgt + fs * n_t
    t2 = tgt + ft
    t3 = t1 + ft
    per_cell = 4 * nbin
    ptr = np.searchsorted(src, np.arange(L.nc + 1, dtype=np.int64) * per_cell)

    def upstream_of(bids: np.ndarray) -> np.ndarray:
        up = L.upstream[bids]
        return np.unique(up[up >= 0])

    seeded = np.nonzero(U.reshape(L.nb, nbin).any(axis=1))[0] if L.nb else np.zeros(0, dtype=np.int64)
    work = upstream_of(seeded)
    rounds = evaluations = 0
    while len(work):
        rounds += 1
        evaluations += len(work)
        lo, hi = ptr[work], ptr[work + 1]
        lens = hi - lo
        total = int(lens.sum())
        if total == 0:
            break
        starts = np.repeat(lo - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
        idx = starts + np.arange(total)
        val = U[tgt[idx]] | U[t1[idx]] | U[t2[idx]] | U[t3[idx]]
        hit = src[idx[val]]
        new = np.unique(hit[~U[hit]])
        if not len(new):
            break
        U[new] = True
        work = upstream_of(np.unique(new // nbin))
    return rounds, evaluations


# ---------------------------------------------------------------------------
# from the exact verifier
# ---------------------------------------------------------------------------


def _meets(bin_edges: np.ndarray, box_edges: np.ndarray, tol: float) -> np.ndarray:
    """``(n_bins, n_boxes)``: closed bin ``[e_a, e_a+1]`` meets closed box ``[f_p, f_p+1]`` (widened by ``tol``)."""
    b0, b1 = bin_edges[:-1, None] - tol, bin_edges[1:, None] + tol
    f0, f1 = box_edges[None, :-1], box_edges[None, 1:]
    return (f0 <= b1) & (b0 <= f1)


def from_exact(verify_result, ds: float = 0.2, dtheta_deg: float = 3.6) -> RasterResult:
    """The conservative raster of a :class:`vfexact.verify.VerifyResult` on the bins of :func:`rasterize`.

    A bin is True iff the certified **outer** set of its border meets the
    closed bin: an outer box of the 2-D part intersects it, or an outer
    segment of an exact-heading line passes through it (a line on a bin edge
    passes through both neighbouring bins).  Bins are widened by ``1e-9`` of
    their extent for the float comparison, so the raster can only grow.
    Every configuration of ``B_b`` lies in an outer box, so every bin that
    contains an unsafe configuration is True.  ``cell_unsafe`` follows the
    same rule as :func:`rasterize`; it is False exactly for the cells the
    verifier proved safe.
    """
    from .verify import VerifyResult

    if not isinstance(verify_result, VerifyResult):
        raise InputError(f"from_exact needs a vfexact.verify.VerifyResult, got {type(verify_result).__name__}")
    t0 = time.perf_counter()
    sc = verify_result.scenario
    n_s, n_t = bin_counts(sc.d, ds, dtheta_deg)
    L = BorderLayout(sc)
    if n_s * n_t * L.nb > MAX_SAMPLES:
        raise InputError(f"{n_s * n_t * L.nb} bins exceed the limit of {MAX_SAMPLES}; choose coarser bins")
    s_edges, theta_edges = border_bin_edges(sc.d, n_s, n_t)
    d = float(sc.d)
    s_tol = 1e-9 * d / n_s
    h_tol = 1e-9 * math.pi / n_t
    theta_rad = np.radians(theta_edges)
    U = np.zeros((L.nb, n_s, n_t), dtype=bool)
    cache: dict = {}
    for k, (i, j) in enumerate(L.cells):
        for a, side in enumerate(SIDE_NAMES):
            tube = verify_result.border_set(i, j, side)
            out = U[4 * k + a]
            if tube.outer2.any():
                key = ("2", a, tube.s_edges.tobytes(), tube.heading_edges.tobytes())
                hit = cache.get(key)
                if hit is None:
                    hit = cache[key] = (
                        _meets(s_edges, np.asarray(tube.s_edges, dtype=float), s_tol).astype(np.int64),
                        _meets(theta_rad[a], np.asarray(tube.heading_edges, dtype=float), h_tol).astype(np.int64),
                    )
                ms, mh = hit
                out |= (ms @ tube.outer2.astype(np.int64) @ mh.T) > 0
            for h, (outer, _inner) in tube.lines.items():
                if not outer.any():
                    continue
                key = ("1", tube.line_edges.tobytes())
                ml = cache.get(key)
                if ml is None:
                    ml = cache[key] = _meets(s_edges, np.asarray(tube.line_edges, dtype=float), s_tol).astype(np.int64)
                rows = (ml @ outer.astype(np.int64)) > 0
                q0, q1 = _heading_bins_exact(Fraction(h), a, n_t)
                out[rows, q0:q1 + 1] = True
    stats = {"free_cells": L.nc, "directed_borders": L.nb, "seconds_total": time.perf_counter() - t0}
    return _result(sc, L, U.reshape(-1), n_s, n_t, ds, dtheta_deg, "from_exact", 0, stats)
