"""The real bench: a Measurement Computing USB-1208FS over USB HID, through ``hidapi``.

The bytes on the wire are in :mod:`.usb1208fs_protocol` (pure); this module moves them with
the ``hidapi`` package (cython-hidapi 0.15) and turns every failure into a
:class:`~.base.BackendError` whose message says what to do.

Finding the box
    ``enumerate(0x09db, 0x0082)`` lists four interfaces per box, sharing a serial number; the
    one with ``interface_number == 0`` (never list position: the order is often reversed) is
    opened by its path. With several boxes, ``serial_number`` picks one; without it, the
    backend refuses to guess.

Which hidapi module
    The ``hidapi`` wheel ships two modules with the same API: ``hidraw`` (through the
    kernel's hidraw nodes, so other programs keep access) and ``hid`` (libusb: it detaches
    the kernel driver from the interface it opens). ``hid_module: auto`` tries ``hidraw``
    first and falls back to ``hid`` when ``hidraw`` cannot be imported or lists no box; the
    log says which one was used. Another PyPI package also called ``hid`` (ctypes, with
    ``hid.Device``) is not cython-hidapi and is skipped with a note.

One command
    Replies queue up on interface 0, so before a command that has a reply the handle is
    drained (it is kept non-blocking, so ``read(64)`` returns ``[]`` when empty), then the
    command is written with ``write()``, whose return value is checked (it returns -1 on
    error and never raises), then reports are read with ``read(64, ms)`` until one starts
    with the command's code, within ``timeout`` seconds. ``read`` raises OSError after an
    unplug; that, a failed write, a timeout or a malformed reply all become BackendError.

Safety
    ``open()`` writes 0 V before anything else (then reads one sample to prove the box
    answers); ``close()`` writes 0 V and releases the handle, ignoring errors, and may be
    called twice. After any I/O failure the backend tries to write 0 V, drops the handle and
    refuses to read or write until ``open()`` succeeds again (re-enumerating: the paths
    change after a replug), so no stale or made-up value is ever returned. The driver calls
    ``open()`` again about once a second after a failure.

Interface circuit (the paper's bench: DAQ 0..4.095 V -> x3.25 -> trainer 0..13 V; trainer
sensor 0..14 V -> op-amps -> measured signal -3..8 V -> DAQ analog input). So that a bench
wired differently needs no code change:

* ``output_volts_scale``: DAQ volts written per commanded volt (1.0 on the paper's bench,
  where the commands already are DAQ volts; 0.5 with a x6.5 amplifier);
* ``signal_offset``, ``signal_scale``: measured signal = offset + scale * DAQ input volts
  (0 and 1 when the measured signal is wired straight to the input);
* ``ain_channel``, ``ain_range`` (differential +-10 V by default, or ``single_ended_10v``),
  ``aout_channel``.

UNCONFIRMED points (see the protocol module) are handled tolerantly: padded one-byte
commands, input reports longer than needed, and the round-trip time (``timeout`` is a
parameter, 200 ms by default as in Jasper's C driver).
"""

from __future__ import annotations

import importlib
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from .base import Backend, BackendError
from .usb1208fs_protocol import (COMMAND_INTERFACE, DEFAULT_INPUT_RANGE, DEVICE_ID_TEXT,
                                 PRODUCT_ID, READ_LENGTH, VENDOR_ID, Command, DeviceStatus,
                                 InputRange, ProtocolError, ain_channel_byte, ain_request,
                                 aout_counts, aout_request, aout_volts, blink_led_request,
                                 check_aout_channel, decode_ain_reply, decode_status_reply,
                                 get_status_request, input_range, reply_matches)

RULES_FILE_NAME = "70-pt326-usb1208fs.rules"
HID_MODULE_CHOICES = ("auto", "hidraw", "hid")
#: What each hidapi module goes through, for the log and ``list_daq``.
HID_MODULE_KINDS = {"hidraw": "Linux hidraw, shared with the kernel",
                    "hid": "libusb, detaches the kernel driver"}
#: More unexpected reports than this in one command means the box is not answering sanely
#: (the kernel buffers at most 64 per handle).
MAX_DISCARDED_REPORTS = 256

_log = logging.getLogger(__name__)


