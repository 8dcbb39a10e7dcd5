"""A console on an in-process graph (``closed_loop_experiment --console``, the tests)."""

from __future__ import annotations

from pathlib import Path

from .access import AccessPolicy
from .hub import ConsoleHub
from .node import ConsoleNode
from .server import ConsoleServer


def start_console(make_node, host: str = "127.0.0.1", port: int = 8326,
                  token: str | None = None, runs_dir: str | Path = "runs",
                  namespaces: list[str] | None = None) -> tuple[ConsoleNode, ConsoleServer]:
    """Build the hub, the node (``make_node(ConsoleNode, hub, ...)``) and the web server;
    the node's shutdown stops the server. Raises OSError if the address cannot be bound,
    ValueError for a bad token."""
    access = AccessPolicy(host, token)
    hub = ConsoleHub()
    server = ConsoleServer(hub, access, host=host, port=port, runs_dir=runs_dir).start()
    try:
        node = make_node(ConsoleNode, hub, namespaces=namespaces, runs_dir=runs_dir)
    except BaseException:
        server.stop()
        raise
    node.shutdown_hooks.append(server.stop)
    return node, server


def add_console(graph, use_sim_time: bool = True,
                **options) -> tuple[ConsoleNode, ConsoleServer]:
    """Add a console node (and its web server) to an ``InProcessGraph``; it shares the
    graph's clock (sim time in lock-step: a recording is stamped with it) and stops with the
    graph. ``options``: those of :func:`start_console`."""
    def make(cls, hub, **kw):
        return graph.add(cls, hub, use_sim_time=use_sim_time, **kw)

    return start_console(make, **options)


def announce(server: ConsoleServer) -> str:
    """The lines to print at start: where the page is, and the token if one is needed."""
    lines = [f"console: {server.url}"]
    if server.access.token_required:
        lines.append(f"console: bound to {server.host}, beyond this machine: every control "
                     f"needs the token {server.access.token}")
        lines.append(f"console: open {server.url}?token={server.access.token}")
    return "\n".join(lines)
