"""`commission`: a new bench commissioned in one command (issue 20), on the simulated bench.

Phases, each with a live progress line (phase, elapsed and remaining time, temperature):

1. **pre-checks**: the bench answers, the sensor signal is plausible, the bench is at rest
   (temperature steady over :data:`REST_CHECK_S` at 0 V), the trip limit leaves room above
   the profile;
2. **experiment**: the designed two-stage identification experiment
   (:mod:`.experiment`); after its first stage, a bench that cannot reach the profile (a weak
   heater, a hot room) by a wide margin is told so, with the profile it can reach, and the
   heater goes off; one short by less is told so after the experiment, on the fit of its own
   map up to the heater's limit (:mod:`.pre_checks`);
3. **identification**: the heater model with standard errors, eq. (2)'s region models and
   form ``predictive``'s plant model (:mod:`..identification.heater_derived`);
4. **twin**: the plant file fitted from the experiment;
5. **tuning**: the main job's law (form ``predictive``) tuned on the twin through the
   registry's tuner interface (:mod:`.tuning_phase`), the paper's form for the report;
6. **verification**: the new and the old parameters in closed loop on the same bench,
   measured against the twin's prediction per step; the better kept (:mod:`.verification`);
7. **deploy**: ``params.yaml``, a complete params file (:func:`.deploy.complete_params`);
8. **report**: ``report.html``, one self-contained page (:mod:`.report_page`).

Written to ``--output-dir`` (a new directory; nothing is overwritten): ``experiment.csv``
(t, u, y: everything the bench recorded), ``twin.yaml`` (a plant file:
``closed_loop_experiment --plant-file``), ``models.yaml`` (the heater model, the region
models, the predictive law's model), ``params_model.yaml`` (the user's params file with that
model in the controller's section), ``params.yaml`` (deployed), ``report.html`` and
``commission.json`` (all of it, machine-readable).

The phases run on the driver's cores in one Python process (``BenchLoop`` with its
interlock, the calibration, ``closed_loop.simulate``): lock-step on the simulated bench, or
in real time (``--real-time``, and always on the DAQ: ``--backend usb1208fs``) one
:class:`.pacing.PacedBench` session, every sample at its deadline, the bench kept sampling
while commission computes (:mod:`.computing`). Ctrl-C at any phase: heater at 0 V, what was
recorded is written (a verification run's samples too), ``commission.json`` says where it
stopped, exit status 130; a fault in any phase (the DAQ unplugged included): heater at 0 V
(or why it could not be confirmed), the same files, one ``error:`` line, exit status 2.

``--console [PORT]``: the bench shown in the operator console as a bench, commission its
driver for the run (:mod:`.console_watch`; rclpy is imported only then); the console's
heater off stops the commissioning as Ctrl-C does, its setpoints are ignored.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pt326_control.console.console_parameters import CONSOLE_SCHEMA
from pt326_control.setpoint_profile import (
    PAPER_EXPERIMENT_SETPOINTS,
    paper_experiment,
)
from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.backends.simulated import PARAMETERS as SIM_PARAMETERS
from pt326_driver.bench.backends.simulated import backend_from_parameters
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.driver_parameters import (
    BACKENDS,
    backend_module,
    backend_values,
    driver_settings,
)
from pt326_driver.bench.driver_parameters import PARAMETERS as DRIVER_PARAMETERS
from pt326_driver.bench.interlocks import InterlockConfig
from pt326_driver.ros.params_files import (
    ParamsFileError,
    node_values,
    read_params_file,
    shared_value_problems,
)
from pt326_identification.cli_support import InputError, rounded, run_command, write_yaml
from pt326_identification.commissioning import report_page
from pt326_identification.commissioning.deploy import complete_params, with_identified_model
from pt326_identification.commissioning.experiment import (
    run_identification_experiment,
)
from pt326_identification.commissioning.pacing import BenchFault, Clock
from pt326_identification.commissioning.pre_checks import (
    REST_CHECK_S,
    final_reach_check,
    floor_check,
    pre_checks,
    reach_check,
)
from pt326_identification.commissioning.progress import Progress
from pt326_identification.commissioning.session import Bench, Interrupted
from pt326_identification.commissioning.tuning_phase import tune_on_twin
from pt326_identification.commissioning.verification import (
    REST_TIME_CONSTANTS,
    VerificationInterrupted,
    verify,
)
from pt326_identification.identification.heater_derived import (
    predictive_parameters,
    region_models,
    twin_params,
)
from pt326_identification.tuning import twin_tuner
from pt326_identification.tuning.tuner import law_parameters
from pt326_identification.tuning.twin_tuner import config_of
from pt326_sim.facts import SAMPLE_TIME
from pt326_sim.plant import PlantParams
from pt326_sim.plant_file import PlantFileError, read_plant_file, write_plant_file

TS = SAMPLE_TIME


# ---- the bench --------------------------------------------------------------------------------
def _params(path) -> dict:
    if not path:
        return {}
    try:
        return read_params_file(path)
    except ParamsFileError as exc:
        raise InputError(str(exc)) from None


def _sim_values(args, data: dict) -> dict:
    sim = {k[len("sim."):]: v for k, v in node_values(data, "driver").items()
           if k.startswith("sim.")}
    given = {"seed": args.seed, "sensor_position": args.sensor_position,
             "throttle_deg": args.throttle}
    sim.update({k: v for k, v in given.items() if v is not None})
    if args.plant_file:
        try:
            read_plant_file(args.plant_file)
        except PlantFileError as exc:
            raise InputError(f"--plant-file {exc}") from None
        sim["plant_file"] = str(Path(args.plant_file).resolve())
    try:
        return SIM_PARAMETERS.check({**SIM_PARAMETERS.defaults(), **{
            k: v for k, v in sim.items() if k in SIM_PARAMETERS}})
    except ValueError as exc:
        raise InputError(f"the simulated bench: {exc}") from None


def _limits(data: dict) -> tuple[InterlockConfig, Calibration, Calibration, float]:
    """The driver's interlock as the driver takes it (its whole parameter set checked), the
    driver's calibration (its trip), the calibration node's, and the highest temperature the
    experiment may reach (the trip limit less its reset margin)."""
    driver = {k: v for k, v in node_values(data, "driver").items() if k in DRIVER_PARAMETERS}
    cal = node_values(data, "calibration")
    try:
        interlock, driver_calibration = driver_settings(
            DRIVER_PARAMETERS.check({**DRIVER_PARAMETERS.defaults(), **driver}))
        calibration = Calibration(tuple(cal["coefficients"])) if "coefficients" in cal \
            else Calibration()
    except (TypeError, ValueError) as exc:
        raise InputError(f"the params file's driver/calibration: {exc}") from None
    return (interlock, driver_calibration, calibration,
            interlock.trip_temperature - interlock.reset_margin)


# ---- the command --------------------------------------------------------------------------------
def _parse(argv):
    p = argparse.ArgumentParser(
        prog="commission",
        description="Commission a PT326 bench in one command: pre-checks, a designed "
                    "identification experiment, identification with standard errors, a "
                    "digital twin (a plant file), the main job's law tuned on the twin, "
                    "verification on the bench, a complete params file and an HTML report. "
                    "On the simulated bench (lock-step, or --real-time) or a USB-1208FS "
                    "(real time). Ctrl-C at any time: heater at 0 V, the record kept.")
    p.add_argument("--output-dir", required=True,
                   help="a new directory for experiment.csv, twin.yaml, models.yaml, "
                        "params.yaml, report.html, commission.json (never overwritten)")
    p.add_argument("--params-file", default=None,
                   help="the bench's ROS parameter YAML (e.g. params/pt326.yaml): its "
                        "driver (backend, trip limit, interlock, usb1208fs.*), calibration "
                        "and simulated bench")
    p.add_argument("--backend", choices=tuple(BACKENDS), default=None,
                   help="the bench: simulated, or usb1208fs (the real DAQ, always in real "
                        "time; its usb1208fs.* from the params file's driver section). "
                        "Default: the params file's driver backend, else simulated")
    p.add_argument("--real-time", action="store_true",
                   help="run the simulated bench in real time, as a rehearsal of a real one "
                        "(each sample at its deadline, as on the DAQ)")
    p.add_argument("--setpoints", type=float, nargs="+",
                   default=list(PAPER_EXPERIMENT_SETPOINTS),
                   help="the profile the bench must serve, degC (default: %(default)s)")
    p.add_argument("--plant-file", default=None, metavar="YAML",
                   help="simulated bench: the unit to simulate (a plant file)")
    p.add_argument("--sensor-position", type=int, choices=(1, 2, 3), default=None,
                   help="the sensor hole (simulated bench: the one to simulate; usb1208fs: "
                        "the one the bench uses, for the twin; default 1)")
    p.add_argument("--throttle", type=float, default=None,
                   help="the throttle angle, 20..90 deg (simulated bench: to simulate; "
                        "usb1208fs: the bench's, for the twin; default 40)")
    p.add_argument("--console", nargs="?", const=CONSOLE_SCHEMA["port"].default, type=int,
                   default=None, metavar="PORT",
                   help="watch the commissioning live in the operator console on "
                        "127.0.0.1:PORT (%(const)s if no PORT is given), its bench shown as "
                        "a bench (commission is its driver for the run, on this machine's "
                        "ROS domain); the console's heater off stops it (heater at 0 V, the "
                        "record kept); setpoints are ignored: commission runs the loop")
    p.add_argument("--seed", type=int, default=None, help="simulated bench: noise seed")
    return p.parse_args(argv)


def experiment_phase(bench: Bench, progress: Progress, ambient: float, top: float,
                     limit: float):
    """Phase 2: the two-stage experiment, refused after stage 1 if the profile is out of
    reach."""
    progress.begin(1, 0.0)
    bench.phase()
    t_start, stage = bench.now, [0]

    def run(levels, durations):
        progress.end = (0.0 if stage[0] == 0 else bench.now - t_start) + sum(durations)
        u, y = bench.run(levels, durations, f"the experiment's stage {stage[0] + 1}")
        if stage[0] == 0:
            bench.hold(reach_check, u, y, ambient, top, limit,
                       what="checking the bench can reach the profile")
        stage[0] += 1
        return u, y

    return run_identification_experiment(
        run, ambient, limit, TS, progress.say,
        hold=lambda fn, *args: bench.hold(fn, *args, what="fitting the experiment"))


def identification_phase(e, progress: Progress, out: Path) -> dict:
    """Phase 3 (begun by the caller, before the computing starts): the models, written to
    models.yaml."""
    models = {"heater_model": e.fit.as_dict(), "region_models": region_models(e.fit),
              "predictive": predictive_parameters(e.fit.model)}
    for r in models["region_models"]:
        progress.say(f"region {r['region']}: K {r['K']:.2f} +- {r['K_std_error']:.2f} "
                     f"degC/V, tau {r['tau']:.2f} +- {r['tau_std_error']:.2f} s (falling "
                     f"{r['tau_falling']:.2f} s)")
    progress.say(f"fit {e.fit.fit_percent:.2f} %, {e.fit.whiteness.describe()}")
    write_yaml(out / "models.yaml", _plain(models),
               header="Written by commission: the heater model (with standard errors), "
                      "eq. (2)'s region models, form predictive's plant model")
    return models


@dataclass
class Opened:
    """The checked arguments and the bench they name (nothing written to it yet)."""

    data: dict
    backend_name: str
    sim: dict
    interlock: InterlockConfig
    driver_calibration: Calibration
    calibration: Calibration
    limit: float
    backend: object
    real_time: bool


_SIM_ONLY = (("--plant-file", "plant_file"), ("--seed", "seed"))


def _open(args, log=print) -> Opened:
    out = Path(args.output_dir)
    if out.exists() and any(out.iterdir()):
        raise InputError(f"{out} exists and is not empty; choose another --output-dir "
                         "(nothing is overwritten)")
    if args.console is not None and not 0 <= args.console <= 65535:
        raise InputError(f"--console PORT must be within 0..65535 (0: any free port), got "
                         f"{args.console}")
    data = _params(args.params_file)
    problems = shared_value_problems(data)
    if problems:
        raise InputError(f"{args.params_file}: {problems[0]}")
    name = args.backend or node_values(data, "driver").get("backend", "simulated")
    if name not in BACKENDS:
        raise InputError(f"{args.params_file}: unknown driver backend {name!r}")
    interlock, driver_calibration, calibration, limit = _limits(data)
    if name == "simulated":
        sim = _sim_values(args, data)
        try:
            backend = backend_from_parameters(sim)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        return Opened(data, name, sim, interlock, driver_calibration, calibration, limit,
                      backend, bool(args.real_time))
    for flag, attr in _SIM_ONLY:
        if getattr(args, attr) is not None:
            raise InputError(f"{flag} is for the simulated bench only")
    values = backend_values(name, node_values(data, "driver"))
    try:
        backend = backend_module(name).backend_from_parameters(values, log=log)
    except (BackendError, ValueError) as exc:  # no box, two boxes, no hidapi, bad values
        raise InputError(str(exc)) from None
    return Opened(data, name, {}, interlock, driver_calibration, calibration, limit, backend,
                  True)


def _unit(args, opened: Opened) -> tuple[int, float]:
    """The bench's sensor hole and throttle (the simulated unit's; a real bench's as told)."""
    if opened.backend_name == "simulated":
        p = opened.backend.plant.params
        return p.sensor_position, p.throttle_deg
    d = PlantParams()
    return (args.sensor_position or d.sensor_position,
            d.throttle_deg if args.throttle is None else float(args.throttle))


