"""Where the grid lies on the Earth: the scenario's ``frame``, projections, and GeoJSON export.

* :mod:`vfexact.gis.frame`: :class:`Frame` (a projected CRS and the grid's
  origin in it), CRS checks, and transforms between map coordinates, the
  frame's CRS and WGS 84 longitude/latitude, all with pyproj;
* :mod:`vfexact.gis.export`: the verifier's report as GeoJSON (cells as
  polygons, witness trajectories as LineStrings).

Verdicts never depend on the frame; it places the outputs (``docs/gis.md``).
"""

from .frame import WGS84, Frame, check_crs, utm_crs_for

__all__ = ["Frame", "WGS84", "check_crs", "utm_crs_for"]
