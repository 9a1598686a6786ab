"""Pin the BLAS thread pools of the loaded OpenBLAS libraries (numpy's and scipy's).

A control cycle multiplies small matrices; OpenBLAS splits products of a few hundred columns
over its thread pool, which on 2 shared cores costs far more than it saves (measured on the
planar 100R chain: mean cycle 17 ms with the default pool, 0.85 ms with one thread; see
docs/performance.md). ``OPENBLAS_NUM_THREADS`` only works before numpy is imported, so this
calls the libraries' ``*openblas_set_num_threads*`` entry points directly (Linux:
the loaded libraries are read from ``/proc/self/maps``).
"""

from __future__ import annotations

import ctypes
import os

#: entry points, by OpenBLAS build (plain, scipy-openblas32, scipy-openblas64)
_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads",
            "scipy_openblas_set_num_threads64_")
_GETTERS = ("openblas_get_num_threads", "scipy_openblas_get_num_threads",
            "scipy_openblas_get_num_threads64_")


def loaded_openblas() -> list[str]:
    """Paths of the OpenBLAS shared libraries mapped into this process (empty off Linux)."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line and ".so" in line}
    except OSError:
        return []
    return sorted(p for p in paths if os.path.isfile(p))


def _first(lib: ctypes.CDLL, names: tuple[str, ...]) -> object | None:
    for name in names:
        fn = getattr(lib, name, None)
        if fn is not None:
            return fn
    return None


def blas_threads() -> dict[str, int]:
    """Thread count of each loaded OpenBLAS library (by file name)."""
    out = {}
    for path in loaded_openblas():
        getter = _first(ctypes.CDLL(path), _GETTERS)
        if getter is not None:
            getter.restype = ctypes.c_int
            out[os.path.basename(path)] = int(getter())
    return out


def limit_blas_threads(count: int = 1) -> dict[str, int]:
    """Set every loaded OpenBLAS library to ``count`` threads; returns the new counts.

    numpy and scipy.linalg are imported first, so both their libraries are loaded.
    """
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401

    for path in loaded_openblas():
        setter = _first(ctypes.CDLL(path), _SETTERS)
        if setter is not None:
            setter.argtypes = [ctypes.c_int]
            setter(int(count))
    return blas_threads()
