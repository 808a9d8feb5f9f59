"""The verifier's report as GeoJSON: cells as polygons, witness trajectories as LineStrings.

:func:`report_geojson` turns a ``report.json`` (schema ``vfexact.verify/2``,
``docs/report-schema.md``) into a GeoJSON FeatureCollection:

* one ``Polygon`` per cell of the map, with the properties ``feature``
  (``"cell"``), ``i``, ``j``, ``kind`` (``free``, ``obstacle``, ``goal``),
  ``verdict`` (``unsafe``, ``safe``, ``undecided``; an obstacle cell is
  ``unsafe`` and a goal cell ``safe``, as the model has it), ``reason`` and,
  for free cells, the sampled unsafe fraction ``unsafe_fraction`` /
  ``unsafe_fraction_lower`` / ``unsafe_fraction_upper`` (``null`` where
  unknown; a statistical estimate, the verdict is the proof);
* one ``LineString`` per witness (``feature`` ``"witness"``): the
  trajectory from the witness configuration to the obstacle, turning arcs
  sampled at ``arc_points`` points, with ``i``, ``j``, ``x``, ``y``,
  ``theta_deg``, ``outcome`` and ``confirmed_by_simulation``.

Coordinates are, in this order of preference, WGS 84 longitude/latitude
(``crs="wgs84"``, needs a frame), the frame's CRS (``crs="frame"``, the
default when the scenario has a frame: map point ``(x, y)`` is
``(x0 + x, y0 + y)``), or map metres when there is no frame.  Files not in
WGS 84 name their CRS in a top-level ``crs`` member as GeoJSON of 2008 did
(QGIS and GDAL read it); every file carries a ``vfexact`` member saying which
coordinates it holds.  ``docs/gis.md`` is the guide.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..verify import SCHEMA as REPORT_SCHEMA  # the schema of report.json, written once
from .frame import Frame

__all__ = ["GEOJSON_SCHEMA", "load_report", "report_frame", "report_geojson", "witness_path", "write_geojson"]

#: The ``vfexact.schema`` member of an exported file.
GEOJSON_SCHEMA = "vfexact.geojson/1"


def load_report(path: str | Path) -> dict[str, Any]:
    """``report.json`` from a directory written by ``vfexact verify --out DIR``, or the file itself."""
    p = Path(path)
    if p.is_dir():
        p = p / "report.json"
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the report: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not UTF-8 text") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    if not isinstance(doc, dict) or doc.get("schema") != REPORT_SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else None
        raise InputError(f"{p}: not a verification report (schema {found!r}, expected {REPORT_SCHEMA!r})")
    sc = doc.get("scenario")
    if not isinstance(sc, dict) or "obstacles" not in sc or "goals" not in sc:
        raise InputError(f"{p}: the report lacks scenario.obstacles / scenario.goals (written by an older "
                         "vfexact); run vfexact verify again")
    return doc


def report_frame(report: dict[str, Any]) -> Frame | None:
    """The scenario's frame recorded in the report, or None."""
    fr = report["scenario"].get("frame")
    if fr is None:
        return None
    return Frame(fr["crs"], (Fraction(fr["origin"][0]), Fraction(fr["origin"][1])))


def witness_path(witness: dict[str, Any], turn_radius: float, arc_points: int = 16) -> list[tuple[float, float]]:
    """The witness trajectory of a report as map points: each arc sampled at ``arc_points`` steps, then its segment."""
    pts: list[tuple[float, float]] = []
    for piece in witness.get("trajectory", []):
        kind = piece["type"]
        start, end = piece["start"], piece["end"]
        if piece.get("center") is not None and kind[:1] in ("L", "R"):
            sigma = 1 if kind[0] == "L" else -1
            cx, cy = piece["center"]
            th0 = math.radians(start["theta_deg"])
            turn = math.radians(abs(piece["turn_deg"]))
            for k in range(arc_points + 1):
                phi = th0 + sigma * turn * k / arc_points
                pts.append((cx + sigma * turn_radius * math.sin(phi), cy - sigma * turn_radius * math.cos(phi)))
        else:
            pts.append((start["x"], start["y"]))
        pts.append((end["x"], end["y"]))
    out: list[tuple[float, float]] = []
    for p in pts:
        if not out or math.dist(out[-1], p) > 1e-9:
            out.append(p)
    return out


def _kinds(report: dict[str, Any]) -> dict[tuple[int, int], str]:
    sc = report["scenario"]
    kinds = {(int(i), int(j)): "obstacle" for i, j in sc["obstacles"]}
    kinds.update({(int(i), int(j)): "goal" for i, j in sc["goals"]})
    return kinds


