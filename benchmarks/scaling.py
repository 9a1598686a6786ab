"""Time the planar scaling benches (n = 7..100 joints, 1..5 levels).

Runs ``redctl bench --only scaling_n,scaling_levels``.

Usage: ``.venv/bin/python benchmarks/scaling.py [--cycles N] [--json]``; any ``redctl bench``
option may follow. See docs/performance.md.
"""

from __future__ import annotations

import sys

from controller.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--only", "scaling_n,scaling_levels", *sys.argv[1:]]))
