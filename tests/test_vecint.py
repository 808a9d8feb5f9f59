"""Vectorised rigorous intervals (VECINT): containment against mpmath, kernels against INTERVAL, TriArray logic."""

from __future__ import annotations

import math
import pickle
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from mpmath import iv, mp

from vfexact._generated import kernels as K
from vfexact.arith import INTERVAL, VECINT, Tri, VecIntervalOps
from vfexact.arith.vecint import IA, TriArray
from vfexact.cellmaps import CellMap
from vfexact.geometry import HEADING_RANGE_DEG, Side

V = VECINT
DPS = 60
SIDES = (Side.W, Side.S, Side.E, Side.N)
MAXF = float(np.finfo(float).max)


# -- helpers ---------------------------------------------------------------------------


def _mixed_floats(rng, n):
    """Floats of mixed sign and magnitude: unit-ish, tiny, huge, small integers (0 included), subnormal."""
    kind = rng.integers(0, 6, n)
    mag = 10.0 ** rng.uniform(-3, 3, n)
    mag = np.where(kind == 1, 10.0 ** rng.uniform(-300, -10, n), mag)
    mag = np.where(kind == 2, 10.0 ** rng.uniform(10, 300, n), mag)
    mag = np.where(kind == 3, rng.integers(0, 4, n).astype(float), mag)
    mag = np.where(kind == 4, 2.0 ** rng.integers(-1074, -1022, n).astype(float), mag)
    return rng.choice([-1.0, 1.0], n) * mag


def _random_intervals(rng, n, scale=None):
    """(lo, hi) arrays: independent ends, narrow, points, around zero, negative; optionally scaled."""
    a = _mixed_floats(rng, n)
    b = _mixed_floats(rng, n)
    if scale is not None:
        a = rng.uniform(-1, 1, n) * scale
        b = rng.uniform(-1, 1, n) * scale
    mode = rng.integers(0, 5, n)
    rel = 10.0 ** rng.uniform(-16, 0, n)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    narrow_hi = a + np.abs(a) * rel + (a == 0) * rel
    lo = np.where(mode == 1, a, lo)
    hi = np.where(mode == 1, narrow_hi, hi)
    lo = np.where(mode == 2, a, lo)
    hi = np.where(mode == 2, a, hi)  # points
    lo = np.where(mode == 3, -np.abs(a), lo)
    hi = np.where(mode == 3, np.abs(b), hi)  # contains 0
    lo = np.where(mode == 4, -np.maximum(np.abs(a), np.abs(b)), lo)
    hi = np.where(mode == 4, -np.minimum(np.abs(a), np.abs(b)), hi)  # negative
    assert np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi))
    return lo, hi


def _points(rng, lo, hi, k=3):
    """k points in each [lo, hi] (the two ends and random interior points)."""
    n = lo.shape[0]
    u = rng.uniform(0, 1, (n, k))
    u[:, 0] = 0.0
    if k > 1:
        u[:, 1] = 1.0
    with np.errstate(all="ignore"):
        p = lo[:, None] * (1 - u) + hi[:, None] * u
    return np.clip(p, lo[:, None], hi[:, None])


def _m(f):
    return mp.mpf(float(f))


def _assert_in(glo, ghi, ref, what):
    assert _m(glo) <= ref <= _m(ghi), (what, glo, ghi, ref)


MP_UNARY = {
    "neg": lambda x: -x,
    "abs": abs,
    "sqr": lambda x: x * x,
    "pow3": lambda x: x**3,
    "pow4": lambda x: x**4,
    "pow5": lambda x: x**5,
    "sqrt": mp.sqrt,
    "sin": mp.sin,
    "cos": mp.cos,
    "atan": mp.atan,
    "asin": mp.asin,
    "acos": mp.acos,
}
VEC_UNARY = {
    "neg": lambda x: -x,
    "abs": abs,
    "sqr": V.sqr,
    "pow3": lambda x: V.pow_int(x, 3),
    "pow4": lambda x: V.pow_int(x, 4),
    "pow5": lambda x: x**5,
    "sqrt": V.sqrt,
    "sin": V.sin,
    "cos": V.cos,
    "atan": V.atan,
    "asin": V.asin,
    "acos": V.acos,
}
DOMAIN = {"sqrt": (0.0, math.inf), "asin": (-1.0, 1.0), "acos": (-1.0, 1.0)}
MP_BINARY = {
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b,
    "div": lambda a, b: a / b,
    "atan2": mp.atan2,
}
VEC_BINARY = {
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b,
    "div": lambda a, b: a / b,
    "atan2": V.atan2,
}


def _check_unary(name, lo, hi, pts):
    got = VEC_UNARY[name](V.interval(lo, hi))
    glo, ghi = V.bounds(got)
    dlo, dhi = DOMAIN.get(name, (-math.inf, math.inf))
    checked = 0
    with mp.workdps(DPS):
        for i in range(lo.shape[0]):
            a, b = max(lo[i], dlo), min(hi[i], dhi)
            if a > b:  # empty intersection with the domain: the whole line
                assert glo[i] == -math.inf and ghi[i] == math.inf, (name, lo[i], hi[i])
                continue
            for p in pts[i]:
                p = min(max(p, a), b)
                _assert_in(glo[i], ghi[i], MP_UNARY[name](_m(p)), (name, lo[i], hi[i], p))
                checked += 1
    return checked


