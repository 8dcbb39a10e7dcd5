"""Launch-free integration tests: the whole graph in one process, one executor, lock-step.

Each test builds the same node classes that `ros2 run` starts, in their own ROS context and
DDS domain, and drives them with rclpy executors.
"""

import numpy as np
import pytest
from matplotlib.figure import Figure
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64

from pt326_control.controller_node import ControllerNode
from pt326_control.experiment import run_closed_loop
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers

from conftest import PARAMS


@pytest.fixture(scope="module")
def three_regions(tmp_path_factory):
    """35, 45 and 55 degC (regions I, II, III), 120 s each, recorded; the figure it drew is
    kept (``result.drawn``) to be read through matplotlib's objects."""
    out = tmp_path_factory.mktemp("run")
    profile = SetpointProfile.from_steps([35.0, 45.0, 55.0], [120.0])
    drawn = []
    save = Figure.savefig

    def keep(fig, *args, **kwargs):
        drawn.append(fig)
        return save(fig, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", keep)
        result = run_closed_loop(out, profile, params_file=PARAMS / "pt326.yaml")
    assert len(drawn) == 1
    result.drawn = drawn[0]
    return result, read_messages(result.bag)


@pytest.mark.parametrize("step,setpoint,region", [(0, 35.0, 1), (1, 45.0, 2), (2, 55.0, 3)])
def test_loop_settles_within_half_a_degree_in_each_region(three_regions, step, setpoint, region):
    _, msgs = three_regions
    temp = scalar_series(msgs, "/temperature")
    reg = scalar_series(msgs, "/active_region")
    end = 120.0 * (step + 1)
    last = (temp.t > end - 20.0) & (temp.t <= end)
    assert abs(np.mean(temp.y[last]) - setpoint) < 0.1
    assert np.mean(np.abs(temp.y[last] - setpoint) < 0.5) > 0.99  # noise included
    held = (reg.t > end - 20.0) & (reg.t <= end)
    assert set(reg.y[held]) == {region}


def test_the_bag_holds_every_sample(three_regions):
    result, msgs = three_regions
    n = result.samples
    assert n == pytest.approx(3 * 120.0 / 0.1, abs=2)
    assert len(msgs["/voltage"]) == n
    assert len(msgs["/temperature"]) == n
    assert len(msgs["/actuator_command"]) == n  # one answer per sample
    assert len(msgs["/active_region"]) == n
    # one per interval between samples, and the 0 V the driver writes when it stops
    assert len(msgs["/applied_command"]) == n
    assert msgs["/applied_command"][-1][1].data == 0.0
    # sim-time stamps (the temperature's header, the others' receipt): every sample exactly
    # Ts after the one before, no gap, no repeat
    for topic in ("/temperature", "/voltage", "/actuator_command", "/active_region"):
        t = scalar_series(msgs, topic).t
        assert np.allclose(np.diff(t), 0.1, rtol=0, atol=1e-6), topic
    applied = scalar_series(msgs, "/applied_command").t
    assert np.allclose(np.diff(applied[:-1]), 0.1, rtol=0, atol=1e-6)
    # each hold is stamped as it arrived, before the next sample's /clock (the start of the
    # interval it was held over); the final 0 V at the last sample, when the driver stopped
    assert applied[-1] == pytest.approx(applied[-2] + 0.1, abs=1e-6)


def test_every_node_reports_its_health_by_name_and_nothing_is_wrong(three_regions):
    _, msgs = three_regions
    statuses = [s for _, m in msgs["/diagnostics"] for s in m.status]
    # the status name carries the node's full name, so benches in namespaces stay apart
    names = {f"pt326 {n}": n for n in ("/driver", "/calibration", "/switching_pi",
                                       "/setpoint_profile")}
    assert {s.name for s in statuses} == set(names)
    for s in statuses:
        assert s.hardware_id == names[s.name]
    waiting = "waiting for a controller to connect"  # the driver, before lock-step starts
    for s in statuses:
        expected_warn = s.name == "pt326 /driver" and s.message == waiting
        assert s.level == (s.WARN if expected_warn else s.OK), (s.name, s.message)
    driver = [s.message for s in statuses if s.name == "pt326 /driver"]
    stop = driver.index("stopped: heater at 0 V")  # its last status, from the stop on
    assert set(driver[stop:]) == {"stopped: heater at 0 V"} and driver[stop - 1] == "sampling"
    assert waiting not in driver[driver.index("sampling"):]  # only before the first sample
    controller = [s for s in statuses if s.name == "pt326 /switching_pi"]
    assert controller[-1].message == "controlling, region 3"  # 55 degC at the end
    values = {kv.key: kv.value for kv in controller[-1].values}
    assert values["refused_inputs"] == "0" and values["region"] == "3"


def test_the_recorded_setpoint_holds_each_step_for_its_duration(three_regions):
    _, msgs = three_regions
    sp = scalar_series(msgs, "/setpoint")
    changes = sp.t[1:][np.diff(sp.y) != 0]
    assert list(sp.y[np.r_[0, np.flatnonzero(np.diff(sp.y)) + 1]]) == [35.0, 45.0, 55.0]
    assert changes == pytest.approx([120.0, 240.0], abs=0.1 + 1e-6)  # within one sample
    assert changes[1] - changes[0] == pytest.approx(120.0, abs=1e-6)  # 45 degC: exactly 120 s
    assert sp.t[-1] == pytest.approx(360.0, abs=0.1 + 1e-6)


def test_metrics_are_written(three_regions):
    result, _ = three_regions
    assert [round(m.to_degC) for m in result.metrics] == [35, 45, 55]
    for m in result.metrics:
        assert abs(m.steady_state_error_degC) < 0.1


def test_the_figure_draws_temperature_reference_actuator_and_regions(three_regions):
    """What is drawn, read through matplotlib's objects (the paper's Figs. 7-8): the
    temperature with its reference over the whole run, the actuator with the region bounds,
    the active region shaded I, II, III in turn."""
    result, msgs = three_regions
    assert result.figure.is_file()
    fig = result.drawn
    ax_t, ax_u = fig.axes
    lines = {line.get_label(): line for line in ax_t.get_lines()}
    assert set(lines) == {"reference", "temperature"}
    temperature = scalar_series(msgs, "/temperature")
    x, y = (np.asarray(a, dtype=float) for a in lines["temperature"].get_data())
    assert np.array_equal(x, temperature.t) and np.array_equal(y, temperature.y)
    # the reference: at each temperature sample, the setpoint in force (the last published)
    setpoint = scalar_series(msgs, "/setpoint")
    x, y = (np.asarray(a, dtype=float) for a in lines["reference"].get_data())
    assert set(x) <= set(temperature.t) and len(x) >= len(temperature.t) - 2
    in_force = setpoint.y[np.searchsorted(setpoint.t, x, side="right") - 1]
    assert np.array_equal(y, in_force)
    assert set(np.asarray(y)) == {35.0, 45.0, 55.0}
    assert x[0] == pytest.approx(0.1, abs=0.11) and x[-1] == pytest.approx(360.0, abs=0.2)
    t = lines["temperature"].get_ydata()
    assert min(t) == pytest.approx(29.6, abs=0.5) and 55.0 < max(t) < 56.0
    assert ax_t.get_ylabel() == "temperature (°C)"
    assert ax_u.get_ylabel() == "actuator (DAQ V)" and ax_u.get_xlabel() == "time (s)"
    assert ax_u.get_ylim() == (-0.1, 4.3)
    u_lines = ax_u.get_lines()
    actuator = [ln for ln in u_lines if ln.get_label() == "actuator"]
    assert len(actuator) == 1
    command = scalar_series(msgs, "/actuator_command")
    assert np.array_equal(np.asarray(actuator[0].get_ydata(), dtype=float), command.y)
    assert 0.0 <= min(command.y) and max(command.y) <= 4.095
    bounds = sorted(ln.get_ydata()[0] for ln in u_lines if ln.get_label() != "actuator")
    assert bounds == [1.0, 2.0]  # the region bounds, as horizontal lines
    spans = sorted((p.get_x(), p.get_x() + p.get_width()) for p in ax_u.patches)
    assert spans[0][0] == pytest.approx(x[0], abs=0.11)
    assert spans[-1][1] == pytest.approx(360.0, abs=0.2)
    legend = [text.get_text() for text in ax_u.get_legend().get_texts()]
    assert legend == ["region I", "region II", "region III", "actuator"]


class Bench:
    """driver + calibration + switching_pi in one graph, lock-step, controllable from a test."""

    def __init__(self):
        self.graph = InProcessGraph()
        g = self.graph
        self.driver = g.add(DriverNode, use_sim_time=False,
                            parameters={"lockstep": True, "autostart": False})
        g.add(CalibrationNode)
        self.controller = g.add(ControllerNode)
        self.operator = g.add(Node, "operator")  # a separate node, as `ros2 topic pub` is
        self.setpoint_pub = self.operator.create_publisher(Float64, "setpoint", 10)
        self.temps = []
        from sensor_msgs.msg import Temperature

        self.operator.create_subscription(Temperature, "temperature",
                                          lambda m: self.temps.append(m.temperature), 10)
        wait_for_subscribers(g, self.driver, {"voltage": 1, "temperature": 2, "setpoint": 1,
                                              "actuator_command": 1})
        self.driver.start()

    def publish_setpoint(self, value):
        self.setpoint_pub.publish(Float64(data=value))

    def run(self, seconds):
        end = self.driver.sim_time + seconds
        assert self.graph.spin_until(lambda: self.driver.sim_time >= end - 1e-9, timeout=60)

    def mean_temperature(self, last_s=10.0):
        return float(np.mean(self.temps[-int(last_s / 0.1):]))

    def call(self, future):
        assert self.graph.spin_until(future.done, timeout=10)
        return future.result()


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.graph.close()


def test_a_setpoint_from_a_separate_node_moves_the_loop(bench):
    bench.run(5.0)
    assert bench.controller.loop.setpoint is None
    assert bench.mean_temperature(2.0) == pytest.approx(29.6, abs=0.3)  # heater off
    bench.publish_setpoint(40.0)
    bench.run(60.0)
    assert bench.mean_temperature() == pytest.approx(40.0, abs=0.3)
    bench.publish_setpoint(37.0)
    bench.run(60.0)
    assert bench.mean_temperature() == pytest.approx(37.0, abs=0.3)


def test_gains_changed_at_run_time_take_effect(bench):
    client = AsyncParameterClient(bench.operator, "switching_pi")
    assert bench.graph.spin_until(lambda: client.services_are_ready(), timeout=10)
    bench.publish_setpoint(40.0)
    bench.run(30.0)
    # the positional law's P term is Kp e (the default law, predictive, acts on the predicted
    # temperature)
    result = bench.call(client.set_parameters([Parameter("form", value="positional"),
                                               Parameter("kp", value=[0.4, 0.5, 0.6]),
                                               Parameter("ki", value=[0.02, 0.02, 0.02]),
                                               Parameter("derivative_time", value=0.0)]))
    assert all(r.successful for r in result.results)
    assert bench.controller.controller.config.kp == (0.4, 0.5, 0.6)
    bench.publish_setpoint(44.0)
    bench.run(0.5)
    step = bench.controller.loop.last_step
    new_kp = (0.4, 0.5, 0.6)[step.region]
    assert step.proportional == pytest.approx(new_kp * step.error)


def test_a_bad_parameter_set_is_refused_whole_and_the_loop_goes_on(bench):
    client = AsyncParameterClient(bench.operator, "switching_pi")
    assert bench.graph.spin_until(lambda: client.services_are_ready(), timeout=10)
    bench.publish_setpoint(40.0)
    bench.run(20.0)
    before = bench.controller.controller.config
    samples = bench.driver.samples
    result = bench.call(client.set_parameters_atomically(
        [Parameter("kp", value=[2.0, 2.0, 2.0]), Parameter("ki", value=[0.1, -0.1, 0.1])]))
    assert not result.result.successful
    assert "negative" in result.result.reason
    assert bench.controller.controller.config == before
    assert list(bench.controller.get_parameter("kp").value) == list(before.kp)
    bench.run(40.0)
    assert bench.driver.samples > samples + 390
    assert bench.mean_temperature() == pytest.approx(40.0, abs=0.3)


@pytest.mark.parametrize("params,reason", [
    ([Parameter("region_bounds", value=[2.0, 1.0])], "increasing"),
    ([Parameter("kp", value=[1.0, 2.0])], "same length"),
    ([Parameter("output_limits", value=[4.0, 0.0])], "inverted"),
    ([Parameter("kp", value=[1.0, float("nan"), 2.0])], "finite"),
])
def test_each_bad_parameter_is_refused_with_a_reason(bench, params, reason):
    client = AsyncParameterClient(bench.operator, "switching_pi")
    assert bench.graph.spin_until(lambda: client.services_are_ready(), timeout=10)
    result = bench.call(client.set_parameters(params))
    assert not result.results[0].successful
    assert reason in result.results[0].reason
