"""The USB-1208FS backend, without hardware: the protocol's bytes and conversions, the
backend against an emulated device (stale reports, timeouts, unplug, several boxes), the
bench tools, the whole graph closing the loop through the emulated DAQ, and the real hidapi
with no device attached."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import uuid
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pt326_driver.bench.backends import usb1208fs_protocol as proto
from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.backends.usb1208fs import Usb1208fsBackend, Usb1208fsConfig
from pt326_driver.bench.backends.usb1208fs_device import Usb1208fsDevice
from pt326_driver.bench.backends.usb1208fs_help import udev_hint, udev_rules_path
from pt326_driver.bench.backends.usb1208fs_hid import available_hid_modules, find_boxes
from pt326_driver.bench.daq_tools import blink_daq_main, list_daq_main

from usb1208fs_emulator import EmulatedBus, EmulatorMisuse, FakeClock

REPO = Path(__file__).resolve().parents[1]
RULES = REPO / "pt326_driver" / "udev" / "70-pt326-usb1208fs.rules"
GROUP_RULES = REPO / "pt326_driver" / "udev" / "70-pt326-usb1208fs-plugdev.rules"
DIFFERENTIAL = [r for r in proto.INPUT_RANGES.values() if not r.single_ended]
SINGLE_ENDED = proto.INPUT_RANGES["single_ended_10v"]


def make_backend(bus, module="hidraw", log=None, clock=None, **config):
    kwargs = {"clock": clock} if clock is not None else {}
    return Usb1208fsBackend(Usb1208fsConfig(**config), hid_module=bus.module(module),
                            log=log, **kwargs)


# ---- analog output: volts -> counts -> bytes ----------------------------------------------------
def test_aout_counts_at_both_ends_and_every_millivolt_between():
    assert proto.aout_counts(0.0) == 0
    assert proto.aout_counts(4.095) == 4095
    assert [proto.aout_counts(k * 0.001) for k in range(4096)] == list(range(4096))
    assert proto.aout_counts(0.0004) == 0 and proto.aout_counts(0.0006) == 1
    assert proto.aout_volts(1234) == pytest.approx(1.234)


@pytest.mark.parametrize("volts,counts", [(-0.5, 0), (-1e9, 0), (4.0955, 4095), (4.2, 4095),
                                          (13.0, 4095)])
def test_aout_counts_are_clamped(volts, counts):
    assert proto.aout_counts(volts) == counts


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_aout_refuses_non_finite_volts(bad):
    with pytest.raises(ValueError, match="finite"):
        proto.aout_counts(bad)


@pytest.mark.parametrize("channel,counts,wire", [
    (0, 0, "14 00 00 00"), (0, 4095, "14 00 f0 ff"), (1, 1234, "14 01 20 4d"),
    (0, 1, "14 00 10 00"), (1, 2048, "14 01 00 80")])
def test_aout_request_left_shifts_the_count(channel, counts, wire):
    assert proto.aout_request(channel, counts) == bytes.fromhex(wire)


@pytest.mark.parametrize("channel,counts", [(2, 0), (-1, 0), (0, 4096), (0, -1), (0, 1.5)])
def test_aout_request_refuses_bad_arguments(channel, counts):
    with pytest.raises(ValueError):
        proto.aout_request(channel, counts)


def test_the_backend_puts_the_encoded_count_on_the_wire_and_the_device_decodes_it():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    backend = make_backend(bus, aout_channel=1)
    backend.open()
    backend.write_output(1.234)
    aout = [data for _, _, data in box.commands if data[0] == 0x14]
    assert aout[-1] == bytes.fromhex("14 01 20 4d")
    assert box.aout_counts == [0, 1234]
    assert box.analog_output_volts(1) == pytest.approx(1.234)
    backend.write_output(99.0)  # clamped, not wrapped
    assert box.aout_counts[1] == 4095


# ---- analog input: requests and reply conversion ----------------------------------------------
def test_ain_requests_for_differential_and_single_ended():
    assert proto.ain_request(0, proto.input_range("differential_10v")) == bytes([0x10, 0, 1])
    assert proto.ain_request(1, proto.input_range("differential_5v")) == bytes([0x10, 1, 2])
    assert proto.ain_request(5, proto.input_range("DIFFERENTIAL_1V")) == bytes([0x10, 5, 7])
    assert proto.ain_request(3, SINGLE_ENDED) == bytes([0x10, 11, 0])  # channel + 8, range 0
    with pytest.raises(ValueError, match="0..7"):
        proto.ain_request(8, SINGLE_ENDED)
    with pytest.raises(ValueError, match="single_ended_10v"):
        proto.input_range("bipolar_10v")


def reply(word: int) -> list[int]:
    return [0x10, word & 0xFF, word >> 8]


@pytest.mark.parametrize("rng", DIFFERENTIAL, ids=lambda r: r.name)
def test_differential_reply_conversion_sign_and_clamping(rng):
    fs = rng.full_scale
    decode = lambda word: proto.decode_ain_reply(reply(word), rng)  # noqa: E731
    assert decode(0x0000).volts == 0.0
    assert decode(0x0010).volts == pytest.approx(fs / 2047)  # +1 count
    assert decode(0xFFF0).volts == pytest.approx(-fs / 2047)  # -1 count: the sign
    assert decode(1000 << 4).volts == pytest.approx(1000 * fs / 2047)
    assert decode((-1000 << 4) & 0xFFFF).volts == pytest.approx(-1000 * fs / 2047)
    top, bottom = decode(0x7FF0), decode(0x8000)
    assert (top.counts, top.volts, top.saturated) == (2047, fs, True)
    assert (bottom.counts, bottom.volts, bottom.saturated) == (-2048, -fs, True)  # clamped
    assert not decode(0x3E80).saturated


def test_single_ended_reply_conversion_with_the_documented_thresholds():
    def decode(word):
        r = proto.decode_ain_reply(reply(word), SINGLE_ENDED)
        return r.counts, r.volts

    assert decode(0x4000) == (0, 0.0)  # 0 V is about 0x4000
    assert decode(0x4000 + (1000 << 3)) == (1000, pytest.approx(1000 * 10 / 2047))
    assert decode(0x4000 - (1000 << 3)) == (-1000, pytest.approx(-1000 * 10 / 2047))
    assert decode(0x7FE0) == (2044, pytest.approx(2044 * 10 / 2047))  # not yet saturated
    assert decode(0x7FE1) == (2047, 10.0)  # > 0x7FE0: +full scale
    assert decode(0x7FF0) == (2047, 10.0)
    for below in (0x7FF1, 0x7FF8, 0x8000, 0xFFFF):  # > 0x7FF0: -full scale
        assert decode(below) == (-2048, -10.0)
    assert decode(0x0000) == (-2048, -10.0)  # clamped to -10 V, not -10.005


@pytest.mark.parametrize("rng", [*DIFFERENTIAL, SINGLE_ENDED], ids=lambda r: r.name)
def test_the_emulated_device_and_the_decoder_agree_across_each_range(rng):
    """Sweep -1.2 FS .. +1.2 FS through the emulated ADC and the backend's decoder."""
    volts_in = [0.0]
    bus = EmulatedBus()
    bus.add_box("01AA0001", analog_input=lambda pin: volts_in[0] if pin == 2 else 0.0)
    backend = make_backend(bus, ain_channel=1 if not rng.single_ended else 2,
                           ain_range=rng.name)
    backend.open()
    fs, lsb = rng.full_scale, rng.full_scale / 2047
    for k in range(-60, 61):
        v = k / 50 * fs
        volts_in[0] = v
        got = backend.read_input()
        expected = min(max(v, -fs), fs)
        assert abs(got - expected) <= lsb * 0.5 + 1e-9 or (
            rng.single_ended and v > 10 - 3 * lsb and got == 10.0), (v, got)
        assert got == 0.0 or math.copysign(1, got) == math.copysign(1, v)


