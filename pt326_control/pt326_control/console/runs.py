"""The runs directory: the last run's figure and metrics, and where a recording goes.

Plain Python; no ROS. A run is a directory with ``closed_loop.png`` and/or ``metrics.json``
(``closed_loop_experiment`` writes them; so does the console after a recording); the last
run is the one whose files are newest. The page links only those two files of a run directly
inside the runs directory.
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from pathlib import Path

RUN_FILES = ("closed_loop.png", "metrics.json")
_RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")


def run_files(run: Path) -> list[str]:
    return [f for f in RUN_FILES if (run / f).is_file()]


def latest_run(runs_dir: Path) -> Path | None:
    """The run directory whose figure or metrics were written last, or None."""
    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        return None
    best, best_at = None, -1.0
    for d in runs_dir.iterdir():
        if not d.is_dir() or d.is_symlink():
            continue
        times = [(d / f).stat().st_mtime for f in run_files(d)]
        if times and max(times) > best_at:
            best, best_at = d.resolve(), max(times)
    return best


def run_file(runs_dir: Path, run: str, name: str) -> Path | None:
    """The file to serve for /runs/<run>/<name>, or None (unknown, or not a run file)."""
    if name not in RUN_FILES or not _RUN_NAME.match(run):
        return None
    path = Path(runs_dir) / run / name
    return path if path.is_file() else None


def recording_dir(runs_dir: Path, now: datetime | None = None) -> Path:
    """A new directory for a console recording: runs/<UTC time>-console (never reused)."""
    now = now or datetime.now(UTC)
    base = Path(runs_dir) / (now.strftime("%Y%m%dT%H%M%SZ") + "-console")
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}{n}")
    return path


def describe(run: Path | None, runs_dir: Path) -> dict | None:
    """{'name', 'files': {file: url}} for the page."""
    if run is None:
        return None
    name = run.name
    return {"name": name, "files": {f: f"/runs/{name}/{f}" for f in run_files(run)}}
