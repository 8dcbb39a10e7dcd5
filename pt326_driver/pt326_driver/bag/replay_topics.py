"""Which of a bag's topics ``play`` republishes, and under which name. Plain Python; no ROS.

A bag names its topics as they were on the graph: absolute, in the recorded bench's namespace
(``/bench2/temperature``; ``/temperature`` for a bench at the root). ``play`` republishes the
bench's topics *relative* to its own namespace, so ``-r __ns:=/replay1`` gives
``/replay1/temperature``: the recorded namespace is stripped and the topic table
(``ros/topics.py``) says which names are the graph's, with their types and QoS.

What is never republished:

* ``actuator_command``: a replay must never command a heater. A replay started by mistake in
  the namespace of a live bench (``-r __ns:=/bench2``) would have that bench's driver obey a
  past run; the driver's one-commander rule obeys a lone publisher until the graph names it
  (``command_arbiter.py``), so no guard in ``play`` could close that window. There is no option
  to include it: the volts the heater really held are in ``applied_command``, which is
  replayed (the console draws them as *applied*).
* ``/clock`` as recorded (``play --clock`` makes its own from the bag's times) and
  ``/parameter_events`` (a replay has no parameters of the recorded nodes to change).
* another bench's topics (a bag of several benches: choose one with ``--bench``) and
  topics that are not the graph's, or are the graph's name with another type.

``/diagnostics`` is republished with the recorded bench's statuses only, each renamed into
the player's namespace (:func:`renamed_status`): ``pt326 /bench2/driver`` becomes
``pt326 /replay1/driver``, with ``replay: true`` added and a ``host`` made play's own
(:func:`replayed_values`), so a console shows the replayed bench's health under the replay's
name and never a past run's status as a live ``/bench2``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pt326_driver.ros.topics import (
    ACTUATOR_COMMAND,
    APPLIED_COMMAND,
    BY_NAME,
    CLOCK,
    DIAGNOSTICS,
    PARAMETER_EVENTS,
    RECORDED,
    TEMPERATURE,
    VOLTAGE,
    Topic,
)


class ReplayError(ValueError):
    """A bag or an option ``play`` cannot use; the message says why (one line)."""


#: The bench's own topics a bag holds, relative to its namespace (all but /diagnostics).
BENCH_TOPICS = tuple(t for t in RECORDED if not t.name.startswith("/"))
#: Recorded, never republished, and why.
NEVER = {
    ACTUATOR_COMMAND.name: "never republished: a replay must not command a heater "
                           "(applied_command, the volts it held, is)",
    CLOCK.name: "not republished: play --clock makes its own from the bag's times",
    PARAMETER_EVENTS.name: "not republished: the recorded nodes' parameter changes",
}
#: Topics only a live bench's own nodes publish (driver, calibration): another publisher of
#: one of them in the player's namespace is a live bench, and play stops.
LIVE_BENCH_TOPICS = (VOLTAGE, TEMPERATURE, APPLIED_COMMAND)
#: The key play adds to every status it republishes, and sets in its own.
REPLAY_KEY = "replay"
#: The key a driver states its host in (the fleet view's ``host``): a replay runs on play's.
HOST_KEY = "host"


def normalised_namespace(namespace: str) -> str:
    """'/bench2/', 'bench2' -> '/bench2'; '/', '' -> '' (the root)."""
    stripped = namespace.strip("/")
    return f"/{stripped}" if stripped else ""


def split_name(topic: str) -> tuple[str, str]:
    """'/bench2/temperature' -> ('/bench2', 'temperature'); '/temperature' -> ('', ...)."""
    namespace, _, name = topic.rpartition("/")
    return namespace, name


def bench_namespaces(bag_topics: dict[str, str]) -> list[str]:
    """The namespaces of the bag that hold a bench: a ``temperature`` or ``voltage`` topic of
    the table's type ('' = the root)."""
    found = set()
    for topic, msgtype in bag_topics.items():
        namespace, name = split_name(topic)
        if name in (TEMPERATURE.name, VOLTAGE.name) and BY_NAME[name].type == msgtype:
            found.add(namespace)
    return sorted(found)


