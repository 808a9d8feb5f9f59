"""A finished verification saved (``verification.npz``) and reused: ``load_verification``, ``--from DIR``."""

from __future__ import annotations

import contextlib
import io
import json
import zipfile

import numpy as np
import pytest

import vfexact as vf
from vfexact import cli
from vfexact.errors import InputError
from vfexact.fields import smooth
from vfexact.verify import VerifySettings, load_verification, save_verification, verify
from vfexact.verify.saved import FILE_NAME, FORMAT

SMALL = VerifySettings(s_boxes=12, heading_boxes=12, line_boxes=48, samples_per_cell=32)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A 6 x 5 field with unsafe, safe and (at this resolution) possibly undecided cells, verified and saved."""
    sc = smooth(6, 5, seed=1, r=4, obstacle_fraction=0.1, outside="exit")
    res = verify(sc, SMALL)
    path = save_verification(res, tmp_path_factory.mktemp("saved") / FILE_NAME)
    return sc, res, path


def _rewrite(path, out, **changes):
    """A copy of the archive ``path`` at ``out`` with arrays replaced and ``meta`` edited by ``changes["meta"]``."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    edit = changes.pop("meta", None)
    if edit is not None:
        edit(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    arrays.update(changes)
    np.savez_compressed(out, **arrays)
    return out


def test_a_loaded_verification_answers_as_the_run_did(saved):
    sc, res, path = saved
    assert res.unsafe_cells() and res.safe_cells() and res.undecided_cells()
    back = load_verification(path, sc)
    assert back.to_dict() == res.to_dict()
    assert back.inductive == res.inductive and back.stopped is None
    np.testing.assert_array_equal(back.verdicts(), res.verdicts())
    pts = np.random.default_rng(1).uniform([0, 0, -np.pi], [float(sc.d) * sc.nx, float(sc.d) * sc.ny, np.pi],
                                           (1500, 3))
    assert back.classify(pts).tolist() == res.classify(pts).tolist()
    for (i, j) in sc.free_cells()[:6]:
        for side in "WESN":
            a, b = res.border_set(i, j, side), back.border_set(i, j, side)
            np.testing.assert_array_equal(a.outer2, b.outer2)
            np.testing.assert_array_equal(a.inner2, b.inner2)
            assert a.area() == b.area()
    confs = [((i, j, "S"), float(sc.d) * f, t, None) for (i, j) in sc.free_cells()[:8]
             for f, t in ((0.3, 60.0), (0.7, 120.0))]
    assert back.classify_border(confs) == res.classify_border(confs)
    for (i, j) in res.unsafe_cells():
        w = back.witness(i, j)
        assert w.confirmed and w.trajectory.unsafe
        assert (w.x, w.y, w.theta) == (res.witness(i, j).x, res.witness(i, j).y, res.witness(i, j).theta)


def test_a_directory_is_read_as_its_verification_file(saved, tmp_path):
    sc, res, path = saved
    (tmp_path / FILE_NAME).write_bytes(path.read_bytes())
    assert load_verification(tmp_path).to_dict() == res.to_dict()


def test_a_verification_of_another_scenario_is_refused(saved):
    sc, res, path = saved
    other = vf.load_scenario("examples/corridor.json")
    with pytest.raises(InputError, match="another scenario"):
        load_verification(path, other)


def test_bad_files_are_refused_with_the_file_named(saved, tmp_path):
    sc, res, path = saved
    with pytest.raises(InputError, match="no such file"):
        load_verification(tmp_path / "missing.npz")
    text = tmp_path / "text.npz"
    text.write_text("not an archive")
    with pytest.raises(InputError, match="text.npz.*unreadable"):
        load_verification(text)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(path.read_bytes()[:200])
    with pytest.raises(InputError, match="cut.npz"):
        load_verification(cut)
    with zipfile.ZipFile(tmp_path / "nometa.npz", "w") as z:
        z.writestr("outer2.npy", b"")
    with pytest.raises(InputError, match="missing meta"):
        load_verification(tmp_path / "nometa.npz")
    old = _rewrite(path, tmp_path / "old.npz", meta=lambda m: m.update(format="vfexact.verification/0"))
    with pytest.raises(InputError, match="format 'vfexact.verification/0'"):
        load_verification(old)
    with np.load(path) as z:
        o2 = z["outer2"]
    shape = _rewrite(path, tmp_path / "shape.npz", outer2=o2[:, :-1])
    with pytest.raises(InputError, match="outer2"):
        load_verification(shape)
    edited = _rewrite(path, tmp_path / "edited.npz", meta=lambda m: m["scenario"].update(turn_radius=m["scenario"]["turn_radius"] + 1))
    with pytest.raises(InputError, match="SHA-256"):
        load_verification(edited)


def test_a_witness_that_misses_the_obstacle_is_refused(saved, tmp_path):
    sc, res, path = saved
    unsafe = set(res.unsafe_cells())
    safe = res.safe_cells()[0]

    def move(meta):
        for c in meta["cells"]:
            if tuple(c["cell"]) in unsafe and c["witness"]["theta_deg_exact"] is None:
                # the start moved into a proved-safe cell: no longer a witness of anything
                c["witness"].update(x=(safe[0] + 0.5) * float(sc.d), y=(safe[1] + 0.5) * float(sc.d))
                return
        raise AssertionError("no witness off the exact-heading lines")

    moved = _rewrite(path, tmp_path / "moved.npz", meta=move)
    with pytest.raises(InputError, match="does not reach the obstacle"):
        load_verification(moved)


def test_format_is_documented():
    text = open("docs/api.md", encoding="utf-8").read()
    assert FORMAT in text and "--from DIR" in text


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def verified_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    rc, out, err = _run(["verify", "tests/data/handsolved/corridor-exit.json", "--out", str(d / "v"), "--quiet",
                         "--no-html"])
    assert rc == 0, err
    assert (d / "v" / FILE_NAME).is_file() and f"--from {d / 'v'}" in out
    return d


def test_commands_from_a_saved_verification_give_what_a_new_one_gives(verified_dir):
    d = verified_dir
    sc = "tests/data/handsolved/corridor-exit.json"
    assert _run(["raster", sc, "--out", str(d / "r.npz"), "--ds", "1", "--dtheta", "10", "--quiet"])[0] == 0
    for argv in (["compare-raster", sc, str(d / "r.npz"), "--json", "--quiet"],
                 ["compare-mc", sc, "--samples", "5", "--refine", "0", "--json", "--quiet"]):
        rc_new, new, _ = _run(argv + (["--out", str(d / "mc-new")] if argv[0] == "compare-mc" else []))
        rc_old, old, err = _run(argv + ["--from", str(d / "v")]
                                + (["--out", str(d / "mc-old")] if argv[0] == "compare-mc" else []))
        assert rc_new == rc_old == 0, err
        assert json.loads(new) == json.loads(old)
    for name, extra in (("exact-new.npz", ["--from-exact"]), ("exact-old.npz", ["--from", str(d / "v")])):
        rc, _, err = _run(["raster", sc, "--out", str(d / name), "--ds", "1", "--dtheta", "10", "--quiet"] + extra)
        assert rc == 0, err
    with np.load(d / "exact-new.npz") as a, np.load(d / "exact-old.npz") as b:
        assert a.files == b.files
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k])


def test_commands_refuse_a_saved_verification_of_another_scenario(verified_dir):
    d = verified_dir
    rc, out, err = _run(["compare-mc", "examples/corridor.json", "--from", str(d / "v"), "--quiet",
                         "--out", str(d / "mc")])
    assert rc == 2 and "another scenario" in err and err.count("\n") == 1
    rc, out, err = _run(["raster", "tests/data/handsolved/corridor-exit.json", "--out", str(d / "x.npz"),
                         "--from", str(d / "nowhere"), "--quiet"])
    assert rc == 2 and "no such file" in err
    rc, out, err = _run(["compare-mc", "tests/data/handsolved/corridor-exit.json", "--from", str(d / "v"),
                         "--tol", "0.1", "--quiet", "--out", str(d / "mc")])
    assert rc == 2 and "--tol" in err
