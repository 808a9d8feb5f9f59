"""Write the certificate of a verification (format ``vfexact.certificate/1``, docs/certificate.md).

The producer does not trust the verifier's "safe": it builds the cover from the verifier's outer sets (the
boxes outside the outer set, merged into larger rectangles, and the exact-heading segments outside it),
closes it forward from the outgoing borders of every safe cell, and keeps a cell's safe claim only if the
independent checker (:mod:`vfexact.check`) confirms the closure.  A safe cell whose cover cannot be closed
is written as undecided, with the reason, and counted in ``withheld``.
"""

from __future__ import annotations

import hashlib
import json
import math
from fractions import Fraction
from pathlib import Path

from .check import FORMAT, MODEL_VERSION, parse_scenario
from .check.cover import Cover, check_box
from .check.flight import BASE
from .check.step import OPPOSITE, STEP

#: crossings the producer may compute (closure and self-check) before it gives up and withholds every safe claim
#: it has not closed; the certificate stays deterministic (a count, not a time)
WORK_BUDGET = 400


class _OverBudget(Exception):
    pass


def _budgeted(m, budget: int):
    """Wrap ``m.cross`` so that it raises :class:`_OverBudget` after ``budget`` calls."""
    inner = m.cross
    count = [0]

    def cross(*a, **kw):
        count[0] += 1
        if count[0] > budget:
            raise _OverBudget
        return inner(*a, **kw)

    m.cross = cross



def _cells(res) -> list[tuple[int, int]]:
    return sorted(res.safe_cells() + res.unsafe_cells() + res.undecided_cells())


def _runs(mask) -> list[tuple[int, int]]:
    out, k, n = [], 0, len(mask)
    while k < n:
        if mask[k]:
            k += 1
            continue
        a = k
        while k < n and not mask[k]:
            k += 1
        out.append((a, k))
    return out


