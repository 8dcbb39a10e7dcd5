"""`tune`: a controller law's parameters from the models `identify` wrote, to a
specification (the paper's eq. 3): the command.

Plain Python; no ROS. ``--form`` picks the law; only laws with a tuner are offered (the
registry's ``tunable_forms``), and each law's tuner (:mod:`.tuner`: the interface) makes its
complete config: the switching PI laws' is :mod:`.switching_tuner` (the design,
:mod:`.pi_design`), the predictive law's :mod:`.predictive_tuner`. What it reads and whether
the models are fit to tune: :mod:`.models_check`; the printed table: :mod:`.report`.

Before designing, `tune` reads what `identify` said: models whose fit is below ``--min-fit``
or that carry identify's warnings are refused (``--force`` goes on with a loud warning). The
gains are checked on the simulated PT326 bench when the recording was of a PT326
(``plant: pt326`` in the models file) and on the identified regional models themselves
otherwise (``--check-on`` to choose).
"""

from __future__ import annotations

import argparse
import sys

from pt326_control.controllers import DEFAULT_FORM, ConfigError, tunable_forms, tuner_of
from pt326_identification.cli_support import (
    EXIT_NOT_MET,
    InputError,
    add_bench_arguments,
    check_bench_arguments,
    run_command,
    write_yaml,
)
from pt326_identification.tuning.deployed_config import DEFAULT_CONFIG
from pt326_identification.tuning.loop_checks import DESIGN_FORM
from pt326_identification.tuning.models_check import (
    DEFAULT_MIN_FIT,
    ModelsFile,
    load_models,
    quality_problems,
)
from pt326_identification.tuning.pi_design import PlantCheck, Specification, lambda_tuning, tune
from pt326_identification.tuning.report import fmt_metric, format_report
from pt326_identification.tuning.tuner import TuneRequest, law_parameters, run_tuner
from pt326_sim.plant import PlantParams

# what tests and scripts used to find here
__all__ = ["main", "load_models", "tune", "format_report", "Specification", "lambda_tuning"]


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="tune",
        description="A controller law's parameters (PI gains per region, and the law's "
                    "model where it has one) from the models `identify` wrote, to a "
                    "specification (default: the paper's rise < 4 s, overshoot < 10 %, "
                    "neighbouring gains close); checked on the discretised linear loop "
                    "(python-control) and in closed loop with actuator saturation, on the "
                    "simulated PT326 for a PT326 recording, on the identified models "
                    "otherwise. Writes the switching_pi node's --params-file.")
    p.add_argument("models", help="models YAML written by identify -o (with --twin: the "
                                  "models.yaml commission wrote)")
    p.add_argument("--twin", metavar="PLANT_FILE", default=None,
                   help="tune on this digital twin (commission's twin.yaml) against its "
                        "minimum-time bound: the main job's law (form predictive, the default "
                        "then), from the models file commission wrote")
    d = Specification()
    p.add_argument("--rise-time", type=float, default=d.rise_time,
                   help="closed-loop 10-90 %% rise time limit, s (default: %(default)s)")
    p.add_argument("--overshoot", type=float, default=d.overshoot,
                   help="overshoot limit, %% (default: %(default)s)")
    p.add_argument("--max-gain-ratio", type=float, default=d.max_gain_ratio,
                   help="neighbouring regions' Kp and Ki within this factor (default: "
                        "%(default)s)")
    p.add_argument("--sample-time", type=float, default=d.sample_time,
                   help="controller sample time, s (default: %(default)s)")
    c = DEFAULT_CONFIG
    p.add_argument("--output-limits", type=float, nargs=2, default=[c.output_min, c.output_max],
                   metavar=("MIN", "MAX"), help="actuator limits, V (default: %(default)s)")
    p.add_argument("--hysteresis", type=float, default=c.hysteresis,
                   help="region switching hysteresis, V (default: %(default)s)")
    tunable = tunable_forms()
    p.add_argument("--form", default=None, metavar="{" + ",".join(tunable) + "}",
                   help="controller law to tune, one of the tunable: " + ", ".join(tunable)
                        + f" (default: {DESIGN_FORM}, the switching design's own; with "
                          f"--twin {DEFAULT_FORM}, the main job's law)")
    p.add_argument("--no-feedforward", action="store_true",
                   help="do not give the controller the steady-state map (temperature -> "
                        "input) from the identified steps")
    _check_options(p)
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the switching_pi --params-file YAML here (only if the "
                        "specification is met)")
    return p.parse_args(argv)


def _check_options(p) -> None:
    g = p.add_argument_group("what the models are checked on")
    g.add_argument("--min-fit", type=float, default=DEFAULT_MIN_FIT,
                   help="refuse models that fit the recording less than this %% (default: "
                        "%(default)s)")
    g.add_argument("--force", action="store_true",
                   help="tune models that identify warned about, or that fit less than "
                        "--min-fit, with a loud warning")
    g.add_argument("--check-on", choices=("auto", "bench", "model", "none"), default="auto",
                   help="closed-loop check on the simulated PT326 bench, on the identified "
                        "regional models, or none; auto (default): the bench for a PT326 "
                        "recording, the models otherwise")
    g.add_argument("--no-bench-check", action="store_true", help="the same as --check-on none")
    add_bench_arguments(g, "simulated bench for the check (use the bench the models came from)")


