"""A profile the console runs for a bench follows the console's ROS clock: under use_sim_time
the simulated one, so a lock-step run's profile keeps pace with its samples, and wall time
passing moves it on not at all."""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from pt326_control.console.graph import add_console
from pt326_control.console.instructor import parse_profile
from pt326_driver.ros import topics
from pt326_driver.ros.in_process_graph import InProcessGraph
from pt326_driver.ros.node_tools import publisher, subscription

BENCH = "/bench5"


def test_a_profile_the_console_runs_follows_sim_time_not_the_wall_clock(tmp_path):
    with InProcessGraph() as g:
        source = g.add(Node, "sim_clock_source", use_sim_time=False)
        clock_pub = publisher(source, topics.CLOCK)
        heard: list[float] = []
        listener = g.add(Node, "setpoint_listener", use_sim_time=False)
        subscription(listener, topics.SETPOINT, lambda m: heard.append(m.data),
                     topics.SETPOINT.in_namespace(BENCH))
        console, _ = add_console(g, use_sim_time=True, own_thread=False, port=0,
                                 namespaces=[BENCH], runs_dir=str(tmp_path / "runs"))

        def sim_time() -> float:
            return console.get_clock().now().nanoseconds * 1e-9

        def set_clock(t: float) -> None:
            clock_pub.publish(Clock(clock=Time(sec=int(t), nanosec=round(t % 1 * 1e9))))

        def profile_state():
            return console.hub.update(BENCH, lambda s: s.profile)

        assert g.spin_until(lambda: abs(sim_time() - 100.0) < 1e-6,
                            on_spin=lambda: set_clock(100.0), timeout=20)
        setpoint_pub = console.links[BENCH].setpoint_pub
        assert g.spin_until(lambda: setpoint_pub.get_subscription_count() > 0, timeout=20)

        profile = parse_profile({"steps": [{"time_s": 0, "setpoint_degC": 35},
                                           {"time_s": 0.5, "setpoint_degC": 45}],
                                 "end_s": 1.0})
        answer = console.submit("profile", BENCH, profile)
        assert g.spin_until(lambda: answer.done() and heard == [35.0], timeout=10)
        assert answer.result()[0], answer.result()

        # sim time stands still: three times the profile's length of wall time goes by, and
        # a tick after that (the console looks at its profiles every tick) publishes nothing
        wall_from = time.monotonic()
        looked: list = []

        def a_tick_after_the_profile_s_end_in_wall_time() -> bool:
            if not looked and time.monotonic() - wall_from > 3 * profile.end:
                looked.append(profile_state())
            return bool(looked) and profile_state() is not looked[0]  # a new description

        assert g.spin_until(a_tick_after_the_profile_s_end_in_wall_time, timeout=20)
        assert heard == [35.0]
        assert profile_state()["elapsed_s"] == 0.0 and profile_state()["step"] == 1

        # sim time moves to the second step: its setpoint goes out; past the end: done
        assert g.spin_until(lambda: heard == [35.0, 45.0], on_spin=lambda: set_clock(100.6),
                            timeout=10)
        assert profile_state()["step"] == 2
        assert g.spin_until(lambda: profile_state() is None, on_spin=lambda: set_clock(101.2),
                            timeout=10)
        assert heard == [35.0, 45.0]
