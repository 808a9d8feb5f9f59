"""Closed-form forward maps of one free cell, their pieces, and preimage primitives.

Within a free cell the command ``theta_c`` is constant, so the path from an
entry configuration ``(side, s, theta)`` is one of S, L, R, LS, RS
(``docs/model.md``) and its exit is given in closed form by the
generated kernels (``vfexact/_generated/kernels.py``, derived in
``derivations/``).

Conventions
-----------
* The cell is ``[0, d] x [0, d]`` in cell-local coordinates.  Entry
  configurations use :mod:`vfexact.geometry`: ``s`` in ``[0, d]`` from the
  west/south end, heading in ``HEADING_RANGE_DEG[side]`` (radians when given
  as a backend value, degrees when given exactly as a ``Fraction``).
* An exit is reported as ``exit_side`` -- the side of *this* cell that the
  path leaves through -- and ``(s, heading)`` in the conventions of the
  **directed border into the next cell**, i.e. of side
  ``exit_side.opposite`` of the neighbour: ``s`` is the same border
  coordinate (measured from the same west/south end), the heading lies in
  ``HEADING_RANGE_DEG[exit_side.opposite]``.  A path may leave through its
  entry side.
* Headings of exits after a completed turn (LS, RS, and S paths) are exactly
  ``theta_c``; they are returned as exact ``Fraction`` degrees (normalised to
  the next cell's range) so that the next cell can decide errors of 0 and
  180 degrees exactly.  Headings of turn-only exits (L, R) are backend values
  in radians.

Pieces, Theta and Phi curves
----------------------------
:meth:`CellMap.pieces` lists the pieces of an entry side: one per path type
and exit side.  Each :class:`Piece` carries the curves its domain can end on
(``boundary``, the Theta curves: entry-side ends, heading limits, the tie
line, tangencies, corner passages, the turn completing on a border) and,
pairwise, their images under the piece's map (``image_boundary``, the Phi
curves), each as an implicit equation, explicit branches where they exist,
and a closed-form parametrisation (:class:`Curve`).  :meth:`Piece.exit`
evaluates the piece's own formula (its continuous extension to the closure),
:meth:`Piece.inverse` inverts C pieces, and the level functions describe the
preimages of CS exits.

Decisions
---------
Every comparison that selects a piece goes through the backend: on rigorous
backends (:class:`~vfexact.arith.IntervalOps`, ``BallOps``) it is
three-valued, and a configuration whose piece is not decided by the
enclosures is returned as :class:`Undecided` (this only happens within a
band around a piece boundary -- tangency, passage through a vertex, a turn
completing exactly on a border -- whose width shrinks with precision).
Equalities of exact headings (``theta = theta_c``: straight flight; error of
exactly 180 degrees: a tie) are decided exactly when ``theta`` is a
``Fraction``; a tie follows the cell's :class:`~vfexact.scenario.Tie`
policy, and with ``Tie.BOTH`` both continuations are returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Callable

import numpy as np

from ._generated import kernels as _k
from .arith import FLOAT, INTERVAL, Tri
from .arith._base import Ops
from .errors import InputError
from .geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from .scenario import Tie
from .turnrule import LEFT, RIGHT, turn_sigmas

__all__ = ["CellMap", "Branch", "Undecided", "PieceKey", "Piece", "Curve", "ROTATION", "to_canonical_deg", "from_canonical_deg"]

#: quarter turns k of the symmetry taking the canonical entry side S to each side
ROTATION = {Side.S: 0, Side.E: 1, Side.N: 2, Side.W: -1}
_SIDE = {"W": Side.W, "S": Side.S, "E": Side.E, "N": Side.N}
_CANONICAL_EVENTS = ("E", "N", "S", "W")


def _case(side: Side, turn: str) -> str:
    return f"{side.value}{turn}"


def to_canonical_deg(side: Side, turn: str, theta: Fraction) -> Fraction:
    k = ROTATION[side]
    return theta - 90 * k if turn == "L" else 180 + 90 * k - theta


def from_canonical_deg(side: Side, turn: str, psi: Fraction) -> Fraction:
    k = ROTATION[side]
    return psi + 90 * k if turn == "L" else 180 - psi + 90 * k


@dataclass(frozen=True)
class PieceKey:
    """Identity of a piece: entry side, turn (``'L'``, ``'R'``, ``'S'``), kind (``'C'``, ``'CS'``, ``'S'``), exit side."""

    entry: Side
    turn: str
    kind: str
    exit: Side

    @property
    def path_type(self) -> str:
        """The docs/model.md path type: ``'S'``, ``'L'``, ``'R'``, ``'LS'`` or ``'RS'``."""
        if self.kind == "S":
            return "S"
        return self.turn + ("S" if self.kind == "CS" else "")

    def __str__(self) -> str:
        return f"{self.entry.value}:{self.path_type}->{self.exit.value}"


@dataclass(frozen=True)
class Branch:
    """One continuation of an entry configuration through the cell.

    ``s`` is a backend value (metres) on the directed border into the next
    cell; ``heading`` is a backend value in radians for turn-only exits and an
    exact ``Fraction`` in degrees otherwise (see the module docstring).
    """

    piece: PieceKey
    s: Any
    heading: Any

    @property
    def exit_side(self) -> Side:
        return self.piece.exit

    @property
    def path_type(self) -> str:
        return self.piece.path_type


@dataclass(frozen=True)
class Undecided:
    """The backend's enclosures did not decide which piece a configuration is in."""

    turn: str | None
    reason: str
    candidates: tuple[PieceKey, ...] = ()


