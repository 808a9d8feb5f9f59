"""Raster validation: a raster of border sets compared bin by bin with the exact verifier.

What it computes
----------------
A raster (:class:`vfexact.raster.RasterResult`, ``docs/raster.md``) says, for
every bin of every directed border into a free cell, whether the bin is
unsafe.  The exact verifier (:func:`vfexact.verify.verify`) encloses the true
set ``B_b`` of every border between an **outer** set ``O_b`` (every unsafe
configuration lies in it) and an **inner** set ``I_b ⊆ B_b`` (every
configuration in it is unsafe).  On the raster's own bins this gives two
exact rasters:

* the **outer raster**: the closed bin meets ``O_b`` (bins widened by
  ``1e-9`` of their size for the float comparison, so it can only grow; the
  same rule as :func:`vfexact.raster.from_exact`).  A bin where it is False
  provably holds no unsafe configuration.
* the **inner raster**: ``I_b`` meets the bin with positive measure, i.e. an
  inner 2-D box overlaps the open bin, or an inner segment of an
  exact-heading line crosses the bin's interior (bins shrunk by ``1e-9`` of
  their size, so it can only shrink).  A bin where it is True provably holds
  unsafe configurations.

Every bin falls into exactly one category (:data:`CATEGORIES`):

=====================  ===========  =================================================
category               raster says  exact verifier
=====================  ===========  =================================================
``agree_safe``         0            outer raster False: no unsafe configuration
``missed``             0            inner raster True: unsafe configurations (proved)
``possibly_missed``    0            outer True, inner False: undecided
``agree_unsafe``       1            inner raster True
``possibly_spurious``  1            outer True, inner False: undecided
``spurious``           1            outer raster False: no unsafe configuration (proved)
=====================  ===========  =================================================

Only ``missed`` and ``spurious`` are errors of the raster that are proved;
the two "possibly" categories are undecided at the verifier's resolution and
are never counted as either agreement or error.

Per free cell, the bins of its four entry borders are counted, and the
raster's cell verdict is set against the verifier's (``missed`` cell: the
raster says safe, the verifier proved it unsafe; ``spurious`` cell: the
raster says unsafe, the verifier proved it safe).

Explaining the missed bins
--------------------------
A sampled raster misses thin unsafe sets: a bin is 0 when none of its
samples is unsafe.  For every ``missed`` bin the raster's own samples in it
(the ``k x k`` sub-grid centres of ``rasterize``; the bin centre for
``samples_per_bin = 1``) are classified by the verifier's follower, the
procedure behind :meth:`vfexact.verify.VerifyResult.classify`, applied to the
border configuration itself.  The explanation of the bin
(:data:`EXPLANATIONS`):

* ``"sampling"``: every sample is classified safe; the raster's samples are
  right and the unsafe set lies between them;
* ``"propagation"``: a sample is proved unsafe, and its one cell passage
  (the reference simulator, as the raster maps the samples it hands to it)
  neither reaches the obstacle nor lands in a bin the raster says is 1; the
  bins it lands in hold that unsafe continuation and are 0 themselves, and
  the same holds, recursively, for every bin reached this way.  The raster's
  0 is then what Algorithm 1 gives from bins whose samples do not show the
  unsafe configurations landing there (``docs/raster.md``, "Error modes");
* ``"raster_inconsistent"``: a sample proved unsafe whose passage reaches the
  obstacle or lands in a bin the raster says is 1, in the bin or in a bin
  reached from it: the raster contradicts its own algorithm (a raster bug, or
  a float error at a bin edge);
* ``"sample_undecided"``: no sample is proved unsafe and some are undecided;
* ``"no_samples"``: the raster has no samples (``from_exact``, or a foreign
  file with ``samples_per_bin = 0``);
* ``"budget"``: the search met more than :data:`EXPLAIN_BUDGET` bins.

The first two are sampling effects (:data:`EXPLAINED`); every other missed
bin is listed as not explained.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from .errors import InputError
from .geometry import HEADING_RANGE_DEG, Side
from .scenario import CellKind, Outside, Scenario, Tie, exact_text
from .palette import HATCH_INK, OKABE_ITO, STATUS, WITNESS

__all__ = [
    "SCHEMA",
    "CATEGORIES",
    "CELL_CATEGORIES",
    "RasterComparison",
    "CellComparison",
    "compare_raster",
    "plot_comparison",
]

#: The ``schema`` entry of the JSON report.
SCHEMA = "vfexact.compare-raster/2"
#: Bin categories, in the order of their codes in :attr:`RasterComparison.categories`.
CATEGORIES = ("agree_safe", "missed", "possibly_missed", "agree_unsafe", "possibly_spurious", "spurious")
AGREE_SAFE, MISSED, POSSIBLY_MISSED, AGREE_UNSAFE, POSSIBLY_SPURIOUS, SPURIOUS = range(6)
#: Cell categories: the raster's cell verdict against the verifier's.
CELL_CATEGORIES = CATEGORIES
SIDE_NAMES = ("W", "S", "E", "N")
_LOW_DEG = tuple(HEADING_RANGE_DEG[Side(s)][0] for s in SIDE_NAMES)
#: relative widening (outer) and shrinking (inner) of a bin for the float comparison
BIN_EPS = 1e-9
#: worst cells kept in the report
WORST = 10


# ---------------------------------------------------------------------------
# the exact rasters
# ---------------------------------------------------------------------------


def _overlap(bin_edges: np.ndarray, box_edges: np.ndarray, tol: np.ndarray, closed: bool) -> np.ndarray:
    """``(n_bins, n_boxes)`` int matrix: bin ``[e_a, e_a+1]`` meets box ``[f_p, f_p+1]``.

    ``closed``: the closed bin widened by ``tol`` meets the closed box.  Else
    the open bin shrunk by ``tol`` overlaps the box with positive length.
    """
    b0, b1 = bin_edges[:-1, None], bin_edges[1:, None]
    t = tol[:, None]
    f0, f1 = box_edges[None, :-1], box_edges[None, 1:]
    if closed:
        hit = (f0 <= b1 + t) & (b0 - t <= f1)
    else:
        hit = (f0 < b1 - t) & (b0 + t < f1)
    return hit.astype(np.int64)


def _line_rows(theta_deg: np.ndarray, h: float, tol: np.ndarray, closed: bool) -> np.ndarray:
    """Heading bins (bool, ``(n_theta,)``) of one side met by the exact heading ``h`` (degrees)."""
    lo, hi = theta_deg[:-1], theta_deg[1:]
    if closed:
        return (lo - tol <= h) & (h <= hi + tol)
    return (lo + tol < h) & (h < hi - tol)


def _exact_rasters(tubes: dict, s_edges: np.ndarray, theta_edges: np.ndarray):
    """``{(i, j, side): (outer, inner)}`` bool ``(n_s, n_theta)`` rasters of the verifier's sets ``tubes``."""
    s_tol = BIN_EPS * np.diff(s_edges)
    t_tol_deg = BIN_EPS * np.diff(theta_edges, axis=1)
    theta_rad = np.radians(theta_edges)
    t_tol_rad = BIN_EPS * np.diff(theta_rad, axis=1)
    n_s, n_t = len(s_edges) - 1, theta_edges.shape[1] - 1
    cache: dict = {}
    out: dict = {}

    def mats(kind: str, a: int, edges: np.ndarray, closed: bool) -> np.ndarray:
        key = (kind, a, closed, edges.tobytes())
        m = cache.get(key)
        if m is None:
            if kind == "s":
                m = _overlap(s_edges, edges, s_tol, closed)
            else:
                m = _overlap(theta_rad[a], edges, t_tol_rad[a], closed)
            cache[key] = m
        return m

    for (i, j, side), tube in tubes.items():
        a = SIDE_NAMES.index(side)
        sets = []
        for which, closed in (("outer", True), ("inner", False)):
            r = np.zeros((n_s, n_t), dtype=bool)
            arr2 = tube.outer2 if which == "outer" else tube.inner2
            if arr2.any():
                ms = mats("s", a, np.asarray(tube.s_edges, dtype=float), closed)
                mh = mats("h", a, np.asarray(tube.heading_edges, dtype=float), closed)
                r |= (ms @ arr2.astype(np.int64) @ mh.T) > 0
            for h, (o, inn) in tube.lines.items():
                seg = o if which == "outer" else inn
                if not seg.any():
                    continue
                ml = mats("s", a, np.asarray(tube.line_edges, dtype=float), closed)
                rows = (ml @ seg.astype(np.int64)) > 0
                cols = _line_rows(theta_edges[a], float(Fraction(h)), t_tol_deg[a], closed)
                r |= rows[:, None] & cols[None, :]
            r.flags.writeable = False
            sets.append(r)
        out[(i, j, side)] = (sets[0], sets[1])
    return out


