"""The console in a real headless browser (Debian's chromium), on a real-time simulated bench.

One operator session, as a person would do it: read the temperature, set a setpoint and watch
the bench reach it, change a gain (accepted), try a negative gain (refused, with the
controller's reason), trip the bench and reset it, and keep a screenshot. The
sample-to-screen latency the page measured is printed; the test does not depend on it.
Skipped when chromium is not installed (.ci/run installs it).
"""

from __future__ import annotations

import re
import statistics

import pytest
from cdp_browser import CHROMIUM, HeadlessChromium
from console_rig import ConsoleRig

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed "
                                "(apt-get install chromium)")


@pytest.fixture
def session(tmp_path):
    # a low trip temperature, so a setpoint of 45 degC trips the bench within seconds
    rig = ConsoleRig(tmp_path / "runs", driver_params={"trip_temperature": 42.0,
                                                       "trip_reset_margin": 4.0})
    browser = None
    try:
        rig.wait_for_bench()
        browser = HeadlessChromium(tmp_path / "chromium-profile")
        browser.open(rig.url)
        yield rig, browser, tmp_path
    finally:
        if browser is not None:
            browser.close()
        rig.close()


def temperature_on_page(browser) -> float | None:
    m = re.fullmatch(r"(-?\d+\.\d) °C", browser.text("temperature"))
    return float(m.group(1)) if m else None


def set_setpoint(browser, value: float) -> None:
    browser.set_value("setpoint-input", str(value))
    browser.click("setpoint-button")


def read_the_temperature(browser) -> None:
    browser.wait_for("/^-?\\d+\\.\\d °C$/.test(document.getElementById('temperature')"
                     ".textContent)")
    assert 20.0 < temperature_on_page(browser) < 40.0


def set_a_setpoint_and_see_it_reached(rig, browser) -> None:
    set_setpoint(browser, 36.0)
    browser.wait_for("document.getElementById('setpoint-result').textContent"
                     ".includes('follows 36')", timeout=10)
    browser.wait_for("Math.abs(parseFloat(document.getElementById('temperature').textContent)"
                     " - 36.0) < 0.4", timeout=40)
    assert rig.controller.loop.setpoint == 36.0


def change_a_gain_then_try_a_negative_one(rig, browser) -> None:
    # accepted by the controller's own parameter service
    browser.wait_for("document.getElementById('kp-input').value.length > 0")
    browser.set_value("kp-input", "1.2, 1.4, 1.7")
    browser.click("params-button")
    browser.wait_for("document.getElementById('params-result').textContent.includes('took kp')")
    assert list(rig.controller.get_parameter("kp").value) == [1.2, 1.4, 1.7]
    # refused by the controller, and the page says why
    browser.set_value("kp-input", "-1.0, 1.4, 1.7")
    browser.click("params-button")
    reason = browser.wait_for("(() => { const t = document.getElementById('params-result')"
                              ".textContent; return t.includes('refused') && t; })()")
    assert "negative" in reason and "bad" in browser.evaluate(
        "document.getElementById('params-result').className")
    assert list(rig.controller.get_parameter("kp").value) == [1.2, 1.4, 1.7]


def trip_and_reset(rig, browser, tmp_path) -> None:
    # a setpoint above the trip temperature; the page shows the trip and a banner
    set_setpoint(browser, 45.0)
    browser.wait_for("document.getElementById('trip-state').textContent.startsWith('TRIPPED')",
                     timeout=40)
    assert "TRIPPED" in browser.text("banners")
    browser.screenshot(tmp_path / "console-tripped.png")
    set_setpoint(browser, 33.0)
    # reset from the page: refused while too hot (the driver's reason shown), then accepted
    not_sending = ("(() => { const el = document.getElementById('reset-result'); "
                   "return el.textContent && !el.textContent.includes('sending') && "
                   "el.className; })()")
    browser.click("reset-button")
    if "bad" in browser.wait_for(not_sending):
        assert "too hot" in browser.text("reset-result")
        rig.wait(lambda: rig.driver.interlock.last_temperature < 37.0, timeout=60)
        browser.click("reset-button")
        assert "ok" in browser.wait_for(not_sending), browser.text("reset-result")
    assert not rig.driver.interlock.tripped
    browser.wait_for("document.getElementById('trip-state').textContent === 'not tripped'",
                     timeout=10)
    browser.wait_for("!document.getElementById('banners').textContent.includes('TRIPPED')",
                     timeout=10)


def hold_the_heater_off_and_release(rig, browser) -> None:
    browser.click("hold-button")
    browser.wait_for("document.getElementById('hold-result').textContent.startsWith("
                     "'holding 0 V: held by')", timeout=10)
    assert rig.driver.interlock.held
    rig.wait(lambda: rig.driver.loop.applied == 0.0, timeout=5)
    browser.click("release-button")
    browser.wait_for("document.getElementById('hold-result').textContent.startsWith("
                     "'released')", timeout=10)
    assert not rig.driver.interlock.held


def test_an_operator_session_in_a_real_browser(session):
    rig, browser, tmp_path = session
    read_the_temperature(browser)
    set_a_setpoint_and_see_it_reached(rig, browser)
    change_a_gain_then_try_a_negative_one(rig, browser)
    hold_the_heater_off_and_release(rig, browser)
    trip_and_reset(rig, browser, tmp_path)
    shot = browser.screenshot(tmp_path / "console.png")
    assert shot.stat().st_size > 20_000

    stats = browser.evaluate("window.pt326")
    lat = sorted(stats["latencies"])
    assert lat, "the page measured no frame"
    median, p95 = statistics.median(lat), lat[int(0.95 * (len(lat) - 1))]
    print(f"\nsample-to-screen latency ({stats['basis']}, {len(lat)} frames): "
          f"median {median * 1e3:.0f} ms, p95 {p95 * 1e3:.0f} ms, max {lat[-1] * 1e3:.0f} ms "
          f"(goal <= 200 ms); screenshot {shot}")