def _check_binary(name, x, y, px, py):
    got = VEC_BINARY[name](V.interval(*x), V.interval(*y))
    glo, ghi = V.bounds(got)
    checked = 0
    with mp.workdps(DPS):
        for i in range(x[0].shape[0]):
            if name == "div" and y[0][i] <= 0 <= y[1][i]:
                assert glo[i] == -math.inf and ghi[i] == math.inf
                continue
            for p, q in zip(px[i], py[i]):
                if name == "atan2" and p == 0 and q == 0:
                    continue
                what = (name, x[0][i], x[1][i], y[0][i], y[1][i], p, q)
                _assert_in(glo[i], ghi[i], MP_BINARY[name](_m(p), _m(q)), what)
                checked += 1
    return checked


# -- containment: random intervals and points -------------------------------------------


@pytest.mark.parametrize("name", sorted(MP_UNARY))
def test_unary_containment_random(name):
    rng = np.random.default_rng(sorted(MP_UNARY).index(name) + 100)
    n = 1500
    parts = [_random_intervals(rng, n)]
    if name in ("asin", "acos"):
        parts.append(_random_intervals(rng, n, scale=1.3))
        e = 10.0 ** rng.uniform(-17, -1, n)
        parts.append((1 - e, np.minimum(1 - e + e * rng.uniform(0, 2, n), 1.5)))  # near +1
        parts.append((np.maximum(-1 - e, -1.5), -1 + e * rng.uniform(0, 2, n)))  # near -1
    if name in ("sin", "cos", "atan"):
        parts.append(_random_intervals(rng, n, scale=20.0))
    if name == "sqrt":
        a, b = _random_intervals(rng, n)
        parts.append((np.abs(a) * (a > -b), np.maximum(np.abs(a), np.abs(b))))  # mostly within [0, inf)
    lo = np.concatenate([p[0] for p in parts])
    hi = np.concatenate([p[1] for p in parts])
    assert _check_unary(name, lo, hi, _points(rng, lo, hi)) > 3000


@pytest.mark.parametrize("name", sorted(MP_BINARY))
def test_binary_containment_random(name):
    rng = np.random.default_rng(sorted(MP_BINARY).index(name) + 200)
    n = 2500
    x = _random_intervals(rng, n)
    y = _random_intervals(rng, n)
    if name == "atan2":  # boxes around the axes and the branch cut (x < 0, y ~ 0)
        x2 = _random_intervals(rng, n, scale=3.0)
        y2 = _random_intervals(rng, n, scale=1e-3)
        x = (np.concatenate([x[0], x2[0]]), np.concatenate([x[1], x2[1]]))
        y = (np.concatenate([y[0], y2[0]]), np.concatenate([y[1], y2[1]]))
    px = _points(rng, *x)
    py = _points(rng, *y)[:, ::-1]  # pair the ends crosswise too
    assert _check_binary(name, x, y, px, py) > 4000


def test_sin_cos_across_extrema():
    """Intervals around pi/2 + k pi and k pi: containment at points, and +-1 included exactly when
    the real interval contains a maximum / minimum (decided with mpmath at 60 digits)."""
    rng = np.random.default_rng(7)
    k = rng.integers(-60, 61, 3000)
    centre = k * (np.pi / 2)
    off = np.where(rng.random(3000) < 0.5, 10.0 ** rng.uniform(-16, -2, 3000), 0.0) * rng.choice([-1, 1], 3000)
    w = 10.0 ** rng.uniform(-16, 0.9, 3000)
    lo = centre + off - w * rng.uniform(0, 1, 3000)
    hi = np.maximum(lo, centre + off + w * rng.uniform(0, 1, 3000))
    lo = np.concatenate([lo, rng.uniform(-30, 30, 200)])
    hi = np.concatenate([hi, lo[-200:] + rng.uniform(2 * np.pi - 1e-9, 8, 200)])  # width about 2 pi and more
    pts = _points(rng, lo, hi)
    for fname, fn, shift in (("sin", V.sin, 0.5), ("cos", V.cos, 0.0)):
        assert _check_unary(fname, lo, hi, pts) > 6000
        glo, ghi = V.bounds(fn(V.interval(lo, hi)))
        assert np.all((glo >= -1) & (ghi <= 1))
        with mp.workdps(DPS):
            for i in range(lo.shape[0]):
                a, b = _m(lo[i]), _m(hi[i])
                ka = int(mp.ceil(a / mp.pi - shift))
                kb = int(mp.floor(b / mp.pi - shift))
                if kb - ka >= 1:
                    assert glo[i] == -1 and ghi[i] == 1, (fname, lo[i], hi[i])
                elif ka == kb:
                    ext = 1 if ka % 2 == 0 else -1
                    assert (ghi[i] == 1) if ext == 1 else (glo[i] == -1), (fname, lo[i], hi[i])
        # an interval of width < 1 well away from every extremum is not padded to +-1
        shift = 0 if fname == "sin" else np.pi / 2
        far = V.interval(np.array([0.1, 2.0, -1.4]) + shift, np.array([0.2, 3.0, -0.2]) + shift)
        flo, fhi = V.bounds(fn(far))
        assert np.all((fhi < 0.9999) & (flo > -0.9999))


