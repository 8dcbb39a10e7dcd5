"""Form ``velocity``: the paper's eq. (3) as published, the incremental difference equation.

Plain Python; no ROS. With the law of the active region (``switching_pi.py``)::

    u[k] = clamp(u[k-1] + (Kp + Ki Ts/2) e[k] + (Ki Ts/2 - Kp) e[k-1])

Kept for comparison: with a clamped output it discards the proportional excess while
saturated, so after a large step it falls far below the input the plant needs and rises
slowly (bench/control_quality.py). It has no feedforward and no derivative (those parameters
are ignored).
"""

from __future__ import annotations

from pt326_control.controllers.base import check_finite
from pt326_control.controllers.switching_pi import SwitchingLaw, SwitchingPIStep, region_of


class VelocitySwitchingPI(SwitchingLaw):
    """Switching PI, the paper's velocity form; call :meth:`update` once per sample."""

    summary = "the paper's eq. 3 as published, the incremental difference equation"

    def update(self, setpoint: float, measurement: float,
               applied: float | None = None) -> SwitchingPIStep:
        check_finite(setpoint, measurement)
        c = self.config
        self._track_applied(applied)
        e = setpoint - measurement
        e_prev = 0.0 if self._e_prev is None else self._e_prev  # from rest, as c2d assumes
        old_region = self._region
        region = region_of(self._u, c.region_bounds, old_region, c.hysteresis)
        kp, ki, ts = c.kp[region], c.ki[region], c.sample_time
        v = self._u + (kp + ki * ts / 2) * e + (ki * ts / 2 - kp) * e_prev
        u = c.clamp(v)
        self._u, self._e_prev, self._region = u, e, region
        return SwitchingPIStep(output=u, region=region, error=e, proportional=0.0,
                               integral=u, unsaturated=v, switched=region != old_region)
