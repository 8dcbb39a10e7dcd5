"""The real bench: a Measurement Computing USB-1208FS over USB HID, through ``hidapi``.

Its parts, one concern each (none imports rclpy):

* :mod:`.usb1208fs_protocol`: the bytes (pure);
* :mod:`.usb1208fs_hid`: which hidapi module, enumeration, which box;
* :mod:`.usb1208fs_device`: one open box, every call within a deadline
  (:mod:`.io_worker`), replies matched to commands;
* :mod:`.usb_reset`: a USB port reset of a box (usbfs ioctl);
* :mod:`.usb1208fs_help`: the udev rules and the hints in the errors;
* this module: the parameters (:data:`PARAMETERS`, :class:`Usb1208fsConfig`) and the
  driver's backend (:class:`Usb1208fsBackend`), built with :func:`backend_from_parameters`
  (no node) or :func:`backend_from_node`.

Safety
    ``open()`` writes 0 V before anything else (then reads one sample to prove the box
    answers); ``close()`` writes 0 V and releases the handle, ignoring errors, and may be
    called twice. After any I/O failure the backend tries to write 0 V, drops the handle and
    refuses to read or write until ``open()`` succeeds again (re-enumerating: the paths
    change after a replug), so no stale or made-up value is ever returned. The driver calls
    ``open()`` again about once a second after a failure.

A hung box (plugged, but a call does not return)
    Each call on the box may take at most ``io_deadline`` seconds; then it raises
    BackendError (the driver's fault path: ERROR on diagnostics, no samples, reopen once a
    second), within one sample period plus ``io_deadline`` of the last good write. The stuck
    handle is given up: when the kernel ends the stuck call (5 s on hidraw, 1 s on libusb) its
    worker writes 0 V and closes it. With ``reset_on_hang`` the box's USB port is reset at
    once, which cancels the stuck transfer; ``open()`` then waits until the stuck call has
    returned and writes 0 V first. What no host can do: make a box whose firmware has stopped
    obey. Its DAC then holds the last value until it answers again or loses power; see
    ``docs/hardware.md`` for this residual risk.

Opening with a USB reset
    ``reset_on_open: libusb`` (default) resets the box's USB port before opening it through
    the libusb module (``hid``), as MCC's own Linux Python driver does; hidapi itself has no
    reset, so :mod:`.usb_reset` does it through usbfs. Without permission on the usbfs node
    the box is opened without a reset (logged).

Interface circuit (the paper's bench: DAQ 0..4.095 V -> x3.25 -> trainer 0..13 V; trainer
sensor 0..14 V -> op-amps -> measured signal -3..8 V -> DAQ analog input). So that a bench
wired differently needs no code change: ``output_volts_scale`` (DAQ volts written per
commanded volt), ``signal_offset`` and ``signal_scale`` (measured signal = offset + scale *
DAQ input volts), ``ain_channel``, ``ain_range``, ``aout_channel``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from pt326_driver.bench.backends.base import Backend, BackendError
from pt326_driver.bench.backends.io_worker import IoWorker
from pt326_driver.bench.backends.usb1208fs_device import DEFAULT_IO_DEADLINE, Usb1208fsDevice
from pt326_driver.bench.backends.usb1208fs_hid import (
    HID_MODULE_CHOICES,
    BoxInfo,
    find_boxes,
    resolve_hid_modules,
    select_box,
)
from pt326_driver.bench.backends.usb1208fs_protocol import (
    DEFAULT_INPUT_RANGE,
    INPUT_RANGES,
    InputRange,
    ain_channel_byte,
    aout_counts,
    aout_request,
    aout_volts,
    check_aout_channel,
    input_range,
)
from pt326_driver.bench.backends.usb_reset import reset_usb_device
from pt326_sim.parameter_schema import Param, Schema

RESET_CHOICES = ("libusb", "always", "never")
#: Seconds a USB port reset may take (the kernel's reset and re-configuration).
RESET_DEADLINE = 3.0

_log = logging.getLogger(__name__)

PARAMETERS = Schema((
    Param("serial_number", "", "Serial number of the USB-1208FS to use (list_daq shows them); "
          "empty: the only one. Quote it, e.g. serial_number: \"01234567\", or it is read as "
          "a number", read_only=True),
    Param("aout_channel", 0, "DAQ analog output wired to the heater amplifier",
          read_only=True, bounds=(0, 1)),
    Param("ain_channel", 0, "DAQ analog input of the measured signal: 0..3 the differential "
          "pairs CH0-1..CH6-7 (4..7 reversed), or CH0..CH7 single-ended", read_only=True,
          bounds=(0, 7)),
    Param("ain_range", DEFAULT_INPUT_RANGE, "Analog-input range", read_only=True,
          choices=tuple(INPUT_RANGES)),
    Param("output_volts_scale", 1.0, "DAQ output volts per commanded volt (1.0 on the "
          "paper's bench with its x3.25 amplifier)", read_only=True, bounds=(1e-3, 1e3)),
    Param("signal_offset", 0.0, "Measured signal = signal_offset + signal_scale * DAQ input "
          "volts: the offset", read_only=True, unit="V"),
    Param("signal_scale", 1.0, "Measured signal = signal_offset + signal_scale * DAQ input "
          "volts: the scale (not 0)", read_only=True),
    Param("timeout", 0.2, "Seconds to wait for each reply of the DAQ", read_only=True,
          bounds=(1e-3, 10.0), unit="s"),
    Param("io_deadline", DEFAULT_IO_DEADLINE, "Seconds any one DAQ call may take before the "
          "box is given up as hung (fault path, 0 V attempted); more than timeout",
          read_only=True, bounds=(0.01, 10.0), unit="s"),
    Param("hid_module", "auto", "hidapi module: auto (hidraw, else hid), hidraw (kernel, "
          "shared) or hid (libusb)", read_only=True, choices=HID_MODULE_CHOICES),
    Param("reset_on_open", "libusb", "USB port reset before opening: libusb (only through "
          "the libusb module, as MCC's drivers do), always, never", read_only=True,
          choices=RESET_CHOICES),
    Param("reset_on_hang", True, "Reset the box's USB port when a call misses io_deadline "
          "(cancels the stuck transfer)", read_only=True),
), title="usb1208fs")


@dataclass(frozen=True)
class Usb1208fsConfig:
    """Which box, which channels, the interface circuit between DAQ and trainer, and the
    I/O deadlines. Field names are :data:`PARAMETERS`' names."""

    serial_number: str = ""  # "": the only box attached
    aout_channel: int = 0
    ain_channel: int = 0
    ain_range: str = DEFAULT_INPUT_RANGE
    output_volts_scale: float = 1.0  # DAQ volts written per commanded volt
    signal_offset: float = 0.0  # measured signal = offset + scale * DAQ input volts
    signal_scale: float = 1.0
    timeout: float = 0.2  # s, to wait for each reply
    io_deadline: float = DEFAULT_IO_DEADLINE  # s, the longest any one call may take
    hid_module: str = "auto"  # auto (hidraw, then hid), hidraw or hid
    reset_on_open: str = "libusb"
    reset_on_hang: bool = True

    def __post_init__(self) -> None:
        check_aout_channel(self.aout_channel)
        ain_channel_byte(self.ain_channel, self.input_range)
        for name in ("output_volts_scale", "signal_offset", "signal_scale", "timeout",
                     "io_deadline"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"usb1208fs.{name} must be finite, got {getattr(self, name)!r}")
        if not self.output_volts_scale > 0:
            raise ValueError("usb1208fs.output_volts_scale (DAQ volts per commanded volt) must "
                             f"be positive, got {self.output_volts_scale!r}")
        if self.signal_scale == 0:
            raise ValueError("usb1208fs.signal_scale must not be 0 (measured signal = "
                             "signal_offset + signal_scale * DAQ input volts)")
        if not 0.001 <= self.timeout <= 10.0:
            raise ValueError(f"usb1208fs.timeout must be 0.001..10 s, got {self.timeout!r}")
        if not self.timeout < self.io_deadline <= 10.0:
            raise ValueError(f"usb1208fs.io_deadline must be more than usb1208fs.timeout "
                             f"({self.timeout!r} s) and at most 10 s, got {self.io_deadline!r}")
        for name, choices in (("hid_module", HID_MODULE_CHOICES),
                              ("reset_on_open", RESET_CHOICES)):
            if getattr(self, name) not in choices:
                raise ValueError(f"usb1208fs.{name} must be one of {', '.join(choices)}, got "
                                 f"{getattr(self, name)!r}")
        if not isinstance(self.serial_number, str):
            raise ValueError("usb1208fs.serial_number must be a string")

    @property
    def input_range(self) -> InputRange:
        return input_range(self.ain_range)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> Usb1208fsConfig:
        """The config from :data:`PARAMETERS` values (names without the ``usb1208fs.``
        prefix; absent ones take their defaults). ValueError with the reason otherwise."""
        return cls(**PARAMETERS.check(values))


