"""A recorded experiment as sampled arrays: input u[k], output y[k] at t_k. No ROS.

Two sources:

* a rosbag2 bag directory (MCAP or sqlite3 storage, as written by ``step_test`` or
  ``ros2 bag record``), read with ``rosbags`` through :mod:`pt326_driver.recording`. The output
  is ``/temperature`` (sensor_msgs/Temperature, timed by its header stamp: the sample time);
  the input is ``/actuator_command`` (the command answering each sample). Each command is
  placed on the sample it answers: u[k] is the last command stamped no later than
  ``t_k + Ts/2`` (a lock-step bag stamps the answer at t_k itself, a real-time one a few
  milliseconds after it). Samples before the first command are dropped. When
  ``/applied_command`` is in the bag, the values the driver really wrote are compared with the
  commands and a difference (clamp, watchdog, over-temperature trip) is reported.
* a CSV file with columns ``t, u, y`` (a header row is optional; ``#`` lines are comments),
  e.g. ``t_s,u_heater_V,y_thermocouple_V``.

Either way u[k] is taken as held over ``[t_k, t_k+1)`` and y[k] as measured at t_k (the
driver's timing; see :mod:`process_models`). The samples must be (nearly) uniform.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cli_support import InputError

MIN_SAMPLES = 10


class RecordingError(InputError):
    """A recording that cannot be read or used; the message says why."""


@dataclass
class RecordedData:
    t: np.ndarray  # s from the first sample
    u: np.ndarray  # input held over [t_k, t_k+1)
    y: np.ndarray  # output measured at t_k
    sample_time: float
    source: str
    input_name: str = "u"
    output_name: str = "y"
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t)


def load_recording(path: str | Path, input_topic: str = "/actuator_command",
                   output_topic: str = "/temperature") -> RecordedData:
    """A bag directory (or a bag's metadata.yaml / storage file) or a CSV file."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"no such file or directory: {path}")
    if path.is_dir() or path.suffix in (".mcap", ".db3") or path.name == "metadata.yaml":
        bag = path if path.is_dir() else path.parent
        return read_bag(bag, input_topic, output_topic)
    return read_csv(path)


def read_bag(path: Path, input_topic: str = "/actuator_command",
             output_topic: str = "/temperature") -> RecordedData:
    from pt326_driver.recording import read_messages, scalar_series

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
    applied = scalar_series(messages, "/applied_command")
    if len(applied.t) and input_topic != "/applied_command":
        lo, hi = uk.min(), uk.max()
        inside = applied.y[(applied.t >= t[0]) & (applied.t <= t[-1] + ts / 2)]
        changed = inside[(inside < lo - 1e-6) | (inside > hi + 1e-6)]
        if len(changed):
            notes.append(f"the driver applied values outside the commanded {lo:g}..{hi:g} V on "
                         f"{len(changed)} samples (clamp, watchdog or trip): check the run")
    return RecordedData(t - t[0], uk, yv, ts, str(path), input_topic, output_topic, notes)


def read_csv(path: Path) -> RecordedData:
    lines = [ln for ln in path.read_text().splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    rows = list(csv.reader(lines))
    if not rows:
        raise RecordingError(f"{path}: empty")
    names = ["t", "u", "y"]
    try:
        [float(v) for v in rows[0][:3]]
    except ValueError:
        names = [h.strip() for h in rows[0][:3]]
        rows = rows[1:]
    try:
        data = np.array([[float(v) for v in r[:3]] for r in rows], dtype=float)
    except ValueError as exc:
        raise RecordingError(f"{path}: not a CSV of numbers t,u,y ({exc})") from None
    if data.ndim != 2 or data.shape[1] != 3:
        raise RecordingError(f"{path}: need three columns t, u, y")
    if len(data) < MIN_SAMPLES:
        raise RecordingError(f"{path}: {len(data)} rows; need at least {MIN_SAMPLES}")
    if not np.all(np.isfinite(data)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0]) + 1
        raise RecordingError(f"{path}: non-finite value in data row {bad}")
    t, u, y = data.T
    ts = _sample_time(t, str(path))
    return RecordedData(t - t[0], u, y, ts, str(path), names[1], names[2])


def _sample_time(t: np.ndarray, source: str) -> float:
    if len(t) < MIN_SAMPLES:
        raise RecordingError(f"{source}: {len(t)} samples; need at least {MIN_SAMPLES}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise RecordingError(f"{source}: sample times must increase")
    ts = round(float(np.median(dt)), 9)  # stamps are integer nanoseconds
    if not (ts > 0 and math.isfinite(ts)):
        raise RecordingError(f"{source}: cannot tell the sample time")
    if np.max(np.abs(dt - ts)) > 0.5 * ts:
        worst = float(dt[np.argmax(np.abs(dt - ts))])
        raise RecordingError(f"{source}: irregular sampling (sample time {ts:g} s, but one "
                             f"interval is {worst:g} s): samples are missing")
    return ts
