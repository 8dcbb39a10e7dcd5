"""`commission` in real time: the whole commissioning through the USB backend on the
device emulator (test/usb1208fs_emulator.py) wired to a simulated PT326 that lives on a fake
clock, the same clock the bench is paced on; Ctrl-C and an unplugged DAQ in the middle of a
verification run; the pacing itself (deadlines, missed ones counted)."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig
from pt326_driver.ros.params_files import node_values
from pt326_identification.commissioning import commission
from pt326_identification.commissioning.pacing import Clock, PacedBench
from pt326_sim.plant import PlantParams, PT326Plant
from pt326_sim.plant_file import read_plant_file
from pt326_sim.units import named_unit

from conftest import PARAMS
from usb1208fs_emulator import EmulatedBus

SERIAL = "01CC0003"
#: fake seconds per real second at most: the computing process gets real time to work while
#: the bench holds (its holds then last longer in fake time than on a real bench)
SPEED = 100.0


class FakeClock:
    """Fake time for the bench's pacing; ``hooks`` run at each sleep (where a Ctrl-C lands)."""

    def __init__(self) -> None:
        self.now = 1000.0
        self.hooks = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(0.0, seconds)
        for hook in list(self.hooks):
            hook()
        time.sleep(max(0.0, seconds) / SPEED)

    def clock(self) -> Clock:
        return Clock(self.monotonic, self.sleep)


class FakeClockPlant:
    """A simulated PT326 behind the emulated DAQ's pins, advanced by the fake clock; notes
    the fake time of every reading of its sensor."""

    def __init__(self, clock: FakeClock, unit: PlantParams | None = None) -> None:
        self.clock = clock
        self.plant = PT326Plant(replace(unit or PlantParams(), quantize=False), seed=4)
        self._t = clock.now
        self.read_at = []

    def _catch_up(self) -> None:
        if self.clock.now > self._t:
            self.plant.step(self.clock.now - self._t)
            self._t = self.clock.now

    def pin(self, pin: int) -> float:
        if pin != 0:  # pair CH0-CH1: CH1 grounded
            return 0.0
        self._catch_up()
        self.read_at.append(self.clock.now)
        return self.plant.measure()

    def output(self, channel: int, volts: float) -> None:
        if channel == 0:
            self._catch_up()
            self.plant.set_input(volts)


@pytest.fixture
def rig(tmp_path, monkeypatch):
    return make_rig(tmp_path, monkeypatch)


def make_rig(tmp_path, monkeypatch, unit: PlantParams | None = None):
    """An emulated USB-1208FS on a PT326 (``unit``: the paper's) on a fake clock, and a
    params file that picks it."""
    clock = FakeClock()
    plant = FakeClockPlant(clock, unit)
    bus = EmulatedBus()
    box = bus.add_box(SERIAL, analog_input=plant.pin)
    box.on_analog_output = plant.output
    monkeypatch.setitem(sys.modules, "hidraw", bus.module("hidraw"))
    data = yaml.safe_load((PARAMS / "pt326.yaml").read_text())
    driver = data["/**/driver"]["ros__parameters"]
    driver["backend"] = "usb1208fs"
    # io_deadline: a call's real seconds before the box is given up as hung; the fake clock
    # runs the bench at up to ~1000 samples a real second, so on a loaded test machine a
    # call's thread hand-off can take longer than the real bench's 0.5 s
    driver["usb1208fs"] = {"serial_number": SERIAL, "hid_module": "hidraw", "io_deadline": 5.0}
    params = tmp_path / "bench.yaml"
    params.write_text(yaml.safe_dump(data))
    return clock, plant, box, params


def _commission(tmp_path, clock, params, *extra):
    return commission.main(["--params-file", str(params), "--output-dir",
                            str(tmp_path / "c"), *extra], clock=clock.clock())


def _rows(tmp_path):
    return list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]


def _interrupt_in_verification_run(monkeypatch, clock, after_samples, action):
    """``action()`` at the ``after_samples``-th sleep of the new parameters' run."""
    original = commission.Bench.closed_loop_options

    def options(self, what, profile=None):
        if "new parameters" in what:
            count = [0]

            def hook():
                count[0] += 1
                if count[0] == after_samples:
                    clock.hooks.remove(hook)
                    action()
            clock.hooks.append(hook)
        return original(self, what, profile)
    monkeypatch.setattr(commission.Bench, "closed_loop_options", options)