class Usb1208fsBackend(Backend):
    """The driver's backend on a USB-1208FS. See the module docstring."""

    simulated = False

    def __init__(self, config: Usb1208fsConfig | None = None, hid_module: Any = None,
                 log: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 usb_reset: Callable[[BoxInfo], object] | None = None) -> None:
        """``hid_module``: a hidapi module (or emulation), or a list tried in order; None
        imports the real ones as ``config.hid_module`` says. ``usb_reset(box)`` resets the
        box's USB port (OSError if it cannot); None: the usbfs reset for the real hidapi,
        no reset for an injected module."""
        self.config = config or Usb1208fsConfig()
        self._range = self.config.input_range
        self._hid_module = hid_module
        self._log = log or _log.info
        self._clock = clock
        self._usb_reset = usb_reset or (_usbfs_reset if hid_module is None else None)
        self._device: Usb1208fsDevice | None = None
        self._box: BoxInfo | None = None
        self._logged_module: str | None = None
        self._stuck: list[IoWorker] = []  # workers of given-up handles, until they end
        self._reset_thread: threading.Thread | None = None
        self.fault: str | None = None  # why the last operation failed, until open() succeeds
        self.last_counts: int | None = None  # the DAC counts written last (None: unknown)
        self.last_reset = ""  # what the last USB port reset did
        self._logged_reset = ""
        self.readings = 0
        self.saturated_readings = 0
        self.opens = 0
        self.hangs = 0

    # -- finding --
    def locate(self) -> BoxInfo:
        """Enumerate and pick the box to use (no I/O on it). BackendError if there is none."""
        modules = resolve_hid_modules(self._hid_module, self.config.hid_module)
        boxes, entries = find_boxes(modules)
        box = select_box(boxes, entries, self.config.serial_number, [m.name for m in modules])
        if box.module.name != self._logged_module:
            self._logged_module = box.module.name
            self._log(f"usb1208fs: using the hidapi module '{box.module.name}' "
                      f"({box.module.kind})")
        return box

    @property
    def is_open(self) -> bool:
        return self._device is not None and self._device.is_open

    # -- Backend --
    def open(self) -> None:
        """(Re)connect: enumerate, reset if configured, open interface 0, write 0 V, read one
        sample. Refused (BackendError) while a given-up call is still stuck."""
        self._release()
        try:
            self._check_recovered()
            box = self._reset_before_open(self.locate())
        except BackendError as exc:
            self.fault = str(exc)
            raise
        c = self.config
        device = Usb1208fsDevice(box, c.timeout, self._clock, c.io_deadline)
        device.safe_request = aout_request(c.aout_channel, 0)
        try:
            device.open()
            device.write_analog_output(c.aout_channel, 0)
            self.last_counts = 0
            device.read_analog_input(c.ain_channel, self._range)
        except BackendError as exc:
            self._fail(device, str(exc))
            raise
        self._device, self._box, self.fault = device, box, None
        self.opens += 1
        self._log(f"usb1208fs: opened {box.label} ({box.interfaces} interfaces listed), "
                  f"0 V written on AOut {c.aout_channel}; reading AIn {c.ain_channel} "
                  f"{self._range.description}")

    def write_output(self, volts: float) -> None:
        """Hold ``volts`` (commanded) as ``volts * output_volts_scale`` DAQ volts."""
        device = self._need_device()
        try:
            counts = aout_counts(float(volts) * self.config.output_volts_scale)
        except (TypeError, ValueError) as exc:
            self._write_zero_quietly(device)
            raise ValueError(f"usb1208fs: refused output {volts!r} ({exc}); 0 V written") from exc
        try:
            device.write_analog_output(self.config.aout_channel, counts)
        except BackendError as exc:
            self._fail(device, str(exc))
            raise
        self.last_counts = counts

    def read_input(self) -> float:
        """One AIn sample -> measured signal volts (through signal_offset/signal_scale)."""
        device = self._need_device()
        try:
            reading = device.read_analog_input(self.config.ain_channel, self._range)
        except BackendError as exc:
            self._fail(device, str(exc))
            raise
        self.readings += 1
        if reading.saturated:
            self.saturated_readings += 1
        return self.config.signal_offset + self.config.signal_scale * reading.volts

    def close(self) -> None:
        """0 V (errors ignored), then release the device. Safe to call twice; returns within
        two ``io_deadline`` even if the box hangs."""
        self._release()

    def describe(self) -> dict[str, str]:
        c = self.config
        facts = {"backend": "usb1208fs",
                 "state": ("open" if self.is_open else
                           f"fault: {self.fault}" if self.fault else "closed"),
                 "aout_channel": str(c.aout_channel),
                 "ain": f"channel {c.ain_channel} {self._range.description}",
                 "readings": str(self.readings),
                 "saturated_readings": str(self.saturated_readings),
                 "opens": str(self.opens), "hangs": str(self.hangs),
                 "io_deadline_s": f"{c.io_deadline:g}"}
        box = self._box
        if box is not None:
            facts.update(serial=box.serial, path=box.path_text, hid_module=box.module.name)
        facts["output_daq_V"] = ("unknown (box hung)" if self.last_counts is None and self.hangs
                                 else "-" if self.last_counts is None
                                 else f"{aout_volts(self.last_counts):.3f}")
        if self._device is not None:
            facts["discarded_reports"] = str(self._device.discarded_reports)
        if self.last_reset:
            facts["last_usb_reset"] = self.last_reset
        return facts

    # -- internals: faults --
    def _need_device(self) -> Usb1208fsDevice:
        if self._device is None or not self._device.is_open:
            why = f" (last fault: {self.fault})" if self.fault else ""
            raise BackendError(f"the USB-1208FS is not open{why}")
        return self._device

    def _write_zero_quietly(self, device: Usb1208fsDevice) -> None:
        try:
            device.write_analog_output(self.config.aout_channel, 0)
            self.last_counts = 0
        except BackendError as exc:
            if device.hung:
                self._fail(device, str(exc))

    def _fail(self, device: Usb1208fsDevice, reason: str) -> None:
        """After an I/O failure the box's state is unknown: try 0 V, drop the handle. A hung
        box cannot take the 0 V now: its worker writes it when the stuck call returns, and
        its USB port is reset (``reset_on_hang``)."""
        self.fault = reason
        if device.hung:
            self.hangs += 1
            self.last_counts = None
            if device.worker is not None:
                self._stuck.append(device.worker)
            self._start_reset_after_hang(device.box)
        else:
            self._write_zero_quietly(device)
        device.close()
        if device is self._device:
            self._device = None

    def _release(self) -> None:
        device, self._device = self._device, None
        if device is not None:
            if not device.hung:
                self._write_zero_quietly(device)
            device.close()

    # -- internals: hangs and USB resets --
    def _check_recovered(self) -> None:
        """No reopen while a given-up call is stuck (its next call would queue behind it on
        the box's control endpoint) or a USB reset runs."""
        self._stuck = [w for w in self._stuck if w.alive]
        if self._reset_thread is not None and self._reset_thread.is_alive():
            raise BackendError("the USB-1208FS hung; its USB port reset is still running. It "
                               "is reopened (0 V first) when that is done.")
        if self._stuck:
            raise BackendError(
                f"the USB-1208FS hung ({', '.join(w.stuck_in or '?' for w in self._stuck)}) and "
                "the call is still stuck in the kernel (it gives up after 5 s on hidraw, 1 s "
                "on libusb). It is reopened (0 V first) when it returns; if it never does, "
                "unplug the DAQ.")
        if self.last_reset and self.last_reset != self._logged_reset:
            self._logged_reset = self.last_reset
            self._log(f"usb1208fs: USB reset after the hang: {self.last_reset}")

    def _start_reset_after_hang(self, box: BoxInfo) -> None:
        if not self.config.reset_on_hang or self._usb_reset is None:
            self.last_reset = "none (reset_on_hang off or not available)"
            return
        if self._reset_thread is not None and self._reset_thread.is_alive():
            return
        self._reset_thread = threading.Thread(target=self._reset_quietly, args=(box,),
                                              name=f"usb1208fs reset {box.serial}",
                                              daemon=True)
        self._reset_thread.start()

    def _reset_quietly(self, box: BoxInfo) -> None:
        """On its own thread (the ioctl can take a while): reset, and note what happened."""
        try:
            done = self._usb_reset(box)
            self.last_reset = f"reset {done or box.path_text}"
        except Exception as exc:
            self.last_reset = f"failed: {exc}"

    def _reset_before_open(self, box: BoxInfo) -> BoxInfo:
        mode = self.config.reset_on_open
        if mode == "never" or (mode == "libusb" and box.module.name != "hid"):
            return box
        if self._usb_reset is None:
            return box
        worker = IoWorker(f"usb1208fs reset on open {box.serial}")
        try:
            done = worker.call(lambda: self._usb_reset(box), RESET_DEADLINE, "USB reset")
        except OSError as exc:
            self._log(f"usb1208fs: could not reset {box.label} before opening ({exc}); "
                      "opening without a reset")
            return box
        except BackendError:
            self._stuck.append(worker)
            raise
        finally:
            worker.finish()
        self._log(f"usb1208fs: reset {done or box.label} before opening")
        return self.locate()  # paths may change after a reset