def test_reversed_pair_reads_the_opposite_sign():
    bus = EmulatedBus()
    bus.add_box("01AA0001", analog_input=lambda pin: {0: 3.0, 1: 1.0}.get(pin, 0.0))
    straight = make_backend(bus, ain_channel=0)
    straight.open()
    assert straight.read_input() == pytest.approx(2.0, abs=0.005)
    straight.close()
    reversed_ = make_backend(bus, ain_channel=4)  # CH1 - CH0
    reversed_.open()
    assert reversed_.read_input() == pytest.approx(-2.0, abs=0.005)


def test_replies_padded_or_malformed():
    rng = proto.input_range("differential_10v")
    padded = reply(0x3E80) + [0] * 61
    assert proto.decode_ain_reply(padded, rng).counts == 1000
    with pytest.raises(proto.ProtocolError, match="3"):
        proto.decode_ain_reply([0x10, 0x80], rng)
    with pytest.raises(proto.ProtocolError, match="0x10"):
        proto.decode_ain_reply([0x44, 0, 0], rng)
    # a device whose reports are padded to 64 bytes works end to end
    bus = EmulatedBus()
    bus.add_box("01AA0001", analog_input=lambda pin: 1.0 if pin == 0 else 0.0,
                input_report_size=64)
    backend = make_backend(bus)
    backend.open()
    assert backend.read_input() == pytest.approx(1.0, abs=0.005)


