"""Run every (scenario, method) pair, in worker processes, and collect one result per pair.

Work units: one per (scenario, method) for ``oneshot`` and ``trajectory`` scenarios (each loads
its own config, so no state is shared between methods); one per chunk of problems for
``random`` scenarios (the LP oracle is solved once per problem, then every method). With
``jobs > 1`` units run in a ``ProcessPoolExecutor`` (spawned workers), or, with a
:class:`~controller.compare.dask_exec.DaskExecutor`, as Dask tasks (the same :func:`run_unit`);
results are gathered as they complete and merged in
scenario and method order, random samples in problem order, and the QP backends' cached solver
objects (warm starts) are dropped before every unit and every random problem, so the output
does not depend on ``jobs`` or on which worker ran what. A progress bar goes to stderr.

Rows of a trajectory describe the executed motion: the raw method output
(``Controller.solve_raw``) is clipped into the cycle's box (non-finite: the box point nearest
0) and integrated, ``q += dt * qdot``; ``box_violation`` is always of the raw output.
"""

from __future__ import annotations

import json
import math
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any, TextIO

import numpy as np

from controller.compare import metrics as mt
from controller.compare import stream as st
from controller.compare.random_suite import (
    lp_optimal_scale,
    make_problem,
    min_norm_certificate,
)
from controller.compare.scenario import (
    MethodEntry,
    OneShotScenario,
    RandomScenario,
    Scenario,
    TrajectoryScenario,
    field_values,
    load_run_config,
)
from controller.compare.stream import summary_row
from controller.errors import InputError, RedctlError
from controller.methods import get_method
from controller.problem import Solution
from controller.qp import reset_backends
from controller.runtime import Controller, zero_command

#: errors of a method call that are recorded as an ``error`` sample (as the runtime falls back)
METHOD_ERRORS = (RedctlError, np.linalg.LinAlgError, ArithmeticError)
#: scale tolerance of "the method met the task unscaled" (min-norm certificate applies)
UNIT_SCALE_TOL = 1e-9


@dataclass
class PairResult:
    """The outcome of one (scenario, method) pair.

    Attributes:
        scenario, kind, file: the scenario's name, kind and file.
        label: the method entry's label (the row name); ``method``: its registry name.
        row: the flat columns of the results table (see :mod:`controller.compare.report`).
        series: arrays for the plots (:func:`controller.compare.metrics.series`, plus
            ``lp_scale`` for random suites).
        level_names, joint_names: for plot labels.
    """

    scenario: str
    kind: str
    file: str
    label: str
    method: str
    row: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)
    level_names: list[str] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)


@dataclass
class UnitOutput:
    """What a work unit sends back: per method label, its samples (and random-suite extras)."""

    samples: dict[str, list[mt.Sample]]
    level_names: list[str]
    joint_names: list[str]
    lp_scales: list[float] = field(default_factory=list)
    certificates: dict[str, list[bool | None]] = field(default_factory=dict)
    indices: list[int] = field(default_factory=list)
    timing: dict[str, list[float]] = field(default_factory=dict)
    #: random chunks: per method label whose call raised an unexpected error (not a
    #: :data:`METHOD_ERRORS` one), the error text with its traceback; that method's samples of
    #: the chunk are dropped, the other methods' kept
    failed: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Unit:
    """One work unit: a scenario and either one method entry or a chunk of random problems."""

    scenario: Scenario
    entry: MethodEntry | None = None
    indices: tuple[int, ...] = ()

    @property
    def label(self) -> str:
        """``scenario/method label``, or ``scenario[first..last]`` for random problems."""
        if self.entry is not None:
            return f"{self.scenario.name}/{self.entry.label}"
        return f"{self.scenario.name}[{self.indices[0]}..{self.indices[-1]}]"

    @property
    def where(self) -> str:
        """Scenario, method and chunk: ``sc/method`` or ``sc chunk k (problems a..b)``."""
        if self.entry is not None:
            return f"{self.scenario.name}/{self.entry.label}"
        return f"{self.scenario.name} {self.chunk_text}"

    @property
    def chunk_text(self) -> str:
        """``chunk k (problems a..b)`` of a random unit (k counts from 0)."""
        k = self.indices[0] // max(1, getattr(self.scenario, "chunk", 1))
        return f"chunk {k} (problems {self.indices[0]}..{self.indices[-1]})"


def units_of(scenario: Scenario) -> list[Unit]:
    """The work units of a scenario."""
    if isinstance(scenario, RandomScenario):
        idx = list(range(scenario.spec.count))
        return [Unit(scenario, None, tuple(idx[i:i + scenario.chunk]))
                for i in range(0, len(idx), scenario.chunk)]
    return [Unit(scenario, entry) for entry in scenario.methods]


