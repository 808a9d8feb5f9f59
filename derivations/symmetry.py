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
by ``g``.  The Theta families and their Phi curves (images under each C
exit: implicit, explicit branches, parametric) are substituted the same way
(:meth:`Case.image_curve`, :meth:`Case.image_parametric`).
:func:`check_case` verifies the substitution at random rational points.
"""

from __future__ import annotations

import functools
import random
from dataclasses import dataclass

import sympy as sp

from . import model
from .model import d, r, u, ph, tcc

__all__ = ["Case", "CASES", "s", "th", "tc", "s1", "th1", "lam", "SIDES", "check_case", "check_phi_case", "model_on_side"]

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

    @functools.lru_cache(maxsize=None)
    def u_of_s(self):
        """Canonical entry position ``u`` as a function of the actual ``s``."""
        x, y = self.point_inv(*self.border_point(self.side, s))
        assert sp.simplify(y) == 0
        return x

    @functools.lru_cache(maxsize=None)
    def subs_inputs(self):
        return {u: self.u_of_s(), ph: self.heading_inv(th), tcc: self.heading_inv(tc)}

    def actual(self, expr):
        """Canonical expression in (u, ph, tcc) -> expression in (s, th, tc)."""
        return sp.sympify(expr).subs(self.subs_inputs(), simultaneous=True)

    def s_of_u(self, uu):
        x, y = self.point(uu, 0)
        return self.along(self.side, x, y)

    @functools.lru_cache(maxsize=None)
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

    @functools.lru_cache(maxsize=None)
    def exit(self, X):
        """(s', th') of the exit through canonical side X (next cell's conventions)."""
        _, psi, (px, py) = model.EVENTS[X]
        ax, ay = self.point(px, py)
        side = self.side_of(X)
        return (
            self.actual(self.along(side, ax, ay)),
            self.actual(self.heading(psi) + self.exit_shift(X)),
        )

    @functools.lru_cache(maxsize=None)
    def turn_end(self):
        x, y = self.point(*model.TURN_END)
        return (self.actual(x), self.actual(y))

    @functools.lru_cache(maxsize=None)
    def level(self):
        """Offset ``x_T sin tc - y_T cos tc`` of the straight part's line (actual frame)."""
        x, y = self.turn_end()
        return sp.expand(x * sp.sin(tc) - y * sp.cos(tc))

    @functools.lru_cache(maxsize=None)
    def level_map(self):
        """``(sigma, kappa)`` with actual level = sigma * canonical level + kappa."""
        sigma = -1 if self.reflect else 1
        kappa = sp.simplify(sp.expand_trig(self.level() - sigma * self.actual(model.level_canonical())))
        assert not (kappa.free_symbols & {s, th}), (self, kappa)
        return sigma, kappa

    @functools.lru_cache(maxsize=None)
    def level_curves(self):
        """(th on the curve as a function of s, s as a function of th) for level lam."""
        sigma, kappa = self.level_map()
        lam_c = sigma * (lam - kappa)
        th_of_u, u_of_ph = model.level_curve_canonical(lam_c)
        theta = self.heading(th_of_u)
        uu = u_of_ph
        return self.actual(theta), self.actual(self.s_of_u(uu))

    @functools.lru_cache(maxsize=None)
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

    @functools.lru_cache(maxsize=None)
    def curve_branches(self, name):
        """Explicit branches ``th = Theta_pm(s)`` of a boundary curve (linear in sin/cos ph)."""
        g = model.BOUNDARY_CURVES[name][0]
        return tuple(self.actual(self.heading(b)) for b in _trig_branches(g, ph))

    # -- Theta families and their images (Phi curves) ---------------------------
    def family_parameter(self, name):
        """The symbol a family is parametrised by: ``th`` on an entry end, else ``s``."""
        return th if model.THETA_FAMILIES[name][0] == "entry" else s

    def family_implicit(self, name):
        """Family ``name`` as an implicit curve in the actual entry plane (zero on it)."""
        kind, data, _ = model.THETA_FAMILIES[name]
        if kind == "entry":
            return s - self.s_of_u(data)
        if kind == "heading":
            return th - self.actual(self.heading(data))
        return self.curve(name)

    @functools.lru_cache(maxsize=None)
    def family_points(self, name):
        """Points ``(s, th)`` of the family as functions of its parameter, one per branch."""
        kind, data, _ = model.THETA_FAMILIES[name]
        if kind == "entry":
            return ((self.s_of_u(data), th),)
        if kind == "heading":
            return ((s, self.actual(self.heading(data))),)
        return tuple((s, b) for b in self.curve_branches(name))

    def image_parametric(self, name, X):
        """The image of family ``name`` under the C exit through canonical side X:
        ``(s'(t), th'(t)) = (p(P(t)), a(P(t)))`` for each branch point ``P(t)`` of the family."""
        exit_s, exit_th = self.exit(X)
        out = []
        for ps, pth in self.family_points(name):
            sub = {s: ps, th: pth}
            out.append((exit_s.xreplace(sub), exit_th.xreplace(sub)))
        return tuple(out)

    @functools.lru_cache(maxsize=None)
    def image_curve(self, name, X):
        """Closed-form image of family ``name`` under the C exit through canonical side X.

        Returns ``(implicit, branches, position)``: ``implicit(s1, th1)`` is zero
        on the image (:func:`derivations.model.image_form`); ``branches`` the
        explicit exit headings ``th1 = Phi(s1)`` on it (next cell's
        conventions, up to multiples of 2 pi); ``position`` the exit position
        of a vertical component ``s1 = const`` (the family's circles pass
        through a point of the exit side) or ``None``.
        """
        side = self.side_of(X)
        px, py = self.point_inv(*self.border_point(side, s1))
        psi = sp.Symbol("psi", real=True)
        g = model.image_form(name, px, py, psi)
        tc_sub = {tcc: self.heading_inv(tc)}
        implicit = sp.expand(g.subs(psi, self.heading_inv(th1)).subs(tc_sub))
        position = None
        through = model.through_point(name)
        if through is not None and model_on_side(X, through):
            ax, ay = self.point(*through)
            position = sp.simplify(self.along(side, ax, ay))
            q, rem = sp.div(sp.Poly(g, s1), sp.Poly(s1 - position, s1))
            assert rem.is_zero, (self, name, X)
            g = q.as_expr()
        if name.startswith("turn_on_"):
            raw = (tcc,)
        else:
            raw = _trig_branches(g, psi)
        branches = tuple(sp.expand(self.heading(b) + self.exit_shift(X)).subs(tc_sub) for b in raw)
        return implicit, branches, position

    def level_on_family(self, name):
        """CS level ``lam`` along the family, one per branch point (a function of its parameter)."""
        lev = self.level()
        return tuple(lev.xreplace({s: ps, th: pth}) for ps, pth in self.family_points(name))


def model_on_side(X: str, point) -> bool:
    """Whether the canonical point lies on the line of canonical side X."""
    x, y = point
    return {"N": y == d, "S": y == 0, "E": x == d, "W": x == 0}[X]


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

    At random rational points (30 significant digits): every exit that
    exists lies on its exit side at distance ``r`` from the turn centre (the
    canonical centre mapped by the case's symmetry), its heading is in the
    next cell's range, and the C inverse returns the entry; the level is
    constant along the level curve through the entry.  Raises AssertionError.
    """
    rng = random.Random(seed)
    for _ in range(trials):
        vals = {d: sp.Rational(rng.randint(5, 20), 10), r: sp.Rational(rng.randint(3, 200), 10)}
        lo, hi = _HEADING_RANGE[case.side]
        vals[s] = vals[d] * sp.Rational(rng.randint(1, 99), 100)
        vals[th] = lo + (hi - lo) * sp.Rational(rng.randint(1, 99), 100)
        # a command that the case turns towards: canonical turn of (0, pi) from the entry
        phi = case.heading_inv(th).subs(vals)
        vals[tc] = case.heading(phi + sp.pi * sp.Rational(rng.randint(1, 99), 100))
        ucan = sp.N(case.u_of_s().subs(vals), 30)
        phcan = sp.N(phi, 30)
        centre = [sp.N(c.subs(vals), 30) for c in case.point(ucan - vals[r] * sp.sin(phcan), vals[r] * sp.cos(phcan))]
        for X in model.EVENTS:
            if not all(sp.N(a.subs(vals), 30) >= 0 for a in case.exists(X)):
                continue
            s_exit, th_exit = (sp.N(e.subs(vals), 30) for e in case.exit(X))
            side = case.side_of(X)
            lo2, hi2 = _HEADING_RANGE[_OPPOSITE[side]]
            assert sp.N(lo2) - 1e-20 <= th_exit <= sp.N(hi2) + 1e-20, (case, X, th_exit)
            ex, ey = (sp.N(sp.sympify(c).subs(vals), 30) for c in case.border_point(side, s_exit))
            dist = sp.sqrt((ex - centre[0]) ** 2 + (ey - centre[1]) ** 2)
            assert abs(dist - vals[r]) < 1e-20, (case, X, dist)
            inv = [sp.N(e.subs({s1: s_exit, th1: th_exit}).subs(vals), 30) for e in case.inverse(X)]
            assert abs(inv[0] - vals[s]) < 1e-15 and abs(inv[1] - sp.N(vals[th], 30)) < 1e-15, (case, X, inv)
        level = sp.N(case.level().subs(vals), 30)
        th_curve, _ = case.level_curves()
        th_on = sp.N(th_curve.subs({lam: level}).subs(vals), 30)
        assert abs(th_on - sp.N(vals[th], 30)) < 1e-15, (case, th_on)


def check_phi_case(case: Case, trials: int = 2, seed: int = 0) -> int:
    """Numeric check (mpmath, 30 digits) of the Phi curves of one case.

    For every C exit and every family that can bound it (except
    ``turn_on_*``, whose closed form describes only its bounding part), at
    random parameters: the parametric image ``image_parametric`` -- the exit
    formula composed with the family's points -- satisfies the implicit
    image (``image_curve``, derived independently from the turn circle) and
    matches one of its explicit branches or its vertical component.  Points
    where the family or the exit formula is not real are skipped.  Returns
    the number of points checked; raises AssertionError on a mismatch.
    """
    import mpmath

    rng = random.Random(seed)
    checked = 0
    with mpmath.workdps(30):
        for X in sorted(model.C_FAMILIES):
            for name in model.C_FAMILIES[X]:
                if name.startswith("turn_on_"):
                    continue
                implicit, branches, position = case.image_curve(name, X)
                t = case.family_parameter(name)
                f_imp = sp.lambdify((d, r, tc, s1, th1), implicit, "mpmath")
                f_br = [sp.lambdify((d, r, tc, s1), b, "mpmath") for b in branches]
                f_pos = None if position is None else sp.lambdify((d, r, tc), position, "mpmath")
                for ps, pth in case.image_parametric(name, X):
                    f_par = sp.lambdify((d, r, tc, t), (ps, pth), "mpmath")
                    for _ in range(trials):
                        args = (mpmath.mpf(1), mpmath.mpf(rng.randint(3, 100)) / 10, mpmath.mpf(rng.uniform(0, 6.28)))
                        tv = mpmath.mpf(rng.uniform(0, 1) if t == s else rng.uniform(0, 6.28))
                        try:
                            S1, T1 = (mpmath.mpmathify(v) for v in f_par(*args, tv))
                        except (ValueError, ZeroDivisionError):
                            continue
                        if any(abs(mpmath.im(v)) > mpmath.mpf(10) ** -20 for v in (S1, T1)):
                            continue
                        S1, T1 = mpmath.re(S1), mpmath.re(T1)
                        assert abs(f_imp(*args, S1, T1)) < mpmath.mpf(10) ** -18, (case, X, name)
                        dist = [abs(S1 - f_pos(*args))] if f_pos else []
                        for fb in f_br:
                            v = mpmath.mpmathify(fb(*args, S1))
                            if abs(mpmath.im(v)) < mpmath.mpf(10) ** -20:
                                dist.append(abs((mpmath.re(v) - T1 + mpmath.pi) % (2 * mpmath.pi) - mpmath.pi))
                        assert dist and min(dist) < mpmath.mpf(10) ** -15, (case, X, name, dist)
                        checked += 1
    return checked
