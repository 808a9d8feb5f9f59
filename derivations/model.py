"""The canonical case, derived by hand: entry through the south side, left turn.

Frame and notation (all angles in radians, counter-clockwise from east):

* the cell is ``[0, d] x [0, d]``; the vehicle enters at ``(u, 0)`` with
  heading ``ph`` in ``(0, pi)`` (pointing into the cell);
* it turns left (counter-clockwise) on a circle of radius ``r`` with centre
  ``c = (u - r sin ph, r cos ph)``; after turning to heading ``psi`` it is at
  ``c + r (sin psi, -cos psi)``;
* the command is ``tcc``; a left turn ends at heading ``tcc`` with
  ``ph < tcc <= ph + pi`` (``tcc = ph + pi`` is a tie resolved to the left),
  so ``tcc`` is taken in ``(0, 2 pi)``;
* the headings met along the turn lie in ``(ph, 2 pi - ph]``: the circle
  always returns to the entry line ``y = 0`` at heading ``2 pi - ph``.

Events along the turn (the first one that happens ends the turn stage):

=====  ======================================  =============================
event  exists iff (every atom >= 0)            heading at the event
=====  ======================================  =============================
``N``  ``r cos ph + r - d``                    ``acos(cos ph - d/r)`` in (ph, pi]
``E``  ``pi/2 - ph``, ``r - (d - u + r sin ph)``  ``asin((d - u + r sin ph)/r)`` in (ph, pi/2]
``W``  ``r - (u - r sin ph)``                  ``pi + asin((u - r sin ph)/r)`` in [pi/2, 3pi/2]
``S``  always                                  ``2 pi - ph``
``T``  always (turn completes)                 ``tcc``
=====  ======================================  =============================

Why these are the *first* crossings: on ``(ph, 2 pi - ph)`` the path stays
above ``y = 0``; ``x`` increases while the heading is below ``pi/2`` and
decreases on ``(pi/2, 3 pi/2)``, so ``x = d`` can only be met before
``pi/2`` (and only if ``ph < pi/2``), ``x = 0`` only on the decreasing
stretch, and ``y = d`` only while climbing (heading below ``pi``).  If the
path reaches heading ``3 pi/2`` it has ``x`` increasing again, but it meets
``y = 0`` at ``2 pi - ph`` with ``x = u - 2 r sin ph < d`` first.

The *turned angle* ``psi - ph`` of each event is invariant under the
symmetries, so the earliest event is found by comparing turned angles.
Exit positions use closed forms without inverse trigonometric functions
(e.g. ``x = c_x + sqrt(r^2 - (r cos ph - d)^2)`` on the north side), which
keeps interval enclosures narrow.
"""

from __future__ import annotations

import sympy as sp

__all__ = [
    "d",
    "r",
    "u",
    "ph",
    "tcc",
    "EVENTS",
    "TURN_END",
    "CANONICAL_EXIT_RANGE",
    "level_canonical",
    "inverse_canonical",
    "BOUNDARY_CURVES",
    "corner_image_canonical",
]

d, r = sp.symbols("d r", positive=True)
u, ph, tcc = sp.symbols("u ph tcc", real=True)
pi = sp.pi

cx = u - r * sp.sin(ph)
cy = r * sp.cos(ph)


def _on_circle(psi):
    return (cx + r * sp.sin(psi), cy - r * sp.cos(psi))


#: event -> (existence atoms (each >= 0), heading at the event, exit point (x, y))
EVENTS: dict[str, tuple[tuple[sp.Expr, ...], sp.Expr, tuple[sp.Expr, sp.Expr]]] = {
    "N": (
        (r * sp.cos(ph) + r - d,),
        sp.acos(sp.cos(ph) - d / r),
        (cx + sp.sqrt(r**2 - (r * sp.cos(ph) - d) ** 2), d),
    ),
    "E": (
        (pi / 2 - ph, r - (d - u + r * sp.sin(ph))),
        sp.asin((d - u + r * sp.sin(ph)) / r),
        (d, cy - sp.sqrt(r**2 - (d - cx) ** 2)),
    ),
    "W": (
        (r - cx,),
        pi + sp.asin(cx / r),
        (0, cy + sp.sqrt(r**2 - cx**2)),
    ),
    "S": (
        (),
        2 * pi - ph,
        (u - 2 * r * sp.sin(ph), 0),
    ),
}

