"""`commission` on the simulated bench: its phases, its files, its refusals, Ctrl-C."""

import csv
import json
from dataclasses import replace

import pytest

from pt326_identification.commissioning import commission
from pt326_identification.commissioning.progress import PHASES
from pt326_sim.plant import PlantParams, PT326Plant
from pt326_sim.plant_file import read_plant_file, write_plant_file
from pt326_sim.units import highest_temperature, named_unit, unit_family


def _run(tmp_path, *extra, out="c"):
    return commission.main(["--output-dir", str(tmp_path / out), *extra])


def test_it_commissions_the_third_plant_and_leaves_a_twin(tmp_path, capsys):
    unit = named_unit("third").params
    plant_file = write_plant_file(tmp_path / "third.yaml", unit)
    assert _run(tmp_path, "--plant-file", str(plant_file), "--seed", "3") == 0
    text = capsys.readouterr().out
    for phase in PHASES:
        assert phase in text
    out = tmp_path / "c"
    report = json.loads((out / "commission.json").read_text())
    assert report["status"] == "commissioned"
    assert report["bench_time_s"] < 600  # experiment and verification: 10 minutes at most
    tuning = report["phases"]["tuning"]
    assert tuning["run"] and tuning["form"] == "predictive" and len(tuning["bound"]) == 5
    assert tuning["paper_form"]["form"] == "positional"
    ver = report["phases"]["verification"]
    assert set(ver["runs"]) == {"new", "old"} and ver["kept"] in ("new", "old")
    for r in ver["runs"].values():
        assert len(r["measured"]) == len(r["predicted"]) == 5  # per step
        assert all(m["bound_settling_s"] > 0 for m in r["measured"])
    kept = ver["runs"][ver["kept"]]
    assert kept["measured_score"] <= min(r["measured_score"] for r in ver["runs"].values())
    _check_deployed(out, tuning["values"] if ver["kept"] == "new" else tuning["old_values"])
    _check_report(out / "report.html")
    twin = read_plant_file(out / "twin.yaml")
    a, b = PT326Plant(unit, seed=None), PT326Plant(twin, seed=None)
    for u in (0.0, 1.0, 2.0, 3.0):
        assert b.steady_state_temperature(u) == pytest.approx(a.steady_state_temperature(u),
                                                              abs=0.3)
    regions = report["phases"]["identification"]["region_models"]
    assert [r["region"] for r in regions] == ["I", "II", "III"]
    assert all(r["K_std_error"] > 0 and r["tau_std_error"] > 0 for r in regions)
    rows = list(csv.reader((out / "experiment.csv").open()))
    assert rows[0] == ["t_s", "u_V", "y_degC"] and len(rows) > 500


def _check_deployed(out, values):
    """params.yaml: complete, read as it is by the params-file reader and the main job."""
    from pt326_control import experiment
    from pt326_driver.ros.params_files import node_values, read_params_file

    data = read_params_file(out / "params.yaml")
    assert list(data)[-1] == "/**" and {"/**/driver", "/**/calibration",
                                        "/**/switching_pi"} <= set(data)
    control = node_values(data, "switching_pi")
    assert control["kp"] == pytest.approx(values["kp"]) and control["form"] == "predictive"
    assert node_values(data, "driver")["calibration_coefficients"] == \
        node_values(data, "calibration")["coefficients"]
    assert experiment.main(["--params-file", str(out / "params.yaml"), "--output-dir",
                            str(out / "main_job"), "--step-duration", "5"]) == 0


def _check_report(path):
    """Self-contained: no external reference, both figures inline."""
    from html.parser import HTMLParser

    refs, imgs = [], []

    class Page(HTMLParser):
        def handle_starttag(self, tag, attrs):
            for k, v in attrs:
                if k in ("src", "href") and v and not v.startswith("data:"):
                    refs.append(v)
            if tag == "img":
                imgs.append(dict(attrs))

    text = path.read_text()
    Page().feed(text)
    assert refs == []
    assert sorted(i["alt"] for i in imgs) == ["experiment", "verification"]
    assert all(i["src"].startswith("data:image/png;base64,") and len(i["src"]) > 5000
               for i in imgs)
    for part in ("models and their uncertainty", "The gains", "minimum-time bound",
                 "What was deployed"):
        assert part in text
    _check_report_in_chromium(path)