# ---- help a user can act on ------------------------------------------------------------------
def udev_rules_path() -> str:
    """Where the shipped udev rule is: the source tree, else the installed share directory."""
    source = Path(__file__).resolve().parents[2] / "udev" / RULES_FILE_NAME
    if source.is_file():
        return str(source)
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415

        share = Path(get_package_share_directory("pt326_driver")) / "udev" / RULES_FILE_NAME
        if share.is_file():
            return str(share)
    except Exception:  # noqa: BLE001 - not installed with ament: fall through
        pass
    return f"pt326_driver/udev/{RULES_FILE_NAME}"


def udev_hint() -> str:
    return ("If the DAQ is plugged in, it may lack the permission rule. Install the rule "
            "shipped in the repository:\n"
            f"  sudo cp {udev_rules_path()} /etc/udev/rules.d/ && sudo udevadm control "
            "--reload-rules && sudo udevadm trigger\n"
            "then unplug and replug the DAQ (list_daq shows the boxes found).")


def no_device_message(module_names: Sequence[str]) -> str:
    via = " or ".join(module_names) if module_names else "hidapi"
    return (f"no USB-1208FS found ({DEVICE_ID_TEXT}) through {via}. Check the USB cable. "
            + udev_hint())


# ---- the hidapi modules ----------------------------------------------------------------------
@dataclass(frozen=True)
class HidModule:
    """One hidapi module (``hidraw`` or ``hid``), or an emulation of one."""

    name: str
    module: Any = field(compare=False)

    @property
    def kind(self) -> str:
        return HID_MODULE_KINDS.get(self.name, "injected")

    @classmethod
    def wrap(cls, module: Any) -> "HidModule":
        if isinstance(module, HidModule):
            return module
        return cls(str(getattr(module, "__name__", type(module).__name__)), module)


def _is_cython_hidapi(module: Any) -> bool:
    return callable(getattr(module, "enumerate", None)) and callable(getattr(module, "device",
                                                                             None))


def available_hid_modules(preference: str = "auto",
                          import_module: Callable[[str], Any] = importlib.import_module,
                          notes: list[str] | None = None) -> list[HidModule]:
    """The hidapi modules to try, best first: ``hidraw`` then ``hid`` for ``auto``.

    A module that cannot be imported, or a ``hid`` that is not cython-hidapi, is left out
    (with a line in ``notes``). BackendError if none is left.
    """
    if preference not in HID_MODULE_CHOICES:
        raise ValueError(f"hid_module must be one of {', '.join(HID_MODULE_CHOICES)}, "
                         f"got {preference!r}")
    names = ("hidraw", "hid") if preference == "auto" else (preference,)
    notes = notes if notes is not None else []
    found = []
    for name in names:
        try:
            module = import_module(name)
        except ImportError as exc:
            notes.append(f"cannot import {name}: {exc}")
            continue
        if not _is_cython_hidapi(module):
            notes.append(f"module {name!r} is not cython-hidapi (no enumerate()/device()); is "
                         "the other PyPI package 'hid' installed?")
            continue
        found.append(HidModule(name, module))
    if not found:
        raise BackendError(f"hidapi is not usable ({'; '.join(notes)}). Install it in the "
                           "environment the driver runs in: pip install hidapi")
    return found


def resolve_hid_modules(hid_module: Any, preference: str) -> list[HidModule]:
    """Modules to try, in order, from a ``hid_module`` argument: None imports the real ones
    (as ``preference`` says); else one module (or emulation of one) or a list of them."""
    if hid_module is None:
        return available_hid_modules(preference)
    mods = hid_module if isinstance(hid_module, (list, tuple)) else [hid_module]
    wrapped = [HidModule.wrap(m) for m in mods]
    if preference != "auto":
        wrapped = [m for m in wrapped if m.name == preference] or wrapped
    return wrapped


# ---- finding boxes ---------------------------------------------------------------------------
@dataclass(frozen=True)
class BoxInfo:
    """One USB-1208FS as enumerated: its interface-0 entry."""

    serial: str
    path: bytes
    interface: int
    module: HidModule
    interfaces: int  # how many of its interfaces were listed (4 expected)
    product: str = ""

    @property
    def path_text(self) -> str:
        return self.path.decode(errors="replace") if isinstance(self.path, bytes) else str(
            self.path)

    @property
    def label(self) -> str:
        return f"USB-1208FS {self.serial or '(no serial)'} at {self.path_text}"


