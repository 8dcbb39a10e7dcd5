"""A node's health as plain Python: the level and message its ``/diagnostics`` status carries.

The cores (bench loop, control loop, calibration) say how they are with a :class:`Health`;
the nodes only turn it into a diagnostic_msgs/DiagnosticStatus (``node_runtime.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


@dataclass(frozen=True)
class Health:
    level: int
    message: str
    values: dict[str, object] = field(default_factory=dict)