def test_a_whole_commissioning_through_the_usb_backend_on_the_emulated_daq(
        tmp_path, monkeypatch, capsys):
    """On a unit that is not the paper's (the third plant: 22 degC room, hole 2, 30 deg),
    its hole and throttle told for the twin."""
    unit = named_unit("third").params
    clock, plant, box, params = make_rig(tmp_path, monkeypatch, unit)
    start = clock.now
    assert _commission(tmp_path, clock, params, "--sensor-position", "2",
                       "--throttle", "30") == 0
    printed = capsys.readouterr().out
    assert "0 missed deadline(s)" in printed
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "commissioned"
    bench = report["bench"]
    assert bench["backend"] == "usb1208fs" and bench["real_time"]
    assert bench["daq"]["serial"] == SERIAL
    assert bench["pacing"]["missed_deadlines"] == 0 and bench["pacing"]["missed_samples"] == 0
    # every sample through the emulated ADC, each at its deadline: one reading per 0.1 s of
    # the fake clock from the opening's own reading to the last sample (the one after the
    # last answer, never recorded)
    read = np.array(plant.read_at)
    assert np.allclose(np.diff(read), 0.1, atol=1e-6)
    rows = _rows(tmp_path)
    assert len(rows) == bench["pacing"]["samples"] - 1 == len(read) - 2
    assert np.allclose([float(r[0]) for r in rows], read[1:-1] - read[0], atol=1e-6)
    assert plant.plant.time == pytest.approx(clock.now - start, abs=1e-6)
    # it heated (to the experiment's 4 V) and ended at 0 V on the DAQ
    assert max(w.counts for w in box.aout_writes(channel=0)) >= 3900
    assert box.aout_writes(channel=0)[-1].counts == 0 and box.aout_counts[0] == 0
    # the verification ran on the DAQ in closed loop: the setpoints reached on the plant
    ver = report["phases"]["verification"]
    kept = ver["runs"][ver["kept"]]
    assert [round(m["to_degC"]) for m in kept["measured"]] == [35, 45, 55, 45, 35]
    assert kept["measured_score"] < 1.5
    assert report["bench_time"]["verification_s"] < 600
    # the twin holds the unit's steady state (measured through the emulated 12-bit ADC)
    twin = read_plant_file(tmp_path / "c" / "twin.yaml")
    assert (twin.sensor_position, twin.throttle_deg) == (2, 30.0)
    a, b = PT326Plant(unit, seed=None), PT326Plant(twin, seed=None)
    for u in (0.0, 1.0, 2.0, 3.0):
        assert b.steady_state_temperature(u) == pytest.approx(a.steady_state_temperature(u),
                                                              abs=0.3)
    # the deployed file names the bench commissioned, its DAQ as the user had it
    text = (tmp_path / "c" / "params.yaml").read_text()
    assert "bench.launch.py params_file:=this backend:=usb1208fs" in text
    deployed = yaml.safe_load(text)
    driver = node_values(deployed, "driver")
    assert driver["backend"] == "usb1208fs" and driver["usb1208fs.serial_number"] == SERIAL


def test_ctrl_c_in_a_verification_run_on_the_daq(tmp_path, rig, monkeypatch, capsys):
    clock, plant, box, params = rig

    def ctrl_c():
        raise KeyboardInterrupt
    _interrupt_in_verification_run(monkeypatch, clock, 300, ctrl_c)
    assert _commission(tmp_path, clock, params) == 130
    out = capsys.readouterr().out
    assert "interrupted (Ctrl-C) during the new parameters' verification run" in out
    assert "heater at 0 V" in out
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "interrupted"
    stopped = report["stopped"]
    assert "verification" in stopped["phase"] and stopped["heater_off_confirmed"]
    assert stopped["during"] == "the new parameters' verification run"
    # the heater's last write on the DAQ: 0 V
    assert box.aout_writes(channel=0)[-1].counts == 0 and box.aout_counts[0] == 0
    # the partial run is in the record: ~300 samples of closed loop after the rest at 0 V
    rows = _rows(tmp_path)
    assert len(rows) == stopped["samples_recorded"]
    began = next(m["t_s"] for m in report["timeline"]
                 if m["activity"] == "the new parameters' verification run")
    in_run = [r for r in rows if float(r[0]) >= began - 1e-6]
    assert len(in_run) == 299  # answered before the Ctrl-C, in the 300th sample's wait
    assert max(float(r[1]) for r in in_run) > 1.0  # closed loop: it heated
    assert (tmp_path / "c" / "report.html").exists()
    assert not (tmp_path / "c" / "params.yaml").exists()  # nothing deployed


