"""Scenarios from real inputs: no-fly zones, a goal, and a wavefront planner.

:func:`plan` turns no-fly zones (shapely polygons in a local metric frame) and
a goal point into a :class:`~vfexact.scenario.Scenario`: it lays a grid of
square cells over the area, makes every cell that meets a zone an obstacle,
marks the cell of the goal, and fills every other cell with a commanded
heading from a wavefront planner.  :func:`build_plan` does the same and also
returns what the scenario file cannot hold (the grid's origin in the zones'
frame, the cost-to-go, which cells cannot reach the goal).
:func:`load_zones` reads the zones from a GeoJSON file; the ``vfexact plan``
command is :mod:`vfexact.cli.plan`.  ``docs/plan.md`` is the user guide.

Frame and grid
--------------
Zones and the goal are in one local metric frame: ``x`` east, ``y`` north, in
metres.  The scenario's cell ``(i, j)`` is the closed square
``[i*d, (i+1)*d] x [j*d, (j+1)*d]`` (docs/model.md); in the zones' frame it is
``[x0 + i*d, x0 + (i+1)*d] x [y0 + j*d, y0 + (j+1)*d]``, ``(x0, y0)`` the
grid origin.  The origin is recorded in the scenario's ``name`` and in
:attr:`PlanResult.origin`; when the zones' coordinate reference system is
known (lon/lat input projected to UTM, a ``crs`` member of the zones file, or
the ``crs`` argument) the scenario's ``frame`` holds it with the origin
(``docs/gis.md``).

Policy
------
The cost-to-go is an 8-connected Dijkstra wavefront from the goal over the
non-obstacle cells: a step costs its length, 1 or sqrt 2 cells, and a
diagonal step is allowed only when both cells it passes between are free too,
so paths never cut past an obstacle corner.  The default tuning multiplies
each step's length by a standoff factor that grows toward obstacles (and
toward the map edge when it is a geofence), so that the field near an
obstacle points away from it rather than along it, and takes each cell's
heading from a discrete gradient estimate of that cost.  The poor tuning is
the plain wavefront with every cell pointing straight at its lowest-cost
neighbour.  Optional smoothing averages unit heading vectors over
neighbouring cells.  Headings are rounded to an exact decimal resolution
(default 0.1 degree).
"""

from __future__ import annotations

import decimal
import heapq
import json
import math
import os
from dataclasses import dataclass, field
from decimal import Decimal
from fractions import Fraction
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from .errors import InputError, ScenarioError
from .gis.frame import Frame, check_crs, from_lonlat, to_lonlat, utm_crs_for
from .scenario import Outside, Scenario, Tie, fraction_to_decimal_text

__all__ = [
    "CONTACTS",
    "DEFAULT_MARGIN_CELLS",
    "DEFAULT_MAX_CELLS",
    "DEFAULT_RESOLUTION",
    "DEFAULT_SMOOTHING",
    "DEFAULT_STANDOFF_WEIGHT",
    "Projection",
    "PlanResult",
    "Zones",
    "build_plan",
    "load_zones",
    "plan",
    "rasterize",
]

#: Default padding around the zones and the goal, in cells (``margin = 2 * cell_size``).
DEFAULT_MARGIN_CELLS = 2
#: Default smoothing iterations of the default tuning.
DEFAULT_SMOOTHING = 0
#: Default weight of the standoff term of the step cost (see :func:`plan`).
DEFAULT_STANDOFF_WEIGHT = 20
#: Default heading resolution in degrees (headings are multiples of it).
DEFAULT_RESOLUTION = "0.1"
#: Largest grid :func:`build_plan` makes unless told otherwise (``nx * ny``).
DEFAULT_MAX_CELLS = 250_000
#: Largest extent, in degrees of longitude or latitude, accepted in lon/lat mode.
MAX_LONLAT_SPAN_DEG = 1.0

_SQRT2 = math.sqrt(2.0)
_INV_SQRT2 = 1.0 / _SQRT2

# the 8 moves (di, dj, diagonal, exact direction in degrees), counter-clockwise from east;
# this order also breaks ties between equally good neighbours
_STEPS = (
    (1, 0, False, 0),
    (1, 1, True, 45),
    (0, 1, False, 90),
    (-1, 1, True, 135),
    (-1, 0, False, 180),
    (-1, -1, True, 225),
    (0, -1, False, 270),
    (1, -1, True, 315),
)
_UNIT = tuple(
    (float(di) * (_INV_SQRT2 if diag else 1.0), float(dj) * (_INV_SQRT2 if diag else 1.0))
    for di, dj, diag, _ in _STEPS
)
_LENGTH = tuple(_SQRT2 if diag else 1.0 for _, _, diag, _ in _STEPS)

# a cell's role in the planner
_BLOCKED, _GOAL, _REACHABLE, _UNREACHABLE = 0, 1, 2, 3

CONTACTS = ("boundary", "interior")


# ---------------------------------------------------------------------------
# exact numbers
# ---------------------------------------------------------------------------


def _exact(value: Any, what: str) -> Fraction:
    """The exact value of a finite number given as int, Fraction, Decimal, decimal text or float.

    A float is read as the shortest decimal that prints it (``0.1`` is 1/10),
    as :func:`vfexact.scenario.heading_degrees` reads headings.
    """
    if isinstance(value, bool):
        raise InputError(f"{what} must be a number, got {value!r}")
    if isinstance(value, (int, np.integer)):
        return Fraction(int(value))
    if isinstance(value, Fraction):
        return value
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise InputError(f"{what} must be a finite number, got {value!r}")
        return Fraction(Decimal(repr(float(value))))
    if isinstance(value, str):
        try:
            value = Decimal(value.strip())
        except decimal.InvalidOperation:
            raise InputError(f"{what} must be a number, got {value!r}") from None
    if isinstance(value, Decimal):
        if not value.is_finite():
            raise InputError(f"{what} must be a finite number, got {value}")
        exponent = value.as_tuple().exponent
        if isinstance(exponent, int) and abs(exponent) > 1000:
            raise InputError(f"{what} has an exponent too large to use: {value}")
        return Fraction(value)
    raise InputError(f"{what} must be a number, got {value!r}")


def _positive(value: Any, what: str) -> Fraction:
    q = _exact(value, what)
    if q <= 0:
        raise InputError(f"{what} must be > 0, got {_text(q)}")
    return q


def _text(q: Fraction) -> str:
    """Exact decimal text of ``q`` where it has one, else ``p/q``."""
    try:
        return fraction_to_decimal_text(q)
    except ValueError:
        return f"{q.numerator}/{q.denominator}"


def _decimal_only(q: Fraction, what: str) -> Decimal:
    """``q`` as an exact Decimal; refused when it has no finite decimal expansion."""
    try:
        return Decimal(fraction_to_decimal_text(q))
    except ValueError:
        raise InputError(f"{what} must be an exact decimal (such as 10 or 2.5), got {q}") from None


def _float_text(v: float) -> str:
    """Short text of a float coordinate for messages."""
    text = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


