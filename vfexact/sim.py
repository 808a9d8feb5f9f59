"""Reference trajectory simulator: closed-form arcs and segments, no time stepping.

This is the independent reference that the rest of vfexact is checked
against.  It follows one trajectory through the grid exactly as
``docs/model.md`` describes:

* In a free cell with command ``θc`` the heading error ``e = wrap(θc − θ)``
  in ``(−180°, 180°]`` selects the path: ``e = 0`` straight (S); ``e > 0``
  a left turn (L) of radius ``r`` until ``θ = θc``, then straight (LS);
  ``e < 0`` likewise to the right (R, RS); ``e = 180°`` is a tie, resolved by
  the scenario's ``tie`` rule (``both`` explores both turns; the start is
  unsafe if either continuation is).
* A heading that completed its turn is kept as the *exact* commanded heading
  (a :class:`~fractions.Fraction` in degrees), so errors of exactly 0 and
  180° in the next cell are decided exactly, on the scenario's exact
  headings.  Headings after a partial turn are numbers (radians).
* Positions inside a cell are kept in cell-local coordinates ``[0, d]²``; a
  border crossing sets the crossed coordinate exactly to ``0`` or ``d``, so
  nothing drifts from cell to cell and revisited states compare exactly.
* Obstacles are closed: touching an obstacle cell's border or vertex reaches
  it, and so does touching the map edge under ``outside = "obstacle"``.
  Entering a goal cell is safe.  Under ``outside = "exit"`` leaving the map
  is safe.  A revisited state (cell, entry point, heading) is a loop, safe.
  A step budget ends the run as ``budget``: undecided, never safe.

Two arithmetic precisions: IEEE float64 (``digits=None``), and mpmath at a
chosen number of significant decimal digits (``digits=50``) for re-checking
borderline cases.  Where float64 cannot tell an exact coincidence from a near
miss (an error within 1e-9 of 0 or 180 degrees, a turn ending within 1e-9 of
a border, near-tangency, an exit within 1e-9·d of a corner), the whole run is
repeated at 60 digits, where agreement within 10^-40 counts as the exact
coincidence (``docs/model-decisions.md``, item 11).  The simulator is a
reference, not a certificate: it is not used to decide a verdict in the exact
verifier.

Measure-zero conventions of this simulator (docs/model.md, "Measure-zero cases"),
each recorded in :attr:`SimResult.events` when it happens:

* a tangential touch (``graze``) of a border: the vehicle stays under its
  cell's command; if the touched neighbour is an obstacle (or the map edge
  under ``"obstacle"``) the obstacle is reached;
* an exit exactly through a vertex: all cells at the vertex are touched; the
  vehicle passes into the cell its motion (direction, then curvature) goes
  into; where even that is ambiguous (flying exactly along a grid line) both
  cells are explored and the worse outcome counts;
* flying exactly along a grid line: the cell across the line is touched all
  along, so an obstacle there is reached.
"""

from __future__ import annotations

import enum
import math
from contextlib import contextmanager
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Iterator

from .errors import InputError
from .geometry import HEADING_RANGE_DEG, Side
from .scenario import CellKind, Outside, Scenario, Tie, exact_text, heading_degrees
from .turnrule import heading_error_deg, tie_sigmas

__all__ = [
    "Outcome",
    "Piece",
    "SimResult",
    "CellPassage",
    "simulate",
    "cell_exit",
    "deg_to_rad",
]


class Outcome(str, enum.Enum):
    """How a trajectory ends."""

    OBSTACLE = "obstacle"  #: reached restricted airspace (or the map edge under outside="obstacle")
    GOAL = "goal"  #: entered a goal cell first: safe
    EXIT = "exit"  #: left the map under outside="exit": safe
    LOOP = "loop"  #: revisited a state: circulates forever, safe
    BUDGET = "budget"  #: step budget exhausted: undecided, never safe

    @property
    def unsafe(self) -> bool:
        return self is Outcome.OBSTACLE

    @property
    def decided(self) -> bool:
        return self is not Outcome.BUDGET


# Precedence when several tie continuations end differently: the worst first.
_PRECEDENCE = {Outcome.OBSTACLE: 0, Outcome.BUDGET: 1, Outcome.LOOP: 2, Outcome.EXIT: 3, Outcome.GOAL: 4}


def deg_to_rad(q: Fraction | int | float) -> float:
    """float64 radians of a heading in degrees; the one conversion every float path uses."""
    return float(q) * math.pi / 180.0


# ---------------------------------------------------------------------------
# arithmetic backends
# ---------------------------------------------------------------------------


class FloatOps:
    name = "float64"

    def __init__(self) -> None:
        self.pi = math.pi
        self.two_pi = 2.0 * math.pi
        self.zero = 0.0
        self.sin = math.sin
        self.cos = math.cos
        self.asin = math.asin
        self.acos = math.acos
        self.sqrt_half = math.sqrt(0.5)
        #: below this difference two computed angles are "too close to call" in float64:
        #: the whole run is repeated in mpmath at ``escalate_digits`` digits
        self.eps = 1e-9
        self.escalate_digits = ESCALATE_DIGITS

    def num(self, v: Any) -> float:
        return float(v)

    def rad(self, q: Fraction) -> float:
        return deg_to_rad(q)

    def mod2pi(self, x: float) -> float:
        y = math.fmod(x, self.two_pi)
        if y < 0.0:
            y += self.two_pi
        if y >= self.two_pi:  # fmod + two_pi can round up to two_pi
            y = 0.0
        return y

    @contextmanager
    def context(self) -> Iterator[None]:
        yield


