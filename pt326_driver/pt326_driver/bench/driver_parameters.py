"""The driver node's parameters (one schema) and the interlock and backend they configure.

Plain Python; no ROS. The backend's own parameters come from its module
(``backends/<name>.py``: ``PARAMETERS``, ``backend_from_parameters``) under its prefix
(``sim.``, ``usb1208fs.``).
"""

from __future__ import annotations

import importlib

from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.command_arbiter import command_source_problem
from pt326_driver.bench.interlocks import InterlockConfig
from pt326_sim.facts import (
    DAQ_OUTPUT_RANGE,
    EQ1_COEFFICIENTS,
    SAMPLE_TIME,
    TRIP_TEMPERATURE_RANGE,
)
from pt326_sim.parameter_schema import Param, Schema

#: backend name -> (module with PARAMETERS and backend_from_parameters(values, log), the
#: prefix of its parameters on the driver)
BACKENDS = {"simulated": ("pt326_driver.bench.backends.simulated", "sim."),
            "usb1208fs": ("pt326_driver.bench.backends.usb1208fs", "usb1208fs.")}

_d = InterlockConfig()
#: How long the temperature cross-check lets the two disagree (s), in samples of sample_time.
CROSS_CHECK_SECONDS = 1.0
PARAMETERS = Schema((
    Param("backend", "simulated", "Bench backend", read_only=True, choices=tuple(BACKENDS)),
    Param("sample_time", SAMPLE_TIME, "Sample time (s)", read_only=True, bounds=(1e-3, 10.0)),
    Param("lockstep", False, "Simulated backend only: advance the plant one sample per "
          "answered command and publish /clock", read_only=True),
    Param("lockstep_timeout", 0.5, "Lock-step: wall seconds to wait for the answering "
          "command before moving on", bounds=(1e-3, 60.0)),
    Param("autostart", True, "Lock-step: start once a controller is connected",
          read_only=True),
    Param("output_limits", list(DAQ_OUTPUT_RANGE), "Lowest and highest command (V; DAQ "
          "output volts on the paper's bench) the driver will write",
          bounds=DAQ_OUTPUT_RANGE, size=2),
    Param("command_timeout_samples", _d.command_timeout_samples,
          "Write 0 V when no command arrived for this many samples", bounds=(1, None)),
    Param("trip_temperature", _d.trip_temperature, "Over-temperature trip (degC), from the "
          "raw signal: heater off, latched", bounds=TRIP_TEMPERATURE_RANGE),
    Param("trip_reset_margin", _d.reset_margin, "reset_trip works only below "
          "trip_temperature minus this (degC)", bounds=(0.0, None)),
    Param("sensor_signal_limits", list(_d.signal_limits), "Measured signal outside [min, "
          "max] V for sensor_fault_samples: sensor fault, heater off, latched", size=2),
    Param("sensor_fault_samples", _d.sensor_fault_samples,
          "Consecutive implausible readings before the sensor-fault trip", bounds=(1, None)),
    Param("calibration_coefficients", list(EQ1_COEFFICIENTS), "T(V) for the trip, highest "
          "power first: the calibration node's coefficients"),
    Param("temperature_check_margin", _d.cross_check_margin, "Published temperature and the "
          "driver's own conversion (calibration_coefficients) more than this apart (degC) "
          "for a second of samples: heater off, latched (reset_trip once they agree)",
          bounds=(0.1, 50.0)),
    Param("command_source", "", "The only node obeyed on actuator_command (a name, resolved "
          "in the driver's namespace, or fully qualified); empty: any node while it is the "
          "only publisher. Two or more publishers: none is obeyed, heater at 0 V"),
), "driver")


def interlock_settings(values: dict) -> tuple[InterlockConfig, Calibration]:
    """The interlock's config and calibration from the whole set (raises with the reason)."""
    lo, hi = values["output_limits"]
    signal = values["sensor_signal_limits"]
    one_second = max(1, round(CROSS_CHECK_SECONDS / float(values["sample_time"])))
    config = InterlockConfig(output_min=float(lo), output_max=float(hi),
                             command_timeout_samples=int(values["command_timeout_samples"]),
                             trip_temperature=float(values["trip_temperature"]),
                             reset_margin=float(values["trip_reset_margin"]),
                             signal_limits=(float(signal[0]), float(signal[1])),
                             sensor_fault_samples=int(values["sensor_fault_samples"]),
                             cross_check_margin=float(values["temperature_check_margin"]),
                             cross_check_samples=one_second)
    return config, Calibration(tuple(values["calibration_coefficients"]))


def driver_settings(values: dict) -> tuple[InterlockConfig, Calibration]:
    """The whole set checked (``command_source`` too) -> the interlock's settings."""
    problem = command_source_problem(values["command_source"])
    if problem:
        raise ValueError(problem)
    return interlock_settings(values)


def backend_module(name: str):
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
    try:
        return importlib.import_module(BACKENDS[name][0])
    except ImportError as exc:
        raise ValueError(f"backend {name!r} is not available: {exc}") from exc


def backend_parameters(name: str) -> Schema:
    """The backend's parameters as the driver declares them (``sim.*``, ``usb1208fs.*``)."""
    return backend_module(name).PARAMETERS.prefixed(BACKENDS[name][1])


def backend_values(name: str, values: dict) -> dict:
    """The backend's own values (prefix removed) out of the driver's."""
    prefix = BACKENDS[name][1]
    return {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}
