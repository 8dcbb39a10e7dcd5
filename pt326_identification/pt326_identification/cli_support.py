"""Plumbing shared by the identification commands: input errors, YAML files, ranges. No ROS.

Every command (``fit_calibration``, ``identify``, ``tune``, ``step_test``) reports bad input as
one line ``error: ...`` on stderr and exits with status 2, never with a traceback; the cores
raise :class:`InputError` (or a subclass) with a message a user can act on, and
:func:`run_command` turns it into that line.

The YAML a command writes for a node is a ROS 2 ``--params-file`` keyed ``/**/<node>`` (so it
applies to the node in any namespace); readers accept ``<node>`` and ``/**/<node>``::

    /**/<node name>:
      ros__parameters:
        <parameter>: <value>

Floats stay floats (``1.0``, not ``1``): the nodes declare their parameters as doubles and
rclpy refuses an integer for a double parameter.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from pathlib import Path

import yaml

from pt326_sim.facts import THROTTLE_RANGE_DEG

#: Exit status for input that cannot be used (bad file, bad option, data that cannot be fitted).
EXIT_BAD_INPUT = 2
#: Exit status when the input is fine but the result does not meet what was asked (tune).
EXIT_NOT_MET = 1


class InputError(ValueError):
    """Input (a file, an option, data) that cannot be used; the message says why."""


def run_command(body: Callable[[], int]) -> int:
    """Run a command's body; an :class:`InputError`, a missing file or unreadable YAML becomes
    ``error: <message>`` on stderr and exit status 2."""
    try:
        return body()
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stdout = open(os.devnull, "w")
        return 0
    except InputError as exc:
        _error(str(exc))
    except FileNotFoundError as exc:
        _error(f"no such file: {exc.filename or exc}")
    except IsADirectoryError as exc:
        _error(f"{exc.filename or exc} is a directory, not a file")
    except yaml.YAMLError as exc:
        _error(f"not valid YAML: {str(exc).splitlines()[0]}")
    except UnicodeDecodeError as exc:  # a binary file where text was expected
        _error(f"not a text file: byte {exc.start} is not {exc.encoding}")
    return EXIT_BAD_INPUT


def _error(message: str) -> None:
    """One line on stderr, whatever the message holds (a library's may span lines)."""
    print("error: " + " ".join(line.strip() for line in message.splitlines() if line.strip()),
          file=sys.stderr)


def add_bench_arguments(parser, what: str = "simulated bench") -> None:
    """--sensor-position, --throttle, --seed: the simulated bench a command runs or checks on
    (check them with :func:`check_bench_arguments`)."""
    parser.add_argument("--sensor-position", type=int, choices=(1, 2, 3), default=1,
                        help=f"{what}: sensor hole (default: %(default)s)")
    parser.add_argument("--throttle", type=float, default=40.0,
                        help=f"{what}: throttle angle, 20..90 deg (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help=f"{what}: noise seed")


def check_bench_arguments(args) -> None:
    if not THROTTLE_RANGE_DEG[0] <= args.throttle <= THROTTLE_RANGE_DEG[1]:
        raise InputError(f"--throttle must be within {THROTTLE_RANGE_DEG[0]:g}.."
                         f"{THROTTLE_RANGE_DEG[1]:g} deg")


def write_yaml(path: str | Path, data: dict, header: str = "") -> Path:
    """Write ``data`` as block-style YAML, after ``header`` lines as comments."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path} is a directory; -o needs a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    path.write_text(comments + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return path


def read_yaml(path: str | Path) -> dict:
    """A YAML mapping from a file; raises InputError for anything else."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a YAML mapping at the top level")
    return data


def rounded(value: float, digits: int = 6) -> float:
    """A float rounded to ``digits`` significant digits, for readable YAML (always a float)."""
    value = float(value)
    if value == 0.0 or not math.isfinite(value):
        return value
    return float(f"{value:.{digits}g}")


def parse_sample_range(text: str, n: int, what: str) -> slice:
    """``"501-1000"`` (1-based, inclusive, as identification texts number samples) -> slice."""
    try:
        first, last = (int(v) for v in text.split("-", 1))
    except ValueError:
        raise InputError(f"{what} must be FIRST-LAST sample numbers (1-based), got {text!r}") \
            from None
    if not 1 <= first < last <= n:
        raise InputError(f"{what} {text} is not within the record's samples 1-{n} "
                         "(FIRST < LAST)")
    return slice(first - 1, last)
