"""An emulated USB-1208FS behind an emulated cython-hidapi 0.15 module, for tests.

Written from the protocol notes (``shared/daq/usb-1208fs-hid-protocol.md``) independently of
the driver's own protocol module, so a test compares two readings of the notes, not one
piece of code with itself. Inject :meth:`EmulatedBus.module` where the backend expects the
``hidraw`` or ``hid`` module::

    bus = EmulatedBus()
    box = bus.add_box("01ABCDEF", analog_input=lambda ch: 1.5)
    backend = Usb1208fsBackend(hid_module=bus.module("hidraw"))

The device side
    * Four HID interfaces per box sharing the serial; commands are honoured on interface 0
      only (a command sent to another interface is ignored, so opening the wrong one times
      out), and replies go to every handle open on interface 0.
    * AOut ``14 ch lo hi``: counts = word >> 4 (the DAC ignores the low 4 bits), per channel,
      logged with the connection number (each plug-in is a new connection) so a test can see
      what was written first. ``on_analog_output(channel, volts)`` is called on each change.
    * AIn ``10 ch range``: differential (ch 0..3 pairs, 4..7 reversed) or single-ended
      (ch 8..15, range 0; another range saturates, as Psychtoolbox reports). The volts come
      from ``analog_input(pin)`` (CH0..CH7 against ground; a differential pair reads
      V(2k) - V(2k+1)) and are encoded as the notes' conversions expect: left-justified
      signed 12-bit differential, offset-binary << 3 single-ended with the saturation codes.
    * GetStatus ``44`` -> ``44 lo hi``; DIn ``03`` -> ``03 a b``; BlinkLED ``40`` counts
      blinks; Reset ``41`` re-enumerates (new paths). Other codes are ignored.
    * Replies are exactly as long as the notes say unless ``input_report_size`` pads them.

The host side (cython-hidapi 0.15, as the notes and a check without a device say)
    * ``enumerate(vid, pid)`` -> dicts with the real keys; ``reverse_order`` flips the list.
      Paths: ``b'/dev/hidrawN'`` for a module named ``hidraw``, ``b'1-P:1.I'`` for ``hid``;
      they change on every plug-in.
    * ``device()``: ``open_path`` raises ``OSError('open failed')`` (unknown or stale path,
      ``deny_open``, a libusb interface already claimed), ``RuntimeError('already open')``
      if open; every call on a closed handle raises ``ValueError('not open')`` except
      ``close`` (idempotent) and ``error``.
    * ``write`` never raises: -1 on an unplugged box, an injected failure, or (hidraw only)
      a report shorter than 2 bytes. ``read(n, ms)``: ``OSError('read error')`` after an
      unplug; a queued report (cut to n bytes); else with ms > 0 it waits ms (``sleep``) and
      returns ``[]``; with ms <= 0 it returns ``[]`` in non-blocking mode and, in blocking
      mode, raises :class:`EmulatorMisuse` (the real call would block forever).
    * Input queues hold 64 reports per handle (hidraw) or 30 (libusb), dropping the oldest.

Faults: :meth:`EmulatedBox.inject_report` (stale reports), :meth:`~EmulatedBox.drop_replies`
(timeouts), :meth:`~EmulatedBox.fail_writes`, ``spam_report`` (a report returned by every
read), ``deny_open`` (no permission), :meth:`~EmulatedBox.unplug` / :meth:`~EmulatedBox.replug`.

A box that is plugged but hung (in real time, on the caller's thread, as the kernel does)
    * :meth:`~EmulatedBox.hang_writes`: the next writes stall (the firmware does not take the
      control transfer). A stalled write blocks until :meth:`~EmulatedBox.release` (it then
      completes late: the command takes effect), a :meth:`~EmulatedBox.port_reset`, an
      unplug, or the kernel's timeout (``EmulatedBus.kernel_timeout``: 5 s hidraw, 1 s
      libusb, as usbhid and hidapi-libusb); then it returns -1 and did nothing.
    * Writes go through the box's one control endpoint in order: a write behind a stalled one
      waits for it (up to the kernel's timeout, then -1).
    * ``firmware_dead = True``: every write stalls, whatever is done, until the box loses
      power (unplug / replug).
    * :meth:`~EmulatedBox.hang_reads`: the next reads block past their own timeout, until
      released, reset, unplugged or the kernel's timeout; then ``[]``.
    * :meth:`~EmulatedBox.port_reset` (USBDEVFS_RESET): stalled calls return with an error,
      handles die, the box is re-configured (a new connection, new paths). Whether the real
      box's DAC goes to 0 V on a bus reset is unknown, so by default it keeps its value
      (``bus_reset_zeroes_outputs``). :meth:`EmulatedBus.port_reset` finds the box by path.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

VENDOR_ID = 0x09DB
USB_1208FS = 0x0082
INTERFACES = 4
#: AIn range byte -> differential full scale (V).
DIFFERENTIAL_FULL_SCALE = {0: 20.0, 1: 10.0, 2: 5.0, 3: 4.0, 4: 2.5, 5: 2.0, 6: 1.25, 7: 1.0}
QUEUE_LENGTH = {"hidraw": 64, "hid": 30}


class EmulatorMisuse(AssertionError):
    """The code under test did something that would hang or crash on the real device."""


class FakeClock:
    """Simulated wall time: ``sleep`` advances ``monotonic``. Pass ``sleep`` to the bus and
    ``monotonic`` to the backend to test timeouts without waiting."""

    def __init__(self) -> None:
        self.now = 0.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(0.0, seconds)


@dataclass(frozen=True)
class AOutWrite:
    connection: int  # which plug-in of the box (1 = the first)
    channel: int
    counts: int

    @property
    def volts(self) -> float:
        return self.counts * 4.096 / 4096


def _round(x: float) -> int:
    return math.floor(x + 0.5)


def encode_differential(volts: float, range_code: int) -> int:
    """The device's reply word for a differential reading: signed 12 bits, left-justified."""
    fs = DIFFERENTIAL_FULL_SCALE[range_code]
    counts = min(max(_round(volts * 2047 / fs), -2048), 2047)
    return (counts * 16) & 0xFFFF


