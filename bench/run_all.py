"""Run every benchmark and regenerate bench/RESULTS.md.

Runs, one after the other in this process, each script's ``run(quick) -> dict`` (each dict has
a ``markdown`` key): ``control_quality`` (the controllers against the minimum-time bound of
bench/minimum_time_bound.py on the default, the mismatched and an untuned plant),
``graph_speed`` (the graph beside a bare three-node graph on the same executor),
``events_executor_timers``, ``latency``, ``scale``, ``identification``,
``commissioning_accuracy``, ``commissioning_quality``, ``commissioning_unseen`` (the same on
60 units of other family seeds), ``bag_durability`` (the bag's flush
cost over a 30-minute run, the seconds a SIGKILL loses), ``fleet_cost`` (needs chromium). A
benchmark that
fails is reported in its section (with the error) and the others still run. Prints the machine
(CPU model from /proc/cpuinfo, cores, Python, rclpy, RMW) and writes bench/RESULTS.md: the
machine, the date, the command, one section per benchmark with its table, and how long each
took.

    .venv/bin/python bench/run_all.py            # the full runs (about 20 minutes)
    .venv/bin/python bench/run_all.py --quick    # short runs (a few minutes)
    .venv/bin/python bench/run_all.py --only graph_speed identification
    .venv/bin/python bench/run_all.py --only control_quality --update   # replace one section
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C

BENCHMARKS = [
    ("control_quality", "Control quality against the minimum-time bound, three plants"),
    ("graph_speed", "Graph speed: lock-step simulation through DDS vs. a bare graph and the "
     "pure cores"),
    ("events_executor_timers", "EventsExecutor timer ticks (a minimal reproduction)"),
    ("latency", "Real-time latency and sample-period jitter"),
    ("scale", "Scale: N benches in real time at 10 Hz"),
    ("identification", "Identification on the real PT326 record"),
    ("commissioning_accuracy", "Commissioning: identification accuracy on a family of units"),
    ("commissioning_quality", "Commissioning: the goals with the deployed params file"),
    ("commissioning_unseen", "Commissioning: the goals on units nothing was tuned on"),
    ("bag_durability", "Durable bag: flush cost over a long run, what a SIGKILL loses"),
    ("fleet_cost", "The fleet console: 30 benches in real time, 3 browsers"),
]
RESULTS = C.BENCH_DIR / "RESULTS.md"
#: Section titles of earlier versions, so --update replaces them instead of adding a second.
OLD_TITLES = {"control_quality": "Control quality",
              "graph_speed": "Graph speed: lock-step simulation through DDS vs. the pure cores"}


def run_one(name: str, quick: bool) -> dict:
    if not (C.BENCH_DIR / f"{name}.py").is_file():
        return {"skipped": f"bench/{name}.py does not exist (yet)"}
    t0 = time.perf_counter()
    try:
        module = importlib.import_module(name)
        if not callable(getattr(module, "run", None)):
            return {"skipped": f"bench/{name}.py has no run(quick) (yet)"}
        result = module.run(quick)
        if not isinstance(result, dict) or "markdown" not in result:
            raise TypeError(f"{name}.run() must return a dict with a 'markdown' key")
    except Exception as exc:
        traceback.print_exc()
        result = {"error": f"{type(exc).__name__}: {exc}"}
    result["elapsed_s"] = time.perf_counter() - t0
    return result


def render(results: dict, quick: bool, machine: dict, command: str) -> str:
    la = ", ".join(f"{v:.2f}" for v in machine["load_average"])
    lines = ["# Benchmark results", "",
             f"Regenerate with `.venv/bin/python bench/run_all.py` (the full runs; this file was "
             f"written by `{command}`{' — short runs: see each section' if quick else ''}).", "",
             f"- Date: {machine['date']}",
             f"- Machine: {machine['cpu']}, {machine['cores']} cores, Linux {machine['kernel']}",
             f"- Software: Python {machine['python']}, rclpy {machine['rclpy']}, RMW "
             f"{machine['rmw']}",
             f"- Load average when the run started: {la}",
             f"- {C.LOAD_NOTE}",
             "- Every number below comes from this run; figures are medians of repeated runs "
             "where a benchmark repeats, ratios are measured in the same run.", ""]
    for name, title in BENCHMARKS:
        r = results.get(name)
        if r is None:
            continue
        lines.append(f"## {title}")
        lines.append("")
        if "skipped" in r:
            lines.append(f"Not run: {r['skipped']}.")
        elif "error" in r:
            lines.append(f"**Failed**: `{r['error']}` (see the console output of the run).")
        else:
            lines.append(f"Script: `bench/{name}.py`"
                         f"{' (--quick)' if quick else ''}; took {r['elapsed_s']:.0f} s.")
            lines.append("")
            lines.append(r["markdown"])
        lines.append("")
    return "\n".join(lines)


def update(old: str, results: dict, quick: bool, machine: dict, command: str) -> str:
    """``old`` RESULTS.md with the sections of ``results`` replaced (or added, in BENCHMARKS
    order) and a line saying which sections were regenerated, when and by what."""
    fresh = render(results, quick, machine, command)

    def sections(text: str) -> tuple[str, dict[str, str]]:
        head, *parts = text.split("\n## ")
        return head, {p.split("\n", 1)[0]: "## " + p for p in parts}

    head, old_sections = sections(old)
    _, new_sections = sections(fresh)
    la = ", ".join(f"{v:.2f}" for v in machine["load_average"])
    titles = [t for _, t in BENCHMARKS if t in new_sections]
    note = (f"- Sections regenerated on {machine['date']} by `{command}` (load average {la}): "
            + ", ".join(f"*{t}*" for t in titles) + "; the other sections as stated above.")
    head = head.rstrip("\n") + "\n" + note + "\n"
    merged = {**old_sections, **new_sections}
    order = [t for _, t in BENCHMARKS if t in merged] + [t for t in merged
                                                         if t not in dict(BENCHMARKS).values()]
    return "\n".join([head] + [merged[t].rstrip("\n") + "\n" for t in order])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="each benchmark's short run")
    p.add_argument("--only", nargs="+", choices=[n for n, _ in BENCHMARKS], default=None,
                   help="run only these (RESULTS.md then holds only these, unless --update)")
    p.add_argument("--update", action="store_true",
                   help="replace only the sections run in the existing RESULTS.md, keep the rest")
    args = p.parse_args(argv)
    machine = C.machine()
    print(C.machine_line(machine))
    print(f"note: {C.LOAD_NOTE}")
    command = ".venv/bin/python bench/run_all.py" + (" --quick" if args.quick else "") + (
        " --only " + " ".join(args.only) if args.only else "") + (
        " --update" if args.update else "")
    results = {}
    for name, title in BENCHMARKS:
        if args.only and name not in args.only:
            continue
        print(f"\n######## {title} (bench/{name}.py)", flush=True)
        results[name] = r = run_one(name, args.quick)
        if "skipped" in r:
            print(f"skipped: {r['skipped']}")
        elif "error" in r:
            print(f"FAILED: {r['error']}")
        else:
            print(f"({name}: {r['elapsed_s']:.0f} s)")
    if args.update and RESULTS.is_file():
        # a section title may have changed: drop the old title of a benchmark run now
        old = RESULTS.read_text()
        for name, title in OLD_TITLES.items():
            if name in results:
                old = old.replace(f"\n## {title}\n", f"\n## {dict(BENCHMARKS)[name]}\n")
        RESULTS.write_text(update(old, results, args.quick, machine, command))
    else:
        RESULTS.write_text(render(results, args.quick, machine, command))
    print(f"\nwrote {RESULTS}")
    return 1 if any("error" in r for r in results.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
