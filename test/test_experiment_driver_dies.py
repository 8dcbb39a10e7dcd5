"""closed_loop_experiment when its driver dies mid-run (a callback of it raises, as an
unexpected error from a DAQ library would): the whole in-process bench stops, the driver's
0 V first, with one line saying why; no traceback, the bag up to then readable."""

import pytest

from pt326_control.experiment import Bench, DriverDied, run_closed_loop
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import read_messages
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_sim.plant import PT326Plant


class DyingBackend(SimulatedBackend):
    """The simulated bench, whose input read fails with an error no backend expects after
    ``after`` reads; every output write kept."""

    def __init__(self, after: int) -> None:
        super().__init__(PT326Plant(seed=0))
        self.after, self.reads, self.writes = after, 0, []

    def read_input(self):
        self.reads += 1
        if self.reads > self.after:
            raise RuntimeError("ADC went away")
        return super().read_input()

    def write_output(self, volts):
        self.writes.append(volts)
        super().write_output(volts)


def test_a_driver_that_dies_stops_the_whole_bench_with_one_line_and_0_v(tmp_path):
    backend = DyingBackend(after=200)
    profile = SetpointProfile.from_steps([45.0], [60.0])
    with pytest.raises(DriverDied) as died:
        run_closed_loop(tmp_path, profile, bench=Bench(backend_object=backend))
    assert str(died.value) == ("the driver failed (RuntimeError: ADC went away): stopping the "
                               "whole bench, the driver's stop first (0 V)")
    assert max(backend.writes) > 1.0 and backend.writes[-1] == 0.0
    applied = read_messages(tmp_path / "bag", ["/applied_command"])["/applied_command"]
    assert len(applied) >= 150


def test_an_error_of_another_node_is_not_called_the_drivers(tmp_path, monkeypatch):
    from pt326_control import controller_node

    def broken(self, msg):
        raise RuntimeError("controller bug")
    monkeypatch.setattr(controller_node.ControllerNode, "_on_temperature", broken,
                        raising=True)
    with pytest.raises(RuntimeError, match="controller bug"):
        run_closed_loop(tmp_path, SetpointProfile.from_steps([45.0], [5.0]))
