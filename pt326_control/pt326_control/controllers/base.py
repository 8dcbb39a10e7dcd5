"""What every controller of the graph is: the :class:`Controller` interface. Plain Python.

A controller is one law, called once per temperature sample by the generic controller node
(``controller_node.py``) through the loop policy (``control_loop.py``), by the closed-loop
simulation (``closed_loop.py``), by ``tune`` and by the benchmarks, all through this interface:

* ``parameters``: its :class:`~pt326_sim.parameter_schema.Schema` (the node declares it);
* ``config_from_parameters(values)``: the whole set of parameter values -> its validated
  config, or :class:`ConfigError` with the reason (whole-set validation);
* ``update(setpoint, measurement, applied)`` -> a :class:`ControlStep` (output volts within the
  limits, the active region, telemetry for diagnostics);
* ``reconfigure(config)`` at run time without a jump of the actuator; ``reset(output)``;
  ``forget_history()`` after a gap in the samples.

A new law is one module with a subclass and one line in the registry (``__init__.py``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from pt326_sim.parameter_schema import Schema


class ConfigError(ValueError):
    """A controller configuration that cannot be used; the message says why."""


def clamp(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


@dataclass(frozen=True)
class ControlStep:
    """What one update computed."""

    output: float  # u[k], volts, within the limits
    region: int = 0  # index of the law used (0 = region I); 0 for a law without regions
    error: float = 0.0  # e[k] = setpoint - measurement

    def telemetry(self) -> dict[str, object]:
        """Key values for diagnostics (strings or numbers)."""
        return {"error_degC": f"{self.error:.3f}", "output_V": f"{self.output:.4f}"}


class Controller(ABC):
    #: the parameters this law reads, declared by the controller node
    parameters: ClassVar[Schema]

    @classmethod
    @abstractmethod
    def config_from_parameters(cls, values: dict[str, Any]) -> Any:
        """A validated config from the node's parameter values (raises ConfigError)."""

    def __init__(self, config: Any) -> None:
        self.config = config

    @abstractmethod
    def update(self, setpoint: float, measurement: float,
               applied: float | None = None) -> ControlStep:
        """One sample. ``applied``: the actuator value the bench really held over the last
        sample (the driver's ``applied_command``), when known. Non-finite inputs raise
        ValueError and change nothing."""

    @abstractmethod
    def reconfigure(self, config: Any) -> None:
        """Take a new config at run time without a jump of the actuator."""

    @abstractmethod
    def reset(self, output: float = 0.0, error: float | None = None) -> None:
        """Start again from ``output`` volts; ``error``: the last sample's error, to continue
        without a jump from another law (None: from rest, no history)."""

    @abstractmethod
    def forget_history(self) -> None:
        """After a gap in the samples: no derivative or previous error across it."""

    @property
    @abstractmethod
    def output(self) -> float:
        """The last output (V)."""

    @property
    def region(self) -> int:
        return 0


def check_finite(setpoint: float, measurement: float) -> None:
    if not (math.isfinite(setpoint) and math.isfinite(measurement)):
        raise ValueError(f"refusing non-finite input (setpoint={setpoint!r}, "
                         f"measurement={measurement!r}); controller state unchanged")
