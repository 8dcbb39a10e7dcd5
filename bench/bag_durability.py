"""What the durable bag costs per flush, and how much a SIGKILL loses in wall-clock time.

The bag's promise is stated in terms its writer controls (``BagWriter``: once a flush has
returned, every message written before it is in a file that opens unrepaired; tested in
test_bag_durability.py and test_sigkill.py). This script measures the two figures that
depend on the machine instead:

1. **Flush cost over a long run.** A 30-minute bench run (``--quick``: 5 minutes) written
   without waiting: the graph's topics at 10 Hz (``/diagnostics`` at 1 Hz, 400-byte
   messages; the others as their CDR sizes), a flush every ``FLUSH_PERIOD`` (0.5 s of run
   time: 31 messages a flush), timed one by one. Three ways to have a whole, indexed MCAP
   file after every flush, all writing the records with the ``mcap`` library:

   * **in place** (what ``durable_mcap.py`` does): the new chunk and a finished summary,
     footer and magic in one ``pwrite`` over the previous summary;
   * **copy and rename**: the data section so far copied into a new file with the
     finished summary appended, moved over the bag file (``os.replace``);
   * **a file per flush**: each flush's messages finished as their own MCAP file (what a
     rosbag2 bag split per flush would be).

   Per flush: the median and the largest time in the flush's last minute of the run (ms),
   the bytes written, and for "in place" the time ``BagWriter.flush`` holds the writer's lock
   (with ``metadata.yaml``). The loop's period is 100 ms; a flush runs on the bag's own thread.

2. **What a SIGKILL loses, in seconds.** The recorder in a process of its own (as
   test_sigkill.py starts it), sent Float64 samples at 50 Hz over DDS (this machine only, a
   domain of its own), killed with SIGKILL 2 s after its bag first holds 25 samples; a witness
   node in that process writes the wall time of every sample it receives to stdout. Figure:
   the wall time from the last sample the bag holds to the last one the process received
   (the flush period is 0.5 s: about 0.5 s expected, more on a loaded machine). Repeated
   (``--quick``: once); median and largest.

    .venv/bin/python bench/bag_durability.py            # 30 min of bag, 3 kills
    .venv/bin/python bench/bag_durability.py --quick    # 5 min of bag, 1 kill
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pt326_driver.bag.bag_io import FLUSH_PERIOD, GRAPH_TOPICS, BagWriter
from pt326_driver.bag.durable_mcap import DurableMcapWriter

import _common as C

RATE_HZ = 10.0
#: CDR sizes of one message per topic (Float64: 12 bytes, Temperature with a frame id ...)
SIZES = {"voltage": 12, "temperature": 48, "setpoint": 12, "actuator_command": 12,
         "applied_command": 12, "active_region": 5, "/diagnostics": 400}


def _messages_per_flush() -> list[tuple[str, int]]:
    """(topic, size) of the messages of one flush period: 10 Hz, diagnostics 1 Hz."""
    per = round(RATE_HZ * FLUSH_PERIOD)
    out = [(t, s) for _ in range(per) for t, s in SIZES.items() if t != "/diagnostics"]
    return out + [("/diagnostics", SIZES["/diagnostics"])]


# ---- three ways to a whole file after every flush ----------------------------------------
class InPlace:
    """What the bag does: DurableMcapWriter (a pwrite of chunk + finished summary)."""

    name = "in place (durable_mcap.py)"

    def __init__(self, where: Path) -> None:
        self.file = DurableMcapWriter(where / "bag.mcap")
        self.channels = _register(self.file.add_schema, self.file.add_channel)

    def write(self, topic, t, data):
        self.file.write(self.channels[topic], t, data)

    def flush(self) -> int:
        data_end = self.file._data.at  # where this flush's pwrite starts
        self.file.flush()
        return os.fstat(self.file._fd).st_size - data_end

    def close(self):
        self.file.close()


class CopyAndRename(InPlace):
    """The data section copied into a new file with the finished summary, then renamed."""

    name = "copy and rename"

    def __init__(self, where: Path) -> None:
        super().__init__(where)
        self.bag = where / "bag_copy.mcap"

    def flush(self) -> int:
        self.file.flush()  # data + summary in the working file (the summary is then copied)
        tmp = self.bag.with_suffix(".tmp")
        shutil.copyfile(self.file.path, tmp)
        os.replace(tmp, self.bag)
        return self.bag.stat().st_size


class FilePerFlush:
    """Each flush's messages finished as an MCAP file of their own."""

    name = "a file per flush"

    def __init__(self, where: Path) -> None:
        self.where, self.n = where, 0
        self._open()

    def _open(self):
        self.file = DurableMcapWriter(self.where / f"bag_{self.n}.mcap")
        self.channels = _register(self.file.add_schema, self.file.add_channel)

    def write(self, topic, t, data):
        self.file.write(self.channels[topic], t, data)

    def flush(self) -> int:
        self.file.close()
        size = self.file.path.stat().st_size
        self.n += 1
        self._open()
        return size

    def close(self):
        self.file.close()


