"""The scenario's ``frame``: a projected CRS in metres and the grid's origin in it.

Map point ``(x, y)`` of the model (metres east and north of the grid's
south-west corner) is the point ``(x0 + x, y0 + y)`` of the frame's CRS,
``origin = (x0, y0)``.  pyproj does every projection; nothing here is a
hand-written formula.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from typing import Any, Sequence

__all__ = ["Frame", "WGS84", "check_crs", "utm_crs_for", "to_lonlat", "from_lonlat"]

#: WGS 84 longitude/latitude, in that axis order (GeoJSON's RFC 7946 coordinates).
WGS84 = "OGC:CRS84"


@lru_cache(maxsize=64)
def _crs(text: str):
    from pyproj import CRS

    return CRS.from_user_input(text)


def check_crs(text: Any) -> str | None:
    """Why ``text`` is not a projected CRS in metres that pyproj knows, or None when it is."""
    if not isinstance(text, str) or not text.strip():
        return "expected a non-empty string naming a coordinate reference system (such as \"EPSG:32632\")"
    from pyproj.exceptions import CRSError

    try:
        crs = _crs(text)
    except CRSError:
        return "pyproj does not know this coordinate reference system"
    if not crs.is_projected:
        kind = "geographic (degrees)" if crs.is_geographic else "not a projected system"
        return f"it is {kind}; expected a projected coordinate reference system in metres (such as a UTM zone)"
    units = [a.unit_name for a in crs.axis_info[:2]]
    if len(units) < 2 or any(u not in ("metre", "meter") for u in units):
        return f"its axes are in {', '.join(units) or 'no unit'}; expected metres"
    return None


def utm_crs_for(lon: float, lat: float) -> str:
    """The WGS 84 UTM zone of the point ``(lon, lat)`` in degrees, as ``"EPSG:326ZZ"`` (north) or ``"EPSG:327ZZ"``.

    The zone is ``floor((lon + 180) / 6) + 1`` (1 to 60); the special zones of
    Norway and Svalbard are not used.
    """
    if not (math.isfinite(lon) and math.isfinite(lat) and -180 <= lon <= 180 and -80 <= lat <= 84):
        raise ValueError(f"({lon}, {lat}) is not a longitude and a latitude within the UTM range (80 S to 84 N)")
    zone = min(int(math.floor((lon + 180.0) / 6.0)) + 1, 60)
    return f"EPSG:{32600 + zone if lat >= 0 else 32700 + zone}"


@lru_cache(maxsize=64)
def _transformer(src: str, dst: str):
    from pyproj import Transformer

    return Transformer.from_crs(_crs(src), _crs(dst), always_xy=True)


def to_lonlat(crs: str, x: Sequence[float] | float, y: Sequence[float] | float):
    """Longitude and latitude (degrees, WGS 84) of the point(s) ``(x, y)`` of ``crs``."""
    return _transformer(crs, WGS84).transform(x, y)


def from_lonlat(crs: str, lon: Sequence[float] | float, lat: Sequence[float] | float):
    """The point(s) of ``crs`` at longitude and latitude ``(lon, lat)`` (degrees, WGS 84)."""
    return _transformer(WGS84, crs).transform(lon, lat)


@dataclass(frozen=True)
class Frame:
    """Where the grid lies: ``crs`` (any string pyproj accepts, projected, metres) and ``origin``.

    ``origin = (x0, y0)`` is the grid's south-west corner in that CRS, exact.
    Build it with :meth:`checked` to have the CRS checked.
    """

    crs: str
    origin: tuple[Fraction, Fraction]

    @classmethod
    def checked(cls, crs: str, origin: tuple[Any, Any]) -> "Frame":
        """A frame after checking the CRS with pyproj (ValueError with the reason otherwise)."""
        why = check_crs(crs)
        if why is not None:
            raise ValueError(f"crs {crs!r}: {why}")
        x0, y0 = origin
        return cls(crs, (Fraction(x0), Fraction(y0)))

    def to_crs(self, x, y):
        """Map coordinates ``(x, y)`` (metres from the grid's corner) as coordinates of the frame's CRS."""
        x0, y0 = float(self.origin[0]), float(self.origin[1])
        if isinstance(x, (int, float, Fraction)):
            return x0 + float(x), y0 + float(y)
        return [x0 + float(v) for v in x], [y0 + float(v) for v in y]

    def from_crs(self, X, Y):
        """Coordinates of the frame's CRS as map coordinates (metres from the grid's corner)."""
        x0, y0 = float(self.origin[0]), float(self.origin[1])
        if isinstance(X, (int, float, Fraction)):
            return float(X) - x0, float(Y) - y0
        return [float(v) - x0 for v in X], [float(v) - y0 for v in Y]

    def to_lonlat(self, x, y):
        """Map coordinates ``(x, y)`` as WGS 84 longitude and latitude in degrees."""
        X, Y = self.to_crs(x, y)
        return to_lonlat(self.crs, X, Y)

    def from_lonlat(self, lon, lat):
        """WGS 84 longitude and latitude as map coordinates."""
        X, Y = from_lonlat(self.crs, lon, lat)
        if isinstance(lon, (int, float)):
            return self.from_crs(float(X), float(Y))
        return self.from_crs(list(X), list(Y))

    def to_dict(self) -> dict[str, Any]:
        """``{"crs": ..., "origin": [x0, y0]}`` with the origin as floats (exact where they are)."""
        return {"crs": self.crs, "origin": [_number(self.origin[0]), _number(self.origin[1])]}


def _number(q: Fraction) -> int | float:
    return int(q) if q.denominator == 1 else float(q)
