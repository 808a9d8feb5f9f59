"""The arithmetic interface the generated kernels are written against.

A kernel is a plain function ``f(ops, d, r, tc, s, th)``; every constant in
it is ``ops.rational(p, q)`` or ``ops.pi``, every elementary function is
``ops.sin`` etc.  A backend decides how numbers are represented and how
constants are enclosed.  Comparisons that select a piece go through
:meth:`Ops.lt`, :meth:`Ops.gt0`, :meth:`Ops.ge0`, which return a
:class:`~vfexact.arith.tri.Tri` on rigorous backends.
"""

from __future__ import annotations

import contextlib
from fractions import Fraction
from typing import Any, Iterator

__all__ = ["Ops"]


class Ops:
    """Common interface of the arithmetic backends (see module docstring).

    Subclasses implement the elementary operations.  ``rigorous`` is True for
    backends whose values are enclosures with outward rounding and whose
    comparisons are three-valued.
    """

    name = "abstract"
    rigorous = False

    # -- scoping -----------------------------------------------------------
    @contextlib.contextmanager
    def scope(self) -> Iterator["Ops"]:
        """Context in which this backend's values may be created and combined.

        Rigorous backends set their working precision here and restore the
        previous one on exit (also on an exception); the float backend does
        nothing.
        """
        yield self

    # -- numbers -----------------------------------------------------------
    def rational(self, p: int, q: int) -> Any:  # pragma: no cover - interface
        raise NotImplementedError

    def value(self, x: Any) -> Any:  # pragma: no cover - interface
        """Convert an input number (int, float, Fraction, or a value of this backend)."""
        raise NotImplementedError

    def radians(self, deg: Fraction | int) -> Any:
        """Enclosure of ``deg`` degrees (exact rational) in radians."""
        q = Fraction(deg)
        return self.rational(q.numerator, q.denominator * 180) * self.pi

    def sqr(self, x: Any) -> Any:
        return x * x

    def pow_int(self, x: Any, n: int) -> Any:
        out = x
        for _ in range(n - 1):
            out = out * x
        return out
