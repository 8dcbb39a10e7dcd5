"""The simulated PT326 (pt326_sim) behind the driver's backend interface."""

from __future__ import annotations

from pt326_sim.plant import PT326Plant

from .base import Backend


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
