"""The ``console`` executable: the operator console for the benches on this ROS graph.

    console [--host 127.0.0.1] [--port 8326] [--namespace /bench2 ...] [--token T]
            [--runs-dir runs] [--ros-args ...]

Without ``--namespace`` it finds every bench by its ``<ns>/temperature`` topic. Prints the
page's address (and the token when bound beyond the loopback); Ctrl-C closes any recording
and stops.
"""

from __future__ import annotations

import argparse
import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from pt326_control.console.graph import announce, start_console
from pt326_driver.ros.node_help import help_requested
from pt326_driver.ros.node_tools import RosArgumentsError, ros_init, without_ros_args


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="console", description="The PT326 operator console: a "
                                "web page showing and steering the benches on this ROS graph.")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default %(default)s: this machine only; any "
                        "other address requires the token for every control)")
    p.add_argument("--port", type=int, default=8326, help="TCP port (default %(default)s; 0: any)")
    p.add_argument("--namespace", action="append", default=None,
                   help="a bench's namespace (repeatable; default: find them all)")
    p.add_argument("--token", default=os.environ.get("PT326_CONSOLE_TOKEN"),
                   help="the token controls need when bound beyond the loopback (default: "
                        "$PT326_CONSOLE_TOKEN, or a new random one, printed)")
    p.add_argument("--runs-dir", default="runs",
                   help="where recordings go and the last run is found (default %(default)s)")
    args = p.parse_args(argv)
    if not 0 <= args.port <= 65535:
        p.error(f"--port must be 0..65535, got {args.port}")
    return args


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    try:
        args = parse(["--help"] if help_requested(argv) else without_ros_args(argv)[1:])
        ros_init(argv)
    except RosArgumentsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    node = None
    try:
        executor = SingleThreadedExecutor()
        try:
            node, server = start_console(lambda cls, hub, **kw: cls(hub, **kw), host=args.host,
                                         port=args.port, token=args.token,
                                         runs_dir=args.runs_dir, namespaces=args.namespace)
        except (OSError, ValueError) as exc:
            print(f"error: cannot start the console on {args.host}:{args.port}: {exc}",
                  file=sys.stderr)
            return 2
        print(announce(server), flush=True)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
