"""The console's plain-Python cores, without ROS or a server: fast."""

from __future__ import annotations

import json

import pytest

from pt326_control.console.access import AccessPolicy, is_loopback
from pt326_control.console.bench_state import BenchState
from pt326_control.console.controls import (
    ControlError,
    form_choices,
    law_schema,
    parse_bench,
    parse_parameters,
    parse_record,
    parse_setpoint,
)
from pt326_control.console.health import HealthBoard, Status, banners, namespace_of
from pt326_control.console.last_step import last_step
from pt326_control.console.rate_limit import RateLimiter
from pt326_control.console.recording_analysis import topic
from pt326_control.console.runs import describe, latest_run, recording_dir, run_file
from pt326_control.console.samples import SampleWindow
from pt326_control.control_loop import node_parameters
from pt326_control.controllers import controller_class


def answered(window, t, value, u=1.0, region=2, now=None):
    window.add_temperature(t, value, t if now is None else now)
    window.add_command(u)
    window.add_region(region)


def test_rows_are_ready_once_answered_or_after_the_grace():
    w = SampleWindow(grace_s=0.15)
    w.add_setpoint(40.0)
    answered(w, 0.0, 30.0, now=100.0)
    w.add_temperature(0.1, 30.1, 100.1)  # not answered yet
    rows = w.ready_after(0, now=100.12)
    assert [r.seq for r in rows] == [1]
    assert rows[0].wire() == [0.0, 30.0, 40.0, 1.0, 2, 100.0, None]
    assert w.ready_after(1, now=100.3)[0].command is None  # a dead controller: sent anyway
    assert w.ready_after(2, now=100.4) == []


def test_the_window_keeps_its_span_and_restarts_when_time_goes_back():
    w = SampleWindow(span_s=10.0)
    for k in range(200):
        answered(w, k * 0.1, 30.0)
    assert w.rows[0].t >= w.rows[-1].t - 10.0 and len(w.rows) in (100, 101)
    assert w.sample_time() == pytest.approx(0.1)
    seq = w.rows[-1].seq
    answered(w, 0.0, 31.0)  # a new run (sim time from 0 again)
    assert len(w.rows) == 1 and w.ready_after(seq, now=1e9)[0].temperature == 31.0
    assert w.add_temperature(1.0, float("nan"), 1.0) is None


def test_last_step_metrics_follow_the_step_under_way():
    rows_w = SampleWindow()
    rows_w.add_setpoint(35.0)
    for k in range(50):
        answered(rows_w, k * 0.1, 35.0)
    rows_w.add_setpoint(45.0)
    for k in range(50, 400):  # a first-order rise to 45
        answered(rows_w, k * 0.1, 45.0 - 10.0 * 0.5 ** ((k - 50) / 20))
    m = last_step(list(rows_w.rows))
    assert m["from_degC"] == 35.0 and m["to_degC"] == 45.0
    assert m["start_s"] == pytest.approx(5.0) and 3.0 < m["rise_time_s"] < 9.0
    assert last_step([]) is None


def driver_status(message="sampling", level=0, tripped=False, received=0.0):
    return Status("/bench2/driver", "pt326 driver", level, message,
                  {"tripped": str(tripped)}, received)


def test_banners_for_a_trip_the_watchdog_and_stopped_samples():
    board = HealthBoard()
    board.update(driver_status())
    assert banners(board, 1.0, 0.9, 0.1, held_off=False) == []
    board.update(driver_status("over-temperature trip: 76 degC", 2, True))
    assert "TRIPPED" in banners(board, 1.0, 0.9, 0.1, False)[0]["text"]
    assert board.trip() == {"known": True, "tripped": True,
                            "reason": "over-temperature trip: 76 degC"}
    board.update(driver_status("no actuator_command for 4 samples: heater held at 0 V", 1))
    assert banners(board, 1.0, 0.9, 0.1, False)[0]["text"].startswith("watchdog")
    stopped = banners(board, 3.0, 0.5, 0.1, False)
    assert stopped[-1]["level"] == 2 and "samples stopped" in stopped[-1]["text"]
    assert "silent" in banners(board, 60.0, None, None, False)[0]["text"]
    assert namespace_of("/bench2/driver") == "/bench2" and namespace_of("/driver") == "/"


