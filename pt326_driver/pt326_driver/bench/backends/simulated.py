"""The simulated PT326 (pt326_sim) behind the driver's backend interface, and its parameters
(declared by the driver as ``sim.*``).

``sim.plant_file`` loads a unit (a plant file, ``pt326_sim.plant_file``: the keys are
``PlantParams`` fields); ``sim.sensor_position``, ``sim.throttle_deg`` and
``sim.ambient_temperature`` then change that unit only where they differ from their defaults
(so a params file that spells the defaults out does not undo the plant file), and
``sim.noise`` off silences its noise.
"""

from __future__ import annotations

import math
from dataclasses import replace

from pt326_driver.bench.backends.base import Backend
from pt326_sim.facts import THROTTLE_RANGE_DEG
from pt326_sim.parameter_schema import Param, Schema
from pt326_sim.plant import PlantParams, PT326Plant
from pt326_sim.plant_file import PlantFileError, read_plant_file

_d = PlantParams()
PARAMETERS = Schema((
    Param("sensor_position", _d.sensor_position, "Sensor hole 1, 2 or 3 (28, 140, 279 mm "
          "from the heater)", read_only=True, bounds=(1, 3)),
    Param("throttle_deg", _d.throttle_deg, "Inlet throttle angle, 20..90 deg (air flow "
          "disturbance)", read_only=True, bounds=THROTTLE_RANGE_DEG),
    Param("ambient_temperature", _d.ambient_temperature, "Temperature at the sensor with the "
          "heater at 0 V (degC)", read_only=True),
    Param("noise", True, "Measurement noise on (growing with temperature)", read_only=True),
    Param("seed", 0, "Seed of the measurement noise", read_only=True),
    Param("initial_temperature", math.nan, "Initial temperature (degC); NaN: the ambient "
          "temperature", read_only=True, allow_nan=True),
    Param("plant_file", "", "A plant file (YAML, keys: PlantParams fields) to simulate "
          "instead of the paper's bench; the three above change it where they differ from "
          "their defaults. Empty: the paper's bench", read_only=True),
), "simulated bench")

#: the parameters that describe the unit, as PlantParams fields
_UNIT_PARAMETERS = ("sensor_position", "throttle_deg", "ambient_temperature")


def plant_params_from_parameters(values: dict) -> PlantParams:
    """The unit the ``sim.*`` values (prefix removed) describe; ValueError with the reason
    for a plant file that cannot be read or used."""
    base = PlantParams()
    if values.get("plant_file"):
        try:
            base = read_plant_file(values["plant_file"])
        except PlantFileError as exc:
            raise ValueError(f"sim.plant_file {exc}") from None
    defaults = PARAMETERS.defaults()
    changes = {k: (int if k == "sensor_position" else float)(values[k])
               for k in _UNIT_PARAMETERS if k in values and values[k] != defaults[k]}
    if not values.get("noise", True):
        changes.update(noise_base=0.0, noise_per_degree=0.0)
    return replace(base, **changes)


def backend_from_parameters(values: dict, log=None) -> SimulatedBackend:
    params = plant_params_from_parameters(values)
    initial = float(values["initial_temperature"])
    plant = PT326Plant(params, seed=int(values["seed"]),
                       initial_temperature=None if math.isnan(initial) else initial)
    return SimulatedBackend(plant)


class SimulatedBackend(Backend):
    simulated = True

    def __init__(self, plant: PT326Plant | None = None) -> None:
        self.plant = plant or PT326Plant()

    def open(self) -> None:
        self.plant.set_input(0.0)

    def write_output(self, volts: float) -> None:
        self.plant.set_input(volts)

    def advance(self, dt: float) -> None:
        self.plant.step(dt)

    def read_input(self) -> float:
        return self.plant.measure()

    def close(self) -> None:
        self.plant.set_input(0.0)

    def describe(self) -> dict[str, str]:
        p = self.plant.params
        return {"backend": "simulated", "sensor_position": str(p.sensor_position),
                "throttle_deg": str(p.throttle_deg), "plant_time_s": f"{self.plant.time:.1f}"}
