"""The figure functions as a scientific-Python API: matplotlib Figures, ``ax=`` / ``axes=``, and ``render``.

``vfexact.figures`` (maps) and ``vfexact.figures_cell`` (borders, one cell)
return Figures or draw into the caller's axes; ``render`` turns a Figure into
the SVG and PNG that ``report.html`` embeds, and the report's files are
exactly what the public functions draw.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib as mpl
import pytest
from matplotlib.figure import Figure

from vfexact import InputError, VerifySettings, load_scenario
from vfexact import figures as FIG
from vfexact import figures_cell as CELLFIG
from vfexact.montecarlo import montecarlo
from vfexact.palette import OKABE_ITO
from vfexact.report import write_report
from vfexact.verify import verify

FAST = VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=128, samples_per_cell=32)

# unsafe, safe and undecided cells, an obstacle and a goal (the scenario of tests/test_report.py)
SMALL = Path(__file__).resolve().parent / "data" / "mixed-small.json"

# the verdict colour of each SVG shape id cell-STATUS-... / box-STATUS-... (as tests/test_report_browser.py reads it)
_SHAPE = re.compile(r'<g id="(?:cell|box)-(unsafe|safe|undecided)-[^"]*">\s*<path [^>]*?style="fill: (#[0-9a-f]{6})')
_EXPECTED = {"unsafe": OKABE_ITO["vermillion"], "safe": OKABE_ITO["bluish_green"], "undecided": OKABE_ITO["yellow"]}


@pytest.fixture(scope="module")
def small():
    sc = load_scenario(SMALL)
    res = verify(sc, FAST)
    assert res.unsafe_cells()
    return res, montecarlo(sc, samples_per_cell=20, seed=1)


def _calls(res, mc):
    """(name, draw(**kw) -> Figure, draw_NAME(**kw) -> (Figure, info)) of every map figure."""
    return [
        ("safety_map", lambda **kw: FIG.safety_map(res, **kw), lambda **kw: FIG.draw_safety_map(res, **kw)),
        ("witness_map", lambda **kw: FIG.witness_map(res, mc=mc, **kw), lambda **kw: FIG.draw_witness_map(res, mc=mc, **kw)),
        ("montecarlo_overlay", lambda **kw: FIG.montecarlo_overlay(res, mc, **kw),
         lambda **kw: FIG.draw_montecarlo_overlay(res, mc, **kw)),
    ]


def _colours(svg: bytes) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for status, fill in _SHAPE.findall(svg.decode("utf-8")):
        out.setdefault(status, set()).add(fill)
    return out


def test_every_figure_function_returns_a_matplotlib_figure(small):
    res, mc = small
    figs = [f() for _, f, _ in _calls(res, mc)] + [CELLFIG.border_sets(res), CELLFIG.heading_slices(res)]
    for fig in figs:
        assert isinstance(fig, Figure)
        assert fig.axes
        assert type(fig.canvas).__name__ == "FigureCanvasAgg"
    # the draw_* twins give the same kind of figure and what it shows
    fig, info = FIG.draw_safety_map(res)
    assert isinstance(fig, Figure) and info["counts"]["unsafe"] == len(res.unsafe_cells())
    fig, info = CELLFIG.draw_heading_slices(res)
    assert isinstance(fig, Figure) and info["cell"] == CELLFIG.choose_tube_cell(res)


def test_ax_draws_the_map_into_the_given_axes(small):
    res, mc = small
    for name, draw, _ in _calls(res, mc):
        fig = Figure(figsize=(12, 6))
        left, right = fig.subplots(1, 2)
        got = draw(ax=right)
        assert got is fig, name
        assert len(right.patches) > 0, name            # the cells
        assert not left.patches and not left.lines, name  # nothing lands elsewhere
        assert right.get_title(), name
        assert any(c.startswith("cell-") for c in (p.get_gid() or "" for p in right.patches)), name
    fig = Figure()
    ax = fig.add_subplot(1, 1, 1)
    FIG.witness_map(res, ax=ax)
    assert len(ax.lines) > 0                            # the witness trajectories
    with pytest.raises(InputError, match="ax must be a matplotlib Axes"):
        FIG.safety_map(res, ax=fig)


def test_axes_draw_the_panels_into_the_given_axes(small):
    res, _ = small
    n = CELLFIG.border_panels(res)
    assert n == len(CELLFIG.choose_borders(res)) >= 1
    fig = Figure(figsize=(10, 4 * n))
    panels = list(fig.subplots(n, 1, squeeze=False).ravel())
    assert CELLFIG.border_sets(res, axes=panels) is fig
    for ax in panels:
        assert len(ax.patches) > 0 and ax.get_title()
    assert not fig.legends                              # the caller's figure keeps its own legends

    fig = Figure(figsize=(12, 6))
    grid = fig.subplots(2, 4)                           # an array of axes is fine
    assert CELLFIG.heading_slices(res, axes=grid) is fig
    for ax in grid.ravel():
        assert len(ax.patches) > 0 and ax.get_title().startswith("θ = ")
    assert not fig.legends and fig.get_suptitle() == ""
    assert [ax.get_xlabel() for ax in grid.ravel()] == [""] * 4 + ["x (m)"] * 4
    assert [ax.get_ylabel() for ax in grid.ravel()] == ["y (m)", "", "", ""] * 2


def test_a_wrong_number_of_axes_is_refused(small):
    res, _ = small
    fig = Figure()
    three = [fig.add_subplot(1, 3, k + 1) for k in range(3)]
    with pytest.raises(InputError, match="heading_slices draws 8 panels here, so axes must hold 8 Axes, got 3"):
        CELLFIG.heading_slices(res, axes=three)
    n = CELLFIG.border_panels(res)
    with pytest.raises(InputError, match=f"border_sets draws {n} panel"):
        CELLFIG.border_sets(res, axes=[fig.add_subplot(1, 1, 1)] * (n + 1))
    with pytest.raises(InputError, match="axes must hold matplotlib Axes"):
        CELLFIG.heading_slices(res, axes=["not an axes"] * 8)
    with pytest.raises(InputError, match="sequence of matplotlib Axes"):
        CELLFIG.heading_slices(res, axes=3)


def test_a_figure_renders_to_svg_in_the_palettes_verdict_colours(small):
    res, mc = small
    assert {k: FIG.PALETTE[k] for k in _EXPECTED} == _EXPECTED
    drawn = {name: draw() for name, draw, _ in _calls(res, mc)}
    drawn["border_sets"] = CELLFIG.border_sets(res)
    drawn["heading_slices"] = CELLFIG.heading_slices(res)
    fig = Figure(figsize=(7, 7))
    drawn["safety_map into ax"] = FIG.safety_map(res, ax=fig.add_subplot(1, 1, 1))
    for name, fig in drawn.items():
        r = FIG.render(fig)
        assert r.svg.lstrip().startswith(b"<?xml") and FIG.png_size(r.png)[0] > 0 and r.info == {}
        colours = _colours(r.svg)
        assert "unsafe" in colours, name
        for status, fills in colours.items():
            assert fills == {_EXPECTED[status]}, (name, status, fills)
    with pytest.raises(InputError, match="needs a matplotlib Figure"):
        FIG.render(b"<svg/>")


def test_the_reports_files_are_the_rendered_public_figures(small, tmp_path):
    res, mc = small
    write_report(res, tmp_path, montecarlo=mc, date="2026-01-02")
    public = {
        "safety-map": FIG.safety_map(res),
        "border-sets": CELLFIG.border_sets(res),
        "witnesses": FIG.witness_map(res, mc=mc),
        "montecarlo-overlay": FIG.montecarlo_overlay(res, mc),
        "heading-slices": CELLFIG.heading_slices(res),
    }
    for stem, fig in public.items():
        r = FIG.render(fig)
        assert (tmp_path / "figures" / f"{stem}.svg").read_bytes() == r.svg, stem
        assert (tmp_path / "figures" / f"{stem}.png").read_bytes() == r.png, stem


def test_the_users_matplotlib_settings_neither_leak_in_nor_are_changed(small):
    res, _ = small
    plain = FIG.render(FIG.safety_map(res)).svg
    with mpl.rc_context({"font.size": 20, "axes.facecolor": "#ff00ff", "lines.linewidth": 7}):
        other = FIG.render(FIG.safety_map(res)).svg
        assert mpl.rcParams["font.size"] == 20 and mpl.rcParams["axes.facecolor"] == "#ff00ff"
    assert other == plain
