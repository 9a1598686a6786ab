"""Load and validate a redctl YAML configuration (schema: docs/yaml.md).

``load_config(path | mapping)`` checks everything (keys, types, vector lengths, frames, task
types, methods, backends, targets) and raises one :class:`~controller.errors.ConfigError` that
lists every problem with its YAML path (``stack[1].tasks[0].frame``), the value found and what
was expected.
"""

from __future__ import annotations

from controller.config.loader import (
    NODE_RANGE_KEYS,
    ZERO,
    RedctlConfig,
    installed_backends,
    load_config,
    parameters_of,
    read_source,
)

__all__ = [
    "NODE_RANGE_KEYS",
    "ZERO",
    "RedctlConfig",
    "installed_backends",
    "load_config",
    "parameters_of",
    "read_source",
]
