"""The console's HTTP/WebSocket API with a plain client, on a real-time simulated bench.

What the page uses, without a browser: the live stream, the state, every control and its
refusals (bad requests, the controller's own validation, the rate limit, other origins), the
token when bound beyond the loopback, recordings and the links to their files, and that the
console publishes nothing but the setpoint.
"""

from __future__ import annotations

import asyncio
import json
import urllib.request

import aiohttp
import pytest
from console_rig import ConsoleRig

from pt326_control.console.controls import law_schema


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    rig = ConsoleRig(tmp_path_factory.mktemp("console") / "runs")
    try:
        rig.wait_for_bench()
        yield rig
    finally:
        rig.close()


async def watch(url: str, frames: int = 30) -> list[dict]:
    async with aiohttp.ClientSession() as session:
        async with session.ws_connect(url.replace("http", "ws") + "ws") as ws:
            out = []
            async for msg in ws:
                out.append(json.loads(msg.data))
                if len(out) >= frames:
                    break
            return out


def test_the_websocket_streams_samples_and_state(rig):
    msgs = asyncio.run(asyncio.wait_for(watch(rig.url, frames=80), 30))
    assert msgs[0]["type"] == "hello" and msgs[0]["benches"] == ["/"]
    assert msgs[0]["token_required"] is False
    rows = [r for m in msgs if m["type"] == "rows" for r in m["rows"]]
    assert len(rows) > 10 and all(len(r) == 7 for r in rows)
    ts = [r[0] for r in rows]
    assert ts == sorted(ts) and 20.0 < rows[-1][1] < 80.0  # t increasing, T in degC
    state = [m for m in msgs if m["type"] == "state"][-1]  # every node has spoken by then
    assert {h["node"] for h in state["health"]} >= {"/driver", "/calibration", "/switching_pi"}
    assert state["controller"]["form"] in state["controller"]["form_choices"]


def test_rows_and_state_over_plain_http(rig):
    got = rig.get("api/rows?bench=/&after=0")
    assert got["rows"] and got["seq"] > 0
    assert rig.get(f"api/rows?bench=/&after={got['seq']}")["seq"] >= got["seq"]
    state = rig.state()
    assert state["trip"] == {"known": True, "tripped": False, "reason": ""}
    assert state["readouts"]["region"] in (1, 2, 3)


def test_a_setpoint_is_taken_and_an_impossible_one_refused_with_the_reason(rig):
    status, answer = rig.post("setpoint", {"bench": "/", "value": 38.0})
    assert status == 200 and answer["ok"]
    rig.wait(lambda: rig.state()["setpoint_request"]["state"] == "accepted", timeout=10)
    assert rig.controller.loop.setpoint == 38.0
    rig.wait(lambda: rig.post("setpoint", {"bench": "/", "value": 500.0})[0] == 200)
    req = rig.wait(lambda: (lambda r: r if r["state"] != "sent" else None)(
        rig.state()["setpoint_request"]), timeout=10)
    assert req["state"] == "refused" and "outside 25.0..70.0" in req["message"]
    assert rig.controller.loop.setpoint == 38.0
    assert rig.state()["readouts"]["setpoint"] == 38.0  # the refused one is not "in force"


@pytest.mark.parametrize("kind,body,status,words", [
    ("setpoint", {"bench": "/", "value": "hot"}, 400, "must be a number"),
    ("setpoint", {"bench": "/elsewhere", "value": 40.0}, 400, "unknown bench"),
    ("parameters", {"bench": "/", "parameters": {"output_limits": [0.0, 9.0]}}, 400,
     "the laws' own parameters; not ['output_limits']"),
    ("record", {"bench": "/", "on": "yes"}, 400, "true or false"),
])
def test_malformed_controls_are_refused_with_the_reason(rig, kind, body, status, words):
    got, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(rig.post(kind, body)))
    assert got == status and words in answer["error"]


def test_requests_a_page_of_another_site_could_send_are_refused(rig):
    assert rig.post("setpoint", {"bench": "/", "value": 40.0}, content_type="text/plain")[0] \
        == 415
    status, answer = rig.post("setpoint", {"bench": "/", "value": 40.0},
                              headers={"Origin": "http://evil.example"})
    assert status == 403 and "own page" in answer["error"]
    req = urllib.request.Request(rig.url + "api/setpoint", data=b"{not json",
                                 headers={"Content-Type": "application/json"})
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(req, timeout=10)
    assert err.value.code in (400, 429)


