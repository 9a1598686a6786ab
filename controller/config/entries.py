"""One ``{type, name, ...parameters}`` entry of ``stack:`` or ``objectives:``, built.

The YAML keys of an entry are the keyword parameters of its class's constructor (after
``name, robot``): :func:`parameters_of` reads them from the signature, :func:`build_entry`
checks the keys and builds the task or objective, turning a constructor error into a problem
at the YAML path of the parameter it names (``stack[0].tasks[1].axes[2]``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

from controller.config.schema import Problems, check_str, join_path, numbers_in
from controller.errors import RedctlError, UnknownNameError
from controller.robot import Robot


def parameters_of(factory: Callable, *, skip: int) -> tuple[list[str], list[str], bool]:
    """(allowed keyword names, required names, takes ``**kwargs``) of a constructor or function.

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


def build_entry(spec: Any, path: str, registry: Mapping[str, type], kind: str,
                names: set[str], robot: Robot | None, problems: Problems, *,
                name_required: bool) -> Any:
    """Validate one ``{type, name, ...params}`` entry against its class and build it.

    Args:
        spec: the raw entry.
        path: its YAML path (``stack[1].tasks[0]``).
        registry: YAML type name -> class (``tasks.TASK_TYPES`` / ``OBJECTIVE_TYPES``).
        kind: what a type is, in messages (``"task type"``).
        names: the names seen so far in this section; the entry's name is added (a second
            entry of the same name is a problem).
        robot: the robot, or None when it could not be built (the keys are still checked).
        problems: collects every problem of the entry; each bad optional parameter is
            reported, not only the first one.
        name_required: whether ``name`` must be given (else it defaults to the type).

    Returns:
        The task or objective, or None after a problem.
    """
    p = problems
    if not isinstance(spec, Mapping):
        p.add(path, "wrong type", value=spec, expected="a mapping {type, name, ...}")
        return None
    ttype = check_str(spec.get("type"), f"{path}.type", p, choices=sorted(registry), kind=kind)
    if "type" not in spec:
        p.add(f"{path}.type", "missing required key", expected="one of "
              + ", ".join(sorted(registry)))
    if name_required and "name" not in spec:
        p.add(f"{path}.name", "missing required key")
    name = check_str(spec.get("name"), f"{path}.name", p, default=ttype)
    if name is not None:
        if name in names:
            p.add(f"{path}.name", "duplicate name", value=name)
        names.add(name)
    if ttype is None:
        return None
    cls = registry[ttype]
    allowed, required, var_kw = parameters_of(cls, skip=2)
    params = {k: v for k, v in spec.items() if k not in ("type", "name")}
    if not var_kw:
        for key in list(params):
            if key not in allowed:
                p.add(join_path(path, key), "unknown key", value=key,
                      expected=f"one of type, name, {', '.join(allowed)} ({ttype})")
                del params[key]  # still build it from the known keys: more errors found
    missing = [key for key in required if key not in params]
    for key in missing:
        p.add(join_path(path, key), f"missing required key of {ttype}")
    if robot is None or missing or name is None:
        return None
    params = numbers_in(params)
    failed = False
    while True:  # one constructor error at a time: drop the bad optional key, try again
        try:
            item = cls(name, robot, **params)
            break
        except (RedctlError, TypeError, ValueError) as exc:
            where = _error_path(path, params, allowed, exc)
            key = where[len(path) + 1:].split("[", 1)[0].split(".", 1)[0] \
                if where.startswith(path + ".") else None
            if failed and key not in params:
                return None  # a consequence of a key dropped below, not a new error
            p.error(where, exc)
            failed = True
            if key not in params or key in required:
                return None
            del params[key]  # the other keys may hold more errors: report them too
    return None if failed else item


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
