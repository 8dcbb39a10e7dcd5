"""One open USB-1208FS: send commands, match replies, every call within a deadline. No policy
(no 0 V on open: that is the backend's), no ROS.

One command
    Replies queue up on interface 0, so before a command that has a reply the handle is
    drained (it is kept non-blocking, so ``read(64)`` returns ``[]`` when empty), then the
    command is written with ``write()``, whose return value is checked (it returns -1 on
    error and never raises), then reports are read with ``read(64, ms)`` until one starts
    with the command's code, within ``timeout`` seconds. ``read`` raises OSError after an
    unplug; that, a failed write, a timeout or a malformed reply all become BackendError.

Deadlines
    Every call on the handle (open, each command with its reply, close) runs on the handle's
    own :class:`~.io_worker.IoWorker` and may take at most ``io_deadline`` seconds. A call that
    takes longer (the box is plugged but hung: the kernel lets a write block up to 5 s on
    hidraw, 1 s on libusb) raises :class:`~.io_worker.DeadlineMissed`; the device is then
    *hung*: it takes no further call, and when the stuck call returns the worker writes
    :attr:`Usb1208fsDevice.safe_request` (the backend sets it to 0 V) and closes the handle.
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Callable

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.backends.io_worker import DeadlineMissed, IoWorker
from pt326_driver.bench.backends.usb1208fs_help import udev_hint
from pt326_driver.bench.backends.usb1208fs_hid import BoxInfo
from pt326_driver.bench.backends.usb1208fs_protocol import (
    READ_LENGTH,
    Command,
    DeviceStatus,
    InputRange,
    ProtocolError,
    ain_request,
    aout_request,
    blink_led_request,
    decode_ain_reply,
    decode_status_reply,
    get_status_request,
    reply_matches,
)

#: More unexpected reports than this in one command means the box is not answering sanely
#: (the kernel buffers at most 64 per handle).
MAX_DISCARDED_REPORTS = 256
#: Seconds any one call on the handle may take before the box is given up as hung.
DEFAULT_IO_DEADLINE = 0.5


class Usb1208fsDevice:
    """An open interface-0 handle. Used by the backend and by ``blink_daq``. Every failure
    raises BackendError; after one, the handle should be closed and the box re-enumerated."""

    def __init__(self, box: BoxInfo, timeout: float = 0.2,
                 clock: Callable[[], float] = time.monotonic,
                 io_deadline: float = DEFAULT_IO_DEADLINE) -> None:
        self.box = box
        self.timeout = float(timeout)
        self.io_deadline = max(float(io_deadline), self.timeout)
        self._clock = clock
        self._handle = None
        self._worker: IoWorker | None = None
        #: written by the worker after a stuck call returns, before it closes the handle
        self.safe_request: bytes | None = None
        self.discarded_reports = 0  # stale or unexpected reports thrown away, in total

    # -- state --
    @property
    def is_open(self) -> bool:
        return self._handle is not None and not self.hung

    @property
    def hung(self) -> bool:
        """A call missed its deadline: the handle is given up (see the module docstring)."""
        return self._worker is not None and self._worker.abandoned

    @property
    def worker(self) -> IoWorker | None:
        return self._worker

    # -- open / close --
    def open(self) -> None:
        if self._worker is not None:
            return
        self._worker = IoWorker(f"usb1208fs {self.box.serial or self.box.path_text}")
        # a device dropped without close() must not leave its idle worker thread behind
        weakref.finalize(self, self._worker.finish)
        try:
            self._run(self._open_handle, "opening")
        except DeadlineMissed:
            raise  # the worker closes the handle if open_path ever returns one
        except BackendError:
            self._worker.finish()
            raise

    def _open_handle(self) -> None:
        """On the worker; the handle is kept only once it is configured."""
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
        """Release the handle (on its worker, within the deadline); never raises."""
        worker, self._worker = self._worker, None
        if worker is None:
            return
        if not worker.abandoned:
            try:
                worker.call(self._close_handle, self.io_deadline, "closing")
            except BackendError:
                pass
        worker.finish(self._cleanup)

    def _close_handle(self) -> None:
        handle, self._handle = self._handle, None
        if handle is not None:
            _close_quietly(handle)

    def _cleanup(self) -> None:
        """On the worker, after a stuck call: the safe command if it can go, then close."""
        handle = self._handle
        if handle is not None and self.safe_request is not None:
            try:
                handle.write(self.safe_request)
            except Exception:
                pass
        self._close_handle()

    # -- calls through the worker --
    def _run(self, fn: Callable, what: str):
        worker = self._worker
        if worker is None:
            raise BackendError(f"{self.box.label} is not open")
        try:
            return worker.call(fn, self.io_deadline, what)
        except DeadlineMissed as exc:
            if worker.abandoned:
                worker.finish(self._cleanup)
            raise DeadlineMissed(
                f"{self.box.label} is hung: {exc}. Given up; it is reset and reopened (0 V "
                "first) when it answers again.") from exc

    def _need_open(self):
        if self._handle is None:
            raise BackendError(f"{self.box.label} is not open")
        return self._handle

    def _lost(self, what: str, exc: Exception) -> BackendError:
        return BackendError(f"lost {self.box.label} while {what} ({exc}): unplugged, or a USB "
                            "error. It is reopened when it is back.")

    # -- on the worker: the I/O itself --
    def _drain(self) -> int:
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

    def _send(self, request: bytes) -> None:
        """Write one command (its first byte is the report ID); check what write() says."""
        handle = self._need_open()
        name = command_name(request[0])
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

    def _transact(self, request: bytes) -> list[int]:
        """Drain, send ``request``, return the first report that answers it (ID byte first)."""
        self._drain()
        self._send(request)
        handle, command = self._handle, request[0]
        deadline = self._clock() + self.timeout
        skipped = 0
        while True:
            remaining_ms = math.ceil((deadline - self._clock()) * 1000.0)
            if remaining_ms <= 0:
                raise BackendError(
                    f"{self.box.label} did not answer {command_name(command)} within "
                    f"{self.timeout * 1000:.0f} ms ({skipped} other reports seen). Check the "
                    "USB cable and hub; usb1208fs.timeout sets the wait.")
            try:
                report = handle.read(READ_LENGTH, remaining_ms)
            except (OSError, ValueError) as exc:
                raise self._lost(f"waiting for the reply to {command_name(command)}",
                                 exc) from exc
            if not report:
                continue  # timed out for this slice; the loop checks the deadline
            if reply_matches(report, command):
                return list(report)
            skipped += 1
            self.discarded_reports += 1
            if skipped > MAX_DISCARDED_REPORTS:
                raise BackendError(f"{self.box.label} sent {skipped} reports that do not answer "
                                   f"{command_name(command)}; is another program using it?")

    def _handle_error(self) -> str:
        try:
            return str(self._handle.error()) if self._handle is not None else "not open"
        except Exception:
            return "unknown error"

    # -- the public calls, each within the deadline --
    def drain(self) -> int:
        return self._run(self._drain, "draining stale reports")

    def send(self, request: bytes) -> None:
        self._run(lambda: self._send(request), f"sending {command_name(request[0])}")

    def transact(self, request: bytes) -> list[int]:
        return self._run(lambda: self._transact(request),
                         f"{command_name(request[0])} and its reply")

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
    except Exception:
        pass


def command_name(code: int) -> str:
    try:
        return f"{Command(code).name} (0x{code:02x})"
    except ValueError:
        return f"command 0x{code:02x}"


__all__ = ["DEFAULT_IO_DEADLINE", "MAX_DISCARDED_REPORTS", "Usb1208fsDevice", "command_name"]
