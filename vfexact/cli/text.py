"""Plain-text pieces of the command's summaries: the map of the grid, tables, numbers."""

from __future__ import annotations

from typing import Any, Callable, Sequence

from ..scenario import CellKind, Scenario, exact_text

__all__ = ["MAP_LEGEND", "map_rows", "render_map", "table", "num_text", "scenario_line"]

MAP_LEGEND = (
    "# obstacle, G goal, X unsafe sample found, . no unsafe sample, "
    "? no unsafe sample but some samples ran out of steps"
)


def map_rows(scenario: Scenario, char: Callable[[int, int], str]) -> list[str]:
    """The grid as text, north row first, one character per cell, without row labels.

    Obstacles are ``#``, goals ``G`` and free cell ``(i, j)`` is ``char(i, j)``.
    """
    rows = []
    for j in reversed(range(scenario.ny)):
        chars = []
        for i in range(scenario.nx):
            kind = scenario.kind(i, j)
            chars.append("#" if kind is CellKind.OBSTACLE else "G" if kind is CellKind.GOAL else char(i, j))
        rows.append("".join(chars))
    return rows


def render_map(scenario: Scenario, status: Callable[[int, int], str]) -> list[str]:
    """The grid as text, north row first, one character per cell.

    ``status(i, j)`` is the status of free cell ``(i, j)``: ``"unsafe"``
    (drawn ``X``), ``"undecided"`` (``?``) or anything else (``.``).
    Obstacles are ``#`` and goals ``G``.  Each line starts with its row
    index ``j``.
    """

    def char(i: int, j: int) -> str:
        s = status(i, j)
        return "X" if s == "unsafe" else "?" if s == "undecided" else "."

    width = len(str(scenario.ny - 1))
    return [f"{j:>{width}} {row}" for j, row in zip(reversed(range(scenario.ny)), map_rows(scenario, char))]


def table(headers: Sequence[str], rows: Sequence[Sequence[str]], right: set[int]) -> list[str]:
    """A text table: a header line, a rule, one line per row; columns in ``right`` right-aligned."""
    widths = [len(h) for h in headers]
    for row in rows:
        widths = [max(w, len(c)) for w, c in zip(widths, row)]

    def line(cells: Sequence[str]) -> str:
        parts = [c.rjust(w) if k in right else c.ljust(w) for k, (c, w) in enumerate(zip(cells, widths))]
        return "  ".join(parts).rstrip()

    return [line(headers), line(["-" * w for w in widths])] + [line(r) for r in rows]


def num_text(v: Any) -> str:
    """A number with at most 6 decimals, trailing zeros dropped (``-0`` as ``0``)."""
    f = float(v)
    text = f"{f:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def scenario_line(path: str, sc: Scenario) -> str:
    """``scenario:  PATH (NAME): NX x NY cells, d = .. m, r = .. m, tie = .., outside = ..``."""
    name = f" ({sc.name})" if sc.name else ""
    return (f"scenario:  {path}{name}: {sc.nx} x {sc.ny} cells, d = {exact_text(sc.d)} m, "
            f"r = {exact_text(sc.r)} m, tie = {sc.tie.value}, outside = {sc.outside.value}")
