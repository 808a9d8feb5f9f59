"""Figures of the verification report (``vfexact.report``, ``docs/report.md``).

Every public figure function takes a :class:`~vfexact.verify.VerifyResult`
and returns a :class:`matplotlib.figure.Figure`; given ``ax=`` (an existing
:class:`~matplotlib.axes.Axes`) it draws into that axes instead and returns
the axes' figure:

* :func:`safety_map` — the verdict of every cell, obstacles, goals, the
  commanded heading of every free cell as an arrow, and ``(i, j)`` labels;
* :func:`witness_map` — witness trajectories: those Monte Carlo missed first,
  then witnesses spread over the map, each numbered and in the legend;
* :func:`montecarlo_overlay` — the exact verdicts with the cells where a
  Monte Carlo sample reached the obstacle marked, and the proved-unsafe cells
  sampling missed framed, with their witnesses (the paper's Fig. 23);

Each has a twin ``draw_NAME(...)`` (same arguments) that returns
``(figure, info)``: the figure and a small dict describing what it shows (the
captions of ``report.html`` use it); the public function is
``draw_NAME(...)[0]``, so there is one drawing code path per figure.
:func:`render` turns a figure into a :class:`Rendered`: SVG (vector, for the
page and for print), PNG (for slides) and the info, which is what the report
writes.

The figures of one border or one cell (border sets, heading slices) are in
:mod:`vfexact.figures_cell`, drawn with the pieces this module makes public
(:func:`style`, :func:`verdict_boxes`, :func:`verdict_patch`, ...).

Conventions shared by every figure: the colours and hatches of
:mod:`vfexact.palette` (one meaning each); headings displayed in degrees in
``[0°, 360°)``; maps labelled by cell index ``(i, j)`` (bottom and left axes,
the tick at the middle of the cell) with metres on the top and right axes;
no rotated tick labels.  Each verdict-coloured shape carries an SVG id
``cell-STATUS-…`` or ``box-STATUS-…`` so that a reader of the SVG can check
which colour means what.

Determinism: the figures are drawn with matplotlib's object-oriented API on
the Agg canvas (no pyplot, no global backend switch) under matplotlib's
default style with a few sizes of vfexact's (:func:`style`), whatever the
user's ``matplotlibrc`` says; :func:`render` writes them under the same
style with a fixed SVG hash salt and without date or software metadata, so
the same result gives byte-identical SVG and PNG files with the same
software versions.
"""

from __future__ import annotations

import contextlib
import io
import math
from fractions import Fraction
from typing import Iterator, NamedTuple

import numpy as np

from .errors import InputError
from .geometry import Side
from .palette import HATCH, HATCH_INK, MARKERS, STATUS, WITNESS
from .scenario import CellKind, Outside, exact_text

__all__ = [
    "PALETTE",
    "WITNESS_CAP",
    "CELL_LABEL_MAX",
    "Rendered",
    "safety_map",
    "draw_safety_map",
    "choose_witnesses",
    "witness_map",
    "draw_witness_map",
    "montecarlo_overlay",
    "draw_montecarlo_overlay",
    "overlay_category",
    "map_axes",
    "draw_verdicts",
    "draw_sampled",
    "sampled_legend",
    "verdict_boxes",
    "render",
    "style",
    "new_figure",
    "png_size",
    "verdict_patch",
    "heading_text",
    "heading_axis",
    "runs",
    "SIDE_NAME",
    "SIDES",
    "display_deg",
]

#: The verdict and cell-kind colours (:data:`vfexact.palette.STATUS`), under the name the report uses.
PALETTE = STATUS

#: At most this many witness trajectories are drawn on one map.
WITNESS_CAP = 12

#: ``(i, j)`` is written in every cell of a map of at most this many columns and rows; larger maps are
#: labelled by the cell indices on their axes only.
CELL_LABEL_MAX = 12

SIDE_NAME = {Side.W: "west", Side.S: "south", Side.E: "east", Side.N: "north"}
SIDES = (Side.W, Side.S, Side.E, Side.N)
_VERDICTS = ("unsafe", "safe", "undecided")
_PNG_DPI = 150


