"""The main job in real time: on the simulated bench (--real-time) and on a USB-1208FS, here
the byte-level emulation of one (test/usb1208fs_emulator.py) wired to a simulated PT326 that
lives on the wall clock. Short profiles; the heater ends at 0 V; `report` agrees."""

import json
import sys
import time
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pt326_control.experiment import Bench, run_closed_loop
from pt326_control.experiment import main as experiment_main
from pt326_control.report import main as report_main
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_sim.plant import PlantParams, PT326Plant

from conftest import PARAMS
from usb1208fs_emulator import EmulatedBus

PROFILE = SetpointProfile.from_steps([35.0, 38.0], [4.0])


class WallClockBench:
    """A simulated PT326 whose time is the wall clock's, behind the emulated DAQ's pins (the
    emulator does the 12-bit ADC and the 1 mV DAC)."""

    def __init__(self) -> None:
        self.plant = PT326Plant(PlantParams(quantize=False), seed=0)
        self._t = time.monotonic()

    def _catch_up(self) -> None:
        now = time.monotonic()
        if now > self._t:
            self.plant.step(now - self._t)
            self._t = now

    def pin(self, pin: int) -> float:
        if pin != 0:  # pair CH0-CH1: CH1 grounded
            return 0.0
        self._catch_up()
        return self.plant.measure()

    def output(self, channel: int, volts: float) -> None:
        if channel == 0:
            self._catch_up()
            self.plant.set_input(volts)


def emulated_box(bus: EmulatedBus, serial: str) -> tuple:
    bench = WallClockBench()
    box = bus.add_box(serial, analog_input=bench.pin)
    box.on_analog_output = bench.output
    return box, bench


def test_the_simulated_bench_in_real_time(tmp_path):
    lines = []
    result = run_closed_loop(tmp_path / "run", PROFILE, params_file=PARAMS / "pt326.yaml",
                             progress=lines.append, bench=Bench(real_time=True))
    assert [m.to_degC for m in result.metrics] == [35.0, 38.0]
    assert result.interrupted is None and result.samples > 40
    assert len(lines) >= 4 and lines[-1].t == PROFILE.end and lines[-1].clock == "time"
    assert lines[-1].setpoint == 38.0 and lines[-1].temperature > 33.0
    msgs = read_messages(result.bag)
    assert msgs["/applied_command"][-1][1].data == 0.0  # heater at 0 V at the end
    saved = json.loads(result.metrics_file.read_text())
    assert saved["bench"] == "simulated real time"
    assert report_main([str(result.bag), "-o", str(tmp_path / "r")]) == 0
    again = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert again["steps"] == saved["steps"]


def test_the_experiment_on_an_emulated_usb1208fs_with_a_backend_built_here(tmp_path):
    """The driver is handed the USB backend (on the emulated hid module): works with the
    backend API before and after its rework."""
    from pt326_driver.bench.backends.usb1208fs import Usb1208fsBackend

    bus = EmulatedBus()
    box, bench = emulated_box(bus, "01AA0001")
    backend = Usb1208fsBackend(hid_module=bus.module("hidraw"))
    result = run_closed_loop(tmp_path / "run", PROFILE, params_file=PARAMS / "pt326.yaml",
                             bench=Bench("usb1208fs", backend_object=backend))
    assert [m.to_degC for m in result.metrics] == [35.0, 38.0]
    assert box.ain_requests >= result.samples > 40  # every sample through the emulated ADC
    assert max(w.counts for w in box.aout_writes(channel=0)) > 500  # it heated
    assert box.aout_counts[0] == 0  # and ended at 0 V
    temperature = scalar_series(read_messages(result.bag), "/temperature")
    assert temperature.y[-1] == pytest.approx(38.0, abs=1.5)
    assert bench.plant.temperature > 33.0


def usb_backend_from_parameters_or_skip():
    from pt326_driver.bench.backends import usb1208fs

    if not hasattr(usb1208fs, "backend_from_parameters"):
        pytest.skip("the USB backend's PARAMETERS/backend_from_parameters API has not landed")


def test_closed_loop_experiment_backend_usb1208fs_reads_the_usb_parameters_from_the_file(
        tmp_path, monkeypatch, capsys):
    """`closed_loop_experiment --backend usb1208fs --params-file F`: the driver builds the
    backend from its `backend` parameter and F's usb1208fs.* (the serial picks the second of
    two boxes); hidapi's `hidraw` module is the emulated bus."""
    usb_backend_from_parameters_or_skip()
    bus = EmulatedBus()
    other, _ = emulated_box(bus, "01AA0001")
    ours, _ = emulated_box(bus, "01BB0002")
    monkeypatch.setitem(sys.modules, "hidraw", bus.module("hidraw"))
    data = yaml.safe_load((PARAMS / "pt326.yaml").read_text())
    data["/**/driver"]["ros__parameters"]["usb1208fs"] = {"serial_number": "01BB0002",
                                                         "hid_module": "hidraw"}
    params = tmp_path / "bench.yaml"
    params.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    assert experiment_main(["--backend", "usb1208fs", "--params-file", str(params),
                            "--setpoints", "35", "38", "--step-duration", "4",
                            "--output-dir", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "on the usb1208fs bench" in printed and "in real time" in printed
    assert other.aout_writes(channel=0) == [] and other.ain_requests == 0
    assert max(w.counts for w in ours.aout_writes(channel=0)) > 500
    assert ours.aout_counts[0] == 0
    steps = json.loads((out / "metrics.json").read_text())["steps"]
    assert [s["to_degC"] for s in steps] == [35.0, 38.0]


def test_no_daq_is_one_error_line_and_nothing_heated(tmp_path, monkeypatch, capsys):
    usb_backend_from_parameters_or_skip()
    monkeypatch.setitem(sys.modules, "hidraw", EmulatedBus().module("hidraw"))
    monkeypatch.setitem(sys.modules, "hid", EmulatedBus().module("hid"))
    assert experiment_main(["--backend", "usb1208fs", "--setpoints", "35",
                            "--output-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no USB-1208FS found") and "Traceback" not in err


def test_ctrl_c_in_real_time_leaves_the_heater_at_0_v_and_the_run_analysed(tmp_path):
    import signal
    import subprocess

    out = tmp_path / "run"
    exe = Path(sys.executable).with_name("closed_loop_experiment")
    proc = subprocess.Popen([str(exe), "--real-time", "--setpoints", "45", "--step-duration",
                             "600", "--output-dir", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    seen = []
    for line in proc.stdout:  # heating: the controller has its setpoint
        seen.append(line)
        if "setpoint 45.0 degC" in line:
            break
    for line in proc.stdout:  # and the next progress line
        seen.append(line)
        if "/ 600 s" in line:
            break
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    output = "".join(seen) + rest
    assert proc.returncode == 130, output
    assert "interrupted by SIGINT" in output and "heater at 0 V" in output
    msgs = read_messages(out / "bag")
    assert msgs["/applied_command"][-1][1].data == 0.0
    assert json.loads((out / "metrics.json").read_text())["interrupted_by"] == "SIGINT"
