"""One declaration per parameter: a node's parameter schema, in plain Python (no ROS).

The small Python equivalent of ros2_controllers' ``generate_parameter_library``
(``pid_controller.yaml``): every parameter of a node is written once, as a :class:`Param`
(name, default, description, read-only, and its validation: bounds, choices, fixed size), in a
:class:`Schema` beside the node's core. From that one table

* the node declares its parameters with descriptors (:mod:`.node_parameters`, the only part
  that imports rclpy),
* a proposed set of values is checked parameter by parameter (:meth:`Schema.check`) before the
  core builds its config from the whole set (whole-set validation, with the reason),
* the offline tools write a ``--params-file`` section that the node will accept
  (:meth:`Schema.section`),
* the parameter tables in ``docs/parameters.md`` are generated (:meth:`Schema.markdown`; a test
  fails when the docs drift).

The type of a parameter is the type of its default, as ROS keeps it: ``bool``, ``int``,
``float``, ``str``, or a non-empty list of one of those. As on the command line, an integer is
accepted where a float is expected only here, in files the tools read; rclpy itself refuses
it, and the node's error says to write ``1.0``.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

SCALAR_TYPES = {bool: "bool", int: "integer", float: "double", str: "string"}


class ParameterError(ValueError):
    """A parameter value (or a set of them) that cannot be used; the message says why."""


def _kind(value: Any) -> tuple[type, bool]:
    """(element type, is an array) of a default value."""
    if isinstance(value, (list, tuple)):
        if not value:
            raise TypeError("an array parameter needs a non-empty default (ROS has no type "
                            "for an empty list)")
        kinds = {type(v) for v in value}
        if kinds == {int, float}:
            kinds = {float}
        if len(kinds) != 1 or next(iter(kinds)) not in SCALAR_TYPES:
            raise TypeError(f"array elements must share one of {list(SCALAR_TYPES)}: {value!r}")
        return next(iter(kinds)), True
    if type(value) not in SCALAR_TYPES:
        raise TypeError(f"unsupported parameter type {type(value).__name__}")
    return type(value), False


@dataclass(frozen=True)
class Param:
    """One parameter: its declaration and its validation."""

    name: str
    default: Any
    description: str
    read_only: bool = False
    #: inclusive (low, high) for a number, or for every element of an array; None: open
    bounds: tuple[float | None, float | None] | None = None
    choices: tuple[str, ...] | None = None
    #: an array's fixed length
    size: int | None = None
    #: NaN is a meaningful value (e.g. "not set"); other non-finite values are still refused
    allow_nan: bool = False
    unit: str = ""

    def __post_init__(self) -> None:
        kind, array = _kind(self.default)
        object.__setattr__(self, "_type", kind)
        object.__setattr__(self, "_array", array)
        if isinstance(self.default, tuple):
            object.__setattr__(self, "default", list(self.default))
        if kind is float:  # [1, 2] as a float array: store floats
            object.__setattr__(self, "default", [float(v) for v in self.default] if array
                               else float(self.default))
        reason = self.problem(self.default)
        if reason:
            raise TypeError(f"the default of {self.name} is invalid: {reason}")

    @property
    def type_name(self) -> str:
        base = SCALAR_TYPES[self._type]
        return f"{base}_array" if self._array else base

    @property
    def is_array(self) -> bool:
        return self._array

    def coerce(self, value: Any) -> Any:
        """``value`` in this parameter's type (an int is taken for a float), or
        :class:`ParameterError` naming the parameter and the type it needs."""
        def one(v):
            if self._type is float and type(v) is int:
                return float(v)
            if type(v) is not self._type:
                raise ParameterError(f"{self.name} {self.type_requirement()}, got {v!r}")
            return v

        if self._array:
            if isinstance(value, array):  # how rclpy hands over double and integer arrays
                value = value.tolist()
            if not isinstance(value, (list, tuple)):
                raise ParameterError(f"{self.name} must be a list of "
                                     f"{SCALAR_TYPES[self._type]}s, got {value!r}")
            return [one(v) for v in value]
        return one(value)

    def type_requirement(self) -> str:
        """``must be a float (write a decimal point, e.g. 1.0)`` and the like."""
        base = {"bool": "true or false", "integer": "an integer", "double": "a float",
                "string": "a string"}[SCALAR_TYPES[self._type]]
        what = f"a list of {SCALAR_TYPES[self._type]}s" if self._array else base
        hint = (" (write a decimal point, e.g. 1.0)" if self._type is float else
                ' (quote it, e.g. "01234567")' if self._type is str else "")
        return f"must be {what}{hint}"

    def problem(self, value: Any) -> str | None:
        """Why ``value`` (already of the right type) is not acceptable, or None."""
        items = value if self._array else [value]
        if self._array and not items:
            return f"{self.name} must not be empty"
        if self._array and self.size is not None and len(items) != self.size:
            return f"{self.name} must hold {self.size} values, got {len(items)}: {list(items)}"
        if self._type is float:
            for v in items:
                if not (math.isfinite(v) or (self.allow_nan and math.isnan(v))):
                    return f"{self.name} must be finite, got {v!r}"
        if self.bounds is not None and self._type in (int, float):
            lo, hi = self.bounds
            for v in items:
                if isinstance(v, float) and math.isnan(v):
                    continue
                if (lo is not None and v < lo) or (hi is not None and v > hi):
                    return f"{self.name} {self._bounds_text()}, got {v!r}"
        if self.choices is not None:
            for v in items:
                if v not in self.choices:
                    return f"{self.name} must be one of {', '.join(self.choices)}, got {v!r}"
        return None

    def _bounds_text(self) -> str:
        lo, hi = self.bounds
        unit = f" {self.unit}" if self.unit else ""
        each = "values " if self._array else ""
        if lo == 0 and hi is None:
            return f"{each}must not be negative"
        if lo is None:
            return f"{each}must be at most {hi:g}{unit}"
        if hi is None:
            return f"{each}must be at least {lo:g}{unit}"
        return f"{each}must be within {lo:g}..{hi:g}{unit}"

    def constraints(self) -> str:
        """The validation in words (the descriptor's additional_constraints, and the docs)."""
        parts = []
        if self.size is not None:
            parts.append(f"{self.size} values")
        if self.bounds is not None:
            parts.append(self._bounds_text())
        if self.choices is not None:
            parts.append("one of " + ", ".join(self.choices))
        return "; ".join(parts)

    def validated(self, value: Any) -> Any:
        value = self.coerce(value)
        reason = self.problem(value)
        if reason:
            raise ParameterError(reason)
        return value


@dataclass(frozen=True)
class Schema:
    """A node's parameters, in declaration order."""

    params: tuple[Param, ...]
    title: str = ""
    _by_name: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(self.params))
        names = [p.name for p in self.params]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise TypeError(f"parameters declared twice: {sorted(dup)}")
        object.__setattr__(self, "_by_name", {p.name: p for p in self.params})

    def __add__(self, other: Schema) -> Schema:
        return Schema(self.params + other.params, self.title or other.title)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> Param:
        return self._by_name[name]

    def __iter__(self):
        return iter(self.params)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._by_name)

    def prefixed(self, prefix: str) -> Schema:
        """The same parameters under ``prefix`` (e.g. ``sim.``)."""
        return Schema(tuple(replace(p, name=prefix + p.name) for p in self.params),
                      self.title)

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.params}

    def check(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """Every parameter of the schema, taken from ``values`` (the default where absent),
        typed and checked one by one; unknown names raise. The node's whole-set checks
        (lengths that must agree, bounds that must increase, ...) run on the result."""
        unknown = sorted(set(values) - set(self._by_name))
        if unknown:
            raise ParameterError(f"unknown parameter(s) {', '.join(unknown)}; known: "
                                 f"{', '.join(self.names)}")
        return {p.name: p.validated(values[p.name]) if p.name in values else p.default
                for p in self.params}

    def section(self, node_name: str, values: Mapping[str, Any]) -> dict:
        """One node's part of a ROS 2 ``--params-file``, under a ``/**/node`` key so it applies
        in any namespace; only the given values, each checked against the schema."""
        checked = self.check(values)
        return {f"/**/{node_name}": {"ros__parameters": {n: checked[n] for n in values}}}

    def markdown(self) -> str:
        """The parameter table for the docs."""
        rows = ["| parameter | type | default | constraints | description |",
                "|---|---|---|---|---|"]
        for p in self.params:
            default = _yaml_text(p.default)
            flags = " (read-only)" if p.read_only else ""
            rows.append(f"| `{p.name}` | {p.type_name} | `{default}` | {p.constraints() or '-'}"
                        f" | {p.description}{flags} |")
        return "\n".join(rows)


def _yaml_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_yaml_text(v) for v in value) + "]"
    if isinstance(value, float) and math.isnan(value):
        return ".nan"
    return repr(value)


def merged(schema: Schema, current: Mapping[str, Any],
           changes: Mapping[str, Any]) -> dict[str, Any]:
    """The schema's values after ``changes`` (names outside the schema are ignored: they
    belong to ROS, e.g. ``use_sim_time``)."""
    out = {n: current[n] for n in schema.names if n in current}
    out.update({k: v for k, v in changes.items() if k in schema})
    return out


def params_in(schema: Schema, names: Iterable[str]) -> Schema:
    """The part of ``schema`` with these names, in the schema's order."""
    wanted = set(names)
    return Schema(tuple(p for p in schema.params if p.name in wanted), schema.title)
