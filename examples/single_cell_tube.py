"""The single cell of Figs. 6-7: the closed-form tube of the east border against the verifier.

Run from the repository root:

    python examples/single_cell_tube.py [--samples N] [--plot FILE.png]

The scenario is ``examples/single-cell/scenario.json``: one free cell
``[0, 1]^2`` (d = 1 m) commanding 0 degrees, turning radius r = 5 m, an
obstacle cell to its east and ``outside = "exit"``, so the only restricted
airspace the cell can reach is its east (right) border.  On each of its three
entry borders (west, south, north) the unsafe set is the border-to-border
backward reachable tube of the east border, ``B(R, r, 0)`` restricted to that
border.  Its boundary curves Theta_min / Theta_max are derived by hand in
``examples/single-cell/README.md``; this script evaluates those formulas
(nothing here is computed by vfexact), prints them next to the verifier's
outer and inner sets, and checks

* every inner box lies strictly inside the closed-form region,
* every sampled point of the closed-form region lies in an outer box,
* ``classify`` agrees with the closed form on random border points at least
  ``MARGIN_DEG`` degrees away from the boundary curves,
* the closed-form area of each set lies between the verifier's inner and
  outer areas.

It exits with status 1 if a check fails.  ``--plot`` draws the curves and
the boxes (needs matplotlib, which vfexact does not depend on).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import mpmath
import numpy as np

D = 1.0  # cell size, metres
R = 5.0  # turning radius, metres
SCENARIO = Path(__file__).resolve().parent / "single-cell" / "scenario.json"
MARGIN_DEG = 1.0  # classify is compared only this far (in heading) from the boundary
S_MARGIN = 0.01  # ... and this far (in metres) from the ends of the border
S1 = math.sqrt(R * R - D * D) - (R - D)  # = sqrt(24) - 4: where the west-border curve changes branch

# -- the closed form (examples/single-cell/README.md) ------------------------------------------------


def rise_west(theta: float) -> float:
    """How far a right turn from the west border x = 0 at heading theta in (0, pi/2) rises before x = d."""
    if R * math.sin(theta) <= D:  # the turn completes inside the cell, then flies east (RS)
        return R * (1 - math.cos(theta))
    return -R * math.cos(theta) + math.sqrt(R * R - (R * math.sin(theta) - D) ** 2)  # C: x = d on the arc


def theta_max_west(s: float) -> float:
    """Theta_max on the west border at height s in [0, d] (radians): the right turn that ends at the vertex (d, d)."""
    if s >= S1:  # RS branch: d - r (1 - cos theta) = s
        return math.acos((s + R - D) / R)
    a = D - s  # C branch: the circle tangent at (0, s) to theta passes through (d, d)
    return math.atan2(a, D) + math.asin(math.hypot(D, a) / (2 * R))


def theta_min_west(s: float) -> float:
    """Theta_min on the west border: the mirror image of Theta_max in the horizontal midline."""
    return -theta_max_west(D - s)


def theta_max_south(x: float) -> float:
    """Theta_max on the south border at x in [0, d] (radians): the right turn through the vertex (d, d)."""
    b = D - x
    return math.atan2(D, b) + math.asin(math.hypot(D, b) / (2 * R))


def theta_min_north(x: float) -> float:
    """Theta_min on the north border (radians, in (pi, 2 pi)): the mirror image of the south border."""
    return 2 * math.pi - theta_max_south(x)


# the region on each entry border, as (lower curve, upper curve) in the border's heading range (radians);
# on the south and north borders one of the two is the end of the heading range itself
CURVES = {
    "W": (theta_min_west, theta_max_west),
    "S": (lambda s: 0.0, theta_max_south),
    "N": (theta_min_north, lambda s: 2 * math.pi),
}
RANGE_END = {"W": (False, False), "S": (True, False), "N": (False, True)}  # (lower, upper) curve is a range end


def in_tube(side: str, s: float, theta: float) -> bool:
    lo, hi = CURVES[side]
    return lo(s) <= theta <= hi(s)


def boundary_distance(side: str, s: float, theta: float) -> float:
    """Distance in heading (radians) from the nearer boundary curve of the region (the border ends count)."""
    lo, hi = CURVES[side]
    lo_end, hi_end = RANGE_END[side]
    return min(math.inf if lo_end else abs(theta - lo(s)), math.inf if hi_end else abs(theta - hi(s)))


def closed_form_area(side: str) -> float:
    """The 2-D measure (m rad) of the region, by quadrature of Theta_max - Theta_min."""
    lo, hi = CURVES[side]
    breaks = [0, D - S1, S1, D] if side == "W" else [0, D]  # the west curves change branch at S1 and d - S1
    f = lambda s: hi(float(s)) - lo(float(s))  # noqa: E731
    return float(mpmath.quad(f, breaks))


def border_point(side: str, s: float) -> tuple[float, float]:
    return {"W": (0.0, s), "S": (s, 0.0), "N": (s, D)}[side]


# -- the comparison -----------------------------------------------------------------------------------


def _box_of(edges: np.ndarray, v: float) -> list[int]:
    """Indices of the boxes whose closed range contains v (two on a shared edge)."""
    n = len(edges) - 1
    k = int(np.searchsorted(edges, v, side="right")) - 1
    out = [k] if 0 <= k < n else []
    if 0 < k <= n and edges[k] == v:
        out.append(k - 1)
    return [i for i in out if 0 <= i < n]


def compare(res, samples: int, seed: int = 1) -> dict:
    """Check the verifier's sets on the three entry borders of cell (0, 0) against the closed form."""
    rng = np.random.default_rng(seed)
    out = {}
    for side in ("W", "S", "N"):
        t = res.border_set(0, 0, side)
        se, he = t.s_edges, t.heading_edges
        lo, hi = CURVES[side]
        # inner boxes strictly inside: the curves are monotone in s, so the corners decide
        bad_inner = 0
        for a, b in zip(*np.nonzero(t.inner2)):
            s0, s1, h0, h1 = se[a], min(se[a + 1], D), he[b], he[b + 1]
            lo_end, hi_end = RANGE_END[side]
            below_ok = lo_end or max(lo(s0), lo(s1)) < h0
            above_ok = hi_end or h1 < min(hi(s0), hi(s1))
            bad_inner += not (below_ok and above_ok)
        # sampled points of the region lie in the outer set
        s = rng.uniform(0, D, samples)
        u = rng.uniform(0, 1, samples)
        th = np.array([lo(v) + w * (hi(v) - lo(v)) for v, w in zip(s, u)])
        missed = 0
        for v, h in zip(s, th):
            if not any(t.outer2[a, b] for a in _box_of(se, v) for b in _box_of(he, h)):
                missed += 1
        # classify against the closed form, away from the boundary
        h_lo, h_hi = he[0], he[-1]
        pts, want = [], []
        while len(pts) < samples:
            v = rng.uniform(S_MARGIN, D - S_MARGIN)
            h = rng.uniform(h_lo, h_hi)
            if boundary_distance(side, v, h) < math.radians(MARGIN_DEG) or not (h_lo + 1e-3 < h < h_hi - 1e-3):
                continue
            x, y = border_point(side, v)
            pts.append((x, y, h))
            want.append("unsafe" if in_tube(side, v, h) else "safe")
        got = res.classify(np.array(pts))
        disagree = int(sum(g != w for g, w in zip(got, want)))
        undecided = int(sum(g == "undecided" for g in got))
        ai, ao = t.area()
        out[side] = {
            "inner_boxes": int(t.inner2.sum()), "outer_boxes": int(t.outer2.sum()), "inner_outside": bad_inner,
            "region_points": samples, "region_points_not_in_outer": missed,
            "classified": len(pts), "unsafe_expected": want.count("unsafe"), "disagreements": disagree,
            "undecided": undecided, "area": closed_form_area(side), "area_inner": ai, "area_outer": ao,
        }
    return out


