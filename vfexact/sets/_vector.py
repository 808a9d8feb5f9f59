"""Vectorised box evaluation of border-set formulas on the numpy interval backend ``VECINT``.

The same three-valued semantics as the scalar evaluator (:meth:`Node.ev
<vfexact.sets._formula.Node.ev>`), on arrays of boxes at once: ``s`` and
``θ`` are :class:`~vfexact.arith.vecint.IA` arrays (metres, radians), or
``θ`` is one exact heading (``Fraction`` degrees) for all elements.
Results are pairs of numpy bool arrays ``(yes, no)``.  ``And``/``Or``
evaluate each child only on the elements it can still change; elements that
need a scalar decision the vectorised kernels do not make (straight flight
and ties at an exact heading, which ``CellMap.forward`` decides) are passed
one by one to the scalar evaluator on the rigorous scalar backend.

Rigour is that of ``VECINT`` (see :mod:`vfexact.arith.vecint`: outward
rounding, and an accuracy assumption on the platform's transcendental
functions), and of the scalar backend for the fallbacks.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import portion as P

from ..arith import Tri
from ..arith.vecint import IA, VECINT
from ..geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from . import _formula as F
from . import _num as N
from ._core import BorderSet, _Ctx, _reflect

__all__ = ["VCtx", "TopIA", "vmember", "vev", "eval_boxes"]



def _enc(q: Fraction) -> tuple[float, float]:
    """Adjacent floats around the exact rational ``q`` (a point when ``q`` is a float)."""
    f = q.numerator / q.denominator
    fq = Fraction(f)
    if fq == q:
        return f, f
    if fq < q:
        return f, math.nextafter(f, math.inf)
    return math.nextafter(f, -math.inf), f


class VCtx:
    """One vectorised evaluation: mode, scalar fallback backend, top-level exact box bounds."""

    def __init__(self, scalar_ops, ae: bool):
        self.ae = ae
        self.sops = scalar_ops
        self._rad: dict = {}
        self._range: dict = {}

    def rad(self, h: Fraction) -> tuple[float, float]:
        """Float enclosure of ``h`` degrees in radians."""
        out = self._rad.get(h)
        if out is None:
            x = VECINT.radians(h)
            out = self._rad[h] = (float(x.lo), float(x.hi))
        return out

    def range_rad(self, side: Side):
        out = self._range.get(side)
        if out is None:
            lo, hi = HEADING_RANGE_DEG[side]
            out = self._range[side] = (self.rad(Fraction(lo))[0], self.rad(Fraction(hi))[1])
        return out


def _tri(x, n):
    """(yes, no) bool arrays of length n from a Tri / TriArray / bool array."""
    if isinstance(x, Tri) and not hasattr(x, "yes"):
        return (np.full(n, x is Tri.YES), np.full(n, x is Tri.NO))
    if hasattr(x, "yes"):
        return (np.broadcast_to(np.asarray(x.yes, bool), (n,)).copy(), np.broadcast_to(np.asarray(x.no, bool), (n,)).copy())
    b = np.broadcast_to(np.asarray(x, bool), (n,)).copy()
    return b, ~b


def _sub(x, idx):
    return x if isinstance(x, Fraction) else x[idx]


def _n(s) -> int:
    return int(np.size(s.lo))


def _flat(x: IA, n: int) -> IA:
    lo, hi = np.broadcast_to(x.lo, (n,)), np.broadcast_to(x.hi, (n,))
    return IA._make(np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float))


# ---------------------------------------------------------------------------
# range atoms
# ---------------------------------------------------------------------------

def _range_floats(iv: P.Interval, lo, hi, ae: bool):
    """(yes, no) for value enclosures [lo, hi] (float arrays) against a rational interval set."""
    n = lo.shape[0]
    yes = np.zeros(n, bool)
    ov = np.zeros(n, bool)
    open_box = (lo < hi) if ae else np.zeros(n, bool)
    for a in iv:
        if a.empty:
            continue
        if a.lower == -P.inf:
            ge_a = np.ones(n, bool)
            gt_a = np.ones(n, bool)
            hi_gt_a = np.ones(n, bool)
            hi_ge_a = np.ones(n, bool)
        else:
            al, ah = _enc(Fraction(a.lower))
            exact = al == ah
            ge_a = lo >= ah if not exact else lo >= al            # lo >= a
            gt_a = lo > al if exact else lo >= ah                 # lo > a
            hi_gt_a = hi > al if exact else hi >= ah              # hi > a
            hi_ge_a = hi >= al if exact else hi >= ah             # hi >= a
        if a.upper == P.inf:
            le_b = np.ones(n, bool)
            lt_b = np.ones(n, bool)
            lo_lt_b = np.ones(n, bool)
            lo_le_b = np.ones(n, bool)
        else:
            bl, bh = _enc(Fraction(a.upper))
            exact = bl == bh
            le_b = hi <= bl                                       # hi <= b (exact either way)
            lt_b = hi < bh if exact else hi <= bl                 # hi < b
            lo_lt_b = lo < bh if exact else lo <= bl              # lo < b
            lo_le_b = lo <= bh if exact else lo <= bl             # lo <= b
        left_closed, right_closed = a.left is P.CLOSED, a.right is P.CLOSED
        # closed box [lo, hi] inside the atomic interval
        in_closed = (ge_a if left_closed else gt_a) & (le_b if right_closed else lt_b)
        # open box (lo, hi) inside it
        in_open = ge_a & le_b
        yes |= np.where(open_box, in_open, in_closed)
        ov_closed = (hi_ge_a if left_closed else hi_gt_a) & (lo_le_b if right_closed else lo_lt_b)
        ov_open = hi_gt_a & lo_lt_b
        ov |= np.where(open_box, ov_open, ov_closed)
    return yes, ~ov


class TopIA(IA):
    """The query boxes themselves: an IA (outward float enclosure) that also knows the lattice
    boxes it encloses (kept through indexing), so that the region's own range atoms compare the
    boxes exactly.  Arithmetic gives plain IA values.  ``dim``: 0 for ``s``, 1 for the heading."""

    __slots__ = ("lat", "boxes", "dim", "scale", "offset")

    def __getitem__(self, idx):
        out = TopIA._make(np.asarray(self._lo)[idx], np.asarray(self._hi)[idx])
        out.lat, out.boxes, out.dim, out.scale, out.offset = self.lat, self.boxes[idx], self.dim, self.scale, self.offset
        return out

    def exact_bounds(self):
        """Exact (lo, hi) Fractions per element (metres for s, degrees for the heading)."""
        out = []
        for b in self.boxes:
            e = self.lat.exact(tuple(int(x) for x in b))
            lo, hi = (e[0], e[1]) if self.dim == 0 else (e[2], e[3])
            out.append((self.offset + self.scale * lo, self.offset + self.scale * hi))
        return out

    def top_range(self, iv: P.Interval, ae: bool, key):
        """(yes, no) of a range atom of the region on these boxes, exactly."""
        n = len(self.boxes)
        yes = np.zeros(n, bool)
        no = np.zeros(n, bool)
        if ae:
            # the grid lines include every end of the region's ranges: on the interior of a cell
            # (which contains the interior of each of its boxes) the atom is constant
            cells = self.boxes[:, 0]
            for c in np.unique(cells):
                ck = (key, self.dim, int(c))
                v = self.lat.cache.get(ck)
                if v is None:
                    u0, u1, v0, v1 = self.lat.cells[int(c)]
                    lo, hi = (u0, u1) if self.dim == 0 else (v0, v1)
                    v = F._range_test(iv, (self.offset + self.scale * lo, self.offset + self.scale * hi), True)
                    self.lat.cache[ck] = v
                m = cells == c
                yes[m], no[m] = v is Tri.YES, v is Tri.NO
            return yes, no
        for i, (a, b) in enumerate(self.exact_bounds()):
            v = F._range_test(iv, (a, b), False)
            yes[i], no[i] = v is Tri.YES, v is Tri.NO
        return yes, no


def _srange(node, vc: VCtx, s, th):
    if type(s) is TopIA:
        return s.top_range(node.iv, vc.ae, node)
    return _range_floats(node.iv, np.asarray(s.lo, float), np.asarray(s.hi, float), vc.ae)


def _hrange(node, vc: VCtx, s, th):
    n = _n(s)
    if isinstance(th, Fraction):
        v = th in node.iv
        return np.full(n, v), np.full(n, not v)
    if type(th) is TopIA:
        return th.top_range(node.iv, vc.ae, node)
    deg = th * VECINT.rational(180, 1) / VECINT.pi
    return _range_floats(node.iv, np.asarray(deg.lo, float), np.asarray(deg.hi, float), vc.ae)


# ---------------------------------------------------------------------------
# the evaluator
# ---------------------------------------------------------------------------

def vev(node, vc: VCtx, s, th):
    """(yes, no) arrays of ``node`` on the boxes ``(s, th)``."""
    n = _n(s)
    t = type(node)
    if node is F.FULL:
        return np.ones(n, bool), np.zeros(n, bool)
    if node is F.EMPTY:
        return np.zeros(n, bool), np.ones(n, bool)
    if t is F.SRange:
        return _srange(node, vc, s, th)
    if t is F.HRange:
        return _hrange(node, vc, s, th)
    if t is F.Not:
        y, no = vev(node.child, vc, s, th)
        return no, y
    if t is F.And or t is F.Or:
        is_and = t is F.And
        yes = np.full(n, is_and)
        no = np.full(n, not is_and)
        active = np.ones(n, bool)
        for c in node.order:
            idx = np.nonzero(active)[0]
            if not idx.size:
                break
            full = idx.size == n
            cy, cn = vev(c, vc, s if full else s[idx], th if full else _sub(th, idx))
            if is_and:
                no[idx] |= cn
                yes[idx] &= cy
                active[idx] = ~cn
            else:
                yes[idx] |= cy
                no[idx] &= cn
                active[idx] = ~cy
        return yes, no
    if t is F.Boxes:
        return _boxes(node, vc, s, th, n)
    if t is F.Sign:
        thv = VECINT.radians(th) if isinstance(th, Fraction) else th
        g = node.curve.implicit(VECINT, s, thv)
        return _tri(VECINT.gt0(g) if node.positive else VECINT.gt0(-g), n)
    if t is F.Pre:
        return _pre(node, vc, s, th, n)
    if hasattr(node, "vev"):
        return node.vev(vc, s, th)
    return _scalar_fallback(node, vc, s, th, np.arange(n), n)


def _boxes(node, vc: VCtx, s, th, n):
    """A union of closed boxes: YES inside one box, NO when meeting none (float enclosures of
    the exact ends, compared exactly as in the range atoms)."""
    if type(s) is TopIA and type(th) is TopIA:
        return _boxes_top(node, vc, s, th, n)
    if node._arr is None:
        arr = np.array([[_enc(x)[0] for x in b] + [_enc(x)[1] for x in b] for b in node.boxes], dtype=float)
        object.__setattr__(node, "_arr", arr)
    arr = node._arr
    slo, shi = np.asarray(s.lo, float), np.asarray(s.hi, float)
    if isinstance(th, Fraction):
        lo_, hi_ = _enc(th)
        dlo, dhi = np.full(n, lo_), np.full(n, hi_)
    else:
        deg = th * VECINT.rational(180, 1) / VECINT.pi
        dlo, dhi = np.broadcast_to(np.asarray(deg.lo, float), (n,)), np.broadcast_to(np.asarray(deg.hi, float), (n,))
    yes = np.zeros(n, bool)
    hit = np.zeros(n, bool)
    for j in range(arr.shape[0]):
        s0l, s1l, h0l, h1l, s0h, s1h, h0h, h1h = arr[j]
        # meets the closed box unless certainly beyond one of its ends
        meet = ~((shi < s0l) | (slo > s1h) | (dhi < h0l) | (dlo > h1h))
        hit |= meet
        yes |= (slo >= s0h) & (shi <= s1l) & (dlo >= h0h) & (dhi <= h1l)
    return yes, ~hit


def _boxes_top(node, vc: VCtx, s: "TopIA", th: "TopIA", n):
    """A box union on the query boxes themselves, compared exactly (per grid cell in "almost
    everywhere" mode: small box unions are part of the grid, so a cell's interior lies in one box
    or meets none)."""
    yes = np.zeros(n, bool)
    no = np.zeros(n, bool)

    def test(a, b, c, e, ae):
        hit = False
        for s0, s1, h0, h1 in node.boxes:
            if ae and a < b and c < e:
                if b <= s0 or a >= s1 or e <= h0 or c >= h1:
                    continue
            elif b < s0 or a > s1 or e < h0 or c > h1:
                continue
            if s0 <= a and b <= s1 and h0 <= c and e <= h1:
                return Tri.YES
            hit = True
        return Tri.UNKNOWN if hit else Tri.NO

    if vc.ae and len(node.boxes) <= 32:
        lat = s.lat
        cells = s.boxes[:, 0]
        for c in np.unique(cells):
            ck = (node, "boxes", int(c))
            v = lat.cache.get(ck)
            if v is None:
                u0, u1, v0, v1 = lat.cells[int(c)]
                v = test(s.offset + s.scale * u0, s.offset + s.scale * u1,
                         th.offset + th.scale * v0, th.offset + th.scale * v1, True)
                lat.cache[ck] = v
            m = cells == c
            yes[m], no[m] = v is Tri.YES, v is Tri.NO
        return yes, no
    for i, ((a, b), (c, e)) in enumerate(zip(s.exact_bounds(), th.exact_bounds())):
        v = test(a, b, c, e, vc.ae)
        yes[i], no[i] = v is Tri.YES, v is Tri.NO
    return yes, no


def _scalar_fallback(node, vc: VCtx, s, th, idx, n):
    """Elements ``idx`` through the scalar evaluator (exact decisions CellMap.forward makes)."""
    yes = np.zeros(n, bool)
    no = np.zeros(n, bool)
    ops = vc.sops
    lo, hi = np.asarray(s.lo, float), np.asarray(s.hi, float)
    if not isinstance(th, Fraction):
        tlo, thi = np.asarray(th.lo, float), np.asarray(th.hi, float)
    with ops.scope():
        ctx = _Ctx(ops, ae=vc.ae)
        for i in idx:
            a, b = lo[i], hi[i]
            if not (math.isfinite(a) and math.isfinite(b)):
                continue
            sv = N.hull(ops, Fraction(a), Fraction(b))
            if isinstance(th, Fraction):
                tv = th
            else:
                if not (math.isfinite(tlo[i]) and math.isfinite(thi[i])):
                    continue
                tv = N.hull(ops, Fraction(tlo[i]), Fraction(thi[i]))
            v = node.ev(ctx, sv, tv)
            ctx.clear()
            yes[i], no[i] = v is Tri.YES, v is Tri.NO
    return yes, no


def _norm_heading(vc: VCtx, side: Side, th: IA, n: int):
    """Headings shifted by multiples of 2 pi into ``side``'s range and clipped; plus the mask of
    elements that certainly miss the (closed) range."""
    rlo, rhi = vc.range_rad(side)
    lo, hi = np.asarray(th.lo, float), np.asarray(th.hi, float)
    lo, hi = np.broadcast_to(lo, (n,)), np.broadcast_to(hi, (n,))
    with np.errstate(all="ignore"):
        wide = ~(np.isfinite(lo) & np.isfinite(hi)) | (hi - lo >= 3)
        mid = np.where(wide, 0.0, (lo + hi) / 2)
    k = np.round((mid - (rlo + rhi) / 2) / (2 * math.pi))
    shifted = _flat(th, n) - _flat(VECINT.value(k), n) * (VECINT.pi * 2)
    slo = np.where(wide, rlo, shifted.lo)
    shi = np.where(wide, rhi, shifted.hi)
    miss = (shi < rlo) | (slo > rhi)
    slo = np.maximum(slo, rlo)
    shi = np.minimum(shi, rhi)
    shi = np.where(miss, slo, shi)
    return IA._make(slo, np.maximum(shi, slo)), miss


def _pre(node, vc: VCtx, s, th, n):
    pref = node.piece
    key = pref.key
    piece = pref.piece
    A: BorderSet = node.target
    if isinstance(th, Fraction):
        cm = pref.cell.cell
        e = (cm.theta_c - th) % 360
        if key.kind == "S":
            if e != 0:
                return np.zeros(n, bool), np.ones(n, bool)
            return _scalar_fallback(node, vc, s, th, np.arange(n), n)
        if e == 0:
            return np.zeros(n, bool), np.ones(n, bool)
        if e == 180:
            return _scalar_fallback(node, vc, s, th, np.arange(n), n)
        turn = "L" if e < 180 else "R"
        if key.turn != turn:
            return np.zeros(n, bool), np.ones(n, bool)
        thv = _flat(VECINT.radians(th), n)
    else:
        if key.kind == "S":
            if vc.ae:
                return np.zeros(n, bool), np.ones(n, bool)
            h0 = normalise_on_side(key.entry, pref.cell.theta_c)
            a, b = vc.rad(h0)
            may = (np.asarray(th.lo) <= b) & (np.asarray(th.hi) >= a)
            return np.zeros(n, bool), ~may
        thv = th
    cy, cn = _tri(piece.contains(s, thv, VECINT), n)
    yes = np.zeros(n, bool)
    no = cn.copy()
    idx = np.nonzero(~cn)[0]
    if not idx.size:
        return yes, no
    ss, tt = s[idx], thv[idx]
    s1, h1 = piece.exit(ss, tt, VECINT)
    m = idx.size
    s1 = _flat(VECINT.value(s1), m)
    if key.kind == "C":
        if isinstance(th, Fraction) and key.exit is key.entry:
            h1 = _reflect(key.entry, th)
            miss = np.zeros(m, bool)
        else:
            h1, miss = _norm_heading(vc, A.border.side, VECINT.value(h1), m)
    else:
        miss = np.zeros(m, bool)
    vy, vn = vmember(A, vc, s1, h1)
    vy &= ~miss
    vn |= miss
    yes[idx] = cy[idx] & vy
    no[idx] = cn[idx] | vn
    return yes, no


def vmember(A: BorderSet, vc: VCtx, s, th):
    """(yes, no) of membership in the border set ``A`` (line parts by the exact heading)."""
    if isinstance(th, Fraction):
        f = A._lines_map.get(th)
        return vev(A.region if f is None else f, vc, s, th)
    yes, no = vev(A.region, vc, s, th)
    if A.lines and not vc.ae:
        tlo, thi = np.asarray(th.lo, float), np.asarray(th.hi, float)
        for h, f in A.lines:
            a, b = vc.rad(h)
            may = np.nonzero((tlo <= b) & (thi >= a) & (yes | no))[0]
            if not may.size:
                continue
            wy, wn = vev(f, vc, s[may], h)
            agree_y = yes[may] & wy
            agree_n = no[may] & wn
            yes[may], no[may] = agree_y, agree_n
    return yes, no


def eval_boxes(X: BorderSet, lat, boxes, scalar_ops, ae: bool):
    """Tri per lattice box of X's region, vectorised."""
    d = X.border.d
    lo = X.border.heading_range[0]
    u0, u1, v0, v1 = lat.floats(boxes)
    # the float corners are within a few ulps of the exact ones: widen by a safe margin
    eps = 8 * np.finfo(float).eps
    df = float(d)
    s_lo, s_hi = df * u0, df * u1
    s_lo, s_hi = s_lo - eps * (abs(s_lo) + df), s_hi + eps * (abs(s_hi) + df)
    g_lo, g_hi = float(lo) + 180 * v0, float(lo) + 180 * v1
    g_lo, g_hi = g_lo - eps * (abs(g_lo) + 360), g_hi + eps * (abs(g_hi) + 360)
    barr = np.array(boxes, dtype=np.int64).reshape(-1, 4)
    s = TopIA._make(np.asarray(s_lo, float), np.asarray(s_hi, float))
    s.lat, s.boxes, s.dim, s.scale, s.offset = lat, barr, 0, d, Fraction(0)
    rad = IA._make(np.asarray(g_lo, float), np.asarray(g_hi, float)) * VECINT.pi / 180
    th = TopIA._make(np.asarray(rad.lo, float), np.asarray(rad.hi, float))
    th.lat, th.boxes, th.dim, th.scale, th.offset = lat, barr, 1, Fraction(180), lo
    vc = VCtx(scalar_ops, ae)
    yes, no = vev(X.region, vc, s, th)
    return [Tri.YES if y else Tri.NO if n_ else Tri.UNKNOWN for y, n_ in zip(yes.tolist(), no.tolist())]