def commission(args, progress: Progress, clock: Clock | None = None) -> dict:
    """The eight phases (see the module); ``clock``: real time's clock (tests: a fake one)."""
    out = Path(args.output_dir)
    o = _open(args, progress.say)
    unit = _unit(args, o)
    watch = _watch(args, o, out, progress)  # before the bench is touched: a refusal heats
    bench = _bench(o, progress, clock, watch)  # nothing
    result = {"bench": {"backend": o.backend_name, "real_time": o.real_time,
                        "plant_file": o.sim.get("plant_file") or None,
                        "sensor_position": unit[0], "throttle_deg": unit[1]},
              "limit_degC": o.limit, "profile_degC": list(args.setpoints), "phases": {},
              "bench_time": {}}
    wall = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    try:
        _phases(args, o, unit, bench, watch, progress, result, out)
        result["status"] = "commissioned"
    except (Interrupted, KeyboardInterrupt):  # Ctrl-C, or a stop asked for (the console)
        result["status"] = "interrupted"
        what = bench.stop_reason or "interrupted (Ctrl-C)"
        _stopped(result, bench, progress, what)
        progress.say(f"{what} during {bench.activity}: {result['stopped']['heater']}")
    except Exception as exc:  # refused, the bench gone, a fault: the heater off, one line
        raise _stop_error(exc, result, bench, progress, out) from None
    finally:
        _finish(out, result, bench, progress, watch, wall)
    return result