def _gate(models: ModelsFile, args) -> None:
    problems = quality_problems(models, args.min_fit)
    if problems and not args.force:
        raise InputError(f"{args.models}: not fit to tune: {'; '.join(problems)}; improve the "
                         "identification (identify --model, --start/--end, a longer record) or "
                         "pass --force to tune anyway")
    for problem in problems:
        print(f"WARNING (--force): {problem}", file=sys.stderr)


def _plant_check(models: ModelsFile, args) -> PlantCheck | None:
    where = "none" if args.no_bench_check else args.check_on
    if where == "auto":
        where = "bench" if models.plant == "pt326" else "model"
    if where == "none":
        return None
    if where == "model":
        return PlantCheck.identified(models.regional(), models.output_unit)
    check_bench_arguments(args)
    return PlantCheck.bench(PlantParams(sensor_position=args.sensor_position,
                                        throttle_deg=float(args.throttle)), args.seed)


def _write(args, result, spec, forced: list[str]) -> None:
    lines = [f"form {result.form}: switching_pi parameters written by tune from {args.models}",
             f"specification: {spec.describe()}"]
    lines += [f"WARNING: tuned with --force despite: {p}" for p in forced]
    for r in result.regions:
        lines.append(f"region {r.name}: linear rise {fmt_metric(r.linear.rise_time_s)} s, "
                     f"overshoot {fmt_metric(r.linear.overshoot_pct, '.1f')} %"
                     + (f"; {result.where} rise {fmt_metric(r.bench.rise_time_s)} s, overshoot "
                        f"{fmt_metric(r.bench.overshoot_pct, '.1f')} %" if r.bench else ""))
    lines.append("Load with: --ros-args --params-file THIS_FILE (node: switching_pi)")
    path = write_yaml(args.output, law_parameters(result.config, result.form),
                      header="\n".join(lines))
    print(f"wrote {path}")


def _tune_on_twin(args, spec: Specification) -> int:
    """``tune --twin``: the law's tuner given the twin (see --twin)."""
    from pt326_control.setpoint_profile import PAPER_EXPERIMENT_SETPOINTS
    from pt326_identification.cli_support import read_yaml
    from pt326_identification.tuning.twin_tuner import Uncertainty, controller_values
    from pt326_sim.plant_file import PlantFileError, read_plant_file

    try:
        twin = read_plant_file(args.twin)
    except PlantFileError as exc:
        raise InputError(f"--twin {exc}") from None
    data = read_yaml(args.models)
    if not isinstance(data.get("predictive"), dict) or \
            not isinstance(data.get("heater_model"), dict):
        raise InputError(f"{args.models}: no 'predictive' and 'heater_model' (tune --twin "
                         "takes the models.yaml commission wrote)")
    try:
        base = controller_values({}, data["predictive"])
    except ValueError as exc:
        raise InputError(f"{args.models}: its predictive model: {exc}") from None
    request = TuneRequest(None, spec, None, args.form, tuple(args.output_limits),
                          args.hysteresis, True, twin=twin, base_values=base,
                          uncertainty=Uncertainty.from_heater_model(data["heater_model"]),
                          setpoints=tuple(PAPER_EXPERIMENT_SETPOINTS))
    result = run_tuner(request)
    found = result.details
    print(f"tune on the twin {args.twin} (form {args.form}): worst step at {found.score:.2f} "
          f"of the goals (1 = at them), changes {found.changes}")
    if not result.met:
        print("the goals cannot be met on the twin with margin; no parameters written:",
              file=sys.stderr)
        for problem in result.problems:
            print(f"  {problem}", file=sys.stderr)
        return EXIT_NOT_MET
    if args.output:
        path = write_yaml(args.output, law_parameters(result.config, result.form),
                          header=f"form {result.form}: tuned on the twin {args.twin}")
        print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        if args.form is None:
            args.form = DEFAULT_FORM if args.twin else DESIGN_FORM
        try:
            tuner_of(args.form)  # an unknown or untunable form: refused before any work
        except ConfigError as exc:
            raise InputError(str(exc)) from None
        spec = Specification(args.rise_time, args.overshoot, args.max_gain_ratio,
                             args.sample_time)
        if args.twin:
            return _tune_on_twin(args, spec)
        models = load_models(args.models)
        _gate(models, args)
        check = _plant_check(models, args)
        request = TuneRequest(models, spec, check, args.form, tuple(args.output_limits),
                              args.hysteresis, not args.no_feedforward)
        print(f"tune {args.models} (form {args.form}): {len(models.regions)} region(s): "
              + "; ".join(f"{r.name}: {r.design_model.describe()}" for r in models.regions))
        result = run_tuner(request)
        print(format_report(models.regions, result, spec, models.output_unit or "output"))
        if not result.met:
            print("the specification cannot be met; no gains written:", file=sys.stderr)
            for problem in result.problems:
                print(f"  {problem}", file=sys.stderr)
            return EXIT_NOT_MET
        print("specification met in every region"
              + (f" (linear and {result.where})" if check else " (linear)"))
        if args.output:
            _write(args, result, spec, quality_problems(models, args.min_fit))
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
