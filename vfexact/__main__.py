"""``python -m vfexact``: the same command line as ``vfexact`` (see :mod:`vfexact.cli`)."""

from .cli import main

raise SystemExit(main())
