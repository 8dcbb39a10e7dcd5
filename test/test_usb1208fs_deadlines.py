"""I/O deadlines on the USB-1208FS: a box that is plugged but hung (a write or a read that does
not return) must not hold the driver, and the heater must go to 0 V as soon as anything can
reach the box. Against the emulated device, which blocks in real time as the kernel does
(``usb1208fs_emulator``: hang_writes, hang_reads, firmware_dead, port_reset); also the worker,
the USB port reset through usbfs, and the parameter schema."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.backends.io_worker import DeadlineMissed, IoWorker
from pt326_driver.bench.backends.usb1208fs import (
    PARAMETERS,
    Usb1208fsBackend,
    Usb1208fsConfig,
    backend_from_parameters,
)
from pt326_driver.bench.backends.usb_reset import (
    USBDEVFS_RESET,
    reset_usb_device,
    usb_device_node,
)

from usb1208fs_emulator import EmulatedBus

#: Short deadlines, so a test spends its time in the stalls, not in the waits.
FAST = {"timeout": 0.05, "io_deadline": 0.2}


def wait_until(condition, timeout: float) -> bool:
    """Poll ``condition`` for up to ``timeout`` s (a bounded wait, not a timing assertion)."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


#: The box of the test running (its serial names the backend's threads).
SERIAL = ["01HU0000"]


def usb_threads() -> list[threading.Thread]:
    """The threads of this test's box: its workers and USB resets."""
    return [t for t in threading.enumerate()
            if t.name.startswith("usb1208fs") and t.name.endswith(SERIAL[0])]


def hung_bench(kernel_timeout: float, reset: bool, **config):
    """A box reading 1.0 V, its backend (open, heater at 1.5 V)."""
    SERIAL[0] = f"01HU{int(SERIAL[0][4:]) + 1:04d}"
    bus = EmulatedBus(kernel_timeout=kernel_timeout)
    box = bus.add_box(SERIAL[0], analog_input=lambda pin: 1.0 if pin == 0 else 0.0)
    backend = Usb1208fsBackend(Usb1208fsConfig(**{**FAST, **config}),
                               hid_module=bus.module("hidraw"),
                               usb_reset=(lambda b: bus.port_reset(b.path)) if reset else None,
                               log=lambda line: None)
    backend.open()
    backend.write_output(1.5)
    assert box.aout_counts[0] == 1500
    return bus, box, backend


# ---- the worker ----------------------------------------------------------------------------------
def test_the_worker_returns_results_and_errors_and_gives_up_a_call_that_misses_its_deadline():
    worker = IoWorker("usb1208fs test worker")
    assert worker.call(lambda: 42, 1.0, "answering") == 42
    with pytest.raises(ZeroDivisionError):
        worker.call(lambda: 1 / 0, 1.0, "dividing")
    stuck, cleaned = threading.Event(), []
    with pytest.raises(DeadlineMissed, match="writing did not complete within 50 ms"):
        worker.call(stuck.wait, 0.05, "writing")
    assert worker.abandoned and worker.stuck_in == "writing"
    with pytest.raises(DeadlineMissed, match="given up"):  # takes nothing more
        worker.call(lambda: 1, 1.0, "again")
    worker.finish(lambda: cleaned.append("closed"))
    assert cleaned == [] and worker.alive  # the clean-up waits for the stuck call
    stuck.set()
    assert worker.join(5.0) and cleaned == ["closed"]


# ---- the backend on a hung box -------------------------------------------------------------------
def test_a_write_that_hangs_is_given_up_at_the_deadline_and_zero_volts_follow_when_it_returns():
    bus, box, backend = hung_bench(kernel_timeout=1.5, reset=False)
    box.hang_writes(1)
    with pytest.raises(BackendError, match="is hung: sending ANALOG_OUT .* within 200 ms"):
        backend.write_output(3.0)  # the deadline, not the kernel's 1.5 s, ended this
    # a hung box holds its last value: nothing on the host can change that while it is hung
    assert box.aout_counts[0] == 1500
    assert backend.describe()["output_daq_V"] == "unknown (box hung)"
    with pytest.raises(BackendError, match="not open"):
        backend.read_input()  # no made-up sample
    with pytest.raises(BackendError, match="still stuck in the kernel"):
        backend.open()  # no second handle queued behind the stuck transfer
    # the kernel ends the stuck write: its worker writes 0 V, closes the handle, ends
    assert wait_until(lambda: not usb_threads(), 10.0), usb_threads()
    assert box.aout_counts[0] == 0 and box._handles == []
    backend.open()
    assert box.aout_writes()[-1].counts == 0
    assert backend.read_input() == pytest.approx(1.0, abs=0.005)
    backend.close()


