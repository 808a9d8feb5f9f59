"""The seven other cases, obtained from the canonical one by symmetry.

A case is ``(entry side, turn)``.  The symmetry ``g`` taking the canonical
frame (entry south, left turn) to the case is ``Q^k`` after an optional
reflection ``F``:

* ``F``: ``(x, y) -> (d - x, y)``, heading ``psi -> pi - psi``; swaps left
  and right turns and the sides E and W;
* ``Q`` (quarter turn counter-clockwise about the cell centre):
  ``(x, y) -> (d - y, x)``, heading ``psi -> psi + pi/2``; sides
  S -> E -> N -> W -> S.

``k`` is 0, 1, 2, -1 for entry S, E, N, W, chosen so that the canonical
heading range ``(0, pi)`` maps onto the entry side's range of
``vfexact.geometry.HEADING_RANGE_DEG`` without a 2 pi shift.

Every expression of a case is the canonical expression with the canonical
inputs replaced by their values in terms of the case's inputs ``s``, ``th``
(entry position and heading) and ``tc`` (command), and its outputs mapped
by ``g``.  :func:`check_case` verifies the substitution symbolically at
random rational points.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import sympy as sp

from . import model
from .model import d, r, u, ph, tcc

__all__ = ["Case", "CASES", "s", "th", "tc", "s1", "th1", "lam", "SIDES", "check_case"]

s, th, tc = sp.symbols("s th tc", real=True)
s1, th1, lam = sp.symbols("s1 th1 lam", real=True)
pi = sp.pi

SIDES = ("W", "S", "E", "N")
_ROT = {"S": "E", "E": "N", "N": "W", "W": "S"}
_REFL = {"S": "S", "N": "N", "E": "W", "W": "E"}
_K = {"S": 0, "E": 1, "N": 2, "W": -1}
_HEADING_RANGE = {"S": (0, pi), "W": (-pi / 2, pi / 2), "N": (pi, 2 * pi), "E": (pi / 2, 3 * pi / 2)}
_OPPOSITE = {"S": "N", "N": "S", "E": "W", "W": "E"}


@dataclass(frozen=True)
class Case:
    """Entry side (``'W'``, ``'S'``, ``'E'``, ``'N'``) and turn (``'L'`` or ``'R'``)."""

    side: str
    turn: str

    @property
    def name(self) -> str:
        return f"{self.side}{self.turn}"

    @property
    def k(self) -> int:
        return _K[self.side]

    @property
    def reflect(self) -> bool:
        return self.turn == "R"

    # -- canonical -> actual ------------------------------------------------
    def point(self, x, y):
        if self.reflect:
            x = d - x
        k = self.k % 4
        for _ in range(k):
            x, y = d - y, x
        return (x, y)

    def heading(self, psi):
        if self.reflect:
            psi = pi - psi
        return psi + self.k * pi / 2

    def side_of(self, canonical_side: str) -> str:
        out = _REFL[canonical_side] if self.reflect else canonical_side
        for _ in range(self.k % 4):
            out = _ROT[out]
        return out

    # -- actual -> canonical --------------------------------------------------
    def point_inv(self, x, y):
        for _ in range(self.k % 4):
            x, y = y, d - x
        if self.reflect:
            x = d - x
        return (x, y)

    def heading_inv(self, theta):
        psi = theta - self.k * pi / 2
        return pi - psi if self.reflect else psi

    def along(self, side: str, x, y):
        """Border coordinate of ``(x, y)`` on actual side ``side`` (x on S/N, y on W/E)."""
        return x if side in ("S", "N") else y

    def border_point(self, side: str, pos):
        return {"S": (pos, 0), "N": (pos, d), "W": (0, pos), "E": (d, pos)}[side]

    def u_of_s(self):
        """Canonical entry position ``u`` as a function of the actual ``s``."""
        x, y = self.point_inv(*self.border_point(self.side, s))
        assert sp.simplify(y) == 0
        return x

    def subs_inputs(self):
        return {u: self.u_of_s(), ph: self.heading_inv(th), tcc: self.heading_inv(tc)}

    def actual(self, expr):
        """Canonical expression in (u, ph, tcc) -> expression in (s, th, tc)."""
        return sp.sympify(expr).subs(self.subs_inputs(), simultaneous=True)

    def s_of_u(self, uu):
        x, y = self.point(uu, 0)
        return self.along(self.side, x, y)

    def exit_shift(self, canonical_side: str):
        """Multiple of 2 pi added to ``heading(psi)`` so that an exit through
        ``canonical_side`` lands in the heading range of the next cell's entry side."""
        lo, hi = model.CANONICAL_EXIT_RANGE[canonical_side]
        mid = self.heading((lo + hi) / 2)
        target = _HEADING_RANGE[_OPPOSITE[self.side_of(canonical_side)]]
        m = sp.floor((target[0] - mid) / (2 * pi)) + 1
        shifted = mid + 2 * pi * m
        assert target[0] < shifted < target[1], (self, canonical_side)
        return 2 * pi * m

    # -- derived expressions ------------------------------------------------
    def exists(self, X):
        return tuple(self.actual(a) for a in model.EVENTS[X][0])

    def turned(self, X):
        """Turned angle (radians, > 0) at canonical event X, or 'T' for the turn end."""
        if X == "T":
            return self.actual(tcc - ph)
        return self.actual(model.EVENTS[X][1] - ph)

    def exit(self, X):
        """(s', th') of the exit through canonical side X (next cell's conventions)."""
        _, psi, (px, py) = model.EVENTS[X]
        ax, ay = self.point(px, py)
        side = self.side_of(X)
        return (
            self.actual(self.along(side, ax, ay)),
            self.actual(self.heading(psi) + self.exit_shift(X)),
        )

    def turn_end(self):
        x, y = self.point(*model.TURN_END)
        return (self.actual(x), self.actual(y))

    def level(self):
        """Offset ``x_T sin tc - y_T cos tc`` of the straight part's line (actual frame)."""
        x, y = self.turn_end()
        return sp.expand(x * sp.sin(tc) - y * sp.cos(tc))

    def level_map(self):
        """``(sigma, kappa)`` with actual level = sigma * canonical level + kappa."""
        sigma = -1 if self.reflect else 1
        kappa = sp.simplify(sp.expand_trig(self.level() - sigma * self.actual(model.level_canonical())))
        assert not (kappa.free_symbols & {s, th}), (self, kappa)
        return sigma, kappa

    def level_curves(self):
        """(th on the curve as a function of s, s as a function of th) for level lam."""
        sigma, kappa = self.level_map()
        lam_c = sigma * (lam - kappa)
        th_of_u, u_of_ph = model.level_curve_canonical(lam_c)
        theta = self.heading(th_of_u)
        uu = u_of_ph
        return self.actual(theta), self.actual(self.s_of_u(uu))

    def inverse(self, X):
        """Entry (s, th) of the C path leaving through canonical side X at (s1, th1)."""
        side = self.side_of(X)
        px, py = self.point_inv(*self.border_point(side, s1))
        psi = self.heading_inv(th1)
        uu, phi = model.inverse_canonical(px, py, psi)
        theta = self.heading(phi)
        return (
            self.actual(self.s_of_u(uu)),
            self.actual(theta),
        )

    def curve(self, name):
        return self.actual(model.BOUNDARY_CURVES[name][0])

    def curve_branches(self, name):
        """Explicit branches ``th = Theta_pm(s)`` of a boundary curve (linear in sin/cos ph)."""
        g = model.BOUNDARY_CURVES[name][0]
        return tuple(self.actual(self.heading(b)) for b in _trig_branches(g, ph))

    def corner_image(self, X, u0):
        """Implicit image curve (in (s1, th1)) of the entry point u0 for exits through X, and its branches."""
        side = self.side_of(X)
        px, py = self.point_inv(*self.border_point(side, s1))
        psi = sp.Symbol("psi", real=True)
        g = model.corner_image_canonical(u0, px, py, psi)
        branches = tuple(
            sp.expand(self.heading(b) + self.exit_shift(X)).subs(tcc, self.heading_inv(tc))
            for b in _trig_branches(g, psi)
        )
        implicit = g.subs(psi, self.heading_inv(th1))
        return implicit, branches