@dataclass(frozen=True)
class Curve:
    """A boundary curve in the ``(s, theta)`` plane of a directed border (metres, radians).

    Fields (all evaluators take the backend ``ops`` first and return backend values):

    ``name``
        What happens on the curve, in the entry side's own frame (e.g.
        ``"tangent_N"``: the turn circle touches the north side;
        ``"image of tangent_N"`` for its Phi curve).
    ``implicit(ops, s, theta)``
        Zero on the curve.  For a Phi curve it may also vanish on companion
        curves (it is the condition on the turn circle; see
        ``derivations/FORMULAS.md``), so it describes a superset.
    ``branches(ops, s)``
        Optional explicit form: the tuple of headings ``theta = Theta(s)``
        (or ``theta' = Phi(s')``) on the curve, up to multiples of 2 pi and
        possibly outside the side's heading range (only the part inside is
        relevant).  Where a branch does not exist the float backend returns
        a clipped value that is not on the curve (test it with ``implicit``)
        and the rigorous backends an unbounded enclosure.
    ``parametric(ops, t)``
        Optional closed-form parametrisation: a tuple of ``(s, theta)``
        points, one per branch.  For a Theta (domain) curve they are its
        points; for a Phi (image) curve they are the forward images of the
        points of the source Theta curve at the same parameter ``t``, so
        ``image.parametric(ops, t)[i]`` is the image of
        ``source.parametric(ops, t)[i]`` (same caveat where a branch does
        not exist).
    ``parameter``
        What ``t`` is: ``"s"`` (entry position, metres) or ``"theta"``
        (entry heading, radians; on an end ``s = 0`` or ``s = d`` of the
        entry side).
    ``position(ops)``
        Optional: the position ``s`` of a vertical component ``s = const``
        (a Phi curve whose circles pass through a point of the exit side).
    ``family``
        The canonical Theta family (``derivations.model.THETA_FAMILIES``) the
        curve is, or is the image of; ``None`` for curves outside that list.
    """

    name: str
    implicit: Callable[..., Any]
    branches: Callable[..., Any] | None = None
    parametric: Callable[..., Any] | None = None
    parameter: str = "s"
    position: Callable[..., Any] | None = None
    family: str | None = None


