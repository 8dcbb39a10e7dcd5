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

A core whose settings are a frozen dataclass declares its parameters in the fields themselves
(:func:`param`, :func:`part`, :func:`shared`, :func:`redeclared`: the :class:`Param` in the
field's metadata); :func:`field_schema`, :func:`config_values`, :func:`parameter_values` and
:func:`checked_fields` derive the schema, both directions of the parameter mapping and the
checks on construction from them, so the dataclass is the only declaration.

The type of a parameter is the type of its default, as ROS keeps it: ``bool``, ``int``,
``float``, ``str``, or a non-empty list of one of those. As on the command line, an integer is
accepted where a float is expected only here, in files the tools read; rclpy itself refuses
it, and the node's error says to write ``1.0``.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, dataclass, field, replace
from dataclasses import fields as dataclass_fields
from numbers import Integral, Real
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


# ---- config dataclasses as the one declaration ---------------------------------------------
#: the key of a dataclass field's metadata that holds its :class:`FieldParam`
FIELD_KEY = "pt326_param"


@dataclass(frozen=True)
class FieldParam:
    """How one field of a config dataclass is a ROS parameter (in the field's metadata).

    The field's default is the parameter's default; the rest is the :class:`Param`'s. Where
    the ROS parameter is not the field itself, the mapping is declared here, once:

    * ``part_of``, ``index``: the field is element ``index`` of the array parameter
      ``part_of`` (``output_min`` is ``output_limits[0]``); the part with index 0 carries the
      description;
    * ``switch``: a boolean parameter that turns this table on (``use_feedforward``): off,
      the field is empty; on, it is the table parameter. ROS has no type for an empty list, so
      a table whose field default is empty declares ``empty_default`` for the node;
    * ``shared``: the parameter belongs to the loop that runs the law (``output_limits``,
      ``sample_time``): the loop declares it, the law only reads it.
    """

    description: str = ""
    bounds: tuple[float | None, float | None] | None = None
    choices: tuple[str, ...] | None = None
    size: int | None = None
    read_only: bool = False
    allow_nan: bool = False
    unit: str = ""
    part_of: str | None = None
    index: int = 0
    switch: str | None = None
    switch_description: str = ""
    empty_default: Any = None
    shared: bool = False


def param(default: Any, description: str, *, bounds=None, choices=None, size=None,
          read_only: bool = False, allow_nan: bool = False, unit: str = "",
          switch: str | None = None, switch_description: str = "",
          empty_default: Any = None) -> Any:
    """A config field that is a parameter of the same name (see :class:`FieldParam`)."""
    if isinstance(default, list):
        default = tuple(default)
    return field(default=default, metadata={FIELD_KEY: FieldParam(
        description, bounds, tuple(choices) if choices else None, size, read_only, allow_nan,
        unit, switch=switch, switch_description=switch_description,
        empty_default=empty_default)})


def redeclared(base, name: str, default: Any) -> Any:
    """Field ``name`` of the config dataclass ``base`` with another default (a subclass's),
    its declaration otherwise unchanged."""
    f = next(f for f in dataclass_fields(base) if f.name == name)
    return field(default=tuple(default) if isinstance(default, list) else default,
                 metadata=f.metadata)


def part(default: Any, of: str, index: int, description: str = "", *, bounds=None,
         unit: str = "", shared: bool = False) -> Any:
    """A config field that is element ``index`` of the array parameter ``of``."""
    return field(default=default, metadata={FIELD_KEY: FieldParam(
        description, bounds, unit=unit, part_of=of, index=index, shared=shared)})


def shared(default: Any, name: str | None = None, index: int = 0) -> Any:
    """A config field the loop declares (``sample_time``; with ``name``, element ``index`` of
    the loop's array ``name``): the law reads it, the loop's schema describes it."""
    if name is None:
        return field(default=default, metadata={FIELD_KEY: FieldParam(shared=True)})
    return part(default, name, index, shared=True)


def _field_params(cls) -> list[tuple[Any, FieldParam]]:
    return [(f, f.metadata[FIELD_KEY]) for f in dataclass_fields(cls) if FIELD_KEY in f.metadata]


def _as_ros(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _field_default(f) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise TypeError(f"config field {f.name} has no default: a parameter needs one")


def field_schema(cls, title: str = "", shared: bool = False) -> Schema:
    """The parameters of a config dataclass, from its fields, in field order: the law's own
    (``shared=False``) or the names it reads from its loop (``shared=True``: only the names
    and defaults matter, the loop declares them)."""
    params: dict[str, Param] = {}
    parts: dict[str, list] = {}
    for f, fp in _field_params(cls):
        if fp.shared != shared:
            continue
        default = _field_default(f)
        if fp.part_of is not None:
            parts.setdefault(fp.part_of, []).append((fp.index, default, fp))
            if fp.part_of not in params:
                params[fp.part_of] = None  # keeps the place of the first part
            continue
        if fp.switch is not None and fp.switch not in params:
            params[fp.switch] = Param(fp.switch, bool(default), fp.switch_description)
        ros_default = _as_ros(default)
        if isinstance(ros_default, list) and not ros_default:
            ros_default = _as_ros(fp.empty_default)
        params[f.name] = Param(f.name, ros_default, fp.description, fp.read_only, fp.bounds,
                               fp.choices, fp.size, fp.allow_nan, fp.unit)
    for name, members in parts.items():
        members.sort(key=lambda m: m[0])
        head = next((fp for _, _, fp in members if fp.description), members[0][2])
        params[name] = Param(name, [d for _, d, _ in members], head.description,
                             head.read_only, head.bounds, size=len(members), unit=head.unit)
    return Schema(tuple(params.values()), title)


def field_names(cls) -> tuple[str, ...]:
    """The ROS parameters a config dataclass reads (its own and its loop's)."""
    return field_schema(cls, shared=True).names + field_schema(cls).names


def _pair_words(members) -> str:
    return "[" + ", ".join(f.name.rsplit("_", 1)[-1] for f, _ in members) + "]"


def config_values(cls, values: Mapping[str, Any]) -> dict[str, Any]:
    """The field values of ``cls`` from ROS parameter values (a name absent: the field's
    default), the declared mappings applied: parts taken from their array, a switched table
    empty while its switch is off. Raises :class:`ParameterError` for an array of parts of
    the wrong length."""
    out: dict[str, Any] = {}
    by_array: dict[str, list] = {}
    for f, fp in _field_params(cls):
        if fp.part_of is not None:
            by_array.setdefault(fp.part_of, []).append((f, fp))
            continue
        if fp.switch is not None and fp.switch in values and not values[fp.switch]:
            out[f.name] = ()
        elif fp.switch is not None and values.get(fp.switch) and f.name not in values \
                and _field_default(f) == ():
            out[f.name] = tuple(fp.empty_default)  # switched on: the node's default table
        elif f.name in values:
            v = values[f.name]
            out[f.name] = tuple(v) if isinstance(v, (list, tuple, array)) else v
    for name, members in by_array.items():
        if name not in values:
            continue
        items = list(values[name])
        if len(items) != len(members):
            raise ParameterError(f"{name} must be {_pair_words(members)}, got {items}")
        for f, fp in members:
            out[f.name] = items[fp.index]
    return out


def parameter_values(config) -> dict[str, Any]:
    """The ROS parameter values that give ``config`` (its loop's too), the inverse of
    :func:`config_values`: a switched table that is empty is written as its switch off
    (and the table left to the node)."""
    out: dict[str, Any] = {}
    arrays: dict[str, list] = {}
    for f, fp in _field_params(type(config)):
        value = getattr(config, f.name)
        if fp.part_of is not None:
            arrays.setdefault(fp.part_of, []).append((fp.index, value))
            continue
        if fp.switch is not None:
            out[fp.switch] = out.get(fp.switch, False) or bool(value)
            if not value:
                continue
        out[f.name] = _as_ros(value)
    for name, members in arrays.items():
        out[name] = [v for _, v in sorted(members)]
    return out


_TYPE_WORDS = {bool: ("true or false", "booleans"), int: ("an integer", "integers"),
               float: ("a number", "numbers"), str: ("a string", "strings")}


def _typed(name: str, value: Any, kind: type, is_array: bool) -> Any:
    """``value`` as the field's type (any real number for a float, as Python code passes
    numpy scalars and ints); raises :class:`ParameterError` naming the field."""
    def one(v):
        if kind is float and isinstance(v, Real) and not isinstance(v, bool):
            return float(v)
        if kind is int and isinstance(v, Integral) and not isinstance(v, bool):
            return int(v)
        if kind is bool and (isinstance(v, bool) or type(v).__name__ == "bool_"):
            return bool(v)
        if kind is str and isinstance(v, str):
            return v
        raise ParameterError(f"{name} must be "
                             + (f"a list of {_TYPE_WORDS[kind][1]}" if is_array
                                else _TYPE_WORDS[kind][0]) + f", got {v!r}")

    if is_array:
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise ParameterError(f"{name} must be a list of {_TYPE_WORDS[kind][1]}, got "
                                 f"{value!r}")
        return tuple(one(v) for v in value)
    return one(value)


def checked_fields(config) -> str | None:
    """Type every parameter field of a frozen config dataclass in place (tuples of floats,
    floats) and check it as its :class:`Param` would on the ROS path (finite, bounds,
    choices, size); the first field that fails, as a reason, or None. Call from
    ``__post_init__``; whole-set checks follow it."""
    for f, fp in _field_params(type(config)):
        default = _field_default(f)
        kind, is_array = _kind(fp.empty_default if default == () else default)
        value = getattr(config, f.name)
        try:
            value = _typed(f.name, value, kind, is_array)
        except ParameterError as exc:
            return str(exc)
        object.__setattr__(config, f.name, value)
        if is_array and not value:  # a table switched off, one region: whole-set checks
            continue
        name = f.name if fp.part_of is None else f"{f.name} ({fp.part_of}[{fp.index}])"
        reason = _check_param(name, FieldParam() if fp.shared else fp, value)
        if reason:
            return reason
    return None


def _check_param(name: str, fp: FieldParam, value: Any) -> str | None:
    """Param.problem for a value that need not be valid (a Param checks its default)."""
    kind, is_array = _kind(_as_ros(value))
    probe = Param.__new__(Param)
    for attr, v in (("name", name), ("default", _as_ros(value)), ("description", ""),
                    ("read_only", False), ("bounds", fp.bounds), ("choices", fp.choices),
                    ("size", None if fp.part_of else fp.size), ("allow_nan", fp.allow_nan),
                    ("unit", fp.unit), ("_type", kind), ("_array", is_array)):
        object.__setattr__(probe, attr, v)
    return probe.problem(_as_ros(value))
