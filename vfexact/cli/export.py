"""``vfexact export DIR --geojson FILE``: a verification report as GeoJSON for GIS tools."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TextIO

from ..errors import InputError
from ..gis.export import load_report, report_frame, report_geojson, write_geojson
from .args import EXIT_OK, reports_errors

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register ``export`` on an argparse subparsers object; return its parser."""
    p = sub.add_parser(
        "export",
        help="write a verification report (vfexact verify --out DIR) as GeoJSON: cells and witness trajectories",
        description=(
            "Read DIR/report.json, written by vfexact verify --out DIR, and write every cell as a polygon "
            "(properties i, j, kind, verdict, reason, unsafe fraction) and every witness trajectory as a "
            "LineString. Coordinates are in the scenario frame's CRS, or map metres when the scenario has "
            "no frame; with a frame a second file in WGS 84 longitude/latitude is written too "
            "(docs/gis.md)."
        ),
        epilog="Exit status: 0 when the files were written, 2 on bad input.",
    )
    p.add_argument("report", metavar="DIR", help="directory written by vfexact verify --out (or its report.json)")
    p.add_argument("--geojson", required=True, metavar="FILE",
                   help="GeoJSON file to write, in the frame's CRS (map metres without a frame)")
    p.add_argument("--wgs84", default=None, metavar="FILE",
                   help="WGS 84 lon/lat GeoJSON file to write (default with a frame: FILE with .wgs84 before "
                        "its suffix)")
    p.add_argument("--no-wgs84", action="store_true", help="do not write the WGS 84 file")
    p.set_defaults(run=run)
    return p


def _wgs84_path(path: Path) -> Path:
    return path.with_name(f"{path.stem}.wgs84{path.suffix or '.geojson'}")


@reports_errors("export")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    report = load_report(args.report)
    frame = report_frame(report)
    if args.wgs84 is not None and args.no_wgs84:
        raise InputError("--wgs84 and --no-wgs84 contradict each other")
    if args.wgs84 is not None and frame is None:
        raise InputError("--wgs84 needs a scenario with a frame (docs/gis.md); this one has map coordinates only")
    main = Path(args.geojson)
    doc = report_geojson(report)
    written = [write_geojson(doc, main)]
    if frame is not None and not args.no_wgs84:
        target = Path(args.wgs84) if args.wgs84 is not None else _wgs84_path(main)
        written.append(write_geojson(report_geojson(report, crs="wgs84"), target))
    cells = sum(1 for f in doc["features"] if f["properties"]["feature"] == "cell")
    witnesses = len(doc["features"]) - cells
    where = f"the frame's CRS {frame.crs}" if frame is not None else "map metres (the scenario has no frame)"
    out.write(f"report:    {args.report}\n")
    out.write(f"features:  {cells} cells, {witnesses} witness trajectories\n")
    out.write(f"wrote:     {written[0]} ({where})\n")
    if len(written) > 1:
        out.write(f"wrote:     {written[1]} (WGS 84 longitude/latitude)\n")
    return EXIT_OK