def _register(add_schema, add_channel) -> dict[str, int]:
    from pt326_driver.bag.bag_io import _schema

    schemas, channels = {}, {}
    for topic, msgtype in GRAPH_TOPICS.items():
        msgdef, encoding, _ = _schema(msgtype)
        if msgtype not in schemas:
            schemas[msgtype] = add_schema(msgtype, encoding, msgdef)
        channels[topic] = add_channel(schemas[msgtype], topic, "cdr",
                                      {"offered_qos_profiles": "[]"})
    return channels


def flush_costs(minutes: float) -> list[dict]:
    flushes = int(minutes * 60 / FLUSH_PERIOD)
    batch = [(t, os.urandom(s)) for t, s in _messages_per_flush()]
    last_minute = int(60 / FLUSH_PERIOD)
    rows = []
    for way in (InPlace, CopyAndRename, FilePerFlush):
        with tempfile.TemporaryDirectory() as d:
            w = way(Path(d))
            times, sizes, t = [], [], 0
            for _ in range(flushes):
                for topic, data in batch:
                    w.write(topic, t, data)
                    t += 1_000_000
                t0 = time.perf_counter()
                sizes.append(w.flush())
                times.append(time.perf_counter() - t0)
            w.close()
        tail = times[-last_minute:]
        rows.append({"way": way.name, "first_ms": 1e3 * C.median(times[:last_minute]),
                     "last_ms": 1e3 * C.median(tail), "last_max_ms": 1e3 * max(tail),
                     "bytes_first": sizes[0], "bytes_last": sizes[-1]})
        print(f"   {way.name}: median {rows[-1]['first_ms']:.3f} ms a flush in the first "
              f"minute, {rows[-1]['last_ms']:.3f} ms (max {rows[-1]['last_max_ms']:.3f}) in "
              f"the last; {sizes[-1]} bytes written by the last flush", flush=True)
    return rows


def bag_writer_lock_ms(minutes: float) -> tuple[float, float]:
    """BagWriter.flush (chunk, summary, metadata.yaml) at the end of a run of ``minutes``:
    the median and largest time of the last minute's flushes, ms."""
    flushes = int(minutes * 60 / FLUSH_PERIOD)
    batch = [(t if t.startswith("/") else "/" + t, os.urandom(s))
             for t, s in _messages_per_flush()]
    topics = {(t if t.startswith("/") else "/" + t): m for t, m in GRAPH_TOPICS.items()}
    times = []
    with tempfile.TemporaryDirectory() as d:
        bag = BagWriter(Path(d) / "bag", topics, flush_period=0)
        t = 0
        for _ in range(flushes):
            for topic, data in batch:
                bag.write(topic, t, data)
                t += 1_000_000
            t0 = time.perf_counter()
            bag.flush()
            times.append(time.perf_counter() - t0)
        bag.close()
    tail = times[-int(60 / FLUSH_PERIOD):]
    return 1e3 * C.median(tail), 1e3 * max(tail)


# ---- a SIGKILL, in wall-clock seconds --------------------------------------------------------
RECORDER = """
import os, sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64
from pt326_driver.ros.node_tools import SAMPLE_QOS
from pt326_driver.bag.recorder_node import BagRecorderNode
rclpy.init()
executor = SingleThreadedExecutor()
executor.add_node(BagRecorderNode(sys.argv[1], {"voltage": "std_msgs/msg/Float64"}))
witness = rclpy.create_node("witness")
witness.create_subscription(Float64, "voltage",
                            lambda m: os.write(1, f"{time.time_ns()}\\n".encode()), SAMPLE_QOS)
executor.add_node(witness)
executor.spin()
"""
SEND_HZ = 50.0


def _on_disk(bag: Path) -> int:
    from pt326_driver.bag.bag_io import read_messages

    if not (bag / "metadata.yaml").exists():
        return 0
    try:
        return len(read_messages(bag).get("/voltage", []))
    except Exception:  # read during a flush: look again
        return 0


