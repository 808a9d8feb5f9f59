"""Cross-check of the closed-form simulator against an independent fixed-step integrator.

The integrator below shares no code with ``vfexact.sim``: it reads only the
:class:`~vfexact.scenario.Scenario` (cell kinds, exact headings, ``d``, ``r``,
``tie``, ``outside``).  It works in cell units (``d = 1``) on the state
``(x, y, θ)`` and advances every sample by steps of arc length ``h``:

* at the start of a step it finds the cell containing the point;
  a point in a (closed) obstacle cell, or on/over the map edge under
  ``outside="obstacle"``, has reached the obstacle; a point in a goal cell is
  safe; a point beyond the edge under ``outside="exit"`` has left the map;
* in a free cell it computes ``e = wrap(θc − θ)`` in ``(−π, π]`` and turns
  left (``e > 0``) or right (``e < 0``) along an exact circular arc of radius
  ``r`` for the whole step, or -- when ``|e|`` is at most the step's turn
  ``h / r`` -- turns by ``|e|``, snaps ``θ`` to ``θc`` and flies the rest of
  the step straight ("turn until θ = θc, then straight");
* a sample that has not ended after a length budget (``3 nx ny + 20`` cells)
  is *undecided* (``budget``); it never counts as safe or unsafe.

Within one cell, consecutive steps are exact arc-then-straight pieces, so a
stretch of ``m`` steps that provably stays in the same cell (the point is
farther than ``m h`` from every side) is taken in one go: the cell look-ups
it skips could only have returned the same cell.  This changes the running
time, not the integrator: look-ups still happen only at multiples of ``h``,
and the command of a newly entered cell still applies from the first step
that starts in it (a lag of up to one step at every border).

**Exact ties.**  A fixed-step float integrator cannot by itself follow the
model at a heading error of exactly 180 degrees: a CS path that completed its
turn in cell A carries the heading ``θc(A)`` exactly, and in a neighbour B with
``θc(B) = θc(A) + 180°`` the float error comes out as ``±π`` up to rounding,
so the turn direction would be decided by rounding noise -- on a set of
positive measure.  So the integrator tracks, per sample, *which cell's exact
command its heading equals* (set when a turn completes by snapping, cleared by
any partial turn), and in a new cell decides the error 0 / 180 degrees with
exact integer arithmetic on the scenario's exact headings (all headings scaled
by a common denominator).  At a tie it applies the scenario's ``tie`` rule;
under ``tie="both"`` the sample branches into a left and a right copy, and the
sample's outcome is the worst over its branches (obstacle, then undecided,
then exit, then goal -- the model's "unsafe if either continuation is").  A
sample that would need more than ``MAX_BRANCHES`` branches is undecided.  So
``tie="both"`` scenarios *are* compared, not excluded.  A start heading is a
random float, never an exact tie.

**Comparison.**  Over random scenarios from :mod:`vfexact.fields` (3x3 to 8x8,
``r/d`` in [0.3, 5], every tie and outside rule) we draw uniform random
configurations in free cells, run both, and compare outcomes where the
integrator decided.  Agreement means the same outcome class: obstacle vs not,
and exit vs goal when both are safe (a simulator ``loop`` is safe; the
integrator cannot decide a loop, so it reports ``budget`` there, which is not
counted).  The agreement must be at least 99.9%, and **every** disagreement
must have an explanation that the test checks, tried in this order:

``near_tie``
    the simulator's trajectory enters a cell with a *float* heading whose error
    is within ``K_TIE`` steps' turn of 180 degrees: the integrator's lag of up
    to one step at the border can flip the turn direction;
``turn_ends_near_border``
    a turn on the simulator's path completes within ``K_POS`` step lengths of
    the border it leaves by (a CS piece with a straight part shorter than
    that, or a C piece that would have completed its turn that soon after the
    border): whether the heading arrives in the next cell *exactly* equal to
    the command -- which decides an exact tie, or closes an exact loop, such
    as chattering along a border or a circle closing on a border -- then
    depends on less than the integrator's lag;
``near_miss``
    the simulator's path passes within ``K_POS`` step lengths of the set where
    the integrator's outcome happens (obstacle cells and, under
    ``outside="obstacle"``, the map edge; goal cells; the map edge under
    ``"exit"``), or the integrator's path (traced at every step) passes within
    ``K_POS`` step lengths of the set where the simulator's outcome happens: a
    graze or a corner cut that one of them makes and the other just misses;
``sensitive``
    the simulator itself, restarted from one of a fixed set of perturbations of
    the configuration by at most ``K_POS`` step lengths in position and
    ``K_POS`` steps' turn in heading, gives the integrator's outcome: the sample
    lies within a few step lengths of the boundary between the outcomes;
``finer_step``
    the integrator with a 10x smaller step agrees with the simulator.

Before any of these, :func:`hidden_exact_tie` checks (at 60 digits) whether
the simulator met an *exact* tie with a heading it only knows as a number and
turned without the tie rule; such a disagreement is a simulator error, and it
is never explained away.  (The integrator cannot detect such ties either: it
only knows exact headings after a completed turn, so where the simulator
*does* follow the rule there, a disagreement is a ``near_tie``.)

A disagreement with none of these fails the test.  The measured agreement is
printed and recorded with ``record_property``.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pytest

from vfexact import fields
from vfexact.scenario import CellKind, Outside, Scenario, Tie
from vfexact.sim import Outcome, simulate

OBST, BUDGET, EXIT, GOAL, LOOP = 0, 1, 2, 3, 4
NAMES = {OBST: "obstacle", BUDGET: "budget", EXIT: "exit", GOAL: "goal", LOOP: "loop"}
_SIM_CODE = {
    Outcome.OBSTACLE: OBST,
    Outcome.BUDGET: BUDGET,
    Outcome.EXIT: EXIT,
    Outcome.GOAL: GOAL,
    Outcome.LOOP: LOOP,
}

STEPS_PER_CELL = 2000  # h = d / 2000
MAX_BRANCHES = 64
K_POS = 5  # explanation radius, in integrator step lengths
K_TIE = 5  # near-tie band, in integrator steps' turn
SIM_MAX_STEPS = 20_000
TWO_PI = 2.0 * math.pi

_TIE_CODE = {Tie.LEFT: 1, Tie.RIGHT: -1, Tie.BOTH: 0}


# ---------------------------------------------------------------------------
# the independent integrator
# ---------------------------------------------------------------------------


@dataclass
class Tables:
    """Flat per-cell and per-scenario arrays for a batch of scenarios (cell units)."""

    scenarios: list
    off: np.ndarray  # first flat cell index of each scenario
    nx: np.ndarray
    ny: np.ndarray
    rr: np.ndarray  # r / d
    tie: np.ndarray  # +1 left, -1 right, 0 both
    out_obst: np.ndarray  # outside == "obstacle"
    budget: np.ndarray  # length budget, cells
    kind: np.ndarray  # per cell: 0 free, 1 obstacle, 2 goal
    thc: np.ndarray  # per cell: float radians of the command (0 if not free)
    thi: np.ndarray  # per cell: exact command as an integer number of 1/den degrees
    full: int  # 360 * den
    half: int  # 180 * den


def build_tables(scenarios: list[Scenario]) -> Tables:
    den = 1
    for sc in scenarios:
        for (i, j) in sc.free_cells():
            den = math.lcm(den, sc.heading(i, j).denominator)
    off, kind, thc, thi = [], [], [], []
    n = 0
    for sc in scenarios:
        off.append(n)
        for j in range(sc.ny):
            for i in range(sc.nx):
                k = sc.kind(i, j)
                if k is CellKind.FREE:
                    q = Fraction(sc.heading(i, j)) % 360
                    kind.append(0)
                    thc.append(float(q) / 180.0 * math.pi)
                    scaled = q * den
                    assert scaled.denominator == 1
                    thi.append(int(scaled))
                else:
                    kind.append(1 if k is CellKind.OBSTACLE else 2)
                    thc.append(0.0)
                    thi.append(-1)
                n += 1
    return Tables(
        scenarios=list(scenarios),
        off=np.array(off, dtype=np.int64),
        nx=np.array([sc.nx for sc in scenarios], dtype=np.int64),
        ny=np.array([sc.ny for sc in scenarios], dtype=np.int64),
        rr=np.array([float(sc.r / sc.d) for sc in scenarios]),
        tie=np.array([_TIE_CODE[sc.tie] for sc in scenarios], dtype=np.int64),
        out_obst=np.array([sc.outside is Outside.OBSTACLE for sc in scenarios]),
        budget=np.array([float(3 * sc.nx * sc.ny + 20) for sc in scenarios]),
        kind=np.array(kind, dtype=np.int8),
        thc=np.array(thc),
        thi=np.array(thi, dtype=np.int64),
        full=360 * den,
        half=180 * den,
    )


def integrate(
    tab: Tables,
    sid,
    x,
    y,
    th,
    h: float,
    max_branches: int = MAX_BRANCHES,
    budget=None,
    trace=None,
    max_stride: float = math.inf,
) -> np.ndarray:
    """Outcome codes (OBST, BUDGET, EXIT, GOAL) of samples, positions in cell units.

    ``budget`` (cells of path length, per sample) overrides the scenarios'
    budgets; ``trace``, a list, receives ``(x, y, θ, cell)`` of the first
    row at every look-up; ``max_stride`` caps the number of fixed steps taken
    in one go (1 gives a look-up at every step, for dense traces).
    """
    n0 = len(sid)
    res = np.full(n0, 99, dtype=np.int64)
    nbr = np.ones(n0, dtype=np.int64)
    sid = np.asarray(sid, dtype=np.int64).copy()
    par = np.arange(n0, dtype=np.int64)
    x = np.asarray(x, dtype=float).copy()
    y = np.asarray(y, dtype=float).copy()
    th = np.asarray(th, dtype=float).copy()
    snap = np.full(n0, -1, dtype=np.int64)  # cell whose exact command the heading equals
    ln = np.zeros(n0)
    lim = tab.budget[sid] if budget is None else np.broadcast_to(np.asarray(budget, dtype=float), (n0,)).copy()
    pi = math.pi
    while len(sid):
        nxs, nys = tab.nx[sid], tab.ny[sid]
        nxf, nyf = nxs.astype(float), nys.astype(float)
        oo = tab.out_obst[sid]
        on_edge = (x <= 0.0) | (x >= nxf) | (y <= 0.0) | (y >= nyf)
        beyond = (x < 0.0) | (x > nxf) | (y < 0.0) | (y > nyf)
        i = np.clip(np.floor(x).astype(np.int64), 0, nxs - 1)
        j = np.clip(np.floor(y).astype(np.int64), 0, nys - 1)
        cell = tab.off[sid] + j * nxs + i
        k = tab.kind[cell]
        code = np.full(len(sid), -1, dtype=np.int64)
        code[k == 2] = GOAL
        code[k == 1] = OBST
        code[beyond & ~oo] = EXIT
        code[on_edge & oo] = OBST
        code[(code < 0) & (ln > lim[par])] = BUDGET
        done = code >= 0
        if done.any():
            np.minimum.at(res, par[done], code[done])
        keep = ~done & (res[par] != OBST)
        if not keep.all():
            sid, par, x, y, th, snap, ln, cell = (
                a[keep] for a in (sid, par, x, y, th, snap, ln, cell)
            )
            if not len(sid):
                break
        if trace is not None and par[0] == 0:
            trace.append((float(x[0]), float(y[0]), float(th[0]), int(cell[0] - tab.off[sid[0]])))
        thc = tab.thc[cell]
        e = np.remainder(thc - th + pi, TWO_PI) - pi
        e[e <= -pi] = pi
        sn = snap >= 0
        if sn.any():
            dint = np.remainder(tab.thi[cell] - tab.thi[np.where(sn, snap, cell)], tab.full)
            e[sn & (dint == 0)] = 0.0
            tie = sn & (dint == tab.half)
            if tie.any():
                rule = tab.tie[sid]
                e[tie & (rule == 1)] = pi
                e[tie & (rule == -1)] = -pi
                both = np.nonzero(tie & (rule == 0))[0]
                if len(both):
                    e[both] = pi
                    ps = par[both]
                    ok = nbr[ps] < max_branches
                    capped = ps[~ok]
                    if len(capped):
                        np.minimum.at(res, capped, BUDGET)
                    both = both[ok]
                    np.add.at(nbr, par[both], 1)
                    sid, par, x, y, th, snap, ln, cell, thc = (
                        np.concatenate([a, a[both]]) for a in (sid, par, x, y, th, snap, ln, cell, thc)
                    )
                    e = np.concatenate([e, np.full(len(both), -pi)])
                    sn = snap >= 0
        # Skip the look-ups that cannot change anything: a point at distance
        # `margin` from every side of its cell stays in that cell for any path
        # shorter than `margin`, so m < margin / h fixed steps in a row see the
        # same cell and command, and together they are one arc-then-straight
        # piece of length m*h.  This is the fixed-step integrator, unchanged,
        # with its constant-cell stretches taken in one go.
        fx, fy = x - np.floor(x), y - np.floor(y)
        margin = np.minimum(np.minimum(fx, 1.0 - fx), np.minimum(fy, 1.0 - fy))
        m = np.minimum(np.maximum(np.ceil(margin / h) - 1.0, 1.0), max_stride)
        L = m * h
        rr = tab.rr[sid]
        tmax = L / rr
        a = np.abs(e)
        sg = np.sign(e)
        full = a > tmax
        part = ~full & (a > 0.0)
        straight = a == 0.0
        # the whole stretch on the arc
        if full.any():
            t0 = th[full]
            s = sg[full]
            R = rr[full]
            t1 = t0 + s * tmax[full]
            x[full] += s * R * (np.sin(t1) - np.sin(t0))
            y[full] -= s * R * (np.cos(t1) - np.cos(t0))
            th[full] = np.remainder(t1, TWO_PI)
            snap[full] = -1
        # finish the turn, snap to the command, fly the rest straight
        if part.any():
            t0 = th[part]
            s = sg[part]
            R = rr[part]
            aa = a[part]
            t1 = t0 + s * aa
            tc = thc[part]
            rest = L[part] - aa * R
            x[part] += s * R * (np.sin(t1) - np.sin(t0)) + rest * np.cos(tc)
            y[part] -= s * R * (np.cos(t1) - np.cos(t0)) - rest * np.sin(tc)
            th[part] = tc
            snap[part] = cell[part]
        if straight.any():
            x[straight] += L[straight] * np.cos(th[straight])
            y[straight] += L[straight] * np.sin(th[straight])
            snap[straight & sn] = cell[straight & sn]
        ln += L
    return res


# ---------------------------------------------------------------------------
# explanations of disagreements (using the simulator's own trajectory)
# ---------------------------------------------------------------------------


def _path_points(res, d: float, r: float, spacing: float) -> np.ndarray:
    """Points along the simulator's trajectory (cell units), at most ``spacing`` apart."""
    pts = []
    for p in res.pieces:
        x0, y0, t0 = (float(v) for v in p.start)
        if p.sigma != 0 and p.center is not None:
            cx, cy = float(p.center[0]), float(p.center[1])
            turn = float(p.turn)
            m = max(2, int(math.ceil(turn * r / spacing)) + 1)
            phi = t0 + p.sigma * turn * np.linspace(0.0, 1.0, m)
            pts.append(np.column_stack([cx + p.sigma * r * np.sin(phi), cy - p.sigma * r * np.cos(phi)]))
            if p.switch is not None:
                sx, sy = float(p.switch[0]), float(p.switch[1])
            else:
                continue
        else:
            sx, sy = x0, y0
        ex, ey = float(p.end[0]), float(p.end[1])
        m = max(2, int(math.ceil(math.hypot(ex - sx, ey - sy) / spacing)) + 1)
        u = np.linspace(0.0, 1.0, m)
        pts.append(np.column_stack([sx + (ex - sx) * u, sy + (ey - sy) * u]))
    if not pts:
        return np.zeros((0, 2))
    return np.concatenate(pts) / d