def test_a_bench_state_says_when_the_driver_holds_the_heater_off():
    s = BenchState("/")
    for _ in range(3):
        s.on_command(2.0)
        s.on_applied(0.0)
    view = s.view(0.0)
    assert any("holds the heater" in b["text"] for b in view["banners"])
    json.dumps(view)  # the page gets it as JSON


def test_a_refused_setpoint_is_reported_with_the_controllers_reason():
    s = BenchState("/")
    s.setpoint_check.sent(500.0, now=10.0)
    s.on_status(Status("/switching_pi", "pt326 switching_pi", 1,
                       "refused setpoint 500.0 degC outside 25.0..70.0 degC; keeping 45.0",
                       {"setpoint_degC": "45.0"}, 10.5))
    assert s.view(10.6)["setpoint_request"]["state"] == "refused"
    s.setpoint_check.sent(40.0, now=11.0)
    s.on_status(Status("/switching_pi", "pt326 switching_pi", 0, "controlling, region 2",
                       {"setpoint_degC": "40.0"}, 11.5))
    assert s.view(11.6)["setpoint_request"]["state"] == "accepted"
    s.setpoint_check.sent(41.0, now=20.0)
    assert s.view(30.0)["setpoint_request"]["state"] == "unanswered"
    s.on_controller_parameters({"setpoint_limits": [25.0, 70.0]}, [])
    s.on_setpoint(500.0)  # would be refused: not plotted as the one in force
    assert s.setpoint == 40.0  # the one the controller said it follows


def test_the_setpoint_in_force_comes_from_the_controller_when_the_topic_was_missed():
    s = BenchState("/bench1")  # started after a one-shot setpoint: nothing on the topic
    assert s.view(0.0)["readouts"]["setpoint"] is None
    s.on_status(Status("/bench1/switching_pi", "pt326 /bench1/switching_pi", 0,
                       "controlling, region 2", {"setpoint_degC": "40.0"}, 1.0))
    assert s.view(1.0)["readouts"]["setpoint"] == 40.0
    s.on_temperature(5.0, 39.0, 1.1)
    assert s.window.rows[-1].setpoint == 40.0  # plotted too
    # a new one on the topic is newer than the controller's status of a moment later...
    s.on_setpoint(42.0, now=2.0)
    s.on_status(Status("/bench1/switching_pi", "pt326 /bench1/switching_pi", 0,
                       "controlling, region 2", {"setpoint_degC": "40.0"}, 2.5))
    assert s.setpoint == 42.0
    # ...but the controller's word stands once it has had time to answer
    s.on_status(Status("/bench1/switching_pi", "pt326 /bench1/switching_pi", 0,
                       "controlling, region 2", {"setpoint_degC": "40.0"}, 4.0))
    assert s.setpoint == 40.0
    s.on_status(Status("/bench1/switching_pi", "pt326 /bench1/switching_pi", 0,
                       "waiting for a setpoint", {"setpoint_degC": "None"}, 5.0))
    assert s.setpoint is None  # a restarted controller, waiting for one: none in force


@pytest.mark.parametrize("body,error", [
    ({"value": "45"}, "number"), ({"value": True}, "number"), ({"value": float("nan")}, "finite"),
    ([], "JSON object"), ({}, "number")])
def test_bad_setpoint_requests_are_refused_with_the_reason(body, error):
    with pytest.raises(ControlError, match=error):
        parse_setpoint(body)


