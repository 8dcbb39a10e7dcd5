"""The lab's benches on one page: each bench's summary, and the thinned stream for its tile.
Plain Python; no ROS.

A bench is a namespace with a driver (or, as before, a ``<ns>/temperature`` topic). Its
summary (``GET /api/fleet``, the fleet page's tiles) says whether it is *live* (a temperature
sample within :data:`LIVE_WITHIN_S`) or *lost*, and what the bench view says at a glance:
temperature, setpoint in force, region, trip, health, who commands the heater, and the host
the driver runs on (from the driver's own status, its ``host`` value).

A tile's sparkline needs far fewer points than the bench view's plot: :func:`thin` keeps one
sample per :data:`TILE_POINT_S` of sample time, so 30 benches at 10 Hz cost the page 60 points
a second, not 300, in one WebSocket frame per :data:`FLEET_PERIOD_S` (the summaries in one
frame per :data:`SUMMARY_PERIOD_S`).
"""

from __future__ import annotations

from pt326_control.console.bench_state import BenchState
from pt326_control.console.fleet_checks import fleet_checks
from pt326_control.console.samples import SampleWindow

#: A bench whose last temperature sample is older than this (wall s) is "lost".
LIVE_WITHIN_S = 3.0
#: Sample time (s) between two points of a tile's sparkline.
TILE_POINT_S = 0.5
#: Wall seconds between two fleet frames to the fleet pages (new sparkline points), on a
#: steady beat: a point waits at most this long (after the console's tick, 50 ms) for its
#: frame, so a sample reaches its tile within about 0.2 s (bench/fleet_cost.py measures it).
FLEET_PERIOD_S = 0.1
#: Wall seconds between two sets of the benches' summaries (in every other frame or so).
SUMMARY_PERIOD_S = 0.5
#: How much history (sample time, s) a new fleet page gets for each sparkline.
TILE_HISTORY_S = 300.0


def summary(state: BenchState, now: float) -> dict:
    """One bench as ``/api/fleet`` and the fleet page's tile show it."""
    age = None if state.last_sample_at is None else now - state.last_sample_at
    driver = state.health.driver()
    values = driver.values if driver is not None else {}
    speaker = driver or (state.health.player() if state.replay else None)
    statuses = state.health.view(now)
    worst = max((s["level"] for s in statuses), default=3)
    trip = state.health.trip()
    steering = values.get("command_publishers", "-")
    held = str(values.get("held", "")).lower() == "true"
    return {
        "namespace": state.namespace,
        "state": "live" if age is not None and age <= LIVE_WITHIN_S else "lost",
        "temperature_degC": state.temperature,
        "setpoint_degC": state.setpoint,
        "region": state.region,
        "tripped": trip["tripped"],
        "trip_reason": trip["reason"],
        "host": values.get("host"),
        "health_level": worst,
        "health": speaker.message if speaker is not None else "no driver status yet",
        "steering": None if steering in ("", "-") else steering,
        "last_sample_age_s": None if age is None else round(age, 2),
        "replay": state.replay,
        "held": held,
        # who asked, when it was through this console (the driver's SetBool cannot say)
        "held_by": (state.held_by or values.get("held_by")) if held else None,
        "recording": bool(state.recording.get("active")),
        "recorded": bool(state.recording.get("dir")) and not state.recording.get("active"),
        "profile": state.profile,
    }


def fleet(states: list[BenchState], now: float) -> dict:
    """``{"benches": [summary, ...]}``, by namespace; each with its fleet check (its last
    commissioning beside the fleet's median, ``fleet_checks.py``) under "check"."""
    states = sorted(states, key=lambda s: s.namespace)
    checks = fleet_checks({s.namespace: s.commission for s in states})
    return {"benches": [{**summary(s, now), "check": checks[s.namespace]} for s in states]}


def thin(rows: list[list], last_t: float | None, period: float = TILE_POINT_S
         ) -> tuple[list[list], float | None]:
    """The [t, temperature] points of wire rows (``[t, T, ...]``, oldest first) at least
    ``period`` of sample time apart, continuing after ``last_t`` (the last point already
    sent; None: none yet), and the new ``last_t``. Time going back (a new run) starts again."""
    out = []
    for row in rows:
        t, temperature = row[0], row[1]
        if last_t is not None and t < last_t:
            last_t = None
        if last_t is None or t - last_t >= period:
            out.append([t, temperature])
            last_t = t
    return out, last_t


def tile_points(window: SampleWindow, seq: int, last_t: float | None, now: float,
                history_s: float = TILE_HISTORY_S) -> tuple[list[list], int, float | None]:
    """A tile's new sparkline points: the window's rows after row ``seq`` (0: the last
    ``history_s`` of them; a row need not wait for the controller's answer: a tile shows only
    the temperature), thinned; and the new (seq, last_t) to continue from."""
    rows = window.after(seq)
    if not rows:
        return [], seq, last_t
    if seq == 0:
        start = rows[-1].t - history_s
        rows = [r for r in rows if r.t >= start]
    points, last_t = thin([[r.t, r.temperature] for r in rows], last_t)
    return [[round(t, 2), round(v, 2)] for t, v in points], rows[-1].seq, last_t
