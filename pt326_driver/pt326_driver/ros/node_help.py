"""``<node> --help``: usage and the node's parameters (from its schema), without starting it.

Plain Python; no ROS. ``-h``/``--help`` asks for help, before ``--ros-args`` or among the ROS
arguments (``driver --ros-args --help``); nothing else after ``--ros-args`` is looked at here
(rcl reads it; ``node_tools.ros_init`` turns its refusals into one line).
"""

from __future__ import annotations

import sys
import textwrap

from pt326_sim.parameter_schema import Schema, _yaml_text

HELP_FLAGS = ("-h", "--help")


def help_requested(args=None) -> bool:
    """True if the command line (``args`` with the program name first, or ``sys.argv``) asks
    for help: before any ``--ros-args``, or among the ROS arguments (``--ros-args --help``:
    rcl has no help of its own and would refuse it as an unknown argument)."""
    argv = list(sys.argv if args is None else args)[1:]
    if any(a in HELP_FLAGS for a in ros_arguments(argv)):
        return True
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    return any(a in HELP_FLAGS for a in argv)


def ros_arguments(argv: list[str]) -> list[str]:
    """The arguments rcl reads: those after each ``--ros-args`` up to its ``--`` or the end."""
    out, inside = [], False
    for a in argv:
        if a == "--ros-args":
            inside = True
        elif inside and a == "--":
            inside = False
        elif inside:
            out.append(a)
    return out


def usage(package: str, executable: str, doc: str, schema: Schema) -> str:
    """The help text: how to run it, the first paragraph of ``doc``, every parameter."""
    summary = (doc or "").strip().split("\n\n")[0].replace("\n", " ")
    lines = [f"usage: ros2 run {package} {executable} [--ros-args [-r __ns:=/NAMESPACE] "
             "[--params-file FILE] [-p NAME:=VALUE ...]]", "", *textwrap.wrap(summary, 92), "",
             f"parameters (-p NAME:=VALUE, or a params file's /**/{executable} section):"]
    for p in schema:
        facts = [p.type_name, f"default {_yaml_text(p.default)}"]
        if p.constraints():
            facts.append(p.constraints())
        if p.read_only:
            facts.append("read-only")
        lines.append(f"  {p.name} ({', '.join(facts)})")
        lines += textwrap.wrap(p.description, 88, initial_indent="      ",
                               subsequent_indent="      ")
    return "\n".join(lines)


def print_usage(package: str, executable: str, doc: str, schema: Schema) -> int:
    """Print :func:`usage`; the exit status 0."""
    print(usage(package, executable, doc, schema))
    return 0
