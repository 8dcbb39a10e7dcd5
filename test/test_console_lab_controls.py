"""The instructor's and the students' controls over HTTP, on three real-time simulated
benches watched by one console bound beyond the loopback (issue 21).

Each role against each control: the instructor's token steers every bench and every group;
a student's token steers only that student's bench (HTTP 403 with a JSON error naming it
otherwise); no token: 401; watching needs none. The group setpoint and profile, heater off
(held, through the driver's ~/hold_heater_off) for one bench and all and its release, the
trip reset, recording, and the run's download as MCAP and CSV (read back with rosbags and
csv)."""

from __future__ import annotations

import csv
import io
import json
import urllib.error
import urllib.request

import pytest
from console_rig import ConsoleRig
from test_fleet_checks import commission_json

from pt326_driver.bag.bag_io import bag_topics

BENCHES = ["/bench1", "/bench2", "/bench3"]
TEACHER, ANNA = "teacher-token-0001", "anna-token-0002"


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    d = tmp_path_factory.mktemp("lab_controls")
    students = d / "students.txt"
    students.write_text(f"# NAMESPACE TOKEN\n/bench1 {ANNA}\n")
    for ns, scale in [("bench1", 1.0), ("bench2", 1.05), ("bench3", 0.6)]:
        (d / "lab" / ns / "run1").mkdir(parents=True)
        (d / "lab" / ns / "run1" / "commission.json").write_text(json.dumps(
            commission_json({"II": scale})))
    rig = ConsoleRig(d / "runs", namespaces=BENCHES, host="0.0.0.0", token=TEACHER,
                     students_file=str(students), lab_dir=str(d / "lab"))
    try:
        for ns in BENCHES:
            rig.wait_for_bench(ns)
        rig.wait(lambda: all(b["host"] and b["state"] == "live"
                             for b in rig.get("api/fleet")["benches"]))
        yield rig
    finally:
        rig.close()


def post(rig, kind, body, token):
    """A control, waiting out the rate limit (2 a second per client)."""
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    return rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post(kind, body, headers=headers)), timeout=30)


def summary(rig, ns):
    return next(b for b in rig.get("api/fleet")["benches"] if b["namespace"] == ns)


ROLE_CASES = [  # (kind, body) each control, for one bench that is not the student's
    ("setpoint", {"bench": "/bench2", "value": 38.0}),
    ("setpoint", {"benches": "all", "value": 38.0}),
    ("profile", {"benches": ["/bench1", "/bench2"], "end_s": 30,
                 "steps": [{"time_s": 0, "setpoint_degC": 38}]}),
    ("heater_off", {"bench": "/bench3", "hold": True}),
    ("heater_off", {"benches": "all", "hold": True}),
    ("reset_trip", {"bench": "/bench2"}),
    ("record", {"bench": "/bench2", "on": True}),
    ("parameters", {"bench": "/bench2", "parameters": {"form": "switching_pi"}}),
]


@pytest.mark.parametrize("kind,body", ROLE_CASES)
def test_a_student_is_refused_every_control_of_another_bench(lab, kind, body):
    status, answer = post(lab, kind, body, ANNA)
    assert status == 403 and answer["ok"] is False and answer["role"] == "student"
    assert answer["error"].startswith("a student's token steers only /bench1; not /bench")
    status, answer = post(lab, kind, body, None)
    assert status == 401 and "needs a token" in answer["error"]
    status, answer = post(lab, kind, body, "Bearer-not-a-token")
    assert status == 401


def test_watching_needs_no_token(lab):
    assert len(lab.get("api/fleet")["benches"]) == 3
    assert lab.get("api/state?bench=/bench2")["readouts"]["temperature"] is not None


def test_a_student_steers_their_own_bench(lab):
    status, answer = post(lab, "setpoint", {"bench": "/bench1", "value": 41.0}, ANNA)
    assert status == 200 and answer["ok"], answer
    lab.wait(lambda: lab.controllers["/bench1"].loop.setpoint == 41.0, timeout=10)
    status, answer = post(lab, "heater_off", {"bench": "/bench1", "hold": True}, ANNA)
    assert status == 200 and answer["ok"] and "holding 0 V" in answer["message"]
    lab.wait(lambda: summary(lab, "/bench1")["held_by"] == "the student /bench1 at the console",
             timeout=10)
    status, answer = post(lab, "heater_off", {"bench": "/bench1", "hold": False}, ANNA)
    assert status == 200 and answer["ok"] and answer["message"].startswith("released")
    assert post(lab, "reset_trip", {"bench": "/bench1"}, ANNA)[1]["message"] == (
        "no trip to reset")


