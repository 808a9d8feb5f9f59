"""Run a module as ``python -m`` does and report the process's own peak resident memory.

``python -m hostile.peak MODULE ARG ...`` (from ``tests/``) runs ``MODULE`` as ``__main__`` with the
arguments, then writes ``PEAK_MB <VmHWM in MB>`` as the last line of standard error and exits with
the module's status.  The peak that ``wait4`` reports for a child is no use here: Linux counts in it
the memory of the process that forked the child, at the moment of the fork (a pytest worker after
hours of tests), so a small map's check read as 843 MB.  ``VmHWM`` is the high-water mark of the
child's own address space after ``exec``.
"""

from __future__ import annotations

import runpy
import sys

MARK = "PEAK_MB"


def own_peak_mb() -> float:
    """VmHWM of this process in MB (0.0 where /proc does not exist)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def parse(stderr: str) -> float | None:
    """The peak a child wrapped by this module reported on its standard error, or None."""
    for line in reversed(stderr.splitlines()):
        if line.startswith(MARK + " "):
            return float(line.split()[1])
    return None


def main() -> int:
    module, args = sys.argv[1], sys.argv[2:]
    sys.argv = [module, *args]
    code = 0
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.stderr.write(f"\n{MARK} {own_peak_mb():.1f}\n")
        sys.stderr.flush()
    return code


if __name__ == "__main__":
    sys.exit(main())