class Rendered(NamedTuple):
    """One figure: SVG and PNG file contents and what it shows."""

    svg: bytes
    png: bytes
    info: dict


def display_deg(theta_deg: float) -> float:
    """A heading in degrees as displayed everywhere: in ``[0, 360)``."""
    v = float(theta_deg) % 360.0
    return 0.0 if v >= 360.0 else v


# ---------------------------------------------------------------------------
# matplotlib plumbing
# ---------------------------------------------------------------------------


def new_figure(w: float, h: float):
    """A new ``w`` x ``h`` inch :class:`~matplotlib.figure.Figure` on the Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=100)
    FigureCanvasAgg(fig)
    return fig


@contextlib.contextmanager
def style() -> Iterator[None]:
    """The style every figure is drawn and rendered in: matplotlib's defaults (whatever the user's
    ``matplotlibrc`` says) with vfexact's font sizes and hatch ink, a fixed SVG hash salt and text as paths.
    The user's settings are back after the block."""
    import matplotlib as mpl

    defaults = {k: v for k, v in mpl.rcParamsDefault.items() if k not in ("backend", "backend_fallback", "interactive")}
    with mpl.rc_context():
        mpl.rcParams.update(defaults)
        mpl.rcParams.update({
            "font.family": "DejaVu Sans",
            "font.size": 9,
            "axes.titlesize": 9.5,
            "axes.labelsize": 9,
            "xtick.labelsize": 8,
            "ytick.labelsize": 8,
            "legend.fontsize": 8,
            "path.simplify": True,
            "hatch.linewidth": 0.7,
            "hatch.color": HATCH_INK,
            "svg.hashsalt": "vfexact",
            "svg.fonttype": "path",
        })
        yield


def render(fig, info: dict | None = None) -> Rendered:
    """``fig`` (a :class:`~matplotlib.figure.Figure`) as SVG and PNG file contents, with ``info``
    (default ``{}``): what ``report.html`` embeds and writes to ``figures/``.

    Written under :func:`style`, cropped to the drawing's tight box padded by
    0.12 inch, on white, the SVG at 100 dpi and the PNG at 150 dpi, without
    date or software metadata.  Usually ``render(*draw_safety_map(result))``.
    """
    from matplotlib.figure import Figure

    if not isinstance(fig, Figure):
        raise InputError(f"render needs a matplotlib Figure, got {type(fig).__name__}")
    with style():
        # the tight box once, for both files (each savefig with "tight" would draw the figure twice)
        bbox = fig.get_tightbbox().padded(0.12)
        out = []
        for fmt, meta, dpi in (("svg", {"Date": None, "Creator": None}, 100), ("png", {"Software": None}, _PNG_DPI)):
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches=bbox, metadata=meta, facecolor="white")
            out.append(buf.getvalue())
    return Rendered(out[0], out[1], {} if info is None else info)


def _target_axes(ax, name: str, size: tuple[float, float]):
    """``ax`` checked to be an Axes, or the axes of a new ``size`` figure."""
    from matplotlib.axes import Axes

    if ax is None:
        return new_figure(*size).add_subplot(1, 1, 1)
    if not isinstance(ax, Axes):
        raise InputError(f"{name}: ax must be a matplotlib Axes, got {type(ax).__name__}")
    return ax


