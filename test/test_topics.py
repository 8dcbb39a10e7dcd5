"""The topic table (pt326_driver/ros/topics.py): each topic once, and every use takes it from there.

* the table itself: types that resolve (rclpy and the rosbags typestore the bags are written
  with), the QoS docs/graph.md states, names relative but for the ROS-wide three;
* the nodes as built: every publisher and subscription of every node is a row of the table,
  with its type and QoS;
* the rule, cheaply, by AST: no package module but topics.py writes a topic name in a
  publisher, subscription or graph call, or a topic's type name or one of the graph's own
  topic names anywhere.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)
from rclpy.subscription import Subscription

from pt326_driver.bag.bag_io import GRAPH_TOPICS, TYPESTORE
from pt326_driver.ros import topics
from pt326_driver.ros.node_tools import CLOCK_QOS, SAMPLE_QOS, qos_profile
from pt326_identification.identification.step_test import RECORDED_TOPICS

from conftest import REPO

ROS_WIDE = {"/diagnostics", "/clock", "/parameter_events"}


# ---- the table ----------------------------------------------------------------------------
@pytest.mark.parametrize("topic", topics.TOPICS, ids=lambda t: t.name)
def test_each_type_is_a_real_message_for_rclpy_and_for_the_bags(topic):
    cls = topic.message_class()
    package, _, name = topic.type.split("/")
    assert cls.__name__ == name and cls.__module__.startswith(f"{package}.msg")
    cls()  # a message can be built
    assert topic.type in TYPESTORE.fielddefs  # rosbags can write and read it


def test_names_are_relative_but_for_the_ros_wide_three_and_each_is_there_once():
    names = [t.name for t in topics.TOPICS]
    assert len(names) == len(set(names)) == len(topics.BY_NAME)
    assert {n for n in names if n.startswith("/")} == ROS_WIDE
    assert all(n and "/" not in n for n in names if n not in ROS_WIDE)


def test_a_relative_topic_moves_with_the_namespace_and_an_absolute_one_does_not():
    assert topics.SETPOINT.in_namespace("/bench2") == "/bench2/setpoint"
    assert topics.SETPOINT.in_namespace("/bench2/") == "/bench2/setpoint"
    assert topics.SETPOINT.in_namespace("/") == "/setpoint"
    assert topics.DIAGNOSTICS.in_namespace("/bench2") == "/diagnostics"


def test_qos_as_docs_graph_md_states_it():
    """Samples, commands, setpoints (and diagnostics) reliable keep-last 10 volatile; /clock
    reliable keep-last 1; parameter events as rclpy publishes them."""
    for t in (topics.VOLTAGE, topics.TEMPERATURE, topics.SETPOINT, topics.ACTUATOR_COMMAND,
              topics.APPLIED_COMMAND, topics.ACTIVE_REGION, topics.DIAGNOSTICS):
        assert str(t.qos) == "reliable, keep-last 10, volatile"
        assert qos_profile(t.qos) is SAMPLE_QOS
    assert str(topics.CLOCK.qos) == "reliable, keep-last 1, volatile"
    assert qos_profile(topics.CLOCK.qos) is CLOCK_QOS
    assert qos_profile(topics.PARAMETER_EVENTS.qos) == qos_profile_parameter_events
    doc = (REPO / "docs" / "graph.md").read_text()
    assert "Samples, commands and setpoints are **reliable**, keep-last 10, volatile" in doc
    assert "`/clock` is reliable keep-last 1" in doc


def test_qos_profile_turns_each_field_into_its_rclpy_policy():
    profile = qos_profile(topics.Qos(depth=3, reliable=False, transient_local=True))
    assert (profile.history, profile.depth) == (HistoryPolicy.KEEP_LAST, 3)
    assert profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert SAMPLE_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert SAMPLE_QOS.durability == DurabilityPolicy.VOLATILE
    assert (SAMPLE_QOS.history, SAMPLE_QOS.depth) == (HistoryPolicy.KEEP_LAST, 10)


def test_docs_graph_md_holds_the_table_as_topics_py_writes_it():
    doc = (REPO / "docs" / "graph.md").read_text()
    start = doc.index("<!-- topics: generated from pt326_driver/ros/topics.py -->\n")
    block = doc[doc.index("\n", start) + 1:doc.index("<!-- end topics -->")]
    assert block == topics.graph_topic_table(), (
        "docs/graph.md's topic table has drifted from topics.py: paste the output of "
        ".venv/bin/python -m pt326_driver.ros.topics between its markers")


def test_the_recordings_take_one_map_and_a_named_subset_of_it():
    assert GRAPH_TOPICS == topics.types_of(topics.RECORDED)
    assert RECORDED_TOPICS == topics.types_of(topics.STEP_TEST_RECORDED)
    assert RECORDED_TOPICS.items() <= GRAPH_TOPICS.items()
    # what a run of the bench needs to be reported on (bag_report) is recorded
    assert {"temperature", "setpoint", "actuator_command", "active_region"} <= set(GRAPH_TOPICS)


# ---- the nodes as built -------------------------------------------------------------------
@pytest.fixture(scope="module")
def built_nodes(tmp_path_factory):
    """Every node class of the four packages, built in one namespace (not spun: only their
    publishers and subscriptions are looked at)."""
    from pt326_control.console.hub import ConsoleHub
    from pt326_control.console.node import ConsoleNode
    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bag.recorder_node import BagRecorderNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph
    from pt326_identification.identification.staircase_node import StaircaseInputNode

    out = tmp_path_factory.mktemp("topics")
    # the console's guard condition needs the SingleThreadedExecutor (console/graph.py)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PT326_EXECUTOR", "single")
        with InProcessGraph(namespace="/bench7") as graph:
            nodes = [graph.add(DriverNode, use_sim_time=False, parameters={"lockstep": True}),
                     graph.add(CalibrationNode), graph.add(ControllerNode),
                     graph.add(SetpointProfileNode), graph.add(StaircaseInputNode),
                     graph.add(BagRecorderNode, out / "bag"),
                     graph.add(ConsoleNode, ConsoleHub(),
                               options={"namespaces": ["/bench7"], "runs_dir": str(out)})]
            nodes.append(nodes[-1].taken.node)  # the readers the console takes from itself
            yield [(node.get_name(), endpoint) for node in nodes
                   for endpoint in (*node.publishers, *node.subscriptions)]


def _row(full_name: str) -> topics.Topic:
    name = full_name if full_name in ROS_WIDE else full_name.removeprefix("/bench7/")
    assert name in topics.BY_NAME, f"{full_name} is not in topics.py"
    return topics.BY_NAME[name]


def test_every_endpoint_of_every_node_is_a_row_of_the_table_with_its_type_and_qos(built_nodes):
    seen = set()
    for node, endpoint in built_nodes:
        topic = _row(endpoint.topic_name)
        assert endpoint.msg_type is topic.message_class(), (node, endpoint.topic_name)
        # the table's QoS; a subscriber may keep a deeper queue of its own (depth is local:
        # no publisher has to match it), never a shallower one
        got, want = endpoint.qos_profile, qos_profile(topic.qos)
        assert (got.reliability, got.durability, got.history) == (
            want.reliability, want.durability, want.history), (node, endpoint.topic_name)
        deeper_own_queue = got.depth > want.depth and isinstance(endpoint, Subscription)
        assert got.depth == want.depth or deeper_own_queue, (node, endpoint.topic_name)
        seen.add(topic.name)
    assert seen == set(topics.BY_NAME)  # and the table holds no topic nobody uses


# ---- the rule, by AST ---------------------------------------------------------------------
#: calls that take a topic name: rclpy's, ours (node_tools, in_process_graph, bag_io)
GRAPH_CALLS = {"create_publisher", "create_subscription", "publisher", "subscription",
               "count_publishers", "count_subscribers", "get_publishers_info_by_topic",
               "get_subscriptions_info_by_topic", "wait_for_subscribers", "scalar_series",
               "read_messages", "in_namespace"}
#: names no module but topics.py has reason to write: the graph's own topics (relative, or
#: in a namespace), the ROS-wide ones and the types
OWN = ("actuator_command", "applied_command", "active_region")
TYPES = {t.type for t in topics.TOPICS}
TOPIC_NAMES = set(topics.BY_NAME)


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def _strings(node: ast.AST):
    """Every string written in an expression (f-strings' literal parts included)."""
    for sub in ast.walk(node):
        if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
            yield sub


def _is_topic_name(text: str) -> bool:
    return text in TOPIC_NAMES or text.lstrip("/") in TOPIC_NAMES or any(
        text.endswith("/" + n) for n in TOPIC_NAMES)


def _only_for_topics(text: str) -> bool:
    return (text in TYPES or text in ROS_WIDE
            or any(text == n or text.endswith("/" + n) for n in OWN))


def topic_literals(source: str) -> list[tuple[int, str]]:
    """Where a module writes a topic by hand: (line, text) for each."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if called not in GRAPH_CALLS:
                continue
            args = [*node.args, *(k.value for k in node.keywords)]
            if called in ("create_publisher", "create_subscription"):
                # whatever names the topic (its second argument, or topic=) is not written here
                named = [k.value for k in node.keywords if k.arg == "topic"] or node.args[1:2]
                found += [(s.lineno, s.value) for a in named for s in _strings(a)]
            found += [(s.lineno, s.value) for a in args for s in _strings(a)
                      if _is_topic_name(s.value)]
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docs and _only_for_topics(node.value)):
            found.append((node.lineno, node.value))
    return sorted(set(found))


def package_modules() -> list[Path]:
    found = [p for pkg in ("pt326_sim", "pt326_driver", "pt326_control", "pt326_identification")
             for p in sorted((REPO / pkg).rglob("*.py"))
             if "build" not in p.parts and p.name != "setup.py"]
    return [p for p in found if p != REPO / "pt326_driver/pt326_driver/ros/topics.py"]


def test_the_rule_finds_a_topic_written_by_hand():
    bad = '''
self.create_publisher(Float64, "heater_power", QOS)
self.create_subscription(Float64, f"{ns}/anything", cb, QOS)
node.create_subscription(msg_type=Float64, topic="x", callback=cb, qos_profile=QOS)
publisher(node, topics.SETPOINT, absolute(ns, "setpoint"))
node.count_subscribers("voltage")
wait_for_subscribers(graph, driver, {"temperature": 2})
scalar_series(messages, "/bench2/temperature")
DRAWN = ("actuator_command", "active_region")
TYPE = "sensor_msgs/msg/Temperature"
def read_bag(path, input_topic="/actuator_command"): ...
'''
    found = topic_literals(bad)
    assert [line for line, _ in found] == [2, 3, 4, 5, 6, 7, 8, 9, 9, 10, 11], found
    good = '''
"""A docstring may say actuator_command and std_msgs/msg/Float64."""
self._pub = publisher(self, topics.ACTUATOR_COMMAND)
subscription(node, topic, cb, topic.in_namespace(ns), event_callbacks=no_events())
cols = {name: [] for name in ("voltage", "temperature")}  # columns, not topics
self.create_timer(0.1, self._tick)
'''
    assert topic_literals(good) == []


def test_no_package_module_but_topics_py_writes_a_topic_by_hand():
    modules = package_modules()
    assert len(modules) > 50 and any(p.name == "driver_node.py" for p in modules)
    offenders = {str(p.relative_to(REPO)): found for p in modules
                 if (found := topic_literals(p.read_text()))}
    assert offenders == {}, "take these from pt326_driver/ros/topics.py"


def test_the_step_test_summary_names_the_topics_as_the_bag_does():
    """Absolute names, as ``ros2 bag info`` lists them (``/diagnostics``, not ``//diagnostics``)."""
    from pt326_identification.identification.staircase import Staircase
    from pt326_identification.identification.step_test import StepTestResult, experiment_summary

    result = StepTestResult(Path("bag"), Staircase.from_levels(), {}, 10, 1.0, 1.0, "mcap")
    assert experiment_summary(result, 0.1)["topics"] == [
        "/voltage", "/temperature", "/actuator_command", "/applied_command", "/diagnostics"]
