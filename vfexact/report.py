"""The human-readable verification report: ``report.html`` and its PNG figures.

:func:`write_report` writes, into one directory,

* ``report.html``: a single self-contained file (every figure embedded as a
  ``data:`` URI, the style sheet inline; no scripts, no fonts, no network) that
  opens from disk in any browser;
* ``figures/*.png``: the same figures as separate files
  (:mod:`vfexact.figures`).

The report has the figures (safety map, border sets, witness trajectories,
the Monte Carlo overlay when a :class:`~vfexact.montecarlo.MonteCarloResult`
is given, and a 3-D view of one cell's backward reachable tube) and a
certification section: the model and its assumptions, the inputs with their
SHA-256, the settings, the box sizes and the undecided band, the software
versions, every unsafe cell with its witness, the undecided and safe cells,
and what is and is not guaranteed.  ``docs/report.md`` describes it.

The output is deterministic: the same result (same scenario, settings and
software versions) gives byte-identical files.  No times, dates, host names
or absolute paths are written.
"""

from __future__ import annotations

import base64
import hashlib
import html
import math
import platform
from dataclasses import asdict
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

from . import __version__
from . import figures as FIG
from .errors import InputError
from .scenario import exact_text

__all__ = ["write_report", "render_html", "software_versions", "FIGURE_FILES"]

#: The figures of the report, in order: (file name, title).
FIGURE_FILES = (
    ("safety-map.png", "Safety map"),
    ("border-sets.png", "Border sets in (s, θ)"),
    ("witnesses.png", "Witness trajectories"),
    ("montecarlo-overlay.png", "Monte Carlo against the exact verdicts"),
    ("tube-3d.png", "Backward reachable tube of one cell (3-D)"),
)


# ---------------------------------------------------------------------------
# software versions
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


def _table(headers: list[str], rows: list[list[str]], *, id: str | None = None, cls: str = "data",
           row_attrs: list[str] | None = None) -> str:
    """A table; ``headers`` and ``rows`` are already HTML (escape before)."""
    ident = f' id="{_e(id)}"' if id else ""
    head = "".join(f"<th>{h}</th>" for h in headers)
    body = []
    for k, row in enumerate(rows):
        attrs = row_attrs[k] if row_attrs else ""
        body.append(f"<tr{attrs}>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    return (f'<table{ident} class="{cls}">\n<thead><tr>{head}</tr></thead>\n<tbody>\n'
            + "\n".join(body) + ("\n" if body else "") + "</tbody>\n</table>")


def _kv(rows: list[tuple[str, str]], id: str | None = None) -> str:
    """A two-column table of (label, value), both already HTML."""
    ident = f' id="{_e(id)}"' if id else ""
    body = "\n".join(f"<tr><th scope=\"row\">{k}</th><td>{v}</td></tr>" for k, v in rows)
    return f'<table{ident} class="kv">\n<tbody>\n{body}\n</tbody>\n</table>'


def _cell_list(cells: list[tuple[int, int]]) -> str:
    if not cells:
        return "<p class=\"muted\">none</p>"
    return "<p class=\"cells\">" + _e(", ".join(_cell(c) for c in cells)) + "</p>"


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


# ---------------------------------------------------------------------------
# the page
# ---------------------------------------------------------------------------

