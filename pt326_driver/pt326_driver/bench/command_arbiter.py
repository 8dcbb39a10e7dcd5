"""Whom the driver obeys on ``actuator_command``, as plain Python (no ROS): one commander.

Any node on the network can publish on a bench's ``actuator_command``, and the messages carry
nothing that says who sent them (rclpy's message info in Jazzy has no publisher GID). So the
driver decides from the ROS graph, which the node polls (``get_publishers_info_by_topic``) and
hands to :meth:`CommandArbiter.observe` as fully qualified node names:

* no publisher, or exactly one: obeyed (``ros2 topic pub`` alone works); with
  ``command_source`` set, only that node is obeyed, even alone;
* two or more publishers (or one that is not ``command_source``): *blocked*. The bench loop
  then writes 0 V at once and holds it (the interlock's ``commands_blocked``), ignores every
  command, and diagnostics say ERROR naming every publishing node;
* when one (allowed) publisher is left, the heater stays at 0 V until that publisher's next
  command, as after a trip reset.

Limits, by construction (``docs/safety.md``): a publisher that appears is obeyed until the
graph names it (the driver asks the graph when DDS matches a publisher with its subscription,
at every sample while the graph lags the matching, and once a second); while
several publishers are on the topic their messages cannot be told apart, so none is used; a
command still in flight from a publisher that has just left may be taken for the first fresh
one. Node names are not credentials: a node can take any name. This guards against mistakes
on a shared network (a second controller, a stray ``ros2 topic pub``), not against an attacker.

Names. DDS can tell the driver about a publisher before the ROS graph knows its node: the
graph then gives ``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_`` for it for a moment (a
``ros2 topic pub`` shows a moment later as its hidden node, ``/_ros2cli_14499``). The block
does not wait for the name (0 V at once; a publisher DDS has matched with the driver's
subscription but the graph does not list at all yet counts as one unnamed, measured: 0.9 s
for a ``ros2 topic pub`` in real time, its 4 V obeyed meanwhile before this), but the ERROR
line does: it is said once every
publisher is named (the node asks the graph again at every sample meanwhile,
:attr:`CommandArbiter.naming_pending`), or after :data:`NAMING_PATIENCE` looks without.

:func:`other_drivers` is the same idea for ``voltage``: another publisher there is a second
driver on the same topics (two benches on one namespace and domain), reported as a warning.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

#: a ROS node name, optionally with its namespace (``switching_pi``, ``/bench2/switching_pi``)
#: What the ROS graph gives for an endpoint whose node it does not know yet (rmw's words).
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: A publisher DDS has matched but the graph does not list yet, as the graph names the unknown.
UNNAMED_PUBLISHER = "_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"
#: Looks at the graph (one per sample while names are pending) before the ERROR line is said
#: with the names it has.
NAMING_PATIENCE = 20
_COUNT_WORDS = {2: "two", 3: "three", 4: "four"}

_NODE_NAME = re.compile(r"^/?([A-Za-z_][A-Za-z0-9_]*/)*[A-Za-z_][A-Za-z0-9_]*$")


def command_source_problem(name: str) -> str | None:
    """Why ``name`` cannot be a ``command_source`` (None if it can; "" means any node)."""
    if name == "" or _NODE_NAME.match(name):
        return None
    return (f"command_source must be a node name (switching_pi) or a fully qualified one "
            f"(/bench2/switching_pi), or empty for any single publisher; got {name!r}")


def qualified(name: str, namespace: str) -> str:
    """``name`` resolved in ``namespace`` as ROS resolves a relative name ("" stays "")."""
    if not name or name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def node_fqn(namespace: str, name: str) -> str:
    """The fully qualified name of a graph endpoint's node."""
    return f"{namespace.rstrip('/')}/{name}"


class CommandArbiter:
    """The decision: obey the commands on ``actuator_command`` or not."""

    def __init__(self, source: str = "") -> None:
        self.source = source  # fully qualified, or "" for any single publisher
        self.publishers: tuple[str, ...] = ()
        self.blocked = False
        self.ignored = 0  # commands ignored while blocked, since the last health report
        self._reported: tuple[str, ...] | None = None  # the publishers the ERROR line named
        self._unnamed_looks = 0

    @property
    def naming_pending(self) -> bool:
        """The graph does not name every publisher yet: ask it again at the next sample."""
        return any(UNKNOWN_NODE in p for p in self.publishers)

    def observe(self, publishers: Sequence[str]) -> list[tuple[str, str]]:
        """The publishers on ``actuator_command`` now (fully qualified node names, one per
        publisher); returns the lines to log when the decision changes, or when the ERROR
        line can name the publishers it could not name before."""
        self.publishers = tuple(sorted(publishers))
        was = self.blocked
        self.blocked = self.problem() is not None
        if self.blocked:
            self._unnamed_looks = self._unnamed_looks + 1 if self.naming_pending else 0
            ready = not self.naming_pending or self._unnamed_looks >= NAMING_PATIENCE
            if ready and self.publishers != self._reported:
                self._reported = self.publishers
                return [("error", f"{self.problem()}: heater at 0 V")]
            return []
        reported, self._reported, self._unnamed_looks = self._reported, None, 0
        if was and reported is not None:  # "again" only after the block was said
            who = self.publishers[0] if self.publishers else "none"
            return [("info", f"one commander on actuator_command again ({who}): heater off "
                             "until its next command")]
        return []

    def problem(self) -> str | None:
        """Why the commands are not obeyed now, or None."""
        pubs = self.publishers
        if len(pubs) > 1:
            return (f"{_COUNT_WORDS.get(len(pubs), len(pubs))} commanders on actuator_command "
                    f"({', '.join(pubs)}): obeying none until one is left")
        if self.source and pubs and pubs[0] != self.source:
            return (f"actuator_command from {pubs[0]}, not the command_source "
                    f"{self.source}: ignored")
        return None

    def set_source(self, source: str) -> list[tuple[str, str]]:
        """A new ``command_source`` (fully qualified, or ""): decide again."""
        self.source = source
        return self.observe(self.publishers)


def other_drivers(voltage_publishers: Sequence[str], me: str) -> list[str]:
    """The publishers on ``voltage`` other than this driver (one entry per publisher; a
    second node with this driver's own name counts)."""
    others = list(voltage_publishers)
    if me in others:
        others.remove(me)
    return sorted(others)
