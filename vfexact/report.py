"""The human-readable verification report: ``report.html``, its figures, and optionally a PDF.

:func:`write_report` writes, into one directory,

* ``report.html``: a single self-contained file (every figure embedded as an
  SVG ``data:`` URI, the style sheet inline; no scripts, no fonts, no network)
  that opens from disk in any browser and prints legibly;
* ``figures/NAME.svg`` and ``figures/NAME.png``: the same figures as separate
  files (:mod:`vfexact.figures`);
* ``report.pdf`` when asked (``pdf=True``): the page printed by headless
  Chromium (:mod:`vfexact.pdf`).

The page opens with the verdict in one sentence, the counts, the date, the
vfexact version, the command line that made it (given by the caller; the
library never reads ``sys.argv``), the scenario's name and SHA-256. Then the
figures (safety map, border sets, witness trajectories, the Monte Carlo
overlay when a :class:`~vfexact.montecarlo.MonteCarloResult` is given, and
one cell's backward reachable tube as heading slices) and a certification
section: the model and its assumptions, the inputs with their SHA-256, the
settings, the box sizes and the undecided band, the software versions,
every unsafe cell with its witness, the undecided and safe cells, and what
is and is not guaranteed. The page is a jinja2 template
(``vfexact/templates/report.html.j2``); ``docs/report.md`` describes it.

The output is deterministic apart from the date (a day, UTC; the
``SOURCE_DATE_EPOCH`` environment variable or the ``date`` argument fix it)
and the command line: the same result with the same software versions gives
byte-identical files. No times, host names or absolute paths are written.
"""

from __future__ import annotations

import base64
import datetime as _dt
import hashlib
import html
import math
import os
import platform
import shlex
from dataclasses import asdict
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Sequence

from . import __version__
from . import figures as FIG
from . import figures_cell as CELLFIG
from .errors import InputError
from .palette import HATCH_INK, STATUS
from .scenario import exact_text

__all__ = ["write_report", "render_html", "software_versions", "FIGURE_FILES", "report_date", "command_text",
           "verdict_sentence"]

#: The figures of the report, in order: (file stem, title).  Each is written as ``figures/STEM.svg`` and ``.png``.
FIGURE_FILES = (
    ("safety-map", "Safety map"),
    ("border-sets", "Border sets in (s, θ)"),
    ("witnesses", "Witness trajectories"),
    ("montecarlo-overlay", "Monte Carlo against the exact verdicts"),
    ("heading-slices", "Backward reachable tube of one cell, in heading slices"),
)
_OLD_FILES = ("tube-3d.png",)


# ---------------------------------------------------------------------------
# software versions and small formatting helpers (all text goes through html.escape)
# ---------------------------------------------------------------------------


def _version_of(module: str, dist: str) -> str | None:
    try:
        mod = __import__(module)
    except ImportError:
        return None
    v = getattr(mod, "__version__", None)
    if v is None:
        try:
            from importlib.metadata import version

            v = version(dist)
        except Exception:  # pragma: no cover - a module without metadata
            v = "unknown"
    return str(v)


def software_versions() -> list[tuple[str, str]]:
    """(name, version) of vfexact, Python and the libraries the results depend on."""
    out = [("vfexact", __version__), ("Python", platform.python_version())]
    for module, dist in (("numpy", "numpy"), ("sympy", "sympy"), ("mpmath", "mpmath"),
                         ("matplotlib", "matplotlib"), ("shapely", "shapely"), ("portion", "portion")):
        v = _version_of(module, dist)
        out.append((dist, v if v is not None else "not installed"))
    v = _version_of("flint", "python-flint")
    out.append(("python-flint (optional)", v if v is not None else "not installed"))
    return out


# ---------------------------------------------------------------------------
# small formatting helpers (all text goes through html.escape)
# ---------------------------------------------------------------------------


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _num(v: float, digits: int = 6) -> str:
    f = float(v)
    if not math.isfinite(f):
        return "n/a"
    text = f"{f:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "", "-") else text


def _g(v: float, digits: int = 4) -> str:
    f = float(v)
    return f"{f:.{digits}g}" if math.isfinite(f) else "n/a"


def _pct(v: float | None) -> str:
    if v is None:
        return "n/a"
    f = float(v)
    return f"{100 * f:.2f} %" if math.isfinite(f) else "n/a"


def _cell(c) -> str:
    return f"({c[0]}, {c[1]})"