# --- the config-based kinds ------------------------------------------------------------------


class _Refused:
    """Stands in for the controller of a method whose options were refused when it was built.

    Every solve evaluates the stack (so the error sample has its levels and box), then raises
    that error.
    """

    def __init__(self, stack: Any, error: BaseException) -> None:
        self.stack, self.error, self.last = stack, error, None

    def solve_raw(self, q: np.ndarray, *, qdot_prev: np.ndarray | None = None) -> Any:
        self.last = self.stack.evaluate(q, qdot_prev=qdot_prev)
        raise self.error


def _controller(cfg: Any, entry: MethodEntry) -> Any:

    weights = None
    if entry.name == cfg.method and cfg.stack.weights_spec is not None and "weights" not in entry.options:
        weights = "evaluated"
    try:
        return Controller(cfg.stack, entry.name, options=entry.options, weights=weights,
                          fallback=[f for f in cfg.fallback if f != entry.name],
                          fallback_options=cfg.fallback_options,
                          guard_tolerance=getattr(cfg, "guard_tolerance", 1e-9))
    except METHOD_ERRORS as exc:  # a bad option: the method is built (and refuses it) once
        return _Refused(cfg.stack, exc)


def _objective(stack: Any) -> float | None:
    if not stack.objectives:
        return None
    return float(sum(obj.value(stack.robot) for obj in stack.objectives))


def _tracking(stack: Any) -> list[float]:
    """Per level, the norm of its equality tasks' errors (desired minus current) [task units]."""
    out = []
    for _, tasks in stack.levels:
        errs = [np.asarray(t.error(stack.robot), float).reshape(-1) for t in tasks if t.kind == "equality"]
        out.append(float(np.linalg.norm(np.concatenate(errs))) if errs else float("nan"))
    return out


def _apply_targets(stack: Any, targets: dict[str, dict] | None) -> None:
    for task, fields in (targets or {}).items():
        stack.task(task).set_target(**fields)


def _solve(ctrl: Any, q: np.ndarray, qdot_prev: np.ndarray | None, *, t: float,
           qdot_applied: Callable[[np.ndarray, Any], np.ndarray] | None = None,
           track: bool = False) -> tuple[mt.Sample, np.ndarray]:
    """One raw solve at q -> (sample, applied command)."""
    t0 = time.perf_counter()
    try:
        sol = ctrl.solve_raw(q, qdot_prev=qdot_prev)
    except METHOD_ERRORS as exc:
        ev = ctrl.last
        if ev is None:
            raise
        zero = zero_command(ev.box)
        sample = mt.error_sample(ev.levels, ev.box, exc, t=t, solve_time=time.perf_counter() - t0,
                                 qdot=zero, objective=_objective(ctrl.stack),
                                 tracking=_tracking(ctrl.stack) if track else None)
        return sample, zero
    ev = sol.info["evaluated"]
    raw = np.asarray(sol.qdot, float)
    applied = raw if qdot_applied is None else qdot_applied(raw, ev.box)
    sample = mt.make_sample(ev.levels, ev.box, sol, t=t, qdot=applied,
                            objective=_objective(ctrl.stack),
                            tracking=_tracking(ctrl.stack) if track else None)
    return sample, applied


def reset_solver_caches() -> None:
    """Drop the QP backends' cached solver objects, and so their warm starts.

    Then a unit or a random problem does not depend on what the worker process solved before.
    """
    reset_backends()


def _clip(raw: np.ndarray, box: Any) -> np.ndarray:
    return mt.box_point_nearest(box, raw)


def run_oneshot(scenario: OneShotScenario, entry: MethodEntry) -> UnitOutput:
    """Run ``repeat`` raw solves at q0 with the config's (or scenario's) targets.

    The first one is the row, all of them give the timings.
    """
    cfg = load_run_config(scenario)
    _apply_targets(cfg.stack, scenario.targets)
    q0 = np.asarray(scenario.q0 if scenario.q0 is not None else cfg.q0, float)
    ctrl = _controller(cfg, entry)
    samples = [_solve(ctrl, q0, None, t=float(k))[0] for k in range(scenario.repeat)]
    return UnitOutput(samples={entry.label: samples[:1]}, level_names=cfg.stack.level_names,
                      joint_names=list(cfg.robot.joint_names),
                      timing={entry.label: [s.solve_time for s in samples]})


