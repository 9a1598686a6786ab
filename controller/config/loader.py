"""Load and validate a redctl YAML configuration (schema: docs/yaml.md).

``load_config(path | mapping)`` checks EVERYTHING (keys, types, vector lengths, frames, task
types, methods, backends, targets) and raises one :class:`ConfigError` that lists every
problem with its YAML path (``stack[1].tasks[0].frame``), the value found and what was expected.
"""

from __future__ import annotations

import copy
import inspect
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any

import numpy as np

from controller.config.schema import (
    Problems,
    check_list,
    check_mapping,
    check_number,
    check_str,
    check_vector,
    join_path,
    numbers_in,
    parse_yaml,
    with_lines,
)
from controller.errors import (
    ConfigError,
    ConfigProblem,
    InputError,
    MethodError,
    ModelError,
    RedctlError,
    UnknownNameError,
)
from controller.node.plausibility import RANGE_MINIMA, Ranges

TOP_KEYS = ("name", "description", "robot", "control", "limits", "stack", "objectives", "method",
            "q0", "targets", "node")
ROBOT_KEYS = ("dh", "urdf", "model", "locked_joints", "ee_frame", "name")
DH_KEYS = ("alpha", "a", "d", "theta", "type", "mass", "com", "inertia")
CONTROL_KEYS = ("rate_hz", "dt", "guard_tolerance", "position_margin")
LIMIT_KEYS = ("velocity", "acceleration", "position")
METHOD_KEYS = ("name", "options", "fallback")
#: the node's plausibility ranges: key -> (default, minimum, strictly above the minimum), from
#: controller.node.plausibility (Ranges' defaults, RANGE_MINIMA)
NODE_RANGE_KEYS: dict[str, tuple[float, float, bool]] = {
    f.name: (f.default, RANGE_MINIMA[f.name][0], not RANGE_MINIMA[f.name][1])
    for f in dataclass_fields(Ranges)
}
NODE_KEYS = ("namespace", "state_timeout", "target_timeout", "listen", "connect", "zenoh_config",
             "wire", "mode", *NODE_RANGE_KEYS)
NODE_MODES = ("peer", "client", "router")
#: the last resort of every fallback chain: hold still (the box point closest to 0)
ZERO = "zero"
DEFAULT_RATE_HZ = 100.0
DEFAULT_METHOD = "hqp"
DEFAULT_NODE: dict[str, Any] = {"namespace": "redctl", "state_timeout": 0.1, "target_timeout": 0.5,
                                "listen": [], "connect": [], "zenoh_config": None,
                                "wire": "zenoh-ext", "mode": "peer",
                                **{k: v[0] for k, v in NODE_RANGE_KEYS.items()}}


@dataclass
class RedctlConfig:
    """A validated configuration, ready to run.

    Attributes:
        file: the YAML file (``"<mapping>"`` for an in-memory mapping).
        robot: the robot model (limits overridden by ``limits:``).
        stack: the task stack built on it.
        method: method name; ``method_options`` its options (``weights`` lives in the stack).
        fallback: fallback chain, always ending with ``"zero"``; ``fallback_options`` per name.
        dt: control period [s]; ``rate_hz`` = 1 / dt.
        q0: one-shot configuration [rad or m] (``redctl solve``), or None.
        targets: one-shot targets ``{task: {field: list of floats}}`` (already applied).
        node: zenoh node settings, defaults filled in (see :data:`DEFAULT_NODE`).
        guard_tolerance: box tolerance of the runtime guard [rad/s].
        raw: the parsed YAML mapping.
    """

    file: str
    robot: Any
    stack: Any
    method: str
    method_options: dict[str, Any]
    fallback: list[str]
    dt: float
    rate_hz: float
    q0: np.ndarray | None
    targets: dict[str, dict[str, Any]]
    node: dict[str, Any]
    raw: dict[str, Any]
    fallback_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    guard_tolerance: float = 1e-9


