"""Time and accuracy of the identification: the real PT326 record (Ljung's dryer, DaISy 96-006),
three real step recordings from other labs beside their reference fits, and 50,000 samples.

What it measures
----------------
The record ``/work/shared/data/pt326_dryer/dryer_pt326.csv`` (1000 samples, Ts = 0.08 s,
binary random heater input; the copy in test/data/ if the shared one is absent), identified
as its README's reference does: estimate on samples 1-500, validate on 501-1000, the mean
removed from each part, simulation (not prediction) error, fit = 100 (1 - ||y_hat - y|| /
||y - mean(y)||).

It calls the package's public functions as they are:
``pt326_identification.identification.recorded_data.load_recording`` and
``pt326_identification.identification.identify.identify_general(record, estimation, validation,
structures)`` (the `general input` method; ``model_fit.fit_model`` underneath: a grid over the
time constants and the dead time with K by linear least squares, then
``scipy.optimize.least_squares`` from the best grid points), and the command
``identify.main([csv, --sopdt, --estimate 1-500, --validate 501-1000])`` end to end.

* **time**: wall time of loading the CSV, of fitting FOPDT alone, SOPDT alone, both in one
  call, and of the command end to end (output captured, no figures); median of repeated runs
  (min..max next to it);
* **accuracy**: the fitted K, tau (tau1, tau2), theta and the estimation/validation fits next
  to the README's reference values (FOPDT K 0.956, tau 0.37 s, theta 0.30 s, fit 85.9 % /
  85.8 %; SOPDT K 0.925, tau1 0.26 s, tau2 0.13 s, theta 0.24 s, fit 89.0 % / 90.0 %), and the
  differences. The package's dead time is one sample shorter by its sampling convention
  (y[k] depends on u[..k-1]; test/data/README.md), so theta + Ts is compared as well.

**Real steps from other labs** (``/work/shared/data/real_steps/``, skipped when absent; they
stay out of the repository): a TCLab heater (801 samples at 1 s), a DC motor (1,221 at
0.01 s) and a two-tank level (53,865 at 0.01 s), each one step. ``identify_steps`` (the steps
method: the whole record from the first sample's rest, one region) with every structure;
ours beside the README's reference fits, and the wall time of each structure's fit.

**50,000 samples**: a synthetic 50,000-sample step record (FOPDT, noise), the time of the
steps method per structure and of the general method (a random binary input, the exact ZOH
recursion by ``lfilter``) for FOPDT. The issue's target: a fit of 50,000 samples in <= 5 s.

``--quick``: 3 repetitions instead of 7 (the long fits: 1 instead of 3).

    .venv/bin/python bench/identification.py [--quick] [--repeats N]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C

SHARED = Path("/work/shared/data/pt326_dryer/dryer_pt326.csv")
LOCAL = C.REPO / "test" / "data" / "dryer_pt326.csv"
ESTIMATE, VALIDATE = slice(0, 500), slice(500, 1000)
#: the README's reference results (same splits, simulation error, mean removed)
REFERENCE = {
    "fopdt": {"K": 0.956, "tau": 0.37, "theta": 0.30, "fit_estimation": 85.9,
              "fit_validation": 85.8},
    "sopdt": {"K": 0.925, "tau1": 0.26, "tau2": 0.13, "theta": 0.24, "fit_estimation": 89.0,
              "fit_validation": 90.0},
}


def _record_path() -> Path:
    return SHARED if SHARED.is_file() else LOCAL


def _timed(fn, repeats: int) -> tuple[list[float], object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def run(quick: bool = False, repeats: int | None = None) -> dict:
    m = C.print_header("identification on the real PT326 dryer record", quick)
    repeats = repeats or (3 if quick else 7)
    from pt326_identification.identification import identify
    from pt326_identification.identification.recorded_data import load_recording
    from pt326_identification.identification.single_model import identify_general

    path = _record_path()
    print(f"record {path}; estimate samples 1-500, validate 501-1000, mean removed; "
          f"{repeats} repetitions")
    t_load, record = _timed(lambda: load_recording(path), repeats)
    print(f"  {len(record)} samples, Ts {record.sample_time:g} s")
    identify_general(record, ESTIMATE, VALIDATE, ("fo",))  # warm-up (imports, first calls)
    t_fopdt, _ = _timed(lambda: identify_general(record, ESTIMATE, VALIDATE, ("fopdt",)), repeats)
    t_sopdt, _ = _timed(lambda: identify_general(record, ESTIMATE, VALIDATE, ("sopdt",)), repeats)
    t_both, g = _timed(lambda: identify_general(record, ESTIMATE, VALIDATE, ("fopdt", "sopdt")),
                       repeats)
    argv = [str(path), "--sopdt", "--estimate", "1-500", "--validate", "501-1000"]

    def command():
        with contextlib.redirect_stdout(io.StringIO()) as out:
            status = identify.main(argv)
        if status != 0:
            raise RuntimeError(f"identify exited with status {status}")
        return out.getvalue()

    t_cli, cli_out = _timed(command, repeats)

    timing = {"load CSV": t_load, "FOPDT fit (identify_general, fopdt)": t_fopdt,
              "SOPDT fit (identify_general, sopdt)": t_sopdt,
              "FOPDT + SOPDT in one call": t_both,
              "`identify --sopdt --estimate 1-500 --validate 501-1000` end to end": t_cli}
    for k, v in timing.items():
        print(f"  time {k}: median {1e3 * C.median(v):.1f} ms (runs "
              f"{C.spread(1e3 * x for x in v)} ms)")

    accuracy = {}
    rows = []
    for structure, ref in REFERENCE.items():
        fit = g.fits[structure]
        mdl = fit.model.as_dict()
        got = {k: float(v) for k, v in mdl.items()}
        got["fit_estimation"] = fit.fit_percent
        got["fit_validation"] = g.validation_percent[structure]
        # the package takes y[k] as depending on u[..k-1] (the driver's timing); the reference
        # counts that one sample into the dead time (test/data/README.md says so)
        got["theta + Ts"] = got["theta"] + record.sample_time
        accuracy[structure] = {"got": got, "reference": ref}
        for k in [*ref, "theta + Ts"]:
            rv = ref["theta"] if k == "theta + Ts" else ref[k]
            gv = got[k]
            unit = " %" if k.startswith("fit") else (" s" if k != "K" else "")
            diff = (f"{gv - rv:+.1f} points" if k.startswith("fit")
                    else f"{100 * (gv - rv) / rv:+.1f} %")
            rows.append([structure.upper(), k, f"{gv:.4g}{unit}", f"{rv:g}{unit}", diff])
            print(f"  {structure.upper():5s} {k:15s} {gv:9.4g}{unit:2s}  reference "
                  f"{rv:g}{unit}  ({diff})")
    for w in g.warnings:
        print(f"  warning from identify: {w}")

    md = [f"Record `{path}` ({len(record)} samples, Ts = {record.sample_time:g} s); estimate "
          "1-500, validate 501-1000, mean removed, simulation error; "
          "`identify_general` and the `identify` command as they are. "
          f"Times: median of {repeats} runs.", "",
          C.md_table(["step", "time (median)", "runs min..max"],
                     [[k, f"{1e3 * C.median(v):.1f} ms", C.spread(1e3 * x for x in v) + " ms"]
                      for k, v in timing.items()]), "",
          C.md_table(["model", "quantity", "ours", "README reference", "difference"], rows), "",
          "Dead time: `identify` takes u[k] as held over [t_k, t_k+1) and y[k] as measured at "
          "t_k (y[k] depends on u[..k-1], the driver's timing), so its theta is one sample "
          "shorter than the reference's, which counts that sample into the dead time "
          "(test/data/README.md); *theta + Ts* is the comparable figure."]
    real_md, real = real_steps(1 if quick else 3)
    long_md, long = long_records(1 if quick else 3)
    md += ["", real_md, "", long_md]
    return {"name": "identification", "machine": m, "quick": quick, "repeats": repeats,
            "record": str(path),
            "timing_s": {k: {"median": C.median(v), "runs": v} for k, v in timing.items()},
            "accuracy": accuracy, "warnings": list(g.warnings), "command_output": cli_out,
            "real_steps": real, "long_records": long, "markdown": "\n".join(md)}


REAL_STEPS = Path("/work/shared/data/real_steps")
#: the README's reference fits (output-error, step superposition over the whole record, from
#: rest); None: not given
REAL_REFERENCE = {
    "tclab_cbe30338_step_0_50.csv": {
        "fopdt": {"K": 0.688, "tau": 146.0, "theta": 19.0, "fit": 97.2},
        "sopdt": {"K": 0.695, "tau1": 141.0, "tau2": 19.7, "theta": None, "fit": 97.8}},
    "hslu_dcmotor_step_5_15_noload.csv": {
        "fopdt": {"K": 245.7, "tau": 0.240, "theta": 0.105, "fit": 95.7}},
    "hslu_tanklevel_step_7_8.csv": {
        "fopdt": {"K": 5.75, "tau": 100.8, "theta": None, "fit": 94.9}},
}


def real_steps(repeats: int) -> tuple[str, list[dict]]:
    """Ours beside the reference fits of the three real step recordings (skipped if absent)."""
    from pt326_identification.identification.model_structures import CANDIDATES
    from pt326_identification.identification.recorded_data import load_recording
    from pt326_identification.identification.regional_models import identify_steps

    if not REAL_STEPS.is_dir():
        print(f"real steps: {REAL_STEPS} absent, skipped")
        return f"Real step recordings: `{REAL_STEPS}` absent, skipped.", []
    rows, out = [], []
    for name, refs in REAL_REFERENCE.items():
        path = REAL_STEPS / name
        if not path.is_file():
            print(f"real steps: {path} absent, skipped")
            continue
        record = load_recording(path)
        for structure in ("fo", *CANDIDATES):
            times, models = _timed(
                lambda record=record, structure=structure: identify_steps(record, (), (structure,)),
                repeats)
            fit = models.regions[0].fits[structure]
            got = {k: float(v) for k, v in fit.model.as_dict().items()}
            ref = refs.get(structure, {})
            ours = (", ".join(f"{k} {v:.4g}" for k, v in got.items())
                    + f"; fit {fit.fit_percent:.1f} %")
            theirs = (", ".join(f"{k} {v:g}" for k, v in ref.items()
                                if k != "fit" and v is not None)
                      + f"; fit {ref['fit']:g} %") if ref else "-"
            print(f"  {name} {structure:8s} {ours}  | reference {theirs}  | "
                  f"{C.median(times):.2f} s ({len(record)} samples)")
            rows.append([name, structure, ours, theirs, f"{C.median(times):.2f} s"])
            out.append({"file": name, "structure": structure, "ours": got,
                        "fit_percent": fit.fit_percent, "reference": ref,
                        "time_s": C.median(times), "samples": len(record)})
    md = ("Real step recordings from other labs (`identify_steps`, whole record, one region; "
          f"time: median of {repeats}):\n\n"
          + C.md_table(["file", "structure", "ours", "reference (shared README)", "time"], rows))
    return md, out


def long_records(repeats: int) -> tuple[str, list[dict]]:
    """Wall time of fits of 50,000 samples: the steps method per structure, the general one."""
    import numpy as np

    from pt326_identification.identification.model_structures import CANDIDATES
    from pt326_identification.identification.process_models import FirstOrderModel, simulate
    from pt326_identification.identification.recorded_data import RecordedData
    from pt326_identification.identification.regional_models import identify_steps
    from pt326_identification.identification.single_model import identify_general

    n, ts = 50_000, 0.01
    rng = np.random.default_rng(0)
    truth = FirstOrderModel(5.75, 100.0, 0.5)
    step_u = np.where(np.arange(n) >= 100, 8.0, 7.0)
    step = RecordedData(np.arange(n) * ts, step_u, simulate(truth, step_u, ts, 7.0, 11.8)
                        + rng.normal(0, 0.01, n), ts, "50k step")
    prbs_u = np.repeat(rng.choice([0.0, 1.0], n // 50), 50)
    fast = FirstOrderModel(2.0, 0.4, 0.05)
    prbs = RecordedData(np.arange(n) * ts, prbs_u, simulate(fast, prbs_u, ts, 0.0, 0.0)
                        + rng.normal(0, 0.02, n), ts, "50k random binary")
    rows, out = [], []
    cases = [(f"steps, {s}", lambda s=s: identify_steps(step, (), (s,)).regions[0].fits[s])
             for s in ("fo", *CANDIDATES)]
    cases.append(("general, fopdt", lambda: identify_general(prbs, structures=("fopdt",))
                  .fits["fopdt"]))
    for label, fn in cases:
        times, fit = _timed(fn, repeats)
        print(f"  50,000 samples, {label}: {C.median(times):.2f} s (runs "
              f"{C.spread(times)} s); {fit.model.describe()}, fit {fit.fit_percent:.1f} %")
        rows.append([label, f"{C.median(times):.2f} s", C.spread(times) + " s",
                     fit.model.describe(), f"{fit.fit_percent:.1f} %"])
        out.append({"case": label, "median_s": C.median(times), "runs_s": times})
    md = (f"50,000 samples (target: <= 5 s per fit; median of {repeats}):\n\n"
          + C.md_table(["fit", "time", "runs", "model", "fit %"], rows))
    return md, out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="3 repetitions instead of 7")
    p.add_argument("--repeats", type=int, default=None)
    args = p.parse_args(argv)
    run(args.quick, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
