"""Time the Panda closed loops (every method, every hqp backend).

Runs ``redctl bench --only panda_pose,panda_3level,hqp_backends``.

Usage: ``.venv/bin/python benchmarks/panda_loop.py [--cycles N] [--json]``; any ``redctl bench``
option may follow. See docs/performance.md.
"""

from __future__ import annotations

import sys

from controller.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--only", "panda_pose,panda_3level,hqp_backends", *sys.argv[1:]]))
