"""Plant files: one simulated PT326 (a unit, a digital twin) as YAML. Plain Python; no ROS.

A plant file is a YAML mapping whose keys are :class:`pt326_sim.plant.PlantParams` fields;
keys left out keep their defaults (the paper's bench), so ``{}`` is the default plant and::

    ambient_temperature: 22.0
    sensor_position: 2
    throttle_deg: 30.0
    rise_points: [[0.0, 0.0], [1.0, 9.4], [2.0, 17.9], [3.0, 27.5], [4.0, 36.0]]

is another unit. Every key is checked before the plant is built: an unknown key, a value of
the wrong type, a non-finite number or one outside the field's range is refused with one
:class:`PlantFileError` line that names the file and the key. ``commission`` writes the twin
it fitted with :func:`write_plant_file`; the simulated bench loads any such file
(``closed_loop_experiment --plant-file``, ``step_test --plant-file``, the driver's
``sim.plant_file``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from pt326_sim.facts import DAQ_OUTPUT_RANGE
from pt326_sim.plant import PlantParams


class PlantFileError(ValueError):
    """A plant file (or mapping) that cannot be a plant; the message names the key."""


@dataclass(frozen=True)
class _Field:
    kind: str  # number, integer, bool, points, numbers, optional number
    low: float | None = None  # inclusive unless low_open
    high: float | None = None
    low_open: bool = False
    length: int | None = None  # numbers: fixed length
    #: points: the second value's range (the first, the input in DAQ volts, is 0..DAQ max)
    value_low: float | None = None
    value_low_open: bool = False

    def range_text(self) -> str:
        lo = "" if self.low is None else (f"> {self.low:g}" if self.low_open
                                          else f">= {self.low:g}")
        hi = "" if self.high is None else f"<= {self.high:g}"
        return " and ".join(t for t in (lo, hi) if t)


_DAQ_MAX = DAQ_OUTPUT_RANGE[1]
#: What each PlantParams field may hold (physically meaningful ranges, wide enough for any
#: PT326 a lab may have).
FIELDS: dict[str, _Field] = {
    "ambient_temperature": _Field("number", -10.0, 50.0),
    "rise_points": _Field("points", value_low=0.0),
    "time_constant_points": _Field("points", value_low=0.0, value_low_open=True),
    "sensor_lag": _Field("number", 0.0, 30.0, low_open=True),
    "sensor_position": _Field("integer", 1, 3),
    "position_delay": _Field("numbers", 0.0, 10.0, length=3),
    "position_gain": _Field("numbers", 0.0, 2.0, low_open=True, length=3),
    "throttle_deg": _Field("number", 20.0, 90.0),
    "nominal_throttle_deg": _Field("number", 20.0, 90.0),
    "flow_exponent": _Field("number", 0.0, 3.0),
    "amplifier_gain": _Field("number", 0.0, 100.0, low_open=True),
    "trainer_input_max": _Field("number", 0.0, 100.0, low_open=True),
    "calibration": _Field("numbers"),
    "noise_base": _Field("number", 0.0, 1.0),
    "noise_per_degree": _Field("number", 0.0, 0.1),
    "quantize": _Field("bool"),
    "stuck_input": _Field("optional number", 0.0, _DAQ_MAX),
}
assert set(FIELDS) == {f.name for f in fields(PlantParams)}, "FIELDS must cover PlantParams"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(key: str, v: Any, spec: _Field, what: str = "") -> float:
    where = f"{key}{what}"
    if not _is_number(v):
        raise PlantFileError(f"{where}: must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise PlantFileError(f"{where}: must be a finite number, got {v!r}")
    low, high = spec.low, spec.high
    if (low is not None and (v < low or (spec.low_open and v == low))) or \
            (high is not None and v > high):
        raise PlantFileError(f"{where}: must be {spec.range_text()}, got {v:g}")
    return v


def _points(key: str, v: Any, spec: _Field) -> tuple[tuple[float, float], ...]:
    if not isinstance(v, (list, tuple)) or len(v) < 2:
        raise PlantFileError(f"{key}: must be a list of at least 2 [input V, value] pairs, "
                             f"got {v!r}")
    out = []
    value_spec = _Field("number", spec.value_low, None, low_open=spec.value_low_open)
    for i, pair in enumerate(v):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise PlantFileError(f"{key}[{i}]: must be a pair [input V, value], got {pair!r}")
        u = _number(key, pair[0], _Field("number", 0.0, 100.0), f"[{i}] input")
        y = _number(key, pair[1], value_spec, f"[{i}] value")
        out.append((u, y))
    inputs = [u for u, _ in out]
    if any(b <= a for a, b in zip(inputs, inputs[1:])):
        raise PlantFileError(f"{key}: the inputs must strictly increase, got {inputs}")
    return tuple(out)


def _numbers(key: str, v: Any, spec: _Field) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or not v:
        raise PlantFileError(f"{key}: must be a list of numbers, got {v!r}")
    if spec.length is not None and len(v) != spec.length:
        raise PlantFileError(f"{key}: must hold {spec.length} numbers (one per sensor hole), "
                             f"got {len(v)}")
    if spec.length is None and len(v) < 2:
        raise PlantFileError(f"{key}: must hold at least 2 coefficients, got {len(v)}")
    return tuple(_number(key, x, spec, f"[{i}]") for i, x in enumerate(v))


def _value(key: str, v: Any) -> Any:
    spec = FIELDS[key]
    if spec.kind == "number":
        return _number(key, v, spec)
    if spec.kind == "integer":
        if isinstance(v, bool) or not isinstance(v, int):
            raise PlantFileError(f"{key}: must be an integer, got {v!r}")
        if not spec.low <= v <= spec.high:
            raise PlantFileError(f"{key}: must be within {spec.low:g}..{spec.high:g}, got {v}")
        return v
    if spec.kind == "bool":
        if not isinstance(v, bool):
            raise PlantFileError(f"{key}: must be true or false, got {v!r}")
        return v
    if spec.kind == "points":
        return _points(key, v, spec)
    if spec.kind == "numbers":
        return _numbers(key, v, spec)
    return None if v is None else _number(key, v, spec)  # optional number


def plant_params_from_mapping(data: Any, base: PlantParams | None = None) -> PlantParams:
    """The plant ``data`` describes (keys left out: ``base``'s values, default the paper's
    bench); raises :class:`PlantFileError` naming the first key that cannot be used."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise PlantFileError(f"must be a mapping of PlantParams fields, got "
                             f"{type(data).__name__}")
    unknown = [k for k in data if k not in FIELDS]
    if unknown:
        raise PlantFileError(f"{unknown[0]!s}: unknown key (the keys are PlantParams fields: "
                             f"{', '.join(FIELDS)})")
    values = {k: _value(k, v) for k, v in data.items()}
    try:
        return PlantParams(**{**_as_dict(base or PlantParams()), **values})
    except ValueError as exc:  # what only the whole set shows (e.g. a falling rise)
        raise PlantFileError(str(exc)) from None


