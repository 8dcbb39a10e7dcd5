"""Shared helpers of the benchmark scripts: the machine, load, statistics, markdown tables.

Plain Python; imported by every ``bench/*.py`` script. Nothing here measures anything by
itself: it describes the machine a figure was measured on and formats what a script measured.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
LOAD_NOTE = ("Measured on a shared 2-core machine: other test suites may have been running at "
             "the same time, so absolute figures can be pessimistic; ratios are measured in the "
             "same run.")

# the packages are installed (editable) in the venv; this makes a bare checkout work too
for _pkg in ("pt326_sim", "pt326_driver", "pt326_control", "pt326_identification"):
    _path = str(REPO / _pkg)
    if _path not in sys.path:
        sys.path.insert(0, _path)


# ---- the machine --------------------------------------------------------------------------
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def load_average() -> tuple[float, float, float]:
    try:
        return tuple(float(v) for v in Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return (math.nan,) * 3


def rmw_name() -> str:
    try:
        from rclpy.utilities import get_rmw_implementation_identifier
        return get_rmw_implementation_identifier()
    except Exception as exc:
        return f"unknown ({exc})"


def rclpy_version() -> str:
    try:
        from importlib.metadata import version
        return version("rclpy")
    except Exception:
        return "unknown"


def machine() -> dict:
    """What the figures were measured on."""
    return {"cpu": cpu_model(), "cores": os.cpu_count(),
            "python": platform.python_version(), "rclpy": rclpy_version(), "rmw": rmw_name(),
            "kernel": platform.release(), "load_average": load_average(),
            "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")}


def machine_line(m: dict | None = None) -> str:
    m = m or machine()
    la = ", ".join(f"{v:.2f}" for v in m["load_average"])
    return (f"machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, rclpy {m['rclpy']}, "
            f"RMW {m['rmw']}; load average {la}; {m['date']}")


def print_header(title: str, quick: bool) -> dict:
    m = machine()
    print(f"== {title}{' (--quick)' if quick else ''}")
    print(machine_line(m))
    print(f"note: {LOAD_NOTE}")
    return m


# ---- statistics ---------------------------------------------------------------------------
def percentile(values, q: float) -> float:
    """The q-th percentile (0..100), linear interpolation between order statistics."""
    v = sorted(values)
    if not v:
        return math.nan
    pos = (len(v) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def median(values) -> float:
    values = list(values)
    return statistics.median(values) if values else math.nan


def spread(values) -> str:
    """'min..max' of repeated runs, for a table cell next to their median."""
    values = list(values)
    if not values:
        return "-"
    return f"{min(values):.4g}..{max(values):.4g}"


class CpuWindow:
    """Process CPU time (all threads: the DDS threads too) and wall time over a window."""

    def __enter__(self) -> CpuWindow:
        self._cpu0, self._wall0 = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.cpu_s = time.process_time() - self._cpu0
        self.wall_s = time.perf_counter() - self._wall0


def proc_cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads) from /proc/<pid>/stat, seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks  # fields 14, 15 of stat(5)


def proc_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return math.nan


def mem_available_mb() -> float:
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) / 1024
    return math.nan


# ---- the graph under test -----------------------------------------------------------------
def make_graph(namespace: str = "", domain_id: int | None = None, discoverable: bool = False,
               executor: str | None = None):
    """An :class:`InProcessGraph` as the project builds it. ``discoverable``: reachable from
    other processes (needed when a node runs elsewhere). ``executor``: ``"events"`` (rclpy's
    EventsExecutor) or ``"single"`` (the SingleThreadedExecutor); None = the project's choice
    (``pt326_driver/ros/executors.py``: $PT326_EXECUTOR, else the EventsExecutor)."""
    from pt326_driver.ros.in_process_graph import InProcessGraph

    graph = InProcessGraph(namespace=namespace, domain_id=domain_id, isolated=not discoverable,
                           executor=executor)
    if executor is not None and executor_name(graph) != EXECUTOR_CLASSES[executor]:
        graph.close()  # a benchmark's label must say what actually ran
        raise RuntimeError(f"asked for the {EXECUTOR_CLASSES[executor]}, the graph has a "
                           f"{executor_name(graph)}")
    return graph


#: make_graph's executor names -> the class names they stand for
EXECUTOR_CLASSES = {"single": "SingleThreadedExecutor", "events": "EventsExecutor"}


def executor_name(graph) -> str:
    """The class name of the graph's executor (``EventsExecutor`` for rclpy's, which is a
    pybind11 class built by a factory function)."""
    return type(graph.executor).__name__


# ---- markdown -----------------------------------------------------------------------------
def md_table(header: list[str], rows: list[list]) -> str:
    def cell(v):
        if isinstance(v, float):
            return "-" if math.isnan(v) else f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def fmt(v: float, unit: str = "", digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"
