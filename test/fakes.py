"""The tests' stand-ins for a DAQ backend, in one place.

* :class:`ScriptedBench`: no plant. Its readings come from a script (then a constant), every
  call is recorded, and any operation can be made to fail with a :class:`BackendError`, as a
  DAQ that is unplugged, answers wrongly or cannot be closed.
* :class:`SpyBench`: the simulated PT326 behind the backend interface, with every value the
  driver wrote kept (optionally only the last ``keep``); its writes can be made to fail
  (``broken``), as a DAQ that goes away while the plant goes on.

Both keep to the :class:`Backend` contract: ``open`` and ``close`` put the heater at 0 V.
"""

from __future__ import annotations

from collections import deque

from pt326_driver.bench.backends.base import Backend, BackendError
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_sim.plant import PT326Plant

#: the operations of a backend that can fail (``advance`` only lets simulated time pass)
OPERATIONS = frozenset({"open", "write", "read", "close"})


class Record(deque):
    """A deque (optionally bounded) that also slices like a list."""

    def __getitem__(self, i):
        return list(self)[i] if isinstance(i, slice) else super().__getitem__(i)


class ScriptedBench(Backend):
    """A bench without a plant: readings from ``readings`` (in order), then ``signal``.

    ``calls``: every call, as ``("open",)``, ``("write", volts)``, ``("read",)``,
    ``("advance", dt)``, ``("close",)``. ``fail``: the operations that raise
    ``BackendError("<operation> failed")`` instead (their calls are not recorded);
    ``fail_all()`` / ``fail_all(False)`` for a DAQ unplugged and plugged in again.
    """

    def __init__(self, readings=(), signal: float = 1.0, simulated: bool = True,
                 describe: dict[str, str] | None = None) -> None:
        self.readings = list(readings)
        self.signal = signal
        self.simulated = simulated
        self.calls: list[tuple] = []
        self.fail: set[str] = set()
        self._describe = {"backend": "test"} if describe is None else describe

    def fail_all(self, failing: bool = True) -> None:
        self.fail = set(OPERATIONS) if failing else set()

    def _do(self, what: str, *args) -> None:
        if what in self.fail:
            raise BackendError(f"{what} failed")
        self.calls.append((what, *args))

    def open(self) -> None:
        self._do("open")

    def write_output(self, volts: float) -> None:
        self._do("write", volts)

    def read_input(self) -> float:
        self._do("read")
        return self.readings.pop(0) if self.readings else self.signal

    def advance(self, dt: float) -> None:
        self.calls.append(("advance", dt))

    def close(self) -> None:
        self._do("close")

    def describe(self) -> dict[str, str]:
        return dict(self._describe)

    @property
    def writes(self) -> list[float]:
        """The volts of every successful ``write_output``."""
        return [c[1] for c in self.calls if c[0] == "write"]

    @property
    def heater(self) -> list[float]:
        """The heater's voltage after each successful call that sets it: 0 V at every open
        and close, and every write."""
        return [c[1] if c[0] == "write" else 0.0 for c in self.calls
                if c[0] in ("open", "write", "close")]

    @property
    def opens(self) -> int:
        return sum(c[0] == "open" for c in self.calls)

    @property
    def closes(self) -> int:
        return sum(c[0] == "close" for c in self.calls)


class SpyBench(SimulatedBackend):
    """The simulated PT326, keeping every value written (``writes``) and the calls that
    write or close (``calls``: ``("write", v)``, ``("write failed", v)``, ``("close",)``).
    While ``broken``, a write raises ``BackendError("DAQ gone")`` and leaves the plant's
    input as it was."""

    def __init__(self, plant: PT326Plant | None = None, keep: int | None = None) -> None:
        super().__init__(plant or PT326Plant())
        self.writes = Record(maxlen=keep)
        self.calls: list | Record = [] if keep is None else Record(maxlen=keep)
        self.broken = False

    def write_output(self, volts: float) -> None:
        if self.broken:
            self.calls.append(("write failed", volts))
            raise BackendError("DAQ gone")
        self.calls.append(("write", volts))
        self.writes.append(volts)
        super().write_output(volts)

    def close(self) -> None:
        self.calls.append(("close",))
        super().close()
