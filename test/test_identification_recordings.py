"""Reading recordings (bags and CSV) into sampled u, y; the staircase; refusals in one line."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from pt326_driver.bag.bag_io import BagWriter
from pt326_identification.identification import identify, step_test
from pt326_identification.identification.input_steps import choose_method
from pt326_identification.identification.process_models import FirstOrderModel, simulate
from pt326_identification.identification.recorded_data import load_recording
from pt326_identification.identification.regional_models import identify_regions, identify_steps
from pt326_identification.identification.staircase import Staircase, StaircaseError

TS = 0.1


def write_bag(path, u, y, storage="mcap", answer_delay_ns=0, topics=("temp", "cmd")):
    """A bag as the graph writes it: temperature stamped t_k, its answer at t_k (+ delay)."""
    types = {"/temperature": "sensor_msgs/msg/Temperature",
             "/actuator_command": "std_msgs/msg/Float64"}
    w = BagWriter(path, types, storage)
    for k, (uk, yk) in enumerate(zip(u, y)):
        t = k * 100_000_000
        if "temp" in topics:
            msg = Temperature(temperature=float(yk))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
            w.write("/temperature", t, serialize_message(msg))
        if "cmd" in topics:
            w.write("/actuator_command", t + answer_delay_ns, serialize_message(Float64(data=uk)))
    w.close()


def staircase_data(n=600):
    u = np.repeat([0.0, 1.0, 2.0], n)
    y = np.empty_like(u)
    y[:n] = 29.6
    y[n:2 * n] = simulate(FirstOrderModel(9.5, 6.5, 0.3), u[n:2 * n], TS, 0.0, 29.6)
    y[2 * n:] = simulate(FirstOrderModel(8.0, 15.0, 0.3), u[2 * n:], TS, 1.0, y[2 * n - 1])
    return u, y


@pytest.mark.parametrize("storage,delay_ns", [("mcap", 0), ("sqlite3", 0),
                                              ("mcap", 3_000_000)])  # real time: a few ms late
def test_a_bag_gives_u_held_from_each_sample_and_identifies(tmp_path, storage, delay_ns):
    u, y = staircase_data()
    write_bag(tmp_path / "bag", u, y, storage, delay_ns)
    record = load_recording(tmp_path / "bag")
    assert record.sample_time == pytest.approx(TS)
    assert np.array_equal(record.u, u) and np.array_equal(record.y, y)
    assert choose_method(record) == "steps"
    regions = identify_regions(record)
    assert [r.name for r in regions] == ["I", "II"]
    fopdt = regions[0].fits["fopdt"].model
    assert fopdt.K == pytest.approx(9.5, rel=1e-3) and fopdt.theta == pytest.approx(0.3, abs=0.01)
    assert regions[1].fits["fopdt"].model.tau == pytest.approx(15.0, rel=1e-2)


def test_a_step_held_too_briefly_is_noted_and_a_missing_region_warned(tmp_path):
    u, y = staircase_data(n=150)  # 15 s steps: regions I and II had not settled
    write_bag(tmp_path / "bag", u, y)
    models = identify_steps(load_recording(tmp_path / "bag"), structures=("fopdt",))
    assert any("had not settled" in n for n in models.regions[1].notes)
    assert any("no step in region(s) III" in w for w in models.warnings)


def test_a_csv_is_read_with_or_without_header(tmp_path):
    u, y = staircase_data(n=100)
    t = np.arange(len(u)) * TS
    rows = "\n".join(f"{a},{b},{c}" for a, b, c in zip(t, u, y))
    (tmp_path / "a.csv").write_text("t,u,T\n" + rows)
    (tmp_path / "b.csv").write_text("# no header\n" + rows)
    a, b = load_recording(tmp_path / "a.csv"), load_recording(tmp_path / "b.csv")
    assert a.output_name == "T" and np.array_equal(a.y, b.y) and a.sample_time == b.sample_time


def test_unusable_bags_are_refused_in_one_line(tmp_path, capsys):
    u, y = staircase_data(n=50)
    write_bag(tmp_path / "no_cmd", u, y, topics=("temp",))
    assert identify.main([str(tmp_path / "no_cmd")]) == 2
    assert "no messages on /actuator_command" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert identify.main([str(tmp_path / "empty")]) == 2
    assert "not a rosbag2 bag" in capsys.readouterr().err
    assert identify.main([str(tmp_path / "nothing_here")]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "Traceback" not in err


def test_staircase_levels_durations_and_down_steps():
    s = Staircase.from_levels((0, 1, 2, 3), (60,), down_steps=True)
    assert s.levels == (0, 1, 2, 3, 2, 1, 0) and s.end == 420.0
    assert [s.level_at(t) for t in (0, 59.9, 60, 185, 419, 500)] == [0, 0, 1, 3, 0, 0]
    with pytest.raises(StaircaseError, match="outside the DAQ output range"):
        Staircase.from_levels((0, 5))
    with pytest.raises(StaircaseError, match="durations"):
        Staircase.from_levels((0, 1, 2), (10, 20))


def test_step_test_refuses_bad_options_in_one_line(tmp_path, capsys):
    assert step_test.main(["--output-dir", str(tmp_path), "--levels", "0", "9"]) == 2
    assert "outside the DAQ output range" in capsys.readouterr().err
    assert step_test.main(["--output-dir", str(tmp_path), "--throttle", "5"]) == 2
    assert "--throttle" in capsys.readouterr().err
    (tmp_path / "bag").mkdir()
    assert step_test.main(["--output-dir", str(tmp_path)]) == 2
    assert "exists" in capsys.readouterr().err
