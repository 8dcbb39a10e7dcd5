"""``play BAG``: a recorded run of a bench published again on its own clock, a bench marked replay.

What ``ros2 bag play`` would do (it is not in the wheels), for a PT326 bag: the recorded
bench's topics at their recorded spacing (``--rate 2.0``: twice as fast), relative to play's
own namespace (``--ros-args -r __ns:=/replay1`` gives ``/replay1/temperature``), each message
byte for byte as recorded, header stamps included. It never publishes ``actuator_command``.
``/diagnostics`` carries play's own status (``replay: true``, the bag, ``position_s``, the rate,
the pass) and the recorded bench's statuses renamed into play's namespace. ``--loop`` starts
again at the end: the stamps (and, with ``--clock``, ``/clock``) go back to the window's start
and the status's ``pass`` counts up. ``--clock`` publishes ``/clock`` from the bag's times
for nodes with ``use_sim_time``. Ctrl-C or SIGTERM stop it; without ``--loop`` it ends at the
bag's end. docs/real_bench.md, section `play`.
"""

from __future__ import annotations

import argparse
import math
import socket
import sys
import threading
import time
from pathlib import Path

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMessage
from std_srvs.srv import Trigger

from pt326_driver.bag.replay_schedule import (
    CLOCK_ACK_TIMEOUT_S,
    MAX_RATE,
    MIN_RATE,
    NS,
    Timing,
    instants,
)
from pt326_driver.bag.replay_source import ReplaySource
from pt326_driver.bag.replay_topics import (
    HOST_KEY,
    LIVE_BENCH_TOPICS,
    REPLAY_KEY,
    ReplayError,
    normalised_namespace,
    renamed_status,
    replayed_values,
)
from pt326_driver.ros import topics
from pt326_driver.ros.node_help import usage
from pt326_driver.ros.node_parameters import NodeParameters
from pt326_driver.ros.node_tools import (
    ERROR,
    OK,
    WARN,
    diagnostic_array,
    publisher,
    run_node,
    status_name,
)
from pt326_sim.parameter_schema import Param, Schema

#: Longest wait (wall s) for the waited-for subscribers to acknowledge the first temperature.
#: DDS discovery is two one-way matches: play's writer can match a reader before that reader
#: has matched the writer, and what the reader's side has not matched it drops; an
#: acknowledgement says it has. Past this the run goes on (a subscriber gone meanwhile).
FIRST_ACK_TIMEOUT_S = 5.0

PARAMETERS = Schema((
    Param("bag", "", "The bag to replay: a rosbag2 directory (MCAP or sqlite3)",
          read_only=True),
    Param("bench", "", "The recorded bench to replay when the bag holds several (/bench2; / "
          "for the root); empty: the bag's only one", read_only=True),
    Param("rate", 1.0, "Replay speed: 2.0 is twice as fast", read_only=True,
          bounds=(MIN_RATE, MAX_RATE)),
    Param("loop", False, "Start again at the end (the stamps go back to the start)",
          read_only=True),
    Param("start", 0.0, "Replay from this many seconds after the bag's first message",
          read_only=True, bounds=(0.0, None)),
    Param("end", math.nan, "Replay up to this many seconds after the bag's first message; "
          ".nan: to the bag's end", read_only=True, allow_nan=True, bounds=(0.0, None)),
    Param("clock", False, "Publish /clock from the bag's times, for nodes with use_sim_time "
          "(ROS-wide: one clock publisher per domain)", read_only=True),
    Param("start_paused", False, "Wait for a call of ~/resume (std_srvs/Trigger) before "
          "publishing anything", read_only=True),
    Param("wait_for_subscribers", 0, "Begin once temperature has this many subscribers "
          "matched, and /clock one with clock, then wait (up to "
          f"{FIRST_ACK_TIMEOUT_S:g} s) until they acknowledge "
          "the first /clock and temperature (1: a recorder or console started first gets "
          "the run from its start); 0: at once", read_only=True, bounds=(0, 1000)),
), "play")

#: Wall seconds between two looks at the subscriber count while waiting for subscribers.
WAIT_POLL_S = 0.02

#: Wall seconds between two looks at the graph for a live bench in play's namespace.
GUARD_PERIOD_S = 1.0


def build(values: dict) -> Timing:
    """The whole set checked: the window and the rate (ReplayError says which is wrong)."""
    return Timing(values["rate"], values["loop"], values["start"], values["end"])