def png_size(png: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG file's IHDR chunk."""
    if png[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


# ---------------------------------------------------------------------------
# shared pieces: the grid, the verdict colours, legends
# ---------------------------------------------------------------------------


def _index_step(n: int) -> int:
    return 1 if n <= 25 else 5 if n <= 125 else 10 * math.ceil(n / 250)


def map_axes(ax, sc):
    """Set ``ax`` up as a map of ``sc``: cell indices at the middle of the cells (bottom, left), metres on top
    and right, equal aspect; returns ``ax``."""
    d = float(sc.d)
    ax.set_xlim(0, sc.nx * d)
    ax.set_ylim(0, sc.ny * d)
    ax.set_aspect("equal")
    sx, sy = _index_step(sc.nx), _index_step(sc.ny)
    ax.set_xticks([(i + 0.5) * d for i in range(0, sc.nx, sx)], [str(i) for i in range(0, sc.nx, sx)])
    ax.set_yticks([(j + 0.5) * d for j in range(0, sc.ny, sy)], [str(j) for j in range(0, sc.ny, sy)])
    ax.tick_params(length=0, pad=2)
    ax.set_xlabel("i (column, west → east)")
    ax.set_ylabel("j (row, south → north)")
    top = ax.secondary_xaxis("top")
    right = ax.secondary_yaxis("right")
    top.set_xlabel("x (m)", labelpad=2)
    right.set_ylabel("y (m)", labelpad=2)
    for a in (top, right):
        a.tick_params(labelsize=7, colors="#555555")
    from .gis.draw import decorate_map

    # the frame's coordinates on the metre axes and the no-fly zones, when there are any
    decorate_map(ax, sc, x_axis=top, y_axis=right)
    return ax


def _map_size(sc, extra_w: float = 0.0, extra_h: float = 1.9) -> tuple[float, float]:
    cell = min(6.4 / sc.nx, 6.4 / sc.ny, 1.2)
    return max(5.2, sc.nx * cell + 1.8) + extra_w, sc.ny * cell + extra_h


def _cell_rect(ax, sc, i, j, status, alpha=1.0, zorder=1):
    from matplotlib.patches import Rectangle

    d = float(sc.d)
    r = Rectangle((i * d, j * d), d, d, facecolor=STATUS[status], edgecolor="#ffffff", linewidth=0.6,
                  alpha=alpha, zorder=zorder)
    r.set_gid(f"cell-{status}-{i}-{j}")
    _add(ax, r)


def _add(ax, patch):
    """Add ``patch`` in data coordinates without growing the axes' limits (they are set explicitly; faster)."""
    patch.set_transform(ax.transData)
    patch.set_clip_path(ax.patch)
    ax.add_artist(patch)


def _hatch(ax, rects, status: str, xlim, ylim, alpha: float = 1.0, zorder: float = 2):
    """The second cue of a verdict over the rectangles ``rects`` ``[(x, y, w, h), ...]`` (data coordinates).

    Unsafe: diagonal lines; undecided: a lattice of dots; safe: nothing.
    Drawn as one explicit path (not an SVG pattern), aligned over the whole
    axes, about 0.07 inch apart, so that printers and PDF converters keep it
    as a few vector strokes.
    """
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MPath

    kind = HATCH.get(status)
    if not kind or not rects:
        return
    fig = ax.figure
    wi, hi = fig.get_size_inches() * ax.get_position().size
    (x0, x1), (y0, y1) = xlim, ylim
    sx, sy = wi / (x1 - x0), hi / (y1 - y0)  # inches per data unit
    verts, codes = [], []
    step = 0.075
    for (x, y, w, h) in rects:
        a, b = (x - x0) * sx, (x + w - x0) * sx
        e, f = (y - y0) * sy, (y + h - y0) * sy
        if kind == "///":
            for k in range(math.ceil((a - f) / step), math.floor((b - e) / step) + 1):
                c = k * step
                lo, hi_ = max(a, e + c), min(b, f + c)
                if hi_ - lo <= 1e-9:
                    continue
                verts += [(x0 + lo / sx, y0 + (lo - c) / sy), (x0 + hi_ / sx, y0 + (hi_ - c) / sy)]
                codes += [MPath.MOVETO, MPath.LINETO]
        else:
            r = 0.0075
            before = len(verts)
            for m in range(math.ceil(e / step - 0.5), math.floor(f / step - 0.5) + 1):
                Y = (m + 0.5) * step
                off = 0.5 * step * (m % 2)
                for n in range(math.ceil((a - off) / step - 0.5), math.floor((b - off) / step - 0.5) + 1):
                    X = (n + 0.5) * step + off
                    if not (a + r <= X <= b - r and e + r <= Y <= f - r):
                        continue
                    verts += _dot(X, Y, r, x0, y0, sx, sy)
                    codes += [MPath.MOVETO] + [MPath.LINETO] * 3 + [MPath.CLOSEPOLY]
            if len(verts) == before and f - e > 2 * r:  # a sliver thinner than the lattice: one row of dots
                Y = 0.5 * (e + f)
                for n in range(math.ceil(a / step - 0.5), math.floor(b / step - 0.5) + 1):
                    X = (n + 0.5) * step
                    if a + r <= X <= b - r:
                        verts += _dot(X, Y, r, x0, y0, sx, sy)
                        codes += [MPath.MOVETO] + [MPath.LINETO] * 3 + [MPath.CLOSEPOLY]
    if not verts:
        return
    patch = PathPatch(MPath(verts, codes), facecolor=HATCH_INK if kind != "///" else "none",
                      edgecolor=HATCH_INK, linewidth=0.6 if kind == "///" else 0.0, alpha=alpha, zorder=zorder)
    patch.set_gid(f"hatch-{status}")
    _add(ax, patch)


def _dot(X, Y, r, x0, y0, sx, sy):
    """A small square dot at (X, Y) inches from the axes' corner, in data coordinates."""
    sq = [(X - r, Y - r), (X + r, Y - r), (X + r, Y + r), (X - r, Y + r), (X - r, Y - r)]
    return [(x0 + u / sx, y0 + v / sy) for u, v in sq]


def _fill_cells(ax, sc, status_of, alpha=1.0, labels: bool | None = None):
    """One rectangle per cell in its verdict's colour and hatch (``status_of(i, j)``); obstacles, goals."""
    d = float(sc.d)
    rects: dict[str, list] = {s: [] for s in _VERDICTS}
    for j in range(sc.ny):
        for i in range(sc.nx):
            kind = sc.kind(i, j)
            status = ("obstacle" if kind is CellKind.OBSTACLE else "goal" if kind is CellKind.GOAL
                      else status_of(i, j))
            _cell_rect(ax, sc, i, j, status, alpha=alpha if status in _VERDICTS else 1.0)
            if status in rects:
                rects[status].append((i * d, j * d, d, d))
            if kind is CellKind.GOAL:
                ax.text((i + 0.5) * d, (j + 0.5) * d, "G", ha="center", va="center", fontsize=9,
                        color="#000000", fontweight="bold", zorder=5)
    for status, rs in rects.items():
        _hatch(ax, rs, status, (0, sc.nx * d), (0, sc.ny * d), alpha=min(1.0, 0.25 + alpha))
    if labels is None:
        labels = sc.nx <= CELL_LABEL_MAX and sc.ny <= CELL_LABEL_MAX
    if labels:
        size = 6.5 if max(sc.nx, sc.ny) <= 8 else 5.5
        for j in range(sc.ny):
            for i in range(sc.nx):
                dark = sc.kind(i, j) is CellKind.OBSTACLE
                ax.text((i + 0.04) * d, (j + 0.96) * d, f"{i},{j}", ha="left", va="top", fontsize=size,
                        color="#ffffff" if dark else "#000000", zorder=5,
                        bbox=None if dark else {"boxstyle": "square,pad=0.1", "fc": "#ffffff", "ec": "none",
                                                "alpha": 0.8})
    _frame(ax, sc)


def _frame(ax, sc):
    from matplotlib.patches import Rectangle

    d = float(sc.d)
    geofence = sc.outside is Outside.OBSTACLE
    ax.add_patch(Rectangle((0, 0), sc.nx * d, sc.ny * d, fill=False,
                           edgecolor=STATUS["obstacle"] if geofence else "#777777",
                           linewidth=3.0 if geofence else 1.0, linestyle="-" if geofence else "--", zorder=6,
                           clip_on=False))


def _edge_legend(sc):
    from matplotlib.lines import Line2D

    if sc.outside is Outside.OBSTACLE:
        return Line2D([], [], color=STATUS["obstacle"], lw=3, label="map edge: geofence (unsafe)")
    return Line2D([], [], color="#777777", lw=1, ls="--", label="map edge: exit (safe)")


def _patch(colour, label, hatch=None, edge="#555555", lw=0.6):
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, edgecolor=edge, hatch=hatch or None, linewidth=lw, label=label)


def verdict_patch(status: str, label: str):
    return _patch(STATUS[status], label, hatch=HATCH.get(status))


def _legend_below(ax, handles, ncol=3):
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=ncol, frameon=False,
              handlelength=2.0, handleheight=1.3, columnspacing=1.2)