def _cells_distance(sc: Scenario, pts: np.ndarray, kind: CellKind) -> np.ndarray:
    """Distance (cell units) of each point to the closed cells of ``kind`` (0 inside)."""
    best = np.full(len(pts), np.inf)
    px, py = pts[:, 0], pts[:, 1]
    for (i, j) in sc.cells():
        if sc.kind(i, j) is kind:
            dx = np.maximum(np.maximum(i - px, px - (i + 1)), 0.0)
            dy = np.maximum(np.maximum(j - py, py - (j + 1)), 0.0)
            best = np.minimum(best, np.hypot(dx, dy))
    return best


def region_distance(sc: Scenario, pts: np.ndarray, code: int) -> float:
    """Least distance (cell units) from the points to the set where outcome ``code`` happens.

    OBST: the closed obstacle cells, and the map edge under ``outside="obstacle"``;
    GOAL: the goal cells; EXIT: the map edge under ``outside="exit"``.  Infinite
    when the scenario has no such set (or for other codes).
    """
    if len(pts) == 0:
        return math.inf
    px, py = pts[:, 0], pts[:, 1]
    edge = np.maximum(np.minimum(np.minimum(px, sc.nx - px), np.minimum(py, sc.ny - py)), 0.0)
    if code == OBST:
        dist = _cells_distance(sc, pts, CellKind.OBSTACLE)
        if sc.outside is Outside.OBSTACLE:
            dist = np.minimum(dist, edge)
    elif code == GOAL:
        dist = _cells_distance(sc, pts, CellKind.GOAL)
    elif code == EXIT and sc.outside is Outside.EXIT:
        dist = edge
    else:
        return math.inf
    return float(dist.min())


