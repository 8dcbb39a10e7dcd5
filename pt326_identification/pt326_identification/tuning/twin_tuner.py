"""Tuning on the digital twin: form ``predictive``'s parameters searched in closed loop on a
plant file commissioning fitted (``twin.yaml``), against the minimum-time bound of that
twin. Plain Python; no ROS. The predictive tuner (:mod:`.predictive_tuner`) calls this for a
:class:`~.tuner.TuneRequest` that carries a twin.

The goals, per step of the main job's profile (35/45/55/45/35 degC): rise (10-90 %) within
:data:`GOALS` ``rise`` x and 2 % settling within ``settling`` x the bound's, overshoot at most
``overshoot_pct``. A run's *score* is its worst step's worst ratio to its goal (1: exactly at
the goals; below 1: inside them with that margin).

What is searched (what mattered when tried, ``predictive_pi.py``): the identified model is
the law's (its map and time constants, lags); the PI gains scaled together by
:data:`GAIN_SCALES` (a larger scale catches a fall that the model's tau(0) got wrong sooner)
and how a bang ends: by ``brake_lookahead`` (:data:`LOOKAHEADS`: later, a sharper bang;
earlier, less overshoot) or by the brake pulse (``brake_pulse``: bang, a pulse at the opposite
limit, hold, planned on the model at every sample; what a slow sensor needs, as the bound
does), with ``pulse_overshoot`` :data:`PULSE_OVERSHOOTS`. Everything else is the law's (or
the user's file's) value.

How, in two stages, kept small (the whole commission on the simulated bench <= 30 s):

1. every candidate on the nominal twin, one noise seed, the profile with :data:`STEP_S`
   long steps (each step settles well within it);
2. the :data:`FINALISTS` best, on the nominal twin with two more seeds and on two perturbed
   twins (:func:`perturbed_twins`: time constants and sensor lag ``SIGMAS`` standard errors
   slower with the rise that much lower, and the opposite), scored by their worst run.

The winner is the finalist with the lowest worst score (then the lowest IAE). Then, for the
report and verification, its prediction on the main job's whole profile on the nominal twin.
The bound is the nominal twin's (computed once): the perturbed twins are the twin's
uncertainty, not other units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from pt326_control import controllers
from pt326_control.closed_loop import simulate
from pt326_control.control_loop import loop_parameters
from pt326_control.minimum_time import GOALS, BoundStep, minimum_time_bound
from pt326_control.setpoint_profile import SetpointProfile
from pt326_control.step_metrics import step_metrics
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_sim.plant import PlantParams, PT326Plant

FORM = "predictive"
GAIN_SCALES = (1.0, 1.5, 2.2)
LOOKAHEADS = (0.05, 0.1, 0.2)
PULSE_OVERSHOOTS = (0.3, 0.6)
BRAKES = (*(("lookahead", h) for h in LOOKAHEADS), *(("pulse", o) for o in PULSE_OVERSHOOTS))
BRAKE_TEXT = {"lookahead": "lookahead {:g} s", "pulse": "pulse ({:g} %)"}
STEP_S = 40.0
FINALISTS = 3
SIGMAS = 2.0
#: the smallest relative uncertainty a perturbed twin is given: a real heater is not exactly
#: the model family, however small the standard errors
UNCERTAINTY_FLOOR = 0.02
SEEDS = (1, 2, 3)


@dataclass(frozen=True)
class Uncertainty:
    """Relative standard errors of the twin: its rises, its time constants, its sensor lag."""

    rise: float = 0.0
    time_constant: float = 0.0
    sensor_lag: float = 0.0

    @classmethod
    def from_heater_model(cls, heater_model: dict) -> Uncertainty:
        """From a fitted heater model's dict (``HeaterFit.as_dict``: values and std_errors)."""
        se = heater_model.get("std_errors") or {}
        knots = heater_model.get("knots_V") or ()

        def worst(prefix: str, values) -> float:
            rel = []
            for u, v in zip(knots, values):
                e = se.get(f"{prefix}@{u:g}V")
                if e is not None and v and math.isfinite(e):
                    rel.append(e / abs(v))
            return float(max(rel, default=0.0))

        lag = heater_model.get("sensor_lag_s") or 0.0
        lag_se = se.get("sensor_lag", 0.0)
        return cls(worst("rise", heater_model.get("rise_degC") or ()),
                   worst("tau", heater_model.get("time_constants_s") or ()),
                   float(lag_se / lag) if lag and math.isfinite(lag_se) else 0.0)


