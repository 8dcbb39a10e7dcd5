"""``play BAG``: a recorded run's topics published again, on the recording's own clock, as a bench.

    play runs/20261221T051500Z/bag --ros-args -r __ns:=/replay1
    play BAG --rate 4 --loop          # four times as fast, from the start again at the end

What ``ros2 bag play`` would do, which the wheels do not have, for a PT326 run: the bench's
topics (``temperature``, ``setpoint``, ``actuator_command``, ``applied_command``,
``active_region``, ``voltage``: those the bag has) in the player's namespace, with their
recorded bytes and stamps, paced by the recording's times (``--rate``); and a status of its own
on ``/diagnostics`` (the node ``play``, its ``replay`` value ``True``), so the console shows
the namespace as a bench marked *replay*. A class with more students than benches can work on
real runs. It never publishes on a namespace where a driver runs (that would mix a replay with
a live bench, and its actuator_command would reach the heater): it watches the graph for
:data:`DISCOVERY_GRACE_S` before the first message, and once a second after, and stops with
the reason when it finds one. Without ``--loop`` it stops after the last message.

A bag that cannot be read or holds no bench, or a bad rate, is one ``error:`` line and exit
status 2.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from pt326_driver.bag.playback import REPLAYED, Playback, read_run
from pt326_driver.bag.recorder_node import message_class
from pt326_driver.ros.health import OK, Health
from pt326_driver.ros.node_tools import (
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    SAMPLE_QOS,
    health_array,
    run_node,
    status_name,
)

#: Wall seconds between two looks for due messages (a 10 Hz run needs no finer).
TICK_S = 0.01
#: Nothing is published until the graph has been watched this long (s) for a driver in the
#: player's namespace: Fast DDS discovery takes up to about 3 s, and a replayed
#: actuator_command must never reach a live bench's heater.
DISCOVERY_GRACE_S = 3.0


class PlayerNode(Node):
    def __init__(self, bag: Path, rate: float = 1.0, loop: bool = False,
                 **node_kwargs) -> None:
        recorded_ns, messages = read_run(bag)  # ValueError: the bag's problem, said
        super().__init__("play", **node_kwargs)
        self.bag, self.recorded_ns = Path(bag), recorded_ns
        self.playback = Playback(messages, rate, loop)
        self.topics = sorted({m.topic for m in messages})
        self._pubs: dict | None = None  # made once no driver is found here (a commander!)
        self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                           DIAGNOSTICS_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._ticks = 0
        self._began = time.monotonic()
        self.create_timer(TICK_S, self._tick, clock=steady)
        self.done = False
        self.get_logger().info(
            f"replaying {len(messages)} messages ({', '.join(self.topics)}) of {bag}, recorded in "
            f"{recorded_ns}, {self.playback.duration_s * rate:.1f} s at {rate:g}x"
            f"{', looping' if loop else ''}")

    def _tick(self) -> None:
        now = time.monotonic()
        if self.done:
            return
        if now - self._began < DISCOVERY_GRACE_S:  # first look who is here
            if int((now - self._began) / 0.25) != int((now - self._began - TICK_S) / 0.25) \
                    and self._driver_here():
                self._refuse()
            return
        if self._pubs is None:
            self._pubs = {t: self.create_publisher(message_class(REPLAYED[t]), t, SAMPLE_QOS)
                          for t in self.topics}
            self.get_logger().info(f"no driver in {self.get_namespace()}: publishing")
        if self._ticks % int(1.0 / TICK_S) == 0:  # once a second
            if self._driver_here():
                self._refuse()
                return
            self._publish_status(now)
        self._ticks += 1
        for m in self.playback.due(now):
            self._pubs[m.topic].publish(m.data)
        if self.playback.finished:
            self._publish_status(now)
            self.get_logger().info("the run is over")
            self.done = True

    def _refuse(self) -> None:
        self.get_logger().error(f"a driver runs in {self.get_namespace()}: a replay there "
                                "would mix with a live bench (and reach its heater); stopping")
        self.done = True

    def _driver_here(self) -> bool:
        return any(n == "driver" and ns == self.get_namespace()
                   for n, ns in self.get_node_names_and_namespaces())

    def _publish_status(self, now: float) -> None:
        p = self.playback
        health = Health(OK, f"replaying {self.bag.name} at {p.rate:g}x"
                            f"{' (loop ' + str(p.rounds + 1) + ')' if p.loop else ''}",
                        {"replay": True, "bag": str(self.bag), "recorded_in": self.recorded_ns,
                         "position_s": f"{p.position_s(now):.1f}",
                         "duration_s": f"{p.duration_s * p.rate:.1f}", "rate": p.rate,
                         "loop": p.loop})
        self._diag.publish(health_array(self, status_name(self), health))


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="play", description="Publish a recorded PT326 run's "
                                "topics again, on the recording's own clock, as a bench (ROS "
                                "arguments after --ros-args, e.g. -r __ns:=/replay1).")
    p.add_argument("bag", help="the bag directory (rosbag2, MCAP or sqlite3)")
    p.add_argument("--rate", type=float, default=1.0,
                   help="playback speed (default %(default)s: as recorded)")
    p.add_argument("--loop", action="store_true", help="start again after the last message")
    args = p.parse_args(argv)
    if not args.rate > 0 or args.rate != args.rate or args.rate == float("inf"):
        p.exit(2, f"error: --rate must be a finite number above 0, got {args.rate}\n")
    return args


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    args = parse(remove_ros_args(argv)[1:])
    return run_node(lambda: _until_done(PlayerNode(Path(args.bag), args.rate, args.loop)),
                    argv)


def _until_done(node: PlayerNode) -> PlayerNode:
    """Once the run is over (or refused), stop the process in order, as Ctrl-C would."""
    asked = []

    def check():
        if node.done and not asked:
            asked.append(True)
            signal.raise_signal(signal.SIGINT)  # run_node's handler: a stop request

    node.create_timer(0.2, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
    return node


if __name__ == "__main__":
    raise SystemExit(main())