def test_the_active_law_s_parameters_through_its_schema(rig):
    """The rig runs the default law (predictive): the page gets its schema, and sets one of
    its own parameters, typed as declared, through the controller's validation."""
    state = rig.wait(lambda: (lambda s: s if s["controller"].get("values", {}).get(
        "sensor_lag") is not None else None)(rig.state()), timeout=15)
    form = state["controller"]["form"]
    assert form == rig.controller.get_parameter("form").value
    assert [p["name"] for p in state["controller"]["schema"]] == \
        [p["name"] for p in law_schema(form)]
    if form != "predictive":
        pytest.skip(f"the rig runs {form}")
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("parameters", {"bench": "/", "parameters": {"sensor_lag": 0.25,
                                                            "learn_gain": False}})))
    assert answer["ok"], answer
    assert rig.controller.controller.config.sensor_lag == 0.25
    assert rig.controller.controller.config.learn_gain is False
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("parameters", {"bench": "/", "parameters": {"sensor_lag": 20.0}})))
    assert not answer["ok"] and "sensor_lag" in answer["message"]
    rig.wait(lambda: rig.state()["controller"]["values"]["sensor_lag"] == 0.25, timeout=15)


def test_gains_through_the_controllers_own_validation(rig):
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("parameters", {"bench": "/", "parameters": {"kp": [1.2, 1.4, 1.7]}})))
    assert status == 200 and answer["ok"], answer
    assert list(rig.controller.get_parameter("kp").value) == [1.2, 1.4, 1.7]
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("parameters", {"bench": "/", "parameters": {"kp": [-1.0, 1.4, 1.7],
                                                            "ki": [0.1, 0.1, 0.1]}})))
    assert status == 200 and not answer["ok"] and "negative" in answer["message"]
    assert list(rig.controller.get_parameter("kp").value) == [1.2, 1.4, 1.7]  # whole set
    choices = rig.state()["controller"]["form_choices"]
    other = next(f for f in choices if f != rig.controller.get_parameter("form").value)
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("parameters", {"bench": "/", "parameters": {"form": other}})))
    assert answer["ok"] and rig.controller.get_parameter("form").value == other
    rig.wait(lambda: rig.state()["controller"]["form"] == other, timeout=5)
    # the page is served the new law's schema, and its values (read from the node)
    rig.wait(lambda: [p["name"] for p in rig.state()["controller"]["schema"]]
             == [p["name"] for p in law_schema(other)], timeout=15)
    values = rig.wait(lambda: (lambda c: c["values"] if c["values"].get("hysteresis")
                               is not None else None)(rig.state()["controller"]), timeout=15)
    assert values["kp"] == [1.2, 1.4, 1.7]
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("parameters", {"bench": "/", "parameters": {"form": "nonsense"}})))
    assert not answer["ok"] and "form must be one of" in answer["message"]


def test_controls_are_rate_limited(rig):
    status, answer = rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(
        rig.post("reset_trip", {"bench": "/"})))
    assert status == 200 and answer["message"] == "no trip to reset"
    codes, limited = [], None
    for _ in range(12):
        status, answer = rig.post("reset_trip", {"bench": "/"})
        codes.append(status)
        limited = answer if status == 429 else limited
    assert 429 in codes and codes.count(200) <= 7
    assert "too many controls" in limited["error"] and limited["retry_after_s"] > 0


def test_a_recording_and_the_links_to_its_figure_and_metrics(rig):
    def post(body):
        return rig.wait(lambda: (lambda r: r if r[0] != 429 else None)(rig.post("record", body)))

    status, answer = post({"bench": "/", "on": True})
    assert status == 200 and answer["ok"], answer
    assert "already recording" in post({"bench": "/", "on": True})[1]["message"]
    rig.wait(lambda: rig.console.links["/"].recorder.count("temperature") > 30, timeout=20)
    assert post({"bench": "/", "on": False})[1]["ok"]
    run = rig.wait(lambda: (lambda r: r if r and len(r["files"]) == 2 else None)(
        rig.state()["last_run"]), timeout=30)
    assert set(run["files"]) == {"closed_loop.png", "metrics.json"}
    assert rig.state()["recording"]["analysis"] == "done"
    with urllib.request.urlopen(rig.url + run["files"]["closed_loop.png"].lstrip("/")) as r:
        assert r.headers["Content-Type"] == "image/png" and len(r.read()) > 10_000
    with urllib.request.urlopen(rig.url + run["files"]["metrics.json"].lstrip("/")) as r:
        assert json.loads(r.read())["samples"] > 30
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(rig.url + "runs/../metrics.json")
    assert err.value.code == 404