_CSS = """
:root { color-scheme: light; }
body { font-family: "DejaVu Sans", "Helvetica Neue", Arial, sans-serif; font-size: 15px; line-height: 1.45;
       color: #1d1d1d; background: #ffffff; margin: 0; }
main { max-width: 1100px; margin: 0 auto; padding: 1.2em 1.6em 3em; }
h1 { font-size: 1.6em; margin: 0.4em 0 0.2em; }
h2 { font-size: 1.3em; border-bottom: 2px solid #d8d8d8; padding-bottom: 0.2em; margin-top: 1.8em; }
h3 { font-size: 1.08em; margin-top: 1.4em; }
p.sub { color: #555555; margin-top: 0; }
nav { background: #f4f4f4; border: 1px solid #e0e0e0; padding: 0.5em 0.9em; border-radius: 4px; }
nav a { margin-right: 1.1em; color: #1f4e8c; text-decoration: none; white-space: nowrap; }
figure { margin: 1em 0 1.6em; }
figure img { max-width: 100%; height: auto; border: 1px solid #e3e3e3; }
figcaption { color: #333333; font-size: 0.93em; margin-top: 0.4em; max-width: 60em; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.92em; }
th, td { border: 1px solid #d4d4d4; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
thead th { background: #efefef; }
table.kv th { background: #f7f7f7; font-weight: 600; white-space: nowrap; }
table.data td { font-variant-numeric: tabular-nums; }
table.data td:first-child, table.data td:last-child { white-space: nowrap; }
.verdict { display: inline-block; padding: 0.05em 0.5em; border-radius: 3px; font-weight: 600; }
.unsafe { background: #e15759; color: #ffffff; }
.safe { background: #a8d89a; color: #1d1d1d; }
.undecided { background: #f1ce63; color: #1d1d1d; }
.muted { color: #666666; }
.cells { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.9em; word-spacing: 0.1em; }
code { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.92em; }
.box { border-left: 4px solid #1f4e8c; background: #f3f7fc; padding: 0.4em 1em; margin: 1em 0; }
.warn { border-left-color: #c77700; background: #fff7e8; }
.bad { border-left-color: #c00000; background: #fdeeee; }
ul.tight li { margin: 0.15em 0; }
"""