# ---------------------------------------------------------------------------
# zones
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Projection:
    """Longitude/latitude (WGS 84) to metres in the UTM zone of a reference point, by pyproj.

    ``crs`` is the zone's EPSG code (``"EPSG:32615"``: WGS 84 / UTM zone 15N),
    chosen by :func:`vfexact.gis.frame.utm_crs_for` from ``(lon0, lat0)``.
    Coordinates are the zone's eastings and northings, so the planned
    scenario's ``frame`` is ``{"crs": crs, "origin": grid origin}``.  Within a
    zone (6 degrees of longitude) the scale differs from 1 by less than 0.1 %.
    """

    lon0: float
    lat0: float
    crs: str

    @classmethod
    def about(cls, lon0: float, lat0: float) -> "Projection":
        """The projection to the UTM zone of ``(lon0, lat0)``."""
        return cls(lon0, lat0, utm_crs_for(lon0, lat0))

    def to_local(self, lon: float, lat: float) -> tuple[float, float]:
        """``(x, y)`` in metres (easting, northing) of the point ``(lon, lat)`` in degrees."""
        x, y = from_lonlat(self.crs, lon, lat)
        return float(x), float(y)

    def to_lonlat(self, x: float, y: float) -> tuple[float, float]:
        """``(lon, lat)`` in degrees of the point ``(x, y)`` in metres."""
        lon, lat = to_lonlat(self.crs, x, y)
        return float(lon), float(lat)

    def many_to_local(self, lons: Sequence[float], lats: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`to_local` of many points at once."""
        x, y = from_lonlat(self.crs, np.asarray(lons, dtype=float), np.asarray(lats, dtype=float))
        return np.asarray(x, dtype=float), np.asarray(y, dtype=float)


@dataclass(frozen=True)
class Zones(Sequence[BaseGeometry]):
    """No-fly zones read from a file: a sequence of shapely (Multi)Polygons in metres.

    Iterating, indexing and ``len`` act on :attr:`geometries`, so a
    :class:`Zones` can be passed wherever a list of polygons is expected.

    Attributes
    ----------
    geometries:
        The zones in the local metric frame, in file order.
    names:
        Each feature's ``properties.name`` (``None`` where it has none).
    source:
        The file they were read from.
    projection:
        The projection used when the file was read as longitude/latitude,
        else ``None`` (coordinates were metres already).
    crs:
        The coordinate reference system of :attr:`geometries`: the UTM zone
        of :attr:`projection`, the file's ``crs`` member, or ``None`` (a
        local frame that is nowhere in particular).
    """

    geometries: tuple[BaseGeometry, ...]
    names: tuple[str | None, ...]
    source: str = "<zones>"
    projection: Projection | None = None
    crs: str | None = None

    def __len__(self) -> int:
        return len(self.geometries)

    def __getitem__(self, k):  # type: ignore[override]
        return self.geometries[k]

    def __iter__(self) -> Iterator[BaseGeometry]:
        return iter(self.geometries)


def _fail(source: str, where: str | None, message: str) -> InputError:
    return InputError(f"{source}: {where}: {message}" if where else f"{source}: {message}")


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return json.dumps(value) if len(value) <= 40 else "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__  # pragma: no cover


def _position(value: Any, fail) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) not in (2, 3):
        raise fail(f"found {_kind(value)} as a position, expected [x, y] (or [x, y, z])")
    out = []
    for v in value[:2]:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise fail(f"found {_kind(v)} as a coordinate, expected a number")
        f = float(v)
        if not math.isfinite(f):
            raise fail(f"found the coordinate {v}, expected a finite number")
        out.append(f)
    return out[0], out[1]


def _ring(value: Any, fail) -> list[tuple[float, float]]:
    if not isinstance(value, list):
        raise fail(f"found {_kind(value)} as a linear ring, expected an array of positions")
    pts = [_position(p, fail) for p in value]
    if len(pts) < 4:
        raise fail(f"a linear ring has {len(pts)} positions, expected at least 4 (the first repeated last)")
    if pts[0] != pts[-1]:
        raise fail("a linear ring is not closed (its last position must repeat its first)")
    return pts


def _polygon_rings(value: Any, fail) -> list[list[tuple[float, float]]]:
    if not isinstance(value, list) or not value:
        raise fail(f"found {_kind(value)} as polygon coordinates, expected a non-empty array of linear rings")
    return [_ring(r, fail) for r in value]


def _check_geometry(geom: BaseGeometry, fail) -> None:
    if not shapely.is_valid(geom):
        raise fail(f"invalid polygon: {shapely.is_valid_reason(geom)}")
    if geom.is_empty or not geom.area > 0:
        raise fail("the polygon has zero area")


def load_zones(
    path: str | os.PathLike[str],
    *,
    lonlat: bool = False,
    reference: tuple[float, float] | None = None,
) -> Zones:
    """Read no-fly zones from a GeoJSON FeatureCollection of Polygon / MultiPolygon features.

    By default coordinates are read as metres in a local frame (``x`` east,
    ``y`` north), the frame :func:`plan` works in.  This departs from RFC
    7946, which makes GeoJSON coordinates WGS 84 longitude/latitude; pass
    ``lonlat=True`` for such files.  They are then projected by pyproj to
    the UTM zone of ``reference`` = ``(lon0, lat0)`` (a :class:`Projection`),
    by default the centre of the bounding box of all coordinates, which
    :attr:`Zones.projection` records (use its ``to_local`` for the goal).

    A metre file may name its CRS in a top-level ``crs`` member as GeoJSON
    of 2008 did, ``{"type": "name", "properties": {"name": "EPSG:32615"}}``
    (any projected CRS in metres that pyproj knows); :attr:`Zones.crs` keeps
    it and :func:`plan` writes it into the scenario's ``frame``.

    Every feature must be ``{"type": "Feature", "geometry": {...}}`` with a
    Polygon or MultiPolygon geometry whose rings are closed, have at least
    four positions and form a valid polygon of positive area; a third
    coordinate (altitude) is ignored, ``properties.name`` (a string) is kept
    for messages.  Anything else raises :class:`~vfexact.errors.InputError`
    naming the file, the feature (``features[k]``) and the problem.
    """
    source = os.fspath(path)
    try:
        with open(source, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise _fail(source, None, f"cannot read the file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _fail(source, None, f"not UTF-8 text (byte {exc.start})") from None
    if text.startswith("\ufeff"):
        text = text[1:]

    def constant(token: str):
        raise _fail(source, None, f"not valid JSON: {token} is not a JSON number")

    try:
        doc = json.loads(text, parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise _fail(source, None, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise _fail(source, None, "not valid JSON: nested too deeply") from None
    if not isinstance(doc, dict):
        raise _fail(source, None, f"found {_kind(doc)} at the top level, expected a GeoJSON FeatureCollection object")
    if doc.get("type") != "FeatureCollection":
        raise _fail(source, "type", f"found {_kind(doc.get('type'))}, expected \"FeatureCollection\"")
    features = doc.get("features")
    if not isinstance(features, list):
        raise _fail(source, "features", f"found {_kind(features)}, expected an array of features")
    file_crs = _crs_member(doc, source, lonlat)

    raw_zones: list[tuple[str, list[list[list[tuple[float, float]]]], str | None]] = []
    for k, feat in enumerate(features):
        where = f"features[{k}]"
        if isinstance(feat, dict) and isinstance(feat.get("properties"), dict):
            name = feat["properties"].get("name")
            if isinstance(name, str) and name:
                where = f"features[{k}] ({json.dumps(name, ensure_ascii=False)})"
        else:
            name = None

        def fail(message: str, _where: str = where) -> InputError:
            return _fail(source, _where, message)

        if not isinstance(feat, dict):
            raise fail(f"found {_kind(feat)}, expected a Feature object")
        if feat.get("type") != "Feature":
            raise fail(f"type is {_kind(feat.get('type'))}, expected \"Feature\"")
        geom = feat.get("geometry")
        if not isinstance(geom, dict):
            raise fail(f"geometry is {_kind(geom)}, expected a Polygon or MultiPolygon object")
        gtype = geom.get("type")
        coords = geom.get("coordinates")
        if gtype == "Polygon":
            polys = [_polygon_rings(coords, fail)]
        elif gtype == "MultiPolygon":
            if not isinstance(coords, list) or not coords:
                raise fail(f"found {_kind(coords)} as MultiPolygon coordinates, expected a non-empty array of polygons")
            polys = [_polygon_rings(c, fail) for c in coords]
        else:
            raise fail(f"geometry type is {_kind(gtype)}, expected \"Polygon\" or \"MultiPolygon\"")
        raw_zones.append((gtype, polys, name if isinstance(name, str) else None))

    projection = None
    if lonlat:
        pts = [p for _, polys, _ in raw_zones for rings in polys for ring in rings for p in ring]
        for p in pts:
            if not (-180.0 <= p[0] <= 180.0 and -90.0 <= p[1] <= 90.0):
                raise _fail(source, None, f"the position [{p[0]}, {p[1]}] is not a longitude/latitude in degrees")
        if reference is None:
            if not pts:
                raise _fail(source, None, "no features, so there is no reference point for the lon/lat projection")
            lons, lats = [p[0] for p in pts], [p[1] for p in pts]
            reference = ((min(lons) + max(lons)) / 2.0, (min(lats) + max(lats)) / 2.0)
        lon0, lat0 = float(reference[0]), float(reference[1])
        if not (math.isfinite(lon0) and math.isfinite(lat0) and -180 <= lon0 <= 180 and -80 <= lat0 <= 84):
            raise InputError(f"the reference ({lon0}, {lat0}) must be a longitude and a latitude between 80 S and "
                             "84 N (the range of the UTM zones)")
        for p in pts:
            if abs(p[0] - lon0) > MAX_LONLAT_SPAN_DEG or abs(p[1] - lat0) > MAX_LONLAT_SPAN_DEG:
                raise _fail(
                    source, None,
                    f"the position [{p[0]}, {p[1]}] is more than {MAX_LONLAT_SPAN_DEG:g} degree from the reference "
                    f"({lon0}, {lat0}); a plan is for an area of a few kilometres",
                )
        projection = Projection.about(lon0, lat0)
        file_crs = projection.crs

    geoms: list[BaseGeometry] = []
    names: list[str | None] = []
    for k, (gtype, polys, name) in enumerate(raw_zones):
        where = f"features[{k}]" + (f" ({json.dumps(name, ensure_ascii=False)})" if name else "")

        def fail(message: str, _where: str = where) -> InputError:
            return _fail(source, _where, message)

        if projection is not None:
            polys = [[_projected(projection, ring) for ring in rings] for rings in polys]
        parts = [Polygon(rings[0], rings[1:]) for rings in polys]
        for part in parts:
            _check_geometry(part, fail)
        g = parts[0] if gtype == "Polygon" else MultiPolygon(parts)
        _check_geometry(g, fail)
        geoms.append(g)
        names.append(name)
    return Zones(tuple(geoms), tuple(names), source, projection, file_crs)


def _projected(projection: Projection, ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
    x, y = projection.many_to_local([p[0] for p in ring], [p[1] for p in ring])
    return list(zip(x.tolist(), y.tolist()))


def _crs_member(doc: dict, source: str, lonlat: bool) -> str | None:
    """The file's ``crs`` member (GeoJSON 2008: ``{"type": "name", "properties": {"name": CRS}}``), checked."""
    if "crs" not in doc:
        return None
    member = doc["crs"]
    name = member.get("properties", {}).get("name") if isinstance(member, dict) else None
    if not (isinstance(member, dict) and member.get("type") == "name" and isinstance(name, str)):
        raise _fail(source, "crs", f'found {_kind(member)}, expected {{"type": "name", "properties": {{"name": CRS}}}}')
    if lonlat:
        from pyproj import CRS
        from pyproj.exceptions import CRSError

        try:
            geographic = CRS.from_user_input(name).is_geographic
        except CRSError:
            geographic = False
        if not geographic:
            raise _fail(source, "crs", f"the file names the CRS {json.dumps(name)}, which is not longitude/latitude; "
                                       "read it without the lon/lat option")
        return None
    why = check_crs(name)
    if why is not None:
        hint = "; if the coordinates are longitude/latitude, use the lon/lat option" if "geographic" in why else ""
        raise _fail(source, "crs", f"{json.dumps(name)}: {why}{hint}")
    return name


