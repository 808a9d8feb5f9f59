"""Grid geometry shared by every part of vfexact: sides, directed borders, border coordinates.

Conventions (docs/model.md, "Border coordinates"):

* A **directed border** is ``(i, j, side)``: the cell ``(i, j)`` the vehicle
  moves *into*, and the side of that cell the border lies on.  Entering cell
  ``(i, j)`` from the south is ``(i, j, Side.S)``; leaving cell ``(i, j)``
  through its east side is entering ``(i + 1, j)`` through ``Side.W``.
  A directed border whose cell is outside the map (or an obstacle) is a
  border *into* restricted airspace.
* The position along a border is ``s`` in ``[0, d]``, measured from the
  border's west end (horizontal borders, sides S and N) or south end (vertical
  borders, sides W and E).
* The heading on a directed border points into the cell.  It is given in
  degrees (or radians) on a fixed open half circle per side, with no
  wrap-around inside it:

  ======  ===================  ==========================
  side    heading range (deg)  the vehicle moves
  ======  ===================  ==========================
  ``S``   (0, 180)             north, into the cell
  ``W``   (-90, 90)            east, into the cell
  ``N``   (180, 360)           south, into the cell
  ``E``   (90, 270)            west, into the cell
  ======  ===================  ==========================
"""

from __future__ import annotations

import enum
from fractions import Fraction

__all__ = ["Side", "HEADING_RANGE_DEG", "normalise_on_side", "border_xy", "neighbour"]


class Side(enum.Enum):
    """A side of a cell: west, south, east, north."""

    W = "W"
    S = "S"
    E = "E"
    N = "N"

    @property
    def opposite(self) -> "Side":
        return _OPPOSITE[self]

    @property
    def horizontal(self) -> bool:
        """True for the south and north sides (borders along x)."""
        return self in (Side.S, Side.N)

    @property
    def outward(self) -> tuple[int, int]:
        """The unit step ``(di, dj)`` from a cell to its neighbour across this side."""
        return _OUTWARD[self]


_OPPOSITE = {Side.W: Side.E, Side.E: Side.W, Side.S: Side.N, Side.N: Side.S}
_OUTWARD = {Side.W: (-1, 0), Side.E: (1, 0), Side.S: (0, -1), Side.N: (0, 1)}

#: Open heading interval (degrees, low, high) pointing into a cell across each side.
HEADING_RANGE_DEG: dict[Side, tuple[int, int]] = {
    Side.S: (0, 180),
    Side.W: (-90, 90),
    Side.N: (180, 360),
    Side.E: (90, 270),
}


def normalise_on_side(side: Side, theta_deg: Fraction | float) -> Fraction | float:
    """Represent a heading (degrees) in the half circle of entry side ``side``.

    The result lies in ``[low, low + 360)`` shifted so that headings pointing
    into the cell fall in ``HEADING_RANGE_DEG[side]``.
    """
    low, _ = HEADING_RANGE_DEG[side]
    return (theta_deg - low) % 360 + low


def border_xy(i: int, j: int, side: Side, s, d):
    """Position ``(x, y)`` of border coordinate ``s`` on side ``side`` of cell ``(i, j)``."""
    x0, y0 = i * d, j * d
    if side is Side.S:
        return (x0 + s, y0)
    if side is Side.N:
        return (x0 + s, y0 + d)
    if side is Side.W:
        return (x0, y0 + s)
    return (x0 + d, y0 + s)


def neighbour(i: int, j: int, side: Side) -> tuple[int, int]:
    """The cell across side ``side`` of cell ``(i, j)`` (may be outside the map)."""
    di, dj = side.outward
    return (i + di, j + dj)