def report_geojson(report: dict[str, Any], *, crs: str | None = None, arc_points: int = 16) -> dict[str, Any]:
    """The report as a GeoJSON FeatureCollection (see the module docstring).

    ``crs``: ``"frame"`` (the default with a frame), ``"wgs84"`` (needs a
    frame) or ``"map"`` (map metres, the default without a frame).
    """
    sc = report["scenario"]
    frame = report_frame(report)
    if crs is None:
        crs = "frame" if frame is not None else "map"
    if crs not in ("frame", "wgs84", "map"):
        raise InputError(f"crs must be frame, wgs84 or map, got {crs!r}")
    if crs != "map" and frame is None:
        raise InputError("the scenario has no frame, so there are only map coordinates (add a frame to the scenario, "
                         "docs/gis.md)")
    nx, ny = int(sc["nx"]), int(sc["ny"])
    d = float(Fraction(sc["cell_size"]))
    r = float(Fraction(sc["turn_radius"]))

    def place(xs: list[float], ys: list[float]) -> list[list[float]]:
        if crs == "map":
            X, Y = xs, ys
        elif crs == "frame":
            assert frame is not None
            X, Y = frame.to_crs(xs, ys)
        else:
            assert frame is not None
            X, Y = frame.to_lonlat(xs, ys)
        return [[float(a), float(b)] for a, b in zip(X, Y)]

    cells = {(int(c["i"]), int(c["j"])): c for c in report["cells"]}
    kinds = _kinds(report)
    features = []
    for j in range(ny):
        for i in range(nx):
            kind = kinds.get((i, j), "free")
            ring = place([i * d, (i + 1) * d, (i + 1) * d, i * d, i * d], [j * d, j * d, (j + 1) * d, (j + 1) * d, j * d])
            props: dict[str, Any] = {"feature": "cell", "i": i, "j": j, "kind": kind}
            if kind == "free":
                c = cells.get((i, j))
                if c is None:
                    raise InputError(f"the report has no entry for free cell ({i}, {j})")
                uf = c["unsafe_fraction"]
                props.update(verdict=c["status"], reason=c["reason"], unsafe_fraction=uf["estimate"],
                             unsafe_fraction_lower=uf["lower"], unsafe_fraction_upper=uf["upper"])
            else:
                props.update(verdict="unsafe" if kind == "obstacle" else "safe",
                             reason="an obstacle cell" if kind == "obstacle" else "a goal cell",
                             unsafe_fraction=None, unsafe_fraction_lower=None, unsafe_fraction_upper=None)
            features.append({"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [ring]}})
    for (i, j), c in sorted(cells.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        w = c.get("witness")
        if not w or not w.get("trajectory"):
            continue
        pts = witness_path(w, r, arc_points)
        if len(pts) < 2:
            continue
        theta = w["theta_deg"]
        props = {"feature": "witness", "i": i, "j": j, "verdict": c["status"], "x": w["x"], "y": w["y"],
                 "theta_deg": float(theta) % 360.0 if not isinstance(theta, str) else float(Fraction(theta)) % 360.0,
                 "outcome": w["outcome"], "confirmed_by_simulation": w["confirmed_by_simulation"]}
        line = place([p[0] for p in pts], [p[1] for p in pts])
        features.append({"type": "Feature", "properties": props, "geometry": {"type": "LineString", "coordinates": line}})
    meta: dict[str, Any] = {
        "schema": GEOJSON_SCHEMA,
        "coordinates": {"map": "map metres (x east, y north from the grid's south-west corner)",
                        "frame": "the frame's CRS", "wgs84": "WGS 84 longitude, latitude (degrees)"}[crs],
        "scenario": sc.get("name"),
        "scenario_sha256": sc.get("sha256"),
        "frame": sc.get("frame"),
        "cell_size_m": sc["cell_size"],
    }
    doc: dict[str, Any] = {"type": "FeatureCollection"}
    if crs == "frame":
        assert frame is not None
        doc["crs"] = {"type": "name", "properties": {"name": frame.crs}}
    doc["vfexact"] = meta
    doc["features"] = features
    return doc


def write_geojson(doc: dict[str, Any], path: str | Path) -> Path:
    """Write a FeatureCollection as UTF-8 JSON (InputError when the file cannot be written)."""
    p = Path(path)
    try:
        p.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {str(p)!r}: {exc.strerror or exc}") from None
    return p