def test_the_console_publishes_only_the_setpoint(rig):
    published = {name for name, _ in rig.console.get_publisher_names_and_types_by_node(
        rig.console.get_name(), "/")}
    assert rig.console.get_name().startswith("console_")
    assert "/setpoint" in published
    assert not {"/actuator_command", "/applied_command", "/voltage"} & published
    assert rig.console.count_publishers("/actuator_command") == 1  # the controller's only


@pytest.fixture(scope="module")
def open_rig(tmp_path_factory):
    rig = ConsoleRig(tmp_path_factory.mktemp("open") / "runs", host="0.0.0.0")
    try:
        rig.wait_for_bench()
        yield rig
    finally:
        rig.close()


def test_bound_beyond_the_loopback_every_control_needs_the_token(open_rig):
    rig = open_rig  # reached through 127.0.0.1 only: no traffic leaves this machine
    token = rig.server.access.token
    assert rig.get("api/benches")["token_required"] is True
    assert rig.state()["readouts"]["temperature"] is not None  # watching needs no token
    body = {"bench": "/", "value": 40.0}
    status, answer = rig.post("setpoint", body)
    assert status == 401 and "token" in answer["error"]
    assert rig.post("setpoint", body, headers={"Authorization": "Bearer wrong-token"})[0] == 401
    assert rig.post("reset_trip", {"bench": "/"})[0] == 401
    assert rig.controller.loop.setpoint is None  # nothing reached the bench
    status, answer = rig.post("setpoint", body, headers={"Authorization": f"Bearer {token}"})
    assert status == 200 and answer["ok"]
    rig.wait(lambda: rig.controller.loop.setpoint == 40.0, timeout=10)


def test_a_bench_in_a_namespace_is_found_and_steered(tmp_path):
    rig = ConsoleRig(tmp_path / "runs", namespace="/bench2")
    try:
        rig.wait_for_bench("/bench2")
        assert rig.get("api/benches")["benches"] == ["/bench2"]
        rig.wait(lambda: {"/bench2/driver", "/bench2/switching_pi"} <=
                 {h["node"] for h in rig.state("/bench2")["health"]}, timeout=10)
        status, answer = rig.post("setpoint", {"bench": "/bench2", "value": 37.0})
        assert status == 200 and answer["ok"] and "/bench2/setpoint" in answer["message"]
        rig.wait(lambda: rig.controller.loop.setpoint == 37.0, timeout=10)
        status, answer = rig.post("reset_trip", {"bench": "/bench2"})
        assert status == 200 and answer["message"] == "no trip to reset"
    finally:
        rig.close()


def test_the_main_job_runs_with_a_console(tmp_path, capsys):
    from pt326_control.experiment import run_closed_loop
    from pt326_control.setpoint_profile import SetpointProfile

    from conftest import PARAMS

    result = run_closed_loop(tmp_path / "run", SetpointProfile.from_steps([35.0], [10.0]),
                             params_file=PARAMS / "pt326.yaml",
                             console={"port": 0, "runs_dir": tmp_path})
    assert "console: http://127.0.0.1:" in capsys.readouterr().out
    assert result.samples == pytest.approx(100, abs=2) and result.figure.is_file()


def test_a_console_started_after_a_one_shot_setpoint_shows_it(tmp_path):
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from pt326_driver.ros.node_tools import SAMPLE_QOS

    rig = ConsoleRig(tmp_path / "runs", namespace="/bench4", console=False)
    try:
        operator = rig.graph.add(Node, "operator", use_sim_time=False)
        pub = operator.create_publisher(Float64, "/bench4/setpoint", SAMPLE_QOS)
        rig.wait(lambda: pub.get_subscription_count() >= 1)
        pub.publish(Float64(data=40.0))  # once, before any console exists
        rig.wait(lambda: rig.controller.loop.setpoint == 40.0)
        rig.start_console()
        rig.wait_for_bench("/bench4")
        # no setpoint on the topic since: it is the controller's own status that says so
        assert rig.wait(lambda: rig.state("/bench4")["readouts"]["setpoint"]) == 40.0
    finally:
        rig.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    rig = ConsoleRig(tmp_path_factory.mktemp("lab") / "runs",
                     namespaces=["/bench1", "/bench2", "/bench3"])
    try:
        for ns in ("/bench1", "/bench2", "/bench3"):
            rig.wait_for_bench(ns)
        yield rig
    finally:
        rig.close()