def _bench(o: Opened, progress: Progress, clock, watch) -> Bench:
    """The bench, attached to the console's watch (closed if the bench cannot be made)."""
    try:
        bench = Bench(o.backend, o.interlock, o.calibration, progress, o.real_time, clock,
                      o.driver_calibration)
    except BaseException:
        if watch is not None:
            watch.close(None, "")
        raise
    if watch is not None:
        watch.attach(bench)
    return bench


def _phases(args, o: Opened, unit, bench: Bench, watch, progress: Progress, result: dict,
            out: Path) -> None:
    """Phases 1-8 on the bench, each recorded in ``result``."""
    top = max(args.setpoints)
    times = result["bench_time"]
    progress.begin(0, REST_CHECK_S)
    try:
        bench.open()
    except BackendError as exc:
        raise InputError(f"the bench does not answer: {exc}") from None
    if o.backend_name != "simulated":
        result["bench"]["daq"] = dict(o.backend.describe())
    bench.phase()
    ambient = pre_checks(bench, o.limit, top)
    floor_check(ambient, args.setpoints, o.limit)
    if watch is not None:  # before anything heats: no other bench in the console's tile
        if watch.discovery_left() > 0:  # (real time: the bench sampled meanwhile)
            bench.hold(time.sleep, watch.discovery_left(),
                       what="listening for another bench on ROS")
        watch.check_alone()
    progress.say(f"at rest at {ambient:.2f} degC; limit {o.limit:g} degC")
    result["phases"]["pre-checks"] = {"ambient_degC": ambient, "ok": True}

    e = experiment_phase(bench, progress, ambient, top, o.limit)
    times["experiment_s"] = bench.now
    final_reach_check(e.fit.model, ambient, top, o.limit)
    result["phases"]["experiment"] = {**e.design.as_dict(), "tied_top": e.tied_top,
                                      "peak_degC": float(e.y.max())}
    bench.phase()
    progress.begin(2)  # here, not in the computer: a stop while it starts is in phase 3
    models, twin_phase, twin, tuning = bench.hold(
        analysis_phases, list(args.setpoints), e, o.data, *unit,
        tuple(o.calibration.coefficients), out, what="identifying and tuning",
        progress=True)
    result["phases"].update({"identification": models, "twin": twin_phase,
                             "tuning": tuning})
    times["computing_s"] = bench.now - times["experiment_s"]
    runs = verification_phase(args, bench, progress, result, twin, models, tuning)
    times["verification_s"] = bench.now - times["experiment_s"] - times["computing_s"]
    closed = bench.close()  # the bench's part is done: heater at 0 V now
    progress.say(closed[1])
    result["bench_time_s"] = times["total_s"] = bench.now
    if bench.paced is not None:
        result["bench"]["pacing"] = bench.pacing()
    deploy_and_report(args, progress, out, result, tuning, o, e, runs)


