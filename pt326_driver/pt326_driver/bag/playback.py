"""What ``play`` publishes, and when: a recorded run as a bench. Plain Python; no ROS.

A PT326 bag holds one bench's topics under the namespace it was recorded in (``/temperature``
or ``/bench2/temperature``, ...). :func:`bench_topics` finds that namespace (from the
``temperature`` topic) and maps each of the graph's topics to its name *relative* to it, so
the player publishes them in its own namespace (``--ros-args -r __ns:=/replay1``).
``/diagnostics`` is not replayed: old statuses of nodes that are not running would pass for
live ones; the player states its own.

:class:`Playback` paces the messages on the recording's own clock: message ``k`` is due
``(t_k - t_0) / rate`` seconds of wall time after the start, whatever the recording's stamps
(sim time of a lock-step run, or the wall time of a bench); with ``loop`` it starts again
after the last one. Messages keep their recorded bytes (CDR), stamps included.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from pathlib import Path

from rosbags.highlevel import AnyReader

from pt326_driver.bag.bag_io import GRAPH_TOPICS, TYPESTORE

#: The bench topics a replay publishes (relative names), and their types.
REPLAYED = {name: kind for name, kind in GRAPH_TOPICS.items() if not name.startswith("/")}


def bench_topics(topics: dict[str, str]) -> tuple[str, dict[str, str]]:
    """(the recorded bench's namespace, {bag topic: relative name}) for a bag's
    ``{topic: type}``; ValueError when the bag holds no PT326 bench."""
    temps = sorted(t for t, kind in topics.items()
                   if t.rsplit("/", 1)[-1] == "temperature" and kind == REPLAYED["temperature"])
    if not temps:
        raise ValueError("the bag has no temperature topic of type sensor_msgs/msg/Temperature"
                         f": not a PT326 run (its topics: {', '.join(sorted(topics)) or 'none'})")
    if len(temps) > 1:
        raise ValueError(f"the bag holds several benches ({', '.join(temps)}); play one bag "
                         "per bench")
    namespace = temps[0][: -len("temperature")].rstrip("/") or "/"
    prefix = "" if namespace == "/" else namespace
    mapping = {}
    for name, kind in REPLAYED.items():
        topic = f"{prefix}/{name}"
        if topics.get(topic) == kind:
            mapping[topic] = name
    return namespace, mapping


@dataclass(frozen=True)
class Recorded:
    t_ns: int      # the bag's receive time
    topic: str     # relative name
    data: bytes    # the recorded CDR bytes


def read_run(path: str | Path) -> tuple[str, list[Recorded]]:
    """The recorded namespace and the bench's messages of a bag, in time order; ValueError
    (with the reason) when it cannot be read or holds no bench."""
    try:
        with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
            namespace, mapping = bench_topics({c.topic: c.msgtype for c in reader.connections})
            conns = [c for c in reader.connections if c.topic in mapping]
            messages = [Recorded(t, mapping[c.topic], bytes(raw))
                        for c, t, raw in reader.messages(connections=conns)]
    except ValueError:
        raise
    except Exception as exc:  # rosbags' own errors: a missing or damaged bag
        raise ValueError(f"cannot read the bag {path}: {exc}") from None
    if not messages:
        raise ValueError(f"the bag {path} has no messages on the bench's topics")
    messages.sort(key=lambda m: m.t_ns)
    return namespace, messages


class Playback:
    """The messages due at each wall time (seconds, any monotonic clock)."""

    def __init__(self, messages: list[Recorded], rate: float = 1.0, loop: bool = False) -> None:
        if not messages:
            raise ValueError("nothing to play")
        if not rate > 0:
            raise ValueError(f"the rate must be above 0, got {rate}")
        self.messages, self.rate, self.loop = messages, rate, loop
        t0 = messages[0].t_ns
        self._due = [(m.t_ns - t0) * 1e-9 / rate for m in messages]  # s after the start
        self.duration_s = self._due[-1]
        self.started_at: float | None = None
        self.next = 0
        self.rounds = 0  # completed passes

    def due(self, now: float) -> list[Recorded]:
        """The messages due by ``now`` not yet handed out (the first call starts the clock)."""
        if self.started_at is None:
            self.started_at = now
        out: list[Recorded] = []
        while True:
            stop = bisect_right(self._due, now - self.started_at, lo=self.next)
            out += self.messages[self.next:stop]
            self.next = stop
            if self.next < len(self.messages) or not self.loop:
                return out
            # the last one is out: start again one sample period later
            gap = self._due[1] - self._due[0] if len(self._due) > 1 else 0.1
            self.started_at += max(self.duration_s + gap, 0.01)
            self.next, self.rounds = 0, self.rounds + 1
            if now < self.started_at:
                return out

    @property
    def finished(self) -> bool:
        return not self.loop and self.next >= len(self.messages)

    def position_s(self, now: float) -> float:
        """Where the playback is in the recording (s of recorded time)."""
        if self.started_at is None:
            return 0.0
        return min(self.duration_s, max(0.0, now - self.started_at)) * self.rate
