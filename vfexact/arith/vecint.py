"""Vectorised rigorous interval backend on numpy float64 (outward rounding).

A value is an :class:`IA`: two numpy float64 arrays ``lo`` and ``hi`` of the
same shape (0-d for scalars), one interval per element.  Every operation
returns, elementwise, an interval that contains the exact real result for
every choice of real inputs inside the operand intervals.  Infinite
endpoints mean "unbounded"; ``(-inf, inf)`` is the whole real line, which no
comparison can decide.  Comparisons (:meth:`VecIntervalOps.lt`, ``ge0``,
``gt0``) return a :class:`TriArray`, the elementwise three-valued truth.

Rounding
--------
* ``+ - * /`` and ``sqrt`` are correctly rounded in IEEE 754 arithmetic
  (numpy uses the hardware operations), so the exact result of the operation
  on the float endpoints is within half an ulp of the computed value: the
  lower end is moved one ulp down and the upper end one ulp up (exactly
  ``np.nextafter``, computed as integer steps on the bit patterns, see
  ``_up``; overflow to an infinite end is thereby turned back into the
  largest float where the exact value is finite).  Products take the minimum and maximum of the four
  endpoint products (an endpoint product ``0 * inf``, which is NaN in IEEE,
  stands for ``0 * x`` with ``x`` finite and is ignored; ``np.fmin`` and
  ``np.fmax`` skip it).  Division by an interval containing 0 gives the
  whole line.  Any NaN left in a result element makes that element the
  whole line.
* ``sqr`` and ``pow_int`` are tight (``[0, max(lo**2, hi**2)]`` when
  ``0 in x``); odd and even powers are built from outward-rounded products
  of the (absolute) endpoints.
* ``sin``, ``cos``, ``atan``, ``atan2``, ``asin`` and ``acos`` evaluate
  numpy's library functions at the endpoints (or corners) and widen the
  results outward by ``abs(v) * 2**-40 + 2**-1000`` (then by one more ulp for
  the rounding of the widening itself).  **Assumption:** these library
  functions err by far less than ``2**-40`` relative to the exact value at
  the given float argument.  glibc documents errors of at most a few ulp
  for them, and numpy's own SIMD variants are of the same order; the margin
  is about 4000 ulp (``2**-40 / 2**-52 = 4096``).  This is the one
  non-proven ingredient of the backend: it is exactly as rigorous as that
  accuracy claim.  ``tests/test_vecint.py`` compares against mpmath at 60
  digits on many arguments.
* ``sin``/``cos`` of a wide interval use the exact range logic: the result
  includes ``+1`` / ``-1`` whenever the interval may contain a maximum /
  minimum point ``pi/2 + k pi`` (resp. ``k pi``).  The indices ``k`` are
  computed in floats with a conservative margin of ``(|q| + 1) * 2**-40``
  (``q = x / pi``), so a nearby extremum may be included needlessly but is
  never missed; a width of ``2 pi`` or more (or an infinite end) always
  gives ``[-1, 1]``.  Results are clamped into ``[-1, 1]``.
* ``atan2(y, x)`` over a box that contains the origin or meets the branch
  cut (``x.lo <= 0`` and ``y.lo <= 0 <= y.hi``) is ``[-pi, pi]``; otherwise the
  angle is continuous on the box and its extremes are taken at corners.
* ``pi`` is ``[np.pi, nextafter(np.pi, inf)]`` (``np.pi < pi``);
  ``rational(p, q)`` uses Python's correctly rounded ``int / int`` and then
  the adjacent float on the side of the exact value (a point when ``p/q`` is
  a float); Fractions and integers beyond ``2**53`` are enclosed the same
  way; a Python float is taken as its exact value.

Domain clamping is that of :class:`~vfexact.arith.IntervalOps`: ``sqrt``
intersects its argument with ``[0, inf)``, ``asin``/``acos`` with ``[-1, 1]``;
an empty intersection gives the whole line.

No global state: :meth:`VecIntervalOps.scope` does nothing, floating-point
warnings are suppressed locally with ``np.errstate``.

Compatibility with :class:`~vfexact.arith.tri.Tri`
-------------------------------------------------
Kernel code combines array conditions with scalar ``Tri`` values (for
instance :func:`vfexact.cellmaps._always` returns ``Tri.YES`` on rigorous
backends).  ``Tri``'s own operators reject non-``Tri`` operands, so for
``Tri.YES & ta`` to reach ``TriArray.__rand__`` first, :class:`TriArray` is a
genuine (member-less) subtype of ``Tri``, created without the enum machinery.
Consequently ``isinstance(ta, Tri)`` is True, but a TriArray is never one of
Tri's three members (``ta is Tri.YES`` is always False).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np

from ._base import Ops
from .tri import Tri

__all__ = ["IA", "TriArray", "VecIntervalOps", "VECINT"]

_INF = math.inf
_MAXF = float(np.finfo(np.float64).max)
_EXACT_INT = 2**53
_REL = 2.0**-40  # relative safety margin of the library transcendentals
_ABS = 2.0**-1000  # absolute safety margin
_PI_LO = float(np.pi)  # np.pi < pi
_PI_HI = float(np.nextafter(np.pi, _INF))
_HALF_PI_HI = float(np.nextafter(np.pi / 2, _INF))  # np.pi / 2 is exact: < pi/2
_fmin = np.fmin
_fmax = np.fmax
_where = np.where


def _quiet():
    return np.errstate(all="ignore")


_INF_BITS = int(np.float64(_INF).view(np.int64))


def _up(v):
    """``np.nextafter(v, inf)`` elementwise for NaN-free float64 ``v``, bit for bit.

    Integer steps on the IEEE bit patterns (adjacent floats of one sign have
    adjacent patterns): +1 for ``v >= 0``, -1 for ``v < 0``; ``-0.0`` is first
    made ``+0.0`` and ``+inf`` stays.  About three times faster than
    ``np.nextafter`` (a scalar libm call per element in numpy).
    """
    return _up_owned(v + 0.0)  # -0.0 -> +0.0, everything else unchanged


def _up_owned(w):
    """:func:`_up` of a ``w`` without ``-0.0``, overwriting ``w`` when it is an array the caller owns.

    The same integer steps, in place: a single temporary instead of four
    (numpy scalars, from 0-d operands, are immutable and take the plain path).
    Only a pattern at or above ``+inf``'s can step past it, so the clamp is
    skipped when there is none.
    """
    b = w.view(np.int64)
    if type(w) is not np.ndarray:
        return np.minimum(b + ((b >> 63) | 1), _INF_BITS).view(np.float64)
    clamp = b.size and b.max() >= _INF_BITS
    t = b >> 63
    t |= 1
    b += t
    if clamp:
        np.minimum(b, _INF_BITS, out=b)
    return w


def _down(v):
    """``np.nextafter(v, -inf)`` elementwise for NaN-free float64 ``v``, bit for bit.

    ``-_up(-v)``, with the negations and the steps done in place on one new array.
    """
    w = np.negative(v)
    if type(w) is not np.ndarray:
        return -_up(w)
    return _down_negated(w)


def _down_owned(w):
    """:func:`_down` of an array ``w`` the caller owns, overwriting it (numpy scalars: :func:`_down`)."""
    if type(w) is not np.ndarray:
        return _down(w)
    np.negative(w, out=w)
    return _down_negated(w)


def _down_negated(w):
    """``-_up(w)`` for an owned array ``w`` (holding ``-v``), in place."""
    w += 0.0
    np.negative(_up_owned(w), out=w)
    return w


# -- exact conversion of Python numbers to enclosing floats -------------------


def _enclose_fraction(q: Fraction) -> tuple[float, float]:
    """The tightest float interval around the exact rational ``q``.

    A point if ``q`` is a float, else the two adjacent floats around it
    (``(maxfloat, inf)`` / ``(-inf, -maxfloat)`` beyond the float range).
    """
    try:
        f = q.numerator / q.denominator  # correctly rounded (CPython long true division)
    except OverflowError:
        return (_MAXF, _INF) if q > 0 else (-_INF, -_MAXF)
    fq = Fraction(f)
    if fq == q:
        return f, f
    if fq < q:
        return f, float(np.nextafter(f, _INF))
    return float(np.nextafter(f, -_INF)), f


def _enclose_int(v: int) -> tuple[float, float]:
    if -_EXACT_INT <= v <= _EXACT_INT:
        f = float(v)
        return f, f
    return _enclose_fraction(Fraction(v))


def _enclose_float(f: float) -> tuple[float, float]:
    if f != f:
        return -_INF, _INF
    if f == _INF:
        return _MAXF, _INF
    if f == -_INF:
        return -_INF, -_MAXF
    return f, f


def _mpf_to_floats(raw) -> tuple[float, float]:
    """Tightest float enclosure of an mpmath raw mpf ``(sign, man, exp, bc)`` (exact conversion)."""
    from mpmath import libmp

    if raw == libmp.fnan:
        return -_INF, _INF
    if raw == libmp.finf:
        return _MAXF, _INF
    if raw == libmp.fninf:
        return -_INF, -_MAXF
    sign, man, exp, bc = raw
    if not man:
        return 0.0, 0.0
    if exp + bc > 1030:  # |value| >= 2**1029: beyond the float range
        return (-_INF, -_MAXF) if sign else (_MAXF, _INF)
    if exp + bc < -1080:  # 0 < |value| < 2**-1079: between 0 and the least subnormal
        return (-5e-324, -0.0) if sign else (0.0, 5e-324)
    q = Fraction(man << exp) if exp >= 0 else Fraction(man, 1 << -exp)
    return _enclose_fraction(-q if sign else q)


def _scalar_bounds(x) -> tuple[float, float] | None:
    """``(lo, hi)`` floats for a Python / numpy / mpmath scalar, or None if ``x`` is not one."""
    if isinstance(x, (bool, np.bool_)):
        v = float(x)
        return v, v
    if isinstance(x, (float, np.floating)):
        return _enclose_float(float(x))
    if isinstance(x, (int, np.integer)):
        return _enclose_int(int(x))
    if isinstance(x, Fraction):
        return _enclose_fraction(x)
    mod = type(x).__module__ or ""
    if mod.startswith("mpmath"):
        if hasattr(x, "_mpi_"):
            a, b = x._mpi_
            return _mpf_to_floats(a)[0], _mpf_to_floats(b)[1]
        if hasattr(x, "_mpf_"):
            return _mpf_to_floats(x._mpf_)
    return None


def _sanitize(lo, hi):
    """Whole line where either end is NaN (before widening: ``_up``/``_down`` need NaN-free input)."""
    bad = np.isnan(lo) | np.isnan(hi)
    if np.any(bad):
        lo = _where(bad, -_INF, lo)
        hi = _where(bad, _INF, hi)
    return lo, hi


def _zero_nan(v):
    """``v`` with NaN replaced by 0 (``v`` itself when it has none)."""
    nan = np.isnan(v)
    return _where(nan, 0.0, v) if np.any(nan) else v


def _widen(lo, hi):
    """Outward margin for library transcendentals (module docstring).

    ``_down(lo - (|lo| * _REL + _ABS))`` and ``_up(hi + (|hi| * _REL + _ABS))``,
    the same operations on one new array per end.
    """
    m = np.abs(lo)
    if type(m) is not np.ndarray or np.ndim(hi) == 0:  # numpy scalars: no in-place operations
        return _down(lo - (m * _REL + _ABS)), _up(hi + (np.abs(hi) * _REL + _ABS))
    m *= _REL
    m += _ABS
    np.subtract(lo, m, out=m)
    lo = _down_owned(m)
    m = np.abs(hi)
    m *= _REL
    m += _ABS
    np.add(hi, m, out=m)
    m += 0.0
    return lo, _up_owned(m)


# -- interval values -----------------------------------------------------------


class IA:
    """Array of closed intervals ``[lo, hi]`` (numpy float64, same shape; 0-d allowed).

    Build values with :meth:`VecIntervalOps.value` / :meth:`VecIntervalOps.interval`
    or ``IA(lo, hi)`` from float arrays (``IA(x)``: points); a NaN end makes
    the whole line, an infinite ``lo = +inf`` / ``hi = -inf`` is read as
    beyond the largest float, ``lo > hi`` raises ValueError.  Supports
    ``+ - * /``, unary ``-``, ``abs``, ``** int`` with other IA values, Python
    numbers (int, float, Fraction) and float arrays on either side, indexing
    ``x[idx]`` (sub-selection of boxes), ``.shape``, ``len``.
    ``bool(x)`` raises TypeError; compare with the backend's predicates.
    """

    __slots__ = ("_lo", "_hi")
    __array_ufunc__ = None  # numpy defers to IA's reflected operators

    def __init__(self, lo, hi=None):
        lo = np.asarray(lo, dtype=np.float64)
        hi = lo if hi is None else np.asarray(hi, dtype=np.float64)
        if lo.shape != hi.shape:
            lo, hi = np.broadcast_arrays(lo, hi)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            lo = _where(lo == _INF, _MAXF, lo)
            hi = _where(hi == -_INF, -_MAXF, hi)
            lo, hi = _sanitize(lo, hi)
        if np.any(lo > hi):
            raise ValueError("empty interval: lo > hi")
        self._lo = lo
        self._hi = hi

    @classmethod
    def _make(cls, lo, hi) -> "IA":
        out = object.__new__(cls)
        out._lo = lo
        out._hi = hi
        return out

    # -- inspection ---------------------------------------------------------
    @property
    def lo(self) -> np.ndarray:
        return np.asarray(self._lo)

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self._hi)

    @property
    def shape(self) -> tuple:
        return np.broadcast_shapes(np.shape(self._lo), np.shape(self._hi))

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def __len__(self) -> int:
        shape = self.shape
        if not shape:
            raise TypeError("len() of a 0-d interval array")
        return shape[0]

    def __getitem__(self, idx) -> "IA":
        lo, hi = self.lo, self.hi
        if lo.shape != hi.shape:
            lo, hi = np.broadcast_arrays(lo, hi)
        return IA._make(lo[idx], hi[idx])

    def __repr__(self) -> str:
        return f"IA(lo={self.lo!r}, hi={self.hi!r})"

    def __bool__(self) -> bool:
        raise TypeError("an interval has no truth value; use the backend's lt/ge0/gt0 (TriArray)")

    __hash__ = None  # mutable arrays inside

    # -- arithmetic -----------------------------------------------------------
    def __neg__(self) -> "IA":
        return IA._make(-self._hi, -self._lo)

    def __pos__(self) -> "IA":
        return self

    def __abs__(self) -> "IA":
        lo, hi = self._lo, self._hi
        alo, ahi = np.abs(lo), np.abs(hi)
        mig = _where((lo <= 0) & (hi >= 0), 0.0, _fmin(alo, ahi))
        return IA._make(mig, _fmax(alo, ahi))

    def __add__(self, other) -> "IA":
        c = _exact_float(other)
        if c is None:
            o = _as_ia(other)
            if o is None:
                return NotImplemented
            with _quiet():
                return IA._make(_down(self._lo + o._lo), _up(self._hi + o._hi))
        with _quiet():
            return IA._make(_down(self._lo + c), _up(self._hi + c))

    __radd__ = __add__

    def __sub__(self, other) -> "IA":
        c = _exact_float(other)
        if c is None:
            o = _as_ia(other)
            if o is None:
                return NotImplemented
            with _quiet():
                return IA._make(_down(self._lo - o._hi), _up(self._hi - o._lo))
        with _quiet():
            return IA._make(_down(self._lo - c), _up(self._hi - c))

    def __rsub__(self, other) -> "IA":
        c = _exact_float(other)
        if c is not None:
            with _quiet():
                return IA._make(_down(c - self._hi), _up(c - self._lo))
        o = _as_ia(other)
        if o is None:
            return NotImplemented
        return o.__sub__(self)

    def __mul__(self, other) -> "IA":
        c = _exact_float(other)
        if c is not None:
            if c == 0.0:  # 0 * x = 0 for every real x
                z = np.zeros(np.shape(self._lo))
                return IA._make(z, z.copy())
            a, b = (self._lo, self._hi) if c > 0 else (self._hi, self._lo)
            with _quiet():
                return IA._make(_down(a * c), _up(b * c))
        o = _as_ia(other)
        if o is None:
            return NotImplemented
        return _mul(self, o)

    __rmul__ = __mul__

    def __truediv__(self, other) -> "IA":
        c = _exact_float(other)
        if c is not None and c != 0.0:
            a, b = (self._lo, self._hi) if c > 0 else (self._hi, self._lo)
            with _quiet():
                return IA._make(_down(a / c), _up(b / c))
        o = _as_ia(other)
        if o is None:
            return NotImplemented
        return _div(self, o)

    def __rtruediv__(self, other) -> "IA":
        o = _as_ia(other)
        if o is None:
            return NotImplemented
        return _div(o, self)

    def __pow__(self, n) -> "IA":
        if isinstance(n, (int, np.integer)) and not isinstance(n, bool):
            return _pow_int(self, int(n))
        return NotImplemented


def _exact_float(x) -> float | None:
    """``x`` as a finite float if it is a Python/numpy scalar exactly equal to one, else None."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, int):
        return float(x) if -_EXACT_INT <= x <= _EXACT_INT else None
    if isinstance(x, (np.floating, np.integer)) and not isinstance(x, np.bool_):
        f = float(x)
        if math.isfinite(f) and (isinstance(x, np.floating) or -_EXACT_INT <= int(x) <= _EXACT_INT):
            return f
    return None