@dataclass(frozen=True)
class Piece:
    """A piece of an entry side's forward map (see :meth:`CellMap.pieces`).

    ``boundary`` lists every curve on which the piece's domain can end (its
    Theta curves: the entry side's ends ``s = 0``, ``s = d``, the heading
    range limits, the tie line, tangencies, corner passages, the turn
    completing on a border; for CS pieces also the no-turn line and the
    straight part through a corner of the exit side), each a superset of
    the part that actually bounds the domain.  ``image_boundary[i]`` is the
    image of ``boundary[i]`` under the piece's forward map (its Phi curve):
    the boundary of the piece's image lies in their union.  For a C piece
    these are curves in the exit plane ``(s', theta')`` in the next cell's
    conventions (vertical components ``s' = const`` through ``position``);
    for a CS piece the image is a set of positions on the line
    ``theta' = theta_c`` and each image curve is a segment of that line.
    A piece may be empty for a particular cell: the list is of every piece
    the command allows, not only non-empty ones.
    """

    key: PieceKey
    cell: "CellMap" = field(repr=False)
    boundary: tuple[Curve, ...] = ()
    image_boundary: tuple[Curve, ...] = ()

    def contains(self, s, theta, ops: Ops = INTERVAL) -> Tri:
        """Whether the entry configuration ``(s, theta)`` (metres, radians) lies in this piece.

        Three-valued on rigorous backends; a numpy boolean array on the float backend.
        """
        with ops.scope():
            return self.cell._piece_condition(self.key, ops, ops.value(s), ops.value(theta))

    def exit(self, s, theta, ops: Ops = INTERVAL):
        """This piece's closed-form exit ``(s', theta')`` of the entry ``(s, theta)`` (metres, radians).

        The piece's own formula, evaluated whether or not ``(s, theta)`` lies
        in the piece: on the closure of the domain it is the continuous
        extension of :meth:`CellMap.forward`, which is what maps
        :attr:`boundary` onto :attr:`image_boundary`.  ``theta'`` is radians
        for C pieces and the exact command (``Fraction`` degrees, next cell's
        range) for CS pieces.  Vectorised on the float backend.
        """
        c, key = self.cell, self.key
        if key.kind == "S":
            raise InputError(f"{key} is a straight piece: use CellMap.forward")
        case = _case(key.entry, key.turn)
        with ops.scope():
            sv, thv = ops.value(s), ops.value(theta)
            if key.kind == "C":
                return _k.KERNELS[case]["exit"][key.exit.value](ops, *c._params(ops, key.entry, key.turn), sv, thv)
            x, y = _k.KERNELS[case]["turn_end"](ops, *c._params(ops, key.entry, key.turn), sv, thv)
            return c._ray_exit(ops, key.exit, x, y), c.exit_heading_exact(key.exit)

    # -- preimage primitives ------------------------------------------------
    def inverse(self, s1, theta1, ops: Ops = INTERVAL):
        """C pieces: the entry ``(s, theta)`` (metres, radians) of the exit ``(s1, theta1)``.

        ``(s1, theta1)`` are in the next cell's conventions (as returned by
        :meth:`CellMap.forward`).  Valid for exits in the piece's image; the
        result lies in the piece exactly when ``(s1, theta1)`` is in its image.
        """
        if self.key.kind != "C":
            raise InputError(f"{self.key} is not a turn-only (C) piece; it has no inverse")
        c = self.cell
        fn = _k.KERNELS[_case(self.key.entry, self.key.turn)]["inverse"][self.key.exit.value]
        with ops.scope():
            return fn(ops, *c._params(ops, self.key.entry, self.key.turn), ops.value(s1), ops.value(theta1))

    def level(self, s, theta, ops: Ops = INTERVAL):
        """CS pieces: the offset ``x_T sin(theta_c) - y_T cos(theta_c)`` (metres) of the straight line.

        Constant on the preimage of one exit position; the exit position is an
        affine function of it (:meth:`exit_of_level`, :meth:`level_of_exit`).
        """
        self._need_cs()
        fn = _k.KERNELS[_case(self.key.entry, self.key.turn)]["level"]
        with ops.scope():
            return fn(ops, *self.cell._params(ops, self.key.entry, self.key.turn), ops.value(s), ops.value(theta))

    def level_of_exit(self, s1, ops: Ops = INTERVAL):
        """CS pieces: the level whose line leaves through the exit side at position ``s1``."""
        self._need_cs()
        fn = getattr(_k, f"exit_to_level_{self.key.exit.value}")
        with ops.scope():
            return fn(ops, ops.value(self.cell.d), self.cell._tc_ray(ops), ops.value(s1))

    def exit_of_level(self, lam, ops: Ops = INTERVAL):
        """CS pieces: the exit position (metres, next cell's convention) of the line with level ``lam``."""
        self._need_cs()
        fn = getattr(_k, f"level_to_exit_{self.key.exit.value}")
        with ops.scope():
            return fn(ops, ops.value(self.cell.d), self.cell._tc_ray(ops), lam)

    def level_curve_theta(self, lam, s, ops: Ops = INTERVAL):
        """CS pieces: heading (radians) at entry position ``s`` on the level curve ``{level = lam}``.

        The preimage of exit positions between ``s1_a`` and ``s1_b`` is the part
        of the piece between the level curves of ``level_of_exit(s1_a)`` and
        ``level_of_exit(s1_b)``.
        """
        self._need_cs()
        fn = _k.KERNELS[_case(self.key.entry, self.key.turn)]["level_curve_th"]
        with ops.scope():
            return fn(ops, *self.cell._params(ops, self.key.entry, self.key.turn), lam, ops.value(s))

    def level_curve_s(self, lam, theta, ops: Ops = INTERVAL):
        """CS pieces: entry position at heading ``theta`` on ``{level = lam}`` (undefined when
        the command is parallel to the entry side)."""
        self._need_cs()
        fn = _k.KERNELS[_case(self.key.entry, self.key.turn)]["level_curve_s"]
        with ops.scope():
            return fn(ops, *self.cell._params(ops, self.key.entry, self.key.turn), lam, ops.value(theta))

    def _need_cs(self):
        if self.key.kind != "CS":
            raise InputError(f"{self.key} is not a turn-then-straight (CS) piece")


