"""Figures of one directed border or one cell (``vfexact.report``, ``docs/report.md``).

* :func:`border_sets` — outer and inner box sets and exact-heading line
  segments of a few directed borders in ``(s, θ)`` (the paper's Figs. 11–13
  and 16), heading axis labelled in ``[0°, 360°)``;
* :func:`heading_slices` — one cell's backward reachable tube as small
  multiples: the cell at eight headings, each a grid of configurations
  classified by the verifier (the paper's Figs. 5 and 14).

Both return a :class:`matplotlib.figure.Figure` and follow the conventions
of :mod:`vfexact.figures`: one palette, hatching as a second cue,
deterministic output.  Given ``axes=`` (a sequence of Axes, one per panel:
:func:`border_panels`, or ``len(SLICE_HEADINGS)``) they draw into those axes
instead and return the first one's figure; then the caller's figure keeps its
layout, and the legend and overall title that a new figure gets are left out
(each panel keeps its own title and axis labels).  Their twins
``draw_border_sets`` and ``draw_heading_slices`` return ``(figure, info)``
(:func:`vfexact.figures.render` turns that into SVG and PNG).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InputError
from .figures import (SIDE_NAME, SIDES, display_deg, heading_axis, heading_text, new_figure, runs, style,
                      verdict_boxes, verdict_patch)
from .geometry import Side
from .palette import STATUS
from .scenario import CellKind, Outside

__all__ = ["border_sets", "draw_border_sets", "border_panels", "choose_borders", "choose_tube_cell", "heading_slices",
           "draw_heading_slices", "slice_points", "SLICE_HEADINGS"]

#: The headings of the slices of :func:`heading_slices`, in degrees.
SLICE_HEADINGS = (0, 45, 90, 135, 180, 225, 270, 315)


# ---------------------------------------------------------------------------
# border sets in (s, θ)
# ---------------------------------------------------------------------------


def _obstacle_distance(sc) -> dict[tuple[int, int], int]:
    """Chebyshev distance (in cells) from every free cell to the nearest obstacle cell (or the geofence)."""
    bad = [(i, j) for (i, j) in sc.cells() if sc.kind(i, j) is CellKind.OBSTACLE]
    out = {}
    for (i, j) in sc.free_cells():
        best = min((max(abs(i - a), abs(j - b)) for a, b in bad), default=10**9)
        if sc.outside is Outside.OBSTACLE:
            best = min(best, i + 1, sc.nx - i, j + 1, sc.ny - j)
        out[(i, j)] = best
    return out


def choose_borders(result, count: int = 4) -> list[tuple[tuple[int, int], Side, Any]]:
    """Representative directed borders with a non-empty outer set, at most one per cell.

    The first half (rounded up) are those with the largest outer sets near
    obstacles: cells within two cells of an obstacle (or the geofence) first,
    borders whose outer set is a proper part of the border before full ones,
    then by outer area and outer line segments, largest first.  The rest are
    the borders whose outer set covers closest to half of the border (where
    the shape of the set shows most), near obstacles first.  Ties go by cell
    (row order) and side.  Returns ``[((i, j), side, BorderTube), ...]``.
    """
    sc = result.scenario
    dist = _obstacle_distance(sc)
    tubes = []
    for (i, j) in sc.free_cells():
        for a, side in enumerate(SIDES):
            t = result.border_set(i, j, side)
            if not t.is_empty():
                tubes.append(((i, j), a, side, t))
    total = float(sc.d) * math.pi

    def largest(entry):
        (i, j), a, _, t = entry
        full = bool(t.outer2.all()) and all(bool(o.all()) for o, _ in t.lines.values())
        seg = sum(int(o.sum()) for o, _ in t.lines.values())
        return (dist[(i, j)] > 2, full, -t.area()[1], -seg, j, i, a)

    def halfway(entry):
        (i, j), a, _, t = entry
        return (dist[(i, j)] > 2, round(abs(t.area()[1] / total - 0.5), 9), j, i, a)

    out, cells = [], set()
    for key, quota in ((largest, (count + 1) // 2), (halfway, count)):
        for cell, _, side, t in sorted(tubes, key=key):
            if len(out) >= quota:
                break
            if cell in cells:
                continue
            cells.add(cell)
            out.append((cell, side, t))
    return out


def _panel_axes(axes, needed: int, name: str) -> list:
    """``axes`` (a sequence or array of Axes) as a flat list, checked to hold ``needed`` Axes."""
    from matplotlib.axes import Axes

    if isinstance(axes, Axes):
        flat = [axes]
    else:
        try:
            flat = list(np.ravel(np.asarray(axes if isinstance(axes, np.ndarray) else list(axes), dtype=object)))
        except TypeError:
            raise InputError(f"{name}: axes must be a sequence of matplotlib Axes, got {type(axes).__name__}") from None
    if len(flat) != needed:
        raise InputError(f"{name} draws {needed} panel{'s' if needed != 1 else ''} here, so axes must hold "
                         f"{needed} Axes, got {len(flat)}")
    for a in flat:
        if not isinstance(a, Axes):
            raise InputError(f"{name}: axes must hold matplotlib Axes, got {type(a).__name__}")
    return flat


def border_panels(result, count: int = 4) -> int:
    """How many axes :func:`border_sets` ``(result, count)`` draws: one per border of :func:`choose_borders`,
    or 1 (a note) when every outer set is empty."""
    return max(1, len(choose_borders(result, count)))


def border_sets(result, count: int = 4, *, axes=None):
    """Outer vs inner sets of :func:`choose_borders` in ``(s, θ)``: s in metres, θ in degrees.

    The heading axis of every panel shows the directed border's open half
    circle of headings into the cell, increasing upwards, labelled in
    ``[0°, 360°)``: across a west side it runs from 270° through 0° to 90°.
    A new Figure (panels in two columns, the legend below), or drawn into
    ``axes``, :func:`border_panels` Axes (an :class:`~vfexact.errors.InputError`
    for another number), returning the first one's figure.
    """
    return draw_border_sets(result, count, axes=axes)[0]


def draw_border_sets(result, count: int = 4, *, axes=None) -> tuple:
    """:func:`border_sets` and what it shows: ``(figure, {"borders": [{"cell", "side", "area_inner",
    "area_outer", "lines"}, ...]})``."""
    with style():
        return _draw_border_sets(result, count, axes)


def _draw_border_sets(result, count, axes):
    import matplotlib.patheffects as pe
    from matplotlib.lines import Line2D

    sc = result.scenario
    chosen = choose_borders(result, count)
    n = max(1, len(chosen))
    ncols = min(2, n)
    nrows = math.ceil(n / ncols)
    if axes is None:
        fig = new_figure(4.4 * ncols + 0.4, 3.4 * nrows + 1.1)
        panels = [fig.add_subplot(nrows, ncols, k + 1) for k in range(n)]
    else:
        panels = _panel_axes(axes, n, "border_sets")
        fig = panels[0].figure
    info = {"borders": []}
    if not chosen:
        ax = panels[0]
        ax.axis("off")
        ax.text(0.5, 0.5, "Every outer set is empty:\nno configuration on any border reaches the obstacle (proved).",
                ha="center", va="center", transform=ax.transAxes)
        return fig, info
    stroke = [pe.Stroke(linewidth=5.0, foreground="#000000"), pe.Normal()]
    for ax, ((i, j), side, t) in zip(panels, chosen):
        code = (t.outer2.astype(np.int8) + (t.inner2 & t.outer2).astype(np.int8))
        he = np.degrees(t.heading_edges)
        shift = 360.0 if he[0] < -1e-9 else 0.0
        he = he + shift
        verdict_boxes(ax, code, np.asarray(t.s_edges, dtype=float), he, f"{i}-{j}-{side.value}")
        lo, hi = float(np.round(he[0])), float(np.round(he[-1]))
        ax.set_xlim(t.s_edges[0], t.s_edges[-1])
        heading_axis(ax, lo, hi)
        for h, (outer, inner) in t.lines.items():
            y = float(h) + shift
            if y < lo - 1e-9:
                y += 360.0
            ax.plot([t.line_edges[0], t.line_edges[-1]], [y, y], color="#000000", lw=0.9, ls=":", zorder=3)
            for mask, status in ((outer & ~inner, "undecided"), (inner & outer, "unsafe")):
                for a, b in runs(mask):
                    ax.plot([t.line_edges[a], t.line_edges[b]], [y, y], color=STATUS[status], lw=3.0,
                            solid_capstyle="butt", path_effects=stroke, zorder=4)
        ai, ao = t.area()
        cmd = sc.heading(i, j)
        ax.set_title(f"into cell ({i}, {j}) across its {SIDE_NAME[side]} side, command {heading_text(cmd)}°\n"
                     f"area: inner {ai:.4g}, outer {ao:.4g} m·rad")
        ax.set_xlabel("s (m along the border, from its " + ("south" if side in (Side.W, Side.E) else "west")
                      + " end)")
        ax.set_ylabel("θ, heading into the cell")
        info["borders"].append({
            "cell": (i, j), "side": side.value, "area_inner": ai, "area_outer": ao,
            "lines": [heading_text(h) for h in t.lines],
        })
    if axes is not None:  # the caller's figure: its layout and legends are the caller's
        return fig, info
    handles = [
        verdict_patch("unsafe", "inner box: proved unsafe"),
        verdict_patch("undecided", "outer box, not inner: undecided band"),
        verdict_patch("safe", "no outer box: proved safe"),
        Line2D([], [], color=STATUS["unsafe"], lw=3, path_effects=stroke, label="exact-heading line: unsafe"),
        Line2D([], [], color=STATUS["undecided"], lw=3, path_effects=stroke, label="exact-heading line: band"),
        Line2D([], [], color="#000000", lw=0.9, ls=":", label="exact-heading line: safe"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=3, frameon=False, bbox_to_anchor=(0.5, 0.0),
               handlelength=2.0, handleheight=1.3)
    fig.subplots_adjust(hspace=0.6, wspace=0.35, bottom=0.1 + 0.12 / nrows)
    return fig, info


# ---------------------------------------------------------------------------
# one cell's tube as heading slices
# ---------------------------------------------------------------------------


def choose_tube_cell(result) -> tuple[int, int] | None:
    """The cell of :func:`heading_slices`: the unsafe cell whose estimated unsafe fraction is closest to 1/2
    (ties: the first in row order), else the first undecided cell, else the first free cell."""
    unsafe = result.unsafe_cells()
    if unsafe:
        return min(unsafe, key=lambda c: (abs(result.unsafe_fraction(*c)[0] - 0.5), c[1], c[0]))
    und = result.undecided_cells()
    if und:
        return min(und, key=lambda c: (c[1], c[0]))
    free = result.scenario.free_cells()
    return free[0] if free else None


def slice_points(result, cell: tuple[int, int], n: int = 16,
                 headings=SLICE_HEADINGS) -> tuple[np.ndarray, np.ndarray]:
    """An ``n x n`` grid of positions strictly inside ``cell`` at each heading of ``headings`` (degrees).

    Returns the points ``(x, y, θ radians)``, heading by heading, x fastest,
    and their verdicts from :meth:`VerifyResult.classify`.
    """
    sc = result.scenario
    i, j = cell
    d = float(sc.d)
    g = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid((i + g) * d, (j + g) * d, indexing="xy")
    pts = np.concatenate([np.column_stack([X.ravel(), Y.ravel(), np.full(n * n, math.radians(h))])
                          for h in headings])
    return pts, result.classify(pts)


def heading_slices(result, cell: tuple[int, int] | None = None, n: int = 16, *, axes=None):
    """``cell``'s backward reachable tube (default :func:`choose_tube_cell`) at eight headings.

    A new Figure (two rows of four panels, the legend below), or drawn into
    ``axes``, one Axes per heading of :data:`SLICE_HEADINGS` (an
    :class:`~vfexact.errors.InputError` for another number), returning the
    first one's figure.
    """
    return draw_heading_slices(result, cell, n, axes=axes)[0]


def draw_heading_slices(result, cell: tuple[int, int] | None = None, n: int = 16, *, axes=None) -> tuple:
    """:func:`heading_slices` and what it shows: ``(figure, {"cell", "grid", "headings", "points", "unsafe",
    "undecided", "per_heading"})``."""
    with style():
        return _draw_slices(result, cell, n, axes)


def _draw_slices(result, cell, n, axes):
    from matplotlib.lines import Line2D

    sc = result.scenario
    cell = cell if cell is not None else choose_tube_cell(result)
    heads = SLICE_HEADINGS
    if axes is None:
        fig = new_figure(8.6, 5.3)
    else:
        panels = _panel_axes(axes, len(heads), "heading_slices")
        fig = panels[0].figure
    info: dict = {"cell": cell, "grid": (n, n), "headings": list(heads)}
    if cell is None:  # pragma: no cover - a scenario always has a free cell
        return fig, info
    i, j = cell
    d = float(sc.d)
    pts, verdict = slice_points(result, cell, n, heads)
    codes = np.select([verdict == "unsafe", verdict == "undecided"], [2, 1], 0).reshape(len(heads), n, n)
    info.update({"points": int(len(pts)), "unsafe": int((codes == 2).sum()), "undecided": int((codes == 1).sum()),
                 "per_heading": {h: int((codes[k] == 2).sum()) for k, h in enumerate(heads)}})
    edges_x = (i + np.arange(n + 1) / n) * d
    edges_y = (j + np.arange(n + 1) / n) * d
    w = result.witness(i, j)
    wdeg = display_deg(math.degrees(w.theta)) if w is not None else None
    near = (min(range(len(heads)), key=lambda k: min(abs(wdeg - heads[k]), 360 - abs(wdeg - heads[k])))
            if wdeg is not None else None)
    if axes is None:
        panels = list(fig.subplots(2, 4, sharex=True, sharey=True).ravel())
    for k, (ax, h) in enumerate(zip(panels, heads)):
        # codes[k] is indexed [y, x]; boxes want [x, y]
        verdict_boxes(ax, codes[k].T, edges_x, edges_y, f"slice{h}")
        ax.set_xlim(i * d, (i + 1) * d)
        ax.set_ylim(j * d, (j + 1) * d)
        ax.set_aspect("equal")
        ax.set_title(f"θ = {h}°: {int((codes[k] == 2).sum())}/{n * n} unsafe", fontsize=8.5)
        ax.set_xticks([i * d, (i + 0.5) * d, (i + 1) * d], [f"{v:g}" for v in (i * d, (i + 0.5) * d, (i + 1) * d)])
        ax.set_yticks([j * d, (j + 0.5) * d, (j + 1) * d], [f"{v:g}" for v in (j * d, (j + 0.5) * d, (j + 1) * d)])
        # the heading as an arrow in the corner
        cx, cy, L = (i + 0.86) * d, (j + 0.86) * d, 0.1 * d
        ax.annotate("", xy=(cx + L * math.cos(math.radians(h)), cy + L * math.sin(math.radians(h))),
                    xytext=(cx - L * math.cos(math.radians(h)), cy - L * math.sin(math.radians(h))),
                    arrowprops={"arrowstyle": "-|>", "color": "#000000", "lw": 1.2}, zorder=6)
        ax.tick_params(labelsize=7)
        if k == near:
            ax.plot([w.x], [w.y], marker="*", ms=11, color="#ffffff", mec="#000000", mew=1.0, ls="", zorder=7,
                    clip_on=False)
    # axis labels on the outer panels of a grid (every panel of axes not in one)
    for ax in panels:
        spec = ax.get_subplotspec()
        if spec is None or spec.is_last_row():
            ax.set_xlabel("x (m)")
    for ax in panels:
        spec = ax.get_subplotspec()
        if spec is None or spec.is_first_col():
            ax.set_ylabel("y (m)")
    if axes is not None:  # the caller's figure: its layout, title and legends are the caller's
        return fig, info
    cmd = sc.heading(i, j)
    fig.suptitle(f"Backward reachable tube in cell ({i}, {j}), command {heading_text(cmd)}°: the cell at eight "
                 f"headings,\n{n} × {n} positions each, every one classified by the verifier", fontsize=9.5)
    handles = [verdict_patch("unsafe", "unsafe (proved)"), verdict_patch("undecided", "undecided"),
               verdict_patch("safe", "safe (proved)")]
    if w is not None:
        handles.append(Line2D([], [], ls="", marker="*", ms=10, color="#ffffff", mec="#000000",
                              label=f"the cell's witness (θ = {wdeg:.1f}°, in the nearest slice)"))
    fig.legend(handles=handles, loc="lower center", ncol=4, frameon=False, bbox_to_anchor=(0.5, 0.0),
               handlelength=2.0, handleheight=1.3)
    fig.subplots_adjust(bottom=0.17, top=0.86, hspace=0.35, wspace=0.12)
    return fig, info
