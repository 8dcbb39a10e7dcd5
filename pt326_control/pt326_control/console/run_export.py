"""A recorded run for download: the MCAP file as it is, and a CSV of its samples. Plain
Python; no ROS (the bag is read with rosbags, ``bag_io.read_messages``).

The CSV has one row per ``temperature`` sample (its stamp, s from the first) and a column per
scalar topic of the bench: each holds the topic's last value at or before the row's time (a
zero-order hold, as the loop saw it), empty before the topic's first message.
"""

from __future__ import annotations

import bisect
import csv
import io
import zipfile
from pathlib import Path

from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_driver.ros import topics

#: the CSV's columns after time_s, in this order (the bench's scalar topics)
CSV_TOPICS = (topics.TEMPERATURE, topics.SETPOINT, topics.ACTUATOR_COMMAND,
              topics.APPLIED_COMMAND, topics.VOLTAGE, topics.ACTIVE_REGION)


def mcap_download(bag: Path) -> tuple[str, bytes | Path]:
    """(file name, the file's path or a zip's bytes): the bag's one ``.mcap`` file, else the
    bag directory zipped (several files, or a bag of another storage)."""
    bag = Path(bag)
    files = sorted(p for p in bag.iterdir() if p.is_file())
    mcaps = [p for p in files if p.suffix == ".mcap"]
    if len(mcaps) == 1:
        return mcaps[0].name, mcaps[0]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in files:
            z.write(p, f"{bag.name}/{p.name}")
    return f"{bag.name}.zip", buf.getvalue()


def columns(samples: dict[str, tuple[list[float], list[float]]], clock: str
            ) -> tuple[list[str], list[list]]:
    """Header and rows: one row per time of ``clock``'s series, each other series' last value
    at or before it (None before its first). ``samples``: {name: (times, values)}."""
    t_clock = samples[clock][0]
    names = [n for n in samples]
    rows = []
    for i, t in enumerate(t_clock):
        row: list = [t]
        for n in names:
            ts, vs = samples[n]
            if n == clock:
                row.append(vs[i])
                continue
            j = bisect.bisect_right(ts, t + 1e-9) - 1
            row.append(vs[j] if j >= 0 else None)
        rows.append(row)
    return ["time_s", *names], rows


def write_csv(header: list[str], rows: list[list]) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if v is None else (f"{v:.6g}" if isinstance(v, float) else v)
                    for v in row])
    return out.getvalue()


def bag_csv(bag: Path, namespace: str) -> str:
    """The bag's samples of bench ``namespace`` as CSV text (ValueError: no temperature)."""
    names = {t.in_namespace(namespace): t.name for t in CSV_TOPICS}
    messages = read_messages(bag, set(names))
    if not messages.get(topics.TEMPERATURE.in_namespace(namespace)):
        raise ValueError(f"{bag} holds no {topics.TEMPERATURE.in_namespace(namespace)} sample")
    temps = messages[topics.TEMPERATURE.in_namespace(namespace)]
    # the temperature's stamps (sample time); the other topics by the bag's receive time,
    # put on the same clock through the temperature's first (stamp - receive) offset
    first_ns, first = temps[0][0], temps[0][1]
    offset = first.header.stamp.sec + first.header.stamp.nanosec * 1e-9 - first_ns * 1e-9
    t0 = offset + first_ns * 1e-9
    samples = {}
    for full, name in names.items():
        s = scalar_series(messages, full)
        if not len(s.t) and name != topics.TEMPERATURE.name:
            samples[name] = ([], [])
            continue
        t = s.t if name == topics.TEMPERATURE.name else s.t + offset
        samples[name] = ([round(x - t0, 6) for x in t], [float(v) for v in s.y])
    return write_csv(*columns(samples, topics.TEMPERATURE.name))