# ---------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CellComparison:
    """One free cell: the raster's verdict against the verifier's, and its entry borders' bins by category."""

    cell: tuple[int, int]
    raster: str  # "unsafe" / "safe" (the raster's cell rule, docs/raster.md)
    exact: str  # "unsafe" / "safe" / "undecided" (VerifyResult.cell_status)
    category: str  # one of CELL_CATEGORIES
    bins: dict  # category -> number of bins over the cell's four entry borders

    def to_dict(self) -> dict:
        return {"i": self.cell[0], "j": self.cell[1], "raster": self.raster, "exact": self.exact,
                "category": self.category, "bins": dict(self.bins)}


def _cell_category(raster_unsafe: bool, exact: str) -> str:
    if exact == "undecided":
        return "possibly_spurious" if raster_unsafe else "possibly_missed"
    if raster_unsafe:
        return "agree_unsafe" if exact == "unsafe" else "spurious"
    return "missed" if exact == "unsafe" else "agree_safe"


@dataclass(frozen=True, eq=False)
class RasterComparison:
    """A raster compared bin by bin with the exact verifier (module docstring, ``docs/compare.md``).

    Attributes
    ----------
    scenario:
        The scenario.
    n_s, n_theta, s_edges, theta_edges:
        The raster's bins (``theta_edges`` in degrees, one row per side W, S, E, N).
    raster_method, samples_per_bin:
        How the raster was made (``"sample"`` or ``"from_exact"``; ``k`` of its ``k x k`` samples).
    settings:
        The verifier's settings (a dict of :class:`vfexact.verify.VerifySettings`).
    inductive:
        The verifier's inductive check of its outer set.
    raster, outer, inner:
        ``{(i, j, side): (n_s, n_theta) bool}``: the raster, the outer and the inner raster.
    categories:
        ``{(i, j, side): (n_s, n_theta) int8}``: the code of each bin's category
        (an index into :data:`CATEGORIES`).
    counts:
        ``{category: number of bins}`` over all borders into free cells.
    cells:
        One :class:`CellComparison` per free cell, row by row from the south-west.
    worst_cells:
        Free cells with missed or possibly missed bins, most ``missed`` bins
        first, then most ``possibly_missed``, then row by row.
    missed_bins:
        One dict per ``missed`` bin: ``border`` ``(i, j, side)``, ``bin``
        ``(p, q)``, the ``samples`` ``[(s, theta_deg), ...]`` the raster
        used, their ``verdicts``, the ``explanation`` (one of
        :data:`EXPLANATIONS`) with a ``detail`` text where it is not
        explained, ``via`` (the bins its unsafe samples land in, for
        ``"propagation"``) and ``explained`` (the explanation is one of
        :data:`EXPLAINED`: a sampling effect).
    tubes:
        ``{(i, j, side): BorderTube}``: the verifier's sets, for the picture.
    """

    scenario: Scenario
    n_s: int
    n_theta: int
    s_edges: np.ndarray
    theta_edges: np.ndarray
    raster_method: str
    samples_per_bin: int
    settings: dict
    inductive: bool
    raster: dict
    outer: dict
    inner: dict
    categories: dict
    counts: dict
    cells: tuple
    worst_cells: tuple
    missed_bins: tuple
    raster_info: dict = field(default_factory=dict)
    tubes: dict = field(default_factory=dict, repr=False)

    def _tube(self, key):
        """The verifier's :class:`~vfexact.verify.BorderTube` of border ``key`` (for the picture), or None."""
        return self.tubes.get(key)

    # -- queries
    def border(self, i: int, j: int, side: str) -> np.ndarray:
        """The ``(n_s, n_theta)`` category codes of the border into free cell ``(i, j)`` across ``side``."""
        try:
            return self.categories[(int(i), int(j), Side(side).value)]
        except (KeyError, ValueError):
            raise InputError(f"({i}, {j}, {side}) is not a directed border into a free cell of the scenario") from None

    def border_counts(self, key) -> dict:
        arr = self.categories[key]
        n = np.bincount(arr.ravel(), minlength=len(CATEGORIES))
        return {c: int(n[a]) for a, c in enumerate(CATEGORIES)}

    def cell(self, i: int, j: int) -> CellComparison:
        for c in self.cells:
            if c.cell == (int(i), int(j)):
                return c
        raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario")

    def cell_counts(self) -> dict:
        """``{category: number of free cells}`` of the cell verdicts."""
        out = {c: 0 for c in CELL_CATEGORIES}
        for c in self.cells:
            out[c.category] += 1
        return out

    def explanation(self) -> dict:
        """How the ``missed`` bins are explained: counts per explanation (module docstring, ``docs/compare.md``)."""
        out = {"missed_bins": len(self.missed_bins)}
        for why in EXPLANATIONS:
            out[why] = sum(1 for m in self.missed_bins if m["explanation"] == why)
        out["explained"] = out["sampling"] + out["propagation"]
        out["not_explained"] = out["missed_bins"] - out["explained"]
        return out

    def worst_border(self):
        """The border with the most missed bins (then possibly missed, spurious, possibly spurious); None if
        every bin agrees."""
        best, best_key = None, None
        for key in self.categories:
            c = self.border_counts(key)
            rank = (c["missed"], c["possibly_missed"], c["spurious"], c["possibly_spurious"])
            if rank > (0, 0, 0, 0) and (best is None or rank > best):
                best, best_key = rank, key
        return best_key

    def any_missed(self) -> bool:
        return self.counts["missed"] > 0

    # -- report
    def to_dict(self) -> dict:
        """The JSON-ready report (schema ``vfexact.compare-raster/2``, ``docs/compare.md``); deterministic."""
        sc = self.scenario
        borders = []
        for (i, j, side), arr in self.categories.items():
            c = self.border_counts((i, j, side))
            if c["agree_safe"] + c["agree_unsafe"] == arr.size:
                continue
            borders.append({
                "i": i, "j": j, "side": side, "bins": c,
                "missed": [[int(p), int(q)] for p, q in zip(*np.nonzero(arr == MISSED))],
                "spurious": [[int(p), int(q)] for p, q in zip(*np.nonzero(arr == SPURIOUS))],
            })
        wb = self.worst_border()
        worst = []
        for (i, j) in self.worst_cells[:WORST]:
            b = self.cell(i, j).bins
            worst.append({"i": i, "j": j, "missed": b["missed"], "possibly_missed": b["possibly_missed"],
                          "spurious": b["spurious"]})
        not_explained = [
            {"i": m["border"][0], "j": m["border"][1], "side": m["border"][2], "p": m["bin"][0], "q": m["bin"][1],
             "explanation": m["explanation"], "detail": m["detail"],
             "samples": [{"s": s, "theta_deg": t, "verdict": v}
                         for (s, t), v in zip(m["samples"], m["verdicts"] or (None,) * len(m["samples"]))]}
            for m in self.missed_bins if not m["explained"]
        ]
        total = sum(self.counts.values())
        return {
            "schema": SCHEMA,
            "scenario": {
                "name": sc.name, "nx": sc.nx, "ny": sc.ny,
                "cell_size": float(sc.d), "cell_size_exact": exact_text(Fraction(sc.d)),
                "turn_radius": float(sc.r), "turn_radius_exact": exact_text(Fraction(sc.r)),
                "tie": Tie(sc.tie).value, "outside": Outside(sc.outside).value,
                "free_cells": len(self.cells),
            },
            "raster": {
                "method": self.raster_method, "samples_per_bin": self.samples_per_bin,
                "n_s": self.n_s, "n_theta": self.n_theta,
                "s_edges": [float(v) for v in self.s_edges],
                "theta_edges_deg": [[float(v) for v in row] for row in self.theta_edges],
                **self.raster_info,
            },
            "verifier": {"settings": dict(self.settings), "inductive_check": bool(self.inductive)},
            "bins": {"total": total, **{c: int(self.counts[c]) for c in CATEGORIES}},
            "cells": {c: n for c, n in self.cell_counts().items()},
            "explanation": {**self.explanation(), "bins": not_explained},
            "worst_cells": worst,
            "worst_border": None if wb is None else {"i": wb[0], "j": wb[1], "side": wb[2],
                                                     "bins": self.border_counts(wb)},
            "cell_table": [c.to_dict() for c in self.cells],
            "borders": borders,
        }

    def to_json(self, path) -> None:
        """Write :meth:`to_dict` as JSON (sorted keys, one space indent): the same inputs give the same bytes."""
        text = json.dumps(self.to_dict(), indent=1, sort_keys=True, allow_nan=False) + "\n"
        try:
            Path(path).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