def _kv(rows: list[tuple[str, str]], id: str | None = None) -> str:
    """A two-column table of (label, value), both already HTML."""
    ident = f' id="{_e(id)}"' if id else ""
    body = "\n".join(f"<tr><th scope=\"row\">{k}</th><td>{v}</td></tr>" for k, v in rows)
    return f'<table{ident} class="kv">\n<tbody>\n{body}\n</tbody>\n</table>'



def _model_section(sc) -> str:
    """The model in brief, with the scenario's values."""
    tie = {"both": "either turn may happen, and a configuration is unsafe if either continuation is",
           "left": "the aircraft turns left", "right": "the aircraft turns right"}[sc.tie.value]
    outside = ("the map edge is a geofence: touching it is reaching restricted airspace"
               if sc.outside.value == "obstacle" else
               "leaving the map ends the analysis and counts as safe")
    return f"""
<h3 id="model">Model and assumptions</h3>
<p>Every verdict is about the system described in <code>docs/model.md</code> of the vfexact repository (and
its source distribution), with the decisions of <code>docs/model-decisions.md</code> where the model leaves
room, and about no other system. In brief:</p>
<ul class="tight">
<li><b>World.</b> {sc.nx} × {sc.ny} square cells of side d = {_e(exact_text(sc.d))} m; cell (i, j) is the closed
square [i·d, (i+1)·d] × [j·d, (j+1)·d], i counting columns from the west, j rows from the south. A cell is free
(with a commanded heading), an obstacle (restricted airspace, a closed set) or a goal (absorbing, safe).
Outside the map: {_e(outside)}.</li>
<li><b>Vehicle and controller.</b> Configuration (x, y, θ), θ counter-clockwise from east (displayed in [0°, 360°)); constant speed,
minimum turning radius r = {_e(exact_text(sc.r))} m. In a free cell commanding θc the heading error is
e = wrap(θc − θ) in (−180°, 180°]: e = 0 flies straight; e &gt; 0 turns left on a circle of radius r until θ = θc,
then flies straight; e &lt; 0 likewise to the right. A cell's command applies from the moment the aircraft is in
it. Speed only scales time; nothing depends on it.</li>
<li><b>Ties.</b> An error of exactly 180° follows the scenario's tie rule, here <code>{_e(sc.tie.value)}</code>:
{_e(tie)}. Headings are exact decimals, never rounded before every exact equality is decided.</li>
<li><b>Unsafe.</b> A configuration is unsafe when its trajectory, over an infinite horizon, touches an obstacle
cell (a border or a vertex counts){", or the map edge" if sc.outside.value == "obstacle" else ""}. Reaching a goal
cell first is safe; a trajectory that circulates forever is safe. A free cell is unsafe when it contains an
unsafe configuration; every free cell touching an obstacle is unsafe.</li>
<li><b>Measure-zero events.</b> Tangential grazes, passages exactly through a grid vertex and flight exactly
along a grid line that the enclosures cannot decide are counted as possibly unsafe in the outer sets and
answered “undecided” for single configurations: never safe.</li>
<li><b>Floating point.</b> Every decision goes through outward-rounded interval arithmetic: + − × ÷ √ are
widened by one ulp, transcendental functions by 2<sup>−40</sup> relative, which assumes numpy's library
functions err by far less (glibc documents a few ulp). The 50-digit re-check of every witness does not depend on
this assumption.</li>
</ul>
"""



def _guarantee_section(result, mc) -> str:
    st = result.settings
    mc_text = ""
    if mc is not None:
        mc_text = ("<li><b>Monte Carlo</b> (the overlay) is sampling in float64: it finds unsafe cells and never "
                   "proves a cell safe. A cell it marks unsafe that the verifier proved safe would be a "
                   "contradiction, and is listed as such.</li>")
    return f"""
<h3 id="guarantees">What is guaranteed</h3>
<ul class="tight">
<li><span class="verdict safe">safe</span> is <b>proved</b>: no configuration (x, y, θ) in the cell reaches
the obstacle. The cell touches no obstacle, and on every directed border leading out of it the certified outer
enclosure of the backward reachable tube is empty, or each of its boxes was followed as a set of configurations
and proved safe (the box proof; its cells say so in their reason).</li>
<li><span class="verdict unsafe">unsafe</span> is <b>proved</b> with a <b>witness</b>: a configuration in the
cell that the certified follower proves reaches the obstacle, and that the independent reference simulator
confirms at 50 significant digits. Each witness is listed below.</li>
<li><span class="verdict undecided">undecided</span> is <b>neither</b>: the cell may contain unsafe
configurations that the boxes could not certify (or a certified witness was not confirmed). It is
<b>never counted as safe</b>. A finer tolerance may decide it.</li>
<li>The <b>unsafe fraction</b> of a cell is a <b>statistical estimate</b>, not a proof: {st.samples_per_cell}
uniform samples per cell (seed {st.seed}) classified exactly, with Clopper–Pearson bounds at confidence
{_e(_g(st.confidence))}, undecided samples counted against both bounds. A proved-safe cell has exactly 0.</li>
<li>The <b>figures</b> illustrate; the tables are the certificate. The heading slices are drawn from a grid of single
configurations, each classified by the verifier.</li>
{mc_text}
</ul>
"""



