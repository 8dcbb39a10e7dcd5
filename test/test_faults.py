"""Fault injection on the whole graph (launch-free, rclpy executors, the simulated plant).

Each test injects one fault and asserts what reached the plant: the driver's backend here
records every value written to the simulated DAQ output.
"""

import math
import os
import random
import re
import resource
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from pt326_control.controller_node import ControllerNode
from pt326_driver.bag.bag_io import read_messages
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers
from pt326_sim.plant import plant_with

from fakes import Record, SpyBench

LIMITS = (0.0, 4.095)


class Rig:
    """A lock-step graph with a spying backend; the controller is optional."""

    def __init__(self, plant=None, controller=True, driver_params=None, keep=None):
        self.graph = g = InProcessGraph()
        self.backend = SpyBench(plant, keep)
        params = {"lockstep": True, "autostart": False, "lockstep_timeout": 0.05}
        self.driver = g.add(DriverNode, self.backend, use_sim_time=False,
                            parameters={**params, **(driver_params or {})})
        self.calibration = g.add(CalibrationNode)
        self.controller = g.add(ControllerNode) if controller else None
        self.probe = g.add(Node, "probe")
        self.setpoint_pub = self.probe.create_publisher(Float64, "setpoint", 10)
        self.temps, self.commands, self.applied, self.diagnostics = (
            Record(maxlen=keep) for _ in range(4))
        sub = self.probe.create_subscription
        sub(Temperature, "temperature", lambda m: self.temps.append(m.temperature), 100)
        sub(Float64, "actuator_command", lambda m: self.commands.append(m.data), 100)
        sub(Float64, "applied_command", lambda m: self.applied.append(m.data), 100)
        sub(DiagnosticArray, "/diagnostics", lambda m: self.diagnostics.extend(m.status), 100)

    def start(self, extra=None):
        wanted = {"voltage": 1, "temperature": 1 + (self.controller is not None)}
        wanted.update(extra or {})
        wait_for_subscribers(self.graph, self.driver, wanted)
        self.driver.start()

    def setpoint(self, value):
        self.setpoint_pub.publish(Float64(data=value))
        self.graph.spin_for(0.05)

    def run(self, seconds, timeout=120):
        end = self.driver.sim_time + seconds
        assert self.graph.spin_until(lambda: self.driver.sim_time >= end - 1e-9, timeout)

    def call(self, future):
        assert self.graph.spin_until(future.done, timeout=10)
        return future.result()

    def status(self, name):
        return [s for s in self.diagnostics if s.name == name]


@pytest.fixture
def rig_factory():
    rigs = []

    def make(**kwargs):
        rigs.append(Rig(**kwargs))
        return rigs[-1]

    yield make
    for r in rigs:
        r.graph.close()


def test_controller_destroyed_mid_run_heater_off_within_the_watchdog(rig_factory):
    rig = rig_factory()
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(55.0)
    rig.run(20.0)
    assert rig.backend.writes[-1] > 1.0  # heating hard
    rig.graph.remove(rig.controller)
    n = len(rig.backend.writes)
    rig.run(3 * 0.1 + 1e-6)  # the watchdog time: three samples
    rig.run(10.0)
    after = rig.backend.writes[n:]
    zero_from = next(i for i, u in enumerate(after) if u == 0.0)
    assert zero_from <= 3 and all(u == 0.0 for u in after[zero_from:])
    t = rig.temps
    assert t[-1] < t[-80] - 2.0  # and the bench cools
    rig.graph.spin_for(1.1)  # a diagnostics period
    warn = rig.status("pt326 /driver")[-1]
    assert warn.level == DiagnosticStatus.WARN and "no actuator_command" in warn.message


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0, 1e9, -math.inf])
def test_rogue_commands_never_reach_the_plant_outside_its_limits(rig_factory, bad):
    rig = rig_factory(controller=False)
    rogue = rig.graph.add(Node, "rogue")
    pub = rogue.create_publisher(Float64, "actuator_command", 10)
    values = [2.0, bad, 3.0, bad, bad, 1.0]
    k = [0]

    def answer(_msg):
        pub.publish(Float64(data=values[k[0] % len(values)]))
        k[0] += 1

    rogue.create_subscription(Temperature, "temperature", answer, 10)
    rig.start({"actuator_command": 1})
    rig.run(10.0)
    writes = np.array(rig.backend.writes)
    assert len(writes) > 100
    assert np.all(np.isfinite(writes))
    assert np.all((writes >= LIMITS[0]) & (writes <= LIMITS[1]))
    assert np.isfinite(rig.backend.plant.temperature)
    if not math.isfinite(bad):
        # refused: the previous good command is held, and two refusals in a row leave no
        # good command for three samples, so the watchdog writes 0 V
        assert set(np.round(writes[10:], 6)) <= {0.0, 1.0, 2.0, 3.0}


