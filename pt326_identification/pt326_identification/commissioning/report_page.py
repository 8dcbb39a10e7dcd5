"""Phase 8 of ``commission``: the report a lab keeps, one self-contained HTML page (figures
inline as base64 PNG from matplotlib, no external reference: it works offline). Plain
Python; no ROS."""

from __future__ import annotations

import base64
import html
import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

FIGURES = ("experiment", "verification")


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def experiment_figure(t, u, y, y_twin) -> str:
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    a.plot(t, y, lw=0.8, label="measured")
    if y_twin is not None:
        a.plot(t[:len(y_twin)], y_twin, lw=0.8, label="heater model (twin)")
    a.set_ylabel("temperature, degC")
    a.legend()
    b.plot(t, u, lw=0.8)
    b.set_ylabel("heater input, V")
    b.set_xlabel("t, s")
    return _png(fig)


def verification_figure(runs: dict) -> str:
    fig, axes = plt.subplots(len(runs) or 1, 1, figsize=(9, 2.8 * max(len(runs), 1)),
                             squeeze=False)
    for ax, (name, r) in zip(axes[:, 0], runs.items()):
        run, pred = r["run"], r.get("predicted_run")
        ax.plot(run.t, run.setpoint, "k--", lw=0.8, label="setpoint")
        ax.plot(run.t, run.temperature, lw=0.8, label="measured (bench)")
        if pred is not None:
            ax.plot(pred.t, pred.temperature, lw=0.8, label="predicted (twin)")
        ax.set_title(f"{name} parameters")
        ax.set_ylabel("degC")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t, s")
    return _png(fig)


def _table(head, rows) -> str:
    def cell(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}"
        return html.escape(str(v))

    return ("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>"
                      for row in rows) + "</table>")


def page(result: dict, figures: dict[str, str], deployed_text: str) -> str:
    """The HTML page (see the module)."""
    ph = result.get("phases", {})
    parts = [f"<h1>Commissioning report</h1><p>status: <b>{html.escape(result['status'])}"
             f"</b>; bench time {result.get('bench_time_s', 0):.0f} s; bench "
             f"{html.escape(str(result.get('bench')))}</p>"]
    if "experiment" in figures:
        parts.append("<h2>The experiment, and the twin against it</h2>"
                     f'<img alt="experiment" src="data:image/png;base64,{figures["experiment"]}">')
    ident = ph.get("identification")
    if ident:
        hm = ident["heater_model"]
        se = hm.get("std_errors", {})
        parts.append("<h2>The models and their uncertainty</h2><p>fit "
                     f"{hm['fit_percent']:.2f} %</p>"
                     + _table(["parameter", "value", "standard error"],
                              [(k, _value(hm, k), v) for k, v in se.items()])
                     + _table(["region", "K degC/V", "+-", "tau s", "+-", "tau falling s"],
                              [(r["region"], r["K"], r["K_std_error"], r["tau"],
                                r["tau_std_error"], r["tau_falling"])
                               for r in ident["region_models"]]))
    tuning = ph.get("tuning")
    if tuning and tuning.get("run"):
        keys = ("kp", "ki", "brake_pulse", "brake_lookahead", "transport_delay", "sensor_lag")
        parts.append("<h2>The gains</h2>" + _table(
            ["parameter", "old (the bench came with)", "new (tuned on the twin)"],
            [(k, str(tuning["old_values"].get(k)), str(tuning["values"].get(k)))
             for k in keys]))
        paper = tuning.get("paper_form", {})
        parts.append(f"<p>The paper's form ({html.escape(str(paper.get('form')))}) tuned on "
                     "the region models: " + ("meets the specification" if paper.get("met")
                                              else html.escape("; ".join(paper.get(
                                                  "problems", [])))) + "</p>")
    ver = ph.get("verification")
    if ver:
        rows = []
        for name, r in ver["runs"].items():
            for m, p in zip(r["measured"], r["predicted"]):
                rows.append((name, f"{m['from_degC']:.0f} -> {m['to_degC']:.0f}",
                             p.get("rise_time_s"), m.get("rise_time_s"), m.get("bound_rise_s"),
                             p.get("settling_time_s"), m.get("settling_time_s"),
                             m.get("bound_settling_s"), p.get("overshoot_pct"),
                             m.get("overshoot_pct")))
        parts.append("<h2>Predicted against measured, beside the minimum-time bound</h2>"
                     + _table(["params", "step degC", "rise predicted s", "rise measured s",
                               "rise bound s", "settling predicted s", "settling measured s",
                               "settling bound s", "overshoot predicted %",
                               "overshoot measured %"], rows)
                     + f"<p>kept: <b>{html.escape(ver['kept'])}</b> ({html.escape(ver['why'])})"
                       "</p>")
        if "verification" in figures:
            parts.append(f'<img alt="verification" src="data:image/png;base64,'
                         f'{figures["verification"]}">')
    if deployed_text:
        parts.append("<h2>What was deployed</h2><p>" + html.escape(
            str(ph.get("deploy", {}).get("params_file"))) + "</p><pre>"
            + html.escape(deployed_text) + "</pre>")
    if result.get("reason"):
        parts.append(f"<p>reason: {html.escape(result['reason'])}</p>")
    style = ("body{font-family:sans-serif;max-width:980px;margin:1em auto}table{border-collapse:"
             "collapse;margin:.5em 0}td,th{border:1px solid #aaa;padding:2px 6px;font-size:"
             "12px}img{max-width:100%}")
    return ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Commissioning report"
            f"</title><style>{style}</style></head><body>" + "".join(parts) + "</body></html>\n")


def _value(hm: dict, name: str):
    simple = {"ambient": "ambient_degC", "sensor_lag": "sensor_lag_s",
              "transport_delay": "transport_delay_s"}
    if name in simple:
        return hm.get(simple[name])
    for prefix, key in (("rise@", "rise_degC"), ("tau@", "time_constants_s")):
        if name.startswith(prefix):
            u = float(name[len(prefix):-1])
            for k, v in zip(hm["knots_V"], hm[key]):
                if abs(k - u) < 1e-9:
                    return v
    return None
