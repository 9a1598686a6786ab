"""Time pink on the Panda closed loop, against hqp and sns in the same run.

Runs ``redctl bench --only peer_pink``.

Usage: ``.venv/bin/python benchmarks/peer_pink.py [--cycles N] [--json]``; any ``redctl bench``
option may follow. See docs/performance.md.
"""

from __future__ import annotations

import sys

from controller.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--only", "peer_pink", *sys.argv[1:]]))
