"""Verdict codes, the points of the map that need no following, and tables of a verification result.

:class:`Verdict` is the code of the arrays and tables of :class:`vfexact.VerifyResult`
(:meth:`~vfexact.VerifyResult.verdicts`, :meth:`~vfexact.VerifyResult.cells`).
:func:`predecide` answers the points that lie in or touch an obstacle cell (unsafe), lie in a goal
cell (safe) or lie outside the map (an :class:`~vfexact.InputError` naming the row), so that only
points in free cells are followed.  :func:`cell_table`, :func:`result_repr` and
:func:`result_html` build the pandas-free table and the text and HTML summaries of a result from
its public methods.
"""

from __future__ import annotations

import html
import math
from enum import IntEnum
from fractions import Fraction

import numpy as np

from .errors import InputError
from .scenario import CellKind, Outside, Scenario

__all__ = ["Verdict", "as_points", "predecide", "kind_grid", "cell_table", "result_repr", "result_html"]


class Verdict(IntEnum):
    """The code of a verdict in :meth:`VerifyResult.verdicts` and :meth:`VerifyResult.cells`.

    ``UNSAFE``, ``SAFE`` and ``UNDECIDED`` are the verdicts of free cells (and of points:
    :meth:`VerifyResult.classify`); ``OBSTACLE`` and ``GOAL`` mark the cells that are not free.
    ``UNDECIDED`` is never to be read as safe.  ``Verdict(code).label`` is the lower-case name
    (``"unsafe"``, ...), the same string as :meth:`VerifyResult.cell_status` returns for free cells.
    """

    UNSAFE = 0
    SAFE = 1
    UNDECIDED = 2
    OBSTACLE = 3
    GOAL = 4

    @property
    def label(self) -> str:
        return self.name.lower()

    def __str__(self) -> str:
        return self.label

    def __format__(self, spec: str) -> str:
        return self.label if not spec else format(int(self), spec)

    @classmethod
    def of(cls, label: str) -> "Verdict":
        """The verdict named ``label`` (``"unsafe"``, ``"safe"``, ``"undecided"``, ``"obstacle"``, ``"goal"``)."""
        try:
            return cls[str(label).upper()]
        except KeyError:
            raise InputError(f"unknown verdict {label!r}; expected one of "
                             f"{', '.join(v.label for v in cls)}") from None


#: a point in a cell that is clearly inside (farther than this from every grid line, in cells)
_MARGIN = 1e-9
#: beyond this many cells from the origin the float cell index is not trusted (exact path instead)
_FAR = 1e6