def _stop_error(exc: Exception, result: dict, bench: Bench, progress: Progress,
                out: Path) -> InputError:
    """A stop that is not the user's, accounted for in ``result`` (the heater off): the one
    line commission ends with."""
    if isinstance(exc, InputError):  # refused mid-way (cannot reach, not at rest, a trip)
        result["status"] = "refused"
        result["reason"] = str(exc)
        _stopped(result, bench, progress, f"refused: {exc}")
        return exc
    recorded = f"recorded: {out / 'experiment.csv'}, {out / 'commission.json'}"
    result["status"] = "fault"
    if isinstance(exc, BenchFault):  # the DAQ stopped answering (unplugged, hung)
        result["reason"] = f"the bench stopped answering: {exc}"
        _stopped(result, bench, progress, result["reason"])
        return InputError(f"commission stopped in phase {progress.phase} during "
                          f"{bench.activity}: the bench stopped answering: {exc} "
                          f"({result['stopped']['heater']}; {recorded})")
    result["reason"] = f"{type(exc).__name__}: {exc}"  # a fault
    _stopped(result, bench, progress, result["reason"])
    return InputError(f"commission stopped by a fault in phase {progress.phase}: "
                      f"{type(exc).__name__}: {exc} ({result['stopped']['heater']}; "
                      f"{recorded})")