def _check_zones(zones: Iterable[Any]) -> tuple[list[BaseGeometry], list[str]]:
    """The zones as a list of valid (Multi)Polygons, with a label for each used in messages."""
    if isinstance(zones, BaseGeometry):
        zones = [zones]
    try:
        items = list(zones)
    except TypeError:
        raise InputError(f"zones must be an iterable of shapely Polygons or MultiPolygons, got {zones!r}") from None
    names = list(zones.names) if isinstance(zones, Zones) else [None] * len(items)
    source = zones.source if isinstance(zones, Zones) else None
    out, labels = [], []
    for k, (g, name) in enumerate(zip(items, names)):
        label = f"zone {k}" + (f" ({json.dumps(name, ensure_ascii=False)})" if name else "")
        if source:
            label = f"{label} of {source}"
        if not isinstance(g, (Polygon, MultiPolygon)):
            raise InputError(f"{label} is a {type(g).__name__}, expected a shapely Polygon or MultiPolygon")
        if g.is_empty:
            raise InputError(f"{label} is empty")
        if not np.all(np.isfinite(shapely.get_coordinates(g))):
            raise InputError(f"{label} has a coordinate that is not finite")
        if not shapely.is_valid(g):
            raise InputError(f"{label} is not a valid polygon: {shapely.is_valid_reason(g)}")
        out.append(g)
        labels.append(label)
    return out, labels


# ---------------------------------------------------------------------------
# rasterisation
# ---------------------------------------------------------------------------


