"""Unsafe fractions of cells from samples, with Clopper–Pearson bounds."""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np


class UnsafeFraction(NamedTuple):
    """A cell's sampled unsafe fraction: ``estimate`` and the Clopper–Pearson bounds ``low``, ``high``.

    A tuple, so ``est, lo, hi = result.unsafe_fraction(i, j)`` keeps working."""

    estimate: float
    low: float
    high: float

    def __repr__(self) -> str:
        return f"UnsafeFraction(estimate={self.estimate:.4g}, low={self.low:.4g}, high={self.high:.4g})"


#: relative widening of the Clopper–Pearson quantiles, far above the error of ``scipy.special.betaincinv``
_CP_WIDEN = 1e-12


def _beta_quantile(a: int, b: int, q: float) -> float:
    from scipy.special import betaincinv

    return float(betaincinv(a, b, q))


@functools.lru_cache(maxsize=4096)
def clopper_pearson(k: int, n: int, confidence: float) -> tuple[float, float]:
    """Two-sided Clopper–Pearson interval for ``k`` successes in ``n`` trials (rounded outward).

    The lower end is the ``(1 - confidence) / 2`` quantile of Beta(k, n - k + 1), the upper end the
    ``(1 + confidence) / 2`` quantile of Beta(k + 1, n - k) (``scipy.special.betaincinv``), each
    widened by a relative ``1e-12``; an upper end above 1/2 is computed as one minus the lower end
    for ``n - k`` (the interval's symmetry), so that the widening is relative to its distance from 1."""
    if n == 0:
        return (0.0, 1.0)
    alpha2 = (1 - confidence) / 2
    lower = 0.0 if k == 0 else _beta_quantile(k, n - k + 1, alpha2) * (1 - _CP_WIDEN)
    if k == n:
        upper = 1.0
    else:
        upper = _beta_quantile(k + 1, n - k, 1 - alpha2) * (1 + _CP_WIDEN)
        if upper > 0.5:
            upper = float(np.nextafter(1.0 - _beta_quantile(n - k, k + 1, alpha2) * (1 - _CP_WIDEN), np.inf))
    return (max(0.0, lower), min(1.0, upper))