def _as_ia(x) -> IA | None:
    """Convert an operand to IA (exactly / outward), or None if it is not a number."""
    if isinstance(x, IA):
        return x
    b = _scalar_bounds(x)
    if b is not None:
        return IA._make(np.float64(b[0]), np.float64(b[1]))
    if isinstance(x, (np.ndarray, list)):
        return _array_to_ia(np.asarray(x))
    return None


def _array_to_ia(a: np.ndarray) -> IA:
    """Point intervals of a numeric array (outward where float64 cannot hold a value exactly)."""
    if a.dtype == np.float64:
        lo = hi = a
    elif a.dtype.kind == "f":
        lo = hi = a.astype(np.float64)  # float16/32 -> float64 is exact
    elif a.dtype.kind == "b":
        lo = hi = a.astype(np.float64)
    elif a.dtype.kind in "iu" and not np.any(np.abs(a.astype(np.float64)) >= _EXACT_INT):
        lo = hi = a.astype(np.float64)
    elif a.dtype.kind in "iuO":
        lo = np.empty(a.shape)
        hi = np.empty(a.shape)
        for idx, v in np.ndenumerate(a):
            b = _scalar_bounds(v)
            if b is None:
                raise TypeError(f"cannot convert {v!r} to an interval")
            lo[idx], hi[idx] = b
    else:
        raise TypeError(f"cannot convert an array of dtype {a.dtype} to intervals")
    if lo is hi:
        lo, hi = _enclose_float_array(lo)
    return IA._make(lo, hi)


