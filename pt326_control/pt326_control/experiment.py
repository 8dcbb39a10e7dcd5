"""The main job: the paper's closed-loop experiment (section IV, Figs. 7-8), on the simulated
PT326 or on a real bench.

The real node graph runs in one process: ``driver``, ``calibration``, ``switching_pi``,
``setpoint_profile`` and a bag recorder. Setpoint steps visit the three regions and come back
(35 -> 45 -> 55 -> 45 -> 35 degC by default). Every topic goes to a rosbag2 bag in MCAP
storage; the bag is then read back by :mod:`.bag_report` (what ``report`` runs on any bag) and
turned into a figure (PNG) and per-step metrics (a table here, JSON on disk).

* Simulated, lock-step (default): the driver owns the clock (``/clock``, every node on sim
  time) and the run is as fast as the graph and repeatable.
* Real time (``--real-time``, and always with ``--backend usb1208fs``): every node on the wall
  clock, the driver sampling on its timer, a live progress line once a second. The USB
  backend's parameters (``usb1208fs.*``) come from the params file's driver section.

Before anything is heated the profile is checked against the bench's limits
(:mod:`.profile_limits`). The heater is at 0 V at the end and on every interruption (Ctrl-C,
SIGTERM: the run stops in order, and what was recorded is analysed).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from pt326_control.bag_report import load_run, write_report
from pt326_control.controller_node import ControllerNode
from pt326_control.controllers import forms
from pt326_control.profile_limits import bench_limits, profile_problems, start_warnings
from pt326_control.run_status import Every, LiveStatus, status_line
from pt326_control.setpoint_profile import (
    PAPER_EXPERIMENT_SETPOINTS,
    PAPER_EXPERIMENT_STEP_S,
    ProfileError,
    SetpointProfile,
)
from pt326_control.setpoint_profile_node import SetpointProfileNode
from pt326_control.step_metrics import StepMetrics, format_table
from pt326_driver.bag.recorder_node import BagRecorderNode
from pt326_driver.bench.backends.base import Backend, BackendError
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.in_process_graph import (
    InProcessGraph,
    domain_id_of,
    wait_for_subscribers,
)
from pt326_driver.ros.orderly_stop import driver_failure_line, raised_by
from pt326_driver.ros.params_files import (
    ParamsFileError,
    node_values,
    read_params_file,
    shared_value_problems,
)
from pt326_driver.ros.topics import (
    ACTIVE_REGION,
    ACTUATOR_COMMAND,
    APPLIED_COMMAND,
    SETPOINT,
    TEMPERATURE,
    VOLTAGE,
    names,
)
from pt326_sim.plant_file import PlantFileError, read_plant_file

#: One message per sample: the bag holds every sample once it has as many of each.
SAMPLE_TOPICS = names((VOLTAGE, TEMPERATURE, ACTUATOR_COMMAND, ACTIVE_REGION))
TITLES = {"simulated": "Switching PI control of the PT326 (simulated)",
          "simulated real time": "Switching PI control of the PT326 (simulated, real time)",
          "usb1208fs": "Switching PI control of the PT326 (USB-1208FS)"}


class DriverDied(RuntimeError):
    """The driver died mid-run (a callback of it raised); the graph was stopped, 0 V first."""


@dataclass
class RunResult:
    output_dir: Path
    bag: Path
    figure: Path
    metrics_file: Path
    metrics: list[StepMetrics]
    samples: int
    wall_s: float
    sim_s: float  # s of the profile run (simulated, or wall seconds in real time)
    interrupted: str | None = None  # the signal that ended the run early, if one did


@dataclass
class Bench:
    """Which bench the graph drives: the driver's ``backend`` parameter (``simulated`` or
    ``usb1208fs``), in lock-step or real time; ``backend_object`` hands the driver a backend
    built elsewhere (tests: an emulated DAQ); ``plant``: the simulated bench's overrides."""

    backend: str = "simulated"
    real_time: bool = False
    plant: dict | None = None
    backend_object: Backend | None = None

    @property
    def lockstep(self) -> bool:
        return self.backend == "simulated" and not self.real_time

    @property
    def kind(self) -> str:
        return self.backend if not self.real_time or self.backend != "simulated" else (
            "simulated real time")

    def driver_parameters(self) -> dict:
        values = {"lockstep": self.lockstep, "autostart": False} if self.lockstep else {
            "lockstep": False}
        if self.backend_object is None:
            values["backend"] = self.backend
        if self.backend == "simulated":
            values.update({f"sim.{k}": v for k, v in (self.plant or {}).items()})
        return values


