"""A recorded experiment as sampled arrays: input u[k], output y[k] at t_k. No ROS.

Two sources:

* a rosbag2 bag directory (MCAP or sqlite3 storage, as written by ``step_test`` or
  ``ros2 bag record``), read with ``rosbags`` through :mod:`pt326_driver.bag.bag_io`. The output
  is ``/temperature`` (sensor_msgs/Temperature, timed by its header stamp: the sample time);
  the input is ``/actuator_command`` (the command answering each sample). Each command is
  placed on the sample it answers: u[k] is the last command stamped no later than
  ``t_k + Ts/2`` (a lock-step bag stamps the answer at t_k itself, a real-time one a few
  milliseconds after it). Samples before the first command are dropped. When
  ``/applied_command`` is in the bag, the values the driver really wrote are compared with the
  commands and a difference (clamp, watchdog, over-temperature trip) is reported.
* a CSV file (:mod:`csv_recording`: columns by name or number, every bad row by its line).

Either way u[k] is taken as held over ``[t_k, t_k+1)`` and y[k] as measured at t_k (the
driver's timing; see :mod:`process_models`). The samples must be uniform: a gap, a repeated
or a backward time is refused with where it is. Times are kept as in the file (a bag's: from
its first sample), so that reports name the times a user sees in the file. A sample time that
looks like milliseconds read as seconds is warned about.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pt326_driver.ros.topics import ACTUATOR_COMMAND, APPLIED_COMMAND, TEMPERATURE
from pt326_identification.cli_support import InputError
from pt326_identification.identification.csv_reader import CsvColumns, read_table, unit_of

#: The graph's topics in a bag of a bench in the root namespace (``step_test``, ``record``)
INPUT_TOPIC, OUTPUT_TOPIC, APPLIED_TOPIC = (t.in_namespace("/") for t in (
    ACTUATOR_COMMAND, TEMPERATURE, APPLIED_COMMAND))
MIN_SAMPLES = 10
#: Sample times (read as s) that are typical millisecond periods of a logger
MS_LIKE = (10, 20, 25, 40, 50, 100, 200, 250, 500, 1000)


class RecordingError(InputError):
    """A recording that cannot be read or used; the message says why."""


@dataclass
class RecordedData:
    t: np.ndarray  # s, as in the file (a bag: from its first sample)
    u: np.ndarray  # input held over [t_k, t_k+1)
    y: np.ndarray  # output measured at t_k
    sample_time: float
    source: str
    input_name: str = "u"
    output_name: str = "y"
    notes: list[str] = field(default_factory=list)
    input_unit: str = ""
    output_unit: str = ""
    #: "pt326" when the recording is of this project's bench (a bag of the graph's topics, or
    #: the user says so), else "other"
    plant: str = "other"
    warnings: list[str] = field(default_factory=list)  # about the data themselves
    lines: np.ndarray | None = None  # CSV: the file line of each sample

    def __len__(self) -> int:
        return len(self.t)

    def where(self, k: int) -> str:
        """Sample ``k`` as a user finds it: its line in the file, or its time."""
        if self.lines is not None:
            return f"line {int(self.lines[k])}"
        return f"t = {self.t[k]:g} s"


def load_recording(path: str | Path, input_topic: str = INPUT_TOPIC,
                   output_topic: str = OUTPUT_TOPIC,
                   columns: CsvColumns = CsvColumns()) -> RecordedData:
    """A bag directory (or a bag's metadata.yaml / storage file) or a CSV file."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"no such file or directory: {path}")
    if path.is_dir() or path.suffix in (".mcap", ".db3") or path.name == "metadata.yaml":
        bag = path if path.is_dir() else path.parent
        return read_bag(bag, input_topic, output_topic)
    return read_csv(path, columns)


def read_bag(path: Path, input_topic: str = INPUT_TOPIC,
             output_topic: str = OUTPUT_TOPIC) -> RecordedData:
    from pt326_driver.bag.bag_io import read_messages, scalar_series

    if not (path / "metadata.yaml").is_file():
        raise RecordingError(f"{path} is not a rosbag2 bag (no metadata.yaml)")
    try:
        messages = read_messages(path)
    except Exception as exc:  # rosbags raises its own types for broken bags
        raise RecordingError(f"cannot read the bag {path}: {exc}") from None
    y = scalar_series(messages, output_topic)
    u = scalar_series(messages, input_topic)
    have = ", ".join(sorted(messages)) or "none"
    if len(y.t) == 0:
        raise RecordingError(f"{path}: no messages on {output_topic} (topics: {have})")
    if len(u.t) == 0:
        raise RecordingError(f"{path}: no messages on {input_topic} (topics: {have})")
    order = np.argsort(y.t, kind="stable")
    t, yv = y.t[order], y.y[order]
    ts = _sample_time(t, str(path))
    order_u = np.argsort(u.t, kind="stable")
    ut, uv = u.t[order_u], u.y[order_u]
    idx = np.searchsorted(ut, t + ts / 2, side="right") - 1  # the command answering t_k
    keep = idx >= 0
    if keep.sum() < MIN_SAMPLES:
        raise RecordingError(f"{path}: fewer than {MIN_SAMPLES} samples have a command")
    t, yv, uk = t[keep], yv[keep], uv[idx[keep]]
    notes = []
    if (~keep).any():
        notes.append(f"{int((~keep).sum())} samples before the first command dropped")
    applied = scalar_series(messages, APPLIED_TOPIC)
    if len(applied.t) and input_topic != APPLIED_TOPIC:
        lo, hi = uk.min(), uk.max()
        inside = applied.y[(applied.t >= t[0]) & (applied.t <= t[-1] + ts / 2)]
        changed = inside[(inside < lo - 1e-6) | (inside > hi + 1e-6)]
        if len(changed):
            notes.append(f"the driver applied values outside the commanded {lo:g}..{hi:g} V on "
                         f"{len(changed)} samples (clamp, watchdog or trip): check the run")
    ours = input_topic in (INPUT_TOPIC, APPLIED_TOPIC) and \
        output_topic == OUTPUT_TOPIC
    return RecordedData(t - t[0], uk, yv, ts, str(path), input_topic, output_topic, notes,
                        "V" if ours else "", "degC" if output_topic == OUTPUT_TOPIC else "",
                        "pt326" if ours else "other")


def read_csv(path: Path, columns: CsvColumns = CsvColumns()) -> RecordedData:
    table = read_table(path, columns)
    if len(table.t) < MIN_SAMPLES:
        raise RecordingError(f"{path}: {len(table.t)} data rows; need at least {MIN_SAMPLES}")
    ts = _sample_time(table.t, str(path), table.lines)
    warnings = []
    looks_ms = _milliseconds(table.names[0], ts, columns.time_unit)
    if looks_ms:
        warnings.append(looks_ms)
    names = [f"{n}" for n in table.names]
    notes = list(table.notes) + [f"columns: time {names[0]!r}, input {names[1]!r}, output "
                                 f"{names[2]!r}"]
    return RecordedData(table.t, table.u, table.y, ts, str(path), names[1], names[2], notes,
                        table.units[1], table.units[2], "other", warnings, table.lines)


def _milliseconds(name: str, ts: float, unit: str) -> str | None:
    """A warning when the time column looks like milliseconds read as seconds."""
    if unit != "s":
        return None
    said_ms = unit_of(name) == "ms" or re.search(r"(^|[_ \[(])(ms|millis)", name.lower())
    whole = ts >= 1 and abs(ts - round(ts)) < 1e-9 and round(ts) in MS_LIKE
    if said_ms or whole:
        why = f"its name {name!r} says ms" if said_ms else f"the sample time is {ts:g} s"
        return (f"the time column looks like milliseconds ({why}); if so, pass --time-unit ms "
                "(time constants are otherwise 1000 times too long)")
    return None


def _sample_time(t: np.ndarray, source: str, lines: np.ndarray | None = None) -> float:
    def at(k: int) -> str:
        return f"line {int(lines[k])}" if lines is not None else f"sample {k + 1}"

    if len(t) < MIN_SAMPLES:
        raise RecordingError(f"{source}: {len(t)} samples; need at least {MIN_SAMPLES}")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if len(bad):
        k = int(bad[0]) + 1
        what = "repeats" if dt[bad[0]] == 0 else "goes backwards"
        raise RecordingError(f"{source}: {at(k)}: time {what} ({t[k - 1]:g} -> {t[k]:g}); "
                             "sample times must increase")
    ts = round(float(np.median(dt)), 9)  # stamps are integer nanoseconds
    if not (ts > 0 and math.isfinite(ts)):
        raise RecordingError(f"{source}: cannot tell the sample time")
    off = np.flatnonzero(np.abs(dt - ts) > 0.5 * ts)
    if len(off):
        k = int(off[0]) + 1
        raise RecordingError(f"{source}: {at(k)}: irregular sampling (sample time {ts:g} s, but "
                             f"{t[k - 1]:g} -> {t[k]:g} is {dt[k - 1]:g} s): a gap, or samples "
                             "missing; cut it out with --start/--end")
    return ts


def window(record: RecordedData, start: float | None, end: float | None) -> RecordedData:
    """The samples with ``start <= t <= end`` (times as in the file)."""
    if start is None and end is None:
        return record
    lo = -math.inf if start is None else start
    hi = math.inf if end is None else end
    if not lo < hi:
        raise RecordingError(f"--start {start:g} must be before --end {end:g}")
    keep = (record.t >= lo) & (record.t <= hi)
    if keep.sum() < MIN_SAMPLES:
        raise RecordingError(f"{record.source}: {int(keep.sum())} samples within --start/--end "
                             f"(the record runs {record.t[0]:g}..{record.t[-1]:g} s); need "
                             f"at least {MIN_SAMPLES}")
    return replace(record, t=record.t[keep], u=record.u[keep], y=record.y[keep],
                   lines=None if record.lines is None else record.lines[keep],
                   notes=record.notes + [f"window {record.t[keep][0]:g}..{record.t[keep][-1]:g} s"
                                         f" ({int(keep.sum())} samples)"])


def decimated(record: RecordedData, factor: int) -> RecordedData:
    """Every ``factor``-th sample (the user's choice: ``--decimate N``, never done silently).
    The held input is sampled too, so an input change between two kept samples moves to the
    next kept one (at most ``(factor - 1) Ts`` later)."""
    if factor == 1:
        return record
    if factor < 1:
        raise RecordingError("--decimate must be a whole number >= 1")
    keep = slice(0, None, factor)
    if len(record.t[keep]) < MIN_SAMPLES:
        raise RecordingError(f"--decimate {factor} leaves fewer than {MIN_SAMPLES} samples")
    return replace(record, t=record.t[keep], u=record.u[keep], y=record.y[keep],
                   sample_time=round(record.sample_time * factor, 9),
                   lines=None if record.lines is None else record.lines[keep],
                   notes=record.notes + [f"decimated by {factor} (--decimate): Ts "
                                         f"{record.sample_time * factor:g} s"])


def check_usable(record: RecordedData) -> None:
    """Refuse data with nothing to identify: a constant output."""
    if np.ptp(record.y) == 0:
        raise RecordingError(f"{record.source}: the output {record.output_name!r} is constant "
                             f"({record.y[0]:g}) over the samples used: nothing to identify")
