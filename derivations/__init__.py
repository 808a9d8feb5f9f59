"""Symbolic derivation of the closed-form cell maps (sympy only).

``python -m derivations`` writes ``vfexact/_generated/`` and
``derivations/FORMULAS.md`` from the expressions in :mod:`derivations.model`;
``python -m derivations --check`` exits 1 with a unified diff when the
committed files differ from a fresh generation.  ``vfexact`` never imports
this package.

Only one case is derived by hand (:mod:`derivations.model`, entry through the
south side with a left turn); :mod:`derivations.symmetry` obtains the other
seven (four entry sides times two turn directions) by substituting the
symmetries of the square cell (quarter turns permute the sides, a reflection
swaps left and right turns) and checks the results symbolically.
"""