def run_trajectory(scenario: TrajectoryScenario, entry: MethodEntry) -> UnitOutput:
    """Integrate ``q += dt * clip(raw qdot)`` over the scenario's duration [s].

    The path's targets (position + feedforward velocity) are set at every cycle.
    """
    dt = scenario.dt
    cfg = load_run_config(scenario, dt=dt)
    dt = cfg.dt if dt is None else dt
    _apply_targets(cfg.stack, scenario.targets)
    q = np.asarray(scenario.q0 if scenario.q0 is not None else cfg.q0, float).copy()
    ctrl = _controller(cfg, entry)
    path = scenario.path
    task = cfg.stack.task(path.task) if path is not None else None
    steps = round(scenario.duration / dt)
    samples: list[mt.Sample] = []
    qdot_prev = np.zeros_like(q)  # the robot starts at rest
    for k in range(steps + 1):
        t = k * dt
        if path is not None:
            p, v = path.at(t, duration=scenario.duration)
            fields = {}
            if path.position_field is not None:
                fields[path.position_field] = field_values(task, path.position_field, p)
            if path.velocity_field is not None:
                fields[path.velocity_field] = field_values(task, path.velocity_field, v)
            task.set_target(**fields)
        sample, applied = _solve(ctrl, q, qdot_prev, t=t, qdot_applied=_clip, track=True)
        sample.q = q.copy()
        samples.append(sample)
        if k < steps:
            q = q + dt * applied
            qdot_prev = applied
    return UnitOutput(samples={entry.label: samples}, level_names=cfg.stack.level_names,
                      joint_names=list(cfg.robot.joint_names))


# --- the random kind --------------------------------------------------------------------------


def run_random_chunk(scenario: RandomScenario, indices: Sequence[int]) -> UnitOutput:
    """Problems ``indices``: the LP-optimal scale once, then every method and its certificate."""
    funcs = {e.label: get_method(e.name) for e in scenario.methods}
    out = UnitOutput(samples={e.label: [] for e in scenario.methods}, level_names=["task"],
                     joint_names=[], certificates={e.label: [] for e in scenario.methods},
                     indices=list(indices))
    for i in indices:
        reset_solver_caches()  # problems are independent: every one starts cold
        prob = make_problem(scenario.spec, i)
        levels, box = prob.levels(), prob.box()
        s_lp, _ = lp_optimal_scale(prob.J, prob.v, box)
        out.lp_scales.append(s_lp)
        for entry in scenario.methods:
            if entry.label in out.failed:
                continue
            t0 = time.perf_counter()
            try:
                sol: Solution = funcs[entry.label](levels, box, **entry.options)
            except METHOD_ERRORS as exc:
                out.samples[entry.label].append(mt.error_sample(
                    levels, box, exc, t=float(i), solve_time=time.perf_counter() - t0,
                    qdot=np.full(prob.n, np.nan)))
                out.certificates[entry.label].append(None)
                continue
            except Exception as exc:  # noqa: BLE001 -- a bug of this method: reported, the others go on
                out.failed[entry.label] = (f"problem {i}: {type(exc).__name__}: {exc}\n"
                                           + "".join(traceback.format_exception(exc)))
                del out.samples[entry.label], out.certificates[entry.label]
                continue
            sample = mt.make_sample(levels, box, sol, t=float(i))
            out.samples[entry.label].append(sample)
            cert: bool | None = None
            if abs(sample.scales[0] - 1.0) <= UNIT_SCALE_TOL and s_lp >= 1.0 - UNIT_SCALE_TOL:
                cert = min_norm_certificate(prob.J, prob.v, box, sample.qdot_raw,
                                            tol=scenario.cert_tol).passed
            out.certificates[entry.label].append(cert)
    return out


def run_unit(unit: Unit) -> UnitOutput:
    """Run one work unit (the function worker processes execute)."""
    reset_solver_caches()
    sc = unit.scenario
    if isinstance(sc, RandomScenario):
        return run_random_chunk(sc, unit.indices)
    if isinstance(sc, OneShotScenario):
        return run_oneshot(sc, unit.entry)
    if isinstance(sc, TrajectoryScenario):
        return run_trajectory(sc, unit.entry)
    raise InputError("scenario kind", "oneshot, trajectory or random", type(sc).__name__)


# --- progress and orchestration ------------------------------------------------------------------