def run_closed_loop(output_dir: str | Path, profile: SetpointProfile,
                    params_file: str | Path | None = None, controller: dict | None = None,
                    plant: dict | None = None, progress=None,
                    stop_on_signals: bool = False, bench: Bench | None = None,
                    console: dict | None = None, network: dict | None = None) -> RunResult:
    """Run the loop through the graph for ``profile.end`` seconds, then analyse the bag.

    ``progress(LiveStatus)`` is called every tenth of the profile (lock-step) or every wall
    second (real time). With ``stop_on_signals``, Ctrl-C/SIGTERM end the run early but in
    order: heater to 0 V, every message so far in the bag, and the analysis of what was
    recorded. A bench that cannot be opened raises BackendError (nothing was heated); a driver
    that dies mid-run (a callback of it raises) stops the whole graph, its 0 V first, and
    raises :class:`DriverDied` with the one line to say.
    ``console``: the options of ``console.graph.add_console`` to watch the run live in a
    browser. ``network``: :class:`InProcessGraph`'s ``discovery`` and ``domain_id`` (default:
    discovery off, nothing outside this process hears the graph or is heard by it).
    """
    bench = bench or Bench(plant=plant)
    output_dir = Path(output_dir)
    bag = output_dir / "bag"
    started = time.monotonic()
    with InProcessGraph(**(network or {})) as graph:
        if stop_on_signals:
            graph.stop_on_signals()
        if console is not None:
            from pt326_control.console.graph import add_console, announce
            print(announce(add_console(graph, **console)[1]), flush=True)
        run = _lockstep_run if bench.lockstep else _real_time_run
        try:
            samples, sim_s, interrupted = run(graph, bench, bag, profile, params_file,
                                              controller, progress or (lambda status: None))
        except Exception as exc:  # the bench stops as a whole when its driver dies
            driver = next((n for n in graph.nodes if isinstance(n, DriverNode)), None)
            if driver is None or not raised_by(exc, driver, driver.loop, driver.loop.backend,
                                               driver.loop.interlock):
                raise
            raise DriverDied(driver_failure_line(exc)) from exc  # leaving: graph.close()
    wall = time.monotonic() - started
    report = write_report(load_run(bag), output_dir, TITLES[bench.kind], extra={
        "profile": {"times_s": profile.times, "setpoints_degC": profile.values,
                    "end_s": profile.end},
        "bench": bench.kind, "samples": samples, "simulated_s": round(sim_s, 3),
        "wall_time_s": round(wall, 2), "interrupted_by": interrupted})
    return RunResult(output_dir, bag, report.figure, report.metrics_file, report.metrics,
                     samples, wall, sim_s, interrupted)


def _add_bench(graph, bench: Bench, params_file, use_sim_time: bool, controller: dict | None):
    args = () if bench.backend_object is None else (bench.backend_object,)
    driver = graph.add(DriverNode, *args, params_file=params_file, use_sim_time=False,
                       parameters=bench.driver_parameters())
    graph.add(CalibrationNode, params_file=params_file, use_sim_time=use_sim_time)
    control = graph.add(ControllerNode, params_file=params_file, parameters=controller,
                        use_sim_time=use_sim_time)
    return driver, control


