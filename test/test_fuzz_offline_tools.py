"""Fuzzing the offline tools' inputs (Hypothesis): one ``error:`` line and exit 2, never a
traceback.

``fit_calibration`` and ``identify`` are run through their ``main()`` as a user would, on
random CSV text, random bytes and random bags. A run either succeeds (exit 0) or says what
is wrong in one line on stderr and exits 2; the wording of the messages is not checked (the
readers are being rewritten), only that there is exactly one ``error:`` line.
"""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.typesys.stores.ros2_jazzy import (
    builtin_interfaces__msg__Time as Time,
)
from rosbags.typesys.stores.ros2_jazzy import (
    sensor_msgs__msg__Temperature as Temperature,
)
from rosbags.typesys.stores.ros2_jazzy import (
    std_msgs__msg__Float64 as Float64,
)
from rosbags.typesys.stores.ros2_jazzy import (
    std_msgs__msg__Header as Header,
)

from pt326_driver.bag.bag_io import TYPESTORE, BagWriter
from pt326_identification.calibration import fit_calibration as calibration_fit
from pt326_identification.identification import identify

FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
NUMBER = st.one_of(st.floats(-100, 100).map(lambda v: f"{v:.3f}"), st.integers().map(str),
                   st.sampled_from(["nan", "inf", "-inf", "", " ", "1e999", "0x10", "1,5",
                                    "-0", "1e-320"]),
                   st.text(max_size=4))
HEADERS = st.sampled_from(["", "temperature_degC,signal_V\n", "t,u,T\n", "T,V\n",
                           "# comment\n", "time,input,output\n", "a,b,c,d\n"])


def poisoned(rows, where, value):
    """``rows`` with one cell (if ``where`` picks one) replaced by ``value``."""
    if where is None or not rows:
        return rows
    r, c = where[0] % len(rows), where[1] % len(rows[0])
    return [[value if (i, j) == (r, c) else v for j, v in enumerate(row)]
            for i, row in enumerate(rows)]


def csv_text(columns):
    """Messy rows (any cells), or clean numeric ones (a time column counting up, finite
    numbers, now and then one NaN, inf or huge cell)."""
    messy = st.lists(st.lists(NUMBER, min_size=0, max_size=columns + 1).map(",".join),
                     max_size=25)
    clean = st.builds(
        poisoned,
        st.lists(st.lists(st.floats(-10, 100), min_size=columns, max_size=columns),
                 min_size=3, max_size=25),
        st.one_of(st.none(), st.tuples(st.integers(0, 99), st.integers(0, 9))),
        st.sampled_from([math.nan, math.inf, -math.inf, 1e300]))
    numeric = clean.map(lambda rs: [",".join(repr(v) for v in ([0.1 * k] + r[1:]))
                                    for k, r in enumerate(rs)])
    return st.tuples(HEADERS, st.one_of(messy, numeric)).map(
        lambda hr: hr[0] + "\n".join(hr[1]) + "\n")


def one_error_line_or_success(rc, capsys):
    out, err = capsys.readouterr()
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        assert err.startswith("error: ") and err.count("\n") == 1, err
    return out


def run(main, argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse: its usage line and exit 2
        rc = exc.code
        capsys.readouterr()
        assert rc == 2
        return
    one_error_line_or_success(rc, capsys)


@FUZZ
@given(text=csv_text(2))
def test_fit_calibration_on_random_csv(tmp_path_factory, capsys, text):
    path = tmp_path_factory.mktemp("cal") / "table.csv"
    path.write_text(text)
    run(calibration_fit.main, [str(path), "-o", str(path.with_suffix(".yaml"))], capsys)


@FUZZ
@given(data=st.binary(max_size=200))
def test_fit_calibration_on_random_bytes(tmp_path_factory, capsys, data):
    path = tmp_path_factory.mktemp("calb") / "table.csv"
    path.write_bytes(data)
    run(calibration_fit.main, [str(path)], capsys)


@FUZZ
@given(text=csv_text(3), method=st.sampled_from(["auto", "steps", "general"]))
def test_identify_on_random_csv(tmp_path_factory, capsys, text, method):
    path = tmp_path_factory.mktemp("idcsv") / "record.csv"
    path.write_text(text)
    run(identify.main, [str(path), "--method", method], capsys)


@FUZZ
@given(data=st.binary(max_size=200), name=st.sampled_from(["r.csv", "r.mcap", "r.db3"]))
def test_identify_on_random_bytes(tmp_path_factory, capsys, data, name):
    path = tmp_path_factory.mktemp("idbin") / name
    path.write_bytes(data)
    run(identify.main, [str(path)], capsys)


SAMPLE = st.one_of(st.floats(-1.0, 5.0), st.floats(allow_nan=True, allow_infinity=True))


def temperature_cdr(t_s, value):
    stamp = Time(sec=int(t_s), nanosec=int((t_s % 1) * 1e9))
    msg = Temperature(header=Header(stamp=stamp, frame_id="x"), temperature=value, variance=0.0)
    return TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/Temperature")


@FUZZ
@given(inputs=st.lists(SAMPLE, max_size=40), outputs=st.lists(SAMPLE, max_size=40),
       stamps=st.sampled_from(["regular", "reversed", "same"]))
def test_identify_on_random_bags(tmp_path_factory, capsys, inputs, outputs, stamps):
    bag = tmp_path_factory.mktemp("idbag") / "bag"
    writer = BagWriter(bag, {"/actuator_command": "std_msgs/msg/Float64",
                             "/temperature": "sensor_msgs/msg/Temperature"}, flush_period=0)
    for k, (u, y) in enumerate(zip(inputs, outputs)):
        t = {"regular": k, "reversed": len(inputs) - k, "same": 1}[stamps] * 0.1 + 1.0
        writer.write("/actuator_command", int(t * 1e9),
                     TYPESTORE.serialize_cdr(Float64(data=u), "std_msgs/msg/Float64"))
        y_value = y * 10 + 30 if math.isfinite(y) else y
        writer.write("/temperature", int(t * 1e9), temperature_cdr(t, y_value))
    writer.close()
    run(identify.main, [str(bag)], capsys)


@pytest.mark.parametrize("name", ["metadata.yaml"])
def test_identify_on_a_bag_with_junk_metadata(tmp_path, capsys, name):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / name).write_text("rosbag2_bagfile_information: [1, 2\n")
    run(identify.main, [str(bag)], capsys)


def test_identify_on_a_csv_whose_header_names_other_columns(tmp_path, capsys):
    """Found by the fuzzing above on the old reader (an IndexError: header columns indexed
    without checking the rows' width); the rewritten reader refuses it in one line."""
    path = tmp_path / "record.csv"
    path.write_text("temperature_degC,signal_V\n"
                    + "".join(f"{0.1 * k},0.0,0.0\n" for k in range(12)))
    one_error_line_or_success(identify.main([str(path)]), capsys)
