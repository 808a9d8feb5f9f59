"""Re-fly a witness configuration on narrow balls and confirm that it reaches the obstacle."""

from __future__ import annotations

from fractions import Fraction

from .flight import ROT, parts
from .step import Map

MAX_CROSSINGS = 2000
MAX_BRANCHES = 64  # tie continuations explored under tie = "both"


def confirm(m: Map, i: int, j: int, x: Fraction, y: Fraction, h: Fraction) -> tuple[bool, str]:
    """(True, what it reaches) when the trajectory from (x, y, h degrees) provably touches the obstacle (or the
    geofence); (False, why not confirmed) otherwise.  Every crossing must be decided by the enclosures: a
    crossing with two possible outcomes that are not both bad is not confirmed, except for a tie under
    tie = "both", where one bad continuation suffices (an OR, as the model says)."""
    d = m.d
    u, w = x - i * d, y - j * d
    if not (0 <= u <= d and 0 <= w <= d):
        return False, "the witness does not lie in the cell"
    budget = [MAX_BRANCHES]

    def n_parts(state):
        if state[0] == "start":
            hh, cmd = state[4], m.kinds[(i, j)][1]
            return len(parts(hh, hh, cmd, m.tie))
        border, s_lo, s_hi, h_lo, h_hi = state[1:]
        bi, bj, side = border
        shift = ROT[side] - (360 if side in ("N", "E") else 0)
        return len(parts(h_lo + shift, h_hi + shift, m.kinds[(bi, bj)][1] + ROT[side], m.tie))

    def run(state, steps) -> tuple[bool, str]:
        while steps < MAX_CROSSINGS:
            np_ = n_parts(state)
            if np_ > 1 and not _is_tie(state, np_, m):
                return False, f"crossing {steps}: the heading is too close to the command to decide the turn"
            alts = []
            for p in range(np_):
                if state[0] == "start":
                    outs = m.start(i, j, u, w, h, part=p)
                else:
                    outs = m.cross(state[1], state[2], state[3], state[4], state[5], point=True, part=p)
                alts.append(outs)
            if len(alts) > 1:  # a tie under "both": either continuation
                last = "no continuation"
                for outs in alts:
                    budget[0] -= 1
                    if budget[0] < 0:
                        return False, "too many tie continuations"
                    ok, why = _one(outs, steps, run)
                    if ok:
                        return True, why
                    last = why
                return False, last
            res = _decide(alts[0], steps)
            if res[0] != "go":
                return res[1], res[2]
            state, steps = res[1], steps + 1
        return False, f"no obstacle within {MAX_CROSSINGS} crossings"

    def _one(outs, steps, run_):
        res = _decide(outs, steps)
        if res[0] != "go":
            return res[1], res[2]
        return run_(res[1], steps + 1)

    return run(("start", None, u, w, h), 0)


def _is_tie(state, n, m: Map) -> bool:
    return m.tie == "both" and n == 2 and (state[0] == "start" or state[4] == state[5])


def _decide(outs, steps):
    if not outs:
        return ("end", False, f"crossing {steps}: no exit found")
    bad = [o for o in outs if o.bad]
    if len(bad) == len(outs):
        return ("end", True, f"{bad[0].bad} after {steps} crossings")
    if bad:
        return ("end", False, f"crossing {steps}: the enclosures do not decide whether it {bad[0].bad}")
    tg = {o.target for o in outs}
    if len(tg) != 1:
        return ("end", False, f"crossing {steps}: the exit is not decided (near a vertex, or the end of a turn)")
    t = tg.pop()
    if t is None:
        return ("end", False, f"crossing {steps}: reaches a goal or leaves the map")
    exact = {o.exact for o in outs}
    if len(outs) > 1 and exact != {False}:
        return ("end", False, f"crossing {steps}: the exit heading is not decided (a turn ending near the border)")
    s_lo, s_hi = min(o.s_lo for o in outs), max(o.s_hi for o in outs)
    h_lo, h_hi = min(o.h_lo for o in outs), max(o.h_hi for o in outs)
    return ("go", ("border", t, s_lo, s_hi, h_lo, h_hi))
