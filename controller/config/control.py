"""The ``control:`` section: the control period and the runtime guard's tolerance."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from controller.config.schema import Problems, check_mapping, check_number

CONTROL_KEYS = ("rate_hz", "dt", "guard_tolerance", "position_margin")
#: control rate [Hz] when the section gives neither ``rate_hz`` nor ``dt``
DEFAULT_RATE_HZ = 100.0
#: how far [rad/s] a method's command may leave the box and still be clipped into it
DEFAULT_GUARD_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Control:
    """The validated ``control:`` section.

    Attributes:
        dt: control period [s] (``1 / rate_hz``), or None when the section is invalid.
        guard_tolerance: box tolerance of the runtime guard [rad/s], >= 0.
        position_margin: kept from the position limits [rad or m], >= 0.
    """

    dt: float | None = 1.0 / DEFAULT_RATE_HZ
    guard_tolerance: float = DEFAULT_GUARD_TOLERANCE
    position_margin: float = 0.0


def build_control(value: Any, problems: Problems) -> Control:
    """The ``control:`` section checked (``rate_hz`` or ``dt``, not both; default 100 Hz).

    Args:
        value: the raw section (None: every default).
        problems: collects every problem, at its YAML path (``control.rate_hz``).
    """
    p = problems
    sec = check_mapping(value, "control", p, allowed=CONTROL_KEYS)
    tol = check_number(sec.get("guard_tolerance"), "control.guard_tolerance", p,
                       default=DEFAULT_GUARD_TOLERANCE, minimum=0.0)
    margin = check_number(sec.get("position_margin"), "control.position_margin", p,
                          default=0.0, minimum=0.0)
    dt: float | None
    if "rate_hz" in sec and "dt" in sec:
        p.add("control", "give rate_hz or dt, not both",
              value={"rate_hz": sec["rate_hz"], "dt": sec["dt"]})
        dt = None
    elif "dt" in sec:
        dt = check_number(sec["dt"], "control.dt", p, positive=True)
    else:
        rate = check_number(sec.get("rate_hz"), "control.rate_hz", p, default=DEFAULT_RATE_HZ,
                            positive=True)
        dt = 1.0 / rate if rate is not None else None
    return Control(dt=dt, guard_tolerance=tol, position_margin=margin)
