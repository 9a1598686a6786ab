"""The redctl exception tree: one base, subclasses that carry the data of the failure."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class RedctlError(Exception):
    """Base of every error redctl raises on purpose."""


class ModelError(RedctlError):
    """A robot model could not be built (DH table, URDF, example-robot-data name).

    Args:
        message: the error text.
        source: where the model came from (a URDF path, ``"dh"``, ``"example-robot-data"``),
            kept as ``source``; None when not known.
        field: the joint or DH-table entry at fault (e.g. ``"joints[1].a"``), kept as
            ``field``; None when not one.
    """

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        super().__init__(message)
        self.source = source
        self.field = field


class UnknownNameError(RedctlError, KeyError):
    """A name (frame, joint, model, method, backend, task type) is not known.

    Attributes:
        kind: what was looked up, e.g. ``"frame"``.
        name: the name that was asked for.
        known: the names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, known: Sequence[str]):
        self.kind = kind
        self.name = name
        self.known = sorted(str(k) for k in known)
        shown = ", ".join(self.known[:40]) + (" ..." if len(self.known) > 40 else "")
        super().__init__(f"unknown {kind} {name!r}; known: {shown}")

    def __str__(self) -> str:  # KeyError would repr() the message otherwise
        return self.args[0]


class InputError(RedctlError, ValueError):
    """A numeric input has the wrong shape or non-finite values.

    Attributes:
        what: the name of the input (``"q"``, ``"level 'ee' A"``, ``"box"``).
        expected: what was expected (shape, range).
        got: what was found.

    Args:
        what: the name of the input (:attr:`what`).
        expected: what was expected (:attr:`expected`).
        got: what was found (:attr:`got`).
        detail: text appended to the message in parentheses (not kept as an attribute).
    """

    def __init__(self, what: str, expected: Any, got: Any, *, detail: str = ""):
        self.what = what
        self.expected = expected
        self.got = got
        msg = f"{what}: expected {expected}, got {got}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class NonFiniteRowsError(InputError):
    """A level's rows came out NaN or inf this cycle (usually from an absurd target).

    Attributes:
        level: the level's name.
        tasks: names of the tasks of that level whose own rows are not finite.

    Args:
        level: the level's name (:attr:`level`).
        tasks: the tasks whose own rows are not finite (:attr:`tasks`, as a tuple).
        detail: text appended to the message in parentheses.
    """

    def __init__(self, level: str, tasks: Sequence[str], *, detail: str = ""):
        super().__init__(f"level {level!r}", "finite rows", "NaN or inf", detail=detail)
        self.level = level
        self.tasks = tuple(tasks)


class ConfigError(RedctlError):
    """One or more errors in a YAML configuration.

    Attributes:
        file: the YAML file (or ``"<string>"``).
        problems: list of :class:`ConfigProblem`; every one is reported in the message.
    """

    def __init__(self, file: str, problems: Sequence[ConfigProblem]):
        self.file = file
        self.problems = list(problems)
        lines = [f"{file}: {len(self.problems)} error(s)"]
        lines += [f"  {p}" for p in self.problems]
        super().__init__("\n".join(lines))


class ConfigProblem:
    """One problem in a configuration: the YAML path, the value found and what was expected.

    Args:
        path: the YAML path of the value, e.g. ``"stack[0].tasks[1].gain"`` (``path``).
        message: what is wrong (``message``).
        value: the value found, or None when there is none to show (``value``).
        expected: what was expected, or "" (``expected``).
    """

    __slots__ = ("expected", "message", "path", "value")

    def __init__(self, path: str, message: str, *, value: Any = None, expected: str = ""):
        self.path = path
        self.message = message
        self.value = value
        self.expected = expected

    def __str__(self) -> str:
        text = f"{self.path}: {self.message}"
        if self.expected:
            text += f" (expected {self.expected}"
            text += f", got {self.value!r})" if self.value is not None else ")"
        elif self.value is not None:
            text += f" (got {self.value!r})"
        return text

    def __repr__(self) -> str:
        return f"ConfigProblem({self!s})"


class MethodError(RedctlError):
    """A method cannot handle the stack it was given (e.g. an inequality level for pinv).

    Args:
        method: the method's name, kept as ``method`` and prefixed to the message.
        message: what the method cannot handle.
        level: the name of the level at fault, kept as ``level``; None when not one.
    """

    def __init__(self, method: str, message: str, *, level: str | None = None):
        self.method = method
        self.level = level
        super().__init__(f"{method}: {message}")


class SolverError(RedctlError):
    """A QP backend failed or reported the problem infeasible.

    Attributes:
        backend: backend name.
        level: index or name of the level being solved, if any.
        status: the backend's own status text.

    Args:
        backend: backend name (:attr:`backend`).
        message: what failed; the error text is ``"<backend>: <message> [status <status>]"``.
        level: the level being solved, or None (:attr:`level`).
        status: the backend's status text, or "" (:attr:`status`).
    """

    def __init__(self, backend: str, message: str, *, level: Any = None, status: str = ""):
        self.backend = backend
        self.level = level
        self.status = status
        super().__init__(f"{backend}: {message}" + (f" [status {status}]" if status else ""))


class WireError(RedctlError):
    """A message on the wire could not be decoded (malformed, wrong length, non-finite)."""