def _check_report_in_chromium(path):
    """Where Debian's chromium is installed: the page opened offline shows every figure
    (each image decoded, a real size) and fetched nothing but itself."""
    from cdp_browser import CHROMIUM, HeadlessChromium

    if CHROMIUM is None:
        return
    browser = HeadlessChromium(path.parent / "chromium-profile")
    try:
        browser.open(path.resolve().as_uri())
        sizes = browser.evaluate("Array.from(document.images).map(i => [i.alt, i.complete, "
                                 "i.naturalWidth])")
        fetched = browser.evaluate("performance.getEntriesByType('resource').map(e => e.name)")
    finally:
        browser.close()
    assert sorted(alt for alt, _, _ in sizes) == ["experiment", "verification"]
    assert all(done and width >= 400 for _, done, width in sizes)
    assert [u for u in fetched if not u.startswith("data:")] == []


@pytest.mark.parametrize("where", ["pre_checks", "identification_phase", "tune_on_twin",
                                   "verify"])
def test_a_fault_in_any_phase_stops_with_the_heater_off_and_the_record_kept(
        tmp_path, monkeypatch, capsys, where):
    written = []

    def fault(*args, **kwargs):
        raise RuntimeError("injected")
    monkeypatch.setattr(commission, where, fault)
    from pt326_driver.bench.backends.simulated import SimulatedBackend

    original_write = SimulatedBackend.write_output

    def spy(self, volts):
        written.append(volts)
        original_write(self, volts)
    monkeypatch.setattr(SimulatedBackend, "write_output", spy)
    assert _run(tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: commission stopped by a fault in phase") and "injected" in err
    assert len(err.splitlines()) == 1
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "fault" and "injected" in report["reason"]
    assert written and written[-1] == 0.0  # the heater's last command
    assert (tmp_path / "c" / "experiment.csv").exists()
    assert (tmp_path / "c" / "report.html").exists()


def test_tune_on_a_twin_and_an_untunable_form(tmp_path, capsys):
    from pt326_identification.tuning import tune

    assert _run(tmp_path, "--seed", "2") == 0
    out = tmp_path / "c"
    capsys.readouterr()
    assert tune.main([str(out / "models.yaml"), "--twin", str(out / "twin.yaml"),
                      "--form", "velocity"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: form velocity is tuned from region models")
    assert len(err.splitlines()) == 1
    code = tune.main([str(out / "models.yaml"), "--twin", str(out / "twin.yaml")])
    text = capsys.readouterr()
    assert code in (0, 1) and "tune on the twin" in text.out


def _weak(tmp_path, scale: float):
    weak = replace(PlantParams(), rise_points=tuple((u, r * scale)
                                                    for u, r in PlantParams().rise_points))
    return write_plant_file(tmp_path / "weak.yaml", weak), highest_temperature(weak)


def test_a_weak_heater_is_told_the_profile_it_can_reach(tmp_path, capsys):
    f, reach = _weak(tmp_path, 0.5)  # reaches 49 degC: short of 55 by far
    assert _run(tmp_path, "--plant-file", str(f)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: this bench reaches about") and "--setpoints" in err
    assert len(err.splitlines()) == 1
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "refused"
    # it stopped after the first stage: the heater never went above 2 V
    rows = list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]
    assert max(float(r[1]) for r in rows) <= 2.0


def test_a_heater_just_short_is_told_so_on_its_own_map(tmp_path, capsys):
    """Stage 1 knows the map only to 2 V; a bench short by little runs the experiment, and the
    fit of its own map up to the heater's limit decides, to within half a degree."""
    f, reach = _weak(tmp_path, 0.65)  # reaches 54.8 degC: short of 55 + the margin
    assert _run(tmp_path, "--plant-file", str(f)) == 2
    err = capsys.readouterr().err.strip()
    said = float(err.split("reaches about ")[1].split(" degC")[0])
    assert abs(said - reach) < 0.5 and "--setpoints" in err
    assert json.loads((tmp_path / "c" / "commission.json").read_text())["status"] == "refused"
    rows = list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]
    assert max(float(r[1]) for r in rows) == pytest.approx(4.0)  # the heater's limit measured
    assert float(rows[-1][1]) == 0.0


def test_a_unit_the_first_stage_underrates_is_commissioned(tmp_path, capsys):
    """A unit of the family that reaches 57.5 degC, whose reach the paper's shape above 2 V
    puts about 2 degC lower after stage 1 (``bench/commissioning_reach.py``), is not refused."""
    unit = unit_family(20, 7)[14]
    assert highest_temperature(unit) > 55.0 + 2.0
    f = write_plant_file(tmp_path / "unit.yaml", unit)
    assert _run(tmp_path, "--plant-file", str(f)) == 0
    assert json.loads((tmp_path / "c" / "commission.json").read_text())["status"] == \
        "commissioned"


def test_a_room_just_below_the_lowest_setpoint_is_served_one_at_it_refused(tmp_path, capsys):
    """The heater only heats: a room at the profile's 35 degC is refused before anything
    heats, with a profile it can serve; one 0.07 degC below it is commissioned (a unit of
    family seed 5 sits at 34.93 degC: issue 20's family takes rooms up to 35 degC)."""
    at = write_plant_file(tmp_path / "at.yaml", replace(PlantParams(), ambient_temperature=35.0))
    assert _run(tmp_path, "--plant-file", str(at), out="at") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: the bench is at 35.0 degC at rest") and "--setpoints" in err
    rows = list(csv.reader((tmp_path / "at" / "experiment.csv").open()))[1:]
    assert all(float(r[1]) == 0.0 for r in rows)
    unit = unit_family(20, 5)[18]
    assert 34.9 < unit.ambient_temperature < 35.0 - 0.05
    f = write_plant_file(tmp_path / "unit.yaml", unit)
    assert _run(tmp_path, "--plant-file", str(f), out="below") == 0
    report = json.loads((tmp_path / "below" / "commission.json").read_text())
    assert report["status"] == "commissioned"


def test_a_bench_not_at_rest_is_refused_before_it_heats(tmp_path, capsys):
    params = tmp_path / "p.yaml"
    params.write_text("/**/driver:\n  ros__parameters:\n    sim:\n"
                      "      initial_temperature: 45.0\n")
    assert _run(tmp_path, "--params-file", str(params)) == 2
    assert "not at rest" in capsys.readouterr().err
    rows = list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]
    assert all(float(r[1]) == 0.0 for r in rows)


@pytest.mark.parametrize("args, why", [
    (["--backend", "usb1208fs", "--plant-file", "unit.yaml"],
     "--plant-file is for the simulated bench only"),
    (["--console", "70000"], "--console PORT must be within 0..65535"),
    (["--setpoints", "35", "72"], "above 70 degC"),
    (["--throttle", "10"], "--throttle must be within"),
])
def test_bad_input_is_one_error_line(tmp_path, capsys, args, why):
    assert _run(tmp_path, *args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and why in err and len(err.splitlines()) == 1


def test_a_bad_plant_file_or_a_used_directory_is_refused(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sensor_lag: -2\n")
    assert _run(tmp_path, "--plant-file", str(bad)) == 2
    assert "sensor_lag: must be > 0" in capsys.readouterr().err
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "twin.yaml").write_text("{}\n")
    assert _run(tmp_path, out="used") == 2
    assert "not empty" in capsys.readouterr().err
    assert (tmp_path / "used" / "twin.yaml").read_text() == "{}\n"  # nothing overwritten


def ctrl_c_at_sample(patch, n: int) -> None:
    """Ctrl-C (a KeyboardInterrupt) as commission's bench records its ``n``-th sample;
    ``patch``: pytest's monkeypatch (or one of its contexts)."""
    original = commission.Bench._on_sample

    def on_sample(self, t, u, y):
        original(self, t, u, y)
        if len(self.t) == n:
            raise KeyboardInterrupt
    patch.setattr(commission.Bench, "_on_sample", on_sample)


def test_ctrl_c_keeps_what_was_recorded(tmp_path, monkeypatch, capsys):
    ctrl_c_at_sample(monkeypatch, 400)
    assert _run(tmp_path) == 130
    assert "heater at 0 V" in capsys.readouterr().out
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "interrupted"
    rows = list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]
    assert len(rows) == 400


def test_ctrl_c_in_the_verification_stops_with_the_heater_off(tmp_path, monkeypatch, capsys):
    """Ctrl-C in the middle of the new parameters' run: the run's samples so far are in
    experiment.csv, commission.json says where it stopped."""
    from pt326_driver.bench.backends.simulated import SimulatedBackend

    written = []
    original_write = SimulatedBackend.write_output

    def spy(self, volts):
        written.append(volts)
        original_write(self, volts)
    original_options = commission.Bench.closed_loop_options

    def options(self, what, profile=None):
        given = original_options(self, what, profile)
        record = given["on_sample"]

        def on_sample(k, u, y):
            record(k, u, y)
            if k == 499:
                raise KeyboardInterrupt
        return {**given, "on_sample": on_sample}
    monkeypatch.setattr(SimulatedBackend, "write_output", spy)
    monkeypatch.setattr(commission.Bench, "closed_loop_options", options)
    assert _run(tmp_path) == 130
    assert "heater at 0 V" in capsys.readouterr().out
    report = json.loads((tmp_path / "c" / "commission.json").read_text())
    assert report["status"] == "interrupted" and "verification" in report["phase_reached"]
    assert report["stopped"]["during"] == "the new parameters' verification run"
    assert report["phases"]["tuning"]["run"]  # what was done before is kept
    assert written[-1] == 0.0
    rows = list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]
    began = next(m["t_s"] for m in report["timeline"]
                 if m["activity"] == "the new parameters' verification run")
    assert len([r for r in rows if float(r[0]) >= began - 1e-6]) == 500  # the partial run
    assert len(rows) == report["stopped"]["samples_recorded"]


