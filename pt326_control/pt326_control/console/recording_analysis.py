"""A console recording turned into the main job's figure and metrics. Plain Python; no ROS.

The same outputs as ``closed_loop_experiment`` (``closed_loop.png``, ``metrics.json``) from a
bag the console recorded, for the bench's namespace.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pt326_control.step_metrics import step_metrics
from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_driver.ros.topics import ACTIVE_REGION, ACTUATOR_COMMAND, SETPOINT, TEMPERATURE


def topic(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def analyse_recording(bag: Path, out_dir: Path, namespace: str = "/",
                      initial_setpoint: float | None = None) -> dict:
    """Write the figure and metrics of a recorded bag; {'figure', 'metrics', 'samples'} or
    {'error'} when the bag holds too little to analyse. ``initial_setpoint``: the one in
    force when the recording began (the bag holds only setpoints sent after)."""
    from pt326_control.figures import closed_loop_figure  # matplotlib: only when a recording ends

    messages = read_messages(bag)
    series = {n.name: scalar_series(messages, topic(namespace, n.name))
              for n in (TEMPERATURE, SETPOINT, ACTUATOR_COMMAND, ACTIVE_REGION)}
    temperature, setpoint = series[TEMPERATURE.name], series[SETPOINT.name]
    if initial_setpoint is not None and len(temperature.t):
        start = min(temperature.t[0], setpoint.t[0] if len(setpoint.t) else np.inf)
        setpoint.t = np.r_[start, setpoint.t]
        setpoint.y = np.r_[initial_setpoint, setpoint.y]
    if len(temperature.t) < 3 or len(setpoint.t) == 0:
        return {"error": f"too little recorded ({len(temperature.t)} samples, "
                         f"{len(setpoint.t)} setpoints) for a figure"}
    t0 = temperature.t[0]
    for s in series.values():
        s.t = s.t - t0
    figure = closed_loop_figure(Path(out_dir) / "closed_loop.png", temperature, setpoint,
                                series[ACTUATOR_COMMAND.name], series[ACTIVE_REGION.name],
                                title="Switching PI control of the PT326 (console recording)")
    idx = np.searchsorted(setpoint.t, temperature.t, side="right") - 1
    valid = idx >= 0
    steps = []
    if valid.sum() >= 3:
        steps = step_metrics(temperature.t[valid], temperature.y[valid], setpoint.y[idx[valid]])
    metrics = Path(out_dir) / "metrics.json"
    metrics.write_text(json.dumps({"samples": int(len(temperature.t)),
                                   "namespace": namespace, "bag": str(bag),
                                   "steps": [m.as_dict() for m in steps]}, indent=2))
    return {"figure": str(figure), "metrics": str(metrics), "samples": int(len(temperature.t))}
