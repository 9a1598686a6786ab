"""Load and validate a redctl YAML configuration (schema: docs/yaml.md).

``load_config(path | mapping)`` checks everything (keys, types, vector lengths, frames, task
types, methods, backends, targets) and raises one :class:`~controller.errors.ConfigError` that
lists every problem with its YAML path (``stack[1].tasks[0].frame``), the value found and what
was expected.

One module per section, each checking its part and building it: :mod:`.robot`,
:mod:`.control`, :mod:`.limits`, :mod:`.method`, :mod:`.stack` (with :mod:`.entries`, one
task or objective), :mod:`.objectives`, :mod:`.targets`, :mod:`.node`; :mod:`.schema` holds
the YAML reading, the type checkers and the number expressions; :mod:`.loader` runs them.
"""

from __future__ import annotations

from controller.config.control import CONTROL_KEYS, DEFAULT_RATE_HZ, Control
from controller.config.entries import parameters_of
from controller.config.limits import LIMIT_KEYS, Limits
from controller.config.loader import (
    TOP_KEYS,
    RedctlConfig,
    build_config,
    load_config,
    read_source,
)
from controller.config.method import (
    DEFAULT_METHOD,
    METHOD_KEYS,
    MethodChoice,
    installed_backends,
)
from controller.config.node import (
    DEFAULT_NODE,
    NODE_DEFAULT_RATE_HZ,
    NODE_KEYS,
    NODE_MODES,
    NODE_RANGE_KEYS,
    NodeSettings,
)
from controller.config.robot import DH_KEYS, ROBOT_KEYS
from controller.config.schema import Problems
from controller.methods import ZERO

__all__ = [
    "CONTROL_KEYS",
    "DEFAULT_METHOD",
    "DEFAULT_NODE",
    "DEFAULT_RATE_HZ",
    "DH_KEYS",
    "LIMIT_KEYS",
    "METHOD_KEYS",
    "NODE_DEFAULT_RATE_HZ",
    "NODE_KEYS",
    "NODE_MODES",
    "NODE_RANGE_KEYS",
    "ROBOT_KEYS",
    "TOP_KEYS",
    "ZERO",
    "Control",
    "Limits",
    "MethodChoice",
    "NodeSettings",
    "Problems",
    "RedctlConfig",
    "build_config",
    "installed_backends",
    "load_config",
    "parameters_of",
    "read_source",
]
