"""redctl: a QP-based redundancy controller for robot manipulators.

The public API is re-exported here lazily, so ``import controller`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

from controller._version import __version__
from controller.errors import (
    ConfigError,
    ConfigProblem,
    InputError,
    MethodError,
    ModelError,
    RedctlError,
    SolverError,
    UnknownNameError,
    WireError,
)
from controller.guard import CycleResult
from controller.methods.base import METHOD_MODULES
from controller.problem import Box, Level, Solution, SolutionStatus

_LAZY: dict[str, str] = {
    # methods: each free function from its module (the registry's table), and the registry
    **METHOD_MODULES,
    "get_method": "controller.methods",
    "method_names": "controller.methods",
    "method_class": "controller.methods",
    "register": "controller.methods",
    "Method": "controller.methods",
    "MethodOptions": "controller.methods",
    "LevelsTaken": "controller.methods",
    "OptionError": "controller.methods",
    # linear algebra
    "weighted_pinv": "controller.linalg",
    "damped_pinv": "controller.linalg",
    "pinv_svd": "controller.linalg",
    "null_space_projector": "controller.linalg",
    # robot and calibration
    "Robot": "controller.robot",
    "DHJoint": "controller.dh",
    "calibration_regressor": "controller.calibration",
    "calibrate": "controller.calibration",
    # configuration, stack, runtime
    "load_config": "controller.config",
    "Stack": "controller.stack",
    "Controller": "controller.runtime",
    "cycle_box": "controller.bounds",
}

__all__ = [  # noqa: PLE0604 (the _LAZY keys are strings)
    "__version__", "RedctlError", "ConfigError", "ConfigProblem", "InputError", "MethodError",
    "ModelError", "SolverError", "UnknownNameError", "WireError", "Box", "Level", "Solution",
    "SolutionStatus", "CycleResult", *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'controller' has no attribute {name!r}")