def test_parameter_requests_only_for_form_and_the_laws_parameters_in_their_types():
    assert parse_parameters({"parameters": {"kp": "1.3, 1.5 1.8", "ki": [1, 2.5]}}) == \
        {"kp": [1.3, 1.5, 1.8], "ki": [1.0, 2.5]}
    assert parse_parameters({"parameters": {"kp": [-1.0]}}) == {"kp": [-1.0]}  # node decides
    assert parse_parameters({"parameters": {"sensor_lag": 1, "learn_gain": False,
                                            "gain_limits": "0.6, 1.8"}}) == \
        {"sensor_lag": 1.0, "learn_gain": False, "gain_limits": [0.6, 1.8]}
    for bad, why in [({"parameters": {"output_limits": [0, 9]}}, "not \\['output_limits'\\]"),
                     ({"parameters": {"sample_time": 0.2}}, "not \\['sample_time'\\]"),
                     ({"parameters": {"kp": []}}, "non-empty"),
                     ({"parameters": {"kp": "1, x"}}, "numbers"),
                     ({"parameters": {"kp": [1.0] * 17}}, "at most 16"),
                     ({"parameters": {"learn_gain": "yes"}}, "learn_gain must be true or false"),
                     ({"parameters": {"sensor_lag": "0.3"}}, "sensor_lag must be a number"),
                     ({"parameters": {"form": "rm -rf"}}, "name"),
                     ({"parameters": {}}, "give"), ({"parameters": {"kp": [1e400]}}, "finite")]:
        with pytest.raises(ControlError, match=why):
            parse_parameters(bad)


def test_the_page_gets_the_active_law_s_schema():
    names = [p["name"] for p in law_schema("predictive")]
    assert names == [n for n in controller_class("predictive").parameters.names
                     if n not in ("output_limits", "sample_time")]
    assert "sensor_lag" in names and "sensor_lag" not in [p["name"]
                                                          for p in law_schema("positional")]
    lag = next(p for p in law_schema("predictive") if p["name"] == "sensor_lag")
    assert lag == {"name": "sensor_lag", "type": "double", "default": 0.3,
                   "description": node_parameters()["sensor_lag"].description,
                   "constraints": "must be within 0..10", "bounds": [0.0, 10.0],
                   "choices": None, "size": None}
    assert law_schema("no_such_law") == [] and law_schema(None) == []
    state = BenchState("/")
    state.on_controller_parameters({"form": "positional", "kp": [1.0, 1.1, 1.2],
                                    "setpoint_limits": [25.0, 70.0]}, ["positional"])
    view = state.view(0.0)["controller"]
    assert view["schema"] == law_schema("positional")
    assert view["values"]["kp"] == [1.0, 1.1, 1.2] and view["values"]["ki"] is None
    json.dumps(view)  # what the page is sent


def test_other_requests_are_checked_too():
    assert parse_record({"on": False}) is False
    with pytest.raises(ControlError):
        parse_record({"on": "yes"})
    with pytest.raises(ControlError, match="unknown bench"):
        parse_bench({"bench": "/nope"}, ["/"])


def test_form_choices_come_from_the_descriptor():
    assert form_choices("", "one of positional, velocity", "positional") == \
        ["positional", "velocity"]
    assert form_choices("PI implementation: anti_windup or paper (paper = literal)", "",
                        "anti_windup") == ["anti_windup", "paper"]
    assert form_choices("no list here", "", "x") == ["x"]


def test_the_rate_limit_lets_a_burst_through_then_paces():
    now = [0.0]
    limiter = RateLimiter(rate=2.0, burst=3, clock=lambda: now[0])
    assert [limiter.check("a") for _ in range(3)] == [0.0, 0.0, 0.0]
    assert limiter.check("a") == pytest.approx(0.5)
    assert limiter.check("b") == 0.0  # another client has its own
    now[0] = 0.5
    assert limiter.check("a") == 0.0


def test_the_token_is_needed_only_beyond_the_loopback():
    local = AccessPolicy("127.0.0.1")
    assert not local.token_required and local.token_ok(None)
    assert is_loopback("::1") and is_loopback("localhost") and not is_loopback("0.0.0.0")
    open_ = AccessPolicy("0.0.0.0")
    assert open_.token_required and len(open_.token) >= 20
    assert not open_.token_ok(None) and not open_.token_ok("Bearer wrong")
    assert open_.token_ok(f"Bearer {open_.token}")
    with pytest.raises(ValueError, match="8 printable"):
        AccessPolicy("0.0.0.0", token="short")
    assert local.origin_ok(None, "127.0.0.1:8326")
    assert local.origin_ok("http://127.0.0.1:8326", "127.0.0.1:8326")
    assert not local.origin_ok("http://evil.example", "127.0.0.1:8326")
    assert local.host_ok("localhost:8326") and not local.host_ok("evil.example:8326")