class Progress:
    """A plain-text progress bar: redrawn in place on a terminal, else one line per 10 %.

    Args:
        total: number of units to be done (at least 1 is used).
        stream: where the bar is written (default ``sys.stderr``).
        enabled: False writes nothing (the count is still kept).
        width: number of characters of the bar itself.
    """

    def __init__(self, total: int, *, stream: TextIO | None = None, enabled: bool = True,
                 width: int = 30) -> None:
        self.total = max(1, total)
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1

    def line(self, note: str = "") -> str:
        """The bar's text now: units done, elapsed time and estimated time left [s], ``note``."""
        frac = self.done / self.total
        filled = round(frac * self.width)
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        eta_txt = f"eta {eta:5.1f} s" if math.isfinite(eta) and self.done < self.total else "done     "
        return (f"compare [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} units"
                f"  {elapsed:6.1f} s  {eta_txt}  {note}")

    def update(self, note: str = "") -> None:
        """Count one more unit done and redraw the bar (a new line per 10 % off a terminal)."""
        self.done += 1
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line(note)[:200].ljust(120))
            if self.done >= self.total:
                self.stream.write("\n")
        else:
            decile = int(10 * self.done / self.total)
            if decile != self._last_decile or self.done >= self.total:
                self._last_decile = decile
                self.stream.write(self.line(note) + "\n")
        self.stream.flush()


@dataclass
class RunOutcome:
    """All results plus the units that failed (``"scenario/method: error"`` texts)."""

    results: list[PairResult]
    failures: list[str]


def _merge(scenario: Scenario, outputs: list[UnitOutput]) -> list[PairResult]:
    """Combine a scenario's unit outputs into one PairResult per method entry."""
    if not outputs:
        return []
    levels, joints = outputs[0].level_names, outputs[0].joint_names
    results = []
    for entry in scenario.methods:
        parts = [o for o in outputs if entry.label in o.samples]
        if not parts:
            continue
        samples = [s for o in parts for s in o.samples[entry.label]]
        row = _base_row(scenario, entry, levels)
        row.update(mt.aggregate(samples, n_levels=len(levels)))
        timing = [t for o in parts for t in o.timing.get(entry.label, [])]
        if timing:
            row.update(mt.time_stats_us(timing))
        ser = mt.series(samples)
        if timing:
            ser["solve_time_us"] = np.asarray(timing, float) * 1e6
        if isinstance(scenario, RandomScenario):
            lp = [s for o in parts for s in o.lp_scales]
            certs = [c for o in parts for c in o.certificates[entry.label]]
            row.update(mt.random_columns([s.scales[0] for s in samples], lp, certs))
            ser["lp_scale"] = np.asarray(lp, float)
            if len(samples) < scenario.spec.count:
                gap = (f"incomplete: {len(samples)} of {scenario.spec.count} problems "
                       "(failed chunks are listed in results.md)")
                row["note"] = "; ".join(t for t in (gap, row.get("note")) if t)
        if scenario.kind == "oneshot" and samples:
            row["qdot"] = ";".join(f"{x:.10g}" for x in samples[0].qdot_raw)
        if entry.expected:
            row.update(mt.compare_expected(entry.expected, samples[0] if samples else None, row,
                                           tol=getattr(scenario, "tolerance", 1e-3)))
        results.append(PairResult(scenario=scenario.name, kind=scenario.kind, file=scenario.file,
                                  label=entry.label, method=entry.name, row=row, series=ser,
                                  level_names=list(levels), joint_names=list(joints)))
    return results


def _base_row(scenario: Scenario, entry: MethodEntry, levels: list[str]) -> dict[str, Any]:
    return {"scenario": scenario.name, "kind": scenario.kind, "method": entry.label,
            "method_name": entry.name,
            "options": json.dumps(entry.options, sort_keys=True, default=str) if entry.options else "",
            "levels": ";".join(levels)}


#: what an executor yields per finished unit: its key, the unit, and a call that returns its
#: output or raises the unit's error
Finished = tuple[Any, Unit, Callable[[], UnitOutput]]


class LocalExecutor:
    """Runs units in this process (``jobs == 1``) or in a spawned ``ProcessPoolExecutor``.

    Args:
        jobs: number of worker processes (1: run in this process, in order).
    """

    def __init__(self, jobs: int = 1) -> None:
        if jobs < 1:
            raise InputError("jobs", "an integer >= 1", jobs)
        self.jobs = jobs

    def run(self, units: Sequence[tuple[Any, Unit]]) -> Iterator[Finished]:
        """Yield every unit as it finishes (in order when ``jobs == 1``)."""
        if self.jobs == 1:
            for key, unit in units:
                yield key, unit, (lambda u=unit: run_unit(u))
            return
        with ProcessPoolExecutor(max_workers=self.jobs, mp_context=get_context("spawn")) as pool:
            futures: dict[Future, tuple[Any, Unit]] = {pool.submit(run_unit, u): (k, u) for k, u in units}
            for fut in as_completed(futures):
                key, unit = futures.pop(fut)
                yield key, unit, fut.result


