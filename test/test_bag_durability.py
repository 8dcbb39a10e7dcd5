"""A bag that survives SIGKILL, and ``repair`` for bags that did not (no ROS graph here).

"Killed" below means: the bag directory copied as it is on disk while the writer is still
open (nothing of the writer's memory reaches the copy), or a file cut at some byte.
"""

import os
import shutil
import struct
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Float64 as Float64

from pt326_driver.bag import repair as bag_repair
from pt326_driver.bag.bag_io import TYPESTORE, BagWriter, read_messages

TOPICS = {"/voltage": "std_msgs/msg/Float64", "/temperature": "sensor_msgs/msg/Temperature"}


def cdr(value):
    return TYPESTORE.serialize_cdr(Float64(data=float(value)), "std_msgs/msg/Float64")


def as_killed(bag, where):
    shutil.copytree(bag, where)
    return where


def values(bag):
    return [m.data for _, m in read_messages(bag).get("/voltage", [])]


def test_the_bag_opens_from_its_first_moment_and_after_every_flush(tmp_path):
    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0)
    assert values(as_killed(writer.path, tmp_path / "k0")) == []
    for k in range(300):
        writer.write("/voltage", 1_000 + k, cdr(k))
        if k % 100 == 99:
            writer.flush()
            assert values(as_killed(writer.path, tmp_path / f"k{k}")) == list(range(k + 1))
    writer.close()
    assert values(writer.path) == list(range(300))


def test_after_every_flush_the_file_is_whole_and_indexed_for_the_mcap_library_too(tmp_path):
    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0)
    for flush in range(4):
        for k in range(25 * flush, 25 * flush + 25):
            writer.write("/voltage", 1_000 + k, cdr(k))
        writer.flush()
        with open(mcap_of(writer.path), "rb") as stream:
            reader = make_reader(stream, validate_crcs=True)  # footer, summary and chunk CRCs
            summary = reader.get_summary()
            assert len(summary.chunk_indexes) == flush + 1  # a chunk per flush, indexed
            assert summary.statistics.message_count == 25 * flush + 25
            assert sorted(summary.channels[c].topic for c in summary.channels) == sorted(TOPICS)
            got = [m.log_time - 1_000 for _, _, m in reader.iter_messages()]
            assert got == list(range(25 * flush + 25))
    writer.close()


def test_between_flushes_the_file_holds_exactly_what_the_last_flush_took(tmp_path):
    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0)
    for k in range(150):
        writer.write("/voltage", 1_000 + k, cdr(k))
        if k == 99:
            writer.flush()
    # killed now: the 50 messages since the flush were in the writer's memory only
    assert values(as_killed(writer.path, tmp_path / "k")) == list(range(100))
    assert "message_count: 100" in (tmp_path / "k" / "metadata.yaml").read_text()
    writer.close()
    assert values(writer.path) == list(range(150))


def test_once_the_flush_thread_has_flushed_every_message_written_before_is_on_disk(tmp_path):
    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0.05)
    try:
        for round_ in range(3):
            for k in range(50 * round_, 50 * round_ + 50):
                writer.write("/voltage", 1_000 + k, cdr(k))
            # a flush counted after the writes returned took the lock after them: it has them
            seen = writer.flushes
            deadline = time.monotonic() + 30.0  # a bounded wait for the flush thread
            while writer.flushes == seen:
                assert time.monotonic() < deadline, "the flush thread did not flush"
                time.sleep(0.01)
            copy = as_killed(writer.path, tmp_path / f"c{round_}")
            assert values(copy) == list(range(50 * round_ + 50))
    finally:
        writer.close()


def test_message_objects_and_out_of_order_stamps_are_written_too(tmp_path):
    from std_msgs.msg import Float64 as RosFloat64  # what a subscription without raw=True gives

    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0)
    writer.write("/voltage", 2_000, RosFloat64(data=2.0))
    writer.write("/voltage", 1_000, cdr(1.0))  # the clock went back: still readable
    writer.flush()
    assert sorted(values(as_killed(writer.path, tmp_path / "k"))) == [1.0, 2.0]
    writer.close()


def test_metadata_is_replaced_atomically_and_counts_what_the_file_holds(tmp_path):
    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0)
    writer.write("/voltage", 5, cdr(1.0))
    writer.flush()
    text = (writer.path / "metadata.yaml").read_text()
    assert "message_count: 1" in text and not list(writer.path.glob("*.tmp"))
    writer.close()


def mcap_of(bag):
    (mcap,) = bag.glob("*.mcap")
    return mcap