def _trajectory_xy(traj, n: int = 24) -> np.ndarray:
    pts: list[tuple[float, float]] = []
    for p in traj.pieces:
        seg = p.sample(n)
        if pts and seg and seg[0] == pts[-1]:
            seg = seg[1:]
        pts.extend(seg)
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def heading_text(q) -> str:
    if q is None:
        return "-"
    v = Fraction(q) % 360
    text = exact_text(v)
    return text if text is not None else f"{float(v):.6g}"


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[a, b)`` of True in a 1-D boolean array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    dm = np.diff(m.astype(np.int8))
    return list(zip(np.nonzero(dm == 1)[0].tolist(), np.nonzero(dm == -1)[0].tolist()))


def heading_axis(ax, lo: float, hi: float, axis: str = "y"):
    """Degrees on an axis running from ``lo`` to ``hi`` (possibly past 360), labelled in [0°, 360°)."""
    ticks = np.arange(math.ceil(lo / 45 - 1e-9) * 45, hi + 1e-9, 45)
    labels = [f"{display_deg(t):g}°" for t in ticks]
    if axis == "y":
        ax.set_ylim(lo, hi)
        ax.set_yticks(ticks, labels)
    else:
        ax.set_xlim(lo, hi)
        ax.set_xticks(ticks, labels)


