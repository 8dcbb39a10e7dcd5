"""The `setpoint_profile` node: publishes ``setpoint`` (std_msgs/Float64, degC) on a schedule.

The schedule comes from the parameters ``setpoints`` and ``durations`` (one duration, or one
per setpoint), or from ``file`` (CSV or YAML, see setpoint_profile.py) when that is set. Time
is the node's clock from its first tick, so under ``use_sim_time`` the schedule follows the
simulated clock (``absolute_time``: against the clock itself, for a simulated clock that
starts at 0). The schedule is looked at every ``check_period`` seconds (under ``use_sim_time``:
whenever the clock moves): a new setpoint is published at the first look after its step
begins, and an unchanged one again every ``republish_period`` seconds, so a controller that
joins late still gets it (a lock-step run does not pay for a setpoint message and its
deliveries at every sample). With ``repeat`` the schedule starts again at its end; otherwise
the last setpoint is held.
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Float64

from pt326_control.setpoint_profile import (
    PAPER_EXPERIMENT_SETPOINTS,
    PAPER_EXPERIMENT_STEP_S,
    SetpointProfile,
)
from pt326_driver.ros import topics
from pt326_driver.ros.node_help import help_requested, print_usage
from pt326_driver.ros.node_parameters import NodeParameters
from pt326_driver.ros.node_tools import (
    OK,
    diagnostic_array,
    publisher,
    run_node,
    status_name,
)
from pt326_sim.parameter_schema import Param, Schema

PARAMETERS = Schema((
    Param("setpoints", list(PAPER_EXPERIMENT_SETPOINTS), "Setpoint of each step (degC)",
          read_only=True),
    Param("durations", [PAPER_EXPERIMENT_STEP_S], "Duration of each step (s): one value for "
          "all, or one per step", read_only=True, bounds=(0.0, None)),
    Param("file", "", "CSV or YAML schedule; overrides setpoints/durations", read_only=True),
    Param("repeat", False, "Start again at the end", read_only=True),
    Param("absolute_time", False, "Read the schedule against the clock itself (a simulated "
          "clock that starts at 0) instead of from the first tick", read_only=True),
    Param("check_period", 0.1, "Seconds between looks at the schedule: a new setpoint is "
          "published at the first look after its step begins (on sim time: every clock "
          "update instead)", read_only=True,
          bounds=(1e-3, 60.0)),
    Param("republish_period", 1.0, "Seconds after which an unchanged setpoint is published "
          "again (a controller that joins late gets it); 0 = at every look", read_only=True,
          bounds=(0.0, 3600.0)),
), "setpoint profile")


def build(values: dict) -> SetpointProfile:
    if values["file"]:
        return SetpointProfile.from_file(values["file"])
    return SetpointProfile.from_steps(values["setpoints"], values["durations"])


class SetpointProfileNode(Node):
    def __init__(self, profile: SetpointProfile | None = None, **node_kwargs) -> None:
        super().__init__("setpoint_profile", **node_kwargs)
        self.params = NodeParameters(self, PARAMETERS, build)
        self.profile = profile or self.params.config
        self.repeat = self.params["repeat"]
        self.absolute_time = self.params["absolute_time"]
        self._start = None
        self.finished = False
        self._pub = publisher(self, topics.SETPOINT)
        self._diag_pub = publisher(self, topics.DIAGNOSTICS)
        self._current: float | None = None
        self._published_at: float | None = None  # schedule time of the last publication
        self.republish_period = self.params["republish_period"]
        if self.get_parameter("use_sim_time").value:
            # on sim time the schedule is looked at whenever the clock moves (a jump callback,
            # called as /clock sets the clock), so a change goes out at the sample it belongs
            # to, whatever an executor does with timers on a jumping clock (rclpy's
            # EventsExecutor can dispatch one twice, the second early, then skip one); chosen
            # at start: use_sim_time changed at run time does not switch it
            self._jump = self.get_clock().create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1),
                              min_backward=Duration(nanoseconds=-1), on_clock_change=False),
                post_callback=lambda _jump: self._tick())
        else:
            self.create_timer(self.params["check_period"], self._tick)
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"setpoint profile up: {list(self.profile.values)} degC, "
                               f"{self.profile.end:g} s")

    def elapsed(self) -> float:
        now = self.get_clock().now().nanoseconds * 1e-9
        if self._start is None:
            self._start = 0.0 if self.absolute_time else now
        return now - self._start

    def _tick(self) -> None:
        t = self.elapsed()
        if t >= self.profile.end:
            if self.repeat:
                self._start += self.profile.end * (t // self.profile.end)
                t = self.elapsed()
            elif not self.finished:
                self.finished = True
                self.get_logger().info("profile finished; holding the last setpoint")
        value = self.profile.value_at(t)
        due = (value != self._current or self._published_at is None
               or not 0.0 <= t - self._published_at < self.republish_period - 1e-9)
        self._current = value
        if due:
            self._published_at = t
            self._pub.publish(Float64(data=value))

    def shutdown(self) -> None:
        """The last status, so a run shorter than a diagnostics period still has one."""
        if self.context.ok():
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        message = ("waiting for the clock" if self._current is None else
                   "finished, holding the last setpoint" if self.finished else "following")
        values = {"setpoint_degC": self._current, "steps": len(self.profile.values),
                  "end_s": self.profile.end, "repeat": self.repeat}
        self._diag_pub.publish(diagnostic_array(self, status_name(self), OK, message,
                                                values))


def main(args=None) -> int:
    if help_requested(args):
        return print_usage("pt326_control", "setpoint_profile", __doc__, PARAMETERS)
    return run_node(SetpointProfileNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
