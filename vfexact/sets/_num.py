"""Backend helpers for the border-set evaluators: exact bounds, hulls, headings.

Every helper takes the rigorous backend ``ops`` (``IntervalOps`` or
``BallOps``) and must be called inside ``with ops.scope():``.  Bounds are
returned as exact :class:`~fractions.Fraction` numbers (the binary endpoints
of the enclosure, converted without rounding), so every comparison with the
exact data of a set (rational positions, rational degrees) is exact.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from mpmath import mp as _mp, mpf

from ..arith import INTERVAL, ball_ops
from ..arith._base import Ops

__all__ = ["default_ops", "scalar", "higher", "qbounds", "enclose", "hull", "is_finite", "exact_value"]

_DEFAULT: list[Ops] = []


def default_ops() -> Ops:
    """python-flint balls at 113 bits when available, else mpmath intervals at 113 bits."""
    if not _DEFAULT:
        _DEFAULT.append(ball_ops(113) or INTERVAL)
    return _DEFAULT[0]


def scalar(ops: Ops | None) -> Ops:
    """``ops`` if it is a scalar rigorous backend, else (None, or the vectorised backend) the default one."""
    if ops is None or getattr(ops, "name", "") == "vecinterval":
        return default_ops()
    return ops


def higher(ops: Ops, factor: int = 2) -> Ops:
    """The same backend at ``factor`` times the precision."""
    return type(ops)(ops.prec * factor)


def _mpf_to_q(x) -> Fraction | None:
    """The exact value of an mpmath ``mpf`` (no rounding), or None for inf/nan."""
    if not isinstance(x, mpf):
        x = mpf(x) if not isinstance(x, (int, Fraction)) else None
        if x is None:
            return None
    if not _mp.isfinite(x):
        return None
    sign, man, exp, _ = x._mpf_
    q = Fraction(int(man) << int(exp)) if exp >= 0 else Fraction(int(man), 1 << int(-exp))
    return -q if sign else q


def qbounds(ops: Ops, x) -> tuple[Fraction, Fraction] | None:
    """Exact ``(lower, upper)`` of the enclosure ``x`` as Fractions, or None if it is not finite."""
    try:
        lo, hi = ops.bounds(x)
    except (TypeError, ValueError):
        return None
    a, b = _mpf_to_q(lo), _mpf_to_q(hi)
    if a is None or b is None or a > b:
        return None
    return a, b


def is_finite(ops: Ops, x) -> bool:
    return qbounds(ops, x) is not None


def enclose(ops: Ops, q) -> Any:
    """Enclosure of the exact number ``q`` (Fraction, int, or exact float)."""
    return ops.value(Fraction(q))


def hull(ops: Ops, lo, hi) -> Any:
    """An enclosure of the exact interval ``[lo, hi]`` (Fractions, ``lo <= hi``)."""
    lo, hi = Fraction(lo), Fraction(hi)
    if lo == hi:
        return ops.value(lo)
    a, b = ops.value(lo), ops.value(hi)
    if ops.name == "ball":
        return a.union(b)
    from mpmath import iv

    return iv.mpf([ops.bounds(a)[0], ops.bounds(b)[1]])


def exact_value(ops: Ops, x) -> Fraction | None:
    """The exact number ``x`` encloses when its enclosure is a single point, else None."""
    qb = qbounds(ops, x)
    if qb is None or qb[0] != qb[1]:
        return None
    return qb[0]


def overlaps(ops: Ops, x, lo: Fraction, hi: Fraction) -> bool:
    """True unless the enclosure ``x`` certainly misses ``[lo, hi]``."""
    qb = qbounds(ops, x)
    if qb is None:
        return True
    return not (qb[1] < lo or qb[0] > hi)


def radians_bounds(ops: Ops, deg: Fraction) -> tuple[Fraction, Fraction]:
    """Exact bounds of an enclosure of ``deg`` degrees in radians."""
    qb = qbounds(ops, ops.radians(Fraction(deg)))
    assert qb is not None
    return qb


def degrees_bounds(ops: Ops, th) -> tuple[Fraction, Fraction] | None:
    """Exact bounds of an enclosure, in degrees, of the heading enclosure ``th`` (radians)."""
    return qbounds(ops, th * ops.rational(180, 1) / ops.pi)