def live_status(driver, control, t: float, end: float) -> LiveStatus:
    """What the bench is doing now, read off the driver's and the controller's cores."""
    loop, interlock = driver.loop, driver.loop.interlock
    note = ("TRIPPED: " + interlock.trip_reason if interlock.tripped else
            "bench unreachable: " + loop.fault if loop.fault else
            "no actuator_command: heater held at 0 V" if interlock.watchdog_expired else "")
    return LiveStatus(t, end, control.loop.setpoint, interlock.last_temperature,
                      loop.applied, control.controller.region, note,
                      "sim time" if loop.lockstep else "time")


def _lockstep_run(graph, bench, bag, profile, params_file, controller, progress):
    driver, control = _add_bench(graph, bench, params_file, True, controller)
    graph.add(SetpointProfileNode, profile, parameters={"absolute_time": True})
    recorder = graph.add(BagRecorderNode, bag)
    wait_for_subscribers(graph, driver, {VOLTAGE.name: 2, TEMPERATURE.name: 2, SETPOINT.name: 2,
                                         ACTUATOR_COMMAND.name: 2, APPLIED_COMMAND.name: 1,
                                         ACTIVE_REGION.name: 1})
    driver.start()
    every = Every(profile.end / 10)

    def report() -> None:
        if every.due(driver.sim_time):
            progress(live_status(driver, control, driver.sim_time, profile.end))

    if not graph.spin_until(lambda: driver.sim_time >= profile.end - 1e-9,
                            timeout=max(120.0, profile.end), on_spin=report):
        if not graph.stop_requested:
            raise TimeoutError(f"the loop stalled at sim time {driver.sim_time:.1f} s")
    interrupted = graph.stop_requested
    driver.pause()
    samples = driver.samples
    # drain: the last sample's temperature and answer reach the bag before it closes
    graph.stop_requested = None
    drained = graph.spin_until(lambda: all(recorder.count(t) >= samples
                                           for t in SAMPLE_TOPICS), timeout=10.0)
    if not drained and not graph.stop_requested:  # a second Ctrl-C only cuts the drain short
        raise TimeoutError("the recorder did not receive every sample")
    interrupted = interrupted or graph.stop_requested
    if not interrupted and every.due(profile.end):  # the end, unless just reported
        progress(live_status(driver, control, profile.end, profile.end))
    return samples, driver.sim_time, interrupted