class PlayNode(Node):
    """Publishes a bag's bench in its own namespace from a thread of its own (the schedule:
    ``replay_schedule.py``); the executor only runs the status timer and ``~/resume``."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("play", **node_kwargs)
        self.params = NodeParameters(self, PARAMETERS, build)
        values = self.params.values
        if not values["bag"]:
            raise ReplayError("no bag given: play BAG, or -p bag:=PATH")
        self.source = ReplaySource(values["bag"], values["bench"] or None)
        self.schedule = self.source.schedule(self.params.config)
        self.with_clock = values["clock"]
        self.replay_namespace = normalised_namespace(self.get_namespace())
        self.host = socket.gethostname()
        plan = self.source.plan
        self._topic_pubs = {recorded: publisher(self, row)
                            for recorded, row in plan.routes.items()
                            if row is not topics.DIAGNOSTICS}
        self._diag_pub = publisher(self, topics.DIAGNOSTICS)
        self._clock_pub = publisher(self, topics.CLOCK) if self.with_clock else None
        self._watched = [self.resolve_topic_name(t.name) for t in LIVE_BENCH_TOPICS]
        if self._clock_pub is not None:
            self._watched.append(topics.CLOCK.name)
        #: set when play ends by itself: the process's exit status (``run_node``)
        self.exit_status: int | None = None
        self.state = "paused" if values["start_paused"] else "playing"
        self.problem = ""
        self.pass_index = 0
        self.position_s = self.schedule.position_s(self.schedule.first_ns)
        self.instants_published = 0
        self._stop_event = threading.Event()
        self._play_thread = threading.Thread(target=self._play, name="play", daemon=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(GUARD_PERIOD_S, self._tick, clock=steady)
        self.create_service(Trigger, "~/resume", self._on_resume)
        timing = self.schedule.timing
        print(f"play: {self.source.path} bench {plan.recorded_namespace or '/'} -> "
              f"{self.replay_namespace or '/'}: {', '.join(plan.routes)}; rate {timing.rate:g}"
              f"{', loop' if timing.loop else ''}"
              f"{', /clock' if self.with_clock else ''}", flush=True)
        for topic, why in plan.skipped.items():
            print(f"play: not replayed: {topic}: {why}", flush=True)
        if self.state == "playing":
            self.resume()

    # ---- starting, and the guard ----------------------------------------------------------
    def resume(self) -> bool:
        """Begin publishing (once); False if already begun or refused."""
        if self._play_thread.is_alive() or self.exit_status is not None or not self._guard():
            return False
        self.state = "playing"
        self._play_thread.start()
        return True

    def _on_resume(self, _request, response):
        response.success = self.resume()
        response.message = ("playing" if response.success else
                            self.problem or f"not paused ({self.state})")
        return response

    def live_bench(self) -> str | None:
        """The first other node publishing on one of the live bench's topics in play's
        namespace (or on /clock with --clock): ``/bench2/temperature (/bench2/calibration)``."""
        me = (self.get_name(), self.get_namespace())
        for topic in self._watched:
            for info in self.get_publishers_info_by_topic(topic):
                if (info.node_name, info.node_namespace) != me:
                    other = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                    return f"{topic} ({other})"
        return None

    def _guard(self) -> bool:
        """Stop (exit status 2) if a live bench shares play's topics; True if none does."""
        other = self.live_bench()
        if other is None:
            return True
        self.problem = (f"another node publishes {other}: one clock per ROS domain (play "
                        "without --clock)" if other.startswith(topics.CLOCK.name + " ") else
                        f"another node publishes {other}: play does not replay into a live "
                        "bench's namespace (choose another: -r __ns:=/replay1)")
        self._stop_event.set()
        self.state = "stopped"
        print(f"error: {self.problem}", file=sys.stderr, flush=True)
        self._publish_status()
        self.exit_status = 2
        return False

    def _tick(self) -> None:
        if self.state in ("playing", "paused", "waiting"):
            self._guard()
        self._publish_status()

    # ---- the playback thread --------------------------------------------------------------
    def _play(self) -> None:
        awaited = self._wait_for_subscribers()  # its first message waited for, once
        if self._stop_event.is_set():
            return
        began = None  # monotonic s of replay time 0: the first instant's first publication
        published = 0
        try:
            for instant in instants(self.schedule,
                                    lambda: self.source.read_pass(self.schedule)):
                if began is None:
                    began = time.monotonic() - min(0.0, instant.clock_due_s
                                                   if self._clock_pub is not None else 0.0)
                if self._clock_pub is not None:
                    if self._wait_until(began + instant.clock_due_s):
                        return
                    sec, nanosec = divmod(instant.bag_ns, NS)
                    self._clock_pub.publish(ClockMessage(clock=Time(sec=sec, nanosec=nanosec)))
                    if awaited is not None and not self.instants_published:  # the first
                        # /clock: its subscriber too may have matched play one way only
                        began = self._first_acknowledged([self._clock_pub],
                                                         instant.clock_due_s)
                    else:
                        self._acknowledged([self._clock_pub], began + instant.due_s)
                if self._wait_until(began + instant.due_s):
                    return
                if instant.pass_index != self.pass_index:  # a loop: say so before the data
                    self.pass_index = instant.pass_index
                    self.position_s = self.schedule.position_s(instant.bag_ns)
                    self._publish_status()
                used = [self._publish(topic, data) for topic, data in instant.messages]
                if awaited is not None and awaited in used:  # the first temperature: a
                    awaited = None  # real-time bag's first instant is another topic's message
                    began = self._first_acknowledged(used, instant.due_s)
                elif self._clock_pub is not None:  # delivered before the next /clock
                    self._acknowledged(used, began + instant.due_s)
                published += len(instant.messages)
                self.position_s = self.schedule.position_s(instant.bag_ns)
                self.instants_published += 1
        except Exception as exc:  # a bag broken past its start, ...: say it, exit status 1
            self.problem = f"replay of {self.source.path} failed: {type(exc).__name__}: {exc}"
            print(f"error: {self.problem}", file=sys.stderr, flush=True)
            self.state, self.exit_status = "stopped", 1
            return
        self.state = "finished"
        print(f"play: finished: {self.instants_published} instants, {published} messages, "
              f"{self.pass_index + 1} pass(es)", flush=True)
        self._publish_status()
        self.exit_status = 0

    def _wait_for_subscribers(self):
        """Until temperature has ``wait_for_subscribers`` matched on play's side, and /clock
        one with --clock (or play is stopping): the temperature publisher waited for, whose
        first message then waits for their acknowledgement; None if none was waited for."""
        wanted = self.params["wait_for_subscribers"]
        pub = next((p for recorded, p in self._topic_pubs.items()
                    if recorded.endswith("/" + topics.TEMPERATURE.name)), None)
        if not wanted or pub is None:
            return None
        self.state = "waiting"
        while pub.get_subscription_count() < wanted or (
                self._clock_pub is not None and not self._clock_pub.get_subscription_count()):
            if self._stop_event.wait(WAIT_POLL_S):
                return None
        self.state = "playing"
        return pub

    def _wait_until(self, moment: float) -> bool:
        """Sleep until ``moment`` (monotonic s); True if play is stopping."""
        return self._stop_event.wait(max(0.0, moment - time.monotonic()))

    def _first_acknowledged(self, pubs, due_s: float) -> float:
        """Wait up to FIRST_ACK_TIMEOUT_S for the waited-for subscribers' acknowledgement of
        the first message of ``pubs``, due ``due_s`` into the replay: the replay's time 0
        from then on (monotonic s; the wait is not replay time)."""
        self._acknowledged(pubs, time.monotonic(), FIRST_ACK_TIMEOUT_S)
        return time.monotonic() - due_s

    def _acknowledged(self, pubs, due: float, timeout_s: float = CLOCK_ACK_TIMEOUT_S) -> None:
        """Wait until every subscriber has what ``pubs`` sent, up to ``timeout_s`` after
        ``due`` (replay_schedule.py: DDS keeps no order between topics), or play stops
        (looked at every CLOCK_ACK_TIMEOUT_S)."""
        deadline = due + timeout_s
        for pub in dict.fromkeys(pubs):
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or self._stop_event.is_set():
                    return
                wait = Duration(nanoseconds=round(min(left, CLOCK_ACK_TIMEOUT_S) * NS))
                if pub.wait_for_all_acked(wait):
                    break

    def _publish(self, topic: str, data: bytes):
        """Publish one recorded message; the publisher used."""
        pub = self._topic_pubs.get(topic)
        if pub is not None:
            pub.publish(data)  # the recorded bytes, as they are
            return pub
        msg = deserialize_message(data, DiagnosticArray)
        kept = []
        for status in msg.status:
            renamed = renamed_status(status.hardware_id, status.name,
                                     self.source.plan.recorded_namespace, self.replay_namespace)
            if renamed is not None:
                status.hardware_id, status.name = renamed
                status.values = [KeyValue(key=k, value=v) for k, v in replayed_values(
                    [(kv.key, kv.value) for kv in status.values], self.host)]
                kept.append(status)
        if kept:
            msg.status = kept
            self._diag_pub.publish(msg)
        return self._diag_pub

    # ---- status, and the stop -------------------------------------------------------------
    def status_values(self) -> dict[str, object]:
        timing = self.schedule.timing
        return {REPLAY_KEY: "true", HOST_KEY: self.host, "bag": str(self.source.path),
                "recorded_namespace": self.source.plan.recorded_namespace or "/",
                "state": self.state, "position_s": f"{self.position_s:.3f}",
                "rate": f"{timing.rate:g}", "loop": str(timing.loop).lower(),
                "pass": self.pass_index + 1, "clock": str(self.with_clock).lower(),
                "window_s": f"{self.schedule.position_s(self.schedule.first_ns):g}.."
                            f"{self.schedule.position_s(self.schedule.last_ns):g}"}

    def _publish_status(self) -> None:
        if not self.context.ok():
            return
        level = ERROR if self.problem else WARN if self.state in ("paused", "waiting") else OK
        message = self.problem or f"replay {self.state}: {self.source.path.name}"
        self._diag_pub.publish(diagnostic_array(self, status_name(self), level, message,
                                                   self.status_values()))

    def shutdown(self) -> None:
        """Stop the playback thread, say so once more, close the bag."""
        self._stop_event.set()
        if self._play_thread.is_alive():
            self._play_thread.join()
        if self.state in ("playing", "paused", "waiting"):
            self.state = "stopped"
        self._publish_status()
        self.source.close()


