"""QP backends by name: ``get_backend("daqp")``, ``installed_backends()``.

Every backend solves the same small dense QP (see :mod:`controller.qp.base`) and is a
singleton per name, so the solver objects it caches per problem shape are reused across
control cycles.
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


def installed_backends() -> list[str]:
    """Names of the backends whose solver package can be imported, in registry order."""
    return [name for name in BACKENDS if importlib.util.find_spec(_PACKAGES[name]) is not None]


def backend_class(name: str) -> type[QPBackend]:
    """The backend class called ``name``; an unknown or missing one lists the installed."""
    if name not in BACKENDS or importlib.util.find_spec(_PACKAGES[name]) is None:
        raise UnknownNameError("QP backend", name, installed_backends())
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


__all__ = ["BACKENDS", "DEFAULT_BACKEND", "QPBackend", "QPResult", "backend_class", "get_backend",
           "installed_backends"]


def reset_backends() -> None:
    """Drop every cached solver object of every backend (and so their warm starts).

    A solve then no longer depends on what was solved before in this process (warm starts
    change answers within the backends' tolerances, ~1e-6): for reproducible comparisons.
    """
    for inst in _INSTANCES.values():
        inst.reset()