def test_a_stall_that_ends_late_still_ends_with_zero_volts():
    """The stuck write completes after all (its 3 V reach the DAC late); 0 V follows it."""
    bus, box, backend = hung_bench(kernel_timeout=30.0, reset=False)
    box.hang_writes(1)
    with pytest.raises(BackendError, match="is hung"):
        backend.write_output(3.0)
    box.release()
    assert wait_until(lambda: not usb_threads(), 10.0)
    assert [w.counts for w in box.aout_writes()][-2:] == [3000, 0]
    assert box.aout_counts[0] == 0


def test_a_read_that_hangs_past_its_timeout_is_given_up_at_the_deadline():
    bus, box, backend = hung_bench(kernel_timeout=1.0, reset=False)
    box.hang_reads(1)
    with pytest.raises(BackendError, match="is hung: ANALOG_IN .* and its reply"):
        backend.read_input()
    assert wait_until(lambda: not usb_threads(), 10.0)
    assert box.aout_counts[0] == 0  # written by the worker once the read returned
    backend.open()
    assert backend.read_input() == pytest.approx(1.0, abs=0.005)
    backend.close()


def test_a_box_hung_until_reset_has_its_usb_port_reset_and_reopens_with_zero_volts_first():
    bus, box, backend = hung_bench(kernel_timeout=60.0, reset=True)  # it would hang a minute
    box.hang_writes(1000)
    with pytest.raises(BackendError, match="is hung"):
        backend.write_output(3.0)
    # the reset cancels the stuck transfer: the worker and the reset end long before 60 s
    assert wait_until(lambda: box.port_resets == 1 and not usb_threads(), 10.0)
    assert "reset" in backend.describe()["last_usb_reset"]
    backend.open()
    assert [w.counts for w in box.aout_writes(connection=box.connection)] == [0]
    assert box.aout_counts[0] == 0
    backend.write_output(2.0)
    assert box.aout_counts[0] == 2000
    backend.close()
    assert box.aout_counts[0] == 0


def test_a_dead_firmware_keeps_the_backend_faulted_with_its_threads_bounded_until_power_returns():
    """The residual risk: a box whose firmware has stopped takes no command, reset or not.
    The backend keeps refusing (never claims it is open), and does not pile up threads."""
    bus, box, backend = hung_bench(kernel_timeout=0.3, reset=True)
    box.firmware_dead = True
    with pytest.raises(BackendError, match="is hung"):
        backend.write_output(3.0)
    most = 0
    for _ in range(15):
        with pytest.raises(BackendError):
            backend.open()
        most = max(most, len(usb_threads()))
        time.sleep(0.05)
    assert not backend.is_open and most <= 3, most
    assert box.aout_counts[0] == 1500  # what the dead box holds: see docs/hardware.md
    box.replug()  # power-cycled: the DAC is at 0 V at power-on
    assert wait_until(lambda: not usb_threads(), 10.0)
    backend.open()
    assert box.aout_writes(connection=box.connection)[0].counts == 0
    backend.close()


def test_close_returns_even_when_the_box_hangs():
    bus, box, backend = hung_bench(kernel_timeout=1.0, reset=False)
    box.hang_writes(1)
    backend.close()  # 0 V attempted within the deadline, then the handle is given up
    assert wait_until(lambda: not usb_threads(), 10.0)
    assert box.aout_counts[0] == 0 and box._handles == []


