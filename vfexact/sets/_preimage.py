"""Preimages of border sets under the pieces of a cell map (exact): the ``Pre`` atoms of ``vfexact.sets``.

Kept apart from :mod:`._core` (the set type and its algebra) because constructing a preimage first
certifies, with :mod:`._subdiv`, whether the piece's domain is empty, and :mod:`._subdiv` itself
builds on :mod:`._core`.
"""

from __future__ import annotations

from typing import Mapping

from ..cellmaps import CellMap
from ..errors import InputError
from ..geometry import Side, normalise_on_side
from . import _formula as F
from ._core import Border, BorderSet, _pieceref, entry_border, exit_border
from ._formula import EMPTY
from ._subdiv import certify_piece_empty

__all__ = ["preimage", "preimage_cell", "piece_domain"]


def preimage(piece, target: BorderSet, prune: bool = True) -> BorderSet:
    """``{q : q continues through piece P and P(q) ∈ target}`` on P's entry border (exact).

    C and CS pieces give a region (the ``Pre`` atom: composition with the
    piece's closed-form exit map; for CS pieces, whose exit heading is the
    exact command, only the target's part on that heading matters, so the
    region is the band between the level curves of its ends); an S piece
    gives a line part on ``θ = θc``.  ``prune``: first certify (cached, a
    small box budget) whether the piece's domain is empty for its cell, and
    return the empty set if so.
    """
    pref = _pieceref(piece)
    eb = exit_border(pref)
    if target.border != eb:
        raise InputError(f"target lies on {target.border}, the exits of {pref.key} on {eb}")
    border = entry_border(pref)
    if prune:
        certify_piece_empty(pref)
    atom = F.pre(pref, target)
    if pref.key.kind == "S":
        h0 = normalise_on_side(pref.key.entry, pref.cell.theta_c)
        return BorderSet(border, EMPTY, {h0: atom})
    return BorderSet(border, atom)


def piece_domain(piece) -> BorderSet:
    """The domain of a piece: its continuation configurations (exact; ``preimage(piece, Full)``)."""
    pref = _pieceref(piece)
    return preimage(pref, BorderSet.full(exit_border(pref)))


def preimage_cell(cell: CellMap, side: Side, targets: Mapping[Side, BorderSet]) -> BorderSet:
    """Configurations on entry side ``side`` of ``cell`` whose continuation (any, for a tie under
    ``tie = "both"``) leaves the cell into the target set of its exit side (exact).

    ``targets`` maps an exit side of the cell (the side the path leaves
    through) to a set on the next cell's entry border; a missing side is
    the empty set.
    """
    side = Side(side)
    border = Border(side, cell.d)
    targets = {Side(k): v for k, v in targets.items()}
    parts = []
    for p in cell.pieces(side):
        t = targets.get(p.key.exit)
        if t is None:
            continue
        parts.append(preimage(p, t))
    if not parts:
        return BorderSet.empty(border)
    return BorderSet.union_all(parts)
