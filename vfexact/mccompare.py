"""Monte Carlo against the exact verifier: which proved-unsafe cells sampling misses, and why.

:func:`compare_montecarlo` sets one or more Monte Carlo runs
(:func:`vfexact.montecarlo.montecarlo`) beside a :class:`~vfexact.verify.VerifyResult`
of the same scenario.  For every run (``N`` samples per cell, a seed) it lists

* the cells the run finds unsafe (at least one sample reaches the obstacle);
* the cells the verifier **proves** unsafe that the run missed, each with the
  verifier's witness, a configuration whose trajectory the 50-digit reference
  simulator confirms reaches the obstacle;
* the cells the run finds unsafe that the verifier left undecided (consistent:
  an undecided cell is neither safe nor unsafe);
* contradictions: an unsafe sample in a cell the verifier proves safe.  This
  must never happen; it is reported loudly (a :class:`RuntimeWarning`, a
  ``contradictions`` list in the report and a line in the CLI summary).

And per cell the probability that ``N`` uniform samples find it,
``1 - (1 - p)^N``, from the cell's unsafe fraction ``p`` (the measure of its
unsafe configurations over the measure of the cell times the circle of
headings).  ``p`` is estimated by classifying uniform samples with the
certified :meth:`VerifyResult.classify`; its bounds are Clopper–Pearson at the
verifier's confidence (default 0.99), with undecided samples counted against
both bounds.  The verifier's own estimate (``samples_per_cell`` samples,
default 256) says little about small ``p``, so for every cell a run missed, and
every proved-unsafe cell with few unsafe samples, ``p`` is re-estimated from
``refine_samples`` fresh samples (default 4096).  Because ``1 - (1 - p)^N``
increases with ``p``, the bounds of ``p`` give bounds of the detection
probability; each holds at the stated confidence, cell by cell.

The expected number of proved-unsafe cells a run finds is the sum of their
detection probabilities.  Cells with ``p`` far below ``1/N`` are found by
chance or not at all, whichever run it is, so adding samples does not
reliably add cells: which rare cells one run finds changes from seed to seed
(``docs/montecarlo-comparison.md``).

Guarantees: the *missed* lists are proved — each cell is proved unsafe and
carries a confirmed witness; a run's "found" list is what the run saw.  The
detection probabilities are statistical statements at the stated confidence.
"""

from __future__ import annotations

import io
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .errors import InputError

__all__ = [
    "SCHEMA",
    "CellProbability",
    "MonteCarloComparison",
    "RunComparison",
    "compare_montecarlo",
    "detection_probability",
    "plot_comparison",
]

SCHEMA = "vfexact.compare-mc/1"

#: Fresh certified samples per cell for the refined unsafe fraction.
DEFAULT_REFINE_SAMPLES = 4096
#: A proved-unsafe cell with fewer unsafe samples than this (of the verifier's) is refined too.
RARE_COUNT = 8
#: Seed of the refinement samples (cell ``(i, j)`` uses ``default_rng([seed, i, j, 7])``).
DEFAULT_REFINE_SEED = 0


# ---------------------------------------------------------------------------
# probability
# ---------------------------------------------------------------------------