def test_bad_voltages_give_no_nan_downstream_and_are_reported(rig_factory):
    graph = InProcessGraph()
    try:
        graph.add(CalibrationNode)
        ctrl = graph.add(ControllerNode)
        probe = graph.add(Node, "probe")
        volts = probe.create_publisher(Float64, "voltage", 10)
        sp = probe.create_publisher(Float64, "setpoint", 10)
        temps, cmds, diags = [], [], []
        probe.create_subscription(Temperature, "temperature",
                                  lambda m: temps.append(m.temperature), 100)
        probe.create_subscription(Float64, "actuator_command", lambda m: cmds.append(m.data), 100)
        probe.create_subscription(DiagnosticArray, "/diagnostics",
                                  lambda m: diags.extend(m.status), 100)
        wait_for_subscribers(graph, probe, {"voltage": 1, "setpoint": 1})
        sp.publish(Float64(data=40.0))
        graph.spin_for(0.2)
        stream = [1.0, math.nan, 9.5, -4.0, math.inf, 2.0, -math.inf, 1.2]
        for v in stream:
            volts.publish(Float64(data=v))
            graph.spin_for(0.05)
        graph.spin_for(1.2)  # a diagnostics period
    finally:
        graph.close()
    finite = [v for v in stream if math.isfinite(v)]
    assert len(temps) == len(finite) and all(math.isfinite(t) for t in temps)
    assert len(cmds) == len(finite) and all(0.0 <= u <= 4.095 for u in cmds)
    cal = [s for s in diags if s.name == "pt326 /calibration" and s.level == DiagnosticStatus.WARN]
    assert cal, "calibration reported nothing"

    def total(key):  # each report covers its own second: add them up
        return sum(int(kv.value) for s in cal for kv in s.values if kv.key == key)

    assert total("refused_non_finite") == 3 and total("out_of_range") == 2
    assert ctrl.controller.output == cmds[-1]


def test_bad_setpoints_are_refused_and_the_loop_keeps_the_previous_one(rig_factory):
    rig = rig_factory()
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(40.0)
    rig.run(40.0)
    for k, bad in enumerate((math.nan, -50.0, 500.0, math.inf), start=1):
        rig.setpoint(bad)
        assert rig.graph.spin_until(lambda k=k: rig.controller.loop.refused_total >= k,
                                    timeout=5)
        assert rig.controller.loop.setpoint == 40.0
    rig.run(20.0)
    assert np.mean(rig.temps[-100:]) == pytest.approx(40.0, abs=0.3)
    assert all(math.isfinite(u) for u in rig.commands)


def test_a_partly_bad_driver_parameter_set_is_refused_whole(rig_factory):
    rig = rig_factory()
    client = AsyncParameterClient(rig.probe, "driver")
    assert rig.graph.spin_until(client.services_are_ready, timeout=10)
    before = rig.driver.interlock.config
    result = rig.call(client.set_parameters_atomically([
        Parameter("output_limits", value=[0.0, 3.0]),
        Parameter("command_timeout_samples", value=0)]))
    assert not result.result.successful and "command_timeout_samples" in result.result.reason
    assert rig.driver.interlock.config == before
    assert list(rig.driver.get_parameter("output_limits").value) == [0.0, 4.095]
    result = rig.call(client.set_parameters([Parameter("output_limits", value=[0.0, 3.0])]))
    assert result.results[0].successful and rig.driver.interlock.config.output_max == 3.0