# ---------------------------------------------------------------------------
# checks
# ---------------------------------------------------------------------------


def _same_map(a: Scenario, b: Scenario) -> str | None:
    """Why the two scenarios are not the same map and model (None if they are); names are not compared."""
    if (a.nx, a.ny) != (b.nx, b.ny):
        return f"the raster is of a {a.nx}x{a.ny} map, the verified scenario is {b.nx}x{b.ny}"
    if Fraction(a.d) != Fraction(b.d):
        return f"the raster has cell size d = {exact_text(Fraction(a.d))}, the verified scenario {exact_text(Fraction(b.d))}"
    if Fraction(a.r) != Fraction(b.r):
        return (f"the raster has turning radius r = {exact_text(Fraction(a.r))}, "
                f"the verified scenario {exact_text(Fraction(b.r))}")
    if a.tie != b.tie or a.outside != b.outside:
        return (f"the raster has tie = {Tie(a.tie).value}, outside = {Outside(a.outside).value}; the verified "
                f"scenario tie = {Tie(b.tie).value}, outside = {Outside(b.outside).value}")
    for j in range(a.ny):
        for i in range(a.nx):
            ca, cb = a.grid[j][i], b.grid[j][i]
            if ca != cb:
                def txt(c):
                    return c.name.lower() if isinstance(c, CellKind) else f"heading {exact_text(c)}"
                return f"cell ({i}, {j}) is {txt(ca)} in the raster's scenario, {txt(cb)} in the verified one"
    return None