def _raster(
    geoms: Sequence[BaseGeometry], x0: Fraction, y0: Fraction, d: Fraction, nx: int, ny: int, contact: str
) -> np.ndarray:
    """``owner[j, i]``: index of the first zone that blocks cell ``(i, j)``, or -1."""
    owner = np.full((ny, nx), -1, dtype=np.int64)
    xs = np.array([float(x0 + i * d) for i in range(nx + 1)])
    ys = np.array([float(y0 + j * d) for j in range(ny + 1)])
    df, x0f, y0f = float(d), float(x0), float(y0)
    for k, g in enumerate(geoms):
        minx, miny, maxx, maxy = g.bounds
        # candidate range, one cell wider on each side than float division suggests
        i_lo = max(0, math.floor((minx - x0f) / df) - 1)
        i_hi = min(nx - 1, math.floor((maxx - x0f) / df) + 1)
        j_lo = max(0, math.floor((miny - y0f) / df) - 1)
        j_hi = min(ny - 1, math.floor((maxy - y0f) / df) + 1)
        if i_lo > i_hi or j_lo > j_hi:
            continue
        jj, ii = np.meshgrid(np.arange(j_lo, j_hi + 1), np.arange(i_lo, i_hi + 1), indexing="ij")
        ii, jj = ii.ravel(), jj.ravel()
        boxes = shapely.box(xs[ii], ys[jj], xs[ii + 1], ys[jj + 1])
        hit = shapely.intersects(g, boxes)
        if contact == "interior":
            hit &= ~shapely.touches(g, boxes)
        sel = hit & (owner[jj, ii] < 0)
        owner[jj[sel], ii[sel]] = k
    return owner


def rasterize(
    zones: Iterable[BaseGeometry] | BaseGeometry,
    *,
    cell_size: Any,
    nx: int,
    ny: int,
    origin: tuple[Any, Any] = (0, 0),
    contact: str = "boundary",
) -> np.ndarray:
    """The obstacle mask of ``zones`` on a grid: ``mask[j, i]`` is True when cell ``(i, j)`` is blocked.

    Cell ``(i, j)`` is the closed square ``[x0 + i*d, x0 + (i+1)*d] x
    [y0 + j*d, y0 + (j+1)*d]`` with ``(x0, y0) = origin`` and ``d = cell_size``.
    With ``contact="boundary"`` (default) a cell is blocked iff its closed
    square meets a zone, boundary contact included: a zone touching the cell
    only at a corner blocks it.  With ``contact="interior"`` a cell is
    blocked iff its interior meets a zone's interior (an overlap of positive
    area); that still covers every point of every zone with closed obstacle
    cells, so it is sound for the model, where touching an obstacle cell is
    already unsafe.

    The predicates are GEOS's, exact on the float64 coordinates: cell corners
    are the correctly rounded values of ``x0 + i*d`` (exact for integer or
    binary-exact origins and cell sizes), zone coordinates are taken as given.
    """
    geoms, _ = _check_zones(zones)
    d = _positive(cell_size, "cell_size")
    _check_count(nx, "nx")
    _check_count(ny, "ny")
    if contact not in CONTACTS:
        raise InputError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
    x0, y0 = _exact(origin[0], "origin x"), _exact(origin[1], "origin y")
    return _raster(geoms, x0, y0, d, nx, ny, contact) >= 0


def _check_count(n: Any, what: str) -> None:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"{what} must be a positive integer, got {n!r}")


# ---------------------------------------------------------------------------
# wavefront and headings
# ---------------------------------------------------------------------------


def _shift(a: np.ndarray, di: int, dj: int, fill: Any) -> np.ndarray:
    """``out[j, i] = a[j + dj, i + di]``, ``fill`` where that is off the map."""
    ny, nx = a.shape
    p = np.full((ny + 2, nx + 2), fill, dtype=a.dtype)
    p[1:-1, 1:-1] = a
    return p[1 + dj : 1 + dj + ny, 1 + di : 1 + di + nx]


def _moves(open_: np.ndarray) -> list[np.ndarray]:
    """``moves[k][j, i]``: the planner may step from ``(i, j)`` along ``_STEPS[k]``.

    Both cells must be open (not obstacles) and inside the map; a diagonal
    step also needs both cells it passes between to be open (no corner cutting).
    """
    out = []
    for di, dj, diag, _ in _STEPS:
        m = open_ & _shift(open_, di, dj, False)
        if diag:
            m &= _shift(open_, di, 0, False) & _shift(open_, 0, dj, False)
        out.append(m)
    return out


def _dijkstra(
    moves: list[np.ndarray],
    sources: list[tuple[int, int]],
    shape: tuple[int, int],
    factor: np.ndarray | None = None,
) -> np.ndarray:
    """Cost-to-go (cells) from ``sources`` along ``moves``; inf where unreachable.

    A step costs its length, 1 or sqrt 2, times the mean of ``factor`` over
    its two cells (``factor`` >= 1; ``None`` means 1 everywhere).  Without
    ``factor`` costs are kept as exact pairs ``a + b*sqrt(2)`` (``a``
    orthogonal and ``b`` diagonal steps) and compared through ``a + b*sqrt(2)``
    evaluated from the pair, so equal path lengths give bit-identical costs
    whatever the order of their steps.
    """
    ny, nx = shape
    key = [[math.inf] * nx for _ in range(ny)]
    allowed = [m.tolist() for m in moves]
    fac = factor.tolist() if factor is not None else None
    heap: list[tuple[float, int, int, int, int]] = []
    for i, j in sources:
        key[j][i] = 0.0
        heap.append((0.0, 0, 0, i, j))
    heapq.heapify(heap)
    while heap:
        c, a, b, i, j = heapq.heappop(heap)
        if c > key[j][i]:
            continue
        for k, (di, dj, diag, _) in enumerate(_STEPS):
            # moves are symmetric: (i, j) -> (ni, nj) is allowed iff the reverse is
            if not allowed[k][j][i]:
                continue
            ni, nj = i + di, j + dj
            if fac is None:
                na, nb = (a, b + 1) if diag else (a + 1, b)
                nc = na + nb * _SQRT2
            else:
                na = nb = 0
                nc = c + _LENGTH[k] * 0.5 * (fac[j][i] + fac[nj][ni])
            if nc < key[nj][ni]:
                key[nj][ni] = nc
                heapq.heappush(heap, (nc, na, nb, ni, nj))
    return np.array(key, dtype=float)


def _neighbour_values(values: np.ndarray, moves: list[np.ndarray]) -> np.ndarray:
    """``out[k, j, i]``: ``values`` at the neighbour along step ``k``, inf where the step is not allowed."""
    return np.stack(
        [np.where(m, _shift(values, di, dj, math.inf), math.inf) for m, (di, dj, _, _) in zip(moves, _STEPS)]
    )