def verdict_boxes(ax, code: np.ndarray, xe: np.ndarray, ye: np.ndarray, gid: str):
    """Draw a ``(len(xe)-1, len(ye)-1)`` array of verdict codes (0 safe, 1 undecided, 2 unsafe) as boxes.

    Runs of equal code along x are merged into one rectangle per row, so the
    SVG stays small; each carries the SVG id ``box-STATUS-gid-row-a``.  The
    axes' limits are those of the edges.
    """
    from matplotlib.patches import Rectangle

    names = {0: "safe", 1: "undecided", 2: "unsafe"}
    rects: dict[str, list] = {s: [] for s in names.values()}
    for q in range(code.shape[1]):
        for c, status in names.items():
            for a, b in runs(code[:, q] == c):
                box = (xe[a], ye[q], xe[b] - xe[a], ye[q + 1] - ye[q])
                # an edge in the fill colour closes the hairline seams between neighbouring rows
                r = Rectangle(box[:2], box[2], box[3], facecolor=STATUS[status], edgecolor=STATUS[status],
                              linewidth=0.4, zorder=1)
                r.set_gid(f"box-{status}-{gid}-{q}-{a}")
                _add(ax, r)
                rects[status].append(box)
    for status, rs in rects.items():
        _hatch(ax, rs, status, (float(xe[0]), float(xe[-1])), (float(ye[0]), float(ye[-1])))


# ---------------------------------------------------------------------------
# the safety map
# ---------------------------------------------------------------------------


def _counts(result) -> dict[str, int]:
    counts = {s: 0 for s in _VERDICTS}
    for c in result.scenario.free_cells():
        counts[result.cell_status(*c)] += 1
    return counts


def safety_map(result, *, ax=None):
    """The verdict of every free cell with its commanded heading as an arrow: a new Figure, or drawn into
    the Axes ``ax`` (returning its figure)."""
    return draw_safety_map(result, ax=ax)[0]


def draw_safety_map(result, *, ax=None) -> tuple:
    """:func:`safety_map` and what it shows: ``(figure, {"counts": {status: cells}, "labels": bool})``."""
    with style():
        return _draw_safety_map(result, ax)


