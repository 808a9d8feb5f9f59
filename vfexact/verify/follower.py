"""Following configurations and sets forward, crossing after crossing (:class:`Follower`)."""

from __future__ import annotations

import math
from fractions import Fraction
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .. import engine as E
from ..errors import InputError
from ..geometry import HEADING_RANGE_DEG, Side, normalise_on_side
from ..scenario import CellKind, Outside, Tie

from .branches import (
    Branches, MAX_BRANCHES, Tree, _CIRCLE_FIELDS, _EXTRA_FIELDS, _circle_within, _drop_ruled_out, _interned,
    _merge_same_target, _no_circles, _two_diff,
)
from .codes import SIDES, SIDE_INDEX, T_SAFE, T_UNSAFE, _SAFE, _UNDECIDED, _UNSAFE
from .layout import _enclose, _index_range, _into_range

from .circles import CircleRules
from .exact_rules import ExactRules

if TYPE_CHECKING:
    from .propagation import Propagator


@dataclass(frozen=True)
class FollowerRules:
    """Which of the follower's rules on exact data are on: all of them in every verification; one is
    turned off only to measure what it decides (the tests do).  Turning a rule off never makes an
    answer wrong, only more often "undecided".

    ``exact_states``: exact circle centres, exit positions and exit headings of branches that know
    them (:meth:`ExactRules._exact_state`); ``exact_headings``: exact headings of branches off the
    exact-heading lines (otherwise only their enclosures are kept, and a tie there is an AND of the
    two turns); ``line_offsets``: unknowns for the offsets of the lines that branches fly after a few
    crossings (:data:`vfexact.verify.exact_rules._OFFSET_UNKNOWNS_AFTER`), which close loops of
    straight flights."""

    exact_states: bool = True
    exact_headings: bool = True
    line_offsets: bool = True


def _checked_points(points) -> np.ndarray:
    """``points`` as an ``(N, 3)`` float array of finite (x, y, theta), or :class:`InputError`."""
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError("points must be an (N, 3) array of numbers (x, y, theta)") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array of (x, y, theta), got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError("points must be finite numbers")
    return pts