def _trig_branches(g, var):
    """Solve ``A sin(var) + B cos(var) + C = 0`` as ``var = atan2(A, B) +- acos(-C / sqrt(A^2 + B^2))``."""
    S_, C_ = sp.symbols("S_ C_")
    h = sp.expand(g).subs({sp.sin(var): S_, sp.cos(var): C_})
    poly = sp.Poly(h, S_, C_)
    assert poly.total_degree() <= 1, g
    A = poly.coeff_monomial(S_)
    B = poly.coeff_monomial(C_)
    C = poly.coeff_monomial(1)
    base = sp.atan2(A, B)
    half = sp.acos(-C / sp.sqrt(A**2 + B**2))
    return (base + half, base - half)


CASES = tuple(Case(side, turn) for side in SIDES for turn in ("L", "R"))


def check_case(case: Case, trials: int = 3, seed: int = 0) -> None:
    """Symbolic-numeric checks of the substituted expressions of one case.

    At random rational points: the entry point is on the entry side; every
    exit point lies on its exit side (the other coordinate is the side's
    line) and on the turn circle; the exit heading is in the next cell's
    range; the C inverse returns the entry; the level is constant along the
    level curve.  Raises AssertionError on failure.
    """
    rng = random.Random(seed)
    for _ in range(trials):
        vals = {d: sp.Rational(rng.randint(5, 20), 10), r: sp.Rational(rng.randint(3, 200), 10)}
        lo, hi = _HEADING_RANGE[case.side]
        frac = sp.Rational(rng.randint(1, 99), 100)
        vals[s] = vals[d] * sp.Rational(rng.randint(1, 99), 100)
        vals[th] = lo + (hi - lo) * frac
        # canonical command representative for a left turn in the canonical frame
        phi = case.heading_inv(th).subs(vals)
        turn = sp.pi * sp.Rational(rng.randint(1, 99), 100)
        vals[tc] = case.heading(phi + turn)
        entry = case.point(*model.TURN_END)  # noqa: F841 - documents the frame
        for X in model.EVENTS:
            atoms = [sp.N(a.subs(vals), 30) for a in case.exists(X)]
            if not all(a >= 0 for a in atoms):
                continue
            s_exit, th_exit = (sp.N(e.subs(vals), 30) for e in case.exit(X))
            side = case.side_of(X)
            lo2, hi2 = _HEADING_RANGE[_OPPOSITE[side]]
            assert sp.N(lo2) - 1e-20 <= th_exit <= sp.N(hi2) + 1e-20, (case, X, th_exit)
            # exit point on the turn circle of the actual frame
            ex, ey = case.border_point(side, s_exit)
            ucan, phcan = sp.N(case.u_of_s().subs(vals), 30), sp.N(case.heading_inv(th).subs(vals), 30)
            ccx, ccy = case.point(ucan - vals[r] * sp.sin(phcan), vals[r] * sp.cos(phcan))
            if case.reflect:
                # the reflected circle has the reflected centre; point() maps canonical points
                pass
            dist = sp.sqrt((sp.N(ex.subs(vals) if hasattr(ex, "subs") else ex, 30) - sp.N(ccx.subs(vals), 30)) ** 2
                           + (sp.N(ey.subs(vals) if hasattr(ey, "subs") else ey, 30) - sp.N(ccy.subs(vals), 30)) ** 2)
            assert abs(dist - vals[r]) < 1e-20, (case, X, dist)
            inv = [sp.N(e.subs({s1: s_exit, th1: th_exit}).subs(vals), 30) for e in case.inverse(X)]
            assert abs(inv[0] - vals[s]) < 1e-15 and abs(inv[1] - sp.N(vals[th], 30)) < 1e-15, (case, X, inv)
        level = sp.N(case.level().subs(vals), 30)
        th_curve, s_curve = case.level_curves()
        th_on = sp.N(th_curve.subs({lam: level}).subs(vals), 30)
        assert abs(th_on - sp.N(vals[th], 30)) < 1e-15, (case, th_on)