def integrator_path(tab: Tables, s: int, x: float, y: float, th: float, h: float) -> np.ndarray:
    """The integrator's path (cell units) at every fixed step, for one sample."""
    tr: list = []
    integrate(tab, np.array([s]), np.array([x]), np.array([y]), np.array([th]), h, trace=tr, max_stride=1)
    return np.array([(p[0], p[1]) for p in tr]).reshape(-1, 2)


def _near_tie(sc: Scenario, res, tol: float) -> bool:
    """Does the simulator enter a cell with an error within ``tol`` of 180 degrees
    that the integrator cannot know exactly?

    The integrator knows a heading exactly only after a completed turn (or
    from an exact start).  The simulator also recognises exact headings
    reached by partial turns (symmetric arcs, chords back through a side);
    those count here like numeric ones.
    """
    prev = None
    for p in res.pieces:
        known = p.start_exact is not None and (prev is None or prev.kind in ("S", "LS", "RS"))
        prev = p
        if known:
            continue  # exact headings the integrator also has are decided exactly by both
        q = sc.heading(*p.cell)
        e = math.remainder(float(q) / 180.0 * math.pi - float(p.start[2]), TWO_PI)
        if abs(e) >= math.pi - tol:
            return True
    return False


def _turn_ends_near_border(sc: Scenario, res, h: float) -> bool:
    """Does a turn on the simulator's path end within K_POS steps of a border?

    Either a CS piece whose straight part is shorter than ``K_POS`` steps, or
    a C piece that leaves its cell less than ``K_POS`` steps' turn before its
    turn would have completed.  Whether the heading arrives in the next cell
    exactly equal to the command (and so decides a tie, or closes a loop)
    then depends on less than the integrator's lag.
    """
    d, r = float(sc.d), float(sc.r)
    for p in res.pieces:
        if p.switch is not None:
            sl = math.hypot(float(p.end[0]) - float(p.switch[0]), float(p.end[1]) - float(p.switch[1]))
            if sl <= K_POS * h * d:
                return True
        elif p.sigma != 0:
            q = sc.heading(*p.cell)
            left = abs(math.remainder(float(q) / 180.0 * math.pi - float(p.end[2]), TWO_PI))
            if left * r <= K_POS * h * d:
                return True
    return False


