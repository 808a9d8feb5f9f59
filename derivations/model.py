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

Theta and Phi curves: a piece's domain can only end where the first event
changes or stops existing, or at the ends of the entry plane
(:data:`THETA_FAMILIES`).  Except for "the turn completes on a side" every
such family is a condition on the turn circle alone (:data:`CENTRE_FORMS`);
the circle is the same at the entry and at a C exit, so each family's image
under a C exit -- its Phi curve -- follows in closed form from the exit
point and heading (:func:`image_form`).
Exit positions use closed forms without inverse trigonometric functions
(e.g. ``x = c_x + sqrt(r^2 - (r cos ph - d)^2)`` on the north side), which
keeps interval enclosures narrow.
"""

from __future__ import annotations

import functools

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
    "level_curve_canonical",
    "inverse_canonical",
    "BOUNDARY_CURVES",
    "THETA_FAMILIES",
    "CENTRE_FORMS",
    "C_FAMILIES",
    "CS_FAMILIES",
    "circle_through_image",
    "image_form",
    "through_point",
    "check_centre_forms",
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


@functools.lru_cache(maxsize=None)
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


def circle_through_image(kx, ky, X, Y, psi):
    """Implicit image of "the turn circle passes through the point ``(kx, ky)``".

    Zero iff the C path leaving at ``(X, Y)`` with heading ``psi`` lies on a
    circle through the point: with centre ``P + r (-sin psi, cos psi)``,
    ``|c - K|^2 - r^2 = |P - K|^2 - 2 r (P - K) . (sin psi, -cos psi)``.
    Linear in ``sin psi, cos psi``, so it has two explicit branches in ``psi``.
    """
    px, py = X - kx, Y - ky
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


#: Heading of a constant-heading family: ``ph = value``.
_HEADING_LINES = {
    "heading_0": (sp.Integer(0), "the entry heading is parallel to the entry side (ph = 0)"),
    "heading_pi": (pi, "the entry heading is parallel to the entry side (ph = pi)"),
    "tie": (tcc - pi, "the heading error is exactly 180 degrees (ph = tcc - pi)"),
    "straight": (tcc, "the heading error is 0: no turn (ph = tcc)"),
}

#: Every family of curves that can bound a piece's domain in the canonical
#: entry plane ``(u, ph)``: name -> (kind, data, description) with kind
#:
#: * ``"entry"``: an end of the entry side, ``u = data`` (parametrised by ``ph``);
#: * ``"heading"``: a constant heading, ``ph = data`` (parametrised by ``u``);
#: * ``"curve"``: a :data:`BOUNDARY_CURVES` entry ``data = g(u, ph) = 0``
#:   (parametrised by ``u`` through its two explicit branches ``ph = Theta(u)``).
THETA_FAMILIES: dict[str, tuple[str, sp.Expr, str]] = {
    "entry_0": ("entry", sp.Integer(0), "the entry side's end u = 0"),
    "entry_d": ("entry", d, "the entry side's end u = d"),
    **{name: ("heading", val, text) for name, (val, text) in _HEADING_LINES.items()},
    **{name: ("curve", g, text) for name, (g, text) in BOUNDARY_CURVES.items()},
}

_cx, _cy = sp.symbols("c_x c_y", real=True)

#: The families other than ``turn_on_*`` are conditions on the turn circle
#: alone: name -> (G(c_x, c_y), m(u, ph)) with
#: ``G(u - r sin ph, r cos ph) = m * g`` (``g`` the family's defining
#: expression; checked by :func:`check_centre_forms`).  The centre is
#: invariant along a C path, so the image of the family under any C exit is
#: ``G(X - r sin psi, Y + r cos psi) = 0`` -- a closed form linear in
#: ``sin psi, cos psi`` (:func:`image_form`).  A factor ``m`` vanishes on
#: another family, so the image form may have extra components (harmless:
#: it bounds a superset).
CENTRE_FORMS: dict[str, tuple[sp.Expr, sp.Expr]] = {
    "entry_0": ((_cx - 0) ** 2 + _cy**2 - r**2, u - 2 * r * sp.sin(ph)),
    "entry_d": ((_cx - d) ** 2 + _cy**2 - r**2, u - d - 2 * r * sp.sin(ph)),
    **{name: (_cy - r * sp.cos(val), 1) for name, (val, _) in _HEADING_LINES.items()},
    "tangent_N": (_cy - (d - r), 1),
    "tangent_E": (_cx - (d - r), 1),
    "tangent_W": (r - _cx, 1),
    "corner_NE": ((_cx - d) ** 2 + (_cy - d) ** 2 - r**2, 1),
    "corner_NW": (_cx**2 + (_cy - d) ** 2 - r**2, 1),
    "corner_SW": (_cx**2 + _cy**2 - r**2, u),
}

#: Points the circle families pass through (for :func:`image_form`).
_THROUGH = {"entry_0": (0, 0), "entry_d": (d, 0), "corner_NE": (d, d), "corner_NW": (0, d), "corner_SW": (0, 0)}

#: Canonical C exit side -> the families that can bound that C piece's domain:
#: the entry side's ends and heading limits, the tie line, the tangencies to
#: every side (on one side of a tangency the side is met first), the corners
#: the exit side shares with the sides met around it (two events at once) and
#: the turn completing on the exit side (the boundary with the CS pieces).
C_FAMILIES: dict[str, tuple[str, ...]] = {
    X: ("entry_0", "entry_d", "heading_0", "heading_pi", "tie", "tangent_E", "tangent_N", "tangent_W")
    + corners
    + (f"turn_on_{X}",)
    for X, corners in (
        ("E", ("corner_NE",)),
        ("N", ("corner_NE", "corner_NW")),
        ("S", ("corner_SW",)),
        ("W", ("corner_NW", "corner_SW")),
    )
}

#: Families that can bound a CS piece's domain (plus, not listed, the
#: straight part passing through a corner of its exit side, a level curve).
CS_FAMILIES: tuple[str, ...] = (
    "entry_0", "entry_d", "heading_0", "heading_pi", "tie", "straight", "tangent_E", "tangent_N", "tangent_W",
    "turn_on_E", "turn_on_N", "turn_on_S", "turn_on_W",
)


def image_form(name: str, X, Y, psi):
    """Implicit image (zero on it) of family ``name`` under a C exit at ``(X, Y)``, heading ``psi``.

    From :data:`CENTRE_FORMS` with the centre ``(X - r sin psi, Y + r cos psi)``;
    for ``turn_on_*`` the exit heading is the command: ``sin(psi - tcc)``
    (periodic; in an exit side's open half circle of headings it vanishes
    only at ``tcc`` when ``tcc`` points out through that side).  Unlike the
    circle conditions this describes only the part of ``turn_on_X`` where
    the turn ends as the path first reaches X -- the part that can bound a
    piece; elsewhere on the family the path has left through X earlier.
    """
    if name.startswith("turn_on_"):
        return sp.sin(psi - tcc)
    if name in _THROUGH:
        return circle_through_image(*_THROUGH[name], X, Y, psi)
    G = CENTRE_FORMS[name][0]
    return sp.expand(G.subs({_cx: X - r * sp.sin(psi), _cy: Y + r * sp.cos(psi)}, simultaneous=True))


def through_point(name: str):
    """The point a circle family passes through, or None."""
    return _THROUGH.get(name)


def check_centre_forms() -> None:
    """Symbolic check of :data:`CENTRE_FORMS` and of the closed form in :func:`image_form`."""
    X, Y, psi = sp.symbols("X Y psi", real=True)
    for name, (G, m) in CENTRE_FORMS.items():
        kind, data, _ = THETA_FAMILIES[name]
        g = {"entry": u - data, "heading": r * sp.cos(ph) - r * sp.cos(data), "curve": data}[kind]
        diff = G.subs({_cx: cx, _cy: cy}, simultaneous=True) - m * g
        diff = sp.expand(sp.expand_trig(diff)).subs(sp.sin(ph) ** 2, 1 - sp.cos(ph) ** 2)
        assert sp.expand(diff) == 0, (name, diff)
        if name in _THROUGH:
            direct = G.subs({_cx: X - r * sp.sin(psi), _cy: Y + r * sp.cos(psi)}, simultaneous=True)
            diff = sp.expand(direct - image_form(name, X, Y, psi)).subs(sp.sin(psi) ** 2, 1 - sp.cos(psi) ** 2)
            assert sp.expand(diff) == 0, (name, diff)