def _inputs_section(result, scenario_path, mc, json_path) -> str:
    sc = result.scenario
    rows: list[tuple[str, str]] = []
    if scenario_path is not None:
        p = Path(scenario_path)
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
        rows.append(("scenario file", f"<code>{_e(p.name)}</code>"))
        rows.append(("scenario file SHA-256", f'<code class="hash">{_e(digest)}</code>'))
    rows.append(("scenario (canonical form) SHA-256",
                 f"<code>{_e(result.stats.get('scenario_sha256', 'n/a'))}</code>"
                 " <span class=\"muted\">(of the scenario written back as format version 1)</span>"))
    rows += [
        ("name", _e(sc.name) if sc.name else '<span class="muted">none</span>'),
        ("grid", f"{sc.nx} × {sc.ny} cells, {len(sc.free_cells())} free"),
        ("cell size d", f"{_e(exact_text(sc.d))} m"),
        ("turning radius r", f"{_e(exact_text(sc.r))} m"),
        ("tie rule", f"<code>{_e(sc.tie.value)}</code>"),
        ("outside", f"<code>{_e(sc.outside.value)}</code>"),
    ]
    if mc is not None:
        rows.append(("Monte Carlo", f"{mc.samples_per_cell} samples per free cell, seed {mc.seed}, "
                                    f"at most {mc.max_steps} cell passages each, {mc.trajectories} trajectories; "
                                    f"exact headings compared as {mc.exact_arithmetic} integers"))
    out = _kv(rows, id="inputs-table")
    if json_path is not None:
        jp = Path(json_path)
        digest = hashlib.sha256(jp.read_bytes()).hexdigest()
        out += ("\n<p>The machine-readable report written with this page: "
                f"<code>{_e(jp.name)}</code>, SHA-256 <code id=\"report-json-sha256\">{_e(digest)}</code>.</p>")
    return out



def _settings_section(result) -> str:
    st = result.settings
    band = result.band()
    s_rows = [(f"<code>{_e(k)}</code>", _e(v)) for k, v in asdict(st).items()]
    tol = 1 / st.s_boxes if st.s_boxes == st.heading_boxes else None
    b_rows = [
        ("tolerance", (f"1/{st.s_boxes} of the cell size and of 180° (<code>--tol {_e(_g(tol, 6))}</code>)"
                       if tol is not None else "boxes of unequal counts (set directly)")),
        ("2-D box", f"{_g(band['box_width_m'])} m × {_g(math.degrees(band['box_height_rad']))}° "
                    f"({_g(band['box_height_rad'])} rad)"),
        ("exact-heading line segment", f"{_g(band['line_box_width_m'])} m"),
        ("undecided band, 2-D", f"{band['band_boxes_2d']} boxes, {_g(band['band_area_m_rad'])} m·rad over all borders"),
        ("undecided band, lines", f"{band['band_boxes_1d']} segments, {_g(band['band_length_m'])} m over all borders"),
        ("inductive check of the outer sets", "passed" if result.inductive else "FAILED"),
    ]
    return ('<h3 id="settings">Settings</h3>\n' + _kv(s_rows, id="settings-table")
            + '\n<h3 id="band">Tolerance and undecided band</h3>\n'
            + "<p>The undecided band is the outer set minus the inner set, O \\ I, on every directed border: "
              "configurations there are neither proved safe nor proved unsafe by the sets alone (a single "
              "configuration in it may still be decided by following it). The tolerance sets the box size; the band "
              "can be wider than one box where the enclosures grow along long propagation chains "
              "(<code>docs/verifier.md</code>, Limits). Its total measure over all borders:</p>\n"
            + _kv(b_rows, id="band-table"))



def _witness_heading(w) -> str:
    if w.theta_deg_exact is not None:
        text = exact_text(Fraction(w.theta_deg_exact))
        return f"{_e(text)} (exact)"
    return _e(_num((math.degrees(w.theta)) % 360.0, 6))




# ---------------------------------------------------------------------------
# the top of the page: date, command line, the verdict in one sentence
# ---------------------------------------------------------------------------