def _pool(res) -> dict[tuple, list[tuple]]:
    """Per directed border into a free cell: the rectangles outside the verifier's outer set."""
    sc, st = res.scenario, res.settings
    d = Fraction(sc.d)
    ns, nh, nl = st.s_boxes, st.heading_boxes, st.line_boxes
    pool: dict[tuple, list[tuple]] = {}
    for (i, j) in _cells(res):
        for side in ("S", "W", "N", "E"):
            t = res.border_set(i, j, side)
            base = BASE[side]
            boxes = []
            o2 = t.outer2
            # runs along s per heading column, merged across equal neighbouring columns
            cols = [tuple(_runs(o2[:, c])) for c in range(nh)]
            c = 0
            while c < nh:
                e = c
                while e + 1 < nh and cols[e + 1] == cols[c]:
                    e += 1
                for a, b in cols[c]:
                    boxes.append((d * a / ns, d * b / ns, base + Fraction(180 * c, nh), base + Fraction(180 * (e + 1), nh)))
                c = e + 1
            for a in range(ns):
                for c in range(nh):
                    if o2[a, c]:
                        boxes.append((d * a / ns, d * (a + 1) / ns, base + Fraction(180 * c, nh),
                                      base + Fraction(180 * (c + 1), nh)))
            for q, (outer, _inner) in t.lines.items():
                h = Fraction(q)
                h -= 360 * ((h - base) // 360)
                if not (base <= h <= base + 180):
                    continue
                for a, b in _runs(outer):
                    boxes.append((d * a / nl, d * b / nl, h, h))
                for a in range(nl):
                    if outer[a]:
                        boxes.append((d * a / nl, d * (a + 1) / nl, h, h))
            pool[(i, j, side)] = boxes
    return pool


def _roots(m, i, j):
    for side, (di, dj) in STEP.items():
        ni, nj = i + di, j + dj
        if m.kind(ni, nj) == "free":
            b = (ni, nj, OPPOSITE[side])
            yield b, BASE[b[2]]


#: the producer checks a part with at most this many bisections, and takes new parts from the pool only for
#: the images of the finest pieces; the checker allows more bisections, so what passes here passes there
PRODUCER_DEPTH = 10
#: ... and pulls new parts from the pool only for pieces no larger than this fraction of d and of 180 degrees
PULL_SIZE = Fraction(1, 16)
#: a part that does not close is replaced in the pool by its quarters (halves for segments), down to this
#: fraction of d and of 180 degrees
MIN_PART = Fraction(1, 128)


def _split(box, d):
    s0, s1, h0, h1 = box
    sm, hm = (s0 + s1) / 2, (h0 + h1) / 2
    cut_s = (s1 - s0) / d > MIN_PART
    cut_h = h0 != h1 and (h1 - h0) / 180 > MIN_PART
    ss = [(s0, sm), (sm, s1)] if cut_s else [(s0, s1)]
    hs = [(h0, hm), (hm, h1)] if cut_h else [(h0, h1)]
    return [] if not (cut_s or cut_h) else [(a, b, c, e) for a, b in ss for c, e in hs]


class _Producer:
    def __init__(self, m, pool):
        self.m, self.pool = m, pool
        self.cover = Cover([])
        self.index: dict[tuple, int] = {}
        self.users: dict[int, set[int]] = {}
        self.bad: dict[int, str] = {}
        self.todo: list[int] = []

    def add(self, box) -> int:
        k = self.index.get(box)
        if k is None:
            k = self.index[box] = self.cover.add(box)
            self.todo.append(k)
        return k

    def pull(self, o) -> list[int] | None:
        """Cover the image ``o`` with parts of the pool (added to the cover, to be checked)."""
        def meets(a, b, lo, hi, strict):
            return (a < hi and lo < b) if strict and lo < hi else (a <= hi and lo <= b)

        # first the parts the image overlaps (not those it only touches along an edge), then, if that does not
        # cover it, also those it touches
        for strict in (True, False):
            for pb in self.pool.get(o.target, []):
                if meets(pb[0], pb[1], o.s_lo, o.s_hi, strict) and meets(pb[2], pb[3], o.h_lo, o.h_hi, strict):
                    self.add((o.target, *pb))
            ids = self.cover.covered(o.target, o.s_lo, o.s_hi, o.h_lo, o.h_hi)
            if ids is not None:
                return ids
        return None

    def check(self, border, s0, s1, h0, h1, depth, used) -> str | None:
        got, reason = set(), None
        for o in self.m.cross(border, s0, s1, h0, h1):
            if o.bad:
                reason = o.bad
                break
            if o.target is None:
                continue
            ids = self.cover.covered(o.target, o.s_lo, o.s_hi, o.h_lo, o.h_hi)
            small = (s1 - s0) / self.m.d <= PULL_SIZE and (h1 - h0) / 180 <= PULL_SIZE
            if ids is None and (small or depth >= PRODUCER_DEPTH):
                ids = self.pull(o)
            if ids is None:
                reason = f"its image on border {o.target} is not covered"
                break
            got.update(ids)
        if reason is None:
            used.update(got)
            return None
        if depth >= PRODUCER_DEPTH:
            return reason
        d = self.m.d
        if h0 == h1 or (s1 - s0) / d >= (h1 - h0) / 180:
            c = (s0 + s1) / 2
            halves = ((s0, c, h0, h1), (c, s1, h0, h1))
        else:
            c = (h0 + h1) / 2
            halves = ((s0, s1, h0, c), (s0, s1, c, h1))
        for hb in halves:
            r = self.check(border, *hb, depth + 1, used)
            if r:
                return r
        return None

    def run(self):
        while self.todo:
            k = self.todo.pop()
            if k in self.bad or k in self.cover.dead:
                continue
            box = self.cover.boxes[k]
            used: set[int] = set()
            reason = self.check(*box, 0, used)
            if reason:
                self.bad[k] = reason
                self.cover.dead.add(k)
                b = box[0]
                rest = [pb for pb in self.pool.get(b, []) if pb != box[1:]]
                self.pool[b] = rest + _split(box[1:], self.m.d)
                self.todo.extend(self.users.pop(k, ()))
            else:
                for n in used:
                    self.users.setdefault(n, set()).add(k)


def _closed_cover(m, pool, seeds):
    pr = _Producer(m, pool)
    for bx in seeds:
        pr.add(bx)
    pr.run()
    return pr.cover.boxes, pr.bad, pr.cover


def build(res, budget: int = WORK_BUDGET) -> dict:
    """The certificate of verification result ``res`` (a :class:`vfexact.verify.VerifyResult`) as a dict."""
    text = res.scenario.to_json()
    m = parse_scenario(text)
    pool = _pool(res)
    safe = set(res.safe_cells())
    withheld: dict[tuple, str] = {}
    seeds = []
    for (i, j) in sorted(safe):
        mine = []
        for b, base in _roots(m, i, j):
            full = (Fraction(0), m.d, Fraction(base), Fraction(base + 180))
            pool.setdefault(b, [])
            if full not in pool[b]:
                pool[b].append(full)
            mine.append((b, *full))
        seeds.extend(mine)
    _budgeted(m, budget)
    try:
        boxes, bad, cover = _closed_cover(m, pool, seeds)
    except _OverBudget:
        boxes, bad, cover = [], {}, Cover([])
        for ij in safe:
            withheld[ij] = f"the producer's work budget ({budget} crossings) ran out before the cover closed"
    for (i, j) in sorted(safe - set(withheld)):
        for b, base in _roots(m, i, j):
            if cover.covered(b, Fraction(0), m.d, Fraction(base), Fraction(base + 180)) is None:
                full = cover.boxes.index((b, Fraction(0), m.d, Fraction(base), Fraction(base + 180)))
                withheld[(i, j)] = (f"the configurations leaving it into border {b} do not have a closed cover: "
                                    f"{bad.get(full, 'not covered')}")
                break
    boxes = [bx for k, bx in enumerate(boxes) if k not in cover.dead]

    claims = []
    for (i, j) in _cells(res):
        status = res.cell_status(i, j)
        claim = {"cell": [i, j], "status": status, "witness": None, "note": None}
        if status == "safe" and (i, j) in withheld:
            claim["status"] = "undecided"
            claim["note"] = "verified safe, claim withheld: " + withheld[(i, j)]
        elif status == "unsafe":
            w = res.witness(i, j)
            if w is not None:
                h = w.theta_deg_exact if w.theta_deg_exact is not None else Fraction(w.theta * 180 / math.pi)
                claim["witness"] = {"x": str(Fraction(w.x)), "y": str(Fraction(w.y)), "heading_deg": str(Fraction(h))}
        claims.append(claim)
    return {
        "format": FORMAT,
        "model_version": MODEL_VERSION,
        "scenario": {"sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(), "text": text},
        "claims": claims,
        "cover": [[b[0], b[1], b[2], str(s0), str(s1), str(h0), str(h1)] for (b, s0, s1, h0, h1) in boxes],
        "producer": {"safe_claims_withheld": len(withheld), "cover_parts": len(boxes)},
    }


def write(res, path) -> dict:
    """Write the certificate of ``res`` to ``path`` (compact JSON); return the producer's statistics."""
    doc = build(res)
    Path(path).write_text(json.dumps(doc, separators=(",", ":"), sort_keys=True) + "\n", encoding="utf-8")
    return doc["producer"]
