"""Exact, certified verification of a whole policy: ``vfexact.verify``.

What is computed
----------------
For every directed border ``b`` into a free cell (docs/model.md, "Border
coordinates") the set ``B_b`` of configurations ``(s, θ)`` whose continuation
reaches the obstacle is enclosed by two certified sets of boxes
(:class:`BorderTube`):

* the **outer** set ``O_b`` (every configuration of ``B_b`` lies in a box of
  ``O_b``: a configuration in no outer box is *proved safe*), and
* the **inner** set ``I_b`` (every configuration in a box of ``I_b`` is *proved
  unsafe*).

Boxes are a ``s_boxes x heading_boxes`` grid of the border's ``(s, θ)``
rectangle (2-D part) and, for each of the at most two exact headings that can
arrive on the border (the command of the cell behind it, after a completed
turn, and the reflection of the command of the cell ahead, after a chord back
through the border), ``line_boxes`` segments of that line (1-D part): paths
that complete their turn carry the command exactly, so those sets are kept on
their lines, never as thin slabs, and ties and straight flight on them are
decided exactly.

Propagation
-----------
The image of every box under its cell is enclosed with the closed-form
kernels on outward-rounded intervals (:mod:`vfexact.engine`): a list of
candidate continuations, each with its exit border and an enclosure of the
exit, covering every configuration in the box.  Then

* ``O`` is the **least fixed point** of ``O_b = {box : some candidate reaches
  the obstacle (or may touch it at a vertex), or its exit enclosure meets
  O}``, computed by a worklist from the cells next to the obstacle, each cell
  re-evaluated only when a set on one of its exit borders grew.  The box
  lattice is finite, so the iteration stops after finitely many steps; its
  result satisfies ``Obs ∪ pre(O) ⊆ O`` (it is an inductive
  over-approximation: a configuration that reaches the obstacle after ``n``
  crossings lies in ``O`` by induction on ``n``), which a final pass checks
  explicitly.  Trajectories that circulate forever without reaching the
  obstacle never enter ``O`` unless the boxes are too coarse to separate them,
  so loops are safe, not undecided, wherever the resolution allows.
* ``I`` is the least fixed point of ``I_b = {box : every candidate certainly
  reaches the obstacle, or its exit enclosure lies in I}`` (for a tie under
  ``tie = "both"`` on an exact heading: every candidate of one of the two
  turns).  ``I ⊆ B``.

Verdicts and queries
--------------------
``classify`` follows each configuration forward on point intervals, crossing
after crossing, until it reaches the obstacle (unsafe), a goal or the exit
(safe), or a border where its enclosure lies outside ``O`` (safe) or inside
``I`` (unsafe); only configurations that stay in the band ``O \\ I`` for
``max_crossings`` crossings, or meet a measure-zero event (a tangency, a
vertex) that the enclosures cannot decide, are "undecided".  A cell is
*unsafe* when it has a witness: a configuration in it that ``classify``
proves unsafe, re-checked by the 50-digit reference simulator; *safe* when
it does not touch the obstacle and ``O`` is empty on every directed border
leading out of it, or every outer box and segment there is proved safe by
following it as a set (the box proof, :func:`_box_proofs`); otherwise
*undecided* (never reported safe).

The package
-----------
One job per module: :mod:`.settings` (resolution and budgets), :mod:`.codes`
(shared codes), :mod:`.layout` (directed borders and their grids),
:mod:`.pool` (forked processes), :mod:`.propagation` (the fixed points),
:mod:`.workers` (classification and simulations split over processes),
:mod:`.branches`, :mod:`.follower`, :mod:`.circles` and :mod:`.exact_rules`
(following configurations and sets forward), :mod:`.boxproof` (the box
proof), :mod:`.witnesses`, :mod:`.statistics` (unsafe fractions),
:mod:`.result` (:class:`VerifyResult`, :class:`BorderTube`), :mod:`.run`
(:func:`verify`) and :mod:`.saved` (a verification saved to a file and loaded
back).  This module re-exports the public API.
"""

from __future__ import annotations

from ..verdicts import Verdict
from .codes import SIDE_INDEX, SIDES, VERDICTS
from .result import SCHEMA, BorderTube, CellReport, VerifyResult
from .run import verify
from .saved import load_verification, save_verification
from .settings import VerifySettings
from .statistics import UnsafeFraction, clopper_pearson
from .witnesses import Witness

__all__ = ["VerifySettings", "VerifyResult", "Witness", "BorderTube", "CellReport", "UnsafeFraction", "Verdict",
           "verify", "SCHEMA", "clopper_pearson", "SIDES", "SIDE_INDEX", "VERDICTS", "load_verification",
           "save_verification"]