def test_status_and_one_byte_commands_are_padded_for_hidraw():
    assert proto.get_status_request() == bytes([0x44, 0])
    assert proto.blink_led_request() == bytes([0x40, 0])
    status = proto.decode_status_reply([0x44, 0x03, 0x80])
    assert (status.sync_master, status.trigger_rising, status.program_update_mode) == (
        True, True, True)
    bus = EmulatedBus()
    box = bus.add_box("01AA0001", status_word=0x0002)
    raw = bus.module("hidraw").device()
    raw.open_path(box.paths["hidraw"][0])
    assert raw.write(b"\x40") == -1  # what hidraw does to a 1-byte report
    assert box.blinks == 0
    raw.close()
    device = Usb1208fsDevice(find_boxes([bus.module("hidraw")])[0][0])
    device.open()
    device.blink_led()
    status = device.read_status()
    device.close()
    assert box.blinks == 1
    assert status.word == 2 and status.trigger_rising and not status.sync_master


# ---- reply matching, timeouts ------------------------------------------------------------------
def test_stale_reports_are_drained_and_the_reply_is_matched_to_its_command():
    volts = [1.0]
    bus = EmulatedBus()
    box = bus.add_box("01AA0001", analog_input=lambda pin: volts[0] if pin == 0 else 0.0)
    backend = make_backend(bus)
    backend.open()
    # stale reports in the queue: an old AIn reply (-5 V), a status reply, an AOutScan request
    for stale in (reply((-1024 << 4) & 0xFFFF), [0x44, 0, 0], [0x15, 0, 0]):
        box.inject_report(stale)
    volts[0] = 2.0
    assert backend.read_input() == pytest.approx(2.0, abs=0.005)

    # a report of another kind arriving between the command and its reply is skipped
    firmware = box._command

    def chatty(interface, data):
        box.inject_report([0x15, 1, 2])
        box.inject_report([0x44, 0, 0])
        firmware(interface, data)

    box._command = chatty
    volts[0] = -3.0
    assert backend.read_input() == pytest.approx(-3.0, abs=0.005)
    assert int(backend.describe()["discarded_reports"]) == 5


def test_a_lost_reply_times_out_within_the_configured_bound():
    clock = FakeClock()
    bus = EmulatedBus(sleep=clock.sleep)
    box = bus.add_box("01AA0001", analog_input=lambda pin: 1.0 if pin == 0 else 0.0)
    backend = make_backend(bus, clock=clock.monotonic, timeout=0.05)
    backend.open()
    backend.write_output(2.5)
    box.drop_replies(1)
    started = clock.now
    with pytest.raises(BackendError, match=r"did not answer ANALOG_IN .* within 50 ms"):
        backend.read_input()
    waited = clock.now - started
    assert 0.05 <= waited <= 0.06  # it waited the timeout (in emulated time), then gave up
    # state unknown: 0 V written, no more made-up readings until reopened
    assert box.aout_writes()[-1].counts == 0
    with pytest.raises(BackendError, match="not open"):
        backend.read_input()
    backend.open()
    assert backend.read_input() == pytest.approx(1.0, abs=0.005)


def test_a_device_flooding_reports_gives_an_error_not_a_hang():
    clock = FakeClock()  # emulated time never advances on its own: only the cap can end this
    bus = EmulatedBus(sleep=clock.sleep)
    box = bus.add_box("01AA0001")
    backend = make_backend(bus, clock=clock.monotonic)
    backend.open()
    box.spam_report = bytes([0x15, 0, 0])
    with pytest.raises(BackendError, match="keeps sending"):
        backend.read_input()


def test_waiting_never_uses_a_blocking_read_that_could_hang():
    """The emulator raises EmulatorMisuse on a read that would block forever; run a busy
    session (stale reports, timeouts) and make sure that never happened."""
    clock = FakeClock()
    bus = EmulatedBus(sleep=clock.sleep)
    box = bus.add_box("01AA0001", analog_input=lambda pin: 1.0 if pin == 0 else 0.0)
    backend = make_backend(bus, clock=clock.monotonic, timeout=0.01)
    backend.open()
    for k in range(20):
        box.inject_report([0x10, 0, 0])  # a stale 0 V reading
        if k % 5 == 0:
            box.drop_replies(1)
            with pytest.raises(BackendError, match="did not answer"):
                backend.read_input()
            backend.open()
        else:
            assert backend.read_input() == pytest.approx(1.0, abs=0.005)
    # the emulator does catch a read that would block forever
    raw = bus.module("hidraw").device()
    raw.open_path(box.paths["hidraw"][0])
    with pytest.raises(EmulatorMisuse):
        raw.read(64)


# ---- unplug, reconnection, 0 V -------------------------------------------------------------------
def test_open_writes_zero_volts_first_and_close_writes_zero_volts():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    backend = make_backend(bus)
    backend.open()
    assert box.commands[0][2] == bytes.fromhex("14 00 00 00")
    backend.write_output(3.0)
    assert box.aout_counts[0] == 3000
    backend.close()
    assert box.aout_counts[0] == 0 and box.aout_writes()[-1].counts == 0
    backend.close()  # twice is fine
    with pytest.raises(BackendError, match="not open"):
        backend.write_output(1.0)