class CellMap:
    """The forward map of one free cell (side ``d``, turning radius ``r``, command ``theta_c``).

    Parameters
    ----------
    d, r:
        Cell size and turning radius in metres (exact: int or Fraction; a
        float is taken at its exact binary value).  Any ``r > 0`` is allowed,
        including ``r <= d``.
    theta_c:
        Commanded heading in degrees, exact (``Fraction``/int).
    tie:
        What happens at a heading error of exactly 180 degrees.
    """

    def __init__(self, d, r, theta_c, tie: Tie = Tie.BOTH):
        self.d = Fraction(d)
        self.r = Fraction(r)
        if not (self.d > 0 and self.r > 0):
            raise InputError("cell size and turning radius must be > 0")
        self.theta_c = Fraction(theta_c) % 360
        self.tie = Tie(tie)
        # exact canonical command (degrees, in [0, 360)) per (side, turn), and the
        # representative of theta_c passed to that case's kernels
        self._tcc: dict[tuple[Side, str], Fraction] = {}
        self._tc_rep: dict[tuple[Side, str], Fraction] = {}
        for side in Side:
            for turn in ("L", "R"):
                tcc = to_canonical_deg(side, turn, self.theta_c) % 360
                self._tcc[side, turn] = tcc
                self._tc_rep[side, turn] = from_canonical_deg(side, turn, tcc)
        sin_sign = 0 if self.theta_c in (0, 180) else (1 if self.theta_c < 180 else -1)
        cos_sign = 0 if self.theta_c in (90, 270) else (1 if (self.theta_c < 90 or self.theta_c > 270) else -1)
        #: sides a straight flight with heading theta_c can leave through (exact)
        self.ray_sides = tuple(
            sd
            for sd, ok in ((Side.N, sin_sign > 0), (Side.S, sin_sign < 0), (Side.E, cos_sign > 0), (Side.W, cos_sign < 0))
            if ok
        )

    def __repr__(self) -> str:
        return f"CellMap(d={self.d}, r={self.r}, theta_c={self.theta_c}, tie={self.tie.value})"

    # -- parameters -----------------------------------------------------------
    def _params(self, ops: Ops, side: Side, turn: str):
        return (ops.value(self.d), ops.value(self.r), ops.radians(self._tc_rep[side, turn]))

    def _tc_ray(self, ops: Ops):
        return ops.radians(self.theta_c)

    def turns_possible(self, side: Side) -> tuple[str, ...]:
        """Turn directions some entry heading of ``side`` leads to (``'L'``, ``'R'``)."""
        out = []
        for turn in ("L", "R"):
            tcc = self._tcc[side, turn]
            # left turns (canonical frame) need ph in (max(0, tcc - 180), min(180, tcc)): non-empty iff tcc > 0
            if tcc > 0:
                out.append(turn)
        return tuple(out)

    def exit_heading_exact(self, exit_side: Side) -> Fraction:
        """theta_c in degrees, normalised to the range of the next cell's entry side."""
        return normalise_on_side(exit_side.opposite, self.theta_c)

    # -- decisions -------------------------------------------------------------
    def _turn_conditions(self, ops: Ops, side: Side, theta):
        """(left, right) conditions for an entry heading ``theta`` (radians, backend value)."""
        k = ROTATION[side]
        phi = theta - ops.rational(k, 2) * ops.pi
        tcc = ops.radians(self._tcc[side, "L"])
        pi = ops.pi
        left = ops.lt(tcc - pi, phi) & ops.lt(phi, tcc)
        right = (ops.lt(tcc, phi) & ops.lt(phi, tcc + pi)) | ops.lt(phi, tcc - pi)
        return left, right

    def _turns_exact(self, side: Side, theta_deg: Fraction) -> list[str]:
        return [{LEFT: "L", RIGHT: "R"}.get(s, "S") for s in turn_sigmas(self.theta_c, theta_deg, self.tie)]

    def _arc_conditions(self, ops: Ops, side: Side, turn: str, s, th):
        """Condition, per actual exit side (and ``'T'``: turn completes first), that it is the first event."""
        return first_events(ops, _case(side, turn), self._params(ops, side, turn) + (s, th))

    def _ray_conditions(self, ops: Ops, x, y, exclude: Side | None = None):
        """Condition per side that the ray from (x, y) with heading theta_c leaves through it first."""
        d = ops.value(self.d)
        tc = self._tc_ray(ops)
        sides = [sd for sd in self.ray_sides if sd is not exclude]
        times = {sd: getattr(_k, f"ray_time_{sd.value}")(ops, d, tc, x, y) for sd in sides}
        first = {}
        for A in sides:
            cond = None
            for B in sides:
                if B is A:
                    continue
                c = ops.lt(times[A], times[B])
                cond = c if cond is None else cond & c
            first[A] = cond if cond is not None else _always(ops, x)
        return first

    def _ray_exit(self, ops: Ops, A: Side, x, y):
        lam = _k.point_level(ops, self._tc_ray(ops), x, y)
        return getattr(_k, f"level_to_exit_{A.value}")(ops, ops.value(self.d), self._tc_ray(ops), lam)

    def _piece_condition(self, key: PieceKey, ops: Ops, s, th):
        left, right = self._turn_conditions(ops, key.entry, th)
        if key.turn == "S":
            raise InputError("straight pieces are lines theta = theta_c; test them exactly with forward()")
        turn_cond = left if key.turn == "L" else right
        first = self._arc_conditions(ops, key.entry, key.turn, s, th)
        if key.kind == "C":
            return turn_cond & first[key.exit.value]
        x, y = _k.KERNELS[_case(key.entry, key.turn)]["turn_end"](
            ops, *self._params(ops, key.entry, key.turn), s, th
        )
        ray = self._ray_conditions(ops, x, y)
        if key.exit not in ray:
            return turn_cond & ~_always(ops, s)
        return turn_cond & first["T"] & ray[key.exit]

    # -- forward map --------------------------------------------------------------
    def forward(self, side: Side, s, theta, ops: Ops = INTERVAL) -> list[Branch | Undecided]:
        """Continuations of the entry configuration ``(side, s, theta)`` through this cell.

        ``s`` in metres (int, float, Fraction or a backend value); ``theta``
        either an exact heading (``Fraction``/int, **degrees**) or a float /
        backend value in **radians**, in ``HEADING_RANGE_DEG[side]``.  Returns
        one :class:`Branch` per continuation (two for a tie under
        ``Tie.BOTH``), or an :class:`Undecided` where the backend's enclosures
        do not decide the piece.  On rigorous backends every returned value
        encloses the exact exit.
        """
        side = Side(side)
        with ops.scope():
            sv = ops.value(s)
            if isinstance(theta, (Fraction, int)):
                theta_deg = normalise_on_side(side, Fraction(theta))
                lo, hi = HEADING_RANGE_DEG[side]
                if not lo < theta_deg < hi:
                    raise InputError(f"heading {theta} does not point into the cell across side {side.value}")
                turns = self._turns_exact(side, theta_deg)
                th = ops.radians(theta_deg)
            else:
                th = ops.value(theta)
                left, right = self._turn_conditions(ops, side, th)
                if _yes(ops, left):
                    turns = ["L"]
                elif _yes(ops, right):
                    turns = ["R"]
                else:
                    return [Undecided(None, "turn direction (heading within the enclosure of theta_c or theta_c + 180)")]
            return [self._forward_turn(ops, side, turn, sv, th) for turn in turns]

    def _forward_turn(self, ops: Ops, side: Side, turn: str, s, th) -> Branch | Undecided:
        if turn == "S":
            x, y = _entry_point(ops, side, s, ops.value(self.d))
            ray = self._ray_conditions(ops, x, y, exclude=side)
            A = _winner(ops, ray)
            if A is None:
                return Undecided("S", "exit side of the straight path", tuple(PieceKey(side, "S", "S", a) for a in ray))
            return Branch(PieceKey(side, "S", "S", A), self._ray_exit(ops, A, x, y), self.exit_heading_exact(A))
        first = self._arc_conditions(ops, side, turn, s, th)
        A = _winner(ops, first)
        case = _case(side, turn)
        if A is None:
            cands = tuple(PieceKey(side, turn, "C", _SIDE[a]) for a in first if a != "T")
            return Undecided(turn, "first event of the turn", cands)
        if A != "T":
            s1, th1 = _k.KERNELS[case]["exit"][A](ops, *self._params(ops, side, turn), s, th)
            return Branch(PieceKey(side, turn, "C", _SIDE[A]), s1, th1)
        x, y = _k.KERNELS[case]["turn_end"](ops, *self._params(ops, side, turn), s, th)
        ray = self._ray_conditions(ops, x, y)
        B = _winner(ops, ray)
        if B is None:
            return Undecided(turn, "exit side of the straight part", tuple(PieceKey(side, turn, "CS", b) for b in ray))
        return Branch(PieceKey(side, turn, "CS", B), self._ray_exit(ops, B, x, y), self.exit_heading_exact(B))

    def forward_batch(self, side: Side, s, theta) -> dict[str, np.ndarray]:
        """Vectorised float forward map (not rigorous) for arrays ``s`` (m) and ``theta`` (rad).

        Returns arrays of equal shape: ``turn`` ('L', 'R' or '' where the
        heading is exactly theta_c or theta_c + 180 in floats), ``kind``
        ('C', 'CS' or ''), ``exit`` (side letter or ''), ``s`` and ``heading``
        (radians, in the next cell's convention; NaN where undefined).
        """
        ops = FLOAT
        side = Side(side)
        s = np.asarray(s, dtype=float)
        th = np.asarray(theta, dtype=float)
        n = s.shape
        out = {
            "turn": np.full(n, "", dtype="<U1"),
            "kind": np.full(n, "", dtype="<U2"),
            "exit": np.full(n, "", dtype="<U1"),
            "s": np.full(n, np.nan),
            "heading": np.full(n, np.nan),
        }
        left, right = self._turn_conditions(ops, side, th)
        for turn, mask in (("L", left), ("R", right)):
            idx = np.nonzero(mask)
            if not idx[0].size:
                continue
            ss, tt = s[idx], th[idx]
            params = self._params(ops, side, turn)
            case = _case(side, turn)
            first = self._arc_conditions(ops, side, turn, ss, tt)
            out["turn"][idx] = turn
            for A, cond in first.items():
                sub = np.nonzero(cond)[0]
                if not sub.size:
                    continue
                where = tuple(i[sub] for i in idx)
                if A != "T":
                    s1, th1 = _k.KERNELS[case]["exit"][A](ops, *params, ss[sub], tt[sub])
                    out["kind"][where], out["exit"][where] = "C", A
                    out["s"][where], out["heading"][where] = s1, th1
                    continue
                x, y = _k.KERNELS[case]["turn_end"](ops, *params, ss[sub], tt[sub])
                for B, rc in self._ray_conditions(ops, x, y).items():
                    sub2 = np.nonzero(rc)[0]
                    if not sub2.size:
                        continue
                    where2 = tuple(w[sub2] for w in where)
                    out["kind"][where2], out["exit"][where2] = "CS", B.value
                    out["s"][where2] = self._ray_exit(ops, B, x[sub2], y[sub2])
                    out["heading"][where2] = float(self.exit_heading_exact(B)) * np.pi / 180
        return out

    # -- pieces ------------------------------------------------------------------
    def pieces(self, side: Side) -> list[Piece]:
        """The pieces of entry side ``side``: every (turn, kind, exit side) the command allows.

        Turn-only (C) pieces exist for each exit side (including the entry
        side); turn-then-straight (CS) pieces only for the sides a straight
        line with heading ``theta_c`` can leave through; the straight (S)
        piece is the line ``theta = theta_c`` when theta_c points into the
        cell.  Together (with the tie line ``theta = theta_c + 180`` going to
        the tie policy) their domains partition the side's configurations up
        to their boundary curves.
        """
        side = Side(side)
        out: list[Piece] = []
        for turn in self.turns_possible(side):
            case = _case(side, turn)
            K = _k.KERNELS[case]
            for A in sorted(K["exit"]):
                key = PieceKey(side, turn, "C", _SIDE[A])
                out.append(Piece(key, self, self._c_boundary(case, A), self._c_image_boundary(case, A)))
            for B in self.ray_sides:
                key = PieceKey(side, turn, "CS", B)
                out.append(Piece(key, self, self._cs_boundary(case, B), self._cs_image_boundary(case, B)))
        lo, hi = HEADING_RANGE_DEG[side]
        if lo < normalise_on_side(side, self.theta_c) < hi:
            for B in self.ray_sides:
                if B is not side:
                    out.append(Piece(PieceKey(side, "S", "S", B), self))
        return out

    def _family_curve(self, case: str, name: str) -> Curve:
        """Theta family ``name`` of ``case`` as a domain :class:`Curve`."""
        T = _k.KERNELS[case]["theta"][name]
        side, turn = _SIDE[case[0]], case[1]
        par = self._params

        def fix(f):
            return None if f is None else (lambda ops, *a: f(ops, *par(ops, side, turn), *a))

        return Curve(
            _k.FAMILY_LABELS[case][name],
            fix(T["implicit"]),
            fix(T.get("branches")),
            fix(T["points"]),
            "theta" if name.startswith("entry_") else "s",
            family=name,
        )

    def _c_boundary(self, case: str, A: str) -> tuple[Curve, ...]:
        return tuple(self._family_curve(case, name) for name in sorted(_k.KERNELS[case]["phi"][A]))

    def _c_image_boundary(self, case: str, A: str) -> tuple[Curve, ...]:
        side, turn = _SIDE[case[0]], case[1]
        out = []
        for name in sorted(_k.KERNELS[case]["phi"][A]):
            F = _k.KERNELS[case]["phi"][A][name]

            def fix(f):
                return None if f is None else (lambda ops, *a, f=f: f(ops, *self._params(ops, side, turn), *a))

            out.append(
                Curve(
                    "image of " + _k.FAMILY_LABELS[case][name],
                    fix(F["implicit"]),
                    fix(F["branches"]),
                    fix(F["param"]),
                    "theta" if name.startswith("entry_") else "s",
                    fix(F.get("position")),
                    family=name,
                )
            )
        return tuple(out)

    def _cs_boundary(self, case: str, B: Side) -> tuple[Curve, ...]:
        curves = [self._family_curve(case, name) for name in sorted(_k.KERNELS[case]["level_on"])]
        side, turn = _SIDE[case[0]], case[1]
        K = _k.KERNELS[case]
        for lam_c, label in self._ray_corner_levels(B):

            def g(ops, s, th, lam_c=lam_c):
                return K["level"](ops, *self._params(ops, side, turn), s, th) - lam_c(ops)

            def pts(ops, s, lam_c=lam_c):
                return ((s, K["level_curve_th"](ops, *self._params(ops, side, turn), lam_c(ops), s)),)

            curves.append(Curve(label, g, None, pts, "s"))
        return tuple(curves)

    def _cs_image_boundary(self, case: str, B: Side) -> tuple[Curve, ...]:
        side, turn = _SIDE[case[0]], case[1]
        K = _k.KERNELS[case]
        to_exit = getattr(_k, f"level_to_exit_{B.value}")
        tc_next = self.exit_heading_exact(B)

        def on_line(ops, s1, th1):
            return th1 - ops.radians(tc_next)

        out = []
        for name in sorted(K["level_on"]):

            def par(ops, t, f=K["level_on"][name]):
                d, tc = ops.value(self.d), self._tc_ray(ops)
                return tuple((to_exit(ops, d, tc, lam), ops.radians(tc_next)) for lam in f(ops, *self._params(ops, side, turn), t))

            out.append(Curve("image of " + _k.FAMILY_LABELS[case][name], on_line, None, par,
                             "theta" if name.startswith("entry_") else "s", family=name))
        for (cx, cy), (lam_c, label) in zip(_corners_of(B), self._ray_corner_levels(B)):
            pos = cx if B.horizontal else cy

            def par(ops, t, lam_c=lam_c):
                d, tc = ops.value(self.d), self._tc_ray(ops)
                return ((to_exit(ops, d, tc, lam_c(ops)), ops.radians(tc_next)),)

            out.append(Curve("image of " + label, on_line, None, par, "s",
                             lambda ops, pos=pos: ops.value(self.d) * pos))
        return tuple(out)

    def _ray_corner_levels(self, B: Side):
        """(level of the line of direction theta_c through each corner of side B, label)."""
        out = []
        for cx, cy in _corners_of(B):
            def lam_c(ops, cx=cx, cy=cy):
                d = ops.value(self.d)
                return _k.point_level(ops, self._tc_ray(ops), d * cx, d * cy)

            out.append((lam_c, f"straight part through the corner ({cx}d, {cy}d)"))
        return out


