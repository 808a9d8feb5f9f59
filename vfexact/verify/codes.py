"""The codes the verifier shares between its parts: border sides, edge targets, verdicts."""

from __future__ import annotations

from fractions import Fraction

from .. import engine as E
from ..geometry import Side

SIDES = E.SIDES
SIDE_INDEX = E.SIDE_INDEX

# target codes of an edge
T_UNSAFE, T_SAFE, T_UNKNOWN, T_RECT2, T_RECT1 = 0, 1, 2, 3, 4
#: the group of an edge that may touch the obstacle at a vertex
GROUP_VERTEX = 3

# verdict codes (the values of vfexact.verdicts.Verdict) and their labels
_UNSAFE, _SAFE, _UNDECIDED = 0, 1, 2
VERDICTS = ("unsafe", "safe", "undecided")

# exact (sin, cos) of the headings on the axes, degrees
_AXIS_SINCOS = {Fraction(0): (0, 1), Fraction(90): (1, 0), Fraction(180): (0, -1), Fraction(270): (-1, 0)}
# the heading (degrees) of a perpendicular exit through each side
_AXIS_OUT = {Side.E: Fraction(0), Side.N: Fraction(90), Side.W: Fraction(180), Side.S: Fraction(270)}
