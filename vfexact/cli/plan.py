"""``vfexact plan``: a scenario from no-fly zones (GeoJSON) and a goal, by a wavefront planner."""

from __future__ import annotations

import argparse
import os
from typing import Any, TextIO

from ..errors import InputError
from ..plan import (
    CONTACTS,
    DEFAULT_MARGIN_CELLS,
    DEFAULT_RESOLUTION,
    DEFAULT_SMOOTHING,
    DEFAULT_STANDOFF_WEIGHT,
    build_plan,
    load_zones,
)
from ..scenario import Outside, Tie, exact_text, load_scenario
from .args import (
    EXIT_OK,
    decimal_text,
    non_negative_decimal,
    non_negative_int,
    positive_decimal,
    positive_int,
    reports_errors,
)

__all__ = ["add_cli", "run"]


def add_cli(sub: Any) -> argparse.ArgumentParser:
    """Register the ``plan`` command on an argparse subparsers object; return its parser.

    ``vfexact plan --nofly ZONES.geojson --goal X Y --out SCENARIO.json``
    plus options (see ``--help`` and ``docs/plan.md``).  The parser's
    ``run`` default is a function ``(args, out, err) -> int`` that writes the
    scenario and a short summary to ``out`` and returns 0, or writes one
    error line to ``err`` and returns 2.
    """
    p = sub.add_parser(
        "plan",
        help="make a scenario from no-fly zones (GeoJSON) and a goal with a wavefront planner",
        description=(
            "Lay a grid over no-fly zones read from a GeoJSON FeatureCollection, make every cell that "
            "meets a zone an obstacle, mark the goal cell, and fill the free cells with headings from "
            "a wavefront planner (8-connected cost-to-go from the goal with a standoff from obstacles, "
            "headings downhill). "
            "Coordinates are metres in a local frame (x east, y north) unless --lonlat is given; "
            "with --lonlat they are projected to the UTM zone of their centre (pyproj). "
            "When the zones' CRS is known (--lonlat, --crs, or the file's crs member) the scenario "
            "records it with the grid's origin as its frame (docs/gis.md)."
        ),
        epilog="Exit status: 0 when the scenario was written, 2 on bad input.",
    )
    p.add_argument("--nofly", required=True, metavar="ZONES.geojson",
                   help="GeoJSON FeatureCollection of Polygon/MultiPolygon no-fly zones")
    p.add_argument("--goal", required=True, nargs=2, type=decimal_text, metavar=("X", "Y"),
                   help="goal point in metres (longitude and latitude with --lonlat)")
    p.add_argument("--out", required=True, metavar="SCENARIO.json", help="scenario file to write")
    p.add_argument("--cell-size", type=positive_decimal, default="10", metavar="D",
                   help="cell size in metres (default 10)")
    p.add_argument("--turn-radius", type=positive_decimal, default="18", metavar="R",
                   help="minimum turning radius in metres (default 18)")
    p.add_argument("--poor-tuning", action="store_true",
                   help="deliberately poor tuning: plain wavefront, headings straight at the lowest-cost "
                        "neighbour, no standoff, no smoothing")
    p.add_argument("--smoothing", type=non_negative_int, default=None, metavar="N",
                   help=f"heading smoothing iterations (default {DEFAULT_SMOOTHING})")
    p.add_argument("--standoff", type=non_negative_decimal, default=None, metavar="M",
                   help="metres within which the step cost rises toward obstacles "
                        "(default 2 * turn radius + cell size; 0 with --poor-tuning)")
    p.add_argument("--standoff-weight", type=non_negative_decimal, default=str(DEFAULT_STANDOFF_WEIGHT),
                   metavar="W", help=f"how much the step cost rises next to an obstacle (default {DEFAULT_STANDOFF_WEIGHT})")
    p.add_argument("--resolution", type=positive_decimal, default=DEFAULT_RESOLUTION, metavar="DEG",
                   help="heading resolution in degrees, dividing 45 (default 0.1)")
    p.add_argument("--tie", choices=[t.value for t in Tie], default=Tie.BOTH.value,
                   help="what a heading error of exactly 180 degrees does (default both)")
    p.add_argument("--outside", choices=[o.value for o in Outside], default=Outside.OBSTACLE.value,
                   help="what leaving the map means (default obstacle: the map edge is a geofence)")
    p.add_argument("--margin", type=non_negative_decimal, default=None, metavar="M",
                   help=f"padding around zones and goal in metres (default {DEFAULT_MARGIN_CELLS} cells)")
    p.add_argument("--clearance", type=non_negative_decimal, default="0", metavar="M",
                   help="grow every zone by M metres before rasterising (default 0)")
    p.add_argument("--contact", choices=CONTACTS, default="boundary",
                   help="boundary (default): a cell touching a zone is an obstacle; interior: only overlap counts")
    p.add_argument("--nx", type=positive_int, default=None, metavar="N",
                   help="number of columns (default: from the padded extent)")
    p.add_argument("--ny", type=positive_int, default=None, metavar="N",
                   help="number of rows (default: from the padded extent)")
    p.add_argument("--origin", nargs=2, type=decimal_text, default=None, metavar=("X0", "Y0"),
                   help="south-west corner of cell (0, 0) in metres (default: from the padded extent)")
    p.add_argument("--lonlat", action="store_true",
                   help="read zone coordinates and --goal as WGS 84 longitude/latitude and project them to "
                        "the UTM zone of their centre")
    p.add_argument("--crs", default=None, metavar="CRS",
                   help="the projected CRS (metres) of the zones' coordinates, such as EPSG:32615, "
                        "written into the scenario's frame (not with --lonlat)")
    p.add_argument("--name", default=None, metavar="LABEL",
                   help="label for the scenario's name (default: the zones file's name)")
    p.set_defaults(run=run)
    return p


