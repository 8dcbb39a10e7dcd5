"""Units to test on: the three named plants and a seeded family of random PT326s. Plain Python.

"Any bench, not only ours": a law, an identification or a commissioning is tested on units
it was not tuned on. Every unit is a :class:`pt326_sim.plant.PlantParams`:

* **the named plants** (:data:`NAMED_UNITS`): the default (the paper's bench, everything was
  tuned on it), the mismatched one of issue 13 (sensor hole 3, throttle 60 deg) and the
  third, untuned one (ambient 22 degC, throttle 30 deg, hole 2). ``bench/minimum_time_bound.py``
  and ``bench/control_quality.py`` take their plants from here.
* **a family of random units** (:func:`random_unit`, :func:`unit_family`), each drawn within
  the ranges of issue 20: ambient 20-35 degC, the heater's steady-state rise x0.85-1.2 and
  its time constants x0.7-1.4 of the default's (one factor per unit, each knot within
  +-5 % of it and within the range, the rise kept non-decreasing), sensor lag 0.2-0.9 s, any
  sensor hole, throttle 30-70 deg; a draw that cannot reach :data:`REACH_TEMPERATURE` with
  the heater at its limit (less :data:`REACH_MARGIN`) is drawn again. The same seed gives
  the same family.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pt326_sim.plant import PlantParams, PT326Plant


@dataclass(frozen=True)
class NamedUnit:
    key: str  # short name (command lines, tables)
    label: str  # what it is, in words
    overrides: dict = field(default_factory=dict)  # PlantParams fields

    @property
    def params(self) -> PlantParams:
        return replace(PlantParams(), **self.overrides)


NAMED_UNITS: tuple[NamedUnit, ...] = (
    NamedUnit("default", "default plant"),
    NamedUnit("mismatched", "mismatched plant (position 3, throttle 60 deg)",
              {"sensor_position": 3, "throttle_deg": 60.0}),
    NamedUnit("third", "untuned plant (ambient 22 degC, throttle 30 deg, position 2)",
              {"ambient_temperature": 22.0, "throttle_deg": 30.0, "sensor_position": 2}),
)


def named_unit(key: str) -> NamedUnit:
    for unit in NAMED_UNITS:
        if unit.key == key:
            return unit
    raise ValueError(f"no named unit {key!r}; the named units are "
                     f"{', '.join(u.key for u in NAMED_UNITS)}")


#: issue 20's ranges for the random family
AMBIENT_RANGE = (20.0, 35.0)
RISE_SCALE_RANGE = (0.85, 1.2)
TIME_CONSTANT_SCALE_RANGE = (0.7, 1.4)
SENSOR_LAG_RANGE = (0.2, 0.9)
THROTTLE_RANGE = (30.0, 70.0)
KNOT_SPREAD = 0.05  # each knot within +-5 % of the unit's factor
#: every unit can reach this (degC) with the heater at its limit ...
REACH_TEMPERATURE = 55.0
#: ... with this much to spare (degC): a controller needs some headroom to get there
REACH_MARGIN = 2.0


def _scaled(points, factor: float, spread: np.ndarray, limits) -> tuple:
    lo, hi = limits
    scale = np.clip(factor * spread, lo, hi)
    return tuple((float(u), float(v * s)) for (u, v), s in zip(points, scale))


def highest_temperature(params: PlantParams) -> float:
    """The steady temperature at the sensor with the heater at its limit (degC)."""
    plant = PT326Plant(params, seed=None)
    return plant.steady_state_temperature(params.input_max)


def random_unit(rng: np.random.Generator) -> PlantParams:
    """One unit drawn from the family's ranges (see the module) that can reach 55 degC."""
    d = PlantParams()
    while True:
        n_rise, n_tau = len(d.rise_points), len(d.time_constant_points)
        rise = _scaled(d.rise_points, rng.uniform(*RISE_SCALE_RANGE),
                       rng.uniform(1 - KNOT_SPREAD, 1 + KNOT_SPREAD, n_rise), RISE_SCALE_RANGE)
        rise = tuple((u, float(v)) for (u, _), v in
                     zip(rise, np.maximum.accumulate([v for _, v in rise])))
        taus = _scaled(d.time_constant_points, rng.uniform(*TIME_CONSTANT_SCALE_RANGE),
                       rng.uniform(1 - KNOT_SPREAD, 1 + KNOT_SPREAD, n_tau),
                       TIME_CONSTANT_SCALE_RANGE)
        unit = replace(d, ambient_temperature=float(rng.uniform(*AMBIENT_RANGE)),
                       rise_points=rise, time_constant_points=taus,
                       sensor_lag=float(rng.uniform(*SENSOR_LAG_RANGE)),
                       sensor_position=int(rng.integers(1, 4)),
                       throttle_deg=float(rng.uniform(*THROTTLE_RANGE)))
        if highest_temperature(unit) >= REACH_TEMPERATURE + REACH_MARGIN:
            return unit


def unit_family(count: int = 20, seed: int = 0) -> list[PlantParams]:
    """``count`` random units (:func:`random_unit`), the same for the same ``seed``."""
    if count < 0:
        raise ValueError(f"count must not be negative, got {count}")
    rng = np.random.default_rng(seed)
    return [random_unit(rng) for _ in range(count)]
