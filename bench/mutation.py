"""Mutation testing of the safety and correctness cores with mutmut 3 (``make mutation``).

mutmut 3 names a mutant by its file's path (``src/`` stripped) and has to import the mutated
copy under the same name the tests use; this repository's ROS layout (``pt326_driver/
pt326_driver/bench/interlocks.py``) does not fit that, so the script lays out a workspace in
``build/mutation``: the four packages' Python code flat under ``src/``, only the fast unit
tests of the mutated modules under ``test/`` (no ROS graph, no subprocess), the parameter
files, and a ``setup.cfg`` with the ``[mutmut]`` section. Then it runs ``mutmut run`` there
and writes a summary (score per module, every surviving mutant with its diff) to
``build/mutation/summary.md``. Each run starts afresh; mutmut keeps the results in
``build/mutation/mutants`` until the next run (``--summary-only`` reads them again, also
while a run is going on).

    .venv/bin/python bench/mutation.py                     # every module below
    .venv/bin/python bench/mutation.py interlocks lockstep  # some of them
    .venv/bin/python bench/mutation.py --summary-only       # re-read the last results

Not a CI job: a full run takes hours on a shared 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
WORK = REPO / "build" / "mutation"
PACKAGES = ("pt326_sim", "pt326_driver", "pt326_control", "pt326_identification")

#: module name -> (its file under src/, its fast unit tests: the files named for the module
#: first, then the other unit tests that exercise it)
MODULES = {
    "interlocks": ("pt326_driver/bench/interlocks.py",
                   ["test_interlocks.py", "test_boundaries_interlocks.py",
                    "test_boundaries_trip.py", "test_interlocks_exact.py"]),
    "lockstep": ("pt326_driver/bench/lockstep.py", ["test_lockstep.py"]),
    "calibration": ("pt326_driver/bench/calibration.py",
                    ["test_calibration.py", "test_calibration_exact.py", "test_interlocks.py",
                     "test_interlocks_exact.py"]),
    "usb1208fs_protocol": ("pt326_driver/bench/backends/usb1208fs_protocol.py",
                           ["test_usb1208fs.py", "test_usb1208fs_protocol_exact.py"]),
    "switching_pi": ("pt326_control/controllers/switching_pi.py",
                     ["test_switching_pi.py", "test_boundaries_integrator.py",
                      "test_switching_pi_exact.py", "test_controllers_exact.py"]),
    "positional_pi": ("pt326_control/controllers/positional_pi.py",
                      ["test_switching_pi.py", "test_boundaries_integrator.py",
                       "test_switching_pi_exact.py", "test_controllers_exact.py"]),
    "velocity_pi": ("pt326_control/controllers/velocity_pi.py",
                    ["test_switching_pi.py", "test_switching_pi_exact.py",
                     "test_controllers_exact.py"]),
    "bench_loop": ("pt326_driver/bench/bench_loop.py",
                   ["test_bench_loop.py", "test_bench_loop_exact.py",
                    "test_boundaries_bench_loop.py"]),
    "command_arbiter": ("pt326_driver/bench/command_arbiter.py",
                        ["test_command_arbiter.py", "test_command_arbiter_exact.py",
                         "test_bench_loop_exact.py"]),
    "control_loop": ("pt326_control/control_loop.py",
                     ["test_control_loop.py", "test_control_loop_exact.py"]),
    "process_models": ("pt326_identification/identification/process_models.py",
                       ["test_identification_models.py", "test_process_models_exact.py"]),
    "input_steps": ("pt326_identification/identification/input_steps.py",
                    ["test_boundaries_input_steps.py", "test_identification_models.py"]),
    "step_metrics": ("pt326_control/step_metrics.py",
                     ["test_step_metrics.py", "test_boundaries_step_metrics.py",
                      "test_step_metrics_exact.py"]),
    "fit_calibration": ("pt326_identification/calibration/fit_calibration.py",
                        ["test_fit_calibration.py", "test_identification_calibration.py"]),
}
#: Tests in those files that need a ROS graph, a subprocess or the repository's own layout.
DESELECT = [
    "test_identification_calibration.py::test_the_calibration_node_loads_the_written_file",
    "test_boundaries_trip.py::test_through_the_graph_the_heater_goes_off_at_the_first_sample_"
    "above_the_trip",
    "test_usb1208fs.py::test_backend_from_node_declares_read_only_parameters",
    "test_usb1208fs.py::test_the_graph_closes_the_loop_through_the_emulated_daq_as_with_the_"
    "simulated_backend",
    "test_usb1208fs.py::test_the_driver_on_this_backend_survives_an_unplug_and_resumes_with_"
    "zero_volts_first",
    "test_usb1208fs.py::test_real_hidapi_driver_start_without_a_device_fails_with_the_message",
    "test_usb1208fs.py::test_real_hidapi_driver_main_prints_one_line_not_a_traceback",
    "test_usb1208fs.py::test_udev_rules_cover_hidraw_and_libusb_in_lowercase",  # every case
    "test_usb1208fs.py::test_real_hidapi_without_a_device_lists_nothing_and_fails_clearly",
]
HELPERS = ["conftest.py", "fakes.py", "usb1208fs_emulator.py", "test_faults.py"]


def lay_out(modules: list[str]) -> None:
    """The workspace, afresh (mutmut's cache does not notice a changed module list)."""
    for sub in ("src", "test", "params", "mutants"):
        shutil.rmtree(WORK / sub, ignore_errors=True)
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg / pkg, WORK / "src" / pkg,
                        ignore=shutil.ignore_patterns("__pycache__"))
    tests = sorted({t for m in modules for t in MODULES[m][1]
                    if (REPO / "test" / t).is_file()})
    (WORK / "test").mkdir(parents=True)
    for name in tests + HELPERS:
        if (REPO / "test" / name).is_file():  # a helper or test file not written (yet)
            shutil.copy2(REPO / "test" / name, WORK / "test" / name)
    shutil.copytree(REPO / "params", WORK / "params")
    deselect = [f"--deselect=test/{d}" for d in DESELECT if d.split("::")[0] in tests]

    def lines(values):
        return "".join(f"\n    {v}" for v in values)

    (WORK / "setup.cfg").write_text(
        "# written by bench/mutation.py\n[mutmut]\nsource_paths = src\n"
        f"only_mutate ={lines(f'src/{MODULES[m][0]}' for m in modules)}\n"
        f"pytest_add_cli_args_test_selection ={lines(f'test/{t}' for t in tests)}\n"
        f"pytest_add_cli_args ="
        f"{lines(['-p', 'no:cacheprovider', '-p', 'no:randomly', *deselect])}\n"
        "also_copy =\n    params\n")


