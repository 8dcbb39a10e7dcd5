"""Same seed, same numbers, over whole runs: the simulated plant sample by sample, and the
lock-step graph end to end (README: "A run is then repeatable"); and setpoint schedules hold
each setpoint for exactly its duration."""

import numpy as np
import pytest

from pt326_control.experiment import run_closed_loop
from pt326_control.setpoint_profile import SetpointProfile, paper_experiment
from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_sim.plant import PT326Plant

from conftest import PARAMS

TS = 0.1


def plant_run(seed, inputs):
    """Measured signal and temperature for each held input of ``inputs``."""
    plant = PT326Plant(seed=seed)
    measured, temperature = [], []
    for u in inputs:
        measured.append(plant.measure())
        temperature.append(plant.temperature)
        plant.set_input(u)
        plant.step(TS)
    return np.array(measured), np.array(temperature), plant


@pytest.fixture(scope="module")
def inputs():
    """600 s of a random staircase over the whole input range, held 2..20 s at a time."""
    rng = np.random.default_rng(3)
    levels = []
    while len(levels) < 6000:
        levels += [float(rng.uniform(0.0, 4.095))] * int(rng.integers(20, 200))
    return levels[:6000]


def test_a_whole_plant_run_is_repeated_exactly_with_the_same_seed(inputs):
    m1, t1, p1 = plant_run(7, inputs)
    m2, t2, p2 = plant_run(7, inputs)
    assert np.array_equal(m1, m2) and np.array_equal(t1, t2)
    assert (p1.time, p1.temperature) == (p2.time, p2.temperature)
    assert t1.max() - t1.min() > 25.0  # a run that really went through the range


def test_another_seed_changes_only_the_measurement_noise(inputs):
    m1, t1, _ = plant_run(7, inputs)
    m2, t2, _ = plant_run(8, inputs)
    assert np.array_equal(t1, t2)  # the physics has no randomness
    assert np.mean(m1 != m2) > 0.7  # the noise differs at most samples (the 12-bit ADC
    #                                 rounds some pairs to the same count)
    assert abs(np.mean(m1 - m2)) < 0.01  # but has the same statistics


def graph_run(tmp_path, name):
    profile = SetpointProfile.from_steps([40.0, 50.0], [30.0])
    result = run_closed_loop(tmp_path / name, profile, params_file=PARAMS / "pt326.yaml")
    msgs = read_messages(result.bag)
    diag = [s for _, m in msgs["/diagnostics"] for s in m.status if s.name == "pt326 /driver"]
    missed = max(int(kv.value) for s in diag for kv in s.values
                 if kv.key == "missed_lockstep_samples")
    return msgs, missed


def test_a_lockstep_graph_run_is_repeated_exactly(tmp_path):
    (a, missed_a), (b, missed_b) = graph_run(tmp_path, "a"), graph_run(tmp_path, "b")
    if missed_a or missed_b:  # the one documented exception: a stalled machine
        pytest.skip(f"lock-step timeouts ({missed_a}, {missed_b}): not comparable")
    for topic in ("/voltage", "/temperature", "/actuator_command", "/applied_command",
                  "/active_region"):
        sa, sb = scalar_series(a, topic), scalar_series(b, topic)
        assert len(sa.y) == len(sb.y) > 550, topic
        assert np.array_equal(sa.t, sb.t) and np.array_equal(sa.y, sb.y), topic


# ---- setpoint schedules: each setpoint held for exactly its duration ---------------------
def test_per_step_durations_give_each_setpoint_exactly_its_time():
    p = SetpointProfile.from_steps([35.0, 45.0, 55.0, 40.0], [10.0, 25.5, 100.0, 0.1])
    assert p.times == (0.0, 10.0, 35.5, 135.5)
    assert p.end == pytest.approx(135.6)
    durations = np.diff([*p.times, p.end])
    assert np.allclose(durations, [10.0, 25.5, 100.0, 0.1], rtol=0, atol=1e-12)
    for start, value in zip(p.times, p.values):  # on each boundary the new setpoint holds
        assert p.value_at(start) == value
    for start, before in zip(p.times[1:], p.values):
        assert p.value_at(np.nextafter(start, -np.inf)) == before  # just before: the old one


def test_the_papers_experiment_is_five_steps_of_100_s():
    p = paper_experiment()
    assert p.times == (0.0, 100.0, 200.0, 300.0, 400.0) and p.end == 500.0
    assert p.values == (35.0, 45.0, 55.0, 45.0, 35.0)


def test_a_csv_profile_ends_one_interval_after_its_last_step(tmp_path):
    csv = tmp_path / "p.csv"
    csv.write_text("time_s,setpoint_degC\n0,40\n30,50\n75,45\n")
    p = SetpointProfile.from_file(csv)
    assert p.times == (0.0, 30.0, 75.0) and p.end == 120.0
    assert np.allclose(np.diff([*p.times, p.end]), [30.0, 45.0, 45.0])
