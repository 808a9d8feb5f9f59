"""Scenario files (format version 1): every refusal of the format, exact numbers, (i, j) indexing, round trip.

Each bad file is written to a temporary folder and loaded with
``vfexact.load_scenario``; the refusal must be a ``ScenarioError`` whose
message names the file and the offending key or ``rows[k][i]`` entry.
"""

from __future__ import annotations

import decimal
import json
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vfexact
from vfexact import CellKind, Outside, Scenario, ScenarioError, Tie, VfexactError, load_scenario
from vfexact.scenario import loads_scenario

# The example scenario of the file format's specification (README.md, "Scenario files", describes it).
SPEC_EXAMPLE = """{
  "vfexact": 1,
  "name": "corridor",
  "cell_size": 10,
  "turn_radius": 18,
  "tie": "both",
  "outside": "obstacle",
  "rows": [
    ["#",  "#",  "#"],
    [90,   90,   90 ],
    [90,   "G",  135]
  ]
}
"""

RAW = "@@RAW@@"  # placeholder replaced by a raw JSON token (NaN, Infinity, 1e400, ...)


def base_doc(**changes):
    doc = {"vfexact": 1, "cell_size": 10, "turn_radius": 18, "rows": [[90, "#"], [0, "G"]]}
    doc.update(changes)
    return doc


def doc_text(doc, raw: str | None = None) -> str:
    text = json.dumps(doc)
    if raw is not None:
        assert text.count(json.dumps(RAW)) == 1
        text = text.replace(json.dumps(RAW), raw)
    return text