def test_a_calibration_changed_into_another_curve_stops_the_heater_within_a_second(
        rig_factory):
    """Issue 22: `ros2 param set /calibration coefficients "[1.0, 2.0]"` is refused, naming the
    test it failed; eq. (1) 5 degC low is a plausible curve, so it is accepted (the loop would
    heat the bench 5 degC past its setpoint, under the trip), and then
    the driver's cross-check (its own conversion against the published temperature) writes 0 V
    within a second of samples, latched, its status naming both values; reset_trip works only
    once the calibrations agree again."""
    rig = rig_factory()
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(45.0)
    rig.run(30.0)
    assert rig.applied[-1] > 0.5 and not rig.driver.interlock.tripped
    client = AsyncParameterClient(rig.probe, "calibration")
    assert rig.graph.spin_until(client.services_are_ready, timeout=10)
    nonsense = rig.call(client.set_parameters([Parameter("coefficients", value=[1.0, 2.0])]))
    assert not nonsense.results[0].successful
    assert nonsense.results[0].reason == ("the calibration maps -3.0..8.0 V to -1.0..10.0 degC,"
                                          " outside the plausible 0..100 degC")
    offset = [0.072, -0.3033, 2.2459, 38.1792 - 5.0]
    logs = []
    rig.probe.create_subscription(Log, "/rosout", logs.append, 100)
    n = len(rig.applied)
    result = rig.call(client.set_parameters([Parameter("coefficients", value=offset)]))
    assert result.results[0].successful
    assert rig.graph.spin_until(lambda: any(m.name == "calibration" for m in logs), 5)
    warned = [m for m in logs if m.name == "calibration"]
    assert warned[0].level == Log.WARN and warned[0].msg.startswith(
        "calibration changed from [0.072, -0.3033, 2.2459, 38.1792] to [0.072, -0.3033, "
        "2.2459, 33.1792]: -3 V 26.8 -> 21.8, 0 V 38.2 -> 33.2")
    rig.run(2.0)
    after = rig.applied[n:]
    zero_from = next(i for i, u in enumerate(after) if u == 0.0)
    assert 9 <= zero_from <= 13  # a second of disagreeing samples (10), and the lag
    assert all(u == 0.0 for u in after[zero_from:])
    assert min(rig.commands[-10:]) > 0.5  # while the controller, misled, asks for heat
    assert rig.driver.interlock.tripped
    rig.graph.spin_for(1.1)  # a diagnostics period
    err = rig.status("pt326 /driver")[-1]
    values = {kv.key: kv.value for kv in err.values}
    assert err.level == DiagnosticStatus.ERROR
    said = re.match(r"temperature cross-check: temperature says ([\d.]+) degC, the driver's "
                    r"conversion of the measured signal ([\d.]+) degC", err.message)
    # the closest of the driver's last 5 conversions: less than 5 degC apart while heating
    assert said and float(said[1]) == pytest.approx(float(said[2]) - 5.0, abs=1.0)
    now = float(values["published_temperature_degC"]), float(values["temperature_degC"])
    assert now[0] == pytest.approx(now[1] - 5.0, abs=0.3)  # and what they are now
    reset = rig.probe.create_client(Trigger, "/driver/reset_trip")
    assert rig.graph.spin_until(reset.service_is_ready, timeout=10)
    answer = rig.call(reset.call_async(Trigger.Request()))
    assert not answer.success and "make the calibrations equal" in answer.message
    result = rig.call(client.set_parameters([Parameter("coefficients",
                                                       value=[0.072, -0.3033, 2.2459,
                                                              38.1792])]))
    assert result.results[0].successful
    rig.run(0.5)
    answer = rig.call(reset.call_async(Trigger.Request()))
    assert answer.success and not rig.driver.interlock.tripped
    rig.run(10.0)
    assert max(rig.applied[-50:]) > 0.5  # control resumes


def test_runaway_plant_trips_and_stays_tripped_until_reset_when_cool(rig_factory):
    plant = plant_with(stuck_input=4.0)
    rig = rig_factory(plant=plant, driver_params={"trip_temperature": 55.0,
                                                  "trip_reset_margin": 5.0})
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(35.0)  # the controller asks for little; the stuck heater runs away
    reset = rig.probe.create_client(Trigger, "/driver/reset_trip")
    assert rig.graph.spin_until(reset.service_is_ready, timeout=10)
    rig.run(60.0)
    assert rig.driver.interlock.tripped
    tripped_at = next(i for i, t in enumerate(rig.temps) if t > 55.0)
    assert all(u == 0.0 for u in rig.applied[tripped_at + 1:])
    rig.graph.spin_for(1.1)
    err = rig.status("pt326 /driver")[-1]
    assert err.level == DiagnosticStatus.ERROR and "over-temperature" in err.message
    # the fault clears inside the plant, the bench cools: the trip stays latched
    plant.params = replace(plant.params, stuck_input=None)
    rig.run(0.5)
    assert rig.driver.interlock.tripped and rig.temps[-1] > 55.0
    answer = rig.call(reset.call_async(Trigger.Request()))
    assert not answer.success and "too hot" in answer.message
    rig.run(60.0)
    assert rig.temps[-1] < 50.0 and rig.driver.interlock.tripped
    assert all(u == 0.0 for u in rig.applied[-100:])
    answer = rig.call(reset.call_async(Trigger.Request()))
    assert answer.success and not rig.driver.interlock.tripped
    rig.run(30.0)
    assert max(rig.applied[-200:]) > 0.0  # control resumes
    assert np.mean(rig.temps[-50:]) == pytest.approx(35.0, abs=0.5)


