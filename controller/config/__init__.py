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

from controller.config.control import Control
from controller.config.entries import parameters_of
from controller.config.limits import Limits
from controller.config.loader import RedctlConfig, build_config, load_config, read_source
from controller.config.method import MethodChoice, installed_backends
from controller.config.node import NODE_DEFAULT_RATE_HZ, NODE_RANGE_KEYS, NodeSettings
from controller.config.schema import Problems
from controller.methods import ZERO

__all__ = [
    "NODE_DEFAULT_RATE_HZ",
    "NODE_RANGE_KEYS",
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