def test_atan2_branch_cut_and_origin():
    cases = [  # (y box, x box, expect the whole range)
        ((-1e-300, 1e-300), (-2.0, -1.0), True),
        ((0.0, 1.0), (-2.0, -1.0), True),
        ((-1.0, 0.0), (-2.0, -1.0), True),
        ((-0.0, -0.0), (-1.0, -1.0), True),
        ((-1.0, 1.0), (-1.0, 1.0), True),  # origin
        ((0.0, 0.0), (0.0, 0.0), True),
        ((1e-300, 1.0), (-2.0, -1.0), False),
        ((-1.0, -1e-300), (-2.0, -1.0), False),
        ((-1.0, 1.0), (1e-300, 1.0), False),
        ((1.0, 2.0), (-1.0, 1.0), False),
        ((1.0, math.inf), (-math.inf, -1.0), False),
    ]
    with mp.workdps(DPS):
        for (ylo, yhi), (xlo, xhi), whole in cases:
            got = V.atan2(V.interval(ylo, yhi), V.interval(xlo, xhi))
            lo, hi = (float(v) for v in V.bounds(got))
            if whole:
                assert _m(lo) <= -mp.pi and mp.pi <= _m(hi)
                assert hi - lo < 2 * math.pi + 1e-9
            else:
                assert hi - lo < 3.2  # not the whole range
            for p in (ylo, yhi, 0.5 * ylo + 0.5 * yhi):
                for q in (xlo, xhi, 0.5 * xlo + 0.5 * xhi):
                    if math.isfinite(p) and math.isfinite(q) and not (p == 0 and q == 0):
                        _assert_in(lo, hi, mp.atan2(_m(p), _m(q)), (ylo, yhi, xlo, xhi, p, q))


def test_point_results_are_narrow():
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.99, 0.99, 2000)
    y = rng.uniform(0.01, 100, 2000)
    X, Y = V.value(x), V.value(y)
    for name, got in {
        "sin": V.sin(Y), "cos": V.cos(Y), "sqrt": V.sqrt(Y), "asin": V.asin(X), "acos": V.acos(X),
        "atan": V.atan(Y), "atan2": V.atan2(X, Y), "div": X / Y, "mul": X * Y, "sqr": V.sqr(X),
    }.items():
        lo, hi = V.bounds(got)
        mag = np.maximum(np.abs(lo), np.abs(hi))
        assert np.all(hi - lo <= mag * 2.0**-38 + 2.0**-990), name


def test_outward_steps_are_nextafter():
    """The backend's one-ulp steps agree bit for bit with np.nextafter (zeros, subnormals, extremes, infinities)."""
    from vfexact.arith import vecint

    rng = np.random.default_rng(1)
    bits = rng.integers(-(2**63), 2**63 - 1, 200_000, dtype=np.int64).view(np.float64)
    special = [0.0, -0.0, 5e-324, -5e-324, 2.0**-1022, -(2.0**-1022), MAXF, -MAXF, math.inf, -math.inf, 1.0, -1.0]
    x = np.concatenate([np.array(special), bits[~np.isnan(bits)], rng.normal(size=1000)])
    with np.errstate(all="ignore"):
        for step, to in ((vecint._up, math.inf), (vecint._down, -math.inf)):
            assert np.array_equal(step(x).view(np.int64), np.nextafter(x, to).view(np.int64))
            for v in special:
                assert step(np.float64(v)).view(np.int64) == np.nextafter(v, to).view(np.int64)