def detection_probability(p: float, n: int) -> float:
    """``1 - (1 - p)^n``: the probability that ``n`` independent uniform samples hit a set of measure ``p``.

    Computed as ``-expm1(n * log1p(-p))`` so that it stays accurate for tiny
    ``p``; exactly 0 for ``p = 0`` and 1 for ``p = 1``.
    """
    p = float(p)
    if not (0.0 <= p <= 1.0):
        raise InputError(f"p must lie in [0, 1], got {p!r}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"n must be a non-negative integer, got {n!r}")
    if p == 0.0 or n == 0:
        return 0.0
    if p == 1.0:
        return 1.0
    return float(-math.expm1(int(n) * math.log1p(-p)))


@dataclass(frozen=True)
class CellProbability:
    """The unsafe fraction ``p`` of one cell: estimate and bounds, and what they come from.

    ``source`` is ``"proved safe"`` (``p = 0`` exactly), ``"verifier"`` (the
    verifier's ``samples_per_cell`` samples) or ``"refined"`` (``n`` fresh
    samples classified by the verifier).  ``unsafe`` and ``undecided`` count
    those samples; ``lower`` is Clopper–Pearson of ``unsafe`` and ``upper`` of
    ``unsafe + undecided`` at ``confidence``.
    """

    cell: tuple[int, int]
    status: str
    source: str
    n: int
    unsafe: int
    undecided: int
    estimate: float
    lower: float
    upper: float
    confidence: float

    def detection(self, n: int) -> tuple[float, float, float]:
        """(estimate, lower, upper) of the probability that ``n`` uniform samples find the cell."""
        return (detection_probability(self.estimate, n), detection_probability(self.lower, n),
                detection_probability(self.upper, n))

    def to_dict(self) -> dict:
        return {"cell": list(self.cell), "status": self.status, "source": self.source, "samples": self.n,
                "unsafe_samples": self.unsafe, "undecided_samples": self.undecided,
                "p": {"estimate": self.estimate, "lower": self.lower, "upper": self.upper}}


@dataclass
class RunComparison:
    """One Monte Carlo run beside the verifier (see the module docstring)."""

    samples_per_cell: int
    seed: int
    found: list[tuple[int, int]]
    found_unsafe: list[tuple[int, int]]  # found and proved unsafe
    found_undecided: list[tuple[int, int]]  # found, verifier undecided: consistent
    contradictions: list[tuple[int, int]]  # found, verifier proved safe: must be empty
    missed: list[tuple[int, int]]  # proved unsafe, not found
    budget_cells: list[tuple[int, int]]  # no unsafe sample, some ran out of steps
    expected_found: tuple[float, float, float]  # over the proved-unsafe cells
    seconds: float = float("nan")

    def to_dict(self, comparison: "MonteCarloComparison") -> dict:
        n = self.samples_per_cell
        missed = []
        for c in self.missed:
            w = comparison.verify_result.witness(*c)
            pr = comparison.probabilities[c]
            est, lo, hi = pr.detection(n)
            missed.append({
                "cell": list(c),
                "p": {"estimate": pr.estimate, "lower": pr.lower, "upper": pr.upper, "source": pr.source,
                      "samples": pr.n},
                "detection_probability": {"estimate": est, "lower": lo, "upper": hi},
                "witness": w.to_dict() if w is not None else None,
            })
        return {
            "samples_per_cell": n,
            "seed": self.seed,
            "found": len(self.found),
            "found_cells": [list(c) for c in self.found],
            "found_proved_unsafe": len(self.found_unsafe),
            "found_undecided": [list(c) for c in self.found_undecided],
            "contradictions": [list(c) for c in self.contradictions],
            "budget_cells": [list(c) for c in self.budget_cells],
            "missed": missed,
            "expected_found": dict(zip(("estimate", "lower", "upper"), self.expected_found)),
        }


@dataclass
class MonteCarloComparison:
    """The result of :func:`compare_montecarlo`."""

    verify_result: Any
    runs: list[RunComparison]
    probabilities: dict[tuple[int, int], CellProbability]
    confidence: float
    refine_samples: int
    refine_seed: int
    mc_results: list[Any] = field(default_factory=list)

    # -- views
    @property
    def scenario(self):
        return self.verify_result.scenario

    def sample_counts(self) -> list[int]:
        return sorted({r.samples_per_cell for r in self.runs})

    def runs_with(self, n: int) -> list[RunComparison]:
        return [r for r in self.runs if r.samples_per_cell == n]

    def missed_cells(self) -> list[tuple[int, int]]:
        """Proved-unsafe cells missed by at least one run."""
        return sorted({c for r in self.runs for c in r.missed}, key=lambda c: (c[1], c[0]))

    def contradictions(self) -> list[tuple[int, int]]:
        return sorted({c for r in self.runs for c in r.contradictions}, key=lambda c: (c[1], c[0]))

    def found_by_fewer_missed_by_more(self) -> list[dict]:
        """Pairs of runs ``N1 < N2`` where the ``N1``-run found a proved-unsafe cell that the ``N2``-run missed.

        With one seed for all ``N`` the samples are nested (the first ``N1``
        samples of a cell are the same in both runs), so this needs runs with
        different seeds.
        """
        out = []
        for a in self.runs:
            for b in self.runs:
                if a.samples_per_cell < b.samples_per_cell:
                    cells = sorted(set(a.found_unsafe) & set(b.missed), key=lambda c: (c[1], c[0]))
                    if cells:
                        out.append({"fewer": {"samples_per_cell": a.samples_per_cell, "seed": a.seed},
                                    "more": {"samples_per_cell": b.samples_per_cell, "seed": b.seed},
                                    "cells": [list(c) for c in cells]})
        return out

    def expected_found(self, n: int) -> tuple[float, float, float]:
        """Σ over proved-unsafe cells of ``1 - (1 - p)^n``: (estimate, lower, upper)."""
        tot = [0.0, 0.0, 0.0]
        for c in self.verify_result.unsafe_cells():
            for k, v in enumerate(self.probabilities[c].detection(n)):
                tot[k] += v
        return (tot[0], tot[1], tot[2])

    def rare_cells(self, n: int, below: float = 0.99) -> list[tuple[int, int]]:
        """Proved-unsafe cells whose detection probability at ``n`` samples may be below ``below`` (lower bound)."""
        return [c for c in self.verify_result.unsafe_cells() if self.probabilities[c].detection(n)[1] < below]

    # -- report
    def to_dict(self) -> dict:
        """JSON-ready report, schema ``vfexact.compare-mc/1``: the same inputs give the same document."""
        vr = self.verify_result
        sc = vr.scenario
        unsafe = vr.unsafe_cells()
        ns = self.sample_counts()
        cells = []
        for c in sorted(self.probabilities, key=lambda c: (c[1], c[0])):
            pr = self.probabilities[c]
            if pr.status == "safe":
                continue
            entry = pr.to_dict()
            entry["detection_probability"] = {
                str(n): dict(zip(("estimate", "lower", "upper"), pr.detection(n))) for n in ns
            }
            entry["found_by"] = [{"samples_per_cell": r.samples_per_cell, "seed": r.seed}
                                 for r in self.runs if c in r.found]
            cells.append(entry)
        return {
            "schema": SCHEMA,
            "scenario": {"name": sc.name, "sha256": vr.stats.get("scenario_sha256"), "nx": sc.nx, "ny": sc.ny,
                         "cell_size": float(sc.d), "turn_radius": float(sc.r), "tie": sc.tie.value,
                         "outside": sc.outside.value},
            "verifier": {"settings": _settings_dict(vr.settings), "free_cells": len(sc.free_cells()),
                         "unsafe": len(unsafe), "safe": len(vr.safe_cells()),
                         "undecided": len(vr.undecided_cells())},
            "confidence": self.confidence,
            "refine": {"samples_per_cell": self.refine_samples, "seed": self.refine_seed,
                       "rare_count": RARE_COUNT,
                       "cells": sum(1 for p in self.probabilities.values() if p.source == "refined")},
            "runs": [r.to_dict(self) for r in self.runs],
            "expected_found": {str(n): dict(zip(("estimate", "lower", "upper"), self.expected_found(n))) for n in ns},
            "found_by_fewer_missed_by_more": self.found_by_fewer_missed_by_more(),
            "contradictions": [list(c) for c in self.contradictions()],
            "cells": cells,
            "guarantees": {
                "missed": "proved: every missed cell is proved unsafe by the verifier and carries a witness "
                          "confirmed by the 50-digit reference simulator",
                "detection_probability": "statistical: Clopper-Pearson bounds of p at the stated confidence, "
                                         "cell by cell, undecided samples counted against both bounds",
            },
        }

    def to_json(self, path, scenario_path=None) -> None:
        """Write :meth:`to_dict` as JSON; ``scenario_path``, if given, adds the input file's name."""
        doc = self.to_dict()
        if scenario_path is not None:
            doc["scenario"]["file"] = Path(scenario_path).name
        text = json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"
        Path(path).write_text(text, encoding="utf-8")


def _settings_dict(st) -> dict:
    from dataclasses import asdict

    return asdict(st)


# ---------------------------------------------------------------------------
# the comparison
# ---------------------------------------------------------------------------


def _row_order(cells: Iterable[tuple[int, int]]) -> list[tuple[int, int]]:
    return sorted(cells, key=lambda c: (c[1], c[0]))


def _refine(verify_result, cells: list[tuple[int, int]], n: int, seed: int) -> dict[tuple[int, int], tuple[int, int]]:
    """(unsafe, undecided) counts of ``n`` fresh uniform samples per cell, classified by the verifier."""
    if not cells or n == 0:
        return {}
    d = float(verify_result.scenario.d)
    rows = []
    for (i, j) in cells:
        u = np.random.default_rng([seed, i, j, 7]).random((n, 3))
        rows.append(np.column_stack([(i + u[:, 0]) * d, (j + u[:, 1]) * d, u[:, 2] * 2 * math.pi - math.pi]))
    verdicts = verify_result.classify(np.concatenate(rows))
    out = {}
    for k, c in enumerate(cells):
        v = verdicts[k * n:(k + 1) * n]
        out[c] = (int((v == "unsafe").sum()), int((v == "undecided").sum()))
    return out


def compare_montecarlo(
    verify_result,
    mc_results,
    *,
    refine_samples: int = DEFAULT_REFINE_SAMPLES,
    refine_seed: int = DEFAULT_REFINE_SEED,
    refine_all: bool = False,
) -> MonteCarloComparison:
    """Compare Monte Carlo runs with the verifier's result on the same scenario (module docstring).

    ``mc_results``: one :class:`~vfexact.montecarlo.MonteCarloResult` or a
    list of them (any sample counts and seeds).  ``refine_samples``: fresh
    certified samples per refined cell (0: use the verifier's estimates
    only).  Refined are the proved-unsafe cells missed by some run and those
    with fewer than :data:`RARE_COUNT` unsafe samples among the verifier's;
    ``refine_all`` refines every cell not proved safe.
    """
    from .montecarlo import MonteCarloResult
    from .verify import VerifyResult, clopper_pearson

    if not isinstance(verify_result, VerifyResult):
        raise InputError(f"verify_result must be a VerifyResult, got {type(verify_result).__name__}")
    if isinstance(mc_results, MonteCarloResult):
        mc_results = [mc_results]
    mc_results = list(mc_results)
    if not mc_results:
        raise InputError("give at least one Monte Carlo result")
    if isinstance(refine_samples, bool) or not isinstance(refine_samples, int) or refine_samples < 0:
        raise InputError(f"refine_samples must be a non-negative integer, got {refine_samples!r}")
    sc = verify_result.scenario
    free = sc.free_cells()
    for m in mc_results:
        if not isinstance(m, MonteCarloResult):
            raise InputError(f"Monte Carlo results must be MonteCarloResult, got {type(m).__name__}")
        if (m.nx, m.ny) != (sc.nx, sc.ny) or sorted(map(tuple, np.argwhere(m.free.T))) != sorted(free):
            raise InputError("a Monte Carlo result does not belong to the verified scenario (its free cells differ)")
    conf = verify_result.settings.confidence
    unsafe = set(verify_result.unsafe_cells())
    safe = set(verify_result.safe_cells())
    undecided = set(verify_result.undecided_cells())

    found_sets = [set(m.unsafe_cells()) for m in mc_results]
    missed_any = set().union(*[unsafe - f for f in found_sets])
    rep = {c: verify_result._cell(*c) for c in free}
    rare = {c for c in unsafe if rep[c].samples.get("unsafe", 0) < RARE_COUNT}
    to_refine = _row_order((set(free) - safe) if refine_all else (missed_any | rare))
    refined = _refine(verify_result, to_refine, refine_samples, refine_seed)

    probs: dict[tuple[int, int], CellProbability] = {}
    for c in free:
        status = verify_result.cell_status(*c)
        if status == "safe":
            probs[c] = CellProbability(c, status, "proved safe", 0, 0, 0, 0.0, 0.0, 0.0, conf)
            continue
        if c in refined:
            k_u, k_d = refined[c]
            n, src = refine_samples, "refined"
        else:
            s = rep[c].samples
            n, k_u, k_d, src = int(s["n"]), int(s["unsafe"]), int(s["undecided"]), "verifier"
        lo = clopper_pearson(k_u, n, conf)[0]
        hi = clopper_pearson(k_u + k_d, n, conf)[1]
        est = k_u / n if n else 0.0
        probs[c] = CellProbability(c, status, src, n, k_u, k_d, est, lo, hi, conf)

    runs = []
    for m, f in zip(mc_results, found_sets):
        n = m.samples_per_cell
        tot = [0.0, 0.0, 0.0]
        for c in unsafe:
            for k, v in enumerate(probs[c].detection(n)):
                tot[k] += v
        contra = _row_order(f & safe)
        if contra:
            warnings.warn(
                f"CONTRADICTION: Monte Carlo ({n} samples per cell, seed {m.seed}) found unsafe samples in "
                f"{len(contra)} cell(s) the verifier proves safe: {contra[:10]}", RuntimeWarning, stacklevel=2)
        budget = _row_order(c for c in free if m.cell_status(*c) == "undecided")
        runs.append(RunComparison(
            samples_per_cell=n, seed=m.seed, found=_row_order(f), found_unsafe=_row_order(f & unsafe),
            found_undecided=_row_order(f & undecided), contradictions=contra, missed=_row_order(unsafe - f),
            budget_cells=budget, expected_found=(tot[0], tot[1], tot[2]), seconds=m.seconds))
    return MonteCarloComparison(verify_result, runs, probs, conf, refine_samples, refine_seed, mc_results)


# ---------------------------------------------------------------------------
# plot
# ---------------------------------------------------------------------------


def _figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def samples_needed(p: float, probability: float = 0.95) -> float:
    """Samples per cell that find a set of measure ``p`` with ``probability``: ``ln(1 - P) / ln(1 - p)``.

    ``inf`` for ``p = 0`` (no number of samples is enough), 1 for ``p = 1``.
    """
    p = float(p)
    if not (0.0 <= p <= 1.0):
        raise InputError(f"p must lie in [0, 1], got {p!r}")
    if p == 0.0:
        return math.inf
    if p == 1.0:
        return 1.0
    return math.log1p(-probability) / math.log1p(-p)


#: At most this many missed cells are listed in the middle panel (the rarest).
PLOT_CELLS = 15


def plot_comparison(comparison: MonteCarloComparison, path=None, *, run: RunComparison | None = None) -> bytes:
    """Draw the comparison as a PNG; write it to ``path`` if given and return its bytes.

    Left: the map (like the paper's Fig. 23) in the report's colours
    (:func:`vfexact.figures.draw_verdicts`, :func:`~vfexact.figures.draw_sampled`):
    the exact verdicts, a black dot where ``run`` found a sample reaching the
    obstacle, a blue frame and the witness trajectory where it missed a
    proved-unsafe cell.  ``run`` defaults to the run with the most samples
    (the first such).  Middle: for the proved-unsafe cells ``run`` missed
    (the :data:`PLOT_CELLS` rarest), how many samples per cell Monte Carlo
    needs to find each with probability 95 %, ``ln 0.05 / ln(1 - p)``, from
    the bounds of its unsafe fraction ``p`` (a bar from the upper bound of
    ``p``, fewest samples, to the lower bound; an arrow where the lower
    bound is 0: no number of samples is certain to be enough), the estimate
    marked where it is above 0, and the runs' sample counts as vertical
    lines (the message of the paper's Fig. 21).  Right: the expected number
    of proved-unsafe cells missed against ``N``, with the counts the runs
    missed.  Drawn on the Agg canvas under matplotlib's default style,
    without a timestamp, so the same comparison gives the same bytes.
    """
    import matplotlib
    from matplotlib.lines import Line2D

    from .figures import draw_sampled, draw_verdicts, map_axes, sampled_legend
    from .palette import OKABE_ITO, WITNESS

    if run is None:
        top = max(r.samples_per_cell for r in comparison.runs)
        run = next(r for r in comparison.runs if r.samples_per_cell == top)
    vr = comparison.verify_result
    sc = vr.scenario
    defaults = {k: v for k, v in matplotlib.rcParamsDefault.items()
                if k not in ("backend", "backend_fallback", "interactive")}
    with matplotlib.rc_context():
        matplotlib.rcParams.update(defaults)
        matplotlib.rcParams.update({"font.family": "DejaVu Sans", "font.size": 8, "axes.titlesize": 9,
                                    "legend.fontsize": 7.5, "svg.hashsalt": "vfexact"})
        fig = _figure(19, 7.4)
        gs = fig.add_gridspec(1, 3, width_ratios=[1.35, 1.1, 0.8], wspace=0.42, bottom=0.2, top=0.88)
        ax, bx, cx = fig.add_subplot(gs[0]), fig.add_subplot(gs[1]), fig.add_subplot(gs[2])
        map_axes(ax, sc)
        draw_verdicts(ax, vr, alpha=0.55, labels=False)
        marks = draw_sampled(ax, vr, set(run.found), cap=len(run.missed))
        ax.set_title(f"Monte Carlo, {run.samples_per_cell} samples per cell, seed {run.seed}, against the exact "
                     f"verdicts:\nsampling missed {len(run.missed)} of {len(vr.unsafe_cells())} proved-unsafe cells",
                     pad=20)
        ax.legend(handles=sampled_legend(bool(marks["contradiction"])), loc="upper center",
                  bbox_to_anchor=(0.5, -0.09), ncol=2, frameon=False, handleheight=1.3)

        # samples needed to find each missed cell with probability 95 %
        probs = comparison.probabilities
        cells = sorted(run.missed, key=lambda c: (probs[c].estimate, probs[c].upper, c[1], c[0]))
        shown = cells[:PLOT_CELLS]
        nmax = max(comparison.sample_counts())
        finite = [samples_needed(probs[c].upper) for c in shown] + [samples_needed(probs[c].lower) for c in shown]
        finite = [v for v in finite if math.isfinite(v)]
        right = 10 ** math.ceil(math.log10(max([10 * nmax] + finite)))
        for k, c in enumerate(shown):
            pr = probs[c]
            y = len(shown) - 1 - k
            lo_n = samples_needed(pr.upper)
            hi_n = samples_needed(pr.lower)
            bx.plot([lo_n, min(hi_n, right)], [y, y], color=WITNESS["missed"], lw=5, solid_capstyle="butt")
            if not math.isfinite(hi_n):  # no sample count is enough: the bar runs on past the axis
                bx.annotate("", xy=(right * 2.2, y), xytext=(right, y), annotation_clip=False,
                            arrowprops={"arrowstyle": "-|>", "color": "#000000", "lw": 1.2})
            if pr.estimate > 0:
                bx.plot([samples_needed(pr.estimate)], [y], marker="|", ms=12, mew=2.2, color="#000000")
        for n in comparison.sample_counts():
            bx.axvline(n, color="#555555", linestyle=":", linewidth=1.0)
            bx.text(n, 1.0, f" N = {n}", transform=bx.get_xaxis_transform(), fontsize=7, va="bottom", ha="left",
                    color="#333333")
        bx.set_xscale("log")
        bx.set_xlim(1, right)
        bx.set_ylim(-0.8, max(len(shown), 1) - 0.2)
        bx.set_yticks(range(len(shown)), [f"({c[0]}, {c[1]})" for c in reversed(shown)])
        bx.set_ylabel("missed cell (i, j)")
        bx.set_xlabel("samples per cell that find the cell with probability 95 %:  ln 0.05 / ln(1 − p)")
        more = f", the {len(shown)} rarest of {len(cells)}" if len(cells) > len(shown) else ""
        bx.set_title(f"cells missed with N = {run.samples_per_cell}{more}: how many samples would find them?\n"
                     f"bar: from the upper to the lower bound of p (confidence {comparison.confidence:g})", pad=14)
        bx.legend(handles=[Line2D([], [], color=WITNESS["missed"], lw=5,
                                  label="samples needed, over the bounds of p (arrow: lower bound of p is 0, no N is enough)"),
                           Line2D([], [], ls="", marker="|", ms=12, mew=2.2, color="#000000",
                                  label="at the estimate of p (where it is above 0)"),
                           Line2D([], [], color="#555555", ls=":", label="sample counts of the runs")],
                  loc="upper center", bbox_to_anchor=(0.5, -0.1), frameon=False)
        if not shown:
            bx.text(0.5, 0.5, "no proved-unsafe cell was missed", transform=bx.transAxes, ha="center")

        # expected number of proved-unsafe cells missed against N, and what the runs missed
        grid = np.unique(np.round(np.logspace(0, math.log10(max(10 * nmax, 10)), 120)).astype(int))
        nu = len(vr.unsafe_cells())
        exp = np.array([comparison.expected_found(int(n)) for n in grid])
        cx.fill_between(grid, nu - exp[:, 2], nu - exp[:, 1], color=OKABE_ITO["sky_blue"], alpha=0.45, linewidth=0,
                        label="bounds (sum of per-cell bounds)")
        cx.plot(grid, nu - exp[:, 0], color=OKABE_ITO["blue"], linewidth=1.4, label="expected missed")
        seeds = sorted({r.seed for r in comparison.runs})
        for k, sd in enumerate(seeds):
            pts = sorted((r.samples_per_cell, len(r.missed)) for r in comparison.runs if r.seed == sd)
            cx.plot([p[0] for p in pts], [p[1] for p in pts], linestyle="none", marker="ox^sd"[k % 5],
                    color="#000000", markersize=5, markerfacecolor="none" if k else "#000000",
                    label=f"missed by the run, seed {sd}")
        cx.set_xscale("log")
        cx.set_yscale("symlog", linthresh=1)
        cx.set_ylim(0, max(nu, 1) * 1.2)
        cx.set_xlabel("samples per cell N")
        cx.set_ylabel("proved-unsafe cells missed")
        cx.set_title(f"expected proved-unsafe cells missed, of {nu}:\nsum over cells of (1 - p)^N", pad=14)
        cx.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), frameon=False)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, metadata={"Software": None}, facecolor="white")
    png = buf.getvalue()
    if path is not None:
        Path(path).write_bytes(png)
    return png


