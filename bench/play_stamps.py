"""How exactly a recorder on sim time re-records a replay: ``play --clock`` into ``record``.

A short main-job run (lock-step, 16 s, 161 samples) is replayed under ``/replay1`` at a rate,
``--clock``, into the project's recorder on sim time (one in-process graph, the default
executor), several times; for each replay it counts the messages whose bag time differs from
the recorded one and by how many samples at most. DDS and the executors keep no order between
``/clock`` and the data, so a message can be stamped with a neighbouring instant's time on a
busy machine (docs/real_bench.md, ``play``). Prints a Markdown table.

    .venv/bin/python bench/play_stamps.py            # 5 replays at rate 4
    .venv/bin/python bench/play_stamps.py --quick    # 2 replays
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rosbags.highlevel import AnyReader

from pt326_control.experiment import run_closed_loop
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import TYPESTORE
from pt326_driver.bag.play import PlayNode
from pt326_driver.bag.recorder_node import BagRecorderNode
from pt326_driver.bag.replay_topics import BENCH_TOPICS, NEVER
from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers
from pt326_driver.ros.topics import CLOCK

import _common  # noqa: F401 - the repository's packages on sys.path

PARAMS = Path(__file__).resolve().parents[1] / "params" / "pt326.yaml"
SAMPLE_NS = 100_000_000


def _times(bag: Path) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        for conn, t, _ in reader.messages():
            out.setdefault(conn.topic.rsplit("/", 1)[-1], []).append(t)
    return out


def replay_once(bag: Path, out: Path, rate: float) -> tuple[int, int, int, float]:
    """(messages, stamped off, most samples off, wall s) of one replay recorded on sim time."""
    with InProcessGraph(namespace="/replay1") as graph:
        graph.add(BagRecorderNode, out)
        play = graph.add(PlayNode, parameters={"bag": str(bag), "rate": rate, "clock": True,
                                               "start_paused": True}, use_sim_time=False)
        names = [t.name for t in BENCH_TOPICS if t.name not in NEVER]
        wait_for_subscribers(graph, play, {**dict.fromkeys(names, 1), CLOCK.name: 1})
        began = time.monotonic()
        play.resume()
        graph.spin_until(lambda: play.exit_status is not None, timeout=600)
        wall = time.monotonic() - began
    want, got = _times(bag), _times(out)
    total = off = worst = 0
    for name in names:
        for a, b in zip(want.get(name, []), got.get(name, [])):
            total += 1
            if a != b:
                off += 1
                worst = max(worst, abs(a - b) // SAMPLE_NS)
    return total, off, worst, wall


def run(quick: bool = False, rate: float = 4.0) -> dict:
    replays = 2 if quick else 5
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        result = run_closed_loop(tmp / "run", SetpointProfile.from_steps([35.0, 45.0], [8.0]),
                                 params_file=PARAMS)
        rows = [replay_once(result.bag, tmp / f"replay{k}", rate) for k in range(replays)]
    lines = [f"Replays of a 16 s run (161 samples) at rate {rate:g}, `--clock`, recorded on "
             "sim time in one process:", "",
             "| replay | messages | stamped off | most samples off | wall s |",
             "|---|---|---|---|---|"]
    lines += [f"| {k + 1} | {n} | {off} | {worst} | {wall:.2f} |"
              for k, (n, off, worst, wall) in enumerate(rows)]
    return {"rows": rows, "markdown": "\n".join(lines) + "\n"}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--rate", type=float, default=4.0)
    args = p.parse_args()
    print(run(args.quick, args.rate)["markdown"], end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