def encode_single_ended(volts: float) -> int:
    """The device's reply word for a single-ended +-10 V reading (offset binary << 3)."""
    counts = _round(volts * 2047 / 10.0)
    if counts < -2048:
        return 0xFFF0  # below the range: a negative word, read back as -2048
    if counts >= 2045:
        return 0x7FE8  # the positive saturation band (0x7FE1..0x7FF0)
    return (counts + 2048) << 3


class EmulatedBox:
    """One USB-1208FS on the emulated bus."""

    def __init__(self, bus: EmulatedBus, serial: str, product_id: int = USB_1208FS,
                 analog_input: Callable[[int], float] | None = None, status_word: int = 0,
                 input_report_size: int | None = None) -> None:
        self.bus = bus
        self.serial = serial
        self.product_id = product_id
        self.analog_input = analog_input or (lambda pin: 0.0)
        self.on_analog_output: Callable[[int, float], None] | None = None
        self.status_word = status_word
        self.input_report_size = input_report_size
        self.plugged = False
        self.connection = 0
        self.paths: dict[str, dict[int, bytes]] = {}
        self.aout_counts = [0, 0]
        self.aout_log: list[AOutWrite] = []
        self.commands: list[tuple[int, int, bytes]] = []  # (connection, interface, bytes)
        self.blinks = 0
        self.ain_requests = 0
        self.digital = [0xFF, 0xFF]
        self.spam_report: bytes | None = None
        self.deny_open = False
        self._drop = 0
        self._write_failures = 0
        self._handles: list[EmulatedDevice] = []
        # hangs
        self.firmware_dead = False
        self.bus_reset_zeroes_outputs = False
        self.port_resets = 0
        self.stalled_calls = 0  # calls that stalled, in total
        self._hang_writes = 0
        self._hang_reads = 0
        self._unstick = threading.Event()
        self._wake_reason = ""
        self._ep0 = threading.Lock()  # the control endpoint: one transfer at a time

    # ---- plugging ------------------------------------------------------------------------
    def replug(self) -> None:
        """Plug in (again): a new connection, new paths, the DACs at 0 (power-on)."""
        if self.plugged:
            self.unplug()
        self.firmware_dead = False
        self.plugged = True
        self.connection += 1
        self.paths = self.bus._allocate_paths()
        self._set_outputs_to_zero()

    def unplug(self) -> None:
        """Pull the cable: open handles die, the box loses power (outputs at 0 V)."""
        self.plugged = False
        self._handles.clear()
        self._wake("unplugged")
        self._set_outputs_to_zero()

    def _set_outputs_to_zero(self) -> None:
        for ch in (0, 1):
            if self.aout_counts[ch] != 0:
                self.aout_counts[ch] = 0
                if self.on_analog_output is not None:
                    self.on_analog_output(ch, 0.0)

    # ---- faults --------------------------------------------------------------------------
    def inject_report(self, report) -> None:
        """Queue an input report (e.g. a stale reply) on every handle open on interface 0."""
        for h in self._handles:
            if h.interface == 0:
                h._queue.append(bytes(report))

    def drop_replies(self, n: int = 1) -> None:
        """The next ``n`` replies are lost (the host times out)."""
        self._drop += n

    def fail_writes(self, n: int = 1) -> None:
        """The next ``n`` writes fail (write() returns -1) though the box stays plugged."""
        self._write_failures += n

    def hang_writes(self, n: int = 1) -> None:
        """The next ``n`` writes stall (see the module docstring)."""
        self._hang_writes = n

    def hang_reads(self, n: int = 1) -> None:
        """The next ``n`` reads block past their timeout (see the module docstring)."""
        self._hang_reads = n

    def release(self) -> None:
        """The stall ends by itself: stalled writes complete (late), stalled reads return."""
        self._hang_writes = self._hang_reads = 0
        self._wake("released")

    def port_reset(self) -> None:
        """A USB port reset (USBDEVFS_RESET) of this box; see the module docstring."""
        self.port_resets += 1
        self._hang_writes = self._hang_reads = 0
        self._wake("reset")
        if not self.plugged:
            raise OSError("No such device")
        self._handles.clear()
        self.connection += 1
        self.paths = self.bus._allocate_paths()
        if self.bus_reset_zeroes_outputs:
            self._set_outputs_to_zero()

    def _wake(self, reason: str) -> None:
        self._wake_reason = reason
        self._unstick.set()
        self._unstick = threading.Event()  # later stalls wait again

    def _stall(self, timeout: float) -> str:
        """Block like a transfer the device does not answer: why it ended."""
        self.stalled_calls += 1
        if not self._unstick.wait(timeout):
            return "timeout"
        return self._wake_reason

    def _next_write_stalls(self) -> bool:
        if self.firmware_dead:
            return True
        if self._hang_writes > 0:
            self._hang_writes -= 1
            return True
        return False

    def _next_read_stalls(self) -> bool:
        if self._hang_reads > 0:
            self._hang_reads -= 1
            return True
        return False

    # ---- what a test looks at ------------------------------------------------------------
    def aout_writes(self, connection: int | None = None,
                    channel: int | None = None) -> list[AOutWrite]:
        return [w for w in self.aout_log
                if (connection is None or w.connection == connection)
                and (channel is None or w.channel == channel)]

    def analog_output_volts(self, channel: int = 0) -> float:
        return self.aout_counts[channel] * 4.096 / 4096

    # ---- the firmware --------------------------------------------------------------------
    def _command(self, interface: int, data: bytes) -> None:
        self.commands.append((self.connection, interface, data))
        if interface != 0 or not data:
            return
        code = data[0]
        reply = None
        if code == 0x14 and len(data) >= 4:  # AOut
            ch, word = data[1], data[2] | (data[3] << 8)
            if ch in (0, 1):
                counts = word >> 4
                self.aout_log.append(AOutWrite(self.connection, ch, counts))
                changed = counts != self.aout_counts[ch]
                self.aout_counts[ch] = counts
                if changed and self.on_analog_output is not None:
                    self.on_analog_output(ch, counts * 4.096 / 4096)
        elif code == 0x10 and len(data) >= 3:  # AIn
            self.ain_requests += 1
            word = self._sample(data[1], data[2])
            if word is not None:
                reply = [0x10, word & 0xFF, word >> 8]
        elif code == 0x44:  # GetStatus
            reply = [0x44, self.status_word & 0xFF, (self.status_word >> 8) & 0xFF]
        elif code == 0x03:  # DIn
            reply = [0x03, *self.digital]
        elif code == 0x40:  # BlinkLED
            self.blinks += 1
        elif code == 0x41:  # Reset: drops off the bus and comes back with new paths
            self.replug()
            return
        if reply is None:
            return
        if self._drop > 0:
            self._drop -= 1
            return
        if self.input_report_size:
            reply += [0] * (self.input_report_size - len(reply))
        for h in self._handles:
            if h.interface == 0:
                h._queue.append(bytes(reply))

    def _sample(self, channel: int, range_code: int) -> int | None:
        if channel <= 7 and range_code in DIFFERENTIAL_FULL_SCALE:
            pair = channel % 4
            volts = self.analog_input(2 * pair) - self.analog_input(2 * pair + 1)
            if channel >= 4:
                volts = -volts
            return encode_differential(volts, range_code)
        if 8 <= channel <= 15 and range_code in DIFFERENTIAL_FULL_SCALE:
            if range_code != 0:
                return 0x7FE8  # other ranges in single-ended mode saturate
            return encode_single_ended(self.analog_input(channel - 8))
        return None  # undefined request: no answer