def test_runs_the_last_one_and_only_its_two_files(tmp_path):
    assert latest_run(tmp_path) is None
    old, new = tmp_path / "20260101T000000Z", tmp_path / "20260102T000000Z"
    for d in (old, new):
        d.mkdir()
        (d / "metrics.json").write_text("{}")
    (tmp_path / "latest").symlink_to(old.name)
    import os
    os.utime(old / "metrics.json", (1, 1))
    assert latest_run(tmp_path) == new.resolve()
    assert describe(new, tmp_path) == {"name": new.name, "files": {
        "metrics.json": f"/runs/{new.name}/metrics.json"}}
    assert run_file(tmp_path, new.name, "metrics.json") == new / "metrics.json"
    assert run_file(tmp_path, "..", "metrics.json") is None
    assert run_file(tmp_path, new.name, "bag") is None
    first = recording_dir(tmp_path)
    first.mkdir()
    assert recording_dir(tmp_path) != first
    assert topic("/", "temperature") == "/temperature"
    assert topic("/bench2", "temperature") == "/bench2/temperature"


def fleet_driver_status(ns, received, tripped=False, host="benchpc7", message="sampling"):
    return Status(f"{ns}/driver", f"pt326 {ns}/driver", 2 if tripped else 0, message,
                  {"tripped": str(tripped), "host": host,
                   "command_publishers": f"{ns}/switching_pi"}, received)


def test_a_bench_in_the_fleet_is_live_until_its_samples_stop_for_3_s():
    from pt326_control.console.fleet import fleet, summary

    s = BenchState("/bench2")
    assert summary(s, 0.0)["state"] == "lost" and summary(s, 0.0)["host"] is None
    s.on_status(fleet_driver_status("/bench2", 10.0))
    s.on_temperature(100.0, 41.5, 10.0)
    s.on_region(2)
    tile = summary(s, 12.9)
    assert (tile["state"], tile["temperature_degC"], tile["region"], tile["host"],
            tile["tripped"], tile["steering"]) == ("live", 41.5, 2, "benchpc7", False,
                                                   "/bench2/switching_pi")
    assert summary(s, 13.1)["state"] == "lost"
    s.on_status(fleet_driver_status("/bench2", 13.5, tripped=True, message="over 70 degC"))
    tile = summary(s, 13.6)
    assert tile["tripped"] and tile["trip_reason"] == "over 70 degC"
    other = BenchState("/bench1")
    got = fleet([s, other], 13.6)
    assert [b["namespace"] for b in got["benches"]] == ["/bench1", "/bench2"]
    json.dumps(got, allow_nan=False)


def test_a_tile_gets_one_point_per_half_second_of_its_bench():
    from pt326_control.console.fleet import thin, tile_points

    rows = [[k * 0.1, 30.0 + k * 0.01] for k in range(50)]  # 5 s at 10 Hz
    points, last = thin(rows, None)
    assert [p[0] for p in points] == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5,
                                                    4.0, 4.5])
    more, last = thin([[4.9, 31.0], [5.0, 31.0], [5.1, 31.0]], last)
    assert [p[0] for p in more] == [5.0]
    again, _ = thin([[0.0, 30.0]], last)  # time went back: a new run
    assert again == [[0.0, 30.0]]
    w = SampleWindow()
    for k in range(6000):  # 10 minutes at 10 Hz
        answered(w, k * 0.1, 30.0)
    first, seq, last_t = tile_points(w, 0, None, now=1e9, history_s=300.0)
    assert len(first) == 600 and first[0][0] >= 599.9 - 300.0  # the last 5 minutes only
    answered(w, 600.0, 31.0)
    answered(w, 600.1, 31.0)
    new, seq2, _ = tile_points(w, seq, last_t, now=1e9)
    assert new == [[600.0, 31.0]] and seq2 == seq + 2
