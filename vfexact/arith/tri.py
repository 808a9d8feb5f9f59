"""Three-valued truth for rigorous predicates.

A :class:`Tri` is ``YES`` (certainly true), ``NO`` (certainly false) or
``UNKNOWN`` (the enclosures involved do not decide it).  It combines with
``&``, ``|`` and ``~`` in Kleene's strong three-valued logic.  ``bool(t)``
raises :class:`TypeError`: callers must look at the value explicitly
(``t is Tri.YES``), refine the computation, or report the question as
undecided -- never coerce it.
"""

from __future__ import annotations

import enum

__all__ = ["Tri", "tri"]


class Tri(enum.Enum):
    """Three-valued truth: certainly true, certainly false, or undecided."""

    NO = 0
    YES = 1
    UNKNOWN = 2

    def __bool__(self) -> bool:
        raise TypeError(
            "a Tri is three-valued; compare it with Tri.YES / Tri.NO / Tri.UNKNOWN "
            "instead of using it as a bool"
        )

    def __invert__(self) -> "Tri":
        if self is Tri.YES:
            return Tri.NO
        if self is Tri.NO:
            return Tri.YES
        return Tri.UNKNOWN

    def __and__(self, other: "Tri") -> "Tri":
        other = tri(other)
        if self is Tri.NO or other is Tri.NO:
            return Tri.NO
        if self is Tri.YES and other is Tri.YES:
            return Tri.YES
        return Tri.UNKNOWN

    __rand__ = __and__

    def __or__(self, other: "Tri") -> "Tri":
        other = tri(other)
        if self is Tri.YES or other is Tri.YES:
            return Tri.YES
        if self is Tri.NO and other is Tri.NO:
            return Tri.NO
        return Tri.UNKNOWN

    __ror__ = __or__

    @property
    def known(self) -> bool:
        """True when the value is YES or NO."""
        return self is not Tri.UNKNOWN


def tri(value) -> Tri:
    """Convert ``True``/``False``/``None`` (mpmath's interval comparison results) to a Tri."""
    if isinstance(value, Tri):
        return value
    if value is None:
        return Tri.UNKNOWN
    if value is True:
        return Tri.YES
    if value is False:
        return Tri.NO
    raise TypeError(f"cannot interpret {value!r} as a three-valued truth")
