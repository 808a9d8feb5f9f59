"""The resolution and budgets of a verification (:class:`VerifySettings`)."""

from __future__ import annotations

import math
from dataclasses import dataclass


from ..errors import InputError


@dataclass(frozen=True)
class VerifySettings:
    """Resolution and budgets of :func:`verify`.

    ``s_boxes`` x ``heading_boxes``: the grid of the 2-D part on every border;
    ``line_boxes``: segments per exact-heading line.  Finer grids tighten the
    outer set (fewer undecided cells and samples) at a quadratic cost.
    ``image_split``: every 2-D box is mapped as ``image_split`` x
    ``image_split`` sub-boxes, each with its own exit enclosure (the union of
    their images is a much tighter cover of the box's image than one product
    enclosure, which loses the correlation between exit position and heading);
    the sets keep the box grid.  ``max_crossings``: border crossings :meth:`VerifyResult.classify` follows
    before it answers "undecided".  ``samples_per_cell``: uniform samples per
    free cell for the unsafe-fraction estimate and the witness search
    (reproducible from ``seed``).  ``confidence``: of the unsafe-fraction
    bounds (Clopper–Pearson).  ``max_seconds`` (wall time) and ``max_memory_mb`` (resident memory of
    each process, MB): budgets of the run (``None``: unbounded); a run that reaches one stops cleanly
    and reports what it has proved so far (:attr:`VerifyResult.stopped`), leaving the rest undecided.
    ``box_proof``: whether cells left without a witness are tried by the box proof (their outer boxes and
    segments followed as sets, :mod:`vfexact.verify.boxproof`); off, they stay undecided.
    """

    s_boxes: int = 32
    heading_boxes: int = 32
    line_boxes: int = 256
    image_split: int = 2
    max_crossings: int = 400
    samples_per_cell: int = 256
    seed: int = 0
    confidence: float = 0.99
    max_seconds: float | None = 3600.0
    max_memory_mb: float | None = 8000.0
    box_proof: bool = True

    def __post_init__(self):
        for name in ("s_boxes", "heading_boxes", "line_boxes", "image_split", "max_crossings"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{name} must be a positive integer, got {v!r}")
        if isinstance(self.samples_per_cell, bool) or not isinstance(self.samples_per_cell, int) or self.samples_per_cell < 0:
            raise InputError(f"samples_per_cell must be a non-negative integer, got {self.samples_per_cell!r}")
        if not (0 < self.confidence < 1):
            raise InputError(f"confidence must lie in (0, 1), got {self.confidence!r}")
        if not isinstance(self.box_proof, bool):
            raise InputError(f"box_proof must be True or False, got {self.box_proof!r}")
        for name in ("max_seconds", "max_memory_mb"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < math.inf):
                raise InputError(f"{name} must be a positive number or None, got {v!r}")

    @classmethod
    def from_tolerance(cls, tol: float, **kw) -> "VerifySettings":
        """Boxes no wider than ``tol`` times the cell size in position and ``tol`` times 180 degrees in heading."""
        if not (isinstance(tol, (int, float)) and 0 < tol <= 1):
            raise InputError(f"tolerance must be a number in (0, 1], got {tol!r}")
        n = max(1, math.ceil(1 / tol - 1e-12))
        return cls(s_boxes=n, heading_boxes=n, line_boxes=8 * n, **kw)
