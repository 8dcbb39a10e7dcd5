"""The fleet page in a real headless browser (Debian's chromium): three real-time simulated
benches, one console. Every bench has its tile, with its temperature as text, a drawn
sparkline, its setpoint, region, health, trip and who steers it; a setpoint set on one bench
shows on its tile only; a tile opens that bench's view, whose setpoint input starts at the
bench's setpoint. The sample-to-tile latency the page measured is printed; the test does not
depend on it. Skipped when chromium is not installed (.ci/run installs it)."""

from __future__ import annotations

import json
import os
import shutil
import statistics
from pathlib import Path

import pytest
from cdp_browser import CHROMIUM, HeadlessChromium
from console_rig import ConsoleRig
from test_fleet_checks import commission_json

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed "
                                "(apt-get install chromium)")

BENCHES = ["/bench1", "/bench2", "/bench3"]


@pytest.fixture
def lab(tmp_path):
    for ns, scale in [("bench1", 1.0), ("bench2", 1.05), ("bench3", 0.6)]:
        (tmp_path / "lab" / ns / "run1").mkdir(parents=True)
        (tmp_path / "lab" / ns / "run1" / "commission.json").write_text(json.dumps(
            commission_json({"II": scale})))  # bench3: a heater 40 % weak in region II
    rig = ConsoleRig(tmp_path / "runs", namespaces=BENCHES, lab_dir=str(tmp_path / "lab"))
    browser = None
    try:
        for ns in BENCHES:
            rig.wait_for_bench(ns)
        browser = HeadlessChromium(tmp_path / "chromium-profile")
        yield rig, browser, tmp_path
    finally:
        if browser is not None:
            browser.close()
        rig.close()


def tile(ns: str, part: str) -> str:
    return (f"document.querySelector('.tile[data-namespace=\"{ns}\"] .{part}')"
            ".textContent")


def test_every_bench_has_its_tile_and_a_tile_opens_its_bench(lab):
    rig, browser, tmp_path = lab
    browser.open(rig.url)  # more than one bench: the front page is the fleet
    browser.wait_for("document.querySelectorAll('.tile').length === 3")
    names = browser.evaluate("[...document.querySelectorAll('.tile')]"
                             ".map((t) => t.dataset.namespace)")
    assert names == BENCHES
    for ns in BENCHES:
        browser.wait_for(f"/^\\d+\\.\\d °C$/.test({tile(ns, 'tile-temp')})")
        browser.wait_for(f"{tile(ns, 'state')} === 'live'")
        assert browser.evaluate(tile(ns, "steering")) == f"{ns}/switching_pi"
        assert browser.evaluate(tile(ns, "trip")) == "not tripped"
        assert browser.evaluate(tile(ns, "host"))  # the driver's host, from its status
        # the sparkline is drawn: some pixels of the canvas are not blank
        browser.wait_for(f"""(() => {{
            const c = document.querySelector('.tile[data-namespace="{ns}"] canvas');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            for (let i = 3; i < d.length; i += 4) if (d[i] > 0) return true;
            return false; }})()""")
    status, answer = rig.post("setpoint", {"bench": "/bench2", "value": 37.0})
    assert status == 200 and answer["ok"]
    browser.wait_for(f"{tile('/bench2', 'setpoint')} === '37.0 °C'", timeout=15)
    assert browser.evaluate(tile("/bench1", "setpoint")) == "–"
    browser.screenshot(tmp_path / "fleet.png")
    lat = sorted(browser.wait_for("window.pt326fleet.latencies.length > 5 && "
                                  "window.pt326fleet.latencies"))
    print(f"\nsample-to-tile latency ({len(lat)} tiles drawn): median "
          f"{statistics.median(lat) * 1e3:.0f} ms, p95 {lat[int(0.95 * (len(lat) - 1))] * 1e3:.0f}"
          f" ms, max {lat[-1] * 1e3:.0f} ms (points thinned to one per 0.5 s)")
    # the tile opens today's bench view of that bench; its input starts at 37, not at 45
    href = browser.evaluate("document.querySelector('.tile[data-namespace=\"/bench2\"] .ns')"
                            ".getAttribute('href')")
    assert href == "/bench?bench=%2Fbench2"
    browser.evaluate("document.querySelector('.tile[data-namespace=\"/bench2\"] .ns')"
                     ".click()")
    browser.wait_for("location.pathname === '/bench'")
    browser.wait_for("document.readyState === 'complete'")
    browser.wait_for("document.getElementById('setpoint-readout').textContent === '37.0 °C'")
    browser.wait_for("document.getElementById('setpoint-input').value === '37'")
    assert browser.evaluate("document.getElementById('bench-select').value") == "/bench2"
    frames = browser.evaluate("JSON.stringify(performance.getEntriesByType('resource')"
                              ".map((r) => r.name))")
    assert all(u.startswith(rig.url.rstrip("/")) or u.startswith("ws")
               for u in json.loads(frames))  # nothing from elsewhere


