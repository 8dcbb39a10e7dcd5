"""What every controller of the graph is: the :class:`Controller` interface. Plain Python.

A controller is one law, called once per temperature sample by the generic controller node
(``controller_node.py``) through the loop policy (``control_loop.py``), by the closed-loop
simulation (``closed_loop.py``), by ``tune`` and by the benchmarks, all through this interface:

* ``config_type``: its config, a frozen dataclass (:class:`LawConfig`) whose fields are the one
  declaration of its parameters; from it, ``parameters`` (the law's
  :class:`~pt326_sim.parameter_schema.Schema`, which the node declares; ``output_limits`` and
  ``sample_time`` are the loop's, declared once by it) and ``config_from_parameters(values)``
  (the whole set of parameter values -> its validated config, or :class:`ConfigError` with
  the reason);
* ``tuner``: ``"module:function"`` of the tuner that makes its config from identified models
  (``tune --form``), or None: the law is not tunable;
* ``update(setpoint, measurement, applied)`` -> a :class:`ControlStep` (output volts within the
  limits, the active region, telemetry for diagnostics);
* ``reconfigure(config)`` at run time without a jump of the actuator; ``reset(output)``;
  ``forget_history()`` after a gap in the samples.

A new law is one module with a subclass and one line in the registry (``__init__.py``); a new
parameter is one field of its config (and its use). docs/extending.md walks through both.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from pt326_sim.parameter_schema import (
    ParameterError,
    Schema,
    checked_fields,
    config_values,
    field_names,
    field_schema,
    parameter_values,
)


class ConfigError(ValueError):
    """A controller configuration that cannot be used; the message says why."""


class LawConfig:
    """What a law's config dataclass (``@dataclass(frozen=True)``, fields declared with
    :func:`~pt326_sim.parameter_schema.param`, ``part`` or ``shared``) gets from its fields:
    the field checks on construction (typed, finite, bounds, choices, size: the Python path
    as safe as the ROS path), then :meth:`problem` (the whole-set checks), the schema and the
    two directions of the parameter mapping."""

    def __post_init__(self) -> None:
        reason = checked_fields(self) or self.problem()
        if reason:
            raise ConfigError(reason)

    def problem(self) -> str | None:
        """Why the fields, each valid, are unusable together; None if they are not."""
        return None

    @classmethod
    def parameter_schema(cls, title: str = "") -> Schema:
        """The law's own parameters (not the loop's), from the fields."""
        return field_schema(cls, title)

    @classmethod
    def from_parameters(cls, values: dict):
        """The node's parameter values -> a validated config (raises :class:`ConfigError`
        with the reason); a name absent takes the field's default."""
        try:
            return cls(**config_values(cls, values))
        except ParameterError as exc:
            raise ConfigError(str(exc)) from None

    def to_parameters(self) -> dict:
        """The parameter values that give this config (its loop's too: what ``tune`` writes)."""
        return parameter_values(self)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The ROS parameters this config reads (the loop's first)."""
        return field_names(cls)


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
    #: the law's config dataclass (a :class:`LawConfig`): its fields declare the parameters
    config_type: ClassVar[type | None] = None
    #: the parameters this law reads, declared by the controller node (derived from
    #: ``config_type`` when a subclass sets it; a law without one writes its own)
    parameters: ClassVar[Schema] = Schema(())
    #: "module:function" of the tuner that makes this law's config from identified models
    #: (pt326_identification.tuning.tuner: its interface); None: not tunable
    tuner: ClassVar[str | None] = None
    #: what the law is, in a few words (the ``form`` parameter's description lists it)
    summary: ClassVar[str] = ""
    #: seconds the law needs to run at a steady state before its answer to a setpoint step is
    #: its own (a model's state, a learnt gain): closed-loop step checks hold their start
    #: this long before the step
    settle_time: ClassVar[float] = 0.0

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "config_type" in cls.__dict__ and cls.config_type is not None and \
                "parameters" not in cls.__dict__:
            cls.parameters = cls.config_type.parameter_schema(cls.__name__)

    @classmethod
    def config_from_parameters(cls, values: dict[str, Any]) -> Any:
        """A validated config from the node's parameter values (raises ConfigError)."""
        if cls.config_type is None:
            raise NotImplementedError(f"{cls.__name__} has no config_type: write "
                                      "config_from_parameters")
        return cls.config_type.from_parameters(values)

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