def test_the_instructor_sets_a_group_and_holds_every_heater_off(lab):
    status, answer = post(lab, "setpoint", {"benches": ["/bench2", "/bench3"], "value": 39.0},
                          TEACHER)
    assert status == 200 and answer["ok"] and set(answer["results"]) == {"/bench2", "/bench3"}
    lab.wait(lambda: [lab.controllers[b].loop.setpoint for b in BENCHES[1:]] == [39.0] * 2,
             timeout=10)
    assert lab.controllers["/bench1"].loop.setpoint != 39.0  # not selected
    status, answer = post(lab, "heater_off", {"benches": "all", "hold": True}, TEACHER)
    assert status == 200 and answer["ok"], answer
    assert answer["message"] == "done on 3 benches"
    for ns in BENCHES:
        assert lab.drivers[ns].interlock.held
    lab.wait(lambda: all(summary(lab, b)["held"] for b in BENCHES), timeout=10)
    assert summary(lab, "/bench2")["health"] == "holding 0 V: held by a ~/hold_heater_off call"
    assert summary(lab, "/bench2")["held_by"] == "the instructor at the console"
    lab.wait(lambda: all(lab.drivers[b].loop.applied == 0.0 for b in BENCHES), timeout=5)
    status, answer = post(lab, "heater_off", {"benches": "all", "hold": False}, TEACHER)
    assert status == 200 and answer["ok"]
    lab.wait(lambda: not any(summary(lab, b)["held"] for b in BENCHES), timeout=10)
    lab.wait(lambda: lab.drivers["/bench2"].loop.applied > 0.0, timeout=10)  # heats again


def test_a_group_profile_is_followed_or_refused_whole(lab):
    too_hot = {"benches": "all", "end_s": 30,
               "steps": [{"time_s": 0, "setpoint_degC": 40}, {"time_s": 5,
                                                              "setpoint_degC": 72}]}
    status, answer = post(lab, "profile", too_hot, TEACHER)
    assert status == 400 and answer["error"].startswith("the profile was sent to no bench: "
                                                        "/bench1: setpoint 72 degC is above 70")
    assert set(answer["problems"]) == set(BENCHES)
    good = {"benches": ["/bench2", "/bench3"], "end_s": 4,
            "steps": [{"time_s": 0, "setpoint_degC": 36}, {"time_s": 1.5,
                                                           "setpoint_degC": 37}]}
    status, answer = post(lab, "profile", good, TEACHER)
    assert status == 200 and answer["ok"], answer
    lab.wait(lambda: lab.controllers["/bench3"].loop.setpoint == 36.0, timeout=5)
    lab.wait(lambda: summary(lab, "/bench3")["profile"] is not None, timeout=5)
    lab.wait(lambda: [lab.controllers[b].loop.setpoint for b in BENCHES[1:]] == [37.0] * 2,
             timeout=10)
    lab.wait(lambda: summary(lab, "/bench3")["profile"] is None, timeout=10)  # ended


def test_a_recording_downloads_as_mcap_and_csv(lab, tmp_path):
    assert post(lab, "record", {"bench": "/bench2", "on": True}, TEACHER)[1]["ok"]
    lab.wait(lambda: lab.console.links["/bench2"].recorder.count("temperature") > 20,
             timeout=20)
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(lab.url + "api/run.csv?bench=/bench2", timeout=10)
    assert err.value.code == 409  # still recording
    assert post(lab, "record", {"bench": "/bench2", "on": False}, TEACHER)[1]["ok"]
    with urllib.request.urlopen(lab.url + "api/run.mcap?bench=/bench2", timeout=15) as r:
        assert r.headers["Content-Disposition"].startswith('attachment; filename="bench2-')
        data = r.read()
    assert data.startswith(b"\x89MCAP0\r\n")
    (tmp_path / "run.mcap").write_bytes(data)
    topics = bag_topics(tmp_path / "run.mcap")  # the rosbags reader, on the file alone
    assert {"/bench2/temperature", "/bench2/applied_command"} <= set(topics)
    with urllib.request.urlopen(lab.url + "api/run.csv?bench=/bench2", timeout=15) as r:
        rows = list(csv.DictReader(io.StringIO(r.read().decode())))
    assert len(rows) > 20
    assert list(rows[0]) == ["time_s", "temperature", "setpoint", "actuator_command",
                             "applied_command", "voltage", "active_region"]
    times = [float(r["time_s"]) for r in rows]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    assert all(15.0 < float(r["temperature"]) < 80.0 for r in rows)
    assert all(r["voltage"] != "" for r in rows[5:])
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(lab.url + "api/run.csv?bench=/bench3", timeout=10)
    assert err.value.code == 404


def test_the_fleet_check_flags_the_bench_off_the_median(lab):
    checks = lab.wait(lambda: (lambda b: b if all(x["check"]["commission"] for x in b)
                               else None)(lab.get("api/fleet")["benches"]), timeout=10)
    assert [b["check"]["flagged"] for b in checks] == [False, False, True]
    assert checks[2]["check"]["off"] == [
        "region II gain 5.04 degC/V is 40 % below the fleet's median 8.4 degC/V"]
    assert checks[0]["check"]["median"]["II"] == {"K": 8.4, "tau": 14.5}
