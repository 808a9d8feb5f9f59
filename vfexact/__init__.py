"""vfexact: exact, certified safety verification of vector-field navigation policies.

A fixed-wing aircraft follows a grid vector field of commanded headings with a
bang-bang heading controller (``docs/model.md``).  vfexact answers from
which configurations ``(x, y, θ)`` it can reach restricted airspace.

Public API:

* :func:`load_scenario`, :class:`Scenario` — scenario files (format version 1);
* :func:`simulate` — the closed-form reference simulator (float64 or mpmath);
* :func:`montecarlo` — the sampling baseline;
* :func:`verify`, :class:`VerifySettings`, :class:`VerifyResult`, :class:`Witness`,
  :class:`BorderTube`, :class:`Verdict`, :class:`UnsafeFraction` — the exact verifier and its
  result (``docs/api.md``);
* :class:`CellMap` — one cell's closed-form forward map, its pieces and preimage primitives;
* :class:`Tri` — the three-valued truth of certified comparisons;
* :class:`VfexactError` — root of every error raised on purpose.
"""

from .arith import Tri
from .cellmaps import CellMap
from .errors import InputError, ScenarioError, VfexactError
from .montecarlo import montecarlo
from .scenario import CellKind, Outside, Scenario, Tie, load_scenario
from .sim import Outcome, SimResult, simulate
from .verdicts import Verdict
from .verify import BorderTube, CellReport, UnsafeFraction, VerifyResult, VerifySettings, Witness, verify

__version__ = "0.1.0"

__all__ = [
    "BorderTube",
    "CellKind",
    "CellMap",
    "CellReport",
    "InputError",
    "Outcome",
    "Outside",
    "Scenario",
    "ScenarioError",
    "SimResult",
    "Tie",
    "Tri",
    "UnsafeFraction",
    "Verdict",
    "VerifyResult",
    "VerifySettings",
    "VfexactError",
    "Witness",
    "load_scenario",
    "montecarlo",
    "simulate",
    "verify",
    "__version__",
]