def test_tight_squares_powers_and_exact_cases():
    x = V.interval(-1.0, 2.0)
    assert V.bounds(V.sqr(x))[0] == 0 and 4 <= V.bounds(V.sqr(x))[1] <= np.nextafter(4, 5)
    assert V.bounds(x * x)[0] < -1.9  # the product of an interval with itself is not tight
    assert V.bounds(V.pow_int(x, 4))[0] == 0 and V.bounds(V.pow_int(x, 3))[0] <= -1
    assert V.bounds(V.sqr(V.interval(-3.0, -2.0)))[0] <= 4 <= V.bounds(V.sqr(V.interval(-3.0, -2.0)))[1]
    assert V.bounds(V.sqrt(V.value(0.0)))[0] == 0.0
    assert V.bounds(V.sqrt(V.interval(-1.0, 4.0)))[0] == 0
    assert V.bounds(V.sqrt(V.interval(-2.0, -1.0))) == (-math.inf, math.inf)
    assert V.bounds(V.asin(V.interval(1.5, 2.0))) == (-math.inf, math.inf)
    assert V.bounds(V.pow_int(x, 0)) == (1.0, 1.0)
    inv = V.pow_int(V.interval(2.0, 4.0), -2)
    assert V.bounds(inv)[0] <= 1 / 16 and V.bounds(inv)[1] >= 1 / 4
    # NaN and infinities
    assert V.bounds(V.value(0.0) * V.interval(-math.inf, math.inf)) == (-math.inf, math.inf)
    assert V.bounds(V.interval(0.0, 1.0) * V.interval(1.0, math.inf)) == (np.nextafter(0, -1), math.inf)
    assert V.bounds(V.value(float("nan"))) == (-math.inf, math.inf)
    assert V.bounds(V.interval(1.0, 2.0) / V.interval(0.0, 1.0)) == (-math.inf, math.inf)
    big = V.value(1e308) + V.value(1e308)
    assert V.bounds(big) == (MAXF, math.inf)
    assert V.bounds(V.value(1e308) * -10) == (-math.inf, -MAXF)
    assert V.bounds(V.sin(V.interval(-math.inf, 0.0))) == (-1.0, 1.0)
    assert V.bounds(V.cos(V.interval(1e300, 1e300))) == (-1.0, 1.0)


# -- hypothesis: adversarial floats at single intervals -----------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
unit = st.floats(0, 1)


@st.composite
def intervals(draw, elements=finite):
    a, b = draw(elements), draw(elements)
    return (min(a, b), max(a, b))


def _at(lo, hi, u):
    p = lo * (1 - u) + hi * u if math.isfinite(hi - lo) else (lo if u < 0.5 else hi)
    return min(max(p, lo), hi)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(sorted(MP_BINARY)), x=intervals(), y=intervals(), u=unit, v=unit)
@example(name="mul", x=(0.0, 0.0), y=(-1e308, 1e308), u=0.5, v=0.5)
@example(name="div", x=(1.0, 1.0), y=(5e-324, 5e-324), u=0.0, v=0.0)
@example(name="add", x=(1e308, 1e308), y=(1e308, 1e308), u=0.0, v=0.0)
@example(name="atan2", x=(-0.0, 0.0), y=(-1.0, -1.0), u=0.0, v=0.0)
def test_binary_containment_hypothesis(name, x, y, u, v):
    _check_binary(name, (np.array([x[0]]), np.array([x[1]])), (np.array([y[0]]), np.array([y[1]])),
                  np.array([[_at(*x, u)]]), np.array([[_at(*y, v)]]))


@settings(max_examples=400, deadline=None)
@given(name=st.sampled_from(sorted(MP_UNARY)), x=intervals(), u=unit)
@example(name="sin", x=(1.5707963267948966, 1.5707963267948968), u=0.5)
@example(name="cos", x=(3.141592653589793, 3.1415926535897936), u=0.5)
@example(name="acos", x=(-1.0, -1.0), u=0.0)
@example(name="sqrt", x=(-5e-324, 5e-324), u=1.0)
def test_unary_containment_hypothesis(name, x, u):
    lo, hi = np.array([x[0]]), np.array([x[1]])
    _check_unary(name, lo, hi, np.array([[_at(*x, u)]]))


@settings(max_examples=200, deadline=None)
@given(x=intervals(st.floats(-50, 50)), u=unit)
def test_sin_cos_small_range_hypothesis(x, u):
    for name in ("sin", "cos"):
        _check_unary(name, np.array([x[0]]), np.array([x[1]]), np.array([[_at(*x, u)]]))


# -- mixed operands, constants, conversions ---------------------------------------------------

SCALARS = [2, -3, 0, 1, 10**30 + 1, -(10**40) - 7, Fraction(1, 3), Fraction(-22, 7), Fraction(10**400, 3),
           Fraction(1, 10**400), 0.1, -2.5e-300, 1e300, np.float64(0.7), np.int64(5), 2**53 + 1]


def _mp_exact(c):
    if isinstance(c, Fraction):
        return mp.mpf(c.numerator) / c.denominator
    if isinstance(c, (int, np.integer)):
        return mp.mpf(int(c))
    return mp.mpf(float(c))


@pytest.mark.parametrize("c", SCALARS, ids=repr)
def test_mixed_python_operands(c):
    rng = np.random.default_rng(11)
    lo, hi = _random_intervals(rng, 300)
    x = V.interval(lo, hi)
    pts = _points(rng, lo, hi, 2)
    ops = {
        "x+c": (x + c, lambda p, q: p + q), "c+x": (c + x, lambda p, q: q + p),
        "x-c": (x - c, lambda p, q: p - q), "c-x": (c - x, lambda p, q: q - p),
        "x*c": (x * c, lambda p, q: p * q), "c*x": (c * x, lambda p, q: q * p),
        "x/c": (x / c, lambda p, q: p / q) if c != 0 else None,
        "c/x": (c / x, lambda p, q: q / p),
    }
    with mp.workdps(DPS):
        q = _mp_exact(c)
        for key, item in ops.items():
            if item is None:
                continue
            got, ref = item
            glo, ghi = V.bounds(got)
            for i in range(lo.shape[0]):
                if key == "c/x" and lo[i] <= 0 <= hi[i]:
                    assert glo[i] == -math.inf and ghi[i] == math.inf
                    continue
                for p in pts[i]:
                    _assert_in(glo[i], ghi[i], ref(_m(p), q), (key, c, lo[i], hi[i], p))


