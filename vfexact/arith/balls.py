"""Optional certified backend on python-flint ``arb`` balls.

Same contract as :mod:`vfexact.arith.intervals` (enclosures, three-valued
comparisons, domain clamping of ``sqrt``/``asin``/``acos``), usually several
times faster.  Importing this module requires python-flint; use
:func:`available` to test.  Precision is ``BallOps(prec=bits)`` and is set
for the block by ``with ops.scope():`` (``flint.ctx.workprec``), which
restores it on exit.  Constants are built from exact integers
(``arb(p) / q``), never from a binary float such as ``arb(0.1)``.
"""

from __future__ import annotations

import contextlib
from fractions import Fraction
from typing import Any, Iterator

import flint
from flint import arb

from ._base import Ops
from .tri import Tri

__all__ = ["BallOps", "available"]


def available() -> bool:
    """True (this module imports only when python-flint is installed)."""
    return True


class BallOps(Ops):
    """Rigorous ball arithmetic with python-flint ``arb`` at ``prec`` bits."""

    name = "ball"
    rigorous = True

    def __init__(self, prec: int = 113):
        if prec < 53:
            raise ValueError("ball precision must be at least 53 bits")
        self.prec = int(prec)

    def __repr__(self) -> str:
        return f"BallOps(prec={self.prec})"

    @contextlib.contextmanager
    def scope(self) -> Iterator["BallOps"]:
        with flint.ctx.workprec(self.prec):
            yield self

    @property
    def pi(self):
        return arb.pi()

    def rational(self, p: int, q: int):
        return arb(p) / q

    def value(self, x: Any):
        if isinstance(x, Fraction):
            return arb(x.numerator) / x.denominator
        if isinstance(x, arb):
            return x
        if isinstance(x, (int, float)):
            return arb(x)
        raise TypeError(f"cannot convert {x!r} to a ball")

    # ``arb ** int`` goes through the real power and gives nan for balls that
    # contain negative numbers, so integer powers use the base class's
    # repeated multiplication (a valid, slightly wider enclosure).

    def _clamp(self, x, lo, hi):
        a, b = x.lower(), x.upper()
        if lo is not None and a < lo:
            a = arb(lo)
        if hi is not None and b > hi:
            b = arb(hi)
        if a > b:
            return arb("nan")
        return a.union(b)

    def sin(self, x):
        return x.sin()

    def cos(self, x):
        return x.cos()

    def sqrt(self, x):
        return self._clamp(x, 0, None).sqrt()

    def asin(self, x):
        return self._clamp(x, -1, 1).asin()

    def acos(self, x):
        return self._clamp(x, -1, 1).acos()

    def atan(self, x):
        return x.atan()

    def atan2(self, y, x):
        return arb.atan2(y, x)

    def gt0(self, x) -> Tri:
        if x > 0:
            return Tri.YES
        if x <= 0:
            return Tri.NO
        return Tri.UNKNOWN

    def ge0(self, x) -> Tri:
        if x >= 0:
            return Tri.YES
        if x < 0:
            return Tri.NO
        return Tri.UNKNOWN

    def lt(self, a, b) -> Tri:
        if a < b:
            return Tri.YES
        if a >= b:
            return Tri.NO
        return Tri.UNKNOWN

    def bounds(self, x):
        return x.lower(), x.upper()

    def mid(self, x) -> float:
        return float(x.mid())

    def width(self, x):
        return 2 * x.rad()