class MpOps:
    def __init__(self, digits: int) -> None:
        import mpmath

        self._mpmath = mpmath
        self.digits = digits
        self.name = f"mpmath-{digits}"
        #: two computed angles closer than this are taken as equal (the rounding
        #: error of a trajectory's history stays far below it)
        self.eps = self._mpmath.mpf(10) ** (-(digits * 2 // 3))
        self.escalate_digits = None

    @contextmanager
    def context(self) -> Iterator[None]:
        mp = self._mpmath.mp
        with mp.workdps(self.digits):
            self.pi = +mp.pi
            self.two_pi = 2 * self.pi
            self.zero = mp.mpf(0)
            self.sin = mp.sin
            self.cos = mp.cos
            self.asin = mp.asin
            self.acos = mp.acos
            self.sqrt_half = mp.sqrt(mp.mpf(1) / 2)
            yield

    def num(self, v: Any):
        mp = self._mpmath.mp
        if isinstance(v, Fraction):
            return mp.mpf(v.numerator) / v.denominator
        return mp.mpf(v)

    def rad(self, q: Fraction):
        return self.num(q) * self.pi / 180

    def mod2pi(self, x):
        y = self._mpmath.mp.fmod(x, self.two_pi)
        if y < 0:
            y += self.two_pi
        if y >= self.two_pi:
            y = self.zero
        return y


def _ops_for(digits: int | None):
    if digits is None:
        return FloatOps()
    if not isinstance(digits, int) or isinstance(digits, bool) or digits < 10:
        raise InputError(f"digits must be an integer >= 10 (or None for float64), got {digits!r}")
    return MpOps(digits)


# ---------------------------------------------------------------------------
# headings: exact (Fraction degrees) or numeric (radians)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Heading:
    exact: Fraction | None  # degrees in [0, 360), when exactly known
    rad: Any  # numeric radians (always set)

    def key(self):
        return ("x", self.exact) if self.exact is not None else ("f", self.rad)


def exact_heading(ops, q: Fraction) -> Heading:
    q = q % 360
    return Heading(q, ops.rad(q))


def _sincos(ops, h: Heading):
    """(sin, cos) of a heading.

    Exact headings are reduced to the first octant by exact symmetries, so
    that the computed values obey the same symmetries as the true ones:
    exact at multiples of 90 degrees, and sin = cos at 45 degrees (so exact
    diagonal paths meet grid vertices exactly).
    """
    if h.exact is not None:
        return exact_sincos(ops, h.exact)
    return (ops.sin(h.rad), ops.cos(h.rad))


def exact_sincos(ops, q: Fraction):
    """(sin, cos) of ``q`` degrees, computed in the first octant and mapped by exact symmetries."""
    q = q % 360
    quadrant, a = divmod(q, 90)
    if a == 0:
        s0, c0 = ops.zero, ops.zero + 1
    elif a == 45:
        s0 = c0 = ops.sqrt_half
    elif a < 45:
        t = ops.rad(a)
        s0, c0 = ops.sin(t), ops.cos(t)
    else:
        t = ops.rad(90 - a)
        c0, s0 = ops.sin(t), ops.cos(t)
    # rotate by quadrant * 90 degrees: (s, c) -> (c, -s)
    for _ in range(int(quadrant)):
        s0, c0 = c0, -s0
    return (s0, c0)


# ---------------------------------------------------------------------------
# one cell
# ---------------------------------------------------------------------------

# local side lines: (side, axis 0=x 1=y, value is d (True) or 0 (False))
_LINES = ((Side.W, 0, False), (Side.E, 0, True), (Side.S, 1, False), (Side.N, 1, True))


@dataclass(frozen=True)
class _Step:
    """The closed-form path of one cell from a local entry configuration."""

    path_type: str  # S, L, R, LS, RS
    sigma: int  # +1 left, -1 right, 0 straight
    exit_x: Any
    exit_y: Any
    exit_heading: Heading
    exit_sides: tuple[Side, ...]  # 1 side, or 2 at a vertex
    exit_dir: tuple[Any, Any]  # unit velocity at exit
    exit_sigma: int  # curvature at exit (0 if the last part is straight)
    center: tuple[Any, Any] | None
    turn: Any  # turned angle (radians) on the arc, 0 for S
    switch: tuple[Any, Any] | None  # end of the arc for CS paths
    touches: tuple[Side, ...]  # sides touched before the exit (grazes, along-line)
    events: tuple[str, ...]


def _on_lines(ops, x, y, d) -> tuple[Side, ...]:
    out = []
    for side, axis, high in _LINES:
        v = x if axis == 0 else y
        if v == (d if high else ops.zero):
            out.append(side)
    return tuple(out)


def _straight(ops, d, x, y, h: Heading):
    """Exit of a straight segment from local (x, y): (t, ex, ey, sides, touches, events)."""
    s, c = _sincos(ops, h)
    zero = ops.zero
    best = None
    cands = []
    if c > 0:
        cands.append(((d - x) / c, Side.E))
    elif c < 0:
        cands.append(((zero - x) / c, Side.W))
    if s > 0:
        cands.append(((d - y) / s, Side.N))
    elif s < 0:
        cands.append(((zero - y) / s, Side.S))
    assert cands, "a heading has a nonzero component"
    best = min(t for t, _ in cands)
    if best < 0:
        best = zero
    sides = tuple(sd for t, sd in cands if t == best)
    ex, ey = _snap(ops, d, x + best * c, y + best * s, sides)
    all_sides = _on_lines(ops, ex, ey, d)
    touches = []
    events = []
    # flying along a grid line: the position stays on a side line
    if c == 0 and (x == zero or x == d):
        touches.append(Side.W if x == zero else Side.E)
    if s == 0 and (y == zero or y == d):
        touches.append(Side.S if y == zero else Side.N)
    if touches and best > 0:
        events.append("along_line")
    if len(all_sides) > 1:
        events.append("vertex")
    return best, ex, ey, all_sides, tuple(touches), tuple(events), (c, s)


def _arc_exit(ops, d, r, x, y, h: Heading, sigma: int):
    """First outward crossing of each side line by the turning circle.

    Returns ``(alpha, sides, grazes)``: the smallest turned angle in [0, 2π)
    at which the arc leaves the cell, the sides it leaves through (two at a
    vertex, ``()`` if it never leaves), and the (angle, side) of tangential
    touches.
    """
    sh, ch = _sincos(ops, h)
    cx = x - sigma * r * sh
    cy = y + sigma * r * ch
    zero = ops.zero
    pi = ops.pi
    sols: list[tuple[Any, Side]] = []
    grazes: list[tuple[Any, Side]] = []
    chord_exact = None
    on = _on_lines(ops, x, y, d)
    for side in (Side.W, Side.E, Side.S, Side.N):
        if side in on:
            # Start point on this line: use the tangent-chord angle, exact in form.
            # Velocity component along the outward normal.
            vout = {Side.W: -ch, Side.E: ch, Side.S: -sh, Side.N: sh}[side]
            # component along the direction the turn rotates the velocity
            # rotating velocity by +90deg*sigma gives the acceleration direction
            aout = {Side.W: sigma * sh, Side.E: -sigma * sh, Side.S: -sigma * ch, Side.N: sigma * ch}[side]
            if vout > 0 or (vout == 0 and aout > 0):
                sols.append((zero, side))
                continue
            if vout == 0:
                # tangent, curving inward: a full circle returns here tangentially
                grazes.append((ops.two_pi, side))
                continue
            # moving inward: the circle comes back to this line (tangent-chord angle)
            sols.append((_chord_angle(ops, side, sh, ch, sigma), side))
            if h.exact is not None:
                chord_exact = (side, _chord_angle_deg(side, h.exact, sigma))
            continue
        if side is Side.E:
            k = sigma * (d - cx) / r
        elif side is Side.W:
            k = sigma * (zero - cx) / r
        elif side is Side.N:
            k = sigma * (cy - d) / r
        else:
            k = sigma * cy / r
        if abs(abs(k) - 1) < ops.eps:
            # (nearly) tangent to the line: ill-conditioned in this precision.
            # float64 repeats the run in high precision; there, tangency within
            # eps is taken as exact: a touch, not a crossing.
            _escalate(ops)
            k = 1 if k > 0 else -1
            k = ops.zero + k
        if k > 1 or k < -1:
            continue
        if side is Side.E:
            phi = ops.asin(k)
        elif side is Side.W:
            phi = pi - ops.asin(k)
        elif side is Side.N:
            phi = ops.acos(k)
        else:
            phi = -ops.acos(k)
        alpha = ops.mod2pi(sigma * (phi - h.rad))
        if k == 1 or k == -1:
            grazes.append((alpha, side))
        else:
            sols.append((alpha, side))
    if not sols:
        return None, (), grazes, (cx, cy), None
    amin = min(a for a, _ in sols)
    sides = tuple(sd for a, sd in sols if a == amin)
    if chord_exact is not None and sides != (chord_exact[0],):
        chord_exact = None
    return amin, sides, grazes, (cx, cy), chord_exact


def _chord_angle_deg(side: Side, theta: Fraction, sigma: int) -> Fraction:
    """Exact turned angle (degrees) of the chord back to ``side`` from an exact heading on it.

    The exit heading is the entry heading reflected in the side line, so an
    exact heading stays exact (see :func:`_chord_angle`).
    """
    low, _ = HEADING_RANGE_DEG[side]
    u = (theta - low) % 360  # in (0, 180): the heading points into the cell
    return 2 * (180 - u) if sigma > 0 else 2 * u


def _chord_angle(ops, side: Side, sh, ch, sigma: int):
    """Turned angle at which the circle through a point on ``side`` returns to that line.

    The tangent-chord theorem: the arc from the point back to the line spans
    twice the angle between the velocity and the line, measured in the
    turning direction.  For side W (line direction north = +90°, inward
    headings in (-90°, 90°)): a left turn returns after 2(90° − θ), a right
    turn after 2(θ + 90°).  The other sides follow by a quarter turn.
    """
    # angle of the velocity relative to the side's "low" inward direction
    # W: low = -90, S: low = 0, E: low = 90, N: low = 180 (geometry.HEADING_RANGE_DEG)
    # u = angle of velocity measured from the low end, in (0, pi): computed from (sh, ch)
    # cu = cos(theta - low): W: cos(theta + 90) = -sin theta; S: cos theta;
    # E: cos(theta - 90) = sin theta; N: cos(theta - 180) = -cos theta
    cu = {Side.W: -sh, Side.S: ch, Side.E: sh, Side.N: -ch}[side]
    # u is in (0, pi) since the velocity points into the cell, so acos recovers it
    u = ops.acos(max(min(cu, ops.zero + 1), ops.zero - 1))
    return 2 * (ops.pi - u) if sigma > 0 else 2 * u


def _cell_step(ops, d, r, theta_c: Fraction, x, y, h: Heading, sigma: int, amount) -> _Step:
    """Path in one cell for a given turn direction (sigma) and turn amount (radians)."""
    if sigma == 0:
        t, ex, ey, sides, touches, events, vel = _straight(ops, d, x, y, h)
        return _Step("S", 0, ex, ey, h, sides, vel, 0, None, ops.zero, None, touches, events)
    alpha, sides, grazes, center, chord_exact = _arc_exit(ops, d, r, x, y, h, sigma)
    cx, cy = center
    events: list[str] = []
    touches: list[Side] = []
    c_path = alpha is not None and alpha < amount
    exact_exit = None
    if chord_exact is not None:
        # back through the entry line from an exact heading: decided exactly
        e = (theta_c - h.exact) % 360
        e_deg = 360 - e if sigma < 0 else e  # turn amount in degrees (180 for a tie)
        c_path = chord_exact[1] < e_deg
        if c_path:
            exact_exit = (h.exact + sigma * chord_exact[1]) % 360
    elif alpha is not None and abs(alpha - amount) <= ops.eps * (1 + amount):
        # The turn ends (nearly) exactly on the border.  float64 cannot tell:
        # repeat the run in high precision.  There, equality within eps is
        # taken as exact: the turn completes on the border and the heading is
        # exactly the command.
        _escalate(ops)
        c_path = False
        events.append("turn_ends_on_border")
    if c_path:
        # C path: leaves before completing the turn
        phi = h.rad + sigma * alpha
        ex = cx + sigma * r * ops.sin(phi)
        ey = cy - sigma * r * ops.cos(phi)
        ex, ey = _snap(ops, d, ex, ey, sides)
        for a, sd in grazes:
            if a < alpha:
                touches.append(sd)
                events.append("graze")
        all_sides = _on_lines(ops, ex, ey, d)
        if len(all_sides) > 1:
            events.append("vertex")
        # an immediate exit (no turn at all) keeps an exact heading exact, and so
        # does a chord back through the entry line (the heading is reflected)
        if alpha == 0 and h.exact is not None:
            eh = h
        elif exact_exit is not None:
            eh = exact_heading(ops, exact_exit)
        else:
            eh = Heading(None, ops.mod2pi(phi))
        vel = _sincos(ops, eh)[::-1] if eh.exact is not None else (ops.cos(phi), ops.sin(phi))
        return _Step(
            "L" if sigma > 0 else "R", sigma, ex, ey, eh, all_sides, vel, sigma,
            (cx, cy), alpha, None, tuple(touches), tuple(events),
        )
    # the turn completes inside the cell (or exactly on its border)
    for a, sd in grazes:
        if a < amount:
            touches.append(sd)
            events.append("graze")
    hc = exact_heading(ops, theta_c)
    sc, cc = _sincos(ops, hc)
    wx = cx + sigma * r * sc
    wy = cy - sigma * r * cc
    wx = _to_line(ops, wx, d)
    wy = _to_line(ops, wy, d)
    t, ex, ey, sides2, touches2, events2, vel = _straight(ops, d, wx, wy, hc)
    return _Step(
        "LS" if sigma > 0 else "RS", sigma, ex, ey, hc, sides2, vel, 0,
        (cx, cy), amount, (wx, wy), tuple(touches) + touches2, tuple(events) + events2,
    )


def _to_line(ops, v, d):
    """A coordinate in [0, d], put exactly on the side line 0 or d when it is within eps of it.

    Exactly on the line or clearly off it: unchanged (clamped).  Within
    ``eps * d`` of a line but not on it: float64 repeats the run in high
    precision; high precision takes it as on the line (the position is the
    exact geometric coincidence, up to rounding far below eps).
    """
    zero = ops.zero
    v = min(max(v, zero), d)
    for line in (zero, d):
        gap = abs(v - line)
        if gap != 0 and gap < ops.eps * d:
            _escalate(ops)
            return line
    return v


def _snap(ops, d, ex, ey, sides):
    """An exit point: exactly on the exit side(s); the other coordinate via :func:`_to_line`."""
    zero = ops.zero
    on_x = [sd for sd in sides if sd in (Side.W, Side.E)]
    on_y = [sd for sd in sides if sd in (Side.S, Side.N)]
    ex = (d if on_x[0] is Side.E else zero) if on_x else _to_line(ops, ex, d)
    ey = (d if on_y[0] is Side.N else zero) if on_y else _to_line(ops, ey, d)
    return ex, ey


def _choices(ops, theta_c: Fraction, tie: Tie, h: Heading) -> list[tuple[int, Any, bool]]:
    """The (sigma, turn amount, is_tie) continuations of heading ``h`` under command ``theta_c``."""
    if h.exact is not None:
        e = heading_error_deg(theta_c, h.exact)
        if e == 0:
            return [(0, ops.zero, False)]
        if e == 180:
            amount = ops.pi
            return [(s, amount, True) for s in tie_sigmas(tie)]
        return [(1 if e > 0 else -1, ops.rad(abs(e)), False)]
    e = ops.mod2pi(ops.rad(theta_c) - h.rad)
    if e > ops.pi:
        e -= ops.two_pi
    # snap_heading has turned headings at (nearly) 0 or 180 degrees of error into exact ones
    return [(1 if e > 0 else -1, abs(e), False)]


class Escalate(Exception):
    """float64 met a decision it cannot make; the run is repeated in high precision."""


ESCALATE_DIGITS = 60


def _escalate(ops) -> None:
    if ops.escalate_digits is not None:
        raise Escalate()


def snap_heading(ops, theta_c: Fraction, h: Heading) -> Heading:
    """Recognise a numeric heading that is exactly at error 0 or 180 degrees.

    A heading known only as a number (after a partial turn) can still be
    exactly the command, or exactly opposite: symmetric arcs over equal
    heights bring it back to an exact value.  Such coincidences are decided
    here: in float64 any error within ``eps`` of 0 or 180 degrees repeats the
    run in high precision; in high precision an error within ``eps`` of 0 or
    180 degrees is taken as exact, and the heading becomes the exact value.
    """
    if h.exact is not None:
        return h
    e = ops.mod2pi(ops.rad(theta_c) - h.rad)
    if e > ops.pi:
        e -= ops.two_pi
    if abs(e) < ops.eps:
        _escalate(ops)
        return exact_heading(ops, theta_c)
    if abs(ops.pi - abs(e)) < ops.eps:
        _escalate(ops)
        return exact_heading(ops, theta_c + 180)
    return h


# ---------------------------------------------------------------------------
# public single-cell function
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CellPassage:
    """The path through one cell from a cell-local configuration.

    ``x``, ``y`` are the exit point in cell-local coordinates (the cell is
    ``[0, d]²``); ``heading`` is the exit heading: a :class:`Fraction` in
    degrees when the turn completed (exactly ``θc``), else radians in
    ``[0, 2π)``.  ``exit_side`` is the side left through, or ``None`` at a
    vertex, where ``exit_sides`` names both sides.
    """

    path_type: str
    exit_side: Side | None
    exit_sides: tuple[Side, ...]
    x: Any
    y: Any
    heading: Any
    tie: bool
    events: tuple[str, ...]


def cell_exit(
    d,
    r,
    theta_c: Fraction,
    tie: Tie | str,
    x,
    y,
    heading,
    *,
    digits: int | None = None,
) -> list[CellPassage]:
    """Follow one cell's path from local ``(x, y)`` with ``heading`` to its exit.

    ``heading`` is a float (radians) or a ``Fraction`` (degrees, an exact
    heading).  Returns one :class:`CellPassage`, or two at a tie under
    ``tie="both"`` (left first).
    """
    ops = _ops_for(digits)
    tie = Tie(tie)
    try:
        return _cell_exit(ops, d, r, Fraction(theta_c), tie, x, y, heading)
    except Escalate:
        hi = MpOps(ops.escalate_digits)
        out = _cell_exit(hi, d, r, Fraction(theta_c), tie, x, y, heading)
        return [
            CellPassage(
                c.path_type, c.exit_side, c.exit_sides, float(c.x), float(c.y),
                c.heading if isinstance(c.heading, Fraction) else float(c.heading), c.tie,
                c.events + ("escalated",),
            )
            for c in out
        ]


def _cell_exit(ops, d, r, theta_c: Fraction, tie: Tie, x, y, heading) -> list[CellPassage]:
    with ops.context():
        dn = ops.num(d if isinstance(d, float) else Fraction(d))
        rn = ops.num(r if isinstance(r, float) else Fraction(r))
        xn, yn = ops.num(x), ops.num(y)
        if isinstance(heading, Fraction):
            h = exact_heading(ops, heading)
        else:
            h = snap_heading(ops, theta_c, Heading(None, ops.mod2pi(ops.num(heading))))
        out = []
        for sigma, amount, is_tie in _choices(ops, theta_c, tie, h):
            st = _cell_step(ops, dn, rn, theta_c, xn, yn, h, sigma, amount)
            eh = st.exit_heading
            out.append(
                CellPassage(
                    st.path_type,
                    st.exit_sides[0] if len(st.exit_sides) == 1 else None,
                    st.exit_sides,
                    st.exit_x,
                    st.exit_y,
                    eh.exact if eh.exact is not None else eh.rad,
                    is_tie,
                    st.events,
                )
            )
        return out


# ---------------------------------------------------------------------------
# whole trajectories
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Piece:
    """One cell's part of a trajectory, in global coordinates.

    ``kind`` is the path type S, L, R, LS or RS; ``cell`` the cell ``(i, j)``;
    ``start`` and ``end`` are ``(x, y, θ)`` with θ in radians (numbers of the
    run's precision); ``start_exact`` / ``end_exact`` the exact heading in
    degrees where it is known exactly (else ``None``).  For turning pieces
    ``center`` is the turn circle's centre, ``sigma`` +1 (left) or −1 (right),
    ``turn`` the turned angle in radians; ``switch`` is where a CS path stops
    turning.
    """

    kind: str
    cell: tuple[int, int]
    start: tuple[Any, Any, Any]
    end: tuple[Any, Any, Any]
    start_exact: Fraction | None
    end_exact: Fraction | None
    sigma: int
    center: tuple[Any, Any] | None
    turn: Any
    switch: tuple[Any, Any] | None
    radius: Any
    events: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: floats, headings in degrees (exact ones also as decimal text)."""

        def point(p, exact):
            return {
                "x": float(p[0]),
                "y": float(p[1]),
                "theta_deg": float(exact) if exact is not None else (float(p[2]) * 180.0 / math.pi) % 360.0,
                "theta_deg_exact": exact_text(exact),
            }

        return {
            "type": self.kind,
            "cell": list(self.cell),
            "start": point(self.start, self.start_exact),
            "end": point(self.end, self.end_exact),
            "turn_deg": float(self.turn) * 180.0 / math.pi if self.sigma else 0.0,
            "center": None if self.center is None else [float(self.center[0]), float(self.center[1])],
            "switch": None if self.switch is None else [float(self.switch[0]), float(self.switch[1])],
            "events": list(self.events),
        }

    def sample(self, n: int = 16) -> list[tuple[float, float]]:
        """Points along the piece as floats (for plots): the arc, then the segment."""
        pts: list[tuple[float, float]] = []
        if self.center is not None and self.sigma != 0:
            cx, cy = float(self.center[0]), float(self.center[1])
            th0 = float(self.start[2])
            r = float(self.radius)
            turn = float(self.turn)
            for k in range(n + 1):
                phi = th0 + self.sigma * turn * k / n
                pts.append((cx + self.sigma * r * math.sin(phi), cy - self.sigma * r * math.cos(phi)))
        else:
            pts.append((float(self.start[0]), float(self.start[1])))
        pts.append((float(self.end[0]), float(self.end[1])))
        return pts


@dataclass(frozen=True)
class SimResult:
    """Outcome of :func:`simulate`.

    ``outcome`` is the worst outcome over all continuations that the tie rule
    allows (obstacle, then budget, then loop, exit, goal).  ``pieces`` is the
    trajectory that shows it: the path to the obstacle when one is reached,
    else the first continuation explored.  ``outcomes`` lists every outcome
    seen over the continuations; ``steps`` counts cell passages;
    ``events`` the measure-zero events met (see the module docstring) and
    ``"tie"`` for each tie; ``reason`` says in words how it ended.
    """

    outcome: Outcome
    pieces: tuple[Piece, ...]
    outcomes: frozenset[Outcome]
    reason: str
    steps: int
    events: tuple[str, ...]
    precision: str

    @property
    def unsafe(self) -> bool:
        return self.outcome is Outcome.OBSTACLE

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form of the result (the ``vfexact.simulate/1`` report without its inputs)."""
        return {
            "outcome": self.outcome.value,
            "unsafe": bool(self.unsafe),
            "reason": self.reason,
            "outcomes": sorted(o.value for o in self.outcomes),
            "steps": self.steps,
            "events": list(self.events),
            "precision": self.precision,
            "pieces": [p.to_dict() for p in self.pieces],
        }


def _worse(a: Outcome | None, b: Outcome) -> Outcome:
    if a is None or _PRECEDENCE[b] < _PRECEDENCE[a]:
        return b
    return a


class _Frame:
    __slots__ = ("key", "succs", "idx", "result")

    def __init__(self, key, succs):
        self.key = key
        self.succs = succs
        self.idx = 0
        self.result: Outcome | None = None


class Runner:
    def __init__(self, scenario: Scenario, ops, max_steps: int):
        self.sc = scenario
        self.ops = ops
        self.d = ops.num(scenario.d)
        self.r = ops.num(scenario.r)
        self.max_steps = max_steps
        self.events: list[str] = []

    # -- cells ------------------------------------------------------------
    def bad(self, i: int, j: int) -> str | None:
        """Why touching cell (i, j) reaches the obstacle, or None."""
        if not self.sc.in_map(i, j):
            return "map edge" if self.sc.outside is Outside.OBSTACLE else None
        if self.sc.kind(i, j) is CellKind.OBSTACLE:
            return f"obstacle cell ({i}, {j})"
        return None

    def enter(self, i, j, lx, ly, h, how: str):
        """Successor for moving into cell (i, j) at local (lx, ly)."""
        if not self.sc.in_map(i, j):
            if self.sc.outside is Outside.OBSTACLE:
                return ("end", Outcome.OBSTACLE, f"reached the map edge {how}")
            return ("end", Outcome.EXIT, f"left the map {how}")
        kind = self.sc.kind(i, j)
        if kind is CellKind.OBSTACLE:
            return ("end", Outcome.OBSTACLE, f"entered obstacle cell ({i}, {j}) {how}")
        if kind is CellKind.GOAL:
            return ("end", Outcome.GOAL, f"entered goal cell ({i}, {j}) {how}")
        return ("state", (i, j, lx, ly, snap_heading(self.ops, self.sc.heading(i, j), h)))

    def global_xy(self, i, j, lx, ly):
        return (i * self.d + lx, j * self.d + ly)

    # -- expansion --------------------------------------------------------
    def expand(self, state):
        ops, d = self.ops, self.d
        i, j, lx, ly, h = state
        theta_c = self.sc.heading(i, j)
        succs = []
        choices = _choices(ops, theta_c, self.sc.tie, h)
        if len(choices) > 1 or (choices and choices[0][2]):
            self.events.append("tie")
        for sigma, amount, _is_tie in choices:
            st = _cell_step(ops, d, self.r, theta_c, lx, ly, h, sigma, amount)
            self.events.extend(st.events)
            piece = self.piece(i, j, lx, ly, h, st)
            succs.extend((piece, nxt) for nxt in self.exits(i, j, st))
        return succs

    def piece(self, i, j, lx, ly, h, st: _Step) -> Piece:
        x0, y0 = self.global_xy(i, j, lx, ly)
        x1, y1 = self.global_xy(i, j, st.exit_x, st.exit_y)
        center = None if st.center is None else self.global_xy(i, j, *st.center)
        switch = None if st.switch is None else self.global_xy(i, j, *st.switch)
        eh = st.exit_heading
        events = st.events
        if abs(st.exit_x - lx) + abs(st.exit_y - ly) <= self.ops.eps * self.d:
            events = events + ("zero_length",)
        return Piece(
            st.path_type, (i, j), (x0, y0, h.rad), (x1, y1, eh.rad), h.exact, eh.exact,
            st.sigma, center, st.turn, switch, self.r, events,
        )

    def exits(self, i, j, st: _Step):
        d = self.d
        for side in st.touches:
            ni, nj = i + side.outward[0], j + side.outward[1]
            why = self.bad(ni, nj)
            if why:
                return [("end", Outcome.OBSTACLE, f"touched the {why} along side {side.value} of cell ({i}, {j})")]
        ex, ey, h = st.exit_x, st.exit_y, st.exit_heading
        if len(st.exit_sides) == 1:
            side = st.exit_sides[0]
            di, dj = side.outward
            return [self.enter(i + di, j + dj, ex - di * d, ey - dj * d, h, f"across side {side.value} of cell ({i}, {j})")]
        # a vertex: every cell around it is touched
        gx = i + (1 if ex == d else 0)
        gy = j + (1 if ey == d else 0)
        around = [(gx - 1, gy - 1), (gx, gy - 1), (gx - 1, gy), (gx, gy)]
        for (ci, cj) in around:
            why = self.bad(ci, cj)
            if why:
                return [("end", Outcome.OBSTACLE, f"touched the {why} at vertex {gx, gy}")]
        vx, vy = st.exit_dir
        sg = st.exit_sigma
        cols = _axis_options(vx, -sg * vy, gx)
        rows = _axis_options(vy, sg * vx, gy)
        if len(cols) * len(rows) > 1:
            self.events.append("along_line")
        out = []
        for ci in cols:
            for cj in rows:
                if (ci, cj) == (i, j):
                    continue
                out.append(self.enter(ci, cj, gx * d - ci * d, gy * d - cj * d, h, f"through vertex {gx, gy}"))
        return out

    # -- start --------------------------------------------------------------
    def start(self, x, y, h: Heading):
        ops, d, sc = self.ops, self.d, self.sc
        W, H = sc.nx * d, sc.ny * d
        # float64 rounds d (and the map's width) when the cell size is not a binary fraction: a start
        # on (or just across) a grid line there is decided in high precision
        inexact_d = ops.escalate_digits is not None and Fraction(float(d)) != Fraction(sc.d)
        if not (ops.zero <= x <= W and ops.zero <= y <= H):
            if inexact_d:
                _escalate(ops)
            raise InputError(f"start position ({float(x)}, {float(y)}) is outside the map "
                             f"[0, {float(W)}] x [0, {float(H)}]")
        s, c = _sincos(ops, h)
        cols, col_line = _start_axis(ops, x, d, c, sc.nx)
        rows, row_line = _start_axis(ops, y, d, s, sc.ny)
        if inexact_d and (col_line is not None or row_line is not None):
            _escalate(ops)
        # the closed cells that contain the start point are all touched
        touch_cols = [col_line - 1, col_line] if col_line is not None else cols
        touch_rows = [row_line - 1, row_line] if row_line is not None else rows
        for ci in touch_cols:
            for cj in touch_rows:
                why = self.bad(ci, cj)
                if why:
                    return [(None, ("end", Outcome.OBSTACLE, f"the start point touches the {why}"))]
        out = []
        for ci in cols:
            for cj in rows:
                lx = x - ci * d if col_line is None else (col_line - ci) * d
                ly = y - cj * d if row_line is None else (row_line - cj) * d
                out.append((None, self.enter(ci, cj, lx, ly, h, "at the start")))
        return out

    # -- search -------------------------------------------------------------
    def run(self, x, y, h: Heading) -> SimResult:
        root = _Frame(("root",), self.start(x, y, h))
        stack = [root]
        on_stack = {root.key}
        memo: dict = {}
        path: list[Piece] = []
        steps = 0
        leaves: dict[Outcome, tuple[tuple[Piece, ...], str]] = {}  # first leaf of each outcome
        seen: set[Outcome] = set()

        def finish(outcome: Outcome, pieces, reason) -> SimResult:
            seen.add(outcome)
            pieces = tuple(p for p in pieces if p is not None)
            return SimResult(outcome, pieces, frozenset(seen), reason, steps, tuple(self.events), self.ops.name)

        while stack:
            f = stack[-1]
            if f.idx == len(f.succs):
                stack.pop()
                on_stack.discard(f.key)
                res = f.result if f.result is not None else Outcome.LOOP
                memo[f.key] = res
                if stack:
                    path.pop()
                    stack[-1].result = _worse(stack[-1].result, res)
                continue
            piece, nxt = f.succs[f.idx]
            f.idx += 1
            here = path + [piece] if piece is not None else list(path)
            if (
                piece is not None and path and path[-1] is not None
                and "zero_length" in piece.events and "zero_length" in path[-1].events
            ):
                # Two cells in a row hand the vehicle back and forth without it
                # moving: a sliding motion along their shared border, which the
                # model's rules do not resolve (a measure-zero case).  Undecided,
                # never safe.
                seen.add(Outcome.BUDGET)
                self.events.append("chattering")
                leaves.setdefault(Outcome.BUDGET, (tuple(here), f"undecided: chattering along the border of cell {piece.cell}"))
                f.result = _worse(f.result, Outcome.BUDGET)
                continue
            if nxt[0] == "end":
                _, outcome, reason = nxt
                seen.add(outcome)
                if outcome is Outcome.OBSTACLE:
                    return finish(outcome, here, reason)
                leaves.setdefault(outcome, (tuple(here), reason))
                f.result = _worse(f.result, outcome)
                continue
            state = nxt[1]
            i, j, lx, ly, hh = state
            key = (i, j, lx, ly, hh.key())
            if key in on_stack:
                seen.add(Outcome.LOOP)
                leaves.setdefault(Outcome.LOOP, (tuple(here), f"revisited cell ({i}, {j}) in the same state: a loop"))
                f.result = _worse(f.result, Outcome.LOOP)
                continue
            if key in memo:
                f.result = _worse(f.result, memo[key])
                continue
            steps += 1
            if steps > self.max_steps:
                return finish(Outcome.BUDGET, here, f"step budget of {self.max_steps} cell passages exhausted")
            child = _Frame(key, self.expand(state))
            stack.append(child)
            on_stack.add(key)
            path.append(piece)  # None for the root's start choices
        outcome = root.result if root.result is not None else Outcome.LOOP
        pieces, reason = leaves.get(outcome, ((), ""))
        pieces = tuple(p for p in pieces if p is not None)
        if outcome is not Outcome.OBSTACLE and outcome is not Outcome.BUDGET and len(seen) > 1:
            reason = f"{reason} (continuations ended: {', '.join(sorted(o.value for o in seen))})"
        return SimResult(outcome, pieces, frozenset(seen), reason, steps, tuple(self.events), self.ops.name)


def _axis_options(v, a, g: int) -> list[int]:
    """Which side of grid line ``g`` the motion goes to: by velocity, then acceleration."""
    if v > 0:
        return [g]
    if v < 0:
        return [g - 1]
    if a > 0:
        return [g]
    if a < 0:
        return [g - 1]
    return [g - 1, g]


def _start_axis(ops, x, d, v, n: int):
    """Candidate columns (or rows) for a start coordinate, and the grid line it lies on."""
    k = int(math.floor(float(x / d)))
    # float(x / d) can round up to an integer from just below it (x a hair below a grid line in high
    # precision): settle k by comparisons in the run's own arithmetic, k d <= x < (k + 1) d
    while k * d > x:
        k -= 1
    while (k + 1) * d <= x:
        k += 1
    line = k if 0 <= k <= n and k * d == x else None
    if line is None:
        return [min(max(k, 0), n - 1)], None
    if v > 0:
        return [line], line
    if v < 0:
        return [line - 1], line
    return [line - 1, line], line


def simulate(
    scenario: Scenario,
    x,
    y,
    theta=None,
    *,
    theta_deg=None,
    digits: int | None = None,
    max_steps: int = 100_000,
) -> SimResult:
    """Follow the trajectory from ``(x, y, θ)`` through the grid to its end.

    Parameters
    ----------
    scenario:
        The map, policy and model rules.
    x, y:
        Start position in metres (anywhere in the map; on a border the
        vehicle is in the cell it moves into).
    theta:
        Start heading in radians (a float, or an mpmath number).
    theta_deg:
        Alternatively the start heading in degrees as an exact value
        (``int``, ``Fraction``, ``Decimal`` or decimal string); exact
        headings decide errors of 0 and 180 degrees exactly.
    digits:
        ``None`` for float64 arithmetic, else the number of significant
        decimal digits for mpmath (>= 10).
    max_steps:
        Budget of cell passages over all continuations; when exhausted the
        outcome is :attr:`Outcome.BUDGET` (undecided).

    Returns
    -------
    SimResult
        The outcome, the trajectory pieces that show it, and bookkeeping.
    """
    if (theta is None) == (theta_deg is None):
        raise InputError("give exactly one of theta (radians) and theta_deg (degrees)")
    if not isinstance(max_steps, int) or max_steps < 1:
        raise InputError(f"max_steps must be a positive integer, got {max_steps!r}")
    ops = _ops_for(digits)
    with ops.context():
        xn, yn = ops.num(x), ops.num(y)
        if theta_deg is not None:
            try:
                q = heading_degrees(theta_deg)
            except ValueError as exc:
                raise InputError(f"theta_deg must be an exact finite decimal number: {exc}") from None
            h = exact_heading(ops, q)
        else:
            tn = ops.num(theta)
            if not _finite(tn):
                raise InputError(f"theta must be finite, got {theta!r}")
            h = Heading(None, ops.mod2pi(tn))
        if not (_finite(xn) and _finite(yn)):
            raise InputError(f"start position must be finite, got ({x!r}, {y!r})")
        try:
            return Runner(scenario, ops, max_steps).run(xn, yn, h)
        except Escalate:
            pass
    # float64 met a decision it cannot make (an error of nearly 0 or 180 degrees,
    # a turn ending nearly on a border): the whole run is repeated in high precision
    res = simulate(scenario, x, y, theta, theta_deg=theta_deg, digits=ops.escalate_digits, max_steps=max_steps)
    return _as_float(res, f"{ops.name} (decided in mpmath-{ops.escalate_digits})")


def _as_float(res: SimResult, precision: str) -> SimResult:
    def f(t):
        return None if t is None else tuple(float(v) for v in t)

    pieces = tuple(
        Piece(p.kind, p.cell, f(p.start), f(p.end), p.start_exact, p.end_exact, p.sigma, f(p.center),
              float(p.turn), f(p.switch), float(p.radius), p.events)
        for p in res.pieces
    )
    return SimResult(res.outcome, pieces, res.outcomes, res.reason, res.steps, res.events + ("escalated",), precision)


def _finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (OverflowError, ValueError):
        return False
