"""The compiled fixed cost of a cycle (``controller/_cycle_kernel.pyx``), when it is built.

``KERNEL`` is the compiled module, or None where setup.py could not compile it; then every
caller runs its Python reference (the task fills, the box, the guard as written in their
modules), which computes the same numbers. The callers bind the functions they use at import
(None when not compiled), so a test can switch one off by setting that name to None.
"""

from __future__ import annotations

from types import ModuleType

KERNEL: ModuleType | None
try:
    from controller import _cycle_kernel as KERNEL
except ImportError:  # not compiled: the Python references run
    KERNEL = None

#: whether the kernel is compiled (``redctl bench`` prints it)
COMPILED = KERNEL is not None

__all__ = ["COMPILED", "KERNEL"]
