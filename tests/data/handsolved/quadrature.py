"""Numbers for the unsafe volume fractions derived in the hand-solved ``*.md`` files.

Each function below evaluates one integral written out in the ``.md`` file of
its scenario.  The innermost variable's unsafe set is an interval whose end
points are closed-form expressions, so its length is computed exactly; the
remaining two-dimensional integral of that length is split at every point
where one of those closed forms switches (also in closed form) and evaluated
with Gauss-Legendre rules on the smooth pieces.  The fractions given with a
closed form (``(pi - 2) / (5 pi)`` and the like) do not need this file.

Nothing here runs the simulator or any other part of vfexact; run
``python tests/data/handsolved/quadrature.py`` to print every value.
"""

from __future__ import annotations

import math

import numpy as np

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(24)


def _gauss(f, a: float, b: float) -> float:
    """Gauss-Legendre rule of order 24 on [a, b] for a vectorised smooth f."""
    if b <= a:
        return 0.0
    half, mid = 0.5 * (b - a), 0.5 * (b + a)
    return float(half * np.dot(_WEIGHTS, f(mid + half * _NODES)))


def _pieces(f, a: float, b: float, breaks) -> float:
    """Integral of f over [a, b], split at the given break points."""
    pts = sorted({a, b, *(t for t in breaks if a < t < b)})
    return sum(_gauss(f, lo, hi) for lo, hi in zip(pts[:-1], pts[1:]))


def _outer(g, a: float, b: float, breaks=(), panels: int = 400) -> float:
    """Integral of a continuous, piecewise smooth scalar g over [a, b] on ``panels`` panels per piece.

    With the default 400 panels the values agree with 100 and 800 panels to 1e-8.
    """
    pts = sorted({a, b, *(t for t in breaks if a < t < b)})
    total = 0.0
    for lo, hi in zip(pts[:-1], pts[1:]):
        edges = np.linspace(lo, hi, panels + 1)
        for p, q in zip(edges[:-1], edges[1:]):
            total += _gauss(np.vectorize(g), p, q)
    return total


def _level(r: float, rhs: float) -> float | None:
    """The m >= 0 with sqrt(r^2 - m^2) = rhs, if 0 <= rhs <= r."""
    if 0.0 <= rhs <= r:
        return math.sqrt(r * r - rhs * rhs)
    return None


# ---------------------------------------------------------------------------
# corridor-exit.md: one column, command 90 deg, d = 10, r = 18, obstacle y >= 20
# ---------------------------------------------------------------------------


def corridor_exit_fraction(j: int, d: float = 10.0, r: float = 18.0, panels: int = 400) -> float:
    """Unsafe fraction of cell (0, j), j in {0, 1}, of ``corridor-exit.json``.

    fraction = (1 / (pi d^2)) * int_{-pi/2}^{pi/2} int_{jd}^{(j+1)d} L(y, t) dy dt,
    L = clamp(U, 0, d) if (t >= 0 or y > r (1 - cos t)) else 0,
    U = d + r sin t - sqrt(r^2 - max(0, y + r cos t - 2d)^2).
    (Left turns t in (-90, 90) deg; the right turns give the same by the mirror x -> d - x.)
    """
    ylo, yhi = j * d, (j + 1) * d

    def inner(t: float) -> float:
        st, ct = math.sin(t), math.cos(t)
        a = 2 * d - r * ct  # y where the sqrt term starts to act
        s = r * (1 - ct) if t < 0 else -math.inf  # below this y the path leaves the map south

        def L(y):
            m = np.maximum(0.0, y - a)
            U = d + r * st - np.sqrt(np.maximum(0.0, r * r - m * m))
            val = np.clip(U, 0.0, d)
            return np.where(y > s, val, 0.0)

        breaks = [a, s]
        for c in (0.0, d):  # U = c
            m = _level(r, d + r * st - c)
            if m is not None:
                breaks.append(a + m)
        return _pieces(L, ylo, yhi, breaks)

    return _outer(inner, -math.pi / 2, math.pi / 2, breaks=[0.0], panels=panels) / (math.pi * d * d)


# ---------------------------------------------------------------------------
# single-cell.md: one cell, command 0 deg, d = 1, r = 5, obstacle x >= 1
# ---------------------------------------------------------------------------


