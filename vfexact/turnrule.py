"""The controller's turn rule and the reflection of a chord, on exact headings (docs/model.md).

In a free cell with command ``θc`` the heading error is ``e = wrap(θc − θ)`` in ``(−180°, 180°]``:
``e = 0`` flies straight, ``0 < e < 180°`` turns left, ``−180° < e < 0`` turns right, and
``e = 180°`` exactly is a tie that the scenario's ``tie`` setting resolves (``"both"``: either
turn may happen).  A turn that returns to the side it entered by (a chord) leaves with the
entry heading reflected in that side's line.

This module is where these rules are written, on exact headings (``Fraction`` degrees); the
simulator, the cell maps, the vectorised engines and the verifier take them from here.  Numeric
headings are decided by each engine's own arithmetic (floats, intervals), which must agree with
these rules wherever it decides at all.

Turns are given as ``sigma``: ``+1`` left (counter-clockwise), ``−1`` right, ``0`` straight.
"""

from __future__ import annotations

from fractions import Fraction

from .geometry import Side
from .scenario import Tie

__all__ = ["LEFT", "RIGHT", "STRAIGHT", "CHORD_DIRECTION", "heading_error_deg", "is_tie", "reflect_deg", "tie_sigmas",
           "turn_sigmas"]

LEFT, RIGHT, STRAIGHT = 1, -1, 0


def heading_error_deg(theta_c: Fraction, heading: Fraction) -> Fraction:
    """``wrap(theta_c − heading)`` in ``(−180, 180]`` degrees, exactly."""
    e = (Fraction(theta_c) - Fraction(heading)) % 360
    return e - 360 if e > 180 else e


def is_tie(theta_c: Fraction, heading: Fraction) -> bool:
    """The heading error is exactly 180 degrees."""
    return heading_error_deg(theta_c, heading) == 180


def tie_sigmas(tie: Tie | str) -> tuple[int, ...]:
    """The turns a tie takes under the scenario's ``tie`` setting."""
    tie = Tie(tie)
    if tie is Tie.LEFT:
        return (LEFT,)
    if tie is Tie.RIGHT:
        return (RIGHT,)
    return (LEFT, RIGHT)


def turn_sigmas(theta_c: Fraction, heading: Fraction, tie: Tie | str) -> tuple[int, ...]:
    """The continuations of an exact ``heading`` under command ``theta_c``: ``(STRAIGHT,)``, one
    turn, or the tie's turns."""
    e = heading_error_deg(theta_c, heading)
    if e == 0:
        return (STRAIGHT,)
    if e == 180:
        return tie_sigmas(tie)
    return (LEFT,) if e > 0 else (RIGHT,)


def reflect_deg(heading: Fraction, horizontal_line: bool) -> Fraction:
    """``heading`` reflected in a horizontal (``−θ``) or vertical (``180 − θ``) grid line, in
    ``[0, 360)`` degrees: the exit heading of a chord back through that line."""
    q = Fraction(heading)
    return (-q if horizontal_line else 180 - q) % 360


#: per entry side, (left turn, right turn): +1 if a chord back through that side leaves it at a
#: larger position ``s`` along the side than it entered (docs/model.md, "Border coordinates"), else
#: -1.  Entering across S heading north, a left turn bends west, to smaller ``s``; the other sides
#: follow by rotation (``s`` runs east on S and N, north on W and E).
CHORD_DIRECTION = {Side.S: (-1, 1), Side.N: (1, -1), Side.W: (1, -1), Side.E: (-1, 1)}
