"""report.html opened from disk in headless Chromium: it renders, with the top-line verdict, the map, SVG
figures whose verdict colours agree, the table of unsafe cells, and a PDF with pages.

Chromium is found as ``/usr/bin/chromium`` or ``chromium`` / ``chromium-browser``
on PATH (``.ci/run`` installs Debian's ``chromium``).  Without it the test is
skipped, unless ``VFEXACT_REQUIRE_BROWSER=1`` is set (as CI does): then it fails.
"""

from __future__ import annotations

import base64
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from vfexact import load_scenario
from vfexact.figures import PALETTE
from vfexact.montecarlo import montecarlo
from vfexact.palette import OKABE_ITO
from vfexact.report import FIGURE_FILES, write_report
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
        self.text: dict[str, str] = {}
        self._ids: list[str | None] = []
        self._table: list[str | None] = []
        self._tbody = False

    _VOID = {"img", "meta", "br", "hr", "input", "link", "source", "wbr", "col", "area", "base", "embed"}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in self._VOID:
            self._ids.append(a.get("id"))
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

    def handle_data(self, data):
        for ident in self._ids:
            if ident:
                self.text[ident] = self.text.get(ident, "") + data

    def handle_endtag(self, tag):
        if tag not in self._VOID and self._ids:
            self._ids.pop()
        if tag == "table" and self._table:
            self._table.pop()
        elif tag == "tbody":
            self._tbody = False


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    browser = _chromium()
    sc = load_scenario(CORRIDOR)
    res = verify(sc)
    out = tmp_path_factory.mktemp("report")
    html = write_report(res, out, scenario_path=CORRIDOR, montecarlo=montecarlo(sc, samples_per_cell=30, seed=2),
                        command_line=["vfexact", "verify", "corridor.json", "--pdf"], pdf=True)
    return browser, res, html, tmp_path_factory.mktemp("browser")


def _dom(report) -> _Dom:
    browser, res, html, tmp = report
    proc = _run(browser, tmp, "--dump-dom", html.resolve().as_uri())
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-2000:]
    dom = _Dom()
    dom.feed(proc.stdout.decode("utf-8"))
    dom.close()
    return dom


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
    dom = _dom(report)
    assert "safety-map" in dom.imgs, sorted(dom.imgs)
    src = dom.imgs["safety-map"]["src"]
    assert src.startswith("data:image/svg+xml;base64,")
    assert b"<svg" in base64.b64decode(src.split(",", 1)[1])[:2000]
    assert dom.tables.get("unsafe-cells") == len(res.unsafe_cells()) > 0


def test_top_line_states_the_verdict_and_the_counts(report):
    browser, res, html, tmp = report
    dom = _dom(report)
    free = len(res.scenario.free_cells())
    n_unsafe, n_safe, n_und = len(res.unsafe_cells()), len(res.safe_cells()), len(res.undecided_cells())
    line = " ".join(dom.text["verdict"].split())
    # the corridor has unsafe cells: the verdict is "not safe", with the count of unsafe cells out of the free ones
    assert n_unsafe > 0
    assert line.startswith("Not safe."), line
    assert f"From {n_unsafe} of the {free} free cells" in line, line
    assert f"{n_safe} " in line and f"{n_und} " in line, line
    assert int(dom.text["count-unsafe"]) == n_unsafe
    assert int(dom.text["count-safe"]) == n_safe
    assert int(dom.text["count-undecided"]) == n_und
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", dom.text["report-date"].strip())
    assert dom.text["command-line"].strip() == "vfexact verify corridor.json --pdf"
    assert len(dom.text["scenario-sha256"].strip()) == 64


_SHAPE = re.compile(r'<g id="(?:cell|box)-(unsafe|safe|undecided)-[^"]*">\s*<path [^>]*?style="fill: (#[0-9a-f]{6})')


def test_every_figure_is_svg_and_uses_the_same_verdict_colours(report):
    browser, res, html, tmp = report
    dom = _dom(report)
    stems = [stem for stem, _ in FIGURE_FILES]
    assert sorted(dom.imgs) == sorted(stems)
    seen: dict[str, dict[str, set[str]]] = {}
    for stem in stems:
        src = dom.imgs[stem]["src"]
        assert src.startswith("data:image/svg+xml;base64,"), stem
        svg = base64.b64decode(src.split(",", 1)[1]).decode("utf-8")
        assert "<svg" in svg[:2000] and "<image" not in svg, stem  # vector, no embedded raster
        colours: dict[str, set[str]] = {}
        for status, fill in _SHAPE.findall(svg):
            colours.setdefault(status, set()).add(fill)
        assert colours, f"{stem}: no verdict-coloured shape found"
        seen[stem] = colours
    # one colour per verdict in every figure, the same in all of them, and the Okabe-Ito colour of the palette
    expected = {"unsafe": OKABE_ITO["vermillion"], "safe": OKABE_ITO["bluish_green"], "undecided": OKABE_ITO["yellow"]}
    assert {k: PALETTE[k] for k in expected} == expected
    for stem, colours in seen.items():
        for status, fills in colours.items():
            assert fills == {expected[status]}, (stem, status, fills)
    # the verdicts the corridor has are drawn in each map
    statuses = {"unsafe"} | ({"safe"} if res.safe_cells() else set()) | ({"undecided"} if res.undecided_cells() else set())
    for stem in ("safety-map", "witnesses", "montecarlo-overlay"):
        assert set(seen[stem]) == statuses, (stem, set(seen[stem]))


def test_pdf_exists_and_has_pages(report):
    browser, res, html, tmp = report
    pdf = html.parent / "report.pdf"
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF-"), data[:20]
    pages = len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", data))
    assert pages >= 2, pages
    assert b"/Count" in data
