"""PNG figures of the verification report (``vfexact.report``, ``docs/report.md``).

Every function takes a :class:`~vfexact.verify.VerifyResult` and returns the
PNG file as bytes together with a small dict describing what it shows (for
the captions of ``report.html``):

* :func:`safety_map` — the verdict of every cell, obstacles, goals and the
  commanded heading of every free cell as an arrow;
* :func:`border_sets` — outer and inner box sets and exact-heading line
  segments of a few directed borders in ``(s, θ)`` (the paper's Figs. 11–13
  and 16);
* :func:`witness_map` — the witness trajectory of each unsafe cell on the map
  (at most ``cap`` of them);
* :func:`montecarlo_overlay` — Monte Carlo-unsafe cells against the verifier's
  verdicts, the unsafe cells sampling missed outlined, with their witness
  trajectories (the paper's Fig. 23);
* :func:`tube_3d` — a 3-D view of one cell's backward reachable tube: a grid
  of configurations ``(x, y, θ)`` of the cell classified by the verifier
  (the paper's Figs. 5 and 14).

Determinism: the figures are drawn with matplotlib's object-oriented API on
the Agg canvas (no pyplot, no global backend switch) under matplotlib's
default style, whatever the user's ``matplotlibrc`` says, and written without
the ``Software`` metadata entry, so the same result gives byte-identical PNG
files with the same software versions.
"""

from __future__ import annotations

import io
import math
from fractions import Fraction
from typing import Any

import numpy as np

from .geometry import Side
from .scenario import CellKind, Outside, exact_text

__all__ = [
    "PALETTE",
    "WITNESS_CAP",
    "safety_map",
    "border_sets",
    "choose_borders",
    "witness_map",
    "montecarlo_overlay",
    "choose_tube_cell",
    "tube_3d",
]

#: Colours shared by every figure (and the legend of report.html).
PALETTE = {
    "unsafe": "#e15759",
    "safe": "#a8d89a",
    "undecided": "#f1ce63",
    "obstacle": "#3b3b3b",
    "goal": "#c5b3e6",
    "band": "#f1ce63",
    "inner": "#e15759",
    "line_inner": "#8b0000",
    "line_band": "#a66f00",
    "line_safe": "#7a7a7a",
    "mc_both": "#5b9bd5",
    "mc_missed": "#cfe3f7",
    "mc_only": "#f5e35b",
    "contradiction": "#d0006f",
    "none": "#ffffff",
}

#: At most this many witness trajectories are drawn on one map.
WITNESS_CAP = 40

_SIDE_NAME = {Side.W: "west", Side.S: "south", Side.E: "east", Side.N: "north"}
_SIDES = (Side.W, Side.S, Side.E, Side.N)


# ---------------------------------------------------------------------------
# matplotlib plumbing
# ---------------------------------------------------------------------------


def _mpl():
    import matplotlib

    return matplotlib


def _figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _render(draw, *args, **kw) -> tuple[bytes, dict]:
    """Run ``draw(*args, **kw) -> (fig, info)`` under matplotlib's defaults; return (PNG bytes, info)."""
    mpl = _mpl()
    defaults = {k: v for k, v in mpl.rcParamsDefault.items() if k not in ("backend", "backend_fallback", "interactive")}
    with mpl.rc_context():
        mpl.rcParams.update(defaults)
        mpl.rcParams.update({
            "font.family": "DejaVu Sans",
            "font.size": 9,
            "axes.titlesize": 9,
            "axes.labelsize": 9,
            "legend.fontsize": 8,
            "path.simplify": True,
            "svg.hashsalt": "vfexact",
        })
        fig, info = draw(*args, **kw)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, bbox_inches="tight", pad_inches=0.15,
                    metadata={"Software": None}, facecolor="white")
    return buf.getvalue(), info