def test_array_operands_and_division_by_exact_zero():
    a = np.array([1.0, -2.0, 3.5])
    x = V.interval([0.5, 1.0, -1.0], [0.75, 2.0, 1.0])
    for got in (a * x, x - a, a / V.interval(1.0, 2.0), x + np.float64(2.0), np.float64(2.0) * x):
        assert isinstance(got, IA) and got.shape == (3,)
    lo, hi = V.bounds(a * x)
    assert np.all((lo <= a * x.lo) & (a * x.hi <= hi) | (a < 0))
    assert V.bounds(x / 0)[0][0] == -math.inf
    assert all(np.array_equal(b, np.zeros(3)) for b in V.bounds(x * 0))
    ints = V.value(np.array([2**60 + 1, 3], dtype=np.int64))
    lo, hi = V.bounds(ints)
    assert Fraction(lo[0]) <= 2**60 + 1 <= Fraction(hi[0]) and lo[1] == hi[1] == 3


@pytest.mark.parametrize(
    "p,q",
    [(1, 10), (1, 3), (-2, 3), (0, 1), (1, 2), (7, 1), (10**400 + 1, 10**400), (1, 10**400), (-(10**400), 3),
     (10**30 + 1, 1), (2**1100 + 1, 2**1000), (3, 2**1080), (1, -7), (355, 113), (10**17 + 3, 10**17)],
)
def test_rational_encloses_exactly(p, q):
    lo, hi = (float(v) for v in V.bounds(V.rational(p, q)))
    r = Fraction(p, q)
    if math.isinf(hi) or math.isinf(lo):
        assert (lo == MAXF and r > MAXF) or (hi == -MAXF and r < -MAXF)
        return
    assert Fraction(lo) <= r <= Fraction(hi)
    assert hi == lo or hi == np.nextafter(lo, math.inf)
    assert (lo == hi) == (Fraction(lo) == r)


def test_pi_radians_and_fraction_values():
    with mp.workdps(DPS):
        lo, hi = V.bounds(V.pi)
        assert _m(lo) < mp.pi < _m(hi)
        for deg in (Fraction(90), Fraction(1, 7), Fraction(-720, 11), Fraction(359999, 1000), 45):
            lo, hi = V.bounds(V.radians(deg))
            assert _m(lo) <= _mp_exact(Fraction(deg)) * mp.pi / 180 <= _m(hi)
            assert hi - lo < 1e-14 * max(1, abs(float(lo)))
        f = Fraction(1, 3)
        lo, hi = V.bounds(V.value(f))
        assert Fraction(float(lo)) < f < Fraction(float(hi))
    assert V.bounds(V.value(0.1)) == (0.1, 0.1)  # a float is its exact value
    lo, hi = V.bounds(V.value(10**30 + 1))
    assert Fraction(float(lo)) <= 10**30 + 1 <= Fraction(float(hi))
    x = V.value((np.array([1.0, 2.0]), np.array([1.5, 3.0])))
    assert x.shape == (2,) and V.bounds(x)[1][1] == 3.0
    with INTERVAL.scope():
        y = V.value(iv.mpf(1) / 3)
    lo, hi = V.bounds(y)
    assert Fraction(float(lo)) < Fraction(1, 3) < Fraction(float(hi))
    obj = V.value(np.array([Fraction(1, 3), 2], dtype=object))
    assert V.contains(obj, Fraction(1, 3))[0] and V.contains(obj, 2)[1]
    with pytest.raises(ValueError):
        V.interval(2.0, 1.0)
    with pytest.raises(TypeError):
        V.value("1")


def test_ia_constructor_and_mpmath_values():
    x = IA([1.0, float("nan"), -math.inf], [2.0, 0.0, math.inf])
    assert V.bounds(x)[0].tolist() == [1.0, -math.inf, -math.inf] and V.bounds(x)[1].tolist() == [2.0, math.inf, math.inf]
    assert V.bounds(IA(math.inf)) == (MAXF, math.inf) and IA(np.zeros((2, 3))).shape == (2, 3)
    with pytest.raises(ValueError):
        IA([1.0], [0.0])
    for v, lo, hi in ((mp.mpf(10) ** 400, MAXF, math.inf), (-(mp.mpf(2) ** -1100), -5e-324, 0.0),
                      (mp.mpf(2) ** -1074, 5e-324, 5e-324), (mp.mpf("inf"), MAXF, math.inf)):
        assert V.bounds(V.value(v)) == (lo, hi)
    with mp.workprec(200):
        third = mp.mpf(1) / 3
        lo, hi = V.bounds(V.value(third))
        assert _m(lo) < third < _m(hi) and hi == np.nextafter(lo, 1)