def _usbfs_reset(box: BoxInfo) -> str:
    return reset_usb_device(box.path)


def backend_from_parameters(values: Mapping[str, Any], log: Callable[[str], None] = print,
                            hid_module: Any = None, **kwargs) -> Usb1208fsBackend:
    """Build the backend from :data:`PARAMETERS` values (no ``usb1208fs.`` prefix) and find
    its box (no I/O on it). BackendError (no box, several boxes without a serial, no hidapi)
    or ValueError (bad parameters) with a message for the user. ``hid_module``: see
    :class:`Usb1208fsBackend` (tests); None uses the real hidapi."""
    backend = Usb1208fsBackend(Usb1208fsConfig.from_parameters(values), hid_module=hid_module,
                               log=log, **kwargs)
    backend.locate()
    return backend


def backend_from_node(node, hid_module: Any = None, **kwargs) -> Usb1208fsBackend:
    """The driver's hook: declare ``usb1208fs.*`` (:data:`PARAMETERS`, read-only) on
    ``node``, then :func:`backend_from_parameters`."""
    from pt326_driver.ros.node_parameters import declare_schema

    prefix = "usb1208fs."
    declared = declare_schema(node, PARAMETERS.prefixed(prefix))
    values = {name[len(prefix):]: value for name, value in declared.items()}
    return backend_from_parameters(values, log=node.get_logger().info, hid_module=hid_module,
                                   **kwargs)


__all__ = ["PARAMETERS", "RESET_CHOICES", "Usb1208fsBackend", "Usb1208fsConfig",
           "backend_from_node", "backend_from_parameters"]