def report_date(date: _dt.date | str | None = None) -> str:
    """The report's date as ``YYYY-MM-DD``: ``date`` if given, else ``SOURCE_DATE_EPOCH`` if set, else today (UTC)."""
    if isinstance(date, str):
        try:
            return _dt.date.fromisoformat(date).isoformat()
        except ValueError:
            raise InputError(f"date must be YYYY-MM-DD, got {date!r}") from None
    if isinstance(date, _dt.date):
        return date.isoformat() if not isinstance(date, _dt.datetime) else date.date().isoformat()
    if date is not None:
        raise InputError(f"date must be a datetime.date or YYYY-MM-DD, got {date!r}")
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch:
        try:
            return _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc).date().isoformat()
        except (ValueError, OverflowError, OSError):
            raise InputError(f"SOURCE_DATE_EPOCH must be seconds since 1970, got {epoch!r}") from None
    return _dt.datetime.now(_dt.timezone.utc).date().isoformat()


def command_text(command_line: Sequence[str] | str | None) -> str | None:
    """The command line as shown on the page: ``argv`` joined for a POSIX shell, the program by its name only.

    ``["/usr/bin/vfexact", "verify", "a b.json"]`` gives ``vfexact verify 'a b.json'``; a program
    named ``__main__.py`` (``python -m vfexact``) is shown as ``python -m vfexact``.
    """
    if command_line is None:
        return None
    if isinstance(command_line, str):
        return command_line
    argv = [str(a) for a in command_line]
    if not argv:
        return None
    prog = Path(argv[0]).name
    head = ["python", "-m", "vfexact"] if prog in ("__main__.py", "-m") else [prog]
    return shlex.join(head + argv[1:])


def verdict_sentence(counts: dict) -> dict:
    """The top line: ``{"kind", "head", "text"}`` from the counts (``unsafe``, ``safe``, ``undecided``, ``free``)."""
    u, s, n, free = counts["unsafe"], counts["safe"], counts["undecided"], counts["free"]
    if u:
        return {"kind": "unsafe", "head": "Not safe.",
                "text": (f"From {u} of the {free} free cells the aircraft can reach restricted airspace (proved, "
                         f"each with a witness); {s} {'is' if s == 1 else 'are'} proved safe and {n} "
                         f"{'is' if n == 1 else 'are'} undecided.")}
    if n:
        return {"kind": "undecided", "head": "Not proved safe.",
                "text": (f"No free cell is proved unsafe, but {n} of the {free} free cells "
                         f"{'is' if n == 1 else 'are'} undecided (neither proved safe nor unsafe); {s} "
                         f"{'is' if s == 1 else 'are'} proved safe.")}
    return {"kind": "safe", "head": "Safe.",
            "text": f"All {free} free cells are proved safe: no configuration reaches restricted airspace."}


# ---------------------------------------------------------------------------
# the figures' captions
# ---------------------------------------------------------------------------