def _finish(out: Path, result: dict, bench: Bench, progress: Progress, watch,
            wall: float) -> None:
    """However commission ended: the heater off, the record and commission.json written, a
    report page, and the console closed last."""
    times = result["bench_time"]
    try:
        bench.close()
        result["phase_reached"] = progress.phase
        bench.write_csv(out / "experiment.csv")
        result["experiment_csv"] = str(out / "experiment.csv")
        result["bench_time_s"] = bench.now
        times["total_s"] = bench.now
        result["wall_time_s"] = time.monotonic() - wall
        result["timeline"] = bench.timeline
        if bench.paced is not None:
            result["bench"]["pacing"] = bench.pacing()
        (out / "commission.json").write_text(json.dumps(_plain(result), indent=1) + "\n")
        if not (out / "report.html").exists():
            _write_report(out, result, None, None, "")
    finally:  # the console last: the heater is at 0 V and the record written
        if watch is not None:
            watch.close(bench.close(), result.get("status", "stopped"))


def _watch(args, o: Opened, out: Path, progress: Progress):
    """``--console``: the bench on ROS and the console up (:mod:`.console_watch`; rclpy is
    imported only then), or None."""
    if args.console is None:
        return None
    from pt326_identification.commissioning.console_watch import ConsoleWatch

    return ConsoleWatch(not o.real_time, out).start(args.console, out.parent,
                                                     lambda text: print(text, flush=True))