def read_plant_file(path: str | Path, base: PlantParams | None = None) -> PlantParams:
    """The plant of the plant file at ``path``; :class:`PlantFileError` (``path: key: why``)
    for anything that is not one."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise PlantFileError(f"{path}: no such plant file") from None
    except IsADirectoryError:
        raise PlantFileError(f"{path}: is a directory, not a plant file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlantFileError(f"{path}: cannot be read ({exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise PlantFileError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    try:
        return plant_params_from_mapping(data, base)
    except PlantFileError as exc:
        raise PlantFileError(f"{path}: {exc}") from None


def _as_dict(params: PlantParams) -> dict:
    return {f.name: getattr(params, f.name) for f in fields(PlantParams)}


def _plain(v: Any) -> Any:
    """YAML-friendly: tuples as lists, floats as floats."""
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, float):
        return float(f"{v:.10g}")
    return v


def plant_mapping(params: PlantParams, only_changed: bool = False) -> dict:
    """``params`` as a plant file's mapping (every field, or only those that differ from
    the defaults)."""
    default = _as_dict(PlantParams())
    return {k: _plain(v) for k, v in _as_dict(params).items()
            if not only_changed or v != default[k]}


def write_plant_file(path: str | Path, params: PlantParams, header: str = "",
                     only_changed: bool = False) -> Path:
    """Write ``params`` as a plant file (``header`` lines as comments first); reading it back
    gives ``params`` (floats to 10 significant digits)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    body = yaml.safe_dump(plant_mapping(params, only_changed), sort_keys=False,
                          default_flow_style=None)
    path.write_text(comments + ("{}\n" if body.strip() == "{}" else body))
    return path
