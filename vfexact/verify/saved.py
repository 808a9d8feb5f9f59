"""A finished verification saved to a file and loaded back (``DIR/verification.npz``).

``vfexact verify --out DIR`` writes ``DIR/verification.npz`` beside ``report.json``;
``compare-raster``, ``compare-mc`` and ``raster --from-exact`` read it back with ``--from DIR``
instead of verifying the scenario again (docs/api.md, "Saving and reusing a verification").

The file (format ``vfexact.verification/1``) is a NumPy ``.npz`` archive read without pickles:

* ``meta``: one JSON text: the format, the canonical scenario and its SHA-256, the settings,
  the statistics, whether the outer sets were checked inductive, where the run stopped, and per
  free cell its verdict, reason, samples, unsafe fraction and witness start;
* ``outer2``, ``inner2`` (``nb x s_boxes x heading_boxes``), ``outer1``, ``inner1``
  (``nb x 2 x line_boxes``): the outer and inner border sets, booleans, directed border ``bid``
  numbered as :class:`~vfexact.verify.layout.Layout` numbers them;
* ``proved``: the free cells the box proof proved safe.

Loading rebuilds the layout from the scenario and the settings, puts the sets back, and
simulates every witness again at 50 digits from its saved start (the trajectory is not stored;
a confirmed witness that no longer reaches the obstacle is an error, so a damaged file cannot
carry an unconfirmed "unsafe").  Nothing is propagated again.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import asdict, fields
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..budget import BudgetStop
from ..errors import InputError
from ..scenario import Scenario, exact_text, loads_scenario
from .layout import Layout
from .propagation import Propagator
from .result import CellReport, VerifyResult, _sha256_scenario as _sha256
from .settings import VerifySettings
from .witnesses import Witness
from .workers import _simulate_jobs

__all__ = ["FORMAT", "FILE_NAME", "save_verification", "load_verification"]

FORMAT = "vfexact.verification/1"
#: the file's name in a ``vfexact verify --out`` directory
FILE_NAME = "verification.npz"
_ARRAYS = ("outer2", "inner2", "outer1", "inner1", "proved")


def save_verification(result: VerifyResult, path) -> Path:
    """Write ``result`` to ``path`` (a ``.npz`` file of format ``vfexact.verification/1``); returns the path."""
    if not isinstance(result, VerifyResult):
        raise InputError(f"save_verification needs a vfexact.verify.VerifyResult, got {type(result).__name__}")
    P = result._P
    cells = []
    for (i, j), rep in sorted(result._cells.items()):
        est, lo, hi = rep.unsafe_fraction
        w = rep.witness
        cells.append({
            "cell": [i, j], "status": rep.status, "reason": rep.reason, "samples": rep.samples,
            "unsafe_fraction": [est if math.isfinite(est) else None, lo, hi],
            "witness": None if w is None else {
                "x": w.x, "y": w.y, "theta": w.theta, "on_border": w.on_border, "confirmed": bool(w.confirmed),
                "theta_deg_exact": exact_text(Fraction(w.theta_deg_exact)) if w.theta_deg_exact is not None else None,
            },
        })
    meta = {
        "format": FORMAT,
        "scenario": json.loads(result.scenario.to_json()),
        "scenario_sha256": _sha256(result.scenario),
        "settings": asdict(result.settings),
        "stats": result.stats,
        "inductive": bool(result.inductive),
        "stopped": result.stopped.to_dict() if result.stopped is not None else None,
        "cells": cells,
    }
    path = Path(path)
    with path.open("wb") as f:
        np.savez_compressed(f, meta=np.array(json.dumps(meta, sort_keys=True, allow_nan=False)),
                            outer2=P.S2o, inner2=P.S2i, outer1=P.S1o, inner1=P.S1i, proved=P.proved)
    return path


def _fail(path: Path, what: str) -> InputError:
    return InputError(f"{path}: not a verification of format {FORMAT} ({what})")


def load_verification(path, scenario: Scenario | None = None) -> VerifyResult:
    """The :class:`VerifyResult` saved in ``path`` (a file, or a ``vfexact verify --out`` directory).

    With ``scenario``, the saved verification must be of that scenario (the same canonical
    scenario, compared by SHA-256), else :class:`InputError`.  Every witness is simulated again
    at 50 digits from its saved start and must reach the obstacle."""
    path = Path(path)
    if path.is_dir():
        path = path / FILE_NAME
    if not path.is_file():
        raise InputError(f"{path}: no such file (vfexact verify --out DIR writes DIR/{FILE_NAME})")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("meta",) + _ARRAYS if k not in z.files]
            if missing:
                raise _fail(path, f"missing {', '.join(missing)}")
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in _ARRAYS}
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as e:
        raise _fail(path, f"unreadable: {e}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise _fail(path, f"format {got!r}")
    try:
        sc = loads_scenario(json.dumps(meta["scenario"]), source=f"{path} (the verified scenario)")
        known = {f.name for f in fields(VerifySettings)}
        st = VerifySettings(**{k: v for k, v in meta["settings"].items() if k in known})
    except (KeyError, TypeError) as e:
        raise _fail(path, f"bad scenario or settings: {e}") from None
    if _sha256(sc) != meta.get("scenario_sha256"):
        raise _fail(path, "the scenario does not match its SHA-256")
    if scenario is not None and _sha256(scenario) != _sha256(sc):
        raise InputError(f"{path} is a verification of another scenario ({sc.name!r}, SHA-256 "
                         f"{_sha256(sc)[:12]}…), not of the one given ({scenario.name!r}, SHA-256 "
                         f"{_sha256(scenario)[:12]}…); verify it again or give the matching scenario")
    L = Layout(sc, st)
    P = Propagator(L)
    expect = {"outer2": P.S2o.shape, "inner2": P.S2i.shape, "outer1": P.S1o.shape, "inner1": P.S1i.shape,
              "proved": P.proved.shape}
    for k, shape in expect.items():
        a = arrays[k]
        if a.dtype != bool or a.shape != shape:
            raise _fail(path, f"{k} is {a.dtype} {a.shape}, expected bool {shape}")
    P.load_sets(arrays["outer2"], arrays["outer1"], arrays["inner2"], arrays["inner1"], arrays["proved"])
    cells = _cells(path, sc, meta.get("cells"))
    res = VerifyResult(sc, st, L, P, cells, dict(meta.get("stats") or {}), bool(meta.get("inductive")))
    stop = meta.get("stopped")
    res.stopped = BudgetStop(**stop) if stop else None
    return res


def _cells(path: Path, sc: Scenario, rows) -> dict:
    from ..sim import Outcome

    if not isinstance(rows, list):
        raise _fail(path, "no cells")
    free = set(sc.free_cells())
    out = {}
    for row in rows:
        try:
            cell = (int(row["cell"][0]), int(row["cell"][1]))
            est, lo, hi = row["unsafe_fraction"]
            w = row["witness"]
            status, reason, samples = row["status"], row["reason"], row["samples"]
        except (KeyError, TypeError, ValueError) as e:
            raise _fail(path, f"bad cell entry: {e}") from None
        if cell not in free or status not in ("unsafe", "safe", "undecided"):
            raise _fail(path, f"bad cell entry for {cell}")
        witness = None
        if w is not None:
            exact = Fraction(w["theta_deg_exact"]) if w["theta_deg_exact"] is not None else None
            (traj,) = _simulate_jobs(sc, [(None, w["x"], w["y"], w["theta"], exact, w["on_border"])])
            confirmed = traj.outcome is Outcome.OBSTACLE
            if bool(w.get("confirmed", True)) and not confirmed:
                raise _fail(path, f"the witness of cell {cell} does not reach the obstacle ({traj.reason})")
            witness = Witness(cell, float(w["x"]), float(w["y"]), float(w["theta"]), traj, confirmed, exact,
                              w["on_border"])
        if status == "unsafe" and (witness is None or not witness.confirmed):
            raise _fail(path, f"cell {cell} is unsafe without a witness")
        out[cell] = CellReport(cell, status, reason, (math.nan if est is None else est, lo, hi), samples, witness)
    if set(out) != free:
        raise _fail(path, f"{len(free - set(out))} free cells missing")
    return out
