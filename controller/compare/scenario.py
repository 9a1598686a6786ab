"""Comparison scenarios: YAML files (``kind: oneshot | trajectory | random``) loaded and validated.

Every problem of a file is collected and raised together as one
:class:`~controller.errors.ConfigError` carrying the file path and the YAML key of each problem
(``methods[2].options``, ``path.radius``, ...). The referenced redctl config of ``oneshot`` and
``trajectory`` scenarios is checked by :func:`check_config` (it builds the robot model).
The file format is documented in docs/compare.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from controller.compare.random_suite import RandomSpec
from controller.config import load_config
from controller.config.schema import numbers_in
from controller.errors import ConfigError, ConfigProblem, InputError, UnknownNameError
from controller.methods import method_names

KINDS = ("oneshot", "trajectory", "random")
EXPECTED_KEYS = ("qdot", "norm", "scale", "box_violation", "task_error", "status")
PATH_TYPES = ("line", "circle")


@dataclass(frozen=True)
class MethodEntry:
    """One method of a scenario.

    Attributes:
        label: the row's name (unique in the scenario; default: the method name).
        name: registry name (``controller.methods.method_names()``).
        options: keyword options passed to the method.
        expected: reference values shown next to the results (keys of ``EXPECTED_KEYS``).
    """

    label: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)
    expected: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """What every scenario kind has."""

    name: str
    kind: str
    file: str
    methods: tuple[MethodEntry, ...]
    description: str = ""


@dataclass(frozen=True, kw_only=True)
class ConfigScenario(Scenario):
    """A scenario on a redctl config (file path, absolute, or an inline mapping).

    Attributes:
        config: absolute path of the config file, or the inline mapping.
        base_dir: directory relative paths of an inline config resolve against.
        q0: initial configuration [rad or m] overriding the config's ``q0``.
        targets: one-shot targets (task name -> fields) overriding the config's.
        tolerance: absolute tolerance of the ``expected:`` comparisons.
    """

    config: str | dict
    base_dir: str
    q0: tuple[float, ...] | None = None
    targets: dict[str, dict] | None = None
    tolerance: float = 1e-3


@dataclass(frozen=True, kw_only=True)
class OneShotScenario(ConfigScenario):
    """One solve at ``q0`` with the config's targets; ``repeat`` solves for the timings."""

    repeat: int = 20


