"""Map figures in the frame's coordinates, with the no-fly zones drawn on them.

:func:`decorate_map` is called on every map axes of :mod:`vfexact.figures`
(drawn in map metres): when the scenario has a ``frame`` the tick labels
become the frame's coordinates (``x0 + x``, ``y0 + y``) and the axis labels
say so, and when zones are given with :func:`map_layers` their outlines are
drawn, moved from the frame's CRS into map metres::

    with map_layers(zones):      # shapely (Multi)Polygons in the frame's CRS
        write_report(result, out_dir)

``vfexact verify --zones FILE`` does this for the zones of a GeoJSON file.
"""

from __future__ import annotations

import contextvars
from contextlib import contextmanager
from typing import Any, Iterable, Iterator, Sequence

__all__ = ["map_layers", "decorate_map", "zones_in_frame"]

_ZONES: contextvars.ContextVar[tuple[Any, ...] | None] = contextvars.ContextVar("vfexact_map_zones", default=None)

#: Outline of the no-fly zones on the maps: near-black dashes on a white halo, above the cells.
ZONE_STYLE = {"edgecolor": "#111111", "facecolor": "none", "linewidth": 1.4, "linestyle": "--", "zorder": 7}


@contextmanager
def map_layers(zones: Iterable[Any] | None) -> Iterator[None]:
    """Within the block, map figures draw ``zones`` (shapely polygons in the frame's CRS)."""
    token = _ZONES.set(tuple(zones) if zones is not None else None)
    try:
        yield
    finally:
        _ZONES.reset(token)


def zones_in_frame(zones: Sequence[Any], zones_crs: str | None, frame_crs: str) -> list[Any]:
    """``zones`` (shapely geometries in ``zones_crs``, ``"OGC:CRS84"`` for lon/lat) moved to ``frame_crs``.

    ``zones_crs=None`` means they are in the frame's CRS already.
    """
    if zones_crs is None or zones_crs == frame_crs:
        return list(zones)
    from pyproj import CRS, Transformer
    from shapely.ops import transform

    if CRS.from_user_input(zones_crs) == CRS.from_user_input(frame_crs):
        return list(zones)
    tr = Transformer.from_crs(zones_crs, frame_crs, always_xy=True)
    return [transform(tr.transform, g) for g in zones]


def decorate_map(ax: Any, scenario: Any, x_axis: Any = None, y_axis: Any = None) -> None:
    """Frame coordinates on the axes of a map in map metres, and the zones of :func:`map_layers`.

    ``x_axis`` / ``y_axis``: the axes whose x (y) axis carries the metres (default ``ax``; a map whose
    main axes are labelled with cell indices keeps its metres on secondary axes)."""
    frame = getattr(scenario, "frame", None)
    xa, ya = x_axis if x_axis is not None else ax, y_axis if y_axis is not None else ax
    if frame is None:
        return
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    x0, y0 = float(frame.origin[0]), float(frame.origin[1])
    if max(scenario.nx, scenario.ny) > 16:  # smaller maps keep their ticks on the cell borders
        d = float(scenario.d)
        for axis, lo, n in ((xa.xaxis, x0, scenario.nx), (ya.yaxis, y0, scenario.ny)):
            ticks = MaxNLocator(nbins=8, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, lo + n * d)
            axis.set_ticks([t - lo for t in ticks if lo <= t <= lo + n * d])
    xa.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{x0 + v:,.10g}"))
    ya.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{y0 + v:,.10g}"))
    xa.set_xlabel("easting (m) in the scenario's frame")
    ya.set_ylabel("northing (m) in the scenario's frame")
    zones = _ZONES.get()
    if not zones:
        return
    from matplotlib.patheffects import withStroke

    halo = withStroke(linewidth=3.2, foreground="white")  # the dashes stay visible on dark obstacle cells
    xa.set_xlabel("easting (m) in the scenario's frame; dashed outlines: no-fly zones")
    for g in zones:
        for poly in getattr(g, "geoms", [g]):
            rings = [poly.exterior, *poly.interiors]
            verts, codes = [], []
            for ring in rings:
                pts = [(x - x0, y - y0) for x, y in ring.coords]
                verts += pts
                codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(pts) - 2) + [MplPath.CLOSEPOLY]
            ax.add_patch(PathPatch(MplPath(verts, codes), path_effects=[halo], **ZONE_STYLE))