def test_the_fleet_lists_every_bench_live_with_its_host(lab):
    import socket

    def all_live():
        benches = lab.get("api/fleet")["benches"]
        return benches if [b["state"] for b in benches] == ["live"] * 3 and \
            all(b["host"] for b in benches) else None

    benches = lab.wait(all_live)
    assert [b["namespace"] for b in benches] == ["/bench1", "/bench2", "/bench3"]
    for b in benches:
        assert 15.0 < b["temperature_degC"] < 60.0 and b["tripped"] is False
        assert b["host"] == socket.gethostname()  # the driver's own word, in its status
        assert b["steering"] == f"{b['namespace']}/switching_pi"
    status, answer = lab.post("setpoint", {"bench": "/bench2", "value": 36.0})
    assert status == 200 and answer["ok"]
    got = lab.wait(lambda: (lambda b: b if b[1]["setpoint_degC"] == 36.0 else None)(
        lab.get("api/fleet")["benches"]))
    assert got[0]["setpoint_degC"] is None and got[2]["setpoint_degC"] is None  # only bench2


def test_the_front_page_is_the_fleet_with_more_than_one_bench(lab):
    with urllib.request.urlopen(lab.url, timeout=10) as r:
        assert 'id="tiles"' in r.read().decode()
    with urllib.request.urlopen(lab.url + "bench?bench=/bench2", timeout=10) as r:
        assert 'id="setpoint-input"' in r.read().decode()


async def watch_fleet(url: str, frames: int) -> list[dict]:
    async with aiohttp.ClientSession() as session:
        async with session.ws_connect(url.replace("http", "ws") + "ws?view=fleet") as ws:
            out = []
            async for msg in ws:
                out.append(json.loads(msg.data))
                if len(out) >= frames:
                    return out


def test_one_websocket_carries_every_tile_thinned(lab):
    msgs = asyncio.run(asyncio.wait_for(watch_fleet(lab.url, frames=16), 30))
    assert msgs[0]["type"] == "hello"
    frames = [m for m in msgs if m["type"] == "fleet"]
    summaries = [f for f in frames if "benches" in f]
    assert summaries and all(len(f["benches"]) == 3 for f in summaries)
    assert len(summaries) < len(frames)  # points more often than the summaries
    points = {ns: [p for f in frames for p in f["points"].get(ns, [])]
              for ns in ("/bench1", "/bench2", "/bench3")}
    for ns, pts in points.items():
        ts = [t for t, _ in pts]
        assert len(pts) > 5 and ts == sorted(ts), ns  # the history, then the new points
        assert min(b - a for a, b in zip(ts, ts[1:])) >= 0.5 - 1e-6  # 2 Hz, not 10


def test_a_larger_lab_takes_the_temperature_alone_until_a_bench_is_opened(tmp_path):
    benches = [f"/bench{k}" for k in range(1, 6)]  # more than FULL_WATCH_BENCHES
    rig = ConsoleRig(tmp_path / "runs", namespaces=benches)
    try:
        def all_live():
            got = rig.get("api/fleet")["benches"]
            return got if len(got) == 5 and all(
                b["state"] == "live" and b["region"] in (1, 2, 3) for b in got) else None

        rig.wait(all_live, timeout=40)
        assert not any(link.full for link in rig.console.links.values())
        status, answer = rig.post("setpoint", {"bench": "/bench3", "value": 36.0})
        assert status == 200 and answer["ok"]  # the tile has it from the controller's status
        rig.wait(lambda: rig.get("api/fleet")["benches"][2]["setpoint_degC"] == 36.0)

        async def open_bench(bench):
            async with aiohttp.ClientSession() as session:
                url = rig.url.replace("http", "ws") + f"ws?bench={bench}"
                async with session.ws_connect(url) as ws:
                    async for msg in ws:
                        m = json.loads(msg.data)
                        rows = m.get("rows", []) if m["type"] == "rows" else []
                        if any(r[3] is not None for r in rows):  # answered: a command
                            return rig.console.links[bench].full

        assert asyncio.run(asyncio.wait_for(open_bench("/bench3"), 30)) is True
        rig.wait(lambda: not rig.console.links["/bench3"].full, timeout=10)  # closed again
        assert not any(link.full for link in rig.console.links.values())
    finally:
        rig.close()
