"""`commission --console`: commission's bench as a bench on ROS, seen from another participant
(what a lab's console, `ros2 topic echo` or `ros2 service call` would see): its temperatures
equal to the record, never an actuator_command publisher, the setpoints of others ignored, the
heater off that stops it; another bench in the namespace refused before anything heats; the
console's port taken refused before anything is written."""

import csv
import json
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_driver.ros import topics
from pt326_identification.commissioning import commission

#: deep enough that the peer, a Python executor, keeps every sample of a lock-step run
DEEP = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE)
WAIT_S = 30.0  # the longest a peer waits for anything (discovery takes ~3 s here)


@pytest.fixture
def domain(monkeypatch):
    """A ROS domain of the test's own, on this machine only (commission takes the
    environment's, as any ROS node does)."""
    d = random.randint(150, 230)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return d


@pytest.fixture
def heater(monkeypatch):
    """Every volt written to the simulated bench's heater."""
    written = []
    original = SimulatedBackend.write_output

    def spy(self, volts):
        written.append(volts)
        original(self, volts)
    monkeypatch.setattr(SimulatedBackend, "write_output", spy)
    return written


class Peer:
    """Another participant on the domain, spun on a thread of its own: what it hears."""

    def __init__(self, domain: int, name: str = "peer") -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.temperatures: dict[float, float] = {}
        self.applied: list[float] = []
        self.setpoints: list[float] = []
        self.statuses: list = []
        self.actuator_publishers_seen = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def listen(self, setpoints: bool = True) -> None:
        n = self.node
        n.create_subscription(Temperature, topics.TEMPERATURE.in_namespace("/"),
                              self._on_temperature, DEEP)
        n.create_subscription(Float64, topics.APPLIED_COMMAND.in_namespace("/"),
                              lambda m: self.applied.append(m.data), DEEP)
        if setpoints:
            n.create_subscription(Float64, topics.SETPOINT.in_namespace("/"),
                                  lambda m: self.setpoints.append(m.data), DEEP)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name,
                              lambda m: self.statuses.extend(
                                  s for s in m.status if s.hardware_id == "/driver"), DEEP)

    def _on_temperature(self, msg: Temperature) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.temperatures[round(t, 3)] = msg.temperature

    def start(self) -> "Peer":
        self._thread.start()
        return self

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)
            self.actuator_publishers_seen = max(
                self.actuator_publishers_seen,
                self.node.count_publishers(topics.ACTUATOR_COMMAND.in_namespace("/")))

    def wait(self, done, what: str) -> None:
        deadline = time.monotonic() + WAIT_S
        while not done():
            assert time.monotonic() < deadline, f"the peer waited {WAIT_S} s for {what}"
            time.sleep(0.02)

    def status_values(self) -> dict:
        return {kv.key: kv.value for kv in self.statuses[-1].values} if self.statuses else {}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _run(tmp_path, out, *extra):
    return commission.main(["--output-dir", str(tmp_path / out), *extra])


def _rows(tmp_path, out):
    return list(csv.reader((tmp_path / out / "experiment.csv").open()))[1:]


def _gate_at(monkeypatch, sample: int, gate: threading.Event) -> None:
    """The bench waits (for the peer) after recording sample ``sample``."""
    original = commission.Bench._on_sample

    def on_sample(self, t, u, y):
        original(self, t, u, y)
        if len(self.t) == sample:
            assert gate.wait(WAIT_S * 2), "the peer never opened the gate"
    monkeypatch.setattr(commission.Bench, "_on_sample", on_sample)


def test_a_watched_lockstep_commissioning_publishes_what_the_bench_did(
        tmp_path, domain, heater, capsys):
    """The whole of it: every temperature heard equals the record at its stamp (bench time:
    lock-step), the verification's setpoints in order, no actuator_command publisher ever,
    and at the end 0 V and a last status that says so."""
    peer = Peer(domain)
    peer.listen()
    peer.start()
    try:
        assert _run(tmp_path, "c", "--console", "0") == 0
        out = capsys.readouterr().out
        assert "console: http://127.0.0.1:" in out
        peer.wait(lambda: any(s.message.startswith("stopped: heater at 0 V; commission "
                                                   "commissioned") for s in peer.statuses),
                  "the last status")
    finally:
        peer.close()
    rows = _rows(tmp_path, "c")
    record = {round(float(r[0]), 3): float(r[2]) for r in rows}
    heard = peer.temperatures
    assert len(heard) >= 0.9 * len(rows)  # (those before the peer matched may be missed)
    assert set(heard) <= set(record)
    assert all(heard[t] == pytest.approx(record[t], rel=1e-5) for t in heard)
    assert peer.actuator_publishers_seen == 0
    assert peer.setpoints == [35.0, 45.0, 55.0, 45.0, 35.0] * 2  # the new, then the old
    assert peer.applied[-1] == 0.0 and heater[-1] == 0.0
    assert max(peer.applied) == pytest.approx(max(float(r[1]) for r in rows))
    phases = {s.message for s in peer.statuses}
    assert any(m.startswith("commissioning [2/8 experiment]: the experiment's stage 2")
               for m in phases)
    assert any("verification run" in m for m in phases)