def _enclose_float_array(a):
    """Point intervals; NaN -> whole line, +-inf -> beyond the float range."""
    if np.all(np.isfinite(a)):
        return a, a
    lo = _where(np.isnan(a), -_INF, _where(a == _INF, _MAXF, a))
    hi = _where(np.isnan(a), _INF, _where(a == -_INF, -_MAXF, a))
    return lo, hi


def _mul(a: IA, b: IA) -> IA:
    with _quiet():
        p1 = a._lo * b._lo
        p2 = a._lo * b._hi
        p3 = a._hi * b._lo
        p4 = a._hi * b._hi
        lo, hi = _sanitize(_fmin(_fmin(p1, p2), _fmin(p3, p4)), _fmax(_fmax(p1, p2), _fmax(p3, p4)))
        return IA._make(_down(lo), _up(hi))


def _div(a: IA, b: IA) -> IA:
    with _quiet():
        q1 = a._lo / b._lo
        q2 = a._lo / b._hi
        q3 = a._hi / b._lo
        q4 = a._hi / b._hi
        lo, hi = _sanitize(_fmin(_fmin(q1, q2), _fmin(q3, q4)), _fmax(_fmax(q1, q2), _fmax(q3, q4)))
        lo, hi = _down(lo), _up(hi)
    zero = (b._lo <= 0) & (b._hi >= 0)
    if np.any(zero):
        lo = _where(zero, -_INF, lo)
        hi = _where(zero, _INF, hi)
    return IA._make(lo, hi)


