"""The ``vfexact`` command line, one module per subcommand.

* ``vfexact simulate SCENARIO --x X --y Y --theta-deg DEG``: one trajectory
  (:mod:`.simulate`);
* ``vfexact montecarlo SCENARIO --samples N --seed S``: the Monte Carlo
  baseline (:mod:`.montecarlo`);
* ``vfexact verify SCENARIO --out DIR``: the exact verifier and its report
  (:mod:`.verify`);
* ``vfexact raster``, ``compare-raster``, ``compare-mc``: the baselines and
  their comparison with the verifier (:mod:`.raster`,
  :mod:`.compare_raster`, :mod:`.compare_mc`);
* ``vfexact plan``: a scenario from no-fly zones (:mod:`.plan`);
* ``vfexact export DIR --geojson FILE``: a report as GeoJSON
  (:mod:`.export`).

:mod:`.args` holds what they share (argument types, exit codes, error
handling, the progress options), :mod:`.text` the text maps and tables,
:mod:`.main` the parser and :func:`main`.  Exit status: 0 when the command
ran (whatever it found), 2 on bad input, with one message on standard error
and no traceback.  The modules only parse arguments, call the library and
write reports; no library module imports this package.
"""

from .main import build_parser, main
from .text import map_rows, render_map

__all__ = ["main", "build_parser", "render_map", "map_rows"]
