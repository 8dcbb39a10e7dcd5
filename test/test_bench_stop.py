"""A bench that stops as a whole and a bag that shows how it stopped.

A launch-like bench (driver, calibration, switching_pi, setpoint_profile and `record`, each its
own process, all in one process group as `ros2 launch` starts them) gets SIGINT to the group,
a terminal's Ctrl-C: every process gets it at once. The bag, read back with rosbags, must end
with the heater at 0 V: the last `applied_command` in it is the driver's final 0.0, and the
driver's last status (stopped) comes after it. Without the recorder's linger it closes before
the driver's last words arrive (issue 22: a bag ending at 2.56 V)."""

import os
import signal
from pathlib import Path

from rosbags.highlevel import AnyReader
from test_bench_processes import recorded

from pt326_driver.bag.bag_io import TYPESTORE

from bench_processes import Proc, bench_env
from conftest import PARAMS


def bag_in_order(bag: Path, topics):
    """[(log time ns, topic, message)] in the order the recorder wrote them."""
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        return sorted(((t, c.topic, reader.deserialize(raw, c.msgtype))
                       for c, t, raw in reader.messages(connections=conns)),
                      key=lambda m: m[0])


def test_sigint_to_the_bench_group_leaves_a_bag_that_ends_at_0_v(tmp_path):
    ns = f"/stop_{os.getpid()}"
    env = bench_env(23)
    ros = ["--ros-args", "-r", f"__ns:={ns}", "--params-file", str(PARAMS / "pt326.yaml")]
    bag = tmp_path / "bag"
    record = Proc("record", "-o", str(bag), "--progress", "1", *ros, env=env,
                  process_group=0)  # a group of its own, as a terminal gives launch
    group = {"process_group": record.proc.pid}
    procs = [record]
    try:
        procs += [Proc(exe, *ros, env=env, **group)
                  for exe in ("driver", "calibration", "switching_pi")]
        procs.append(Proc("setpoint_profile", *ros, "-p", "setpoints:=[50.0]",
                          "-p", "durations:=[600.0]", env=env, **group))
        # heating: the recorder holds 3 s of answered samples and the setpoint
        record.wait_for(recorded(["voltage", "temperature", "actuator_command",
                                  "applied_command", "setpoint"], 30), timeout=90)
        os.killpg(record.proc.pid, signal.SIGINT)  # Ctrl-C in the terminal: all at once
        for proc in procs:
            assert proc.stop() == 0, proc.output
    finally:
        for proc in procs:
            proc.kill()
    driver = procs[1]
    assert "driver stopped: heater at 0 V" in driver.output, driver.output
    applied_topic, diagnostics = f"{ns}/applied_command", "/diagnostics"
    messages = bag_in_order(bag, {applied_topic, diagnostics})
    applied = [(t, m.data) for t, topic, m in messages if topic == applied_topic]
    assert max(v for _, v in applied) > 1.0  # it was heating when stopped
    assert applied[-1][1] == 0.0, applied[-5:]
    statuses = [(t, s) for t, topic, m in messages if topic == diagnostics for s in m.status
                if s.hardware_id == f"{ns}/driver"]
    last_t, last = statuses[-1]
    assert last.message == "stopped: heater at 0 V" and last_t >= applied[-1][0]
    assert "record: closed" in record.output
