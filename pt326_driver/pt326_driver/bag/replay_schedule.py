"""When ``play`` publishes each message of a bag: replay time from bag time. Plain Python; no ROS.

An *instant* is the set of messages recorded at one bag time (a lock-step sample: its voltage,
temperature, command and region share one stamp). Instants are published at their recorded
spacing divided by the ``rate`` (2.0: twice as fast), counted from the moment play begins, so a
late instant (a busy machine) is late alone and the ones after it are on time again.

The window: ``start_s`` and ``end_s`` are seconds from the bag's first message; the first
instant of the window is published at once.

The loop: with ``loop`` the window starts again one *sample period* after its last instant (the
median spacing of the bench's samples, so the looped run keeps its rhythm), pass after pass.
Bag times are not shifted: every pass replays the recorded stamps and, with ``--clock``, the
recorded times, so a restart is time going back to the window's start, the way ROS tools see a
bag start again (rviz and tf2 reset on a jump back in time).

The clock: with ``--clock``, ``play`` publishes ``/clock`` = an instant's bag time just before
that instant's messages, :data:`CLOCK_LEAD_S` ahead (at most half the gap since the instant
before; the first instant :data:`FIRST_CLOCK_LEAD_S` ahead, so nodes on sim time have the
replay's time before its first data), and every publication waits until each subscriber has
it (acknowledged, as ``ros2 bag play --wait-for-all-acked`` does; at most
:data:`CLOCK_ACK_TIMEOUT_S` past the instant's time): the clock before the instant's messages,
the messages before the next clock (acknowledgements come from reliable subscribers only).
That is all a publisher can do: rclpy's time source takes ``/clock`` best effort, keep-last 1,
so a node whose executor falls an instant behind takes the newest clock before the previous
instant's messages and stamps them with it (``bench/play_stamps.py``: up to 8 of 661 messages
per replay at rate 4, at most 2 samples off). Stamps inside messages (the temperature's
header) are the recorded ones, always.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

from pt326_driver.bag.replay_topics import ReplayError
from pt326_sim.facts import SAMPLE_TIME

#: Wall seconds by which /clock leads the messages of its instant (at most half the gap).
CLOCK_LEAD_S = 0.01
#: ... and the first instant's: nodes on sim time have the replay's time before its first data.
FIRST_CLOCK_LEAD_S = 0.1
#: Longest wait (wall s past an instant's time) for the subscribers' acknowledgements with
#: --clock (a subscriber that is gone or stuck must not stop the replay).
CLOCK_ACK_TIMEOUT_S = 0.1
#: The rates play takes: a thousand times slower or faster.
MIN_RATE, MAX_RATE = 1e-3, 1000.0
NS = 1_000_000_000


@dataclass(frozen=True)
class Timing:
    """The options that say when: rate, loop, and the window (s from the bag's start)."""

    rate: float = 1.0
    loop: bool = False
    start_s: float = 0.0
    end_s: float = math.nan  #: NaN: to the bag's end

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and MIN_RATE <= self.rate <= MAX_RATE):
            raise ReplayError(f"--rate must be within {MIN_RATE:g}..{MAX_RATE:g} (2.0: twice "
                              f"as fast), got {self.rate!r}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ReplayError(f"--start must be seconds from the bag's start, at least 0, got "
                              f"{self.start_s!r}")
        if not math.isnan(self.end_s) and not (math.isfinite(self.end_s)
                                               and self.end_s > self.start_s):
            raise ReplayError(f"--end must be seconds from the bag's start, after --start "
                              f"({self.start_s:g}), got {self.end_s!r}")


def sample_period_ns(times_ns: Iterable[int]) -> int:
    """The median spacing of a bench's sample times (the paper's sample time when there are
    fewer than two)."""
    times = sorted(set(times_ns))
    gaps = sorted(b - a for a, b in zip(times, times[1:], strict=False))
    return gaps[len(gaps) // 2] if gaps else round(SAMPLE_TIME * NS)


class Schedule:
    """Replay time (wall seconds from play's start) of the messages of one bag's window."""

    def __init__(self, timing: Timing, bag_start_ns: int, bag_end_ns: int,
                 sample_period: int) -> None:
        self.timing = timing
        self.bag_start_ns = bag_start_ns
        self.first_ns = bag_start_ns + round(timing.start_s * NS)
        self.last_ns = (bag_end_ns if math.isnan(timing.end_s)
                        else min(bag_end_ns, bag_start_ns + round(timing.end_s * NS)))
        if self.first_ns > self.last_ns:
            raise ReplayError(f"--start {timing.start_s:g} s is after the bag's end "
                              f"({(bag_end_ns - bag_start_ns) / NS:g} s)")
        self.sample_period_ns = sample_period
        #: bag ns from one pass's start to the next's
        self.pass_ns = self.last_ns - self.first_ns + sample_period

    def in_window(self, t_ns: int) -> bool:
        return self.first_ns <= t_ns <= self.last_ns

    def due_s(self, pass_index: int, t_ns: int) -> float:
        """Wall seconds after play began at which bag time ``t_ns`` of pass ``pass_index``
        (0, 1, ...) is published."""
        return (pass_index * self.pass_ns + t_ns - self.first_ns) / NS / self.timing.rate

    def position_s(self, t_ns: int) -> float:
        """Where the replay is in the bag: s from the bag's first message."""
        return (t_ns - self.bag_start_ns) / NS

    @property
    def pass_s(self) -> float:
        """Wall seconds of one pass."""
        return self.pass_ns / NS / self.timing.rate


@dataclass(frozen=True)
class Instant:
    """One bag time's messages, and when to publish them."""

    pass_index: int  #: 0 for the first pass, 1 after the first loop, ...
    bag_ns: int
    due_s: float  #: wall s after play began: publish the messages
    clock_due_s: float  #: wall s after play began: publish /clock = bag_ns (with --clock)
    messages: tuple[tuple[str, bytes], ...]  #: (recorded topic, serialized message), in order


def instants(schedule: Schedule,
             read_pass: Callable[[], Iterable[tuple[str, int, bytes]]]) -> Iterator[Instant]:
    """The instants of the window in replay order, pass after pass with ``loop``.

    ``read_pass()`` gives the bag's messages ``(topic, bag ns, data)`` in time order (it may
    give more than the window: what is outside is left out); it is called once per pass."""
    pass_index = 0
    previous_due: float | None = None
    while True:
        group: list[tuple[str, bytes]] = []
        group_ns: int | None = None
        for topic, t_ns, data in read_pass():
            if not schedule.in_window(t_ns):
                continue
            if group and t_ns != group_ns:
                instant = _instant(schedule, pass_index, group_ns, group, previous_due)
                previous_due = instant.due_s
                yield instant
                group = []
            group_ns = t_ns
            group.append((topic, data))
        if not group:  # nothing in the window: nothing to loop over
            return
        instant = _instant(schedule, pass_index, group_ns, group, previous_due)
        previous_due = instant.due_s
        yield instant
        if not schedule.timing.loop:
            return
        pass_index += 1


def _instant(schedule: Schedule, pass_index: int, t_ns: int, group, previous_due) -> Instant:
    due = schedule.due_s(pass_index, t_ns)
    lead = FIRST_CLOCK_LEAD_S if previous_due is None else min(CLOCK_LEAD_S,
                                                               (due - previous_due) / 2)
    return Instant(pass_index, t_ns, due, due - lead, tuple(group))
