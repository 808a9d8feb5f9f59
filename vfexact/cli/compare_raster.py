"""``vfexact compare-raster``: a raster (.npz) against the exact verifier, bin by bin."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import TextIO

from ..compare import WORST, RasterComparison, compare_raster, plot_comparison
from ..raster import load_npz
from ..scenario import load_scenario
from .args import (EXIT_FOUND, EXIT_OK, add_from_option, add_progress_options, make_dir, progress_display,
                   reports_errors, tolerance)
from .text import map_rows, scenario_line
from .verify import verification

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register the ``compare-raster`` subcommand on an argparse subparsers object; returns its parser.

    ``vfexact compare-raster SCENARIO FILE.npz [--out DIR] [--tol T | --from DIR] [--quiet]
    [--json] [--fail-on-missed]``.  The parser's default ``run`` is a
    function ``(args, out, err) -> int``: 0 when the comparison ran, 1 with
    ``--fail-on-missed`` when a bin is missed (proved), 2 on bad input (with
    one message on ``err``).
    """
    p = sub.add_parser(
        "compare-raster",
        help="compare a raster (.npz) bin by bin with the exact verifier: missed and spurious bins",
        description=(
            "Raster validation: run the exact verifier on SCENARIO (or reuse a finished verification "
            "with --from DIR), read the raster FILE.npz "
            "(format vfexact.raster/1, docs/raster.md) and classify every bin of every directed "
            "border: missed (the raster says 0, the verifier proves unsafe configurations in it), "
            "spurious (the raster says 1, the verifier proves it safe), their undecided "
            "counterparts, and agreement. Prints counts, the worst cells and a map; with --out, "
            "writes DIR/compare-raster.json and DIR/compare-raster.png (docs/compare.md)."
        ),
        epilog="Exit status: 0 when the comparison ran, 1 with --fail-on-missed when a bin is missed, "
               "2 on bad input.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    p.add_argument("raster", metavar="FILE.npz", help="the raster to check (format vfexact.raster/1)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="directory for compare-raster.json and compare-raster.png (created if missing)")
    p.add_argument("--tol", type=tolerance, default=None, metavar="T",
                   help="the verifier's box size as a fraction of the cell size (and of 180 degrees); "
                        "default 1/32")
    add_from_option(p, " or with --tol")
    add_progress_options(p)
    p.add_argument("--json", action="store_true", help="print the JSON report instead of a summary")
    p.add_argument("--fail-on-missed", action="store_true",
                   help="exit with status 1 when the raster misses a bin that the verifier proves unsafe")
    p.set_defaults(run=run)
    return p


_CELL_CHARS = {"agree_unsafe": "X", "agree_safe": ".", "missed": "M", "spurious": "S",
               "possibly_missed": "m", "possibly_spurious": "s"}