# -- predicates and TriArray ---------------------------------------------------------------------


def test_predicates_sound_and_exact():
    rng = np.random.default_rng(5)
    alo, ahi = _random_intervals(rng, 3000, scale=2.0)
    blo, bhi = _random_intervals(rng, 3000, scale=2.0)
    a, b = V.interval(alo, ahi), V.interval(blo, bhi)
    lt, ge0, gt0 = V.lt(a, b), V.ge0(a), V.gt0(a)
    for t in (lt, ge0, gt0):
        assert isinstance(t, TriArray) and t.shape == (3000,)
        assert not np.any(t.yes & t.no)
    assert np.array_equal(lt.yes, ahi < blo) and np.array_equal(lt.no, alo >= bhi)
    assert np.array_equal(ge0.yes, alo >= 0) and np.array_equal(ge0.no, ahi < 0)
    assert np.array_equal(gt0.yes, alo > 0) and np.array_equal(gt0.no, ahi <= 0)
    pa, pb = _points(rng, alo, ahi), _points(rng, blo, bhi)
    truth = pa < pb
    assert np.all(truth[lt.yes]) and not np.any(truth[lt.no])
    assert np.all((pa >= 0)[ge0.yes]) and not np.any((pa >= 0)[ge0.no])
    assert np.all((pa > 0)[gt0.yes]) and not np.any((pa > 0)[gt0.no])
    assert lt.yes.any() and lt.no.any() and lt.unknown.any()
    assert V.lt(V.rational(1, 3), V.rational(1, 3)).unknown  # equal enclosures cannot be ordered
    assert V.lt(1, 2).yes and V.ge0(0).yes and V.gt0(0).no


TRIS = (Tri.YES, Tri.NO, Tri.UNKNOWN)


def _ta(values):
    return TriArray([v is Tri.YES for v in values], [v is Tri.NO for v in values])


def _elems(ta):
    return [Tri.YES if y else Tri.NO if n else Tri.UNKNOWN for y, n in zip(np.ravel(ta.yes), np.ravel(ta.no))]


def test_triarray_kleene_logic_matches_tri():
    left = [a for a in TRIS for _ in TRIS]
    right = [b for _ in TRIS for b in TRIS]
    L, R = _ta(left), _ta(right)
    assert _elems(L & R) == [a & b for a, b in zip(left, right)]
    assert _elems(L | R) == [a | b for a, b in zip(left, right)]
    assert _elems(~L) == [~a for a in left]
    for t in TRIS:  # a scalar Tri on either side, broadcast
        for got in (t & R, R & t):
            assert _elems(got) == [t & b for b in right]
        for got in (t | R, R | t):
            assert _elems(got) == [t | b for b in right]
    assert isinstance(Tri.YES & R, TriArray) and isinstance(Tri.NO | R, TriArray)
    assert _elems(R & True) == [b & Tri.YES for b in right]
    assert _elems(R | np.zeros(9, bool)) == [b | Tri.NO for b in right]


def test_triarray_broadcasting_bool_and_inspection():
    a = TriArray(np.array([[True], [False], [False]]), np.array([[False], [True], [False]]))
    b = TriArray(np.array([[True, False, False, False]]), np.array([[False, True, False, False]]))
    c = a & b
    assert c.shape == (3, 4) and (a | b).shape == (3, 4)
    assert c.yes[0, 0] and c.no[1].all() and c.no[0, 1] and c.unknown[2, 0]
    for t in (a, c, c[0], c[0, 0], Tri.YES & c):
        with pytest.raises(TypeError):
            bool(t)
    with pytest.raises(TypeError):
        if c:  # noqa: SIM102 - a TriArray must not be used as a condition
            pass
    assert np.array_equal(c.maybe, ~c.no) and np.array_equal(c.known, c.yes | c.no)
    assert c[1:, 2:].shape == (2, 2) and c[0, 0].item() is Tri.YES and c[2, 2].item() is Tri.UNKNOWN
    assert len(c) == 3 and "TriArray" in repr(c)
    with pytest.raises(ValueError):
        TriArray([True], [True])
    assert np.array_equal(TriArray([True, False]).no, [False, True])
    assert isinstance(c, Tri) and c is not Tri.YES and c is not Tri.UNKNOWN  # subtype, never a member
    back = pickle.loads(pickle.dumps(c))
    assert np.array_equal(back.yes, c.yes) and np.array_equal(back.no, c.no)
    assert _elems(V.select(np.array([True, False]), TriArray([True, True]), Tri.NO)) == [Tri.YES, Tri.NO]