class Follower(CircleRules, ExactRules):
    def __init__(self, prop: Propagator, rules: FollowerRules | None = None):
        self.rules = rules if rules is not None else FollowerRules()
        self.P = prop
        self.L = prop.L
        sc, T = self.L.sc, self.L.T
        # free-cell index per grid cell (-1: not free), for the vectorised interior lookup
        self._kgrid = np.full((sc.nx, sc.ny), -1, dtype=np.int64)
        for (i, j), k in T.index.items():
            self._kgrid[i, j] = k
        # i * d is exact in float for every grid index when d is a float M * 2**e with |M| * n < 2**53
        d = T.d_exact
        df = float(d)
        self._d_float = None
        if Fraction(df) == d and df > 0:
            mant = Fraction(df)
            while mant.denominator > 1:
                mant *= 2
            while mant.numerator % 2 == 0:
                mant /= 2
            if abs(mant.numerator) * (max(sc.nx, sc.ny) + 2) < 2**53:
                self._d_float = df
        # the exact values the branches carry (qcx, qcy, qs index this table): affine forms
        # (sym, coef, off) = coef * S + off in one unknown S, the true position of the branch that
        # introduced symbol ``sym`` (sym -1: the rational ``off``)
        self._qv: list[tuple] = []
        self._qi: dict[tuple, int] = {}
        # per unknown: the enclosure of its value (None for line offsets, which are not enclosed) and
        # its home, the (bid, hidx, node) of the branch whose true position (or line offset) it is
        self._syms: list[tuple[float, float] | None] = []
        self._sym_home: list[tuple[int, int, int]] = []
        self._qcn: list[tuple] = []  # (heading, form) of centre offsets, indexed by qcn
        self._qcn_i: dict[tuple, int] = {}
        self._hv: list[Fraction] = []  # exact headings of branches off the exact-heading lines (qh)
        self._hi: dict[Fraction, int] = {}
        self._hv_enc: list[tuple[float, float]] = []  # their radian enclosures
        # the commands' (cos, sin) as rational intervals, and the verdicts of invariant_circle
        self._cmd_vec: dict = {}
        self._inv_cache: dict = {}
        # which exact-heading lines are on an axis (0, 90, 180, 270 degrees), per border and index
        self._head_axis = np.zeros((self.L.nb, 2), dtype=bool)
        for bid, hs in enumerate(self.L.heads):
            for h, q in enumerate(hs):
                self._head_axis[bid, h] = q % 90 == 0

    def _intern(self, form: tuple) -> int:
        return _interned(self._qv, self._qi, form)

    def _intern_centre_offset(self, th: Fraction, form: tuple) -> int:
        return _interned(self._qcn, self._qcn_i, (th, form))

    def _intern_heading(self, q: Fraction, enclosure: tuple[float, float]) -> int:
        if not self.rules.exact_headings:
            return -1
        hit = _interned(self._hv, self._hi, q)
        if hit == len(self._hv_enc):
            self._hv_enc.append(enclosure)
        return hit

    def _new_unknown(self, enclosure, bid: int, hidx: int, node: int) -> tuple:
        self._syms.append(enclosure)
        self._sym_home.append((bid, hidx, node))
        return (len(self._syms) - 1, Fraction(1), Fraction(0))

    @staticmethod
    def _lin(terms, const: Fraction):
        """``sum(c * form) + const`` for (c, form) in ``terms``, or None when a form is unknown or two
        forms are in different unknowns."""
        sym, coef, off = -1, Fraction(0), Fraction(const)
        for c, f in terms:
            if f is None:
                return None
            if f[0] >= 0:
                if sym >= 0 and f[0] != sym:
                    return None
                sym = f[0]
                coef += c * f[1]
            off += c * f[2]
        if coef == 0:
            sym = -1
        return (sym, coef, off)

    def _heading_enclosure(self, q: Fraction) -> tuple[float, float]:
        """Radian enclosure of the exact heading ``q`` (degrees)."""
        lo, hi = self.L.T.ops.bounds(E.deg_enclosure(self.L.T.ops, [q]))
        return float(np.min(lo)), float(np.max(hi))

    def _enclosure(self, f: tuple) -> tuple[float, float]:
        """Float enclosure of the value of form ``f``."""
        if f[0] < 0:
            return _enclose(f[2])
        enc = self._syms[f[0]]
        if enc is None:
            return -np.inf, np.inf
        lo, hi = enc
        a, b = f[1] * Fraction(lo) + f[2], f[1] * Fraction(hi) + f[2]
        if a > b:
            a, b = b, a
        return _enclose(a)[0], _enclose(b)[1]

    # -- circles that the policy keeps the vehicle on
    def _command_vector(self, k: int) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
        """``(cos, sin)`` of cell ``k``'s command as rational intervals: exact on the axes, else the
        outward-rounded enclosures."""
        hit = self._cmd_vec.get(k)
        if hit is None:
            T = self.L.T
            if T.theta_c[k] % 90 == 0:  # on an axis: (cos, sin) are the signs the table holds
                c, s_ = (Fraction(int(v)) for v in T.ray_sign[k])
                hit = ((c, c), (s_, s_))
            else:
                th = E.deg_enclosure(T.ops, [T.theta_c[k]])
                hit = tuple((Fraction(float(np.min(lo))), Fraction(float(np.max(hi))))
                            for lo, hi in (T.ops.bounds(f(th)) for f in (T.ops.cos, T.ops.sin)))
            self._cmd_vec[k] = hit
        return hit

    def _interior_fast(self, pts: np.ndarray):
        """The rows of ``pts`` that lie clearly inside a free cell, with their cell and local coordinates.

        Returns ``(rows, k, x_enc, y_enc)`` (``*_enc``: (n, 2) tightest float enclosures of ``x - i d``,
        ``y - j d``, as ``_enclose`` gives them), or ``None`` when ``d`` does not allow it.  Every other
        row (near a grid line, outside the map, not in a free cell) is left to the exact per-point path.
        """
        df = self._d_float
        if df is None or not len(pts):
            return None
        x, y = pts[:, 0], pts[:, 1]
        i = np.floor(x / df)
        j = np.floor(y / df)
        nx, ny = self._kgrid.shape
        ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        i = np.where(ok, i, 0.0)
        j = np.where(ok, j, 0.0)
        # i * df is exact (see __init__); the difference and its error are exact by TwoSum
        sx, ex = _two_diff(x, i * df)
        sy, ey = _two_diff(y, j * df)
        margin = 1e-9 * df
        ok &= (sx > margin) & (sx < df - margin) & (sy > margin) & (sy < df - margin)
        ii, jj = i.astype(np.int64), j.astype(np.int64)
        k = np.where(ok, self._kgrid[ii, jj], -1)
        ok &= k >= 0
        rows = np.nonzero(ok)[0]

        def enc(s_, e_):
            lo = np.where(e_ < 0, np.nextafter(s_, -np.inf), s_)
            hi = np.where(e_ > 0, np.nextafter(s_, np.inf), s_)
            return np.stack([lo, hi], axis=1)

        return rows, k[rows], enc(sx[rows], ex[rows]), enc(sy[rows], ey[rows])

    # -- the border sets at a row's enclosure
    def _lookup(self, br: Branches):
        L, P = self.L, self.P
        n = len(br)
        safe = np.zeros(n, dtype=bool)
        unsafe = np.zeros(n, dtype=bool)
        if not n:
            return safe, unsafe
        k0, k1 = _index_range(L.s_edges, br.s_lo, br.s_hi)
        side = br.bid % 4
        t0 = np.zeros(n, dtype=np.int64)
        t1 = np.zeros(n, dtype=np.int64)
        num = br.hidx < 0
        for a in range(4):
            m = np.nonzero((side == a) & num)[0]
            if len(m):
                t0[m], t1[m] = _index_range(L.h_edges[SIDES[a]], br.h_lo[m], br.h_hi[m])
        small = (k1 - k0 <= 1) & (t1 - t0 <= 1) & num
        corners = [(k0, t0), (k0, t1), (k1, t0), (k1, t1)]
        o = np.zeros(n, dtype=bool)
        i_all = np.ones(n, dtype=bool)
        for kk, tt in corners:
            o |= P.S2o[br.bid, kk, tt]
            i_all &= P.S2i[br.bid, kk, tt]
        safe |= small & ~o
        unsafe |= small & i_all
        ex = ~num
        if ex.any():
            l0, l1 = _index_range(L.line_edges, br.s_lo, br.s_hi)
            h = np.where(ex, br.hidx, 0)
            sm = (l1 - l0 <= 1) & ex
            o1 = P.S1o[br.bid, h, l0] | P.S1o[br.bid, h, l1]
            i1 = P.S1i[br.bid, h, l0] & P.S1i[br.bid, h, l1]
            safe |= sm & ~o1
            unsafe |= sm & i1 & ~safe
        safe |= P.proved[br.bid // 4]  # into a cell whose every configuration is proved safe
        unsafe &= ~safe  # cannot both hold (I ⊆ O); keep the proof of safety if enclosures overlap
        return safe, unsafe

    def _outcomes(self, cands: E.Candidates, k: np.ndarray, entry_side: Side | None, exact_heads):
        """Per candidate: (code, next bid, hidx) with code 0 unsafe, 1 safe, 2 undecided, 3 continue."""
        L = self.L
        a = cands.exit.astype(np.int64)
        kk = k[cands.row]
        n = len(cands)
        code = np.full(n, 3, dtype=np.int64)
        tcode = L.target[kk, a]
        code[tcode == T_UNSAFE] = _UNSAFE
        code[tcode == T_SAFE] = _SAFE
        unknown = ~(np.isfinite(cands.s_lo) & np.isfinite(cands.s_hi))
        v = (L.vertex[kk, a, 0] & (cands.s_lo <= 0)) | (L.vertex[kk, a, 1] & (cands.s_hi >= L.T.d_float))
        code[(v | unknown) & (code != _UNSAFE)] = _UNDECIDED
        nb = np.where(tcode == -1, L.target_bid[kk, a], -1)
        hidx = np.full(n, -1, dtype=np.int64)
        cont = code == 3
        lm = np.nonzero(cont & (cands.kind != E.KIND_C))[0]
        hidx[lm] = L.cmd_hidx[kk[lm], a[lm]]
        code[lm[hidx[lm] < 0]] = _UNDECIDED
        if exact_heads is not None and entry_side is not None:
            for m in np.nonzero(cont & (cands.kind == E.KIND_C) & (a == SIDE_INDEX[entry_side]))[0]:
                src_bid = 4 * int(kk[m]) + SIDE_INDEX[entry_side]
                hidx[m] = L.chord_hidx(src_bid, exact_heads[cands.row[m]])
                if hidx[m] < 0:
                    code[m] = _UNDECIDED
        # numeric exit headings into the next side's range
        h_lo, h_hi = cands.h_lo.copy(), cands.h_hi.copy()
        for aa in range(4):
            sub = np.nonzero((a == aa) & (hidx < 0) & (code == 3))[0]
            if not len(sub):
                continue
            code[sub[~np.isfinite(h_lo[sub] + h_hi[sub])]] = _UNDECIDED
            h_lo[sub], h_hi[sub] = _into_range(h_lo[sub], h_hi[sub], L.h_edges[SIDES[aa].opposite][0])
        return code, nb, hidx, h_lo, h_hi

    def _entry(self, side: Side, br: "Branches", exact: bool) -> dict:
        """Cell-local entry point and heading enclosures of border branches (for :meth:`_circles`)."""
        L = self.L
        d_lo, d_hi = L.T.ops.bounds(L.T.d)
        n = len(br)
        zero, dlo, dhi = np.zeros(n), np.full(n, float(d_lo)), np.full(n, float(d_hi))
        if side in (Side.W, Side.E):
            x_lo, x_hi = (zero, zero) if side is Side.W else (dlo, dhi)
            y_lo, y_hi = br.s_lo, br.s_hi
        else:
            y_lo, y_hi = (zero, zero) if side is Side.S else (dlo, dhi)
            x_lo, x_hi = br.s_lo, br.s_hi
        if exact:
            th_lo, th_hi = L.head_lo[br.bid, br.hidx], L.head_hi[br.bid, br.hidx]
        else:
            th_lo, th_hi = br.h_lo, br.h_hi
        return {"x_lo": x_lo, "x_hi": x_hi, "y_lo": y_lo, "y_hi": y_hi, "th_lo": th_lo, "th_hi": th_hi}

    def _expand(self, tree: Tree, nodes: np.ndarray, cands: E.Candidates, code, nb, hidx, h_lo, h_hi, or_rows: np.ndarray,
                circ: dict | None = None):
        """Attach each row's candidates to its tree node; return the continuing branches.

        ``circ`` (from :meth:`_circles`): per candidate, the circle it leaves on.  A row with one
        candidate keeps its node; a row with several becomes an AND node over them, or, at a tie under
        "both" with both turns among them, an OR node over the turns (each an AND over its
        candidates).  Candidates of one row that continue on the same border with the same exact
        heading are merged first (:func:`_merge_same_target`).  The rows that need neither the OR nor a
        merge, nearly all, are attached with array operations; the others one by one.  The branches
        come out in row order, each row's in the order of its children."""
        if circ is None:
            circ = _no_circles(len(cands))
        n_rows = len(nodes)
        order = np.argsort(cands.row, kind="stable")
        rows = cands.row[order]
        cnt = np.bincount(cands.row, minlength=n_rows)
        start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        for r in np.nonzero(cnt == 0)[0]:  # no candidate at all: cannot decide
            tree.value[int(nodes[r])] = _UNDECIDED
        # rows needing the one-by-one path: an OR over both turns, or a possible merge
        multi = cnt > 1
        hard = np.zeros(n_rows, dtype=bool)
        if multi.any():
            nz = np.nonzero(cnt)[0]
            turn_o = cands.turn[order].astype(np.int64)
            tmin = np.minimum.reduceat(turn_o, start[nz])
            tmax = np.maximum.reduceat(turn_o, start[nz])
            hard[nz] = multi[nz] & or_rows[nz] & (tmin != tmax)
            line = np.nonzero((code == 3) & (hidx >= 0) & multi[cands.row])[0]
            if len(line):
                o2 = np.lexsort((hidx[line], nb[line], cands.row[line]))
                lr, lb, lh = cands.row[line][o2], nb[line][o2], hidx[line][o2]
                dup = (lr[1:] == lr[:-1]) & (lb[1:] == lb[:-1]) & (lh[1:] == lh[:-1])
                hard[lr[1:][dup]] = True
        # rows attached with array operations: their candidates' leaves
        easy_c = ~hard[rows]  # over the candidates in row order
        pos = np.arange(len(rows)) - start[rows]  # index of the candidate within its row
        leaf = np.zeros(len(rows), dtype=np.int64)
        single = easy_c & (cnt[rows] == 1)
        leaf[single] = nodes[rows[single]]
        split_rows = np.nonzero(multi & ~hard)[0]
        if len(split_rows):
            first = tree.split_many(nodes[split_rows].tolist(), 1, cnt[split_rows].tolist())
            base = np.zeros(n_rows, dtype=np.int64)
            base[split_rows] = first
            sm = easy_c & (cnt[rows] > 1)
            leaf[sm] = base[rows[sm]] + pos[sm]
        ci = order[easy_c]  # candidate index of each easy row's candidate, in row order
        c_code = code[ci]
        for lf, c in zip(leaf[easy_c][c_code != 3].tolist(), c_code[c_code != 3].tolist()):
            tree.value[lf] = c
        go = c_code == 3
        parts = [{
            "key": np.stack([rows[easy_c][go], pos[easy_c][go]], axis=1),
            "node": leaf[easy_c][go], "bid": nb[ci[go]], "s_lo": cands.s_lo[ci[go]], "s_hi": cands.s_hi[ci[go]],
            "h_lo": h_lo[ci[go]], "h_hi": h_hi[ci[go]], "hidx": hidx[ci[go]],
            **{f: circ[f][ci[go]] for f in _EXTRA_FIELDS},
        }]
        # the others, one by one
        out = {f: [] for f in ("key",) + Branches.FIELDS}
        for r in np.nonzero(hard)[0]:
            idx = order[start[r]:start[r] + cnt[r]]
            node = int(nodes[r])
            groups = None
            hull: dict[int, tuple] = {}
            if or_rows[r] and len(set(cands.turn[idx].tolist())) > 1:
                turns = sorted(set(cands.turn[idx].tolist()))
                gnodes = tree.split(node, 2, len(turns))
                leaves = []
                for g, gn in zip(turns, gnodes):
                    sub = [m for m in idx if cands.turn[m] == g]
                    leaves += [gn] if len(sub) == 1 else tree.split(gn, 1, len(sub))
                idx = np.array([m for g in turns for m in idx if cands.turn[m] == g])
                groups = turns
            else:
                idx, hull = _merge_same_target(idx, code, nb, hidx, cands, h_lo, h_hi, circ["qs"], circ["qn"])
                leaves = [node] if len(idx) == 1 else tree.split(node, 1, len(idx))
            for p, (lf, m) in enumerate(zip(leaves, idx)):
                c = int(code[m])
                if c != 3:
                    tree.value[lf] = c
                    continue
                out["key"].append((r, p))
                out["node"].append(lf)
                out["bid"].append(int(nb[m]))
                raw = (cands.s_lo[m], cands.s_hi[m], h_lo[m], h_hi[m], int(circ["qs"][m]), int(circ["qn"][m]))
                sl, sh, hl, hh, q, qn = hull.get(int(m), raw) if groups is None else raw
                out["s_lo"].append(sl)
                out["s_hi"].append(sh)
                out["h_lo"].append(hl)
                out["h_hi"].append(hh)
                out["qs"].append(q)
                out["qn"].append(qn)
                out["hidx"].append(int(hidx[m]))
                for f in ("g", "qcx", "qcy", "qh", "qcn"):
                    out[f].append(int(circ[f][m]))
                for f in _CIRCLE_FIELDS:
                    out[f].append(circ[f][m])
        if out["node"]:
            parts.append({f: np.asarray(v, dtype=(np.int64 if f in Branches.INT_FIELDS or f == "key" else float))
                          for f, v in out.items()})
        key = np.concatenate([p["key"].reshape(-1, 2) for p in parts])
        sel = np.lexsort((key[:, 1], key[:, 0]))
        return Branches.make([{f: np.concatenate([np.asarray(p[f]) for p in parts])[sel] for f in Branches.FIELDS}])

    def _cycles(self, tree: Tree, br: Branches, seen: dict) -> Branches:
        """Close cycles: a branch whose enclosure lies inside one already followed for the same
        configuration (same directed border and exact line) is safe *if* that configuration is.

        Why this is sound: a configuration's verdict is "safe" only when every node of its tree is
        (AND and OR nodes alike need all children safe).  Then the union of the enclosures of all
        nodes is a set that every trajectory from it leaves only into proved-safe sinks, or that it
        re-enters: an invariant set avoiding the obstacle.  The tentative "safe" of a cycle leaf is
        never used to prove "unsafe".  A cycle leaf is unsafe when the node whose enclosure contains
        it is proved unsafe (:meth:`Tree.evaluate`); this decides, for example, a branch that
        merges into a sibling's state after a coincidence the enclosures cannot resolve (a turn that
        may end on the border or just before it).  A branch on an exact-heading line whose position
        (or line offset) is exactly an unknown ``S``, on the line where ``S`` was introduced, is in
        that branch's state (:meth:`_exact_state`) and closes with it as reference, whatever the
        enclosures.
        """
        if not len(br):
            return br
        keep = np.ones(len(br), dtype=bool)
        # Python scalars (exactly the floats of the arrays): the loop compares them one by one
        roots, bids, hidxs, nodes = (a.tolist() for a in (tree.roots(br.node), br.bid, br.hidx, br.node))
        exact = (br.hidx >= 0)
        s_lo, s_hi = br.s_lo.tolist(), br.s_hi.tolist()
        h_lo, h_hi = np.where(exact, 0.0, br.h_lo).tolist(), np.where(exact, 0.0, br.h_hi).tolist()
        circles = list(zip(br.g.tolist(), br.cx_lo.tolist(), br.cx_hi.tolist(), br.cy_lo.tolist(), br.cy_hi.tolist(),
                           br.qcx.tolist(), br.qcy.tolist(), br.qcn.tolist()))
        qss = br.qs.tolist()
        qhs = br.qh.tolist()
        qns = br.qn.tolist()
        Q, home = self._qv, self._sym_home
        for m in range(len(br)):
            key = (roots[m], bids[m], hidxs[m])
            lo, hi, hl, hh = s_lo[m], s_hi[m], h_lo[m], h_hi[m]
            recs = seen.get(key)
            node = nodes[m]
            circle = circles[m]
            qs = qss[m]
            qh = qhs[m]
            ref = -1
            if hidxs[m] >= 0:
                # back on the line of an unknown's home at exactly that unknown: the home's state
                for f in (qs, qns[m]):
                    if f >= 0:
                        form = Q[f]
                        if form[0] >= 0 and form[1] == 1 and form[2] == 0:
                            h = home[form[0]]
                            if h[0] == bids[m] and h[1] == hidxs[m]:
                                ref = h[2]
                                break
            for rec in (recs or []) if ref < 0 else []:
                # a node followed with an exact value (position, heading, line offset, centre) proves
                # nothing about configurations without that value
                if (rec[0] <= lo and hi <= rec[1] and rec[2] <= hl and hh <= rec[3] and (rec[6] < 0 or qs == rec[6])
                        and (rec[7] < 0 or qh == rec[7]) and (rec[8] < 0 or qns[m] == rec[8])
                        and _circle_within(circle, rec[5])):
                    ref = rec[4]
                    break
            if ref >= 0:
                tree.value[node] = _SAFE
                tree.refs.setdefault(roots[m], []).append((node, ref))
                keep[m] = False
                continue
            seen.setdefault(key, []).append([lo, hi, hl, hh, node, circle, qs, qh, qns[m]])
        return br.take(np.nonzero(keep)[0])

    def follow(self, tree: Tree, br: Branches, max_crossings: int, work: np.ndarray | None = None):
        """Step the branches ``br`` crossing after crossing, up to ``max_crossings``, valuing the
        leaves of ``tree``.  ``work``, if given (one entry per root), counts each root's branches over
        the steps: a measure of the cost that does not depend on which roots are followed together
        (each root's branches, cycles and budget are its own)."""
        L, T = self.L, self.L.T
        steps = 0
        seen: dict = {}
        while len(br):
            if work is not None:
                work += np.bincount(tree.roots(br.node), minlength=len(work))[:len(work)]
            safe, unsafe = self._lookup(br)
            for m in np.nonzero(safe)[0]:
                tree.value[int(br.node[m])] = _SAFE
            for m in np.nonzero(unsafe)[0]:
                tree.value[int(br.node[m])] = _UNSAFE
            br = br.take(np.nonzero(~(safe | unsafe))[0])
            kept = self._kept_on_circles(br)
            for m in np.nonzero(kept)[0]:
                tree.value[int(br.node[m])] = _SAFE
            br = br.take(np.nonzero(~kept)[0])
            br = self._cycles(tree, br, seen)
            if not len(br):
                break
            if steps >= max_crossings or self.P.budget.exceeded("following configurations"):
                break  # leaves stay undecided
            steps += 1
            nxt = []
            side = br.bid % 4
            group = np.where(br.hidx >= 0, 1, np.where(br.qh >= 0, 2, 0))
            for a in range(4):
                for kind in (0, 1, 2):  # numeric heading, on an exact-heading line, exact off the lines
                    m = np.nonzero((side == a) & (group == kind))[0]
                    if not len(m):
                        continue
                    sub = br.take(m)
                    k = sub.bid // 4
                    exact = kind == 1
                    if kind == 1:
                        heads = [L.heads[int(b)][int(h)] for b, h in zip(sub.bid, sub.hidx)]
                        info = (L.head_lo[sub.bid, sub.hidx], L.head_hi[sub.bid, sub.hidx], L.head_mask[sub.bid, sub.hidx])
                        cands = E.border_candidates(T, SIDES[a], k, sub.s_lo, sub.s_hi, exact=heads, exact_info=info)
                        or_rows = L.head_or[sub.bid, sub.hidx]
                    elif kind == 2:
                        heads = [self._hv[int(q)] for q in sub.qh]
                        enc = np.array([self._hv_enc[int(q)] for q in sub.qh], dtype=float).reshape(-1, 2)
                        mask = np.array([E.exact_turn_mask(T, int(kk), q) for kk, q in zip(k, heads)], dtype=np.int64)
                        cands = E.border_candidates(T, SIDES[a], k, sub.s_lo, sub.s_hi, exact=heads,
                                                    exact_info=(enc[:, 0], enc[:, 1], mask))
                        or_rows = mask == (1 << E.TURN_L) | (1 << E.TURN_R)
                    else:
                        heads = None
                        cands = E.border_candidates(T, SIDES[a], k, sub.s_lo, sub.s_hi, sub.h_lo, sub.h_hi)
                        or_rows = np.zeros(len(m), dtype=bool)
                    # chords of headings off the lines stay numeric: there is no line to continue on
                    code, nb, hidx, h_lo, h_hi = self._outcomes(cands, k, SIDES[a], heads if exact else None)
                    circ = self._circles(cands, k, code, hidx, h_lo, h_hi, self._entry(SIDES[a], sub, exact),
                                         {f: getattr(sub, f) for f in _EXTRA_FIELDS}, SIDES[a])
                    cands, code, nb, hidx, h_lo, h_hi = _drop_ruled_out(circ, cands, code, nb, hidx, h_lo, h_hi)
                    self._exact_state(cands, k, code, hidx, h_lo, h_hi, circ, SIDES[a], sub, heads, steps)
                    cands, code, nb, hidx, h_lo, h_hi = self._on_side(cands, code, nb, hidx, h_lo, h_hi, circ)
                    nxt.append(self._expand(tree, sub.node, cands, code, nb, hidx, h_lo, h_hi, or_rows, circ))
            br = Branches.make([{f: getattr(b, f) for f in Branches.FIELDS} for b in nxt])
            if len(br):
                # ties under "both" may double the branches of one configuration at every crossing:
                # beyond MAX_BRANCHES a configuration's open branches stay undecided
                roots = tree.roots(br.node)
                count = np.bincount(roots)
                over = count[roots] > MAX_BRANCHES
                if over.any():
                    br = br.take(np.nonzero(~over)[0])

    def classify_border(self, bids, s, theta, hidx, max_crossings: int) -> np.ndarray:
        """Verdict codes of border configurations: directed border ``bids``, position ``s`` (float, exact),
        heading ``theta`` (radians float, taken exactly) where ``hidx < 0``, else the exact heading
        ``heads[bid][hidx]``."""
        n = len(bids)
        tree = Tree(n)
        s = np.asarray(s, dtype=float)
        th = np.asarray(theta, dtype=float)
        hidx = np.asarray(hidx, dtype=np.int64)
        extra = _no_circles(n)
        extra["qs"] = np.array([self._intern((-1, Fraction(0), Fraction(v))) for v in s.tolist()], dtype=np.int64)
        br = Branches(np.arange(n, dtype=np.int64), np.asarray(bids, dtype=np.int64), s.copy(), s.copy(),
                       np.where(hidx < 0, th, np.nan), np.where(hidx < 0, th, np.nan), hidx, **extra)
        self.follow(tree, br, max_crossings)
        return np.array([tree.evaluate(r) for r in range(n)], dtype=np.int64)

    def classify_sets(self, bids, s_lo, s_hi, h_lo, h_hi, hidx, max_crossings: int,
                      work: np.ndarray | None = None) -> np.ndarray:
        """Verdict codes of sets of border configurations: on directed border ``bids[m]``, the box
        ``[s_lo, s_hi] x [h_lo, h_hi]`` (radians, in the side's heading range) of headings off the
        border's exact-heading lines where ``hidx[m] < 0``, else the segment ``[s_lo, s_hi]`` of the
        line ``heads[bid][hidx]``.

        "safe" means every configuration of the set is safe: the follower steps enclosures, each
        candidate enclosing the continuation of every configuration of its branch's enclosure, and
        the exact values it carries are identities that hold for each configuration of a branch (its
        unknowns are the configuration's own position on a line), so the argument of
        :meth:`_cycles` holds configuration by configuration.  A set on a border whose cell behind
        is the obstacle or the geofence, or that reaches an end of the border at a vertex of one,
        touches it at time 0: "unsafe".  Only "safe" is used (by :func:`verify`).  ``work``: see
        :meth:`follow` (one entry per set)."""
        L = self.L
        n = len(bids)
        tree = Tree(n)
        bids = np.asarray(bids, dtype=np.int64)
        s_lo, s_hi = np.asarray(s_lo, dtype=float), np.asarray(s_hi, dtype=float)
        hidx = np.asarray(hidx, dtype=np.int64)
        k, a = bids // 4, bids % 4
        touch = ((L.target[k, a] == T_UNSAFE) | (L.vertex[k, a, 0] & (s_lo <= 0))
                 | (L.vertex[k, a, 1] & (s_hi >= L.T.d_float)))
        for r in np.nonzero(touch)[0].tolist():
            tree.value[r] = _UNSAFE
        go = np.nonzero(~touch)[0]
        num = hidx[go] < 0
        br = Branches(go, bids[go], s_lo[go], s_hi[go], np.where(num, np.asarray(h_lo, dtype=float)[go], np.nan),
                       np.where(num, np.asarray(h_hi, dtype=float)[go], np.nan), hidx[go], **_no_circles(len(go)))
        self.follow(tree, br, max_crossings, work)
        return np.array([tree.evaluate(r) for r in range(n)], dtype=np.int64)

    def classify(self, points: np.ndarray, max_crossings: int) -> np.ndarray:
        T, sc = self.L.T, self.L.sc
        pts = _checked_points(points)
        n = len(pts)
        tree = Tree(n)
        d = T.d_exact
        interior = {"row": [], "k": [], "x": [], "y": [], "th": []}
        border = {f: [] for f in Branches.FIELDS}
        fast = self._interior_fast(pts)
        if fast is not None:
            f_rows, f_k, f_x, f_y = fast
            slow_rows = np.setdiff1d(np.arange(n), f_rows, assume_unique=True)
        else:
            slow_rows = range(n)
        for r in slow_rows:
            r = int(r)
            x, y, th = (float(v) for v in pts[r])
            fx, fy = Fraction(x), Fraction(y)
            i, j = math.floor(fx / d), math.floor(fy / d)
            on_x = fx == i * d
            on_y = fy == j * d
            # the closed cells containing the point
            ci = [i - 1, i] if on_x else [i]
            cj = [j - 1, j] if on_y else [j]
            cells = [(a, b) for a in ci for b in cj]
            inside = [(a, b) for (a, b) in cells if 0 <= a < sc.nx and 0 <= b < sc.ny]
            if not inside:
                raise InputError(f"point {r} ({x}, {y}) lies outside the map")
            kinds = [sc.kind(a, b) for (a, b) in inside]
            if CellKind.FREE not in kinds:
                raise InputError(f"point {r} ({x}, {y}) does not lie in a free cell")
            if CellKind.OBSTACLE in kinds or (len(inside) < len(cells) and sc.outside is Outside.OBSTACLE):
                tree.value[r] = _UNSAFE  # touches the obstacle (or the geofence) at time 0
                continue
            if not (on_x or on_y):
                interior["row"].append(r)
                interior["k"].append(T.index[(i, j)])
                interior["x"].append(_enclose(fx - i * d))
                interior["y"].append(_enclose(fy - j * d))
                interior["th"].append(th)
                continue
            if on_x and on_y:
                tree.value[r] = _UNDECIDED  # a grid vertex: measure zero (docs/model-decisions.md)
                continue
            # on one border line: the cell the motion goes into (MODEL decision 3)
            c, s_ = math.cos(th), math.sin(th)
            if on_x:
                comp, s_val = c, fy - j * d
                into = (i, j) if comp > 0 else (i - 1, j)
                side = Side.W if comp > 0 else Side.E
            else:
                comp, s_val = s_, fx - i * d
                into = (i, j) if comp > 0 else (i, j - 1)
                side = Side.S if comp > 0 else Side.N
            if abs(comp) < 1e-12:
                tree.value[r] = _UNDECIDED  # along the grid line: measure zero
                continue
            if (not (0 <= into[0] < sc.nx and 0 <= into[1] < sc.ny) or sc.kind(*into) is CellKind.GOAL
                    or self.P.proved[T.index[into]]):
                tree.value[r] = _SAFE  # leaves the analysed area under "exit", arrives, or into a proved cell
                continue
            lo, _ = HEADING_RANGE_DEG[side]
            base = lo * math.pi / 180
            (h_lo_,), (h_hi_,) = _into_range(np.array([th]), np.array([th]), base)
            sv = float(s_val)
            border["node"].append(r)
            border["bid"].append(4 * T.index[into] + SIDE_INDEX[side])
            s_lo_ = sv if Fraction(sv) == s_val else np.nextafter(sv, -np.inf)
            s_hi_ = sv if Fraction(sv) == s_val else np.nextafter(sv, np.inf)
            border["s_lo"].append(s_lo_)
            border["s_hi"].append(s_hi_)
            border["h_lo"].append(h_lo_)
            border["h_hi"].append(h_hi_)
            bid = border["bid"][-1]
            # heading 0.0 is the one exact number of degrees a float in radians can state: decide the
            # turn, the straight flight and the tie on it exactly (on the border's line, or as a heading
            # known exactly off the lines)
            q0 = normalise_on_side(side, Fraction(0)) if th == 0.0 else None
            on_line = q0 is not None and q0 in self.L.heads[bid]
            border["hidx"].append(self.L.heads[bid].index(q0) if on_line else -1)
            border["qh"].append(self._intern_heading(q0, self._heading_enclosure(q0))
                                if q0 is not None and not on_line else -1)
            border["qs"].append(self._intern((-1, Fraction(0), s_val)))
        starts = []
        rows = np.asarray(interior["row"], dtype=np.int64)
        k = np.asarray(interior["k"], dtype=np.int64)
        # cell-local coordinates: the subtraction above is exact in Fractions; enclose the float
        xs = np.asarray(interior["x"], dtype=float).reshape(-1, 2)
        ys = np.asarray(interior["y"], dtype=float).reshape(-1, 2)
        ths = np.asarray(interior["th"], dtype=float)
        if fast is not None and len(f_rows):
            rows = np.concatenate([rows, f_rows])
            k = np.concatenate([k, f_k])
            xs = np.concatenate([xs, f_x])
            ys = np.concatenate([ys, f_y])
            ths = np.concatenate([ths, pts[f_rows, 2]])
            order = np.argsort(rows, kind="stable")
            rows, k, xs, ys, ths = rows[order], k[order], xs[order], ys[order], ths[order]
        in_proved = self.P.proved[k] if len(rows) else np.zeros(0, dtype=bool)
        if in_proved.any():  # inside a cell whose every configuration is proved safe
            for r in rows[in_proved].tolist():
                tree.value[r] = _SAFE
            keep = ~in_proved
            rows, k, xs, ys, ths = rows[keep], k[keep], xs[keep], ys[keep], ths[keep]
        if len(rows):
            cands, und = E.interior_candidates(T, k, xs[:, 0], ys[:, 0], ths, xs[:, 1], ys[:, 1])
            for r in rows[und]:
                tree.value[int(r)] = _UNDECIDED
            code, nb, hidx, h_lo, h_hi = self._outcomes(cands, k, None, None)
            or_rows = np.zeros(len(rows), dtype=bool)
            if T.tie is Tie.BOTH:
                for r0 in np.nonzero(ths == 0.0)[0]:
                    or_rows[r0] = T.turns_exact(int(k[r0]), Fraction(0)) == (E.TURN_L, E.TURN_R)
            ent = {"x_lo": xs[:, 0], "x_hi": xs[:, 1], "y_lo": ys[:, 0], "y_hi": ys[:, 1], "th_lo": ths, "th_hi": ths}
            circ = self._circles(cands, k, code, hidx, h_lo, h_hi, ent, None) if len(cands) else None
            if circ is not None:
                cands, code, nb, hidx, h_lo, h_hi = _drop_ruled_out(circ, cands, code, nb, hidx, h_lo, h_hi)
            starts.append(self._expand(tree, rows, cands, code, nb, hidx, h_lo, h_hi, or_rows, circ) if len(cands) else Branches.make([]))
            # rows without candidates that were not undecided cannot occur; _expand marks them undecided
        if border["node"]:
            starts.append(Branches.make([{f: np.asarray(border[f], dtype=(np.int64 if f in Branches.INT_FIELDS else float))
                                           for f in border if border[f]}]))
        br = Branches.make([{f: getattr(b, f) for f in Branches.FIELDS} for b in starts])
        self.follow(tree, br, max_crossings)
        return np.array([tree.evaluate(r) for r in range(n)], dtype=np.int64)