def test_unplug_mid_run_then_reopen_after_replug_writes_zero_volts_first():
    volts = [0.5]
    bus = EmulatedBus()
    box = bus.add_box("01AA0001", analog_input=lambda pin: volts[0] if pin == 0 else 0.0)
    backend = make_backend(bus)
    backend.open()
    first_path = backend.describe()["path"]
    for k in range(20):
        backend.write_output(0.1 * k)
        assert backend.read_input() == pytest.approx(0.5, abs=0.005)
    box.unplug()
    with pytest.raises(BackendError, match="lost USB-1208FS 01AA0001"):
        backend.read_input()
    with pytest.raises(BackendError, match="not open"):  # no stale value, no crash
        backend.read_input()
    with pytest.raises(BackendError, match="not open"):
        backend.write_output(1.0)
    with pytest.raises(BackendError, match=r"no USB-1208FS found \(09db:0082\)"):
        backend.open()  # the driver's retry while it is still unplugged
    assert "no USB-1208FS found" in backend.describe()["state"]
    box.replug()
    volts[0] = 0.75
    backend.open()
    on_reconnect = [data for conn, _, data in box.commands if conn == box.connection]
    assert on_reconnect[0] == bytes.fromhex("14 00 00 00")  # 0 V before anything else
    assert backend.describe()["path"] != first_path  # re-enumerated
    backend.write_output(2.0)
    assert box.aout_counts[0] == 2000
    assert backend.read_input() == pytest.approx(0.75, abs=0.005)
    backend.close()
    backend.close()


def test_a_failed_write_is_an_error_with_the_heater_sent_to_zero():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    backend = make_backend(bus)
    backend.open()
    backend.write_output(2.0)
    box.fail_writes(1)
    with pytest.raises(BackendError, match="could not send ANALOG_OUT"):
        backend.write_output(2.5)
    assert box.aout_counts[0] == 0  # the backend's follow-up 0 V got through
    box.unplug()
    backend.close()  # closing a dead box does not raise


def test_non_finite_output_is_refused_with_zero_volts_written():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    backend = make_backend(bus)
    backend.open()
    backend.write_output(3.0)
    with pytest.raises(ValueError, match="0 V written"):
        backend.write_output(math.nan)
    assert box.aout_counts[0] == 0


def test_no_permission_gives_the_udev_instructions():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    box.deny_open = True
    with pytest.raises(BackendError) as err:
        make_backend(bus).open()
    assert "sudo cp" in str(err.value) and RULES.name in str(err.value)
    assert box.aout_writes() == []


# ---- several boxes, interfaces, hidapi modules ------------------------------------------------
def three_boxes(bus):
    return {s: bus.add_box(s, analog_input=lambda pin, v=v: v if pin == 0 else 0.0)
            for s, v in (("01AA0001", 1.0), ("01BB0002", 2.0), ("01CC0003", 3.0))}


def test_several_boxes_are_selected_by_serial_number():
    bus = EmulatedBus()
    boxes = three_boxes(bus)
    backend = make_backend(bus, serial_number="01BB0002")
    backend.open()
    assert backend.read_input() == pytest.approx(2.0, abs=0.005)
    backend.write_output(1.5)
    assert boxes["01BB0002"].aout_counts[0] == 1500
    assert boxes["01AA0001"].commands == [] and boxes["01CC0003"].commands == []
    with pytest.raises(BackendError) as absent:
        make_backend(bus, serial_number="01DD0004").open()
    assert "'01DD0004'" in str(absent.value)
    assert all(s in str(absent.value) for s in boxes)
    with pytest.raises(BackendError, match="set usb1208fs.serial_number") as ambiguous:
        make_backend(bus).open()
    assert all(s in str(ambiguous.value) for s in boxes)


def test_other_models_are_ignored():
    bus = EmulatedBus()
    bus.add_box("01EE0005", product_id=0x00A1)  # a USB-1408FS
    with pytest.raises(BackendError, match="no USB-1208FS found"):
        make_backend(bus).open()


@pytest.mark.parametrize("module", ["hidraw", "hid"])
def test_interface_0_is_opened_even_when_enumeration_is_reversed(module):
    bus = EmulatedBus(reverse_order=True)
    box = bus.add_box("01AA0001", analog_input=lambda pin: 1.0 if pin == 0 else 0.0)
    entries = bus.module(module).enumerate(0x09DB, 0x0082)
    assert entries[0]["interface_number"] == 3  # what a list-position pick would get
    backend = make_backend(bus, module)
    backend.open()
    assert [h.interface for h in box._handles] == [0]
    assert backend.describe()["path"] == box.paths[module][0].decode()
    assert backend.read_input() == pytest.approx(1.0, abs=0.005)