def write(tmp_path: Path, content: str | bytes, name: str = "scenario.json") -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def refused(path: Path, where: str | None) -> ScenarioError:
    """Load ``path``, expect a ScenarioError naming the file and ``where``; return it."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    msg = str(err)
    assert str(path) in msg
    assert err.source == str(path)
    assert err.where == where
    if where is None:
        assert msg.startswith(f"{path}: ")
    else:
        assert msg.startswith(f"{path}: {where}: ")
    assert "\n" not in msg
    return err


# ---------------------------------------------------------------------------
# the file as a whole
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "",
        "{",
        "not json",
        "{'vfexact': 1}",
        '{"vfexact": 1,}',
        '{"vfexact": 1, "cell_size": 10, "turn_radius": 18, "rows": [[90]]} trailing',
        '{"vfexact": 1 "cell_size": 10}',
    ],
)
def test_not_json_is_refused(tmp_path, text):
    err = refused(write(tmp_path, text), None)
    assert "not valid JSON" in str(err)


@pytest.mark.parametrize("text", ["[]", "[1, 2]", "1", '"scenario"', "null", "true"])
def test_top_level_not_an_object_is_refused(tmp_path, text):
    err = refused(write(tmp_path, text), None)
    assert "expected a JSON object" in str(err)


def test_missing_file_is_refused(tmp_path):
    path = tmp_path / "does-not-exist.json"
    err = refused(path, None)
    assert "cannot read" in str(err)


def test_directory_is_refused(tmp_path):
    path = tmp_path / "a-folder.json"
    path.mkdir()
    refused(path, None)


@pytest.mark.parametrize(
    "raw",
    [
        b"\xff\xfe{}",
        '{"vfexact": 1, "name": "caf\u00e9", "cell_size": 10, "turn_radius": 18, "rows": [[90]]}'.encode("latin-1"),
        '{"vfexact": 1, "cell_size": 10, "turn_radius": 18, "rows": [[90]]}'.encode("utf-16"),
    ],
)
def test_non_utf8_bytes_are_refused(tmp_path, raw):
    err = refused(write(tmp_path, raw), None)
    assert "UTF-8" in str(err)


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    body = '{"vfexact": 1, "name": "caf\u00e9", "cell_size": 10, "turn_radius": 18, "rows": [[90]]}'
    sc = load_scenario(write(tmp_path, b"\xef\xbb\xbf" + body.encode("utf-8")))
    assert sc.name == "caf\u00e9"


@pytest.mark.parametrize("key", ["vfexact", "cell_size", "turn_radius", "rows", "name", "tie"])
def test_duplicate_key_is_refused(tmp_path, key):
    text = doc_text(base_doc(name="n", tie="both"))
    value = json.dumps(base_doc(name="n", tie="both")[key])
    # insert a second copy of the key right after the opening brace
    text = "{" + f'"{key}": {value}, ' + text[1:]
    err = refused(write(tmp_path, text), key)
    assert "more than once" in str(err)


@pytest.mark.parametrize(
    "key, where",
    [
        ("Name", "Name"),
        ("comment", "comment"),
        ("cellsize", "cellsize"),
        ("rows2", "rows2"),
        ("VFEXACT", "VFEXACT"),
        ("", '""'),  # keys that would not show plainly are named as JSON text
        (" tie", '" tie"'),
        ("a\nb", '"a\\nb"'),
    ],
)
def test_unknown_key_is_refused(tmp_path, key, where):
    err = refused(write(tmp_path, doc_text(base_doc(**{key: 1}))), where)
    assert "unknown key" in str(err)


@pytest.mark.parametrize("key", ["vfexact", "cell_size", "turn_radius", "rows"])
def test_missing_required_key_is_refused(tmp_path, key):
    doc = base_doc()
    del doc[key]
    err = refused(write(tmp_path, doc_text(doc)), key)
    assert "missing" in str(err)


# ---------------------------------------------------------------------------
# vfexact (format version)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("raw", ["true", "false", "1.0", "1e0", '"1"', "2", "0", "-1", "null", "[1]", "{}", "NaN"])
def test_wrong_format_version_is_refused(tmp_path, raw):
    err = refused(write(tmp_path, doc_text(base_doc(vfexact=RAW), raw)), "vfexact")
    assert "the integer 1" in str(err)


# ---------------------------------------------------------------------------
# cell_size and turn_radius
# ---------------------------------------------------------------------------

BAD_LENGTHS = [
    ("0", "0"),
    ("0.0", "0.0"),
    ("-0", "0"),
    ("-1", "-1"),
    ("-0.5", "-0.5"),
    ("-1e3", "-1E+3"),
    ("NaN", "NaN"),
    ("Infinity", "Infinity"),
    ("-Infinity", "-Infinity"),
    ('"10"', '"10"'),
    ('""', '""'),
    ("true", "true"),
    ("false", "false"),
    ("null", "null"),
    ("[10]", "an array"),
    ('{"m": 10}', "an object"),
]


@pytest.mark.parametrize("key", ["cell_size", "turn_radius"])
@pytest.mark.parametrize("raw, shown", BAD_LENGTHS)
def test_bad_length_is_refused(tmp_path, key, raw, shown):
    err = refused(write(tmp_path, doc_text(base_doc(**{key: RAW}), raw)), key)
    assert f"found {shown}," in str(err)


@pytest.mark.parametrize("key", ["cell_size", "turn_radius"])
@pytest.mark.parametrize("raw", ["1e400", "1" + "0" * 400, "1" + "0" * 5000, "1e-400", "1e100000000", "1e-100000000"])
def test_length_far_outside_float_range_is_refused(tmp_path, key, raw):
    # finite and positive, but no float64 computation can use it; refused quickly
    err = refused(write(tmp_path, doc_text(base_doc(**{key: RAW}), raw)), key)
    assert len(str(err)) < 300


@pytest.mark.parametrize("key", ["cell_size", "turn_radius"])
def test_length_with_too_many_decimal_places_is_refused(tmp_path, key):
    raw = "1." + "0" * 1000 + "1"  # 1001 digits after the point
    err = refused(write(tmp_path, doc_text(base_doc(**{key: RAW}), raw)), key)
    assert "1001 digits after the decimal point" in str(err)


# ---------------------------------------------------------------------------
# tie, outside, name
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("raw", ['"Both"', '"LEFT"', '"none"', '"left "', '""', "null", "1", "true", '["both"]'])
def test_unknown_tie_is_refused(tmp_path, raw):
    err = refused(write(tmp_path, doc_text(base_doc(tie=RAW), raw)), "tie")
    assert '"both", "left", "right"' in str(err)


@pytest.mark.parametrize("raw", ['"Obstacle"', '"wall"', '"exits"', '""', "null", "0", "false"])
def test_unknown_outside_is_refused(tmp_path, raw):
    err = refused(write(tmp_path, doc_text(base_doc(outside=RAW), raw)), "outside")
    assert '"obstacle", "exit"' in str(err)


@pytest.mark.parametrize("raw", ["3", "null", "true", "[]", "{}"])
def test_name_that_is_not_a_string_is_refused(tmp_path, raw):
    refused(write(tmp_path, doc_text(base_doc(name=RAW), raw)), "name")


# ---------------------------------------------------------------------------
# rows
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("raw", ["[]", "{}", "90", '"#"', "null", "true"])
def test_rows_not_a_nonempty_array_is_refused(tmp_path, raw):
    refused(write(tmp_path, doc_text(base_doc(rows=RAW), raw)), "rows")


@pytest.mark.parametrize(
    "rows, where",
    [
        ([[]], "rows[0]"),
        ([[90], []], "rows[1]"),
        ([[], [90]], "rows[0]"),
        ([[90, 90], [90, 90], []], "rows[2]"),
    ],
)
def test_an_empty_row_is_refused(tmp_path, rows, where):
    err = refused(write(tmp_path, doc_text(base_doc(rows=rows))), where)
    assert "empty" in str(err)


@pytest.mark.parametrize(
    "rows, where",
    [
        ([[90, 90], [90]], "rows[1]"),
        ([[90], [90, 90]], "rows[1]"),
        ([[90, 90, 90], [90, 90, 90], [90, 90]], "rows[2]"),
        ([[90, 90], [90, 90], [90, 90, 90], [90]], "rows[2]"),
    ],
)
def test_ragged_rows_are_refused(tmp_path, rows, where):
    err = refused(write(tmp_path, doc_text(base_doc(rows=rows))), where)
    assert "ragged" in str(err)


@pytest.mark.parametrize("raw", ["90", '"#"', "null", "{}"])
def test_a_row_that_is_not_an_array_is_refused(tmp_path, raw):
    rows = [[90, 90], [90, 90], RAW]
    refused(write(tmp_path, doc_text(base_doc(rows=rows), raw)), "rows[2]")


BAD_ENTRIES = [
    ('"g"', '"g"'),
    ('"X"', '"X"'),
    ('"#G"', '"#G"'),
    ('" #"', '" #"'),
    ('"90"', '"90"'),
    ('""', '""'),
    ('"free"', '"free"'),
    ("null", "null"),
    ("true", "true"),
    ("false", "false"),
    ("[]", "an array"),
    ("[90]", "an array"),
    ("{}", "an object"),
    ("NaN", "NaN"),
    ("Infinity", "Infinity"),
    ("-Infinity", "-Infinity"),
]

# a 3-row by 4-column map; (k, i) is the position of the bad entry in the file
POSITIONS = [(0, 0), (0, 3), (1, 2), (2, 0), (2, 3)]


@pytest.mark.parametrize("raw, shown", BAD_ENTRIES)
@pytest.mark.parametrize("k, i", POSITIONS)
def test_bad_entry_is_refused_at_its_position(tmp_path, raw, shown, k, i):
    rows = [[0, 45, "#", 90], ["G", 180, 270, 300], [10, 20, 30, "#"]]
    rows[k][i] = RAW
    err = refused(write(tmp_path, doc_text(base_doc(rows=rows), raw)), f"rows[{k}][{i}]")
    assert f"found {shown}," in str(err)
    assert '"#"' in str(err) and '"G"' in str(err)


def test_heading_with_too_many_decimal_places_is_refused(tmp_path):
    rows = [[90, 90], [90, RAW]]
    raw = "0." + "0" * 2000 + "1"
    err = refused(write(tmp_path, doc_text(base_doc(rows=rows), raw)), "rows[1][1]")
    assert "2001 digits after the decimal point" in str(err)


@pytest.mark.parametrize(
    "rows",
    [
        [["#"]],
        [["G"]],
        [["#", "G"], ["G", "#"]],
        [["#", "#", "#"], ["#", "#", "#"]],
    ],
)
def test_map_without_a_free_cell_is_refused(tmp_path, rows):
    err = refused(write(tmp_path, doc_text(base_doc(rows=rows))), "rows")
    assert "no free cell" in str(err)


def test_refusal_is_a_vfexact_error_and_a_value_error(tmp_path):
    path = write(tmp_path, doc_text(base_doc(cell_size=0)))
    with pytest.raises(VfexactError):
        load_scenario(path)
    with pytest.raises(ValueError):
        load_scenario(path)


def test_load_scenario_accepts_str_and_pathlike(tmp_path):
    path = write(tmp_path, SPEC_EXAMPLE)
    assert load_scenario(str(path)) == load_scenario(path)


# ---------------------------------------------------------------------------
# what a good file means
# ---------------------------------------------------------------------------


def test_spec_example_loads_with_i_j_indexing(tmp_path):
    sc = load_scenario(write(tmp_path, SPEC_EXAMPLE))
    assert (sc.nx, sc.ny) == (3, 3)
    assert sc.name == "corridor"
    assert sc.d == 10 and isinstance(sc.d, Fraction)
    assert sc.r == 18 and isinstance(sc.r, Fraction)
    assert sc.tie is Tie.BOTH
    assert sc.outside is Outside.OBSTACLE
    # rows[0] is the north row j = 2
    for i in range(3):
        assert sc.kind(i, 2) is CellKind.OBSTACLE
        assert sc.heading(i, 2) is None
        assert sc.kind(i, 1) is CellKind.FREE
        assert sc.heading(i, 1) == 90
    # rows[2] = [90, "G", 135] is the south row j = 0
    assert sc.heading(0, 0) == 90
    assert sc.kind(1, 0) is CellKind.GOAL and sc.heading(1, 0) is None
    assert sc.heading(2, 0) == 135
    assert sc.free_cells() == [(0, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    assert (sc.width, sc.height) == (30, 30)


def test_indexing_of_a_non_square_map(tmp_path):
    # 2 rows (ny = 2) by 3 columns (nx = 3); cell (i, j) is rows[ny - 1 - j][i]
    text = doc_text(base_doc(rows=[[1, 2, 3], [4, 5, "#"]]))
    sc = load_scenario(write(tmp_path, text))
    assert (sc.nx, sc.ny) == (3, 2)
    assert [sc.heading(i, 1) for i in range(3)] == [1, 2, 3]
    assert [sc.heading(i, 0) for i in range(2)] == [4, 5]
    assert sc.kind(2, 0) is CellKind.OBSTACLE
    assert list(sc.cells()) == [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    assert sc.in_map(2, 1) and not sc.in_map(3, 0) and not sc.in_map(0, 2) and not sc.in_map(-1, 0)
    with pytest.raises(IndexError):
        sc.kind(0, 2)
    with pytest.raises(IndexError):
        sc.heading(3, 0)


@pytest.mark.parametrize(
    "raw, expected",
    [
        ("33.3", Fraction(333, 10)),
        ("22.5", Fraction(45, 2)),
        ("0.1", Fraction(1, 10)),
        ("-90", Fraction(270)),
        ("-0.1", Fraction(3599, 10)),
        ("720.5", Fraction(1, 2)),
        ("360", Fraction(0)),
        ("-720", Fraction(0)),
        ("-0", Fraction(0)),
        ("359.999", Fraction(359999, 1000)),
        ("1e2", Fraction(100)),
        ("3.6E2", Fraction(0)),
        ("1E-3", Fraction(1, 1000)),
        ("45.00", Fraction(45)),
        # 10**k = 280 (mod 360) for every k >= 3: 1000 = 2*360 + 280 and 10*280 = 7*360 + 280
        ("1e100000000", Fraction(280)),
        ("1" + "0" * 5000, Fraction(280)),
        ("-1e100000000", Fraction(80)),
    ],
)
def test_headings_are_exact_fractions_modulo_360(tmp_path, raw, expected):
    sc = load_scenario(write(tmp_path, doc_text(base_doc(rows=[[RAW]]), raw)))
    h = sc.heading(0, 0)
    assert isinstance(h, Fraction)
    assert h == expected


def test_lengths_are_exact(tmp_path):
    text = doc_text(base_doc(cell_size=RAW, turn_radius=25), "0.1")
    sc = load_scenario(write(tmp_path, text))
    assert sc.d == Fraction(1, 10)
    assert sc.d != Fraction(0.1)  # not the binary float nearest 0.1
    assert sc.r == 25


def test_defaults(tmp_path):
    sc = load_scenario(write(tmp_path, doc_text(base_doc())))
    assert sc.tie is Tie.BOTH
    assert sc.outside is Outside.OBSTACLE
    assert sc.name is None


@pytest.mark.parametrize("tie, member", [("both", Tie.BOTH), ("left", Tie.LEFT), ("right", Tie.RIGHT)])
@pytest.mark.parametrize("outside, omember", [("obstacle", Outside.OBSTACLE), ("exit", Outside.EXIT)])
def test_tie_and_outside_values(tmp_path, tie, member, outside, omember):
    sc = load_scenario(write(tmp_path, doc_text(base_doc(tie=tie, outside=outside))))
    assert sc.tie is member
    assert sc.outside is omember


def test_from_rows_equals_the_loaded_file(tmp_path):
    loaded = load_scenario(write(tmp_path, SPEC_EXAMPLE))
    built = Scenario.from_rows(
        [["#", "#", "#"], [90, 90, 90], [90, "G", 135]], cell_size=10, turn_radius=18, name="corridor"
    )
    assert built == loaded


def test_from_rows_refuses_like_the_file():
    with pytest.raises(ScenarioError) as info:
        Scenario.from_rows([[90, "90"]], cell_size=10, turn_radius=18)
    assert info.value.where == "rows[0][1]"
    assert str(info.value).startswith("<rows>: rows[0][1]: ")


def test_to_json_refuses_a_heading_without_a_finite_decimal():
    sc = Scenario.from_rows([[90, "#"], [Fraction(1, 3), 0]], cell_size=10, turn_radius=18)
    with pytest.raises(ScenarioError) as info:
        sc.to_json()
    assert info.value.where == "rows[1][0]"


def test_spec_example_round_trips(tmp_path):
    sc = load_scenario(write(tmp_path, SPEC_EXAMPLE))
    out = tmp_path / "out.json"
    text = sc.to_json(out)
    assert out.read_text(encoding="utf-8") == text
    again = load_scenario(out)
    assert again == sc
    assert again.name == "corridor"


def test_package_exports_load_scenario():
    assert vfexact.load_scenario is load_scenario
    assert vfexact.ScenarioError is ScenarioError


# ---------------------------------------------------------------------------
# round trip (property)
# ---------------------------------------------------------------------------


@st.composite
def decimal_tokens(draw, positive: bool = False):
    """Decimal number text as a file would hold it: 12, -3.25, 4.5e1, 0.001, 7E-2 ..."""
    digits = draw(st.integers(min_value=1 if positive else -(10**7), max_value=10**7))
    places = draw(st.integers(min_value=0, max_value=6))
    value = decimal.Decimal(digits).scaleb(-places)
    style = draw(st.sampled_from(["plain", "exp", "upper-exp"]))
    if style == "plain":
        text = format(value, "f")
    else:
        sign, ds, exp = value.as_tuple()
        mantissa = ("-" if sign else "") + "".join(map(str, ds))
        text = f"{mantissa}{'e' if style == 'exp' else 'E'}{exp}"
    assert decimal.Decimal(text) == value
    return text, value


@st.composite
def scenario_texts(draw):
    nx = draw(st.integers(min_value=1, max_value=5))
    ny = draw(st.integers(min_value=1, max_value=5))
    free_at = (draw(st.integers(0, ny - 1)), draw(st.integers(0, nx - 1)))  # at least one free cell
    tokens = [[None] * nx for _ in range(ny)]
    expected = [[None] * nx for _ in range(ny)]
    for k in range(ny):
        for i in range(nx):
            kind = "free" if (k, i) == free_at else draw(st.sampled_from(["free", "free", "#", "G"]))
            if kind == "free":
                text, value = draw(decimal_tokens())
                tokens[k][i] = text
                expected[k][i] = Fraction(value) % 360
            else:
                tokens[k][i] = json.dumps(kind)
                expected[k][i] = CellKind(kind)
    d_text, d_value = draw(decimal_tokens(positive=True))
    r_text, r_value = draw(decimal_tokens(positive=True))
    parts = ['"vfexact": 1', f'"cell_size": {d_text}', f'"turn_radius": {r_text}']
    tie = draw(st.sampled_from([None, "both", "left", "right"]))
    outside = draw(st.sampled_from([None, "obstacle", "exit"]))
    name = draw(st.none() | st.text(max_size=20))
    if tie is not None:
        parts.append(f'"tie": "{tie}"')
    if outside is not None:
        parts.append(f'"outside": "{outside}"')
    if name is not None:
        parts.append(f'"name": {json.dumps(name)}')
    parts.append('"rows": [' + ", ".join("[" + ", ".join(row) + "]" for row in tokens) + "]")
    order = draw(st.permutations(parts))
    text = "{" + ", ".join(order) + "}"
    facts = {
        "nx": nx,
        "ny": ny,
        "d": Fraction(d_value),
        "r": Fraction(r_value),
        "tie": Tie(tie or "both"),
        "outside": Outside(outside or "obstacle"),
        "name": name,
        "rows": expected,
    }
    return text, facts


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(scenario_texts())
def test_random_scenarios_load_as_written_and_round_trip(tmp_path, case):
    text, facts = case
    sc = loads_scenario(text, "random.json")
    assert (sc.nx, sc.ny) == (facts["nx"], facts["ny"])
    assert (sc.d, sc.r) == (facts["d"], facts["r"])
    assert (sc.tie, sc.outside, sc.name) == (facts["tie"], facts["outside"], facts["name"])
    for k, row in enumerate(facts["rows"]):
        j = sc.ny - 1 - k
        for i, want in enumerate(row):
            if isinstance(want, CellKind):
                assert sc.kind(i, j) is want
            else:
                assert sc.kind(i, j) is CellKind.FREE
                assert sc.heading(i, j) == want
    again = loads_scenario(sc.to_json(), "again.json")
    assert again == sc
    out = tmp_path / "round-trip.json"
    written = sc.to_json(out)
    assert load_scenario(out) == sc
    assert out.read_text(encoding="utf-8") == written