def _captions(result, infos: dict, mc) -> dict[str, str]:
    sc = result.scenario
    caps: dict[str, str] = {}
    caps["safety-map"] = (
        "The verdict of every free cell: proved unsafe (vermillion, hatched; each has a witness), proved safe "
        "(green), undecided (yellow, dotted; not safe). Black cells are obstacles, G goal cells; the arrows are the "
        "commanded headings of the policy. "
        + ("The thick frame is the geofence (the map edge is unsafe)." if sc.outside.value == "obstacle"
           else "The dashed frame is the map edge, where leaving is safe."))
    b = infos["border-sets"]["borders"]
    if b:
        listed = "; ".join(f"into cell {_cell(x['cell'])} across its {x['side']} side" for x in b)
        caps["border-sets"] = (
            "The certified enclosure of the backward reachable tube on a few directed borders, in border "
            "coordinates: s along the border in metres, θ the heading into the cell, increasing upwards over the "
            "side's half circle and labelled in [0°, 360°) (across a west side it runs from 270° through 0° to "
            "90°). Hatched vermillion boxes are the inner set (every configuration proved unsafe), dotted yellow "
            "boxes the rest of the outer set (the undecided band), green proved safe. The horizontal lines are the "
            "exact-heading lines (the command of the cell behind, and the reflection of the command ahead), kept "
            "as 1-D sets in the same colours, outlined; dotted where safe. Shown: " + listed + ". Chosen as the "
            "largest outer sets near obstacles and the sets covering closest to half of their border.")
    else:
        caps["border-sets"] = "Every outer set is empty: no configuration on any border reaches the obstacle (proved)."
    wi = infos["witnesses"]
    shown = len(wi["shown"])
    order = ("first the unsafe cells Monte Carlo missed (solid blue), then cells spread over the map "
             "(dashed purple), each farthest from those already shown" if wi["with_montecarlo"] else
             "spread over the map: each next one the unsafe cell farthest from those already shown")
    caps["witnesses"] = (
        "Witnesses of unsafe cells: the start configuration (numbered marker; the legend gives its cell and "
        "heading) and its trajectory to the obstacle (cross), from the 50-digit reference simulation. "
        + (f"All {shown} are shown." if shown == wi["unsafe"] else
           f"{shown} of {wi['unsafe']} are shown (at most {wi['cap']}), {order}; every witness is in the table of "
           "unsafe cells."))
    if mc is not None:
        n = infos["montecarlo-overlay"]["counts"]
        caps["montecarlo-overlay"] = (
            f"The paper's Fig. 23: Monte Carlo with {mc.samples_per_cell} uniform samples per free cell (seed "
            f"{mc.seed}) against the exact verdicts, drawn lighter in the same colours. A black dot marks a cell "
            f"where a sample reached the obstacle. A blue frame marks a proved-unsafe cell that sampling missed "
            f"({n['missed']} cells), with its numbered witness trajectory. "
            + (f"{n['mc_only']} undecided cells were sampled unsafe. " if n["mc_only"] else "")
            + (f"<b>{n['contradiction']} cells were sampled unsafe but proved safe (orange dashed frame): a "
               "contradiction.</b>" if n["contradiction"] else "No sampled-unsafe cell was proved safe."))
    ti = infos["heading-slices"]
    if ti.get("cell") is not None:
        i, j = ti["cell"]
        gx, gy = ti["grid"]
        caps["heading-slices"] = (
            f"Cell {_cell((i, j))}, like the paper's Figs. 5 and 14 but as small multiples: the cell at eight "
            f"headings (0°, 45°, …, 315°; the arrow in each panel), each a {gx} × {gy} grid of positions at the "
            f"centres of equal squares, every configuration classified by the verifier: hatched vermillion unsafe "
            f"({ti['unsafe']} of {ti['points']}), dotted yellow undecided ({ti['undecided']}), green safe. The star "
            "is the cell's witness, in the slice nearest its heading. The cell is the unsafe cell whose estimated "
            "unsafe fraction is closest to 1/2. Each drawn verdict is certified; the picture samples the tube, it "
            "does not draw its exact boundary.")
    return caps


# ---------------------------------------------------------------------------
# the page
# ---------------------------------------------------------------------------


def _css() -> str:
    c = STATUS
    return _CSS_TEMPLATE.replace("@UNSAFE@", c["unsafe"]).replace("@SAFE@", c["safe"]).replace(
        "@UNDECIDED@", c["undecided"]).replace("@OBSTACLE@", c["obstacle"]).replace("@GOAL@", c["goal"]).replace(
        "@INK@", HATCH_INK)