def _enumerate(module: HidModule) -> list[dict]:
    try:
        entries = module.module.enumerate(VENDOR_ID, PRODUCT_ID)
    except Exception as exc:  # noqa: BLE001 - a broken libusb/udev: say so, don't crash
        raise BackendError(f"listing USB devices through {module.name} failed: {exc}") from exc
    # hidapi filters by id already; check again in case an injected module does not
    return [e for e in entries
            if e.get("vendor_id") == VENDOR_ID and e.get("product_id") == PRODUCT_ID]


def boxes_from_entries(entries: Sequence[dict], module: HidModule) -> list[BoxInfo]:
    """Group enumerate() entries by serial; one :class:`BoxInfo` per interface-0 entry."""
    per_serial: dict[str, int] = {}
    for e in entries:
        serial = e.get("serial_number") or ""
        per_serial[serial] = per_serial.get(serial, 0) + 1
    boxes = [BoxInfo(serial=e.get("serial_number") or "", path=e["path"],
                     interface=int(e.get("interface_number", -1)), module=module,
                     interfaces=per_serial[e.get("serial_number") or ""],
                     product=e.get("product_string") or "")
             for e in entries if e.get("interface_number") == COMMAND_INTERFACE]
    return sorted(boxes, key=lambda b: (b.serial, b.path))


def find_boxes(modules: Sequence[Any]) -> tuple[list[BoxInfo], list[dict]]:
    """Enumerate through the first module (in order) that lists any USB-1208FS interface.

    Returns the boxes (interface 0 of each) and all raw entries of that module.
    """
    for module in map(HidModule.wrap, modules):
        entries = _enumerate(module)
        if entries:
            return boxes_from_entries(entries, module), entries
    return [], []


def select_box(boxes: Sequence[BoxInfo], entries: Sequence[dict], serial: str,
               module_names: Sequence[str]) -> BoxInfo:
    """The box to open: the one with ``serial``, or the only one. BackendError otherwise."""
    if not boxes:
        if entries:
            raise BackendError(f"found USB-1208FS interfaces ({DEVICE_ID_TEXT}) but none with "
                               f"interface number {COMMAND_INTERFACE}: "
                               f"{sorted({e.get('interface_number') for e in entries})}. "
                               "Replug the DAQ; if that persists, it is not a USB-1208FS.")
        raise BackendError(no_device_message(module_names))
    serials = ", ".join(b.serial or "(none)" for b in boxes)
    if serial:
        chosen = [b for b in boxes if b.serial == serial]
        if not chosen:
            raise BackendError(f"no USB-1208FS with serial number {serial!r}; found: {serials}. "
                               "Set usb1208fs.serial_number to one of them (list_daq shows "
                               "them; blink_daq --serial S tells the boxes apart).")
    else:
        chosen = list(boxes)
        if len(chosen) > 1:
            raise BackendError(f"{len(chosen)} USB-1208FS boxes found (serial numbers "
                               f"{serials}); set usb1208fs.serial_number to the one wired to "
                               "the trainer (blink_daq --serial S tells them apart).")
    if len(chosen) > 1:
        raise BackendError(f"{len(chosen)} USB-1208FS boxes share serial number "
                           f"{chosen[0].serial!r}; unplug all but one.")
    return chosen[0]


