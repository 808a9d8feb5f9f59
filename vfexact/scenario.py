"""Scenario files (format version 1): load, validate, and write back.

A scenario is the grid map, the navigational policy (one commanded heading
per free cell), the cell size ``d``, the minimum turning radius ``r`` and the
``tie`` and ``outside`` rules of the model (``docs/model.md``).  The
file format is described in ``README.md`` ("Scenario files").

Numbers are kept exact: headings, ``d`` and ``r`` are :class:`fractions.Fraction`
read from the file's decimal text, never via a binary float, so that exact
equalities of headings (errors of 0 and 180 degrees) can be decided exactly.

Indexing is ``(i, j)``: ``i`` the column from the west, ``j`` the row from the
south.  In the file, ``rows[0]`` is the northernmost row, so cell ``(i, j)`` is
``rows[ny - 1 - j][i]``.
"""

from __future__ import annotations

import decimal
import enum
import json
import math
import os
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterator, Sequence

from .errors import ScenarioError
from .gis.frame import Frame, check_crs

__all__ = [
    "CellKind",
    "Tie",
    "Outside",
    "Scenario",
    "Frame",
    "load_scenario",
    "FORMAT_VERSION",
]

FORMAT_VERSION = 1

_TOP_KEYS = ("vfexact", "name", "cell_size", "turn_radius", "tie", "outside", "frame", "rows")
_FRAME_KEYS = ("crs", "origin")
_REQUIRED = ("vfexact", "cell_size", "turn_radius", "rows")


class CellKind(enum.Enum):
    """What a grid cell is (docs/model.md, "The world and the grid")."""

    FREE = "free"
    OBSTACLE = "#"
    GOAL = "G"


class Tie(str, enum.Enum):
    """What the controller does at a heading error of exactly 180 degrees."""

    BOTH = "both"
    LEFT = "left"
    RIGHT = "right"


class Outside(str, enum.Enum):
    """What leaving the map means."""

    OBSTACLE = "obstacle"
    EXIT = "exit"


class _NonFinite:
    """Marker for NaN / Infinity tokens, which JSON does not allow."""

    def __init__(self, token: str):
        self.token = token

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return self.token


def _describe(value: Any) -> str:
    if isinstance(value, _NonFinite):
        return value.token
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (int, decimal.Decimal)):
        text = str(value) if not isinstance(value, int) or value.bit_length() < 1000 else "a huge integer"
        if len(text) > 40:
            text = f"{text[:20]}... (a number of {len(text)} characters)"
        return text
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return repr(value)  # pragma: no cover


# At most this many digits after the decimal point.  Without a bound a short
# token such as 1e-100000000 would make the exact value (and its decimal text
# in ``to_json``) astronomically large; no map needs more than a few places.
MAX_DECIMAL_PLACES = 1000
#: The longest ``frame.crs`` text accepted (a PROJ string or WKT of a projected CRS is far shorter).
MAX_CRS_LENGTH = 10_000


class _TooPrecise(Exception):
    """A decimal with more than MAX_DECIMAL_PLACES digits after the point."""

    def __init__(self, places: int):
        self.places = places
        super().__init__(places)


