"""What `tune` prints: per region the gains and what they achieve. No ROS."""

from __future__ import annotations

from pt326_identification.tuning.models_check import RegionModel
from pt326_identification.tuning.pi_design import RegionResult, Specification, TuningResult


def fmt_metric(v, spec=".2f") -> str:
    return "-" if v is None else format(v, spec)


def format_report(models: list[RegionModel], result: TuningResult, spec: Specification,
                  unit: str = "degC") -> str:
    """Per region the gains and what they achieve, new and eq. (3), on the model and on the
    plant check (the simulated bench or the identified model)."""
    head = f"  {'region':<6}  {'gains':<7} {'Kp':>8} {'Ki':>8} |"
    where = result.where or "no plant check"
    lines = [f"specification: {spec.describe()}; Ts {spec.sample_time:g} s (Tustin)", "",
             head + f" {'linear loop on the model':<24} | {where}, one step in the region",
             " " * len(head) + f" {'rise s':>6} {'settle s':>8} {'os %':>6}"
             f" | {'step ' + unit:<13} {'rise s':>6} {'settle s':>8} {'os %':>6}",
             "  " + "-" * 96]

    def row(name, label, res: RegionResult):
        b = res.bench
        step = ("-" if res.check_step is None
                else f"{res.check_step[0]:.4g}->{res.check_step[1]:.4g}")
        lin = res.linear
        return (f"  {name:<6}  {label:<7} {res.kp:8.4f} {res.ki:8.4f} | "
                f"{fmt_metric(lin.rise_time_s):>6} {fmt_metric(lin.settling_time_s):>8} "
                f"{fmt_metric(lin.overshoot_pct, '.1f'):>6} | {step:<13} "
                f"{fmt_metric(b.rise_time_s if b else None):>6} "
                f"{fmt_metric(b.settling_time_s if b else None):>8} "
                f"{fmt_metric(b.overshoot_pct if b else None, '.1f'):>6}")

    for i, (r, res) in enumerate(zip(models, result.regions)):
        lines.append(row(r.name, "new", res))
        if result.paper:
            lines.append(row("", "eq. (3)", result.paper[i]))
    if len(models) > 1:
        q = result.ratios
        lines += ["", "  neighbouring-gain ratios (new): Kp "
                  + ", ".join(f"x{v:.2f}" for v in q["kp"]) + "; Ki "
                  + ", ".join(f"x{v:.2f}" for v in q["ki"])]
    return "\n".join(lines)