def _stopped(result: dict, bench: Bench, progress: Progress, what: str) -> None:
    """commission.json's account of a stop: which phase, doing what, when, the heater."""
    ok, line = bench.close()
    result["stopped"] = {"phase": progress.phase, "during": bench.activity,
                         "bench_time_s": bench.now, "what": what,
                         "heater": "heater at 0 V" if ok else line,
                         "heater_off_confirmed": ok, "samples_recorded": len(bench.t)}


def analysis_phases(setpoints, e, data: dict, sensor_position: int, throttle: float,
                    coefficients, out: Path, progress):
    """Phases 3-5, no bench (in real time in the computing process while the bench holds
    0 V): identification, the twin, tuning on the twin. (models, the twin phase's record,
    the twin, the tuning)."""
    models = identification_phase(e, progress, out)
    progress.begin(3)
    twin = twin_params(e.fit, e.u, e.y, sensor_position, throttle, coefficients)
    write_plant_file(out / "twin.yaml", twin,
                     header="The digital twin written by commission (a plant file: keys "
                            "are PlantParams fields)\nclosed_loop_experiment --plant-file "
                            "this")
    params = with_identified_model(data, models["predictive"])
    write_yaml(out / "params_model.yaml", _plain(params),
               header="The params file with the plant model commission identified (form "
                      "predictive's map, time constants, lags); gains as they were, not "
                      "tuned yet\nclosed_loop_experiment --params-file this")
    twin_phase = {"plant_file": str(out / "twin.yaml"), "params": _plain(asdict(twin)),
                  "params_file": str(out / "params_model.yaml")}
    progress.begin(4)
    tuning = tune_on_twin(twin, models, data, setpoints, paper_experiment(), progress.say)
    return models, twin_phase, twin, dict(tuning)


