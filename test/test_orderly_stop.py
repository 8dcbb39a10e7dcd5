"""The one orderly stop of every node process (pt326_driver.ros.orderly_stop, node_tools.run_node):
signal -> stop spinning -> timers cancelled -> node.shutdown() while ROS is up -> destroy ->
ROS shutdown; more signals during the stop are ignored; the driver's 0 V is written, confirmed
and said once.

The signals here are raised by the process itself (``signal.raise_signal``) at the exact
point under test, so nothing depends on timing."""

import signal
import subprocess
import sys
import textwrap

import pytest
from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401 - ROS messages importable
from rclpy.node import Node

from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.in_process_graph import InProcessGraph
from pt326_driver.ros.orderly_stop import FORCE_AFTER, StopSignals

from conftest import REPO
from fakes import SpyBench

PRELUDE = textwrap.dedent(f"""
    import signal, sys
    sys.path[:0] = [{str(REPO / "pt326_driver")!r}, {str(REPO / "pt326_sim")!r}]
    import rclpy
    from rclpy.node import Node
    from pt326_driver.ros.node_tools import run_node
""")


def run_child(body: str, timeout: float = 60.0):
    code = PRELUDE + textwrap.dedent(body)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def test_the_stop_runs_in_order_and_ignores_a_second_and_third_signal():
    status, out, err = run_child("""
        class Toy(Node):
            def __init__(self):
                super().__init__("toy")
                self.create_timer(0.01, self.tick)
                self.ticks = 0

            def tick(self):
                self.ticks += 1
                if self.ticks == 3:
                    print("ctrl-c in a callback", flush=True)
                    signal.raise_signal(signal.SIGINT)

            def shutdown(self):
                print("shutdown: timers cancelled", all(t.is_canceled() for t in self.timers),
                      "ros up", self.context.ok(), "ticks", self.ticks, flush=True)
                signal.raise_signal(signal.SIGINT)  # the second Ctrl-C, as ros2 launch sends

            def destroy_node(self):
                signal.raise_signal(signal.SIGINT)  # a third one, inside destroy_node
                print("destroy: ros up", self.context.ok(), flush=True)
                super().destroy_node()

        status = run_node(Toy)
        signal.raise_signal(signal.SIGINT)  # after the stop, before the exit: ignored
        signal.raise_signal(signal.SIGTERM)
        print("returned", status, "ros up", rclpy.ok(), flush=True)
        sys.exit(status)
    """)
    assert status == 0, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert out.splitlines() == [
        "ctrl-c in a callback",
        "shutdown: timers cancelled True ros up True ticks 3",  # no tick after the signal
        "destroy: ros up True",
        "returned 0 ros up False"]
    assert "received SIGINT, SIGINT while stopping: ignored" in err


def test_sigterm_stops_the_same_way():
    status, out, err = run_child("""
        class Toy(Node):
            def __init__(self):
                super().__init__("toy")
                self.create_timer(0.01, lambda: signal.raise_signal(signal.SIGTERM))

            def shutdown(self):
                print("shutdown, ros up", self.context.ok(), flush=True)

        sys.exit(run_node(Toy))
    """)
    assert (status, out, err) == (0, "shutdown, ros up True\n", "")


def test_a_signal_while_the_node_is_built_stops_it_before_it_spins():
    status, out, err = run_child("""
        class Toy(Node):
            def __init__(self):
                super().__init__("toy")
                self.create_timer(0.01, lambda: print("tick", flush=True))
                signal.raise_signal(signal.SIGINT)  # Ctrl-C during start-up

            def shutdown(self):
                print("shutdown", flush=True)

        sys.exit(run_node(Toy))
    """)
    assert (status, out) == (0, "shutdown\n"), err


def test_a_callback_that_never_returns_is_broken_by_the_third_signal():
    status, out, err = run_child(f"""
        class Stuck(Node):
            def __init__(self):
                super().__init__("stuck")
                self.create_timer(0.01, self.tick)

            def tick(self):
                for _ in range({FORCE_AFTER}):
                    signal.raise_signal(signal.SIGINT)
                while True:  # the stop flag is never looked at again
                    pass

            def shutdown(self):
                print("shutdown", flush=True)

        sys.exit(run_node(Stuck))
    """)
    assert (status, out) == (0, "shutdown\n"), err
    assert "Traceback" not in err