def heading_extent(t, s: float, which: str) -> tuple[float, float] | None:
    """The lowest and highest heading (degrees) of the outer or inner boxes in the column of boxes containing s."""
    arr = t.outer2 if which == "outer" else t.inner2
    cols = _box_of(t.s_edges, s)
    rows = sorted({b for a in cols for b in np.nonzero(arr[a])[0]})
    if not rows:
        return None
    he = np.degrees(t.heading_edges)
    return float(he[rows[0]]), float(he[rows[-1] + 1])


def _fmt(iv) -> str:
    return "empty" if iv is None else f"[{iv[0]:7.2f}, {iv[1]:7.2f}]"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=2000, help="points per border for each check (default 2000)")
    ap.add_argument("--plot", metavar="FILE", help="also draw the curves and the boxes into FILE (needs matplotlib)")
    args = ap.parse_args(argv)

    import vfexact
    from vfexact.verify import verify

    sc = vfexact.load_scenario(SCENARIO)
    res = verify(sc)
    print("scenario:  examples/single-cell/scenario.json")
    print(f"cell (0, 0): {res.cell_status(0, 0)}; d = {D:g} m, r = {R:g} m, command 0 deg, obstacle east")
    print()
    print("west border x = 0 (s = y), headings in degrees: closed form | verifier (the column of boxes holding s)")
    print("     s  Theta_min  Theta_max |  outer boxes           inner boxes")
    tw = res.border_set(0, 0, "W")
    for s in np.linspace(0, 1, 11):
        lo, hi = math.degrees(theta_min_west(s)) + 0.0, math.degrees(theta_max_west(s)) + 0.0
        print(f"  {s:4.1f}  {lo:9.3f}  {hi:9.3f} |  {_fmt(heading_extent(tw, s, 'outer'))}  {_fmt(heading_extent(tw, s, 'inner'))}")
    print(f"  Theta_max(0) = atan(4/3) = {math.degrees(math.atan2(4, 3)):.3f} deg; the branch changes at s = sqrt(24) - 4 = {S1:.6f}")
    print()
    print("south border y = 0 (s = x): unsafe iff 0 < theta <= Theta_max; north border: the mirror image")
    print(f"  Theta_max_south(0) = {math.degrees(theta_max_south(0)):.3f} deg, Theta_max_south(1) = "
          f"{math.degrees(theta_max_south(1)):.3f} deg")
    print()
    cmp = compare(res, args.samples)
    ok = True
    print("side  inner boxes  outside  outer boxes  region points not in outer  classified  disagree  undecided"
          "  area: inner <= closed form <= outer (m rad)")
    for side, c in cmp.items():
        area_ok = c["area_inner"] <= c["area"] <= c["area_outer"]
        ok &= c["inner_outside"] == 0 and c["region_points_not_in_outer"] == 0 and c["disagreements"] - c["undecided"] == 0 \
            and area_ok
        print(f"  {side}   {c['inner_boxes']:11d}  {c['inner_outside']:7d}  {c['outer_boxes']:11d}  "
              f"{c['region_points_not_in_outer']:8d} of {c['region_points']:<5d}        {c['classified']:10d}  "
              f"{c['disagreements'] - c['undecided']:8d}  {c['undecided']:9d}  "
              f"{c['area_inner']:.4f} <= {c['area']:.4f} <= {c['area_outer']:.4f}")
    print()
    print("result:    " + ("the verifier's sets agree with the closed form" if ok else "MISMATCH"))
    if args.plot:
        _plot(res, args.plot)
        print(f"plot:      {args.plot}")
    return 0 if ok else 1


def _plot(res, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    s = np.linspace(0, D, 401)
    for ax, side in zip(axes, ("W", "S", "N")):
        t = res.border_set(0, 0, side)
        se, he = t.s_edges, np.degrees(t.heading_edges)
        for arr, colour in ((t.outer2, "#f4c7a1"), (t.inner2, "#d9534f")):
            for a, b in zip(*np.nonzero(arr)):
                ax.add_patch(Rectangle((se[a], he[b]), se[a + 1] - se[a], he[b + 1] - he[b], color=colour, lw=0))
        lo, hi = CURVES[side]
        ax.plot(s, np.degrees([lo(v) for v in s]), "b-", lw=1.5, label="Theta_min")
        ax.plot(s, np.degrees([hi(v) for v in s]), "g-", lw=1.5, label="Theta_max")
        ax.set_xlim(0, D)
        ax.set_ylim(he[0], he[-1])
        ax.set_xlabel("s (m)")
        ax.set_ylabel("heading (deg)")
        ax.set_title(f"{side} border: outer (light), inner (dark) boxes")
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    from vfexact.script_errors import run_main

    sys.exit(run_main(main))