_PERTURB = np.array(
    [(dx, dy, dt) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dt in (-1, 0, 1) if (dx, dy, dt) != (0, 0, 0)],
    dtype=float,
)


def _sensitive(sc: Scenario, x: float, y: float, th: float, target: int, h: float) -> bool:
    """Does a restart within K_POS steps (position and turn) give the integrator's outcome?"""
    d, rr = float(sc.d), float(sc.r / sc.d)
    for scale in (0.2, 1.0):
        for dx, dy, dt in _PERTURB:
            xp = (x + scale * K_POS * h * dx) * d
            yp = (y + scale * K_POS * h * dy) * d
            if not (0.0 <= xp <= sc.nx * d and 0.0 <= yp <= sc.ny * d):
                continue
            tp = th + scale * K_POS * h / rr * dt
            code = _SIM_CODE[simulate(sc, xp, yp, tp, max_steps=SIM_MAX_STEPS).outcome]
            if code == target:
                return True
    return False


def hidden_exact_tie(sc: Scenario, x: float, y: float, th: float, res=None) -> str | None:
    """Does the simulator decide an exact tie by a rounding error instead of the tie rule?

    A heading known only as a number (after a partial turn) can still be
    *exactly* opposite to the next command: a half circle whose centre lies on
    a border, or an S-curve of two mirrored arcs over equal heights, returns to
    exactly its starting heading, on a set of starts of positive measure.  The
    model then has a tie, which must follow the ``tie`` rule (under ``"both"``
    both continuations count).

    Re-runs the simulator at 60 digits and finds the first cell entry with a
    numeric heading whose error is 180 degrees to within 1e-40 (an exact tie,
    beyond any rounding).  If the float64 run ``res`` enters the same cell at
    the same step, its turn there is checked against the rule: a turn against
    ``"left"``/``"right"``, or a single turn under ``"both"``, is reported
    (a description is returned); else ``None``.
    """
    import mpmath

    d = float(sc.d)
    if res is None:
        res = simulate(sc, x * d, y * d, th, max_steps=SIM_MAX_STEPS)
    hi = simulate(sc, x * d, y * d, th, digits=60, max_steps=SIM_MAX_STEPS)
    with mpmath.workdps(60):
        for k, p in enumerate(hi.pieces):
            if p.start_exact is not None:
                continue
            q = sc.heading(*p.cell)
            e = mpmath.fmod(mpmath.mpf(q.numerator) / q.denominator * mpmath.pi / 180 - p.start[2], 2 * mpmath.pi)
            if abs(abs(e) - mpmath.pi) >= mpmath.mpf(10) ** -40:
                continue
            if k >= len(res.pieces) or res.pieces[k].cell != p.cell:
                return None
            sigma = res.pieces[k].sigma
            rule = _TIE_CODE[sc.tie]
            if rule == 0 or sigma != rule:
                turn = {1: "left", -1: "right", 0: "straight"}[sigma]
                return (
                    f"exact tie entering cell {p.cell} (command {q} deg, heading {(q + 180) % 360} deg "
                    f"to 1e-40) turned {turn} under tie={sc.tie.value!r}"
                )
            return None
    return None