def _check_raster(ras, sc: Scenario) -> None:
    from .raster import RasterResult

    if not isinstance(ras, RasterResult):
        raise InputError(f"compare_raster needs a vfexact.raster.RasterResult, got {type(ras).__name__}")
    why = _same_map(ras.scenario, sc)
    if why:
        raise InputError(f"the raster does not match the scenario: {why}")
    se = np.asarray(ras.s_edges)
    te = np.asarray(ras.theta_edges)
    if se.ndim != 1 or len(se) < 2 or se.dtype.kind != "f":
        raise InputError(f"the raster's s_edges must be a float array of at least 2 edges, found shape {se.shape}")
    n_s = len(se) - 1
    if not (se[0] == 0 and se[-1] == float(sc.d) and np.all(np.diff(se) > 0)):
        raise InputError(f"the raster's s_edges must increase strictly from 0 to d = {float(sc.d)}")
    if te.ndim != 2 or te.shape[0] != 4 or te.shape[1] < 2 or te.dtype.kind != "f":
        raise InputError(f"the raster's theta_edges must be a float array of shape (4, n_theta + 1), found {te.shape}")
    n_t = te.shape[1] - 1
    for a, lo in enumerate(_LOW_DEG):
        if not (te[a, 0] == lo and te[a, -1] == lo + 180 and np.all(np.diff(te[a]) > 0)):
            raise InputError(f"the raster's theta_edges row {a} (side {SIDE_NAMES[a]}) must increase strictly "
                             f"from {lo} to {lo + 180}")
    want = {(i, j, s) for (i, j) in sc.free_cells() for s in SIDE_NAMES}
    have = set(ras.borders)
    if have != want:
        extra = sorted(have - want)
        missing = sorted(want - have)
        if missing:
            i, j, s = missing[0]
            raise InputError(f"the raster has no border array for ({i}, {j}, {s}) (into free cell ({i}, {j}) "
                             f"across side {s})")
        i, j, s = extra[0]
        raise InputError(f"the raster has a border array ({i}, {j}, {s}) that is not a border into a free cell")
    for key in sorted(want):
        arr = np.asarray(ras.borders[key])
        if arr.shape != (n_s, n_t) or arr.dtype != np.bool_:
            raise InputError(f"the raster's border {key} must be a bool array of shape ({n_s}, {n_t}) like its "
                             f"edges, found shape {arr.shape} dtype {arr.dtype}")


# ---------------------------------------------------------------------------
# samples of the raster and their verdicts
# ---------------------------------------------------------------------------


def _uniform(ras) -> bool:
    from .raster import border_bin_edges

    se, te = border_bin_edges(ras.scenario.d, ras.n_s, ras.n_theta)
    return bool(np.array_equal(se, ras.s_edges) and np.array_equal(te, ras.theta_edges))


def _bin_samples(ras, a: int, p: int, q: int, uniform: bool):
    """The raster's ``k x k`` samples of bin ``(p, q)`` on side ``a``: ``[(s, theta_deg float, exact deg | None)]``.

    Computed as :func:`vfexact.raster.rasterize` computes them (position in
    metres, heading in float degrees, and the exact rational heading where
    the bins are the uniform ones ``rasterize`` writes).
    """
    m = int(ras.samples_per_bin)
    if m < 1:
        return []
    n_s, n_t = ras.n_s, ras.n_theta
    d = float(ras.scenario.d)
    out = []
    for u in range(m):
        for v in range(m):
            if uniform:
                s = (p + (u + 0.5) / m) * (d / n_s)
                th = _LOW_DEG[a] + (q + (v + 0.5) / m) * (180.0 / n_t)
                exact = _LOW_DEG[a] + Fraction(90 * (2 * (q * m + v) + 1), n_t * m)
            else:
                s0, s1 = ras.s_edges[p], ras.s_edges[p + 1]
                t0, t1 = ras.theta_edges[a, q], ras.theta_edges[a, q + 1]
                s = s0 + (u + 0.5) / m * (s1 - s0)
                th = t0 + (v + 0.5) / m * (t1 - t0)
                exact = None
            out.append((float(s), float(th), exact))
    return out


