"""report.html opened from disk in headless Chromium: it renders, with the map and the table of unsafe cells.

Chromium is found as ``/usr/bin/chromium`` or ``chromium`` / ``chromium-browser``
on PATH (``.ci/run`` installs Debian's ``chromium``).  Without it the test is
skipped, unless ``VFEXACT_REQUIRE_BROWSER=1`` is set (as CI does): then it fails.
"""

from __future__ import annotations

import base64
import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from vfexact import load_scenario
from vfexact.figures import PALETTE
from vfexact.report import write_report
from vfexact.verify import verify

ROOT = Path(__file__).resolve().parent.parent
CORRIDOR = ROOT / "examples" / "corridor.json"
TIMEOUT = 180


def _chromium() -> str:
    candidates = ["/usr/bin/chromium"] + [shutil.which(n) for n in ("chromium", "chromium-browser")]
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    reason = "no Chromium found (/usr/bin/chromium, chromium or chromium-browser on PATH)"
    if os.environ.get("VFEXACT_REQUIRE_BROWSER") == "1":
        pytest.fail(f"{reason}, and VFEXACT_REQUIRE_BROWSER=1 requires it")
    pytest.skip(reason)


def _run(browser: str, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [
        browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-extensions", "--disable-dev-shm-usage", f"--user-data-dir={tmp / 'profile'}", *args,
    ]
    env = {**os.environ, "HOME": str(tmp)}
    try:
        return subprocess.run(cmd, capture_output=True, timeout=TIMEOUT, env=env, cwd=tmp)
    except subprocess.TimeoutExpired:
        pytest.fail(f"Chromium did not finish within {TIMEOUT} s: {' '.join(cmd)}")


class _Dom(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.imgs: dict[str, dict] = {}
        self.tables: dict[str, int] = {}
        self._table: list[str | None] = []
        self._tbody = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img" and a.get("id"):
            self.imgs[a["id"]] = a
        elif tag == "table":
            self._table.append(a.get("id"))
            if a.get("id"):
                self.tables.setdefault(a["id"], 0)
        elif tag == "tbody":
            self._tbody = True
        elif tag == "tr" and self._tbody and self._table and self._table[-1]:
            self.tables[self._table[-1]] += 1

    def handle_endtag(self, tag):
        if tag == "table" and self._table:
            self._table.pop()
        elif tag == "tbody":
            self._tbody = False


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    browser = _chromium()
    res = verify(load_scenario(CORRIDOR))
    out = tmp_path_factory.mktemp("report")
    html = write_report(res, out, scenario_path=CORRIDOR)
    return browser, res, html, tmp_path_factory.mktemp("browser")


def _read_png(path: Path) -> np.ndarray:
    try:
        from PIL import Image

        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"), dtype=float) / 255.0
    except ImportError:
        import matplotlib.image as mpimg

        return np.asarray(mpimg.imread(str(path)), dtype=float)[..., :3]


def test_screenshot_shows_a_rendered_page_with_the_map(report):
    browser, res, html, tmp = report
    shot = tmp / "shot.png"
    proc = _run(browser, tmp, f"--screenshot={shot}", "--window-size=1280,2000", html.resolve().as_uri())
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-2000:]
    assert shot.is_file() and shot.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    px = _read_png(shot)
    assert px.shape[0] >= 1000 and px.shape[1] >= 1000, px.shape
    assert float(px.std()) > 0.05, "the screenshot is blank"
    not_white = (px < 0.95).any(axis=2).mean()
    assert not_white > 0.02, f"only {not_white:.2%} of the screenshot is not white"
    # the safety map was decoded and drawn: its unsafe colour covers a visible area
    r, g, b = (int(PALETTE["unsafe"][k:k + 2], 16) / 255 for k in (1, 3, 5))
    near = (np.abs(px[..., 0] - r) < 0.04) & (np.abs(px[..., 1] - g) < 0.04) & (np.abs(px[..., 2] - b) < 0.04)
    assert int(near.sum()) > 5000, f"{int(near.sum())} pixels of the unsafe colour: the map did not render"


def test_rendered_dom_has_the_map_and_the_unsafe_cell_table(report):
    browser, res, html, tmp = report
    proc = _run(browser, tmp, "--dump-dom", html.resolve().as_uri())
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-2000:]
    dom = _Dom()
    dom.feed(proc.stdout.decode("utf-8"))
    dom.close()
    assert "safety-map" in dom.imgs, sorted(dom.imgs)
    src = dom.imgs["safety-map"]["src"]
    assert src.startswith("data:image/png;base64,")
    assert base64.b64decode(src.split(",", 1)[1]).startswith(b"\x89PNG\r\n\x1a\n")
    assert dom.tables.get("unsafe-cells") == len(res.unsafe_cells()) > 0