_CSS_TEMPLATE = """
:root { color-scheme: light; }
body { font-family: "DejaVu Sans", "Helvetica Neue", Arial, sans-serif; font-size: 15px; line-height: 1.45;
       -webkit-print-color-adjust: exact; print-color-adjust: exact;
       color: #1d1d1d; background: #ffffff; margin: 0; }
main { max-width: 1100px; margin: 0 auto; padding: 1.2em 1.6em 3em; }
h1 { font-size: 1.55em; margin: 0.4em 0 0.3em; }
h2 { font-size: 1.3em; border-bottom: 2px solid #d8d8d8; padding-bottom: 0.2em; margin-top: 1.8em; }
h3 { font-size: 1.08em; margin-top: 1.4em; }
p.verdict-line { font-size: 1.15em; padding: 0.5em 0.8em; border-left: 6px solid; margin: 0.4em 0 0.8em; }
p.verdict-line.unsafe { border-color: @UNSAFE@; background: #fbeee6; }
p.verdict-line.undecided { border-color: #b8a800; background: #fdfbe3; }
p.verdict-line.safe { border-color: @SAFE@; background: #e6f5f0; }
nav { background: #f4f4f4; border: 1px solid #e0e0e0; padding: 0.5em 0.9em; border-radius: 4px; margin-top: 0.8em; }
nav a { margin-right: 1.1em; color: #0b4f8a; text-decoration: none; white-space: nowrap; }
figure { margin: 1em 0 1.8em; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #e3e3e3; }
figcaption { color: #333333; font-size: 0.93em; margin-top: 0.4em; max-width: 62em; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.92em; max-width: 100%; }
th, td { border: 1px solid #d4d4d4; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
thead th { background: #efefef; }
table.kv th { background: #f7f7f7; font-weight: 600; white-space: nowrap; }
table.kv td { overflow-wrap: anywhere; }
table.facts { width: 100%; }
table.data { width: 100%; font-size: 0.84em; }
table.data td { font-variant-numeric: tabular-nums; }
table.data td code, table.data td:last-child { white-space: nowrap; }
table.data td:first-child { white-space: nowrap; }
.table-wrap { max-width: 100%; overflow-x: auto; }
code.hash, code.command { overflow-wrap: anywhere; word-break: break-all; }
.verdict { display: inline-block; padding: 0.05em 0.5em; border-radius: 3px; font-weight: 600; color: #000000;
           border: 1px solid #555555; }
.unsafe { background-color: @UNSAFE@; }
.safe { background-color: @SAFE@; }
.undecided { background-color: @UNDECIDED@; }
.verdict.unsafe, .swatch.unsafe { background-image: repeating-linear-gradient(135deg, transparent 0 4px,
           rgba(0, 0, 0, 0.55) 4px 5px); }
.verdict.unsafe { background-image: none; }
.verdict.undecided, .swatch.undecided { background-image: radial-gradient(@INK@ 1px, transparent 1.3px);
           background-size: 5px 5px; }
.verdict.undecided { background-image: none; }
.swatch { display: inline-block; width: 1.6em; height: 0.95em; vertical-align: -0.1em; border: 1px solid #555555; }
.swatch.obstacle { background-color: @OBSTACLE@; }
.swatch.goal { background-color: @GOAL@; }
.legend-line { font-size: 0.93em; }
.muted { color: #606060; }
.cells { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.9em; word-spacing: 0.1em; }
code { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.92em; }
.box { border-left: 4px solid #0b4f8a; background: #f3f7fc; padding: 0.4em 1em; margin: 1em 0; }
.warn { border-left-color: #b07000; background: #fff7e8; }
.note-box { font-size: 0.92em; }
a.note { text-decoration: none; font-weight: 700; }
ul.tight li { margin: 0.15em 0; }
@media (max-width: 900px) {
  body { font-size: 14px; }
  main { padding: 0.8em 0.8em 2em; }
  table.data { font-size: 0.78em; }
  th, td { padding: 0.2em 0.3em; }
}
@media (max-width: 1150px) {
  table.data td, table.data td code, table.data td:last-child { white-space: normal; overflow-wrap: anywhere; }
}
@page { size: A4; margin: 14mm 12mm; }
@media print {
  body { font-size: 10.5pt; }
  main { max-width: none; padding: 0; }
  nav { display: none; }
  figure, tr, .box { break-inside: avoid; }
  h2, h3 { break-after: avoid; }
  figure img { border: none; }
  table.data { font-size: 7.5pt; }
  table.data td, table.data td code, table.data td:last-child { white-space: normal; overflow-wrap: anywhere; }
  a { color: inherit; text-decoration: none; }
}
"""


#: Figures are shown at this multiple of their natural size (then shrunk to the text column's width).
_DISPLAY_SCALE = 1.25


def _svg_uri(svg: bytes) -> str:
    return "data:image/svg+xml;base64," + base64.b64encode(svg).decode("ascii")


def _svg_size(svg: bytes) -> tuple[int, int]:
    """(width, height) in CSS pixels from the ``width``/``height`` (in pt) of matplotlib's SVG root."""
    head = svg[:2000].decode("utf-8", "replace")
    out = []
    for key in ("width", "height"):
        k = head.index(f' {key}="') + len(key) + 3
        v = head[k:head.index('"', k)]
        num = float(v.rstrip("ptx"))
        out.append(round(num * (96 / 72) if v.endswith("pt") else num))
    return out[0], out[1]


def _fraction_text(est, lo, hi) -> str:
    return f"{_pct(est)} [{_pct(lo)}, {_pct(hi)}]"


