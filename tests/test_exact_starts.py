"""Starts whose heading is exactly an exact value: 0.0 radians is 0 degrees exactly.

In a cell commanding 180 degrees, heading 0.0 is a tie; commanding 0 it flies straight. The
verifier must decide these starts with the tie rule exactly (an OR of both turns under "both"),
interior and on borders, and never call safe what the reference simulator says reaches the
obstacle, nor unsafe what it says does not.
"""

from __future__ import annotations

import json

import pytest

from vfexact.scenario import loads_scenario
from vfexact.sim import Outcome, simulate
from vfexact.verify import VerifySettings, verify

MAPS = {
    # the obstacle row above: the left turn of the tie (centre 4 m north) crosses into it
    "row": [["#", "#", "#"], [0, 180, 0]],
    "pillar": [[0, "#", 0], [0, 180, 0]],
    "two-ties": [["#", "#", "#"], [90, 180, 270], [0, 180, 0]],
}

STARTS = [
    (10.0, 5.0, 0.0),  # on the border x = 10 into the 180-degree cell: a tie at the start
    (15.0, 5.0, 0.0),  # interior, tie
    (12.0, 3.0, 0.0),  # interior, tie, off-centre
    (5.0, 5.0, 0.0),  # interior of a 0-degree cell: straight
    (20.0, 5.0, 0.0),  # on the border x = 20 out of the 180-degree cell into a 0-degree one
    (0.5, 5.0, 0.0),
]


def _scenario(rows, tie: str):
    return loads_scenario(json.dumps({"vfexact": 1, "name": "t", "cell_size": 10, "turn_radius": 4, "tie": tie,
                                      "outside": "exit", "rows": rows}))


@pytest.mark.parametrize("tie", ["both", "left", "right"])
@pytest.mark.parametrize("name", sorted(MAPS))
def test_exact_zero_heading_starts_agree_with_the_simulator(name, tie):
    sc = _scenario(MAPS[name], tie)
    res = verify(sc, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=0))
    verdicts = res.classify(STARTS)
    decided = 0
    for start, verdict in zip(STARTS, verdicts):
        truth = simulate(sc, *start, digits=50).outcome
        if verdict == "safe":
            assert truth is not Outcome.OBSTACLE, (name, tie, start)
        elif verdict == "unsafe":
            assert truth is Outcome.OBSTACLE, (name, tie, start)
        decided += verdict != "undecided"
    # these starts are not measure-zero cases: the exact heading decides all of them
    assert decided == len(STARTS), (name, tie, list(verdicts))


def test_a_tie_at_the_start_is_an_or_of_both_turns():
    # one obstacle north of a cell commanding 180: from heading 0.0 the left turn of the tie reaches it
    sc = _scenario([["#"], [180]], "both")
    res = verify(sc, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=0))
    assert list(res.classify([(5.0, 5.0, 0.0), (2.0, 5.0, 0.0)])) == ["unsafe", "unsafe"]
    assert simulate(sc, 5.0, 5.0, 0.0).outcome is Outcome.OBSTACLE
    # under "right" only the right turn happens: it swings south, away from the obstacle, and leaves
    sc_r = _scenario([["#"], [180]], "right")
    res_r = verify(sc_r, VerifySettings(s_boxes=16, heading_boxes=16, line_boxes=64, samples_per_cell=0))
    assert simulate(sc_r, 5.0, 5.0, 0.0).outcome is Outcome.EXIT
    assert list(res_r.classify([(5.0, 5.0, 0.0)])) == ["safe"]


# a vortex map with 30-digit commands; at heading 0.0 the cell (1, 7) commanding 300.79 degrees turns
# right by 59.2 degrees (not a tie): one start leaves the map across E, one reaches the obstacle (1, 5)
VORTEX = ('{"vfexact": 1, "name": "vortex-d30", "cell_size": 1, "turn_radius": 0.53, "tie": "right", '
          '"outside": "exit", "rows": [[0, 300.788490109220446896620373652533], '
          '[235.246321878941788690599819442229, 260.600032922261413908936819764817], '
          '[194.435103948649845848755199063330, "#"], [188.044041068923444820114156786309, 180], '
          '[185.563061561844168232466596845267, 202.205641056076836840865678198509], '
          '[184.249573966637829436628112056273, 197.297461089797097621917383977704], '
          '[183.437260007332315391461072217447, 194.129438587241475373168170494415], '
          '[182.885441984904481230868946158920, 191.927879947427331889414546723479]]}')


def test_heading_zero_without_a_tie_turns_by_its_error():
    sc = loads_scenario(VORTEX)
    res = verify(sc, VerifySettings(s_boxes=12, heading_boxes=12, line_boxes=48, samples_per_cell=0))
    starts = [(1.1564373877055822, 7.999999999999, 0.0), (1.000000000001, 7.955463339906728, -0.0)]
    truth = [simulate(sc, *p, digits=50).outcome for p in starts]
    assert truth == [Outcome.EXIT, Outcome.OBSTACLE]
    assert list(res.classify(starts)) == ["safe", "unsafe"]