def cut_bag(tmp_path, where):
    """A bag of 3 flushes of 100 messages, its metadata.yaml gone and its file cut at
    ``where`` (0..1) of the bytes the last flush wrote: a SIGKILL inside that write.
    Returns the bag."""
    writer = BagWriter(tmp_path / "bag", TOPICS, flush_period=0)
    for k in range(300):
        writer.write("/voltage", 1_000 + k, cdr(k))
        if k % 100 == 99:
            before = mcap_of(writer.path).stat().st_size
            writer.flush()
    writer.close()
    mcap = mcap_of(writer.path)
    size = mcap.stat().st_size
    os.truncate(mcap, before + int(where * (size - before - 1)))
    (writer.path / "metadata.yaml").unlink()
    return writer.path


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.floats(min_value=0.0, max_value=1.0))
def test_repair_salvages_every_whole_chunk_of_a_cut_file(tmp_path_factory, where):
    bag = cut_bag(tmp_path_factory.mktemp("cut"), where)
    assert bag_repair.main([str(bag)]) == 0
    got = values(bag)
    assert got == list(range(len(got)))  # a prefix, nothing made up, nothing out of order
    assert len(got) >= 200  # everything flushed before the write that was cut
    assert (bag / "metadata.yaml").exists() and list(bag.glob("*.damaged"))


def test_repair_says_what_it_found_in_a_file_cut_inside_its_last_chunk(tmp_path, capsys):
    bag = cut_bag(tmp_path, 0.5)  # half of the last flush's chunk, no summary, no footer
    assert bag_repair.main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert "salvaged 200 messages on 2 channels" in out and "record cut off" in out
    assert "the original is kept as bag.mcap.damaged" in out
    assert "200 messages on 2 topics" in out  # the rebuilt metadata.yaml
    assert values(bag) == list(range(200))


def test_repair_salvages_a_prefix_of_a_file_cut_anywhere(tmp_path):
    for k, fraction in enumerate((0.1, 0.3, 0.5, 0.7, 0.9)):
        writer = BagWriter(tmp_path / f"bag{k}", TOPICS, flush_period=0)
        for i in range(500):
            writer.write("/voltage", 1_000 + i, cdr(i))
            if i % 50 == 49:
                writer.flush()
        writer.close()
        mcap = mcap_of(writer.path)
        os.truncate(mcap, int(fraction * mcap.stat().st_size))
        assert bag_repair.main([str(writer.path)]) == 0
        got = values(writer.path)
        assert got == list(range(len(got))) and len(got) >= int(fraction * 500) - 100


def test_repair_rebuilds_the_metadata_of_a_bag_from_another_tool(tmp_path, capsys):
    bag = tmp_path / "other"
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conn = writer.add_connection("/voltage", "std_msgs/msg/Float64", typestore=TYPESTORE)
    for k in range(20):
        writer.write(conn, 1_000_000_000 + k * 100_000_000, cdr(k))
    writer.close()
    (bag / "metadata.yaml").unlink()
    assert bag_repair.main([str(bag)]) == 0
    assert values(bag) == list(range(20))
    assert "20 messages on 1 topics, 1.900 s" in capsys.readouterr().out
    assert bag_repair.main([str(bag)]) == 0  # now fine: left alone
    assert "opens as it is" in capsys.readouterr().out


def test_repair_salvages_an_mcap_left_without_its_footer_by_another_tool(tmp_path):
    bag = tmp_path / "aborted"
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conn = writer.add_connection("/voltage", "std_msgs/msg/Float64", typestore=TYPESTORE)
    for k in range(60_000):  # rosbags writes a chunk per MiB: about two, then a partial one
        writer.write(conn, 1_000 + k, cdr(k))
    writer.storage.abort()  # killed: no last chunk, no summary, no footer, no metadata.yaml
    assert bag_repair.main([str(bag)]) == 0
    got = values(bag)
    assert len(got) > 20_000 and got == list(range(len(got)))


def file_of(name, data=b""):
    def make(p):
        (p / name).write_bytes(data)
        return p / name
    return make


def two_mcaps(p):
    file_of("a.mcap")(p)
    file_of("b.mcap")(p)
    return p


@pytest.mark.parametrize("make, expected", [
    (lambda p: p / "missing", "does not exist"),
    (file_of("x.db3"), "not an .mcap file"),
    (two_mcaps, "expected one"),
    (file_of("j.mcap", b"junk" * 10), "not an MCAP file"),
    (file_of("e.mcap"), "not an MCAP file"),
])
def test_repair_refuses_what_it_cannot_repair_in_one_line(tmp_path, capsys, make, expected):
    assert bag_repair.main([str(make(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and expected in err and err.count("\n") == 1


HEADER = (b"\x89MCAP0\r\n" + struct.pack("<BQ", 1, 12) + struct.pack("<I", 4) + b"ros2"
          + struct.pack("<I", 0))


@settings(max_examples=60, deadline=None)
@given(blob=st.binary(max_size=400), keep_header=st.booleans())
def test_salvage_of_random_bytes_never_crashes(tmp_path_factory, blob, keep_header):
    path = tmp_path_factory.mktemp("fuzz") / "f.mcap"
    path.write_bytes((HEADER if keep_header else b"") + blob)
    try:
        found = bag_repair.salvage(path)
    except bag_repair.RepairError:
        assert not keep_header
        return
    assert found.stopped_at <= path.stat().st_size
    assert all(m.channel_id in found.channels for m in found.messages)