def test_help():
    with pytest.raises(SystemExit) as exit_:
        commission.main(["--help"])
    assert exit_.value.code == 0


def test_the_identified_model_goes_into_a_params_file_the_main_job_takes(tmp_path):
    """Only form predictive's model changes; on the third plant it takes the start-up step's
    overshoot under 1 % where the shipped model overshoots (no gain tuned)."""
    import numpy as np

    from pt326_control import controllers
    from pt326_control.closed_loop import simulate
    from pt326_control.control_loop import loop_parameters
    from pt326_control.setpoint_profile import SetpointProfile
    from pt326_control.step_metrics import step_metrics
    from pt326_driver.bench.backends.simulated import SimulatedBackend
    from pt326_driver.ros.params_files import node_values, read_params_file

    from conftest import PARAMS
    main_job = PARAMS / "pt326.yaml"
    unit = named_unit("third").params
    plant_file = write_plant_file(tmp_path / "third.yaml", unit)
    assert _run(tmp_path, "--params-file", str(main_job), "--plant-file", str(plant_file)) == 0
    shipped = read_params_file(main_job)
    deployed = read_params_file(tmp_path / "c" / "params_model.yaml")
    model = {"feedforward_inputs", "feedforward_temperatures", "model_time_constants",
             "sensor_lag", "transport_delay", "heater_input_max", "use_feedforward"}
    for node in ("driver", "calibration", "setpoint_profile", "switching_pi"):
        a, b = node_values(shipped, node), node_values(deployed, node)
        assert {k: v for k, v in a.items() if k not in model} == \
            {k: v for k, v in b.items() if k not in model}, node
    schema = loop_parameters() + controllers.all_parameters()

    def overshoot(data):
        values = schema.check({k: v for k, v in node_values(data, "switching_pi").items()
                               if k in schema})
        profile = SetpointProfile.from_steps([35.0], [40.0])
        run = simulate(SimulatedBackend(PT326Plant(unit, seed=1)),
                       controllers.make_controller(values["form"], values), profile)
        r = np.array([profile.value_at(t) for t in run.t])
        return step_metrics(run.t[1:], run.temperature[1:], r[1:])[0].overshoot_pct

    before, after = overshoot(shipped), overshoot(deployed)
    assert after <= 1.0 < before, (before, after)