def _draw_safety_map(result, ax):
    sc = result.scenario
    ax = map_axes(_target_axes(ax, "safety_map", _map_size(sc)), sc)
    _fill_cells(ax, sc, result.cell_status)
    d = float(sc.d)
    free = sc.free_cells()
    if free:
        xs = np.array([(i + 0.5) * d for i, _ in free])
        ys = np.array([(j + 0.5) * d for _, j in free])
        th = np.array([math.radians(float(sc.heading(i, j))) for i, j in free])
        length = 0.55 * d
        ax.quiver(xs, ys, length * np.cos(th), length * np.sin(th), angles="xy", scale_units="xy", scale=1,
                  pivot="middle", color="#000000", edgecolor="#ffffff", linewidth=0.4,
                  width=min(0.02, 0.06 / max(sc.nx, sc.ny)), headwidth=4, headlength=4.5, headaxislength=4,
                  zorder=4)
    counts = _counts(result)
    name = f" {sc.name}:" if sc.name else ""
    ax.set_title(f"Safety map{name} {counts['unsafe']} unsafe, {counts['safe']} safe, "
                 f"{counts['undecided']} undecided of {len(free)} free cells", pad=22)
    handles = [
        verdict_patch("unsafe", "unsafe (proved, witness)"),
        verdict_patch("safe", "safe (proved)"),
        verdict_patch("undecided", "undecided (not safe)"),
        _patch(STATUS["obstacle"], "obstacle"),
        _patch(STATUS["goal"], "goal (G)"),
        _edge_legend(sc),
    ]
    _legend_below(ax, handles)
    return ax.figure, {"counts": counts, "labels": sc.nx <= CELL_LABEL_MAX and sc.ny <= CELL_LABEL_MAX}


# ---------------------------------------------------------------------------
# witness trajectories
# ---------------------------------------------------------------------------


def choose_witnesses(result, cap: int = WITNESS_CAP, mc=None) -> list[tuple[tuple[int, int], bool]]:
    """The witnesses a reviewer needs first: ``[((i, j), missed_by_montecarlo), ...]``, at most ``cap``.

    First the unsafe cells the Monte Carlo run ``mc`` missed (no sample
    reached the obstacle), in row order; then, filling up to ``cap``, the
    other unsafe cells spread over the map: each next one is the cell
    farthest (in cell units) from those already chosen, ties by row order.
    """
    unsafe = result.unsafe_cells()
    missed = [c for c in unsafe if mc is not None and not bool(mc.unsafe[c[1], c[0]])]
    out = [(c, True) for c in sorted(missed, key=lambda c: (c[1], c[0]))[:cap]]
    rest = sorted((c for c in unsafe if c not in set(missed)), key=lambda c: (c[1], c[0]))
    chosen = [c for c, _ in out]
    while rest and len(out) < cap:
        if chosen:
            best = max(rest, key=lambda c: (min(math.hypot(c[0] - a, c[1] - b) for a, b in chosen), -c[1], -c[0]))
        else:
            best = rest[0]
        rest.remove(best)
        chosen.append(best)
        out.append((best, False))
    return out


def _draw_witnesses(ax, result, picks, legend_rows: list):
    """Draw the numbered witnesses ``picks``; append (handle, label) rows for the legend."""
    from matplotlib.lines import Line2D

    drawn = []
    for n, ((i, j), missed) in enumerate(picks):
        w = result.witness(i, j)
        if w is None or w.trajectory is None:
            continue
        colour = WITNESS["missed" if missed else "other"]
        marker = MARKERS[n % len(MARKERS)]
        ls = "-" if missed else (0, (4, 1.5))
        xy = _trajectory_xy(w.trajectory)
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.3, ls=ls, zorder=7)
            ax.plot(xy[-1, 0], xy[-1, 1], marker="x", color="#000000", ms=6, mew=1.6, zorder=8)
        ax.plot(w.x, w.y, marker=marker, color=colour, ms=6.5, mec="#000000", mew=0.7, ls="", zorder=9)
        ax.annotate(str(n + 1), (w.x, w.y), xytext=(4, 4), textcoords="offset points", fontsize=7.5,
                    fontweight="bold", color="#000000", zorder=10,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "#ffffff", "ec": colour, "lw": 0.8})
        deg = display_deg(math.degrees(w.theta))
        label = f"{n + 1}: cell ({i}, {j}), θ = {deg:.1f}°" + (" (Monte Carlo missed it)" if missed else "")
        legend_rows.append((Line2D([], [], color=colour, ls=ls, lw=1.3, marker=marker, mec="#000000", mew=0.7),
                            label))
        drawn.append((i, j))
    return drawn


def witness_map(result, cap: int = WITNESS_CAP, mc=None, *, ax=None):
    """The witnesses of :func:`choose_witnesses` on the map, numbered, with a legend naming each: a new
    Figure, or drawn into the Axes ``ax`` (returning its figure)."""
    return draw_witness_map(result, cap, mc, ax=ax)[0]


