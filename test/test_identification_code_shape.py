"""The offline tools stay offline and the package stays readable: fit_calibration, identify
and tune import no rclpy (they run where ROS is not installed), and no function in
pt326_identification has more than 60 lines of body."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pt326_identification" / "pt326_identification"
MAX_BODY_LINES = 60


@pytest.mark.parametrize("tool", ["calibration.fit_calibration", "identification.identify",
                                  "tuning.tune"])
def test_the_offline_tools_import_no_rclpy(tool):
    ros = ("rclpy", "rosidl_runtime_py", "rcl_interfaces")
    code = (f"import sys, pt326_identification.{tool} as m; m._parse(['x']); "
            f"print(sorted(k for k in sys.modules if k.split('.')[0] in {ros}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=PACKAGE.parent)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", done.stdout


def _body_lines(node) -> int:
    body = node.body
    first = body[0]
    if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            and isinstance(first.value.value, str) and len(body) > 1):
        first = body[1]  # the docstring is not body
    return node.end_lineno - first.lineno + 1


def test_no_function_is_longer_than_60_lines():
    long = []
    for path in sorted(PACKAGE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if _body_lines(node) > MAX_BODY_LINES:
                    long.append(f"{path.name}:{node.lineno} {node.name} ({_body_lines(node)})")
    assert not long, long
