"""Bags written with rosbags read back, in MCAP and sqlite3, message for message."""

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from pt326_driver.bag.bag_io import BagWriter, read_messages, scalar_series


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip(tmp_path, storage):
    bag = tmp_path / "bag"
    w = BagWriter(bag, {"/voltage": "std_msgs/msg/Float64",
                        "/temperature": "sensor_msgs/msg/Temperature"}, storage)
    for k in range(100):
        w.write("/voltage", k * 100_000_000, serialize_message(Float64(data=k * 0.5)))
        msg = Temperature(temperature=30.0 + k)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 100_000_000, 1_000_000_000)
        w.write("/temperature", k * 100_000_000, serialize_message(msg))
    w.close()
    msgs = read_messages(bag)
    assert [m.data for _, m in msgs["/voltage"]] == [k * 0.5 for k in range(100)]
    temp = scalar_series(msgs, "/temperature")
    assert temp.y[-1] == 129.0 and temp.t[10] == pytest.approx(1.0)


def test_a_bag_is_never_overwritten(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / "bag", {"/v": "std_msgs/msg/Float64"})