def explain(tab: Tables, s: int, x: float, y: float, th: float, res, int_code: int, h: float) -> str | None:
    """The first explanation (see the module docstring) that holds for a disagreement, or None.

    ``finer_step`` is tried by the caller, for all remaining disagreements at once.
    """
    sc = tab.scenarios[s]
    d, rr = float(sc.d), float(sc.r / sc.d)
    sim_code = _SIM_CODE[res.outcome]
    if hidden_exact_tie(sc, x, y, th, res) is not None:
        return None  # a simulator error (see hidden_exact_tie), not an explanation
    if _near_tie(sc, res, K_TIE * h / rr):
        return "near_tie"
    if _turn_ends_near_border(sc, res, h):
        return "turn_ends_near_border"
    # a near miss: the simulator's path nearly got the integrator's outcome, or
    # the integrator's path nearly got the simulator's
    sim_pts = _path_points(res, d, float(sc.r), h * d / 4)
    if region_distance(sc, sim_pts, int_code) <= K_POS * h:
        return "near_miss"
    if sim_code in (OBST, GOAL, EXIT):
        if region_distance(sc, integrator_path(tab, s, x, y, th, h), sim_code) <= K_POS * h:
            return "near_miss"
    if _sensitive(sc, x, y, th, int_code, h):
        return "sensitive"
    return None


