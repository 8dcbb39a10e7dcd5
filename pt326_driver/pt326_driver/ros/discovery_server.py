"""``discovery_server``: the Fast DDS Discovery Server of the ROS wheels, ready to run.

    discovery_server -i 0 -l 10.241.0.2 -p 11811     # the server's own options, unchanged

The wheels ship ``fast-discovery-server`` in the environment's ``bin/``, but it does not start
by itself: its libraries (``libfastrtps.so.2.14`` in the environment's ``lib/``, the
``ros_*.libs`` directories beside the wheels' Python packages) are not on the loader's path
(``error while loading shared libraries: libfastrtps.so.2.14``). This finds the server and
those directories from the installed wheels (no path of this machine is written here), puts
them in front of ``LD_LIBRARY_PATH`` and *becomes* the server (``execve``): the server itself
gets every signal (Ctrl-C, ``SIGTERM`` from a service manager or ``ros2 launch``; it shuts down
cleanly on both) and its exit status is the wrapper's. Nothing else is changed; see
docs/lab.md for when a lab needs one and how the nodes find it (``ROS_DISCOVERY_SERVER``).

No server found is one ``error:`` line and exit status 2.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

SERVER = "fast-discovery-server"


def wheels_site_packages() -> Path | None:
    """The directory the ROS wheels' Python packages are installed in (rclpy's parent)."""
    spec = importlib.util.find_spec("rclpy")
    if spec is None or not spec.origin:
        return None
    return Path(spec.origin).resolve().parent.parent


def server_executable() -> Path | None:
    """``fast-discovery-server`` in the scripts directory of this environment (beside this
    Python), else on ``PATH``."""
    here = Path(sys.executable).parent / SERVER
    if here.is_file() and os.access(here, os.X_OK):
        return here
    for d in os.environ.get("PATH", "").split(os.pathsep):
        candidate = Path(d) / SERVER
        if d and candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def library_dirs(executable: Path, site_packages: Path | None) -> list[Path]:
    """Where the server's libraries are: the ``lib/`` beside its ``bin/`` (Fast DDS itself),
    the ``ros_*.libs`` beside the wheels' packages (their bundled dependencies: tinyxml2,
    ...), and the environment's own ``lib/`` when that is another one."""
    dirs = [executable.resolve().parent.parent / "lib"]
    if site_packages is not None and site_packages.is_dir():
        dirs += sorted(p for p in site_packages.glob("ros_*.libs") if p.is_dir())
    dirs.append(Path(sys.prefix) / "lib")
    out: list[Path] = []
    for d in dirs:
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def server_environment(environ: dict[str, str], dirs: list[Path]) -> dict[str, str]:
    """``environ`` with ``dirs`` in front of ``LD_LIBRARY_PATH`` (what was there is kept,
    after them; no directory twice)."""
    parts = [str(d) for d in dirs]
    for part in environ.get("LD_LIBRARY_PATH", "").split(os.pathsep):
        if part and part not in parts:
            parts.append(part)
    return {**environ, "LD_LIBRARY_PATH": os.pathsep.join(parts)}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    executable = server_executable()
    if executable is None:
        print(f"error: no {SERVER} beside {sys.executable} nor on PATH: install the ROS "
              "wheels (make venv), or Fast DDS", file=sys.stderr)
        return 2
    env = server_environment(dict(os.environ),
                             library_dirs(executable, wheels_site_packages()))
    try:
        os.execve(executable, [str(executable), *argv[1:]], env)
    except OSError as exc:
        print(f"error: cannot start {executable}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0  # not reached: the server has taken this process over


if __name__ == "__main__":
    raise SystemExit(main())
