"""``vfexact verify``: the exact verifier, its report and figures; :func:`run_verify` for the other commands."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, TextIO

from ..errors import InputError
from ..gis.draw import map_layers, zones_in_frame
from ..scenario import Scenario, load_scenario
from .args import (
    EXIT_FOUND,
    EXIT_OK,
    EXIT_STOPPED,
    add_progress_options,
    make_dir,
    non_negative_int,
    positive_int,
    positive_number,
    progress_display,
    reports_errors,
    tolerance,
)
from .text import render_map, scenario_line

__all__ = ["add_cli", "run", "run_verify"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register ``verify`` on an argparse subparsers object; return its parser."""
    ver = sub.add_parser(
        "verify",
        help="prove which cells are safe and which unsafe (the exact verifier)",
        description=(
            "Exact verification: compute certified enclosures of the backward reachable tube on "
            "every directed border, prove cells safe or unsafe (with a witness trajectory, "
            "re-checked by the 50-digit simulator), and write DIR/report.json, and a self-contained "
            "DIR/report.html with its figures in DIR/figures/."
        ),
    )
    ver.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    ver.add_argument("--out", required=True, metavar="DIR",
                     help="directory for report.json, report.html and figures/ (created if missing)")
    ver.add_argument(
        "--tol",
        type=tolerance,
        default=None,
        metavar="T",
        help="box size as a fraction of the cell size (and of 180 degrees in heading); default 1/32",
    )
    ver.add_argument("--samples", type=non_negative_int, default=None, metavar="N",
                     help="uniform samples per cell for the unsafe-fraction estimate (default 256)")
    ver.add_argument("--seed", type=non_negative_int, default=0, metavar="S", help="seed of those samples (default 0)")
    ver.add_argument("--fail-on-unsafe", action="store_true",
                     help="exit with status 1 when a free cell is unsafe or undecided (for pipelines)")
    ver.add_argument("--mc-samples", type=non_negative_int, default=100, metavar="N",
                     help="Monte Carlo samples per free cell for the report's overlay figure (default 100; 0 skips it)")
    ver.add_argument("--mc-seed", type=non_negative_int, default=0, metavar="S",
                     help="seed of the Monte Carlo samples (default 0)")
    ver.add_argument("--pdf", action="store_true", help="also print report.html to report.pdf (needs Chromium)")
    ver.add_argument("--no-html", action="store_true",
                     help="write report.json only: no report.html, no figures, no Monte Carlo run")
    ver.add_argument("--workers", type=positive_int, default=None, metavar="N",
                     help="processes for the propagation and the samples (default: $VFEXACT_WORKERS, else "
                          "every usable CPU on maps of 150 free cells or more); the report does not depend on it")
    ver.add_argument("--max-seconds", type=positive_number("a positive number"), default=3600.0, metavar="S",
                     help="wall-time budget of the verification (default 3600); a run that reaches it stops "
                          "cleanly, writes a partial report in which every cell it did not decide is undecided, "
                          "and exits with status 3")
    ver.add_argument("--max-memory", type=positive_number("a positive number"), default=8000.0, metavar="MB",
                     help="resident-memory budget per process in MB (default 8000); as --max-seconds")
    ver.add_argument("--zones", default=None, metavar="ZONES.geojson",
                     help="draw these no-fly zones (GeoJSON polygons in the frame's CRS, or the CRS its crs member "
                          "names) on the map figures; needs a scenario with a frame")
    ver.add_argument("--zones-lonlat", action="store_true",
                     help="the --zones file is in WGS 84 longitude/latitude")
    add_progress_options(ver)
    ver.set_defaults(run=run)
    return ver


def run_verify(scenario: Scenario, tol: float | None, *, display: Any = None, workers: int | None = None,
               **settings):
    """``verify`` with the settings of ``--tol`` (and ``settings``), its stages shown on ``display``.

    ``display`` is a :class:`~vfexact.progress.RunDisplay` (or any callable
    ``(stage, done, total)``); None shows nothing.
    """
    from ..verify import VerifySettings, verify

    st = VerifySettings.from_tolerance(tol, **settings) if tol is not None else VerifySettings(**settings)
    return verify(scenario, st, progress=display, workers=workers)


def verification(args: argparse.Namespace, scenario: Scenario, *, display: Any = None, tol: float | None = None):
    """The verification a subcommand works on: the one saved in ``--from DIR`` (which must be of
    ``scenario``), else a new run of :func:`run_verify` with ``tol``."""
    if args.from_dir is None:
        return run_verify(scenario, tol, display=display)
    if tol is not None:
        raise InputError("--tol sets the resolution of a new verification; with --from DIR the saved one is used "
                         "as it is")
    from ..verify import load_verification

    return load_verification(args.from_dir, scenario)