def _summary(path: str, raster_path: str, cmp: RasterComparison, written: list[str]) -> str:
    sc = cmp.scenario
    how = ("the verifier's outer sets (from_exact)" if cmp.raster_method == "from_exact"
           else f"sampled, {cmp.samples_per_bin}x{cmp.samples_per_bin} per bin")
    st = cmp.settings
    c = cmp.counts
    total = sum(c.values())
    cc = cmp.cell_counts()
    ex = cmp.explanation()
    lines = [
        scenario_line(path, sc),
        f"raster:    {raster_path}: {cmp.n_s} x {cmp.n_theta} bins per border, {how}",
        f"verifier:  {st['s_boxes']} x {st['heading_boxes']} boxes, {st['line_boxes']} line segments per border",
        f"bins:      {total} on {len(cmp.categories)} borders",
        f"  missed (proved):     {c['missed']:>8}   raster 0, the verifier proves unsafe configurations in the bin",
        f"  possibly missed:     {c['possibly_missed']:>8}   raster 0, undecided (outer set meets the bin, inner not)",
        f"  spurious (proved):   {c['spurious']:>8}   raster 1, the verifier proves the bin safe",
        f"  possibly spurious:   {c['possibly_spurious']:>8}   raster 1, undecided",
        f"  agree unsafe:        {c['agree_unsafe']:>8}",
        f"  agree safe:          {c['agree_safe']:>8}",
        f"missed:    {ex['explained']} of {ex['missed_bins']} missed bins explained by sampling "
        f"({ex['sampling']} with every sample in the bin safe, {ex['propagation']} lost through bins whose "
        f"samples are safe); {ex['not_explained']} not explained",
        f"cells:     {cc['missed']} missed (raster safe, proved unsafe), {cc['spurious']} spurious (raster unsafe, "
        f"proved safe), {cc['possibly_missed'] + cc['possibly_spurious']} undecided by the verifier, "
        f"{cc['agree_unsafe'] + cc['agree_safe']} agree",
    ]
    not_ex = [m for m in cmp.missed_bins if not m["explained"]]
    if not_ex:
        lines.append("")
        lines.append("missed bins not explained by sampling:")
        for m in not_ex[:WORST]:
            (i, j, s), (p, q) = m["border"], m["bin"]
            lines.append(f"  border {i},{j},{s} bin ({p}, {q}): {m['explanation']}"
                         + (f" ({m['detail']})" if m["detail"] else "")
                         + (f"; samples {', '.join(m['verdicts'])}" if m["verdicts"] else ""))
        if len(not_ex) > WORST:
            lines.append(f"  ... and {len(not_ex) - WORST} more (see the JSON report)")
    if cmp.worst_cells:
        lines.append("")
        lines.append("worst cells (bins over the four entry borders):")
        lines.append("  cell      missed  possibly-missed  spurious  raster  verifier")
        for (i, j) in cmp.worst_cells[:WORST]:
            cell = cmp.cell(i, j)
            b = cell.bins
            lines.append(f"  {f'({i}, {j})':<9} {b['missed']:>6}  {b['possibly_missed']:>15}  {b['spurious']:>8}  "
                         f"{cell.raster:<6}  {cell.exact}")
    lines.append("")
    lines.append("map (north at the top, row j on the left):")
    width = len(str(sc.ny - 1))
    grid = {c.cell: c for c in cmp.cells}

    def bins_char(i: int, j: int) -> str:
        b = grid[(i, j)].bins
        return "!" if b["missed"] else "~" if b["possibly_missed"] else "+" if b["spurious"] else "."

    cells = map_rows(sc, lambda i, j: _CELL_CHARS[grid[(i, j)].category])
    for j, left, right in zip(reversed(range(sc.ny)), cells, map_rows(sc, bins_char)):
        lines.append(f"{j:>{width}} {left}   {right}")
    lines.append("legend (cells, left): X both unsafe, . both safe, M missed (raster safe, proved unsafe), "
                 "S spurious (raster unsafe, proved safe), m / s raster safe / unsafe and undecided by the verifier, "
                 "# obstacle, G goal")
    lines.append("legend (bins of the entry borders, right): ! missed bins, ~ possibly missed bins only, "
                 "+ spurious bins only, . none")
    for w in written:
        lines.append(f"wrote:     {w}")
    return "\n".join(lines) + "\n"


@reports_errors("compare-raster")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """The ``compare-raster`` subcommand: 0 on success, 1 with --fail-on-missed and a missed bin, 2 on bad input."""
    scenario = load_scenario(args.scenario)
    ras = load_npz(args.raster, scenario)
    outdir = make_dir(args.out) if args.out is not None else None
    with progress_display(args, "compare-raster", err) as display:
        vres = verification(args, scenario, display=display, tol=args.tol)
    cmp = compare_raster(vres, ras)
    cmp = replace(cmp, raster_info={**cmp.raster_info, "file": Path(args.raster).name})
    written: list[str] = []
    if outdir is not None:
        cmp.to_json(outdir / "compare-raster.json")
        plot_comparison(cmp, outdir / "compare-raster.png")
        written = [str(outdir / "compare-raster.json"), str(outdir / "compare-raster.png")]
    if args.json:
        out.write(json.dumps(cmp.to_dict(), indent=1, sort_keys=True, allow_nan=False) + "\n")
    else:
        out.write(_summary(args.scenario, args.raster, cmp, written))
    if args.fail_on_missed and cmp.any_missed():
        return EXIT_FOUND
    return EXIT_OK
