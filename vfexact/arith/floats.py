"""Float backend: numpy float64 arrays, vectorised, not rigorous.

Values are ``numpy.ndarray`` (0-d for scalars); comparisons return numpy
boolean arrays.  Results are ordinary rounded floats with no error bound:
use this backend for speed (sampling, plotting, simulation cross-checks),
never to decide a verdict.  Square roots and inverse sines/cosines clip
their arguments to the mathematical domain (``sqrt(max(x, 0))``,
``asin(clip(x, -1, 1))``), because the kernels only call them where the true
argument is in the domain and rounding may push it just outside.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from ._base import Ops

__all__ = ["FloatOps", "FLOAT"]


class FloatOps(Ops):
    """numpy float64 arithmetic (see module docstring)."""

    name = "float"
    rigorous = False
    pi = np.float64(np.pi)

    def rational(self, p: int, q: int) -> np.float64:
        return np.float64(Fraction(p, q))

    def value(self, x: Any) -> np.ndarray:
        if isinstance(x, Fraction):
            return np.asarray(float(x))
        return np.asarray(x, dtype=np.float64)

    def sin(self, x):
        return np.sin(x)

    def cos(self, x):
        return np.cos(x)

    def sqrt(self, x):
        return np.sqrt(np.maximum(x, 0.0))

    def asin(self, x):
        return np.arcsin(np.clip(x, -1.0, 1.0))

    def acos(self, x):
        return np.arccos(np.clip(x, -1.0, 1.0))

    def atan(self, x):
        return np.arctan(x)

    def atan2(self, y, x):
        return np.arctan2(y, x)

    # -- predicates (numpy bool arrays) -------------------------------------
    def gt0(self, x):
        return np.asarray(x) > 0

    def ge0(self, x):
        return np.asarray(x) >= 0

    def lt(self, a, b):
        return np.asarray(a) < np.asarray(b)

    def mid(self, x) -> np.ndarray:
        return np.asarray(x, dtype=np.float64)


FLOAT = FloatOps()