def _classify_border(vres, keys, samples) -> list[str]:
    """Verdicts of border configurations ``(border key, (s, theta_deg, exact))`` by the verifier's follower.

    The same procedure :meth:`VerifyResult.classify` applies to a point on a
    border line, given the border configuration directly so that its position
    and heading are not rounded into map coordinates; a sample whose exact
    heading is one of the border's exact-heading lines is followed on that line.
    """
    return vres.classify_border([(key, s, t_deg, exact) for key, (s, t_deg, exact) in zip(keys, samples)])


#: bins whose samples the explanation of the missed bins may classify, over one comparison
EXPLAIN_BUDGET = 20_000


class _Explainer:
    """Why the raster is 0 in bins that hold unsafe configurations (module docstring).

    A bin is ``(i, j, side, p, q)``.  Its status:

    * ``"sampling"``: every raster sample in it is classified safe;
    * ``"propagation"``: some sample is proved unsafe, and the one cell
      passage of every such sample (the reference simulator, as the raster
      maps samples it hands to it) neither reaches the obstacle nor lands in a
      bin the raster says is 1: the raster's 0 follows, by Algorithm 1, from
      the 0 of the bins it lands in, which then hold that unsafe
      continuation (their ``children``);
    * ``"raster_inconsistent"``: a sample proved unsafe whose passage reaches
      the obstacle or lands in a bin the raster says is 1, although the bin
      is 0: a contradiction of Algorithm 1 (a raster bug or a float error);
    * ``"sample_undecided"``: no sample proved unsafe, some undecided;
    * ``"no_samples"``: the raster records no samples (``samples_per_bin = 0``).
    """

    def __init__(self, vres, ras, uniform: bool):
        self.vres, self.ras, self.uniform = vres, ras, uniform
        self.sc = ras.scenario
        self.cells = self.sc.free_cells()
        self.index = {c: k for k, c in enumerate(self.cells)}
        self.status: dict = {}
        self.children: dict = {}
        self.detail: dict = {}
        self.verdicts: dict = {}
        self.samples: dict = {}
        self._mapper = None

    def _samples(self, b):
        hit = self.samples.get(b)
        if hit is None:
            i, j, side, p, q = b
            hit = self.samples[b] = _bin_samples(self.ras, SIDE_NAMES.index(side), p, q, self.uniform)
        return hit

    def mapper(self):
        if self._mapper is None:
            from .raster import BorderLayout, BinMapper

            self._mapper = BinMapper(self.sc, BorderLayout(self.sc), self.ras.n_s, self.ras.n_theta,
                                   int(self.ras.samples_per_bin))
        return self._mapper

    def _passage(self, b, v: int):
        """(reaches the obstacle, landing bins) of sample ``v`` of bin ``b``: one cell passage."""
        i, j, side, p, q = b
        a = SIDE_NAMES.index(side)
        k = self.index[(i, j)]
        s, t_deg, exact = self._samples(b)[v]
        M = self.mapper()
        m = int(self.ras.samples_per_bin)
        hrow = q * m + (v % m)
        d = float(self.sc.d)
        lx = {0: 0.0, 2: d}.get(a, s)
        ly = {1: 0.0, 3: d}.get(a, s)
        theta = float(np.mod(np.radians(t_deg), 2.0 * math.pi))
        ex = exact if (exact is not None and M.coincide[k, a] == hrow) else None
        unsafe, (src, tgt, fs, ft) = M._reference(np.array([0], dtype=np.int64), np.array([k], dtype=np.int64),
                                                  np.array([lx]), np.array([ly]), np.array([theta]), [ex])
        n_s, n_t = self.ras.n_s, self.ras.n_theta
        nbin = n_s * n_t
        land = []
        for t, f1, f2 in zip(tgt, fs, ft):
            bid, rest = divmod(int(t), nbin)
            p0, q0 = divmod(rest, n_t)
            kk, aa = divmod(bid, 4)
            ci, cj = self.cells[kk]
            for pp in range(p0, p0 + 1 + int(f1)):
                for qq in range(q0, q0 + 1 + int(f2)):
                    land.append((ci, cj, SIDE_NAMES[aa], pp, qq))
        return bool(unsafe[0]), land

    def run(self, bins, budget: int = EXPLAIN_BUDGET) -> None:
        """Statuses of ``bins`` and of every bin their unsafe samples land in (breadth first, ``budget`` bins)."""
        frontier = [b for b in dict.fromkeys(bins) if b not in self.status]
        seen = len(self.status)
        while frontier:
            frontier = frontier[: max(0, budget - seen)]
            if not frontier:
                break
            seen += len(frontier)
            keys, smp, owner = [], [], []
            for b in frontier:
                for x in self._samples(b):
                    keys.append(b[:3])
                    smp.append(x)
                    owner.append(b)
            verdicts = _classify_border(self.vres, keys, smp)
            per: dict = {b: [] for b in frontier}
            for b, v in zip(owner, verdicts):
                per[b].append(v)
            nxt = []
            for b in frontier:
                v = tuple(per[b])
                self.verdicts[b] = v
                if not v:
                    self.status[b] = "no_samples"
                elif all(x == "safe" for x in v):
                    self.status[b] = "sampling"
                elif "unsafe" not in v:
                    self.status[b] = "sample_undecided"
                elif not self.uniform:
                    self.status[b] = "sample_undecided"  # the raster's passage needs its uniform bins
                    self.detail[b] = "bins are not the uniform bins of rasterize: passages not checked"
                else:
                    kids: list = []
                    bad = None
                    for n, x in enumerate(v):
                        if x != "unsafe":
                            continue
                        direct, land = self._passage(b, n)
                        if direct:
                            bad = f"sample {n} reaches the obstacle within its cell passage"
                            break
                        hot = [c for c in land if self.ras.borders[c[:3]][c[3], c[4]]]
                        if hot:
                            bad = f"sample {n} lands in bin {list(hot[0])}, which the raster says is 1"
                            break
                        kids.extend(land)
                    if bad is not None:
                        self.status[b] = "raster_inconsistent"
                        self.detail[b] = bad
                    else:
                        self.status[b] = "propagation"
                        self.children[b] = tuple(dict.fromkeys(kids))
                        nxt.extend(c for c in self.children[b] if c not in self.status)
            frontier = list(dict.fromkeys(nxt))

    def resolve(self, b) -> tuple[str, str | None]:
        """(explanation, detail) of a missed bin: its status, with a propagation checked through its closure."""
        st = self.status.get(b, "budget")
        if st != "propagation":
            return st, self.detail.get(b)
        stack, seen = [b], {b}
        while stack:
            c = stack.pop()
            sc = self.status.get(c, "budget")
            if sc == "raster_inconsistent":
                return "raster_inconsistent", f"via bin {list(c)}: {self.detail.get(c)}"
            if sc == "budget":
                return "budget", f"bin {list(c)} was not examined (more than {EXPLAIN_BUDGET} bins)"
            for k in self.children.get(c, ()):
                if k not in seen:
                    seen.add(k)
                    stack.append(k)
        return "propagation", None