def _sqr(x: IA) -> IA:
    lo, hi = x._lo, x._hi
    with _quiet():
        l2 = lo * lo
        h2 = hi * hi
    zero = (lo <= 0) & (hi >= 0)
    small = _where(zero, 0.0, _fmin(l2, h2))
    # squares are >= 0: the lower end never needs to go below 0 (0 itself is exact)
    out_lo = np.maximum(_down(small), 0.0)
    return IA._make(out_lo, _up(_fmax(l2, h2)))


def _pow_nonneg(a, n: int):
    """Enclosure ``(lo, hi)`` of ``a**n`` for a float array ``a >= 0``, ``n >= 1``.

    Square-and-multiply on (lower, upper) bounds; every product is rounded
    outward and lower bounds are kept >= 0, so both stay valid bounds.
    """
    lo = hi = None
    blo = bhi = a
    while True:
        if n & 1:
            if lo is None:
                lo, hi = blo, bhi
            else:
                lo, hi = np.maximum(_down(lo * blo), 0.0), _up(hi * bhi)
        n >>= 1
        if not n:
            return lo, hi
        blo, bhi = np.maximum(_down(blo * blo), 0.0), _up(bhi * bhi)


def _pow_int(x: IA, n: int) -> IA:
    if n < 0:
        return _div(IA._make(np.float64(1.0), np.float64(1.0)), _pow_int(x, -n))
    if n == 0:
        one = np.ones(np.shape(x._lo))
        return IA._make(one, one.copy())
    if n == 1:
        return x
    if n == 2:
        return _sqr(x)
    lo, hi = x._lo, x._hi
    with _quiet():
        if n % 2 == 0:
            m = abs(x)
            plo, _ = _pow_nonneg(m._lo, n)
            _, phi = _pow_nonneg(m._hi, n)
            return IA._make(*_sanitize(plo, phi))
        # odd: monotone increasing; sign(v) * |v|**n at each end
        alo_lo, alo_hi = _pow_nonneg(np.abs(lo), n)
        ahi_lo, ahi_hi = _pow_nonneg(np.abs(hi), n)
        out_lo = _where(lo >= 0, alo_lo, -alo_hi)
        out_hi = _where(hi >= 0, ahi_hi, -ahi_lo)
    return IA._make(*_sanitize(out_lo, out_hi))