def _real_time_run(graph, bench, bag, profile, params_file, controller, progress):
    driver, control = _add_bench(graph, bench, params_file, False, controller)
    graph.add(BagRecorderNode, bag, use_sim_time=False)
    wait_for_subscribers(graph, driver, {VOLTAGE.name: 2, TEMPERATURE.name: 2,
                                         ACTUATOR_COMMAND.name: 2, APPLIED_COMMAND.name: 2,
                                         ACTIVE_REGION.name: 1})
    follower = graph.add(SetpointProfileNode, profile, use_sim_time=False)
    wait_for_subscribers(graph, driver, {SETPOINT.name: 2})
    began, every, warned = time.monotonic(), Every(1.0), [False]

    def report() -> None:
        t = time.monotonic() - began
        temperature = driver.loop.interlock.last_temperature
        if not warned[0] and temperature is not None and bench.backend != "simulated":
            warned[0] = True
            for line in start_warnings(profile, temperature):
                print(f"warning: {line}", file=sys.stderr, flush=True)
        if every.due(t):
            progress(live_status(driver, control, min(t, profile.end), profile.end))

    graph.spin_until(lambda: follower.finished, timeout=profile.end + 60.0, on_spin=report)
    interrupted = graph.stop_requested
    elapsed = min(time.monotonic() - began, profile.end)
    if not interrupted:
        progress(live_status(driver, control, profile.end, profile.end))
    return driver.samples, elapsed, interrupted


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="closed_loop_experiment",
        description="Run the paper's closed-loop experiment through the ROS 2 graph, on the "
                    "simulated PT326 (lock-step, or --real-time) or on a real bench "
                    "(--backend usb1208fs, in real time); write a bag, a figure and metrics.")
    p.add_argument("--output-dir", default=None,
                   help="where to write (default runs/<UTC time>; runs/latest points to it)")
    p.add_argument("--params-file", default=None,
                   help="ROS parameter YAML for the nodes (e.g. params/pt326.yaml), the USB "
                        "backend's usb1208fs.* included")
    p.add_argument("--backend", choices=("simulated", "usb1208fs"), default=None,
                   help="the bench (default: the params file's driver backend, else simulated)")
    p.add_argument("--real-time", action="store_true",
                   help="simulated bench in real time, as on hardware (usb1208fs always is)")
    p.add_argument("--setpoints", type=float, nargs="+", default=list(PAPER_EXPERIMENT_SETPOINTS),
                   help="setpoint steps, degC (default: %(default)s)")
    p.add_argument("--step-duration", type=float, nargs="+", default=[PAPER_EXPERIMENT_STEP_S],
                   help="seconds per step: one for all, or one per step (default: %(default)s)")
    p.add_argument("--profile-file", default=None, help="CSV/YAML schedule instead of --setpoints")
    p.add_argument("--form", choices=forms(), default=None,
                   help="controller law (default: the parameters', positional; velocity = "
                        "the paper's literal eq. 3)")
    p.add_argument("--seed", type=int, default=None,
                   help="simulated bench: noise seed (default: the parameters', 0)")
    p.add_argument("--sensor-position", type=int, choices=(1, 2, 3), default=None,
                   help="simulated bench: sensor hole (default: the parameters', 1)")
    p.add_argument("--throttle", type=float, default=None,
                   help="simulated bench: throttle angle, deg, 20..90 (default: the "
                        "parameters', 40)")
    p.add_argument("--plant-file", default=None, metavar="YAML",
                   help="simulated bench: the unit to simulate, a plant file (keys: "
                        "PlantParams fields, e.g. a twin from commission); --sensor-position, "
                        "--throttle change it")
    p.add_argument("--console", nargs="?", const=8326, type=int, default=None, metavar="PORT",
                   help="watch the run live: the operator console on 127.0.0.1:PORT (8326 "
                        "if no PORT is given) while the run lasts")
    p.add_argument("--discovery", choices=tuple(DISCOVERY), default="off",
                   help="who can see the graph: off (default: this process only), localhost "
                        "(other processes on this machine, e.g. ros2 topic echo), subnet (the "
                        "whole network: other benches too; only when you mean it)")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID with --discovery localhost/subnet (default: the "
                        "environment's, else 0); give each bench its own")
    return p.parse_args(argv)


#: --discovery -> ROS_AUTOMATIC_DISCOVERY_RANGE
DISCOVERY = {"off": "OFF", "localhost": "LOCALHOST", "subnet": "SUBNET"}


def network_options(discovery: str, domain_id: int | None) -> dict:
    """The in-process graph's network: off (a private domain), or on this domain."""
    if discovery == "off":
        return {"discovery": "OFF"}
    return {"discovery": DISCOVERY[discovery],
            "domain_id": domain_id_of(domain_id, "--domain-id")}


class UsageError(ValueError):
    """Bad input: printed as one ``error:`` line, exit status 2."""


def _read_params(path) -> dict:
    if not path:
        return {}
    try:
        data = read_params_file(path)
    except ParamsFileError as exc:
        raise UsageError(str(exc)) from None
    problems = shared_value_problems(data)
    if problems:
        raise UsageError(f"{path}: {problems[0]}")
    return data