def _exact_number(value: Any, modulo: int | None = None) -> Fraction | None:
    """The exact value of a JSON number, or None if ``value`` is not a finite number.

    With ``modulo`` the value is reduced modulo that integer (a heading taken
    modulo 360); a decimal with a large positive exponent such as ``1e100000000``
    is then reduced without ever forming its value.  Raises :class:`_TooPrecise`
    for a decimal with more than :data:`MAX_DECIMAL_PLACES` digits after the point.
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return Fraction(value) if modulo is None else Fraction(value % modulo)
    if isinstance(value, decimal.Decimal):
        if not value.is_finite():
            return None
        sign, digits, exponent = value.as_tuple()
        assert isinstance(exponent, int)
        if exponent < -MAX_DECIMAL_PLACES:
            raise _TooPrecise(-exponent)
        if modulo is not None and exponent > 0:
            coefficient = decimal.Decimal((sign, digits, 0)).as_integer_ratio()[0]
            return Fraction(coefficient * pow(10, exponent, modulo) % modulo)
        q = Fraction(value)
        return q if modulo is None else q % modulo
    if isinstance(value, float):  # only from in-memory construction
        if not math.isfinite(value):
            return None
        q = Fraction(value)
        return q if modulo is None else q % modulo
    if isinstance(value, Fraction):
        return value if modulo is None else value % modulo
    return None


def heading_degrees(value: Any) -> Fraction:
    """An exact heading in degrees, reduced modulo 360.

    Accepts an int, Fraction, Decimal, decimal text (``"33.3"`` is exactly
    333/10) or a float, read as the shortest decimal that prints it (``0.1``
    is exactly 1/10).  The same reading as a heading in a scenario file: huge
    exponents are reduced without forming the number.  Raises ``ValueError``
    for anything else, NaN and infinities included.
    """
    if isinstance(value, str):
        try:
            value = decimal.Decimal(value.strip())
        except decimal.InvalidOperation:
            raise ValueError(f"not a decimal number: {value!r}") from None
    elif isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"not a finite number: {value!r}")
        value = decimal.Decimal(repr(value))  # the decimal the float was written as: 22.5, 0.1
    try:
        q = _exact_number(value, modulo=360)
    except _TooPrecise as exc:
        raise ValueError(f"more than {MAX_DECIMAL_PLACES} digits after the decimal point ({exc.places})") from None
    if q is None:
        raise ValueError(f"not a finite number: {value!r}")
    return q


def _parse_int(text: str) -> int | decimal.Decimal:
    """JSON integers; one too long for ``int()`` (over 4300 digits) stays an exact Decimal."""
    try:
        return int(text)
    except ValueError:
        return decimal.Decimal(text)


def fraction_to_decimal_text(q: Fraction) -> str:
    """Exact decimal text of a fraction whose denominator is 2^a 5^b.

    Raises ``ValueError`` for other denominators (they have no finite decimal).
    """
    if q.denominator == 1:
        return str(q.numerator)
    den = q.denominator
    a = b = 0
    while den % 2 == 0:
        den //= 2
        a += 1
    while den % 5 == 0:
        den //= 5
        b += 1
    if den != 1:
        raise ValueError(f"{q} has no finite decimal expansion")
    k = max(a, b)
    scaled = q * 10**k
    assert scaled.denominator == 1
    n = scaled.numerator
    sign = "-" if n < 0 else ""
    digits = str(abs(n)).rjust(k + 1, "0")
    text = f"{sign}{digits[:-k]}.{digits[-k:]}".rstrip("0")
    return text[:-1] if text.endswith(".") else text


def exact_text(q: Fraction | None) -> str | None:
    """Exact text of a number: its decimal where finite, else ``p/q``; ``None`` stays ``None``."""
    if q is None:
        return None
    try:
        return fraction_to_decimal_text(q)
    except ValueError:
        return f"{q.numerator}/{q.denominator}"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: map, policy, and model parameters.

    Attributes
    ----------
    nx, ny:
        Number of columns (west to east) and rows (south to north).
    d, r:
        Cell size and minimum turning radius in metres, exact.
    tie, outside:
        The model's tie and outside rules.
    name:
        A label for reports (may be ``None``).
    frame:
        Where the grid lies on the Earth (:class:`~vfexact.gis.frame.Frame`:
        a projected CRS and the grid's south-west corner in it), or ``None``.
        For exports and figures only: verdicts never depend on it.
    grid:
        ``grid[j][i]`` is the cell ``(i, j)``: a :class:`CellKind` for obstacles
        and goals, or the commanded heading in degrees as an exact
        :class:`Fraction` in ``[0, 360)`` for a free cell.  Use
        :meth:`kind` and :meth:`heading` rather than indexing by hand.
    """

    nx: int
    ny: int
    d: Fraction
    r: Fraction
    grid: tuple[tuple[Fraction | CellKind, ...], ...]
    tie: Tie = Tie.BOTH
    outside: Outside = Outside.OBSTACLE
    name: str | None = None
    frame: Frame | None = None
    source: str = field(default="<rows>", compare=False)

    # -- construction -----------------------------------------------------
    @classmethod
    def from_rows(
        cls,
        rows: Sequence[Sequence[Any]],
        *,
        cell_size: Any,
        turn_radius: Any,
        tie: str | Tie = Tie.BOTH,
        outside: str | Outside = Outside.OBSTACLE,
        name: str | None = None,
        frame: Frame | dict[str, Any] | None = None,
        source: str = "<rows>",
    ) -> "Scenario":
        """Build a scenario from in-memory data laid out as in the file.

        ``rows`` is listed north to south, exactly like the file's ``rows``.
        Numbers may be ``int``, ``Fraction`` or ``decimal.Decimal``; a
        ``float`` is taken at its exact binary value (pass a ``Decimal`` or
        ``Fraction`` for decimal exactness); strings are refused as in the
        file.  ``frame`` is a :class:`~vfexact.gis.frame.Frame` or a dict
        ``{"crs": ..., "origin": [x0, y0]}`` as in the file.  Raises
        :class:`ScenarioError` on any rule the file format would refuse.
        """
        doc: dict[str, Any] = {
            "vfexact": FORMAT_VERSION,
            "cell_size": cell_size,
            "turn_radius": turn_radius,
            "tie": tie.value if isinstance(tie, Tie) else tie,
            "outside": outside.value if isinstance(outside, Outside) else outside,
            "rows": [list(row) for row in rows],
        }
        if name is not None:
            doc["name"] = name
        if isinstance(frame, Frame):
            doc["frame"] = {"crs": frame.crs, "origin": list(frame.origin)}
        elif frame is not None:
            doc["frame"] = frame
        return _validate(doc, source)

    # -- queries ----------------------------------------------------------
    def _cell(self, i: int, j: int) -> Fraction | CellKind:
        if not (0 <= i < self.nx and 0 <= j < self.ny):
            raise IndexError(f"cell ({i}, {j}) is outside the {self.nx}x{self.ny} map")
        return self.grid[j][i]

    def kind(self, i: int, j: int) -> CellKind:
        """The kind of cell ``(i, j)``."""
        c = self._cell(i, j)
        return c if isinstance(c, CellKind) else CellKind.FREE

    def heading(self, i: int, j: int) -> Fraction | None:
        """Commanded heading of free cell ``(i, j)`` in degrees, exact, in [0, 360); None otherwise."""
        c = self._cell(i, j)
        return None if isinstance(c, CellKind) else c

    def in_map(self, i: int, j: int) -> bool:
        return 0 <= i < self.nx and 0 <= j < self.ny

    def cells(self) -> Iterator[tuple[int, int]]:
        """All cell indices ``(i, j)``, row by row from the south-west."""
        for j in range(self.ny):
            for i in range(self.nx):
                yield (i, j)

    def free_cells(self) -> list[tuple[int, int]]:
        """Indices of the free cells, in :meth:`cells` order."""
        return [(i, j) for (i, j) in self.cells() if self.kind(i, j) is CellKind.FREE]

    @property
    def width(self) -> Fraction:
        return self.nx * self.d

    @property
    def height(self) -> Fraction:
        return self.ny * self.d

    # -- output -----------------------------------------------------------
    def to_rows(self) -> list[list[Any]]:
        """The map north to south as in the file (headings as Fractions)."""
        out = []
        for j in reversed(range(self.ny)):
            row = []
            for i in range(self.nx):
                c = self.grid[j][i]
                row.append(c.value if isinstance(c, CellKind) else c)
            out.append(row)
        return out

    def to_json(self, path: str | os.PathLike[str] | None = None) -> str:
        """The scenario as JSON text of format version 1 (written to ``path`` if given).

        Numbers are written as exact decimals, so ``load_scenario`` of the
        output gives back an equal :class:`Scenario`.  A value that has no
        finite decimal (possible only for scenarios built in memory from a
        ``Fraction`` such as 1/3) is refused with :class:`ScenarioError`.
        """

        def num(q: Fraction, where: str) -> str:
            try:
                return fraction_to_decimal_text(q)
            except ValueError:
                raise ScenarioError(
                    self.source, where, f"{q} has no exact decimal form and cannot be written"
                ) from None

        lines = ["{", f'  "vfexact": {FORMAT_VERSION},']
        if self.name is not None:
            lines.append(f'  "name": {json.dumps(self.name, ensure_ascii=False)},')
        lines.append(f'  "cell_size": {num(self.d, "cell_size")},')
        lines.append(f'  "turn_radius": {num(self.r, "turn_radius")},')
        lines.append(f'  "tie": "{self.tie.value}",')
        lines.append(f'  "outside": "{self.outside.value}",')
        if self.frame is not None:
            x0, y0 = (num(v, f"frame.origin[{k}]") for k, v in enumerate(self.frame.origin))
            lines.append(f'  "frame": {{"crs": {json.dumps(self.frame.crs, ensure_ascii=False)}, "origin": [{x0}, {y0}]}},')
        lines.append('  "rows": [')
        rows = self.to_rows()
        for k, row in enumerate(rows):
            items = []
            for i, c in enumerate(row):
                items.append(json.dumps(c) if isinstance(c, str) else num(c, f"rows[{k}][{i}]"))
            sep = "," if k + 1 < len(rows) else ""
            lines.append("    [" + ", ".join(items) + "]" + sep)
        lines.append("  ]")
        lines.append("}")
        text = "\n".join(lines) + "\n"
        if path is not None:
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(text)
        return text


