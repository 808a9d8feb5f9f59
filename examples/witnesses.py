"""Print the witness trajectory of every unsafe cell in a ``vfexact verify`` report.

Run from the repository root, after ``vfexact verify SCENARIO --out DIR``:

    python examples/witnesses.py DIR/report.json

One line per unsafe cell: the witness configuration (metres, degrees), how
many cell borders its trajectory crosses before it reaches the obstacle, and
the cells it passes through with the path type in each (S, L, R, LS, RS).
Each witness was re-checked by the 50-digit reference simulator when the
report was written; the report says so in ``confirmed_by_simulation``.
"""

from __future__ import annotations

import argparse
import json
import sys


def witness_lines(doc: dict) -> list[str]:
    s = doc["summary"]
    lines = [
        f"unsafe cells: {s['unsafe']} of {s['free_cells']} free ({s['safe']} proved safe, {s['undecided']} undecided)",
        "",
        "cell     witness x, y (m), heading (deg)   confirmed  borders  path: cell type, ... to the obstacle",
    ]
    for c in doc["cells"]:
        w = c["witness"]
        if c["status"] != "unsafe" or w is None:
            continue
        pieces = w["trajectory"]
        path = " | ".join(f"({p['cell'][0]},{p['cell'][1]}) {p['type']}" for p in pieces)
        start = f"{w['x']:7.3f}, {w['y']:7.3f}, {float(w['theta_deg']):8.3f}"
        lines.append(
            f"({c['i']}, {c['j']})   {start}          {'yes' if w['confirmed_by_simulation'] else 'no ':3}"
            f"        {len(pieces) - 1:2d}     {path}  -> {w['outcome']}"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("report", help="report.json written by vfexact verify")
    args = ap.parse_args(argv)
    print("\n".join(witness_lines(read_report(args.report))))
    return 0


def read_report(path: str) -> dict:
    """The report at ``path``; an :class:`InputError` naming the file if it is not a ``vfexact verify`` report."""
    from vfexact.errors import InputError
    from vfexact.verify import SCHEMA

    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a vfexact verify report (not UTF-8 text)") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not a vfexact verify report (not JSON: {exc.msg}, line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(f"{path}: not a vfexact verify report (schema {found!r}, expected {SCHEMA!r}; "
                         "write one with: vfexact verify SCENARIO --out DIR)")
    return doc


if __name__ == "__main__":
    from vfexact.script_errors import run_main

    sys.exit(run_main(main))