def test_lossy_and_reordered_commands_never_leave_the_limits(rig_factory):
    """QoS: with 30 % of commands dropped and others delivered late and out of order, the
    heater only ever sees finite values within the driver's limits (narrower here than the
    controller's, so the driver's own clamp is what is tested)."""
    rig = rig_factory(controller=False, driver_params={"output_limits": [0.0, 3.0]})
    rig.graph.add(ControllerNode, remap={"actuator_command": "raw_command"})
    relay = rig.graph.add(Node, "lossy_relay")
    out = relay.create_publisher(Float64, "actuator_command", 10)
    rng = random.Random(4)
    held = []

    def forward(msg):
        if rng.random() < 0.3:
            return  # dropped
        held.append(msg.data)
        if rng.random() < 0.5 or len(held) > 3:
            rng.shuffle(held)
            for v in held:
                out.publish(Float64(data=v))
            held.clear()

    relay.create_subscription(Float64, "raw_command", forward, 10)
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(55.0)  # needs more than 3 V at first: the controller asks for 4.095
    rig.run(80.0, timeout=240)
    writes = np.array(rig.backend.writes)
    assert np.all(np.isfinite(writes)) and writes.min() >= 0.0
    assert writes.max() == pytest.approx(3.0)  # asked for more, got the driver's limit
    assert np.mean(rig.temps[-100:]) > 35.0  # and the loop still heats the bench


def test_sigint_leaves_the_heater_off_and_the_bag_readable(tmp_path):
    out = tmp_path / "run"
    exe = os.path.join(os.path.dirname(sys.executable), "closed_loop_experiment")
    proc = subprocess.Popen([exe, "--output-dir", str(out), "--setpoints", "50",
                             "--step-duration", "3600"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:  # the first progress line: the loop is running
        if "sim time" in line:
            break
    time.sleep(3.0)  # let it run for a while (a thousand samples or so), then Ctrl-C
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, rest
    assert "heater at 0 V" in rest
    msgs = read_messages(out / "bag")
    n = len(msgs["/voltage"])
    assert n > 100
    assert len(msgs["/temperature"]) == n and len(msgs["/actuator_command"]) == n
    assert msgs["/applied_command"][-1][1].data == 0.0
    assert max(m.data for _, m in msgs["/applied_command"]) > 1.0  # it was heating
    t_last, last = [(t, s) for t, m in msgs["/diagnostics"] for s in m.status
                    if s.hardware_id == "/driver"][-1]
    assert last.message == "stopped: heater at 0 V" and t_last >= msgs["/applied_command"][-1][0]


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


@pytest.mark.timeout(2700)  # its own waits allow 600 + 1800 s on a loaded machine
def test_soak_a_simulated_hour_in_lock_step(rig_factory):
    # the test's own records are bounded; a lock-step miss must mean a lost answer, not a
    # loaded machine, so the timeout is long
    rig = rig_factory(keep=1000, driver_params={"lockstep_timeout": 10.0})
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(45.0)
    rig.run(600.0, timeout=600)
    base = rss_mb()
    rig.run(3000.0, timeout=1800)
    grown = rss_mb() - base
    assert rig.driver.handshake.missed == 0
    assert rig.driver.sim_time >= 3600.0
    assert rig.driver.samples == round(rig.driver.sim_time / 0.1) + 1  # every sample taken
    assert grown < 20.0, f"memory grew by {grown:.1f} MB over 50 simulated minutes"
    assert np.mean(rig.temps[-100:]) == pytest.approx(45.0, abs=0.3)


def test_after_shutdown_the_driver_takes_no_command_and_no_sample(rig_factory):
    rig = rig_factory()
    rig.start({"actuator_command": 1, "setpoint": 1})
    rig.setpoint(50.0)
    rig.run(10.0)
    rig.driver.shutdown()
    samples, writes = rig.driver.samples, len(rig.backend.writes)
    assert rig.backend.plant.command == 0.0  # close() wrote 0 V
    rig.setpoint(60.0)
    rig.graph.spin_for(1.0)  # the controller still answers; nothing reaches the heater
    assert rig.driver.samples == samples
    assert len(rig.backend.writes) == writes and rig.backend.plant.command == 0.0
