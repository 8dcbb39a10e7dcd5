"""Parameter schemas and params files: one declaration per parameter, checked values,
sections that apply in any namespace, shared values set once, docs that cannot drift."""

import math
import subprocess
import sys
from array import array
from dataclasses import dataclass

import pytest

from pt326_control.parameter_docs import render
from pt326_driver.ros.params_files import node_values, read_params_file, shared_value_problems
from pt326_sim.parameter_schema import (
    Param,
    ParameterError,
    Schema,
    checked_fields,
    config_values,
    field_schema,
    param,
    parameter_values,
    part,
    redeclared,
    shared,
)

from conftest import PARAMS, REPO

SCHEMA = Schema((Param("gains", [1.0, 2.0], "gains", bounds=(0.0, None)),
                 Param("limits", [0.0, 4.0], "limits", size=2),
                 Param("mode", "a", "mode", choices=("a", "b")),
                 Param("count", 3, "count", bounds=(1, 10)),
                 Param("initial", math.nan, "initial", allow_nan=True)))


def test_values_are_typed_and_checked_one_by_one():
    values = SCHEMA.check({"gains": [1, 2.5], "count": 4})
    assert values["gains"] == [1.0, 2.5] and type(values["gains"][0]) is float
    assert values["mode"] == "a" and math.isnan(values["initial"])
    assert SCHEMA.check({"gains": array("d", [0.5])})["gains"] == [0.5]  # as rclpy gives them


@pytest.mark.parametrize("values,reason", [
    ({"gains": [1.0, -0.1]}, "gains values must not be negative"),
    ({"limits": [0.0]}, "limits must hold 2 values"),
    ({"mode": "c"}, "mode must be one of a, b"),
    ({"count": 11}, "count must be within 1..10"),
    ({"count": 2.0}, "count must be an integer"),
    ({"gains": 1.0}, "gains must be a list of doubles"),
    ({"gains": [math.inf]}, "gains must be finite"),
    ({"initial": math.inf}, "initial must be finite"),
    ({"nope": 1}, "unknown parameter"),
])
def test_a_bad_value_is_refused_with_the_reason(values, reason):
    with pytest.raises(ParameterError, match=reason):
        SCHEMA.check(values)


def test_a_section_applies_in_any_namespace_and_only_holds_checked_values():
    assert SCHEMA.section("node", {"count": 5}) == {"/**/node": {"ros__parameters":
                                                                 {"count": 5}}}
    with pytest.raises(ParameterError):
        SCHEMA.section("node", {"count": 0})


def test_a_schema_cannot_declare_a_name_twice_or_a_default_it_refuses():
    with pytest.raises(TypeError, match="twice"):
        Schema((Param("a", 1, "a"), Param("a", 2, "a")))
    with pytest.raises(TypeError, match="default"):
        Param("a", 0, "a", bounds=(1, 2))
    with pytest.raises(TypeError, match="empty"):
        Param("a", [], "a")


def test_rcl_key_precedence_and_nested_names(tmp_path):
    data = {"/**": {"ros__parameters": {"sample_time": 0.2, "x": 1}},
            "/**/driver": {"ros__parameters": {"x": 2, "sim": {"seed": 4}}},
            "/bench2/driver": {"ros__parameters": {"x": 3}}}
    assert node_values(data, "driver") == {"sample_time": 0.2, "x": 2, "sim.seed": 4}
    assert node_values(data, "driver", "/bench2")["x"] == 3
    assert node_values(data, "calibration") == {"sample_time": 0.2, "x": 1}


def test_the_bench_file_gives_shared_values_that_agree():
    data = read_params_file(PARAMS / "pt326.yaml")
    assert shared_value_problems(data) == []
    for node in ("driver", "switching_pi"):
        assert node_values(data, node)["sample_time"] == 0.1
    assert list(data)[-1] == "/**"  # last: a command line's -p (which joins /**) then wins
    split = {"/**/driver": {"ros__parameters": {"sample_time": 0.1}},
             "/**/switching_pi": {"ros__parameters": {"sample_time": 0.2}}}
    assert "sample time" in shared_value_problems(split)[0]