# -- three-valued truth arrays ----------------------------------------------------


class _TriArrayMethods:
    """Methods of :class:`TriArray` (kept in a plain class; see TriArray below)."""

    def __init__(self, yes, no=None):
        yes = np.asarray(yes, dtype=bool)
        no = ~yes if no is None else np.asarray(no, dtype=bool)
        if yes.shape != no.shape:
            yes, no = np.broadcast_arrays(yes, no)
        if np.any(yes & no):
            raise ValueError("a TriArray element cannot be both certainly true and certainly false")
        self.yes = yes
        self.no = no

    @classmethod
    def _make(cls, yes, no):
        out = object.__new__(cls)
        out.yes = yes
        out.no = no
        return out

    # -- logic ----------------------------------------------------------------
    def __and__(self, other):
        o = _as_tri_array(other)
        if o is None:
            return NotImplemented
        return TriArray._make(self.yes & o.yes, self.no | o.no)

    __rand__ = __and__

    def __or__(self, other):
        o = _as_tri_array(other)
        if o is None:
            return NotImplemented
        return TriArray._make(self.yes | o.yes, self.no & o.no)

    __ror__ = __or__

    def __invert__(self):
        return TriArray._make(self.no, self.yes)

    def __bool__(self):
        raise TypeError(
            "a TriArray is three-valued and elementwise; use .yes / .no / .maybe / .unknown "
            "(numpy bool arrays) instead of using it as a bool"
        )

    # -- inspection -------------------------------------------------------------
    @property
    def maybe(self) -> np.ndarray:
        """Not certainly false (``~no``)."""
        return ~self.no

    @property
    def unknown(self) -> np.ndarray:
        """Neither certainly true nor certainly false."""
        return ~(self.yes | self.no)

    @property
    def known(self) -> np.ndarray:
        """Certainly true or certainly false (elementwise)."""
        return self.yes | self.no

    @property
    def shape(self) -> tuple:
        return np.broadcast_shapes(np.shape(self.yes), np.shape(self.no))

    def __len__(self) -> int:
        shape = self.shape
        if not shape:
            raise TypeError("len() of a 0-d TriArray")
        return shape[0]

    def __getitem__(self, idx):
        yes, no = np.asarray(self.yes), np.asarray(self.no)
        if yes.shape != no.shape:
            yes, no = np.broadcast_arrays(yes, no)
        return TriArray._make(yes[idx], no[idx])

    def item(self) -> Tri:
        """The single element as a scalar :class:`Tri` (size-1 arrays only)."""
        yes, no = np.asarray(self.yes), np.asarray(self.no)
        if yes.size != 1:
            raise ValueError("item() needs a TriArray with exactly one element")
        return Tri.YES if bool(yes.reshape(-1)[0]) else Tri.NO if bool(no.reshape(-1)[0]) else Tri.UNKNOWN

    def __repr__(self) -> str:
        codes = np.where(self.yes, "Y", np.where(self.no, "N", "?"))
        return f"TriArray({codes!r})"

    __str__ = __repr__

    def __format__(self, spec) -> str:
        return format(repr(self), spec)

    def __dir__(self):
        return object.__dir__(self)

    def __reduce_ex__(self, protocol):
        return (TriArray, (self.yes, self.no))

    def __copy__(self):
        return TriArray._make(self.yes, self.no)

    def __deepcopy__(self, memo):
        return TriArray._make(self.yes.copy(), self.no.copy())

    __hash__ = None
    __array_ufunc__ = None


