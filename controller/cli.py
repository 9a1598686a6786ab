"""``redctl``: the command-line entry point, dispatching to subcommand modules.

Each entry of :data:`SUBCOMMANDS` names a module (``"pkg.mod"``) or an object in a module
(``"pkg.mod:attr"``) that exposes ``add_arguments(parser)`` and ``run(args) -> int``, and
optionally ``HELP`` (one line; else the first docstring line). Adding a subcommand is one line
in the table and one module; an entry whose module does not import is hidden.

Exit codes: 0 success; 2 invalid input (bad YAML, unknown name, bad numbers: the message,
naming the YAML path, goes to stderr); 1 any other redctl error (solver, method); 130 on
Ctrl-C. A :class:`~controller.errors.RedctlError` never shows a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import Any

from controller._version import __version__
from controller.errors import (
    ConfigError,
    InputError,
    ModelError,
    RedctlError,
    UnknownNameError,
    WireError,
)

#: subcommand name -> "module" or "module:attribute" exposing add_arguments / run
SUBCOMMANDS: dict[str, str] = {
    "solve": "controller.cli_solve:solve",
    "validate": "controller.cli_solve:validate",
    "methods": "controller.cli_solve:methods",
    "serve": "controller.node.cli_serve",
    "sim": "controller.node.cli_sim",
    "demo": "controller.node.cli_demo",
    "view": "controller.view.cli",
    "compare": "controller.compare.cli",
    "bench": "controller.bench.cli",
}

#: errors that mean "the input is invalid" (exit code 2)
INPUT_ERRORS = (ConfigError, InputError, UnknownNameError, ModelError, WireError)
EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_INTERRUPT = 0, 1, 2, 130


def load_subcommand(name: str) -> Any | None:
    """The object behind ``SUBCOMMANDS[name]``, or None when its module does not import."""
    target = SUBCOMMANDS[name]
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError:
        return None
    obj = getattr(module, attr, None) if attr else module
    if obj is None or not hasattr(obj, "add_arguments") or not hasattr(obj, "run"):
        return None
    return obj


def _help_of(obj: Any) -> str:
    text = getattr(obj, "HELP", None) or (getattr(obj, "__doc__", None) or "").strip()
    return text.splitlines()[0] if text else ""


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every importable subcommand (or just ``only``)."""
    parser = argparse.ArgumentParser(
        prog="redctl",
        description="QP-based redundancy controller for robot manipulators.")
    parser.add_argument("--version", action="version", version=f"redctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        if only is not None and name != only:
            continue
        obj = load_subcommand(name)
        if obj is None:
            continue
        help_text = _help_of(obj)
        p = sub.add_parser(name, help=help_text, description=help_text)
        obj.add_arguments(p)
        p.set_defaults(_run=obj.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``redctl`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # fast path: a known subcommand imports only its own module
    only = argv[0] if argv and argv[0] in SUBCOMMANDS and load_subcommand(argv[0]) else None
    parser = build_parser(only)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_help(sys.stderr)
        return EXIT_INPUT
    try:
        return int(run(args) or 0)
    except INPUT_ERRORS as exc:
        print(f"redctl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except RedctlError as exc:
        print(f"redctl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print(f"redctl {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