# ---- the command line ------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block: main() prints it and exits 2
        raise ReplayError(f"{message} (play --help)")


#: option -> parameter, for the options given on the command line
OPTIONS = {"bag": "bag", "bench": "bench", "rate": "rate", "loop": "loop", "start": "start",
           "end": "end", "clock": "clock", "start_paused": "start_paused",
           "wait_for_subscribers": "wait_for_subscribers"}


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="play", add_help=False, description=(
        "Publish a recorded bench run (a rosbag2 bag, MCAP or sqlite3) again, at its recorded "
        "spacing, in play's namespace (--ros-args -r __ns:=/replay1): a bench marked replay on "
        "the graph. Never publishes actuator_command."),
        epilog="Each option is also a ROS parameter of the node (-p rate:=2.0, -p loop:=true, "
               "-p bag:=PATH, ...; an option given here wins). ROS arguments follow "
               "--ros-args. Ends at the bag's end (exit 0), or at Ctrl-C / SIGTERM.")
    p.add_argument("-h", "--help", action="store_true", help="show this help and exit")
    p.add_argument("bag", nargs="?", default=None,
                   help="the bag directory (or -p bag:=PATH)")
    p.add_argument("--rate", type=float, default=None,
                   help=f"replay speed, {MIN_RATE:g}..{MAX_RATE:g}: 2.0 is twice as fast "
                        "(default 1.0)")
    p.add_argument("--loop", action="store_true", default=None,
                   help="start again at the end; the stamps (and /clock) go back to the "
                        "start and play's status counts the pass")
    p.add_argument("--start", type=float, default=None,
                   help="from this many seconds after the bag's first message (default 0)")
    p.add_argument("--end", type=float, default=None,
                   help="up to this many seconds after the bag's first message (default: "
                        "the end)")
    p.add_argument("--clock", action="store_true", default=None,
                   help="publish /clock from the bag's times (for nodes with use_sim_time; "
                        "one clock per ROS domain)")
    p.add_argument("--bench", default=None,
                   help="the recorded bench when the bag holds several (e.g. /bench2)")
    p.add_argument("--start-paused", dest="start_paused", action="store_true", default=None,
                   help="publish nothing until ~/resume (std_srvs/Trigger) is called")
    p.add_argument("--wait-for-subscribers", dest="wait_for_subscribers", type=int,
                   default=None, metavar="N",
                   help="begin once temperature has N subscribers matched (a recorder or a "
                        "console started first gets the run from its start)")
    p.add_argument("--namespace", default=None,
                   help="play's own namespace, e.g. /replay1 (same as --ros-args -r "
                        "__ns:=/replay1)")
    return p