def test_the_console_heater_off_stops_it_and_setpoints_change_nothing(
        tmp_path, domain, heater, monkeypatch, capfd):
    """Mid-experiment, the peer publishes three setpoints (one warning line, the record as
    without a console) and calls driver/hold_heater_off: the next sample is the last, the
    heater at 0 V, the partial record kept, commission.json says why, exit status 130."""
    from test_commission import ctrl_c_at_sample

    with monkeypatch.context() as m:  # the reference: the same bench, no console, Ctrl-C
        ctrl_c_at_sample(m, 400)
        assert _run(tmp_path, "reference") == 130
    reference = _rows(tmp_path, "reference")
    heater.clear()
    capfd.readouterr()

    gate = threading.Event()
    _gate_at(monkeypatch, 300, gate)
    peer = Peer(domain)
    peer.listen(setpoints=False)
    pub = peer.node.create_publisher(Float64, topics.SETPOINT.in_namespace("/"), 10)
    client = peer.node.create_client(SetBool, "/driver/hold_heater_off")
    answers = []

    def act():
        try:
            t_300 = round(299 * 0.1, 3)
            peer.wait(lambda: t_300 in peer.temperatures, "sample 300")
            peer.wait(lambda: pub.get_subscription_count() >= 2, "commission and its console "
                      "to hear setpoints")
            for value in (50.0, 51.0, 52.0):
                pub.publish(Float64(data=value))
            peer.wait(lambda: peer.status_values().get("ignored_setpoints") == "3",
                      "the driver's status to count three ignored setpoints")
            assert client.wait_for_service(timeout_sec=WAIT_S)
            future = client.call_async(SetBool.Request(data=True))
            peer.wait(future.done, "the answer of hold_heater_off")
            answers.append(future.result())
        finally:
            gate.set()

    peer.start()
    actor = threading.Thread(target=act)
    actor.start()
    try:
        assert _run(tmp_path, "c", "--console", "0") == 130
        actor.join(WAIT_S)
    finally:
        peer.close()
    captured = capfd.readouterr()
    assert answers and answers[0].success and "commission stops" in answers[0].message
    warned = [line for line in captured.err.splitlines() if "ignored" in line]
    assert len(warned) == 1  # three setpoints, one line
    assert warned[0].endswith("setpoint 50 degC ignored: commission owns this bench until it "
                              "ends")
    assert "heater held off from the console" in captured.out
    assert "Traceback" not in captured.err
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "interrupted"
    stopped = report["stopped"]
    assert "held off from the console" in stopped["what"]
    assert stopped["during"] == "the experiment's stage 1" and stopped["heater_off_confirmed"]
    rows = _rows(tmp_path, "c")
    assert len(rows) == stopped["samples_recorded"] == 301  # the sample after the call
    assert rows == reference[:301]  # the setpoints (and the console) changed nothing
    assert max(float(r[1]) for r in rows) > 0 and heater[-1] == 0.0
    assert not (tmp_path / "c" / "params.yaml").exists()
    assert peer.actuator_publishers_seen == 0


def test_another_bench_in_the_namespace_is_refused_before_anything_heats(
        tmp_path, domain, heater, capsys):
    other = Peer(domain, name="calibration")
    other.node.create_publisher(Temperature, topics.TEMPERATURE.in_namespace("/"), 10)
    other.start()
    try:
        assert _run(tmp_path, "c", "--console", "0") == 2
    finally:
        other.close()
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("error: another bench is on ROS in /: /calibration publishes "
                          "/temperature") and "nothing was heated" in err
    assert all(v == 0.0 for v in heater)
    csv_file = tmp_path / "c" / "experiment.csv"  # refused at the start or after the
    if csv_file.exists():  # pre-checks (at 0 V), as discovery went
        assert all(float(r[1]) == 0.0 for r in _rows(tmp_path, "c"))
        assert json.loads((tmp_path / "c" / "commission.json").read_text())["status"] == \
            "refused"


def test_the_console_port_taken_is_one_error_line_and_nothing_written(
        tmp_path, domain, heater, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert _run(tmp_path, "c", "--console", str(port)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"error: --console: cannot serve the console on 127.0.0.1:{port}")
    assert heater == [] and not (tmp_path / "c").exists()


def test_without_console_commission_does_not_import_rclpy():
    code = ("import sys; from pt326_identification.commissioning import commission; "
            "sys.exit(int('rclpy' in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_heater_off_while_commission_computes_on_the_daq(tmp_path, domain, monkeypatch,
                                                          capsys):
    """In real time through the USB backend on the device emulator (fake clock): the bench
    holds 0 V while commission identifies and tunes; the console's heater off stops it there
    at the next sample: 0 V the box's last write, exit status 130, the record kept."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_commission_real_time import make_rig

    clock, plant, box, params = make_rig(tmp_path, monkeypatch)
    peer = Peer(domain)
    peer.listen(setpoints=False)
    client = peer.node.create_client(SetBool, "/driver/hold_heater_off")
    answers = []

    def act():
        peer.wait(lambda: any("while identifying and tuning" in s.message
                              for s in peer.statuses), "commission to identify and tune")
        assert client.wait_for_service(timeout_sec=WAIT_S)
        future = client.call_async(SetBool.Request(data=True))
        peer.wait(future.done, "the answer of hold_heater_off")
        answers.append(future.result())

    peer.start()
    actor = threading.Thread(target=act, daemon=True)
    actor.start()
    try:
        code = commission.main(["--params-file", str(params), "--output-dir",
                                str(tmp_path / "c"), "--console", "0"], clock=clock.clock())
        actor.join(WAIT_S)
    finally:
        peer.close()
    assert code == 130
    assert answers and answers[0].success
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    stopped = report["stopped"]
    assert report["status"] == "interrupted" and "held off from the console" in stopped["what"]
    assert stopped["during"].endswith("while identifying and tuning")
    assert stopped["phase"] in ("[3/8 identification]", "[4/8 twin]", "[5/8 tuning]")
    assert box.aout_writes(channel=0)[-1].counts == 0 and box.aout_counts[0] == 0
    assert len(_rows(tmp_path, "c")) == stopped["samples_recorded"] > 1000
    assert not (tmp_path / "c" / "params.yaml").exists()
    assert peer.actuator_publishers_seen == 0
    assert "Traceback" not in capsys.readouterr().err
