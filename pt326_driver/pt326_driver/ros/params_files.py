"""ROS 2 ``--params-file`` YAML, read and written as rcl does, in plain Python (no ROS).

A section applies to a node when its key matches the node: ``/**`` (every node), ``/**/name``
(that node in any namespace: what this project writes, so a file serves every bench),
``name`` and ``/name`` (the root namespace only), ``/ns/name``. As in rcl, the sections apply
in the order their keys first appear in the file, a later one overriding an earlier one; and
a command line's ``-p name:=value`` joins the ``/**`` section, so a file whose ``/**`` section
comes first would override ``-p`` with its ``/**/name`` sections. Keep ``/**`` last
(``params/pt326.yaml`` does; a test checks it).

Some values must agree between nodes (:data:`SHARED`): the driver's and the controller's
sample time and output limits, the driver's trip calibration and the calibration node's.
:func:`shared_value_problems` says where a file makes them disagree, and the tools that start a
graph refuse such a file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from pt326_sim.facts import DAQ_OUTPUT_RANGE, EQ1_COEFFICIENTS, SAMPLE_TIME

#: (what, (node, parameter), (node, parameter), both nodes' default): values two nodes must
#: hold equal.
SHARED = (
    ("sample time", ("driver", "sample_time"), ("switching_pi", "sample_time"), SAMPLE_TIME),
    ("output limits", ("driver", "output_limits"), ("switching_pi", "output_limits"),
     list(DAQ_OUTPUT_RANGE)),
    ("calibration", ("driver", "calibration_coefficients"), ("calibration", "coefficients"),
     list(EQ1_COEFFICIENTS)),
)


class ParamsFileError(ValueError):
    """A file that is not a usable ROS 2 params file; the message says why."""


def read_params_file(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ParamsFileError(f"no parameter file {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ParamsFileError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ParamsFileError(f"{path}: expected a mapping of node names at the top level")
    return data


def _matches(key: str, name: str, namespace: str) -> int | None:
    """Whether ``key`` names the node: how specifically (0 for ``/**``), or None."""
    full = f"{namespace.rstrip('/')}/{name}" if namespace not in ("", "/") else f"/{name}"
    if key in ("/**", "**"):
        return 0
    if key == f"/**/{name}":
        return 1
    if key in (name, full) or (namespace in ("", "/") and key == f"/{name}"):
        return 2
    return None


def node_values(data: dict, name: str, namespace: str = "") -> dict[str, Any]:
    """The parameters a node ``name`` in ``namespace`` takes from the file (nested keys
    flattened with dots, as ROS does: ``sim: {seed: 1}`` -> ``sim.seed``)."""
    out: dict[str, Any] = {}
    for key in [k for k in data if _matches(str(k), name, namespace) is not None]:  # in order
        section = data[key]
        params = section.get("ros__parameters") if isinstance(section, dict) else None
        if isinstance(params, dict):
            out.update(_flatten(params))
    return out


def _flatten(params: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in params.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def shared_value_problems(data: dict, namespace: str = "") -> list[str]:
    """Where the file gives two nodes different values of what they must share (a value the
    file leaves out is the node's default)."""
    problems = []
    for what, (node_a, name_a), (node_b, name_b), default in SHARED:
        a = node_values(data, node_a, namespace).get(name_a, default)
        b = node_values(data, node_b, namespace).get(name_b, default)
        if _as_floats(a) != _as_floats(b):
            problems.append(f"{what}: {node_a}.{name_a} is {a} but {node_b}.{name_b} is {b}; "
                            "make them equal")
    return problems


def _as_floats(v):
    return [float(x) for x in v] if isinstance(v, list) else float(v)


def section(node: str, parameters: dict) -> dict:
    """``{"/**/node": {"ros__parameters": parameters}}``: one node's part of a params file,
    applying in any namespace."""
    return {f"/**/{node}": {"ros__parameters": parameters}}