def _overrides(options) -> list[Parameter]:
    """The options given, as parameters (checked by the schema first: one-line errors)."""
    given = {param: getattr(options, opt) for opt, param in OPTIONS.items()
             if getattr(options, opt) is not None}
    if "bag" in given:
        given["bag"] = str(Path(given["bag"]))
    values = PARAMETERS.check(given)  # ParameterError (a ValueError) names the option
    build(values)
    return [Parameter(name, value=values[name]) for name in given]


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    parser = _parser()
    try:
        options = parser.parse_args(remove_ros_args(argv)[1:])
        if options.help:
            text = usage("pt326_driver", "play", __doc__, PARAMETERS)
            print(parser.format_help() + "\n" + text[text.index("parameters ("):])
            return 0
        overrides = _overrides(options)
        where = {"parameter_overrides": overrides}
        if options.namespace is not None:
            ns = normalised_namespace(options.namespace)
            if not ns or not all(part.isidentifier() for part in ns[1:].split("/")):
                raise ReplayError(f"--namespace {options.namespace!r} is not a ROS namespace "
                                  "(e.g. /replay1)")
            where["namespace"] = ns
        if options.bag is not None:  # the bag checked before ROS starts
            ReplaySource(options.bag, options.bench).close()
    except ValueError as exc:  # ReplayError, ParameterError
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return run_node(lambda: PlayNode(**where), argv)


if __name__ == "__main__":
    raise SystemExit(main())