def _model_section(sc) -> str:
    tie = {"both": "either turn may happen, and a configuration is unsafe if either continuation is",
           "left": "the aircraft turns left", "right": "the aircraft turns right"}[sc.tie.value]
    outside = ("the map edge is a geofence: touching it is reaching restricted airspace"
               if sc.outside.value == "obstacle" else
               "leaving the map ends the analysis and counts as safe")
    return f"""
<h3 id="model">Model and assumptions</h3>
<p>Every verdict is about the system of <code>docs/model.md</code>, with the decisions of
<code>docs/model-decisions.md</code> where the model leaves room, and about no other system.</p>
<ul class="tight">
<li><b>World.</b> {sc.nx} × {sc.ny} square cells of side d = {_e(exact_text(sc.d))} m; cell (i, j) is the closed
square [i·d, (i+1)·d] × [j·d, (j+1)·d], i counting columns from the west, j rows from the south. A cell is free
(with a commanded heading), an obstacle (restricted airspace, a closed set) or a goal (absorbing, safe).
Outside the map: {_e(outside)}.</li>
<li><b>Vehicle and controller.</b> Configuration (x, y, θ), θ counter-clockwise from east; constant speed,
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
<li>The <b>figures</b> illustrate; the tables are the certificate. The 3-D tube is drawn from a grid of single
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
        rows.append(("scenario file SHA-256", f'<code id="scenario-sha256">{_e(digest)}</code>'))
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
                                    f"at most {mc.max_steps} cell passages each, {mc.trajectories} trajectories"))
    out = '<h3 id="inputs">Inputs</h3>\n' + _kv(rows, id="inputs-table")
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


def _software_section() -> str:
    rows = [(_e(n), f"<code>{_e(v)}</code>") for n, v in software_versions()]
    return ('<h3 id="software">Software</h3>\n' + _kv(rows, id="software-table")
            + "\n<p class=\"muted\">The same inputs and settings give the same report with these versions.</p>")


def _witness_heading(w) -> str:
    if w.theta_deg_exact is not None:
        text = exact_text(Fraction(w.theta_deg_exact))
        return f"{_e(text)} (exact)"
    return _e(_num((math.degrees(w.theta)) % 360.0, 6))


def _unsafe_table(result) -> str:
    rows, attrs = [], []
    for (i, j) in result.unsafe_cells():
        w = result.witness(i, j)
        est, lo, hi = result.unsafe_fraction(i, j)
        traj = w.trajectory if w is not None else None
        if w is None:  # pragma: no cover - an unsafe cell always has a witness
            rows.append([_e(_cell((i, j)))] + ["-"] * 9)
        else:
            rows.append([
                _e(_cell((i, j))),
                f"<code>{_e(repr(w.x))}</code>",
                f"<code>{_e(repr(w.y))}</code>",
                _witness_heading(w),
                f"<code>{_e(repr(w.theta))}</code>",
                _e(w.on_border or "inside"),
                "yes" if w.confirmed else "<b>no</b>",
                _e(traj.outcome.value if traj is not None else "n/a"),
                _e(str(len(traj.pieces)) if traj is not None else "0"),
                f"{_pct(est)} [{_pct(lo)}, {_pct(hi)}]",
            ])
        attrs.append(f' data-cell="{i},{j}"')
    headers = ["cell (i, j)", "witness x (m)", "witness y (m)", "θ (deg)", "θ (rad)", "on border",
               "confirmed at 50 digits", "outcome", "cell passages", "unsafe fraction (estimate [bounds])"]
    n = len(rows)
    return (f'<h3 id="unsafe">Unsafe cells ({n})</h3>\n'
            "<p>Every proved-unsafe cell with its witness. Re-run a witness with "
            "<code>vfexact.simulate(scenario, x, y, θ_rad, digits=50)</code>, or with "
            "<code>theta_deg=</code> the exact heading where it is marked exact.</p>\n"
            + _table(headers, rows, id="unsafe-cells", row_attrs=attrs))


def _undecided_table(result, doc_cells) -> str:
    rows, attrs = [], []
    reasons = {(c["i"], c["j"]): c for c in doc_cells}
    for (i, j) in result.undecided_cells():
        c = reasons[(i, j)]
        uf = c["unsafe_fraction"]
        smp = c["samples"]
        rows.append([
            _e(_cell((i, j))),
            _e(c["reason"]),
            _e(f"{smp['unsafe']} unsafe, {smp['undecided']} undecided of {smp['n']}"),
            f"{_pct(uf['estimate'])} [{_pct(uf['lower'])}, {_pct(uf['upper'])}]",
        ])
        attrs.append(f' data-cell="{i},{j}"')
    return (f'<h3 id="undecided">Undecided cells ({len(rows)})</h3>\n'
            "<p>Neither proved safe nor proved unsafe; never counted as safe.</p>\n"
            + _table(["cell (i, j)", "reason", "samples", "unsafe fraction (estimate [bounds])"], rows,
                     id="undecided-cells", row_attrs=attrs))


def _stats_section(doc) -> str:
    rows = [(f"<code>{_e(k)}</code>", _e(v)) for k, v in sorted(doc["statistics"].items())]
    return '<h3 id="statistics">Statistics</h3>\n' + _kv(rows, id="statistics-table")


def _figure_html(name: str, title: str, png: bytes, caption: str, img_id: str) -> str:
    w, h = FIG.png_size(png)
    return (f'<figure id="fig-{_e(img_id)}">\n'
            f'<img id="{_e(img_id)}" src="{_data_uri(png)}" width="{w}" height="{h}" alt="{_e(title)}">\n'
            f"<figcaption><b>{_e(title)}.</b> {caption} "
            f'<span class="muted">(also <code>figures/{_e(name)}</code>)</span></figcaption>\n</figure>')


def _captions(result, infos: dict, mc) -> dict[str, str]:
    sc = result.scenario
    caps: dict[str, str] = {}
    caps["safety-map.png"] = (
        "The verdict of every free cell: red proved unsafe (with a witness), green proved safe, dotted amber "
        "undecided (not safe). Dark cells are obstacles, G goal cells; the arrows are the commanded headings of "
        "the policy. " + ("The thick frame is the geofence (the map edge is unsafe)." if sc.outside.value == "obstacle"
                          else "The dashed frame is the map edge, where leaving is safe."))
    b = infos["border-sets.png"]["borders"]
    if b:
        listed = "; ".join(f"into cell {_cell(x['cell'])} across its {x['side']} side" for x in b)
        caps["border-sets.png"] = (
            "The certified enclosure of the backward reachable tube on a few directed borders, in border "
            "coordinates (s along the border in metres, θ the heading into the cell in degrees), like the "
            "paper's Figs. 11–13 and 16. Red boxes are the inner set (every configuration proved unsafe), amber "
            "boxes the rest of the outer set (the undecided band), white proved safe. The horizontal lines are the "
            "exact-heading lines (the command of the cell behind, and the reflection of the command ahead), kept "
            "as 1-D sets: dark red segments inner, brown band, dotted safe. Shown: " + _e(listed) + ". Chosen as "
            "the largest outer sets near obstacles and the sets covering closest to half of their border.")
    else:
        caps["border-sets.png"] = "Every outer set is empty: no configuration on any border reaches the obstacle (proved)."
    wi = infos["witnesses.png"]
    shown = len(wi["shown"])
    cap_text = (f"All {shown} are shown." if shown == wi["unsafe"]
                else f"{shown} of {wi['unsafe']} are shown (at most {wi['cap']}, evenly spread over the list); "
                     "every witness is in the table of unsafe cells.")
    caps["witnesses.png"] = (
        "One witness per unsafe cell: the configuration (dot) and its trajectory to the obstacle (cross), from "
        "the 50-digit reference simulation. " + cap_text)
    if mc is not None:
        oi = infos["montecarlo-overlay.png"]
        n = oi["counts"]
        caps["montecarlo-overlay.png"] = (
            f"The paper's Fig. 23: Monte Carlo with {mc.samples_per_cell} uniform samples per free cell (seed "
            f"{mc.seed}) against the exact verdicts. Dark blue: proved unsafe and a sample found it; light blue "
            f"outlined in red: proved unsafe but missed by sampling ({n['missed']} cells), each with its witness "
            f"trajectory; yellow: a sample reached the obstacle where the verifier is undecided ({n['mc_only']}). "
            + (f"<b>{n['contradiction']} cells were sampled unsafe but proved safe: a contradiction.</b>"
               if n["contradiction"] else "No sampled-unsafe cell was proved safe."))
    ti = infos["tube-3d.png"]
    if ti.get("cell") is not None:
        i, j = ti["cell"]
        gx, gy, gt = ti["grid"]
        caps["tube-3d.png"] = (
            f"Cell {_cell((i, j))}, like the paper's Figs. 5 and 14: a {gx} × {gy} × {gt} grid of configurations "
            f"(x, y, θ) at the centres of equal boxes of the cell and of the heading circle (−180°, 180°), each "
            f"classified by the verifier and drawn as its box where it is unsafe (red, {ti['unsafe']} of "
            f"{ti['points']}) or undecided (amber, {ti['undecided']}). The black star is the cell's witness with its "
            "path through the cell. The cell is the unsafe cell whose estimated unsafe fraction is closest to 1/2.")
    return caps


def render_html(result, figures: dict[str, bytes], infos: dict[str, dict], *, scenario_path=None,
                montecarlo=None, json_path=None) -> str:
    """The text of ``report.html`` from the figures (name -> PNG bytes) and their infos."""
    sc = result.scenario
    doc = result.to_dict()
    unsafe, safe, und = result.unsafe_cells(), result.safe_cells(), result.undecided_cells()
    free = len(sc.free_cells())
    title = f"vfexact verification report: {sc.name}" if sc.name else "vfexact verification report"
    source = f"<code>{_e(Path(scenario_path).name)}</code>, " if scenario_path is not None else ""
    caps = _captions(result, infos, montecarlo)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
        "<main>",
        f"<h1>{_e(title)}</h1>",
        f'<p class="sub">{source}{sc.nx} × {sc.ny} cells, d = {_e(exact_text(sc.d))} m, '
        f"r = {_e(exact_text(sc.r))} m, tie = {_e(sc.tie.value)}, outside = {_e(sc.outside.value)}; "
        f"vfexact {_e(__version__)}</p>",
        '<nav><a href="#summary">Summary</a><a href="#figures">Figures</a>'
        '<a href="#certification">Certification</a><a href="#unsafe">Unsafe cells</a>'
        '<a href="#undecided">Undecided cells</a><a href="#safe">Safe cells</a></nav>',
        '<section id="summary">',
        "<h2>Summary</h2>",
        _kv([
            ('<span class="verdict unsafe">unsafe</span>',
             f'<span id="count-unsafe">{len(unsafe)}</span> of {free} free cells (proved, each with a confirmed witness)'),
            ('<span class="verdict safe">safe</span>',
             f'<span id="count-safe">{len(safe)}</span> of {free} free cells (proved)'),
            ('<span class="verdict undecided">undecided</span>',
             f'<span id="count-undecided">{len(und)}</span> of {free} free cells (neither proved; not safe)'),
        ], id="summary-table"),
    ]
    if und:
        parts.append('<p class="box warn">Undecided cells are not safe. A smaller tolerance '
                     "(<code>--tol</code>) may decide some of them.</p>")
    if not unsafe and not und:
        parts.append('<p class="box">Every free cell is proved safe.</p>')
    parts += ["</section>", '<section id="figures">', "<h2>Figures</h2>"]
    ids = {"safety-map.png": "safety-map", "border-sets.png": "border-sets", "witnesses.png": "witnesses",
           "montecarlo-overlay.png": "montecarlo-overlay", "tube-3d.png": "tube-3d"}
    for name, ftitle in FIGURE_FILES:
        if name not in figures:
            if name == "montecarlo-overlay.png":
                parts.append('<p class="muted" id="no-montecarlo">No Monte Carlo run was given, so the Monte Carlo '
                             "overlay is not drawn (<code>--mc-samples 0</code>).</p>")
            continue
        parts.append(_figure_html(name, ftitle, figures[name], caps[name], ids[name]))
    if montecarlo is not None:
        oi = infos["montecarlo-overlay.png"]
        missed = oi["missed"]
        parts.append(f'<h3 id="mc-missed-heading">Unsafe cells Monte Carlo missed ({len(missed)})</h3>')
        parts.append(_cell_list(missed))
    parts += ["</section>", '<section id="certification">', "<h2>Certification</h2>",
              _model_section(sc), _guarantee_section(result, montecarlo),
              _inputs_section(result, scenario_path, montecarlo, json_path),
              _settings_section(result), _software_section(),
              _unsafe_table(result), _undecided_table(result, doc["cells"]),
              f'<h3 id="safe">Safe cells ({len(safe)})</h3>', '<div id="safe-cells">', _cell_list(safe), "</div>",
              _stats_section(doc),
              f'<p class="muted">Measure-zero policy: {_e(doc["measure_zero_policy"])}.</p>',
              "</section>", "</main>", "</body>", "</html>"]
    return "\n".join(parts) + "\n"


# ---------------------------------------------------------------------------
# writing it
# ---------------------------------------------------------------------------


def write_report(result, out_dir, scenario_path=None, montecarlo=None, *, json_path=None,
                 progress: Callable[[str, int, int], None] | None = None,
                 witness_cap: int = FIG.WITNESS_CAP, tube_cell: tuple[int, int] | None = None,
                 border_count: int = 4) -> Path:
    """Write ``out_dir/report.html`` and ``out_dir/figures/*.png``; return the path of ``report.html``.

    ``scenario_path``: the scenario file, listed with its SHA-256 (only its
    name is written, never the directory).  ``montecarlo``: a
    :class:`~vfexact.montecarlo.MonteCarloResult` of the same scenario for
    the overlay figure (without it that figure is left out).  ``json_path``:
    the ``report.json`` written alongside, listed with its SHA-256.
    ``progress(stage, done, total)`` is called as the figures are drawn.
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
    out = Path(out_dir)
    fig_dir = out / "figures"
    try:
        fig_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output directory {str(fig_dir)!r}: {exc.strerror}") from None
    jobs: list[tuple[str, Callable[[], tuple[bytes, dict]]]] = [
        ("safety-map.png", lambda: FIG.safety_map(result)),
        ("border-sets.png", lambda: FIG.border_sets(result, border_count)),
        ("witnesses.png", lambda: FIG.witness_map(result, witness_cap)),
    ]
    if montecarlo is not None:
        jobs.append(("montecarlo-overlay.png", lambda: FIG.montecarlo_overlay(result, montecarlo, witness_cap)))
    jobs.append(("tube-3d.png", lambda: FIG.tube_3d(result, tube_cell)))
    figures: dict[str, bytes] = {}
    infos: dict[str, dict] = {}
    for k, (name, job) in enumerate(jobs):
        if progress:
            progress("figures", k, len(jobs))
        png, info = job()
        figures[name] = png
        infos[name] = info
        (fig_dir / name).write_bytes(png)
    if progress:
        progress("figures", len(jobs), len(jobs))
    # a figure left from an earlier run with Monte Carlo would not belong to this report
    if montecarlo is None:
        stale = fig_dir / "montecarlo-overlay.png"
        if stale.exists():
            stale.unlink()
    text = render_html(result, figures, infos, scenario_path=scenario_path, montecarlo=montecarlo,
                       json_path=json_path)
    path = out / "report.html"
    path.write_text(text, encoding="utf-8", newline="\n")
    return path
