"""Check the verifier on one hostile map against the reference simulator.

:func:`check_map` builds map ``seed`` (:mod:`.generate`), loads it with the
project's loader from its JSON text, runs ``vfexact.verify.verify`` and
``VerifyResult.classify`` on the map's starts, and compares:

* every start classified "safe" whose trajectory reaches the obstacle, and
  every start classified "unsafe" whose every continuation ends safe (exit,
  goal or loop), is a **contradiction**.  The simulator runs in float64 first
  (it repeats a run at 60 digits by itself wherever float64 cannot decide);
  every disagreement is re-run at 50 digits, which then decides.  A simulator
  that runs out of steps (``budget``) decides nothing; "undecided" verdicts
  are counted, not checked;
* every start that reaches the obstacle (at 50 digits) lying in the closed
  square of a free cell reported "safe" is a contradiction of the cell verdict;
* every unsafe cell must have a confirmed witness inside it whose trajectory
  the 50-digit simulator confirms (else a **witness** failure);
* an exception from the loader, ``verify`` or ``classify`` is a **crash**; a
  verification (verify + classify) over :data:`MAX_SECONDS` of CPU time (it
  runs in one process, so on an idle machine that is its wall time; CPU time
  keeps the budget meaningful on a shared one) or a process over
  :data:`MAX_MB` of resident memory is a **budget** failure;
* a contradiction where the simulator is provably wrong (in exact arithmetic
  the start lies in no cell it claims to touch, or not in the cell it starts
  it in), and a start in the map that the float64 simulator refuses, are
  reported as **simulator** failures instead: the reference must be fixed.

:func:`check_map_isolated` runs :func:`check_map` in a fresh Python process
(``python -m hostile.check --child SEED N``), which enforces the budgets with
a watchdog; its peak memory is the child's own ``VmHWM`` (:mod:`hostile.peak` says why not ``wait4``).  :func:`run_cli` runs
``vfexact verify MAP --out DIR`` in a subprocess and reports a nonzero exit
or a traceback as a **cli** failure.

Reproduce one map: ``python -m hostile.check SEED`` from ``tests/``, or take
the scenario JSON and the start from a failure's message.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path

from . import peak
from .generate import Start, generate_map, generate_starts, map_features, scenario_json

MAX_SECONDS = 60.0  #: budget of one verification (verify + classify) of a map of <= 64 cells, in CPU seconds
MAX_MB = 500.0  #: budget of the peak resident memory of the process running it
#: verifier settings: coarse boxes keep every map fast; soundness does not depend on them
SETTINGS = dict(s_boxes=12, heading_boxes=12, line_boxes=48, samples_per_cell=16, max_crossings=100)
SIM_STEPS = 1_000  #: cell passages the simulator follows before it answers "budget"
SAFE_OUTCOMES = ("exit", "goal", "loop")


@dataclass
class Problem:
    """One failure of the tier, with what is needed to reproduce it."""

    kind: str  # contradiction | cell | witness | crash | budget | cli | simulator (a fault of the reference)
    seed: int
    scenario: str  # JSON text
    detail: str
    start: tuple[float, float, float] | None = None
    start_kind: str | None = None
    verifier: str | None = None
    simulator: str | None = None

    def message(self) -> str:
        lines = [f"[{self.kind}] map seed {self.seed}: {self.detail}"]
        if self.start is not None:
            x, y, th = self.start
            lines.append(f"  start (x, y, theta) = ({x!r}, {y!r}, {th!r})  [{self.start_kind}]")
        if self.verifier is not None or self.simulator is not None:
            lines.append(f"  verifier: {self.verifier}; simulator: {self.simulator}")
        lines.append(f"  scenario: {self.scenario}")
        lines.append(f"  settings: VerifySettings(**{SETTINGS!r})")
        return "\n".join(lines)


@dataclass
class MapReport:
    """Counts and problems of one map."""

    seed: int
    name: str
    features: dict[str, str]
    cells: int = 0
    free_cells: int = 0
    starts: int = 0
    verdicts: dict[str, int] = field(default_factory=dict)  # safe / unsafe / undecided
    cell_status: dict[str, int] = field(default_factory=dict)
    sim_outcomes: dict[str, int] = field(default_factory=dict)
    sim_escalated: int = 0  # float64 runs the simulator repeated at 60 digits by itself
    sim_rechecked: int = 0  # runs re-done at 50 digits (disagreements, accusations of safe cells)
    sim_overruled: int = 0  # disagreements the 50-digit run resolved in the verifier's favour
    witnesses_checked: int = 0
    seconds_verify: float = 0.0  # CPU seconds (the run is one process: on an idle machine, also wall seconds)
    seconds_classify: float = 0.0
    wall_seconds_run: float = 0.0
    seconds_check: float = 0.0
    peak_mb: float = 0.0
    problems: list[Problem] = field(default_factory=list)

    @property
    def seconds_run(self) -> float:
        return self.seconds_verify + self.seconds_classify


def _bump(counts: dict[str, int], key: str, by: int = 1) -> None:
    counts[key] = counts.get(key, 0) + by


def _contradicts(verdict: str, outcome: str) -> bool:
    return (verdict == "safe" and outcome == "obstacle") or (verdict == "unsafe" and outcome in SAFE_OUTCOMES)


def _closed_cells(sc, x: float, y: float) -> list[tuple[int, int]]:
    """The free cells whose closed squares contain the exact point (x, y)."""
    d = sc.d
    fx, fy = Fraction(x), Fraction(y)
    i, j = math.floor(fx / d), math.floor(fy / d)
    ci = [i - 1, i] if fx == i * d else [i]
    cj = [j - 1, j] if fy == j * d else [j]
    return [(a, b) for a in ci for b in cj if sc.in_map(a, b) and sc.heading(a, b) is not None]


def _simulator_misplaced(sc, x: float, y: float, reason: str) -> str | None:
    """Why the simulator's "the start point touches ..." is wrong, if it is (decided on exact fractions)."""
    from vfexact.scenario import CellKind, Outside

    import re

    named = re.search(r"cell \((-?\d+), (-?\d+)\)", reason)
    if "at the start" in reason and named:  # "entered ... cell (i, j) at the start": is the start in (i, j)?
        claimed = (int(named.group(1)), int(named.group(2)))
        d = sc.d
        fx, fy = Fraction(x), Fraction(y)
        if claimed[0] * d <= fx <= (claimed[0] + 1) * d and claimed[1] * d <= fy <= (claimed[1] + 1) * d:
            return None
        return f"exactly, the start does not lie in cell {claimed}, which the simulator starts it in"
    if not reason.startswith("the start point touches"):
        return None
    d = sc.d
    fx, fy = Fraction(x), Fraction(y)
    i, j = math.floor(fx / d), math.floor(fy / d)
    ci = [i - 1, i] if fx == i * d else [i]
    cj = [j - 1, j] if fy == j * d else [j]
    for a in ci:
        for b in cj:
            if sc.in_map(a, b) and sc.kind(a, b) is CellKind.OBSTACLE:
                return None
            if not sc.in_map(a, b) and sc.outside is Outside.OBSTACLE:
                return None
    cells = [(a, b) for a in ci for b in cj]
    return f"exactly, the start lies in the closed cell(s) {cells} only, none of them an obstacle or the geofence"