def pick(ns: str) -> str:
    return (f"document.querySelector('.tile[data-namespace=\"{ns}\"] .select').click()")


def test_the_instructor_sets_a_group_and_holds_every_heater_off_from_the_page(lab):
    """Select two tiles, set 38 degC for them; heater off: all; release all: each seen on the
    tiles (and on the benches). PT326_DOCS_SCREENSHOTS=1 writes docs/fleet.png (the page
    with its controls, every heater held off)."""
    rig, browser, tmp_path = lab
    browser.open(rig.url + "fleet")
    browser.wait_for("document.querySelectorAll('.tile').length === 3")
    for ns in BENCHES:
        browser.wait_for(f"{tile(ns, 'state')} === 'live'")
    browser.evaluate(pick("/bench1"))
    browser.evaluate(pick("/bench3"))
    assert browser.text("selected-count") == "2 selected"
    browser.wait_for(f"{tile('/bench3', 'check')}.startsWith('FLAGGED: region II gain 5.04 "
                     "degC/V is 40 % below the fleet')")
    assert browser.evaluate(tile("/bench1", "check")) == "within 25 % of the fleet's median"
    browser.set_value("group-setpoint", "38")
    browser.click("group-setpoint-send")
    browser.wait_for("document.getElementById('action-result').textContent === "
                     "'setpoint: done on 2 benches'")
    for ns in ("/bench1", "/bench3"):
        browser.wait_for(f"{tile(ns, 'setpoint')} === '38.0 °C'", timeout=15)
    assert browser.evaluate(tile("/bench2", "setpoint")) == "–"  # not selected
    assert [rig.controllers[ns].loop.setpoint for ns in BENCHES] == [38.0, None, 38.0]
    browser.click("heater-off-all")
    browser.wait_for("document.getElementById('action-result').textContent === "
                     "'heater_off: done on 3 benches'")
    for ns in BENCHES:
        browser.wait_for(f"!document.querySelector('.tile[data-namespace=\"{ns}\"] "
                         ".held-badge').hidden", timeout=15)
        browser.wait_for(f"{tile(ns, 'health')} === 'holding 0 V: held by a "
                         "~/hold_heater_off call'", timeout=15)
        assert rig.drivers[ns].interlock.held
    rig.wait(lambda: all(rig.drivers[ns].loop.applied == 0.0 for ns in BENCHES), timeout=5)
    shot = browser.screenshot(tmp_path / "fleet_actions.png")
    if os.environ.get("PT326_DOCS_SCREENSHOTS"):
        shutil.copy(shot, Path(__file__).resolve().parents[1] / "docs" / "fleet.png")
    browser.click("release-all")
    for ns in BENCHES:
        browser.wait_for(f"document.querySelector('.tile[data-namespace=\"{ns}\"] "
                         ".held-badge').hidden", timeout=15)
        assert not rig.drivers[ns].interlock.held