class _TriArrayType(type(Tri)):
    """Metaclass of TriArray: plain construction instead of the enum value lookup."""

    def __call__(cls, yes, no=None):
        out = object.__new__(cls)
        out.__init__(yes, no)
        return out

    def __repr__(cls) -> str:
        return f"<class '{cls.__module__}.{cls.__qualname__}'>"


# A member-less subtype of Tri (enum classes with members cannot be extended by a
# class statement; ``type.__new__`` skips that check).  Being a subtype gives its
# reflected operators priority over Tri's in ``Tri.YES & ta`` (module docstring).
TriArray = type.__new__(
    _TriArrayType,
    "TriArray",
    (_TriArrayMethods, Tri),
    {
        "__module__": __name__,
        "__qualname__": "TriArray",
        "__doc__": """Elementwise three-valued truth: numpy bool arrays ``yes`` and ``no``.

    ``yes`` marks elements certainly true for every point of the operands,
    ``no`` elements certainly false; never both.  ``&``, ``|``, ``~`` follow
    Kleene's strong logic, elementwise with numpy broadcasting, and accept a
    scalar :class:`~vfexact.arith.tri.Tri` (or Python / numpy bools, taken
    as certain) on either side.  ``bool(ta)`` raises TypeError.  Properties
    ``maybe`` (``~no``), ``unknown``, ``known``, ``shape``; indexing
    ``ta[idx]``; ``item()`` gives a scalar Tri.

    ``TriArray(yes, no)``; ``TriArray(mask)`` is the certain truth of a bool mask.
    """,
    },
)


_TRI_ARRAYS = {
    Tri.YES: (np.True_, np.False_),
    Tri.NO: (np.False_, np.True_),
    Tri.UNKNOWN: (np.False_, np.False_),
}


def _as_tri_array(x):
    if isinstance(x, TriArray):
        return x
    if isinstance(x, Tri):
        yes, no = _TRI_ARRAYS[x]
        return TriArray._make(np.asarray(yes), np.asarray(no))
    if isinstance(x, (bool, np.bool_)) or (isinstance(x, np.ndarray) and x.dtype == bool):
        yes = np.asarray(x, dtype=bool)
        return TriArray._make(yes, ~yes)
    return None


# -- the backend --------------------------------------------------------------------