# ---------------------------------------------------------------------------
# summary text
# ---------------------------------------------------------------------------


def _deg(th: float) -> float:
    return (math.degrees(th)) % 360.0


def summary_text(path: str, cmp: MonteCarloComparison) -> str:
    """The text summary the CLI prints."""
    from .scenario import exact_text

    vr = cmp.verify_result
    sc = vr.scenario
    free = len(sc.free_cells())
    nu = len(vr.unsafe_cells())
    name = f" ({sc.name})" if sc.name else ""
    lines = [
        f"scenario:  {path}{name}: {sc.nx} x {sc.ny} cells, d = {exact_text(sc.d)} m, r = {exact_text(sc.r)} m, "
        f"tie = {sc.tie.value}, outside = {sc.outside.value}",
        f"verifier:  {nu} unsafe (proved, witness confirmed), {len(vr.safe_cells())} safe (proved), "
        f"{len(vr.undecided_cells())} undecided, of {free} free cells",
        f"p:         refined from {cmp.refine_samples} certified samples in "
        f"{sum(1 for p in cmp.probabilities.values() if p.source == 'refined')} cell(s); "
        f"bounds at confidence {cmp.confidence:g}, cell by cell",
        "",
        "   N   seed  found  on unsafe  on undecided  contradictions  missed (proved unsafe)  "
        "expected found [bounds]",
    ]
    for r in cmp.runs:
        e = r.expected_found
        lines.append(f"{r.samples_per_cell:>5} {r.seed:>5} {len(r.found):>6} {len(r.found_unsafe):>10} "
                     f"{len(r.found_undecided):>13} {len(r.contradictions):>15} {len(r.missed):>23}  "
                     f"{e[0]:.1f} [{e[1]:.1f}, {e[2]:.1f}] of {nu}")
    contra = cmp.contradictions()
    if contra:
        lines.append("")
        lines.append(f"CONTRADICTION: Monte Carlo found unsafe samples in {len(contra)} cell(s) the verifier "
                     f"proves safe: {', '.join(map(str, contra))}")
    top = max(r.samples_per_cell for r in cmp.runs)
    top_runs = cmp.runs_with(top)
    missed = _row_order({c for r in top_runs for c in r.missed})
    lines.append("")
    if missed:
        lines.append(f"missed with N={top} (proved unsafe; witness confirmed by the 50-digit simulator; "
                     f"every run's list is in the JSON report):")
        ns = cmp.sample_counts()
        lines.append("  cell        witness x    witness y  heading deg  p estimate [bounds]      missed by")
        for c in missed:
            w = vr.witness(*c)
            pr = cmp.probabilities[c]
            by = ", ".join(f"N={r.samples_per_cell}" + (f"/seed {r.seed}" if len(cmp.runs) > len(ns) else "")
                           for r in cmp.runs if c in r.missed)
            notes = []
            if w.on_border:
                notes.append(f"on side {w.on_border}")
            if w.theta_deg_exact is not None:
                notes.append("exact heading")
            note = f"  ({', '.join(notes)})" if notes else ""
            lines.append(f"  {str(c):<10} {w.x:>10.4f} {w.y:>12.4f} {_deg(w.theta):>12.4f}  "
                         f"{pr.estimate:.1e} [{pr.lower:.1e}, {pr.upper:.1e}]  {by}{note}")
        lines.append("")
        lines.append("their detection probability 1 - (1 - p)^N, estimate [bounds]:")
        lines.append("  cell      " + "".join(f"{'N=' + str(n):>24}" for n in ns))
        for c in missed:
            pr = cmp.probabilities[c]
            cols = []
            for n in ns:
                e, lo, hi = pr.detection(n)
                cols.append(f"{e:.3f} [{lo:.3f}, {hi:.3f}]")
            lines.append(f"  {str(c):<10}" + "".join(f"{t:>24}" for t in cols))
    else:
        lines.append(f"missed with N={top}: none (every proved-unsafe cell was found)")
    pairs = cmp.found_by_fewer_missed_by_more()
    if pairs:
        lines.append("")
        lines.append("found with fewer samples, missed with more:")
        for pq in pairs:
            lines.append(f"  N={pq['fewer']['samples_per_cell']} seed {pq['fewer']['seed']} found, "
                         f"N={pq['more']['samples_per_cell']} seed {pq['more']['seed']} missed: "
                         + ", ".join(f"({a}, {b})" for a, b in pq["cells"]))
    lines.append("")
    lines.append("The missed cells are proved unsafe; detection probabilities are statistical.")
    return "\n".join(lines) + "\n"
