"""A soak of the fleet console: does every sample of every bench reach it, and does its memory
stay flat?

The lab of bench/fleet_cost.py (N real-time simulated benches at 10 Hz in P worker processes,
the ``console`` in its own, V headless Chromiums on the fleet page), for ``--minutes``. The
workers take no sample before every bench's temperature has the console as a subscriber, and
at the end stop their drivers (no further sample) and print each driver's sample counter and
the stamps of the temperatures published. The console's hub is asked (``GET /api/rows``; its
rows are numbered without gaps) for each bench's first row once all are live, and its newest
at the end: received = newest seq - first seq + 1; expected = the published samples from the
first row's stamp on (DDS discovery may match the console's reader a few seconds after the
publisher saw it: the samples before its first are not the console's to lose); lost =
expected - received. The drivers' counters say how many samples were taken at all.
The console's RSS (/proc) is read every ``--every`` seconds.

    .venv/bin/python bench/fleet_soak.py [--minutes 30] [--benches 30] [--processes 2]
                                         [--viewers 3] [--every 60] [--write]

``--write`` keeps the figures in bench/fleet_soak.md, with the command; bench/fleet_cost.py's
section of bench/RESULTS.md includes them.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from console_cost import cpu_seconds, free_port, rss_mb
from fleet_cost import load_average, wait_for_lab

import _common as C

sys.path.insert(0, str(C.REPO / "test"))
FLEET_COST = C.BENCH_DIR / "fleet_cost.py"
SOAK_MD = C.BENCH_DIR / "fleet_soak.md"


def rows(url: str, bench: str, after: int = 0) -> tuple[list[list], int]:
    """The console's ready rows of ``bench`` after row ``after`` ([t, T, ...]) and the newest
    row's seq."""
    with urllib.request.urlopen(f"{url}api/rows?bench={bench}&after={after}", timeout=30) as r:
        answer = json.loads(r.read())
    return answer["rows"], int(answer["seq"])


def first_row(url: str, bench: str) -> tuple[int, float]:
    """(seq, stamp) of the first row the console's hub has of ``bench``."""
    got, newest = rows(url, bench)
    return newest - len(got) + 1, float(got[0][0])


def newest_seq(url: str, bench: str, near: int) -> int:
    """The seq of the console's newest row of ``bench`` (asking for few rows: after ``near``)."""
    for after in (max(0, near - 50), 0):
        got, newest = rows(url, bench, after)
        if got:
            return newest
    return 0


def soak(benches: int, processes: int, viewers: int, minutes: float, every: float) -> dict:
    from cdp_browser import CHROMIUM, HeadlessChromium

    if viewers and CHROMIUM is None:
        raise SystemExit("error: the viewers are headless chromium: apt-get install chromium")
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(102, 200)),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    names = [f"/bench{k + 1}" for k in range(benches)]
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    seconds = 60.0 * minutes
    procs, workers, pages, memory = [], [], [], []
    counts: dict[str, int] = {}
    stamps: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        try:
            for p in range(processes):
                worker = subprocess.Popen([sys.executable, str(FLEET_COST), "--lab-worker",
                                           ",".join(names[p::processes]), str(seconds),
                                           "--soak"], env=env, stdout=subprocess.PIPE,
                                          text=True)
                procs.append(worker)
                workers.append(worker)
            for worker in workers:
                assert worker.stdout.readline().strip() == "ready"
            console = subprocess.Popen([str(Path(sys.executable).with_name("console")),
                                        "--port", str(port), "--runs-dir", str(tmp / "runs"),
                                        "--ros-args", "--log-level", "warn"], env=env,
                                       stdout=subprocess.DEVNULL)
            procs.append(console)
            for worker in workers:  # every bench's temperature has the console: sampling
                assert worker.stdout.readline().strip() == "started"
            began = time.monotonic()
            wait_for_lab(url, benches)
            time.sleep(1.0)  # the first rows ready
            first = {ns: first_row(url, ns) for ns in names}
            for v in range(viewers):
                page = HeadlessChromium(tmp / f"profile{v}")
                pages.append(page)
                page.open(url)
                page.wait_for(f"document.querySelectorAll('.tile').length === {benches}", 60)
            c0, t0 = cpu_seconds(console.pid), time.monotonic()
            while time.monotonic() - began < seconds:
                memory.append((round(time.monotonic() - began), round(rss_mb(console.pid), 1),
                               load_average()))
                print(f"soak: {memory[-1][0]:5d} s  console RSS {memory[-1][1]:.1f} MB  "
                      f"load {memory[-1][2]}", flush=True)
                time.sleep(min(every, max(0.0, seconds - (time.monotonic() - began))))
            cpu_pct = 100.0 * (cpu_seconds(console.pid) - c0) / (time.monotonic() - t0)
            for worker in workers:
                line = worker.stdout.readline()
                while line and not line.startswith("counts "):
                    if line.startswith("stamps "):
                        stamps.update(json.loads(line[len("stamps "):]))
                    line = worker.stdout.readline()
                counts.update(json.loads(line[len("counts "):]))
            got, expected = {}, {}
            for ns, (seq0, t0) in first.items():
                got[ns] = newest_seq(url, ns, seq0 + len(stamps[ns])) - seq0 + 1
                expected[ns] = sum(t >= t0 - 0.01 for t in stamps[ns])  # rows say t to 0.01
            memory.append((round(time.monotonic() - began), round(rss_mb(console.pid), 1),
                           load_average()))
        finally:
            for page in pages:
                page.close()
            for p in reversed(procs):
                p.terminate()
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
    return report(benches, processes, viewers, minutes, counts, expected, got, memory,
                  cpu_pct)


