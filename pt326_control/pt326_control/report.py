"""``report BAG [-o DIR]``: the Figs. 7-8 figure and per-step metrics of a recorded run.

Any rosbag2 bag (MCAP or sqlite3) holding a bench's ``temperature`` and ``setpoint`` topics,
at the root or in a namespace: from ``record``, from ``closed_loop_experiment``, or from
``ros2 bag record`` on a ROS 2 install. The analysis is :mod:`.bag_report`, the one the main
job uses for its own report, so both give the same metrics. No ROS needed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pt326_control.bag_report import ReportError, load_run, write_report
from pt326_control.step_metrics import format_table


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="report",
        description="Write the closed-loop figure (closed_loop.png: temperature and "
                    "reference, actuator and active region) and per-step metrics "
                    "(metrics.json, and a table here) from a rosbag2 bag of a bench.")
    p.add_argument("bag", help="the bag directory (MCAP or sqlite3)")
    p.add_argument("-o", "--output-dir", default=None,
                   help="where to write (default: the bag's parent directory, as the main job "
                        "lays out a run); existing figures or metrics are never overwritten")
    p.add_argument("--namespace", default=None,
                   help="the bench's namespace when the bag holds several (e.g. /bench2)")
    p.add_argument("--title", default=None, help="the figure's title")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)
    bag = Path(args.bag)
    if not bag.exists():
        print(f"error: no bag at {bag}", file=sys.stderr)
        return 2
    out = Path(args.output_dir) if args.output_dir else bag.resolve().parent
    clash = [p for p in (out / "closed_loop.png", out / "metrics.json") if p.exists()]
    if clash:
        print(f"error: {clash[0]} exists; give another --output-dir (reports are never "
              "overwritten)", file=sys.stderr)
        return 2
    try:
        run = load_run(bag, args.namespace)
        name = "/".join(bag.resolve().parts[-2:])
        title = args.title or f"Switching PI control of the PT326: {name}"
        report = write_report(run, out, title, extra={
            "bag": str(bag), "namespace": run.namespace or "/",
            "temperature_samples": len(run.temperature.t)})
    except ReportError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"bench {run.namespace or '/'} in {bag}: {report.samples} temperature samples, "
          f"{len(run.setpoint.t)} setpoints")
    print(format_table(report.metrics))
    print(f"wrote: figure {report.figure}, metrics {report.metrics_file}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
