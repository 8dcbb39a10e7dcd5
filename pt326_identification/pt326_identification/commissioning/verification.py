"""Phase 6 of ``commission``: the tuned and the old parameters verified on the bench in
closed loop, measured against the twin's prediction, per step. Plain Python; no ROS.

The verification profile is the main job's setpoints (35/45/55/45/35 degC: regions I, II and
III, rising and falling) with ``twin_tuner.STEP_S`` long steps, from rest (the heater at 0 V
for :data:`REST_TIME_CONSTANTS` of the identified fall before each run; time the bench already
spent at 0 V counts, e.g. while commission tuned). Each run is the driver's ``BenchLoop`` with
its interlock and the calibration (``closed_loop.simulate``, what the lock-step graph runs; in
real time paced sample by sample on the bench's clock) on the same bench the experiment ran
on; its samples join the bench's record as they come, so a run stopped by Ctrl-C or a fault
keeps them. The runs follow one another on the bench; what is measured and predicted is
computed after the last. The new parameters are kept unless they did worse on the bench than
the old ones (the worst step's ratio to the goals); then the old ones are kept, and the
reason says so.
"""

from __future__ import annotations

from pt326_control import controllers
from pt326_control.closed_loop import simulate
from pt326_identification.cli_support import InputError
from pt326_identification.tuning import twin_tuner
from pt326_sim.facts import SAMPLE_TIME

REST_TIME_CONSTANTS = 6.0


class VerificationInterrupted(Exception):
    """Ctrl-C during a closed-loop run (the heater was set to 0 V); ``runs`` so far."""

    def __init__(self, runs: dict) -> None:
        super().__init__("interrupted")
        self.runs = runs


def verify(bench, twin, candidates: dict, setpoints, bound, rest_s: float) -> dict:
    """Each of ``candidates`` ({name: controller values}) on the bench, after a rest at 0 V:
    per step measured and predicted (the twin, noise off); the choice and why."""
    profile = twin_tuner.tuning_profile(setpoints)
    done = {}
    for name, values in candidates.items():
        rest = rest_s - bench.rested_s()
        if rest >= SAMPLE_TIME:
            bench.run((0.0,), (rest,), f"the rest before the {name} parameters' run")
        try:
            run = simulate(bench.backend, controllers.make_controller(twin_tuner.FORM, values),
                           profile, **bench.closed_loop_options(
                               f"the {name} parameters' verification run", profile))
        except KeyboardInterrupt:
            raise VerificationInterrupted(done) from None
        tripped = bench.tripped()
        if tripped:
            raise InputError(f"the bench tripped during the {name} parameters' verification "
                             f"run: {tripped} (heater at 0 V)")
        done[name] = (values, run)
    runs = {}
    for name, (values, run) in done.items():
        measured = twin_tuner.step_rows(run, profile, bound)
        predicted = twin_tuner.predict(twin, values, profile, bound, None)
        runs[name] = {"measured": measured, "predicted": predicted.steps,
                      "measured_score": max(twin_tuner.step_score(m) for m in measured),
                      "predicted_score": predicted.score,
                      "measured_iae_degC_s": float(sum(m["iae_degC_s"] for m in measured)),
                      "run": run, "predicted_run": predicted.run}
    new, old = runs.get("new"), runs.get("old")
    keep, why = "new", "the new parameters did at least as well on the bench as the old"
    if old is not None and new["measured_score"] > old["measured_score"]:
        keep = "old"
        why = (f"the new parameters did worse on the bench (worst step at "
               f"{new['measured_score']:.2f} of the goals) than the old ones "
               f"({old['measured_score']:.2f}): the old ones are kept")
    return {"profile": {"setpoints": list(setpoints), "step_s": twin_tuner.STEP_S},
            "rest_s": rest_s, "runs": runs, "kept": keep, "why": why}
