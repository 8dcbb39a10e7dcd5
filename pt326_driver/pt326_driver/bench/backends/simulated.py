"""The simulated PT326 (pt326_sim) behind the driver's backend interface, and its parameters
(declared by the driver as ``sim.*``)."""

from __future__ import annotations

import math

from pt326_driver.bench.backends.base import Backend
from pt326_sim.facts import THROTTLE_RANGE_DEG
from pt326_sim.parameter_schema import Param, Schema
from pt326_sim.plant import PlantParams, PT326Plant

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
), "simulated bench")


def backend_from_parameters(values: dict, log=None) -> SimulatedBackend:
    d = PlantParams()
    noise = values["noise"]
    params = PlantParams(sensor_position=int(values["sensor_position"]),
                         throttle_deg=float(values["throttle_deg"]),
                         ambient_temperature=float(values["ambient_temperature"]),
                         noise_base=d.noise_base if noise else 0.0,
                         noise_per_degree=d.noise_per_degree if noise else 0.0)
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
