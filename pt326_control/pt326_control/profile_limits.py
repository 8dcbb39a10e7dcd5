"""Which setpoint profiles a bench can run safely, from its params file. Plain Python; no ROS.

``closed_loop_experiment`` refuses, before anything is heated, a profile with a setpoint

* above the driver's ``trip_temperature - trip_reset_margin`` (75 - 5 = 70 degC on the paper's
  bench): an overshoot or the measurement noise (which grows with temperature) would trip the
  heater off mid-run, and while the bench sits that close to the limit the trip cannot even be
  reset, so the run would be lost;
* outside the controller's ``setpoint_limits`` (25..70 degC): the controller would refuse it at
  run time and keep the previous setpoint, so the run would not be the one asked for;
* below the ambient temperature of the *simulated* bench (``sim.ambient_temperature``): the
  PT326 only heats; with the heater at 0 V the blower brings the air at best to ambient, so
  such a step never completes and its metrics mean nothing.

A real bench's ambient temperature is not a parameter, so it is not refused there; instead
:func:`start_warnings` warns, once the first temperature is in, about setpoints below the
temperature the bench starts at (its ambient, if it was at rest with the heater off).
"""

from __future__ import annotations

from dataclasses import dataclass

from pt326_control.control_loop import loop_parameters
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.simulated import PARAMETERS as SIM_PARAMETERS
from pt326_driver.bench.backends.simulated import plant_params_from_parameters
from pt326_driver.bench.driver_parameters import PARAMETERS as DRIVER_PARAMETERS
from pt326_driver.ros.params_files import node_values


@dataclass(frozen=True)
class BenchLimits:
    trip_temperature: float
    reset_margin: float
    setpoint_limits: tuple[float, float]
    ambient: float | None = None  # known on the simulated bench only

    @property
    def highest_setpoint(self) -> float:
        return self.trip_temperature - self.reset_margin


def _values(schema, given: dict) -> dict:
    return {**schema.defaults(), **{k: v for k, v in given.items() if k in schema}}


def bench_limits(params: dict | None, namespace: str = "", simulated: bool = True,
                 plant: dict | None = None) -> BenchLimits:
    """The limits that nodes started with ``params`` (a read params file, or None) in
    ``namespace`` will hold; ``plant``: the simulated bench's overrides (``sim.`` names
    without the prefix)."""
    params = params or {}
    driver = _values(DRIVER_PARAMETERS, node_values(params, "driver", namespace))
    loop = _values(loop_parameters(), node_values(params, "switching_pi", namespace))
    ambient = None
    if simulated:
        sim = {k[len("sim."):]: v for k, v in node_values(params, "driver", namespace).items()
               if k.startswith("sim.")}
        unit = plant_params_from_parameters(_values(SIM_PARAMETERS, {**sim, **(plant or {})}))
        ambient = unit.ambient_temperature  # the plant file's, where there is one
    lo, hi = (float(v) for v in loop["setpoint_limits"])
    return BenchLimits(float(driver["trip_temperature"]), float(driver["trip_reset_margin"]),
                       (lo, hi), ambient)


def profile_problems(profile: SetpointProfile, limits: BenchLimits) -> list[str]:
    """Why the bench cannot run ``profile`` (empty: it can), one line per setpoint."""
    problems = []
    top = limits.highest_setpoint
    lo, hi = limits.setpoint_limits
    for value in dict.fromkeys(profile.values):  # each distinct setpoint once, in order
        if value > top:
            problems.append(
                f"setpoint {value:g} degC is above {top:g} degC, the driver's trip_temperature "
                f"{limits.trip_temperature:g} minus trip_reset_margin {limits.reset_margin:g}: "
                "an overshoot would trip the heater off, and the trip could not be reset so "
                "close to the limit")
        elif not lo <= value <= hi:
            problems.append(
                f"setpoint {value:g} degC is outside the controller's setpoint_limits "
                f"{lo:g}..{hi:g} degC: it would be refused and the previous one kept")
        elif limits.ambient is not None and value < limits.ambient:
            problems.append(
                f"setpoint {value:g} degC is below the simulated bench's ambient temperature "
                f"{limits.ambient:g} degC: the PT326 only heats, so that step would never "
                "settle")
    return problems


def start_warnings(profile: SetpointProfile, start_temperature: float) -> list[str]:
    """Setpoints below the temperature a real bench starts at: it cannot cool below ambient."""
    low = sorted({v for v in profile.values if v < start_temperature - 0.5})
    if not low:
        return []
    return [f"setpoints {', '.join(f'{v:g}' for v in low)} degC are below the bench's "
            f"temperature at the start ({start_temperature:.1f} degC): if the bench was at "
            "rest with the heater off that is its ambient, and the blower cannot cool it "
            "further, so those steps will not settle"]
