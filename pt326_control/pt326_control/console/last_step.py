"""Metrics of the last setpoint step in the plotted window, via pt326_control.step_metrics.

Plain Python; no ROS. The step under way is measured so far: rise, overshoot and settling are
None until the response shows them. Computed at most once per ``period_s`` of wall time and
only when new samples arrived, so a 15-minute window costs little.
"""

from __future__ import annotations

from pt326_control.console.samples import Row
from pt326_control.step_metrics import step_metrics


def last_step(rows: list[Row]) -> dict | None:
    """The last step's metrics as a dict, or None (no setpoint yet, too few samples)."""
    rows = [r for r in rows if r.setpoint is not None]
    if len(rows) < 4:
        return None
    start = 0
    for i in range(len(rows) - 1, 0, -1):
        if rows[i].setpoint != rows[i - 1].setpoint:
            start = i - 1  # keep one sample of the previous setpoint: the step's origin
            break
    seg = rows[start:]
    if len(seg) < 4:
        return None
    try:
        metrics = step_metrics([r.t for r in seg], [r.temperature for r in seg],
                               [r.setpoint for r in seg])
    except ValueError:
        return None
    if not metrics:
        return None
    m = metrics[-1].as_dict()
    m["elapsed_s"] = round(seg[-1].t - m["start_s"], 1)
    return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in m.items()}


class LastStepCache:
    def __init__(self, period_s: float = 1.0) -> None:
        self.period_s = period_s
        self._at = -1e9
        self._seq = -1
        self.value: dict | None = None

    def get(self, rows_seq: int, rows, now: float) -> dict | None:
        """``rows`` is a callable giving the window's rows (called only when recomputing)."""
        if rows_seq != self._seq and now - self._at >= self.period_s:
            self._at, self._seq = now, rows_seq
            self.value = last_step(list(rows()))
        return self.value