def _peak_mb() -> float:
    """Peak resident memory of this process (VmHWM), in MB."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _rss_mb() -> float:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # pragma: no cover - not Linux
        return 0.0


def check_map(seed: int, n_starts: int, on_verified=None) -> MapReport:
    """Run the verifier on hostile map ``seed`` with about ``n_starts`` starts and check it (module docstring).

    ``on_verified()``, if given, is called when verify and classify are done (the watchdog's cue).
    """
    from vfexact import InputError, Outcome, simulate
    from vfexact.scenario import loads_scenario
    from vfexact.verify import VerifySettings, verify
    import numpy as np

    doc = generate_map(seed)
    text = scenario_json(doc)
    rep = MapReport(seed, doc["name"], map_features(doc))

    def problem(kind, detail, **kw):
        rep.problems.append(Problem(kind, seed, text, detail, **kw))

    try:
        sc = loads_scenario(text, source=doc["name"])
    except Exception as exc:  # the generator must only write valid scenarios
        problem("crash", f"the loader refused a generated scenario: {exc}")
        return rep
    rep.cells, rep.free_cells = sc.nx * sc.ny, len(sc.free_cells())
    starts: list[Start] = generate_starts(doc, seed, n_starts)
    rep.starts = len(starts)
    pts = np.array([(s.x, s.y, s.theta) for s in starts], dtype=float)
    t0, w0 = time.process_time(), time.perf_counter()
    stage = "verify"
    try:
        res = verify(sc, VerifySettings(**SETTINGS), workers=1)
        rep.seconds_verify = time.process_time() - t0
        stage = "classify"
        t1 = time.process_time()
        verdicts = res.classify(pts, workers=1)
        rep.seconds_classify = time.process_time() - t1
        rep.wall_seconds_run = time.perf_counter() - w0
    except Exception:
        problem("crash", f"{stage} raised:\n{traceback.format_exc()}")
        return rep
    finally:
        rep.peak_mb = _peak_mb()
        if on_verified is not None:
            on_verified()
    t2 = time.process_time()
    status = {c: res.cell_status(*c) for c in sc.free_cells()}
    for v in status.values():
        _bump(rep.cell_status, v)

    def sim(s: Start, digits=None):
        try:
            return simulate(sc, s.x, s.y, s.theta, digits=digits, max_steps=SIM_STEPS)
        except InputError as exc:  # the start lies in its closed free cell exactly (generate_starts)
            if digits is None:
                problem("simulator", f"the float64 simulator refused a start in the map: {exc}",
                        start=(s.x, s.y, s.theta), start_kind=s.kind)
                return simulate(sc, s.x, s.y, s.theta, digits=50, max_steps=SIM_STEPS)
            raise

    for s, v in zip(starts, verdicts):
        v = str(v)
        _bump(rep.verdicts, v)
        r = sim(s)
        if "escalated" in r.events:
            rep.sim_escalated += 1
        outcome = r.outcome.value
        truth = None  # the 50-digit outcome, where one was needed
        if _contradicts(v, outcome):
            rep.sim_rechecked += 1
            r50 = sim(s, 50)
            truth = r50.outcome.value
            if _contradicts(v, truth):
                fault = _simulator_misplaced(sc, s.x, s.y, r50.reason)
                detail = f"verdict {v!r} contradicted by the simulator"
                if fault:
                    detail += f" -- but the simulator is wrong here: {fault}"
                problem("simulator" if fault else "contradiction", detail, start=(s.x, s.y, s.theta),
                        start_kind=s.kind, verifier=v,
                        simulator=f"{truth} at 50 digits (outcomes {sorted(o.value for o in r50.outcomes)}), "
                                  f"{outcome} in float64; {r50.reason}")
            else:
                rep.sim_overruled += 1
            outcome = truth
        _bump(rep.sim_outcomes, outcome)
        if outcome == "obstacle":
            safe_cells = [c for c in _closed_cells(sc, s.x, s.y) if status[c] == "safe"]
            if safe_cells:
                rep.sim_rechecked += 1
                r50 = sim(s, 50)
                if r50.outcome.value == "obstacle":
                    fault = _simulator_misplaced(sc, s.x, s.y, r50.reason)
                    detail = f"cell(s) {safe_cells} reported safe contain a start that reaches the obstacle"
                    if fault:
                        detail += f" -- but the simulator is wrong here: {fault}"
                    problem("simulator" if fault else "cell", detail, start=(s.x, s.y, s.theta), start_kind=s.kind,
                            verifier=f"{v} (cell safe)", simulator=f"obstacle at 50 digits; {r50.reason}")
    for c, st in status.items():
        if st != "unsafe":
            continue
        w = res.witness(*c)
        rep.witnesses_checked += 1
        if w is None or not w.confirmed:
            problem("witness", f"unsafe cell {c} has no confirmed witness")
            continue
        if _closed_cells(sc, w.x, w.y).count(tuple(c)) == 0:
            problem("witness", f"witness of cell {c} at ({w.x!r}, {w.y!r}) lies outside the cell")
        if w.theta_deg_exact is not None:
            r = simulate(sc, w.x, w.y, theta_deg=w.theta_deg_exact, digits=50, max_steps=SIM_STEPS)
        else:
            r = simulate(sc, w.x, w.y, w.theta, digits=50, max_steps=SIM_STEPS)
        if r.outcome is not Outcome.OBSTACLE:
            problem("witness", f"witness of unsafe cell {c} does not reach the obstacle at 50 digits",
                    start=(w.x, w.y, w.theta), start_kind=f"witness (exact heading {w.theta_deg_exact})",
                    verifier="unsafe", simulator=f"{r.outcome.value}; {r.reason}")
    rep.seconds_check = time.process_time() - t2
    if rep.seconds_run > MAX_SECONDS:
        problem("budget", f"verify + classify took {rep.seconds_run:.1f} CPU s (budget {MAX_SECONDS:.0f} s)")
    if rep.peak_mb > MAX_MB:
        problem("budget", f"peak memory {rep.peak_mb:.0f} MB (budget {MAX_MB:.0f} MB)")
    return rep


# -- one map in its own process ------------------------------------------------------------------


def _child(seed: int, n_starts: int) -> int:
    """In a fresh process: check one map under a watchdog; print the MapReport as one line of JSON."""
    done = threading.Event()
    lock = threading.Lock()  # one report is printed, by the watchdog or by the check
    t0 = time.process_time()

    def emit(rep: MapReport) -> None:
        sys.stdout.write("\n" + json.dumps(asdict(rep)) + "\n")
        sys.stdout.flush()

    def watchdog():
        while not done.wait(0.05):
            elapsed, rss = time.process_time() - t0, _rss_mb()
            if elapsed > MAX_SECONDS or rss > MAX_MB:
                lock.acquire()
                doc = generate_map(seed)
                what = f"{elapsed:.1f} CPU s" if elapsed > MAX_SECONDS else f"{rss:.0f} MB resident"
                rep = MapReport(seed, doc["name"], map_features(doc), seconds_verify=elapsed, peak_mb=_peak_mb())
                rep.problems.append(Problem("budget", seed, scenario_json(doc),
                                            f"verify + classify stopped at {what} (budget {MAX_SECONDS:.0f} s, "
                                            f"{MAX_MB:.0f} MB)"))
                emit(rep)
                os._exit(0)

    threading.Thread(target=watchdog, daemon=True).start()
    try:
        rep = check_map(seed, n_starts, on_verified=done.set)
    except Exception:  # pragma: no cover - a bug of the tier itself
        doc = generate_map(seed)
        rep = MapReport(seed, doc["name"], map_features(doc))
        rep.problems.append(Problem("crash", seed, scenario_json(doc), f"the check raised:\n{traceback.format_exc()}"))
    done.set()
    with lock:
        emit(rep)
    return 0


def _from_dict(d: dict) -> MapReport:
    d = dict(d)
    probs = [Problem(**p) for p in d.pop("problems")]
    return MapReport(**d, problems=probs)


def _run_limited(cmd: list[str], timeout: float, cwd: str | None = None):
    """Run ``cmd``, killed after ``timeout`` wall seconds: (exit code, stdout, stderr, rusage, killed)."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        p = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=_env_for_vfexact(), cwd=cwd)
        killed = threading.Event()

        def kill():
            killed.set()
            p.kill()

        timer = threading.Timer(timeout, kill)
        timer.start()
        try:
            _, status, usage = os.wait4(p.pid, 0)
        finally:
            timer.cancel()
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return (p.returncode, out.read().decode("utf-8", "replace"), err.read().decode("utf-8", "replace"),
                usage, killed.is_set())


def check_map_isolated(seed: int, n_starts: int, timeout: float = 1200.0) -> MapReport:
    """:func:`check_map` in a fresh process (``python -m hostile.check --child``): the budgets are enforced by a
    watchdog there, and the peak memory is the process's own (its ``VmHWM``, :mod:`hostile.peak`)."""
    here = str(Path(__file__).resolve().parent.parent)
    code, out, err, usage, killed = _run_limited(
        [sys.executable, "-m", "hostile.check", "--child", str(seed), str(n_starts)], timeout, cwd=here)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if lines and not killed:
        rep = _from_dict(json.loads(lines[-1]))  # peak_mb: the child's own VmHWM (hostile.peak says why)
        if rep.peak_mb > MAX_MB and not any(p.kind == "budget" for p in rep.problems):
            rep.problems.append(Problem("budget", seed, scenario_json(generate_map(seed)),
                                        f"peak memory {rep.peak_mb:.0f} MB (budget {MAX_MB:.0f} MB)"))
        return rep
    doc = generate_map(seed)
    rep = MapReport(seed, doc["name"], map_features(doc))
    if killed:
        rep.problems.append(Problem("budget", seed, scenario_json(doc),
                                    f"the map's check did not finish within {timeout:.0f} s"))
    else:
        rep.problems.append(Problem("crash", seed, scenario_json(doc),
                                    f"the checking process died (exit code {code}):\n{err[-3000:]}"))
    return rep


# -- the command line ------------------------------------------------------------------------


def _env_for_vfexact() -> dict[str, str]:
    """The environment for a ``python -m vfexact`` child that imports the vfexact this process imported."""
    import vfexact

    repo = str(Path(vfexact.__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([repo] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def run_cli(seed: int, workdir: str | os.PathLike[str], timeout: float = 300.0) -> tuple[list[Problem], float, float]:
    """``vfexact verify MAP --out DIR`` on map ``seed``: (problems, CPU seconds, peak MB of the process)."""
    doc = generate_map(seed)
    text = scenario_json(doc)
    work = Path(workdir)
    path = work / f"hostile-{seed}.json"
    path.write_text(text, encoding="utf-8")
    here = str(Path(__file__).resolve().parent.parent)
    cmd = [sys.executable, "-m", "hostile.peak", "vfexact", "verify", str(path), "--out",
           str(work / f"out-{seed}"),
           "--tol", "0.125", "--samples", "16", "--mc-samples", "20", "--quiet", "--workers", "1"]
    t0 = time.perf_counter()
    code, _, stderr, usage, killed = _run_limited(cmd, timeout, cwd=here)
    wall, mb = time.perf_counter() - t0, peak.parse(stderr) or 0.0
    seconds = usage.ru_utime + usage.ru_stime  # CPU seconds of the process (one worker)
    problems = []
    if killed:
        problems.append(Problem("budget", seed, text, f"`vfexact verify` killed after {wall:.0f} s"))
    elif code != 0 or "Traceback" in stderr:
        problems.append(Problem("cli", seed, text, f"`vfexact verify` exited {code}:\n{stderr[-3000:]}"))
    if seconds > MAX_SECONDS:
        problems.append(Problem("budget", seed, text, f"`vfexact verify` took {seconds:.1f} CPU s"))
    if mb > MAX_MB:
        problems.append(Problem("budget", seed, text, f"`vfexact verify` peaked at {mb:.0f} MB"))
    return problems, seconds, mb


def main(argv: list[str] | None = None) -> int:
    """``python -m hostile.check SEED [N_STARTS]``: check one map in this process and print its report."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        return _child(int(argv[1]), int(argv[2]))
    seed = int(argv[0])
    n = int(argv[1]) if len(argv) > 1 else 500
    rep = check_map(seed, n)
    summary = {k: v for k, v in asdict(rep).items() if k != "problems"}
    print(json.dumps(summary, indent=1))
    for p in rep.problems:
        print(p.message())
    return 1 if rep.problems else 0


if __name__ == "__main__":
    sys.exit(main())
