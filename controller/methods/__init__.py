"""Redundancy-resolution methods, as method objects and as free functions.

:class:`~controller.methods.base.Method` objects are built once with their validated options;
the free functions are ``f(levels, box, *, gradient=None, **options) -> Solution``.

Each method module registers its class (:func:`register`); :func:`method_class` imports a
built-in method's module on first use, so ``import controller.methods`` stays cheap.
"""

from __future__ import annotations

from collections.abc import Callable

from controller.errors import UnknownNameError
from controller.methods import base
from controller.methods.base import *  # the package re-exports base's public names
from controller.methods.base import method_class, method_names


def get_method(name: str) -> Callable:
    """The free function of the method called ``name``.

    That is its module's function of the same name; for a registered class without one, an
    instance with default options, callable alike.

    Raises:
        UnknownNameError: an unknown ``name`` (the error lists the known ones).
    """
    import importlib

    if name not in method_names():
        raise UnknownNameError("method", name, method_names())
    cls = method_class(name)
    func = getattr(importlib.import_module(cls.__module__), name, None)
    return func if callable(func) else cls()


__all__ = [*base.__all__, "get_method"]  # noqa: PLE0604 (base.__all__ holds strings)