def render_html(result, figures: dict[str, "FIG.Rendered"], *, scenario_path=None, montecarlo=None,
                json_path=None, command_line: Sequence[str] | str | None = None, date=None) -> str:
    """The text of ``report.html`` from the figures (stem -> :class:`~vfexact.figures.Rendered`)."""
    import jinja2
    from markupsafe import Markup

    sc = result.scenario
    doc = result.to_dict()
    unsafe, safe, und = result.unsafe_cells(), result.safe_cells(), result.undecided_cells()
    counts = {"unsafe": len(unsafe), "safe": len(safe), "undecided": len(und), "free": len(sc.free_cells())}
    infos = {k: r.info for k, r in figures.items()}
    caps = _captions(result, infos, montecarlo)
    file_sha = None
    if scenario_path is not None:
        file_sha = hashlib.sha256(Path(scenario_path).read_bytes()).hexdigest()
    figs = []
    for stem, ftitle in FIGURE_FILES:
        if stem not in figures:
            continue
        w, h = (round(v * _DISPLAY_SCALE) for v in _svg_size(figures[stem].svg))
        figs.append({"id": stem, "stem": stem, "title": ftitle, "src": _svg_uri(figures[stem].svg),
                     "width": w, "height": h, "caption": Markup(caps[stem])})
    st = result.settings
    unsafe_rows, zero = [], []
    for (i, j) in unsafe:
        w = result.witness(i, j)
        est, lo, hi = result.unsafe_fraction(i, j)
        traj = w.trajectory if w is not None else None
        zero_note = est == 0.0
        if zero_note:
            zero.append(((i, j), hi))
        unsafe_rows.append({
            "i": i, "j": j,
            "x": repr(w.x) if w else "-", "y": repr(w.y) if w else "-",
            "deg": Markup(_witness_heading(w)) if w else "-", "rad": repr(w.theta) if w else "-",
            "border": (w.on_border or "inside") if w else "-", "confirmed": bool(w and w.confirmed),
            "outcome": traj.outcome.value if traj is not None else "n/a",
            "passages": len(traj.pieces) if traj is not None else 0,
            "fraction": _fraction_text(est, lo, hi), "zero_note": zero_note,
        })
    zero_text = None
    if zero:
        cells = ", ".join(_cell(c) for c, _ in zero)
        worst = max(h for _, h in zero)
        zero_text = (
            f"In {len(zero)} proved-unsafe cell{'s' if len(zero) != 1 else ''} ({cells}) none of the "
            f"{st.samples_per_cell} random samples reached the obstacle, so the estimate is 0.00 %. The cell is "
            "still proved unsafe: its witness is a configuration that reaches the obstacle, certified and "
            "re-checked at 50 digits. The unsafe part is simply small — a thin sliver of positions and headings "
            f"that uniform samples rarely hit (the upper bound, at most {_pct(worst)}, holds at confidence "
            f"{_g(st.confidence)}). This is exactly where sampling alone would call the cell safe.")
    reasons = {(c["i"], c["j"]): c for c in doc["cells"]}
    undecided_rows = []
    for (i, j) in und:
        c = reasons[(i, j)]
        uf, smp = c["unsafe_fraction"], c["samples"]
        undecided_rows.append({"i": i, "j": j, "reason": c["reason"],
                               "samples": f"{smp['unsafe']} unsafe, {smp['undecided']} undecided of {smp['n']}",
                               "fraction": _fraction_text(uf["estimate"], uf["lower"], uf["upper"])})
    mc_missed = []
    if montecarlo is not None and "montecarlo-overlay" in infos:
        mc_missed = [_cell(c) for c in infos["montecarlo-overlay"]["missed"]]
    title = f"vfexact verification report: {sc.name}" if sc.name else "vfexact verification report"
    stats_rows = [(f"<code>{_e(k)}</code>", _e(v)) for k, v in sorted(doc["statistics"].items())]
    env = jinja2.Environment(loader=jinja2.PackageLoader("vfexact", "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    template = env.get_template("report.html.j2")
    return template.render(
        title=title, css=Markup(_css()), verdict=verdict_sentence(counts), counts=counts,
        scenario={"name": sc.name, "file": Path(scenario_path).name if scenario_path is not None else None,
                  "file_sha256": file_sha, "nx": sc.nx, "ny": sc.ny, "d": exact_text(sc.d), "r": exact_text(sc.r),
                  "tie": sc.tie.value, "outside": sc.outside.value},
        date=report_date(date), version=__version__, command=command_text(command_line),
        labels_in_cells=sc.nx <= FIG.CELL_LABEL_MAX and sc.ny <= FIG.CELL_LABEL_MAX, label_max=FIG.CELL_LABEL_MAX,
        figures=figs, mc_missed=mc_missed, no_montecarlo=montecarlo is None,
        model_html=Markup(_model_section(sc)), guarantee_html=Markup(_guarantee_section(result, montecarlo)),
        inputs_html=Markup(_inputs_section(result, scenario_path, montecarlo, json_path)),
        settings_html=Markup(_settings_section(result)),
        software_html=Markup(_kv([(_e(n), f"<code>{_e(v)}</code>") for n, v in software_versions()],
                                 id="software-table")),
        unsafe_rows=unsafe_rows, zero_fraction=zero_text, undecided_rows=undecided_rows,
        safe_cells=[_cell(c) for c in safe], stats_html=Markup(_kv(stats_rows, id="statistics-table")),
        measure_zero_policy=doc["measure_zero_policy"],
    )


# ---------------------------------------------------------------------------
# writing it
# ---------------------------------------------------------------------------


def write_report(result, out_dir, scenario_path=None, montecarlo=None, *, json_path=None,
                 progress: Callable[[str, int, int], None] | None = None,
                 witness_cap: int = FIG.WITNESS_CAP, tube_cell: tuple[int, int] | None = None,
                 border_count: int = 4, command_line: Sequence[str] | str | None = None, date=None,
                 pdf: bool = False) -> Path:
    """Write ``out_dir/report.html`` and ``out_dir/figures/*.svg|png``; return the path of ``report.html``.

    ``scenario_path``: the scenario file, listed with its SHA-256 (only its
    name is written, never the directory).  ``montecarlo``: a
    :class:`~vfexact.montecarlo.MonteCarloResult` of the same scenario for
    the overlay figure and for choosing the witnesses shown first (without
    it the overlay is left out).  ``json_path``: the ``report.json`` written
    alongside, listed with its SHA-256.  ``command_line``: the command that
    made the report (``sys.argv`` from the command line; shown at the top).
    ``date``: the report's date (default :func:`report_date`).  ``pdf``: also
    print the page to ``out_dir/report.pdf`` with headless Chromium
    (:func:`vfexact.pdf.html_to_pdf`; an :class:`~vfexact.errors.InputError`
    if Chromium is missing).  ``progress(stage, done, total)`` is called as
    the figures are drawn.
    """
    from .verify import VerifyResult

    if not isinstance(result, VerifyResult):
        raise InputError(f"write_report needs a VerifyResult, got {type(result).__name__}")
    sc = result.scenario
    if montecarlo is not None and ((montecarlo.nx, montecarlo.ny) != (sc.nx, sc.ny)
                                   or montecarlo.scenario_name != sc.name):
        raise InputError(f"the Monte Carlo run is of another scenario ({montecarlo.scenario_name!r}, "
                         f"{montecarlo.nx} x {montecarlo.ny}) than the verification ({sc.name!r}, {sc.nx} x {sc.ny})")
    if isinstance(witness_cap, bool) or not isinstance(witness_cap, int) or witness_cap < 1:
        raise InputError(f"witness_cap must be a positive integer, got {witness_cap!r}")
    day = report_date(date)
    if pdf:
        from .pdf import find_chromium

        find_chromium()  # fail before the figures are drawn
    out = Path(out_dir)
    fig_dir = out / "figures"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output directory {str(fig_dir)!r}: {exc.strerror}") from None
    # each job draws a figure and says what it shows: (Figure, info)
    jobs: list[tuple[str, Callable[[], tuple]]] = [
        ("safety-map", lambda: FIG.draw_safety_map(result)),
        ("border-sets", lambda: CELLFIG.draw_border_sets(result, border_count)),
        ("witnesses", lambda: FIG.draw_witness_map(result, witness_cap, montecarlo)),
    ]
    if montecarlo is not None:
        jobs.append(("montecarlo-overlay", lambda: FIG.draw_montecarlo_overlay(result, montecarlo, witness_cap)))
    jobs.append(("heading-slices", lambda: CELLFIG.draw_heading_slices(result, tube_cell)))
    figures: dict[str, FIG.Rendered] = {}
    for k, (stem, job) in enumerate(jobs):
        if progress:
            progress("figures", k, len(jobs))
        fig = FIG.render(*job())
        figures[stem] = fig
        (fig_dir / f"{stem}.svg").write_bytes(fig.svg)
        (fig_dir / f"{stem}.png").write_bytes(fig.png)
    if progress:
        progress("figures", len(jobs), len(jobs))
    # figures left from an earlier run (with Monte Carlo, or of an older version) do not belong to this report
    stale = list(_OLD_FILES) + ([] if montecarlo is not None else ["montecarlo-overlay.svg", "montecarlo-overlay.png"])
    for name in stale:
        p = fig_dir / name
        if p.exists():
            p.unlink()
    text = render_html(result, figures, scenario_path=scenario_path, montecarlo=montecarlo, json_path=json_path,
                       command_line=command_line, date=day)
    path = out / "report.html"
    path.write_text(text, encoding="utf-8", newline="\n")
    if pdf:
        from .pdf import html_to_pdf

        html_to_pdf(path, out / "report.pdf")
    return path
