"""Certified interval backend on ``mpmath.iv`` (outward rounding).

Every value is an ``mpmath.iv.mpf`` interval guaranteed to contain the exact
real number the expression denotes (given inputs that contain the true
inputs).  Constants are enclosed from exact rationals (``ops.rational``) and
``iv.pi``.  ``iv`` has no ``asin``/``acos``; they are computed as
``atan2(x, sqrt((1-x)(1+x)))`` and ``atan2(sqrt((1-x)(1+x)), x)`` with
mpmath's rigorous interval ``atan2`` and ``sqrt``.

Domain clamping: ``sqrt`` intersects its argument with ``[0, inf)`` and
``asin``/``acos`` with ``[-1, 1]``.  This keeps the enclosure valid whenever
the true argument lies in the domain (which the kernels guarantee wherever the
result is used); if the intersection is empty the result is the whole real
line, which no comparison can decide.

Safety margin: mpmath's interval ``atan2`` was observed to round its lower
bound the wrong way by up to about one unit in the last place (a test in
``tests/test_arith.py`` keeps the example), so the results of ``sin``,
``cos``, ``atan``, ``atan2``, ``asin`` and ``acos`` are widened outward by
``8 * 2**-prec`` relative (plus ``2**-(3 prec)`` absolute) before use.

Precision: ``IntervalOps(prec=bits)``.  Computations must run inside
``with ops.scope():``, which sets ``iv.prec`` and restores the previous value
on exit, also on an exception.  Nothing else changes global precision.
"""

from __future__ import annotations

import contextlib
from fractions import Fraction
from typing import Any, Iterator

from mpmath import iv, mp as _mp, mpf as _mpf

from ._base import Ops
from .tri import Tri, tri

__all__ = ["IntervalOps", "INTERVAL", "interval_precision"]

_NINF = _mpf("-inf")


def _endpoints(x):
    """Exact endpoints of an ``iv.mpf`` as ``mpmath.mpf`` (no rounding)."""
    lo, hi = x._mpi_
    return _mp.make_mpf(lo), _mp.make_mpf(hi)


@contextlib.contextmanager
def interval_precision(prec: int) -> Iterator[None]:
    """Set ``mpmath.iv.prec`` to ``prec`` bits for the block, then restore it."""
    old = iv.prec
    iv.prec = prec
    try:
        yield
    finally:
        iv.prec = old


class IntervalOps(Ops):
    """Rigorous interval arithmetic with ``mpmath.iv`` at ``prec`` bits."""

    name = "interval"
    rigorous = True

    def __init__(self, prec: int = 113):
        if prec < 53:
            raise ValueError("interval precision must be at least 53 bits")
        self.prec = int(prec)

    def __repr__(self) -> str:
        return f"IntervalOps(prec={self.prec})"

    @contextlib.contextmanager
    def scope(self) -> Iterator["IntervalOps"]:
        with interval_precision(self.prec):
            yield self

    @property
    def pi(self):
        return iv.pi

    def rational(self, p: int, q: int):
        return iv.mpf(p) / iv.mpf(q)

    def value(self, x: Any):
        if isinstance(x, Fraction):
            return iv.mpf(x.numerator) / iv.mpf(x.denominator)
        if isinstance(x, (int, float)):
            return iv.mpf(x)
        if isinstance(x, iv.mpf):
            return x
        if isinstance(x, tuple) and len(x) == 2:
            return iv.mpf([x[0], x[1]])
        return iv.mpf(x)

    def sqr(self, x):
        return x**2

    def pow_int(self, x, n: int):
        return x**n

    def _widen(self, y):
        a, b = _endpoints(y)
        if a == _NINF or b == -_NINF:
            return y
        mag = max(abs(a), abs(b))
        w = iv.mpf(mag) * iv.ldexp(iv.mpf(1), 3 - self.prec) + iv.ldexp(iv.mpf(1), -3 * self.prec)
        wb = _endpoints(w)[1]
        return y + iv.mpf([-wb, wb])

    def sin(self, x):
        return self._widen(iv.sin(x))

    def cos(self, x):
        return self._widen(iv.cos(x))

    def _clamp(self, x, lo, hi):
        a, b = _endpoints(x)
        if lo is not None and a < lo:
            a = _mpf(lo)
        if hi is not None and b > hi:
            b = _mpf(hi)
        if a > b:
            return iv.mpf(["-inf", "inf"])
        return iv.mpf([a, b])

    def sqrt(self, x):
        x = self._clamp(x, 0, None)
        if _endpoints(x)[0] == _NINF:
            return x
        return iv.sqrt(x)

    def _cos_of_asin(self, x):
        one = iv.mpf(1)
        return iv.sqrt(self._clamp((one - x) * (one + x), 0, None))

    def asin(self, x):
        x = self._clamp(x, -1, 1)
        if _endpoints(x)[0] == _NINF:
            return x
        return self._widen(iv.atan2(x, self._cos_of_asin(x)))

    def acos(self, x):
        x = self._clamp(x, -1, 1)
        if _endpoints(x)[0] == _NINF:
            return x
        return self._widen(iv.atan2(self._cos_of_asin(x), x))

    def atan(self, x):
        return self._widen(iv.atan2(x, iv.mpf(1)))

    def atan2(self, y, x):
        return self._widen(iv.atan2(y, x))

    # -- three-valued predicates ---------------------------------------------
    def gt0(self, x) -> Tri:
        return tri(x > 0)

    def ge0(self, x) -> Tri:
        return tri(x >= 0)

    def lt(self, a, b) -> Tri:
        return tri(a < b)

    # -- inspection ------------------------------------------------------------
    def bounds(self, x) -> tuple:
        """``(lower, upper)`` as mpmath ``mpf`` numbers (exact endpoints)."""
        return _endpoints(self.value(x))

    def mid(self, x) -> float:
        a, b = _endpoints(self.value(x))
        return float((a + b) / 2)

    def width(self, x):
        """Upper bound of the width ``upper - lower`` (an mpf)."""
        a, b = _endpoints(self.value(x))
        return b - a

    def contains(self, x, v) -> bool:
        """True if the enclosure ``x`` contains the real number ``v`` (mpf, int or Fraction), exactly."""
        a, b = _endpoints(self.value(x))
        if isinstance(v, Fraction):
            return a * v.denominator <= v.numerator <= b * v.denominator
        return a <= v <= b


INTERVAL = IntervalOps()
