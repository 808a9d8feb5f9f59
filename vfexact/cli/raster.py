"""``vfexact raster``: the raster baseline (the paper's Algorithm 1), or the verifier's sets on its bins."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TextIO

from ..errors import InputError
from ..raster import RasterResult, bin_counts, from_exact, rasterize
from ..scenario import Scenario, load_scenario
from .args import (EXIT_OK, add_from_option, add_progress_options, positive_int, positive_number, progress_display,
                   reports_errors)
from .text import render_map, scenario_line
from .verify import verification

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register the ``raster`` subcommand on an argparse subparsers object; returns its parser.

    ``vfexact raster SCENARIO [--ds M] [--dtheta DEG] --out FILE.npz
    [--samples-per-bin K] [--from-exact] [--from DIR] [--quiet]``.  The parser's default
    ``run`` is a function ``(args, out, err) -> int``: 0 when the raster was
    written, 2 on bad input (with one message on ``err``).
    """
    p = sub.add_parser(
        "raster",
        help="the raster baseline (the paper's Algorithm 1): rasterised unsafe sets on every border",
        description=(
            "Raster baseline: sample every bin of every directed border, map the samples through "
            "their cells and propagate unsafe bins to a fixed point (the paper's Algorithm 1), "
            "then write the bins to an .npz file (docs/raster.md). Floating point, not certified. "
            "With --from-exact, run the exact verifier instead and write its certified outer "
            "sets on the same bins; with --from DIR, take them from the finished verification in DIR."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    p.add_argument("--ds", type=positive_number("a position bin size in metres > 0"), default=0.2, metavar="M",
                   help="position bin size in metres (default 0.2; n_s = ceil(d / ds) equal bins)")
    p.add_argument("--dtheta", type=positive_number("a heading bin size in degrees > 0"), default=3.6, metavar="DEG",
                   help="heading bin size in degrees, at most 180 (default 3.6; n = ceil(180 / dtheta) equal bins)")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="where to write the raster (format vfexact.raster/1)")
    p.add_argument("--samples-per-bin", type=positive_int, default=None, metavar="K",
                   help="sample each bin at the centres of a K x K sub-grid (default 1: the bin centre)")
    p.add_argument("--from-exact", action="store_true",
                   help="rasterise the exact verifier's certified outer sets instead of sampling")
    add_from_option(p, "; implies --from-exact")
    add_progress_options(p)
    p.set_defaults(run=run)
    return p


def _summary(path: str, sc: Scenario, res: RasterResult, out_path: str) -> str:
    free = len(sc.free_cells())
    how = ("certified outer sets of the exact verifier" if res.method == "from_exact"
           else f"{res.samples_per_bin}x{res.samples_per_bin} sample(s) per bin")
    lines = [
        scenario_line(path, sc),
        f"bins:      {res.n_s} x {res.n_theta} per border ({float(sc.d) / res.n_s:.4g} m x {180 / res.n_theta:.4g} deg), "
        f"{how}",
        f"unsafe:    {len(res.unsafe_cells())} of {free} free cells raster-unsafe; "
        f"{res.unsafe_bins()} of {res.total_bins()} bins",
    ]
    secs = res.stats.get("seconds_total")
    if secs is not None:
        lines.append(f"time:      {secs:.2f} s")
    lines.append("")
    lines.append("map (north at the top, row j on the left):")
    lines.extend(render_map(sc, lambda i, j: "unsafe" if res.cell_unsafe[j, i] else "no unsafe bin"))
    lines.append("legend: X raster-unsafe, . no unsafe bin, # obstacle, G goal")
    lines.append("")
    lines.append(f"raster:    {out_path}")
    if res.method == "sample":
        lines.append("The raster is a floating-point baseline: it can miss thin unsafe sets and over-report near them.")
    return "\n".join(lines) + "\n"


@reports_errors("raster")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """The ``raster`` subcommand: 0 on success, 2 on bad input."""
    scenario = load_scenario(args.scenario)
    bin_counts(scenario.d, args.ds, args.dtheta)  # refuses a bad --ds / --dtheta before any work
    out_path = Path(args.out)
    if out_path.parent and not out_path.parent.is_dir():
        raise InputError(f"cannot write {str(out_path)!r}: the directory {str(out_path.parent)!r} does not exist")
    with progress_display(args, "raster", err) as display:
        if args.from_exact or args.from_dir is not None:
            if args.samples_per_bin is not None:
                raise InputError("--samples-per-bin applies to the sampled raster, not to --from-exact")
            vres = verification(args, scenario, display=display)
            res = from_exact(vres, args.ds, args.dtheta)
        else:
            spb = 1 if args.samples_per_bin is None else args.samples_per_bin
            res = rasterize(scenario, args.ds, args.dtheta, progress=display.stage("raster", "cells"),
                            samples_per_bin=spb)
    res.save_npz(out_path)
    out.write(_summary(args.scenario, scenario, res, str(out_path)))
    return EXIT_OK