# ---------------------------------------------------------------------------
# the campaign
# ---------------------------------------------------------------------------


def _draw(seed: int, n_scenarios: int, per_scenario: int):
    rng = np.random.default_rng(seed)
    scenarios = [fields.random_scenario(rng, min_size=3, max_size=8) for _ in range(n_scenarios)]
    sid, xs, ys, ths = [], [], [], []
    for s, sc in enumerate(scenarios):
        free = sc.free_cells()
        picks = rng.integers(len(free), size=per_scenario)
        for p in picks:
            i, j = free[int(p)]
            sid.append(s)
            xs.append(i + rng.random())
            ys.append(j + rng.random())
            ths.append(rng.uniform(0.0, TWO_PI))
    return scenarios, np.array(sid), np.array(xs), np.array(ys), np.array(ths)


def run_campaign(seed: int, n_scenarios: int, per_scenario: int):
    scenarios, sid, xs, ys, ths = _draw(seed, n_scenarios, per_scenario)
    tab = build_tables(scenarios)
    h = 1.0 / STEPS_PER_CELL
    int_codes = integrate(tab, sid, xs, ys, ths, h)
    sim_res = []
    for s, x, y, t in zip(sid, xs, ys, ths):
        sc = scenarios[s]
        d = float(sc.d)
        sim_res.append(simulate(sc, x * d, y * d, t, max_steps=SIM_MAX_STEPS))
    sim_codes = np.array([_SIM_CODE[r.outcome] for r in sim_res])
    decided = np.isin(int_codes, (OBST, EXIT, GOAL))
    agree = decided & (sim_codes == int_codes)
    bad = np.nonzero(decided & ~agree)[0]

    # explanations, cheapest first; the finer-step integrator runs once for all remaining
    explained: dict[int, str] = {}
    remaining = []
    for k in bad:
        why = explain(tab, int(sid[k]), xs[k], ys[k], ths[k], sim_res[k], int(int_codes[k]), h)
        if why:
            explained[k] = why
        else:
            remaining.append(k)
    sim_errors = {
        k: why
        for k in remaining
        if (why := hidden_exact_tie(scenarios[sid[k]], xs[k], ys[k], ths[k], sim_res[k])) is not None
    }
    remaining = [k for k in remaining if k not in sim_errors]
    if remaining:
        idx = np.array(remaining)
        fine = integrate(tab, sid[idx], xs[idx], ys[idx], ths[idx], h / 10)
        for k, f in zip(remaining, fine):
            if f == sim_codes[k]:
                explained[k] = "finer_step"
    unexplained = [k for k in bad if k not in explained]

    # all samples (agreeing or not) whose simulator path meets a numeric heading
    # at 180 degrees to 1e-9: how many of them are exact ties decided against the rule
    tie_errors_all = 0
    for k, res in enumerate(sim_res):
        sc = scenarios[sid[k]]
        for p in res.pieces:
            if p.start_exact is None:
                q = sc.heading(*p.cell)
                e = math.remainder(float(q) / 180.0 * math.pi - float(p.start[2]), TWO_PI)
                if abs(abs(e) - math.pi) < 1e-9:
                    tie_errors_all += hidden_exact_tie(sc, xs[k], ys[k], ths[k], res) is not None
                    break

    n_dec = int(decided.sum())
    summary = {
        "samples": len(sid),
        "scenarios": n_scenarios,
        "integrator_decided": n_dec,
        "agree": int(agree.sum()),
        "agreement": float(agree.sum()) / max(n_dec, 1),
        "safety_agreement": float((decided & ((sim_codes == OBST) == (int_codes == OBST))).sum())
        / max(n_dec, 1),
        "disagreements": len(bad),
        "classes": Counter(explained.values()),
        "sim_exact_tie_errors": len(sim_errors),
        "sim_exact_tie_errors_all_samples": tie_errors_all,
        "pairs": Counter((NAMES[int(sim_codes[k])], NAMES[int(int_codes[k])]) for k in bad),
        "undecided": Counter(NAMES[int(c)] for c in sim_codes[~decided]),
        "sim_outcomes": Counter(NAMES[int(c)] for c in sim_codes),
        "ties_in_scenarios": Counter(sc.tie.value for sc in scenarios),
    }
    details = [
        (
            scenarios[sid[k]].name,
            float(xs[k] * float(scenarios[sid[k]].d)),
            float(ys[k] * float(scenarios[sid[k]].d)),
            float(ths[k]),
            NAMES[int(sim_codes[k])],
            NAMES[int(int_codes[k])],
            sim_errors.get(k, "no explanation"),
        )
        for k in unexplained
    ]
    return summary, details


