"""Fleet checks (issue 21): each bench's last commissioning result beside the fleet's median;
a gain or time constant more than 25 % off is flagged (a failing heater or thermistor).
commission.json files in the commission command's layout, for a family of units around the
paper's region models with a spread a healthy lab has, and one bench with a weak heater or a
slow thermistor."""

import json
import os
import random

import pytest

from pt326_control.console.fleet_checks import (
    commission_summary,
    fleet_checks,
    latest_commission,
)

PAPER = {"I": (10.1, 6.1), "II": (8.4, 14.5), "III": (10.7, 15.5)}  # (K degC/V, tau s)


def commission_json(scale_k=None, scale_tau=None, status="identified"):
    scale_k, scale_tau = scale_k or {}, scale_tau or {}
    return {"status": status, "phases": {"identification": {"region_models": [
        {"region": reg, "step_V": [0.0, 1.0], "K": k * scale_k.get(reg, 1.0),
         "K_std_error": 0.02, "tau": tau * scale_tau.get(reg, 1.0), "tau_std_error": 0.01,
         "tau_falling": 5.0, "theta": 0.38}
        for reg, (k, tau) in PAPER.items()]}}}


def family(n, seed, spread=0.08):
    """n healthy units: each region's gain and time constant within +-spread of the paper's."""
    rng = random.Random(seed)
    return {f"/bench{i + 1}": commission_summary(commission_json(
        {r: 1 + rng.uniform(-spread, spread) for r in PAPER},
        {r: 1 + rng.uniform(-spread, spread) for r in PAPER})) for i in range(n)}


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("n", [3, 10, 30])
def test_a_healthy_lab_flags_no_bench(n, seed):
    checks = fleet_checks(family(n, seed))
    assert not any(c["flagged"] for c in checks.values())
    assert all(c["reason"] == "within 25 % of the fleet's median" for c in checks.values())


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("fault,words", [
    ({"K": {"II": 0.6}}, "region II gain"),  # a failing heater: 40 % less rise per volt
    ({"tau": {"III": 1.5}}, "region III time constant"),  # a slow (failing) thermistor
])
def test_a_failing_heater_or_thermistor_is_flagged(seed, fault, words):
    lab = family(12, seed)
    lab["/bench7"] = commission_summary(commission_json(fault.get("K"), fault.get("tau")))
    checks = fleet_checks(lab)
    assert [ns for ns, c in checks.items() if c["flagged"]] == ["/bench7"]
    c = checks["/bench7"]
    assert len(c["off"]) == 1 and c["off"][0].startswith(words)
    assert c["reason"].endswith(": a failing heater or thermistor?")


def test_the_words_and_the_median():
    lab = {"/a": commission_summary(commission_json()),
           "/b": commission_summary(commission_json()),
           "/c": commission_summary(commission_json({"I": 0.7}))}
    c = fleet_checks(lab)["/c"]
    assert c["median"]["I"] == {"K": 10.1, "tau": 6.1}
    assert c["off"] == ["region I gain 7.07 degC/V is 30 % below the fleet's median 10.1 "
                        "degC/V"]
    edge = {"/a": commission_summary(commission_json()),
            "/b": commission_summary(commission_json()),
            "/c": commission_summary(commission_json({"I": 1.2499}))}
    assert not fleet_checks(edge)["/c"]["flagged"]  # 25 % is not more than 25 %


def test_too_few_benches_or_none_commissioned():
    two = {"/a": commission_summary(commission_json()),
           "/b": commission_summary(commission_json({"I": 0.5})), "/c": None}
    checks = fleet_checks(two)
    assert not checks["/b"]["flagged"]
    assert checks["/b"]["reason"] == "2 benches commissioned: a median needs at least 3"
    assert checks["/c"] == {"commission": None, "median": None, "off": [], "flagged": False,
                            "reason": "not commissioned (no identified commission.json)"}


def test_only_an_identified_result_counts():
    assert commission_summary(commission_json(status="refused")) is None
    assert commission_summary(commission_json(status="interrupted")) is None
    assert commission_summary({"status": "identified"}) is None
    assert commission_summary({"status": "identified", "phases": {"identification": {
        "region_models": [{"region": "I", "K": "nan", "tau": 5.0}]}}}) is None


def test_the_newest_identified_commission_json_in_the_bench_s_folder(tmp_path):
    lab = tmp_path / "lab"
    old, new, bad = (lab / "bench2" / d for d in ("2026-01-10", "2026-03-02", "2026-03-09"))
    for d, data, t in [(old, commission_json({"I": 0.5}), 1000),
                       (new, commission_json(), 2000),
                       (bad, commission_json(status="refused"), 3000)]:
        d.mkdir(parents=True)
        (d / "commission.json").write_text(json.dumps(data))
        os.utime(d / "commission.json", (t, t))
    found = latest_commission(lab, "/bench2")
    assert found["file"] == str(new / "commission.json") and found["written_at"] == 2000
    assert found["regions"]["I"] == {"K": 10.1, "tau": 6.1}
    assert latest_commission(lab, "/bench3") is None
    assert latest_commission(lab, "/") is None