def test_the_experiment_refuses_a_file_whose_nodes_disagree(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/driver:\n  ros__parameters:\n    calibration_coefficients: [1.0, 30.0]\n")
    out = subprocess.run([sys.executable, "-m", "pt326_control.experiment", "--params-file",
                          str(bad), "--output-dir", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr.startswith("error: ") and "calibration" in out.stderr
    assert "Traceback" not in out.stderr and not (tmp_path / "run").exists()


def test_the_parameter_docs_are_generated_from_the_schemas():
    assert (REPO / "docs" / "parameters.md").read_text() == render(), (
        "docs/parameters.md has drifted from the schemas: run make docs")


# ---- a config dataclass as the one declaration ----------------------------------------------
@dataclass(frozen=True)
class Settings:
    gains: tuple = param((1.0, 2.0), "gains", bounds=(0.0, None))
    low: float = part(0.0, "limits", 0, "limits [low, high]", bounds=(-5.0, 5.0))
    high: float = part(4.0, "limits", 1, bounds=(-5.0, 5.0))
    period: float = shared(0.1)
    table: tuple = param((), "a table", switch="use_table", switch_description="use it",
                         empty_default=(1.0, 2.0))
    mode: str = param("a", "mode", choices=("a", "b"))

    def __post_init__(self):
        reason = checked_fields(self)
        if reason:
            raise ValueError(reason)


@dataclass(frozen=True)
class MoreSettings(Settings):
    table: tuple = redeclared(Settings, "table", (3.0, 4.0))


def test_the_fields_give_the_schema_with_each_mapping_declared_once():
    schema = field_schema(Settings)
    assert schema.names == ("gains", "limits", "use_table", "table", "mode")
    assert schema.defaults() == {"gains": [1.0, 2.0], "limits": [0.0, 4.0], "use_table": False,
                                 "table": [1.0, 2.0], "mode": "a"}
    assert (schema["limits"].size, schema["limits"].description) == (2, "limits [low, high]")
    assert field_schema(Settings, shared=True).names == ("period",)  # the loop declares it
    assert field_schema(MoreSettings).defaults()["use_table"] is True
    assert field_schema(MoreSettings)["table"].description == "a table"


def test_the_fields_map_both_ways_and_check_on_construction():
    s = Settings(gains=(1, 3), low=-1, table=(5.0,))
    assert s.gains == (1.0, 3.0) and type(s.low) is float  # typed on construction
    values = parameter_values(s)
    assert values == {"gains": [1.0, 3.0], "limits": [-1.0, 4.0], "period": 0.1,
                      "use_table": True, "table": [5.0], "mode": "a"}
    assert Settings(**config_values(Settings, values)) == s
    assert config_values(Settings, {"use_table": False, "table": [9.0]})["table"] == ()
    assert "table" not in parameter_values(Settings())  # off: left to the node
    with pytest.raises(ParameterError, match=r"limits must be \[low, high\], got \[1.0\]"):
        config_values(Settings, {"limits": [1.0]})
    for bad, why in [({"gains": (1.0, -1.0)}, "gains values must not be negative, got -1.0"),
                     ({"high": math.nan}, r"high \(limits\[1\]\) must be finite, got nan"),
                     ({"low": -6.0}, r"low \(limits\[0\]\) must be within -5..5, got -6.0"),
                     ({"mode": "c"}, "mode must be one of a, b, got 'c'"),
                     ({"period": math.inf}, "period must be finite"),
                     ({"gains": "12"}, "gains must be a list of numbers"),
                     ({"mode": 1}, "mode must be a string")]:
        with pytest.raises(ValueError, match=why):
            Settings(**bad)