def draw_witness_map(result, cap: int = WITNESS_CAP, mc=None, *, ax=None) -> tuple:
    """:func:`witness_map` and what it shows: ``(figure, {"unsafe": n, "shown": [cells], "cap": cap,
    "missed_shown": n, "with_montecarlo": bool})``."""
    with style():
        return _draw_witness_map(result, cap, mc, ax)


def _draw_witness_map(result, cap, mc, ax):
    from matplotlib.lines import Line2D

    sc = result.scenario
    size = _map_size(sc, extra_h=1.9 + 0.17 * math.ceil((min(cap, len(result.unsafe_cells())) + 3) / 2))
    ax = map_axes(_target_axes(ax, "witness_map", size), sc)
    _fill_cells(ax, sc, result.cell_status, alpha=0.3, labels=False)
    unsafe = result.unsafe_cells()
    picks = choose_witnesses(result, cap, mc)
    rows: list = []
    drawn = _draw_witnesses(ax, result, picks, rows)
    n_missed = sum(1 for _, m in picks if m)
    capped = f", {len(drawn)} shown" if len(drawn) < len(unsafe) else ""
    ax.set_title(f"Witness trajectories: {len(unsafe)} unsafe cells{capped}", pad=22)
    common = [
        (Line2D([], [], marker="x", color="#000000", ls="", mew=1.6), "where it reaches the obstacle"),
        (_patch(STATUS["obstacle"], ""), "obstacle"),
        (_edge_legend(sc), _edge_legend(sc).get_label()),
    ]
    allrows = rows + common
    ax.legend([h for h, _ in allrows], [lab for _, lab in allrows], loc="upper center", bbox_to_anchor=(0.5, -0.09),
              ncol=2, frameon=False, handlelength=2.6, columnspacing=1.5,
              title="witnesses: start marker and number, trajectory" if rows else None, title_fontsize=8)
    return ax.figure, {"unsafe": len(unsafe), "shown": drawn, "cap": cap, "missed_shown": n_missed,
                 "with_montecarlo": mc is not None}


# ---------------------------------------------------------------------------
# Monte Carlo against the exact verdicts
# ---------------------------------------------------------------------------


def overlay_category(result, mc, i: int, j: int) -> str:
    """``both`` / ``missed`` (exact unsafe, no unsafe sample) / ``mc_only`` (sampled unsafe, exact undecided) /
    ``contradiction`` (sampled unsafe, exact safe) / ``undecided`` / ``safe``."""
    exact = result.cell_status(i, j)
    sampled = bool(mc.unsafe[j, i])
    if exact == "unsafe":
        return "both" if sampled else "missed"
    if sampled:
        return "mc_only" if exact == "undecided" else "contradiction"
    return exact


def draw_verdicts(ax, result, *, alpha: float = 1.0, labels: bool | None = None) -> None:
    """Every cell of ``result``'s map in its verdict's colour and hatch (obstacles, goals) on map axes ``ax``.

    ``alpha`` < 1 draws the verdicts lighter (as a background); ``labels``:
    write ``(i, j)`` in the cells (default: maps up to :data:`CELL_LABEL_MAX`).
    """
    _fill_cells(ax, result.scenario, result.cell_status, alpha=alpha, labels=labels)


