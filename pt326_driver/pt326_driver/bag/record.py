"""``record``: a bench's topics to a rosbag2 bag (MCAP), until Ctrl-C / SIGTERM.

What a user of the virtual environment runs instead of ``ros2 bag record``: the graph's topics
(``voltage``, ``temperature``, ``setpoint``, ``actuator_command``, ``applied_command``,
``active_region``, resolved in the node's namespace, and ``/diagnostics``) to a new bag, with a
line a second of what it has written (every 10 s when stdout is not a terminal). Stopped, it
closes the bag last, after the driver's final 0 V (``recorder_node.py``). Namespace aware:
``--namespace /bench2`` or ``--ros-args -r __ns:=/bench2``. Messages are stamped with the
node's clock (``--ros-args -p use_sim_time:=true`` for a lock-step bench). ``report BAG``
turns the bag into the figure and metrics.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from rclpy.clock import Clock, ClockType

from pt326_driver.bag.bag_io import GRAPH_TOPICS, STORAGE
from pt326_driver.bag.progress_line import RecordProgress, progress_period
from pt326_driver.bag.recorder_node import BagRecorderNode
from pt326_driver.ros.node_help import help_requested
from pt326_driver.ros.node_tools import RosArgumentsError, run_node, without_ros_args

_NAMESPACE = re.compile(r"^/?([A-Za-z_][A-Za-z0-9_]*)(/[A-Za-z_][A-Za-z0-9_]*)*/?$")


class RecordNode(BagRecorderNode):
    """The recorder with a line a second on stdout, once every 10 s when stdout is not a
    terminal (its bookkeeping: progress_line.py)."""

    def __init__(self, path: Path, storage: str = "mcap", progress_s: float | None = None,
                 **node_kwargs) -> None:
        super().__init__(path, storage=storage, node_name="record", **node_kwargs)
        self._progress = RecordProgress(self.get_namespace())
        self._began = time.monotonic()
        period = progress_s or progress_period(sys.stdout.isatty())
        self.create_timer(period, self._report,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        names = ", ".join(self.bag.counts)
        print(f"record: writing {names} to {path} ({storage}); Ctrl-C or SIGTERM to stop",
              flush=True)

    def _report(self) -> None:
        print(self._progress.line(time.monotonic() - self._began, self.bag.counts),
              flush=True)

    def shutdown(self) -> None:
        super().shutdown()
        print(RecordProgress.summary(self.bag.path, self.bag.counts), flush=True)


def _parse(argv):
    topics = ", ".join(GRAPH_TOPICS)
    p = argparse.ArgumentParser(
        prog="record",
        description=f"Record a bench's topics ({topics}) to a rosbag2 bag until Ctrl-C or "
                    "SIGTERM, with a line a second of what was written. ROS arguments follow "
                    "--ros-args (e.g. -r __ns:=/bench2, -p use_sim_time:=true).")
    p.add_argument("-o", "--output", default=None,
                   help="the bag directory to create (default runs/<UTC time>/bag; a bag is "
                        "never overwritten)")
    p.add_argument("--namespace", default=None,
                   help="the bench's namespace, e.g. /bench2 (same as --ros-args -r "
                        "__ns:=/bench2)")
    p.add_argument("--progress", type=float, default=None, metavar="SECONDS",
                   help="seconds between two progress lines (default: 1 on a terminal, 10 "
                        "otherwise)")
    p.add_argument("--storage", choices=tuple(STORAGE), default="mcap",
                   help="bag storage (default: %(default)s)")
    return p.parse_args(argv)


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    if help_requested(argv):
        _parse(["--help"])  # exits 0 with the usage
    try:
        options = _parse(without_ros_args(argv)[1:])
    except RosArgumentsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    bag = Path(options.output) if options.output else (
        Path("runs") / datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ") / "bag")
    if bag.exists():
        print(f"error: {bag} exists; a bag is never overwritten (choose another -o)",
              file=sys.stderr)
        return 2
    where = {}
    if options.progress is not None and not 0.1 <= options.progress <= 3600:
        print(f"error: --progress must be 0.1..3600 s, got {options.progress}",
              file=sys.stderr)
        return 2
    if options.namespace is not None:
        if not _NAMESPACE.match(options.namespace):
            print(f"error: --namespace {options.namespace!r} is not a ROS namespace "
                  "(e.g. /bench2)", file=sys.stderr)
            return 2
        where["namespace"] = "/" + options.namespace.strip("/")
    return run_node(lambda: RecordNode(bag, options.storage, options.progress, **where), args)


if __name__ == "__main__":
    raise SystemExit(main())