def perturbed_twins(twin: PlantParams, uncertainty: Uncertainty,
                    sigmas: float = SIGMAS) -> dict[str, PlantParams]:
    """The twin ``sigmas`` standard errors slower (time constants and lag up, rise down) and
    faster (the opposite), each relative error at least :data:`UNCERTAINTY_FLOOR`."""
    def rel(v):
        return sigmas * max(v, UNCERTAINTY_FLOOR)

    out = {}
    for name, sign in (("slow", 1.0), ("fast", -1.0)):
        tau = 1.0 + sign * rel(uncertainty.time_constant)
        rise = 1.0 - sign * rel(uncertainty.rise)
        lag = 1.0 + sign * rel(uncertainty.sensor_lag)
        out[name] = replace(
            twin, rise_points=tuple((u, r * rise) for u, r in twin.rise_points),
            time_constant_points=tuple((u, t * tau) for u, t in twin.time_constant_points),
            sensor_lag=twin.sensor_lag * lag)
    return out


def controller_values(params_values: dict, model_values: dict, **changes) -> dict:
    """The controller node's values: the user's ``switching_pi`` section (``params_values``,
    checked as the node checks them), the identified model over it, then ``changes``."""
    schema = loop_parameters() + controllers.all_parameters()
    given = {k: v for k, v in {**params_values, **model_values}.items() if k in schema}
    return {**schema.check({**given, "form": FORM}), **changes}


def candidate_changes(values: dict, scale: float, brake: tuple[str, float]) -> dict:
    """The gains scaled; the bang ended by ("lookahead", s) or ("pulse", overshoot %)."""
    gains = {"kp": [float(v) * scale for v in values["kp"]],
             "ki": [float(v) * scale for v in values["ki"]]}
    kind, value = brake
    if kind == "pulse":
        return {**gains, "brake_pulse": True, "pulse_overshoot": value}
    return {**gains, "brake_pulse": False, "brake_lookahead": value}


@dataclass
class Prediction:
    """Per step of a run: metrics as the main job reads them, with the bound's ratios."""

    steps: list[dict]
    score: float
    iae: float
    run: object | None = None  # the closed-loop run (closed_loop.ClosedLoopRun)


class SensedBackend(SimulatedBackend):
    """The simulated bench that also keeps, at every reading, the temperature its sensor
    really had (the thermistor's state before the noise and the ADC): the goals are read on
    it. On the measurement the noise itself reads as overshoot: held at 55 degC on the third
    plant, a 1 s moving average of the measurement peaks 0.73-0.97 % of a 10 degC step above
    the mean (noise seeds 1-10), whatever the law does."""

    def __init__(self, plant: PT326Plant) -> None:
        super().__init__(plant)
        self.sensed: list[float] = []

    def read_input(self) -> float:
        self.sensed.append(self.plant.temperature)
        return super().read_input()


def run_on(unit: PlantParams, values: dict, profile: SetpointProfile, seed: int | None):
    """The law with ``values`` in closed loop on ``unit`` (noise ``seed``; None: off): the run
    and the sensor's true temperature at its samples."""
    plant = PT326Plant(unit, seed=seed) if seed is not None else \
        PT326Plant(replace(unit, noise_base=0.0, noise_per_degree=0.0), seed=0)
    backend = SensedBackend(plant)
    run = simulate(backend, controllers.make_controller(FORM, values), profile)
    return run, np.asarray(backend.sensed[:len(run.t)])


def step_rows(run, profile: SetpointProfile, bound: list[BoundStep],
              temperature=None) -> list[dict]:
    """Per step: the main job's metrics (from the first tick) and the ratios to the bound;
    on ``temperature`` (the sensor's true one, :func:`run_on`) or the run's measurement."""
    r = np.array([profile.value_at(t) for t in run.t])
    y = run.temperature if temperature is None else temperature
    rows = [m.as_dict() for m in step_metrics(run.t[1:], y[1:], r[1:])]
    for m, b in zip(rows, bound):
        m["judged"] = b.judged
        m["bound_rise_s"], m["bound_settling_s"] = b.rise_time_s, b.settling_time_s
        m["rise_ratio"] = _ratio(m.get("rise_time_s"), b.rise_time_s)
        m["settling_ratio"] = _ratio(m.get("settling_time_s"), b.settling_time_s)
    return rows