#: Position where the turn completes (heading tcc); the path then flies straight.
TURN_END = _on_circle(tcc)

#: Heading range (low, high) of an exit through each canonical side, seen from
#: the next cell: it enters that cell through the opposite side.
CANONICAL_EXIT_RANGE = {
    "N": (0, pi),
    "E": (-pi / 2, pi / 2),
    "W": (pi / 2, 3 * pi / 2),
    "S": (pi, 2 * pi),
}


def level_canonical():
    """Signed offset of the straight part's line: ``x_T sin tcc - y_T cos tcc``.

    All CS paths leave along lines of direction ``tcc``; the line is fixed by
    this offset, and the exit position on any side is affine in it.
    """
    x_t, y_t = TURN_END
    return sp.expand(sp.simplify(x_t * sp.sin(tcc) - y_t * sp.cos(tcc)))


def level_curve_canonical(lam):
    """Explicit level curve ``{level = lam}``: heading as a function of ``u``.

    From ``level = u sin tcc - r cos(ph - tcc) + r`` and ``ph - tcc`` in
    ``[-pi, 0)`` (left turn): ``ph = tcc - acos((u sin tcc + r - lam) / r)``.
    Also the position as a function of the heading (undefined when the
    command is parallel to the entry side, ``sin tcc = 0``).
    """
    theta_of_u = tcc - sp.acos((u * sp.sin(tcc) + r - lam) / r)
    u_of_theta = (lam + r * sp.cos(ph - tcc) - r) / sp.sin(tcc)
    return theta_of_u, u_of_theta


def inverse_canonical(X, Y, psi):
    """Entry ``(u, ph)`` of the C path (left turn) that leaves at ``(X, Y)`` with heading ``psi``.

    The centre is ``(X - r sin psi, Y + r cos psi)``; the path, followed
    backwards, last crossed ``y = 0`` upwards at ``ph = acos(c_y / r)`` in
    ``(0, pi)`` and ``u = c_x + sqrt(r^2 - c_y^2)``.
    """
    ccx = X - r * sp.sin(psi)
    ccy = Y + r * sp.cos(psi)
    return ccx + sp.sqrt(r**2 - ccy**2), sp.acos(ccy / r)


def corner_image_canonical(u0, X, Y, psi):
    """Implicit image curve of the entry point ``(u0, 0)``: zero iff the C path
    leaving at ``(X, Y)`` with heading ``psi`` passes through it.

    ``|P - K|^2 - 2 r (P - K) . (sin psi, -cos psi)``; linear in
    ``sin psi, cos psi``, so it has explicit branches.
    """
    px, py = X - u0, Y
    return sp.expand(px**2 + py**2 - 2 * r * (px * sp.sin(psi) - py * sp.cos(psi)))


def _power(kx, ky):
    """Power of the corner (kx, ky) w.r.t. the turn circle (sin^2 + cos^2 = 1 applied)."""
    g = sp.expand((kx - cx) ** 2 + (ky - cy) ** 2 - r**2)
    return sp.expand(g.subs(sp.sin(ph) ** 2, 1 - sp.cos(ph) ** 2))


#: Domain boundary curves of the canonical pieces, as implicit functions
#: g(u, ph) whose zero set is the curve.  Every one is linear in sin ph and
#: cos ph, so each has two explicit branches ph = Theta(u).
BOUNDARY_CURVES: dict[str, tuple[sp.Expr, str]] = {
    "tangent_N": (EVENTS["N"][0][0], "the circle touches the far side y = d"),
    "tangent_E": (EVENTS["E"][0][1], "the circle touches the side x = d"),
    "tangent_W": (EVENTS["W"][0][0], "the circle touches the side x = 0"),
    "corner_NE": (_power(d, d), "the circle passes through the corner (d, d)"),
    "corner_NW": (_power(0, d), "the circle passes through the corner (0, d)"),
    "corner_SW": (u - 2 * r * sp.sin(ph), "the turn returns to y = 0 exactly at the corner (0, 0)"),
    "turn_on_N": (TURN_END[1] - d, "the turn completes exactly on y = d"),
    "turn_on_E": (TURN_END[0] - d, "the turn completes exactly on x = d"),
    "turn_on_W": (TURN_END[0], "the turn completes exactly on x = 0"),
    "turn_on_S": (TURN_END[1], "the turn completes exactly on y = 0"),
}