def test_a_failing_step_is_said_in_one_line_the_others_still_run_and_the_status_is_1():
    status, out, err = run_child("""
        class Broken(Node):
            def __init__(self):
                super().__init__("broken")
                self.create_timer(0.01, lambda: signal.raise_signal(signal.SIGINT))

            def shutdown(self):
                raise RuntimeError("no luck")

            def destroy_node(self):
                print("destroyed", flush=True)
                super().destroy_node()

        status = run_node(Broken)
        print("ros up", rclpy.ok(), flush=True)
        sys.exit(status)
    """)
    assert status == 1
    assert out == "destroyed\nros up False\n"
    assert err == "error while stopping: node shutdown: RuntimeError: no luck\n"


def test_stop_signals_force_only_before_the_stop_has_begun():
    stop = StopSignals()
    for _ in range(FORCE_AFTER - 1):
        stop._on_signal(signal.SIGINT, None)
    with pytest.raises(KeyboardInterrupt):
        stop._on_signal(signal.SIGTERM, None)
    assert stop.requested == "SIGINT" and stop.received[-1] == "SIGTERM"
    stop.stopping = True
    for _ in range(5):
        stop._on_signal(signal.SIGINT, None)  # never raises once the stop runs


@pytest.fixture
def driver_graph():
    graph = InProcessGraph()
    bench = SpyBench()
    driver = graph.add(DriverNode, bench, use_sim_time=False, parameters={"lockstep": True})
    probe = graph.add(Node, "probe")
    yield graph, driver, bench, probe
    graph.close()


def test_driver_shutdown_writes_0v_confirmed_then_closes_once(driver_graph, caplog):
    graph, driver, bench, _ = driver_graph
    driver.loop.command(2.5, now=0.0)
    bench.calls.clear()
    driver.shutdown()
    assert bench.calls == [("write", 0.0), ("close",)]
    assert bench.plant.command == 0.0
    driver.shutdown()  # twice: nothing more is done
    assert bench.calls == [("write", 0.0), ("close",)]


def test_driver_shutdown_retries_when_0v_could_not_be_confirmed(driver_graph, capfd):
    graph, driver, bench, _ = driver_graph
    bench.broken = True
    bench.calls.clear()
    driver.shutdown()
    assert bench.calls == [("write failed", 0.0), ("close",)]
    assert "0 V could not be confirmed: DAQ gone" in capfd.readouterr().err
    bench.broken = False
    driver.shutdown()  # not confirmed yet: tried again
    assert bench.calls[-2:] == [("write", 0.0), ("close",)]
    assert "driver stopped: heater at 0 V" in capfd.readouterr().err


def test_the_line_a_bench_says_when_its_driver_exits():
    from pt326_driver.ros.orderly_stop import driver_exit_line
    assert driver_exit_line(2) == ("the driver exited with status 2 (its error line above says "
                                   "why): stopping the whole bench, no node runs on without it")
    assert driver_exit_line(0) == ("the driver exited with status 0: stopping the whole bench, "
                                   "no node runs on without it")
    assert driver_exit_line(-9) == ("the driver was killed by SIGKILL: stopping the whole "
                                    "bench; it could not write 0 V, so switch the heater off at "
                                    "the bench")


def test_a_node_without_ready_to_stop_does_not_linger_and_one_that_is_never_ready_is_cut():
    from pt326_driver.ros.orderly_stop import linger

    class Context:
        def ok(self):
            return True

    class Executor:
        spins = 0

        def spin_once(self, timeout_sec):
            Executor.spins += 1

    class Never:
        def ready_to_stop(self):
            return False

    class Soon:
        calls = 0

        def ready_to_stop(self):
            Soon.calls += 1
            return Soon.calls > 3

    assert linger(Executor(), Context(), object()) and Executor.spins == 0
    assert linger(Executor(), Context(), Soon()) and Executor.spins == 3
    assert not linger(Executor(), Context(), Never(), timeout=0.05)
