"""Fleet checks: each bench's last commissioning result beside the fleet's median. Plain
Python; no ROS.

``commission`` (pt326_identification/commissioning) writes ``commission.json`` into the
``--output-dir`` it is given; its ``phases.identification.region_models`` hold eq. (2)'s
model of each region: the gain ``K`` (degC/V) and the time constant ``tau`` (s). The console
is given a lab directory (parameter ``lab_dir``) with one folder per bench, named as its
namespace (``lab/bench2/`` for ``/bench2``); a bench's last result is the newest
``commission.json`` anywhere under its folder whose status is ``identified`` (so each
commissioning can go into a folder of its own: ``commission --output-dir
lab/bench2/2026-12-21``).

A bench whose gain or time constant in any region is more than :data:`OFF_FRACTION` off the
fleet's median for that region is flagged: on benches of one model that is a failing heater
(a low gain) or thermistor (a slow or wrong response). A median needs at least
:data:`MIN_BENCHES` commissioned benches; with fewer nothing is flagged, and the check says
why.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

#: more than this fraction off the fleet's median: flagged
OFF_FRACTION = 0.25
#: commissioned benches needed for a median that means something
MIN_BENCHES = 3
QUANTITIES = (("K", "gain", "degC/V"), ("tau", "time constant", "s"))
CAUSE = "a failing heater or thermistor"


def commission_summary(data: dict) -> dict | None:
    """{"status", "regions": {"I": {"K", "tau"}, ...}} of an identified commission.json,
    else None (refused, interrupted, or not the commission command's)."""
    try:
        if data.get("status") != "identified":
            return None
        regions = {}
        for r in data["phases"]["identification"]["region_models"]:
            k, tau = float(r["K"]), float(r["tau"])
            if math.isfinite(k) and math.isfinite(tau) and k > 0 and tau > 0:
                regions[str(r["region"])] = {"K": k, "tau": tau}
    except (AttributeError, KeyError, TypeError, ValueError):
        return None
    return {"status": "identified", "regions": regions} if regions else None


def bench_folder(lab_dir: Path, namespace: str) -> Path | None:
    """The bench's folder in the lab directory (None for the root namespace)."""
    name = namespace.strip("/")
    return Path(lab_dir) / name if name else None


def latest_commission(lab_dir: Path, namespace: str) -> dict | None:
    """The newest identified commission.json under the bench's folder, summarised, with
    its path and time (None: none)."""
    folder = bench_folder(lab_dir, namespace)
    if folder is None or not folder.is_dir():
        return None
    found = []
    for path in folder.rglob("commission.json"):
        try:
            found.append((path.stat().st_mtime, path))
        except OSError:
            continue
    for mtime, path in sorted(found, reverse=True):
        try:
            summary = commission_summary(json.loads(path.read_text()))
        except (OSError, ValueError):
            continue
        if summary is not None:
            return {**summary, "file": str(path), "written_at": mtime}
    return None


def fleet_checks(results: dict[str, dict | None]) -> dict[str, dict]:
    """Each bench's check: {"commission", "median", "off": [lines], "flagged", "reason"}."""
    done = {ns: r for ns, r in results.items() if r is not None}
    medians: dict[str, dict[str, float]] = {}
    regions = sorted({reg for r in done.values() for reg in r["regions"]})
    for reg in regions:
        for key, _, _ in QUANTITIES:
            values = [r["regions"][reg][key] for r in done.values() if reg in r["regions"]]
            if len(values) >= MIN_BENCHES:
                medians.setdefault(reg, {})[key] = statistics.median(values)
    out = {}
    for ns, r in results.items():
        if r is None:
            out[ns] = {"commission": None, "median": None, "off": [], "flagged": False,
                       "reason": "not commissioned (no identified commission.json)"}
            continue
        off = []
        for reg, model in r["regions"].items():
            for key, what, unit in QUANTITIES:
                m = medians.get(reg, {}).get(key)
                if m is None:
                    continue
                frac = (model[key] - m) / m
                if abs(frac) > OFF_FRACTION:
                    off.append(f"region {reg} {what} {model[key]:.3g} {unit} is "
                               f"{abs(frac) * 100:.0f} % {'above' if frac > 0 else 'below'} "
                               f"the fleet's median {m:.3g} {unit}")
        if not medians:
            reason = (f"{len(done)} benches commissioned: a median needs at least "
                      f"{MIN_BENCHES}")
        elif off:
            reason = f"{'; '.join(off)}: {CAUSE}?"
        else:
            reason = f"within {OFF_FRACTION * 100:.0f} % of the fleet's median"
        out[ns] = {"commission": r, "median": {reg: medians.get(reg) for reg in r["regions"]},
                   "off": off, "flagged": bool(off), "reason": reason}
    return out