@reports_errors("plan")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """The ``plan`` command: exit status 0 on success, 2 (one line on ``err``) on bad input."""
    text, warnings = _plan(args)
    for w in warnings:
        err.write(f"vfexact plan: warning: {w}\n")
    out.write(text)
    return EXIT_OK


def _plan(args: argparse.Namespace) -> tuple[str, tuple[str, ...]]:
    if args.lonlat and args.crs is not None:
        raise InputError("--crs names the CRS of metre coordinates; with --lonlat the CRS is the UTM zone")
    zones = load_zones(args.nofly, lonlat=args.lonlat)
    goal: tuple[Any, Any] = (args.goal[0], args.goal[1])
    if args.lonlat:
        lon, lat = float(args.goal[0]), float(args.goal[1])
        if not (-180 <= lon <= 180 and -90 <= lat <= 90):
            raise InputError(f"--goal {args.goal[0]} {args.goal[1]} is not a longitude and latitude in degrees")
        if zones.projection is None:  # pragma: no cover - load_zones always sets it with lonlat
            raise InputError("no projection for --lonlat")
        goal = zones.projection.to_local(lon, lat)
    label = args.name
    if label is None:
        stem = os.path.splitext(os.path.basename(args.nofly))[0] or "plan"
        label = f"{stem} plan" + (" (poor tuning)" if args.poor_tuning else "")
    res = build_plan(
        zones,
        goal,
        cell_size=args.cell_size,
        turn_radius=args.turn_radius,
        nx=args.nx,
        ny=args.ny,
        origin=tuple(args.origin) if args.origin else None,
        margin=args.margin,
        clearance=args.clearance,
        contact=args.contact,
        standoff=args.standoff,
        standoff_weight=args.standoff_weight,
        smoothing=args.smoothing,
        poor_tuning=args.poor_tuning,
        resolution=args.resolution,
        tie=args.tie,
        outside=args.outside,
        name=label,
        crs=args.crs,
    )
    try:
        res.scenario.to_json(args.out)
    except OSError as exc:
        raise InputError(f"cannot write {args.out!r}: {exc.strerror or exc}") from None
    back = load_scenario(args.out)
    if back != res.scenario:  # pragma: no cover - to_json is exact
        raise InputError(f"{args.out}: the written scenario does not read back equal")

    s = res.settings
    d = exact_text(res.cell_size)
    x0, y0 = (exact_text(v) for v in res.origin)
    gi, gj = res.goal_cell
    parts = ["poor: straight at the lowest-cost neighbour" if s["tuning"] == "poor" else "default: downhill estimate"]
    if s["standoff_m"] != "0" and s["standoff_weight"] != "0":
        parts.append(f"standoff {s['standoff_m']} m, weight {s['standoff_weight']}")
    else:
        parts.append("no standoff")
    parts.append(f"{s['smoothing']} smoothing iteration(s)" if s["smoothing"] else "no smoothing")
    tuning = ", ".join(parts)
    lines = [
        f"zones:     {args.nofly}: {len(zones)} zone(s), {res.zones_on_grid} on the grid",
        f"grid:      {res.nx} x {res.ny} cells of {d} m, cell (0, 0) at x = {x0}, y = {y0} m "
        f"(covers [{x0}, {exact_text(res.origin[0] + res.nx * res.cell_size)}] x "
        f"[{y0}, {exact_text(res.origin[1] + res.ny * res.cell_size)}] m)",
        f"cells:     {res.free_cells} free, {res.obstacle_cells} obstacle, 1 goal",
        f"goal:      cell ({gi}, {gj}), from the point ({exact_text(res.goal_xy[0])}, {exact_text(res.goal_xy[1])}) m",
        f"tuning:    {tuning}, headings to {s['resolution_deg']} deg",
    ]
    if res.projection is not None:
        lines.append(
            f"frame:     lon/lat projected to {res.projection.crs} (the UTM zone of lon "
            f"{res.projection.lon0:.7f}, lat {res.projection.lat0:.7f}) by pyproj"
        )
    elif res.frame is not None:
        lines.append(f"frame:     {res.frame.crs}")
    if res.unreachable:
        lines.append(
            f"warning:   {len(res.unreachable)} free cell(s) have no path to the goal; "
            "their headings point away from obstacles"
        )
    for w in res.warnings:
        lines.append(f"warning:   {w}")
    lines.append(f"wrote:     {args.out}")
    return "\n".join(lines) + "\n", res.warnings