def _key_where(key: str) -> str:
    """A key as an error names it: bare when plain, else as JSON text (empty, spaces, control characters)."""
    return key if key and key.isprintable() and key.strip() == key else json.dumps(key)


def _reject_duplicates(source: str):
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise ScenarioError(source, _key_where(key), "the key appears more than once")
            out[key] = value
        return out

    return hook


def loads_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate scenario JSON text; ``source`` names it in errors."""
    try:
        doc = json.loads(
            text,
            parse_float=decimal.Decimal,
            parse_int=_parse_int,
            parse_constant=_NonFinite,
            object_pairs_hook=_reject_duplicates(source),
        )
    except json.JSONDecodeError as exc:
        raise ScenarioError(
            source, None, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
    except RecursionError:
        raise ScenarioError(source, None, "not valid JSON: nested too deeply") from None
    return _validate(doc, source)


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and validate a scenario file (format: ``README.md``, "Scenario files").

    Returns a frozen :class:`Scenario`.  Any broken rule raises
    :class:`ScenarioError` with one message naming the file, the key or
    ``rows[k][i]`` entry, what was found and what was expected.

    Two practical limits beyond the format's rules are refused the same way:
    a number with more than :data:`MAX_DECIMAL_PLACES` digits after the
    decimal point, and a ``cell_size`` or ``turn_radius`` outside the range
    of float64 arithmetic.  Headings of any size are reduced modulo 360
    exactly (``1e100000000`` is 280) without forming their value.
    """
    source = os.fspath(path)
    try:
        with open(source, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise ScenarioError(source, None, f"cannot read the file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(source, None, f"not UTF-8 text (byte {exc.start})") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return loads_scenario(text, source)


def _too_precise(source: str, where: str, exc: _TooPrecise) -> ScenarioError:
    return ScenarioError(
        source,
        where,
        f"found a number with {exc.places} digits after the decimal point, "
        f"expected at most {MAX_DECIMAL_PLACES}",
    )


def _positive_length(doc: dict[str, Any], key: str, source: str) -> Fraction:
    value = doc[key]
    out_of_range = ScenarioError(
        source, key, f"found {_describe(value)}, which is outside the range vfexact can compute with"
    )
    if isinstance(value, decimal.Decimal) and value.is_finite() and value > 0 and not -400 < value.adjusted() < 400:
        raise out_of_range  # far beyond float range: refuse before forming the exact value
    try:
        q = _exact_number(value)
    except _TooPrecise as exc:
        raise _too_precise(source, key, exc) from None
    if q is None:
        raise ScenarioError(
            source, key, f"found {_describe(value)}, expected a finite number > 0 (metres)"
        )
    if q <= 0:
        raise ScenarioError(source, key, f"found {_describe(value)}, expected a number > 0 (metres)")
    try:
        f = float(q)
    except OverflowError:
        raise out_of_range from None
    if not (math.isfinite(f) and f > 0 and math.isfinite(1.0 / f)):
        raise ScenarioError(
            source, key, f"found {_describe(value)}, which is outside the range vfexact can compute with"
        )
    return q


def _validate(doc: Any, source: str) -> Scenario:
    if not isinstance(doc, dict):
        raise ScenarioError(source, None, f"found {_describe(doc)} at the top level, expected a JSON object")
    unknown = [k for k in doc if k not in _TOP_KEYS]
    if unknown:
        raise ScenarioError(
            source,
            _key_where(unknown[0]),
            f"unknown key; the keys of format version 1 are {', '.join(_TOP_KEYS)}",
        )
    for key in _REQUIRED:
        if key not in doc:
            raise ScenarioError(source, key, "missing; this key is required")

    version = doc["vfexact"]
    if isinstance(version, bool) or not isinstance(version, int) or version != FORMAT_VERSION:
        found = _describe(version)
        if isinstance(version, decimal.Decimal):
            found = f"the decimal number {found}"
        raise ScenarioError(source, "vfexact", f"found {found}, expected the format version, the integer 1")

    name = doc.get("name")
    if name is not None and not isinstance(name, str):
        raise ScenarioError(source, "name", f"found {_describe(name)}, expected a string")
    if "name" in doc and doc["name"] is None:
        raise ScenarioError(source, "name", "found null, expected a string")

    d = _positive_length(doc, "cell_size", source)
    r = _positive_length(doc, "turn_radius", source)

    def choice(key: str, enum_type: type[enum.Enum], default: enum.Enum) -> Any:
        if key not in doc:
            return default
        value = doc[key]
        valid = [m.value for m in enum_type]  # type: ignore[attr-defined]
        for member in enum_type:  # type: ignore[attr-defined]
            if isinstance(value, str) and value == member.value:
                return member
        raise ScenarioError(
            source, key, f"found {_describe(value)}, expected one of {', '.join(json.dumps(v) for v in valid)}"
        )

    tie = choice("tie", Tie, Tie.BOTH)
    outside = choice("outside", Outside, Outside.OBSTACLE)
    frame = _frame(doc["frame"], source) if "frame" in doc else None

    rows = doc["rows"]
    if not isinstance(rows, list):
        raise ScenarioError(source, "rows", f"found {_describe(rows)}, expected an array of rows")
    if not rows:
        raise ScenarioError(source, "rows", "is empty, expected at least one row")
    nx = None
    for k, row in enumerate(rows):
        if not isinstance(row, list):
            raise ScenarioError(source, f"rows[{k}]", f"found {_describe(row)}, expected an array of cells")
        if not row:
            raise ScenarioError(source, f"rows[{k}]", "is empty, expected at least one cell")
        if nx is None:
            nx = len(row)
        elif len(row) != nx:
            raise ScenarioError(
                source,
                f"rows[{k}]",
                f"has {len(row)} entries, expected {nx} like rows[0] (rows must not be ragged)",
            )
    assert nx is not None
    ny = len(rows)

    grid_rows: list[tuple[Fraction | CellKind, ...]] = []
    any_free = False
    for j in range(ny):
        k = ny - 1 - j
        cells: list[Fraction | CellKind] = []
        for i, entry in enumerate(rows[k]):
            if isinstance(entry, str):
                if entry == "#":
                    cells.append(CellKind.OBSTACLE)
                    continue
                if entry == "G":
                    cells.append(CellKind.GOAL)
                    continue
                raise ScenarioError(
                    source,
                    f"rows[{k}][{i}]",
                    f'found {_describe(entry)}, expected a heading in degrees, "#" (obstacle) or "G" (goal)',
                )
            try:
                q = _exact_number(entry, modulo=360)
            except _TooPrecise as exc:
                raise _too_precise(source, f"rows[{k}][{i}]", exc) from None
            if q is None:
                raise ScenarioError(
                    source,
                    f"rows[{k}][{i}]",
                    f'found {_describe(entry)}, expected a finite heading in degrees, "#" (obstacle) or "G" (goal)',
                )
            cells.append(q)
            any_free = True
        grid_rows.append(tuple(cells))
    if not any_free:
        raise ScenarioError(source, "rows", "has no free cell (every entry is \"#\" or \"G\"); nothing to verify")

    return Scenario(
        nx=nx,
        ny=ny,
        d=d,
        r=r,
        grid=tuple(grid_rows),
        tie=tie,
        outside=outside,
        name=name,
        frame=frame,
        source=source,
    )


def _frame(value: Any, source: str) -> Frame:
    """The ``frame`` entry: ``{"crs": CRS, "origin": [x0, y0]}``, the CRS known to pyproj, projected, in metres."""
    if not isinstance(value, dict):
        raise ScenarioError(source, "frame", f'found {_describe(value)}, expected an object {{"crs": ..., "origin": [x0, y0]}}')
    unknown = [k for k in value if k not in _FRAME_KEYS]
    if unknown:
        raise ScenarioError(source, f"frame.{_key_where(unknown[0])}", "unknown key; the keys of frame are crs, origin")
    for key in _FRAME_KEYS:
        if key not in value:
            raise ScenarioError(source, f"frame.{key}", "missing; frame needs crs and origin")
    crs = value["crs"]
    if not isinstance(crs, str):
        raise ScenarioError(source, "frame.crs", f'found {_describe(crs)}, expected a string such as "EPSG:32632"')
    shown = _describe(crs) if len(crs) <= 60 else f"a string of {len(crs)} characters"
    if len(crs) > MAX_CRS_LENGTH:
        raise ScenarioError(source, "frame.crs", f"found {shown}, expected at most {MAX_CRS_LENGTH} characters")
    why = check_crs(crs)
    if why is not None:
        raise ScenarioError(source, "frame.crs", f"found {shown}: {why}")
    origin = value["origin"]
    if not isinstance(origin, list) or len(origin) != 2:
        found = f"an array of {len(origin)}" if isinstance(origin, list) else _describe(origin)
        raise ScenarioError(source, "frame.origin", f"found {found}, expected two finite numbers [x0, y0] (metres)")
    xy = []
    for k, v in enumerate(origin):
        where = f"frame.origin[{k}]"
        if isinstance(v, decimal.Decimal) and v.is_finite() and v.adjusted() > 400:
            raise ScenarioError(source, where, f"found {_describe(v)}, which is outside the range vfexact can compute with")
        try:
            q = _exact_number(v)
        except _TooPrecise as exc:
            raise _too_precise(source, where, exc) from None
        if q is None:
            raise ScenarioError(source, where, f"found {_describe(v)}, expected a finite number (metres)")
        xy.append(q)
    return Frame(crs, (xy[0], xy[1]))
