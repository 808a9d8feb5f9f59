"""Write examples/smooth-20x20.json: a smooth 20 x 20 vector field around a goal.

Run from anywhere: ``python examples/make_smooth.py`` rewrites the file next
to this script; ``python examples/make_smooth.py --check`` exits 1 if the file
differs from what this script writes (2, with one line naming it, if it is
missing or cannot be read).  The output depends only on this
script (no randomness, headings rounded to one decimal place).

The field: at the centre p of each free cell the commanded heading is the
direction of

    u(p) = rotate(unit(g - p), SWIRL) + sum over obstacle cells o of K (p - o) / |p - o|^3

where g is the centre of the 2 x 2 goal block: the aircraft is drawn towards
the goal along a gentle spiral and pushed away from the obstacle cells.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

NX = NY = 20
CELL_SIZE = 10  # metres
TURN_RADIUS = 18  # metres
GOALS = [(13, 12), (14, 12), (13, 13), (14, 13)]  # cells (i, j)
GOAL_CENTRE = (140.0, 130.0)  # metres: the common corner of the goal cells
OBSTACLES = [(6, 8), (7, 8), (6, 9), (7, 9), (7, 10), (12, 4), (12, 5)]
SWIRL = 10.0  # degrees, counter-clockwise
K = 150.0  # strength of the push away from obstacle cells, m^2

OUT = Path(__file__).with_name("smooth-20x20.json")


def heading_deg(i: int, j: int) -> str:
    """Commanded heading of free cell (i, j), in degrees, as decimal text with one decimal place."""
    px, py = (i + 0.5) * CELL_SIZE, (j + 0.5) * CELL_SIZE
    gx, gy = GOAL_CENTRE
    to_goal = math.atan2(gy - py, gx - px) + math.radians(SWIRL)
    ux, uy = math.cos(to_goal), math.sin(to_goal)
    for oi, oj in OBSTACLES:
        ox, oy = (oi + 0.5) * CELL_SIZE, (oj + 0.5) * CELL_SIZE
        dx, dy = px - ox, py - oy
        dist = math.hypot(dx, dy)
        ux += K * dx / dist**3
        uy += K * dy / dist**3
    tenths = round(math.degrees(math.atan2(uy, ux)) * 10) % 3600
    return f"{tenths // 10}.{tenths % 10}"


def cell_text(i: int, j: int) -> str:
    if (i, j) in GOALS:
        return '"G"'
    if (i, j) in OBSTACLES:
        return '"#"'
    return heading_deg(i, j)


def scenario_text() -> str:
    """The file's text: rows listed north to south, west to east, one row per line."""
    rows = []
    for j in reversed(range(NY)):
        rows.append("    [" + ", ".join(cell_text(i, j) for i in range(NX)) + "]")
    return (
        "{\n"
        '  "vfexact": 1,\n'
        '  "name": "smooth-20x20",\n'
        f'  "cell_size": {CELL_SIZE},\n'
        f'  "turn_radius": {TURN_RADIUS},\n'
        '  "tie": "both",\n'
        '  "outside": "obstacle",\n'
        '  "rows": [\n' + ",\n".join(rows) + "\n  ]\n"
        "}\n"
    )


def main(argv: list[str]) -> int:
    text = scenario_text()
    if argv == ["--check"]:
        try:
            current = OUT.read_text(encoding="utf-8")  # missing or unreadable: one line, exit status 2
        except UnicodeDecodeError:
            current = None  # not UTF-8 text: it differs
        if current != text:
            print(f"{OUT} differs from what {Path(__file__).name} writes; run it to regenerate", file=sys.stderr)
            return 1
        return 0
    if argv:
        print("usage: python examples/make_smooth.py [--check]", file=sys.stderr)
        return 2
    OUT.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    from vfexact.script_errors import run_main

    raise SystemExit(run_main(lambda argv: main(sys.argv[1:] if argv is None else list(argv))))