def _text(path: str, scenario: Scenario, res: Any, report: str, html: str | None = None, mc: Any = None) -> str:
    free = len(scenario.free_cells())
    unsafe, safe, und = res.unsafe_cells(), res.safe_cells(), res.undecided_cells()
    st = res.settings
    band = res.band()
    lines = [
        scenario_line(path, scenario),
        f"boxes:     {st.s_boxes} x {st.heading_boxes} per border ({band['box_width_m']:.4g} m x "
        f"{math.degrees(band['box_height_rad']):.4g} deg), {st.line_boxes} segments per exact-heading line",
        f"unsafe:    {len(unsafe)} of {free} free cells (each with a witness confirmed by simulation)",
        f"safe:      {len(safe)} of {free} free cells (proved)",
    ]
    if und:
        lines.append(f"undecided: {len(und)} free cells (neither proved; not safe) -- a smaller --tol may decide them")
    lines.append(f"time:      {res.seconds['total']:.1f} s")
    lines.append("")
    lines.append("map (north at the top, row j on the left):")
    lines.extend(render_map(scenario, res.cell_status))
    lines.append("legend: X unsafe (proved), . safe (proved), ? undecided, # obstacle, G goal")
    lines.append("")
    if mc is not None:
        missed = [c for c in unsafe if not mc.unsafe[c[1], c[0]]]
        lines.append(f"sampling:  Monte Carlo ({mc.samples_per_cell} per free cell, seed {mc.seed}) found "
                     f"{len(mc.unsafe_cells())} unsafe cells and missed {len(missed)} of the {len(unsafe)} proved unsafe")
    lines.append(f"report:    {report}")
    if html is not None:
        lines.append(f"html:      {html} (figures in {str(Path(html).parent / 'figures')})")
    return "\n".join(lines) + "\n"


def _zones(args: argparse.Namespace, scenario: Scenario) -> list | None:
    """The ``--zones`` polygons in the frame's CRS (None without the option)."""
    if args.zones is None:
        if args.zones_lonlat:
            raise InputError("--zones-lonlat needs --zones FILE")
        return None
    if scenario.frame is None:
        raise InputError("--zones needs a scenario with a frame (where the grid lies, docs/gis.md); "
                         f"{args.scenario} has none")
    from ..plan import load_zones

    zones = load_zones(args.zones, lonlat=args.zones_lonlat)
    return zones_in_frame(list(zones), zones.crs, scenario.frame.crs)


@reports_errors("verify")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    scenario = load_scenario(args.scenario)
    kw: dict[str, Any] = {"seed": args.seed, "max_seconds": args.max_seconds, "max_memory_mb": args.max_memory}
    if args.samples is not None:
        kw["samples_per_cell"] = args.samples
    zones = _zones(args, scenario)
    outdir = make_dir(args.out)
    html, mc = None, None
    with progress_display(args, "verify", err) as display:
        res = run_verify(scenario, args.tol, display=display, workers=args.workers, **kw)
        report = outdir / "report.json"
        res.to_json(report, scenario_path=args.scenario)
        from ..certify import write as write_certificate
        from ..verify.saved import FILE_NAME as VERIFICATION_FILE, save_verification

        cert = write_certificate(res, outdir / "certificate.json")
        save_verification(res, outdir / VERIFICATION_FILE)
        if not args.no_html:
            from ..report import write_report

            if args.mc_samples:
                from ..montecarlo import montecarlo

                mc = montecarlo(scenario, samples_per_cell=args.mc_samples, seed=args.mc_seed,
                                progress=display.stage("Monte Carlo", "samples"))
            with map_layers(zones):
                html = str(write_report(res, outdir, scenario_path=args.scenario, montecarlo=mc, json_path=report,
                                        progress=display, command_line=["vfexact", *getattr(args, "argv", [])],
                                        pdf=args.pdf))
    out.write(_text(args.scenario, scenario, res, str(report), html, mc))
    out.write(f"certificate: {outdir / 'certificate.json'} ({cert['cover_parts']} cover parts; "
              f"{cert['safe_claims_withheld']} safe claims withheld as undecided)\n")
    out.write(f"saved:     {outdir / VERIFICATION_FILE} (compare-raster, compare-mc and raster --from-exact "
              f"reuse it with --from {outdir})\n")
    if res.stopped is not None:
        err.write(f"vfexact verify: {res.stopped_message}; the report is partial (every cell not decided is "
                  f"undecided)\n")
        return EXIT_STOPPED
    if args.fail_on_unsafe and (res.unsafe_cells() or res.undecided_cells()):
        return EXIT_FOUND
    return EXIT_OK
