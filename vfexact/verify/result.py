"""The result of a verification (:class:`VerifyResult`) and the border sets it exposes (:class:`BorderTube`)."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..geometry import Side
from ..scenario import CellKind, Outside, Scenario, Tie, exact_text
from ..verdicts import Verdict, as_points, cell_table, kind_grid, predecide, result_html, result_repr

from .codes import SIDES, SIDE_INDEX, VERDICTS
from .follower import Follower
from .statistics import UnsafeFraction
from .pool import _resolve_workers
from .workers import _MIN_CHUNK_POINTS, _classify_parallel

if TYPE_CHECKING:
    from .layout import Layout
    from .propagation import Propagator
    from .settings import VerifySettings
    from .witnesses import Witness


SCHEMA = "vfexact.verify/2"


@dataclass
class CellReport:
    """What :func:`verify` found about one free cell (:meth:`VerifyResult.cell_report`)."""

    cell: tuple[int, int]
    status: str  # "unsafe" / "safe" / "undecided"
    reason: str
    unsafe_fraction: UnsafeFraction  # estimate, low, high (a tuple given here is converted)
    samples: dict
    witness: Witness | None = None

    def __post_init__(self):
        self.unsafe_fraction = UnsafeFraction(*self.unsafe_fraction)

    @property
    def verdict(self) -> Verdict:
        return Verdict.of(self.status)


class VerifyResult:
    """What :func:`verify` proved about a scenario (see the module docstring).

    ``cell_status(i, j)`` is ``"safe"`` (proved: no configuration in the cell
    reaches the obstacle), ``"unsafe"`` (proved, with a witness) or
    ``"undecided"`` (neither could be proved at the chosen resolution; never
    counted as safe).  ``cell_verdict(i, j)`` is the same as a :class:`Verdict`
    for every cell of the map (``OBSTACLE`` and ``GOAL`` for the others);
    ``verdicts()`` is the grid of those codes as an ``(ny, nx)`` array indexed
    ``[j, i]`` (row 0 is the southern row) and ``cells()`` the same per cell as
    a list of dicts (docs/api.md).
    """

    def __init__(self, scenario: Scenario, settings: VerifySettings, layout: Layout, prop: Propagator,
                 cells: dict, stats: dict, inductive: bool):
        self.scenario = scenario
        self.settings = settings
        self._L = layout
        self._P = prop
        self._F = Follower(prop)
        self._cells: dict[tuple[int, int], CellReport] = cells
        self.stats = stats
        self.inductive = inductive
        # set by verify when the run reached its budget (a BudgetStop)
        self.stopped = None

    @property
    def stopped_message(self) -> str | None:
        """Which budget the run reached, in which stage and when; None for a complete run."""
        st = self.settings
        return None if self.stopped is None else self.stopped.message(st.max_seconds, st.max_memory_mb)

    # -- verdicts
    def cell_status(self, i: int, j: int) -> str:
        """``"unsafe"``, ``"safe"`` or ``"undecided"`` for free cell ``(i, j)`` (:class:`InputError` otherwise)."""
        return self._cell(i, j).status

    def cell_verdict(self, i: int, j: int) -> Verdict:
        """The :class:`Verdict` of any cell ``(i, j)`` of the map: the free cell's verdict, or
        ``Verdict.OBSTACLE`` / ``Verdict.GOAL``; :class:`InputError` outside the map."""
        sc = self.scenario
        if not (isinstance(i, (int, np.integer)) and isinstance(j, (int, np.integer)) and sc.in_map(int(i), int(j))):
            raise InputError(f"cell ({i}, {j}) is not a cell of the {sc.nx}x{sc.ny} map")
        kind = sc.kind(int(i), int(j))
        if kind is CellKind.OBSTACLE:
            return Verdict.OBSTACLE
        if kind is CellKind.GOAL:
            return Verdict.GOAL
        return self._cell(i, j).verdict

    def cell_report(self, i: int, j: int) -> CellReport:
        """Everything :func:`verify` found about free cell ``(i, j)``: status, reason, unsafe fraction,
        sample counts, witness."""
        return self._cell(i, j)

    def verdicts(self) -> np.ndarray:
        """The verdict of every cell as an ``(ny, nx)`` ``int8`` array of :class:`Verdict` codes.

        Indexed ``[j, i]``: ``verdicts()[j, i] == cell_verdict(i, j)``; row ``j = 0`` is the southern
        row, so ``matplotlib.pyplot.imshow(result.verdicts(), origin="lower")`` draws north up."""
        g = kind_grid(self.scenario)
        for (i, j), rep in self._cells.items():
            g[j, i] = rep.verdict
        return g

    def cells(self) -> list[dict]:
        """One dict of plain values per cell of the map (pandas-free; ``pandas.DataFrame(result.cells())``
        works): ``i``, ``j``, ``verdict``, ``status``, ``reason``, ``estimate``, ``low``, ``high``,
        sample counts and the witness's ``witness_x``, ``witness_y``, ``witness_theta`` (radians),
        ``witness_theta_deg`` (degrees in [0, 360)); see :func:`vfexact.verdicts.cell_table`."""
        return cell_table(self)

    def __repr__(self) -> str:
        return result_repr(self)

    def _repr_html_(self) -> str:
        return result_html(self)

    def _cell(self, i, j) -> CellReport:
        try:
            return self._cells[(int(i), int(j))]
        except KeyError:
            raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario") from None

    def unsafe_cells(self) -> list[tuple[int, int]]:
        return [c for c, r in sorted(self._cells.items()) if r.status == "unsafe"]

    def safe_cells(self) -> list[tuple[int, int]]:
        return [c for c, r in sorted(self._cells.items()) if r.status == "safe"]

    def undecided_cells(self) -> list[tuple[int, int]]:
        return [c for c, r in sorted(self._cells.items()) if r.status == "undecided"]

    def witness(self, i: int, j: int) -> Witness | None:
        return self._cell(i, j).witness

    def unsafe_fraction(self, i: int, j: int) -> UnsafeFraction:
        """``(estimate, low, high)`` of the unsafe fraction of the cell's configuration volume (a named tuple).

        Exactly 0 for a proved-safe cell.  Otherwise from ``samples_per_cell``
        uniform samples classified exactly; the bounds are Clopper–Pearson at
        ``settings.confidence`` with undecided samples counted against both
        bounds (a statistical statement, not a proof).
        """
        return self._cell(i, j).unsafe_fraction

    # -- queries
    def classify(self, points, *, workers: int | None = None, codes: bool = False) -> np.ndarray:
        """``"unsafe"`` / ``"safe"`` / ``"undecided"`` for each row (x, y, theta radians) of ``points``.

        Every point of the map has an answer: a point in or touching an obstacle cell (or, under
        ``outside = "obstacle"``, on the map edge) is unsafe, a point in a goal cell that touches no
        obstacle is safe, and a point in a free cell is followed.  A point outside the map raises
        :class:`InputError` naming its row in ``points``.  ``codes=True`` returns the
        :class:`Verdict` codes (``int64``) instead of the strings.

        ``workers``: processes to split the points over (``None``: ``VFEXACT_WORKERS`` if set, else
        every usable CPU from 8,192 points up).  The verdicts do not depend on it; input errors are
        found before any process starts."""
        pts = as_points(points)
        out = predecide(self.scenario, pts)
        rest = np.nonzero(out < 0)[0]
        if len(rest):
            n = _resolve_workers(workers, len(rest), threshold=2 * _MIN_CHUNK_POINTS)
            out[rest] = _classify_parallel(self._P, self._F, pts[rest], self.settings.max_crossings, n)
        elif workers is not None:
            _resolve_workers(workers, 0)  # the argument is still checked
        if codes:
            return out
        return np.array(VERDICTS, dtype=object)[out].astype(str) if len(out) else np.zeros(0, dtype="<U9")

    def classify_border(self, configs) -> list[str]:
        """``"unsafe"`` / ``"safe"`` / ``"undecided"`` for border configurations, each
        ``((i, j, side), s, theta_deg, exact_deg)``: position ``s`` in metres along the border ``side``
        of cell ``(i, j)`` (docs/model.md, "Border coordinates"), heading ``theta_deg`` in degrees, and
        ``exact_deg`` the heading as an exact number of degrees when it is one of the border's exact
        headings (else ``None``).

        The procedure of :meth:`classify` for a point on a border line, given the border
        configuration directly so that its position and heading are not rounded into map
        coordinates; a configuration whose exact heading is one of the border's exact-heading
        lines is followed on that line."""
        if not configs:
            return []
        L = self._L
        bids, ss, th, hidx = [], [], [], []
        for (i, j, side), s, t_deg, exact in configs:
            if (i, j) not in L.T.index:
                raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario")
            bid = 4 * L.T.index[(i, j)] + SIDE_INDEX[Side(side)]
            h = -1
            if exact is not None and exact in L.heads[bid]:
                h = L.heads[bid].index(exact)
            bids.append(bid)
            ss.append(float(s))
            th.append(math.radians(t_deg))
            hidx.append(h)
        codes = self._F.classify_border(np.asarray(bids, dtype=np.int64), np.asarray(ss), np.asarray(th),
                                        np.asarray(hidx, dtype=np.int64), self.settings.max_crossings)
        return [VERDICTS[int(c)] for c in codes]

    def border_set(self, i: int, j: int, side: str | Side) -> "BorderTube":
        """The enclosure of ``B_b`` on the directed border into free cell ``(i, j)`` across ``side``."""
        side = Side(side)
        k = self._L.T.index.get((int(i), int(j)))
        if k is None:
            raise InputError(f"cell ({i}, {j}) is not a free cell of the scenario")
        return BorderTube(self._L, self._P, 4 * k + SIDE_INDEX[side])

    def band(self) -> dict:
        """The undecided band ``O \\ I``: box sizes and its total measure over all borders."""
        L, P, st = self._L, self._P, self.settings
        ds = float(L.s_edges[1] - L.s_edges[0])
        dh = math.pi / st.heading_boxes
        gap2 = int((P.S2o & ~P.S2i).sum())
        gap1 = int((P.S1o & ~P.S1i).sum())
        return {
            "box_width_m": ds,
            "box_height_rad": dh,
            "line_box_width_m": float(L.line_edges[1] - L.line_edges[0]),
            "band_boxes_2d": gap2,
            "band_area_m_rad": gap2 * ds * dh,
            "band_boxes_1d": gap1,
            "band_length_m": gap1 * float(L.line_edges[1] - L.line_edges[0]),
        }

    # -- report
    def to_dict(self) -> dict:
        sc = self.scenario
        cells = []
        for (i, j), rep in sorted(self._cells.items()):
            est, lo, hi = rep.unsafe_fraction
            cells.append({
                "i": i, "j": j, "status": rep.status, "reason": rep.reason,
                # no samples (samples_per_cell = 0): no estimate, null in the report
                "unsafe_fraction": {"estimate": est if math.isfinite(est) else None, "lower": lo, "upper": hi},
                "samples": rep.samples,
                "witness": rep.witness.to_dict() if rep.witness is not None else None,
            })
        borders = []
        L, P = self._L, self._P
        for bid in range(L.nb):
            if not (P.S2o[bid].any() or P.S1o[bid].any()):
                continue
            t = BorderTube(L, P, bid)
            borders.append(t.summary())
        counts = {s: sum(1 for r in self._cells.values() if r.status == s) for s in ("safe", "unsafe", "undecided")}
        return {
            "schema": SCHEMA,
            "scenario": {
                "name": sc.name if hasattr(sc, "name") else None,
                "sha256": self.stats.get("scenario_sha256"),
                "nx": sc.nx, "ny": sc.ny,
                "cell_size": float(sc.d), "cell_size_exact": exact_text(Fraction(sc.d)),
                "turn_radius": float(sc.r), "turn_radius_exact": exact_text(Fraction(sc.r)),
                "tie": Tie(sc.tie).value, "outside": Outside(sc.outside).value,
                "obstacles": [[i, j] for i, j in sc.cells() if sc.kind(i, j) is CellKind.OBSTACLE],
                "goals": [[i, j] for i, j in sc.cells() if sc.kind(i, j) is CellKind.GOAL],
                "frame": sc.frame.to_dict() if getattr(sc, "frame", None) is not None else None,
            },
            "settings": asdict(self.settings),
            "summary": {**counts, "free_cells": len(self._cells), "inductive_check": self.inductive,
                        "stopped": self.stopped.to_dict() if self.stopped is not None else None},
            "band": self.band(),
            "statistics": {k: v for k, v in self.stats.items() if k not in ("seconds", "scenario_sha256")},
            "cells": cells,
            "borders": borders,
            "model": "docs/model.md",
            "measure_zero_policy": "grazes, vertex passages and flight along grid lines that the enclosures cannot decide are "
                                   "counted as possibly unsafe in the outer sets and answered 'undecided' by classify",
        }

    def to_json(self, path, scenario_path=None) -> None:
        """Write the report (schema ``vfexact.verify/2``, ``docs/report-schema.md``).

        The same scenario and settings give a byte-identical file (no times,
        no absolute paths).  ``scenario_path``, if given, adds the input
        file's name and SHA-256.
        """
        doc = self.to_dict()
        if scenario_path is not None:
            data = Path(scenario_path).read_bytes()
            doc["scenario"]["file"] = Path(scenario_path).name
            doc["scenario"]["file_sha256"] = hashlib.sha256(data).hexdigest()
        text = json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"
        Path(path).write_text(text, encoding="utf-8")


class BorderTube:
    """The certified enclosure of ``B_b`` on one directed border: outer and inner box sets.

    ``outer2``/``inner2``: boolean ``(s_boxes, heading_boxes)`` arrays of the
    2-D part; ``lines``: ``{exact heading (Fraction degrees): (outer, inner)}``
    boolean arrays of ``line_boxes`` segments; ``s_edges``, ``heading_edges``
    (radians), ``line_edges``: the box edges.
    """

    def __init__(self, L: Layout, P: Propagator, bid: int):
        self.cell = L.T.cells[bid // 4]
        self.side = SIDES[bid % 4]
        self.s_edges = L.s_edges
        self.heading_edges = L.h_edges[self.side]
        self.line_edges = L.line_edges
        self.outer2 = P.S2o[bid].copy()
        self.inner2 = P.S2i[bid].copy()
        self.lines = {h: (P.S1o[bid, n].copy(), P.S1i[bid, n].copy()) for n, h in enumerate(L.heads[bid])}

    def is_empty(self) -> bool:
        """True when the outer set is empty: no configuration on this border reaches the obstacle (proved)."""
        return not (self.outer2.any() or any(o.any() for o, _ in self.lines.values()))

    def area(self) -> tuple[float, float]:
        """Certified enclosure (m·rad) of the 2-D measure of ``B_b``: [inner area, outer area]."""
        ds = np.diff(self.s_edges)[:, None]
        dh = np.diff(self.heading_edges)[None, :]
        a = ds * dh
        return float((a * self.inner2).sum()), float((a * self.outer2).sum())

    def summary(self) -> dict:
        """The border's entry of report.json (``borders[]``); line headings in degrees in [0, 360)."""
        ai, ao = self.area()
        return {
            "cell": list(self.cell), "side": self.side.value,
            "area_inner": ai, "area_outer": ao,
            "boxes_outer": int(self.outer2.sum()), "boxes_inner": int(self.inner2.sum()),
            "lines": [
                {"heading_deg": float(Fraction(h) % 360), "heading_deg_exact": exact_text(Fraction(h) % 360),
                 "segments_outer": int(o.sum()), "segments_inner": int(i.sum())}
                for h, (o, i) in self.lines.items()
            ],
        }

    def __repr__(self) -> str:
        lines = ", ".join(f"{exact_text(Fraction(h) % 360)} deg: {int(o.sum())}/{len(o)} outer, {int(i.sum())} inner"
                          for h, (o, i) in self.lines.items())
        return (f"<BorderTube cell={self.cell} side={self.side.value}: 2-D {int(self.outer2.sum())}/{self.outer2.size} "
                f"boxes outer, {int(self.inner2.sum())} inner; lines [{lines}]"
                f"{' (empty: proved safe)' if self.is_empty() else ''}>")

    def polygons(self, which: str = "outer"):
        """The 2-D part as a shapely (Multi)Polygon in (s, heading radians): union of the outer or inner boxes."""
        from shapely.geometry import box as _box
        from shapely.ops import unary_union

        arr = self.outer2 if which == "outer" else self.inner2
        se, he = self.s_edges, self.heading_edges
        return unary_union([_box(se[a], he[b], se[a + 1], he[b + 1]) for a, b in zip(*np.nonzero(arr))])


def _sha256_scenario(sc: Scenario) -> str:
    return hashlib.sha256(sc.to_json().encode("utf-8")).hexdigest()
