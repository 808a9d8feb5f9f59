"""Arithmetic backends for the generated cell-map kernels.

* :data:`FLOAT` -- numpy float64, vectorised, not rigorous (``floats``).
* :class:`IntervalOps` / :data:`INTERVAL` -- certified intervals with outward
  rounding on ``mpmath.iv`` (``intervals``).
* :class:`BallOps` -- optional certified balls on python-flint ``arb``
  (``balls``); :func:`ball_ops` returns one or ``None`` without python-flint.
* :class:`Tri` -- the three-valued truth of rigorous comparisons.
"""

from __future__ import annotations

from .floats import FLOAT, FloatOps
from .intervals import INTERVAL, IntervalOps, interval_precision
from .tri import Tri, tri
from .vecint import VECINT, VecIntervalOps

__all__ = ["Tri", "tri", "FLOAT", "FloatOps", "INTERVAL", "IntervalOps", "interval_precision", "ball_ops"]
__all__ += ["VECINT", "VecIntervalOps"]


def ball_ops(prec: int = 113):
    """A :class:`~vfexact.arith.balls.BallOps` at ``prec`` bits, or ``None`` if python-flint is missing."""
    try:
        from .balls import BallOps
    except ImportError:
        return None
    return BallOps(prec)