def draw_sampled(ax, result, sampled_unsafe, cap: int = WITNESS_CAP) -> dict:
    """Monte Carlo marks on a verdict map: a black dot in each cell of ``sampled_unsafe`` (cells where a sample
    reached the obstacle), a blue frame around each proved-unsafe cell not in it, with its numbered witness
    (at most ``cap``), an orange dashed frame around a sampled-unsafe cell proved safe (a contradiction).

    Returns ``{"missed": [...], "contradiction": [...], "drawn": [...]}`` (cells, row order).
    """
    from matplotlib.patches import Rectangle

    sc = result.scenario
    d = float(sc.d)
    found = sorted(set(map(tuple, sampled_unsafe)), key=lambda c: (c[1], c[0]))
    if found:
        ax.plot([(i + 0.5) * d for i, _ in found], [(j + 0.5) * d for _, j in found], ls="", marker="o",
                ms=max(2.5, min(7.0, 90 / max(sc.nx, sc.ny))), color="#000000", mec="#ffffff", mew=0.5, zorder=6)
    hit = set(found)
    missed = [c for c in result.unsafe_cells() if c not in hit]
    for (i, j) in missed:
        ax.add_patch(Rectangle((i * d, j * d), d, d, fill=False, edgecolor=WITNESS["missed"], linewidth=2.2, zorder=6))
    bad = [c for c in found if sc.kind(*c) is CellKind.FREE and result.cell_status(*c) == "safe"]
    for (i, j) in bad:
        ax.add_patch(Rectangle((i * d, j * d), d, d, fill=False, edgecolor=WITNESS["accent"], linewidth=2.6,
                               linestyle="--", zorder=6))
    drawn = _draw_witnesses(ax, result, [(c, True) for c in missed[:cap]], [])
    return {"missed": missed, "contradiction": bad, "drawn": drawn}


def sampled_legend(contradiction: bool = False) -> list:
    """Legend handles of :func:`draw_verdicts` with :func:`draw_sampled`."""
    from matplotlib.lines import Line2D

    handles = [
        verdict_patch("unsafe", "proved unsafe"),
        verdict_patch("safe", "proved safe"),
        verdict_patch("undecided", "undecided (not safe)"),
        Line2D([], [], ls="", marker="o", color="#000000", mec="#ffffff", label="a sample reached the obstacle"),
        _patch("none", "proved unsafe, missed by sampling", edge=WITNESS["missed"], lw=2.2),
        Line2D([], [], color=WITNESS["missed"], lw=1.3, marker="o", mec="#000000", label="its witness (numbered)"),
        _patch(STATUS["obstacle"], "obstacle"),
    ]
    if contradiction:
        handles.append(_patch("none", "sampled unsafe but proved safe (contradiction)", edge=WITNESS["accent"], lw=2.6))
    return handles


def montecarlo_overlay(result, mc, cap: int = WITNESS_CAP, *, ax=None):
    """Fig. 23: the exact verdicts, the cells with an unsafe Monte Carlo sample marked, the missed ones framed:
    a new Figure, or drawn into the Axes ``ax`` (returning its figure)."""
    return draw_montecarlo_overlay(result, mc, cap, ax=ax)[0]


def draw_montecarlo_overlay(result, mc, cap: int = WITNESS_CAP, *, ax=None) -> tuple:
    """:func:`montecarlo_overlay` and what it shows: ``(figure, {"counts": {category: cells}, "missed":
    [cells], "shown": [cells], "cap": cap})`` (categories of :func:`overlay_category`)."""
    with style():
        return _draw_overlay(result, mc, cap, ax)


def _draw_overlay(result, mc, cap, ax):
    sc = result.scenario
    cats = {c: overlay_category(result, mc, *c) for c in sc.free_cells()}
    ax = map_axes(_target_axes(ax, "montecarlo_overlay", _map_size(sc, extra_h=2.3)), sc)
    _fill_cells(ax, sc, result.cell_status, alpha=0.55, labels=False)
    marks = draw_sampled(ax, result, {c for c, k in cats.items() if k in ("both", "mc_only", "contradiction")}, cap)
    missed, drawn = marks["missed"], marks["drawn"]
    n = {k: sum(1 for v in cats.values() if v == k) for k in ("both", "missed", "mc_only", "contradiction",
                                                              "undecided", "safe")}
    capped = f" ({len(drawn)} witnesses drawn, cap {cap})" if len(drawn) < len(missed) else ""
    ax.set_title(f"Monte Carlo ({mc.samples_per_cell} samples per cell, seed {mc.seed}) against the exact verdicts:\n"
                 f"sampling missed {len(missed)} of {n['both'] + n['missed']} proved-unsafe cells{capped}", pad=22)
    handles = sampled_legend(bool(n["contradiction"]))
    _legend_below(ax, handles, ncol=2)
    return ax.figure, {"counts": n, "missed": missed, "shown": drawn, "cap": cap}
