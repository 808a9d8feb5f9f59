"""The one colour palette of every figure and of report.html.

The colours are Okabe and Ito's palette for colour-vision deficiencies
("Color Universal Design", 2008), and each has one meaning wherever it is
used: a proved-unsafe cell or box is vermillion in the safety map, the
border sets, the witness map, the Monte Carlo overlay, the heading slices,
the comparison figures and the page's legend alike. Unsafe, safe and
undecided also carry a second cue that survives grey-scale printing:
:data:`HATCH` (unsafe: diagonal lines, undecided: dots, safe: plain).
"""

from __future__ import annotations

__all__ = ["OKABE_ITO", "STATUS", "HATCH", "HATCH_INK", "WITNESS", "MARKERS", "status_colour"]

#: Okabe and Ito's eight colours.
OKABE_ITO = {
    "black": "#000000",
    "orange": "#e69f00",
    "sky_blue": "#56b4e9",
    "bluish_green": "#009e73",
    "yellow": "#f0e442",
    "blue": "#0072b2",
    "vermillion": "#d55e00",
    "reddish_purple": "#cc79a7",
}

#: The meaning of each colour, the same in every figure.
STATUS = {
    "unsafe": OKABE_ITO["vermillion"],
    "safe": OKABE_ITO["bluish_green"],
    "undecided": OKABE_ITO["yellow"],
    "obstacle": OKABE_ITO["black"],
    "goal": OKABE_ITO["sky_blue"],
}

#: The second cue of the three verdicts (matplotlib hatch patterns).
HATCH = {"unsafe": "///", "safe": "", "undecided": "..."}

#: The colour hatching is drawn in.
HATCH_INK = "#1a1a1a"

#: Witness trajectories: those Monte Carlo missed, and the others.  Neither is a verdict colour.
WITNESS = {"missed": OKABE_ITO["blue"], "other": OKABE_ITO["reddish_purple"], "accent": OKABE_ITO["orange"]}

#: Markers that tell individual witnesses apart (cycled).
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")


def status_colour(status: str) -> str:
    """The colour of a verdict (``unsafe``/``safe``/``undecided``) or cell kind (``obstacle``/``goal``)."""
    return STATUS[status]
