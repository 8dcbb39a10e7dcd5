"""A soak of the fleet console: does every sample of every bench reach it, and does its memory
stay flat?

The lab of bench/fleet_cost.py (N real-time simulated benches at 10 Hz in P worker processes,
the ``console`` in its own, V headless Chromiums on the fleet page), for ``--minutes``. The
workers take no sample before every bench's temperature has the console as a subscriber, and
at the end stop their drivers (no further sample) and print each driver's sample counter; the
console's hub is then asked (``GET /api/rows``: the seq of a bench's newest row counts the
samples it received, without gaps) how many it got. Lost = the driver's count - the hub's.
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


def received(url: str, bench: str, expected: int) -> int:
    """How many samples of ``bench`` the console's hub took: its newest row's seq."""
    for after in (max(0, expected - 50), 0):
        with urllib.request.urlopen(f"{url}api/rows?bench={bench}&after={after}",
                                    timeout=30) as r:
            answer = json.loads(r.read())
        if answer["rows"]:  # "seq" is then the newest row's
            return int(answer["seq"])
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
                    line = worker.stdout.readline()
                counts.update(json.loads(line[len("counts "):]))
            got = {ns: received(url, ns, n) for ns, n in counts.items()}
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
    return report(benches, processes, viewers, minutes, counts, got, memory, cpu_pct)


def report(benches, processes, viewers, minutes, counts, got, memory, cpu_pct) -> dict:
    from pt326_control.console.hub import ConsoleHub

    span = ConsoleHub().span_s  # each bench's samples the console keeps (sample time, s)
    full = [m for t, m, _ in memory if t >= span + 30.0]
    lost = {ns: counts[ns] - got[ns] for ns in counts}
    total, total_lost = sum(counts.values()), sum(lost.values())
    steady = [m for _, m, _ in memory[1:]] or [memory[0][1]]
    md = [f"Soak: {benches} real-time simulated benches at 10 Hz in {processes} processes, the "
          f"`console` in its own, {viewers} headless chromium on the fleet page, "
          f"{minutes:g} min.", "",
          f"Samples: the drivers took {total}, the console's hub received {sum(got.values())}: "
          f"{total_lost} lost ({sum(v > 0 for v in lost.values())} benches with a loss; "
          f"largest {max(lost.values(), default=0)}). The console's CPU over the soak: "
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
    return {"name": "fleet_soak", "counts": counts, "received": got, "lost": lost,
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
