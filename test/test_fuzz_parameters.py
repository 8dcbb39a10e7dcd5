"""Fuzzing the parameters of every node (Hypothesis): a set is accepted or refused whole.

Through the schemas' check and each node's build function (what the on-set callback runs),
random sets of changes, valid and not (wrong types, non-finite values, wrong sizes, out of
range, empty lists, junk strings) must either build a usable config or be refused with a
ValueError/TypeError carrying the reason; any other exception would escape rclpy's on-set
callback and end the node. For a few cases the same goes through a real node's
``set_parameters_atomically``: after a refusal nothing has changed, after an acceptance
everything has, and the node's config is the one built from the whole new set.
"""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter

from pt326_control import controller_node, setpoint_profile_node
from pt326_control.control_loop import loop_parameters
from pt326_control.controllers import all_parameters, make_controller
from pt326_driver.bench import calibration_node
from pt326_driver.bench.driver_parameters import PARAMETERS as DRIVER
from pt326_driver.bench.driver_parameters import backend_parameters, driver_settings
from pt326_driver.bench.interlocks import HeaterInterlock
from pt326_identification.identification import staircase_node
from pt326_sim.parameter_schema import merged, params_in

NODES = {
    "driver": (params_in(DRIVER, [n for n in DRIVER.names if n != "backend"])
               + backend_parameters("simulated"), driver_settings),
    "calibration": (calibration_node.PARAMETERS, calibration_node.build),
    "switching_pi": (loop_parameters() + all_parameters(), controller_node.build),
    "setpoint_profile": (setpoint_profile_node.PARAMETERS, setpoint_profile_node.build),
    "input_staircase": (staircase_node.PARAMETERS, staircase_node.build),
}
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)


def near(p):
    """Values of ``p``'s own type, mostly around its default and its bounds."""
    base = {bool: st.booleans(), int: st.integers(-5, 10**6), str: st.text(max_size=12),
            float: st.one_of(ANY_FLOAT, st.floats(-100.0, 100.0))}[p._type]
    if p.choices:
        base = st.one_of(st.sampled_from(p.choices), base)
    if p._type is float and p.bounds:
        edges = [b for b in p.bounds if b is not None]
        base = st.one_of(base, st.sampled_from(edges), *(st.floats(b - 1, b + 1) for b in edges))
    if not p.is_array:
        return st.one_of(st.just(p.default), base)
    lists = st.lists(base, min_size=0, max_size=6)
    grown = st.builds(lambda d, x: [*d, x], st.just(p.default), base)
    return st.one_of(st.just(p.default), lists, grown,
                     st.builds(lambda d, k, x: [x if i == k else v for i, v in enumerate(d)],
                               st.just(p.default), st.integers(0, len(p.default) - 1), base))


def junk():
    return st.one_of(st.none(), st.booleans(), st.integers(), ANY_FLOAT, st.text(max_size=5),
                     st.lists(ANY_FLOAT, max_size=4), st.lists(st.integers(), max_size=4),
                     st.lists(st.text(max_size=3), max_size=3))


def changes(schema):
    """A random subset of the schema's parameters, each with a random value."""
    return st.fixed_dictionaries({}, optional={p.name: st.one_of(near(p), junk())
                                               for p in schema})


def usable(node, config):
    """A config that was accepted is one the node's core can run with."""
    if node == "driver":
        interlock = HeaterInterlock(*config)
        for v in (-1e9, 0.5, 4.0, 1e9):
            interlock.accept_command(v)
            out = interlock.output()
            assert interlock.config.output_min <= out <= interlock.config.output_max
    elif node == "switching_pi":
        loop_config, form, law = config
        assert loop_config.setpoint_limits[0] < loop_config.setpoint_limits[1]
    elif node == "calibration":
        assert math.isfinite(config.temperature(1.0))


@pytest.mark.parametrize("node", sorted(NODES))
def test_a_random_set_builds_a_usable_config_or_is_refused_with_a_reason(node):
    schema, build = NODES[node]

    @settings(max_examples=150, deadline=None)
    @given(change=changes(schema))
    def check(change):
        try:
            values = schema.check(merged(schema, schema.defaults(), change))
            config = build(values)
        except (ValueError, TypeError) as exc:  # refused whole, with the reason
            assert str(exc)
            return
        usable(node, config)

    check()


def test_every_accepted_controller_set_runs_its_law():
    schema, build = NODES["switching_pi"]

    @settings(max_examples=150, deadline=None)
    @given(change=changes(schema))
    def check(change):
        try:
            values = schema.check(merged(schema, schema.defaults(), change))
            build(values)
        except (ValueError, TypeError):
            return
        law = make_controller(values["form"], values)
        for sp, y in ((40.0, 30.0), (60.0, 70.0), (25.0, 25.0)):
            step = law.update(sp, y, None)
            assert math.isfinite(step.output)

    check()


# ---- through a real node: set_parameters_atomically ---------------------------------------
def ros_value(p):
    """Values rclpy can carry (no None, lists of one type), of the right type or not."""
    scalars = st.one_of(st.booleans(), st.integers(-10, 10), ANY_FLOAT, st.text(max_size=4))
    lists = st.one_of(st.lists(ANY_FLOAT, min_size=1, max_size=5),
                      st.lists(st.integers(-3, 3), min_size=1, max_size=4))
    return st.one_of(near(p).filter(lambda v: v is not None and v != []), scalars, lists)


@pytest.fixture(scope="module")
def graph():
    from pt326_driver.ros.in_process_graph import InProcessGraph

    g = InProcessGraph()
    yield g
    g.close()


@pytest.fixture(scope="module")
def nodes(graph):
    from pt326_control.controller_node import ControllerNode
    from pt326_driver.bench.backends.simulated import SimulatedBackend
    from pt326_driver.bench.driver_node import DriverNode

    return {"driver": graph.add(DriverNode, SimulatedBackend(), use_sim_time=False),
            "switching_pi": graph.add(ControllerNode)}


def snapshot(node):
    return {n: node.get_parameter(n).value for n in node.params.schema.names}


def same(a, b):
    return repr(a) == repr(b)  # NaN-safe, list vs array-safe enough for a snapshot


@pytest.mark.parametrize("name", ["driver", "switching_pi"])
def test_a_real_node_applies_an_atomic_set_whole_or_not_at_all(nodes, name):
    node = nodes[name]
    writable = [p for p in node.params.schema if not p.read_only]

    @settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
    @given(change=st.fixed_dictionaries({}, optional={p.name: ros_value(p) for p in writable}))
    def check(change):
        try:
            params = [Parameter(k, value=v) for k, v in change.items()]
        except TypeError:
            return  # not a value ROS can carry at all
        before, config_before = snapshot(node), node.params.config
        result = node.set_parameters_atomically(params)
        after = snapshot(node)
        if not result.successful:
            assert same(after, before) and node.params.config is config_before
            return
        for k, v in change.items():
            assert same(list(after[k]) if isinstance(v, list) else after[k], v)
        assert same(node.params.values, {k: node.params.schema[k].validated(after[k])
                                         for k in after})

    check()