#: explanations of a missed bin that are sampling effects (not raster errors)
EXPLAINED = ("sampling", "propagation")
#: every explanation of a missed bin, in report order
EXPLANATIONS = ("sampling", "propagation", "raster_inconsistent", "sample_undecided", "no_samples", "budget",
                "not_examined")


# ---------------------------------------------------------------------------
# compare
# ---------------------------------------------------------------------------


def compare_raster(verify_result, raster_result, *, explain: bool = True) -> RasterComparison:
    """Compare a raster with the exact verifier's sets on the raster's own bins.

    Parameters
    ----------
    verify_result:
        A :class:`vfexact.verify.VerifyResult` of the scenario.
    raster_result:
        A :class:`vfexact.raster.RasterResult` of the same scenario (from
        :func:`~vfexact.raster.rasterize`, :func:`~vfexact.raster.from_exact`
        or :func:`~vfexact.raster.load_npz`).  Its bins are used as they are.
    explain:
        Classify the raster's samples in every ``missed`` bin (see the module
        docstring); False leaves ``missed_bins`` without verdicts (every
        entry not explained).

    Raises
    ------
    InputError
        When the raster is not of the verified scenario (map size, cell size,
        turning radius, rules or any cell differ), or its edges or border
        arrays do not match its bins.
    """
    from .verify import VerifyResult

    if not isinstance(verify_result, VerifyResult):
        raise InputError(f"compare_raster needs a vfexact.verify.VerifyResult, got {type(verify_result).__name__}")
    sc = verify_result.scenario
    _check_raster(raster_result, sc)
    ras = raster_result
    cells = sc.free_cells()
    s_edges = np.asarray(ras.s_edges, dtype=np.float64)
    theta_edges = np.asarray(ras.theta_edges, dtype=np.float64)
    tubes = {(i, j, side): verify_result.border_set(i, j, side) for (i, j) in cells for side in SIDE_NAMES}
    exact = _exact_rasters(tubes, s_edges, theta_edges)
    raster: dict = {}
    outer: dict = {}
    inner: dict = {}
    cats: dict = {}
    counts = np.zeros(len(CATEGORIES), dtype=np.int64)
    for (i, j) in cells:
        for side in SIDE_NAMES:
            key = (i, j, side)
            r = np.asarray(ras.borders[key], dtype=bool)
            o, n = exact[key]
            c = np.where(r, np.where(n, AGREE_UNSAFE, np.where(o, POSSIBLY_SPURIOUS, SPURIOUS)),
                         np.where(n, MISSED, np.where(o, POSSIBLY_MISSED, AGREE_SAFE))).astype(np.int8)
            c.flags.writeable = False
            rr = r.copy()
            rr.flags.writeable = False
            raster[key], outer[key], inner[key], cats[key] = rr, o, n, c
            counts += np.bincount(c.ravel(), minlength=len(CATEGORIES))
    # cells
    rows = []
    for (i, j) in sorted(cells, key=lambda c: (c[1], c[0])):
        b = np.zeros(len(CATEGORIES), dtype=np.int64)
        for side in SIDE_NAMES:
            b += np.bincount(cats[(i, j, side)].ravel(), minlength=len(CATEGORIES))
        ru = bool(ras.cell_unsafe[j, i])
        ex = verify_result.cell_status(i, j)
        rows.append(CellComparison((i, j), "unsafe" if ru else "safe", ex, _cell_category(ru, ex),
                                   {c: int(b[a]) for a, c in enumerate(CATEGORIES)}))
    worst = sorted((c for c in rows if c.bins["missed"] or c.bins["possibly_missed"]),
                   key=lambda c: (-c.bins["missed"], -c.bins["possibly_missed"], c.cell[1], c.cell[0]))
    # missed bins and the raster's samples in them
    missed = [(i, j, side, int(p), int(q)) for (i, j) in cells for side in SIDE_NAMES
              for p, q in zip(*np.nonzero(cats[(i, j, side)] == MISSED))]
    ex = _Explainer(verify_result, ras, _uniform(ras))
    if explain:
        ex.run(missed)
    entries = []
    for b in missed:
        why, detail = ex.resolve(b) if explain else ("not_examined", None)
        entries.append({
            "border": b[:3], "bin": b[3:],
            "samples": tuple((s, t) for s, t, _ in ex._samples(b)),
            "verdicts": ex.verdicts.get(b, ()),
            "explanation": why, "detail": detail, "explained": why in EXPLAINED,
            "via": tuple(ex.children.get(b, ())),
        })
    return RasterComparison(
        scenario=sc, n_s=ras.n_s, n_theta=ras.n_theta, s_edges=s_edges, theta_edges=theta_edges,
        raster_method=str(ras.method), samples_per_bin=int(ras.samples_per_bin),
        settings=asdict(verify_result.settings), inductive=bool(verify_result.inductive),
        raster=raster, outer=outer, inner=inner, categories=cats,
        counts={c: int(counts[a]) for a, c in enumerate(CATEGORIES)},
        cells=tuple(rows), worst_cells=tuple(c.cell for c in worst), missed_bins=tuple(entries),
        raster_info={"ds": float(ras.ds), "dtheta_deg": float(ras.dtheta_deg)},
        tubes=tubes,
    )


