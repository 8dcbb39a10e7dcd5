"""What the driver node needs from a bench: write the heater command, read the measured signal.

Plain Python; no ROS. A backend is opened once, then used once per sample::

    backend.open()                  # 0 V written before anything else
    backend.write_output(volts)     # DAQ analog-output volts, already clamped by the driver
    backend.advance(dt)             # a simulated bench lets time pass; real hardware: no-op
    volts = backend.read_input()    # measured signal (V)
    backend.close()                 # 0 V written, device released

Real hardware raises :class:`BackendError` (with a message a user can act on) on any I/O
failure; the driver turns that into diagnostics and keeps the heater safe.
"""

from __future__ import annotations

from abc import ABC, abstractmethod


class BackendError(RuntimeError):
    """The bench cannot be reached or answered wrongly; the message says what to do."""


class Backend(ABC):
    #: True when time is simulated (the driver may then run in lock-step and publish /clock).
    simulated: bool = False

    @abstractmethod
    def open(self) -> None:
        """Connect and write 0 V."""

    @abstractmethod
    def write_output(self, volts: float) -> None:
        """Hold ``volts`` on the heater's analog output until the next write."""

    @abstractmethod
    def read_input(self) -> float:
        """One reading of the measured signal, volts."""

    def advance(self, dt: float) -> None:  # noqa: B027 - a real bench has nothing to do
        """Let ``dt`` seconds pass on a simulated bench; real time passes by itself."""

    @abstractmethod
    def close(self) -> None:
        """Write 0 V and release the device; safe to call twice."""

    def describe(self) -> dict[str, str]:
        """Key facts for diagnostics (device, serial, ...)."""
        return {}
