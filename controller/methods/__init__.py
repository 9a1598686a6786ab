"""Redundancy-resolution methods: all ``f(levels, box, *, gradient=None, **options) -> Solution``."""

from __future__ import annotations

import importlib
from collections.abc import Callable

from controller.errors import UnknownNameError

#: method name -> module that defines a function of the same name
METHOD_MODULES: dict[str, str] = {
    "pinv": "controller.methods.pinv",
    "task_priority": "controller.methods.task_priority",
    "augmented": "controller.methods.augmented",
    "reduced_gradient": "controller.methods.reduced_gradient",
    "sns": "controller.methods.sns",
    "hqp": "controller.methods.hqp",
}


def get_method(name: str) -> Callable:
    """The method function called ``name``; an unknown name lists the known ones."""
    if name not in METHOD_MODULES:
        raise UnknownNameError("method", name, METHOD_MODULES)
    module = importlib.import_module(METHOD_MODULES[name])
    return getattr(module, name)


def method_names() -> list[str]:
    """Names of every method, in a fixed order."""
    return list(METHOD_MODULES)
