"""`identify` puts each step in the region of its mid-level (u_before + u_after) / 2, with
eq. (2)'s regions I: u < b1, II: b1 <= u < b2, III: u >= b2. Steps whose mid-level is exactly
on a bound, or 1e-9 V to either side of it, through the command itself (a CSV in, the models
YAML out), so the test does not depend on how identify.py is organised inside."""

import numpy as np
import pytest
import yaml

from pt326_identification.identification.identify import main as identify_main

TS = 0.1
K, TAU, AMBIENT = 10.0, 4.0, 30.0
EPS = 1e-9


def staircase_csv(path, levels, hold_s=40.0):
    """t,u,y of a first-order plant (K, TAU) driven through ``levels``, each held ``hold_s``,
    the plant at rest on the first level; every step settles (10 time constants)."""
    n = int(round(hold_s / TS))
    u = np.repeat(np.asarray(levels, dtype=float), n)
    y = np.empty_like(u)
    a = np.exp(-TS / TAU)
    y[0] = AMBIENT + K * u[0]
    for k in range(1, len(u)):  # exact for an input held over each sample
        y[k] = a * y[k - 1] + (1 - a) * (AMBIENT + K * u[k - 1])
    t = np.arange(len(u)) * TS
    path.write_text("t,u,y\n" + "".join(f"{float(ti)!r},{float(ui)!r},{float(yi)!r}\n"
                                           for ti, ui, yi in zip(t, u, y)))
    return path


def identify(tmp_path, levels, bounds=None):
    csv = staircase_csv(tmp_path / "steps.csv", levels)
    out = tmp_path / "models.yaml"
    # a CSV is "other" by default (no regions); the bounds 1 and 2 V are a PT326's
    argv = [str(csv), "--method", "steps", "--plant", "pt326", "-o", str(out)]
    if bounds is not None:
        argv += ["--bounds", *map(str, bounds)]
    assert identify_main(argv) == 0
    return yaml.safe_load(out.read_text())


def regions_of_steps(data):
    """{(from, to): region name} for every step in the models file."""
    return {(s["from"], s["to"]): r["region"] for r in data["regions"] for s in r["steps"]}


@pytest.mark.parametrize("before,after,region", [
    (0.75, 1.25, "II"),             # mid-level exactly b1 = 1 V: region II (b1 <= u)
    (0.75, 1.25 - 2 * EPS, "I"),    # 1e-9 V below b1
    (0.75, 1.25 + 2 * EPS, "II"),   # 1e-9 V above b1
    (1.25, 0.75, "II"),             # the same bound stepping down
    (1.75, 2.25, "III"),            # exactly b2 = 2 V: region III (u >= b2)
    (1.75, 2.25 - 2 * EPS, "II"),
    (1.75, 2.25 + 2 * EPS, "III"),
    (2.25, 1.75, "III"),
])
def test_a_step_on_or_beside_a_bound_goes_in_the_region_its_mid_level_says(
        tmp_path, before, after, region):
    data = identify(tmp_path, [before, after])
    assert (before + after) / 2 == pytest.approx(1.0 if before < 1.5 else 2.0, abs=2 * EPS)
    assert [r["region"] for r in data["regions"]] == [region]
    (entry,) = data["regions"]
    assert entry["K"] == pytest.approx(K, rel=1e-3)  # and it is identified there
    assert entry["tau"] == pytest.approx(TAU, rel=1e-3)


def test_the_region_bounds_the_file_declares_are_the_ones_used(tmp_path):
    data = identify(tmp_path, [0.25, 0.75, 1.25, 0.75, 1.75, 2.25, 1.75])
    assert data["region_bounds"] == [1.0, 2.0]
    by_name = {r["region"]: r for r in data["regions"]}
    assert by_name["I"]["input_bounds"] == [None, 1.0]
    assert by_name["II"]["input_bounds"] == [1.0, 2.0]
    assert by_name["III"]["input_bounds"] == [2.0, None]
    # 0.25 -> 0.75: mid 0.5 (I); 0.75 <-> 1.25: mid 1.0 (II); 0.75 -> 1.75: mid 1.25 (II);
    # 1.75 <-> 2.25: mid 2.0 (III)
    assert regions_of_steps(data) == {(0.25, 0.75): "I", (0.75, 1.25): "II", (1.25, 0.75): "II",
                                      (0.75, 1.75): "II", (1.75, 2.25): "III",
                                      (2.25, 1.75): "III"}


@pytest.mark.parametrize("delta,region", [(0.0, "II"), (-2 * EPS, "I"), (2 * EPS, "II")])
def test_a_bound_given_on_the_command_line_is_honoured_to_the_volt(tmp_path, delta, region):
    data = identify(tmp_path, [1.25, 1.75 + delta], bounds=[1.5])
    assert [r["region"] for r in data["regions"]] == [region]
    # one region identified: no bound between models, but the one it was identified with
    assert data["region_bounds"] == [] and data["identified_with_bounds"] == [1.5]


def spans_warnings(data):
    return [w for r in data["regions"] for w in r["warnings"] if "spans the region bound" in w]


def test_a_step_that_ends_on_a_bound_does_not_span_it_and_one_just_past_it_does(tmp_path):
    on = identify(tmp_path, [0.5, 1.0])  # ends on b1: stays within [0.5, 1.0]
    assert regions_of_steps(on) == {(0.5, 1.0): "I"} and spans_warnings(on) == []
    past = identify(tmp_path, [0.5, 1.0 + 1e-6])
    assert regions_of_steps(past) == {(0.5, 1.0): "I"}  # (rounded in the file)
    (warning,) = spans_warnings(past)
    assert "bound(s) [1.0]" in warning and "region I by its mid-level" in warning
