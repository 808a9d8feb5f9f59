"""report.html and its figures: files, self-containment, the certification tables, determinism, the CLI."""

from __future__ import annotations

import base64
import hashlib
import os
from html.parser import HTMLParser
from pathlib import Path

import pytest

from vfexact import load_scenario
from vfexact.cli import main
from vfexact.montecarlo import montecarlo
from vfexact.report import FIGURE_FILES, software_versions, write_report
from vfexact.verify import VerifySettings, verify

ROOT = Path(__file__).resolve().parent.parent
CORRIDOR = ROOT / "examples" / "corridor.json"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DATE = "2026-01-02"
FAST = VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=128, samples_per_cell=32)

# unsafe, safe and undecided cells, an obstacle and a goal; the name needs escaping
SMALL = ROOT / "tests" / "data" / "mixed-small.json"


class _Page(HTMLParser):
    """Every start tag with its attributes, and the rows of each table by table id."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict]] = []
        self.rows: dict[str, list[dict]] = {}
        self.text: dict[str, list[str]] = {}
        self._table: list[str | None] = []
        self._in_tbody = False
        self._open: list[tuple[str, str | None]] = []

    _VOID = {"img", "meta", "br", "hr", "input", "link", "source", "wbr", "col", "area", "base", "embed"}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "table":
            self._table.append(a.get("id"))
        elif tag == "tbody":
            self._in_tbody = True
        elif tag == "tr" and self._in_tbody and self._table and self._table[-1]:
            self.rows.setdefault(self._table[-1], []).append(a)
        if tag not in self._VOID:
            self._open.append((tag, a.get("id")))

    def handle_endtag(self, tag):
        if tag == "table" and self._table:
            self._table.pop()
        elif tag == "tbody":
            self._in_tbody = False
        while self._open:
            if self._open.pop()[0] == tag:
                break

    def handle_data(self, data):
        for _, ident in self._open:
            if ident:
                self.text.setdefault(ident, []).append(data)

    def by_id(self, ident: str) -> tuple[str, dict]:
        hits = [(t, a) for t, a in self.tags if a.get("id") == ident]
        assert len(hits) == 1, (ident, len(hits))
        return hits[0]


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    return page


def _cells_of(rows: list[dict]) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in r["data-cell"].split(",")) for r in rows]


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    sc = load_scenario(CORRIDOR)
    res = verify(sc)
    mc = montecarlo(sc, samples_per_cell=50, seed=3)
    out = tmp_path_factory.mktemp("corridor")
    res.to_json(out / "report.json", scenario_path=CORRIDOR)
    html = write_report(res, out, scenario_path=CORRIDOR, montecarlo=mc, json_path=out / "report.json",
                        command_line=["/some/where/bin/vfexact", "verify", "corridor.json", "--out", "my out"],
                        date=DATE)
    return res, mc, out, html


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    base = tmp_path_factory.mktemp("small")
    path = base / "small.json"
    path.write_text(SMALL.read_text(encoding="utf-8"), encoding="utf-8")
    sc = load_scenario(path)
    res = verify(sc, FAST)
    mc = montecarlo(sc, samples_per_cell=40, seed=1)
    runs = []
    for name in ("a", "b"):
        out = base / name
        runs.append(write_report(res, out, scenario_path=path, montecarlo=mc, date=DATE))
    return res, mc, path, runs


def test_files_exist(corridor, small):
    for html in (corridor[3], small[3][0]):
        assert html.name == "report.html" and html.is_file()
        for stem, _ in FIGURE_FILES:
            png = (html.parent / "figures" / f"{stem}.png").read_bytes()
            assert png.startswith(PNG_MAGIC), stem
            assert len(png) > 5000, stem
            svg = (html.parent / "figures" / f"{stem}.svg").read_bytes()
            assert svg.lstrip().startswith(b"<?xml") and b"<svg" in svg[:2000], stem
            assert len(svg) > 5000, stem


def test_the_scenario_has_every_verdict(small):
    res = small[0]
    assert res.unsafe_cells() and res.safe_cells() and res.undecided_cells()


def test_html_is_self_contained(corridor, small):
    for html in (corridor[3], small[3][0]):
        text = html.read_text(encoding="utf-8")
        page = _parse(html)
        imgs = [a for t, a in page.tags if t == "img"]
        assert len(imgs) == len(FIGURE_FILES)
        for t, a in page.tags:
            assert t not in ("script", "link", "iframe", "object", "embed", "base"), t
            for key in ("src", "href", "srcset", "poster", "data", "action"):
                v = a.get(key)
                if v is None:
                    continue
                assert not v.lower().startswith(("http:", "https:", "//", "file:")), (t, key, v[:80])
                if key == "href":
                    assert v.startswith("#"), v
        for a in imgs:
            src = a["src"]
            assert src.startswith("data:image/svg+xml;base64,")
            svg = base64.b64decode(src.split(",", 1)[1], validate=True)
            assert b"<svg" in svg[:2000]
            # the embedded figure is the file written beside the page
            files = [(html.parent / "figures" / f"{n}.svg").read_bytes() for n, _ in FIGURE_FILES]
            assert svg in files
        assert "@import" not in text and "url(" not in text
        # no absolute path of the machine it was made on
        assert str(html.parent) not in text and str(ROOT) not in text and os.getcwd() not in text


def test_unsafe_table_lists_every_unsafe_cell_with_its_witness(corridor, small):
    for res, html in ((corridor[0], corridor[3]), (small[0], small[3][0])):
        page = _parse(html)
        assert page.by_id("unsafe-cells")[0] == "table"
        assert page.by_id("safety-map")[0] == "img"
        assert _cells_of(page.rows["unsafe-cells"]) == res.unsafe_cells()
        assert _cells_of(page.rows.get("undecided-cells", [])) == res.undecided_cells()
        assert int("".join(page.text["count-unsafe"])) == len(res.unsafe_cells())
        assert int("".join(page.text["count-safe"])) == len(res.safe_cells())
        assert int("".join(page.text["count-undecided"])) == len(res.undecided_cells())
        text = html.read_text(encoding="utf-8")
        for (i, j) in res.unsafe_cells():
            w = res.witness(i, j)
            assert w.confirmed
            row = text.split(f'data-cell="{i},{j}"', 1)[1].split("</tr>", 1)[0]
            assert repr(w.x) in row and repr(w.y) in row and repr(w.theta) in row
            assert "<td>yes</td>" in row and "<td>obstacle</td>" in row
        safe = "".join(page.text.get("safe-cells", []))
        for (i, j) in res.safe_cells():
            assert f"({i}, {j})" in safe


def test_inputs_and_their_sha256(corridor, small):
    page = _parse(corridor[3])
    assert "".join(page.text["scenario-sha256"]) == hashlib.sha256(CORRIDOR.read_bytes()).hexdigest()
    report = corridor[2] / "report.json"
    assert "".join(page.text["report-json-sha256"]) == hashlib.sha256(report.read_bytes()).hexdigest()
    page = _parse(small[3][0])
    assert "".join(page.text["scenario-sha256"]) == hashlib.sha256(small[2].read_bytes()).hexdigest()


def test_certification_section_states_model_settings_band_and_versions(small):
    res, mc, path, runs = small
    text = runs[0].read_text(encoding="utf-8")
    cert = text.split('<section id="certification">', 1)[1]
    for needle in ("docs/model.md", "model-decisions.md", "never counted as safe", "50 significant digits",
                   "statistical estimate", "outward-rounded", "Clopper", "undecided band", "inductive check",
                   "never proves a cell safe"):
        assert needle in cert, needle
    for key, value in vars(res.settings).items():
        assert f"<code>{key}</code>" in cert, key
    band = res.band()
    assert f"{band['band_boxes_2d']} boxes" in cert
    for name, version in software_versions():
        assert f"<code>{version}</code>" in cert, name
    for name in ("vfexact", "numpy", "sympy", "mpmath", "matplotlib", "shapely", "python-flint"):
        assert name in cert
    assert f"{mc.samples_per_cell} samples per free cell, seed {mc.seed}" in cert


def test_text_is_escaped(small):
    text = small[3][0].read_text(encoding="utf-8")
    assert "small &lt;test&gt; &amp; &quot;co&quot;" in text
    assert "<test>" not in text


def test_byte_identical_on_a_second_run(small):
    a, b = small[3]
    assert a.read_bytes() == b.read_bytes()
    for stem, _ in FIGURE_FILES:
        for ext in ("svg", "png"):
            name = f"{stem}.{ext}"
            assert (a.parent / "figures" / name).read_bytes() == (b.parent / "figures" / name).read_bytes(), name


def test_without_montecarlo_the_overlay_is_left_out(corridor, tmp_path):
    res, mc, _, _ = corridor
    write_report(res, tmp_path, scenario_path=CORRIDOR, montecarlo=mc)
    assert (tmp_path / "figures" / "montecarlo-overlay.png").exists()
    assert (tmp_path / "figures" / "montecarlo-overlay.svg").exists()
    html = write_report(res, tmp_path, scenario_path=CORRIDOR)
    assert not (tmp_path / "figures" / "montecarlo-overlay.png").exists()
    assert not (tmp_path / "figures" / "montecarlo-overlay.svg").exists()
    page = _parse(html)
    page.by_id("no-montecarlo")
    assert len([t for t, _ in page.tags if t == "img"]) == len(FIGURE_FILES) - 1


def test_montecarlo_overlay_names_the_missed_cells(small):
    res, mc, _, runs = small
    missed = [c for c in res.unsafe_cells() if not mc.unsafe[c[1], c[0]]]
    text = runs[0].read_text(encoding="utf-8")
    assert f"Unsafe cells Monte Carlo missed ({len(missed)})" in text
    for (i, j) in missed:
        assert f"({i}, {j})" in text.split('id="mc-missed-heading"', 1)[1].split("</p>", 1)[0]


def test_write_report_refuses_bad_arguments(corridor, small, tmp_path):
    from vfexact import InputError

    res, mc, _, _ = corridor
    with pytest.raises(InputError):
        write_report(res, tmp_path, montecarlo=small[1])  # Monte Carlo of another scenario
    with pytest.raises(InputError):
        write_report("not a result", tmp_path)
    with pytest.raises(InputError):
        write_report(res, tmp_path, witness_cap=0)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError):
        write_report(res, blocker)


# ---------------------------------------------------------------------------
# the command line
# ---------------------------------------------------------------------------


def test_cli_verify_writes_html_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["verify", str(CORRIDOR), "--out", str(out), "--quiet", "--mc-samples", "20", "--mc-seed", "4"]) == 0
    text = capsys.readouterr().out
    assert f"html:      {out / 'report.html'}" in text
    assert "sampling:  Monte Carlo (20 per free cell, seed 4)" in text
    assert (out / "report.json").is_file() and (out / "report.html").is_file()
    for stem, _ in FIGURE_FILES:
        assert (out / "figures" / f"{stem}.svg").is_file(), stem
        assert (out / "figures" / f"{stem}.png").is_file(), stem
    page = _parse(out / "report.html")
    assert "".join(page.text["report-json-sha256"]) == hashlib.sha256((out / "report.json").read_bytes()).hexdigest()
    json_with_html = (out / "report.json").read_bytes()
    # --no-html: report.json only, and the same report.json
    out2 = tmp_path / "json-only"
    assert main(["verify", str(CORRIDOR), "--out", str(out2), "--quiet", "--no-html"]) == 0
    text = capsys.readouterr().out
    assert "html:" not in text and "sampling:" not in text
    # report.json and the certificate (docs/certificate.md), no page and no figures
    assert sorted(p.name for p in out2.iterdir()) == ["certificate.json", "report.json", "verification.npz"]
    assert (out2 / "report.json").read_bytes() == json_with_html


def test_cli_mc_samples_zero_skips_the_overlay(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["verify", str(CORRIDOR), "--out", str(out), "--quiet", "--mc-samples", "0"]) == 0
    text = capsys.readouterr().out
    assert "html:" in text and "sampling:" not in text
    assert (out / "report.html").is_file()
    assert not (out / "figures" / "montecarlo-overlay.png").exists()
    assert not (out / "figures" / "montecarlo-overlay.svg").exists()
    assert (out / "figures" / "safety-map.png").is_file()
    assert (out / "figures" / "safety-map.svg").is_file()


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--mc-samples", "-1"], "--mc-samples"),
        (["--mc-samples", "1.5"], "--mc-samples"),
        (["--mc-seed", "x"], "--mc-seed"),
        (["--no-html=yes"], "--no-html"),
    ],
)
def test_cli_bad_arguments_exit_2(tmp_path, capsys, extra, needle):
    assert main(["verify", str(CORRIDOR), "--out", str(tmp_path / "o"), "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert not (tmp_path / "o").exists()


def test_cli_unusable_output_directory_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["verify", str(CORRIDOR), "--out", str(blocker / "sub"), "--quiet"]) == 2
    assert "cannot create the output directory" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# the top of the page, the zero-fraction note, the PDF option
# ---------------------------------------------------------------------------


def test_top_line_has_the_verdict_counts_date_version_command_and_sha256(corridor):
    from vfexact import __version__

    res, _, _, html = corridor
    page = _parse(html)
    free = len(res.scenario.free_cells())
    line = " ".join("".join(page.text["verdict"]).split())
    assert line == (f"Not safe. From {len(res.unsafe_cells())} of the {free} free cells the aircraft can reach "
                    f"restricted airspace (proved, each with a witness); {len(res.safe_cells())} "
                    f"{'is' if len(res.safe_cells()) == 1 else 'are'} proved safe and {len(res.undecided_cells())} "
                    f"{'is' if len(res.undecided_cells()) == 1 else 'are'} undecided.")
    assert "".join(page.text["report-date"]).strip() == DATE
    assert "".join(page.text["vfexact-version"]).strip() == __version__
    # the program by its name only (no directory), arguments quoted for a shell
    assert "".join(page.text["command-line"]).strip() == "vfexact verify corridor.json --out 'my out'"
    text = html.read_text(encoding="utf-8")
    top = text.split('<section id="figures">', 1)[0]
    assert hashlib.sha256(CORRIDOR.read_bytes()).hexdigest() in top
    assert res.scenario.name in top
    assert "docs/model.md" in top


def test_verdict_sentence_for_undecided_and_all_safe():
    from vfexact.report import verdict_sentence

    v = verdict_sentence({"unsafe": 0, "safe": 5, "undecided": 2, "free": 7})
    assert v["head"] == "Not proved safe." and "2 of the 7 free cells are undecided" in v["text"]
    v = verdict_sentence({"unsafe": 0, "safe": 7, "undecided": 0, "free": 7})
    assert v["head"] == "Safe." and "All 7 free cells are proved safe" in v["text"]


def test_command_text_and_report_date(monkeypatch):
    import datetime

    from vfexact.report import command_text, report_date

    assert command_text(["/usr/local/bin/vfexact", "verify", "a b.json", "--out", "o"]) == \
        "vfexact verify 'a b.json' --out o"
    assert command_text(["/x/vfexact/__main__.py", "verify", "s.json"]) == "python -m vfexact verify s.json"
    assert command_text(None) is None
    assert report_date("2026-02-03") == "2026-02-03"
    assert report_date(datetime.date(2025, 12, 31)) == "2025-12-31"
    # 86400 * 365 seconds after the epoch is 1971-01-01 (1970 is not a leap year)
    monkeypatch.setenv("SOURCE_DATE_EPOCH", str(86400 * 365))
    assert report_date() == "1971-01-01"
    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    assert report_date() == datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    from vfexact import InputError

    with pytest.raises(InputError):
        report_date("yesterday")


def test_proved_unsafe_cells_sampled_at_zero_have_a_note(corridor, small):
    checked = 0
    for res, html in ((corridor[0], corridor[3]), (small[0], small[3][0])):
        text = html.read_text(encoding="utf-8")
        zero = [c for c in res.unsafe_cells() if res.unsafe_fraction(*c)[0] == 0.0]
        for (i, j) in res.unsafe_cells():
            row = text.split(f'data-cell="{i},{j}"', 1)[1].split("</tr>", 1)[0]
            assert ('href="#zero-fraction-note"' in row) == ((i, j) in zero), (i, j)
        if zero:
            note = text.split('id="zero-fraction-note"', 1)[1].split("</p>", 1)[0]
            assert "still proved unsafe" in note
            for c in zero:
                assert f"({c[0]}, {c[1]})" in note
            checked += 1
        else:
            assert 'id="zero-fraction-note"' not in text
    assert checked, "no fixture has a proved-unsafe cell sampled at 0 %: the note is not exercised"


def test_cli_pdf_without_chromium_exits_2_with_one_line(tmp_path, capsys, monkeypatch):
    import vfexact.pdf

    monkeypatch.setattr(vfexact.pdf, "CHROMIUM_CANDIDATES", (str(tmp_path / "no-chromium"),))
    out = tmp_path / "out"
    assert main(["verify", str(CORRIDOR), "--out", str(out), "--quiet", "--mc-samples", "0", "--pdf"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vfexact verify: error: a PDF needs headless Chromium"), err
    assert (out / "report.json").is_file() and not (out / "report.html").exists()
