"""``vfexact check``: read a certificate (docs/certificate.md) and re-check every claim in it.

Independent of the verifier: this package imports only the standard library and python-flint.
"""

from __future__ import annotations

import decimal
import hashlib
import json
import time
from fractions import Fraction

from .cover import Cover, check_box
from .flight import BASE
from .step import OPPOSITE, SIDES, STEP, Map
from .witness import confirm

FORMAT = "vfexact.certificate/1"
MODEL_VERSION = 1


class BadInput(Exception):
    """The certificate cannot be read: one line naming the file and what is wrong."""


def _q(v, where: str) -> Fraction:
    if isinstance(v, bool) or not isinstance(v, (int, str)):
        raise BadInput(f"{where}: expected a rational as an integer or a string, got {v!r}")
    try:
        return Fraction(v)
    except (ValueError, ZeroDivisionError):
        raise BadInput(f"{where}: {v!r} is not a rational") from None


def parse_scenario(text: str) -> Map:
    """The embedded scenario (scenario format version 1), read with exact decimals."""
    try:
        doc = json.loads(text, parse_float=decimal.Decimal)
    except ValueError as exc:
        raise BadInput(f"the embedded scenario is not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("vfexact") != 1:
        raise BadInput("the embedded scenario is not scenario format version 1")
    allowed = {"vfexact", "name", "cell_size", "turn_radius", "tie", "outside", "frame", "rows"}
    extra = set(doc) - allowed
    if extra:
        raise BadInput(f"the embedded scenario has an unknown key {sorted(extra)[0]!r}")

    def pos(key):
        v = doc.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, decimal.Decimal)) or (
                isinstance(v, decimal.Decimal) and not v.is_finite()):
            raise BadInput(f"the embedded scenario's {key} is not a finite number")
        q = Fraction(v)
        if q <= 0:
            raise BadInput(f"the embedded scenario's {key} is not positive")
        return q

    d, r = pos("cell_size"), pos("turn_radius")
    tie, outside = doc.get("tie", "both"), doc.get("outside", "obstacle")
    if tie not in ("both", "left", "right") or outside not in ("obstacle", "exit"):
        raise BadInput("the embedded scenario's tie or outside is not a known value")
    rows = doc.get("rows")
    if not isinstance(rows, list) or not rows or not all(isinstance(rw, list) and rw for rw in rows) or len(
            {len(rw) for rw in rows}) != 1:
        raise BadInput("the embedded scenario's rows are not a non-empty rectangle")
    ny, nx = len(rows), len(rows[0])
    kinds = {}
    for k, row in enumerate(rows):
        for i, c in enumerate(row):
            j = ny - 1 - k
            if c == "#":
                kinds[(i, j)] = ("obstacle",)
            elif c == "G":
                kinds[(i, j)] = ("goal",)
            elif isinstance(c, (int, decimal.Decimal)) and not isinstance(c, bool) and (
                    not isinstance(c, decimal.Decimal) or c.is_finite()):
                q = Fraction(c)
                kinds[(i, j)] = ("free", q - 360 * (q // 360))
            else:
                raise BadInput(f"the embedded scenario's rows[{k}][{i}] is not a heading, '#' or 'G'")
    return Map(nx, ny, d, r, tie, outside, kinds)


def load(path: str, scenario_path: str | None = None) -> tuple[dict, Map]:
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise BadInput(f"cannot read it: {exc.strerror}") from None
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise BadInput(f"not a JSON document (truncated or damaged?): {exc}") from None
    if not isinstance(doc, dict):
        raise BadInput("not a certificate: the top level is not an object")
    if doc.get("format") != FORMAT:
        raise BadInput(f"format is {doc.get('format')!r}, this checker reads {FORMAT!r}")
    for key in ("model_version", "scenario", "claims", "cover"):
        if key not in doc:
            raise BadInput(f"the key {key!r} is missing")
    if doc["model_version"] != MODEL_VERSION:
        raise BadInput(f"model_version is {doc['model_version']!r}, this checker checks model {MODEL_VERSION}")
    sc = doc["scenario"]
    if not isinstance(sc, dict) or not isinstance(sc.get("text"), str) or not isinstance(sc.get("sha256"), str):
        raise BadInput("scenario must hold 'text' and 'sha256' strings")
    digest = hashlib.sha256(sc["text"].encode("utf-8")).hexdigest()
    if digest != sc["sha256"]:
        raise BadInput(f"the embedded scenario's SHA-256 is {digest}, the certificate states {sc['sha256']}")
    if scenario_path is not None:
        try:
            with open(scenario_path, encoding="utf-8") as fh:
                given = fh.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise BadInput(f"cannot read the scenario {scenario_path}: {exc}") from None
        gm, cm = parse_scenario(given), parse_scenario(sc["text"])
        if (gm.nx, gm.ny, gm.d, gm.r, gm.tie, gm.outside, gm.kinds) != (cm.nx, cm.ny, cm.d, cm.r, cm.tie,
                                                                        cm.outside, cm.kinds):
            raise BadInput(f"the certificate is for another scenario than {scenario_path} "
                           f"(its scenario's SHA-256 is {sc['sha256']})")
    return doc, parse_scenario(sc["text"])


def _cover(doc: dict, m: Map) -> Cover:
    boxes = []
    if not isinstance(doc["cover"], list):
        raise BadInput("cover is not a list")
    for k, b in enumerate(doc["cover"]):
        where = f"cover[{k}]"
        if not isinstance(b, list) or len(b) != 7:
            raise BadInput(f"{where}: expected [i, j, side, s_lo, s_hi, h_lo, h_hi]")
        i, j, side = b[0], b[1], b[2]
        if not (isinstance(i, int) and isinstance(j, int) and not isinstance(i, bool) and not isinstance(j, bool)
                and side in SIDES):
            raise BadInput(f"{where}: bad border {b[:3]!r}")
        boxes.append(((i, j, side), *(_q(v, where) for v in b[3:])))
    return Cover(boxes)


def check(path: str, scenario_path: str | None = None, out=None, err=None) -> int:
    """Check the certificate at ``path``; write a line per claim and a summary to ``out``; return 0 (every
    claim confirmed), 1 (a claim rejected) or 2 (bad input, one line)."""
    import sys

    out = out or sys.stdout
    err = err or sys.stderr
    t0 = time.perf_counter()
    try:
        doc, m = load(path, scenario_path)
        cover = _cover(doc, m)
        claims = doc["claims"]
        if not isinstance(claims, list):
            raise BadInput("claims is not a list")
        for k, c in enumerate(claims):
            if not (isinstance(c, dict) and isinstance(c.get("cell"), list) and len(c["cell"]) == 2
                    and all(isinstance(v, int) and not isinstance(v, bool) for v in c["cell"])
                    and c.get("status") in ("safe", "unsafe", "undecided")):
                raise BadInput(f"claims[{k}] is not a claim (cell, status)")
    except BadInput as exc:
        err.write(f"vfexact check: error: {path}: {exc}\n")
        return 2
    # forward closure of the cover, box by box
    box_fail: dict[int, str] = {}
    edges: dict[int, set[int]] = {}
    for k in range(len(cover.boxes)):
        reason, used = check_box(m, cover, k)
        edges[k] = used
        if reason:
            box_fail[k] = reason
    n_ok = n_rej = n_und = 0
    for c in claims:
        i, j = c["cell"]
        status = c["status"]
        if status == "undecided":
            n_und += 1
            out.write(f"cell ({i}, {j}) undecided: no claim\n")
            continue
        why = _check_safe(m, cover, box_fail, edges, i, j) if status == "safe" else _check_unsafe(m, c, i, j)
        if why is None:
            n_ok += 1
            out.write(f"cell ({i}, {j}) {status}: confirmed\n")
        else:
            n_rej += 1
            out.write(f"cell ({i}, {j}) {status}: REJECTED: {why}\n")
    claimed = {tuple(c["cell"]) for c in claims}
    missing = [ij for ij, kd in sorted(m.kinds.items()) if kd[0] == "free" and ij not in claimed]
    for i, j in missing:
        out.write(f"cell ({i}, {j}): no claim in the certificate (counted as undecided)\n")
    out.write(f"summary: {n_ok} claims confirmed, {n_rej} rejected, {n_und + len(missing)} cells undecided; "
              f"{len(cover.boxes)} cover parts, {len(box_fail)} of them not closed; "
              f"{time.perf_counter() - t0:.1f} s\n")
    return 1 if n_rej else 0


def _check_safe(m: Map, cover: Cover, box_fail, edges, i, j) -> str | None:
    kind = m.kinds.get((i, j))
    if kind is None or kind[0] != "free":
        return "the cell is not a free cell of the scenario"
    h = m.touches_obstacle(i, j)
    if h:
        return f"the cell touches {h}"
    roots = set()
    for side, (di, dj) in STEP.items():
        ni, nj = i + di, j + dj
        if m.kind(ni, nj) != "free":
            continue
        b = (ni, nj, OPPOSITE[side])
        base = BASE[b[2]]
        ids = cover.covered(b, Fraction(0), m.d, Fraction(base), Fraction(base + 180))
        if ids is None:
            return f"the configurations leaving across its {side} side (border ({ni}, {nj}, {b[2]})) are not covered"
        roots.update(ids)
    seen, todo = set(roots), list(roots)
    while todo:
        k = todo.pop()
        if k in box_fail:
            bb = cover.boxes[k]
            return f"cover part {k} on border ({bb[0][0]}, {bb[0][1]}, {bb[0][2]}): {box_fail[k]}"
        for n in edges[k]:
            if n not in seen:
                seen.add(n)
                todo.append(n)
    return None


def _check_unsafe(m: Map, c: dict, i: int, j: int) -> str | None:
    kind = m.kinds.get((i, j))
    if kind is None or kind[0] != "free":
        return "the cell is not a free cell of the scenario"
    if m.touches_obstacle(i, j):
        return None  # a configuration on its border touches the obstacle: unsafe by the model itself
    wt = c.get("witness")
    if not isinstance(wt, dict):
        return "no witness"
    try:
        x, y, h = (_q(wt.get(k), f"witness {k}") for k in ("x", "y", "heading_deg"))
    except BadInput as exc:
        return str(exc)
    ok, why = confirm(m, i, j, x, y, h)
    return None if ok else f"witness ({float(x):.6g}, {float(y):.6g}, {float(h):.6g} deg) not confirmed: {why}"
