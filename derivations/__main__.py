"""``python -m derivations [--check] [--root DIR]``: write or check the generated files."""

from __future__ import annotations

import argparse
import difflib
import os
import sys


def main(argv: list[str] | None = None) -> int:
    """Write the generated files under ``--root`` (default: the repository), or with
    ``--check`` compare them and exit 1 with a unified diff when they are stale."""
    parser = argparse.ArgumentParser(prog="python -m derivations", description=__doc__)
    parser.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 if stale")
    parser.add_argument("--root", default=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    args = parser.parse_args(argv)
    try:
        from .codegen import generate_files
    except ModuleNotFoundError as exc:
        if exc.name != "sympy":
            raise
        print("python -m derivations needs sympy, an optional dependency of vfexact: "
              "python -m pip install '.[derivations]'", file=sys.stderr)
        return 2
    files = generate_files()
    stale = False
    for rel, text in sorted(files.items()):
        path = os.path.join(args.root, rel)
        if args.check:
            try:
                with open(path, encoding="utf-8") as fh:
                    old = fh.read()
            except FileNotFoundError:
                old = ""
            if old != text:
                stale = True
                sys.stdout.writelines(
                    difflib.unified_diff(old.splitlines(True), text.splitlines(True), f"a/{rel}", f"b/{rel}")
                )
        else:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
    if args.check and stale:
        print("generated files are stale: run python -m derivations", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