# ---- USB port reset ------------------------------------------------------------------------------
def fake_sysfs(root: Path) -> Path:
    usb = root / "devices" / "pci0000:00" / "usb1" / "1-2"
    intf = usb / "1-2:1.0" / "0003:09DB:0082.0001"
    intf.mkdir(parents=True)
    (usb / "busnum").write_text("1\n")
    (usb / "devnum").write_text("7\n")
    (root / "class" / "hidraw" / "hidraw3").mkdir(parents=True)
    (root / "class" / "hidraw" / "hidraw3" / "device").symlink_to(intf)
    (root / "bus" / "usb" / "devices").mkdir(parents=True)
    (root / "bus" / "usb" / "devices" / "1-2").symlink_to(usb)
    return root


def test_the_usbfs_node_is_found_from_hidraw_and_libusb_paths_and_reset_by_ioctl(tmp_path):
    sysfs = str(fake_sysfs(tmp_path / "sys"))
    assert usb_device_node(b"/dev/hidraw3", sysfs) == "/dev/bus/usb/001/007"
    assert usb_device_node(b"1-2:1.0", sysfs) == "/dev/bus/usb/001/007"
    with pytest.raises(OSError, match="no USB device"):
        usb_device_node(b"/dev/hidraw9", sysfs)
    node_file = tmp_path / "node"
    node_file.write_bytes(b"")
    calls = []
    done = reset_usb_device(b"1-2:1.0", sysfs,
                            ioctl=lambda fd, request, arg: calls.append((request, arg)),
                            open_node=lambda node, flags: calls.append(node) or os.open(
                                node_file, flags))
    assert done == "/dev/bus/usb/001/007"
    assert calls == ["/dev/bus/usb/001/007", (USBDEVFS_RESET, 0)]


@pytest.mark.parametrize("module,mode,resets", [
    ("hid", "libusb", 1), ("hidraw", "libusb", 0), ("hidraw", "always", 1), ("hid", "never", 0)])
def test_open_resets_the_usb_port_on_the_libusb_path(module, mode, resets):
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    logs = []
    backend = Usb1208fsBackend(Usb1208fsConfig(reset_on_open=mode),
                               hid_module=bus.module(module), log=logs.append,
                               usb_reset=lambda b: bus.port_reset(b.path))
    backend.open()
    assert box.port_resets == resets
    assert [w.counts for w in box.aout_writes(connection=box.connection)] == [0]
    assert any("before opening" in line for line in logs) == bool(resets)
    backend.close()


def test_a_reset_that_is_not_permitted_opens_without_it():
    bus = EmulatedBus()
    box = bus.add_box("01AA0001")
    logs = []

    def refuse(box_info):
        raise PermissionError(13, "Permission denied", "/dev/bus/usb/001/007")

    backend = Usb1208fsBackend(hid_module=bus.module("hid"), log=logs.append, usb_reset=refuse)
    backend.open()
    assert backend.is_open and box.aout_counts[0] == 0
    assert any("could not reset" in line and "Permission denied" in line for line in logs)
    backend.close()


# ---- parameters ----------------------------------------------------------------------------------
def test_the_parameter_schema_builds_the_config_and_the_backend_without_a_node():
    assert "serial_number" in PARAMETERS and not any(n.startswith("usb1208fs.")
                                                     for n in PARAMETERS.names)
    assert all(p.read_only for p in PARAMETERS)
    assert PARAMETERS.prefixed("usb1208fs.").names[0] == "usb1208fs.serial_number"
    assert Usb1208fsConfig.from_parameters({}) == Usb1208fsConfig()
    assert set(PARAMETERS.defaults()) == set(Usb1208fsConfig.__dataclass_fields__)
    bus = EmulatedBus()
    bus.add_box("01AA0001")
    bus.add_box("01BB0002", analog_input=lambda pin: 2.0 if pin == 0 else 0.0)
    lines = []
    backend = backend_from_parameters({"serial_number": "01BB0002", "io_deadline": 0.3},
                                      log=lines.append, hid_module=bus.module("hidraw"))
    assert backend.config.io_deadline == 0.3 and any("hidraw" in line for line in lines)
    backend.open()
    assert backend.read_input() == pytest.approx(2.0, abs=0.005)
    backend.close()