def choose_namespace(bag_topics: dict[str, str], namespace: str | None = None) -> str:
    """The recorded bench to replay: ``namespace`` if given, else the bag's only one."""
    benches = bench_namespaces(bag_topics)
    listed = ", ".join(b or "/" for b in benches) or "none"
    if namespace is not None:
        chosen = normalised_namespace(namespace)
        if chosen not in benches:
            raise ReplayError(f"no bench in namespace {chosen or '/'} in the bag (benches: "
                              f"{listed})")
        return chosen
    if not benches:
        raise ReplayError("the bag holds no bench (a temperature or voltage topic of the PT326 "
                          f"graph); its topics: {', '.join(sorted(bag_topics)) or 'none'}")
    if len(benches) > 1:
        raise ReplayError(f"the bag holds several benches ({listed}); choose one with "
                          "--bench")
    return benches[0]


@dataclass(frozen=True)
class TopicPlan:
    """What play does with each of a bag's topics."""

    recorded_namespace: str  #: the replayed bench's namespace in the bag ('' = the root)
    #: recorded name -> the table's topic it is republished as (relative, or /diagnostics)
    routes: dict[str, Topic] = field(default_factory=dict)
    #: recorded name -> why it is not republished
    skipped: dict[str, str] = field(default_factory=dict)


def plan_topics(bag_topics: dict[str, str], namespace: str | None = None) -> TopicPlan:
    """The plan for a bag's ``{topic: type}`` (ReplayError: no bench, or several)."""
    recorded = choose_namespace(bag_topics, namespace)
    routes: dict[str, Topic] = {}
    skipped: dict[str, str] = {}
    bench_names = {t.name for t in BENCH_TOPICS}
    for topic, msgtype in sorted(bag_topics.items()):
        ns, name = split_name(topic)
        row = (DIAGNOSTICS if topic == DIAGNOSTICS.name else
               BY_NAME[name] if ns == recorded and name in bench_names else None)
        if topic in NEVER or (ns == recorded and name in NEVER):
            skipped[topic] = NEVER.get(topic) or NEVER[name]
        elif row is None:
            skipped[topic] = ("another bench's" if name in bench_names
                              else "not a topic of the PT326 graph")
        elif row.type != msgtype:
            skipped[topic] = f"type {msgtype}, not the graph's {row.type}"
        else:
            routes[topic] = row
    return TopicPlan(recorded, routes, skipped)


def renamed_status(hardware_id: str, name: str, recorded_namespace: str,
                   player_namespace: str) -> tuple[str, str] | None:
    """A recorded status as play republishes it: (hardware_id, name) moved from the recorded
    bench's namespace into the player's, or None for another node's status (another bench's,
    or a node outside the bench). ``/bench2/driver``, ``pt326 /bench2/driver`` with the player
    in ``/replay1`` -> ``/replay1/driver``, ``pt326 /replay1/driver``."""
    namespace, node = split_name(hardware_id)
    if not node or not hardware_id.startswith("/") or namespace != recorded_namespace:
        return None
    moved = f"{normalised_namespace(player_namespace)}/{node}"
    return moved, name.replace(hardware_id, moved, 1) if hardware_id in name else name


def replayed_values(values: list[tuple[str, str]], host: str) -> list[tuple[str, str]]:
    """A recorded status's key-values as play republishes them: ``replay: true`` added, and a
    ``host`` (where the recorded driver ran) made play's host, the recorded one kept as
    ``recorded_host``."""
    out = []
    for key, value in values:
        if key == HOST_KEY:
            out += [(HOST_KEY, host), (f"recorded_{HOST_KEY}", value)]
        elif key != REPLAY_KEY:
            out.append((key, value))
    return [*out, (REPLAY_KEY, "true")]
