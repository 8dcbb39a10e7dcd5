"""General-input identification on real PT326 data: Ljung's dryer record (DaISy 96-006).

Binary random input, Ts = 0.08 s, sub-second dynamics. Estimate on samples 1-500, validate on
501-1000, mean removed (the reference setup in test/data/README.md): FOPDT must reach 85 % on
the validation half and SOPDT 89 % (references: 85.8 % and 90.0 %).
"""

from pathlib import Path

import pytest
import yaml

from pt326_identification.identification import identify
from pt326_identification.identification.input_steps import choose_method
from pt326_identification.identification.recorded_data import load_recording
from pt326_identification.identification.single_model import identify_general

DRYER = Path(__file__).parent / "data" / "dryer_pt326.csv"
ESTIMATE, VALIDATE = slice(0, 500), slice(500, 1000)


@pytest.fixture(scope="module")
def dryer():
    return load_recording(DRYER)


@pytest.fixture(scope="module")
def models(dryer):
    return identify_general(dryer, ESTIMATE, VALIDATE, ("fopdt", "sopdt"))


def test_the_fixture_is_the_dryer_record(dryer):
    assert len(dryer) == 1000
    assert dryer.sample_time == pytest.approx(0.08)
    assert set(dryer.u) == {3.41, 6.41}
    assert choose_method(dryer) == "general"  # 190 switches: not a staircase


def test_fopdt_reaches_85_percent_on_validation(models):
    assert models.validation_percent["fopdt"] >= 85.0
    m = models.fits["fopdt"].model
    # sub-second dynamics, as the reference: K 0.956, tau 0.37 s (theta: see the data README)
    assert m.K == pytest.approx(0.956, rel=0.05)
    assert m.tau == pytest.approx(0.37, rel=0.1)
    assert 0.1 < m.theta < 0.4


def test_sopdt_reaches_89_percent_on_validation(models):
    assert models.validation_percent["sopdt"] >= 89.0
    assert models.validation_percent["sopdt"] > models.validation_percent["fopdt"]
    m = models.fits["sopdt"].model
    assert m.K == pytest.approx(0.925, rel=0.05)
    assert m.tau1 == pytest.approx(0.26, rel=0.15) and m.tau2 == pytest.approx(0.13, rel=0.15)


def test_command_writes_the_models_and_figures(tmp_path, capsys):
    out, figs = tmp_path / "dryer.yaml", tmp_path / "figures"
    assert identify.main([str(DRYER), "--sopdt", "--estimate", "1-500", "--validate",
                          "501-1000", "-o", str(out), "--figures", str(figs)]) == 0
    data = yaml.safe_load(out.read_text())
    (region,) = data["regions"]
    assert data["method"] == "general" and data["sample_time"] == pytest.approx(0.08)
    assert region["fopdt"]["validation_fit_percent"] >= 85.0
    assert region["sopdt"]["validation_fit_percent"] >= 89.0
    assert {"K", "tau", "theta"} <= set(region)
    assert (figs / "validation.png").stat().st_size > 10_000
    assert "validation" in capsys.readouterr().out


@pytest.mark.parametrize("args,message", [
    (["--estimate", "1-2000"], "not within the record"),
    (["--estimate", "five"], "FIRST-LAST"),
    (["--method", "steps", "--estimate", "1-500"], "--method general"),
])
def test_bad_ranges_are_refused_in_one_line(args, message, capsys):
    assert identify.main([str(DRYER), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