def _report(summary, details, record_property):
    line = (
        f"crosscheck: {summary['agree']}/{summary['integrator_decided']} agree "
        f"({100 * summary['agreement']:.3f}%) over {summary['samples']} samples in "
        f"{summary['scenarios']} scenarios; safety agreement {100 * summary['safety_agreement']:.3f}%; "
        f"disagreements {summary['disagreements']} explained {dict(summary['classes'])} "
        f"simulator exact-tie errors {summary['sim_exact_tie_errors']} "
        f"(among all samples {summary['sim_exact_tie_errors_all_samples']}) "
        f"(sim, integrator) {dict(summary['pairs'])}; integrator undecided where sim said "
        f"{dict(summary['undecided'])}; sim outcomes {dict(summary['sim_outcomes'])}"
    )
    print(line)
    for key in (
        "samples",
        "integrator_decided",
        "agree",
        "agreement",
        "disagreements",
        "sim_exact_tie_errors",
        "sim_exact_tie_errors_all_samples",
    ):
        record_property(key, summary[key])
    record_property("classes", dict(summary["classes"]))
    assert not details, f"unexplained disagreements (name, x, y, theta, sim, integrator, why): {details}"
    assert summary["agreement"] >= 0.999, line
    # the integrator must decide nearly everything the simulator decided
    assert summary["integrator_decided"] >= 0.99 * summary["samples"], line


