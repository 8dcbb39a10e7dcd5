"""A console on an in-process graph (``closed_loop_experiment --console``, the tests)."""

from __future__ import annotations

import threading
from pathlib import Path

from rclpy.parameter import Parameter

from pt326_control.console.access import AccessPolicy, read_students
from pt326_control.console.hub import ConsoleHub
from pt326_control.console.node import ConsoleNode
from pt326_control.console.server import ConsoleServer
from pt326_driver.ros.executors import make_executor


def start_console(make_node, token: str | None = None, **options
                  ) -> tuple[ConsoleNode, ConsoleServer]:
    """Build the hub, the node (``make_node(ConsoleNode, hub, options=...)``) and the web
    server on the node's ``host`` and ``port``; the node's shutdown stops the server.
    ``options``: host, port, namespaces, runs_dir; those given (not None) override the node's
    parameters. Raises OSError if the address cannot be bound, ValueError (ParameterError)
    for a bad parameter or token; the message names the problem."""
    hub = ConsoleHub()
    node = make_node(ConsoleNode, hub, options=options)
    try:
        opts = node.options
        access = AccessPolicy(opts["host"], token, students_of(opts["students_file"]))
        try:
            server = ConsoleServer(hub, access, host=opts["host"], port=opts["port"],
                                   runs_dir=opts["runs_dir"]).start()
        except OSError as exc:
            raise OSError(f"cannot serve the console on {opts['host']}:{opts['port']}: "
                          f"{exc.strerror or exc}") from None
    except BaseException:
        node.destroy_node()
        raise
    node.shutdown_hooks.append(server.stop)
    return node, server


def students_of(path: str) -> dict[str, str]:
    """{token: namespace} from the students file (none: {}); ValueError saying why not."""
    if not path:
        return {}
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ValueError(f"cannot read the students file {path}: {exc.strerror or exc}"
                         ) from None
    return read_students(text, str(path))


def add_console(graph, use_sim_time: bool = True, own_thread: bool = True,
                **options) -> tuple[ConsoleNode, ConsoleServer]:
    """Add a console node (and its web server) to an ``InProcessGraph``; it shares the
    graph's context and clock (sim time in lock-step: a recording is stamped with it) and
    stops with the graph. ``options``: those of :func:`start_console` (token, host, port,
    namespaces, runs_dir).

    With ``own_thread`` (the default) the console spins on its own executor in a thread, so
    the graph's executor does not wait on the console's entities nor run its callbacks:
    a lock-step run slows less. Otherwise it joins the graph's executor.
    """
    if not own_thread:
        return start_console(lambda cls, hub, **kw: graph.add(cls, hub,
                                                              use_sim_time=use_sim_time, **kw),
                             **options)

    def make(cls, hub, **kw):
        return cls(hub, context=graph.context, namespace=graph.namespace,
                   parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)], **kw)

    node, server = start_console(make, **options)
    executor = make_executor(graph.context, graph.executor_kind)
    executor.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set() and graph.context.ok():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, name="pt326-console-ros", daemon=True)
    thread.start()

    def stop_spinning():
        stop.set()
        thread.join(10.0)

    node.before_shutdown.append(stop_spinning)
    graph.nodes.append(node)  # the graph's close() shuts it down and destroys it
    return node, server


def announce(server: ConsoleServer) -> str:
    """The lines to print at start: where the page is, and the token if one is needed."""
    lines = [f"console: {server.url}"]
    if server.access.token_required:
        lines.append(f"console: bound to {server.host}, beyond this machine: every control "
                     f"needs the token {server.access.token}")
        if server.access.students:
            lines.append(f"console: {len(server.access.students)} students' tokens, each "
                         "steering its own bench")
        lines.append(f"console: open {server.url}?token={server.access.token}")
    return "\n".join(lines)
