"""QP backends by name: ``get_backend("daqp")``, ``installed_backends()``.

Every backend solves the same small dense QP (see :mod:`controller.qp.base`) and is a
singleton per name, so the solver objects it caches per problem shape are reused across
control cycles.

Two kinds of names: the native adapters of :data:`BACKENDS` (``daqp``, ``proxqp``, ``osqp``,
``quadprog``, and any added with :func:`register_backend`), and ``"qpsolvers:<name>"`` for
each solver qpsolvers reports installed (``qpsolvers:clarabel``, ``qpsolvers:piqp``, ...,
also those a native adapter covers, e.g. ``qpsolvers:daqp``, as a cross-check): see
:mod:`controller.qp.qpsolvers_backend`.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

from controller.errors import UnknownNameError
from controller.qp.base import QPBackend, QPResult

#: backend name -> (module, class)
BACKENDS: dict[str, tuple[str, str]] = {
    "daqp": ("controller.qp.daqp", "DaqpBackend"),
    "proxqp": ("controller.qp.proxqp", "ProxqpBackend"),
    "osqp": ("controller.qp.osqp", "OsqpBackend"),
    "quadprog": ("controller.qp.quadprog", "QuadprogBackend"),
}

#: the default backend of :func:`controller.methods.hqp.hqp` (chosen from benchmarks/hqp_micro.py)
DEFAULT_BACKEND = "daqp"

_PACKAGES = {"daqp": "daqp", "proxqp": "proxsuite", "osqp": "osqp", "quadprog": "quadprog"}
_INSTANCES: dict[str, QPBackend] = {}
_CLASSES: dict[str, type[QPBackend]] = {}  # the classes register_backend was given as such

#: prefix of the names of the qpsolvers backends (``"qpsolvers:clarabel"``)
QPSOLVERS_PREFIX = "qpsolvers:"
#: the qpsolvers solvers of the ``solvers`` extra (``pip install redctl[solvers]``), which
#: the backend agreement tests run on; highs (highspy) was left out: HiGHS 1.16's QP solver
#: cycled on hqp's slack QPs and returned wrong points there (which the KKT check rejects)
EXTRA_SOLVERS = ("clarabel", "piqp")
_QPSOLVERS: list[str] | None = None  # the qpsolvers names, found once (importing costs ~0.4 s)


def register_backend(name: str, target: type[QPBackend] | str, *, package: str | None = None) -> None:
    """Make the backend ``target`` available as ``name`` (YAML, ``--solver``, ``get_backend``).

    Args:
        name: the registry name (not starting with ``"qpsolvers:"``); an existing one is
            replaced (its cached instance dropped).
        target: the :class:`QPBackend` subclass, or ``"module:Class"`` to import it lazily.
        package: the module that must be importable for the backend to count as installed;
            default the class's ``package`` (required with a ``"module:Class"`` string).

    Raises:
        ValueError: a ``qpsolvers:`` name, a string that is not ``"module:Class"``, or no
            package for a string target.
    """
    if name.startswith(QPSOLVERS_PREFIX):
        raise ValueError(f"{name!r}: the {QPSOLVERS_PREFIX}<name> backends are built in")
    if isinstance(target, str):
        module, sep, cls = target.partition(":")
        if not sep or not module or not cls or package is None:
            raise ValueError(f"{target!r}: expected 'module:Class' and a package")
        _CLASSES.pop(name, None)
    else:
        module, cls = target.__module__, target.__qualname__
        package = package or target.package
        _CLASSES[name] = target
    BACKENDS[name] = (module, cls)
    _PACKAGES[name] = package
    _INSTANCES.pop(name, None)


def native_backends() -> list[str]:
    """Names of the installed backends of :data:`BACKENDS` (no qpsolvers ones), in order."""
    return [name for name in BACKENDS if importlib.util.find_spec(_PACKAGES[name]) is not None]


def qpsolvers_backends() -> list[str]:
    """``"qpsolvers:<name>"`` for each solver qpsolvers reports installed, sorted by name."""
    global _QPSOLVERS
    if _QPSOLVERS is None:
        if importlib.util.find_spec("qpsolvers") is None:
            _QPSOLVERS = []
        else:
            from controller.qp.qpsolvers_backend import available_solvers

            _QPSOLVERS = [QPSOLVERS_PREFIX + s for s in available_solvers()]
    return list(_QPSOLVERS)


def installed_backends() -> list[str]:
    """Every installed backend: the native ones in registry order, then the qpsolvers ones."""
    return native_backends() + qpsolvers_backends()


def verified_backends() -> list[str]:
    """The installed native backends and the installed ones of :data:`EXTRA_SOLVERS`.

    The backends the test suite checks against each other on hqp's problems (seed Ex. 3,
    the random stacks, the random suite); the other qpsolvers backends are KKT-checked all
    the same, but only on small QPs by the tests.
    """
    return native_backends() + [b for b in (QPSOLVERS_PREFIX + s for s in EXTRA_SOLVERS)
                                if b in qpsolvers_backends()]


def is_installed(name: str) -> bool:
    """Whether ``name`` is an installed backend (qpsolvers is imported only for its names)."""
    if name.startswith(QPSOLVERS_PREFIX):
        return name in qpsolvers_backends()
    return name in BACKENDS and importlib.util.find_spec(_PACKAGES[name]) is not None


def backend_class(name: str) -> type[QPBackend]:
    """The backend class called ``name``; an unknown or missing one lists the installed."""
    if not is_installed(name):
        raise UnknownNameError("QP backend", name, installed_backends())
    if name.startswith(QPSOLVERS_PREFIX):
        from controller.qp.qpsolvers_backend import solver_class

        return solver_class(name[len(QPSOLVERS_PREFIX):])
    if name in _CLASSES:
        return _CLASSES[name]
    module, cls = BACKENDS[name]
    return getattr(importlib.import_module(module), cls)


def get_backend(name: str | None = None, **settings: Any) -> QPBackend:
    """The shared backend instance called ``name`` (``DEFAULT_BACKEND`` when None).

    With ``settings`` a new, private instance with those settings is returned instead (its
    solver objects are not shared).
    """
    name = DEFAULT_BACKEND if name is None else name
    if settings:
        return backend_class(name)(**settings)
    inst = _INSTANCES.get(name)
    if inst is None:
        inst = _INSTANCES[name] = backend_class(name)()
    return inst


__all__ = ["BACKENDS", "DEFAULT_BACKEND", "EXTRA_SOLVERS", "QPSOLVERS_PREFIX", "QPBackend", "QPResult",
           "backend_class", "get_backend", "installed_backends", "is_installed", "native_backends",
           "qpsolvers_backends", "register_backend", "verified_backends"]


def reset_backends() -> None:
    """Drop every cached solver object of every backend (and so their warm starts).

    A solve then no longer depends on what was solved before in this process (warm starts
    change answers within the backends' tolerances, ~1e-6): for reproducible comparisons.
    """
    for inst in _INSTANCES.values():
        inst.reset()