def test_the_wrong_interface_would_not_answer():
    """The emulator honours commands on interface 0 only, so the test above can fail."""
    clock = FakeClock()
    bus = EmulatedBus(sleep=clock.sleep)
    bus.add_box("01AA0001")
    boxes, _ = find_boxes([bus.module("hidraw")])
    wrong = dataclasses.replace(boxes[0], path=b"/dev/hidraw3", interface=3)
    device = Usb1208fsDevice(wrong, timeout=0.02, clock=clock.monotonic)
    device.open()
    with pytest.raises(BackendError, match="did not answer"):
        device.read_analog_input(0, proto.input_range("differential_10v"))


def fake_importer(modules):
    def import_module(name):
        if modules.get(name) is None:
            raise ImportError(f"No module named {name!r}")
        return modules[name]
    return import_module


def test_hidraw_is_preferred_and_hid_is_the_fallback():
    bus = EmulatedBus()
    hidraw, hid = bus.module("hidraw"), bus.module("hid")
    both = available_hid_modules("auto", fake_importer({"hidraw": hidraw, "hid": hid}))
    assert [m.name for m in both] == ["hidraw", "hid"]
    only_hid = available_hid_modules("auto", fake_importer({"hid": hid}))
    assert [m.name for m in only_hid] == ["hid"]
    assert [m.name for m in available_hid_modules("hid", fake_importer(
        {"hidraw": hidraw, "hid": hid}))] == ["hid"]
    impostor = type("OtherHidPackage", (), {"Device": object})()  # the ctypes 'hid' package
    notes = []
    with pytest.raises(BackendError, match="pip install hidapi"):
        available_hid_modules("auto", fake_importer({"hid": impostor}), notes)
    assert any("not cython-hidapi" in n for n in notes)


def test_the_backend_logs_which_module_it_used_and_falls_back_when_hidraw_sees_nothing():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    logs = []
    backend = Usb1208fsBackend(hid_module=[bus.module("hidraw"), bus.module("hid")],
                               log=logs.append)
    backend.open()
    assert backend.describe()["hid_module"] == "hidraw"
    assert any("'hidraw'" in line for line in logs)
    backend.close()

    logs.clear()  # hidraw lists nothing (no hidraw nodes): libusb finds the box
    backend = Usb1208fsBackend(hid_module=[bus.module("hidraw", visible=False),
                                           bus.module("hid")], log=logs.append)
    backend.open()
    assert backend.describe()["hid_module"] == "hid"
    assert backend.describe()["path"] == box.paths["hid"][0].decode() == "1-2:1.0"
    assert any("'hid'" in line and "libusb" in line for line in logs)


# ---- interface circuit and configuration -------------------------------------------------------
def test_interface_circuit_parameters_scale_output_and_input():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001", analog_input=lambda pin: 1.5 if pin == 5 else 0.0)
    backend = make_backend(bus, aout_channel=1, ain_channel=5, ain_range="single_ended_10v",
                           output_volts_scale=0.5, signal_offset=-1.0, signal_scale=2.0)
    backend.open()
    assert box.commands[1][2] == bytes([0x10, 13, 0])  # CH5 single-ended: channel byte 13
    backend.write_output(2.0)
    assert box.aout_counts == [0, 1000]  # 2.0 commanded volts -> 1.0 DAQ volts
    assert backend.read_input() == pytest.approx(-1.0 + 2.0 * 1.5, abs=0.01)


@pytest.mark.parametrize("config,match", [
    ({"aout_channel": 2}, "0 or 1"), ({"ain_channel": 9}, "0..7"),
    ({"ain_range": "10v"}, "differential_10v"), ({"signal_scale": 0.0}, "signal_scale"),
    ({"output_volts_scale": -1.0}, "positive"), ({"timeout": 0.0}, "timeout"),
    ({"signal_offset": math.nan}, "finite"), ({"hid_module": "usb"}, "hidraw")])
def test_bad_configuration_is_refused_with_the_reason(config, match):
    with pytest.raises(ValueError, match=match):
        Usb1208fsConfig(**config)


# ---- list_daq / blink_daq -----------------------------------------------------------------------
def test_list_daq_prints_every_box(capsys):
    bus = EmulatedBus(reverse_order=True)
    boxes = three_boxes(bus)
    assert list_daq_main([], hid_module=bus.module("hidraw")) == 0
    out = capsys.readouterr().out
    for serial, box in boxes.items():
        line = next(row for row in out.splitlines() if row.startswith(serial))
        assert box.paths["hidraw"][0].decode() in line and "hidraw" in line
        assert line.split()[1] == "0"
    assert "3 USB-1208FS found" in out
    assert list_daq_main(["--all-interfaces"], hid_module=bus.module("hid")) == 0
    assert sum(row.startswith("01") for row in capsys.readouterr().out.splitlines()) == 12
    assert all(b.commands == [] for b in boxes.values())  # listing opens nothing


