"""One home per fact: the paper's numbers and the DAQ's ranges live in pt326_sim/facts.py.

The literals here are the paper's (and the USB-1208FS's) numbers, checked against; the AST rule
at the end keeps the package modules from writing them again.
"""

from __future__ import annotations

import ast

import pytest

from pt326_driver.bench.backends import usb1208fs_protocol as proto
from pt326_driver.bench.driver_parameters import PARAMETERS as DRIVER_PARAMETERS
from pt326_driver.bench.interlocks import InterlockConfig
from pt326_identification.identification import regional_models, staircase
from pt326_sim import facts
from pt326_sim.plant import PlantParams

from conftest import REPO


def test_the_facts_are_the_papers_and_the_daqs_numbers():
    assert facts.EQ1_COEFFICIENTS == (0.0720, -0.3033, 2.2459, 38.1792)
    assert facts.EQ2_MODELS == ((9.5, 6.5), (8.0, 15.0), (10.0, 16.0))
    assert (facts.EQ3_KP, facts.EQ3_KI) == ((1.3, 1.5, 1.8), (0.11, 0.13, 0.12))
    assert facts.SAMPLE_TIME == 0.1 and facts.REGION_BOUNDS == (1.0, 2.0)
    assert facts.STAIRCASE_INPUTS == (0.0, 1.0, 2.0, 3.0) and facts.STAIRCASE_STEP_TIME == 60.0
    assert facts.AMBIENT_TEMPERATURE == 29.6
    assert facts.DAQ_OUTPUT_RANGE == (0.0, 4.095) and facts.DAQ_OUTPUT_COUNTS == 4095


def test_each_user_of_a_fact_holds_the_facts_value():
    assert PlantParams().ambient_temperature == facts.AMBIENT_TEMPERATURE
    assert InterlockConfig().output_max == facts.DAQ_OUTPUT_RANGE[1]
    assert proto.AOUT_MAX_COUNTS == facts.DAQ_OUTPUT_COUNTS
    assert proto.AOUT_MAX_VOLTS == pytest.approx(facts.DAQ_OUTPUT_RANGE[1], abs=1e-12)
    assert staircase.PAPER_LEVELS == facts.STAIRCASE_INPUTS
    assert regional_models.DEFAULT_BOUNDS == facts.REGION_BOUNDS
    trip = {p.name: p for p in DRIVER_PARAMETERS.params}["trip_temperature"]
    assert tuple(trip.bounds) == facts.TRIP_TEMPERATURE_RANGE


@pytest.mark.parametrize("trip,ok", [(20.0, True), (80.0, True), (19.9, False), (80.1, False)])
def test_the_interlock_and_the_driver_parameter_take_the_same_trip_range(trip, ok):
    """Checked in two places (the core, and the ROS parameter's bounds): one range."""
    try:
        InterlockConfig(trip_temperature=trip)
        core = True
    except ValueError as exc:
        assert "within 20..80 degC" in str(exc)
        core = False
    lo, hi = {p.name: p for p in DRIVER_PARAMETERS.params}["trip_temperature"].bounds
    assert core is ok is (lo <= trip <= hi)


# ---- the rule, by AST ---------------------------------------------------------------------
#: Numbers that are only ever these facts (eq. 1's coefficients, 4.095 V, the ambient, the
#: staircase's ends).
FACT_NUMBERS = {4.095, 29.6, 38.1792, 2.2459, 0.3033, 0.072, 39.5, 48.7}
#: Whole tuples of facts (only float literals count: (0, 1, 2, 3) may be levels of a log).
FACT_TUPLES = {facts.REGION_BOUNDS, facts.EQ3_KP, facts.EQ3_KI, facts.STAIRCASE_INPUTS,
               facts.DAQ_OUTPUT_RANGE, facts.EQ1_COEFFICIENTS, facts.TRIP_TEMPERATURE_RANGE,
               facts.STAIRCASE_TEMPERATURES, facts.THROTTLE_RANGE_DEG, *facts.EQ2_MODELS}
SAMPLE_TIME_NAMES = {"sample_time", "ts"}


def _value(node):
    try:
        return ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, RecursionError):
        return None


def _float_tuple(node) -> tuple | None:
    if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) > 1 and all(
            isinstance(_value(e), float) for e in node.elts):
        return tuple(_value(e) for e in node.elts)
    return None


def fact_literals(source: str) -> list[tuple[int, str]]:
    """Where a module writes a fact again: (line, what) for each."""
    tree = ast.parse(source)
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Constant) and type(node.value) is float
                and abs(node.value) in FACT_NUMBERS):
            found.append((node.lineno, repr(node.value)))
        elif (t := _float_tuple(node)) is not None and t in FACT_TUPLES:
            found.append((node.lineno, repr(t)))
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            pairs = [*zip((a.posonlyargs + a.args)[::-1], a.defaults[::-1]),
                     *zip(a.kwonlyargs, a.kw_defaults)]
            found += [(node.lineno, f"{arg.arg}=0.1") for arg, d in pairs
                      if d is not None and arg.arg in SAMPLE_TIME_NAMES and _value(d) == 0.1]
        elif (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
              and node.target.id in SAMPLE_TIME_NAMES and node.value is not None
              and _value(node.value) == 0.1):
            found.append((node.lineno, f"{node.target.id}: 0.1"))
        elif isinstance(node, ast.Call):
            called = getattr(node.func, "id", getattr(node.func, "attr", ""))
            args = [_value(a) for a in node.args[:2]]
            if called == "Param" and len(args) == 2 and args[0] in SAMPLE_TIME_NAMES \
                    and args[1] == 0.1:
                found.append((node.lineno, f"Param({args[0]!r}, 0.1)"))
            if called == "add_argument" and "--sample-time" in args and any(
                    k.arg == "default" and _value(k.value) == 0.1 for k in node.keywords):
                found.append((node.lineno, "--sample-time default 0.1"))
    return sorted(found)


def test_the_rule_finds_a_fact_written_again():
    bad = '''
output_max: float = 4.095
bounds = (1.0, 2.0)
def simulate(plant, sample_time: float = 0.1): ...
sample_time: float = 0.1
Param("sample_time", 0.1, "s")
p.add_argument("--sample-time", type=float, default=0.1)
AMBIENT = 29.6
'''
    assert [line for line, _ in fact_literals(bad)] == [2, 3, 4, 5, 6, 7, 8]
    good = '''
from pt326_sim.facts import SAMPLE_TIME
def simulate(plant, sample_time: float = SAMPLE_TIME, margin=0.1): ...
LEVELS = {0: "OK", 1: "WARN"}
mask = (raw >> 3) & 0xFFF
window = (1, 2)
'''
    assert fact_literals(good) == []


def test_no_package_module_but_facts_py_writes_a_fact_again():
    modules = [p for pkg in ("pt326_sim", "pt326_driver", "pt326_control", "pt326_identification")
               for p in sorted((REPO / pkg).rglob("*.py"))
               if p.name not in ("facts.py", "setup.py") and "build" not in p.parts]
    assert len(modules) > 50
    offenders = {str(p.relative_to(REPO)): found for p in modules
                 if (found := fact_literals(p.read_text()))}
    assert offenders == {}, "take these from pt326_sim.facts (or the plant's PlantParams)"