class EmulatedBus:
    """The USB bus: boxes that can be plugged and unplugged, seen through hidapi modules."""

    def __init__(self, sleep: Callable[[float], None] = time.sleep,
                 reverse_order: bool = False, kernel_timeout: float | None = None) -> None:
        self.sleep = sleep
        self.reverse_order = reverse_order
        self._kernel_timeout = kernel_timeout
        self.boxes: list[EmulatedBox] = []
        self._next_node = 0
        self._next_port = 2

    def add_box(self, serial: str, plugged: bool = True, **kwargs) -> EmulatedBox:
        box = EmulatedBox(self, serial, **kwargs)
        self.boxes.append(box)
        if plugged:
            box.replug()
        return box

    def module(self, name: str = "hidraw", visible: bool = True) -> EmulatedHidModule:
        """The bus as seen through cython-hidapi's ``hidraw`` or ``hid`` module."""
        return EmulatedHidModule(self, name, visible)

    def kernel_timeout(self, module_name: str) -> float:
        """Real seconds the kernel lets a transfer block: usbhid's USB_CTRL_SET_TIMEOUT (5 s)
        for hidraw, hidapi-libusb's 1 s for hid; one value for both if given."""
        if self._kernel_timeout is not None:
            return self._kernel_timeout
        return 5.0 if module_name == "hidraw" else 1.0

    def port_reset(self, path: bytes) -> str:
        """Reset the box that has ``path`` (as the driver's usbfs reset does); OSError if none."""
        for box in self.boxes:
            if box.plugged and any(path in paths.values() for paths in box.paths.values()):
                box.port_reset()
                return f"emulated reset of {box.serial}"
        raise OSError(f"no USB device for {path!r}")

    def _allocate_paths(self) -> dict[str, dict[int, bytes]]:
        port = self._next_port
        self._next_port += 1
        nodes = range(self._next_node, self._next_node + INTERFACES)
        self._next_node += INTERFACES
        return {"hidraw": {i: f"/dev/hidraw{n}".encode() for i, n in enumerate(nodes)},
                "hid": {i: f"1-{port}:1.{i}".encode() for i in range(INTERFACES)}}