class VecIntervalOps(Ops):
    """Rigorous, vectorised interval arithmetic on numpy float64 (see module docstring)."""

    name = "vecinterval"
    rigorous = True

    def __repr__(self) -> str:
        return "VecIntervalOps()"

    # scope(): the base class's no-op context (no global state)

    # -- numbers ---------------------------------------------------------------
    @property
    def pi(self) -> IA:
        return IA._make(np.float64(_PI_LO), np.float64(_PI_HI))

    def rational(self, p: int, q: int) -> IA:
        """Enclosure of ``p / q`` (exact integers of any size)."""
        p, q = int(p), int(q)
        if q == 0:
            raise ZeroDivisionError("rational(p, 0)")
        lo, hi = _enclose_fraction(Fraction(p, q))
        return IA._make(np.float64(lo), np.float64(hi))

    def value(self, x: Any) -> IA:
        """Convert ``x`` to intervals.

        Accepts IA; int, float (its exact value), Fraction, numpy scalars,
        mpmath ``mpf`` / ``iv.mpf``; numeric numpy arrays and lists (point
        intervals, object arrays elementwise); a ``(lo, hi)`` tuple (see
        :meth:`interval`).
        """
        if isinstance(x, IA):
            return x
        if isinstance(x, tuple):
            if len(x) != 2:
                raise TypeError("a tuple value must be (lo, hi)")
            return self.interval(*x)
        out = _as_ia(x)
        if out is None:
            raise TypeError(f"cannot convert {type(x).__name__} to an interval")
        return out

    def interval(self, lo, hi) -> IA:
        """Intervals ``[lo, hi]`` (arrays or scalars, broadcast together).

        Each end may be anything :meth:`value` accepts; ``lo`` is taken
        rounded down and ``hi`` rounded up.  Raises ValueError if some
        ``lo > hi``.
        """
        a = self.value(lo)._lo
        b = self.value(hi)._hi
        a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
        if np.any(a > b):
            raise ValueError("empty interval: lo > hi")
        return IA._make(a, b)

    # -- powers ------------------------------------------------------------------
    def sqr(self, x) -> IA:
        return _sqr(self.value(x))

    def pow_int(self, x, n: int) -> IA:
        return _pow_int(self.value(x), int(n))

    def sqrt(self, x) -> IA:
        x = self.value(x)
        lo = np.maximum(x._lo, 0.0)
        hi = x._hi
        empty = hi < 0
        with _quiet():
            out_lo = np.maximum(_down(np.sqrt(lo)), 0.0)
            out_hi = _up(np.sqrt(np.maximum(hi, 0.0)))
        if np.any(empty):
            out_lo = _where(empty, -_INF, out_lo)
            out_hi = _where(empty, _INF, out_hi)
        return IA._make(out_lo, out_hi)

    # -- transcendentals -----------------------------------------------------------
    def _sincos(self, x, fn, shift: float) -> IA:
        """Range of ``fn`` (sin: shift 0.5, cos: shift 0) whose extrema sit at ``(k + shift) pi``,
        value ``(-1)**k`` there."""
        x = self.value(x)
        a, b = x._lo, x._hi
        with _quiet():
            fa = fn(a)  # NaN only at an infinite end
            fb = fn(b)
            lo, hi = _fmin(fa, fb), _fmax(fa, fb)  # both NaN only if both ends are infinite:
            lo, hi = _widen(_zero_nan(lo), _zero_nan(hi))  # then [-1, 1] below
            qa = a / _PI_LO - shift
            qb = b / _PI_LO - shift
            ka = np.ceil(qa - (np.abs(qa) + 1.0) * _REL)
            kb = np.floor(qb + (np.abs(qb) + 1.0) * _REL)
            has = ka <= kb
            several = ~(kb - ka < 1.0)  # also NaN (infinite ends)
            # fmod(ka, 2) == 0 for the integral (or infinite, NaN) ka, without the slow fmod:
            # ka / 2 is exact and integral iff ka is even; infinite and NaN ka are not even
            half = ka * 0.5
            even = (half == np.floor(half)) & np.isfinite(ka)
        with_max = has & (several | even)
        with_min = has & (several | ~even)
        hi = _where(with_max, 1.0, np.minimum(hi, 1.0))
        lo = _where(with_min, -1.0, np.maximum(lo, -1.0))
        return IA._make(lo, hi)  # no NaN: sin/cos are NaN only at infinite ends, which set both flags

    def sin(self, x) -> IA:
        return self._sincos(x, np.sin, 0.5)

    def cos(self, x) -> IA:
        return self._sincos(x, np.cos, 0.0)

    def _clamp(self, x: IA, lo: float, hi: float):
        """Intersect with ``[lo, hi]``; returns (a, b, empty)."""
        a = np.maximum(x._lo, lo)
        b = np.minimum(x._hi, hi)
        return a, b, a > b

    def _monotone(self, fn, a, b, empty, increasing: bool, clamp_lo: float, clamp_hi: float) -> IA:
        with _quiet():
            fa = fn(a)
            fb = fn(b)
            lo, hi = (fa, fb) if increasing else (fb, fa)
            lo, hi = _widen(lo, hi)
        lo = np.maximum(lo, clamp_lo)
        hi = np.minimum(hi, clamp_hi)
        if empty is not None and np.any(empty):
            lo = _where(empty, -_INF, lo)
            hi = _where(empty, _INF, hi)
        return IA._make(lo, hi)  # arguments are clamped or finite/infinite, never NaN

    def asin(self, x) -> IA:
        a, b, empty = self._clamp(self.value(x), -1.0, 1.0)
        return self._monotone(np.arcsin, a, b, empty, True, -_HALF_PI_HI, _HALF_PI_HI)

    def acos(self, x) -> IA:
        a, b, empty = self._clamp(self.value(x), -1.0, 1.0)
        return self._monotone(np.arccos, a, b, empty, False, 0.0, _PI_HI)

    def atan(self, x) -> IA:
        x = self.value(x)
        return self._monotone(np.arctan, x._lo, x._hi, None, True, -_HALF_PI_HI, _HALF_PI_HI)

    def atan2(self, y, x) -> IA:
        y = self.value(y)
        x = self.value(x)
        ylo, yhi, xlo, xhi = y._lo, y._hi, x._lo, x._hi
        with _quiet():
            c1 = np.arctan2(ylo, xlo)
            c2 = np.arctan2(ylo, xhi)
            c3 = np.arctan2(yhi, xlo)
            c4 = np.arctan2(yhi, xhi)
            lo, hi = _widen(_fmin(_fmin(c1, c2), _fmin(c3, c4)), _fmax(_fmax(c1, c2), _fmax(c3, c4)))
        # the box contains the origin or meets the negative x-axis (the cut, angle pi):
        # the whole range [-pi, pi]; otherwise the angle is continuous on the box.
        # All angles lie in [-pi, pi], inside [-_PI_HI, _PI_HI].
        cut = (ylo <= 0) & (yhi >= 0) & (xlo <= 0)
        lo = _where(cut, -_PI_HI, np.maximum(lo, -_PI_HI))
        hi = _where(cut, _PI_HI, np.minimum(hi, _PI_HI))
        return IA._make(lo, hi)

    # -- three-valued predicates (TriArray) ------------------------------------------
    def lt(self, a, b) -> TriArray:
        """``a < b`` for every point: yes where ``a.hi < b.lo``, no where ``a.lo >= b.hi``."""
        a = self.value(a)
        b = self.value(b)
        return TriArray._make(np.asarray(a._hi < b._lo), np.asarray(a._lo >= b._hi))

    def gt0(self, x) -> TriArray:
        x = self.value(x)
        return TriArray._make(np.asarray(x._lo > 0), np.asarray(x._hi <= 0))

    def ge0(self, x) -> TriArray:
        x = self.value(x)
        return TriArray._make(np.asarray(x._lo >= 0), np.asarray(x._hi < 0))

    # -- combining -----------------------------------------------------------------
    def select(self, mask, a, b):
        """Elementwise ``a`` where ``mask`` else ``b`` (``np.where`` for intervals or TriArrays).

        ``mask`` is a numpy bool array; pass ``cond.yes`` or ``cond.maybe`` for a
        TriArray condition (a TriArray mask raises TypeError).
        """
        if isinstance(mask, Tri):
            raise TypeError("select() needs a bool mask; use cond.yes or cond.maybe of a TriArray")
        mask = np.asarray(mask, dtype=bool)
        if isinstance(a, Tri) or isinstance(b, Tri):  # TriArray is a subtype of Tri
            ta, tb = _as_tri_array(a), _as_tri_array(b)
            if ta is None or tb is None:
                raise TypeError("select() combines two intervals or two truth values")
            return TriArray._make(_where(mask, ta.yes, tb.yes), _where(mask, ta.no, tb.no))
        a = self.value(a)
        b = self.value(b)
        return IA._make(_where(mask, a._lo, b._lo), _where(mask, a._hi, b._hi))

    def hull(self, a, b) -> IA:
        """Smallest intervals containing both ``a`` and ``b`` (elementwise)."""
        a = self.value(a)
        b = self.value(b)
        return IA._make(_fmin(a._lo, b._lo), _fmax(a._hi, b._hi))

    # -- inspection ------------------------------------------------------------------
    def bounds(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` float64 arrays (exact endpoints)."""
        x = self.value(x)
        lo, hi = x.lo, x.hi
        if lo.shape != hi.shape:
            lo, hi = np.broadcast_arrays(lo, hi)
        return lo, hi

    def mid(self, x) -> np.ndarray:
        """Midpoints (floats, not rigorous); 0 for the whole line."""
        lo, hi = self.bounds(x)
        with _quiet():
            m = lo * 0.5 + hi * 0.5
        return np.asarray(_where(np.isnan(m), 0.0, m))

    def width(self, x) -> np.ndarray:
        """Upper bounds of the widths ``hi - lo``."""
        lo, hi = self.bounds(x)
        with _quiet():
            return np.asarray(_up(hi - lo))

    def contains(self, x, v) -> np.ndarray:
        """Elementwise (exactly): does ``x`` contain the real ``v``?

        ``v``: int, float, Fraction, mpmath number, float array, or an IA
        (then: does ``x`` contain the whole interval ``v``).
        """
        lo, hi = self.bounds(x)
        if isinstance(v, IA):
            vlo, vhi = v._lo, v._hi
        else:
            # the tightest float enclosure [vlo, vhi] of v: lo <= v iff lo <= vlo, v <= hi iff vhi <= hi
            w = _as_ia(v)
            if w is None:
                raise TypeError(f"cannot compare with {type(v).__name__}")
            if isinstance(v, tuple):
                raise TypeError("contains() takes a number, an array or an IA")
            vlo, vhi = w._lo, w._hi
        return np.asarray((lo <= vlo) & (vhi <= hi))


VECINT = VecIntervalOps()
