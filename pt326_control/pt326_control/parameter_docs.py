"""``docs/parameters.md``, generated from the nodes' parameter schemas (one home per fact).

    .venv/bin/python -m pt326_control.parameter_docs           # rewrite docs/parameters.md
    .venv/bin/python -m pt326_control.parameter_docs --check   # exit 1 if it has drifted

``make docs`` runs the first; a test runs the second, so the docs cannot drift from the code.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

#: (node, executable (package), the schemas it declares, in order: "module:attribute", where an
#: attribute ending in "()" is called; and the prefix each is declared under)
NODES = (
    ("driver", "driver (pt326_driver)",
     (("pt326_driver.bench.driver_parameters:PARAMETERS", ""),
      ("pt326_driver.bench.backends.simulated:PARAMETERS", "sim."),
      ("pt326_driver.bench.backends.usb1208fs:PARAMETERS", "usb1208fs."))),
    ("calibration", "calibration (pt326_driver)",
     (("pt326_driver.bench.calibration_node:PARAMETERS", ""),)),
    ("switching_pi", "switching_pi (pt326_control)",
     (("pt326_control.control_loop:node_parameters()", ""),)),
    ("setpoint_profile", "setpoint_profile (pt326_control)",
     (("pt326_control.setpoint_profile_node:PARAMETERS", ""),)),
    ("input_staircase", "input_staircase (pt326_identification)",
     (("pt326_identification.identification.staircase_node:PARAMETERS", ""),)),
    ("console", "console (pt326_control; each instance named console_<pid>_<hex>)",
     (("pt326_control.console.console_parameters:CONSOLE_SCHEMA", ""),)),
)
DOC = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"
HEADER = """# Parameters

Generated from the nodes' parameter schemas by `.venv/bin/python -m pt326_control.parameter_docs`
(`make docs`); a test fails when this page and the code disagree. Every parameter is declared
with this description, its read-only flag and its constraints (`ros2 param describe`), and every
change at run time is validated against the node's whole set: a change that would leave the node
unusable is refused with the reason and nothing changes. `params/pt326.yaml` holds the paper's
bench; keys `/**/<node>` apply in any namespace, and its `/**` section (last in the file) sets
`sample_time` and `output_limits` once for the driver and `switching_pi`. The values two nodes
share (those, and the driver's `calibration_coefficients` with `calibration`'s `coefficients`)
are checked equal by the tools that start a graph. Use floats where the type is double (`1.0`,
not `1`): ROS keeps types.
"""


def _load(target: str):
    module, _, attr = target.partition(":")
    value = getattr(importlib.import_module(module), attr.removesuffix("()"))
    return value() if attr.endswith("()") else value


def render() -> str:
    parts = [HEADER]
    for node, executable, schemas in NODES:
        parts.append(f"## `{node}`: {executable}\n")
        for target, prefix in schemas:
            schema = _load(target)
            if prefix:
                schema = schema.prefixed(prefix)
                parts.append(f"### {schema.title} (`{prefix}*`)\n")
            parts.append(schema.markdown() + "\n")
    return "\n".join(parts)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if docs/parameters.md differs")
    args = p.parse_args(argv)
    text = render()
    if args.check:
        if not DOC.is_file() or DOC.read_text() != text:
            print(f"{DOC} is out of date: run make docs", file=sys.stderr)
            return 1
        return 0
    DOC.parent.mkdir(exist_ok=True)
    DOC.write_text(text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
