"""record's progress: a line a second on a terminal, every 10 s otherwise (a launch screen, a
log file), so it does not bury the nodes' lines."""

import subprocess
import sys
from pathlib import Path

from pt326_driver.bag.progress_line import progress_period


def test_a_line_a_second_only_on_a_terminal():
    assert progress_period(True) == 1.0 and progress_period(False) == 10.0


def test_a_bad_progress_period_is_one_error_line():
    exe = Path(sys.executable).with_name("record")
    out = subprocess.run([str(exe), "--progress", "0"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and out.stderr == "error: --progress must be 0.1..3600 s, got 0.0\n"
