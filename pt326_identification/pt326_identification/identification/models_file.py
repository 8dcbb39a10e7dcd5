"""The models file `identify` writes and `tune` reads. No ROS.

Top level: ``source``, ``method`` (steps / general), ``sample_time``, ``input``/``output``
(names) and ``input_unit``/``output_unit``, ``plant`` (``pt326`` when the recording is of
this project's bench, else ``other``), ``time_window`` (as in the file), ``model`` (the
chosen structure) and ``model_choice`` (why), ``region_bounds`` (between the regions written),
``warnings`` and ``notes`` about the whole record, and ``regions``. Each region::

    region, input_bounds, input_range, output_range, operating_point
    K, tau, theta, fit_percent           # its FOPDT (what tune's design starts from)
    quality: {structure, fit_percent, fit_on}   # the chosen structure's fit tune checks
    first_order / fopdt / sopdt / parallel:     # every structure fitted
        parameters, fit_percent (validation_fit_percent), std_errors, residual_whiteness
    steps: [{time, from, to, initial_output}]  # initial_output: the steady output before
    warnings, notes
"""

from __future__ import annotations

from pt326_identification.cli_support import rounded
from pt326_identification.identification.output_error_fit import ModelFit
from pt326_identification.identification.recorded_data import RecordedData
from pt326_identification.identification.regional_models import StepModels
from pt326_identification.identification.single_model import GeneralModels

YAML_NAMES = {"fo": "first_order", "fopdt": "fopdt", "sopdt": "sopdt", "parallel": "parallel"}
STRUCTURE_OF_KEY = {v: k for k, v in YAML_NAMES.items()}


def model_entry(fit: ModelFit, validation: float | None = None) -> dict:
    out = {k: rounded(v) for k, v in fit.model.as_dict().items()}
    out["fit_percent"] = rounded(fit.fit_percent, 4)
    if validation is not None:
        out["validation_fit_percent"] = rounded(validation, 4)
    out["std_errors"] = {k: rounded(v, 3) for k, v in fit.std_errors.items()}
    if fit.whiteness is not None:
        out["residual_whiteness"] = {k: (rounded(v, 4) if isinstance(v, float) else v)
                                     for k, v in fit.whiteness.as_dict().items()}
    return out


def _header(record: RecordedData, method: str) -> dict:
    return {"source": record.source, "method": method, "sample_time": record.sample_time,
            "input": record.input_name, "output": record.output_name,
            "input_unit": record.input_unit, "output_unit": record.output_unit,
            "plant": record.plant,
            "time_window": [rounded(float(record.t[0])), rounded(float(record.t[-1]))]}


def _fopdt_summary(fit: ModelFit | None) -> dict:
    if fit is None:
        return {}
    m = fit.model
    return {"K": rounded(m.K), "tau": rounded(m.tau), "theta": rounded(m.theta),
            "fit_percent": rounded(fit.fit_percent, 4)}


def regions_yaml(record: RecordedData, models: StepModels) -> dict:
    entries = []
    for r in models.regions:
        entry = {"region": r.name, "input_bounds": [r.lower, r.upper],
                 "input_range": [rounded(v) for v in r.input_range],
                 "output_range": [rounded(v) for v in r.output_range],
                 "operating_point": {"input": rounded(r.operating_point[0]),
                                     "output": rounded(r.operating_point[1])}}
        entry.update(_fopdt_summary(r.fits.get("fopdt")))
        entry["quality"] = {"structure": r.chosen,
                            "fit_percent": rounded(r.fits[r.chosen].fit_percent, 4),
                            "fit_on": "the region's samples (whole-record fit, state carried "
                                      "in; no held-out part)"}
        for name, fit in r.fits.items():
            entry[YAML_NAMES[name]] = model_entry(fit)
        entry["steps"] = [{"time": rounded(float(record.t[s.index])), "from": rounded(s.before),
                           "to": rounded(s.after), "initial_output": rounded(y0)}
                          for s, y0 in zip(r.steps, r.initial_outputs)]
        entry["warnings"] = list(r.warnings)
        entry["notes"] = list(r.notes)
        entries.append(entry)
    return {**_header(record, "steps"), "model": models.chosen, "model_choice": models.why,
            "region_bounds": [float(b) for b in models.written_bounds],
            "identified_with_bounds": [float(b) for b in models.bounds],
            "warnings": list(record.warnings) + list(models.warnings),
            "notes": list(record.notes) + list(models.notes), "regions": entries}


def general_yaml(record: RecordedData, g: GeneralModels) -> dict:
    entry = {"region": "all", "input_bounds": [None, None],
             "input_range": [rounded(v) for v in g.input_range],
             "output_range": [rounded(v) for v in g.output_range],
             "operating_point": {"input": rounded(g.input_mean), "output": rounded(g.output_mean)}}
    entry.update(_fopdt_summary(g.fits.get("fopdt")))
    on = ("validation samples" if g.validation is not None else "the estimation samples (no "
          "validation part: pass --validate)")
    entry["quality"] = {"structure": g.chosen, "fit_percent": rounded(g.score(g.chosen), 4),
                        "fit_on": on}
    for name, fit in g.fits.items():
        entry[YAML_NAMES[name]] = model_entry(fit, g.validation_percent.get(name))
    entry["warnings"] = list(g.warnings)
    est, val = g.estimation, g.validation
    return {**_header(record, "general"), "model": g.chosen, "model_choice": g.why,
            "estimation_samples": [est.start + 1, est.stop],
            "validation_samples": None if val is None else [val.start + 1, val.stop],
            "mean_removed": True, "region_bounds": [],
            "warnings": list(record.warnings), "notes": list(record.notes), "regions": [entry]}