def test_ia_indexing_select_hull_and_helpers():
    x = V.interval(np.arange(6.0).reshape(2, 3), np.arange(6.0).reshape(2, 3) + 0.5)
    assert x.shape == (2, 3) and x[1].shape == (3,) and x[1, 2].shape == () and len(x) == 2
    assert V.bounds(x[np.array([True, False])])[0].tolist() == [[0.0, 1.0, 2.0]]
    assert V.bounds(x[:, 1])[1].tolist() == [1.5, 4.5]
    y = V.value(10.0)
    s = V.select(np.array([[True, False, True], [False, True, False]]), x, y)
    assert V.bounds(s)[0].tolist() == [[0.0, 10.0, 2.0], [10.0, 4.0, 10.0]]
    h = V.hull(x, y)
    assert V.bounds(h)[0].tolist() == x.lo.tolist() and np.all(V.bounds(h)[1] == 10.0)
    assert np.allclose(V.mid(x), x.lo + 0.25) and np.all(V.width(x) >= 0.5)
    assert V.contains(x, 1.25).tolist() == [[False, True, False], [False, False, False]]
    assert V.contains(V.interval(0.0, 1.0), Fraction(1, 3)) and not V.contains(V.value(Fraction(1, 3)), 0.3)
    assert V.contains(V.value(Fraction(1, 3)), Fraction(1, 3))
    half = V.interval(-0.5, 0.5)
    assert V.contains(V.interval(-1.0, 1.0), half) and not V.contains(V.interval(0.0, 1.0), half)
    assert V.mid(V.interval(-math.inf, math.inf)) == 0
    with pytest.raises(TypeError):
        bool(x[0, 0])
    with pytest.raises(TypeError):
        V.select(V.lt(x, 3.0), x, y)
    assert isinstance(V, VecIntervalOps) and V.rigorous and V.name == "vecinterval"
    with V.scope() as ops:  # no global state
        assert ops is V
    assert isinstance(x.lo, np.ndarray) and x.lo.dtype == np.float64 and isinstance(V.pi.lo, np.ndarray)


# -- kernels: vectorised boxes against INTERVAL at points --------------------------------------

CELLS = [
    (1, Fraction(3, 10), Fraction(75)),
    (2, Fraction(8, 5), Fraction(200)),
    (1, Fraction(3, 2), Fraction(301, 3)),
    (10, 25, Fraction(33)),
    (5, 25, Fraction(271)),
    (1, 1, Fraction(135)),
]


def _boxes(rng, cm, side, n, width=(-9, -1.5)):
    d = float(cm.d)
    lo_deg, hi_deg = HEADING_RANGE_DEG[side]
    ws = d * 10.0 ** rng.uniform(*width, n)
    s_lo = rng.uniform(0, d, n)
    s_hi = np.minimum(s_lo + ws, d)
    span = math.radians(hi_deg - lo_deg)
    wt = 10.0 ** rng.uniform(*width, n)
    t_lo = math.radians(lo_deg) + span * rng.uniform(0.001, 0.999, n)
    t_hi = np.minimum(t_lo + wt, math.radians(lo_deg) + span * 0.9995)
    t_lo = np.minimum(t_lo, t_hi)
    return (s_lo, s_hi), (t_lo, t_hi)


def _flat(v):
    if isinstance(v, tuple):
        return [w for item in v for w in _flat(item)]
    return [v]


class _Compare:
    """Checks a vectorised box result against INTERVAL values at points of the boxes."""

    def __init__(self, n):
        self.n = n
        self.narrow = self.decided = 0

    def value(self, vec, ref, i, what):
        ref_lo, ref_hi = INTERVAL.bounds(ref)
        if not (mp.isfinite(ref_lo) and mp.isfinite(ref_hi)):
            return
        lo, hi = (np.broadcast_to(b, (self.n,))[i] for b in V.bounds(V.value(vec)))
        lo, hi = mp.mpf(float(lo)), mp.mpf(float(hi))
        assert ref_lo <= hi and lo <= ref_hi, (what, lo, hi, ref_lo, ref_hi)
        with mp.workprec(400):
            if ref_hi - ref_lo <= mp.mpf(2) ** -60 * max(1, abs(ref_lo)):
                assert lo <= (ref_lo + ref_hi) / 2 <= hi, (what, lo, hi, ref_lo, ref_hi)
                self.narrow += 1

    def truth(self, vec, ref, i, what):
        if isinstance(vec, TriArray):
            yes = bool(np.broadcast_to(vec.yes, (self.n,))[i])
            no = bool(np.broadcast_to(vec.no, (self.n,))[i])
        else:
            yes, no = vec is Tri.YES, vec is Tri.NO
        assert not (yes and ref is Tri.NO), (what, "vectorised YES, point NO")
        assert not (no and ref is Tri.YES), (what, "vectorised NO, point YES")
        self.decided += yes or no


