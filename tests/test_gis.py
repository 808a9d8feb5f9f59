"""GIS in and out: the scenario's frame, plan's projection, vfexact export, zones on the figures.

Expected values come from pyproj transformations built here from the CRS strings (not from
vfexact's own helpers), from shapely geometry of the input zones, from the UTM definition
(false easting 500000 m on the central meridian) and from the reference simulator's own
sampling of witness trajectories (``vfexact.sim.Piece.sample``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import CRS, Geod, Transformer
from shapely.geometry import Point, shape
from shapely.ops import unary_union

from vfexact import load_scenario
from vfexact.cli import main
from vfexact.errors import ScenarioError
from vfexact.gis.export import report_geojson, witness_path
from vfexact.scenario import Scenario, loads_scenario
from vfexact.verify import SCHEMA as REPORT_SCHEMA, VerifySettings, verify

ROOT = Path(__file__).resolve().parent.parent
CAMPUS = ROOT / "examples" / "campus"
FRAMED = ROOT / "tests" / "data" / "corridor-framed.json"


def doc_with(frame_text: str) -> str:
    return '{"vfexact": 1, "cell_size": 10, "turn_radius": 18, %s "rows": [[90, "#"]]}' % frame_text


# ---------------------------------------------------------------------------
# the frame in the scenario
# ---------------------------------------------------------------------------


def test_frame_is_read_kept_and_written_back():
    sc = loads_scenario(doc_with('"frame": {"crs": "EPSG:32632", "origin": [500000, 4649776.5]},'))
    assert sc.frame.crs == "EPSG:32632" and sc.frame.origin == (500000, 4649776.5)
    text = sc.to_json()
    assert '"frame": {"crs": "EPSG:32632", "origin": [500000, 4649776.5]}' in text
    assert loads_scenario(text) == sc and loads_scenario(text).frame == sc.frame
    assert loads_scenario(doc_with("")).frame is None
    built = Scenario.from_rows([[90, "#"]], cell_size=10, turn_radius=18,
                               frame={"crs": "EPSG:32632", "origin": [500000, 4649776.5]})
    assert built == sc


@pytest.mark.parametrize("frame,where,needle", [
    ("3", "frame", "expected an object"),
    ('{"origin": [1, 2]}', "frame.crs", "missing"),
    ('{"crs": "EPSG:32632"}', "frame.origin", "missing"),
    ('{"crs": "EPSG:32632", "origin": [1, 2], "zone": 32}', "frame.zone", "unknown key"),
    ('{"crs": 32632, "origin": [1, 2]}', "frame.crs", "expected a string"),
    ('{"crs": "EPSG:99999", "origin": [1, 2]}', "frame.crs", "pyproj does not know"),
    ('{"crs": "not a crs at all", "origin": [1, 2]}', "frame.crs", "pyproj does not know"),
    ('{"crs": "EPSG:4326", "origin": [1, 2]}', "frame.crs", "geographic"),
    ('{"crs": "EPSG:2263", "origin": [1, 2]}', "frame.crs", "expected metres"),
    ('{"crs": "EPSG:32632", "origin": [1]}', "frame.origin", "expected two finite numbers"),
    ('{"crs": "EPSG:32632", "origin": "1 2"}', "frame.origin", "expected two finite numbers"),
    ('{"crs": "EPSG:32632", "origin": [1, NaN]}', "frame.origin[1]", "finite number"),
    ('{"crs": "EPSG:32632", "origin": [true, 2]}', "frame.origin[0]", "finite number"),
    ('{"crs": "EPSG:32632", "origin": ["1", 2]}', "frame.origin[0]", "finite number"),
    ('{"crs": "EPSG:32632", "origin": [1e999999, 2]}', "frame.origin[0]", "outside the range"),
])
def test_frame_errors_name_the_key(frame, where, needle):
    with pytest.raises(ScenarioError) as err:
        loads_scenario(doc_with(f'"frame": {frame},'), "s.json")
    assert str(err.value).startswith(f"s.json: {where}: "), str(err.value)
    assert needle in str(err.value)


def test_a_huge_crs_string_is_refused_without_echoing_it():
    with pytest.raises(ScenarioError) as err:
        loads_scenario(doc_with('"frame": {"crs": "%s", "origin": [1, 2]},' % ("x" * 20000)), "s.json")
    assert "a string of 20000 characters" in str(err.value) and len(str(err.value)) < 200


def test_frame_errors_from_the_command_line(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(doc_with('"frame": {"crs": "EPSG:4326", "origin": [1, 2]},'), encoding="utf-8")
    assert main(["simulate", str(path), "--x", "1", "--y", "1", "--theta-deg", "0"]) == 2


# ---------------------------------------------------------------------------
# plan: lon/lat in, frame out, and metres that look like degrees
# ---------------------------------------------------------------------------


def lonlat_zones(path: Path, lon0: float, lat0: float, s: float) -> Path:
    ring = [[lon0, lat0], [lon0 + s, lat0], [lon0 + s, lat0 + s], [lon0, lat0 + s], [lon0, lat0]]
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "block"}, "geometry": {"type": "Polygon", "coordinates": [ring]}}]}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def test_lonlat_round_trip_through_plan_verify_and_export_within_a_metre(tmp_path, capsys):
    lon0, lat0, s = 11.3921, 47.2684, 0.0003    # Innsbruck: UTM zone 32N
    goal = (11.3932, 47.2681)
    zones = lonlat_zones(tmp_path / "z.geojson", lon0, lat0, s)
    scen = tmp_path / "s.json"
    assert main(["plan", "--nofly", str(zones), "--lonlat", "--goal", str(goal[0]), str(goal[1]),
                 "--out", str(scen)]) == 0
    sc = load_scenario(scen)
    assert sc.frame.crs == "EPSG:32632"   # floor((11.39 + 180) / 6) + 1 = 32, north
    out = tmp_path / "v"
    assert main(["verify", str(scen), "--out", str(out), "--tol", "0.5", "--samples", "0", "--no-html",
                 "--quiet"]) == 0
    gj = tmp_path / "cells.geojson"
    assert main(["export", str(out), "--geojson", str(gj)]) == 0
    capsys.readouterr()
    wgs = json.loads((tmp_path / "cells.wgs84.geojson").read_text())
    native = json.loads(gj.read_text())
    assert "crs" not in wgs and CRS.from_user_input(native["crs"]["properties"]["name"]) == CRS("EPSG:32632")

    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
    to_ll = Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True)
    x0, y0 = (float(v) for v in sc.frame.origin)
    d = float(sc.d)
    geod = Geod(ellps="WGS84")
    cells = [f for f in wgs["features"] if f["properties"]["feature"] == "cell"]
    assert len(cells) == sc.nx * sc.ny
    for f in cells:
        i, j = f["properties"]["i"], f["properties"]["j"]
        ring = f["geometry"]["coordinates"][0]
        # lon/lat out -> the grid's corners: (x0 + i d, y0 + j d) ... within a millimetre
        xs, ys = to_utm.transform([p[0] for p in ring], [p[1] for p in ring])
        want = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1), (i, j)]
        for X, Y, (a, b) in zip(xs, ys, want):
            assert abs(X - (x0 + a * d)) < 1e-3 and abs(Y - (y0 + b * d)) < 1e-3
    # lon/lat in -> plan -> export -> lon/lat: the goal's cell holds the goal, its SW corner within 1 m
    # (geodesic) of where the goal's UTM position says it is
    (gcell,) = [f for f in cells if f["properties"]["kind"] == "goal"]
    assert shape(gcell["geometry"]).contains(Point(goal))
    gx, gy = to_utm.transform(*goal)
    i, j = gcell["properties"]["i"], gcell["properties"]["j"]
    assert (math.floor((gx - x0) / d), math.floor((gy - y0) / d)) == (i, j)
    corner = gcell["geometry"]["coordinates"][0][0]
    expect = to_ll.transform(x0 + i * d, y0 + j * d)
    assert geod.inv(corner[0], corner[1], expect[0], expect[1])[2] < 1.0
    # every corner of the input zone lies in an obstacle cell (or on its edge), within 1 m
    obstacles = unary_union([shape(f["geometry"]) for f in cells if f["properties"]["kind"] == "obstacle"])
    for lon, lat in [(lon0, lat0), (lon0 + s, lat0), (lon0 + s, lat0 + s), (lon0, lat0 + s)]:
        near = shapely.ops.nearest_points(obstacles, Point(lon, lat))[0]
        assert geod.inv(lon, lat, near.x, near.y)[2] < 1.0


def test_plan_warns_when_metres_look_like_degrees(tmp_path, capsys):
    zones = lonlat_zones(tmp_path / "z.geojson", -95.946, 36.152, 0.001)
    # read as metres, the goal 0.0015 "m" from the zone falls in the zone's cell: refused, with the hint
    rc = main(["plan", "--nofly", str(zones), "--goal", "-95.9445", "36.1535", "--out", str(tmp_path / "s.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "the goal" in err and "look like longitude/latitude in degrees" in err and "--lonlat" in err
    # a goal given in metres far from the zone's cell: planned, with the warning on standard error and in the summary
    rc = main(["plan", "--nofly", str(zones), "--goal", "150", "160", "--out", str(tmp_path / "s.json")])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "vfexact plan: warning: the coordinates look like longitude/latitude in degrees" in err
    assert "--lonlat" in err and "warning:   the coordinates look like" in out
    assert load_scenario(tmp_path / "s.json").frame is None
    # the same zones as metres of a 300 m campus: no warning
    big = lonlat_zones(tmp_path / "m.geojson", 0, 0, 100)
    assert main(["plan", "--nofly", str(big), "--goal", "150", "50", "--out", str(tmp_path / "m.json")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_plan_crs_option_and_file_member(tmp_path, capsys):
    zones = lonlat_zones(tmp_path / "z.geojson", 500000, 4649700, 30)
    out = tmp_path / "s.json"
    assert main(["plan", "--nofly", str(zones), "--goal", "500050", "4649760", "--crs", "EPSG:32632",
                 "--out", str(out)]) == 0
    sc = load_scenario(out)
    assert sc.frame.crs == "EPSG:32632" and sc.frame.origin == (499980, 4649680)   # floor((500000 - 20) / 10) * 10
    assert "frame:     EPSG:32632" in capsys.readouterr().out
    assert main(["plan", "--nofly", str(zones), "--goal", "500050", "4649760", "--crs", "EPSG:4326",
                 "--out", str(out)]) == 2
    assert "geographic" in capsys.readouterr().err
    doc = json.loads(zones.read_text())
    doc["crs"] = {"type": "name", "properties": {"name": "EPSG:4326"}}
    zones.write_text(json.dumps(doc))
    assert main(["plan", "--nofly", str(zones), "--goal", "500050", "4649760", "--out", str(out)]) == 2
    assert "lon/lat option" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# export
# ---------------------------------------------------------------------------


def campus_report_skeleton() -> dict:
    """The parts of a campus report that the cell polygons depend on (kinds, frame, grid), every free
    cell undecided; the polygons do not depend on verdicts.  The slow tier exports a real report."""
    sc = load_scenario(CAMPUS / "scenario.json")
    res_like = {
        "schema": REPORT_SCHEMA,
        "scenario": {
            "name": sc.name, "sha256": None, "nx": sc.nx, "ny": sc.ny, "cell_size": "10", "turn_radius": "18",
            "obstacles": [[i, j] for i, j in sc.cells() if sc.kind(i, j).value == "#"],
            "goals": [[i, j] for i, j in sc.cells() if sc.kind(i, j).value == "G"],
            "frame": sc.frame.to_dict(),
        },
        "cells": [{"i": i, "j": j, "status": "undecided", "reason": "not verified in this test",
                   "unsafe_fraction": {"estimate": None, "lower": 0.0, "upper": 1.0}, "witness": None}
                  for i, j in sc.free_cells()],
    }
    return res_like


def check_campus_cells(doc: dict) -> None:
    """Obstacle cells are exactly the cells whose closed squares meet a zone of nofly.geojson."""
    zones_doc = json.loads((CAMPUS / "nofly.geojson").read_text())
    frame = load_scenario(CAMPUS / "scenario.json").frame
    assert CRS.from_user_input(doc["crs"]["properties"]["name"]) == CRS.from_user_input(frame.crs)
    assert CRS.from_user_input(zones_doc["crs"]["properties"]["name"]) == CRS.from_user_input(frame.crs)
    zones = unary_union([shape(f["geometry"]) for f in zones_doc["features"]])
    cells = [f for f in doc["features"] if f["properties"]["feature"] == "cell"]
    assert len(cells) == 34 * 34
    kinds = {}
    for f in cells:
        poly = shape(f["geometry"])
        assert poly.is_valid and poly.area == pytest.approx(100.0)
        p = f["properties"]
        kinds[p["kind"]] = kinds.get(p["kind"], 0) + 1
        assert (p["kind"] == "obstacle") == poly.intersects(zones), (p["i"], p["j"])
        if p["kind"] == "obstacle":
            assert p["verdict"] == "unsafe"
    assert kinds == {"free": 820, "obstacle": 335, "goal": 1}


def test_campus_cells_land_on_the_no_fly_zones():
    doc = report_geojson(campus_report_skeleton())
    check_campus_cells(doc)
    # the WGS 84 version places the same squares on the Earth near Tulsa
    wgs = report_geojson(campus_report_skeleton(), crs="wgs84")
    frame_crs = doc["crs"]["properties"]["name"]
    back = Transformer.from_crs("EPSG:4326", frame_crs, always_xy=True)
    for a, b in zip(doc["features"], wgs["features"]):
        ring_ll = np.asarray(b["geometry"]["coordinates"][0])
        assert np.all((-96.0 < ring_ll[:, 0]) & (ring_ll[:, 0] < -95.9)) and np.all((36.1 < ring_ll[:, 1]) & (ring_ll[:, 1] < 36.2))
        x, y = back.transform(ring_ll[:, 0], ring_ll[:, 1])
        assert np.allclose(np.column_stack([x, y]), a["geometry"]["coordinates"][0], atol=1e-3)


@pytest.mark.slow
def test_campus_export_of_a_real_report(tmp_path):
    out = tmp_path / "campus"
    assert main(["verify", str(CAMPUS / "scenario.json"), "--out", str(out), "--tol", "0.0625", "--samples", "0",
                 "--no-html", "--quiet"]) == 0
    assert main(["export", str(out), "--geojson", str(tmp_path / "c.geojson")]) == 0
    doc = json.loads((tmp_path / "c.geojson").read_text())
    check_campus_cells(doc)
    report = json.loads((out / "report.json").read_text())
    cells = {(c["i"], c["j"]): c for c in report["cells"]}
    for f in doc["features"]:
        p = f["properties"]
        if p["feature"] == "cell" and p["kind"] == "free":
            assert p["verdict"] == cells[(p["i"], p["j"])]["status"]
    witnesses = [f for f in doc["features"] if f["properties"]["feature"] == "witness"]
    assert len(witnesses) == sum(1 for c in report["cells"] if c["witness"] and c["witness"]["trajectory"]) > 0
    frame = load_scenario(CAMPUS / "scenario.json").frame
    x0, y0 = (float(v) for v in frame.origin)
    geofence = shapely.box(x0, y0, x0 + 340, y0 + 340).exterior
    obstacles = unary_union([shape(f["geometry"]) for f in doc["features"] if f["properties"].get("kind") == "obstacle"])
    for w in witnesses:
        # every confirmed witness ends on an obstacle cell or on the geofence (outside = obstacle)
        if w["properties"]["confirmed_by_simulation"]:
            end = Point(w["geometry"]["coordinates"][-1])
            assert min(obstacles.distance(end), geofence.distance(end)) < 1e-6


def test_witness_lines_follow_the_simulated_trajectory(tmp_path):
    sc = load_scenario(FRAMED)
    res = verify(sc, VerifySettings.from_tolerance(1 / 8, samples_per_cell=16))
    report = json.loads(json.dumps(res.to_dict()))
    doc = report_geojson(report)
    lines = [f for f in doc["features"] if f["properties"]["feature"] == "witness"]
    assert {(f["properties"]["i"], f["properties"]["j"]) for f in lines} == set(res.unsafe_cells()) == {(0, 0), (0, 1)}
    x0, y0 = 500000.0, 4649776.5
    for f in lines:
        i, j = f["properties"]["i"], f["properties"]["j"]
        w = res.witness(i, j)
        want = []
        for piece in w.trajectory.pieces:
            for p in piece.sample(16):
                if not want or math.dist(want[-1], p) > 1e-9:
                    want.append(p)
        got = np.asarray(f["geometry"]["coordinates"]) - [x0, y0]
        assert got.shape == (len(want), 2)
        assert np.allclose(got, want, atol=1e-6)
        # it ends on the geofence (x = 0 or x = 10, outside = obstacle) or where the obstacle row begins
        # (y = 20): the corridor's only ways to be unsafe
        ex, ey = got[-1]
        assert min(abs(ex), abs(ex - 10.0), abs(ey - 20.0)) < 1e-6
        assert f["properties"]["confirmed_by_simulation"] is True and f["properties"]["outcome"] == "obstacle"
    assert witness_path(report["cells"][0]["witness"], 18.0)[0] == pytest.approx((report["cells"][0]["witness"]["x"],
                                                                                 report["cells"][0]["witness"]["y"]))


def test_export_without_a_frame_and_its_errors(tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["verify", str(ROOT / "examples" / "corridor.json"), "--out", str(out), "--tol", "0.5",
                 "--samples", "0", "--no-html", "--quiet"]) == 0
    assert main(["export", str(out), "--geojson", str(tmp_path / "c.geojson")]) == 0
    text = capsys.readouterr().out
    assert "map metres (the scenario has no frame)" in text and not (tmp_path / "c.wgs84.geojson").exists()
    doc = json.loads((tmp_path / "c.geojson").read_text())
    assert "crs" not in doc and doc["vfexact"]["frame"] is None
    ring = doc["features"][0]["geometry"]["coordinates"][0]
    assert ring == [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [0.0, 0.0]]
    assert main(["export", str(out), "--geojson", str(tmp_path / "c.geojson"), "--wgs84", str(tmp_path / "w")]) == 2
    assert "needs a scenario with a frame" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "nowhere"), "--geojson", str(tmp_path / "c.geojson")]) == 2
    assert "cannot read the report" in capsys.readouterr().err
    (tmp_path / "other.json").write_text('{"schema": "vfexact.compare-mc/1"}')
    assert main(["export", str(tmp_path / "other.json"), "--geojson", str(tmp_path / "c.geojson")]) == 2
    assert "not a verification report" in capsys.readouterr().err


def test_verify_zones_needs_a_frame(tmp_path, capsys):
    rc = main(["verify", str(ROOT / "examples" / "corridor.json"), "--out", str(tmp_path / "v"),
               "--zones", str(CAMPUS / "nofly.geojson"), "--quiet"])
    assert rc == 2 and "--zones needs a scenario with a frame" in capsys.readouterr().err


def test_utm_false_easting_on_the_central_meridian():
    from vfexact.gis.frame import from_lonlat, utm_crs_for

    assert utm_crs_for(9.0, 45.0) == "EPSG:32632" and utm_crs_for(-93.0, -10.0) == "EPSG:32715"
    x, y = from_lonlat("EPSG:32632", 9.0, 0.0)
    assert (x, y) == pytest.approx((500000.0, 0.0), abs=1e-6)


def test_map_figures_are_in_frame_coordinates_and_draw_the_zones():
    from matplotlib.figure import Figure
    from matplotlib.patches import PathPatch

    from vfexact.gis.draw import decorate_map, map_layers
    from vfexact.plan import load_zones

    sc = load_scenario(CAMPUS / "scenario.json")   # frame origin (-20, -20) in the zones' CRS
    zones = load_zones(CAMPUS / "nofly.geojson")
    ax = Figure().add_subplot(1, 1, 1)
    ax.set_xlim(0, 340)
    with map_layers(list(zones)):
        decorate_map(ax, sc)
    patches = [p for p in ax.patches if isinstance(p, PathPatch)]
    parts = sum(len(getattr(g, "geoms", [g])) for g in zones)
    assert len(patches) == parts == 10   # nine features, one a MultiPolygon of two blocks
    # the first zone (Fine Arts, a quadrilateral) moved by -origin = (+20, +20) into map metres
    first = np.asarray(zones[0].exterior.coords) + 20.0
    assert np.allclose(patches[0].get_path().vertices[: len(first)], first)
    fmt = ax.xaxis.get_major_formatter()
    assert fmt(0.0, 0) == "-20" and fmt(170.0, 0) == "150"
    # ticks at round frame values: 0, 50, ... 300 are map positions 20, 70, ... 320
    assert list(ax.get_xticks()) == [20.0 + 50 * k for k in range(7)]
    # without zones only the frame's labels; without a frame nothing
    ax2 = Figure().add_subplot(1, 1, 1)
    decorate_map(ax2, sc)
    assert not ax2.patches and "frame" in ax2.get_xlabel()
    ax3 = Figure().add_subplot(1, 1, 1)
    decorate_map(ax3, load_scenario(ROOT / "examples" / "corridor.json"))
    assert ax3.get_xlabel() == ""