@pytest.mark.parametrize("values,match", [
    ({"io_deadline": 0.1}, "more than usb1208fs.timeout"), ({"serial_number": 1234}, "quote"),
    ({"ain_range": "10v"}, "differential_10v"), ({"reset_on_open": "sometimes"}, "libusb"),
    ({"timeout": 0.0}, "timeout"), ({"usb1208fs.timeout": 0.1}, "unknown")])
def test_bad_parameters_are_refused_with_the_reason(values, match):
    with pytest.raises(ValueError, match=match):
        backend_from_parameters(values, hid_module=EmulatedBus().module("hidraw"))


# ---- through the driver node ---------------------------------------------------------------------
def run_driver_through_a_hang(backend, box, hang, slow_recovery=True):
    """Real-time driver (Ts 0.02 s), a stand-in controller answering every sample with 1.5 V;
    ``hang()`` hangs the box mid-run. Returns what the test needs to look at. With
    ``slow_recovery`` the box stays hung for seconds, long enough for the diagnostics (once a
    second) to report it."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from test_usb1208fs import driver_answered_with, isolated_graph


    seen = {}
    with isolated_graph() as (graph, add):
        driver, voltages, statuses = driver_answered_with(add, backend, 1.5)
        assert graph.spin_until(lambda: box.aout_counts[0] == 1500 and len(voltages) > 10, 20)
        before = len(box.aout_log)
        hang()
        # the fault path, through the deadline (well before the emulated kernel gives up)
        assert graph.spin_until(lambda: driver.loop.fault is not None, 2.0), "no fault"
        seen["fault"] = driver.loop.fault
        seen["silent_from"] = len(voltages)
        if slow_recovery:  # the node keeps running: diagnostics say ERROR and name the hang
            assert graph.spin_until(lambda: any(
                s.level == DiagnosticStatus.ERROR and "hung" in s.message for s in statuses), 5)
        # heater off, then sampling resumes from 0 V
        assert graph.spin_until(lambda: box.aout_counts[0] == 0, 15), box.aout_counts
        assert graph.spin_until(lambda: len(voltages) > seen["silent_from"] + 10, 20)
        seen["after"] = [w.counts for w in box.aout_log[before:]]
        assert box.aout_counts[0] == 1500
    seen["final"] = box.aout_counts[0]
    return seen


@pytest.mark.parametrize("where", ["write", "read"])
def test_the_driver_on_a_box_hung_in_a_write_or_read_faults_and_resumes_with_zero_volts_first(
        where):
    bus = EmulatedBus(kernel_timeout=3.0)
    box = bus.add_box("01AA0001", analog_input=lambda pin: 2.0 if pin == 0 else 0.0)
    backend = Usb1208fsBackend(Usb1208fsConfig(**FAST, reset_on_hang=False),
                               hid_module=bus.module("hidraw"))
    seen = run_driver_through_a_hang(
        backend, box, lambda: box.hang_writes(1) if where == "write" else box.hang_reads(1))
    assert "is hung" in seen["fault"], seen["fault"]
    after = seen["after"]
    assert 0 in after and 1500 in after[after.index(0):], after  # 0 V first, then the command
    assert seen["final"] == 0  # shutdown


def test_the_driver_on_a_box_hung_until_reset_resets_it_and_resumes_with_zero_volts_first():
    bus = EmulatedBus(kernel_timeout=60.0)
    box = bus.add_box("01AA0001", analog_input=lambda pin: 2.0 if pin == 0 else 0.0)
    backend = Usb1208fsBackend(Usb1208fsConfig(**FAST), hid_module=bus.module("hidraw"),
                               usb_reset=lambda b: bus.port_reset(b.path))
    connection = box.connection
    seen = run_driver_through_a_hang(backend, box, lambda: box.hang_writes(1000),
                                     slow_recovery=False)  # the reset ends it at once
    assert "is hung" in seen["fault"] and box.port_resets == 1
    assert box.connection == connection + 1
    assert box.aout_writes(connection=box.connection)[0].counts == 0
    assert seen["final"] == 0
