"""Border sets: exact unions of curve-bounded regions and exact-heading lines in ``(s, θ)``.

A :class:`BorderSet` is a set of configurations on one directed border
(docs/model.md, "Border coordinates").  It is stored as an exact, canonical,
frozen Boolean formula over closed-form atoms -- piece domains and
preimages under cell-map pieces (compositions with the closed-form exit
maps), rational ``s``-ranges and heading ranges, sides of closed-form curves
-- for the 2-D part, plus one formula per exact heading (a ``Fraction`` of
degrees) for the 1-D parts on lines of constant heading.  The algebra
(union, intersection, difference, complement, preimage) is exact; the
queries (membership, emptiness, subset, area, polygons, explicit segments,
crossings) are certified by interval evaluation on a rigorous backend and
say on which side they err.  See ``docs/sets.md``.
"""

from __future__ import annotations

from ._core import Border, BorderSet, Membership, entry_border, exit_border
from ._preimage import piece_domain, preimage, preimage_cell
from ._curves import Crossing, Dual, DualOps, SetCurve, boundary_curves, crossings
from ._formula import CurveRef, PieceRef
from ._num import default_ops
from ._subdiv import (AreaEnclosure, Polygons, Segments, Verdict, approximate, area, certify_piece_empty,
                      classify_boxes, is_empty, is_equal, is_subset, polygons, segments)

__all__ = [
    "Border", "BorderSet", "Membership", "preimage", "preimage_cell", "piece_domain", "entry_border", "exit_border",
    "Segments", "AreaEnclosure", "Verdict", "Polygons", "segments", "area", "is_empty", "is_subset", "is_equal",
    "polygons", "classify_boxes", "certify_piece_empty", "SetCurve", "boundary_curves", "Crossing", "crossings",
    "Dual", "DualOps", "PieceRef", "CurveRef", "default_ops", "curve_ref", "approximate",
]


def curve_ref(piece, index: int, image: bool = False) -> CurveRef:
    """The ``index``-th Θ curve of a piece (``image``: its Φ curve) as a curve reference for
    :meth:`BorderSet.curve_side`; it lives on the piece's entry (resp. exit) border."""
    pref = piece if isinstance(piece, PieceRef) else PieceRef(piece)
    curves = pref.piece.image_boundary if image else pref.piece.boundary
    c = curves[index]
    side = pref.key.exit.opposite if image else pref.key.entry
    return CurveRef((pref, "image" if image else "boundary", index), side, c.implicit, f"{pref.key}: {c.name}", c)


# query methods on the set type (the functions above, as methods)
BorderSet.segments = segments
BorderSet.area = area
BorderSet.is_empty = is_empty
BorderSet.is_subset = is_subset
BorderSet.is_equal = is_equal
BorderSet.polygons = polygons
BorderSet.boundary_curves = boundary_curves
BorderSet.approximate = approximate
