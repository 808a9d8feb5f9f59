"""vfexact.plan: rasterisation, grid extent, goal, wavefront headings, GeoJSON input and the CLI hook.

Expected rasters and costs are derived by hand next to each case: cell
``(i, j)`` is the closed square ``[x0 + i*d, x0 + (i+1)*d] x [y0 + j*d, y0 + (j+1)*d]``.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import re
import shlex
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import MultiPolygon, Point, Polygon, box

from vfexact import CellKind, InputError, Scenario, load_scenario
from vfexact.cli.plan import add_cli
from vfexact.plan import (
    DEFAULT_MARGIN_CELLS,
    Projection,
    Zones,
    build_plan,
    load_zones,
    plan,
    rasterize,
)

ROOT = Path(__file__).resolve().parent.parent
CAMPUS = ROOT / "examples" / "campus"
SQRT2 = math.sqrt(2.0)

# the 8 moves and their exact directions, as the planner numbers them
STEPS = {0: (1, 0), 45: (1, 1), 90: (0, 1), 135: (-1, 1), 180: (-1, 0), 225: (-1, -1), 270: (0, -1), 315: (1, -1)}


def cells_of(mask: np.ndarray) -> set[tuple[int, int]]:
    return {(int(i), int(j)) for j, i in zip(*np.nonzero(mask))}


def grid(zones, nx=4, ny=4, **kw) -> set[tuple[int, int]]:
    return cells_of(rasterize(zones, cell_size=10, nx=nx, ny=ny, **kw))


# ---------------------------------------------------------------------------
# rasterisation
# ---------------------------------------------------------------------------


def test_zone_strictly_inside_one_cell_blocks_only_that_cell():
    assert grid([box(12, 13, 18, 17)]) == {(1, 1)}
    assert grid([box(12, 13, 18, 17)], contact="interior") == {(1, 1)}


def test_zone_touching_a_cell_only_at_its_corner_blocks_it():
    # the triangle lies in the interior of cell (2, 2) except its vertex (20, 20),
    # the corner shared by cells (1, 1), (2, 1), (1, 2) and (2, 2)
    tri = Polygon([(20, 20), (25, 28), (28, 25)])
    assert grid([tri]) == {(1, 1), (2, 1), (1, 2), (2, 2)}
    # interior contact: only the cell the triangle overlaps with positive area
    assert grid([tri], contact="interior") == {(2, 2)}


def test_zone_touching_a_cell_along_an_edge_blocks_it():
    # [12, 18] x [10, 15] lies in cell (1, 1) and touches cell (1, 0) along y = 10
    assert grid([box(12, 10, 18, 15)]) == {(1, 0), (1, 1)}
    assert grid([box(12, 10, 18, 15)], contact="interior") == {(1, 1)}


def test_zone_equal_to_a_cell_blocks_its_eight_neighbours_too():
    block = {(i, j) for i in range(3) for j in range(3)}
    assert grid([box(10, 10, 20, 20)]) == block
    assert grid([box(10, 10, 20, 20)], contact="interior") == {(1, 1)}


def test_hole_leaves_the_cells_strictly_inside_it_free():
    # 50 m square with a hole (12, 38)^2: only cell (2, 2) = [20, 30]^2 misses the zone
    ring = Polygon([(0, 0), (50, 0), (50, 50), (0, 50)], [[(12, 12), (38, 12), (38, 38), (12, 38)]])
    every = {(i, j) for i in range(5) for j in range(5)}
    assert grid([ring], nx=5, ny=5) == every - {(2, 2)}


def test_multipolygon_origin_and_clipping():
    mp = MultiPolygon([box(101, 201, 104, 204), box(135, 225, 200, 260)])
    # origin (100, 200): the first part is in cell (0, 0); the second meets cells i >= 3, j >= 2
    # and runs off the 4 x 4 grid, which clips it
    got = grid([mp], origin=(100, 200))
    assert got == {(0, 0), (3, 2), (3, 3)}


def test_rasterize_refuses_bad_zones():
    with pytest.raises(InputError, match="zone 0 is a Point"):
        rasterize([Point(1, 1)], cell_size=10, nx=2, ny=2)
    bowtie = Polygon([(0, 0), (10, 10), (10, 0), (0, 10)])
    with pytest.raises(InputError, match="not a valid polygon"):
        rasterize([bowtie], cell_size=10, nx=2, ny=2)
    with pytest.raises(InputError, match="contact"):
        rasterize([box(0, 0, 1, 1)], cell_size=10, nx=2, ny=2, contact="touch")


# ---------------------------------------------------------------------------
# grid extent, origin, goal
# ---------------------------------------------------------------------------


def test_default_extent_is_the_padded_bounding_box_in_whole_cells():
    res = build_plan([box(12, 13, 18, 17)], (45, 5))
    assert isinstance(res.scenario, Scenario)
    # margin 2 cells = 20 m.  x: [12, 45] -> x0 = floor((12 - 20)/10)*10 = -10,
    # nx = ceil((45 + 20 + 10)/10) = 8.  y: [5, 17] -> y0 = floor((5 - 20)/10)*10 = -20,
    # ny = ceil((17 + 20 + 20)/10) = 6.
    assert DEFAULT_MARGIN_CELLS == 2
    assert (res.nx, res.ny) == (8, 6)
    assert res.origin == (Fraction(-10), Fraction(-20))
    assert res.scenario.name == "plan; grid origin x=-10 y=-20 m"
    # the zone is at scenario coordinates [22, 28] x [33, 37]: cell (2, 3) only
    assert cells_of(res.obstacle) == {(2, 3)}
    # the goal (45, 5) is at scenario (55, 25): cell (5, 2)
    assert res.goal_cell == (5, 2)
    assert res.scenario.kind(5, 2) is CellKind.GOAL
    assert res.cell_bounds(5, 2) == (40, 0, 50, 10)
    assert res.cell_of(45, 5) == (5, 2)
    assert res.free_cells == 8 * 6 - 2
    json.dumps(res.metadata())  # JSON-ready


def test_explicit_grid_and_margin():
    res = build_plan([box(12, 13, 18, 17)], (45, 5), nx=10, ny=3, origin=(0, 0))
    assert (res.nx, res.ny, res.origin) == (10, 3, (0, 0))
    assert cells_of(res.obstacle) == {(1, 1)}
    assert res.goal_cell == (4, 0)
    res = build_plan([box(12, 13, 18, 17)], (45, 5), margin=0)
    # x in [12, 45] -> x0 = 10, nx = ceil(35/10) = 4; y in [5, 17] -> y0 = 0, ny = 2
    assert (res.nx, res.ny, res.origin) == (4, 2, (10, 0))
    res = build_plan([box(12, 13, 18, 17)], (45, 5), origin=(0, 0))
    # the origin is given, the counts still cover the padded extent: ceil((45 + 20)/10) = 7
    assert (res.nx, res.ny) == (7, 4)


def test_goal_on_a_border_belongs_to_the_cell_east_and_north():
    res = build_plan([], (40, 20), nx=8, ny=8, origin=(0, 0))
    assert res.goal_cell == (4, 2)
    res = build_plan([], (80, 80), nx=8, ny=8, origin=(0, 0))  # the map's north-east corner
    assert res.goal_cell == (7, 7)


def test_goal_in_an_obstacle_or_off_the_grid_is_refused():
    zone = box(30, 30, 50, 50)
    with pytest.raises(InputError, match=r"goal \(40, 40\) m lies inside zone 0.*cell \(4, 4\)"):
        build_plan([zone], (40, 40), nx=8, ny=8, origin=(0, 0))
    # (25, 25) is outside the zone but its cell [20, 30]^2 touches it at (30, 30)
    with pytest.raises(InputError, match=r"is in a cell that meets zone 0"):
        build_plan([zone], (25, 25), nx=8, ny=8, origin=(0, 0))
    with pytest.raises(InputError, match="off the grid"):
        build_plan([zone], (95, 5), nx=8, ny=8, origin=(0, 0))


def test_bad_arguments_are_input_errors():
    z = [box(12, 13, 18, 17)]
    for kw in (
        {"cell_size": 0},
        {"cell_size": "ten"},
        {"turn_radius": float("nan")},
        {"cell_size": Fraction(1, 3)},
        {"resolution": "0.7"},
        {"smoothing": -1},
        {"tie": "middle"},
        {"outside": "wall"},
        {"nx": 0},
        {"margin": -1},
        {"standoff": -5},
        {"max_cells": 10},
    ):
        with pytest.raises(InputError):
            build_plan(z, (45, 5), **kw)
    with pytest.raises(InputError, match="goal_xy"):
        build_plan(z, 45)


def test_clearance_grows_the_zones():
    # grown by 3 m the square [12, 18] x [13, 17] spans [9, 21] x [10, 20] with rounded
    # corners: it reaches x = 9 and x = 21 only for y in [13, 17], y = 10 and y = 20 only
    # for x in [12, 18], so it meets cell (1, 1) and its four edge neighbours, no corner cell
    res = build_plan([box(12, 13, 18, 17)], (75, 5), clearance=3, nx=8, ny=4, origin=(0, 0))
    assert cells_of(res.obstacle) == {(1, 1), (0, 1), (2, 1), (1, 0), (1, 2)}
    assert res.settings["clearance_m"] == "3"


# ---------------------------------------------------------------------------
# the wavefront and the headings
# ---------------------------------------------------------------------------


def _zones_mix():
    return [
        box(40, 30, 70, 90),
        Polygon([(100, 100), (140, 110), (120, 150)]),
        MultiPolygon([box(10, 120, 30, 140), box(150, 20, 170, 60)]),
    ]


def test_plain_wavefront_costs_are_octile_distances():
    res = build_plan([], (5, 5), nx=6, ny=5, origin=(0, 0), poor_tuning=True)
    assert res.goal_cell == (0, 0)
    for j in range(5):
        for i in range(6):
            a, b = abs(i - j), min(i, j)  # |i - j| straight steps and min(i, j) diagonal ones
            assert res.cost[j, i] == a + b * SQRT2


def test_no_corner_cutting():
    # obstacles at cells (1, 0) and (0, 1) (zones strictly inside them); goal at (0, 0):
    # the diagonal (1, 1) -> (0, 0) would pass between two obstacle cells, so it is not allowed
    zones = [box(12, 2, 18, 8), box(2, 12, 8, 18)]
    res = build_plan(zones, (5, 5), nx=3, ny=3, origin=(0, 0), poor_tuning=True)
    assert not np.isfinite(res.cost[1, 1])
    assert (1, 1) in res.unreachable


def test_poor_tuning_headings_point_at_a_lower_cost_neighbour():
    res = build_plan(_zones_mix(), (90, 170), poor_tuning=True)
    sc = res.scenario
    assert res.settings["tuning"] == "poor" and res.settings["smoothing"] == 0
    assert res.settings["standoff_m"] == "0"
    checked = 0
    for i, j in sc.free_cells():
        if (i, j) in res.unreachable:
            continue
        h = sc.heading(i, j)
        assert h.denominator == 1 and int(h) in STEPS, h
        di, dj = STEPS[int(h)]
        assert sc.in_map(i + di, j + dj)
        assert sc.kind(i + di, j + dj) is not CellKind.OBSTACLE
        if di and dj:  # no corner cutting
            assert sc.kind(i + di, j) is not CellKind.OBSTACLE and sc.kind(i, j + dj) is not CellKind.OBSTACLE
        assert res.cost[j + dj, i + di] < res.cost[j, i]
        checked += 1
    assert checked > 100


@pytest.mark.parametrize("standoff", [0, None])
def test_default_headings_have_a_downhill_component(standoff):
    """Unsmoothed default tuning: the heading is a positive combination of the directions to lower neighbours."""
    res = build_plan(_zones_mix(), (90, 170), standoff=standoff, smoothing=0)
    sc = res.scenario
    checked = 0
    for i, j in sc.free_cells():
        if (i, j) in res.unreachable:
            continue
        t = math.radians(float(sc.heading(i, j)))
        best = -2.0
        for di, dj in STEPS.values():
            ni, nj = i + di, j + dj
            if sc.in_map(ni, nj) and res.cost[nj, ni] < res.cost[j, i]:
                best = max(best, (math.cos(t) * di + math.sin(t) * dj) / math.hypot(di, dj))
        assert best > 0, (i, j)
        checked += 1
    assert checked > 100


def test_standoff_raises_the_cost_next_to_obstacles():
    plain = build_plan(_zones_mix(), (90, 170), standoff=0)
    stand = build_plan(_zones_mix(), (90, 170))
    assert stand.settings["standoff_m"] == "46"  # 2 * 18 + 10
    reach = np.isfinite(plain.cost)
    assert np.all(stand.cost[reach] >= plain.cost[reach] - 1e-9)
    assert np.any(stand.cost[reach] > plain.cost[reach] + 1)


def test_headings_are_exact_multiples_of_the_resolution():
    for resolution, unit in (("0.1", Fraction(1, 10)), ("1", Fraction(1)), ("0.25", Fraction(1, 4))):
        sc = plan(_zones_mix(), (90, 170), resolution=resolution, smoothing=2)
        for c in sc.free_cells():
            h = sc.heading(*c)
            assert 0 <= h < 360 and (h / unit).denominator == 1


def test_unreachable_cells_get_headings_and_are_reported():
    # a closed ring around [20, 40]^2: the cells inside it are free but cut off from the goal
    ring = Polygon([(0, 0), (60, 0), (60, 60), (0, 60)], [[(12, 12), (48, 12), (48, 48), (12, 48)]])
    res = build_plan([ring], (100, 30), nx=12, ny=6, origin=(0, 0))
    assert set(res.unreachable) == {(2, 2), (3, 2), (2, 3), (3, 3)}
    for i, j in res.unreachable:
        assert res.scenario.kind(i, j) is CellKind.FREE
        assert not np.isfinite(res.cost[j, i])


def test_smoothing_keeps_headings_exact_and_changes_them():
    a = plan(_zones_mix(), (90, 170), smoothing=0)
    b = plan(_zones_mix(), (90, 170), smoothing=3)
    assert a.free_cells() == b.free_cells()
    assert a != b


# ---------------------------------------------------------------------------
# scenario files
# ---------------------------------------------------------------------------


def test_written_scenario_round_trips(tmp_path):
    sc = plan(_zones_mix(), (90, 170), cell_size="7.5", turn_radius=Decimal("12.5"), tie="left", outside="exit")
    assert isinstance(sc, Scenario)
    path = tmp_path / "s.json"
    sc.to_json(path)
    back = load_scenario(path)
    assert back == sc
    assert back.d == Fraction(15, 2) and back.r == Fraction(25, 2)
    assert back.tie.value == "left" and back.outside.value == "exit"
    assert back.to_json() == path.read_text(encoding="utf-8")


def test_same_input_same_bytes():
    runs = [plan(_zones_mix(), (90, 170), smoothing=2).to_json() for _ in range(2)]
    assert runs[0] == runs[1]
    runs = [plan(_zones_mix(), (90, 170), poor_tuning=True).to_json() for _ in range(2)]
    assert runs[0] == runs[1]


# ---------------------------------------------------------------------------
# GeoJSON
# ---------------------------------------------------------------------------


def feature(geom: dict, name: str | None = None) -> dict:
    return {"type": "Feature", "properties": {"name": name} if name else {}, "geometry": geom}


def square(x0, y0, s) -> list:
    return [[[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s], [x0, y0]]]


def write(tmp_path: Path, doc, name="z.geojson") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc), encoding="utf-8")
    return path


def test_load_zones_reads_polygons_and_multipolygons(tmp_path):
    doc = {
        "type": "FeatureCollection",
        "features": [
            feature({"type": "Polygon", "coordinates": square(0, 0, 10)}, "Hall"),
            feature({"type": "MultiPolygon", "coordinates": [square(20, 0, 5), square(40, 0, 5)]}),
            feature({"type": "Polygon", "coordinates": [[[0, 20, 3], [10, 20, 3], [5, 30, 3], [0, 20, 3]]]}),
        ],
    }
    zones = load_zones(write(tmp_path, doc))
    assert isinstance(zones, Zones) and len(zones) == 3
    assert zones.names == ("Hall", None, None)
    assert zones[0].area == 100 and isinstance(zones[1], MultiPolygon) and zones[1].area == 50
    assert zones.projection is None
    assert list(zones)[2].area == 50
    # a Zones plugs straight into the planner, and its names appear in errors
    with pytest.raises(InputError, match=r'zone 0 \("Hall"\) of .*z\.geojson'):
        build_plan(zones, (5, 5))


@pytest.mark.parametrize(
    "doc,needle",
    [
        ("{not json", "not valid JSON"),
        ('{"type": "FeatureCollection", "features": [NaN]}', "NaN"),
        ([], "expected a GeoJSON FeatureCollection"),
        ({"type": "Feature", "features": []}, 'type: found "Feature", expected "FeatureCollection"'),
        ({"type": "FeatureCollection"}, "features: found null"),
        ({"type": "FeatureCollection", "features": [7]}, "features[0]: found a number, expected a Feature"),
        ({"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": None}]}, "features[0]: geometry is null"),
        (
            {"type": "FeatureCollection", "features": [
                feature({"type": "Polygon", "coordinates": square(0, 0, 10)}),
                feature({"type": "Point", "coordinates": [1, 2]}, "Mast"),
            ]},
            'features[1] ("Mast"): geometry type is "Point", expected "Polygon" or "MultiPolygon"',
        ),
        (
            {"type": "FeatureCollection", "features": [
                feature({"type": "Polygon", "coordinates": [[[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]]}),
            ]},
            "features[0]: invalid polygon: Self-intersection",
        ),
        (
            {"type": "FeatureCollection", "features": [
                feature({"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 10], [0, 10]]]}),
            ]},
            "features[0]: a linear ring is not closed",
        ),
        (
            {"type": "FeatureCollection", "features": [
                feature({"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [0, 0]]]}),
            ]},
            "features[0]: a linear ring has 3 positions",
        ),
        (
            {"type": "FeatureCollection", "features": [
                feature({"type": "Polygon", "coordinates": [[[0, 0], [10, "a"], [10, 10], [0, 0]]]}),
            ]},
            'features[0]: found "a" as a coordinate',
        ),
        (
            {"type": "FeatureCollection", "features": [
                feature({"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [20, 0], [0, 0]]]}),
            ]},
            "features[0]: invalid polygon",
        ),
    ],
)
def test_load_zones_errors_name_the_file_and_the_feature(tmp_path, doc, needle):
    path = write(tmp_path, doc)
    with pytest.raises(InputError) as err:
        load_zones(path)
    assert str(err.value).startswith(str(path) + ": ")
    assert needle in str(err.value)


def test_load_zones_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read the file"):
        load_zones(tmp_path / "nope.geojson")


def test_lonlat_is_projected_to_the_utm_zone_of_the_bounding_box_centre(tmp_path):
    from pyproj import Geod

    s = 0.001
    doc = {"type": "FeatureCollection", "features": [feature({"type": "Polygon", "coordinates": square(-95.946, 36.152, s)})]}
    path = write(tmp_path, doc)
    zones = load_zones(path, lonlat=True)
    proj = zones.projection
    assert isinstance(proj, Projection)
    assert proj.lon0 == pytest.approx(-95.946 + s / 2) and proj.lat0 == pytest.approx(36.152 + s / 2)
    # zone floor((lon + 180) / 6) + 1 = floor(84.0545 / 6) + 1 = 15, north: EPSG:32615
    assert proj.crs == "EPSG:32615" and zones.crs == "EPSG:32615"
    # UTM by definition: the central meridian of zone 15 (-93) has easting 500000 m, the equator northing 0
    assert proj.to_local(-93.0, 0.0) == pytest.approx((500000.0, 0.0), abs=1e-6)
    # the square's sides, against geodesic lengths on the WGS 84 ellipsoid (the UTM scale is within 0.1 %)
    geod = Geod(ellps="WGS84")
    lon0, lat0 = -95.946, 36.152
    south = geod.inv(lon0, lat0, lon0 + s, lat0)[2]
    west = geod.inv(lon0, lat0, lon0, lat0 + s)[2]
    ring = np.asarray(zones[0].exterior.coords)
    sw, se, nw = proj.to_local(lon0, lat0), proj.to_local(lon0 + s, lat0), proj.to_local(lon0, lat0 + s)
    assert math.dist(sw, se) == pytest.approx(south, rel=1e-3)
    assert math.dist(sw, nw) == pytest.approx(west, rel=1e-3)
    assert min(map(tuple, ring), key=lambda p: p[0] + p[1]) == pytest.approx(sw, abs=1e-6)
    assert proj.to_lonlat(*proj.to_local(-95.9, 36.1)) == pytest.approx((-95.9, 36.1), abs=1e-9)
    # metres read as degrees are refused
    far = {"type": "FeatureCollection", "features": [feature({"type": "Polygon", "coordinates": square(0, 0, 300)})]}
    with pytest.raises(InputError, match="not a longitude/latitude"):
        load_zones(write(tmp_path, far, "far.geojson"), lonlat=True)


def test_metres_read_as_a_huge_grid_are_refused():
    with pytest.raises(InputError, match="more than max_cells"):
        build_plan([box(500000, 4000000, 520000, 4020000)], (499000, 3999000), cell_size=10)


# ---------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vfexact")
    sub = p.add_subparsers(dest="command")
    add_cli(sub)
    return p


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    args = parser().parse_args(argv)
    out, err = io.StringIO(), io.StringIO()
    rc = args.run(args, out, err)
    return rc, out.getvalue(), err.getvalue()


def campus_doc() -> dict:
    return {
        "type": "FeatureCollection",
        "features": [
            feature({"type": "Polygon", "coordinates": square(0, 0, 40)}, "A"),
            feature({"type": "Polygon", "coordinates": [[[80, 60], [120, 70], [100, 110], [80, 60]]]}, "B"),
        ],
    }


def test_cli_writes_a_scenario_and_a_summary(tmp_path):
    zones = write(tmp_path, campus_doc(), "zones.geojson")
    out = tmp_path / "s.json"
    rc, text, err = run_cli(["plan", "--nofly", str(zones), "--goal", "60", "100", "--out", str(out)])
    assert rc == 0, err
    assert err == ""
    sc = load_scenario(out)
    assert sc == plan(load_zones(zones), (60, 100), name="zones plan")
    assert f"grid:      {sc.nx} x {sc.ny} cells of 10 m" in text
    n_obst = sum(1 for c in sc.cells() if sc.kind(*c) is CellKind.OBSTACLE)
    assert f"{len(sc.free_cells())} free, {n_obst} obstacle, 1 goal" in text
    assert re.search(r"goal:      cell \(\d+, \d+\)", text)
    assert sc.name == "zones plan; grid origin x=-20 y=-20 m"


def test_cli_options_reach_the_planner(tmp_path):
    zones = write(tmp_path, campus_doc(), "zones.geojson")
    out = tmp_path / "s.json"
    rc, text, err = run_cli([
        "plan", "--nofly", str(zones), "--goal", "60", "100", "--out", str(out), "--poor-tuning",
        "--cell-size", "5", "--turn-radius", "9", "--tie", "right", "--outside", "exit", "--resolution", "1",
        "--nx", "30", "--ny", "25", "--origin", "-10", "-10", "--name", "test",
    ])
    assert rc == 0, err
    sc = load_scenario(out)
    assert (sc.nx, sc.ny, sc.d, sc.r) == (30, 25, 5, 9)
    assert sc.tie.value == "right" and sc.outside.value == "exit"
    assert sc.name == "test; grid origin x=-10 y=-10 m"
    assert "poor: straight at the lowest-cost neighbour" in text
    assert all(sc.heading(*c) % 45 == 0 for c in sc.free_cells())


def test_cli_is_deterministic(tmp_path):
    zones = write(tmp_path, campus_doc(), "zones.geojson")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        assert run_cli(["plan", "--nofly", str(zones), "--goal", "60", "100", "--out", str(path), "--smoothing", "2"])[0] == 0
    assert a.read_bytes() == b.read_bytes()


def test_cli_bad_input_exits_2_with_one_message(tmp_path):
    zones = write(tmp_path, campus_doc(), "zones.geojson")
    out = tmp_path / "s.json"
    cases = [
        (["--nofly", str(zones), "--goal", "20", "20"], "goal (20, 20) m lies inside zone 0 (\"A\")"),
        (["--nofly", str(tmp_path / "missing.geojson"), "--goal", "0", "0"], "cannot read the file"),
        (["--nofly", str(write(tmp_path, "[1,", "bad.geojson")), "--goal", "0", "0"], "not valid JSON"),
        (["--nofly", str(zones), "--goal", "60", "100", "--resolution", "0.7"], "resolution must divide 45"),
    ]
    for extra, needle in cases:
        rc, text, err = run_cli(["plan", *extra, "--out", str(out)])
        assert rc == 2, (extra, text, err)
        assert text == ""
        assert err.startswith("vfexact plan: error: ") and err.count("\n") == 1
        assert needle in err
        assert "Traceback" not in err
        assert not out.exists()
    rc, _, err = run_cli(["plan", "--nofly", str(zones), "--goal", "60", "100", "--out", str(tmp_path / "no" / "dir.json")])
    assert rc == 2 and "cannot write" in err


@pytest.mark.parametrize(
    "extra",
    [["--cell-size", "0"], ["--cell-size", "abc"], ["--smoothing", "-1"], ["--goal", "1"], ["--tie", "up"], ["--nx", "0"]],
)
def test_cli_argument_errors_exit_2(tmp_path, extra, capsys):
    base = ["plan", "--nofly", "z.geojson", "--goal", "1", "2", "--out", str(tmp_path / "s.json")]
    with pytest.raises(SystemExit) as exc:
        parser().parse_args(base + extra)
    assert exc.value.code == 2


def test_cli_lonlat(tmp_path):
    s = 0.001
    doc = {"type": "FeatureCollection", "features": [feature({"type": "Polygon", "coordinates": square(-95.946, 36.152, s)})]}
    zones = write(tmp_path, doc)
    out = tmp_path / "s.json"
    rc, text, err = run_cli(["plan", "--nofly", str(zones), "--lonlat", "--goal", "-95.9445", "36.1535", "--out", str(out)])
    assert rc == 0, err
    assert "lon/lat projected to EPSG:32615 (the UTM zone of lon -95.9455000, lat 36.1525000)" in text
    assert load_scenario(out).frame.crs == "EPSG:32615"
    rc, _, err = run_cli(["plan", "--nofly", str(zones), "--lonlat", "--goal", "500", "36", "--out", str(out)])
    assert rc == 2 and "not a longitude and latitude" in err


# ---------------------------------------------------------------------------
# the campus example
# ---------------------------------------------------------------------------


def campus_commands() -> list[list[str]]:
    text = (CAMPUS / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```(?:console|sh|bash)\n(.*?)```", text, flags=re.S)
    cmds = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith("vfexact plan "):
                cmds.append(shlex.split(line)[1:])
    return cmds


def test_campus_example_is_what_its_readme_commands_generate(tmp_path, monkeypatch):
    cmds = campus_commands()
    assert len(cmds) == 3  # scenario.json, scenario-poor.json, scenario-exit-poor.json
    monkeypatch.chdir(ROOT)
    for argv in cmds:
        k = argv.index("--out")
        target = ROOT / argv[k + 1]
        argv = argv[: k + 1] + [str(tmp_path / target.name)] + argv[k + 2 :]
        rc, text, err = run_cli(argv)
        assert rc == 0, err
        assert (tmp_path / target.name).read_bytes() == target.read_bytes(), target
    good = load_scenario(CAMPUS / "scenario.json")
    poor = load_scenario(CAMPUS / "scenario-poor.json")
    assert 30 <= good.nx <= 40 and 30 <= good.ny <= 40
    assert len(good.free_cells()) == len(poor.free_cells()) < 1200
    assert good != poor