def first_events(ops: Ops, case: str, args: tuple):
    """Condition per actual exit side letter (and ``'T'``: the turn completes first) that it is the
    first event of the turn of ``case`` (e.g. ``'SL'``), for kernel arguments ``args = (d, r, tc, s, th)``.

    Shared by :class:`CellMap` and the batched engine (:mod:`vfexact.engine`), whose ``tc`` is per row.
    """
    K = _k.KERNELS[case]
    exists: dict[str, Any] = {}
    for X in _CANONICAL_EVENTS:
        A = _k.EVENT_SIDES[case][X]
        cond = None
        if A in K["exists"]:
            for atom in K["exists"][A](ops, *args):
                c = ops.ge0(atom)
                cond = c if cond is None else cond & c
        exists[A] = cond  # None: always exists
    exists["T"] = None
    events = sorted(exists)
    # "A before B" from the generated gap turned[B] - turned[A], one expression in which the common
    # heading term cancels: on a box the two angles are then compared without losing their dependency
    gaps = K["gap"]
    gap_pos: dict[tuple[str, str], Any] = {}
    for A in events:
        for B in events:
            if A < B:
                g = gaps[A][B](ops, *args)
                gap_pos[(A, B)] = ops.gt0(g)
                gap_pos[(B, A)] = ~ops.ge0(g)
    first = {}
    for A in events:
        cond = exists[A]
        for B in events:
            if B == A:
                continue
            earlier = gap_pos[(A, B)]
            c = earlier if exists[B] is None else (~exists[B]) | earlier
            cond = c if cond is None else cond & c
        first[A] = cond
    return first


def _corners_of(side: Side):
    return {Side.N: ((0, 1), (1, 1)), Side.S: ((0, 0), (1, 0)), Side.E: ((1, 0), (1, 1)), Side.W: ((0, 0), (0, 1))}[side]


def _entry_point(ops, side: Side, s, d):
    zero = ops.rational(0, 1)
    return {Side.S: (s, zero), Side.N: (s, d), Side.W: (zero, s), Side.E: (d, s)}[side]


def _always(ops, like):
    if ops.rigorous:
        return Tri.YES
    return np.ones(np.shape(like), dtype=bool)


def _yes(ops, cond) -> bool:
    if ops.rigorous:
        return cond is Tri.YES
    return bool(np.all(cond))


def _winner(ops, conds: dict):
    """The key whose condition is certainly true (scalar use), or None."""
    for key in sorted(conds, key=lambda k: getattr(k, "value", k)):
        if _yes(ops, conds[key]):
            return key
    return None
