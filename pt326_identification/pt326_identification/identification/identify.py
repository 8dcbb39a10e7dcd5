"""`identify`: models of a plant from a recorded experiment (the paper's eq. 2): the command.

Plain Python; no ROS. What it computes is in :mod:`step_identification` (a staircase: regional
models fitted on the whole record, the state carried across steps) and
:mod:`general_identification` (any input: one model, estimation/validation parts); what it
reads in :mod:`recorded_data` and :mod:`csv_recording`; what it writes in :mod:`models_yaml`,
:mod:`identification_report` and :mod:`identification_figures`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

from pt326_identification.cli_support import InputError, parse_sample_range, run_command, write_yaml
from pt326_identification.identification.csv_reader import TIME_UNITS, CsvColumns
from pt326_identification.identification.figures import general_figures, region_figures
from pt326_identification.identification.input_steps import choose_method
from pt326_identification.identification.model_structures import CANDIDATES, STRUCTURES
from pt326_identification.identification.models_file import general_yaml, regions_yaml
from pt326_identification.identification.recorded_data import (
    INPUT_TOPIC,
    OUTPUT_TOPIC,
    check_usable,
    decimated,
    load_recording,
    window,
)
from pt326_identification.identification.regional_models import (
    DEFAULT_BOUNDS,
    DEFAULT_MIN_FIT,
    identify_steps,
)
from pt326_identification.identification.report import general_report, step_report
from pt326_identification.identification.single_model import identify_general

# what the other modules used to find here
__all__ = ["main", "choose_method", "identify_general", "identify_steps"]


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="identify",
        description="Identify models (FOPDT, SOPDT, two lags in parallel; first order for the "
                    "paper's form) from a recording: a rosbag2 bag directory (MCAP or sqlite3) "
                    "or a CSV. A staircase gives one model per input region, fitted on the "
                    "whole record with the state carried across steps. Prints the models as "
                    "the paper's eq. (2), with fit %, standard errors and a residual test; "
                    "writes them as YAML for `tune`.")
    p.add_argument("recording", help="bag directory (e.g. runs/step_test/bag) or CSV file")
    p.add_argument("--method", choices=("auto", "steps", "general"), default="auto",
                   help="steps: regional models of a staircase; general: one model for any "
                        "input, estimated and validated on sample ranges; auto: steps for a "
                        "staircase-like input (default)")
    p.add_argument("--model", nargs="+", choices=("auto", *STRUCTURES), default=["auto"],
                   help="structure(s) to fit; auto (default): fopdt, sopdt and parallel, the "
                        "best validation fit after a penalty per parameter wins")
    p.add_argument("--sopdt", action="store_true", help="also fit SOPDT (with --model)")
    p.add_argument("--bounds", type=float, nargs="*", default=None, metavar="U",
                   help="region bounds on the input (default: 1 2 for a PT326 recording, none "
                        "otherwise; give none for one region)")
    p.add_argument("--plant", choices=("pt326", "other"), default=None,
                   help="what was recorded (default: pt326 for a bag of the graph's topics, "
                        "other for a CSV); tune checks a pt326 model on the simulated bench, "
                        "any other on the identified model itself")
    _data_options(p)
    p.add_argument("--min-fit", type=float, default=DEFAULT_MIN_FIT,
                   help="warn below this fit %% (default: %(default)s)")
    p.add_argument("--step-threshold", type=float, default=None, metavar="U",
                   help="smallest input change that is a step (default: 2%% of the span)")
    p.add_argument("--figures", metavar="DIR", help="write a figure per region here")
    p.add_argument("-o", "--models-file", dest="models_file", metavar="FILE",
                   help="write the models YAML here")
    return p.parse_args(argv)


def _data_options(p) -> None:
    g = p.add_argument_group("the data")
    g.add_argument("--start", type=float, help="first time to use, s as in the file")
    g.add_argument("--end", type=float, help="last time to use, s as in the file")
    g.add_argument("--decimate", type=int, default=1, metavar="N",
                   help="use every N-th sample (for long records; default: all)")
    g.add_argument("--estimate", metavar="FIRST-LAST",
                   help="general method: estimation samples, 1-based inclusive (default: all)")
    g.add_argument("--validate", metavar="FIRST-LAST",
                   help="general method: validation samples, 1-based inclusive")
    g.add_argument("--time", help="CSV: the time column (header name or number, 1 = first)")
    g.add_argument("--input", help="CSV: the input column (name or number)")
    g.add_argument("--output", dest="output_column", metavar="OUTPUT",
                   help="CSV: the output column (name or number)")
    g.add_argument("--time-unit", choices=tuple(TIME_UNITS), default="s",
                   help="CSV: the time column's unit (default: %(default)s)")
    g.add_argument("--input-unit", help="unit of the input, for messages (default: from the "
                                        "header, V for a bag)")
    g.add_argument("--output-unit", help="unit of the output (default: from the header, degC "
                                         "for a bag)")
    g.add_argument("--input-topic", default=INPUT_TOPIC, help="bag: input topic")
    g.add_argument("--output-topic", default=OUTPUT_TOPIC, help="bag: output topic")


def _check_options(args) -> None:
    if args.bounds is not None and not all(math.isfinite(b) for b in args.bounds):
        raise InputError("--bounds must be finite numbers")
    if not (0 <= args.min_fit <= 100):
        raise InputError("--min-fit must be a percentage 0..100")
    if args.step_threshold is not None and not args.step_threshold > 0:
        raise InputError("--step-threshold must be positive")
    if args.decimate < 1:
        raise InputError("--decimate must be a whole number >= 1")
    if "auto" in args.model and len(args.model) > 1:
        raise InputError("--model auto cannot be combined with other structures")


def _structures(args) -> tuple[str, ...]:
    if "auto" in args.model:
        return ("fo", *CANDIDATES)
    return tuple(dict.fromkeys(args.model + (["sopdt"] if args.sopdt else [])))


def _load(args):
    columns = CsvColumns(args.time, args.input, args.output_column, args.time_unit)
    record = load_recording(args.recording, args.input_topic, args.output_topic, columns)
    record = decimated(window(record, args.start, args.end), args.decimate)
    changes = {"input_unit": args.input_unit, "output_unit": args.output_unit,
               "plant": args.plant}
    record = dataclasses.replace(record, **{k: v for k, v in changes.items() if v is not None})
    check_usable(record)
    return record


def _run_steps(args, record, structures):
    if args.estimate or args.validate:
        raise InputError("--estimate/--validate are for --method general")
    bounds = args.bounds if args.bounds is not None else (
        DEFAULT_BOUNDS if record.plant == "pt326" else ())
    models = identify_steps(record, bounds, structures, args.min_fit, args.step_threshold,
                            progress=print)
    print("\n".join(step_report(models)))
    figures = region_figures(args.figures, record, models) if args.figures else []
    return regions_yaml(record, models), figures


def _run_general(args, record, structures):
    est = parse_sample_range(args.estimate, len(record), "--estimate") if args.estimate else None
    val = parse_sample_range(args.validate, len(record), "--validate") if args.validate else None
    g = identify_general(record, est, val, structures, args.min_fit, progress=print)
    print("\n".join(general_report(g)))
    figures = general_figures(args.figures, record, g) if args.figures else []
    return general_yaml(record, g), figures


def _describe(record, method: str) -> None:
    units = f" ({record.input_unit or 'input units'} -> {record.output_unit or 'output units'})"
    print(f"identify {record.source}: {len(record)} samples, Ts {record.sample_time:g} s, "
          f"t {record.t[0]:g}..{record.t[-1]:g} s, method {method}, plant {record.plant}{units}")
    for note in record.notes:
        print(f"  note: {note}")
    for w in record.warnings:
        print(f"  warning: {w}")


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        _check_options(args)
        record = _load(args)
        method = choose_method(record.u, args.step_threshold) if args.method == "auto" \
            else args.method
        _describe(record, method)
        run = _run_steps if method == "steps" else _run_general
        data, figures = run(args, record, _structures(args))
        if args.models_file:
            path = write_yaml(args.models_file, data, header=(
                f"Models identified by identify from {record.source} ({method} method)\n"
                "Each region: FOPDT K e^(-theta s)/(tau s + 1) (K, tau, theta; s and "
                "output/input units), fit %, every structure fitted, input range and "
                "operating point.\nNext: tune THIS_FILE"))
            print(f"wrote {path}")
        for f in figures:
            print(f"wrote {f}")
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