# ---------------------------------------------------------------------------
# picture
# ---------------------------------------------------------------------------

#: colours and plain names of the bin categories in the picture, in the order of CATEGORIES (vfexact.palette:
#: the verifier's verdict colours where raster and verifier agree, blue for missed like everywhere else)
_COLOURS = (STATUS["safe"], WITNESS["missed"], STATUS["undecided"], STATUS["unsafe"], OKABE_ITO["reddish_purple"],
            OKABE_ITO["orange"])
_PLAIN = ("both safe", "missed: raster safe, proved unsafe", "possibly missed: raster safe, verifier undecided",
          "both unsafe", "possibly spurious: raster unsafe, verifier undecided", "spurious: raster unsafe, proved safe")


def plot_comparison(cmp: RasterComparison, path, border=None) -> None:
    """Draw the comparison as a PNG at ``path`` (matplotlib, Agg; the same comparison gives the same bytes).

    Top: per free cell, the number of ``missed`` bins (left) and of
    ``spurious`` bins (right) over its four entry borders, on the map.
    Bottom, for ``border`` (default :meth:`RasterComparison.worst_border`):
    the raster's bins by category (left) and the verifier's outer and inner
    sets with the missed bins outlined (right), in ``(s, θ)``, headings
    labelled in [0°, 360°).  The colours are those of :mod:`vfexact.palette`;
    the legends sit below the panels, outside the data.
    """
    import matplotlib
    import matplotlib.patheffects as pe
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    from .figures import heading_axis, runs, verdict_boxes, verdict_patch

    if not isinstance(cmp, RasterComparison):
        raise InputError(f"plot_comparison needs a RasterComparison, got {type(cmp).__name__}")
    sc = cmp.scenario
    key = cmp.worst_border() if border is None else (int(border[0]), int(border[1]), Side(border[2]).value)
    if key is None:
        key = next(iter(cmp.categories))
    if key not in cmp.categories:
        raise InputError(f"{key} is not a directed border into a free cell of the scenario")
    defaults = {k: v for k, v in matplotlib.rcParamsDefault.items()
                if k not in ("backend", "backend_fallback", "interactive")}
    with matplotlib.rc_context():
        matplotlib.rcParams.update(defaults)
        matplotlib.rcParams.update({"font.family": "DejaVu Sans", "font.size": 9, "axes.titlesize": 9.5,
                                    "legend.fontsize": 8, "hatch.color": HATCH_INK})
        fig = Figure(figsize=(12, 11.5), dpi=100)
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2, gridspec_kw={"hspace": 0.55, "wspace": 0.28, "bottom": 0.16, "top": 0.92})
        # -- maps
        grid = {c.cell: c for c in cmp.cells}
        for ax, what, cmap, title in ((axes[0, 0], "missed", "Blues", "missed bins per cell (raster 0, proved unsafe)"),
                                      (axes[0, 1], "spurious", "Oranges",
                                       "spurious bins per cell (raster 1, proved safe)")):
            img = np.full((sc.ny, sc.nx), np.nan)
            for (i, j), c in grid.items():
                img[j, i] = c.bins[what]
            vmax = max(1.0, float(np.nanmax(img)) if np.isfinite(img).any() else 1.0)
            im = ax.imshow(img, origin="lower", cmap=cmap, vmin=0, vmax=vmax, extent=(0, sc.nx, 0, sc.ny))
            fig.colorbar(im, ax=ax, shrink=0.8, label=f"{what} bins over the cell's entry borders")
            for j in range(sc.ny):
                for i in range(sc.nx):
                    kind = sc.kind(i, j)
                    if kind is CellKind.OBSTACLE:
                        ax.add_patch(Rectangle((i, j), 1, 1, color=STATUS["obstacle"]))
                    elif kind is CellKind.GOAL:
                        ax.add_patch(Rectangle((i, j), 1, 1, color=STATUS["goal"]))
                        ax.text(i + 0.5, j + 0.5, "G", ha="center", va="center", fontsize=8, fontweight="bold")
                    elif sc.nx <= 25 and sc.ny <= 25:
                        c = grid[(i, j)]
                        n = c.bins[what]
                        mark = {"missed": "M", "spurious": "S"}.get(c.category, "")
                        if n or mark:
                            txt = f"{n}" + (f"\n{mark}" if mark else "")
                            ax.text(i + 0.5, j + 0.5, txt, ha="center", va="center", fontsize=7,
                                    color="white" if n > 0.6 * vmax else "black")
            ax.add_patch(Rectangle((key[0], key[1]), 1, 1, fill=False, edgecolor=OKABE_ITO["reddish_purple"],
                                   linewidth=2.5))
            ax.set_xlim(0, sc.nx)
            ax.set_ylim(0, sc.ny)
            ax.set_aspect("equal")
            step = 1 if max(sc.nx, sc.ny) <= 25 else 5
            ax.set_xticks([i + 0.5 for i in range(0, sc.nx, step)], [str(i) for i in range(0, sc.nx, step)])
            ax.set_yticks([j + 0.5 for j in range(0, sc.ny, step)], [str(j) for j in range(0, sc.ny, step)])
            ax.tick_params(length=0)
            ax.set_title(title)
            ax.set_xlabel("i (column, west → east)")
            ax.set_ylabel("j (row, south → north)")
        axes[0, 0].legend(handles=[Patch(facecolor=STATUS["obstacle"], label="obstacle"),
                                   Patch(facecolor="none", edgecolor=OKABE_ITO["reddish_purple"], linewidth=2.5,
                                         label=f"cell of the border below ({key[0]}, {key[1]}), {key[2]} side"),
                                   Patch(facecolor="none", edgecolor="none", label="M / S: the cell itself is missed / "
                                                                                    "spurious")],
                          loc="upper center", bbox_to_anchor=(1.1, -0.1), ncol=3, frameon=False)
        # -- the border
        a = SIDE_NAMES.index(key[2])
        se, te = cmp.s_edges, np.asarray(cmp.theta_edges[a], dtype=float)
        shift = 360.0 if te[0] < -1e-9 else 0.0
        te = te + shift
        cat = cmp.categories[key]
        ax = axes[1, 0]
        ax.pcolormesh(se, te, cat.T, cmap=ListedColormap(_COLOURS), vmin=-0.5, vmax=len(CATEGORIES) - 0.5)
        counts = cmp.border_counts(key)
        side_name = {"W": "west", "S": "south", "E": "east", "N": "north"}[key[2]]
        ax.set_title(f"raster bins into cell ({key[0]}, {key[1]}) across its {side_name} side:\n"
                     f"{counts['missed']} missed, {counts['spurious']} spurious")
        ax.legend(handles=[Patch(facecolor=col, edgecolor="#555555", label=f"{plain} ({counts[name]})")
                           for name, plain, col in zip(CATEGORIES, _PLAIN, _COLOURS)],
                  loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=1, frameon=False)
        ax = axes[1, 1]
        tube = cmp._tube(key)
        stroke = [pe.Stroke(linewidth=4.5, foreground="#000000"), pe.Normal()]
        if tube is not None:
            ex = np.where(tube.inner2, 2, np.where(tube.outer2, 1, 0))
            ax.set_xlim(se[0], se[-1])
            ax.set_ylim(te[0], te[-1])
            verdict_boxes(ax, ex, np.asarray(tube.s_edges, dtype=float),
                          np.degrees(np.asarray(tube.heading_edges, dtype=float)) + shift, f"{key[0]}-{key[1]}-{key[2]}")
            for h, (o, inn) in tube.lines.items():
                hd = float(Fraction(h)) + shift
                le = tube.line_edges
                for seg, status in ((o & ~inn, "undecided"), (inn & o, "unsafe")):
                    for s0, s1 in runs(seg):
                        ax.plot([le[s0], le[s1]], [hd, hd], color=STATUS[status], linewidth=3,
                                solid_capstyle="butt", path_effects=stroke, zorder=4)
        for p, q in zip(*np.nonzero(cat == MISSED)):
            ax.add_patch(Rectangle((se[p], te[q]), se[p + 1] - se[p], te[q + 1] - te[q], fill=False,
                                   edgecolor=WITNESS["missed"], linewidth=1.6, zorder=5))
        ax.set_title("the verifier's sets on the same border;\nthe raster's missed bins outlined")
        ax.legend(handles=[verdict_patch("unsafe", "inner set: proved unsafe"),
                           verdict_patch("undecided", "outer set, not inner: undecided"),
                           verdict_patch("safe", "outside the outer set: proved safe"),
                           Line2D([], [], color=STATUS["unsafe"], lw=3, path_effects=stroke,
                                  label="exact-heading line (inner)"),
                           Patch(facecolor="none", edgecolor=WITNESS["missed"], linewidth=1.6,
                                 label="missed bin of the raster")],
                  loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=1, frameon=False, handleheight=1.3)
        for ax in axes[1]:
            ax.set_xlim(se[0], se[-1])
            heading_axis(ax, float(np.round(te[0])), float(np.round(te[-1])))
            ax.set_xlabel("s (m along the border)")
            ax.set_ylabel("θ, heading into the cell")
        name = f" ({sc.name})" if sc.name else ""
        fig.suptitle(f"raster ({cmp.raster_method}, {cmp.n_s} x {cmp.n_theta} bins) against the exact verifier{name}")
        try:
            fig.savefig(path, format="png", metadata={"Software": None}, facecolor="white")
        except OSError as exc:
            raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
