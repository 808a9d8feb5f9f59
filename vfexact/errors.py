"""The exceptions vfexact raises.

Every error vfexact raises on purpose derives from :class:`VfexactError`, so a
caller (and the command line) can tell a refusal of bad input from a bug.
"""

from __future__ import annotations

__all__ = ["VfexactError", "ScenarioError", "InputError"]


class VfexactError(Exception):
    """Root of every error vfexact raises on purpose."""


class ScenarioError(VfexactError, ValueError):
    """A scenario file (or in-memory map) breaks a rule of the scenario format.

    ``source`` names the file (or ``"<rows>"`` for a map built in memory),
    ``where`` the offending key or ``rows[k][i]`` entry (``None`` for the file
    as a whole).  ``str(err)`` is the one message shown to a user.
    """

    def __init__(self, source: str, where: str | None, message: str):
        self.source = source
        self.where = where
        self.message = message
        prefix = f"{source}: {where}: " if where else f"{source}: "
        super().__init__(prefix + message)


class InputError(VfexactError, ValueError):
    """An argument to a vfexact function is out of its documented range."""
