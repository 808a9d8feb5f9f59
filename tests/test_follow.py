"""Following configurations: circles carried across cells, and cycle leaves that inherit "unsafe".

The points in ``tests/data/follow_points.json`` are configurations of two random scenarios of the
deep tier (``random_scenario`` from the generator seed) that ``classify`` once left undecided:

- ``circling``: the aircraft turns right for ever on one circle through a dozen cells (the
  50-digit simulator reports a loop).  Recomputed crossing by crossing, the product enclosures grew
  about a thousandfold per lap and never closed a cycle; with the circle's centre carried from cell to
  cell they stay tight, the lap closes, and the configuration is proved safe.
- ``merging``: a turn that may end exactly on a border gives two candidates (turn completed, on the
  exact-heading line; not completed, with a numeric heading) that continue into the same state.  The
  second was closed as a cycle leaf inside the first and counted "safe", which made the AND node
  undecided although the first is proved unsafe.  A cycle leaf now inherits a proved "unsafe".

The expected verdicts come from the 50-digit reference simulator, not from the verifier.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vfexact import Outcome, simulate
from vfexact.fields import random_scenario
from vfexact.verify import VerifySettings, _circle_within, _Tree, _SAFE, _UNSAFE, _UNDECIDED, verify

DATA = json.loads((Path(__file__).parent / "data" / "follow_points.json").read_text())


def _scenario(case):
    c = DATA[case]
    return random_scenario(np.random.default_rng(c["generator_seed"]), min_size=6, max_size=12, kinds=(c["kind"],))


@pytest.mark.parametrize("case, verdict, outcome", [("circling", "safe", Outcome.LOOP),
                                                    ("merging", "unsafe", Outcome.OBSTACLE)])
def test_formerly_undecided_configurations_are_decided(case, verdict, outcome):
    sc = _scenario(case)
    pts = np.asarray(DATA[case]["points"])
    for p in pts:
        assert simulate(sc, *p, digits=50).outcome is outcome
    res = verify(sc, VerifySettings(samples_per_cell=16))
    assert list(res.classify(pts)) == [verdict] * len(pts)


def test_circle_knowledge_must_cover_the_recorded_node():
    """A branch closes a cycle inside a recorded node only if its circle knowledge is at least the
    node's: the node's subtree was followed under its centre enclosure."""
    none = (-1, np.nan, np.nan, np.nan, np.nan)
    rec = (1, 0.0, 1.0, 5.0, 6.0)
    assert _circle_within(none, none) and _circle_within(rec, none)
    assert not _circle_within(none, rec)
    assert _circle_within((1, 0.2, 0.8, 5.1, 5.9), rec)
    assert not _circle_within((0, 0.2, 0.8, 5.1, 5.9), rec)  # the other turn: another circle
    assert not _circle_within((1, -0.1, 0.8, 5.1, 5.9), rec)


def test_cycle_leaf_inherits_unsafe_only_from_its_reference():
    # root 0: AND of leaf 1 (proved unsafe) and leaf 2 (a cycle leaf inside node 1)
    t = _Tree(1)
    a, b = t.split(0, 1, 2)
    t.value[a] = _UNSAFE
    t.value[b] = _SAFE
    assert t.evaluate(0) == _UNDECIDED  # as a plain "safe" leaf, the AND disagrees
    t.refs[0] = [(b, a)]
    assert t.evaluate(0) == _UNSAFE
    # a cycle leaf whose reference is safe stays safe; the root is safe only if everything is
    t2 = _Tree(1)
    a, b = t2.split(0, 1, 2)
    t2.value[a] = _SAFE
    t2.value[b] = _SAFE
    t2.refs[0] = [(b, a)]
    assert t2.evaluate(0) == _SAFE
    # a reference left undecided gives the leaf nothing
    t3 = _Tree(1)
    a, b = t3.split(0, 1, 2)
    t3.value[b] = _SAFE
    t3.refs[0] = [(b, a)]
    assert t3.evaluate(0) == _UNDECIDED
