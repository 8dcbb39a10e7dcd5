"""The honest bound: the minimum-time response with at most 1 % overshoot, per setpoint step,
printed for the main job's profile on the three named plants.

What it is and how it is searched: ``pt326_control.minimum_time`` (the pure function
:func:`~pt326_control.minimum_time.minimum_time_bound`, for any ``PlantParams``); this script
re-exports its names for the other benchmarks.

    .venv/bin/python bench/minimum_time_bound.py            # the main job's profile, 3 plants
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("pt326_sim", "pt326_driver", "pt326_control"):
    if str(REPO / _pkg) not in sys.path:
        sys.path.insert(0, str(REPO / _pkg))

from pt326_control.minimum_time import (  # noqa: F401  (re-exported for the benchmarks)
    OVERSHOOT_PCT,
    RESOLUTION,
    TS,
    BoundStep,
    bound_overrides,
    holding_input,
    minimum_time_bound,
    minimum_time_response,
    minimum_time_step,
    noise_free_plant,
    settled_at,
)
from pt326_control.setpoint_profile import paper_experiment
from pt326_sim.units import NAMED_UNITS

#: The plants of the comparison (pt326_sim.units): the one everything was tuned on, the
#: mismatched one of issue 13, and one that no parameter was tuned on.
PLANTS = {unit.label: dict(unit.overrides) for unit in NAMED_UNITS}


def table(steps: list[BoundStep]) -> str:
    def f(v, spec=".1f"):
        return "-" if v is None else format(v, spec)

    lines = ["| step (degC) | bang | brake | hold V | rise s | settling s | overshoot % "
             "(smoothed / raw) |", "|---|---|---|---|---|---|---|"]
    for s in steps:
        brake = f"{s.brake_V:.1f} V x {s.brake_s:.2f} s" if s.brake_s > 0 else "-"
        lines.append(f"| {s.from_degC:.1f} -> {s.to_degC:.1f} | {s.bang_V:.1f} V x "
                     f"{s.bang_s:.2f} s | {brake} | {s.hold_V:.3f} | {f(s.rise_time_s)} | "
                     f"{f(s.settling_time_s)} | {f(s.overshoot_pct, '.2f')} / "
                     f"{s.raw_overshoot_pct:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-brake", action="store_true", help="bang then hold only")
    p.add_argument("--smoothed-only", action="store_true",
                   help="the 1 %% overshoot limit on the smoothed reading only (not on the raw "
                        "noise-free samples too)")
    p.add_argument("--resolution", type=float, default=RESOLUTION,
                   help="switching-time grid, s (default %(default)s)")
    args = p.parse_args(argv)
    profile = paper_experiment()
    for name, overrides in PLANTS.items():
        t0 = time.perf_counter()
        res = minimum_time_response(overrides, profile, brake=not args.no_brake,
                                    resolution=args.resolution,
                                    raw_limit=not args.smoothed_only)
        evals = sum(s.evaluations for s in res["steps"])
        print(f"### {name}\n\n{table(res['steps'])}\n\n({evals} candidate responses simulated, "
              f"{time.perf_counter() - t0:.1f} s)\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