class EmulatedHidModule:
    """Stands in for ``import hidraw`` or ``import hid`` (cython-hidapi 0.15)."""

    def __init__(self, bus: EmulatedBus, name: str, visible: bool = True) -> None:
        if name not in QUEUE_LENGTH:
            raise ValueError("name must be 'hidraw' or 'hid'")
        self.__name__ = name
        self.bus = bus
        self.visible = visible
        self.enumerations = 0

    def version_str(self) -> str:
        return "0.15.0 (emulated)"

    def enumerate(self, vendor_id: int = 0, product_id: int = 0) -> list[dict]:
        self.enumerations += 1
        if not self.visible:
            return []
        out = []
        for box in self.bus.boxes:
            if not box.plugged or (vendor_id and vendor_id != VENDOR_ID) or (
                    product_id and product_id != box.product_id):
                continue
            for i in range(INTERFACES):
                out.append({"path": box.paths[self.__name__][i], "vendor_id": VENDOR_ID,
                            "product_id": box.product_id, "serial_number": box.serial,
                            "release_number": 0x0100, "manufacturer_string": "MCC",
                            "product_string": "USB-1208FS", "usage_page": 0xFF00,
                            "usage": 0x0001, "interface_number": i, "bus_type": 1})
        return out[::-1] if self.bus.reverse_order else out

    def device(self) -> EmulatedDevice:
        return EmulatedDevice(self)