@dataclass(frozen=True, kw_only=True)
class PathSpec:
    """A reference path for one task's target fields, as position + feedforward velocity.

    ``line``: from ``start`` to ``end`` at constant speed over ``travel_time`` [s], then holds.
    ``circle``: ``center + radius (cos(phase + w t) u + sin(phase + w t) w)``, ``w = 2 pi / period``
    [rad/s]; ``axes = (u, w)`` default to the first two coordinate axes.
    Positions in the task's units (m for point tasks), velocities in units/s.
    """

    task: str
    type: str
    position_field: str | None = "position"
    velocity_field: str | None = "velocity"
    start: tuple[float, ...] = ()
    end: tuple[float, ...] = ()
    travel_time: float | None = None
    center: tuple[float, ...] = ()
    radius: float = 0.0
    period: float = 1.0
    phase: float = 0.0
    axes: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    @property
    def dim(self) -> int:
        """Number of coordinates of the path's positions."""
        return len(self.start) if self.type == "line" else len(self.center)

    def at(self, t: float, *, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) of the reference at time ``t`` [s]."""
        if self.type == "line":
            p0, p1 = np.asarray(self.start, float), np.asarray(self.end, float)
            T = self.travel_time if self.travel_time is not None else duration
            if t >= T:
                return p1.copy(), np.zeros_like(p1)
            return p0 + (p1 - p0) * (t / T), (p1 - p0) / T
        c = np.asarray(self.center, float)
        u, w = self._axes()
        om = 2.0 * math.pi / self.period
        a = self.phase + om * t
        return (c + self.radius * (math.cos(a) * u + math.sin(a) * w),
                self.radius * om * (-math.sin(a) * u + math.cos(a) * w))

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        if self.axes is not None:
            return np.asarray(self.axes[0], float), np.asarray(self.axes[1], float)
        eye = np.eye(self.dim)
        return eye[0], eye[1]


@dataclass(frozen=True, kw_only=True)
class TrajectoryScenario(ConfigScenario):
    """Closed-loop integration over ``duration`` [s] at period ``dt`` [s] (None: the config's)."""

    duration: float
    dt: float | None = None
    path: PathSpec | None = None


@dataclass(frozen=True, kw_only=True)
class RandomScenario(Scenario):
    """A seeded random suite; ``chunk`` problems per work unit; KKT tolerance ``cert_tol``.

    ``stream``: write the per-problem results to disk as chunks arrive and summarise them from
    there (:mod:`controller.compare.stream`), for suites too large to keep in memory.
    """

    spec: RandomSpec
    chunk: int = 50
    cert_tol: float = 1e-6
    stream: bool = False


# --- the reader ------------------------------------------------------------------------------


class _Reader:
    """Collects problems while reading typed values out of a mapping."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[ConfigProblem] = []

    def bad(self, path: str, message: str, *, value: Any = None, expected: str = "") -> None:
        self.problems.append(ConfigProblem(path, message, value=value, expected=expected))

    def _read(self, data: Mapping, key: str, path: str, default: Any, expected: str,
              problem: Callable[[Any], tuple[str, str] | None],
              convert: Callable[[Any], Any]) -> Any:
        """``convert(data[key])``; a problem and None when ``problem`` names one.

        ``problem(value)`` is None for a good value, else ``(message, expected)``. A missing
        key gives ``default``; without one (``...``) it is a problem (``expected``) and None.
        """
        p = f"{path}{key}"
        if key not in data:
            if default is ...:
                self.bad(p, "missing", expected=expected)
            return None if default is ... else default
        val = data[key]
        why = problem(val)
        if why is not None:
            self.bad(p, why[0], value=val, expected=why[1])
            return None
        return convert(val)

    def number(self, data: Mapping, key: str, path: str, *, default: Any = ..., positive: bool = False,
               minimum: float | None = None) -> float | None:
        def problem(val: Any) -> tuple[str, str] | None:
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                return "not a finite number", "a number"
            if positive and val <= 0:
                return "must be > 0", "a number > 0"
            if minimum is not None and val < minimum:
                return f"must be >= {minimum}", f"a number >= {minimum}"
            return None

        return self._read(data, key, path, default, "a number", problem, float)

    def integer(self, data: Mapping, key: str, path: str, *, default: Any = ..., minimum: int = 0) -> int | None:
        def problem(val: Any) -> tuple[str, str] | None:
            if isinstance(val, bool) or not isinstance(val, int) or val < minimum:
                return "not a valid integer", f"an integer >= {minimum}"
            return None

        return self._read(data, key, path, default, "an integer", problem, int)

    def vector(self, data: Mapping, key: str, path: str, *, default: Any = ..., size: int | None = None,
               ) -> tuple[float, ...] | None:
        def problem(val: Any) -> tuple[str, str] | None:
            ok = isinstance(val, (list, tuple)) and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in val)
            if not ok or not val:
                return "not a list of finite numbers", "a list of numbers"
            if size is not None and len(val) != size:
                return f"has {len(val)} values", f"{size} numbers"
            return None

        return self._read(data, key, path, default, "a list of numbers", problem,
                          lambda val: tuple(float(x) for x in val))

    def string(self, data: Mapping, key: str, path: str, *, default: Any = ...,
               choices: Sequence[str] | None = None) -> str | None:
        def problem(val: Any) -> tuple[str, str] | None:
            if not isinstance(val, str) or not val:
                return "not a non-empty string", "a string"
            if choices is not None and val not in choices:
                return f"unknown value {val!r}", f"one of {', '.join(choices)}"
            return None

        return self._read(data, key, path, default, "a string", problem, lambda val: val)

    def unknown_keys(self, data: Mapping, allowed: Sequence[str], path: str) -> None:
        for key in data:
            if key not in allowed:
                self.bad(f"{path}{key}", "unknown key", expected=f"one of {', '.join(allowed)}")


# --- sections --------------------------------------------------------------------------------


def _methods(r: _Reader, data: Mapping) -> tuple[MethodEntry, ...]:

    known = method_names()
    raw = data.get("methods")
    if not isinstance(raw, list) or not raw:
        r.bad("methods", "missing or empty", value=raw, expected="a list of method names or mappings")
        return ()
    entries: list[MethodEntry] = []
    labels: set[str] = set()
    for i, item in enumerate(raw):
        p = f"methods[{i}]."
        if isinstance(item, str):
            item = {"name": item}
        if not isinstance(item, Mapping):
            r.bad(f"methods[{i}]", "not a name or a mapping", value=item, expected="a string or a mapping")
            continue
        r.unknown_keys(item, ("name", "label", "options", "expected"), p)
        name = r.string(item, "name", p, choices=known)
        label = r.string(item, "label", p, default=name)
        options = item.get("options", {}) or {}
        if not isinstance(options, Mapping):
            r.bad(f"{p}options", "not a mapping", value=options, expected="a mapping of keyword options")
            options = {}
        expected = _expected(r, item.get("expected", {}) or {}, f"{p}expected")
        if label in labels:
            r.bad(f"{p}label", "duplicate label", value=label, expected="labels unique in the scenario")
        if name is None or label is None:
            continue
        labels.add(label)
        entries.append(MethodEntry(label=label, name=name, options=dict(options), expected=expected))
    return tuple(entries)


def _expected(r: _Reader, raw: Any, path: str) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        r.bad(path, "not a mapping", value=raw, expected=f"a mapping with keys {', '.join(EXPECTED_KEYS)}")
        return {}
    r.unknown_keys(raw, EXPECTED_KEYS, f"{path}.")
    out: dict[str, Any] = {}
    if "qdot" in raw:
        vec = r.vector(raw, "qdot", f"{path}.")
        if vec is not None:
            out["qdot"] = list(vec)
    for key in ("norm", "scale", "box_violation", "task_error"):
        if key in raw:
            val = r.number(raw, key, f"{path}.")
            if val is not None:
                out[key] = val
    if "status" in raw:
        val = r.string(raw, "status", f"{path}.")
        if val is not None:
            out["status"] = val
    return out


def _config_source(r: _Reader, data: Mapping, base: Path) -> str | dict | None:
    raw = data.get("config")
    if isinstance(raw, str):
        path = (base / raw).resolve()
        if not path.is_file():
            r.bad("config", "config file not found", value=str(path), expected="an existing redctl config file")
            return None
        return str(path)
    if isinstance(raw, Mapping):
        return dict(raw)
    r.bad("config", "missing or invalid", value=raw, expected="a config file path or an inline mapping")
    return None


def _targets(r: _Reader, data: Mapping) -> dict[str, dict] | None:
    raw = data.get("targets")
    if raw is None:
        return None
    if not isinstance(raw, Mapping) or not all(isinstance(v, Mapping) for v in raw.values()):
        r.bad("targets", "not a mapping task -> fields", value=raw, expected="{task: {field: [numbers]}}")
        return None
    return {str(k): dict(v) for k, v in raw.items()}


def _path(r: _Reader, raw: Any) -> PathSpec | None:
    if not isinstance(raw, Mapping):
        r.bad("path", "missing or not a mapping", value=raw, expected="a mapping with task and type")
        return None
    task = r.string(raw, "task", "path.")
    typ = r.string(raw, "type", "path.", choices=PATH_TYPES)
    fields = raw.get("fields", {}) or {}
    if not isinstance(fields, Mapping):
        r.bad("path.fields", "not a mapping", value=fields, expected="{position: name|null, velocity: name|null}")
        fields = {}
    r.unknown_keys(fields, ("position", "velocity"), "path.fields.")
    pos_f = fields.get("position", "position")
    vel_f = fields.get("velocity", "velocity")
    if pos_f is None and vel_f is None:
        r.bad("path.fields", "both fields are null", expected="at least one target field")
    common = ("task", "type", "fields")
    kw: dict[str, Any] = {}
    if typ == "line":
        r.unknown_keys(raw, common + ("start", "end", "travel_time"), "path.")
        start = r.vector(raw, "start", "path.")
        end = r.vector(raw, "end", "path.", size=len(start) if start else None)
        travel = r.number(raw, "travel_time", "path.", default=None, positive=True)
        kw = {"start": start, "end": end, "travel_time": travel}
    elif typ == "circle":
        r.unknown_keys(raw, common + ("center", "radius", "period", "phase", "axes"), "path.")
        center = r.vector(raw, "center", "path.")
        kw = {"center": center, "radius": r.number(raw, "radius", "path.", positive=True),
              "period": r.number(raw, "period", "path.", positive=True),
              "phase": r.number(raw, "phase", "path.", default=0.0)}
        axes = raw.get("axes")
        if axes is not None:
            ok = (isinstance(axes, list) and len(axes) == 2 and center is not None
                  and all(isinstance(a, list) and len(a) == len(center) for a in axes))
            if not ok:
                r.bad("path.axes", "not two vectors of the center's size", value=axes,
                      expected="[[u...], [w...]]")
            else:
                kw["axes"] = (tuple(map(float, axes[0])), tuple(map(float, axes[1])))
        elif center is not None and len(center) < 2:
            r.bad("path.center", "needs at least 2 coordinates", value=list(center))
    if task is None or typ is None or any(v is None for k, v in kw.items() if k not in ("travel_time",)):
        return None
    return PathSpec(task=task, type=typ, position_field=pos_f, velocity_field=vel_f, **kw)


def _random_spec(r: _Reader, data: Mapping) -> RandomSpec | None:
    count = r.integer(data, "count", "", minimum=1)
    seed = r.integer(data, "seed", "", default=0)
    m_raw = data.get("m", [2, 3, 6])
    if not (isinstance(m_raw, list) and m_raw and all(isinstance(x, int) and x >= 1 for x in m_raw)):
        r.bad("m", "not a list of task sizes", value=m_raw, expected="a list of integers >= 1")
        m_raw = None
    n_raw = data.get("n", [3, 10])
    if not (isinstance(n_raw, list) and len(n_raw) == 2 and all(isinstance(x, int) for x in n_raw)
            and 1 <= n_raw[0] <= n_raw[1]):
        r.bad("n", "not an inclusive range", value=n_raw, expected="[min, max] joints, 1 <= min <= max")
        n_raw = None
    kw: dict[str, Any] = {}
    for key in ("rank_deficient", "infeasible", "zero_bound", "shifted_box"):
        if key in data:
            val = r.number(data, key, "", minimum=0.0)
            if val is not None and val > 1.0:
                r.bad(key, "not a probability", value=val, expected="a number in [0, 1]")
            elif val is not None:
                kw[key] = val
    for key in ("load", "bound_range"):
        if key in data:
            vec = r.vector(data, key, "", size=2)
            if vec is not None and not 0.0 < vec[0] <= vec[1]:
                r.bad(key, "not an increasing positive range", value=list(vec), expected="[min, max], 0 < min <= max")
            elif vec is not None:
                kw[key] = vec
    if count is None or seed is None or m_raw is None or n_raw is None:
        return None
    try:
        return RandomSpec(count=count, seed=seed, m_values=tuple(m_raw), n_range=(n_raw[0], n_raw[1]), **kw)
    except InputError as exc:
        r.bad(exc.what.replace("random ", ""), str(exc))
        return None


#: keys whose values may hold number expressions ("pi/2", "-sqrt(3)"), as in redctl configs
_NUMERIC_KEYS = ("q0", "targets", "path", "duration", "dt", "tolerance", "load", "bound_range",
                 "rank_deficient", "infeasible", "zero_bound", "shifted_box", "cert_tol")


def _with_numbers(data: Mapping) -> dict:
    """A copy with number-expression strings evaluated in the numeric sections.

    See :func:`controller.config.schema.numbers_in`; invalid expressions stay strings and are
    reported by the typed readers.
    """
    out = dict(data)
    for key in _NUMERIC_KEYS:
        if key in out:
            out[key] = numbers_in(out[key])
    if isinstance(out.get("methods"), list):
        out["methods"] = [
            {k: (numbers_in(v) if k in ("options", "expected") else v) for k, v in item.items()}
            if isinstance(item, Mapping) else item for item in out["methods"]]
    return out


_COMMON = ("kind", "name", "description", "methods")
_CONFIG_KEYS = _COMMON + ("config", "q0", "targets", "tolerance")


def parse_scenario(data: Any, *, file: str) -> Scenario:
    """Validate a parsed YAML document; raises :class:`ConfigError` listing every problem."""
    r = _Reader(file)
    if not isinstance(data, Mapping):
        raise ConfigError(file, [ConfigProblem("<document>", "not a mapping", value=type(data).__name__,
                                               expected="a mapping with kind, methods, ...")])
    data = _with_numbers(data)
    kind = r.string(data, "kind", "", choices=KINDS)
    name = r.string(data, "name", "", default=Path(file).stem)
    description = data.get("description", "")
    if not isinstance(description, str):
        r.bad("description", "not a string", value=description)
        description = ""
    methods = _methods(r, data)
    base = Path(file).resolve().parent
    common: dict[str, Any] = {"name": name, "kind": kind, "file": str(file), "methods": methods,
                              "description": description.strip()}
    scenario: Scenario | None = None
    if kind in ("oneshot", "trajectory"):
        extra = ("repeat",) if kind == "oneshot" else ("duration", "dt", "path")
        r.unknown_keys(data, _CONFIG_KEYS + extra, "")
        cfg = {"config": _config_source(r, data, base), "base_dir": str(base),
               "q0": r.vector(data, "q0", "", default=None), "targets": _targets(r, data),
               "tolerance": r.number(data, "tolerance", "", default=1e-3, positive=True)}
        if kind == "oneshot":
            repeat = r.integer(data, "repeat", "", default=20, minimum=1)
            if not r.problems:
                scenario = OneShotScenario(**common, **cfg, repeat=repeat)
        else:
            duration = r.number(data, "duration", "", positive=True)
            dt = r.number(data, "dt", "", default=None, positive=True)
            path = _path(r, data.get("path")) if "path" in data else None
            if not r.problems:
                scenario = TrajectoryScenario(**common, **cfg, duration=duration, dt=dt, path=path)
    elif kind == "random":
        r.unknown_keys(data, _COMMON + ("count", "seed", "m", "n", "rank_deficient", "infeasible",
                                        "load", "bound_range", "zero_bound", "shifted_box", "chunk",
                                        "cert_tol", "stream"), "")
        spec = _random_spec(r, data)
        chunk = r.integer(data, "chunk", "", default=50, minimum=1)
        cert_tol = r.number(data, "cert_tol", "", default=1e-6, positive=True)
        stream = data.get("stream", False)
        if not isinstance(stream, bool):
            r.bad("stream", "not a boolean", value=stream, expected="true or false")
        if not r.problems:
            scenario = RandomScenario(**common, spec=spec, chunk=chunk, cert_tol=cert_tol,
                                      stream=stream)
    if r.problems or scenario is None:
        raise ConfigError(file, r.problems or [ConfigProblem("kind", "missing")])
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate one scenario file (not its referenced config: see :func:`check_config`)."""
    file = str(path)
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(file, [ConfigProblem("<file>", f"cannot be read: {exc.strerror or exc}")]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"<yaml line {mark.line + 1}>" if mark is not None else "<yaml>"
        raise ConfigError(file, [ConfigProblem(where, f"invalid YAML: {getattr(exc, 'problem', exc)}")]) from None
    return parse_scenario(data, file=file)


def load_run_config(scenario: ConfigScenario, *, dt: float | None = None) -> Any:
    """The scenario's :class:`~controller.config.RedctlConfig` (builds the robot).

    Args:
        scenario: the scenario whose ``config`` (a path or an inline mapping) is loaded.
        dt: control period [s] replacing the config's ``control`` section (the stack turns
            position limits into velocity bounds over it), or None.
    """
    if dt is None:
        return load_config(scenario.config, base_dir=scenario.base_dir)
    if isinstance(scenario.config, str):
        data = yaml.safe_load(Path(scenario.config).read_text())
        base = str(Path(scenario.config).parent)
    else:
        data, base = dict(scenario.config), scenario.base_dir
    control = dict(data.get("control") or {})
    control.pop("rate_hz", None)
    control["dt"] = float(dt)
    data["control"] = control
    return load_config(data, base_dir=base)


def check_config(scenario: Scenario) -> None:
    """Load the referenced redctl config and check the scenario against it.

    Checks the q0 size, the target and path task names and fields. Raises
    :class:`ConfigError` naming the scenario file.
    """
    if not isinstance(scenario, ConfigScenario):
        return
    r = _Reader(scenario.file)
    try:
        cfg = load_run_config(scenario)
    except ConfigError as exc:
        for p in exc.problems:
            r.bad(f"config -> {exc.file}: {p.path}", p.message, value=p.value, expected=p.expected)
        raise ConfigError(scenario.file, r.problems) from None
    n = cfg.robot.n
    q0 = scenario.q0 if scenario.q0 is not None else cfg.q0
    if q0 is None:
        r.bad("q0", "neither the scenario nor its config gives q0", expected=f"{n} numbers")
    elif len(q0) != n:
        r.bad("q0", f"has {len(q0)} values, the robot {cfg.robot.name!r} has {n} joints",
              value=list(q0), expected=f"{n} numbers")
    tasks = cfg.stack.tasks
    for task, fields in (scenario.targets or {}).items():
        if task not in tasks:
            r.bad(f"targets.{task}", "unknown task", expected=f"one of {', '.join(sorted(tasks))}")
            continue
        for key in fields:
            if key not in tasks[task].target_fields:
                r.bad(f"targets.{task}.{key}", "unknown target field",
                      expected=f"one of {', '.join(sorted(tasks[task].target_fields))}")
    path = getattr(scenario, "path", None)
    if path is not None:
        if path.task not in tasks:
            r.bad("path.task", "unknown task", value=path.task, expected=f"one of {', '.join(sorted(tasks))}")
        else:
            tf = tasks[path.task].target_fields
            for key, fname in (("position", path.position_field), ("velocity", path.velocity_field)):
                if fname is None:
                    continue
                if fname not in tf:
                    r.bad(f"path.fields.{key}", f"task {path.task!r} has no target field {fname!r}",
                          value=fname, expected=f"one of {', '.join(sorted(tf))} or null")
                else:
                    try:
                        field_values(tasks[path.task], fname, np.zeros(path.dim))
                    except InputError:
                        r.bad(f"path.fields.{key}", f"field {fname!r} has {tf[fname]} values, the "
                              f"path {path.dim}", value=fname,
                              expected=f"a path of dimension {tf[fname]} (or 3 for a task on x/y/z axes)")
    if r.problems:
        raise ConfigError(scenario.file, r.problems)


def field_values(task: Any, name: str, vec: np.ndarray) -> np.ndarray:
    """``vec`` fitted to the task's target field ``name``.

    As is when the sizes match, else (a 3-D path for a task on a subset of the world x/y/z
    axes) the components of ``task.axes``. Raises :class:`InputError` when neither applies.
    """
    size = task.target_fields[name]
    if vec.size == size:
        return vec
    axes = getattr(task, "axes", None)
    if vec.size == 3 and axes is not None and len(axes) == size and all(a in ("x", "y", "z") for a in axes):
        return vec[["xyz".index(a) for a in axes]]
    raise InputError(f"path for task {task.name!r} field {name!r}", f"{size} values", f"{vec.size}")


def select_methods(scenario: Scenario, names: Sequence[str]) -> Scenario:
    """The scenario restricted to ``names``: labels or method names, in that order of lookup.

    A name the scenario does not list is added with default options. Unknown method names
    raise :class:`UnknownNameError`.
    """
    chosen: list[MethodEntry] = []
    for name in names:
        by_label = [e for e in scenario.methods if e.label == name]
        by_name = [e for e in scenario.methods if e.name == name]
        if by_label or by_name:
            chosen += [e for e in (by_label or by_name) if e not in chosen]
        elif name in method_names():
            chosen.append(MethodEntry(label=name, name=name))
        else:
            raise UnknownNameError("method", name, method_names())
    return dataclasses.replace(scenario, methods=tuple(chosen))


def with_overrides(scenario: Scenario, *, seed: int | None = None, count: int | None = None) -> Scenario:
    """A random scenario with ``seed`` / ``count`` replaced (other kinds unchanged)."""
    if not isinstance(scenario, RandomScenario) or (seed is None and count is None):
        return scenario
    spec = dataclasses.replace(scenario.spec, **({"seed": seed} if seed is not None else {}),
                               **({"count": count} if count is not None else {}))
    return dataclasses.replace(scenario, spec=spec)