def _check_cell_case(cm, side, turn, n_boxes, n_pts, seed, width=(-9, -1.5),
                     kernels=("exit", "turn_end", "level", "turned", "exists")):
    rng = np.random.default_rng(seed)
    (s_lo, s_hi), (t_lo, t_hi) = _boxes(rng, cm, side, n_boxes, width)
    S, TH = V.interval(s_lo, s_hi), V.interval(t_lo, t_hi)
    case = f"{side.value}{turn}"
    KK = K.KERNELS[case]
    pv = cm._params(V, side, turn)
    vec = {}
    for name in kernels:
        if isinstance(KK[name], dict):
            for A, f in KK[name].items():
                vec[name, A] = f(V, *pv, S, TH)
        else:
            vec[name] = KK[name](V, *pv, S, TH)
    left, right = cm._turn_conditions(V, side, TH)
    first = cm._arc_conditions(V, side, turn, S, TH)
    xv, yv = KK["turn_end"](V, *pv, S, TH)
    ray = cm._ray_conditions(V, xv, yv)
    ray_exit = {B: cm._ray_exit(V, B, xv, yv) for B in ray}
    cmp = _Compare(n_boxes)
    ss = _points(rng, s_lo, s_hi, n_pts)
    tt = _points(rng, t_lo, t_hi, n_pts)[:, ::-1]
    with INTERVAL.scope():
        I = INTERVAL
        pi_ = cm._params(I, side, turn)
        for i in range(n_boxes):
            for s, th in zip(ss[i], tt[i]):
                sI, tI = I.value(float(s)), I.value(float(th))
                for key, v in vec.items():
                    f = KK[key[0]][key[1]] if isinstance(key, tuple) else KK[key]
                    for a, b in zip(_flat(v), _flat(f(I, *pi_, sI, tI))):
                        cmp.value(a, b, i, (case, key))
                l_ref, r_ref = cm._turn_conditions(I, side, tI)
                cmp.truth(left, l_ref, i, (case, "left"))
                cmp.truth(right, r_ref, i, (case, "right"))
                first_ref = cm._arc_conditions(I, side, turn, sI, tI)
                assert set(first_ref) == set(first)
                for A in first:
                    cmp.truth(first[A], first_ref[A], i, (case, "first", A))
                xr, yr = KK["turn_end"](I, *pi_, sI, tI)
                ray_ref = cm._ray_conditions(I, xr, yr)
                for B in ray:
                    cmp.truth(ray[B], ray_ref[B], i, (case, "ray", B))
                    cmp.value(ray_exit[B], cm._ray_exit(I, B, xr, yr), i, (case, "ray_exit", B))
    return cmp


def _cases():
    out = []
    for k, (d, r, tc) in enumerate(CELLS):
        cm = CellMap(d, r, tc)
        for side in SIDES:
            for turn in cm.turns_possible(side):
                out.append(pytest.param(k, side, turn, id=f"cell{k}-{side.value}{turn}"))
    return out


@pytest.mark.parametrize("k,side,turn", _cases())
def test_kernels_boxes_contain_point_enclosures(k, side, turn):
    cm = CellMap(*CELLS[k])
    cmp = _check_cell_case(cm, side, turn, n_boxes=10, n_pts=2, seed=1000 + 10 * k + SIDES.index(side))
    assert cmp.narrow >= 40 and cmp.decided >= 40


def test_piece_conditions_on_boxes():
    """CellMap._piece_condition (which combines array conditions with Tri.YES from _always)."""
    cm = CellMap(2, Fraction(8, 5), Fraction(200))
    rng = np.random.default_rng(9)
    decided = 0
    for side in SIDES:
        (s_lo, s_hi), (t_lo, t_hi) = _boxes(rng, cm, side, 6)
        S, TH = V.interval(s_lo, s_hi), V.interval(t_lo, t_hi)
        keys = [p.key for p in cm.pieces(side) if p.key.turn != "S"]
        conds = {key: cm._piece_condition(key, V, S, TH) for key in keys}
        cmp = _Compare(6)
        with INTERVAL.scope():
            for i in range(6):
                s, th = float(s_lo[i] / 2 + s_hi[i] / 2), float(t_lo[i] / 2 + t_hi[i] / 2)
                for key in keys:
                    ref = cm._piece_condition(key, INTERVAL, INTERVAL.value(s), INTERVAL.value(th))
                    cmp.truth(conds[key], ref, i, key)
        yes = sum(np.asarray(c.yes, dtype=int) for c in conds.values() if isinstance(c, TriArray))
        assert np.all(yes <= 1)  # pieces are disjoint
        decided += cmp.decided
    assert decided > 50


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_kernels_boxes_random_cells_slow(seed):
    """The kernel check on random cells (r/d log-uniform in [0.3, 5], arbitrary commands), more and wider boxes."""
    rng = np.random.default_rng(700 + seed)
    d = Fraction(int(rng.choice([1, 2, 5, 10])))
    r = Fraction(math.exp(rng.uniform(math.log(0.3), math.log(5)))).limit_denominator(1000) * d
    cm = CellMap(d, r, Fraction(int(rng.integers(0, 360000)), 1000))
    for side in SIDES:
        for turn in cm.turns_possible(side):
            seed_ = int(rng.integers(2**31))
            cmp = _check_cell_case(cm, side, turn, n_boxes=15, n_pts=3, seed=seed_, width=(-12, -0.5))
            assert cmp.narrow >= 60
