"""An independent checker of vfexact certificates (docs/certificate.md).

It imports the standard library and python-flint only: nothing of the verifier, the engine, the sets, the cell
maps or the generated kernels (``tests/test_certificate.py`` inspects the imports).
"""

from .checker import FORMAT, MODEL_VERSION, BadInput, check, load, parse_scenario

__all__ = ["FORMAT", "MODEL_VERSION", "BadInput", "check", "load", "parse_scenario"]
