"""Cell maps against the independent reference simulator (vfexact.sim.cell_exit)."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import numpy as np
import pytest
from mpmath import mp

from vfexact.arith import FLOAT, IntervalOps, Tri
from vfexact.cellmaps import Branch, CellMap, PieceKey
from vfexact.geometry import HEADING_RANGE_DEG, Side, border_xy
from vfexact.scenario import Tie
from vfexact.sim import cell_exit

SIDES = (Side.W, Side.S, Side.E, Side.N)
TOL = 1e-9
IV = IntervalOps(113)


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
    x, y = border_xy(0, 0, side, s, d if digits is None else d)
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
    worst = 0.0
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
            worst = max(worst, err_s, err_h)
            assert err_s < TOL and err_h < TOL, (samples[k], got["s"][j], got["heading"][j], ref)
            compared += 1
    return compared, skipped, worst


def _check_intervals(samples, ops=IV):
    """Interval forward map encloses the simulator's 50-digit value and is narrower than 1e-12."""
    widest = 0.0
    n = 0
    for d, r, tc, side, s, th in samples:
        cm = CellMap(d, r, tc)
        got = cm.forward(side, s, th, ops)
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


def _check_partition_and_inverse(samples):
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
        # C inverse on the interval backend: the enclosure contains the entry
        for j in range(min(len(idx), 3)):
            p = pieces[which[j]]
            if p.key.kind == "C":
                b = cm.forward(side, s[j], th[j], IV)[0]
                s0, th0 = p.inverse(b.s, b.heading, IV)
                assert IV.contains(s0, mp.mpf(s[j])) or abs(IV.mid(s0) - s[j]) < 1e-20
                assert abs(IV.mid(s0) - s[j]) < 1e-9 and _angle_diff(IV.mid(th0), th[j]) < 1e-9
                inverse_checked += 1
            elif p.key.kind == "CS":
                lam = p.level(s[j], th[j], FLOAT)
                assert abs(p.exit_of_level(lam, FLOAT) - got["s"][j]) < 1e-9
                assert abs(p.level_of_exit(got["s"][j], FLOAT) - lam) < 1e-9
                assert _angle_diff(p.level_curve_theta(lam, s[j], FLOAT), th[j]) < 1e-7
    return inverse_checked


def test_forward_matches_simulator_fast():
    compared, skipped, worst = _check_against_sim(_samples(5000, seed=1))
    assert compared >= 4990 and worst < TOL


@pytest.mark.slow
def test_forward_matches_simulator_100k():
    compared, skipped, worst = _check_against_sim(_samples(100_000, seed=2))
    assert compared >= 99_900 and worst < TOL


def test_interval_enclosures_fast():
    n, widest = _check_intervals(_samples(1500, seed=3))
    assert n >= 1490


@pytest.mark.slow
def test_interval_enclosures_slow():
    n, widest = _check_intervals(_samples(20_000, seed=4))
    assert n >= 19_900


def test_partition_and_inverse_fast():
    assert _check_partition_and_inverse(_samples(5000, seed=5)) > 50


@pytest.mark.slow
def test_partition_and_inverse_100k():
    assert _check_partition_and_inverse(_samples(100_000, seed=6)) > 1000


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