def test_the_daq_unplugged_in_a_verification_run(tmp_path, rig, monkeypatch, capsys):
    clock, plant, box, params = rig
    _interrupt_in_verification_run(monkeypatch, clock, 200, box.unplug)
    assert _commission(tmp_path, clock, params) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: commission stopped in phase "
                                                         "[6/8 verification]")
    assert "the bench stopped answering" in err and "USB-1208FS" in err
    assert "switch the heater off at the bench" in err  # an unplugged box cannot confirm 0 V
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "fault" and not report["stopped"]["heater_off_confirmed"]
    assert report["stopped"]["during"] == "the new parameters' verification run"
    assert box.aout_counts[0] == 0  # the box lost power; nothing written after the unplug
    assert {w.connection for w in box.aout_writes()} == {1}
    rows = _rows(tmp_path)
    assert len(rows) == report["stopped"]["samples_recorded"]
    assert float(rows[-1][1]) > 0  # the partial run's samples, up to the unplug


def test_no_daq_is_one_error_line_and_nothing_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "hidraw", EmulatedBus().module("hidraw"))
    monkeypatch.setitem(sys.modules, "hid", EmulatedBus().module("hid"))
    assert commission.main(["--backend", "usb1208fs", "--output-dir",
                            str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no USB-1208FS found") and len(err.splitlines()) == 1
    assert not (tmp_path / "c").exists()


def test_simulated_bench_options_are_refused_on_the_daq(tmp_path, rig, capsys):
    clock, plant, box, params = rig
    assert _commission(tmp_path, clock, params, "--seed", "3") == 2
    assert "--seed is for the simulated bench only" in capsys.readouterr().err
    assert box.aout_writes() == []


def test_pacing_counts_missed_deadlines_and_moves_on(tmp_path):
    """A sample taken 0.23 s late: 2 missed deadlines (as the driver counts them), the grid
    moves on by two periods (no burst), and the simulated plant was advanced over them."""
    clock = FakeClock()
    backend = SimulatedBackend(PT326Plant(PlantParams(), seed=1))
    paced = PacedBench(backend, HeaterInterlock(InterlockConfig()), 0.1, clock.clock())
    paced.open()
    stamps = []
    paced.begin()
    for k in range(20):
        if k == 10:
            clock.now += 0.33  # the machine stalled: the next sample comes 0.23 s late
        paced.answer(1.0)
        stamps.append(paced.answered_at)
    assert paced.missed_deadlines == 2 == paced.loop.missed_deadlines
    assert paced.max_late_s == pytest.approx(0.23, abs=1e-9)
    gaps = np.round(np.diff(stamps), 6)
    assert sorted(set(gaps)) == [0.1, 0.3] and list(gaps).count(0.3) == 1
    assert stamps[0] == pytest.approx(0.1)  # the first sample a period after the opening
    assert backend.plant.time == pytest.approx(paced.time_of(paced.sample_deadline), abs=1e-6)
    assert paced.shutdown()[0] and backend.plant.command == 0.0


def test_a_real_ctrl_c_in_real_time_on_the_simulated_bench(tmp_path):
    """SIGINT to `commission --real-time` (the command and its computing process, as a
    terminal signals the group) during the experiment: exit 130, no traceback, the heater
    at 0 V, the record and commission.json kept."""
    out = tmp_path / "c"
    exe = Path(sys.executable).with_name("commission")
    proc = subprocess.Popen([str(exe), "--real-time", "--output-dir", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    seen = []
    for line in proc.stdout:  # stage 1 is heating, and its next progress line
        seen.append(line)
        if seen[-2:-1] and "stage 1:" in seen[-2]:
            break
    os.killpg(proc.pid, signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    output = "".join(seen) + rest
    assert proc.returncode == 130, output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output
    assert "interrupted (Ctrl-C) during the experiment's stage 1: heater at 0 V" in output
    report = json.loads((out / "commission.json").read_text())
    assert report["status"] == "interrupted" and report["stopped"]["heater_off_confirmed"]
    rows = list(csv.reader((out / "experiment.csv").open()))[1:]
    assert len(rows) >= 50 and float(rows[-1][1]) > 0  # 5 s at rest, then heating
