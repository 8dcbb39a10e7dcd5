"""The main job: the paper's closed-loop experiment (section IV, Figs. 7-8) on the simulated PT326.

The real node graph runs in one process: ``driver`` (simulated backend, lock-step, publishing
/clock), ``calibration``, ``switching_pi``, ``setpoint_profile`` and a bag recorder, all on sim
time. Setpoint steps visit the three regions and come back (35 -> 45 -> 55 -> 45 -> 35 degC by
default). Every topic goes to a rosbag2 bag in MCAP storage; the bag is then read back and
turned into a figure (PNG) and per-step metrics (a table here, JSON on disk).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from pt326_driver.calibration_node import CalibrationNode
from pt326_driver.driver_node import DriverNode
from pt326_driver.in_process_graph import InProcessGraph, wait_for_subscribers
from pt326_driver.params_files import ParamsFileError, read_params_file, shared_value_problems
from pt326_driver.recorder_node import BagRecorderNode
from pt326_driver.recording import read_messages, scalar_series

from .controller_node import ControllerNode
from .controllers import forms
from .figures import closed_loop_figure
from .setpoint_profile import (
    PAPER_EXPERIMENT_SETPOINTS,
    PAPER_EXPERIMENT_STEP_S,
    ProfileError,
    SetpointProfile,
)
from .setpoint_profile_node import SetpointProfileNode
from .step_metrics import StepMetrics, format_table, step_metrics


@dataclass
class RunResult:
    output_dir: Path
    bag: Path
    figure: Path
    metrics_file: Path
    metrics: list[StepMetrics]
    samples: int
    wall_s: float
    sim_s: float
    interrupted: str | None = None  # the signal that ended the run early, if one did


def run_closed_loop(output_dir: str | Path, profile: SetpointProfile,
                    params_file: str | Path | None = None, controller: dict | None = None,
                    plant: dict | None = None, progress=None,
                    stop_on_signals: bool = False, console: dict | None = None,
                    network: dict | None = None) -> RunResult:
    """Run the loop through the graph for ``profile.end`` simulated seconds, then analyse it.

    ``network``: :class:`InProcessGraph`'s ``discovery`` and ``domain_id`` (default: discovery
    off, nothing outside this process hears the graph or is heard by it).

    With ``stop_on_signals``, Ctrl-C/SIGTERM end the run early but in order: heater to 0 V,
    every message so far in the bag, and the analysis of what was recorded. ``console``: the
    options of ``console.graph.add_console`` to watch the run live in a browser.
    """
    output_dir = Path(output_dir)
    bag = output_dir / "bag"
    started = time.monotonic()
    with InProcessGraph(**(network or {})) as graph:
        if stop_on_signals:
            graph.stop_on_signals()
        driver = graph.add(DriverNode, params_file=params_file, use_sim_time=False,
                           parameters={"lockstep": True, "autostart": False,
                                       **{f"sim.{k}": v for k, v in (plant or {}).items()}})
        graph.add(CalibrationNode, params_file=params_file)
        graph.add(ControllerNode, params_file=params_file, parameters=controller)
        graph.add(SetpointProfileNode, profile, parameters={"absolute_time": True})
        recorder = graph.add(BagRecorderNode, bag)
        if console is not None:
            from .console.graph import add_console, announce
            print(announce(add_console(graph, **console)[1]), flush=True)
        wait_for_subscribers(graph, driver, {"voltage": 2, "temperature": 2, "setpoint": 2,
                                             "actuator_command": 2, "applied_command": 1,
                                             "active_region": 1})
        driver.start()
        next_report = [0.0]

        def report() -> None:
            if progress and driver.sim_time >= next_report[0]:
                progress(driver.sim_time, profile.end)
                next_report[0] += profile.end / 10

        if not graph.spin_until(lambda: driver.sim_time >= profile.end - 1e-9,
                                timeout=max(120.0, profile.end), on_spin=report):
            if not graph.stop_requested:
                raise TimeoutError(f"the loop stalled at sim time {driver.sim_time:.1f} s")
        interrupted = graph.stop_requested
        driver.pause()
        samples = driver.samples
        # drain: the last sample's temperature and answer reach the bag before it closes
        graph.stop_requested = None
        if not graph.spin_until(lambda: all(recorder.count(t) >= samples for t in
                                            ("voltage", "temperature", "actuator_command",
                                             "active_region")),
                                timeout=10.0):
            raise TimeoutError("the recorder did not receive every sample")
        sim_s = driver.sim_time
    wall = time.monotonic() - started
    if progress and not interrupted:
        progress(profile.end, profile.end)

    messages = read_messages(bag)
    temperature = scalar_series(messages, "/temperature")
    setpoint = scalar_series(messages, "/setpoint")
    command = scalar_series(messages, "/actuator_command")
    region = scalar_series(messages, "/active_region")
    figure = closed_loop_figure(output_dir / "closed_loop.png", temperature, setpoint,
                                command, region)
    # the setpoint in force at each temperature sample
    idx = np.searchsorted(setpoint.t, temperature.t, side="right") - 1
    valid = idx >= 0
    metrics = step_metrics(temperature.t[valid], temperature.y[valid], setpoint.y[idx[valid]])
    metrics_file = output_dir / "metrics.json"
    metrics_file.write_text(json.dumps({
        "profile": {"times_s": profile.times, "setpoints_degC": profile.values,
                    "end_s": profile.end},
        "samples": samples, "simulated_s": round(sim_s, 3), "wall_time_s": round(wall, 2),
        "interrupted_by": interrupted,
        "steps": [m.as_dict() for m in metrics]}, indent=2))
    return RunResult(output_dir, bag, figure, metrics_file, metrics, samples, wall, sim_s,
                     interrupted)


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="closed_loop_experiment",
        description="Run the paper's closed-loop experiment on the simulated PT326 through the "
                    "ROS 2 graph; write a bag, a figure and metrics.")
    p.add_argument("--output-dir", default=None,
                   help="where to write (default runs/<UTC time>; runs/latest points to it)")
    p.add_argument("--params-file", default=None,
                   help="ROS parameter YAML for the nodes (e.g. params/pt326.yaml)")
    p.add_argument("--setpoints", type=float, nargs="+", default=list(PAPER_EXPERIMENT_SETPOINTS),
                   help="setpoint steps, degC (default: %(default)s)")
    p.add_argument("--step-duration", type=float, nargs="+", default=[PAPER_EXPERIMENT_STEP_S],
                   help="seconds per step: one for all, or one per step (default: %(default)s)")
    p.add_argument("--profile-file", default=None, help="CSV/YAML schedule instead of --setpoints")
    p.add_argument("--form", choices=forms(), default=None,
                   help="controller law (default: the parameters', positional; velocity = "
                        "the paper's literal eq. 3)")
    p.add_argument("--seed", type=int, default=None,
                   help="noise seed of the simulated plant (default: the parameters', 0)")
    p.add_argument("--sensor-position", type=int, choices=(1, 2, 3), default=None,
                   help="sensor hole (default: the parameters', 1)")
    p.add_argument("--throttle", type=float, default=None,
                   help="throttle angle, deg, 20..90 (default: the parameters', 40)")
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
    if domain_id is None:
        domain_id = int(os.environ.get("ROS_DOMAIN_ID") or 0)
    if not 0 <= domain_id <= 232:
        raise ValueError(f"--domain-id must be within 0..232, got {domain_id}")
    return {"discovery": DISCOVERY[discovery], "domain_id": domain_id}


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)
    try:
        profile = (SetpointProfile.from_file(args.profile_file) if args.profile_file
                   else SetpointProfile.from_steps(args.setpoints, args.step_duration))
    except ProfileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.params_file:
        try:
            problems = shared_value_problems(read_params_file(args.params_file))
        except ParamsFileError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if problems:
            print(f"error: {args.params_file}: {problems[0]}", file=sys.stderr)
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
    controller = {"form": args.form} if args.form else None
    given = {"seed": args.seed, "sensor_position": args.sensor_position,
             "throttle_deg": args.throttle}
    plant = {k: v for k, v in given.items() if v is not None}  # the rest: the params file

    def progress(t, end):
        print(f"  sim time {t:6.1f} / {end:.0f} s", flush=True)

    print(f"closed-loop experiment: setpoints {list(profile.values)} degC, "
          f"{profile.end:.0f} s simulated, lock-step through the ROS 2 graph")
    if args.discovery != "off":
        print(f"  discovery {network['discovery']}, ROS_DOMAIN_ID {network['domain_id']}: "
              "other processes can hear this graph")
    try:
        result = run_closed_loop(out, profile, params_file=args.params_file,
                                 controller=controller, plant=plant, progress=progress,
                                 stop_on_signals=True, network=network,
                                 console=(None if args.console is None else
                                          {"port": args.console, "runs_dir": out.parent}))
    except OSError as exc:  # the console's port is taken
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.output_dir is None:
        latest = Path("runs") / "latest"
        if latest.is_symlink() or not latest.exists():
            latest.unlink(missing_ok=True)
            latest.symlink_to(stamp)
    print(format_table(result.metrics))
    print(f"{result.samples} samples, {result.sim_s:.0f} s simulated in {result.wall_s:.1f} s "
          f"wall ({result.sim_s / result.wall_s:.0f}x real time)")
    print(f"wrote: bag {result.bag} (MCAP), figure {result.figure}, "
          f"metrics {result.metrics_file}")
    if result.interrupted:
        print(f"interrupted by {result.interrupted} at {result.sim_s:.1f} s simulated: heater "
              "at 0 V, everything up to then is in the bag")
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