# ---- one open box ----------------------------------------------------------------------------
class Usb1208fsDevice:
    """An open interface-0 handle: send commands, match replies. No policy (no 0 V on open).

    Used by the backend and by ``blink_daq``. Every failure raises BackendError; after one,
    the handle should be closed and the box re-enumerated.
    """

    def __init__(self, box: BoxInfo, timeout: float = 0.2,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.box = box
        self.timeout = float(timeout)
        self._clock = clock
        self._handle = None
        self.discarded_reports = 0  # stale or unexpected reports thrown away, in total

    @property
    def is_open(self) -> bool:
        return self._handle is not None

    def _handle_error(self) -> str:
        try:
            return str(self._handle.error()) if self._handle is not None else "not open"
        except Exception:  # noqa: BLE001 - only for a message
            return "unknown error"

    def open(self) -> None:
        if self._handle is not None:
            return
        handle = self.box.module.module.device()
        try:
            handle.open_path(self.box.path)
        except (OSError, RuntimeError, ValueError) as exc:
            raise BackendError(
                f"cannot open {self.box.label} through {self.box.module.name} ({exc}). "
                "Another program may hold it (a libusb 'hid' handle takes the interface "
                "away from everyone else), or you lack permission. " + udev_hint()) from exc
        try:
            # non-blocking for good: read(64) then polls, read(64, ms) still waits up to ms
            if handle.set_nonblocking(1) == -1:
                raise OSError("set_nonblocking failed")
        except (OSError, ValueError) as exc:
            _close_quietly(handle)
            raise BackendError(f"{self.box.label} opened but cannot be configured ({exc}); "
                               "replug it") from exc
        self._handle = handle

    def close(self) -> None:
        handle, self._handle = self._handle, None
        if handle is not None:
            _close_quietly(handle)

    def _need_open(self):
        if self._handle is None:
            raise BackendError(f"{self.box.label} is not open")
        return self._handle

    def _lost(self, what: str, exc: Exception) -> BackendError:
        return BackendError(f"lost {self.box.label} while {what} ({exc}): unplugged, or a USB "
                            "error. It is reopened when it is back.")

    def drain(self) -> int:
        """Throw away every report waiting in the input queue; return how many."""
        handle = self._need_open()
        count = 0
        while True:
            try:
                report = handle.read(READ_LENGTH)
            except (OSError, ValueError) as exc:
                raise self._lost("draining stale reports", exc) from exc
            if not report:
                return count
            count += 1
            self.discarded_reports += 1
            if count > MAX_DISCARDED_REPORTS:
                raise BackendError(f"{self.box.label} keeps sending input reports (more than "
                                   f"{MAX_DISCARDED_REPORTS} queued); is another program "
                                   "running a scan on it? Replug it.")

    def send(self, request: bytes) -> None:
        """Write one command (its first byte is the report ID); check what write() says."""
        handle = self._need_open()
        name = _command_name(request[0])
        try:
            written = handle.write(request)
        except (OSError, ValueError) as exc:  # write() should not raise; be safe anyway
            raise self._lost(f"sending {name}", exc) from exc
        if written is None or written < 0:
            raise BackendError(f"could not send {name} to {self.box.label} "
                               f"({self._handle_error()}): unplugged, or a USB error. It is "
                               "reopened when it is back.")
        if written < len(request):
            raise BackendError(f"short write of {name} to {self.box.label}: {written} of "
                               f"{len(request)} bytes")

    def transact(self, request: bytes) -> list[int]:
        """Drain, send ``request``, return the first report that answers it (ID byte first)."""
        self.drain()
        self.send(request)
        handle = self._handle
        command = request[0]
        deadline = self._clock() + self.timeout
        skipped = 0
        while True:
            remaining_ms = math.ceil((deadline - self._clock()) * 1000.0)
            if remaining_ms <= 0:
                raise BackendError(
                    f"{self.box.label} did not answer {_command_name(command)} within "
                    f"{self.timeout * 1000:.0f} ms ({skipped} other reports seen). Check the "
                    "USB cable and hub; usb1208fs.timeout sets the wait.")
            try:
                report = handle.read(READ_LENGTH, remaining_ms)
            except (OSError, ValueError) as exc:
                raise self._lost(f"waiting for the reply to {_command_name(command)}",
                                 exc) from exc
            if not report:
                continue  # timed out for this slice; the loop checks the deadline
            if reply_matches(report, command):
                return list(report)
            skipped += 1
            self.discarded_reports += 1
            if skipped > MAX_DISCARDED_REPORTS:
                raise BackendError(f"{self.box.label} sent {skipped} reports that do not answer "
                                   f"{_command_name(command)}; is another program using it?")

    # -- the commands the bench needs --
    def write_analog_output(self, channel: int, counts: int) -> None:
        self.send(aout_request(channel, counts))

    def read_analog_input(self, channel: int, rng: InputRange):
        reply = self.transact(ain_request(channel, rng))
        try:
            return decode_ain_reply(reply, rng)
        except ProtocolError as exc:
            raise BackendError(f"{self.box.label} answered AIn badly: {exc}") from exc

    def read_status(self) -> DeviceStatus:
        reply = self.transact(get_status_request())
        try:
            return decode_status_reply(reply)
        except ProtocolError as exc:
            raise BackendError(f"{self.box.label} answered GetStatus badly: {exc}") from exc

    def blink_led(self) -> None:
        self.send(blink_led_request())


def _close_quietly(handle) -> None:
    try:
        handle.close()
    except Exception:  # noqa: BLE001 - closing a dead handle must never fail the caller
        pass


def _command_name(code: int) -> str:
    try:
        return f"{Command(code).name} (0x{code:02x})"
    except ValueError:
        return f"command 0x{code:02x}"


# ---- the backend -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Usb1208fsConfig:
    """Which box, which channels, and the interface circuit between DAQ and trainer."""

    serial_number: str = ""  # "": the only box attached
    aout_channel: int = 0
    ain_channel: int = 0
    ain_range: str = DEFAULT_INPUT_RANGE
    output_volts_scale: float = 1.0  # DAQ volts written per commanded volt
    signal_offset: float = 0.0  # measured signal = offset + scale * DAQ input volts
    signal_scale: float = 1.0
    timeout: float = 0.2  # s, to wait for each reply
    hid_module: str = "auto"  # auto (hidraw, then hid), hidraw or hid

    def __post_init__(self) -> None:
        check_aout_channel(self.aout_channel)
        ain_channel_byte(self.ain_channel, self.input_range)
        for name in ("output_volts_scale", "signal_offset", "signal_scale", "timeout"):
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
        if self.hid_module not in HID_MODULE_CHOICES:
            raise ValueError(f"usb1208fs.hid_module must be one of "
                             f"{', '.join(HID_MODULE_CHOICES)}, got {self.hid_module!r}")
        if not isinstance(self.serial_number, str):
            raise ValueError("usb1208fs.serial_number must be a string")

    @property
    def input_range(self) -> InputRange:
        return input_range(self.ain_range)


class Usb1208fsBackend(Backend):
    """The driver's backend on a USB-1208FS. See the module docstring."""

    simulated = False

    def __init__(self, config: Usb1208fsConfig | None = None, hid_module: Any = None,
                 log: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``hid_module``: a hidapi module (or emulation), or a list tried in order; None
        imports the real ones as ``config.hid_module`` says."""
        self.config = config or Usb1208fsConfig()
        self._range = self.config.input_range
        self._hid_module = hid_module
        self._log = log or _log.info
        self._clock = clock
        self._device: Usb1208fsDevice | None = None
        self._box: BoxInfo | None = None
        self._logged_module: str | None = None
        self.fault: str | None = None  # why the last operation failed, until open() succeeds
        self.last_counts: int | None = None  # the DAC counts written last
        self.readings = 0
        self.saturated_readings = 0
        self.opens = 0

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
        """(Re)connect: enumerate, open interface 0, write 0 V, read one sample."""
        self._release()
        try:
            box = self.locate()
            device = Usb1208fsDevice(box, self.config.timeout, self._clock)
            device.open()
        except BackendError as exc:
            self.fault = str(exc)
            raise
        try:
            device.write_analog_output(self.config.aout_channel, 0)
            self.last_counts = 0
            device.read_analog_input(self.config.ain_channel, self._range)
        except BackendError as exc:
            self._fail(device, str(exc))
            raise
        self._device, self._box, self.fault = device, box, None
        self.opens += 1
        self._log(f"usb1208fs: opened {box.label} ({box.interfaces} interfaces listed), "
                  f"0 V written on AOut {self.config.aout_channel}; reading AIn "
                  f"{self.config.ain_channel} {self._range.description}")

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
        """0 V (errors ignored), then release the device. Safe to call twice."""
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
                 "opens": str(self.opens)}
        box = self._box
        if box is not None:
            facts.update(serial=box.serial, path=box.path_text, hid_module=box.module.name)
        if self.last_counts is not None:
            facts["output_daq_V"] = f"{aout_volts(self.last_counts):.3f}"
        if self._device is not None:
            facts["discarded_reports"] = str(self._device.discarded_reports)
        return facts

    # -- internals --
    def _need_device(self) -> Usb1208fsDevice:
        if self._device is None or not self._device.is_open:
            why = f" (last fault: {self.fault})" if self.fault else ""
            raise BackendError(f"the USB-1208FS is not open{why}")
        return self._device

    def _write_zero_quietly(self, device: Usb1208fsDevice) -> None:
        try:
            device.write_analog_output(self.config.aout_channel, 0)
            self.last_counts = 0
        except BackendError:
            pass

    def _fail(self, device: Usb1208fsDevice, reason: str) -> None:
        """After an I/O failure the box's state is unknown: try 0 V, drop the handle."""
        self.fault = reason
        self._write_zero_quietly(device)
        device.close()
        if device is self._device:
            self._device = None

    def _release(self) -> None:
        device, self._device = self._device, None
        if device is not None:
            self._write_zero_quietly(device)
            device.close()


def config_from_node(node) -> Usb1208fsConfig:
    """Declare the ``usb1208fs.*`` parameters (read-only) on ``node`` and build the config."""
    from rclpy.exceptions import (InvalidParameterTypeException,  # noqa: PLC0415 - ROS only
                                  ParameterException)

    from ..node_tools import declare  # noqa: PLC0415

    d = Usb1208fsConfig()
    specs = [
        ("serial_number", d.serial_number,
         "Serial number of the USB-1208FS to use (list_daq shows them); empty: the only one. "
         "Quote it, e.g. serial_number: \"01234567\", or it is read as a number", None),
        ("aout_channel", d.aout_channel, "DAQ analog output wired to the heater amplifier: 0 "
         "or 1", None),
        ("ain_channel", d.ain_channel, "DAQ analog input of the measured signal: 0..3 the "
         "differential pairs CH0-1..CH6-7 (4..7 reversed), or CH0..CH7 single-ended", None),
        ("ain_range", d.ain_range, "Analog-input range: differential_20v/10v/5v/4v/2.5v/2v/"
         "1.25v/1v or single_ended_10v", None),
        ("output_volts_scale", d.output_volts_scale, "DAQ output volts per commanded volt "
         "(1.0 on the paper's bench with its x3.25 amplifier)", (1e-3, 1e3)),
        ("signal_offset", d.signal_offset, "Measured signal = signal_offset + signal_scale * "
         "DAQ input volts: the offset (V)", None),
        ("signal_scale", d.signal_scale, "Measured signal = signal_offset + signal_scale * "
         "DAQ input volts: the scale", None),
        ("timeout", d.timeout, "Seconds to wait for each reply of the DAQ", (1e-3, 10.0)),
        ("hid_module", d.hid_module, "hidapi module: auto (hidraw, else hid), hidraw (kernel, "
         "shared) or hid (libusb)", None),
    ]
    values = {}
    for name, default, description, range_ in specs:
        try:
            values[name] = declare(node, f"usb1208fs.{name}", default, description,
                                   read_only=True, range_=range_)
        except InvalidParameterTypeException as exc:
            kind = type(default).__name__
            hint = (' (quote it: "01234567"; unquoted digits are read as a number)'
                    if isinstance(default, str) else
                    " (write a decimal point, e.g. 1.0)" if isinstance(default, float) else "")
            raise ValueError(f"parameter usb1208fs.{name} must be a {kind}{hint}: {exc}") from exc
        except ParameterException as exc:  # e.g. outside its range
            raise ValueError(f"parameter usb1208fs.{name}: {exc}") from exc
    return Usb1208fsConfig(**values)


def backend_from_node(node, hid_module: Any = None) -> Usb1208fsBackend:
    """The driver's hook: declare ``usb1208fs.*`` on ``node``, build the backend, find the box.

    Raises BackendError (no box, several boxes without a serial, no hidapi) or ValueError
    (bad parameters) with a message for the user; the driver prints it and exits.
    ``hid_module``: see :class:`Usb1208fsBackend` (tests); None uses the real hidapi.
    """
    config = config_from_node(node)
    logger = node.get_logger()
    backend = Usb1208fsBackend(config, hid_module=hid_module, log=logger.info)
    backend.locate()
    return backend


__all__ = ["BoxInfo", "HidModule", "Usb1208fsBackend", "Usb1208fsConfig", "Usb1208fsDevice",
           "available_hid_modules", "backend_from_node", "config_from_node", "find_boxes",
           "resolve_hid_modules", "select_box", "udev_hint", "udev_rules_path"]
