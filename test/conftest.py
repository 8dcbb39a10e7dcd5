"""Shared test set-up: the repo's paths, and DDS kept on this machine."""

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params"
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
# the packages are installed (editable) in the venv; this makes a bare checkout work too
for pkg in ("pt326_sim", "pt326_driver", "pt326_control", "pt326_identification"):
    path = str(REPO / pkg)
    if path not in sys.path:
        sys.path.insert(0, path)


@pytest.fixture
def table1():
    import numpy as np

    data = np.loadtxt(PARAMS / "calibration_table1.csv", delimiter=",", comments="#",
                      skiprows=2)
    return data[:, 1], data[:, 0]  # V, T

# Hypothesis: the same examples on every run (CI must not find a new case by chance and fail
# a submission for it); HYPOTHESIS_PROFILE=explore draws new ones, for a fuzzing session.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile("repeatable", derandomize=True)
_hypothesis_settings.register_profile("explore", derandomize=False)
_hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))