def sigkill_loss_s() -> float:
    """Seconds from the last sample in the bag to the last one the killed recorder got."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from pt326_driver.bag.bag_io import read_messages
    from pt326_driver.ros.node_tools import SAMPLE_QOS

    domain_id = random.randint(1, 101)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    with tempfile.TemporaryDirectory() as d:
        bag = Path(d) / "bag"
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        proc = subprocess.Popen([sys.executable, "-c", RECORDER, str(bag)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        node = Node("sender", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pub = node.create_publisher(Float64, "voltage", SAMPLE_QOS)
        sent, next_at = 0, time.monotonic()

        def send_until(condition, timeout):
            nonlocal sent, next_at
            deadline = time.monotonic() + timeout
            while not condition():
                if time.monotonic() > deadline:
                    raise TimeoutError("the recorder did not keep up")
                pub.publish(Float64(data=float(sent)))
                sent += 1
                next_at += 1 / SEND_HZ
                time.sleep(max(0.0, next_at - time.monotonic()))

        try:
            deadline = time.monotonic() + 30
            while pub.get_subscription_count() < 2 or not (bag / "metadata.yaml").exists():
                if time.monotonic() > deadline:
                    raise TimeoutError("the recorder did not connect")
                time.sleep(0.02)
            next_at = time.monotonic()
            send_until(lambda: _on_disk(bag) >= 25, 30)
            more = sent + int(2 * SEND_HZ)
            send_until(lambda: sent >= more, 30)
            proc.send_signal(signal.SIGKILL)
            received = [int(line) * 1e-9 for line in proc.stdout.read().split()]
            proc.wait(timeout=10)
            messages = read_messages(bag)["/voltage"]
        finally:
            if proc.poll() is None:
                proc.kill()
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    return received[-1] - messages[-1][0] * 1e-9


def run(quick: bool = False) -> dict:
    C.print_header("durable bag: flush cost and SIGKILL loss", quick)
    minutes = 5.0 if quick else 30.0
    kills = 1 if quick else 3
    print(f"-- flush cost over {minutes:.0f} min of bag ({len(_messages_per_flush())} messages "
          f"a flush, a flush every {FLUSH_PERIOD} s of run time)", flush=True)
    rows = flush_costs(minutes)
    lock_median, lock_max = bag_writer_lock_ms(minutes)
    print(f"   BagWriter.flush (with metadata.yaml) in the last minute: median "
          f"{lock_median:.3f} ms, max {lock_max:.3f} ms", flush=True)
    print(f"-- SIGKILL loss, {kills} kill(s)", flush=True)
    losses = []
    for k in range(kills):
        losses.append(sigkill_loss_s())
        print(f"   kill {k + 1}: {losses[-1]:.3f} s of received samples not in the bag",
              flush=True)
    table = C.md_table(
        ["way to a whole file per flush", "first minute: ms a flush (median)",
         f"minute {minutes:.0f}: ms a flush (median)", f"minute {minutes:.0f}: max ms",
         "bytes of the first flush", "bytes of the last flush"],
        [[r["way"], r["first_ms"], r["last_ms"], r["last_max_ms"], r["bytes_first"],
          r["bytes_last"]] for r in rows])
    md = "\n".join([
        f"{minutes:.0f} minutes of the graph's topics at 10 Hz (diagnostics 1 Hz), a flush every "
        f"{FLUSH_PERIOD} s of run time ({len(_messages_per_flush())} messages), written without "
        "waiting; each flush timed. \"bytes\": written by that flush (for a file per flush: the "
        "flush's file).", "", table, "",
        f"`BagWriter.flush` (in place, with `metadata.yaml`), the lock it holds, in minute "
        f"{minutes:.0f}: median {lock_median:.3f} ms, max {lock_max:.3f} ms (the loop's period: "
        "100 ms; the flush runs on the bag's own thread).", "",
        f"SIGKILL, recorder in its own process, 50 Hz samples over DDS: {kills} kill(s); "
        f"received but not in the bag: median {C.median(losses):.3f} s, max "
        f"{max(losses):.3f} s (flush period {FLUSH_PERIOD} s)."])
    return {"markdown": md, "flush": rows, "lock_ms": [lock_median, lock_max],
            "sigkill_loss_s": losses}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="5 minutes of bag, one kill")
    args = p.parse_args(argv)
    print(run(args.quick)["markdown"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
