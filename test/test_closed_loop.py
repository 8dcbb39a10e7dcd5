"""One closed-loop simulation, equal to the graph; and the controller registry as an extension
point: a new law through the registry runs through the graph with no other file changed."""

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from std_msgs.msg import Float64

from pt326_control import controllers
from pt326_control.closed_loop import simulate
from pt326_control.control_loop import loop_parameters
from pt326_control.controller_node import ControllerNode
from pt326_control.controllers.base import ConfigError, Controller, ControlStep, clamp
from pt326_control.experiment import run_closed_loop
from pt326_control.setpoint_profile import paper_experiment
from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_driver.bench.backends.simulated import PARAMETERS as SIM_PARAMETERS
from pt326_driver.bench.backends.simulated import backend_from_parameters
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.executors import ENV as EXECUTOR_ENV
from pt326_driver.ros.executors import events_available
from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers
from pt326_driver.ros.params_files import node_values, read_params_file
from pt326_sim.parameter_schema import Param, Schema

from conftest import PARAMS


def main_job_loop():
    """The controller and the simulated bench of params/pt326.yaml, read as the nodes read it."""
    data = read_params_file(PARAMS / "pt326.yaml")
    schema = loop_parameters() + controllers.all_parameters()
    values = schema.check({k: v for k, v in node_values(data, "switching_pi").items()
                           if k in schema})
    sim = SIM_PARAMETERS.check({k[len("sim."):]: v for k, v in node_values(data, "driver").items()
                                if k.startswith("sim.")})
    return controllers.make_controller(values["form"], values), backend_from_parameters(sim)


@pytest.mark.parametrize("executor", ["events", "single"])
def test_the_simulation_equals_the_lockstep_graph_sample_for_sample(tmp_path, monkeypatch,
                                                                     executor):
    if executor == "events" and not events_available():
        pytest.skip("this rclpy has no EventsExecutor")
    monkeypatch.setenv(EXECUTOR_ENV, executor)  # on both executors the graph keeps time
    profile = paper_experiment()
    # the main job's file, with a lock-step timeout no stall of this machine reaches: a
    # timeout moves the plant on without the answer, which the simulation never does
    data = read_params_file(PARAMS / "pt326.yaml")
    data["/**/driver"]["ros__parameters"]["lockstep_timeout"] = 30.0
    params = tmp_path / "pt326.yaml"
    params.write_text(yaml.safe_dump(data))
    graph = run_closed_loop(tmp_path / "run", profile, params_file=params)
    msgs = read_messages(graph.bag)
    controller, backend = main_job_loop()
    run = simulate(backend, controller, profile)
    n = len(run.t)
    assert n == 5000 and graph.samples == n + 1  # the graph's last sample ends the run
    for topic, ours in (("/voltage", run.voltage), ("/temperature", run.temperature),
                        ("/actuator_command", run.command), ("/active_region", run.region)):
        assert np.array_equal(scalar_series(msgs, topic).y[:n], ours), topic
    # the first n answered intervals; the graph adds the final 0 V on shutdown
    assert np.array_equal(scalar_series(msgs, "/applied_command").y[:n - 1], run.applied[:n - 1])


class FixedGainP(Controller):
    """A toy law for the test: u = clamp(bias + gain (r - y), 0, 4.095)."""

    parameters = Schema((Param("p_gain", 0.5, "Proportional gain (V/degC)", bounds=(0.0, None)),
                         Param("p_bias", 1.0, "Output at zero error (V)")))

    @classmethod
    def config_from_parameters(cls, values):
        if not 0.0 <= values["p_bias"] <= 4.095:
            raise ConfigError("p_bias must lie within the actuator's 0..4.095 V")
        return (values["p_gain"], values["p_bias"])

    def update(self, setpoint, measurement, applied=None):
        gain, bias = self.config
        self._u = clamp(bias + gain * (setpoint - measurement), 0.0, 4.095)
        return ControlStep(self._u, 0, setpoint - measurement)

    def reconfigure(self, config):
        self.config = config

    def reset(self, output=0.0, error=None):
        self._u = output

    def forget_history(self):
        pass

    @property
    def output(self):
        return getattr(self, "_u", 0.0)


@pytest.fixture
def proportional():
    controllers.register("proportional", FixedGainP)
    yield
    controllers.unregister("proportional")


def test_a_new_law_from_the_registry_runs_through_the_graph(proportional):
    with InProcessGraph() as g:
        driver = g.add(DriverNode, use_sim_time=False,
                       parameters={"lockstep": True, "autostart": False})
        g.add(CalibrationNode)
        node = g.add(ControllerNode, parameters={"form": "proportional", "p_gain": 0.8})
        operator = g.add(Node, "operator")
        pub = operator.create_publisher(Float64, "setpoint", 10)
        answers = []
        operator.create_subscription(Float64, "actuator_command",
                                     lambda m: answers.append(m.data), 10)
        wait_for_subscribers(g, driver, {"voltage": 1, "temperature": 1, "setpoint": 1,
                                         "actuator_command": 2})
        pub.publish(Float64(data=40.0))
        assert g.spin_until(lambda: node.loop.setpoint == 40.0, timeout=10)
        driver.start()
        assert g.spin_until(lambda: driver.sim_time >= 60.0, timeout=60)
        assert isinstance(node.controller, FixedGainP)
        step = node.loop.last_step
        assert step.output == pytest.approx(1.0 + 0.8 * step.error)
        # it started clamped (1 V + 0.8 x 10.4 degC) and brought the bench near 40 degC
        assert max(answers) == pytest.approx(4.095) and abs(step.error) < 1.0
