"""Commands with so many decimal places that their common denominator exceeds 64-bit integers: the
vectorised engine compares exact headings with Python integers instead, and agrees with the
reference simulator."""

from __future__ import annotations

import numpy as np

from vfexact.montecarlo import cell_samples, montecarlo
from vfexact.scenario import loads_scenario
from vfexact.sim import simulate
from vfexact.vecsim import CODES, cell_tables, run

# 30 decimal places; 210.000...0 + 180 meets 30 exactly (a tie from a completed turn)
TEXT = ('{"vfexact":1,"name":"dec30","cell_size":10,"turn_radius":4,"tie":"both","outside":"exit","rows":'
        '[["#",90,"#"],[0,90.000000000000000000000000000001,180],'
        '[30, 270.123456789012345678901234567891, 210.000000000000000000000000000000]]}')


def test_many_decimals_use_python_integers_and_agree_with_the_simulator():
    sc = loads_scenario(TEXT)
    tb = cell_tables(sc)
    assert tb.exact_arithmetic == "python-int"
    n = 120
    cells = sc.free_cells()
    pts = np.concatenate([cell_samples(sc, i, j, n, 3) for (i, j) in cells])
    ij = np.repeat(np.array(cells), n, axis=0)
    codes = run(sc, ij[:, 0], ij[:, 1], pts[:, 0], pts[:, 1], pts[:, 2], tables=tb)
    for p, c in zip(pts, codes):
        assert CODES[c] is simulate(sc, *p).outcome, p
    mc = montecarlo(sc, 20, 0)
    assert mc.exact_arithmetic == "python-int"
    assert mc.to_dict()["exact_arithmetic"] == "python-int"


def test_few_decimals_keep_64_bit_integers():
    sc = loads_scenario(TEXT.replace("000000000000000000000000000001", "5").replace(
        "123456789012345678901234567891", "25"))
    assert cell_tables(sc).exact_arithmetic == "int64"
