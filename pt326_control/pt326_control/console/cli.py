"""The ``console`` executable: the operator console for the benches on this ROS graph.

    console [--host 127.0.0.1] [--port 8326] [--namespace /bench2 ...] [--token T]
            [--students FILE] [--lab-dir DIR] [--runs-dir runs]
            [--ros-args [-p port:=8401] [--params-file F] ...]

Every option but the token is also a ROS parameter (``-p port:=8401``, a params file's
``/**/console*`` section; :mod:`.console_parameters`); an option given on the command line
wins over the parameter. Without namespaces it finds every bench by its ``<ns>/temperature``
topic. Prints the page's address (and the token when bound beyond the loopback).

With ``ROS_DISCOVERY_SERVER`` set (a lab whose network blocks multicast, see docs/lab.md) the
console makes itself a Fast DDS *super client* (``ROS_SUPER_CLIENT=TRUE``), so the server
tells it of every bench, not only of the endpoints it already matches.

Ctrl-C or SIGTERM (once, twice: ``ros2 launch`` sends SIGINT then SIGTERM) stops it in order
(:mod:`pt326_driver.ros.orderly_stop`): any recording is closed, the web server stopped, exit
status 0, no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import MutableMapping

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from pt326_control.console.console_parameters import CONSOLE_SCHEMA
from pt326_control.console.graph import announce, start_console
from pt326_driver.ros.executors import make_executor
from pt326_driver.ros.node_help import help_requested
from pt326_driver.ros.node_tools import RosArgumentsError, ros_init, without_ros_args
from pt326_driver.ros.orderly_stop import (
    StopSignals,
    report,
    shut_down_ros,
    spin_until_stopped,
    stop_node,
)


def parameters_help() -> str:
    lines = ["ROS parameters (--ros-args -p NAME:=VALUE; an option above wins over its "
             "parameter):"]
    for p in CONSOLE_SCHEMA:
        lines.append(f"  {p.name} ({p.type_name}, default {p.default!r}"
                     f"{'; ' + p.constraints() if p.constraints() else ''}): {p.description}")
    return "\n".join(lines)


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="console", description="The PT326 operator console: a "
                                "web page showing and steering the benches on this ROS graph.",
                                epilog=parameters_help(),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--host", default=None,
                   help="address to listen on (default 127.0.0.1: this machine only; any "
                        "other address requires the token for every control)")
    p.add_argument("--port", type=int, default=None, help="TCP port (default 8326; 0: any)")
    p.add_argument("--namespace", action="append", default=None, dest="namespaces",
                   help="a bench's namespace (repeatable; default: find them all)")
    p.add_argument("--token", default=os.environ.get("PT326_CONSOLE_TOKEN"),
                   help="the token controls need when bound beyond the loopback (default: "
                        "$PT326_CONSOLE_TOKEN, or a new random one, printed)")
    p.add_argument("--lab-dir", default=None,
                   help="one folder per bench (lab/bench2 for /bench2) with its commission "
                        "runs: each bench's last result beside the fleet's median")
    p.add_argument("--students", default=None, dest="students_file", metavar="FILE",
                   help="NAMESPACE TOKEN lines: each student's token steers only that bench")
    p.add_argument("--runs-dir", default=None,
                   help="where recordings go and the last run is found (default runs)")
    args = p.parse_args(argv)
    if args.port is not None and not 0 <= args.port <= 65535:
        p.error(f"--port must be 0..65535, got {args.port}")
    return args


def become_super_client(environ: MutableMapping[str, str] = os.environ) -> bool:
    """With a discovery server (``ROS_DISCOVERY_SERVER``), ask Fast DDS for a super client
    (``ROS_SUPER_CLIENT=TRUE``): a plain client hears only of the endpoints it matches, so
    the console would never discover a bench it does not watch yet. A value the user set is
    kept. Must run before ``rclpy.init`` (Fast DDS reads it when the participant is made).
    True if the console is a super client."""
    if not environ.get("ROS_DISCOVERY_SERVER", "").strip():
        return False
    environ.setdefault("ROS_SUPER_CLIENT", "TRUE")
    return environ["ROS_SUPER_CLIENT"].strip().upper() in ("TRUE", "1", "YES", "ON")


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    try:
        args = parse(["--help"] if help_requested(argv) else without_ros_args(argv)[1:])
    except RosArgumentsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    options = {"host": args.host, "port": args.port, "namespaces": args.namespaces,
               "runs_dir": args.runs_dir, "students_file": args.students_file,
               "lab_dir": args.lab_dir}
    become_super_client()
    stop = StopSignals().install()  # before init: a signal during start-up is a stop request
    node = None
    status = 0
    try:
        try:
            ros_init(argv, signal_handler_options=SignalHandlerOptions.NO)
        except RosArgumentsError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        context = rclpy.get_default_context()
        executor = make_executor(context)  # $PT326_EXECUTOR, else the EventsExecutor
        try:
            try:
                node, server = start_console(lambda cls, hub, **kw: cls(hub, **kw),
                                             token=args.token, **options)
            except (OSError, ValueError) as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
            print(announce(server), flush=True)
            executor.add_node(node)
            spin_until_stopped(executor, context, stop)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass  # stuck past the third signal, or ROS shut down from elsewhere
        finally:
            stop.stopping = True
            problems = stop_node(node, executor) if node is not None else []
            try:
                shut_down_ros(context, executor)
            except Exception as exc:
                problems.append(f"ROS shutdown: {type(exc).__name__}: {exc}")
            report(problems, stop)
            status = 1 if problems else status
    finally:
        stop.ignore_from_now()
    return status


if __name__ == "__main__":
    raise SystemExit(main())
