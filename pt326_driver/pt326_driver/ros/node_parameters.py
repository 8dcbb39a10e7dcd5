"""A node's parameters from its :class:`~.parameter_schema.Schema`: declared, validated as a
whole set, applied after they are set.

The one place that turns a schema into ROS parameters (descriptors with the description,
read-only flag, ranges and constraints), so no node declares parameters call by call.
A proposed change is merged with the node's present values, checked parameter by parameter,
then given to the node's ``build`` function, which makes the core's config from the whole set
or raises ``ValueError`` with the reason; a set that fails is refused whole and nothing
changes (the on-set callback). An accepted set is applied once it is stored (the post-set
callback), as ``ros2/demos`` and ros2_controllers do.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node

from pt326_sim.parameter_schema import Param, ParameterError, Schema, merged

Config = TypeVar("Config")


def descriptor(p: Param) -> ParameterDescriptor:
    d = ParameterDescriptor(name=p.name, description=p.description, read_only=p.read_only,
                            additional_constraints=p.constraints())
    if p.bounds is not None and not p.is_array and None not in p.bounds:
        lo, hi = p.bounds
        if p.type_name == "double":
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi))]
        elif p.type_name == "integer":
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


def declare_schema(node: Node, schema: Schema) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node``; the values, checked one by one.
    A value of the wrong type or out of its range raises :class:`ParameterError` naming the
    parameter (the node's ``main`` prints it as one line and exits 2)."""
    values = {}
    for p in schema:
        try:
            value = node.declare_parameter(p.name, p.default, descriptor(p)).value
        except InvalidParameterTypeException:
            raise ParameterError(f"parameter {p.name} {p.type_requirement()}") from None
        except ParameterException as exc:  # outside its descriptor's range
            raise ParameterError(f"parameter {p.name}: {exc}") from None
        values[p.name] = p.validated(value)
    return values


class NodeParameters(Generic[Config]):
    """``schema`` declared on ``node``; ``config`` is ``build(values)``, kept current.

    ``apply(config, changed_names)`` runs after an accepted set has been stored.
    """

    def __init__(self, node: Node, schema: Schema, build: Callable[[dict], Config],
                 apply: Callable[[Config, set[str]], None] | None = None) -> None:
        self.node, self.schema, self._build, self._apply = node, schema, build, apply
        self.values = declare_schema(node, schema)
        self.config: Config = build(self.values)
        self._pending: tuple[dict, Config] | None = None
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _on_set(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self.schema}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            values = self.schema.check(merged(self.schema, self.values, changes))
            config = self._build(values)
        except (ValueError, TypeError) as exc:
            self.node.get_logger().warn(f"parameter set refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (values, config)
        return SetParametersResult(successful=True)

    def _post_set(self, params) -> None:
        if self._pending is None:
            return
        (values, config), self._pending = self._pending, None
        changed = {p.name for p in params if p.name in self.schema}
        self.values, self.config = values, config
        if self._apply is not None:
            self._apply(config, changed)
