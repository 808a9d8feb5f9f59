"""Optional certified backend on python-flint ``arb`` balls.

Same contract as :mod:`vfexact.arith.intervals` (enclosures, three-valued
comparisons, domain clamping of ``sqrt``/``asin``/``acos``), about eight times
faster.  Importing this module requires python-flint; use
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
from mpmath import libmp as _libmp, mp as _mp, mpf as _mpf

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

    # Domain edges: ``arb`` returns nan for ``sqrt`` of a ball reaching below 0
    # and for ``asin``/``acos`` of a ball reaching +-1 (the derivative is
    # infinite there).  The kernels only use these where the true argument is
    # in the domain, so the argument can be intersected with the domain: the
    # functions are monotone, and the result is the union of their values at
    # (balls around) the ends of the intersection.  Where an end cannot be
    # placed the result stays nan (undecided), never a narrower wrong ball.

    def sin(self, x):
        return x.sin()

    def cos(self, x):
        return x.cos()

    def sqrt(self, x):
        y = x.sqrt()
        if y.is_finite():
            return y
        hi = x.upper()
        if hi > 0:
            return arb(0).union(hi.sqrt())
        return arb("nan")

    def _arc_ends(self, x):
        """Arguments for the ends of asin/acos over ``x`` intersected with [-1, 1]: balls
        around the ends of ``x``, the domain ends (ints), or None where undecidable."""
        lo, hi = x.lower(), x.upper()
        a = -1 if lo <= -1 else (lo if lo < 1 else None)
        b = 1 if hi >= 1 else (hi if hi > -1 else None)
        return a, b

    def asin(self, x):
        y = x.asin()
        if y.is_finite():
            return y
        a, b = self._arc_ends(x)
        if a is None or b is None:
            return arb("nan")
        return arb(a).asin().union(arb(b).asin())

    def acos(self, x):
        y = x.acos()
        if y.is_finite():
            return y
        a, b = self._arc_ends(x)
        if a is None or b is None:
            return arb("nan")
        return arb(a).acos().union(arb(b).acos())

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

    def bounds(self, x) -> tuple:
        """``(lower, upper)`` as mpmath ``mpf`` numbers, exactly (the same form as
        :meth:`IntervalOps.bounds <vfexact.arith.intervals.IntervalOps.bounds>`).

        Computed exactly as ``mid -+ rad`` (no rounding); a non-finite ball
        (``nan``, or an infinite radius) gives ``(-inf, inf)``.
        """
        x = self.value(x)
        if not x.is_finite():
            return _mpf("-inf"), _mpf("inf")
        m, r = _arb_to_raw(x.mid()), _arb_to_raw(x.rad())
        # prec=0: exact addition in mpmath's libmp (no rounding at all)
        return _mp.make_mpf(_libmp.mpf_sub(m, r, 0)), _mp.make_mpf(_libmp.mpf_add(m, r, 0))

    def contains(self, x, v) -> bool:
        """True if the ball ``x`` contains the real number ``v`` (mpf, int or Fraction), exactly."""
        a, b = self.bounds(x)
        if isinstance(v, Fraction):
            return a * v.denominator <= v.numerator <= b * v.denominator
        return a <= v <= b

    def mid(self, x) -> float:
        return float(self.value(x).mid())

    def width(self, x):
        return 2 * self.value(x).rad()


def _arb_to_raw(p):
    """Exact value of an arb with zero radius (``mid()``/``rad()``) as a raw mpmath mpf tuple."""
    man, exp = p.mid().man_exp()
    return _libmp.from_man_exp(int(man), int(exp))  # prec=None: no rounding