def single_cell_fraction(d: float = 1.0, r: float = 5.0, panels: int = 400) -> float:
    """Unsafe fraction of cell (0, 0) of ``single-cell.json``.

    fraction = (1 / (pi d^2)) * int_0^pi int_0^d M(x, t) dx dt,
    M = clamp(d - Y1, 0, d) if (t < pi/2 or x > r (1 - sin t)) else 0,
    Y1 = -r cos t + sqrt(r^2 - max(0, x + r sin t - d)^2).
    (Right turns t in (0, 180) deg; the left turns give the same by the mirror y -> d - y.)
    """

    def inner(t: float) -> float:
        st, ct = math.sin(t), math.cos(t)
        b = d - r * st  # x where the crossing of x = d moves from the straight part into the arc
        w = r * (1 - st) if t >= math.pi / 2 else -math.inf  # below this x the path leaves west

        def M(x):
            m = np.maximum(0.0, x - b)
            Y1 = -r * ct + np.sqrt(np.maximum(0.0, r * r - m * m))
            val = np.clip(d - Y1, 0.0, d)
            return np.where(x > w, val, 0.0)

        breaks = [b, w]
        for c in (0.0, d):  # Y1 = c
            m = _level(r, c + r * ct)
            if m is not None:
                breaks.append(b + m)
        return _pieces(M, 0.0, d, breaks)

    return _outer(inner, 0.0, math.pi, breaks=[math.pi / 2], panels=panels) / (math.pi * d * d)


# ---------------------------------------------------------------------------
# eastflow-wide.md: command 0 deg, d = 10, r = 15, obstacle column x <= 10, map height 30
# ---------------------------------------------------------------------------


def eastflow_wide_fraction_21(d: float = 10.0, r: float = 15.0, panels: int = 400) -> float:
    """Unsafe fraction of cell (2, 1) of ``eastflow-wide.json``.

    fraction = (1 / (pi d^2)) * int_{pi/2}^{pi} int_{d}^{2d} N(y, t) dy dt,
    N = clamp(X - 2d, 0, d) if K <= r else 0,
    X = d - r sin t + sqrt(r^2 - max(0, K)^2),   K = y - r cos t - 3d.
    (Right turns t in (90, 180) deg; the left turns give the same by the mirror y -> 3d - y.)
    """
    H = 3 * d

    def inner(t: float) -> float:
        st, ct = math.sin(t), math.cos(t)

        def N(y):
            K = y - r * ct - H
            X = d - r * st + np.sqrt(np.maximum(0.0, r * r - np.maximum(0.0, K) ** 2))
            val = np.clip(X - 2 * d, 0.0, d)
            return np.where(K <= r, val, 0.0)

        breaks = [H + r * ct, H + r * ct + r]
        for c in (0.0, d):  # X - 2d = c
            m = _level(r, d + c + r * st)
            if m is not None:
                breaks.append(H + r * ct + m)
        return _pieces(N, d, 2 * d, breaks)

    return _outer(inner, math.pi / 2, math.pi, panels=panels) / (math.pi * d * d)


CLOSED_FORMS = {
    "eastflow-exit 1,1 and goal-shield 1,1: (pi - 2) / (5 pi)": (math.pi - 2) / (5 * math.pi),
    "tie-left 0,1: (28 pi / 3 + 20 sqrt 3) / (200 pi)": (28 * math.pi / 3 + 20 * math.sqrt(3)) / (200 * math.pi),
    "tie-both 0,0: 1 - 0.36 (pi - 1) / pi": 1 - 0.36 * (math.pi - 1) / math.pi,
    "tie-both 0,1: 1 - (pi - 2) / (5 pi)": 1 - (math.pi - 2) / (5 * math.pi),
}


def main() -> None:
    print(f"corridor-exit 0,0   {corridor_exit_fraction(0):.10f}")
    print(f"corridor-exit 0,1   {corridor_exit_fraction(1):.10f}")
    print(f"single-cell 0,0     {single_cell_fraction():.10f}")
    print(f"eastflow-wide 2,1   {eastflow_wide_fraction_21():.10f}")
    for k, v in CLOSED_FORMS.items():
        print(f"{k}   {v:.10f}")


if __name__ == "__main__":
    main()