def read_source(source: str | os.PathLike | Mapping, base_dir: Any = None
                ) -> tuple[str, Any, Path, dict[str, int], list[ConfigProblem]]:
    """(file label, data, base directory, line map, early problems) of a path or a mapping."""
    if isinstance(source, Mapping):
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        return "<mapping>", copy.deepcopy(dict(source)), base, {}, []
    path = Path(source)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (FileNotFoundError, IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError(file, [ConfigProblem("<file>", f"cannot read: {exc.__class__.__name__}",
                                               value=file)]) from None
    data, lines, early = parse_yaml(text, file)
    base = Path(base_dir) if base_dir is not None else path.resolve().parent
    return file, data, base, lines, early


def load_config(source: str | os.PathLike | Mapping, *, base_dir: Any = None) -> RedctlConfig:
    """Load, validate and build a configuration.

    Args:
        source: a YAML file path, or an already parsed mapping.
        base_dir: directory for relative paths (``robot.urdf``, ``node.zenoh_config``); default
            the YAML file's directory (the current directory for a mapping).

    Raises:
        ConfigError: every problem found, each with its YAML path, value and expectation.
    """
    file, data, base, lines, early = read_source(source, base_dir)
    problems = Problems()
    problems.items.extend(early)
    cfg = _Builder(data, base, problems).build(file)
    if problems or cfg is None:
        raise ConfigError(file, with_lines(problems.items, lines))
    return cfg


# ---------------------------------------------------------------------- signatures
def parameters_of(factory: Callable, *, skip: int) -> tuple[list[str], list[str], bool]:
    """(allowed keyword names, required names, takes **kwargs) of a constructor or function.

    The first ``skip`` positional parameters (e.g. ``name, robot``) are not YAML keys.
    """
    sig = inspect.signature(factory)
    allowed, required, var_kw = [], [], False
    params = list(sig.parameters.values())
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    skipped = {p.name for p in positional[:skip]}
    for p in params:
        if p.name in skipped or p.kind == p.VAR_POSITIONAL:
            continue
        if p.kind == p.VAR_KEYWORD:
            var_kw = True
            continue
        allowed.append(p.name)
        if p.default is p.empty:
            required.append(p.name)
    return allowed, required, var_kw


def _find_value(value: Any, target: Any, path: str) -> str | None:
    """The YAML path under ``path`` of the first occurrence of ``target`` in ``value``."""
    if value == target and not isinstance(value, (list, dict)):
        return path
    items = value.items() if isinstance(value, dict) else enumerate(value) \
        if isinstance(value, list) else ()
    for key, sub in items:
        found = _find_value(sub, target, join_path(path, key))
        if found is not None:
            return found
    return None


def _error_path(base: str, params: Mapping[str, Any], allowed: list[str], exc: Exception) -> str:
    """The YAML path a constructor error refers to.

    UnknownNameError: where the unknown name occurs in the parameters. InputError: its
    ``what`` when that starts with a parameter name (``"terms[1].fn"`` ->
    ``<base>.terms[1].fn``). Otherwise the entry itself.
    """
    if isinstance(exc, UnknownNameError):
        found = _find_value(dict(params), exc.name, base)
        if found is not None:
            return found
        if exc.kind in allowed:
            return join_path(base, exc.kind)
    what = str(getattr(exc, "what", "") or "")
    head = what.split("[", 1)[0].split(".", 1)[0].split(" ", 1)[0]
    if head and head in allowed:
        return f"{base}.{what.split(' ', 1)[0]}"
    return base


def _problem_from(problems: Problems, path: str, exc: Exception) -> None:
    if isinstance(exc, UnknownNameError):
        problems.add(path, f"unknown {exc.kind}", value=exc.name,
                     expected="one of " + ", ".join(exc.known[:60]))
    else:
        problems.add(path, str(exc))


# ---------------------------------------------------------------------- the builder
class _Builder:
    """Checks one parsed configuration section by section, collecting problems."""

    def __init__(self, data: Any, base: Path, problems: Problems) -> None:
        self.data = data
        self.base = base
        self.p = problems
        self.robot: Any = None
        self.n: int | None = None
        self.margin = 0.0
        self.declared: set[str] = set()  # task names of the stack, built or not
        self.built: dict[str, Any] = {}  # tasks and objectives built so far, by name

    def build(self, file: str) -> RedctlConfig | None:
        raw = check_mapping(self.data, "", self.p, allowed=TOP_KEYS, required=("robot", "stack"))
        check_str(raw.get("name"), "name", self.p)
        check_str(raw.get("description"), "description", self.p)
        self.robot = self._robot(raw.get("robot"))
        self.n = self.robot.n if self.robot is not None else None
        dt, tol = self._control(raw.get("control"))
        limits = self._limits(raw.get("limits"))
        method, options, weights, fallback, fb_options = self._method(raw.get("method"))
        levels = self._stack(raw.get("stack"))
        objectives = self._objectives(raw.get("objectives"))
        q0 = check_vector(raw.get("q0"), "q0", self.p, n=self.n)
        node = self._node(raw.get("node"))
        stack = None
        if self.robot is not None and levels is not None and objectives is not None \
                and limits is not None and dt is not None and not self.p:
            stack = self._make_stack(levels, objectives, dt, limits, weights)
        targets = self._targets(raw.get("targets"), stack)
        if self.p or stack is None:
            return None
        self._check_chain(stack, q0, method, options, fallback, fb_options)
        if self.p:
            return None
        return RedctlConfig(file=file, robot=self.robot, stack=stack, method=method,
                            method_options=options, fallback=fallback, dt=dt, rate_hz=1.0 / dt,
                            q0=q0, targets=targets, node=node, raw=raw,
                            fallback_options=fb_options, guard_tolerance=tol)

    # ---------------------------------------------------------------- robot
    def _robot(self, value: Any) -> Any:
        from controller.robot import Robot

        sec = check_mapping(value, "robot", self.p, allowed=ROBOT_KEYS)
        sources = [k for k in ("dh", "urdf", "model") if k in sec]
        if len(sources) != 1:
            self.p.add("robot", "exactly one of dh, urdf, model is required",
                       value=sources or None, expected="one robot source")
            return None
        name = check_str(sec.get("name"), "robot.name", self.p)
        ee = check_str(sec.get("ee_frame"), "robot.ee_frame", self.p)
        locked = sec.get("locked_joints")
        if locked is not None:
            if sources[0] == "dh":
                self.p.add("robot.locked_joints", "only with urdf or model", value=locked)
            elif isinstance(locked, Mapping):
                for k, v in locked.items():
                    check_number(v, join_path("robot.locked_joints", k), self.p)
                locked = {k: float(numbers_in(v)) if not isinstance(v, bool) else v
                          for k, v in locked.items()}
            else:
                for i, j in enumerate(check_list(locked, "robot.locked_joints", self.p,
                                                 what="a list of joint names")):
                    check_str(j, f"robot.locked_joints[{i}]", self.p)
        before = len(self.p)
        rows = self._dh_rows(sec["dh"]) if sources[0] == "dh" else None
        if sources[0] == "urdf":
            check_str(sec["urdf"], "robot.urdf", self.p)
        if sources[0] == "model":
            check_str(sec["model"], "robot.model", self.p)
        if len(self.p) != before:
            return None
        kwargs: dict[str, Any] = {}
        if ee is not None:
            kwargs["ee_frame"] = ee
        try:
            if sources[0] == "dh":
                return Robot.from_dh(rows, name=name or "dh", **kwargs)
            if locked is not None:
                kwargs["locked_joints"] = locked
            if sources[0] == "urdf":
                path = Path(sec["urdf"])
                path = path if path.is_absolute() else self.base / path
                return Robot.from_urdf(path, name=name, **kwargs)
            robot = Robot.from_example_robot_data(sec["model"], **kwargs)
            if name:
                robot.name = name
            return robot
        except UnknownNameError as exc:
            where = {"frame": "robot.ee_frame", "joint": "robot.locked_joints"}.get(
                exc.kind, f"robot.{sources[0]}")
            _problem_from(self.p, where, exc)
        except (ModelError, ValueError) as exc:
            fld = str(getattr(exc, "field", "") or "")
            path = f"robot.{sources[0]}"
            if fld.startswith("joints"):
                path = "robot.dh" + fld[len("joints"):]
            self.p.add(path, str(exc))
        return None

    def _dh_rows(self, value: Any) -> list[dict[str, Any]]:
        rows = check_list(value, "robot.dh", self.p, what="a list of DH rows")
        if isinstance(value, list) and not rows:
            self.p.add("robot.dh", "empty DH table", expected="at least one row")
        out = []
        for i, row in enumerate(rows):
            path = f"robot.dh[{i}]"
            row = check_mapping(row, path, self.p, allowed=DH_KEYS, required=("alpha", "a", "d"))
            for key in ("alpha", "a", "d", "theta", "mass"):
                check_number(row.get(key), join_path(path, key), self.p,
                             minimum=0.0 if key == "mass" else None)
            check_str(row.get("type"), join_path(path, "type"), self.p,
                      choices=("revolute", "prismatic"), kind="joint type")
            check_vector(row.get("com"), join_path(path, "com"), self.p, n=3, what="numbers")
            inertia = row.get("inertia")
            if isinstance(inertia, list) and inertia and isinstance(inertia[0], list):
                for r, line in enumerate(inertia):
                    check_vector(line, f"{path}.inertia[{r}]", self.p, n=3, what="numbers")
                if len(inertia) != 3:
                    self.p.add(f"{path}.inertia", "wrong shape", value=len(inertia),
                               expected="3 diagonal values or a 3x3 matrix")
            else:
                check_vector(inertia, f"{path}.inertia", self.p, n=3,
                             what="diagonal values (or a 3x3 matrix)")
            out.append(numbers_in(row))
        return out

    # ---------------------------------------------------------------- control, limits, node
    def _control(self, value: Any) -> tuple[float | None, float]:
        sec = check_mapping(value, "control", self.p, allowed=CONTROL_KEYS)
        tol = check_number(sec.get("guard_tolerance"), "control.guard_tolerance", self.p,
                           default=1e-9, minimum=0.0)
        self.margin = check_number(sec.get("position_margin"), "control.position_margin", self.p,
                                   default=0.0, minimum=0.0)
        if "rate_hz" in sec and "dt" in sec:
            self.p.add("control", "give rate_hz or dt, not both",
                       value={"rate_hz": sec["rate_hz"], "dt": sec["dt"]})
            return None, tol
        if "dt" in sec:
            return check_number(sec["dt"], "control.dt", self.p, positive=True), tol
        rate = check_number(sec.get("rate_hz"), "control.rate_hz", self.p, default=DEFAULT_RATE_HZ,
                            positive=True)
        return (1.0 / rate if rate is not None else None), tol

    def _limits(self, value: Any) -> dict[str, Any] | None:
        sec = check_mapping(value, "limits", self.p, allowed=LIMIT_KEYS)
        before = len(self.p)
        out: dict[str, Any] = {}
        for key in ("velocity", "acceleration"):
            out[key] = check_vector(sec.get(key), f"limits.{key}", self.p, n=self.n,
                                    allow_scalar=True, positive=True, allow_inf=True)
        pos = check_mapping(sec.get("position"), "limits.position", self.p,
                            allowed=("lower", "upper"))
        lo = check_vector(pos.get("lower"), "limits.position.lower", self.p, n=self.n,
                          allow_scalar=True, allow_inf=True)
        up = check_vector(pos.get("upper"), "limits.position.upper", self.p, n=self.n,
                          allow_scalar=True, allow_inf=True)
        if self.robot is not None:
            lo = self.robot.lower_position_limits if lo is None else lo
            up = self.robot.upper_position_limits if up is None else up
            if lo is not None and up is not None and np.any(lo > up):
                i = int(np.argmax(lo > up))
                self.p.add(f"limits.position.lower[{i}]", "lower above upper",
                           value=float(lo[i]), expected=f"<= {float(up[i])}")
        out["position"] = (lo, up)
        return out if len(self.p) == before else None

    def _node(self, value: Any) -> dict[str, Any]:
        sec = check_mapping(value, "node", self.p, allowed=NODE_KEYS)
        node = dict(DEFAULT_NODE)
        if self.robot is not None:  # the node's default: redctl/<robot name>
            safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in self.robot.name)
            node["namespace"] = f"redctl/{safe or 'robot'}"
        ns = check_str(sec.get("namespace"), "node.namespace", self.p, default=node["namespace"])
        if ns is not None and (any(c in ns for c in "*$?# ") or ns.startswith("/")
                               or ns.endswith("/") or "//" in ns):
            self.p.add("node.namespace", "not a zenoh key prefix", value=ns,
                       expected="chunks separated by '/', without * $ ? # or spaces")
        node["namespace"] = ns
        for key in ("state_timeout", "target_timeout"):
            node[key] = check_number(sec.get(key), f"node.{key}", self.p, default=node[key],
                                     positive=True)
        for key, (default, low, strict) in NODE_RANGE_KEYS.items():
            value = check_number(sec.get(key), f"node.{key}", self.p, default=default,
                                 positive=strict and low == 0.0, minimum=None if strict else low)
            node[key] = default if value is None else value
        for key in ("listen", "connect"):
            val = sec.get(key)
            val = [val] if isinstance(val, str) else val
            endpoints = check_list(val, f"node.{key}", self.p, what="an endpoint or a list of them")
            node[key] = []
            for i, ep in enumerate(endpoints):
                ep = check_str(ep, f"node.{key}[{i}]", self.p)
                if ep is not None and "/" not in ep:
                    self.p.add(f"node.{key}[{i}]", "not a zenoh endpoint", value=ep,
                               expected="<protocol>/<address>, e.g. tcp/127.0.0.1:7447")
                elif ep is not None:
                    node[key].append(ep)
        zc = sec.get("zenoh_config")
        if isinstance(zc, str):
            path = Path(zc) if Path(zc).is_absolute() else self.base / zc
            if not path.is_file():
                self.p.add("node.zenoh_config", "file not found", value=str(path))
            node["zenoh_config"] = str(path)
        elif isinstance(zc, Mapping):
            node["zenoh_config"] = dict(zc)
        elif zc is not None:
            self.p.add("node.zenoh_config", "wrong type", value=zc,
                       expected="the path of a zenoh JSON5 config file, or a mapping of settings")
        node["wire"] = check_str(sec.get("wire"), "node.wire", self.p, default=node["wire"],
                                 choices=_wire_formats(), kind="wire format")
        node["mode"] = check_str(sec.get("mode"), "node.mode", self.p, default=node["mode"],
                                 choices=NODE_MODES, kind="zenoh mode")
        return node

    # ---------------------------------------------------------------- method
    def _method(self, value: Any) -> tuple[str, dict, Any, list[str], dict[str, dict]]:
        from controller.methods import method_names

        if isinstance(value, str):
            value = {"name": value}
        sec = check_mapping(value, "method", self.p, allowed=METHOD_KEYS)
        known = method_names()
        name = check_str(sec.get("name"), "method.name", self.p, default=DEFAULT_METHOD,
                         choices=known, kind="method")
        options = check_mapping(sec.get("options"), "method.options", self.p,
                                allowed=None)
        options = numbers_in(options)
        weights = options.pop("weights", None)
        self._check_weights(weights, "method.options.weights")
        self._check_options(name, options, "method.options", "method.name", weights=weights)
        fallback, fb_options = [], {}
        entries = check_list(sec.get("fallback"), "method.fallback", self.p,
                             what="a list of method names")
        for i, entry in enumerate(entries):
            path = f"method.fallback[{i}]"
            opts: dict[str, Any] = {}
            if isinstance(entry, Mapping):
                entry = check_mapping(entry, path, self.p, allowed=("name", "options"),
                                      required=("name",))
                opts = numbers_in(check_mapping(entry.get("options"), f"{path}.options", self.p,
                                                allowed=None))
                entry = entry.get("name")
                path = f"{path}.name"
            fb = check_str(entry, path, self.p, choices=[*known, ZERO], kind="fallback method")
            if fb is None:
                continue
            if fb != ZERO:
                self._check_options(fb, opts, f"method.fallback[{i}].options", path, weights=None)
            fallback.append(fb)
            fb_options[fb] = opts
        if ZERO not in fallback:
            fallback.append(ZERO)
            fb_options[ZERO] = {}
        return name or DEFAULT_METHOD, options, weights, fallback, fb_options

    def _check_weights(self, weights: Any, path: str) -> None:
        if weights is None or weights == "inertia":
            return
        if isinstance(weights, list) and weights and isinstance(weights[0], list):
            if self.n is not None and len(weights) != self.n:
                self.p.add(path, "wrong matrix size", value=len(weights),
                           expected=f"{self.n} rows of {self.n}")
            for r, row in enumerate(weights):
                check_vector(row, f"{path}[{r}]", self.p, n=self.n)
            return
        if isinstance(weights, list):
            check_vector(weights, path, self.p, n=self.n, positive=True)
            return
        self.p.add(path, "wrong type", value=weights,
                   expected="'inertia', a list of n positive numbers or an n x n matrix")

    def _check_options(self, name: str | None, options: Mapping[str, Any], path: str,
                       name_path: str, *, weights: Any) -> None:
        """Build the method's ``Options`` from ``options`` and report every bad key and value
        at ``<path>.<key>`` (the key named by the Options dataclass); ``backend`` is checked
        against the installed QP backends, ``weights`` against what the method takes."""
        if name is None:
            return
        from controller.methods import UnknownOptionError, method_class

        opts = dict(options)
        if "backend" in opts:
            installed = installed_backends()
            before = len(self.p)
            check_str(opts["backend"], f"{path}.backend", self.p, choices=installed,
                      kind="QP backend (installed)")
            if len(self.p) != before:
                del opts["backend"]  # reported: the other options may hold more errors
        try:
            cls = method_class(name)
        except ImportError as exc:  # the method's module is missing from this installation
            self.p.add(name_path, f"method not available: {exc}", value=name)
            return
        allowed = ", ".join(cls.Options.names())
        if weights is None and "weights" in opts and cls.weighted:  # a fallback's own weights
            weights = opts.pop("weights")
            self._check_weights(weights, join_path(path, "weights"))
        for key, exc in cls.Options.problems(opts):
            where = path if key is None else join_path(path, key)
            if isinstance(exc, UnknownOptionError):
                self.p.add(where, "unknown option", value=key,
                           expected=f"one of {allowed} for method {name}")
            else:
                _problem_from(self.p, where, exc)
        if weights is not None and not cls.weighted:
            self.p.add(join_path(path, "weights"), f"method {name} takes no weights", value=weights,
                       expected=f"one of {allowed}")

    # ---------------------------------------------------------------- stack and objectives
    def _stack(self, value: Any) -> list[tuple[str, list]] | None:
        from tasks import TASK_TYPES

        levels = check_list(value, "stack", self.p, what="a list of levels")
        if isinstance(value, list) and not levels:
            self.p.add("stack", "empty stack", expected="at least one level")
        before = len(self.p)
        out, level_names, task_names = [], set(), set()
        for i, lev in enumerate(levels):
            path = f"stack[{i}]"
            lev = check_mapping(lev, path, self.p, allowed=("name", "tasks"),
                                required=("name", "tasks"))
            lname = check_str(lev.get("name"), f"{path}.name", self.p, default=f"level{i + 1}")
            if lname in level_names:
                self.p.add(f"{path}.name", "duplicate level name", value=lname)
            level_names.add(lname)
            tasks = check_list(lev.get("tasks"), f"{path}.tasks", self.p, what="a list of tasks")
            if "tasks" in lev and not tasks and isinstance(lev.get("tasks"), list):
                self.p.add(f"{path}.tasks", "empty level", expected="at least one task")
            built = []
            for j, spec in enumerate(tasks):
                task = self._item(spec, f"{path}.tasks[{j}]", TASK_TYPES, "task type", task_names,
                                  name_required=True)
                self.declared = set(task_names)
                built.append(task)
            out.append((lname, built))
        return out if len(self.p) == before else None

    def _objectives(self, value: Any) -> list | None:
        from tasks import OBJECTIVE_TYPES

        before = len(self.p)
        names: set[str] = set()
        out = [self._item(spec, f"objectives[{k}]", OBJECTIVE_TYPES, "objective type", names,
                          name_required=False)
               for k, spec in enumerate(check_list(value, "objectives", self.p,
                                                   what="a list of objectives"))]
        return out if len(self.p) == before else None

    def _item(self, spec: Any, path: str, registry: Mapping[str, type], kind: str,
              names: set[str], *, name_required: bool) -> Any:
        """Validate one ``{type, name, ...params}`` entry against its class; build it."""
        if not isinstance(spec, Mapping):
            self.p.add(path, "wrong type", value=spec, expected="a mapping {type, name, ...}")
            return None
        ttype = check_str(spec.get("type"), f"{path}.type", self.p, choices=sorted(registry),
                          kind=kind)
        if "type" not in spec:
            self.p.add(f"{path}.type", "missing required key", expected="one of "
                       + ", ".join(sorted(registry)))
        if name_required and "name" not in spec:
            self.p.add(f"{path}.name", "missing required key")
        name = check_str(spec.get("name"), f"{path}.name", self.p, default=ttype)
        if name is not None:
            if name in names:
                self.p.add(f"{path}.name", "duplicate name", value=name)
            names.add(name)
        if ttype is None:
            return None
        cls = registry[ttype]
        allowed, required, var_kw = parameters_of(cls, skip=2)
        params = {k: v for k, v in spec.items() if k not in ("type", "name")}
        if not var_kw:
            for key in list(params):
                if key not in allowed:
                    self.p.add(join_path(path, key), "unknown key", value=key,
                               expected=f"one of type, name, {', '.join(allowed)} ({ttype})")
                    del params[key]  # still build it from the known keys: more errors found
        missing = [key for key in required if key not in params]
        for key in missing:
            self.p.add(join_path(path, key), f"missing required key of {ttype}")
        if self.robot is None or missing or name is None:
            return None
        params = numbers_in(params)
        failed = False
        while True:  # one constructor error at a time: drop the bad optional key, try again
            try:
                item = cls(name, self.robot, **params)
                break
            except (RedctlError, TypeError, ValueError) as exc:
                where = _error_path(path, params, allowed, exc)
                key = where[len(path) + 1:].split("[", 1)[0].split(".", 1)[0] \
                    if where.startswith(path + ".") else None
                if failed and key not in params:
                    return None  # a consequence of a key dropped below, not a new error
                _problem_from(self.p, where, exc)
                failed = True
                if key not in params or key in required:
                    return None
                del params[key]  # the other keys may hold more errors: report them too
        if failed:
            return None
        self.built[item.name] = item
        return item

    def _make_stack(self, levels: list, objectives: list, dt: float, limits: dict,
                    weights: Any) -> Any:
        from controller.stack import Stack

        robot = self.robot
        if limits["velocity"] is not None:
            robot.velocity_limits = _read_only(limits["velocity"])
        if limits["acceleration"] is not None:
            robot.acceleration_limits = _read_only(limits["acceleration"])
        lo, up = limits["position"]
        robot.lower_position_limits, robot.upper_position_limits = _read_only(lo), _read_only(up)
        try:
            return Stack(robot, levels, objectives, dt=dt, weights=weights,
                         position_margin=self.margin)
        except RedctlError as exc:
            self.p.add("stack", str(exc))
        return None

    def _check_chain(self, stack: Any, q0: np.ndarray | None, method: str, options: dict,
                     fallback: list[str], fb_options: dict[str, dict]) -> None:
        """Evaluate the stack once (at q0, else the robot's neutral q) and ask every method of
        the chain, built from its validated options, whether it can take a stack of that
        shape (:meth:`Method.check`; nothing is solved)."""
        from controller.methods import OptionError
        from controller.runtime import build_method

        q = q0 if q0 is not None else self.robot.q.copy()
        try:
            ev = stack.evaluate(q)
        except RedctlError as exc:
            self.p.add("q0" if q0 is not None else "stack", f"the stack does not evaluate: {exc}")
            return
        chain = [(method, "method", {k: v for k, v in options.items() if k != "weights"})]
        chain += [(fb, f"method.fallback[{i}]", fb_options.get(fb, {}))
                  for i, fb in enumerate(fallback) if fb != ZERO]
        for name, path, opts in chain:
            try:
                obj, _ = build_method(name, opts)
                obj.check(obj.taken(ev.levels), ev.box)
            except OptionError as exc:
                self.p.add(f"{path}.options.{exc.option}", str(exc))
            except (MethodError, InputError) as exc:
                self.p.add(f"{path}.name" if path == "method" else path,
                           f"method {name} cannot solve this stack: {exc}")

    def _targets(self, value: Any, stack: Any) -> dict[str, dict[str, Any]]:
        sec = check_mapping(value, "targets", self.p, allowed=None)
        out: dict[str, dict[str, Any]] = {}
        for tname, fields in sec.items():
            path = join_path("targets", tname)
            fields = check_mapping(fields, path, self.p, allowed=None)
            values = {k: numbers_in(v) for k, v in fields.items()}
            for key, val in values.items():
                if isinstance(val, (int, float)) and not isinstance(val, bool):
                    values[key] = [float(val)]
                check_vector(values[key], join_path(path, key), self.p, n=None)
            out[str(tname)] = values
            if tname not in self.declared:
                self.p.add(path, "unknown task", value=tname,
                           expected="one of " + ", ".join(sorted(self.declared)))
                continue
            task = stack.tasks[tname] if stack is not None else self.built.get(tname)
            if task is None:
                continue
            for key, val in values.items():
                try:
                    task.set_target(**{key: val})
                except (RedctlError, TypeError, ValueError) as exc:
                    _problem_from(self.p, join_path(path, key), exc)
        return out


def installed_backends() -> list[str]:
    """Names of the installed QP backends (``controller.qp.installed_backends()``)."""
    from controller.qp import installed_backends as _installed

    return list(_installed())


def _wire_formats() -> list[str] | None:
    """Wire formats the node offers, if its package is present (else any string is accepted)."""
    try:
        from controller.node import WIRE_FORMATS  # type: ignore[attr-defined]
    except ImportError:
        return None
    return list(WIRE_FORMATS)


__all__ = [
    "ZERO",
    "RedctlConfig",
    "installed_backends",
    "load_config",
    "parameters_of",
    "read_source",
]


def _read_only(values: np.ndarray) -> np.ndarray:
    """A read-only copy: a robot's limit arrays are replaced, never edited in place (tasks
    cache what they derive from them by identity)."""
    arr = np.array(values, dtype=float)
    arr.flags.writeable = False
    return arr
