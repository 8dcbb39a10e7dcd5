"""One bench as the page sees it: readouts, plot window, health, controls' outcomes.

Plain Python; no ROS. The node feeds messages in (``on_*``), the server reads
:meth:`BenchState.view`; :class:`~.hub.ConsoleHub` serialises the two with a lock.
"""

from __future__ import annotations

import math

from pt326_control.console.controls import law_schema
from pt326_control.console.health import HealthBoard, Status, banners
from pt326_control.console.last_step import LastStepCache
from pt326_control.console.samples import SampleWindow
from pt326_control.console.setpoint_check import SetpointCheck

#: The command must exceed the applied value by this much (V), for this many samples in a
#: row, before the page says the driver holds the heater off.
HELD_OFF_MARGIN_V, HELD_OFF_SAMPLES = 0.05, 3
#: A setpoint heard on the topic this recently (s) is newer than the controller's status
#: (published once a second), so the status does not overwrite it.
TOPIC_SETPOINT_FRESH_S = 1.5


class BenchState:
    def __init__(self, namespace: str, span_s: float = 900.0) -> None:
        self.namespace = namespace
        self.window = SampleWindow(span_s=span_s)
        self.health = HealthBoard()
        self.setpoint_check = SetpointCheck()
        self.metrics = LastStepCache()
        self.temperature: float | None = None
        self.setpoint: float | None = None
        self.setpoint_heard_at: float | None = None  # wall s: the last one on the topic
        self.command: float | None = None
        self.applied: float | None = None
        self.region: int | None = None
        self.region_heard_at: float | None = None  # wall s: the last one on the topic
        self.last_sample_at: float | None = None
        self.held_count = 0
        self.setpoint_limits: tuple[float, float] | None = None
        self.controller: dict = {"known": False}
        self.results: dict[str, dict] = {}  # the last outcome of each kind of control
        self.recording: dict = {"active": False}
        self.last_run: dict | None = None
        self.replay = False  # a recorded run played back as a bench (play BAG)
        self.profile: dict | None = None  # the profile the console follows here, if any
        self.commission: dict | None = None  # its last commissioning (fleet_checks.py)
        self.held_by: str | None = None  # who held the heater off through this console

    # ---- messages ---------------------------------------------------------------------
    def on_temperature(self, t: float, value: float, now: float) -> bool:
        if self.window.add_temperature(t, value, now) is None:
            return False
        self.temperature, self.last_sample_at = value, now
        return True

    def on_setpoint(self, value: float, now: float | None = None) -> None:
        """The setpoint on the topic; one the controller would refuse (outside its
        ``setpoint_limits``, non-finite) is not plotted as the one in force."""
        if not math.isfinite(value):
            return
        lim = self.setpoint_limits
        if lim is not None and not lim[0] <= value <= lim[1]:
            return
        self.setpoint, self.setpoint_heard_at = value, now
        self.window.add_setpoint(value)

    def on_controller_setpoint(self, value: float | None, received: float) -> None:
        """The setpoint the controller says it follows (its status's ``setpoint_degC``): the
        one in force, also for a console started after a one-shot setpoint (None: the
        controller waits for one, answering 0 V); a newer one heard on the topic is kept
        until the controller's next status."""
        if value is not None and not math.isfinite(value):
            return
        heard = self.setpoint_heard_at
        if value == self.setpoint or (heard is not None and
                                      received - heard < TOPIC_SETPOINT_FRESH_S):
            return
        self.setpoint = value
        self.window.setpoint = value

    def on_command(self, volts: float) -> None:
        if not math.isfinite(volts):
            return
        self.command = volts
        self.window.add_command(volts)

    def on_applied(self, volts: float) -> None:
        if not math.isfinite(volts):
            return
        self.applied = volts
        self.window.add_applied(volts)
        held = (self.command is not None
                and self.command - volts > HELD_OFF_MARGIN_V and volts <= 1e-9)
        self.held_count = self.held_count + 1 if held else 0

    def on_region(self, region: int, now: float | None = None) -> None:
        self.region, self.region_heard_at = region, now
        self.window.add_region(region)

    def on_status(self, status: Status) -> None:
        self.health.update(status)
        if str(status.values.get("replay", "")).lower() == "true":
            self.replay = True  # a recorded run, played back (pt326_driver play marks its own
            # status and every recorded status it republishes)
        if status is self.health.controller():
            self.setpoint_check.controller_status(status.message, status.values,
                                                  status.received)
            self.on_controller_setpoint(_number(status.values.get("setpoint_degC")),
                                        status.received)
            region = _number(status.values.get("region"))
            heard = self.region_heard_at
            if region is not None and (heard is None or
                                       status.received - heard > TOPIC_SETPOINT_FRESH_S):
                self.region = int(region)  # a tile-only bench: active_region not subscribed

    def on_controller_parameters(self, values: dict, form_choices: list[str]) -> None:
        values = {k: (v if isinstance(v, (str, bool, int, float, type(None))) else list(v))
                  for k, v in {**self.controller.get("values", {}), **values}.items()
                  if k not in ("known", "schema", "values", "form_choices")}  # array -> list
        form = values.get("form")
        schema = law_schema(form)
        self.controller = {"known": True, "form": form, "form_choices": form_choices,
                           "setpoint_limits": values.get("setpoint_limits"),
                           "schema": schema,
                           "values": {p["name"]: values.get(p["name"]) for p in schema}}
        lim = values.get("setpoint_limits")
        if isinstance(lim, (list, tuple)) and len(lim) == 2:
            self.setpoint_limits = (float(lim[0]), float(lim[1]))

    def set_result(self, kind: str, ok: bool, message: str, now: float) -> None:
        self.results[kind] = {"ok": ok, "message": message, "at": round(now, 3)}

    # ---- for the page -----------------------------------------------------------------
    def readouts(self) -> dict:
        return {"temperature": self.temperature, "setpoint": self.setpoint,
                "command": self.command, "applied": self.applied, "region": self.region}

    def view(self, now: float) -> dict:
        last = self.window.last
        return {
            "bench": self.namespace,
            "replay": self.replay,
            "readouts": self.readouts(),
            "sample_time": self.window.sample_time(),
            "last_sample_age_s": (None if self.last_sample_at is None
                                  else round(now - self.last_sample_at, 2)),
            "banners": banners(self.health, now, self.last_sample_at, self.window.sample_time(),
                               self.held_count >= HELD_OFF_SAMPLES),
            "health": self.health.view(now),
            "trip": self.health.trip(),
            "controller": self.controller,
            "setpoint_request": self.setpoint_check.view(now),
            "results": self.results,
            "metrics": self.metrics.get(last.seq if last else 0,
                                        lambda: self.window.rows, now),
            "recording": self.recording,
            "last_run": self.last_run,
            "profile": self.profile,
        }


def _number(text: str | None) -> float | None:
    """A diagnostic value as a float ('None', '-' or absent: None)."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return None
