"""Record on/off from the page: issue 9's recorder (``BagRecorderNode``) in the console's
process, on the console's executor; when it stops, the figure and metrics of the recording
are written beside the bag (in a worker thread: matplotlib must not hold up the executor).
"""

from __future__ import annotations

import threading
from pathlib import Path

from rclpy.node import Node
from rclpy.parameter import Parameter

from pt326_control.console.bench_link import BenchLink
from pt326_control.console.recording_analysis import analyse_recording
from pt326_control.console.runs import describe, recording_dir
from pt326_driver.bag.recorder_node import BagRecorderNode


def start_recording(node: Node, link: BenchLink, runs_dir: Path) -> tuple[bool, str]:
    if link.recorder is not None:
        return False, f"already recording to {link.recording_dir}"
    out = recording_dir(runs_dir)
    use_sim_time = node.get_parameter("use_sim_time").value
    try:
        recorder = BagRecorderNode(
            out / "bag", context=node.context, namespace=link.namespace,
            cli_args=["--ros-args", "-r", "__node:=console_recorder"],
            parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
    except (OSError, ValueError) as exc:
        return False, f"cannot record: {exc}"
    node.executor.add_node(recorder)
    link.recorder, link.recording_dir = recorder, out
    # the setpoint in force when the recording starts: the bag has it only if it is sent again
    link.recording_setpoint = link.hub.update(link.namespace, lambda s: s.setpoint)
    link.hub.update(link.namespace, lambda s: setattr(
        s, "recording", {"active": True, "dir": str(out)}))
    return True, f"recording to {out / 'bag'}"


def stop_recording(node: Node, link: BenchLink, runs_dir: Path,
                   analyse: bool = True) -> tuple[bool, str]:
    recorder, out = link.recorder, link.recording_dir
    if recorder is None:
        return False, "not recording"
    link.recorder = None
    recorder.shutdown()  # closes the bag
    if node.executor is not None:
        node.executor.remove_node(recorder)
    recorder.destroy_node()
    link.hub.update(link.namespace, lambda s: setattr(
        s, "recording", {"active": False, "dir": str(out), "analysis": "running"}))
    if analyse:
        threading.Thread(target=_analyse, args=(link, out, runs_dir), daemon=True,
                         name="pt326-console-analysis").start()
    return True, f"recorded {out / 'bag'}; writing its figure and metrics"


def _analyse(link: BenchLink, out: Path, runs_dir: Path) -> None:
    try:
        result = analyse_recording(out / "bag", out, link.namespace,
                                   link.recording_setpoint)
    except Exception as exc:
        result = {"error": f"analysis failed: {exc}"}
    state = "done" if "error" not in result else result["error"]

    def record(s):
        s.recording = {"active": False, "dir": str(out), "analysis": state}
        if "error" not in result:
            s.last_run = describe(out.resolve(), runs_dir)

    link.hub.update(link.namespace, record, wake=True)