def test_list_daq_with_nothing_attached(capsys):
    assert list_daq_main([], hid_module=EmulatedBus().module("hidraw")) == 1
    err = capsys.readouterr().err
    assert "no USB-1208FS found (09db:0082)" in err
    assert "sudo udevadm control --reload-rules && sudo udevadm trigger" in err


@pytest.mark.parametrize("main", [list_daq_main, blink_daq_main])
def test_tools_have_help(main, capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    assert "USB-1208FS" in capsys.readouterr().out


def test_blink_daq_blinks_only_the_chosen_box(capsys):
    bus = EmulatedBus()
    boxes = three_boxes(bus)
    assert blink_daq_main(["--serial", "01CC0003"], hid_module=bus.module("hidraw")) == 0
    assert [b.blinks for b in boxes.values()] == [0, 0, 1]
    assert all(b.aout_writes() == [] for b in boxes.values())  # analog output left alone
    assert "01CC0003" in capsys.readouterr().out
    assert blink_daq_main([], hid_module=bus.module("hidraw")) == 1
    assert "serial" in capsys.readouterr().err
    assert blink_daq_main(["--serial", "nope"], hid_module=bus.module("hidraw")) == 1
    assert "01AA0001" in capsys.readouterr().err
    assert blink_daq_main([], hid_module=EmulatedBus().module("hidraw")) == 1
    assert "no USB-1208FS found" in capsys.readouterr().err


# ---- ROS parameters ------------------------------------------------------------------------------
def test_backend_from_node_declares_read_only_parameters():
    from rclpy.node import Node

    from pt326_driver.bench.backends.usb1208fs import PARAMETERS, backend_from_node
    from pt326_driver.ros.in_process_graph import InProcessGraph

    bus = EmulatedBus()
    three_boxes(bus)

    class Bare(Node):
        def __init__(self, **kwargs):
            super().__init__("driver", **kwargs)

    with InProcessGraph() as graph:
        node = graph.add(Bare, use_sim_time=False, parameters={
            "usb1208fs.serial_number": "01BB0002", "usb1208fs.ain_range": "single_ended_10v",
            "usb1208fs.ain_channel": 3, "usb1208fs.signal_scale": 2.0})
        backend = backend_from_node(node, hid_module=bus.module("hidraw"))
        assert backend.config == Usb1208fsConfig(serial_number="01BB0002", ain_channel=3,
                                                 ain_range="single_ended_10v",
                                                 signal_scale=2.0)
        names = [n for n in node._parameters if n.startswith("usb1208fs.")]
        assert sorted(names) == sorted(PARAMETERS.prefixed("usb1208fs.").names)
        assert all(node.describe_parameter(n).read_only for n in names)
        bad = graph.add(Bare, use_sim_time=False,
                        parameters={"usb1208fs.serial_number": 1234567})  # unquoted digits
        with pytest.raises(ValueError, match="quote it"):
            backend_from_node(bad, hid_module=bus.module("hidraw"))


# ---- the whole graph on the emulated DAQ ---------------------------------------------------------
#: A bench wired unlike the paper's, so the interface-circuit parameters are exercised: a x6.5
#: amplifier (the DAQ puts out half the paper's volts), the measured signal through a
#: divider into AIn = (V + 1) / 2, and other channels.
WIRING = {"aout_channel": 1, "ain_channel": 1, "output_volts_scale": 0.5,
          "signal_offset": -1.0, "signal_scale": 2.0}
STEPS = ((35.0, 60.0), (45.0, 100.0))  # region I, region II (setpoint degC, seconds)


@contextlib.contextmanager
def isolated_graph():
    """An InProcessGraph that other test runs on this machine cannot hear, nor it them.

    They may draw the same random DDS domain; a namespace of our own, with /clock remapped
    into it, keeps their messages out of this graph (and ours out of theirs). Yields the
    graph and ``add(node_class, *args, parameters=, use_sim_time=, **kwargs)``.
    """
    from rclpy.parameter import Parameter

    from pt326_driver.ros.in_process_graph import InProcessGraph

    namespace = f"/usb1208fs_test_{uuid.uuid4().hex[:12]}"
    with InProcessGraph(namespace=namespace) as graph:
        def add(node_class, *args, parameters=None, use_sim_time=True, **kwargs):
            overrides = [Parameter("use_sim_time", value=use_sim_time)]
            overrides += [Parameter(k, value=v) for k, v in (parameters or {}).items()]
            node = node_class(*args, context=graph.context, namespace=namespace,
                              cli_args=["--ros-args", "-r", f"/clock:={namespace}/clock"],
                              parameter_overrides=overrides, **kwargs)
            graph.nodes.append(node)
            graph.executor.add_node(node)
            return node

        yield graph, add


def driver_answered_with(add, backend, volts: float):
    """A real-time driver on ``backend`` (Ts 0.02 s) and a probe that answers every sample
    with ``volts``, as a controller would; (driver, the voltages seen, the statuses seen)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.node_tools import SAMPLE_QOS

    voltages, statuses = [], []
    driver = add(DriverNode, backend=backend, use_sim_time=False,
                 parameters={"sample_time": 0.02})
    probe = add(Node, "controller")
    command = probe.create_publisher(Float64, "actuator_command", SAMPLE_QOS)

    def on_voltage(msg):
        voltages.append(msg.data)
        command.publish(Float64(data=volts))

    probe.create_subscription(Float64, "voltage", on_voltage, SAMPLE_QOS)
    probe.create_subscription(DiagnosticArray, "/diagnostics",
                              lambda m: statuses.extend(m.status), SAMPLE_QOS)
    return driver, voltages, statuses

def run_closed_loop(backend):
    """The graph of the closed-loop experiment, lock-step; returns [(sim time, degC)]."""
    from rclpy.node import Node
    from sensor_msgs.msg import Temperature

    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile import SetpointProfile
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import wait_for_subscribers
    from pt326_driver.ros.node_tools import SAMPLE_QOS

    class TemperatureProbe(Node):
        def __init__(self, **kwargs):
            super().__init__("probe", **kwargs)
            self.samples = []
            self.create_subscription(Temperature, "temperature", self._on, SAMPLE_QOS)

        def _on(self, msg):
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.samples.append((t, msg.temperature))

    profile = SetpointProfile.from_steps([s for s, _ in STEPS], [d for _, d in STEPS])
    with isolated_graph() as (graph, add):
        driver = add(DriverNode, backend=backend, use_sim_time=False,
                     parameters={"lockstep": True, "autostart": False})
        add(CalibrationNode)
        add(ControllerNode)
        add(SetpointProfileNode, profile, parameters={"absolute_time": True})
        probe = add(TemperatureProbe)
        wait_for_subscribers(graph, driver, {"voltage": 1, "temperature": 2, "setpoint": 1,
                                             "actuator_command": 1})
        driver.start()
        assert graph.spin_until(lambda: driver.sim_time >= profile.end - 1e-9, timeout=300), (
            f"the loop stalled at {driver.sim_time:.1f} s")
        samples = driver.samples
    return probe.samples, samples


def settled_errors(samples):
    """Largest |T - setpoint| over the last 20 s of each step."""
    out, start = [], 0.0
    for setpoint, duration in STEPS:
        end = start + duration
        window = [T for t, T in samples if end - 20.0 <= t < end]
        assert len(window) > 150
        out.append(max(abs(T - setpoint) for T in window))
        start = end
    return out


def test_the_graph_closes_the_loop_through_the_emulated_daq_as_with_the_simulated_backend():
    from pt326_driver.bench.backends.simulated import SimulatedBackend
    from pt326_sim.plant import PlantParams, PT326Plant

    class LockstepUsb1208fsBackend(Usb1208fsBackend):
        """The real backend, with the emulated bench's time stepped by the driver."""

        simulated = True

        def __init__(self, plant, **kwargs):
            super().__init__(**kwargs)
            self.plant = plant

        def advance(self, dt):
            self.plant.step(dt)

    # the emulated DAQ does the quantisation (12-bit ADC, 1 mV DAC) on this bench
    plant = PT326Plant(PlantParams(quantize=False), seed=0)
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    signal_pin = 2 * WIRING["ain_channel"]  # pair CH2-CH3, CH3 grounded
    box.analog_input = lambda pin: ((plant.measure() - WIRING["signal_offset"])
                                    / WIRING["signal_scale"]) if pin == signal_pin else 0.0
    box.on_analog_output = lambda ch, volts: (
        plant.set_input(volts / WIRING["output_volts_scale"]) if ch == WIRING["aout_channel"]
        else None)
    backend = LockstepUsb1208fsBackend(plant, config=Usb1208fsConfig(**WIRING),
                                       hid_module=bus.module("hidraw"))
    on_daq, samples = run_closed_loop(backend)
    on_sim, _ = run_closed_loop(SimulatedBackend(PT326Plant(PlantParams(), seed=0)))

    errors_daq, errors_sim = settled_errors(on_daq), settled_errors(on_sim)
    assert max(errors_daq) < 0.5, errors_daq
    assert max(errors_sim) < 0.5, errors_sim
    # the same loop: the two temperature traces stay together all along
    sim = dict((round(t, 1), T) for t, T in on_sim)
    gaps = [abs(T - sim[round(t, 1)]) for t, T in on_daq if round(t, 1) in sim]
    assert len(gaps) > 1500 and max(gaps) < 0.5, max(gaps)
    # the bench's true air temperature is where the loop thinks it is: the circuit mapping
    # (signal_offset/scale, output_volts_scale) is applied the right way round
    assert plant.temperature == pytest.approx(STEPS[-1][0], abs=0.5)
    assert box.ain_requests >= samples  # every sample went through the emulated ADC
    assert box.aout_writes(channel=0) == []  # only the configured output was driven
    assert box.aout_writes()[-1].counts == 0 and box.aout_counts == [0, 0]  # shutdown: 0 V


def test_the_driver_on_this_backend_survives_an_unplug_and_resumes_with_zero_volts_first():
    """Real-time driver (its own timer), a stand-in controller answering each sample with
    1.5 V; the cable is pulled and plugged back."""
    from diagnostic_msgs.msg import DiagnosticStatus


    bus = EmulatedBus()
    box = bus.add_box("01AA0001", analog_input=lambda pin: 2.0 if pin == 0 else 0.0)
    backend = Usb1208fsBackend(hid_module=bus.module("hidraw"))
    with isolated_graph() as (graph, add):
        _, voltages, statuses = driver_answered_with(add, backend, 1.5)
        assert graph.spin_until(lambda: box.aout_counts[0] == 1500 and len(voltages) > 10, 20)
        assert voltages[-1] == pytest.approx(2.0, abs=0.005)

        box.unplug()
        assert graph.spin_until(lambda: any(
            s.level == DiagnosticStatus.ERROR and "USB-1208FS" in s.message
            for s in statuses), 20), [s.message for s in statuses]
        silent_from = len(voltages)
        graph.spin_for(0.5)  # unplugged: the driver publishes nothing (no made-up samples)
        assert len(voltages) == silent_from

        box.replug()
        assert graph.spin_until(lambda: len(voltages) > silent_from + 10, 20)
        after = box.aout_writes(connection=box.connection)
        assert after[0].counts == 0  # 0 V first on the new connection, then the command
        assert after[-1].counts == 1500 and voltages[-1] == pytest.approx(2.0, abs=0.005)
    assert box.aout_counts[0] == 0  # shutdown


# ---- the real hidapi, no device attached ---------------------------------------------------------
def real_hidapi_or_skip():
    try:
        modules = available_hid_modules("auto")
    except BackendError as exc:
        pytest.skip(f"hidapi cannot be imported: {exc}")
    boxes, entries = find_boxes(modules)
    if entries:
        pytest.skip("a real USB-1208FS is attached")
    return modules


def test_real_hidapi_without_a_device_lists_nothing_and_fails_clearly(capsys):
    modules = real_hidapi_or_skip()
    assert modules[0].name == "hidraw"  # the wheel ships both; hidraw comes first
    assert list_daq_main([]) == 1
    err = capsys.readouterr().err
    assert "no USB-1208FS found (09db:0082)" in err
    with pytest.raises(BackendError) as failure:
        Usb1208fsBackend().open()
    message = str(failure.value)
    assert "09db:0082" in message
    command = (f"sudo cp {udev_rules_path()} /etc/udev/rules.d/ && sudo udevadm control "
               "--reload-rules && sudo udevadm trigger")
    assert command in message and Path(udev_rules_path()) == RULES and RULES.is_file()
    assert blink_daq_main([]) == 1


def test_real_hidapi_driver_start_without_a_device_fails_with_the_message():
    real_hidapi_or_skip()
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph

    with InProcessGraph() as graph:
        with pytest.raises(BackendError, match=r"no USB-1208FS found \(09db:0082\)"):
            graph.add(DriverNode, use_sim_time=False, parameters={"backend": "usb1208fs"})


def test_real_hidapi_driver_main_prints_one_line_not_a_traceback(capsys):
    real_hidapi_or_skip()
    from pt326_driver.bench.driver_node import main

    assert main(["driver", "--ros-args", "-p", "backend:=usb1208fs"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no USB-1208FS found (09db:0082)")
    assert "Traceback" not in err and "udevadm trigger" in err


@pytest.mark.parametrize("path,grant", [
    (RULES, 'TAG+="uaccess"'), (GROUP_RULES, 'GROUP="plugdev", MODE="0660"')])
def test_udev_rules_cover_hidraw_and_libusb_in_lowercase(path, grant):
    """The seat rule (uaccess) and the one for ssh or a service (plugdev group)."""
    rules = [line for line in path.read_text().splitlines()
             if line.strip() and not line.startswith("#")]
    assert len(rules) == 2
    assert any(r.startswith('KERNEL=="hidraw*"') for r in rules)
    assert any(r.startswith('SUBSYSTEM=="usb"') for r in rules)
    for r in rules:
        assert 'ATTRS{idVendor}=="09db"' in r and 'ATTRS{idProduct}=="0082"' in r
        assert r.endswith(grant)
    assert path.name in (REPO / "pt326_driver" / "setup.py").read_text()  # installed
    assert Path(udev_rules_path(path.name)) == path
    assert path.name in udev_hint()  # the errors name both