def report(benches, processes, viewers, minutes, counts, expected, got, memory,
           cpu_pct) -> dict:
    from pt326_control.console.hub import ConsoleHub

    span = ConsoleHub().span_s  # each bench's samples the console keeps (sample time, s)
    full = [m for t, m, _ in memory if t >= span + 30.0]
    lost = {ns: expected[ns] - got[ns] for ns in expected}
    total, total_lost = sum(expected.values()), sum(lost.values())
    steady = [m for _, m, _ in memory[1:]] or [memory[0][1]]
    md = [f"Soak: {benches} real-time simulated benches at 10 Hz in {processes} processes, the "
          f"`console` in its own, {viewers} headless chromium on the fleet page, "
          f"{minutes:g} min.", "",
          f"Samples: the drivers took {sum(counts.values())}; from each bench's first sample "
          f"in the console on, {total} were published and the console's hub received "
          f"{sum(got.values())}: {total_lost} lost ({sum(v != 0 for v in lost.values())} "
          f"benches with a difference; largest {max(lost.values(), default=0)}). "
          "The console's CPU over the soak: "
          f"{cpu_pct:.1f} % of a core.", "",
          "| time (s) | console RSS (MB) | load average (1, 5, 15 min) |", "|---|---|---|",
          *[f"| {t} | {m:.1f} | {load} |" for t, m, load in memory], "",
          f"RSS from the first reading after start-up to the last: {steady[0]:.1f} → "
          f"{steady[-1]:.1f} MB ({steady[-1] - steady[0]:+.1f} MB; min {min(steady):.1f}, max "
          f"{max(steady):.1f}). The console keeps the last {span:.0f} s of every bench's "
          "samples (the bench view's history), so its memory grows by design until that "
          "window is full; " + (f"from then on ({len(full)} readings): {full[0]:.1f} → "
                                f"{full[-1]:.1f} MB ({full[-1] - full[0]:+.1f} MB)."
                                if len(full) >= 2 else "this soak ended before it was full: "
                                "run it for at least "
                                f"{(span + 300) / 60:.0f} minutes to see the plateau."),
          "", C.LOAD_NOTE, "", C.machine_line(C.machine())]
    return {"name": "fleet_soak", "counts": counts, "expected": expected, "received": got,
            "lost": lost,
            "memory": memory, "cpu_pct": cpu_pct, "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--benches", type=int, default=30)
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--viewers", type=int, default=3)
    p.add_argument("--every", type=float, default=60.0, help="seconds between RSS readings")
    p.add_argument("--write", action="store_true", help=f"keep the figures in {SOAK_MD.name}")
    args = p.parse_args(argv)
    if not (args.benches >= 1 and 1 <= args.processes <= args.benches and args.viewers >= 0
            and args.minutes > 0 and args.every > 0):
        p.error("need benches >= 1, 1 <= processes <= benches, viewers >= 0, minutes > 0, "
                "every > 0")
    md = soak(args.benches, args.processes, args.viewers, args.minutes, args.every)["markdown"]
    print(md)
    if args.write:
        command = " ".join([".venv/bin/python bench/fleet_soak.py", *(argv or sys.argv[1:])])
        SOAK_MD.write_text(f"Written by `{command}`.\n\n{md}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