def run(children: int) -> int:
    env = dict(os.environ, PT326_HYPOTHESIS_EXAMPLES=os.environ.get(
        "PT326_HYPOTHESIS_EXAMPLES", "40"), ROS_AUTOMATIC_DISCOVERY_RANGE="OFF")
    mutmut = Path(sys.executable).with_name("mutmut")
    return subprocess.call([str(mutmut), "run", "--max-children", str(children)], cwd=WORK,
                           env=env)


def results() -> dict[str, str]:
    """mutant name -> status, from ``mutmut results --all true``."""
    mutmut = Path(sys.executable).with_name("mutmut")
    out = subprocess.run([str(mutmut), "results", "--all", "true"], cwd=WORK,
                         capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        m = re.match(r"\s*([\w.]+__mutmut_\d+): (.+)$", line)
        if m:
            found[m.group(1)] = m.group(2).strip()
    return found


def module_of(mutant: str) -> str:
    for name, (path, _) in MODULES.items():
        if mutant.startswith(path[:-3].replace("/", ".") + "."):
            return name
    return "?"


def summary(modules: list[str]) -> str:
    status = results()
    mutmut = Path(sys.executable).with_name("mutmut")
    lines = [f"# Mutation testing: {datetime.now(UTC):%Y-%m-%d %H:%M} UTC", "",
             "| module | mutants | killed | survived | timeout | no tests | not checked | "
             "score (killed / checked) |", "|---|---|---|---|---|---|---|---|"]
    total = Counter()
    for name in modules:
        c = Counter(s for m, s in status.items() if module_of(m) == name)
        checked = c["killed"] + c["survived"] + c["timeout"]
        score = f"{100 * (c['killed'] + c['timeout']) / checked:.1f} %" if checked else "-"
        lines.append(f"| {name} | {sum(c.values())} | {c['killed']} | {c['survived']} | "
                     f"{c['timeout']} | {c['no tests']} | {c['not checked']} | {score} |")
        total.update(c)
    checked = total["killed"] + total["survived"] + total["timeout"]
    if checked:
        lines += ["", f"Total: {checked} checked, {total['killed'] + total['timeout']} killed "
                      f"({100 * (total['killed'] + total['timeout']) / checked:.1f} %), "
                      f"{total['survived']} survived, {total['not checked']} not checked."]
    untested = sorted({re.sub(r"__mutmut_\d+$", "", m) for m, s in status.items()
                       if s == "no tests" and module_of(m) in modules})
    if untested:
        lines += ["", "Functions no selected test runs (their mutants: \"no tests\"): "
                  + ", ".join(f"`{f}`" for f in untested) + "."]
    lines += ["", "## Surviving mutants", ""]
    for m, s in sorted(status.items()):
        if s != "survived" or module_of(m) not in modules:
            continue
        diff = subprocess.run([str(mutmut), "show", m], cwd=WORK, capture_output=True,
                              text=True).stdout.strip()
        lines += [f"### {m}", "", "```diff", diff, "```", ""]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("modules", nargs="*", default=[],
                   help=f"modules to mutate (default: all of {', '.join(MODULES)})")
    p.add_argument("--children", type=int, default=2, help="mutants tested at once")
    p.add_argument("--summary-only", action="store_true")
    args = p.parse_args(argv)
    modules = args.modules or list(MODULES)
    unknown = [m for m in modules if m not in MODULES]
    if unknown:
        p.error(f"unknown module(s) {', '.join(unknown)}; choose from {', '.join(MODULES)}")
    status = 0
    if not args.summary_only:
        lay_out(modules)
        status = run(args.children)
    text = summary(modules)
    (WORK / "summary.md").write_text(text)
    print(text)
    print(f"wrote {WORK / 'summary.md'}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
