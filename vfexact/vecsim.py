"""Vectorised float64 trajectory engine: many trajectories at once with numpy.

It follows the same closed-form rules as :mod:`vfexact.sim` (same formulas,
same order of operations) on arrays of trajectories, one cell passage per
step for all active rows.  Exact headings are kept as an index into the table
of the scenario's distinct commanded headings, and the error of an exact
heading against a cell's command is looked up in a table computed with
exact fractions, so errors of exactly 0 and 180 degrees are decided exactly,
as in the reference simulator.

What the vectorised engine does not follow itself — measure-zero events: a
tangential touch of a border, an exit exactly through a vertex, flying along
a grid line, a start exactly on a grid line — it hands back to the caller as
``FALLBACK`` rows, and :func:`run` re-runs those starts with the reference
simulator, so that every start gets the reference simulator's semantics.

This engine is float64 throughout: a baseline and a sampling tool, not a
certificate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scenario import CellKind, Outside, Scenario, Tie
from .sim import Outcome, FloatOps, deg_to_rad, exact_sincos, simulate
from .turnrule import reflect_deg

__all__ = ["run", "CODES", "cell_tables", "Tables"]

ACTIVE, OBSTACLE, GOAL, EXIT, LOOP, BUDGET, FALLBACK = range(7)
CODES = {OBSTACLE: Outcome.OBSTACLE, GOAL: Outcome.GOAL, EXIT: Outcome.EXIT, LOOP: Outcome.LOOP, BUDGET: Outcome.BUDGET}
_CODE_OF = {v: k for k, v in CODES.items()}

_K_FREE, _K_OBST, _K_GOAL, _K_OUT = 0, 1, 2, 3
TWO_PI = 2.0 * math.pi
PI = math.pi
_EPS = FloatOps().eps  # the reference simulator's "too close to call" threshold


def _mod2pi(x: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        y = np.fmod(x, TWO_PI)
    y = np.where(y < 0.0, y + TWO_PI, y)
    return np.where(y >= TWO_PI, 0.0, y)


@dataclass
class Tables:
    kind: np.ndarray  # (nx+2, ny+2) padded kinds
    cmd: np.ndarray  # (nx+2, ny+2) command index (-1 where not free)
    cmd_rad: np.ndarray  # (K,)
    cmd_sin: np.ndarray
    cmd_cos: np.ndarray
    cmd_int: np.ndarray  # (K,) command in degrees times den, exactly: int64, or Python ints (object)
    den: int  # common denominator of the commands (degrees)
    refl_v: np.ndarray  # (K,) index of 180 - heading
    refl_h: np.ndarray  # (K,) index of -heading

    @property
    def exact_arithmetic(self) -> str:
        """How exact headings are compared: ``"int64"``, or ``"python-int"`` when the commands'
        common denominator is too large for 64-bit integers (many decimal places; slower, as exact)."""
        return "python-int" if self.cmd_int.dtype == object else "int64"


def cell_tables(sc: Scenario) -> Tables:
    # The exact headings a trajectory can carry: the commands (after a completed
    # turn) and their reflections in the grid lines (a chord back through the
    # entry side reflects an exact heading exactly): theta, -theta, 180 -/+ theta.
    commands = {sc.heading(i, j) for (i, j) in sc.free_cells()}
    cmds = sorted({(sgn * q + off) % 360 for q in commands for sgn in (1, -1) for off in (0, 180)})
    index = {q: k for k, q in enumerate(cmds)}
    nx, ny = sc.nx, sc.ny
    kind = np.full((nx + 2, ny + 2), _K_OUT, dtype=np.int8)
    cmd = np.full((nx + 2, ny + 2), -1, dtype=np.int32)
    for i, j in sc.cells():
        k = sc.kind(i, j)
        if k is CellKind.FREE:
            kind[i + 1, j + 1] = _K_FREE
            cmd[i + 1, j + 1] = index[sc.heading(i, j)]
        elif k is CellKind.OBSTACLE:
            kind[i + 1, j + 1] = _K_OBST
        else:
            kind[i + 1, j + 1] = _K_GOAL
    cmd_rad = np.array([deg_to_rad(q) for q in cmds])
    fops = FloatOps()
    trig = [exact_sincos(fops, q) for q in cmds]
    cmd_sin = np.array([t[0] for t in trig])
    cmd_cos = np.array([t[1] for t in trig])
    # exact headings as integers over a common denominator: errors of exactly
    # 0 and 180 degrees are then integer comparisons
    den = 1
    for q in cmds:
        den = den * q.denominator // math.gcd(den, q.denominator)
    # beyond 64-bit integers (headings with many decimal places) the same integers are Python ints
    cmd_int = np.array([int(q * den) for q in cmds], dtype=np.int64 if 720 * den < 2**53 else object)
    refl_v = np.array([index[reflect_deg(q, False)] for q in cmds], dtype=np.int64)  # in a vertical line
    refl_h = np.array([index[reflect_deg(q, True)] for q in cmds], dtype=np.int64)  # in a horizontal line
    return Tables(kind, cmd, cmd_rad, cmd_sin, cmd_cos, cmd_int, den, refl_v, refl_h)


class Rows:
    """Struct of arrays for the active trajectories."""

    FIELDS = ("sid", "ci", "cj", "lx", "ly", "ex", "hk", "hr", "steps",
              "s_ci", "s_cj", "s_lx", "s_ly", "s_ex", "s_hk", "s_hr", "power", "lam")

    def __init__(self, **arrays):
        for f in self.FIELDS:
            setattr(self, f, arrays[f])

    def take(self, idx) -> "Rows":
        return Rows(**{f: getattr(self, f)[idx] for f in self.FIELDS})

    @staticmethod
    def concat(parts: list["Rows"]) -> "Rows":
        return Rows(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in Rows.FIELDS})

    def __len__(self) -> int:
        return len(self.sid)


def _near_line(v: np.ndarray, d: float) -> np.ndarray:
    """Within eps*d of a side line but not on it: the reference simulator decides (sim._to_line)."""
    g0 = np.abs(v)
    g1 = np.abs(v - d)
    return ((g0 != 0) & (g0 < _EPS * d)) | ((g1 != 0) & (g1 < _EPS * d))


def _straight_exit(d, x, y, s, c):
    """Vectorised straight exit: (ex, ey, side, odd) with side 0=W 1=E 2=S 3=N."""
    inf = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        tE = np.where(c > 0, (d - x) / c, inf)
        tW = np.where(c < 0, (0.0 - x) / c, inf)
        tN = np.where(s > 0, (d - y) / s, inf)
        tS = np.where(s < 0, (0.0 - y) / s, inf)
    T = np.stack([tW, tE, tS, tN])
    t = T.min(axis=0)
    side = T.argmin(axis=0)
    nbest = (T == t).sum(axis=0)
    t = np.where(t < 0, 0.0, t)
    ex = np.clip(x + t * c, 0.0, d)
    ey = np.clip(y + t * s, 0.0, d)
    # the coordinate along the exit side, within eps of a corner: the reference decides
    odd = (nbest > 1) | np.where(side <= 1, _near_line(ey, d), _near_line(ex, d))
    # along a grid line
    odd |= (c == 0) & ((x == 0.0) | (x == d))
    odd |= (s == 0) & ((y == 0.0) | (y == d))
    return ex, ey, side, odd


def _arc_exit(d, r, x, y, hr, sh, ch, sigma):
    """Vectorised first outward crossing of the turning circle: (alpha, side, odd, cx, cy)."""
    sg = sigma.astype(np.float64)
    cx = x - sg * r * sh
    cy = y + sg * r * ch
    n = len(x)
    A = np.full((4, n), np.inf)
    odd = np.zeros(n, dtype=bool)
    on = [x == 0.0, x == d, y == 0.0, y == d]  # W E S N
    # ordinary crossings
    with np.errstate(invalid="ignore"):
        kW = sg * (0.0 - cx) / r
        kE = sg * (d - cx) / r
        kS = sg * cy / r
        kN = sg * (cy - d) / r
        phW = PI - np.arcsin(kW)
        phE = np.arcsin(kE)
        phS = -np.arccos(kS)
        phN = np.arccos(kN)
    for idx, (k, ph) in enumerate(((kW, phW), (kE, phE), (kS, phS), (kN, phN))):
        graze = np.abs(np.abs(k) - 1) < _EPS  # (nearly) tangent: the reference simulator decides
        inside = (k < 1) & (k > -1) & ~graze
        a = _mod2pi(sg * (ph - hr))
        A[idx] = np.where(inside & ~on[idx], a, np.inf)
        odd |= graze & ~on[idx]
    # start point on a side line: tangent-chord angle
    vout = (-ch, ch, -sh, sh)
    aout = (sg * sh, -sg * sh, -sg * ch, sg * ch)
    # cosine of the velocity's angle from each side's low inward direction (sim._chord_angle)
    cus = (-sh, sh, ch, -ch)
    for idx in range(4):
        m = on[idx]
        if not m.any():
            continue
        vo, ao = vout[idx], aout[idx]
        immediate = (vo > 0) | ((vo == 0) & (ao > 0))
        tangent_in = (vo == 0) & ~(ao > 0)
        u = np.arccos(np.clip(cus[idx], -1.0, 1.0))
        chord = np.where(sigma > 0, 2 * (PI - u), 2 * u)
        a = np.where(immediate, 0.0, np.where(tangent_in, np.inf, chord))
        A[idx] = np.where(m, a, A[idx])
    amin = A.min(axis=0)
    side = A.argmin(axis=0)
    odd |= ((A == amin) & np.isfinite(A)).sum(axis=0) > 1
    return amin, side, odd, cx, cy


_OUT_DI = np.array([-1, 1, 0, 0])
_OUT_DJ = np.array([0, 0, -1, 1])


def step_rows(rows: Rows, tb: Tables, sc_tie: Tie, d: float, r: float, outside_obstacle: bool, max_steps: int):
    """Advance every row by one cell passage.  Returns (rows, codes)."""
    n = len(rows)
    cidx = tb.cmd[rows.ci + 1, rows.cj + 1]
    # --- choose the manoeuvre
    sigma = np.zeros(n, dtype=np.int8)
    amount = np.zeros(n)
    tie = np.zeros(n, dtype=bool)
    ex_rows = rows.ex
    if ex_rows.any():
        full, half = 360 * tb.den, 180 * tb.den
        e = (tb.cmd_int[cidx[ex_rows]] - tb.cmd_int[rows.hk[ex_rows]]) % full
        e = np.where(e > half, e - full, e)
        sigma[ex_rows] = np.where(e == half, 1, np.where(e > 0, 1, np.where(e < 0, -1, 0))).astype(np.int8)
        # same float as sim: float(Fraction(|e|, den)) * pi / 180
        amount[ex_rows] = np.where(e == half, PI, (np.abs(e) / tb.den) * PI / 180.0)
        tie[ex_rows] = e == half
    fl = ~ex_rows
    if fl.any():
        e = _mod2pi(tb.cmd_rad[cidx[fl]] - rows.hr[fl])
        e = np.where(e > PI, e - TWO_PI, e)
        t_ = e == PI
        sg = np.where(e > 0, 1, np.where(e < 0, -1, 0)).astype(np.int8)
        sigma[fl] = np.where(t_, 1, sg)
        amount[fl] = np.abs(e)
        tie[fl] = t_
        # too close to call in float64 (or a heading of exactly 0, the one number
        # that can meet a command exactly): the reference simulator decides
        near = (np.abs(e) < _EPS) | (np.abs(PI - np.abs(e)) < _EPS) | (rows.hr[fl] == 0.0)
        pre_odd = np.zeros(n, dtype=bool)
        pre_odd[np.nonzero(fl)[0][near]] = True
    else:
        pre_odd = np.zeros(n, dtype=bool)
    # ties: left / right / both (spawn the right-turn copy)
    if tie.any():
        if sc_tie is Tie.RIGHT:
            sigma[tie] = -1
        elif sc_tie is Tie.BOTH:
            tidx = np.nonzero(tie)[0]
            rows = Rows.concat([rows, rows.take(tidx)])
            cidx = np.concatenate([cidx, cidx[tidx]])
            sigma = np.concatenate([sigma, np.full(len(tidx), -1, dtype=np.int8)])
            amount = np.concatenate([amount, amount[tidx]])
            pre_odd = np.concatenate([pre_odd, pre_odd[tidx]])
            n = len(rows)
    # --- headings' sin/cos
    sh = np.empty(n)
    ch = np.empty(n)
    ex_rows = rows.ex
    sh[ex_rows] = tb.cmd_sin[rows.hk[ex_rows]]
    ch[ex_rows] = tb.cmd_cos[rows.hk[ex_rows]]
    fl = ~ex_rows
    sh[fl] = np.sin(rows.hr[fl])
    ch[fl] = np.cos(rows.hr[fl])

    new_x = np.empty(n)
    new_y = np.empty(n)
    new_side = np.empty(n, dtype=np.int64)
    new_ex = rows.ex.copy()
    new_hk = rows.hk.copy()
    new_hr = rows.hr.copy()
    odd = pre_odd.copy()

    st = sigma == 0
    if st.any():
        x_, y_, s_, o_ = _straight_exit(d, rows.lx[st], rows.ly[st], sh[st], ch[st])
        new_x[st], new_y[st], new_side[st] = x_, y_, s_
        odd[st] |= o_
    tu = ~st
    if tu.any():
        sg = sigma[tu]
        alpha, aside, aodd, cx, cy = _arc_exit(d, r, rows.lx[tu], rows.ly[tu], rows.hr[tu], sh[tu], ch[tu], sg)
        am = amount[tu]
        cpath = alpha < am
        sgf = sg.astype(np.float64)
        # A chord back through the entry line from an exact heading is decided
        # exactly (as in sim._cell_step): turned angle 2(180 - u) left, 2u right,
        # with u the heading from the side's low end; the exit heading is the
        # entry heading reflected in the line.
        lx_t, ly_t = rows.lx[tu], rows.ly[tu]
        on_aside = np.where(aside == 0, lx_t == 0.0, np.where(aside == 1, lx_t == d,
                            np.where(aside == 2, ly_t == 0.0, ly_t == d)))
        chord = rows.ex[tu] & on_aside & np.isfinite(alpha)
        chord_hk = np.zeros(len(sg), dtype=np.int64)
        if chord.any():
            full = 360 * tb.den
            h_int = tb.cmd_int[rows.hk[tu]]
            low = np.array([-90, 90, 0, 180], dtype=tb.cmd_int.dtype)[aside] * tb.den
            u = (h_int - low) % full
            a_int = np.where(sg > 0, 2 * (180 * tb.den - u), 2 * u)
            kc0 = tb.cmd[rows.ci[tu] + 1, rows.cj[tu] + 1]
            e = (tb.cmd_int[kc0] - h_int) % full
            amt_int = np.where(sg > 0, e, full - e)  # 180 degrees for a tie either way
            cpath = np.where(chord, a_int < amt_int, cpath)
            chord_hk = np.where(aside <= 1, tb.refl_v[rows.hk[tu]], tb.refl_h[rows.hk[tu]])
        # C paths
        phi = rows.hr[tu] + sgf * alpha
        with np.errstate(invalid="ignore"):
            cex = np.clip(cx + sgf * r * np.sin(phi), 0.0, d)
            cey = np.clip(cy - sgf * r * np.cos(phi), 0.0, d)
        aodd |= np.where(aside <= 1, _near_line(cey, d), _near_line(cex, d))
        cex = np.where(aside == 0, 0.0, np.where(aside == 1, d, cex))
        cey = np.where(aside == 2, 0.0, np.where(aside == 3, d, cey))
        # CS paths: exact command heading from the completion point
        kc = tb.cmd[rows.ci[tu] + 1, rows.cj[tu] + 1]
        sc_, cc_ = tb.cmd_sin[kc], tb.cmd_cos[kc]
        wx = np.clip(cx + sgf * r * sc_, 0.0, d)
        wy = np.clip(cy - sgf * r * cc_, 0.0, d)
        sx, sy, sside, sodd = _straight_exit(d, wx, wy, sc_, cc_)
        sodd |= _near_line(wx, d) | _near_line(wy, d)
        tx = np.where(cpath, cex, sx)
        ty = np.where(cpath, cey, sy)
        tside = np.where(cpath, aside, sside)
        todd = np.where(cpath, aodd, sodd | aodd)
        # a turn that ends (nearly) on the border: the reference simulator decides
        todd |= (np.abs(alpha - am) <= _EPS * (1 + am)) & ~chord
        new_x[tu], new_y[tu], new_side[tu] = tx, ty, tside
        odd[tu] |= todd
        ex_new = ~cpath
        chord_c = chord & cpath
        sub_ex = ex_new | chord_c
        sub_hk = np.where(ex_new, kc, np.where(chord_c, chord_hk, new_hk[tu]))
        sub_hr = np.where(ex_new, tb.cmd_rad[kc], np.where(chord_c, tb.cmd_rad[chord_hk], _mod2pi(phi)))
        new_ex[tu], new_hk[tu], new_hr[tu] = sub_ex, sub_hk, sub_hr
    # snap onto the exit line; a corner after snapping is a vertex: not handled here
    new_x = np.where(new_side == 0, 0.0, np.where(new_side == 1, d, new_x))
    new_y = np.where(new_side == 2, 0.0, np.where(new_side == 3, d, new_y))
    on_x = (new_x == 0.0) | (new_x == d)
    on_y = (new_y == 0.0) | (new_y == d)
    odd |= on_x & on_y

    codes = np.zeros(n, dtype=np.int8)
    codes[odd] = FALLBACK
    # move to the neighbour
    ni = rows.ci + _OUT_DI[new_side]
    nj = rows.cj + _OUT_DJ[new_side]
    lx = np.where(new_side == 0, d, np.where(new_side == 1, 0.0, new_x))
    ly = np.where(new_side == 2, d, np.where(new_side == 3, 0.0, new_y))
    k = tb.kind[ni + 1, nj + 1]
    ok = codes == ACTIVE
    codes[ok & (k == _K_OBST)] = OBSTACLE
    codes[ok & (k == _K_GOAL)] = GOAL
    codes[ok & (k == _K_OUT)] = OBSTACLE if outside_obstacle else EXIT
    rows.ci, rows.cj, rows.lx, rows.ly = ni.astype(rows.ci.dtype), nj.astype(rows.cj.dtype), lx, ly
    rows.ex, rows.hk, rows.hr = new_ex, new_hk, new_hr
    rows.steps = rows.steps + 1
    # loop detection (Brent): compare with the saved state, then maybe save
    act = codes == ACTIVE
    same = (
        (rows.ci == rows.s_ci) & (rows.cj == rows.s_cj) & (rows.lx == rows.s_lx) & (rows.ly == rows.s_ly)
        & (rows.ex == rows.s_ex)
        & np.where(rows.ex, rows.hk == rows.s_hk, rows.hr == rows.s_hr)
    )
    codes[act & same] = LOOP
    codes[(codes == ACTIVE) & (rows.steps >= max_steps)] = BUDGET
    rows.lam = rows.lam + 1
    save = rows.lam >= rows.power
    if save.any():
        for f in ("ci", "cj", "lx", "ly", "ex", "hk", "hr"):
            getattr(rows, "s_" + f)[save] = getattr(rows, f)[save]
        rows.power = np.where(save, rows.power * 2, rows.power)
        rows.lam = np.where(save, 0, rows.lam)
    return rows, codes


def run(
    scenario: Scenario,
    cells_i: np.ndarray,
    cells_j: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    *,
    max_steps: int = 10_000,
    max_branches: int = 64,
    tables: Tables | None = None,
) -> np.ndarray:
    """Outcome code for each start ``(x, y, θ)`` (global metres, radians) in cell ``(i, j)``.

    Returns an int8 array of codes ``OBSTACLE``, ``GOAL``, ``EXIT``, ``LOOP``
    or ``BUDGET`` (see :data:`CODES`); under ``tie="both"`` a start is
    ``OBSTACLE`` if any continuation is.  A start whose continuations would
    exceed ``max_branches`` is ``BUDGET``.  Starts that meet a measure-zero
    event are re-run with the reference simulator :func:`vfexact.sim.simulate`.
    """
    tb = tables if tables is not None else cell_tables(scenario)
    d = float(scenario.d)
    r = float(scenario.r)
    n0 = len(x)
    lx = x - cells_i * d
    ly = y - cells_j * d
    hr = _mod2pi(np.asarray(theta, dtype=np.float64))
    result = np.zeros(n0, dtype=np.int8)
    branches = np.ones(n0, dtype=np.int64)
    fallback = np.zeros(n0, dtype=bool)
    # starts on a grid line (or outside their cell) are left to the reference simulator
    bad_start = (lx <= 0.0) | (lx >= d) | (ly <= 0.0) | (ly >= d)
    fallback |= bad_start
    live = np.nonzero(~bad_start)[0]
    z = np.zeros(len(live))
    zi = np.zeros(len(live), dtype=np.int64)
    rows = Rows(
        sid=live, ci=cells_i[live].astype(np.int64), cj=cells_j[live].astype(np.int64),
        lx=lx[live], ly=ly[live], ex=np.zeros(len(live), dtype=bool), hk=zi.copy(), hr=hr[live],
        steps=zi.copy(), s_ci=np.full(len(live), -10, dtype=np.int64), s_cj=zi.copy(), s_lx=z.copy(),
        s_ly=z.copy(), s_ex=np.zeros(len(live), dtype=bool), s_hk=zi.copy(), s_hr=z.copy(),
        power=np.ones(len(live), dtype=np.int64), lam=zi.copy(),
    )
    outside_obstacle = scenario.outside is Outside.OBSTACLE
    # worst-outcome precedence for merging continuations
    rank = _RANK
    while len(rows):
        n_before = len(rows)
        rows, codes = step_rows(rows, tb, scenario.tie, d, r, outside_obstacle, max_steps)
        if len(rows) > n_before:  # tie copies
            np.add.at(branches, rows.sid[n_before:], 1)
        done = codes != ACTIVE
        if done.any():
            sid = rows.sid[done]
            c = codes[done]
            fb = c == FALLBACK
            fallback[sid[fb]] = True
            ok = ~fb
            _merge(result, sid[ok], c[ok], rank)
        keep = ~done
        over = branches[rows.sid] > max_branches
        if over.any():
            _merge(result, rows.sid[over & keep], np.full((over & keep).sum(), BUDGET, dtype=np.int8), rank)
            keep &= ~over
        # rows of starts already known unsafe need no more work
        keep &= result[rows.sid] != OBSTACLE
        # starts handed to the reference simulator need no more work here either
        keep &= ~fallback[rows.sid]
        rows = rows.take(np.nonzero(keep)[0])
    # reference simulator for measure-zero events (unless already unsafe)
    todo = np.nonzero(fallback & (result != OBSTACLE))[0]
    for s in todo:
        res = simulate(scenario, float(x[s]), float(y[s]), float(theta[s]), max_steps=max_steps)
        result[s] = _CODE_OF[res.outcome]
    return result


_RANK = np.array([99, 0, 4, 3, 2, 1, 99])  # by code: lower is worse (obstacle, budget, loop, exit, goal)


def _merge(result: np.ndarray, sid: np.ndarray, codes: np.ndarray, rank: np.ndarray) -> None:
    """result[sid] = worst(result[sid], codes), correct with repeated sids."""
    if len(sid) == 0:
        return
    order = np.lexsort((rank[codes], sid))
    sid_s, c_s = sid[order], codes[order]
    first = np.ones(len(sid_s), dtype=bool)
    first[1:] = sid_s[1:] != sid_s[:-1]
    us, uc = sid_s[first], c_s[first]
    cur = result[us]
    upd = rank[uc] < rank[cur]
    result[us[upd]] = uc[upd]
