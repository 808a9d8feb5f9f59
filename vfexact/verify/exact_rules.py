"""The follower's exact data: circle centres, exact states on borders, line offsets."""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .. import engine as E
from ..geometry import Side, normalise_on_side

from .branches import _CIRCLE_FIELDS, _drop_ruled_out, _no_circles
from .codes import SIDES, SIDE_INDEX, _AXIS_OUT, _AXIS_SINCOS
from .layout import _enclose

if TYPE_CHECKING:
    from .branches import Branches

# crossings followed before new unknowns are introduced for exact headings off the axes (loops are long)
_OFFSET_UNKNOWNS_AFTER = 6


class ExactRules:
    """Rules of :class:`~vfexact.verify.follower.Follower` on exact data: circle centres, exact
    states on borders, line offsets (a mixin: it uses the follower's tables of exact values)."""

    def _circles(self, cands: E.Candidates, krow: np.ndarray, code, hidx, h_lo, h_hi, ent: dict, par: dict | None,
                 side: Side | None = None) -> dict:
        """The circle of every candidate that leaves its cell still turning, and the exit tightened by it.

        A turn that does not complete in a cell leaves it on its circle, and the next cell's turn, if it
        is in the same direction, continues on the same circle.  So the centre is carried from cell to
        cell, as the intersection of the parent's centre (same turn only) with the centre computed from
        the entry enclosure (``ent``: per row ``x``, ``y`` cell-local and ``th`` radians, as ``*_lo``,
        ``*_hi``), and the exit on the side line is recomputed from the centre, intersected with the
        kernel's exit enclosure.  Without it, the product enclosures of a trajectory that circles for
        ever grow by orders of magnitude at each lap and never close a cycle.  Each refinement is an
        intersection of two enclosures of the same point under the candidate's hypothesis (it is the
        true continuation); where an intersection would be empty, the kernel's enclosure is kept.
        With ``side`` (the entry side of border branches), the entry headings of each candidate are
        first cut to those that take its turn (:func:`engine.turn_headings`).
        ``h_lo``, ``h_hi`` are updated in place and ``cands.s_lo``, ``cands.s_hi`` replaced.
        """
        out = _no_circles(len(cands))
        sel = np.nonzero((cands.kind == E.KIND_C) & (code == 3) & (hidx < 0)
                         & np.isfinite(cands.s_lo) & np.isfinite(cands.s_hi) & np.isfinite(h_lo) & np.isfinite(h_hi))[0]
        if not len(sel):
            return out
        T = self.L.T
        ops = T.ops
        row = cands.row[sel]
        g = cands.turn[sel].astype(np.int64)
        k = krow[row]
        cells = np.asarray(T.cells, dtype=np.int64)[k]
        ox = ops.value(cells[:, 0].astype(float)) * T.d
        oy = ops.value(cells[:, 1].astype(float)) * T.d
        px = ox + ops.interval(ent["x_lo"][row], ent["x_hi"][row])
        py = oy + ops.interval(ent["y_lo"][row], ent["y_hi"][row])
        t_lo, t_hi = ent["th_lo"][row], ent["th_hi"][row]
        if side is not None:
            t_lo, t_hi = np.array(t_lo, dtype=float), np.array(t_hi, dtype=float)
            for turn in (E.TURN_L, E.TURN_R):
                m = np.nonzero(g == turn)[0]
                if len(m):
                    c_lo, c_hi, c_ok = E.turn_headings(T, side, k[m], turn, t_lo[m], t_hi[m])
                    t_lo[m], t_hi[m] = np.where(c_ok, c_lo, t_lo[m]), np.where(c_ok, c_hi, t_hi[m])
        th = ops.interval(t_lo, t_hi)
        sgn = np.where(g == E.TURN_R, 1.0, -1.0)  # clockwise: centre at p + r (sin th, -cos th)
        rs = T.r * ops.value(sgn)
        cx = px + rs * ops.sin(th)
        cy = py - rs * ops.cos(th)
        cx_lo, cx_hi = ops.bounds(cx)
        cy_lo, cy_hi = ops.bounds(cy)
        cx_lo, cx_hi, cy_lo, cy_hi = (np.array(v, dtype=float, copy=True) for v in (cx_lo, cx_hi, cy_lo, cy_hi))
        if par is not None:
            same = (par["g"][row] == g) & np.isfinite(par["cx_lo"][row])
            a_lo, a_hi = np.fmax(cx_lo, par["cx_lo"][row]), np.fmin(cx_hi, par["cx_hi"][row])
            b_lo, b_hi = np.fmax(cy_lo, par["cy_lo"][row]), np.fmin(cy_hi, par["cy_hi"][row])
            use = same & (a_lo <= a_hi) & (b_lo <= b_hi)
            cx_lo, cx_hi = np.where(use, a_lo, cx_lo), np.where(use, a_hi, cx_hi)
            cy_lo, cy_hi = np.where(use, b_lo, cy_lo), np.where(use, b_hi, cy_hi)
            # a turn that reverses the parent's is centred at 2 p - c (the circles are tangent at p)
            rev = (par["g"][row] >= 0) & (par["g"][row] != g) & np.isfinite(par["cx_lo"][row] + par["cx_hi"][row]
                                                                            + par["cy_lo"][row] + par["cy_hi"][row])
            if rev.any():
                # in rationals (few rows): a centre on a grid line stays exactly on it
                ri = np.nonzero(rev)[0]
                d = T.d_exact
                rx_lo, rx_hi, ry_lo, ry_hi = (np.zeros(len(ri)) for _ in range(4))
                for n_, m in enumerate(ri.tolist()):
                    rr = int(row[m])
                    ci, cj = cells[m]
                    for (o, e_lo, e_hi, c_lo, c_hi, out_lo, out_hi) in (
                            (ci * d, ent["x_lo"][rr], ent["x_hi"][rr], par["cx_lo"][rr], par["cx_hi"][rr], rx_lo, rx_hi),
                            (cj * d, ent["y_lo"][rr], ent["y_hi"][rr], par["cy_lo"][rr], par["cy_hi"][rr], ry_lo, ry_hi)):
                        out_lo[n_] = _enclose(2 * (o + Fraction(float(e_lo))) - Fraction(float(c_hi)))[0]
                        out_hi[n_] = _enclose(2 * (o + Fraction(float(e_hi))) - Fraction(float(c_lo)))[1]
                a_lo, a_hi = np.fmax(cx_lo[ri], rx_lo), np.fmin(cx_hi[ri], rx_hi)
                b_lo, b_hi = np.fmax(cy_lo[ri], ry_lo), np.fmin(cy_hi[ri], ry_hi)
                use = (a_lo <= a_hi) & (b_lo <= b_hi)
                cx_lo[ri], cx_hi[ri] = np.where(use, a_lo, cx_lo[ri]), np.where(use, a_hi, cx_hi[ri])
                cy_lo[ri], cy_hi[ri] = np.where(use, b_lo, cy_lo[ri]), np.where(use, b_hi, cy_hi[ri])
        ok = np.isfinite(cx_lo) & np.isfinite(cx_hi) & np.isfinite(cy_lo) & np.isfinite(cy_hi)
        cxv, cyv = ops.interval(np.where(ok, cx_lo, 0.0), np.where(ok, cx_hi, 0.0)), ops.interval(np.where(ok, cy_lo, 0.0), np.where(ok, cy_hi, 0.0))
        # the exit on the side line: u = (p' - c) / r, the outgoing one of the two intersections
        a = cands.exit[sel].astype(np.int64)
        vertical = (a == SIDE_INDEX[Side.W]) | (a == SIDE_INDEX[Side.E])
        far = (a == SIDE_INDEX[Side.E]) | (a == SIDE_INDEX[Side.N])
        def pick(a, b):  # per row: a where the exit side is vertical, else b
            (a_lo, a_hi), (b_lo, b_hi) = ops.bounds(a), ops.bounds(b)
            return ops.interval(np.where(vertical, a_lo, b_lo), np.where(vertical, a_hi, b_hi))

        line = pick(ox, oy) + T.d * ops.value(far.astype(float))  # the exit side's line
        c_fixed, c_free, o_free = pick(cxv, cyv), pick(cyv, cxv), pick(oy, ox)
        u_fix = (line - c_fixed) / T.r
        w = ops.value(1.0) - u_fix * u_fix
        w_lo, w_hi = ops.bounds(w)
        w = ops.interval(np.maximum(w_lo, 0.0), np.maximum(w_hi, 0.0))  # the true point lies on the circle: w >= 0
        # sign of the free component: clockwise leaves E with u_y >= 0, W u_y <= 0, N u_x <= 0, S u_x >= 0
        plus_cw = (a == SIDE_INDEX[Side.E]) | (a == SIDE_INDEX[Side.S])
        sigma = np.where(plus_cw == (g == E.TURN_R), 1.0, -1.0)
        u_free = ops.sqrt(w) * ops.value(sigma)
        s_new = c_free + T.r * u_free - o_free
        # angle of u: vertical sides know u_x = u_fix, horizontal ones u_y = u_fix
        ac = ops.acos(u_fix)
        asn = ops.asin(u_fix)
        ac_lo, ac_hi = ops.bounds(ac)
        as_lo, as_hi = ops.bounds(asn)
        pi_lo, pi_hi = ops.bounds(ops.pi)
        # vertical: phi = sigma * acos(u_x); horizontal: phi = asin(u_y) (sigma > 0) or pi - asin(u_y)
        ph_lo = np.where(vertical, np.where(sigma > 0, ac_lo, -ac_hi), np.where(sigma > 0, as_lo, np.nextafter(pi_lo - as_hi, -np.inf)))
        ph_hi = np.where(vertical, np.where(sigma > 0, ac_hi, -ac_lo), np.where(sigma > 0, as_hi, np.nextafter(pi_hi - as_lo, np.inf)))
        # heading: phi - pi/2 clockwise, phi + pi/2 counter-clockwise
        half = ops.pi * 0.5
        hv = ops.interval(ph_lo, ph_hi) - half * ops.value(sgn)
        hv_lo, hv_hi = ops.bounds(hv)
        # shift by whole turns towards the kernel's enclosure (decided in floats, shifted with rounding)
        k_lo, k_hi = h_lo[sel], h_hi[sel]
        with np.errstate(invalid="ignore"):  # unbounded enclosures give NaN here; they are not used (below)
            turns = np.round(((k_lo + k_hi) / 2 - (hv_lo + hv_hi) / 2) / (2 * np.pi))
        fin = np.isfinite(hv_lo) & np.isfinite(hv_hi) & np.isfinite(turns)
        turns = np.where(fin, turns, 0.0)
        hv = hv + ops.pi * 2 * ops.value(turns)
        hv_lo, hv_hi = ops.bounds(hv)
        sn_lo, sn_hi = ops.bounds(s_new)
        ns_lo, ns_hi = np.fmax(cands.s_lo[sel], sn_lo), np.fmin(cands.s_hi[sel], sn_hi)
        nh_lo, nh_hi = np.fmax(k_lo, hv_lo), np.fmin(k_hi, hv_hi)
        # the turn has not completed at the exit: the heading there still needs this turn in this cell
        for b in range(4):
            m = np.nonzero(a == b)[0]
            if len(m):
                t_lo, t_hi, t_ok = E.turn_headings(T, SIDES[b].opposite, k[m], g[m], nh_lo[m], nh_hi[m])
                t_ok &= np.isin(g[m], (E.TURN_L, E.TURN_R))
                nh_lo[m], nh_hi[m] = np.where(t_ok, t_lo, nh_lo[m]), np.where(t_ok, t_hi, nh_hi[m])
        good = (ok & fin & np.isfinite(sn_lo) & np.isfinite(sn_hi) & (ns_lo <= ns_hi) & (nh_lo <= nh_hi)
                & np.isfinite(ns_lo + ns_hi + nh_lo + nh_hi))
        if good.any():
            # the centre once more, from the exit point and heading: intersected with the carried one
            gi = np.nonzero(good)[0]
            sv = ops.interval(ns_lo[gi], ns_hi[gi])
            lv, of = line[gi], o_free[gi]
            free = of + sv
            vg = vertical[gi]
            ex_x = ops.interval(np.where(vg, ops.bounds(lv)[0], ops.bounds(free)[0]), np.where(vg, ops.bounds(lv)[1], ops.bounds(free)[1]))
            ex_y = ops.interval(np.where(vg, ops.bounds(free)[0], ops.bounds(lv)[0]), np.where(vg, ops.bounds(free)[1], ops.bounds(lv)[1]))
            hx = ops.interval(nh_lo[gi], nh_hi[gi])
            r2 = T.r * ops.value(sgn[gi])
            e_lo, e_hi = ops.bounds(ex_x + r2 * ops.sin(hx))
            f_lo, f_hi = ops.bounds(ex_y - r2 * ops.cos(hx))
            a_lo, a_hi = np.fmax(cx_lo[gi], e_lo), np.fmin(cx_hi[gi], e_hi)
            b_lo, b_hi = np.fmax(cy_lo[gi], f_lo), np.fmin(cy_hi[gi], f_hi)
            use = (a_lo <= a_hi) & (b_lo <= b_hi) & np.isfinite(a_lo + a_hi + b_lo + b_hi)
            cx_lo[gi] = np.where(use, a_lo, cx_lo[gi])
            cx_hi[gi] = np.where(use, a_hi, cx_hi[gi])
            cy_lo[gi] = np.where(use, b_lo, cy_lo[gi])
            cy_hi[gi] = np.where(use, b_hi, cy_hi[gi])
        s_lo_all, s_hi_all = cands.s_lo.copy(), cands.s_hi.copy()
        s_lo_all[sel[good]], s_hi_all[sel[good]] = ns_lo[good], ns_hi[good]
        cands.s_lo, cands.s_hi = s_lo_all, s_hi_all
        h_lo[sel[good]], h_hi[sel[good]] = nh_lo[good], nh_hi[good]
        # a turn whose command is the exit side's outward normal reaches it at the circle's extreme point
        # that way: it crosses the side's line before completing only when the centre lies strictly
        # beyond the line; a centre proved on or inside the line rules the candidate out (a centre on
        # it is the completion exactly on the border, which the completed-turn candidate covers)
        perp = self.L.cmd_out[k, a]
        if perp.any():
            l_lo, l_hi = self.L.side_line[k, a, 0], self.L.side_line[k, a, 1]
            f_lo = np.where(vertical, cx_lo, cy_lo)
            f_hi = np.where(vertical, cx_hi, cy_hi)
            inside = np.where(far, f_hi <= l_lo, f_lo >= l_hi)
            out["drop"] = np.zeros(len(cands), dtype=bool)
            out["drop"][sel[perp & inside & ok]] = True
            # and the centre of one that is not ruled out lies beyond the line: cut it there
            up, down = perp & ~inside & far, perp & ~inside & ~far
            cx_lo = np.where(up & vertical, np.maximum(cx_lo, l_lo), cx_lo)
            cx_hi = np.where(down & vertical, np.minimum(cx_hi, l_hi), cx_hi)
            cy_lo = np.where(up & ~vertical, np.maximum(cy_lo, l_lo), cy_lo)
            cy_hi = np.where(down & ~vertical, np.minimum(cy_hi, l_hi), cy_hi)
        keep = sel[ok]
        out["g"][keep] = g[ok]
        out["cx_lo"][keep], out["cx_hi"][keep] = cx_lo[ok], cx_hi[ok]
        out["cy_lo"][keep], out["cy_hi"][keep] = cy_lo[ok], cy_hi[ok]
        return out

    def _exact_state(self, cands: E.Candidates, krow: np.ndarray, code, hidx, h_lo, h_hi, circ: dict, side: Side,
                     br: "Branches", exact_heads, steps: int = 0):
        """Exact values of the candidates of border branches ``br`` (entering across ``side``), where the
        branch knows enough: the centre of the turn circle, the exit position, and the exit heading of
        a turn whose circle is centred exactly on the exit line.

        Every value is exact under the candidate's hypothesis (that it is the true continuation): an
        affine form ``coef * S + off`` with rational coefficients in at most one unknown ``S``, the
        true position of a branch on an exact heading along an axis (0, 90, 180 or 270 degrees).
        The entry point's coordinate across the border is the grid line; the other one is the
        branch's position, a form when it carries one (``qs``), else a new unknown.  A turn that
        starts on entry at an exact heading on an axis is centred at ``p + r (sin th, -cos th)``
        (clockwise; the opposite sign counter-clockwise); one that continues in the same direction
        keeps the parent's circle, and one that reverses is centred at ``2 p - c``.  A turn completed
        at a heading on an axis, or a straight flight along an axis, leaves with the free coordinate
        of its completion point.  A turn whose centre lies exactly on the exit line (a rational equal
        to it) leaves it perpendicularly: when that is the cell's command the turn completes exactly
        on the border (docs/model.md), and the candidate continues on the command's exact-heading line as
        the completed-turn candidate of the same state does.

        Two things follow that the enclosures alone cannot give.  A circle centred on a grid line
        whose turn ends exactly on a border is followed as the one state it is.  And a trajectory
        that comes back to the same exact heading line at the position form ``S`` itself (a
        periodic orbit through a continuum of positions, such as a circle around a point between
        cells) comes back with exactly the enclosure it started from, so its cycle closes.  The
        enclosures are intersected with the exact values; where an intersection would be empty the
        value is not used.  ``circ``, ``hidx``, ``h_lo``, ``h_hi`` and the candidates' positions are
        updated in place.
        """
        if not self.rules.exact_states:
            return
        n = len(br)
        if not len(cands) or not n:
            return
        if exact_heads is None:
            axis_row = np.zeros(n, dtype=bool)
        elif (br.hidx >= 0).all():  # on the exact-heading lines: tabulated
            axis_row = self._head_axis[br.bid, br.hidx]
        else:  # exact headings off the lines (qh): few
            axis_row = np.array([q % 90 == 0 for q in exact_heads], dtype=bool)
        rel = (br.qs >= 0) | (br.qcx >= 0) | (br.qcy >= 0) | (br.qn >= 0) | (br.qcn >= 0) | axis_row
        if exact_heads is not None and self.rules.line_offsets and steps >= _OFFSET_UNKNOWNS_AFTER:
            rel |= ~axis_row
        sel = np.nonzero((code == 3) & rel[cands.row])[0]
        if not len(sel):
            return
        L, T = self.L, self.L.T
        Q, lin = self._qv, self._lin
        d, r = T.d_exact, T.r_exact
        cands.s_lo, cands.s_hi = cands.s_lo.copy(), cands.s_hi.copy()
        vertical_entry = side in (Side.W, Side.E)
        new_sym: dict = {}  # the unknowns introduced here, per row (and kind)
        for m in sel.tolist():
            row = int(cands.row[m])
            k = int(krow[row])
            i, j = T.cells[k]
            ox, oy = i * d, j * d
            qs = int(br.qs[row])
            if qs >= 0:
                s_in = Q[qs]
            elif axis_row[row]:
                s_in = new_sym.get(row)
                if s_in is None:
                    s_in = new_sym[row] = self._new_unknown((float(br.s_lo[row]), float(br.s_hi[row])),
                                                            int(br.bid[row]), int(br.hidx[row]), int(br.node[row]))
            else:
                s_in = None
            if exact_heads is not None and not axis_row[row]:
                # an exact heading off the axes: follow the line's offset instead
                self._offset_step(m, row, cands, k, exact_heads[row] % 360, circ, hidx, br, new_sym, steps)
                continue
            # the entry point: the grid line across the border, the position along it
            if vertical_entry:
                px = (-1, Fraction(0), ox if side is Side.W else ox + d)
                py = lin([(1, s_in)], oy)
            else:
                py = (-1, Fraction(0), oy if side is Side.S else oy + d)
                px = lin([(1, s_in)], ox)
            t = int(cands.turn[m])
            kind = int(cands.kind[m])
            a = int(cands.exit[m])
            exit_side = SIDES[a]
            cmd = T.theta_c[k]
            ex_vertical = exit_side in (Side.W, Side.E)
            o_free = oy if ex_vertical else ox
            s_out = None
            if t == E.TURN_S:
                # straight from entry, along the command exactly; on an axis the free coordinate stays
                if cmd % 90 == 0 and a == SIDE_INDEX[side.opposite]:
                    s_out = s_in
            else:
                sg = 1 if t == E.TURN_R else -1
                pg = int(br.g[row])
                pcx = Q[int(br.qcx[row])] if br.qcx[row] >= 0 else None
                pcy = Q[int(br.qcy[row])] if br.qcy[row] >= 0 else None
                if pg == t:
                    cx, cy = pcx, pcy
                elif exact_heads is not None and axis_row[row]:
                    sn, cs = _AXIS_SINCOS[exact_heads[row] % 360]
                    cx, cy = lin([(1, px)], sg * r * sn), lin([(1, py)], -sg * r * cs)
                elif pg >= 0:
                    cx, cy = lin([(2, px), (-1, pcx)], 0), lin([(2, py), (-1, pcy)], 0)
                else:
                    cx = cy = None
                if pg == t and br.qcn[row] >= 0:
                    self._offset_circle(m, row, cands, k, circ, hidx, br, sg)
                if cx is None and cy is None:
                    continue
                if kind == E.KIND_C:
                    if hidx[m] < 0 and circ["g"][m] == t:
                        # leaves still turning on this circle: carry the exact centre, tighten its enclosure
                        for f, lo_f, hi_f in (("qcx", "cx_lo", "cx_hi"), ("qcy", "cy_lo", "cy_hi")):
                            q = cx if f == "qcx" else cy
                            if q is None:
                                continue
                            lo, hi = self._enclosure(q)
                            nl, nh = max(circ[lo_f][m], lo), min(circ[hi_f][m], hi)
                            if nl <= nh:
                                circ[f][m] = self._intern(q)
                                circ[lo_f][m], circ[hi_f][m] = nl, nh
                        if circ["qcx"][m] < 0:
                            cx = None
                        if circ["qcy"][m] < 0:
                            cy = None
                    line = (ox if exit_side is Side.W else ox + d) if ex_vertical else (oy if exit_side is Side.S else oy + d)
                    c_fixed, c_free = (cx, cy) if ex_vertical else (cy, cx)
                    if c_fixed is None or c_fixed[0] >= 0 or c_fixed[2] != line:
                        continue
                    # centred on the exit line: the exit is perpendicular to it, at c_free +- r (also a
                    # chord back out through the entry side, a half circle, on its exact heading)
                    plus_cw = exit_side in (Side.E, Side.S)
                    sigma = 1 if plus_cw == (t == E.TURN_R) else -1
                    s_out = lin([(1, c_free)], sigma * r - o_free)
                    if hidx[m] >= 0:
                        pass  # a chord: its heading is exact already, the position is what is new
                    elif _AXIS_OUT[exit_side] == cmd and L.cmd_hidx[k, a] >= 0:
                        # the turn completes exactly on the border: the command's exact-heading line
                        hidx[m] = L.cmd_hidx[k, a]
                        h_lo[m] = h_hi[m] = np.nan
                        circ["g"][m] = -1
                        for f in _CIRCLE_FIELDS:
                            circ[f][m] = np.nan
                        circ["qcx"][m] = circ["qcy"][m] = circ["qcn"][m] = -1
                    else:
                        # the heading is exactly the perpendicular one, which has no line on the next
                        # border: the branch stays numeric (a tight enclosure) and knows it exactly
                        hq = normalise_on_side(exit_side.opposite, _AXIS_OUT[exit_side])
                        lo, hi = self._heading_enclosure(hq)
                        nl, nh = max(h_lo[m], lo), min(h_hi[m], hi)
                        if nl <= nh:
                            h_lo[m], h_hi[m] = nl, nh
                            circ["qh"][m] = self._intern_heading(hq, (lo, hi))
                elif kind == E.KIND_CS and cmd % 90 == 0 and _AXIS_OUT[exit_side] == cmd:
                    # completes at the command on an axis, then flies straight out along it
                    sn, cs = _AXIS_SINCOS[cmd]
                    s_out = lin([(1, cy)], sg * r * cs - o_free) if ex_vertical else lin([(1, cx)], -sg * r * sn - o_free)
            if s_out is not None:
                self._exit_position(m, cands, circ, s_out)

    def _on_side(self, cands: E.Candidates, code, nb, hidx, h_lo, h_hi, circ: dict):
        """Continuing candidates with their exit positions cut to the exit side, ``[0, d]``.

        A candidate's hypothesis is that the configuration leaves through that side, so its position
        there lies on the side; an enclosure that reaches beyond an end (a branch whose exact form or
        circle puts it at a vertex, with rounding on either side) would otherwise carry positions of
        the neighbouring side into the next cell, where they are followed as if they were real.  A
        candidate whose enclosure lies wholly beyond an end is ruled out."""
        cont = np.nonzero(code == 3)[0]
        if not len(cont):
            return cands, code, nb, hidx, h_lo, h_hi
        d_hi = float(self.L.T.ops.bounds(self.L.T.d)[1])
        lo, hi = cands.s_lo[cont], cands.s_hi[cont]
        nl, nh = np.maximum(lo, 0.0), np.minimum(hi, d_hi)
        cands.s_lo, cands.s_hi = cands.s_lo.copy(), cands.s_hi.copy()
        cands.s_lo[cont], cands.s_hi[cont] = nl, nh
        gone = ~(nl <= nh)
        if not gone.any():
            return cands, code, nb, hidx, h_lo, h_hi
        circ["drop"] = np.zeros(len(cands), dtype=bool)
        circ["drop"][cont[gone]] = True
        return _drop_ruled_out(circ, cands, code, nb, hidx, h_lo, h_hi)

    def _exit_position(self, m, cands, circ, s_out: tuple):
        """Candidate ``m`` leaves at the exact position form ``s_out``: tighten its enclosure with it and
        carry it, unless the two are disjoint."""
        lo, hi = self._enclosure(s_out)
        nl, nh = max(cands.s_lo[m], lo), min(cands.s_hi[m], hi)
        if nl <= nh:
            cands.s_lo[m], cands.s_hi[m] = nl, nh
            circ["qs"][m] = self._intern(s_out)

    def _offset_step(self, m, row, cands, k, th, circ, hidx, br, new_sym, steps):
        """:meth:`_exact_state` for candidate ``m`` of a branch on the exact heading ``th`` (degrees,
        off the axes).  Its line offset ``n = -sin(th) x + cos(th) y`` is a form (``qn``), or a new
        unknown once the branch has been followed for a while.  A turn that starts on the line is
        centred at offset ``n - sg r`` on the same normal (``sg`` +1 clockwise, -1 counter-clockwise);
        a straight flight keeps the line."""
        qn = int(br.qn[row])
        if qn >= 0:
            n_in = self._qv[qn]
        elif self.rules.line_offsets and steps >= _OFFSET_UNKNOWNS_AFTER:
            n_in = new_sym.get(("n", row))
            if n_in is None:
                n_in = new_sym[("n", row)] = self._new_unknown(None, int(br.bid[row]), int(br.hidx[row]), int(br.node[row]))
        else:
            return
        t = int(cands.turn[m])
        if t == E.TURN_S:
            if hidx[m] >= 0:
                circ["qn"][m] = self._intern(n_in)
            return
        sg = 1 if t == E.TURN_R else -1
        centre = self._lin([(1, n_in)], -sg * self.L.T.r_exact)
        if int(cands.kind[m]) == E.KIND_C and hidx[m] < 0 and circ["g"][m] == t:
            circ["qcn"][m] = self._intern_centre_offset(th, centre)
        elif int(cands.kind[m]) == E.KIND_CS:
            self._offset_complete(m, cands, k, th, centre, circ, hidx, sg)

    def _offset_circle(self, m, row, cands, k, circ, hidx, br, sg):
        """A branch on a circle whose centre offset is known (``qcn``), turning on the same circle."""
        th, centre = self._qcn[int(br.qcn[row])]
        if int(cands.kind[m]) == E.KIND_C and hidx[m] < 0 and circ["g"][m] >= 0:
            circ["qcn"][m] = int(br.qcn[row])
        elif int(cands.kind[m]) == E.KIND_CS:
            self._offset_complete(m, cands, k, th, centre, circ, hidx, sg)

    def _offset_complete(self, m, cands, k, th, centre, circ, hidx, sg):
        """A turn with centre offset ``centre`` on the normal of ``th`` that completes at the command
        ``phi`` and leaves straight: when ``phi`` is ``th`` or ``th + 180`` degrees, the centre's offset
        on phi's normal is known, and the line flown out has offset ``n_phi(c) + sg r``.  On an axis
        that is the position along the exit border."""
        if hidx[m] < 0:
            return
        T = self.L.T
        phi = T.theta_c[k]
        dth = (phi - th) % 360
        if dth not in (0, 180):
            return
        n_out = self._lin([(1 if dth == 0 else -1, centre)], sg * T.r_exact)
        if phi % 90 == 0:
            # n = y, -x, -y, x for 0, 90, 180, 270 degrees; the position is the free coordinate
            i, j = T.cells[k]
            o_free = (j if phi in (0, 180) else i) * T.d_exact
            sign = 1 if phi in (0, 270) else -1
            self._exit_position(m, cands, circ, self._lin([(sign, n_out)], -o_free))
        else:
            circ["qn"][m] = self._intern(n_out)
