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
WORK_BUDGET = 4000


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


def _close(m, pool, seeds: list[tuple]) -> list[tuple]:
    """Forward closure of the seed boxes within the pool (on demand: pool boxes an image meets are added)."""
    chosen: dict[tuple, None] = {}
    todo = []
    for bx in seeds:
        if bx not in chosen:
            chosen[bx] = None
            todo.append(bx)
    while todo:
        border, s0, s1, h0, h1 = todo.pop()
        for o in m.cross(border, s0, s1, h0, h1):
            if o.bad or o.target is None:
                continue
            for pb in pool.get(o.target, []):
                if pb[0] <= o.s_hi and o.s_lo <= pb[1] and pb[2] <= o.h_hi and o.h_lo <= pb[3]:
                    bx = (o.target, *pb)
                    if bx not in chosen:
                        chosen[bx] = None
                        todo.append(bx)
    return list(chosen)


def _closed_cover(m, pool, seeds):
    boxes = _close(m, pool, seeds)
    cover = Cover(boxes)
    # check every part; a part that does not close is dropped, and every part whose image used it is checked
    # again (it may close without it once the checker subdivides it), until nothing changes
    users: dict[int, set[int]] = {}
    bad: dict[int, str] = {}
    todo = list(range(len(boxes)))
    while todo:
        k = todo.pop()
        if k in bad:
            continue
        reason, used = check_box(m, cover, k)
        if reason:
            bad[k] = reason
            cover.dead.add(k)
            todo.extend(users.pop(k, ()))
        else:
            for n in used:
                users.setdefault(n, set()).add(k)
    return boxes, bad, cover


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
    boxes = [bx for k, bx in enumerate(boxes) if k not in bad]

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