# ---------------------------------------------------------------------------
# tests
# ---------------------------------------------------------------------------


def _one(sc: Scenario, x: float, y: float, th: float, h: float = 1.0 / STEPS_PER_CELL) -> int:
    tab = build_tables([sc])
    return int(integrate(tab, np.array([0]), np.array([x]), np.array([y]), np.array([th]), h)[0])


def test_integrator_basics():
    """Hand-checkable runs of the integrator itself."""
    # straight east along a corridor into an obstacle
    sc = Scenario.from_rows([[0, 0, "#"]], cell_size=10, turn_radius=18)
    assert _one(sc, 0.5, 0.5, 0.0) == OBST
    # straight east into a goal
    sc = Scenario.from_rows([[0, 0, "G"]], cell_size=10, turn_radius=18)
    assert _one(sc, 0.5, 0.5, 0.0) == GOAL
    # exit east under outside="exit"
    sc = Scenario.from_rows([[0, 0, 0]], cell_size=10, turn_radius=18, outside="exit")
    assert _one(sc, 0.5, 0.5, 0.0) == EXIT
    # heading west, commanded east in a long corridor with a small radius: turns around and exits east
    sc = Scenario.from_rows([[0] * 8], cell_size=10, turn_radius=2, outside="exit")
    assert _one(sc, 4.5, 0.5, math.pi + 0.01) == EXIT


def test_integrator_exact_ties():
    """A CS path into an opposing neighbour follows the tie rule, exactly."""
    # 3 rows; middle row: cell (0,1) commands east, cell (1,1) west.  North row goal, south obstacle.
    rows = [["G", "G", "G"], [0, 180, 180], ["#", "#", "#"]]
    for tie, want in (("left", GOAL), ("right", OBST), ("both", OBST)):
        sc = Scenario.from_rows(rows, cell_size=10, turn_radius=3, tie=tie, outside="exit")
        got = _one(sc, 0.2, 1.5, 0.05)
        want_sim = _SIM_CODE[simulate(sc, 2.0, 15.0, 0.05).outcome]
        assert got == want == want_sim, (tie, got, want_sim)


# An S-curve of two mirrored arcs over equal heights: heading exactly 270
# (south) after the right turn in the second row and the left turn in the third
# (each turns by asin(d / r)), into a cell commanding 90: an exact tie, reached
# with a heading the simulator only knows as a number, for every start in an
# interval of x.  A left turn there ends in the obstacle column, a right turn
# in the goal.
_SCURVE_ROWS = [["#", 270, "#"], ["#", 200, "#"], ["#", 0, "#"], ["G", 90, "#"], ["G", 90, "#"]]


def test_hidden_exact_tie_detector():
    """The detector finds the S-curve tie and reports the simulator's turn against the rule."""
    for tie in ("both", "left"):
        sc = Scenario.from_rows(_SCURVE_ROWS, cell_size=10, turn_radius=18, tie=tie)
        res = simulate(sc, 18, 45, theta_deg=270)
        why = hidden_exact_tie(sc, 1.8, 4.5, 1.5 * math.pi + 1e-3)
        if why is None:  # the simulator now follows the rule: then it must branch / turn left
            assert res.unsafe
        else:
            assert "exact tie entering cell (1, 1)" in why


def test_simulator_exact_tie_after_partial_turn():
    """docs/model.md: at an error of exactly 180 degrees the tie rule decides (here: both -> unsafe)."""
    sc = Scenario.from_rows(_SCURVE_ROWS, cell_size=10, turn_radius=18, tie="both")
    for x in (17.5, 18.0, 18.5, 19.0):
        assert simulate(sc, x, 45, theta_deg=270).outcome is Outcome.OBSTACLE
    sc = Scenario.from_rows(_SCURVE_ROWS, cell_size=10, turn_radius=18, tie="left")
    assert simulate(sc, 18.0, 45, theta_deg=270).outcome is Outcome.OBSTACLE


def test_crosscheck_fast(record_property):
    summary, details = run_campaign(seed=20240601, n_scenarios=100, per_scenario=100)
    _report(summary, details, record_property)


@pytest.mark.slow
def test_crosscheck_slow(record_property):
    summary, details = run_campaign(seed=777, n_scenarios=1000, per_scenario=100)
    _report(summary, details, record_property)