def _merge_streamed(scenario: RandomScenario, directory: Any) -> list[PairResult]:
    """The rows of a streamed random suite, read back from its per-method files."""
    results = []
    for entry in scenario.methods:
        cols, ser = summary_row(directory, entry.label)
        if not cols.get("samples"):
            continue
        row = _base_row(scenario, entry, ["task"])
        row.update(cols)
        if cols["samples"] < scenario.spec.count:
            gap = (f"incomplete: {cols['samples']} of {scenario.spec.count} problems "
                   "(failed chunks are listed in results.md)")
            row["note"] = "; ".join(t for t in (gap, row.get("note")) if t)
        results.append(PairResult(scenario=scenario.name, kind=scenario.kind, file=scenario.file,
                                  label=entry.label, method=entry.name, row=row, series=ser,
                                  level_names=["task"], joint_names=[]))
    return results


def run_all(scenarios: Sequence[Scenario], *, jobs: int = 1, progress: bool = True,
            stream: TextIO | None = None, executor: Any = None,
            stream_out: str | None = None) -> RunOutcome:
    """Run every unit of every scenario and merge the outputs into one result per pair.

    Args:
        scenarios: the scenarios, in the order of the rows.
        jobs: worker processes of the default :class:`LocalExecutor` (1: in this process).
        progress: draw the progress bar on ``stream``.
        stream: where progress and error tracebacks go (default ``sys.stderr``).
        executor: anything with ``run(units) -> iterator of (key, unit, result call)``, e.g.
            a :class:`~controller.compare.dask_exec.DaskExecutor`; default ``LocalExecutor(jobs)``.
        stream_out: output directory of the random scenarios with ``stream: true``: their chunk
            outputs are appended to ``<stream_out>/<scenario>.problems/`` as they arrive, not
            kept, and their rows are read back from there (:mod:`controller.compare.stream`).
            None: every scenario is kept in memory.

    A unit that raises is reported in ``failures`` as ``scenario/method`` or ``scenario chunk
    k (problems a..b)``, a method that raises an unexpected error inside a random chunk as
    ``scenario/method chunk k (...)`` (with its traceback on ``stream``); the others still run
    and their rows are merged.
    """
    if executor is None:
        executor = LocalExecutor(jobs)
    err = stream if stream is not None else sys.stderr
    plan = [(sc, units_of(sc)) for sc in scenarios]
    total = sum(len(u) for _, u in plan)
    bar = Progress(total, stream=err, enabled=progress)
    outputs: dict[tuple[int, int], UnitOutput] = {}
    failures: list[str] = []
    work = [((i, j), unit) for i, (_, units) in enumerate(plan) for j, unit in enumerate(units)]
    streamed: dict[int, Any] = {}
    if stream_out is not None:

        for i, (sc, _) in enumerate(plan):
            if isinstance(sc, RandomScenario) and sc.stream:
                streamed[i] = st.stream_dir(stream_out, sc.name)
                st.start(streamed[i], [e.label for e in sc.methods])
    for key, unit, result in executor.run(work):
        try:
            out = result()
            if key[0] in streamed:
                st.write_chunk(streamed[key[0]], out)  # and not kept
            else:
                outputs[key] = out
        except Exception as exc:  # noqa: BLE001 -- reported with its traceback; the run goes on
            # (a batch run must finish the other scenarios; the exit code says it failed)
            failures.append(f"{unit.where}: {type(exc).__name__}: {exc}")
            err.write(f"\nerror in {unit.where} ({unit.scenario.file}):\n"
                      + "".join(traceback.format_exception(exc)))
        else:
            for label, text in out.failed.items():
                first = text.split("\n", 1)[0]
                failures.append(f"{unit.scenario.name}/{label} {unit.chunk_text}: {first}")
                err.write(f"\nerror in {unit.scenario.name}/{label} {unit.chunk_text} "
                          f"({unit.scenario.file}):\n{text}")
        bar.update(unit.label)
    results: list[PairResult] = []
    for i, (sc, units) in enumerate(plan):
        if i in streamed:
            results.extend(_merge_streamed(sc, streamed[i]))
            continue
        outs = [outputs[(i, j)] for j in range(len(units)) if (i, j) in outputs]
        results.extend(_merge(sc, outs))
    return RunOutcome(results=results, failures=failures)