class EmulatedDevice:
    """Stands in for ``hid.device()``."""

    def __init__(self, module: EmulatedHidModule) -> None:
        self._module = module
        self._box: EmulatedBox | None = None
        self._connection = 0
        self.interface = -1
        self._nonblocking = False
        self._queue: deque = deque(maxlen=QUEUE_LENGTH[module.__name__])
        self._error = "Success" if module.__name__ == "hidraw" else ""
        self.writes = 0
        self.reads = 0

    # ---- helpers -------------------------------------------------------------------------
    @property
    def _libusb(self) -> bool:
        return self._module.__name__ == "hid"

    def _need_open(self) -> EmulatedBox:
        if self._box is None:
            raise ValueError("not open")
        return self._box

    def _alive(self) -> bool:
        box = self._box
        return box is not None and box.plugged and box.connection == self._connection and (
            self in box._handles)

    # ---- the cython-hidapi API -----------------------------------------------------------
    def open_path(self, path: bytes) -> None:
        if self._box is not None:
            raise RuntimeError("already open")
        if not isinstance(path, bytes):
            raise TypeError("expected bytes")
        if not self._module.visible:
            raise OSError("open failed")
        for box in self._module.bus.boxes:
            if not box.plugged:
                continue
            for i, p in box.paths[self._module.__name__].items():
                if p != path:
                    continue
                if box.deny_open:
                    raise OSError("open failed")
                if self._libusb and any(h.interface == i and h._libusb for h in box._handles):
                    raise OSError("open failed")  # libusb: the interface is claimed
                self._box, self._connection, self.interface = box, box.connection, i
                box._handles.append(self)
                return
        raise OSError("open failed")

    def open(self, vendor_id: int = 0, product_id: int = 0, serial_number=None) -> None:
        """Opens the first matching interface, whichever it is (as hid_open does)."""
        for e in self._module.enumerate(vendor_id, product_id):
            if serial_number is None or e["serial_number"] == serial_number:
                return self.open_path(e["path"])
        raise OSError("open failed")

    def close(self) -> None:
        box, self._box = self._box, None
        if box is not None and self in box._handles:
            box._handles.remove(self)
        self._queue.clear()

    def write(self, buff) -> int:
        box = self._need_open()
        data = bytes(buff)
        self.writes += 1
        if not self._alive():
            self._error = "No such device" if not self._libusb else ""
            return -1
        if not self._libusb and len(data) < 2:
            self._error = "Invalid argument"  # hidraw: "passed too short report"
            return -1
        timeout = self._module.bus.kernel_timeout(self._module.__name__)
        if not box._ep0.acquire(timeout=timeout):  # queued behind a stalled transfer
            self._error = "Connection timed out" if not self._libusb else ""
            return -1
        try:
            return self._write_on_ep0(box, data, timeout)
        finally:
            box._ep0.release()

    def _write_on_ep0(self, box: EmulatedBox, data: bytes, timeout: float) -> int:
        if box._next_write_stalls():
            why = box._stall(timeout)
            if why != "released":
                self._error = {"timeout": "Connection timed out"}.get(why, "No such device")
                return -1
        if not self._alive():
            self._error = "No such device" if not self._libusb else ""
            return -1
        if box._write_failures > 0:
            box._write_failures -= 1
            self._error = "Broken pipe" if not self._libusb else ""
            return -1
        box._command(self.interface, data)
        return len(data)

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        box = self._need_open()
        self.reads += 1
        if not self._alive():
            raise OSError("read error")
        if box._next_read_stalls():
            box._stall(self._module.bus.kernel_timeout(self._module.__name__))
            if not self._alive():
                raise OSError("read error")
            return []
        if self._queue:
            return list(self._queue.popleft()[:max_length])
        if box.spam_report is not None and self.interface == 0:
            return list(box.spam_report[:max_length])
        if timeout_ms > 0:
            self._module.bus.sleep(timeout_ms / 1000.0)
            if not self._alive():
                raise OSError("read error")
            return list(self._queue.popleft()[:max_length]) if self._queue else []
        if self._nonblocking:
            return []
        raise EmulatorMisuse("read() with timeout_ms <= 0 on a blocking handle and nothing "
                             "queued: the real call would block forever")

    def set_nonblocking(self, v) -> int:
        self._need_open()
        self._nonblocking = bool(v)
        return 0

    def get_serial_number_string(self) -> str:
        box = self._need_open()
        if not self._alive():
            raise OSError("get serial number string error")
        return box.serial

    def get_manufacturer_string(self) -> str:
        self._need_open()
        if not self._alive():
            raise OSError("get manufacturer string error")
        return "MCC"

    def get_product_string(self) -> str:
        self._need_open()
        if not self._alive():
            raise OSError("get product string error")
        return "USB-1208FS"

    def get_input_report(self, report_id: int, max_length: int) -> list[int]:
        self._need_open()
        raise OSError("read error")  # the device stalls GET_REPORT

    def error(self) -> str:
        if self._libusb:
            return "hid_error is not implemented yet"  # what the real 0.15 'hid' says
        return self._error
