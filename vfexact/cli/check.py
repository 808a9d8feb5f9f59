"""``vfexact check``: re-check a certificate written by ``verify --out``, independently of the verifier."""

from __future__ import annotations

import argparse
from typing import TextIO

__all__ = ["add_cli", "run"]


def add_cli(sub) -> argparse.ArgumentParser:
    """Register ``check`` on an argparse subparsers object; return its parser."""
    chk = sub.add_parser(
        "check",
        help="re-check a certificate written by verify, independently of the verifier",
        description="Re-check every claim of DIR/certificate.json (docs/certificate.md) with the independent "
                    "checker: exit 0 when every claim is confirmed, 1 when one is rejected, 2 on bad input.",
    )
    chk.add_argument("certificate", metavar="CERTIFICATE", help="certificate.json written by vfexact verify --out")
    chk.add_argument("--scenario", metavar="FILE", default=None,
                     help="refuse the certificate unless it is for this scenario")
    chk.set_defaults(run=run)
    return chk


def run(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    # the checker reports its own errors (exit 2, one line naming the file)
    from ..check import check

    return check(args.certificate, args.scenario, out=out, err=err)
