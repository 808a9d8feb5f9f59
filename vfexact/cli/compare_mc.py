"""``vfexact compare-mc``: Monte Carlo against the exact verifier."""

from __future__ import annotations

import argparse
import json
import warnings
from typing import TextIO

from ..errors import InputError
from ..mccompare import DEFAULT_REFINE_SAMPLES, compare_montecarlo, plot_comparison, summary_text
from ..scenario import load_scenario
from .args import (
    EXIT_OK,
    add_from_option,
    add_progress_options,
    make_dir,
    non_negative_int,
    positive_int,
    progress_display,
    reports_errors,
    sample_list,
    tolerance,
)
from .verify import verification

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register the ``compare-mc`` subcommand on an argparse subparsers object; returns its parser.

    ``vfexact compare-mc SCENARIO --samples 10,100,1000 [--seed S] [--repeats K]
    [--out DIR] [--tol T | --from DIR] [--refine N] [--quiet] [--json]``.  Exit status 0
    when the comparison ran, 2 on bad input.
    """
    p = sub.add_parser(
        "compare-mc",
        help="Monte Carlo against the exact verifier: the proved-unsafe cells sampling misses",
        description=(
            "Run the exact verifier (or reuse a finished verification with --from DIR) and Monte Carlo with N samples per cell for each N given, and "
            "compare: the cells Monte Carlo finds, the cells the verifier proves unsafe that it "
            "misses (each with a witness confirmed by a 50-digit simulation), and per cell the "
            "probability 1 - (1 - p)^N that N uniform samples find it, from the certified unsafe "
            "fraction p (statistical bounds at the verifier's confidence). Writes DIR/compare-mc.json "
            "and DIR/compare-mc.png."
        ),
        epilog="Exit status: 0 when the comparison ran, 2 on bad input.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (JSON, format version 1)")
    p.add_argument("--samples", type=sample_list, default=[10, 100, 1000], metavar="N1,N2,...",
                   help="Monte Carlo samples per cell, one run each (default 10,100,1000)")
    p.add_argument("--seed", type=non_negative_int, default=0, metavar="S",
                   help="Monte Carlo seed of every run (default 0; with one seed the samples are nested)")
    p.add_argument("--repeats", type=positive_int, default=1, metavar="K",
                   help="runs per sample count, with seeds S, S+1, ..., S+K-1 (default 1)")
    p.add_argument("--refine", type=non_negative_int, default=DEFAULT_REFINE_SAMPLES, metavar="N",
                   help=f"fresh certified samples per missed or rare cell for its unsafe fraction "
                        f"(default {DEFAULT_REFINE_SAMPLES}; 0: the verifier's estimate only)")
    p.add_argument("--tol", type=tolerance, default=None, metavar="T",
                   help="verifier box size as a fraction of the cell size (default 1/32)")
    add_from_option(p, " or with --tol")
    p.add_argument("--out", default="compare-mc-out", metavar="DIR",
                   help="directory for compare-mc.json and compare-mc.png (default compare-mc-out)")
    p.add_argument("--json", action="store_true", help="print the JSON report instead of the summary")
    add_progress_options(p)
    p.set_defaults(run=run)
    return p


@reports_errors("compare-mc")
def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from ..montecarlo import montecarlo

    scenario = load_scenario(args.scenario)
    outdir = make_dir(args.out)
    if not scenario.free_cells():
        raise InputError("the scenario has no free cells")
    with progress_display(args, "compare-mc", err) as display:
        vres = verification(args, scenario, display=display, tol=args.tol)
        mcs = []
        for rep in range(args.repeats):
            for n in args.samples:
                update = display.stage(f"Monte Carlo N={n} seed {args.seed + rep}", "samples")
                mcs.append(montecarlo(scenario, n, args.seed + rep, progress=update))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the summary reports contradictions itself
        cmp = compare_montecarlo(vres, mcs, refine_samples=args.refine)
    cmp.to_json(outdir / "compare-mc.json", scenario_path=args.scenario)
    plot_comparison(cmp, outdir / "compare-mc.png")
    if args.json:
        out.write(json.dumps(cmp.to_dict(), indent=1, sort_keys=True, allow_nan=False) + "\n")
    else:
        out.write(summary_text(args.scenario, cmp))
        out.write(f"report:    {outdir / 'compare-mc.json'}\nfigure:    {outdir / 'compare-mc.png'}\n")
    if cmp.contradictions():
        err.write(f"vfexact compare-mc: CONTRADICTION: Monte Carlo unsafe samples in proved-safe cells "
                  f"{cmp.contradictions()}\n")
    return EXIT_OK
