"""controller.blas: the loaded OpenBLAS pools are found and pinned, read back by their getters.

Run in a fresh interpreter, so the counts this test sets do not leak into the rest of the
suite, and so that the libraries are loaded by importing numpy and scipy as a user would.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import json, os
from controller.blas import blas_threads, limit_blas_threads, loaded_openblas
two = limit_blas_threads(2)       # imports numpy and scipy.linalg, then sets
one = limit_blas_threads(1)
print(json.dumps({"after": loaded_openblas(), "two": two, "one": one,
                  "read": blas_threads()}))
"""


def test_every_loaded_openblas_is_set_and_reads_back_the_count():
    run = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, check=True)
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["after"], "numpy and scipy wheels ship OpenBLAS on Linux"
    assert set(out["two"]) == set(out["one"]) == set(out["read"]) and out["one"]
    assert set(out["two"].values()) == {2}, out  # the setter really changes the pool
    assert set(out["one"].values()) == {1} and out["read"] == out["one"]