def _ratio(a, b):
    return None if a is None or not b else float(a) / float(b)


def step_score(m: dict) -> float:
    """The step's worst ratio to its goal (inf: a metric that could not be read; 0: a step
    too small to judge, ``minimum_time.SMALLEST_JUDGED_STEP``)."""
    if not m.get("judged", True):
        return 0.0
    parts = (m.get("rise_ratio"), GOALS["rise"]), (m.get("settling_ratio"), GOALS["settling"]), \
        (m.get("overshoot_pct"), GOALS["overshoot_pct"])
    return max((math.inf if v is None else max(float(v), 0.0) / g) for v, g in parts)


def predict(unit: PlantParams, values: dict, profile: SetpointProfile,
            bound: list[BoundStep], seed: int | None) -> Prediction:
    """The law with ``values`` in closed loop on ``unit`` (noise ``seed``; None: off), read on
    the sensor's true temperature."""
    run, sensed = run_on(unit, values, profile, seed)
    rows = step_rows(run, profile, bound, sensed)
    return Prediction(rows, max(step_score(m) for m in rows),
                      float(sum(m["iae_degC_s"] for m in rows)), run)


@dataclass
class TwinTuning:
    """What the search found (see the module)."""

    values: dict  # the winner's controller values (the node's, complete)
    changes: dict  # what the search set (kp, ki, brake_pulse, brake_lookahead)
    score: float  # the winner's worst score over the finals' runs
    met: bool  # score <= 1: every step of every final run within the goals
    candidates: list[dict] = field(default_factory=list)  # every candidate, both stages
    bound: list[BoundStep] = field(default_factory=list)  # on the tuning profile
    uncertainty: Uncertainty = field(default_factory=Uncertainty)


def tuning_profile(setpoints, step_s: float = STEP_S) -> SetpointProfile:
    return SetpointProfile.from_steps(tuple(setpoints), (step_s,) * len(setpoints))


def search(twin: PlantParams, base_values: dict, setpoints, uncertainty: Uncertainty,
           progress=None) -> TwinTuning:
    """The two-stage search of the module on ``twin`` from ``base_values`` (complete
    controller values with the identified model)."""
    profile = tuning_profile(setpoints)
    bound = minimum_time_bound(twin, profile)
    rows = []
    for scale in GAIN_SCALES:
        for brake in BRAKES:
            changes = candidate_changes(base_values, scale, brake)
            p = predict(twin, {**base_values, **changes}, profile, bound, SEEDS[0])
            rows.append({"gain_scale": scale, "brake": BRAKE_TEXT[brake[0]].format(brake[1]),
                         "nominal_score": p.score, "iae_degC_s": p.iae, "changes": changes})
            if progress:
                progress()
    rows.sort(key=lambda r: (r["nominal_score"], r["iae_degC_s"]))
    twins = {"nominal": twin, **perturbed_twins(twin, uncertainty)}
    runs = [("nominal", s) for s in SEEDS[1:]] + [(n, SEEDS[0]) for n in twins if n != "nominal"]
    for row in rows[:FINALISTS]:
        scores = {}
        for name, seed in runs:
            p = predict(twins[name], {**base_values, **row["changes"]}, profile, bound, seed)
            scores[f"{name} seed {seed}"] = p.score
            if progress:
                progress()
        row["final_scores"] = scores
        row["worst_score"] = max([row["nominal_score"], *scores.values()])
    finals = sorted(rows[:FINALISTS], key=lambda r: (r["worst_score"], r["iae_degC_s"]))
    best = finals[0]
    return TwinTuning({**base_values, **best["changes"]}, best["changes"], best["worst_score"],
                      best["worst_score"] <= 1.0, rows, bound, uncertainty)


def config_of(values: dict):
    """The law's config for complete controller values (a ``PredictiveConfig``)."""
    cls = controllers.controller_class(FORM)
    return cls.config_from_parameters(values)


def changed_values(values: dict, base: dict) -> dict:
    """The values that differ from ``base`` (what a params file must say)."""
    return {k: v for k, v in values.items() if base.get(k) != v}


__all__ = ["GOALS", "Prediction", "SensedBackend", "TwinTuning", "Uncertainty",
           "candidate_changes", "run_on",
           "controller_values", "perturbed_twins", "predict", "search", "step_rows",
           "step_score", "tuning_profile"]
