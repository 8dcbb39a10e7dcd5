"""fit_calibration: Table 1 -> eq. (1), the refusals, and a YAML the calibration node loads."""

import math

import numpy as np
import pytest
import yaml

from pt326_driver.bench.calibration import is_increasing
from pt326_driver.ros.params_files import node_values
from pt326_identification.calibration import fit_calibration as calibration_fit
from pt326_identification.calibration.fit_calibration import (
    CalibrationFitError,
    fit_calibration,
    read_table,
)

from conftest import PARAMS

EQ1 = (0.0720, -0.3033, 2.2459, 38.1792)
TABLE1 = PARAMS / "calibration_table1.csv"


def test_table1_gives_eq1_within_5e_4():
    table = read_table(TABLE1)
    assert len(table.voltages) == 6
    fit = fit_calibration(table.voltages, table.temperatures)
    assert fit.order == 3
    for got, want in zip(fit.coefficients, EQ1):
        assert abs(got - want) <= 5e-4, (fit.coefficients, EQ1)
    # the residuals are the table minus the fit, point by point, and the RMS is theirs
    assert np.allclose(fit.residuals, table.temperatures - np.polyval(EQ1, table.voltages),
                       atol=0.03)  # eq. (1) is printed to 4 decimals
    assert fit.rms == pytest.approx(np.sqrt(np.mean(fit.residuals ** 2)))
    assert 0.5 < fit.rms < 1.5  # the paper: "the error ... is small"
    assert is_increasing(fit.coefficients, *fit.signal_range)


def test_command_prints_residuals_and_writes_a_params_file(tmp_path, capsys):
    out = tmp_path / "calibration.yaml"
    assert calibration_fit.main([str(TABLE1), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "RMS residual" in printed
    assert printed.count("\n      ") >= 6  # a row per point
    params = node_values(yaml.safe_load(out.read_text()), "calibration")
    assert np.allclose(params["coefficients"], EQ1, atol=5e-4)
    assert all(isinstance(c, float) for c in params["coefficients"] + params["signal_range"])


def test_the_calibration_node_loads_the_written_file(tmp_path):
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.ros.in_process_graph import InProcessGraph

    out = tmp_path / "calibration.yaml"
    assert calibration_fit.main([str(TABLE1), "--order", "2", "-o", str(out)]) == 0
    want = node_values(yaml.safe_load(out.read_text()), "calibration")
    with InProcessGraph() as graph:
        node = graph.add(CalibrationNode, params_file=out)
        assert node.calibration.coefficients == pytest.approx(want["coefficients"])
        assert len(node.calibration.coefficients) == 3


@pytest.mark.parametrize("volts,temps,order,reason", [
    ([-3.5, -2.5, 1.3, 4.5], [23, 30, 40, 50], 3, "too few points"),
    ([-3.5, -2.5, 1.3, 4.5, math.nan, 7.6], [23, 30, 40, 50, 60, 70], 3, "non-finite"),
    ([-3.5, -2.5, 1.3, 4.5, 6.7, 7.6], [23, 30, 40, math.inf, 60, 70], 3, "non-finite"),
    # a table whose cubic rises, falls and rises again: one voltage, several temperatures
    ([-3, -2, -1, 0, 1, 2, 3], [20, 40, 42, 30, 28, 45, 70], 3, "not strictly increasing"),
    ([1, 1, 2, 2, 3], [30, 31, 40, 41, 50], 3, "distinct voltages"),
    ([1, 2, 3, 4], [30, 40, 50, 60], 0, "order"),
])
def test_unusable_tables_are_refused_with_the_reason(volts, temps, order, reason):
    with pytest.raises(CalibrationFitError, match=reason):
        fit_calibration(volts, temps, order)


def test_refusals_are_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("temperature_degC,measured_signal_V\n20,-3\n40,-2\n42,-1\n30,0\n28,1\n"
                   "45,2\n70,3\n")
    assert calibration_fit.main([str(bad), "-o", str(tmp_path / "x.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "Traceback" not in err
    assert "not strictly increasing" in err
    assert not (tmp_path / "x.yaml").exists()
    assert calibration_fit.main([str(tmp_path / "missing.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "words.csv").write_text("temperature_degC,measured_signal_V\nwarm,cold\n")
    assert calibration_fit.main([str(tmp_path / "words.csv")]) == 2
    assert "not two numbers" in capsys.readouterr().err
