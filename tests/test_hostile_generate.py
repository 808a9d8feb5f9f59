"""The hostile tier's generator: valid scenarios, the promised coverage, starts in their cells (quick)."""

from __future__ import annotations

import math
import re
import sys
from collections import Counter
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hostile.generate import (  # noqa: E402
    FIELDS, LAYOUTS, OUTSIDES, STYLES, TIES, generate_map, generate_starts, map_features, scenario_json,
)
from test_hostile import N_MAPS  # noqa: E402

from vfexact.scenario import loads_scenario  # noqa: E402


def test_maps_are_valid_and_cover_the_features():
    seen = Counter()
    sizes, ratios, cells = set(), [], []
    for seed in range(N_MAPS):
        doc = generate_map(seed)
        text = scenario_json(doc)
        sc = loads_scenario(text)  # raises on anything the format refuses
        assert loads_scenario(text) == sc and generate_map(seed) == doc  # deterministic
        for k, v in map_features(doc).items():
            seen[(k, v)] += 1
        sizes.add((sc.nx, sc.ny))
        assert sc.nx * sc.ny <= 64 and sc.free_cells()
        assert Fraction(1, 1000) <= sc.d <= 10_001
        ratios.append(sc.r / sc.d)
        cells.append(sc.nx * sc.ny)
        if re.search(r"\.\d{30}", text):
            seen["30 decimal places"] += 1
        if re.search(r"\d\.(0{9}1|9{10})\b", text):
            seen["axis +- 1e-10"] += 1
    for key, values in (("tie", TIES), ("outside", OUTSIDES), ("field", FIELDS), ("layout", LAYOUTS),
                        ("style", STYLES)):
        for v in values:
            assert seen[(key, v)] > 0, f"no map with {key} = {v}"
    assert seen["30 decimal places"] >= N_MAPS // 10 and seen["axis +- 1e-10"] >= N_MAPS // 10
    assert (1, 1) in sizes and max(cells) >= 49
    assert min(ratios) <= Fraction(1, 50) and max(ratios) >= 25 and all(Fraction(1, 100) <= q <= 50 for q in ratios)


def test_starts_lie_in_their_closed_free_cells():
    for seed in range(0, N_MAPS, 7):
        doc = generate_map(seed)
        sc = loads_scenario(scenario_json(doc))
        starts = generate_starts(doc, seed, 300)
        assert len(starts) >= 300
        d = sc.d
        kinds = Counter(s.kind.split("/", 1)[0] for s in starts)
        for s in starts:
            i, j = s.cell
            assert sc.heading(i, j) is not None
            x, y = Fraction(s.x), Fraction(s.y)
            assert i * d <= x <= (i + 1) * d and j * d <= y <= (j + 1) * d, (seed, s)
            assert math.isfinite(s.theta)
        assert kinds["interior"] >= len(sc.free_cells())
        zero = [s for s in starts if s.kind == "interior/zero:0.0"]
        assert len(zero) >= len(sc.free_cells()) and all(s.theta == 0.0 for s in zero)