def png_size(png: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG file's IHDR chunk."""
    if png[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


# ---------------------------------------------------------------------------
# shared pieces: the grid, the status colours, legends
# ---------------------------------------------------------------------------


def _map_axes(fig, sc, rect=None):
    ax = fig.add_subplot(1, 1, 1) if rect is None else fig.add_axes(rect)
    d = float(sc.d)
    ax.set_xlim(0, sc.nx * d)
    ax.set_ylim(0, sc.ny * d)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    if max(sc.nx, sc.ny) <= 16:
        ax.set_xticks([i * d for i in range(sc.nx + 1)])
        ax.set_yticks([j * d for j in range(sc.ny + 1)])
        for lab in ax.get_xticklabels():
            lab.set_rotation(90 if sc.nx > 8 else 0)
    from .gis.draw import decorate_map

    decorate_map(ax, sc)  # the frame's coordinates and the no-fly zones, when there are any
    return ax


def _map_size(sc, extra_h: float = 1.6) -> tuple[float, float]:
    cell = min(7.0 / sc.nx, 7.0 / sc.ny, 1.4)
    return max(4.8, sc.nx * cell + 1.6), sc.ny * cell + extra_h


def _fill_cells(ax, sc, colour_of, hatch_of=None, edge="#ffffff", lw=0.6, alpha=1.0):
    """One rectangle per cell: ``colour_of(i, j, kind)``; obstacles and goals in their colours."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    d = float(sc.d)
    rects, colours = [], []
    hatched = []
    for j in range(sc.ny):
        for i in range(sc.nx):
            kind = sc.kind(i, j)
            if kind is CellKind.OBSTACLE:
                c = PALETTE["obstacle"]
            elif kind is CellKind.GOAL:
                c = PALETTE["goal"]
            else:
                c = colour_of(i, j)
            rects.append(Rectangle((i * d, j * d), d, d))
            colours.append(c)
            if hatch_of is not None and kind is CellKind.FREE:
                h = hatch_of(i, j)
                if h:
                    hatched.append((i, j, h))
    ax.add_collection(PatchCollection(rects, facecolors=colours, edgecolors=edge, linewidths=lw, alpha=alpha, zorder=1))
    for i, j, h in hatched:
        ax.add_patch(Rectangle((i * d, j * d), d, d, fill=False, hatch=h, edgecolor="#8a6d00", linewidth=0, zorder=2))
    for j in range(sc.ny):
        for i in range(sc.nx):
            if sc.kind(i, j) is CellKind.GOAL:
                ax.text((i + 0.5) * d, (j + 0.5) * d, "G", ha="center", va="center", fontsize=8,
                        color="#3f2a73", fontweight="bold", zorder=5)
    _frame(ax, sc)


def _frame(ax, sc):
    from matplotlib.patches import Rectangle

    d = float(sc.d)
    geofence = sc.outside is Outside.OBSTACLE
    ax.add_patch(Rectangle((0, 0), sc.nx * d, sc.ny * d, fill=False,
                           edgecolor=PALETTE["obstacle"] if geofence else "#9a9a9a",
                           linewidth=3.0 if geofence else 1.0, linestyle="-" if geofence else "--", zorder=6,
                           clip_on=False))


def _edge_legend(sc):
    from matplotlib.lines import Line2D

    if sc.outside is Outside.OBSTACLE:
        return Line2D([], [], color=PALETTE["obstacle"], lw=3, label="map edge: geofence (unsafe)")
    return Line2D([], [], color="#9a9a9a", lw=1, ls="--", label="map edge: exit (safe)")


def _patch(colour, label, hatch=None, edge="#777777", lw=0.6):
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, edgecolor=edge, hatch=hatch, linewidth=lw, label=label)


def _legend_below(ax, handles, ncol=3):
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=ncol, frameon=False,
              handlelength=1.6, columnspacing=1.2)


def _status_colour(result):
    def colour(i, j):
        return PALETTE[result.cell_status(i, j)]

    return colour


def _trajectory_xy(traj, n: int = 24) -> np.ndarray:
    pts: list[tuple[float, float]] = []
    for p in traj.pieces:
        seg = p.sample(n)
        if pts and seg and seg[0] == pts[-1]:
            seg = seg[1:]
        pts.extend(seg)
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def _spread(items: list, cap: int) -> list:
    """At most ``cap`` of ``items``, evenly spaced over the list (all of them when there are few)."""
    if len(items) <= cap:
        return list(items)
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, cap)).astype(int))
    return [items[k] for k in idx]


def _heading_text(q) -> str:
    if q is None:
        return "-"
    text = exact_text(Fraction(q))
    return text if text is not None else f"{float(q):.6g}"


# ---------------------------------------------------------------------------
# the safety map
# ---------------------------------------------------------------------------


def safety_map(result) -> tuple[bytes, dict]:
    """The verdict of every free cell with its commanded heading as an arrow."""
    return _render(_draw_safety_map, result)


def _draw_safety_map(result):
    sc = result.scenario
    fig = _figure(*_map_size(sc))
    ax = _map_axes(fig, sc)
    _fill_cells(ax, sc, _status_colour(result),
                hatch_of=lambda i, j: "..." if result.cell_status(i, j) == "undecided" else None)
    d = float(sc.d)
    free = sc.free_cells()
    if free:
        xs = np.array([(i + 0.5) * d for i, _ in free])
        ys = np.array([(j + 0.5) * d for _, j in free])
        th = np.array([math.radians(float(sc.heading(i, j))) for i, j in free])
        length = 0.62 * d
        ax.quiver(xs, ys, length * np.cos(th), length * np.sin(th), angles="xy", scale_units="xy", scale=1,
                  pivot="middle", color="#1a1a1a", width=min(0.02, 0.06 / max(sc.nx, sc.ny)),
                  headwidth=4, headlength=4.5, headaxislength=4, zorder=4)
    counts = {s: 0 for s in ("unsafe", "safe", "undecided")}
    for c in free:
        counts[result.cell_status(*c)] += 1
    name = f" {sc.name}:" if sc.name else ""
    ax.set_title(f"Safety map{name} {counts['unsafe']} unsafe, {counts['safe']} safe, "
                 f"{counts['undecided']} undecided of {len(free)} free cells")
    handles = [
        _patch(PALETTE["unsafe"], "unsafe (proved, witness)"),
        _patch(PALETTE["safe"], "safe (proved)"),
        _patch(PALETTE["undecided"], "undecided (not safe)", hatch="..."),
        _patch(PALETTE["obstacle"], "obstacle"),
        _patch(PALETTE["goal"], "goal (G)"),
        _edge_legend(sc),
    ]
    _legend_below(ax, handles)
    return fig, {"counts": counts}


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
        for a, side in enumerate(_SIDES):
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


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[a, b)`` of True in a 1-D boolean array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    dm = np.diff(m.astype(np.int8))
    return list(zip(np.nonzero(dm == 1)[0].tolist(), np.nonzero(dm == -1)[0].tolist()))


def border_sets(result, count: int = 4) -> tuple[bytes, dict]:
    """Outer vs inner sets of :func:`choose_borders` in ``(s, θ)``: s in metres, θ in degrees."""
    return _render(_draw_border_sets, result, count)


def _draw_border_sets(result, count):
    import matplotlib.patheffects as pe
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D

    sc = result.scenario
    chosen = choose_borders(result, count)
    n = max(1, len(chosen))
    ncols = min(2, n)
    nrows = math.ceil(n / ncols)
    fig = _figure(4.3 * ncols + 0.4, 3.3 * nrows + 0.9)
    info = {"borders": []}
    if not chosen:
        ax = fig.add_subplot(1, 1, 1)
        ax.axis("off")
        ax.text(0.5, 0.5, "Every outer set is empty:\nno configuration on any border reaches the obstacle (proved).",
                ha="center", va="center", transform=ax.transAxes)
        return fig, info
    cmap = ListedColormap([PALETTE["none"], PALETTE["band"], PALETTE["inner"]])
    stroke = [pe.Stroke(linewidth=5.5, foreground="white"), pe.Normal()]
    for k, ((i, j), side, t) in enumerate(chosen):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        code = (t.outer2.astype(np.int8) + (t.inner2 & t.outer2).astype(np.int8)).T
        he = np.degrees(t.heading_edges)
        ax.pcolormesh(t.s_edges, he, code, cmap=cmap, vmin=-0.5, vmax=2.5, edgecolors="none", shading="flat")
        lo, hi = float(np.round(he[0])), float(np.round(he[-1]))
        ax.set_xlim(t.s_edges[0], t.s_edges[-1])
        ax.set_ylim(lo, hi)
        ax.set_yticks(np.linspace(lo, hi, 5))
        for h, (outer, inner) in t.lines.items():
            y = float(h)
            ax.plot([t.line_edges[0], t.line_edges[-1]], [y, y], color=PALETTE["line_safe"], lw=0.9, ls=":", zorder=3)
            for mask, colour in ((outer & ~inner, PALETTE["line_band"]), (inner & outer, PALETTE["line_inner"])):
                for a, b in _runs(mask):
                    ax.plot([t.line_edges[a], t.line_edges[b]], [y, y], color=colour, lw=3.0,
                            solid_capstyle="butt", path_effects=stroke, zorder=4)
        ai, ao = t.area()
        cmd = sc.heading(i, j)
        ax.set_title(f"into cell ({i}, {j}) across its {_SIDE_NAME[side]} side (command {_heading_text(cmd)}°)\n"
                     f"area: inner {ai:.4g}, outer {ao:.4g} m·rad")
        ax.set_xlabel("s (m along the border)")
        ax.set_ylabel("θ (degrees)")
        info["borders"].append({
            "cell": (i, j), "side": side.value, "area_inner": ai, "area_outer": ao,
            "lines": [_heading_text(h) for h in t.lines],
        })
    handles = [
        _patch(PALETTE["inner"], "inner box (proved unsafe)"),
        _patch(PALETTE["band"], "outer box not inner (undecided band)"),
        _patch(PALETTE["none"], "no outer box (proved safe)"),
        Line2D([], [], color=PALETTE["line_inner"], lw=3, label="exact-heading line: inner segment"),
        Line2D([], [], color=PALETTE["line_band"], lw=3, label="exact-heading line: band segment"),
        Line2D([], [], color=PALETTE["line_safe"], lw=0.9, ls=":", label="exact-heading line: safe"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=3, frameon=False, bbox_to_anchor=(0.5, -0.01))
    fig.subplots_adjust(hspace=0.55, wspace=0.3, bottom=0.1 + 0.1 / nrows)
    return fig, info


# ---------------------------------------------------------------------------
# witness trajectories
# ---------------------------------------------------------------------------


def _draw_trajectories(ax, result, cells, with_labels: bool):
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    drawn = []
    for n, (i, j) in enumerate(cells):
        w = result.witness(i, j)
        if w is None or w.trajectory is None:
            continue
        xy = _trajectory_xy(w.trajectory)
        colour = cmap(n % 10)
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.1, alpha=0.9, zorder=7)
            ax.plot(xy[-1, 0], xy[-1, 1], marker="x", color=colour, ms=6, mew=1.6, zorder=8)
        ax.plot(w.x, w.y, marker="o", color=colour, ms=4.5, mec="black", mew=0.5, zorder=9)
        if with_labels:
            ax.annotate(f"({i},{j})", (w.x, w.y), xytext=(3, 3), textcoords="offset points", fontsize=7, zorder=9)
        drawn.append((i, j))
    return drawn


def witness_map(result, cap: int = WITNESS_CAP) -> tuple[bytes, dict]:
    """The witness trajectory of each unsafe cell (at most ``cap``, evenly spread over the list)."""
    return _render(_draw_witness_map, result, cap)


def _draw_witness_map(result, cap):
    from matplotlib.lines import Line2D

    sc = result.scenario
    fig = _figure(*_map_size(sc))
    ax = _map_axes(fig, sc)
    _fill_cells(ax, sc, _status_colour(result), alpha=0.45)
    unsafe = result.unsafe_cells()
    shown = _spread(unsafe, cap)
    drawn = _draw_trajectories(ax, result, shown, with_labels=len(shown) <= 12)
    capped = f", {len(drawn)} of them shown (cap {cap}, evenly spread)" if len(drawn) < len(unsafe) else ""
    ax.set_title(f"Witness trajectories: {len(unsafe)} unsafe cells{capped}")
    handles = [
        Line2D([], [], marker="o", color="#555555", mec="black", mew=0.5, ls="", label="witness configuration"),
        Line2D([], [], color="#555555", lw=1.1, label="trajectory (50-digit simulation)"),
        Line2D([], [], marker="x", color="#555555", ls="", mew=1.6, label="reaches the obstacle"),
        _patch(PALETTE["obstacle"], "obstacle"),
        _edge_legend(sc),
    ]
    _legend_below(ax, handles)
    return fig, {"unsafe": len(unsafe), "shown": drawn, "cap": cap}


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


def montecarlo_overlay(result, mc, cap: int = WITNESS_CAP) -> tuple[bytes, dict]:
    """Fig. 23: cells with an unsafe Monte Carlo sample against the proved-unsafe cells."""
    return _render(_draw_overlay, result, mc, cap)


def _draw_overlay(result, mc, cap):
    from matplotlib.patches import Rectangle

    sc = result.scenario
    colours = {
        "both": PALETTE["mc_both"], "missed": PALETTE["mc_missed"], "mc_only": PALETTE["mc_only"],
        "contradiction": PALETTE["contradiction"], "undecided": "#e6e6e6", "safe": PALETTE["none"],
    }
    cats = {c: overlay_category(result, mc, *c) for c in sc.free_cells()}
    fig = _figure(*_map_size(sc))
    ax = _map_axes(fig, sc)
    _fill_cells(ax, sc, lambda i, j: colours[cats[(i, j)]], edge="#bbbbbb",
                hatch_of=lambda i, j: "..." if cats[(i, j)] == "undecided" else None)
    d = float(sc.d)
    missed = [c for c in result.unsafe_cells() if cats[c] == "missed"]
    for (i, j) in missed:
        ax.add_patch(Rectangle((i * d, j * d), d, d, fill=False, edgecolor="#c00000", linewidth=2.0, zorder=6))
    shown = _spread(missed, cap)
    drawn = _draw_trajectories(ax, result, shown, with_labels=len(shown) <= 12)
    n = {k: sum(1 for v in cats.values() if v == k) for k in colours}
    capped = f" ({len(drawn)} trajectories shown, cap {cap})" if len(drawn) < len(missed) else ""
    ax.set_title(f"Monte Carlo ({mc.samples_per_cell} samples per cell, seed {mc.seed}) against the exact verdicts:\n"
                 f"sampling missed {len(missed)} of {n['both'] + n['missed']} proved-unsafe cells{capped}")
    handles = [
        _patch(PALETTE["mc_both"], "unsafe: proved, and a sample found"),
        _patch(PALETTE["mc_missed"], "unsafe: proved, missed by sampling", edge="#c00000", lw=2.0),
        _patch(PALETTE["mc_only"], "sampled unsafe, exact undecided"),
        _patch("#e6e6e6", "undecided, no unsafe sample", hatch="..."),
        _patch(PALETTE["none"], "safe (proved), no unsafe sample"),
        _patch(PALETTE["obstacle"], "obstacle"),
    ]
    if n["contradiction"]:
        handles.append(_patch(PALETTE["contradiction"], "sampled unsafe but proved safe (contradiction)"))
    _legend_below(ax, handles, ncol=2)
    return fig, {"counts": n, "missed": missed, "shown": drawn, "cap": cap}


# ---------------------------------------------------------------------------
# the 3-D tube of one cell
# ---------------------------------------------------------------------------


def choose_tube_cell(result) -> tuple[int, int] | None:
    """The cell of :func:`tube_3d`: the unsafe cell whose estimated unsafe fraction is closest to 1/2
    (ties: the first in row order), else the first undecided cell, else the first free cell."""
    unsafe = result.unsafe_cells()
    if unsafe:
        return min(unsafe, key=lambda c: (abs(result.unsafe_fraction(*c)[0] - 0.5), c[1], c[0]))
    und = result.undecided_cells()
    if und:
        return min(und, key=lambda c: (c[1], c[0]))
    free = result.scenario.free_cells()
    return free[0] if free else None


def tube_points(result, cell: tuple[int, int], n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """An ``n x n x 2n`` grid of configurations strictly inside ``cell`` (θ in (-π, π)) and their verdicts."""
    sc = result.scenario
    i, j = cell
    d = float(sc.d)
    g = (np.arange(n) + 0.5) / n
    th = -math.pi + (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    X, Y, T = np.meshgrid((i + g) * d, (j + g) * d, th, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), T.ravel()])
    return pts, result.classify(pts)


def tube_3d(result, cell: tuple[int, int] | None = None, n: int = 12) -> tuple[bytes, dict]:
    """A 3-D view of ``cell``'s backward reachable tube (default :func:`choose_tube_cell`)."""
    return _render(_draw_tube, result, cell, n)


def _wrap_deg(rad: float) -> float:
    return (math.degrees(rad) + 180.0) % 360.0 - 180.0


def _first_piece_xyz(piece, n: int = 32) -> np.ndarray:
    """The witness's passage through its own cell as (x, y, θ degrees): heading along the arc, then constant."""
    pts = []
    xy = piece.sample(n)
    if piece.center is not None and piece.sigma != 0:
        th0, turn = float(piece.start[2]), float(piece.turn)
        for k in range(n + 1):
            pts.append((xy[k][0], xy[k][1], _wrap_deg(th0 + piece.sigma * turn * k / n)))
    else:
        pts.append((xy[0][0], xy[0][1], _wrap_deg(float(piece.start[2]))))
    pts.append((xy[-1][0], xy[-1][1], _wrap_deg(float(piece.end[2]))))
    return np.asarray(pts, dtype=float)


# light on the faces of a voxel by the direction it faces: (axis, +1/-1) -> brightness
_SHADE = {(0, -1): 0.72, (0, 1): 0.84, (1, -1): 0.66, (1, 1): 0.9, (2, -1): 0.55, (2, 1): 1.0}


def _voxel_faces(edges, layers):
    """The exposed faces of boolean voxel grids as 3-D quads with shaded RGBA colours.

    ``edges``: the three edge arrays; ``layers``: ``[(mask, colour, alpha), ...]``
    (disjoint masks).  A face is exposed where the neighbouring voxel is in no
    mask.  One collection of faces draws much faster than one per voxel.
    """
    from matplotlib.colors import to_rgb

    filled = np.zeros(layers[0][0].shape, dtype=bool)
    for mask, _, _ in layers:
        filled |= mask
    padded = np.pad(filled, 1)
    quads, colours = [], []
    for axis in range(3):
        for sign in (-1, 1):
            nb = np.roll(padded, -sign, axis=axis)[1:-1, 1:-1, 1:-1]
            for mask, colour, alpha in layers:
                idx = np.argwhere(mask & ~nb)
                if not len(idx):
                    continue
                rgb = np.array(to_rgb(colour)) * _SHADE[(axis, sign)]
                for v in idx:
                    lo = [edges[a][v[a]] for a in range(3)]
                    hi = [edges[a][v[a] + 1] for a in range(3)]
                    fixed = hi[axis] if sign > 0 else lo[axis]
                    u, w = [a for a in range(3) if a != axis]
                    corners = []
                    for cu, cw in ((lo[u], lo[w]), (hi[u], lo[w]), (hi[u], hi[w]), (lo[u], hi[w])):
                        pnt = [0.0, 0.0, 0.0]
                        pnt[axis], pnt[u], pnt[w] = fixed, cu, cw
                        corners.append(tuple(pnt))
                    quads.append(corners)
                    colours.append((*rgb, alpha))
    return quads, colours


def _draw_tube(result, cell, n):
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3-D projection)

    sc = result.scenario
    cell = cell if cell is not None else choose_tube_cell(result)
    fig = _figure(7.0, 6.2)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    info: dict = {"cell": cell, "grid": (n, n, 2 * n)}
    if cell is None:  # pragma: no cover - a scenario always has a free cell
        return fig, info
    i, j = cell
    d = float(sc.d)
    pts, verdict = tube_points(result, cell, n)
    unsafe = (verdict == "unsafe").reshape(n, n, 2 * n)
    und = (verdict == "undecided").reshape(n, n, 2 * n)
    info.update({"points": int(len(pts)), "unsafe": int(unsafe.sum()), "undecided": int(und.sum())})
    # one voxel per grid configuration, drawn where the configuration is unsafe or undecided
    edges = ((i + np.arange(n + 1) / n) * d, (j + np.arange(n + 1) / n) * d, np.linspace(-180.0, 180.0, 2 * n + 1))
    faces, colours = _voxel_faces(edges, [(unsafe, PALETTE["unsafe"], 0.5), (und, PALETTE["undecided"], 0.8)])
    if faces:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax.add_collection3d(Poly3DCollection(faces, facecolors=colours, edgecolors=(0.35, 0.1, 0.1, 0.18),
                                             linewidths=0.2))
    # the cell's square at the bottom and the top of the heading axis
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float)
    for z in (-180.0, 180.0):
        ax.plot((i + sq[:, 0]) * d, (j + sq[:, 1]) * d, [z] * 5, color="#555555", lw=0.8)
    for cx, cy in sq[:4]:
        ax.plot([(i + cx) * d] * 2, [(j + cy) * d] * 2, [-180, 180], color="#999999", lw=0.5)
    w = result.witness(i, j)
    if w is not None and w.trajectory is not None and w.trajectory.pieces:
        xyz = _first_piece_xyz(w.trajectory.pieces[0])
        breaks = np.nonzero(np.abs(np.diff(xyz[:, 2])) > 180)[0]
        for part in np.split(xyz, breaks + 1):
            ax.plot(part[:, 0], part[:, 1], part[:, 2], color="black", lw=1.4)
        ax.scatter([w.x], [w.y], [_wrap_deg(w.theta)], marker="*", s=90, c="black", depthshade=False,
                   label="witness and its path in the cell", zorder=10)
    cmd = sc.heading(i, j)
    ax.set_xlim(i * d, (i + 1) * d)
    ax.set_ylim(j * d, (j + 1) * d)
    ax.set_zlim(-180, 180)
    ax.set_zticks([-180, -90, 0, 90, 180])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("θ (degrees)")
    ax.view_init(elev=20, azim=-58)
    ax.set_title(f"Backward reachable tube in cell ({i}, {j}), command {_heading_text(cmd)}°:\n"
                 f"{info['unsafe']} of {info['points']} grid configurations unsafe, {info['undecided']} undecided")
    handles = [_patch(PALETTE["unsafe"], "unsafe (proved)"), _patch(PALETTE["undecided"], "undecided")]
    if w is not None:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="black", marker="*", ms=9, lw=1.4, label="witness and its path in the cell"))
    ax.legend(handles=handles, loc="upper left", frameon=False)
    return fig, info
