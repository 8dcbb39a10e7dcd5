"""From a bag of a bench's topics to the Figs. 7-8 figure and per-step metrics. Plain Python.

The one analysis of a closed-loop run: ``closed_loop_experiment`` writes its own report with
it and ``report`` writes one for any rosbag2 bag (MCAP or sqlite3; from ``record``, the main
job, or ``ros2 bag record``), so the two agree exactly.

Which topics. A bench is found by name: ``<ns>/temperature`` and ``<ns>/setpoint`` (needed),
``<ns>/actuator_command`` and ``<ns>/active_region`` (drawn when present), for one namespace
``ns`` (``""`` at the root). With several benches in one bag, name one.

Which times. Seconds from the first message of the bench's topics (bag time): a bag on the
main job's simulated clock starts at 0 and keeps its times, a bag on the wall clock starts at
0 too. The temperature is placed by its header stamp (the instant of the sample), the others
by the time they were recorded. The setpoint in force at each temperature sample is the last
one recorded at or before it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pt326_control.figures import closed_loop_figure
from pt326_control.step_metrics import StepMetrics, step_metrics
from pt326_driver.bag.bag_io import Series, bag_topics, read_messages, scalar_series
from pt326_driver.ros.topics import (
    ACTIVE_REGION,
    ACTUATOR_COMMAND,
    APPLIED_COMMAND,
    SETPOINT,
    TEMPERATURE,
    VOLTAGE,
)

NEEDED = (TEMPERATURE.name, SETPOINT.name)
DRAWN = (ACTUATOR_COMMAND.name, ACTIVE_REGION.name)
BENCH_TOPICS = (*NEEDED, *DRAWN, VOLTAGE.name, APPLIED_COMMAND.name)


class ReportError(ValueError):
    """A bag that cannot be reported on; the message says why."""


@dataclass
class BenchRun:
    """The series of one bench in a bag (times in s from the run's first message)."""

    namespace: str
    temperature: Series
    setpoint: Series
    command: Series
    region: Series


def bench_namespaces(topics) -> list[str]:
    """The namespaces with both a ``temperature`` and a ``setpoint`` topic ('' = root)."""
    found = []
    for topic in topics:
        if topic.endswith(f"/{TEMPERATURE.name}"):
            ns = topic[: -len(f"/{TEMPERATURE.name}")]
            if f"{ns}/{SETPOINT.name}" in topics:
                found.append(ns)
    return sorted(found)


def choose_namespace(topics, namespace: str | None = None) -> str:
    """The bench to report on: ``namespace`` if given (``/bench2`` or ``bench2``), else the
    only one in the bag."""
    benches = bench_namespaces(topics)
    if namespace is not None:
        ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
        if ns not in benches:
            raise ReportError(f"no bench in namespace {ns or '/'} in the bag (benches: "
                              f"{', '.join(b or '/' for b in benches) or 'none'})")
        return ns
    if not benches:
        raise ReportError("the bag holds no bench: it needs a temperature and a setpoint topic "
                          f"in one namespace; its topics: {', '.join(sorted(topics)) or 'none'}")
    if len(benches) > 1:
        names = ", ".join(b or "/" for b in benches)
        raise ReportError(f"the bag holds several benches ({names}); choose one with "
                          "--namespace")
    return benches[0]


def load_run(bag: str | Path, namespace: str | None = None) -> BenchRun:
    """The bench's series from ``bag`` (ReportError: not a bag, or no bench in it)."""
    try:
        topics = bag_topics(bag)
    except Exception as exc:  # rosbags raises its own errors for a missing or broken bag
        raise ReportError(f"{bag}: not a readable rosbag2 bag ({exc})") from None
    ns = choose_namespace(topics, namespace)
    wanted = [f"{ns}/{name}" for name in BENCH_TOPICS if f"{ns}/{name}" in topics]
    messages = read_messages(bag, wanted)
    firsts = [rows[0][0] for rows in messages.values() if rows]
    if not messages.get(f"{ns}/{TEMPERATURE.name}"):
        raise ReportError(f"{bag}: no message on {ns}/{TEMPERATURE.name}")
    t0 = min(firsts)
    series = {name: scalar_series(messages, f"{ns}/{name}", t0) for name in (*NEEDED, *DRAWN)}
    return BenchRun(ns, series[TEMPERATURE.name], series[SETPOINT.name],
                    series[ACTUATOR_COMMAND.name], series[ACTIVE_REGION.name])


def reference(run: BenchRun) -> tuple[Series, Series]:
    """The temperature samples that have a setpoint in force, and that setpoint at each (a
    setpoint published once, e.g. by ``ros2 topic pub --times 3``, holds until the next)."""
    temperature, setpoint = run.temperature, run.setpoint
    idx = np.searchsorted(setpoint.t, temperature.t, side="right") - 1
    valid = idx >= 0
    if np.count_nonzero(valid) < 3:
        raise ReportError("fewer than 3 temperature samples with a setpoint in force")
    t = temperature.t[valid]
    return Series(t, temperature.y[valid]), Series(t, setpoint.y[idx[valid]])


def run_metrics(run: BenchRun) -> list[StepMetrics]:
    """Per-step metrics of the temperature against the setpoint in force at each sample."""
    measured, wanted = reference(run)
    return step_metrics(measured.t, measured.y, wanted.y)


@dataclass
class Report:
    figure: Path
    metrics_file: Path
    metrics: list[StepMetrics]
    samples: int  # temperature samples in the bag


def write_report(run: BenchRun, output_dir: str | Path, title: str,
                 extra: dict | None = None) -> Report:
    """``closed_loop.png`` and ``metrics.json`` (``extra`` fields first, then the steps) in
    ``output_dir``."""
    output_dir = Path(output_dir)
    metrics = run_metrics(run)
    figure = closed_loop_figure(output_dir / "closed_loop.png", run.temperature,
                                reference(run)[1], run.command, run.region, title=title)
    metrics_file = output_dir / "metrics.json"
    metrics_file.write_text(json.dumps({**(extra or {}),
                                        "steps": [m.as_dict() for m in metrics]}, indent=2))
    return Report(figure, metrics_file, metrics, len(run.temperature.t))
