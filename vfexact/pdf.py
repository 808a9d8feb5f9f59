"""``report.pdf``: the report page printed by headless Chromium.

Chromium prints the page as a browser would (the page's ``@media print``
style: A4, figures kept whole, SVG figures as vectors), with no header or
footer, so the PDF holds neither the file's path nor a time.  Chromium is
looked for as ``/usr/bin/chromium``, then ``chromium`` and
``chromium-browser`` on ``PATH``; without it :func:`html_to_pdf` raises an
:class:`~vfexact.errors.InputError` saying how to get it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from .errors import InputError

__all__ = ["find_chromium", "html_to_pdf", "CHROMIUM_CANDIDATES"]

#: Where Chromium is looked for, in order (absolute paths, then names on PATH).
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome")

#: Seconds Chromium may take to print one page.
TIMEOUT = 180


def find_chromium() -> str:
    """The path of a Chromium executable, or an :class:`InputError` naming where it was looked for."""
    for c in CHROMIUM_CANDIDATES:
        path = c if os.path.isabs(c) else shutil.which(c)
        if path and os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    raise InputError("a PDF needs headless Chromium, and none was found (looked for /usr/bin/chromium, and "
                     "chromium, chromium-browser, google-chrome on PATH); install it (Debian: apt-get install "
                     "chromium) or leave out --pdf")


def html_to_pdf(html_path, pdf_path, *, chromium: str | None = None, timeout: float = TIMEOUT) -> Path:
    """Print ``html_path`` to ``pdf_path`` with headless Chromium; return ``pdf_path``."""
    browser = chromium or find_chromium()
    html = Path(html_path).resolve()
    pdf = Path(pdf_path).resolve()
    if not html.is_file():
        raise InputError(f"cannot print {str(html_path)!r}: no such file")
    with tempfile.TemporaryDirectory(prefix="vfexact-pdf-") as tmp:
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--disable-extensions", "--disable-dev-shm-usage", f"--user-data-dir={tmp}",
               "--no-pdf-header-footer", "--print-to-pdf-no-header", f"--print-to-pdf={pdf}", html.as_uri()]
        try:
            proc = subprocess.run(cmd, capture_output=True, timeout=timeout, env={**os.environ, "HOME": tmp},
                                  cwd=tmp)
        except subprocess.TimeoutExpired:
            raise InputError(f"Chromium did not print {html.name} within {timeout:g} s") from None
        except OSError as exc:
            raise InputError(f"cannot run Chromium ({browser}): {exc.strerror or exc}") from None
    if proc.returncode != 0 or not pdf.is_file() or pdf.stat().st_size == 0:
        tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or ["no message"]
        raise InputError(f"Chromium could not print {html.name} to {pdf.name} (exit {proc.returncode}): {tail[0]}")
    return Path(pdf_path)