def verification_phase(args, bench, progress, result, twin, models, tuning) -> dict:
    """Phase 6: the new and the old parameters in closed loop on the bench."""
    rest = REST_TIME_CONSTANTS * float(models["predictive"]["model_time_constants"][0])
    first_rest = max(0.0, rest - bench.rested_s())  # the time at 0 V so far counts
    progress.begin(5, first_rest + rest + 2 * twin_tuner.STEP_S * len(args.setpoints))
    bench.phase()
    try:
        ver = verify(bench, twin, {"new": tuning["values"], "old": tuning["old_values"]},
                     args.setpoints, [_bound(b) for b in tuning["bound"]], rest)
    except VerificationInterrupted:
        raise Interrupted() from None
    for name, r in ver["runs"].items():
        progress.say(f"{name} parameters on the bench: worst step at "
                     f"{r['measured_score']:.2f} of the goals (predicted "
                     f"{r['predicted_score']:.2f})")
    progress.say(f"kept: {ver['kept']} ({ver['why']})")
    runs = ver["runs"]
    result["phases"]["verification"] = {
        **ver, "runs": {n: {k: v for k, v in r.items() if k not in ("run", "predicted_run")}
                        for n, r in runs.items()}}
    return runs


def deploy_and_report(args, progress, out, result, tuning, o: Opened, e, runs) -> None:
    """Phases 7-8: the complete params file, the report."""
    ph = result["phases"]
    kept = ph["verification"]["kept"]
    progress.begin(6)
    values = tuning["values"] if kept == "new" else tuning["old_values"]
    section = law_parameters(config_of(values), values["form"])
    sim_values = {k: v for k, v in o.sim.items()  # a NaN or empty value is the default's
                  if v not in (None, "") and not (isinstance(v, float) and math.isnan(v))}
    params = complete_params(o.data, section, sim_values, o.interlock, o.calibration,
                             o.backend_name)
    launch = "" if o.backend_name == "simulated" else f" backend:={o.backend_name}"
    path = write_yaml(out / "params.yaml", _plain(params),
                      header="The complete params file commission deployed (driver, "
                             f"calibration, controller: the {kept} parameters)\n"
                             "closed_loop_experiment --params-file this; ros2 launch "
                             f"pt326_control bench.launch.py params_file:=this{launch}")
    ph["deploy"] = {"params_file": str(path), "kept": kept}
    progress.say(f"deployed: {path}")
    progress.begin(7)
    ph["report"] = {"html": str(out / "report.html")}
    result["status"] = "commissioned"
    _write_report(out, result, e, runs, Path(path).read_text())


def _bound(d: dict):
    from pt326_control.minimum_time import BoundStep

    return BoundStep(**d)


def _write_report(out: Path, result: dict, e, runs, deployed_text: str) -> None:
    figures = {}
    if e is not None:
        figures["experiment"] = report_page.experiment_figure(
            np.arange(len(e.y)) * TS, e.u, e.y, e.fit.y_hat)
    if runs:
        figures["verification"] = report_page.verification_figure(runs)
    (out / "report.html").write_text(report_page.page(_plain(result), figures, deployed_text))


def _plain(v):
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return rounded(float(v), 8)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def main(argv=None, clock: Clock | None = None) -> int:
    """The command; ``clock``: real time's clock (tests drive a whole commissioning on the
    device emulator with a fake one)."""
    args = _parse(sys.argv[1:] if argv is None else argv)
    if args.throttle is not None and not 20.0 <= args.throttle <= 90.0:
        print("error: --throttle must be within 20..90 deg", file=sys.stderr)
        return 2
    progress = Progress(args.real_time or args.backend == "usb1208fs")

    def body() -> int:
        result = commission(args, progress, clock)
        out = Path(args.output_dir)
        pacing = result["bench"].get("pacing")
        paced = (f", {pacing['missed_deadlines']} missed deadline(s) (latest sample "
                 f"{pacing['max_late_s'] * 1000:.0f} ms late)") if pacing else ""
        if result["status"] == "interrupted":
            print(f"stopped at {result['bench_time_s']:.1f} s of bench time{paced}; "
                  f"recorded: {out / 'experiment.csv'}, {out / 'commission.json'}")
            return 130
        print(f"commissioned in {result['bench_time_s']:.0f} s of bench time{paced}: "
              f"deployed {out / 'params.yaml'} ({result['phases']['deploy']['kept']} "
              f"parameters); report {out / 'report.html'}, {out / 'commission.json'}")
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