def as_points(points) -> np.ndarray:
    """``points`` as an ``(N, 3)`` float array of finite ``(x, y, theta)``, or :class:`InputError`
    (naming the first row that is not finite)."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError("points must be an (N, 3) array of numbers (x, y, theta)") from None
    if pts.ndim == 1 and pts.shape == (3,):
        raise InputError("points must be an (N, 3) array of (x, y, theta); for one point pass [[x, y, theta]]")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array of (x, y, theta), got shape {pts.shape}")
    bad = np.nonzero(~np.isfinite(pts).all(axis=1))[0]
    if len(bad):
        r = int(bad[0])
        raise InputError(f"point {r} ({_xy(pts[r, 0], pts[r, 1])}, theta {pts[r, 2]!r}) is not finite")
    return pts


def kind_grid(sc: Scenario) -> np.ndarray:
    """``(ny, nx)`` array of verdict codes of the cells that are not free (``OBSTACLE``, ``GOAL``),
    ``-1`` at free cells; indexed ``[j, i]``."""
    g = np.full((sc.ny, sc.nx), -1, dtype=np.int8)
    for (i, j) in sc.cells():
        k = sc.kind(i, j)
        if k is CellKind.OBSTACLE:
            g[j, i] = Verdict.OBSTACLE
        elif k is CellKind.GOAL:
            g[j, i] = Verdict.GOAL
    return g


def _xy(x: float, y: float) -> str:
    return f"x = {float(x)!r}, y = {float(y)!r}"


def _outside(sc: Scenario, r: int, x: float, y: float) -> InputError:
    return InputError(f"point {r} ({_xy(x, y)}) lies outside the map: x must be in [0, {float(sc.width)!r}] "
                      f"and y in [0, {float(sc.height)!r}] metres")


def _exact_code(sc: Scenario, kinds: np.ndarray, x: float, y: float) -> int | None:
    """The code of one point decided exactly (as the verifier locates points), ``-1`` for a point to
    follow, ``None`` for a point outside the map."""
    d = Fraction(sc.d)
    fx, fy = Fraction(x), Fraction(y)
    i, j = math.floor(fx / d), math.floor(fy / d)
    ci = [i - 1, i] if fx == i * d else [i]
    cj = [j - 1, j] if fy == j * d else [j]
    cells = [(a, b) for a in ci for b in cj]
    inside = [(a, b) for (a, b) in cells if 0 <= a < sc.nx and 0 <= b < sc.ny]
    if not inside:
        return None
    ks = [int(kinds[b, a]) for (a, b) in inside]
    if Verdict.OBSTACLE in ks or (len(inside) < len(cells) and sc.outside is Outside.OBSTACLE):
        return int(Verdict.UNSAFE)  # touches an obstacle cell (or the geofence) at time 0
    if -1 not in ks:
        return int(Verdict.SAFE)  # in goal cells only: arrived (MODEL.md, "World and grid")
    return -1


def predecide(sc: Scenario, pts: np.ndarray) -> np.ndarray:
    """Per row of ``pts`` (from :func:`as_points`): ``Verdict.UNSAFE`` for a point in or touching an
    obstacle cell (or, under ``outside = "obstacle"``, on the map edge), ``Verdict.SAFE`` for a point
    in goal cells only, ``-1`` for a point that touches a free cell and must be followed.

    Raises :class:`InputError` naming the first row (its index in ``pts``) that lies outside the map.
    Cell membership is decided exactly (a point on a grid line belongs to both closed cells); points
    farther than ``1e-9`` cells from every grid line take a float fast path."""
    n = len(pts)
    out = np.full(n, -1, dtype=np.int64)
    if not n:
        return out
    kinds = kind_grid(sc)
    df = float(sc.d)
    u, v = pts[:, 0] / df, pts[:, 1] / df
    fu, fv = np.floor(u), np.floor(v)
    clear = ((u - fu > _MARGIN) & (fu + 1 - u > _MARGIN) & (v - fv > _MARGIN) & (fv + 1 - v > _MARGIN)
             & (np.abs(u) < _FAR) & (np.abs(v) < _FAR))
    in_map = clear & (fu >= 0) & (fu < sc.nx) & (fv >= 0) & (fv < sc.ny)
    bad_rows = list(np.nonzero(clear & ~in_map)[0][:1])
    rows = np.nonzero(in_map)[0]
    codes = kinds[fv[rows].astype(np.int64), fu[rows].astype(np.int64)]
    out[rows[codes == Verdict.OBSTACLE]] = Verdict.UNSAFE
    out[rows[codes == Verdict.GOAL]] = Verdict.SAFE
    for r in np.nonzero(~clear)[0]:
        if bad_rows and r > bad_rows[0]:
            break
        c = _exact_code(sc, kinds, float(pts[r, 0]), float(pts[r, 1]))
        if c is None:
            bad_rows.append(r)
            break
        out[r] = c
    if bad_rows:
        r = int(min(bad_rows))
        raise _outside(sc, r, pts[r, 0], pts[r, 1])
    return out


# -- tables and summaries of a VerifyResult (public methods only) ---------------------------------


def cell_table(result) -> list[dict]:
    """One dict per cell of the map, row by row from the south-west (``j``, then ``i``), with plain
    values (``pandas.DataFrame(result.cells())`` makes a data frame of it):

    ``i``, ``j``; ``verdict`` (:class:`Verdict`); ``status`` (its label); ``reason`` (free cells, else
    ``None``); ``estimate``, ``low``, ``high`` (the unsafe fraction, free cells); ``samples``,
    ``unsafe_samples``, ``undecided_samples``; ``witness_x``, ``witness_y`` (metres),
    ``witness_theta`` (radians), ``witness_theta_deg`` (degrees in [0, 360)) of the cell's witness
    or ``None``."""
    sc = result.scenario
    rows = []
    for (i, j) in sc.cells():
        v = result.cell_verdict(i, j)
        row = {"i": i, "j": j, "verdict": v, "status": v.label, "reason": None,
               "estimate": None, "low": None, "high": None,
               "samples": 0, "unsafe_samples": 0, "undecided_samples": 0,
               "witness_x": None, "witness_y": None, "witness_theta": None, "witness_theta_deg": None}
        if v in (Verdict.UNSAFE, Verdict.SAFE, Verdict.UNDECIDED):
            rep = result.cell_report(i, j)
            uf = rep.unsafe_fraction
            row.update(reason=rep.reason, estimate=uf.estimate if math.isfinite(uf.estimate) else None,
                       low=uf.low, high=uf.high, samples=int(rep.samples.get("n", 0)),
                       unsafe_samples=int(rep.samples.get("unsafe", 0)),
                       undecided_samples=int(rep.samples.get("undecided", 0)))
            w = rep.witness
            if w is not None:
                row.update(witness_x=w.x, witness_y=w.y, witness_theta=w.theta, witness_theta_deg=w.theta_deg)
        rows.append(row)
    return rows


def _counts(result) -> dict[str, int]:
    return {"unsafe": len(result.unsafe_cells()), "safe": len(result.safe_cells()),
            "undecided": len(result.undecided_cells())}


def result_repr(result) -> str:
    sc = result.scenario
    c = _counts(result)
    name = f"{sc.name!r}, " if sc.name else ""
    return (f"<VerifyResult {name}{sc.nx}x{sc.ny} cells, {sum(c.values())} free: {c['unsafe']} unsafe, "
            f"{c['safe']} safe, {c['undecided']} undecided; {result.settings!r}>")


def result_html(result) -> str:
    """A small HTML table of the verdict counts and the settings (for notebooks)."""
    sc = result.scenario
    c = _counts(result)
    e = html.escape
    title = f"VerifyResult: {e(sc.name)}" if sc.name else "VerifyResult"
    head = (f"<p><b>{title}</b> &mdash; {sc.nx} &times; {sc.ny} cells, d = {e(str(sc.d))} m, "
            f"r = {e(str(sc.r))} m, tie = {e(sc.tie.value)}, outside = {e(sc.outside.value)}</p>")
    counts = "".join(f"<tr><td>{k}</td><td style=\"text-align:right\">{n}</td></tr>" for k, n in
                     (("unsafe (proved)", c["unsafe"]), ("safe (proved)", c["safe"]),
                      ("undecided", c["undecided"]), ("free cells", sum(c.values()))))
    settings = "".join(f"<tr><td><code>{e(k)}</code></td><td style=\"text-align:right\">{e(repr(v))}</td></tr>"
                       for k, v in vars(result.settings).items())
    return (f"<div class=\"vfexact-result\">{head}<table><thead><tr><th>cells</th><th>count</th></tr></thead>"
            f"<tbody>{counts}</tbody></table><table><thead><tr><th>setting</th><th>value</th></tr></thead>"
            f"<tbody>{settings}</tbody></table></div>")
