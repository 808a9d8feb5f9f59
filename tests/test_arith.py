"""Backends: Tri logic, exact constants, enclosure correctness and narrowness, precision scoping."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from mpmath import iv, mp

from vfexact.arith import FLOAT, IntervalOps, Tri, ball_ops
from vfexact.arith.intervals import interval_precision

RIGOROUS = [IntervalOps(113)] + ([ball_ops(113)] if ball_ops(113) is not None else [])


def test_tri_bool_raises_and_kleene_logic():
    with pytest.raises(TypeError):
        bool(Tri.UNKNOWN)
    with pytest.raises(TypeError):
        bool(Tri.YES)
    assert (Tri.YES & Tri.UNKNOWN) is Tri.UNKNOWN
    assert (Tri.NO & Tri.UNKNOWN) is Tri.NO
    assert (Tri.YES | Tri.UNKNOWN) is Tri.YES
    assert (Tri.NO | Tri.UNKNOWN) is Tri.UNKNOWN
    assert ~Tri.UNKNOWN is Tri.UNKNOWN and ~Tri.YES is Tri.NO


@pytest.mark.parametrize("ops", RIGOROUS, ids=lambda o: o.name)
def test_rational_is_exact_tenth(ops):
    with ops.scope():
        tenth = ops.rational(1, 10)
        lo, hi = ops.bounds(tenth)
    with mp.workprec(300):
        assert mp.mpf(lo) * 10 <= 1 <= mp.mpf(hi) * 10
        assert mp.mpf(hi) - mp.mpf(lo) < mp.mpf(2) ** -100


@pytest.mark.parametrize("ops", RIGOROUS, ids=lambda o: o.name)
@settings(max_examples=200, deadline=None)
@given(x=st.floats(-1, 1), y=st.floats(0.01, 100))
@example(x=1.0, y=1.0)
@example(x=-1.0, y=0.01)
@example(x=0.0, y=1e-2)
@example(x=0.125, y=54.125)  # mpmath's iv.atan2 alone rounds this lower bound inward
def test_elementary_enclosures_contain_50_digit_values(ops, x, y):
    """Each elementary operation encloses mpmath's 50-digit value and is narrow."""
    with ops.scope():
        X, Y = ops.value(x), ops.value(y)
        got = {
            "sin": ops.sin(Y), "cos": ops.cos(Y), "sqrt": ops.sqrt(Y), "asin": ops.asin(X),
            "acos": ops.acos(X), "atan2": ops.atan2(X, Y), "div": X / Y, "sqr": ops.sqr(X),
            "pi": ops.pi,
        }
    with mp.workdps(50):
        X, Y = mp.mpf(x), mp.mpf(y)
        ref = {
            "sin": mp.sin(Y), "cos": mp.cos(Y), "sqrt": mp.sqrt(Y), "asin": mp.asin(X),
            "acos": mp.acos(X), "atan2": mp.atan2(X, Y), "div": X / Y, "sqr": X * X, "pi": mp.pi,
        }
        for k, v in ref.items():
            lo, hi = ops.bounds(got[k])
            lo, hi = mp.mpf(lo), mp.mpf(hi)
            assert lo <= v <= hi, (k, x, y)
            assert hi - lo < mp.mpf(10) ** -12, (k, x, y, hi - lo)


@pytest.mark.parametrize("ops", RIGOROUS, ids=lambda o: o.name)
def test_comparisons_three_valued(ops):
    with ops.scope():
        a = ops.rational(1, 3)
        b = ops.rational(1, 3)
        assert ops.lt(a, ops.rational(1, 2)) is Tri.YES
        assert ops.lt(ops.rational(1, 2), a) is Tri.NO
        assert ops.lt(a, b) is Tri.UNKNOWN  # equal enclosures cannot be ordered
        assert ops.gt0(a - b) is Tri.UNKNOWN


def test_domain_clamping_only_where_sound():
    ops = IntervalOps(113)
    with ops.scope():
        one = ops.rational(1, 1)
        near = ops.sqr(ops.sqrt(ops.rational(2, 1))) / 2  # encloses 1, slightly wider
        lo, hi = ops.bounds(ops.asin(near))
        with mp.workprec(300):
            assert lo <= mp.pi / 2 <= hi
        lo, hi = ops.bounds(ops.asin(one + 1))  # outside the domain: the whole line
        assert lo == -mp.inf and hi == mp.inf


def test_interval_precision_is_scoped_and_restored():
    before_iv, before_mp = iv.prec, mp.prec
    ops = IntervalOps(200)
    with ops.scope():
        assert iv.prec == 200
    assert iv.prec == before_iv
    with pytest.raises(ZeroDivisionError):
        with interval_precision(300):
            1 / 0
    assert iv.prec == before_iv and mp.prec == before_mp


def test_ball_precision_restored():
    ops = ball_ops(150)
    if ops is None:
        pytest.skip("python-flint not installed")
    import flint

    before = flint.ctx.prec
    with pytest.raises(RuntimeError):
        with ops.scope():
            assert flint.ctx.prec == 150
            raise RuntimeError
    assert flint.ctx.prec == before


def test_float_backend_vectorised_matches_loop():
    xs = np.linspace(-1, 1, 101)
    vec = FLOAT.asin(FLOAT.value(xs))
    loop = np.array([math.asin(x) for x in xs])
    assert np.allclose(vec, loop, rtol=0, atol=1e-15)
    assert FLOAT.rational(1, 10) == 0.1


def test_generated_kernels_use_no_float_literals():
    """Constants in the kernels are ints or ops.rational(p, q), never float literals."""
    import io
    import tokenize

    import vfexact._generated.kernels as k

    with open(k.__file__, encoding="utf-8") as fh:
        toks = list(tokenize.generate_tokens(io.StringIO(fh.read()).readline))
    numbers = [t.string for t in toks if t.type == tokenize.NUMBER]
    assert numbers and all(n.isdigit() for n in numbers), sorted(set(n for n in numbers if not n.isdigit()))


@pytest.mark.parametrize("ops", RIGOROUS, ids=lambda o: o.name)
def test_domain_edges_give_finite_sound_enclosures(ops):
    """An argument enclosure that reaches past the domain edge (a tangency: sqrt(r^2 - x^2)
    with x = r, asin(x / r) with x = r) still gives a finite enclosure of the true value."""
    with ops.scope():
        third = ops.rational(1, 3)
        one = third * 3  # encloses 1, reaching past it
        zero = one - 1  # encloses 0, reaching below it
        got = {"sqrt": ops.sqrt(zero), "asin": ops.asin(one), "acos": ops.acos(one), "asin-": ops.asin(-one)}
    with mp.workprec(300):
        ref = {"sqrt": mp.mpf(0), "asin": mp.pi / 2, "acos": mp.mpf(0), "asin-": -mp.pi / 2}
        for k, v in ref.items():
            lo, hi = ops.bounds(got[k])
            assert lo <= v <= hi and hi - lo < mp.mpf(10) ** -12, (k, lo, hi)
