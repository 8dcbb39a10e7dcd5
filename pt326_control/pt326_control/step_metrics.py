"""Per-step performance of a closed-loop run. Plain Python; no ROS.

For each setpoint step (the first one starts from the initial temperature): rise time
(10-90 %), overshoot (% of the step), 2 % settling time, steady-state error (mean over the
last 10 % of the step) and IAE (integral of |r - y|). Rise, overshoot and settling come from
``control.step_info`` on the step normalised to 0 -> 1 and smoothed by a centred 1-s moving
average, so measurement noise (section IV: it grows with temperature) is not read as the
response leaving the settling band; the error and IAE use the raw measurement.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control
import numpy as np
from scipy.ndimage import uniform_filter1d


@dataclass(frozen=True)
class StepMetrics:
    start_s: float
    from_degC: float
    to_degC: float
    rise_time_s: float | None
    overshoot_pct: float | None
    settling_time_s: float | None
    steady_state_error_degC: float
    iae_degC_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def step_metrics(t, y, r, smooth_s: float = 1.0, min_step: float = 0.5) -> list[StepMetrics]:
    """Metrics for each constant stretch of the setpoint ``r`` (arrays on the same times);
    rise, overshoot and settling only for steps of at least ``min_step`` degC."""
    t, y, r = (np.asarray(a, dtype=float) for a in (t, y, r))
    if not (len(t) == len(y) == len(r)) or len(t) < 3:
        raise ValueError("t, y and r must be arrays of the same length (at least 3)")
    dt = float(np.median(np.diff(t)))
    starts = [0, *np.flatnonzero(np.diff(r) != 0) + 1]
    ends = [*starts[1:], len(t)]
    out = []
    for a, b in zip(starts, ends):
        if b - a < 3:
            continue
        r1 = r[a]
        r0 = r[a - 1] if a > 0 else y[0]
        seg_t, seg_y = t[a:b] - t[a], y[a:b]
        window = max(1, int(round(smooth_s / dt)))
        smooth = uniform_filter1d(seg_y, window, mode="nearest")
        tail = seg_y[-max(1, (b - a) // 10):]
        iae = float(np.trapezoid(np.abs(r1 - seg_y), seg_t))
        sse = float(np.mean(r1 - tail))
        rise = over = settle = None
        if abs(r1 - r0) >= min_step:  # smaller "steps" (e.g. a run that starts at its
            try:                      # setpoint) would normalise noise
                info = control.step_info((smooth - r0) / (r1 - r0), seg_t, yfinal=1.0)
                rise, over, settle = (_finite(info[k]) for k in ("RiseTime", "Overshoot",
                                                                  "SettlingTime"))
            except (IndexError, ValueError):
                pass  # a response step_info cannot read: no time metrics for this step
        out.append(StepMetrics(start_s=float(t[a]), from_degC=float(r0), to_degC=float(r1),
                               rise_time_s=rise, overshoot_pct=over, settling_time_s=settle,
                               steady_state_error_degC=sse, iae_degC_s=iae))
    return out


def format_table(rows: list[StepMetrics]) -> str:
    def f(v, fmt):
        return format("-", f">{fmt.split('.')[0]}") if v is None else format(v, fmt)

    lines = ["  step (degC)     start s  rise s  overshoot %  settling s  ss error degC  "
             "IAE degC.s",
             "  " + "-" * 84]
    for m in rows:
        lines.append(f"  {m.from_degC:5.1f} -> {m.to_degC:5.1f}  {m.start_s:7.1f}  "
                     f"{f(m.rise_time_s, '6.1f')}  {f(m.overshoot_pct, '11.2f')}  "
                     f"{f(m.settling_time_s, '10.1f')}  {m.steady_state_error_degC:13.3f}  "
                     f"{m.iae_degC_s:10.1f}")
    return "\n".join(lines)