def _lowest_neighbour(cost: np.ndarray, moves: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors toward each cell's lowest-cost allowed neighbour (first in step order on ties)."""
    nb = _neighbour_values(cost, moves)
    k = np.argmin(nb, axis=0)
    ux = np.array([u[0] for u in _UNIT])[k]
    uy = np.array([u[1] for u in _UNIT])[k]
    return ux, uy


def _descent(values: np.ndarray, moves: list[np.ndarray], sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete gradient estimate: ``Σ_n max(0, sign*(v_c - v_n)) / |step_n| * u_n`` over allowed neighbours.

    With ``sign = +1`` this points downhill of ``values``, with ``-1`` uphill.
    """
    vx = np.zeros(values.shape)
    vy = np.zeros(values.shape)
    finite = np.isfinite(values)
    for m, (di, dj, _, _), (ux, uy), length in zip(moves, _STEPS, _UNIT, _LENGTH):
        nv = _shift(values, di, dj, math.inf)
        ok = m & finite & np.isfinite(nv)
        drop = np.zeros(values.shape)
        drop[ok] = sign * (values[ok] - nv[ok])
        w = np.where(ok & (drop > 0), drop / length, 0.0)
        vx += w * ux
        vy += w * uy
    return vx, vy


def _smooth(
    vx: np.ndarray, vy: np.ndarray, role: np.ndarray, moves: list[np.ndarray], iterations: int
) -> tuple[np.ndarray, np.ndarray]:
    """Average unit vectors over each cell and its allowed neighbours of the same role, ``iterations`` times.

    Only free cells take part (goal and obstacle cells carry no heading), and
    reachable and unreachable cells are averaged separately.  A cell whose
    average vanishes keeps its vector.
    """
    free = (role == _REACHABLE) | (role == _UNREACHABLE)
    vx, vy = _normalised(vx, vy)
    for _ in range(iterations):
        sx, sy = vx.copy(), vy.copy()
        for m, (di, dj, _, _) in zip(moves, _STEPS):
            same = m & free & (_shift(role, di, dj, -1) == role)
            sx += np.where(same, _shift(vx, di, dj, 0.0), 0.0)
            sy += np.where(same, _shift(vy, di, dj, 0.0), 0.0)
        nx_, ny_ = _normalised(sx, sy)
        keep = np.hypot(sx, sy) <= 1e-9
        vx = np.where(free & ~keep, nx_, vx)
        vy = np.where(free & ~keep, ny_, vy)
    return vx, vy


def _normalised(vx: np.ndarray, vy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.hypot(vx, vy)
    ok = n > 1e-9
    return np.where(ok, vx / np.where(ok, n, 1.0), 0.0), np.where(ok, vy / np.where(ok, n, 1.0), 0.0)


def _clearance(blocked: np.ndarray, edge_blocks: bool) -> np.ndarray:
    """8-connected distance (cells, steps 1 and sqrt 2) from each cell to the nearest obstacle cell.

    With ``edge_blocks`` the ring of cells just outside the map counts as
    obstacle too.  Obstacles do not stop the distance (it is a clearance,
    not a path length); inf when there is nothing to keep clear of.
    """
    ny, nx = blocked.shape
    pad = np.zeros((ny + 2, nx + 2), dtype=bool)
    pad[1:-1, 1:-1] = blocked
    if edge_blocks:
        pad[0, :] = pad[-1, :] = pad[:, 0] = pad[:, -1] = True
    everywhere = np.ones(pad.shape, dtype=bool)
    sources = [(int(i), int(j)) for j, i in zip(*np.nonzero(pad))]
    dist = _dijkstra(_moves(everywhere), sources, pad.shape)
    return dist[1:-1, 1:-1]


def _to_heading(vx: float, vy: float, resolution: Fraction) -> Decimal:
    """The direction of ``(vx, vy)`` rounded to a multiple of ``resolution`` degrees, exact, in [0, 360)."""
    deg = math.degrees(math.atan2(vy, vx))
    steps = round(Fraction(deg) / resolution)
    return Decimal(fraction_to_decimal_text((steps * resolution) % 360))


# ---------------------------------------------------------------------------
# the plan
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PlanResult:
    """A planned scenario and what the file cannot hold.

    Attributes
    ----------
    scenario:
        The scenario (write it with ``scenario.to_json(path)``).
    origin:
        ``(x0, y0)``: the south-west corner of cell ``(0, 0)`` in the zones'
        frame, metres, exact.  Scenario point ``(x, y)`` is zone-frame point
        ``(x0 + x, y0 + y)``.
    cell_size:
        ``d``, metres, exact.
    goal_xy:
        The goal point in the zones' frame, exact.
    goal_cell:
        ``(i, j)`` of the goal cell.
    cost:
        ``cost[j, i]``: cost-to-go of cell ``(i, j)`` in cells (multiply by
        ``d`` for metres); 0 at the goal, ``inf`` at obstacle and
        unreachable cells.
    obstacle:
        ``obstacle[j, i]``: cell ``(i, j)`` meets a zone.
    unreachable:
        Free cells with no path to the goal, ``(i, j)`` in row order.
    zones_on_grid:
        How many zones block at least one cell.
    settings:
        The planner settings used (tuning, smoothing, resolution, margin, ...).
    projection:
        The lon/lat projection the zones came through, if any.
    frame:
        The scenario's frame (the zones' CRS and :attr:`origin`), or ``None``
        when the zones' CRS is not known; also ``scenario.frame``.
    warnings:
        Doubts about the input worth telling the user (coordinates given
        as metres that look like degrees).
    """

    scenario: Scenario
    origin: tuple[Fraction, Fraction]
    cell_size: Fraction
    goal_xy: tuple[Fraction, Fraction]
    goal_cell: tuple[int, int]
    cost: np.ndarray = field(repr=False)
    obstacle: np.ndarray = field(repr=False)
    unreachable: tuple[tuple[int, int], ...]
    zones_on_grid: int
    settings: dict[str, Any]
    projection: Projection | None = None
    warnings: tuple[str, ...] = ()

    @property
    def frame(self) -> Frame | None:
        return self.scenario.frame

    @property
    def nx(self) -> int:
        return self.scenario.nx

    @property
    def ny(self) -> int:
        return self.scenario.ny

    @property
    def obstacle_cells(self) -> int:
        return int(self.obstacle.sum())

    @property
    def free_cells(self) -> int:
        return self.nx * self.ny - self.obstacle_cells - 1

    def cell_of(self, x: Any, y: Any) -> tuple[int, int] | None:
        """The cell ``(i, j)`` containing zone-frame point ``(x, y)``, or None when it is off the grid.

        A point on a border between cells belongs to the cell east / north
        of it (except on the map's east and north edges).
        """
        return _cell_of(_exact(x, "x"), _exact(y, "y"), self.origin, self.cell_size, self.nx, self.ny)

    def cell_bounds(self, i: int, j: int) -> tuple[Fraction, Fraction, Fraction, Fraction]:
        """``(xmin, ymin, xmax, ymax)`` of cell ``(i, j)`` in the zones' frame, exact."""
        x0, y0 = self.origin
        d = self.cell_size
        return (x0 + i * d, y0 + j * d, x0 + (i + 1) * d, y0 + (j + 1) * d)

    def metadata(self) -> dict[str, Any]:
        """A JSON-ready summary: grid, origin, goal, cell counts and settings (exact numbers as text)."""
        meta: dict[str, Any] = {
            "nx": self.nx,
            "ny": self.ny,
            "cell_size_m": _text(self.cell_size),
            "origin_m": [_text(self.origin[0]), _text(self.origin[1])],
            "goal_m": [_text(self.goal_xy[0]), _text(self.goal_xy[1])],
            "goal_cell": list(self.goal_cell),
            "free_cells": self.free_cells,
            "obstacle_cells": self.obstacle_cells,
            "unreachable_cells": len(self.unreachable),
            "zones_on_grid": self.zones_on_grid,
            "settings": dict(self.settings),
        }
        if self.projection is not None:
            meta["projection"] = {
                "kind": "UTM (pyproj)",
                "crs": self.projection.crs,
                "lon0": self.projection.lon0,
                "lat0": self.projection.lat0,
            }
        if self.frame is not None:
            meta["frame"] = {"crs": self.frame.crs, "origin": [_text(v) for v in self.frame.origin]}
        return meta


def _choice(value: Any, kind: type, what: str) -> Any:
    """``value`` as a member of the string enum ``kind`` (a member or its value), else InputError."""
    for member in kind:
        if value is member or (isinstance(value, str) and value == member.value):
            return member
    raise InputError(f"{what} must be one of {', '.join(m.value for m in kind)}, got {value!r}")


def _cell_of(
    x: Fraction, y: Fraction, origin: tuple[Fraction, Fraction], d: Fraction, nx: int, ny: int
) -> tuple[int, int] | None:
    u, v = (x - origin[0]) / d, (y - origin[1]) / d
    if not (0 <= u <= nx and 0 <= v <= ny):
        return None
    return min(math.floor(u), nx - 1), min(math.floor(v), ny - 1)


def _axis(
    given_origin: Any, given_n: Any, lo: Fraction, hi: Fraction, margin: Fraction, d: Fraction, what: str
) -> tuple[Fraction, int]:
    """Origin and cell count along one axis: the given ones, or the padded extent in whole cells."""
    if given_origin is not None:
        o = _exact(given_origin, f"origin {what}")
    else:
        o = math.floor((lo - margin) / d) * d
    if given_n is not None:
        _check_count(given_n, "nx" if what == "x" else "ny")
        n = int(given_n)
    else:
        n = max(1, math.ceil((hi + margin - o) / d))
    return o, n


def build_plan(
    zones: Iterable[BaseGeometry] | BaseGeometry,
    goal_xy: tuple[Any, Any],
    *,
    cell_size: Any = 10,
    turn_radius: Any = 18,
    nx: int | None = None,
    ny: int | None = None,
    origin: tuple[Any, Any] | None = None,
    margin: Any = None,
    clearance: Any = 0,
    contact: str = "boundary",
    standoff: Any = None,
    standoff_weight: Any = DEFAULT_STANDOFF_WEIGHT,
    smoothing: int | None = None,
    poor_tuning: bool = False,
    resolution: Any = DEFAULT_RESOLUTION,
    tie: str | Tie = Tie.BOTH,
    outside: str | Outside = Outside.OBSTACLE,
    name: str | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
    crs: str | None = None,
) -> PlanResult:
    """Plan a scenario and return it with its metadata; see :func:`plan` for the parameters.

    When the input is refused and its coordinates look like degrees read as
    metres (see :func:`_degree_doubts`), the message says so too.
    """
    try:
        return _build_plan(zones, goal_xy, cell_size=cell_size, turn_radius=turn_radius, nx=nx, ny=ny, origin=origin, margin=margin, clearance=clearance, contact=contact, standoff=standoff, standoff_weight=standoff_weight, smoothing=smoothing, poor_tuning=poor_tuning, resolution=resolution, tie=tie, outside=outside, name=name, max_cells=max_cells, crs=crs)
    except InputError as exc:
        doubt = _input_doubt(zones, goal_xy, cell_size)
        if doubt is None:
            raise
        raise InputError(f"{exc}; {doubt}") from None


def _input_doubt(zones: Any, goal_xy: Any, cell_size: Any) -> str | None:
    """The degrees-read-as-metres warning of refused input, when it can be told at all."""
    try:
        geoms, _ = _check_zones(zones)
        gx, gy = (_exact(v, "goal") for v in goal_xy)
        doubts = _degree_doubts(geoms, (gx, gy), _positive(cell_size, "cell_size"), zones)
    except (InputError, TypeError, ValueError):
        return None
    return doubts[0] if doubts else None


def _build_plan(
    zones: Iterable[BaseGeometry] | BaseGeometry,
    goal_xy: tuple[Any, Any],
    *,
    cell_size: Any = 10,
    turn_radius: Any = 18,
    nx: int | None = None,
    ny: int | None = None,
    origin: tuple[Any, Any] | None = None,
    margin: Any = None,
    clearance: Any = 0,
    contact: str = "boundary",
    standoff: Any = None,
    standoff_weight: Any = DEFAULT_STANDOFF_WEIGHT,
    smoothing: int | None = None,
    poor_tuning: bool = False,
    resolution: Any = DEFAULT_RESOLUTION,
    tie: str | Tie = Tie.BOTH,
    outside: str | Outside = Outside.OBSTACLE,
    name: str | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
    crs: str | None = None,
) -> PlanResult:
    geoms, labels = _check_zones(zones)
    zones_crs = zones.crs if isinstance(zones, Zones) else None
    if crs is not None:
        why = check_crs(crs)
        if why is not None:
            raise InputError(f"crs {crs!r}: {why}")
        if zones_crs is not None and crs != zones_crs:
            raise InputError(f"crs {crs!r} differs from the zones' CRS {zones_crs!r}")
        zones_crs = crs
    d = _positive(cell_size, "cell_size")
    r = _positive(turn_radius, "turn_radius")
    d_dec = _decimal_only(d, "cell_size")
    r_dec = _decimal_only(r, "turn_radius")
    res = _positive(resolution, "resolution")
    _decimal_only(res, "resolution")
    if Fraction(45) / res != int(Fraction(45) / res):
        raise InputError(f"resolution must divide 45 degrees (e.g. 1, 0.5, 0.1), got {_text(res)}")
    tie_v = _choice(tie, Tie, "tie")
    out_v = _choice(outside, Outside, "outside")
    if contact not in CONTACTS:
        raise InputError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
    if smoothing is None:
        smoothing = 0 if poor_tuning else DEFAULT_SMOOTHING
    if isinstance(smoothing, bool) or not isinstance(smoothing, (int, np.integer)) or smoothing < 0:
        raise InputError(f"smoothing must be a non-negative integer, got {smoothing!r}")
    smoothing = int(smoothing)
    if isinstance(max_cells, bool) or not isinstance(max_cells, int) or max_cells < 1:
        raise InputError(f"max_cells must be a positive integer, got {max_cells!r}")
    grow = _exact(clearance, "clearance")
    if grow < 0:
        raise InputError(f"clearance must be >= 0 metres, got {_text(grow)}")
    if standoff is None:
        standoff_q = Fraction(0) if poor_tuning else 2 * r + d
    else:
        standoff_q = _exact(standoff, "standoff")
    if standoff_q < 0:
        raise InputError(f"standoff must be >= 0 metres, got {_text(standoff_q)}")
    weight = _exact(standoff_weight, "standoff_weight")
    if weight < 0:
        raise InputError(f"standoff_weight must be >= 0, got {_text(weight)}")
    margin_q = DEFAULT_MARGIN_CELLS * d if margin is None else _exact(margin, "margin")
    if margin_q < 0:
        raise InputError(f"margin must be >= 0 metres, got {_text(margin_q)}")
    try:
        gx, gy = goal_xy
    except (TypeError, ValueError):
        raise InputError(f"goal_xy must be a pair (x, y) of numbers, got {goal_xy!r}") from None
    gx, gy = _exact(gx, "goal x"), _exact(gy, "goal y")
    if origin is not None:
        try:
            ox, oy = origin
        except (TypeError, ValueError):
            raise InputError(f"origin must be a pair (x0, y0) of numbers, got {origin!r}") from None
    else:
        ox = oy = None
    if grow > 0:
        geoms = [g.buffer(float(grow)) for g in geoms]

    # extent: the bounding box of the zones and the goal, exact, padded by the margin
    lo_x, lo_y, hi_x, hi_y = gx, gy, gx, gy
    for g in geoms:
        bx0, by0, bx1, by1 = (Fraction(v) for v in g.bounds)
        lo_x, lo_y, hi_x, hi_y = min(lo_x, bx0), min(lo_y, by0), max(hi_x, bx1), max(hi_y, by1)
    x0, n_x = _axis(ox, nx, lo_x, hi_x, margin_q, d, "x")
    y0, n_y = _axis(oy, ny, lo_y, hi_y, margin_q, d, "y")
    _decimal_only(x0, "origin x")
    _decimal_only(y0, "origin y")
    if n_x * n_y > max_cells:
        raise InputError(
            f"the grid would be {n_x} x {n_y} = {n_x * n_y} cells, more than max_cells = {max_cells}; "
            "check that the coordinates are metres in a local frame (longitude/latitude needs the "
            "lon/lat option) or use a larger cell size"
        )

    owner = _raster(geoms, x0, y0, d, n_x, n_y, contact)
    blocked = owner >= 0
    goal = _cell_of(gx, gy, (x0, y0), d, n_x, n_y)
    gtext = f"({_text(gx)}, {_text(gy)}) m"
    if goal is None:
        raise InputError(
            f"the goal {gtext} is off the grid, which spans x in [{_text(x0)}, {_text(x0 + n_x * d)}] "
            f"and y in [{_text(y0)}, {_text(y0 + n_y * d)}] m"
        )
    gi, gj = goal
    if blocked[gj, gi]:
        inside = geoms[owner[gj, gi]].intersects(shapely.Point(float(gx), float(gy)))
        how = "lies inside" if inside else "is in a cell that meets"
        raise InputError(
            f"the goal {gtext} {how} {labels[owner[gj, gi]]}: its cell ({gi}, {gj}) "
            f"[{_text(x0 + gi * d)}, {_text(x0 + (gi + 1) * d)}] x [{_text(y0 + gj * d)}, {_text(y0 + (gj + 1) * d)}] "
            "is an obstacle; choose a goal in open space"
        )

    open_ = ~blocked
    moves = _moves(open_)
    clr = _clearance(blocked, out_v is Outside.OBSTACLE)  # cells; inf when nothing to keep clear of
    factor = None
    if standoff_q > 0 and weight > 0:
        near = np.clip(1.0 - clr * float(d) / float(standoff_q), 0.0, None)
        factor = 1.0 + float(weight) * near
    cost = _dijkstra(moves, [goal], blocked.shape, factor)
    role = np.full(blocked.shape, _UNREACHABLE, dtype=np.int64)
    role[blocked] = _BLOCKED
    role[np.isfinite(cost) & open_] = _REACHABLE
    role[gj, gi] = _GOAL
    reach = role == _REACHABLE
    unreach = role == _UNREACHABLE
    if not (reach | unreach).any():
        raise InputError(
            f"every cell of the {n_x} x {n_y} grid except the goal is an obstacle; nothing to plan"
        )

    # reachable cells: downhill of the cost-to-go
    lx, ly = _lowest_neighbour(cost, moves)
    if poor_tuning:
        vx, vy = lx, ly
    else:
        vx, vy = _descent(cost, moves, +1.0)
        weak = np.hypot(vx, vy) <= 1e-9
        vx, vy = np.where(weak, lx, vx), np.where(weak, ly, vy)
    # unreachable cells: up the clearance from obstacles (and the map edge when it is a geofence)
    if unreach.any():
        cx, cy = _descent(np.where(unreach, clr, math.inf), moves, -1.0)
        vx, vy = np.where(unreach, cx, vx), np.where(unreach, cy, vy)
    vx, vy = np.where(reach | unreach, vx, 0.0), np.where(reach | unreach, vy, 0.0)
    vx, vy = _smooth(vx, vy, role, moves, smoothing)

    rows: list[list[Any]] = []
    for j in reversed(range(n_y)):
        row: list[Any] = []
        for i in range(n_x):
            rj = role[j, i]
            if rj == _BLOCKED:
                row.append("#")
            elif rj == _GOAL:
                row.append("G")
            else:
                row.append(_to_heading(float(vx[j, i]), float(vy[j, i]), res))
        rows.append(row)

    label = name if name is not None else ("plan (poor tuning)" if poor_tuning else "plan")
    full_name = f"{label}; grid origin x={_text(x0)} y={_text(y0)} m"
    frame = Frame(zones_crs, (x0, y0)) if zones_crs is not None else None
    try:
        scenario = Scenario.from_rows(
            rows, cell_size=d_dec, turn_radius=r_dec, tie=tie_v, outside=out_v, name=full_name, frame=frame,
            source="<plan>"
        )
    except ScenarioError as exc:  # pragma: no cover - every rule is checked above
        raise InputError(f"the planned scenario is not valid: {exc}") from None

    unreachable = tuple((int(i), int(j)) for j, i in zip(*np.nonzero(unreach)))
    settings = {
        "tuning": "poor" if poor_tuning else "default",
        "smoothing": smoothing,
        "resolution_deg": _text(res),
        "margin_m": _text(margin_q),
        "clearance_m": _text(grow),
        "standoff_m": _text(standoff_q),
        "standoff_weight": _text(weight),
        "contact": contact,
        "tie": tie_v.value,
        "outside": out_v.value,
    }
    return PlanResult(
        scenario=scenario,
        origin=(x0, y0),
        cell_size=d,
        goal_xy=(gx, gy),
        goal_cell=(gi, gj),
        cost=np.where(reach | (role == _GOAL), cost, math.inf),
        obstacle=blocked,
        unreachable=unreachable,
        zones_on_grid=int(len(np.unique(owner[owner >= 0]))),
        settings=settings,
        projection=zones.projection if isinstance(zones, Zones) else None,
        warnings=_degree_doubts(geoms, (gx, gy), d, zones),
    )


def _degree_doubts(geoms: list[BaseGeometry], goal: tuple[Fraction, Fraction], d: Fraction, zones: Any) -> tuple[str, ...]:
    """A warning when coordinates given as metres look like longitude/latitude in degrees.

    They do when the zones were not read as lon/lat, have no CRS, every
    zone coordinate lies in [-180, 180] x [-90, 90], and all zones together
    fit within less than one cell: a set of metre footprints smaller than one
    cell is no map, while a few hundred metres are a few thousandths of a
    degree.  (The goal is not looked at: it may be given in other units by
    mistake too.)
    """
    if not geoms or (isinstance(zones, Zones) and (zones.projection is not None or zones.crs is not None)):
        return ()
    xy = np.concatenate([shapely.get_coordinates(g) for g in geoms])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    in_range = bool(np.all(np.abs(xy[:, 0]) <= 180) and np.all(np.abs(xy[:, 1]) <= 90))
    if not (in_range and float(max(hi - lo)) < float(d)):
        return ()
    return (
        f"the coordinates look like longitude/latitude in degrees, not metres: all zones lie within "
        f"[{lo[0]:.6g}, {hi[0]:.6g}] x [{lo[1]:.6g}, {hi[1]:.6g}], less than one {_text(d)} m cell; "
        "if they are degrees, use the lon/lat option (--lonlat)",
    )


def plan(
    zones: Iterable[BaseGeometry] | BaseGeometry,
    goal_xy: tuple[Any, Any],
    *,
    cell_size: Any = 10,
    turn_radius: Any = 18,
    nx: int | None = None,
    ny: int | None = None,
    origin: tuple[Any, Any] | None = None,
    margin: Any = None,
    clearance: Any = 0,
    contact: str = "boundary",
    standoff: Any = None,
    standoff_weight: Any = DEFAULT_STANDOFF_WEIGHT,
    smoothing: int | None = None,
    poor_tuning: bool = False,
    resolution: Any = DEFAULT_RESOLUTION,
    tie: str | Tie = Tie.BOTH,
    outside: str | Outside = Outside.OBSTACLE,
    name: str | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
    crs: str | None = None,
) -> Scenario:
    """A scenario from no-fly zones and a goal, with a wavefront planner's headings.

    Parameters
    ----------
    zones:
        Shapely Polygons / MultiPolygons (or one of them, or a :class:`Zones`
        from :func:`load_zones`) in a local metric frame: ``x`` east, ``y``
        north, metres.  Each must be valid.
    goal_xy:
        The goal point ``(x, y)`` in the same frame.  Its cell becomes the
        goal cell ``"G"``; a point on a border between cells belongs to the
        cell east / north of it.  It is an :class:`InputError` for the goal
        to be off the grid or in an obstacle cell.
    cell_size, turn_radius:
        ``d`` and ``r`` in metres, exact decimals (``int``, ``Decimal``,
        decimal text, or a float read as the decimal it prints as).
    nx, ny, origin:
        The grid: ``nx`` columns and ``ny`` rows whose cell ``(0, 0)`` has
        its south-west corner at ``origin = (x0, y0)``.  Each one not given is
        derived from the bounding box of the zones and the goal padded by
        ``margin`` on every side: ``x0 = floor((xmin - margin) / d) * d``
        (a whole multiple of ``d``, so cell borders are at multiples of ``d``
        in the zones' frame) and ``nx = ceil((xmax + margin - x0) / d)``;
        likewise ``y0`` and ``ny``.  Zones are clipped to the grid.
    margin:
        Padding in metres, default ``DEFAULT_MARGIN_CELLS * cell_size``.
    clearance:
        Metres by which every zone is grown (a round buffer) before it is
        rasterised; default 0.
    contact:
        ``"boundary"`` (default): a cell is an obstacle iff its closed square
        meets a zone, boundary contact included.  ``"interior"``: iff it
        overlaps a zone with positive area.  See :func:`rasterize`.
    standoff, standoff_weight:
        The standoff term of the default tuning's step cost.  A cell whose
        clearance (8-connected distance to the nearest obstacle cell, and to
        the map edge under ``outside="obstacle"``) is ``c`` cells gets the
        factor ``f = 1 + standoff_weight * max(0, 1 - c*d / standoff)``, and
        a step costs its length times the mean ``f`` of its two cells.
        ``standoff`` is in metres, default ``2*r + d`` (a vehicle turning
        the long way round can advance up to ``2r`` toward an obstacle before
        it heads away) and 0 for the poor tuning; ``standoff_weight``
        defaults to ``DEFAULT_STANDOFF_WEIGHT``.  ``standoff=0`` or
        ``standoff_weight=0`` gives the plain wavefront (step costs exactly 1
        and sqrt 2).
    smoothing:
        Iterations of heading smoothing: each free cell's unit heading
        vector is replaced by the normalised sum of its own and those of its
        free neighbours it may step to (reachable and unreachable cells
        separately).  Default ``DEFAULT_SMOOTHING`` (0: on the examples of
        ``docs/plan.md`` smoothing did not shrink the unsafe region).
    poor_tuning:
        ``False`` (default): each reachable free cell's heading is the
        discrete gradient estimate ``Σ (c - c_n) / |step_n| * u_n`` over its
        allowed neighbours ``n`` of lower cost ``c_n`` (``u_n`` the unit
        vector toward ``n``; where the sum vanishes, the lowest-cost
        neighbour's direction).  ``True``: the deliberately poor tuning used
        for the paper's campus example: plain step costs (no standoff),
        each heading straight at the lowest-cost neighbour (a multiple of
        45 degrees, ties going to the first of E, NE, N, NW, W, SW, S, SE),
        no smoothing.  Shortest paths then hug the zones, and with ``r > d``
        the aircraft cannot follow 45 and 90 degree changes from cell to
        cell, so much of the map is unsafe.  ``standoff`` and ``smoothing``
        may still be given explicitly.
    resolution:
        Headings are rounded to multiples of this many degrees (an exact
        decimal that divides 45; default 0.1).
    tie, outside:
        The scenario's tie and outside rules (docs/model.md).  With
        ``outside="obstacle"`` the map edge also repels unreachable cells.
    name:
        A label; the scenario's name is ``"{name}; grid origin x=X0 y=Y0 m"``
        (default label ``"plan"`` or ``"plan (poor tuning)"``).
    max_cells:
        Largest grid allowed (``nx * ny``); a guard against coordinates in
        the wrong units.
    crs:
        The coordinate reference system of the zones' coordinates (a
        projected CRS in metres that pyproj knows), if they are not in
        :attr:`Zones.crs` already.  When the CRS is known, the scenario gets
        the ``frame`` ``{"crs": crs, "origin": [x0, y0]}``.

    Free cells that no path connects to the goal (an enclosed courtyard)
    get headings up the clearance, away from the nearest obstacles, by the
    same gradient estimate and smoothing; a cell where that estimate
    vanishes (a local maximum of clearance) points east (0 degrees) unless
    smoothing gives it its neighbours' average.

    Every heading is an exact decimal; the same input gives the same
    scenario, byte for byte in ``to_json``.  Raises :class:`InputError` for
    any input out of range.  :func:`build_plan` takes the same parameters
    and also returns the origin, cost-to-go and unreachable cells.
    """
    return build_plan(
        zones,
        goal_xy,
        cell_size=cell_size,
        turn_radius=turn_radius,
        nx=nx,
        ny=ny,
        origin=origin,
        margin=margin,
        clearance=clearance,
        contact=contact,
        standoff=standoff,
        standoff_weight=standoff_weight,
        smoothing=smoothing,
        poor_tuning=poor_tuning,
        resolution=resolution,
        tie=tie,
        outside=outside,
        name=name,
        max_cells=max_cells,
        crs=crs,
    ).scenario
