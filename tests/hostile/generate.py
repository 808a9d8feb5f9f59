"""Seeded hostile scenarios and start configurations (independent of vfexact).

A map is a document of the scenario format, version 1 (numbers are exact
:class:`~decimal.Decimal` values; :func:`scenario_json` writes it as JSON text
with every digit kept).  :func:`generate_map` draws one from a seed:

* sizes from 1 x 1 to 8 x 8, also single rows and columns;
* cell size ``d`` from 1e-3 to 1e4 and ``r/d`` from 0.01 to 50 (with the ends
  and ``r = d`` exactly among the draws); sometimes 30 decimal places in ``d``;
* fields: uniform random, axis commands only, axis +- 1e-10 degrees,
  vortices (clockwise or counter-clockwise, with or without a spiral),
  opposing stripes (a command and its reverse side by side: ties on every
  completed turn), a flow with noise;
* number styles: integers, short decimals, 30 decimal places, +- 1e-10,
  values outside [0, 360) (taken modulo 360 by the format);
* layouts: open, scattered obstacles and goals, a wall with a gap, a single
  free cell, goals next to obstacles;
* ``tie`` cycles through "both", "left", "right" and ``outside`` through
  "obstacle", "exit" with the seed, so every combination is covered.

:func:`generate_starts` draws start configurations ``(x, y, theta)`` (floats,
metres and radians) in the closed free cells of a map: uniform ones, and ones
at the special places -- heading 0.0 and -0.0, the cell's command and the
command + 180 degrees converted to radians three ways (and +- 1 ulp), the
neighbours' commands, positions on borders, on vertices and 1e-12 d inside
them.  A position on a grid line is the float nearest the exact line, moved
by one ulp into the cell when that float lies outside it, so every start lies
in the closed cell it was drawn for.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from decimal import Decimal, localcontext
from fractions import Fraction
from typing import Any

import mpmath

__all__ = ["Start", "generate_map", "generate_starts", "scenario_json", "map_features"]

TIES = ("both", "left", "right")
OUTSIDES = ("obstacle", "exit")
FIELDS = ("random", "axis", "near_axis", "vortex", "opposing", "flow")
LAYOUTS = ("open", "scattered", "wall", "single_free", "goal_by_obstacle")
STYLES = ("int", "short", "d30", "eps", "wrapped")

EPS_DEG = Decimal("1e-10")  # the offset of near-axis commands
NEAR = Fraction(1, 10**12)  # starts this far (relative to d) inside a border
AXES = (0, 90, 180, 270)


@dataclass(frozen=True)
class Start:
    """A start configuration and how it was drawn (``kind`` = "position/heading")."""

    x: float
    y: float
    theta: float
    cell: tuple[int, int]  # the free cell it was drawn in (it lies in that closed cell)
    kind: str


# -- numbers -------------------------------------------------------------------------------


def _fixed(v: Decimal) -> str:
    """Decimal text without an exponent (valid JSON, every digit kept)."""
    return format(v, "f")


def _heading(rng: random.Random, nominal: float, style: str) -> Decimal:
    """A commanded heading near ``nominal`` degrees written in ``style``."""
    if style == "int":
        return Decimal(round(nominal))
    if style == "short":
        places = rng.randint(1, 3)
        return Decimal(f"{nominal:.{places}f}")
    if style == "d30":
        head = Decimal(int(math.floor(nominal * 1e6))).scaleb(-6)
        tail = Decimal(rng.randrange(1, 10**24)).scaleb(-30)
        return head + tail
    if style == "eps":
        return Decimal(round(nominal)) + rng.choice((-1, 0, 1)) * EPS_DEG
    if style == "wrapped":
        k = rng.choice((-3, -2, -1, 1, 2, 5, 1000))
        return Decimal(f"{nominal:.2f}") + 360 * k
    raise ValueError(style)


def _cell_size(rng: random.Random) -> Decimal:
    u = rng.random()
    if u < 0.3:
        d = Decimal(rng.choice(("0.001", "1", "10", "10000", "0.004", "2500", "0.3")))
    else:
        e = rng.uniform(-3, 4)
        d = Decimal(f"{10 ** e:.2g}")
        d = max(min(d, Decimal(10000)), Decimal("0.001"))
    if rng.random() < 0.1:  # 30 decimal places
        d = d + Decimal(rng.randrange(1, 10**6)).scaleb(-30)
    return d


def _turn_radius(rng: random.Random, d: Decimal) -> Decimal:
    u = rng.random()
    if u < 0.35:
        ratio = Decimal(rng.choice(("0.01", "50", "1", "0.5", "0.4", "0.99", "1.01", "2")))
    else:
        ratio = Decimal(f"{10 ** rng.uniform(-2, math.log10(50)):.3g}")
        ratio = max(min(ratio, Decimal(50)), Decimal("0.01"))
    return d * ratio


# -- fields and layouts ----------------------------------------------------------------------


def _nominal_field(rng: random.Random, field: str, nx: int, ny: int) -> dict[tuple[int, int], float]:
    """Nominal commands in degrees per cell (before the number style)."""
    out: dict[tuple[int, int], float] = {}
    if field == "vortex":
        cx, cy = rng.uniform(0, nx), rng.uniform(0, ny)
        turn = rng.choice((90.0, -90.0))
        spiral = rng.choice((0.0, 0.0, 10.0, -10.0, 30.0, -30.0))
    base = rng.choice((0.0, 90.0, 180.0, 270.0, rng.uniform(0, 360)))
    stripe_rows = rng.random() < 0.5
    for j in range(ny):
        for i in range(nx):
            if field == "random":
                v = rng.uniform(0, 360)
            elif field in ("axis", "near_axis"):
                v = float(rng.choice(AXES))
            elif field == "vortex":
                v = math.degrees(math.atan2(j + 0.5 - cy, i + 0.5 - cx)) + turn + spiral
            elif field == "opposing":
                parity = (j if stripe_rows else i) % 2
                v = base + 180.0 * parity
            elif field == "flow":
                v = base + rng.uniform(-20, 20)
            else:
                raise ValueError(field)
            out[(i, j)] = v % 360.0
    return out


def _layout(rng: random.Random, layout: str, nx: int, ny: int) -> dict[tuple[int, int], str]:
    """Obstacle ("#") and goal ("G") cells; every other cell is free."""
    cells = [(i, j) for j in range(ny) for i in range(nx)]
    kind: dict[tuple[int, int], str] = {}
    if layout == "scattered":
        p_obs = rng.uniform(0.1, 0.35)
        p_goal = rng.choice((0.0, 0.05, 0.1))
        for c in cells:
            u = rng.random()
            if u < p_obs:
                kind[c] = "#"
            elif u < p_obs + p_goal:
                kind[c] = "G"
    elif layout == "wall":
        if nx >= ny:
            col = rng.randrange(nx)
            gap = rng.randrange(ny)
            kind.update({(col, j): "#" for j in range(ny) if j != gap or ny == 1})
        else:
            row = rng.randrange(ny)
            gap = rng.randrange(nx)
            kind.update({(i, row): "#" for i in range(nx) if i != gap or nx == 1})
    elif layout == "single_free":
        free = rng.choice(cells)
        for c in cells:
            if c != free:
                kind[c] = "G" if rng.random() < 0.2 else "#"
    elif layout == "goal_by_obstacle":
        for c in cells:
            if rng.random() < 0.2:
                kind[c] = "#"
        for (i, j) in [c for c in cells if kind.get(c) == "#"]:
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)):
                n = (i + di, j + dj)
                if n in set(cells) and n not in kind and rng.random() < 0.4:
                    kind[n] = "G"
    elif layout != "open":
        raise ValueError(layout)
    if all(c in kind for c in cells):  # a map needs a free cell
        del kind[rng.choice(cells)]
    return kind


def _size(rng: random.Random, layout: str) -> tuple[int, int]:
    u = rng.random()
    if u < 0.1 or (layout == "single_free" and u < 0.3):
        return 1, 1
    if u < 0.25:
        n = rng.randint(2, 8)
        return (n, 1) if rng.random() < 0.5 else (1, n)
    return rng.randint(2, 8), rng.randint(2, 8)


def generate_map(seed: int) -> dict[str, Any]:
    """The scenario document of hostile map ``seed`` (numbers as exact Decimals)."""
    with localcontext() as ctx:
        ctx.prec = 200  # every sum and product of the draws is exact
        return _generate_map(seed)


def _generate_map(seed: int) -> dict[str, Any]:
    rng = random.Random(f"hostile-map-{seed}")
    tie = TIES[seed % 3]
    outside = OUTSIDES[(seed // 3) % 2]
    field = rng.choice(FIELDS)
    layout = rng.choice(LAYOUTS)
    if field == "axis":
        style = rng.choice(("int", "eps", "wrapped"))
    elif field == "near_axis":
        style = "eps"
    else:
        style = rng.choice(STYLES)
    nx, ny = _size(rng, layout)
    d = _cell_size(rng)
    r = _turn_radius(rng, d)
    nominal = _nominal_field(rng, field, nx, ny)
    kinds = _layout(rng, layout, nx, ny)
    rows: list[list[Any]] = []
    for j in reversed(range(ny)):  # rows[0] is the northernmost row
        row: list[Any] = []
        for i in range(nx):
            if (i, j) in kinds:
                row.append(kinds[(i, j)])
                continue
            v = nominal[(i, j)]
            cell_style = style
            if rng.random() < 0.15:  # an exact axis command anywhere
                v, cell_style = float(min(AXES, key=lambda a: abs((v - a + 180) % 360 - 180))), "int"
            row.append(_heading(rng, v, cell_style))
        rows.append(row)
    return {
        "vfexact": 1,
        "name": f"hostile-{seed}-{field}-{layout}-{style}",
        "cell_size": d,
        "turn_radius": r,
        "tie": tie,
        "outside": outside,
        "rows": rows,
    }


def map_features(doc: dict[str, Any]) -> dict[str, str]:
    """The field, layout and number style a generated map was drawn with (from its name)."""
    _, _, field, layout, style = doc["name"].split("-", 4)
    return {"field": field, "layout": layout, "style": style, "tie": doc["tie"], "outside": doc["outside"]}


def scenario_json(doc: dict[str, Any]) -> str:
    """JSON text of a scenario document; Decimal numbers are written with every digit."""

    def num(v: Any) -> str:
        if isinstance(v, Decimal):
            return _fixed(v)
        if isinstance(v, bool) or not isinstance(v, int):
            raise TypeError(f"unexpected number {v!r}")
        return str(v)

    def entry(v: Any) -> str:
        return f'"{v}"' if isinstance(v, str) else num(v)

    rows = ", ".join("[" + ", ".join(entry(v) for v in row) + "]" for row in doc["rows"])
    parts = [f'"vfexact": {doc["vfexact"]}']
    if "name" in doc:
        parts.append(f'"name": "{doc["name"]}"')
    parts += [
        f'"cell_size": {num(doc["cell_size"])}',
        f'"turn_radius": {num(doc["turn_radius"])}',
        f'"tie": "{doc["tie"]}"',
        f'"outside": "{doc["outside"]}"',
        f'"rows": [{rows}]',
    ]
    return "{" + ", ".join(parts) + "}"


# -- starts --------------------------------------------------------------------------------


def _grid(doc: dict[str, Any]):
    """(nx, ny, exact d, cell kinds or exact commands by (i, j))."""
    rows = doc["rows"]
    ny, nx = len(rows), len(rows[0])
    cells = {}
    for k, row in enumerate(rows):
        for i, v in enumerate(row):
            cells[(i, ny - 1 - k)] = v if isinstance(v, str) else Fraction(v) % 360
    return nx, ny, Fraction(doc["cell_size"]), cells


def _line(k: int, d: Fraction, inward: int, limit: Fraction) -> float:
    """The float nearest grid line ``k * d``, moved one ulp towards ``inward`` (+1 / -1) if it lies outside."""
    exact = k * d
    v = float(exact)
    if inward > 0 and Fraction(v) < exact:
        v = math.nextafter(v, math.inf)
    if inward < 0 and Fraction(v) > exact:
        v = math.nextafter(v, -math.inf)
    if Fraction(v) > limit:
        v = math.nextafter(v, -math.inf)
    return v


def _radians(q: Fraction) -> list[tuple[str, float]]:
    """``q`` degrees in radians three ways (float formula, math.radians, nearest float), each +- 1 ulp."""
    with mpmath.workdps(60):
        nearest = float(mpmath.mpf(q.numerator) / q.denominator * mpmath.pi / 180)
    base = {"mul": float(q) * math.pi / 180, "radians": math.radians(float(q)), "nearest": nearest}
    out: list[tuple[str, float]] = []
    seen: set[float] = set()
    for name, v in base.items():
        for tag, w in (("", v), ("+1ulp", math.nextafter(v, math.inf)), ("-1ulp", math.nextafter(v, -math.inf))):
            for wrap_tag, z in (("", w), ("-2pi", w - 2 * math.pi)):
                if z not in seen:
                    seen.add(z)
                    out.append((f"{name}{tag}{wrap_tag}", z))
    return out


class _CellStarts:
    """The special positions and headings of one free cell."""

    def __init__(self, doc: dict[str, Any], i: int, j: int):
        nx, ny, d, cells = _grid(doc)
        self.i, self.j, self.d = i, j, d
        W, H = nx * d, ny * d
        self.xl, self.xh = _line(i, d, +1, W), _line(i + 1, d, -1, W)
        self.yl, self.yh = _line(j, d, +1, H), _line(j + 1, d, -1, H)
        near = d * NEAR
        self.nxl, self.nxh = float(i * d + near), float((i + 1) * d - near)
        self.nyl, self.nyh = float(j * d + near), float((j + 1) * d - near)
        q = cells[(i, j)]
        self.headings: dict[str, list[tuple[str, float]]] = {
            "zero": [("0.0", 0.0), ("-0.0", -0.0)],
            "axis": [("pi", math.pi), ("-pi", -math.pi), ("pi/2", math.pi / 2), ("-pi/2", -math.pi / 2)],
            "cmd": _radians(q),
            "cmd180": _radians((q + 180) % 360),
        }
        nb: list[tuple[str, float]] = []
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            c = cells.get((i + di, j + dj))
            if isinstance(c, Fraction) and c != q:
                nb += [(f"nb{di},{dj}:{t}", v) for t, v in _radians(c)[:3]]
                nb += [(f"nb{di},{dj}+180:{t}", v) for t, v in _radians((c + 180) % 360)[:3]]
        if nb:
            self.headings["nbcmd"] = nb

    def position(self, rng: random.Random, kind: str) -> tuple[float, float]:
        lerp = lambda a, b: min(max(a + rng.random() * (b - a), a), b)  # noqa: E731
        x, y = lerp(self.xl, self.xh), lerp(self.yl, self.yh)
        if kind == "interior":
            return x, y
        if kind == "border":
            side = rng.randrange(4)
            return [(self.xl, y), (self.xh, y), (x, self.yl), (x, self.yh)][side]
        if kind == "vertex":
            return rng.choice((self.xl, self.xh)), rng.choice((self.yl, self.yh))
        if kind == "near_border":
            side = rng.randrange(4)
            return [(self.nxl, y), (self.nxh, y), (x, self.nyl), (x, self.nyh)][side]
        if kind == "near_vertex":
            return rng.choice((self.nxl, self.nxh)), rng.choice((self.nyl, self.nyh))
        raise ValueError(kind)

    def heading(self, rng: random.Random, kind: str) -> tuple[str, float]:
        if kind == "uniform":
            return "uniform", rng.uniform(-math.pi, math.pi)
        name, v = rng.choice(self.headings.get(kind) or self.headings["cmd"])
        return f"{kind}:{name}", v


POSITION_KINDS = ("interior", "border", "vertex", "near_border", "near_vertex")
POSITION_WEIGHTS = (4, 3, 1, 3, 1)
HEADING_KINDS = ("zero", "axis", "cmd", "cmd180", "nbcmd", "uniform")
HEADING_WEIGHTS = (2, 1, 4, 4, 2, 1)


def generate_starts(doc: dict[str, Any], seed: int, n: int, uniform_share: float = 0.35) -> list[Start]:
    """About ``n`` starts in the free cells of ``doc`` (at least three per free cell).

    Every free cell gets an interior start with heading 0.0, with its command
    and with its command + 180 degrees; the rest are uniform (position and
    heading, ``uniform_share`` of them) or a special position with a special
    heading, in a free cell drawn uniformly.
    """
    rng = random.Random(f"hostile-starts-{seed}")
    nx, ny, d, cells = _grid(doc)
    free = sorted(c for c, v in cells.items() if isinstance(v, Fraction))
    per_cell = {c: _CellStarts(doc, *c) for c in free}
    out: list[Start] = []

    def add(c, pos_kind, head_kind):
        cs = per_cell[c]
        x, y = cs.position(rng, pos_kind)
        name, th = cs.heading(rng, head_kind)
        out.append(Start(x, y, th, c, f"{pos_kind}/{name}"))

    for c in free:
        cs = per_cell[c]
        x, y = cs.position(rng, "interior")
        out.append(Start(x, y, 0.0, c, "interior/zero:0.0"))
        for hk in ("cmd", "cmd180"):
            add(c, "interior", hk)
    while len(out) < n:
        c = rng.choice(free)
        if rng.random() < uniform_share:
            add(c, "interior", "uniform")
        else:
            pk = rng.choices(POSITION_KINDS, POSITION_WEIGHTS)[0]
            hk = rng.choices(HEADING_KINDS, HEADING_WEIGHTS)[0]
            add(c, pk, hk)
    return out
