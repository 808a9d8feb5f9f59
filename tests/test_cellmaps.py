"""Cell maps against the independent reference simulator (vfexact.sim.cell_exit)."""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import random
from fractions import Fraction

import numpy as np
import pytest
from mpmath import mp

from vfexact.arith import FLOAT, IntervalOps, Tri, ball_ops
from vfexact.cellmaps import Branch, CellMap, PieceKey
from vfexact.geometry import HEADING_RANGE_DEG, Side, border_xy
from vfexact.scenario import Tie
from vfexact.sim import cell_exit

SIDES = (Side.W, Side.S, Side.E, Side.N)
TOL = 1e-9
IV = IntervalOps(113)
BALL = ball_ops(113) or IV


def _samples(n, seed):
    """n random (cell, side, s, theta) with r/d in [0.3, 10] (log-uniform), all commands and sides."""
    rng = random.Random(seed)
    cells = []
    for _ in range(max(1, n // 25)):  # random cells, each used for ~25 samples (keeps batches vectorised)
        d = Fraction(rng.choice([1, 2, 5, 10]))
        ratio = math.exp(rng.uniform(math.log(0.3), math.log(10)))
        r = Fraction(ratio).limit_denominator(1000) * d
        # commands: many "round" exact values (multiples of 7.5 deg) and arbitrary decimals
        tc = Fraction(rng.randrange(48) * 15, 2) if rng.random() < 0.3 else Fraction(rng.randrange(360000), 1000)
        cells.append((d, r, tc))
    out = []
    for _ in range(n):
        d, r, tc = rng.choice(cells)
        side = rng.choice(SIDES)
        lo, hi = HEADING_RANGE_DEG[side]
        s = rng.uniform(0, 1) * float(d)
        th = math.radians(lo + (hi - lo) * rng.uniform(0.0005, 0.9995))
        out.append((d, r, tc, side, s, th))
    return out


def _ref(d, r, tc, side, s, th, digits=None):
    x, y = border_xy(0, 0, side, s, d)
    x, y = float(x), float(y)
    return cell_exit(d, r, tc, Tie.BOTH, x, y, th, digits=digits)


def _ref_s(side, br):
    return br.x if side.horizontal else br.y


def _angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def _check_against_sim(samples):
    """Float batch forward map vs the simulator: path type, exit side, position, heading."""
    groups: dict = {}
    for k, (d, r, tc, side, s, th) in enumerate(samples):
        groups.setdefault((d, r, tc, side), []).append(k)
    compared = skipped = 0
    worst_s = worst_h = 0.0
    for (d, r, tc, side), idx in groups.items():
        cm = CellMap(d, r, tc)
        s = np.array([samples[k][4] for k in idx])
        th = np.array([samples[k][5] for k in idx])
        got = cm.forward_batch(side, s, th)
        for j, k in enumerate(idx):
            ref = _ref(d, r, tc, side, s[j], th[j])
            assert len(ref) == 1
            ref = ref[0]
            if ref.exit_side is None:  # through a vertex: measure zero
                skipped += 1
                continue
            kind = got["kind"][j]
            ptype = got["turn"][j] + ("S" if kind == "CS" else "")
            assert ptype == ref.path_type, (samples[k], ptype, ref)
            assert got["exit"][j] == ref.exit_side.value, (samples[k], got["exit"][j], ref)
            err_s = abs(got["s"][j] - _ref_s(ref.exit_side, ref))
            if isinstance(ref.heading, Fraction):
                assert kind == "CS"
                err_h = _angle_diff(got["heading"][j], float(ref.heading) * math.pi / 180)
            else:
                err_h = _angle_diff(got["heading"][j], ref.heading)
            worst_s, worst_h = max(worst_s, err_s), max(worst_h, err_h)
            assert err_s < TOL and err_h < TOL, (samples[k], got["s"][j], got["heading"][j], ref)
            compared += 1
    return compared, skipped, worst_s, worst_h


def _check_intervals(samples, ops=IV):
    """Interval forward map encloses the simulator's 50-digit value and is narrower than 1e-12."""
    widest = 0.0
    n = 0
    for d, r, tc, side, s, th in samples:
        cm = CellMap(d, r, tc)
        got = cm.forward(side, s, th, ops)
        # same sample, same continuation as the simulator (ties have measure zero here)
        assert len(got) == 1
        b = got[0]
        assert isinstance(b, Branch), (d, r, tc, side, s, th, b)
        ref = _ref(d, r, tc, side, s, th, digits=50)[0]
        if ref.exit_side is None:
            continue
        assert b.exit_side is ref.exit_side and b.path_type == ref.path_type
        with mp.workdps(50):
            v = _ref_s(ref.exit_side, ref)
            lo, hi = ops.bounds(b.s)
            slack = mp.mpf(10) ** -40  # the reference's own 50-digit error
            assert lo - slack <= v <= hi + slack, (d, r, tc, side, s, th, b.s, v)
            widest = max(widest, float(hi - lo))
            if isinstance(ref.heading, Fraction):
                assert b.heading % 360 == ref.heading % 360
            else:
                lo, hi = ops.bounds(b.heading)
                twopi = 2 * mp.pi
                v = ref.heading + twopi * mp.floor((lo - ref.heading) / twopi + mp.mpf("0.5"))
                assert lo - slack <= v <= hi + slack, (d, r, tc, side, s, th, b.heading, ref.heading)
                widest = max(widest, float(hi - lo))
        n += 1
    assert widest < 1e-12
    return n, widest


def _check_partition_and_inverse(samples, ops=IV):
    """Each sample lies in exactly one piece (float batch over all pieces) and the piece is
    forward's; C inverse and CS level primitives agree with forward."""
    groups: dict = {}
    for k, smp in enumerate(samples):
        groups.setdefault(smp[:4], []).append(k)
    inverse_checked = 0
    for (d, r, tc, side), idx in groups.items():
        cm = CellMap(d, r, tc)
        s = np.array([samples[k][4] for k in idx])
        th = np.array([samples[k][5] for k in idx])
        got = cm.forward_batch(side, s, th)
        pieces = cm.pieces(side)
        count = np.zeros(len(idx), dtype=int)
        which = np.full(len(idx), -1)
        for p_i, p in enumerate(pieces):
            if p.key.kind == "S":
                continue
            inside = np.asarray(p.contains(s, th, FLOAT))
            count += inside
            which[inside] = p_i
        assert np.all(count == 1), (d, r, tc, side, count)
        for j in range(len(idx)):
            key = pieces[which[j]].key
            assert key.turn == got["turn"][j] and key.kind == got["kind"][j] and key.exit.value == got["exit"][j]
        # C inverse on a rigorous backend: the enclosure contains the entry
        for j in range(min(len(idx), 3)):
            p = pieces[which[j]]
            if p.key.kind == "C":
                b = cm.forward(side, s[j], th[j], ops)[0]
                s0, th0 = p.inverse(b.s, b.heading, ops)
                assert ops.contains(s0, mp.mpf(s[j])) or abs(ops.mid(s0) - s[j]) < 1e-20
                assert abs(ops.mid(s0) - s[j]) < 1e-9 and _angle_diff(ops.mid(th0), th[j]) < 1e-9
                inverse_checked += 1
            elif p.key.kind == "CS":
                lam = p.level(s[j], th[j], FLOAT)
                assert abs(p.exit_of_level(lam, FLOAT) - got["s"][j]) < 1e-9
                assert abs(p.level_of_exit(got["s"][j], FLOAT) - lam) < 1e-9
                assert _angle_diff(p.level_curve_theta(lam, s[j], FLOAT), th[j]) < 1e-7
    return inverse_checked


def _chunks(samples, n=8):
    """Split samples into n interleaved chunks (for both cores)."""
    return [samples[i::n] for i in range(n)]


def _pmap(fn, chunks):
    """fn over chunks on every core (fork: the children share this module's state)."""
    procs = min(len(chunks), os.cpu_count() or 1)
    if procs < 2:
        return [fn(c) for c in chunks]
    with multiprocessing.get_context("fork").Pool(procs) as pool:
        return pool.map(fn, chunks)


#: the float agreement test and the 100k enclosure test run on these samples
SAMPLES_100K = dict(n=100_000, seed=2)


def test_forward_matches_simulator_fast():
    compared, skipped, worst_s, worst_h = _check_against_sim(_samples(5000, seed=1))
    assert compared >= 4990 and max(worst_s, worst_h) < TOL


@pytest.mark.slow
def test_forward_matches_simulator_100k():
    compared, skipped, worst_s, worst_h = _check_against_sim(_samples(**SAMPLES_100K))
    assert compared >= 99_900 and max(worst_s, worst_h) < TOL


def test_interval_enclosures_fast():
    n, widest = _check_intervals(_samples(1500, seed=3))
    assert n >= 1490


def test_ball_enclosures_fast():
    if BALL is IV:
        pytest.skip("python-flint not installed")
    n, widest = _check_intervals(_samples(1500, seed=3), BALL)
    assert n >= 1490


@pytest.mark.slow
def test_interval_enclosures_100k():
    """The float agreement test's 100,000 samples: the rigorous enclosures (python-flint balls
    at 113 bits; mpmath intervals without python-flint) contain the simulator's 50-digit exit
    and are narrower than 1e-12.  Both cores."""
    results = _pmap(functools.partial(_check_intervals, ops=BALL), _chunks(_samples(**SAMPLES_100K)))
    assert sum(n for n, _ in results) >= 99_900
    assert max(w for _, w in results) < 1e-12


@pytest.mark.slow
def test_interval_enclosures_mpmath_slow():
    """mpmath intervals on the first 5,000 of the same samples."""
    results = _pmap(functools.partial(_check_intervals, ops=IV), _chunks(_samples(**SAMPLES_100K)[:5000], 2))
    assert sum(n for n, _ in results) >= 4990


def test_partition_and_inverse_fast():
    assert _check_partition_and_inverse(_samples(5000, seed=5)) > 50


@pytest.mark.slow
def test_partition_and_inverse_100k():
    """Partition on 100,000 samples; the C inverse checks there use python-flint balls (mpmath
    intervals in the fast test)."""
    samples = _samples(100_000, seed=6)
    groups: dict = {}
    for smp in samples:
        groups.setdefault(smp[:4], []).append(smp)
    chunks = _chunks([g for g in groups.values()], 8)
    counts = _pmap(functools.partial(_partition_groups, ops=BALL), chunks)
    assert sum(counts) > 1000


def _partition_groups(groups, ops):
    return _check_partition_and_inverse([smp for g in groups for smp in g], ops)


def test_interval_pieces_partition_subset():
    """Rigorous piece membership: exactly one piece says YES, the others NO."""
    for d, r, tc, side, s, th in _samples(150, seed=7):
        cm = CellMap(d, r, tc)
        votes = [p.contains(s, th, IV) for p in cm.pieces(side) if p.key.kind != "S"]
        assert votes.count(Tri.YES) == 1 and votes.count(Tri.UNKNOWN) == 0


@pytest.mark.parametrize("r", [Fraction(3, 10), Fraction(1, 2), 1, 3])
def test_small_radius_and_return_through_entry(r):
    """r <= d: a full circle fits, paths may leave through the entry side (vs simulator)."""
    cm = CellMap(1, r, 180)
    # entering from the south heading north-east-ish, command west: a left turn of ~135 deg
    b = cm.forward(Side.S, 0.9, math.radians(45), IV)[0]
    ref = cell_exit(1, r, Fraction(180), Tie.BOTH, 0.9, 0.0, math.radians(45))[0]
    assert b.exit_side is ref.exit_side and b.path_type == ref.path_type
    assert abs(IV.mid(b.s) - _ref_s(ref.exit_side, ref)) < 1e-12


def test_exact_ties_and_straight():
    """Exact headings: error 180 follows the tie policy; error 0 flies straight (vs simulator)."""
    for tie, n in ((Tie.BOTH, 2), (Tie.LEFT, 1), (Tie.RIGHT, 1)):
        cm = CellMap(1, 2, 270, tie)
        got = cm.forward(Side.S, Fraction(1, 2), Fraction(90), IV)
        assert len(got) == n
        ref = cell_exit(1, 2, Fraction(270), tie, 0.5, 0.0, Fraction(90))
        assert sorted(b.path_type for b in got) == sorted(x.path_type for x in ref)
        for b in got:
            x = next(x for x in ref if x.path_type == b.path_type)
            assert b.exit_side is x.exit_side
            assert abs(IV.mid(b.s) - _ref_s(x.exit_side, x)) < 1e-12
    cm = CellMap(1, 2, Fraction(333, 10))
    (b,) = cm.forward(Side.W, Fraction(1, 3), Fraction(333, 10), IV)
    ref = cell_exit(1, 2, Fraction(333, 10), Tie.BOTH, 0.0, 1 / 3, Fraction(333, 10))[0]
    assert b.path_type == "S" == ref.path_type and b.exit_side is ref.exit_side
    assert b.heading == Fraction(333, 10)
    assert abs(IV.mid(b.s) - _ref_s(ref.exit_side, ref)) < 1e-12


def test_cs_exit_heading_is_exact_and_in_next_range():
    cm = CellMap(1, Fraction(1, 2), 200)
    for side in SIDES:
        for b in cm.forward(side, 0.5, math.radians(sum(HEADING_RANGE_DEG[side]) / 2 + 10), IV):
            if isinstance(b, Branch) and b.piece.kind == "CS":
                lo, hi = HEADING_RANGE_DEG[b.exit_side.opposite]
                assert isinstance(b.heading, Fraction) and lo < b.heading < hi and b.heading % 360 == 200


# ---------------------------------------------------------------------------
# Theta / Phi curves
# ---------------------------------------------------------------------------

def _cells(n, seed):
    """n random cells (d, r, theta_c) with r/d in [0.3, 10] (log-uniform) and arbitrary commands."""
    return [(d, r, tc) for d, r, tc, *_ in _samples(25 * n, seed)[::25]]


def _norm_rad(side, th):
    """Heading (radians) represented in the entry range of ``side`` (mod 2 pi)."""
    lo = math.radians(HEADING_RANGE_DEG[side][0])
    return lo + np.mod(np.asarray(th, dtype=float) - lo, 2 * np.pi)


def _in_range(side, th):
    lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
    return (th > lo) & (th < hi)


def _in_closed_range(side, th):
    lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
    return (th >= lo - 1e-12) & (th <= hi + 1e-12)


NUDGE = 1e-10
#: nudge directions in the (s, theta) plane, none along an axis (the constant-heading and
#: entry-end families are axis-parallel lines)
_NUDGES = [(math.cos(a), math.sin(a)) for a in np.linspace(0, 2 * math.pi, 8, endpoint=False) + math.pi / 8]


def _classify(cm, side, s, th):
    """(turn, kind, exit) strings per entry point, from the float forward map."""
    got = cm.forward_batch(side, s, th)
    return np.char.add(np.char.add(got["turn"], got["kind"]), got["exit"])


def _key_str(key):
    return key.turn + key.kind + key.exit.value


def _on_phi(curve, ops, s1, th1, tol=1e-9):
    """Distance-type check that (s1, th1) lies on an image curve: an explicit branch
    theta' = Phi(s') or the vertical component s' = position matches (float backend)."""
    best = np.full(np.shape(s1), np.inf)
    if curve.branches is not None:
        for b in curve.branches(ops, s1):
            best = np.fmin(best, np.where(np.isfinite(b), _angle_diff_arr(b, th1), np.inf))
    if curve.position is not None:
        best = np.fmin(best, np.abs(s1 - float(curve.position(ops))))
    return best


def _angle_diff_arr(a, b):
    return np.abs(np.mod(np.asarray(a) - np.asarray(b) + np.pi, 2 * np.pi) - np.pi)


def _check_phi_point_ball(p, src, img, branch, t, closed_form):
    """One Theta-curve point's image vs its Phi curve on the ball backend (113 bits), to 1e-9."""
    with BALL.scope():
        tv = BALL.value(float(t))
        ps, pth = src.parametric(BALL, tv)[branch]
        qs, qth = img.parametric(BALL, tv)[branch]
        fs, fth = p.exit(ps, pth, BALL)
        assert abs(BALL.mid(qs) - BALL.mid(fs)) < TOL and _angle_diff(BALL.mid(qth), BALL.mid(fth)) < TOL, (
            p.cell, p.key, src.name, t, ps, pth, qs, qth, fs, fth)
        if closed_form:
            best = min(_angle_diff(BALL.mid(b), BALL.mid(fth)) for b in img.branches(BALL, fs)
                       if math.isfinite(BALL.mid(b)))
            if img.position is not None:
                best = min(best, abs(BALL.mid(img.position(BALL)) - BALL.mid(fs)))
            assert best < TOL, (p.key, img.name, best)


def _check_phi_on_boundaries(cells, per_curve=6, seed=0):
    """Points of every piece's Theta curves that lie in the closure of the piece map onto the
    matching Phi curve: the piece's closed-form exit at the point equals the Phi curve's
    parametric value, lies on its explicit / implicit form (1e-9), and agrees with the
    simulator run from a point just inside the piece."""
    rng = random.Random(seed)
    stats = {"points": 0, "boundary": 0, "sim": 0, "ball": 0, "families": set(), "closure_families": set()}
    for d, r, tc in cells:
        cm = CellMap(d, r, tc)
        df = float(d)
        for side in SIDES:
            lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
            for p in cm.pieces(side):
                if p.key.kind == "S":
                    continue
                assert len(p.boundary) == len(p.image_boundary)
                want = _key_str(p.key)
                for src, img in zip(p.boundary, p.image_boundary):
                    assert src.name in img.name and src.parameter == img.parameter
                    if src.parameter == "s":
                        t = np.array([rng.uniform(0, df) for _ in range(per_curve)])
                    else:
                        t = np.array([rng.uniform(lo, hi) for _ in range(per_curve)])
                    with np.errstate(all="ignore"):
                        pts = src.parametric(FLOAT, t)
                        ims = img.parametric(FLOAT, t)
                    assert len(pts) == len(ims)
                    for branch, ((ps, pth), (qs, qth)) in enumerate(zip(pts, ims)):
                        ps, pth, qs, qth = (
                            np.array(a, dtype=float)
                            for a in np.broadcast_arrays(*(np.asarray(v, float) for v in (ps, pth, qs, qth)), t)[:4]
                        )
                        pth = _norm_rad(side, pth)
                        ok = np.isfinite(ps) & np.isfinite(pth) & (ps >= 0) & (ps <= df) & _in_closed_range(side, pth)
                        # where a branch does not exist the float backend clips acos/asin: not a curve point
                        with np.errstate(all="ignore"):
                            g = np.broadcast_to(np.asarray(src.implicit(FLOAT, ps, pth), float), ps.shape)
                        ok &= np.abs(g) < 1e-9 * (df + float(r)) ** 2
                        ps, pth, qs, qth = ps[ok], pth[ok], qs[ok], qth[ok]
                        if not ps.size:
                            continue
                        # closure of the piece: some nudged point (NUDGE away) is in the piece
                        ux, uy = (np.array(v)[:, None] for v in zip(*_NUDGES))
                        ns, nt = ps + NUDGE * df * ux, pth + NUDGE * uy  # (nudges, points)
                        valid = (ns >= 0) & (ns <= df) & _in_range(side, nt)
                        cls = _classify(cm, side, np.clip(ns, 0, df).ravel(), nt.ravel()).reshape(ns.shape)
                        hit = valid & (cls == want)
                        inside = hit.any(axis=0)
                        outside = (valid & (cls != want)).any(axis=0)
                        k = hit.argmax(axis=0)
                        first_in = np.stack([ns[k, np.arange(ps.size)], nt[k, np.arange(ps.size)]], axis=1)
                        if not inside.any():
                            continue
                        # a point of turn_on_X whose turn ends after the path left through X is inside
                        # the piece and its image is not on theta' = theta_c: there, only the part of the
                        # family on the piece's boundary is mapped onto the closed form
                        closed_form = outside[inside] if (src.family or "").startswith("turn_on_") else np.ones(int(inside.sum()), bool)
                        ps, pth, qs, qth = ps[inside], pth[inside], qs[inside], qth[inside]
                        fs, fth = p.exit(ps, pth, FLOAT)
                        fs = np.broadcast_to(np.asarray(fs, float), ps.shape)
                        if p.key.kind == "CS":
                            assert isinstance(fth, Fraction) and fth % 360 == cm.theta_c
                            fth = np.full(ps.shape, float(fth) * math.pi / 180)
                        else:
                            fth = np.broadcast_to(np.asarray(fth, float), ps.shape)
                        # Near-grazing exits (heading within 1e-3 of the exit side) are ill-conditioned:
                        # the exit moves like the square root of the distance to the tangency, so the
                        # float rounding of the point alone costs up to ~sqrt(r * 1e-16).  Those points
                        # are checked on the ball backend at 113 bits instead (same tolerance).
                        if p.key.kind == "C":
                            ex = p.key.exit.opposite
                            elo, ehi = (math.radians(v) for v in HEADING_RANGE_DEG[ex])
                            g = _norm_rad(ex, fth)
                            grazing = (np.minimum(g - elo, ehi - g) < 1e-3)
                        else:
                            grazing = np.zeros(ps.size, bool)
                        well = ~grazing
                        # the Phi curve's parametric form is the image of the Theta curve's point
                        assert np.all(np.abs(qs - fs)[well] < TOL), (p.key, src.name, qs, fs)
                        assert np.all(_angle_diff_arr(qth, fth)[well] < TOL), (p.key, src.name, qth, fth)
                        # and the image lies on the Phi curve's closed (explicit) form
                        with np.errstate(all="ignore"):
                            sel = closed_form & well
                            cs, cth = fs[sel], fth[sel]
                            if p.key.kind == "C":
                                dist = _on_phi(img, FLOAT, cs, cth)
                                assert np.all(dist < TOL), (str(p.key), img.name, cm, ps, pth, cs, cth, dist)
                                scale = (df + float(r)) ** 2
                                imp = np.abs(img.implicit(FLOAT, cs, cth))
                                assert np.all(imp < 1e-9 * scale), (str(p.key), img.name, cm, cs, cth, imp)
                            else:
                                assert np.all(np.abs(img.implicit(FLOAT, cs, cth)) < TOL)
                        tsel = np.broadcast_to(t, ok.shape)[ok][inside]
                        for j in np.nonzero(grazing)[0][:3]:
                            _check_phi_point_ball(p, src, img, branch, tsel[j], closed_form[j])
                            stats["ball"] += 1
                        # the simulator from a point just inside the piece ends next to the image point
                        for j in range(min(2, ps.size)):
                            ns, nt = first_in[inside][j]
                            ref = _ref(d, r, tc, side, ns, nt)[0]
                            if ref.exit_side is None:
                                continue  # through a vertex: measure zero
                            assert ref.path_type == p.key.path_type and ref.exit_side is p.key.exit, (p.key, ref)
                            rh = float(ref.heading) * math.pi / 180 if isinstance(ref.heading, Fraction) else ref.heading
                            # exits move like sqrt(distance) near a tangency
                            tol = 4 * math.sqrt((df + float(r)) * NUDGE * (df + 1)) + 1e-9
                            assert abs(_ref_s(ref.exit_side, ref) - fs[j]) < tol * (df + 1), (
                                p.key, src.name, cm, ps[j], pth[j], ns, nt, ref, fs[j], fth[j])
                            assert _angle_diff(rh, fth[j]) < tol, (p.key, src.name)
                            stats["sim"] += 1
                        stats["points"] += int(ps.size)
                        stats["boundary"] += int(outside[inside].sum())
                        stats["closure_families"].add(src.family)
                        if outside[inside].any():
                            stats["families"].add(src.family)
    return stats


def _check_phi_bounds_image(cells, samples_per_piece=40, splits=4, seed=0):
    """Completeness of the Phi curves of C pieces: at the exit position s' of an interior point's
    image, the headings between two consecutive Phi crossings (or heading-range ends) are either
    all in the image or none is.  Checked on the interval containing the image heading: every
    heading drawn from it must invert (closed-form C inverse) to an entry in the piece that
    maps back onto it.  A missing Phi family shows up as an entry outside the piece."""
    rng = np.random.default_rng(seed)
    checked = 0
    for d, r, tc in cells:
        cm = CellMap(d, r, tc)
        df = float(d)
        for side in SIDES:
            lo, hi = (math.radians(v) for v in HEADING_RANGE_DEG[side])
            s = rng.uniform(0, df, 400)
            th = rng.uniform(lo + 1e-6, hi - 1e-6, 400)
            cls = _classify(cm, side, s, th)
            for p in cm.pieces(side):
                if p.key.kind != "C":
                    continue
                idx = np.nonzero(cls == _key_str(p.key))[0][:samples_per_piece]
                if not idx.size:
                    continue
                ex = p.key.exit.opposite
                elo, ehi = (math.radians(v) for v in HEADING_RANGE_DEG[ex])
                s1, th1 = p.exit(s[idx], th[idx], FLOAT)
                th1 = _norm_rad(ex, th1)
                # candidate endpoints at s1: every explicit branch of every Phi curve
                cuts = [np.full(idx.size, elo), np.full(idx.size, ehi)]
                with np.errstate(all="ignore"):
                    for c in p.image_boundary:
                        for b in c.branches(FLOAT, s1):
                            b = np.broadcast_to(np.asarray(b, float), s1.shape)
                            cuts.append(np.where(np.isfinite(b), _norm_rad(ex, b), np.nan))
                cuts = np.stack(cuts, axis=1)
                below = np.where(cuts < th1[:, None], cuts, -np.inf).max(axis=1)
                above = np.where(cuts > th1[:, None], cuts, np.inf).min(axis=1)
                assert np.all(np.isfinite(below) & np.isfinite(above))
                for _ in range(splits):
                    f = rng.uniform(0.02, 0.98, idx.size)
                    t1 = below + f * (above - below)
                    s0, th0 = p.inverse(s1, t1, FLOAT)
                    th0 = _norm_rad(side, th0)
                    okd = (s0 > -1e-9 * df) & (s0 < df * (1 + 1e-9)) & _in_range(side, th0)
                    assert np.all(okd), (cm, side, p.key, s1[~okd], t1[~okd], s0[~okd], th0[~okd])
                    back = _classify(cm, side, np.clip(s0, 0, df), th0)
                    assert np.all(back == _key_str(p.key)), (cm, side, p.key, s1, t1, back)
                    bs, bth = p.exit(np.clip(s0, 0, df), th0, FLOAT)
                    assert np.all(np.abs(bs - s1) < 1e-7) and np.all(_angle_diff_arr(bth, t1) < 1e-7)
                    checked += idx.size
    return checked


ALL_FAMILIES = {
    "entry_0", "entry_d", "heading_0", "heading_pi", "tie", "straight", "tangent_E", "tangent_N", "tangent_W",
    "corner_NE", "corner_NW", "corner_SW", "turn_on_E", "turn_on_N", "turn_on_S", "turn_on_W", None,
}


def test_every_piece_pairs_its_theta_curves_with_phi_curves():
    """Each piece lists one image curve per domain curve, for the same family; C pieces have
    the explicit form on every Phi curve, and a vertical component exactly where the family's
    circles pass through a point of the exit side."""
    cm = CellMap(1, 2, Fraction(333, 10))
    for side in SIDES:
        for p in cm.pieces(side):
            if p.key.kind == "S":
                continue
            assert [c.family for c in p.boundary] == [c.family for c in p.image_boundary]
            assert all(c.parametric is not None for c in p.boundary + p.image_boundary)
            if p.key.kind == "C":
                assert all(c.branches is not None for c in p.image_boundary)
                vertical = {c.name for c in p.image_boundary if c.position is not None}
                corners = {c.name for c in p.image_boundary if "corner_" in c.name and p.key.exit.value in c.name[-2:]}
                assert corners <= vertical, (p.key, corners, vertical)


def test_phi_curves_are_images_of_theta_curves_fast():
    stats = _check_phi_on_boundaries(_cells(6, seed=11))
    assert stats["points"] > 2000 and stats["boundary"] > 1000 and stats["sim"] > 1000
    assert len(stats["closure_families"]) >= 15 and len(stats["families"]) >= 10, stats


@pytest.mark.slow
def test_phi_curves_are_images_of_theta_curves_slow():
    stats = _check_phi_on_boundaries(_cells(60, seed=21), per_curve=8, seed=1)
    assert stats["points"] > 25_000 and stats["sim"] > 10_000
    assert stats["closure_families"] == ALL_FAMILIES, stats["closure_families"]
    assert len(stats["families"]) >= 12, stats["families"]


def test_phi_curves_bound_the_image_fast():
    assert _check_phi_bounds_image(_cells(10, seed=12)) > 10_000


@pytest.mark.slow
def test_phi_curves_bound_the_image_slow():
    assert _check_phi_bounds_image(_cells(200, seed=22), samples_per_piece=60) > 300_000