def _plan(args) -> tuple[SetpointProfile, Bench]:
    """The profile and the bench the arguments ask for, checked (UsageError: why not)."""
    try:
        profile = (SetpointProfile.from_file(args.profile_file) if args.profile_file
                   else SetpointProfile.from_steps(args.setpoints, args.step_duration))
    except ProfileError as exc:
        raise UsageError(str(exc)) from None
    data = _read_params(args.params_file)
    backend = args.backend or node_values(data, "driver").get("backend", "simulated")
    if backend not in ("simulated", "usb1208fs"):
        raise UsageError(f"{args.params_file}: unknown driver backend {backend!r}")
    given = {"seed": args.seed, "sensor_position": args.sensor_position,
             "throttle_deg": args.throttle}
    plant = {k: v for k, v in given.items() if v is not None}  # the rest: the params file
    if args.plant_file:
        try:
            read_plant_file(args.plant_file)  # refused here, before any node starts
        except PlantFileError as exc:
            raise UsageError(f"--plant-file {exc}") from None
        plant["plant_file"] = str(Path(args.plant_file).resolve())
    if plant and backend != "simulated":
        raise UsageError(f"--{next(iter(plant)).replace('_deg', '').replace('_', '-')} is "
                         "for the simulated bench only")
    bench = Bench(backend, args.real_time or backend != "simulated", plant)
    problems = profile_problems(profile, bench_limits(data, "", backend == "simulated", plant))
    if problems:
        raise UsageError(f"the profile leaves the bench's limits: {problems[0]}"
                         + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    return profile, bench


def progress_printer(real_time: bool, stream=None):
    """Lock-step: a line every tenth of the run. Real time: one live line, rewritten every
    second on a terminal (a new line every 10 s when the output is a file or a pipe)."""
    stream = stream or sys.stdout
    live = real_time and stream.isatty()
    count = [0]

    def show(status: LiveStatus) -> None:
        count[0] += 1
        done = status.t >= status.end
        if live:
            print("\r" + status_line(status), end="\n" if done else "", file=stream,
                  flush=True)
        elif not real_time or done or count[0] % 10 == 1:
            print(status_line(status), file=stream, flush=True)

    return show


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)
    try:
        profile, bench = _plan(args)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        network = network_options(args.discovery, args.domain_id)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    out = Path(args.output_dir) if args.output_dir else Path("runs") / stamp
    if (out / "bag").exists():
        print(f"error: {out / 'bag'} exists; choose another --output-dir (runs are never "
              "overwritten)", file=sys.stderr)
        return 2
    how = ("lock-step" if bench.lockstep else "in real time") + " through the ROS 2 graph"
    print(f"closed-loop experiment on the {bench.backend} bench: setpoints "
          f"{list(profile.values)} degC, {profile.end:.0f} s, {how}", flush=True)
    try:
        result = run_closed_loop(out, profile, params_file=args.params_file,
                                 controller={"form": args.form} if args.form else None,
                                 progress=progress_printer(bench.real_time),
                                 stop_on_signals=True, bench=bench, network=network,
                                 console=(None if args.console is None else
                                          {"port": args.console, "runs_dir": out.parent}))
    except (BackendError, ValueError, OSError) as exc:  # no bench, parameters the nodes
        # refuse, or the console's port taken
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except DriverDied as exc:  # the graph is down, the heater at 0 V; the bag up to here
        print(f"error: {exc}; the bag up to then: {out / 'bag'}", file=sys.stderr)
        return 1
    if args.output_dir is None:
        latest = Path("runs") / "latest"
        if latest.is_symlink() or not latest.exists():
            latest.unlink(missing_ok=True)
            latest.symlink_to(stamp)
    return _summary(result, bench)


def _summary(result: RunResult, bench: Bench) -> int:
    print(format_table(result.metrics))
    clock = "simulated" if bench.lockstep else "in real time"
    print(f"{result.samples} samples, {result.sim_s:.0f} s {clock} in {result.wall_s:.1f} s "
          f"wall ({result.sim_s / max(result.wall_s, 1e-9):.0f}x real time)")
    print(f"wrote: bag {result.bag} (MCAP), figure {result.figure}, "
          f"metrics {result.metrics_file}")
    if result.interrupted:
        print(f"interrupted by {result.interrupted} at {result.sim_s:.1f} s: heater at 0 V, "
              "everything up to then is in the bag")
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
