"""`step_test`: the identification experiment through the ROS 2 graph, recorded to a bag.

The controller is out of the loop: ``input_staircase`` drives the heater with a staircase of
held commands (default: the paper's 0 -> 1 -> 2 -> 3 V, 60 s each, Ts = 0.1 s; section III)
while ``driver`` (simulated bench, lock-step, publishing /clock), ``calibration`` and a bag
recorder run in one process on one executor. The bag (rosbag2, MCAP by default or sqlite3)
holds ``voltage``, ``temperature``, ``actuator_command``, ``applied_command`` and
``diagnostics``; ``identify`` reads it back. A summary of the experiment (staircase, bench,
bag) is written as YAML with ``-o``.

On a real bench, run the same nodes with ``ros2 run`` (``input_staircase`` answers each
``temperature`` sample, or publishes on a timer) and record with ``ros2 bag record``; or pass
``--backend usb1208fs`` here (real time, no lock-step).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pt326_driver.ros import topics
from pt326_identification.cli_support import (
    InputError,
    add_bench_arguments,
    check_bench_arguments,
    rounded,
    run_command,
    write_yaml,
)
from pt326_identification.identification.staircase import (
    PAPER_LEVELS,
    PAPER_STEP_S,
    Staircase,
    StaircaseError,
)
from pt326_sim.facts import SAMPLE_TIME
from pt326_sim.plant_file import PlantFileError, read_plant_file

#: What the experiment records (names relative to the bench's namespace).
RECORDED_TOPICS = topics.types_of(topics.STEP_TEST_RECORDED)


@dataclass
class StepTestResult:
    bag: Path
    staircase: Staircase
    bench: dict
    samples: int
    sim_s: float
    wall_s: float
    storage: str


def run_step_test(bag: str | Path, staircase: Staircase, bench: dict | None = None,
                  sample_time: float = SAMPLE_TIME, storage: str = "mcap",
                  backend: str = "simulated", calibration_params: str | Path | None = None,
                  progress=None) -> StepTestResult:
    """Run the staircase through the graph and record it to ``bag`` (a new directory).

    ``bench``: simulated-bench parameters for the driver (``sensor_position``,
    ``throttle_deg``, ``seed``, ``noise``, ...; the driver's ``sim.*`` parameters).
    ``calibration_params``: a --params-file for the calibration node (e.g. from
    ``fit_calibration``); default eq. (1).
    """
    # ROS is imported here so the package's plain-Python cores never load it
    from pt326_driver.bag.recorder_node import BagRecorderNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers
    from pt326_identification.identification.staircase_node import StaircaseInputNode

    bag = Path(bag)
    if bag.exists():
        raise InputError(f"{bag} exists; a bag is never overwritten (choose another output)")
    bench = dict(bench or {})
    simulated = backend == "simulated"
    started = time.monotonic()
    driver_params = {"backend": backend, "sample_time": float(sample_time),
                     "lockstep": simulated, "autostart": False,
                     **({f"sim.{k}": v for k, v in bench.items()} if simulated else {})}
    with InProcessGraph() as graph:
        try:
            driver = graph.add(DriverNode, use_sim_time=False, parameters=driver_params)
        except Exception as exc:  # a backend that cannot start: say so in one line
            raise InputError(f"the driver could not start: {exc}") from None
        graph.add(CalibrationNode, params_file=calibration_params, use_sim_time=simulated)
        graph.add(StaircaseInputNode, staircase, use_sim_time=simulated)
        recorder = graph.add(BagRecorderNode, bag, RECORDED_TOPICS, storage,
                             use_sim_time=simulated)
        wait_for_subscribers(graph, driver, {topics.VOLTAGE.name: 2, topics.TEMPERATURE.name: 2,
                                             topics.ACTUATOR_COMMAND.name: 2,
                                             topics.APPLIED_COMMAND.name: 1})
        if simulated:
            driver.start()
        end, next_report = staircase.end, [0.0]

        def elapsed() -> float:
            return driver.sim_time if simulated else time.monotonic() - started

        def report() -> None:
            if progress and elapsed() >= next_report[0]:
                progress(elapsed(), end)
                next_report[0] += end / 10
        done = graph.spin_until(lambda: elapsed() >= end - 1e-9,
                                timeout=max(120.0, 2 * end), on_spin=report)
        if not done:
            raise TimeoutError(f"the experiment stalled at {elapsed():.1f} s of {end:.0f} s")
        if simulated:
            driver.pause()  # no sample after the last stair, so the bag ends with the staircase
        samples = driver.samples
        # drain: every sample, and its answer, reaches the bag before it closes
        if not graph.spin_until(lambda: all(recorder.count(t) >= samples for t in
                                            topics.names((topics.VOLTAGE, topics.TEMPERATURE,
                                                          topics.ACTUATOR_COMMAND))),
                                timeout=10.0):
            raise TimeoutError("the recorder did not receive every sample")
    wall = time.monotonic() - started
    if progress:
        progress(end, end)
    return StepTestResult(bag, staircase, bench, samples, end, wall, storage)


def experiment_summary(result: StepTestResult, sample_time: float) -> dict:
    return {
        "bag": str(result.bag), "storage": result.storage,
        "sample_time": float(sample_time),
        "staircase": {"levels": [float(v) for v in result.staircase.levels],
                      "durations": [float(d) for d in result.staircase.durations]},
        "bench": dict(result.bench),
        "samples": result.samples, "simulated_s": rounded(result.sim_s),
        "wall_s": round(result.wall_s, 2),
        "topics": [t.in_namespace("/") for t in topics.STEP_TEST_RECORDED],
    }


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="step_test",
        description="Run the identification experiment (a staircase of heater inputs, "
                    "controller out of the loop) on the PT326 through the ROS 2 graph and "
                    "record it to a rosbag2 bag for `identify`.")
    p.add_argument("--output-dir", default="runs/step_test",
                   help="the bag is written to DIR/bag (default: %(default)s)")
    p.add_argument("--levels", type=float, nargs="+", default=list(PAPER_LEVELS),
                   help="input levels, DAQ volts (default: %(default)s)")
    p.add_argument("--durations", type=float, nargs="+", default=[PAPER_STEP_S],
                   help="seconds per level: one for all or one per level (default: "
                        "%(default)s)")
    p.add_argument("--down-steps", action="store_true",
                   help="come back down the staircase (a falling step per region too)")
    p.add_argument("--sample-time", type=float, default=SAMPLE_TIME,
                   help="s (default: %(default)s)")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                   help="rosbag2 storage (default: %(default)s)")
    p.add_argument("--backend", choices=("simulated", "usb1208fs"), default="simulated",
                   help="bench backend (default: %(default)s; usb1208fs runs in real time)")
    add_bench_arguments(p)
    p.add_argument("--no-noise", action="store_true", help="simulated bench: no noise")
    p.add_argument("--plant-file", metavar="YAML",
                   help="simulated bench: the unit to simulate, a plant file (keys: "
                        "PlantParams fields); --sensor-position and --throttle other than "
                        "their defaults change it")
    p.add_argument("--calibration", metavar="YAML",
                   help="--params-file for the calibration node (e.g. from fit_calibration)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write a YAML summary of the experiment here (default: "
                        "DIR/step_test.yaml)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        try:
            staircase = Staircase.from_levels(args.levels, args.durations, args.down_steps)
        except StaircaseError as exc:
            raise InputError(str(exc)) from None
        if not 1e-3 <= args.sample_time <= 10.0:
            raise InputError("--sample-time must be within 0.001..10 s")
        check_bench_arguments(args)
        if args.calibration and not Path(args.calibration).is_file():
            raise InputError(f"no such file: {args.calibration}")
        bag = Path(args.output_dir) / "bag"
        if bag.exists():
            raise InputError(f"{bag} exists; choose another --output-dir (bags are never "
                             "overwritten)")
        bench = {"sensor_position": args.sensor_position, "throttle_deg": float(args.throttle),
                 "seed": args.seed, "noise": not args.no_noise}
        if args.plant_file:
            try:
                read_plant_file(args.plant_file)  # refused before any node starts
            except PlantFileError as exc:
                raise InputError(f"--plant-file {exc}") from None
            bench["plant_file"] = str(Path(args.plant_file).resolve())
        if args.backend != "simulated":
            if args.plant_file:
                raise InputError("--plant-file is for the simulated bench only")
            bench = {}
        print(f"step test: levels {list(staircase.levels)} V, "
              f"{staircase.end:.0f} s, Ts {args.sample_time} s, {args.backend} bench "
              f"{bench or ''}".rstrip(), flush=True)

        def progress(t, end):
            print(f"  {t:7.1f} / {end:.0f} s  input {staircase.level_at(t):.3f} V", flush=True)

        result = run_step_test(bag, staircase, bench, args.sample_time, args.storage,
                               args.backend, args.calibration, progress)
        print(f"{result.samples} samples, {result.sim_s:.0f} s in {result.wall_s:.1f} s wall; "
              f"bag {result.bag} ({result.storage})")
        summary = Path(args.output) if args.output else Path(args.output_dir) / "step_test.yaml"
        write_yaml(summary, experiment_summary(result, args.sample_time),
                   header="Identification experiment written by step_test; "
                          "next: identify " + str(result.bag))
        print(f"wrote {summary}")
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
