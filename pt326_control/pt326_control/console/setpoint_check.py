"""Did the controller take the setpoint the page sent? Plain Python; no ROS.

A setpoint is a message on a topic: publishing it tells nothing. The controller's verdict is in
its /diagnostics status (once a second): its ``setpoint_degC`` becomes the new value, or its
message is the refusal ("refused setpoint 500.0 degC outside 25.0..70.0 degC; keeping ...").
No verdict within ``timeout_s``: the page says no controller answered.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class SetpointRequest:
    value: float
    sent_at: float  # wall seconds
    state: str = "sent"  # sent, accepted, refused, unanswered
    message: str = ""

    def view(self) -> dict:
        return {"value": self.value, "state": self.state, "message": self.message}


class SetpointCheck:
    def __init__(self, timeout_s: float = 3.5) -> None:
        self.timeout_s = timeout_s
        self.request: SetpointRequest | None = None

    def sent(self, value: float, now: float) -> None:
        self.request = SetpointRequest(value, now,
                                       message=f"published {value:g} °C on setpoint")

    def controller_status(self, message: str, values: dict[str, str], received: float) -> None:
        """Feed every controller status; settles the pending request when it can."""
        req = self.request
        if req is None or req.state != "sent" or received < req.sent_at:
            return
        if message.startswith("refused setpoint") and f"{req.value}" in message:
            req.state, req.message = "refused", f"the controller refused it: {message}"
            return
        try:
            current = float(values.get("setpoint_degC", "nan"))
        except ValueError:
            return
        if current == req.value:
            req.state, req.message = "accepted", f"the controller follows {req.value:g} °C"

    def view(self, now: float) -> dict | None:
        req = self.request
        if req is None:
            return None
        if req.state == "sent" and now - req.sent_at > self.timeout_s:
            req.state = "unanswered"
            req.message = (f"published {req.value:g} °C, but no controller confirmed it within "
                           f"{self.timeout_s:g} s (is switching_pi running?)")
        return req.view()
