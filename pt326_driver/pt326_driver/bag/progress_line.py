"""What ``record`` says about the bag it writes, and how often. Plain Python; no ROS.

A line a second on a terminal; once every 10 s when stdout is not one (``ros2 launch``'s
screen output, a log file), so it does not bury the nodes' own lines.
"""

from __future__ import annotations


def short_name(topic: str, namespace: str) -> str:
    """``/bench2/voltage`` -> ``voltage`` in namespace ``/bench2``; absolute names stay."""
    prefix = namespace.rstrip("/") + "/"
    return topic[len(prefix):] if topic.startswith(prefix) and prefix != "/" else (
        topic.lstrip("/") if namespace in ("", "/") and topic.count("/") == 1 else topic)


#: Seconds between two progress lines: on a terminal, and otherwise.
TERMINAL_PERIOD_S, PIPE_PERIOD_S = 1.0, 10.0


def progress_period(stdout_is_a_terminal: bool) -> float:
    return TERMINAL_PERIOD_S if stdout_is_a_terminal else PIPE_PERIOD_S


class RecordProgress:
    """One line per report: time recording, messages in the bag (and how many since the
    previous line), and the count of each topic."""

    def __init__(self, namespace: str = "") -> None:
        self.namespace = namespace
        self._previous = 0

    def line(self, elapsed_s: float, counts: dict[str, int]) -> str:
        total = sum(counts.values())
        new, self._previous = total - self._previous, total
        per_topic = ", ".join(f"{short_name(t, self.namespace)} {n}"
                              for t, n in counts.items())
        return f"record: {elapsed_s:5.0f} s, {total} messages (+{new}): {per_topic}"

    @staticmethod
    def summary(path, counts: dict[str, int]) -> str:
        return f"record: closed {path}: {sum(counts.values())} messages"
