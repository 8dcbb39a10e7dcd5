"""Ctrl-C the driver process at random moments, many times, and count what went wrong.

Each run starts the driver as its own process (simulated backend, real time, through
``node_tools.run_node`` exactly as the ``driver`` executable does), holding the heater at 2 V
(a command accepted at start and a watchdog too long to expire, so 0 V at the end is the
shutdown's doing and not the watchdog's). Once it says "driver up" the script waits a random
time (0 .. ``--max-delay`` s: between samples, inside a sample's callback, during a
diagnostics publication, ...) and sends SIGINT; in ``--double`` of the runs a second SIGINT
follows 0 .. 0.3 s later, as ``ros2 launch`` or an impatient user sends it.

A run fails when any of these holds:

* the process did not exit with status 0 (within ``--timeout`` s);
* the last value written to the (simulated) DAQ output was not 0 V, or the backend was not
  closed after the last write (read from a log the child's backend appends to, one line per
  call, so it does not rely on what the driver says);
* the driver did not say "heater at 0 V";
* its output holds a Python traceback.

Prints one line per failed run (the reason and the output's tail), then the count. Exit status
0 only when no run failed. A benchmark, not a CI test: ``--runs 200`` takes about 10 minutes.

    .venv/bin/python bench/sigint_stress.py --runs 200
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HEAT_V = 2.0


def child(writes: str) -> int:
    """The driver, its simulated backend logging every write and close to ``writes``."""
    sys.path[:0] = [str(Path(__file__).resolve().parents[1] / p)
                    for p in ("pt326_sim", "pt326_driver")]
    from pt326_driver.bench.backends.simulated import SimulatedBackend
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.node_tools import run_node

    fd = os.open(writes, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)

    def log(line: str) -> None:
        os.write(fd, (line + "\n").encode())  # in the kernel at once: survives any exit

    write, close = SimulatedBackend.write_output, SimulatedBackend.close

    def logged_write(self, volts):
        write(self, volts)
        log(f"write {volts!r}")

    def logged_close(self):
        close(self)
        log("close")

    SimulatedBackend.write_output, SimulatedBackend.close = logged_write, logged_close

    def heated_driver():
        node = DriverNode()
        node.interlock.accept_command(HEAT_V)
        return node

    return run_node(heated_driver)


class Run:
    def __init__(self, k: int, args, rng: random.Random, tmp: Path) -> None:
        self.k, self.args, self.rng = k, args, rng
        self.writes = tmp / f"writes_{k}.log"
        self.lines: list[str] = []
        self.up = threading.Event()

    def _reader(self, stream) -> None:
        for line in stream:
            self.lines.append(line)
            if "driver up" in line:
                self.up.set()

    def go(self) -> tuple[str | None, dict]:
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.args.domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        cmd = [sys.executable, __file__, "--child", str(self.writes), "--ros-args",
               "-r", f"__ns:=/stress_{os.getpid()}_{self.k}",
               "-p", "command_timeout_samples:=1000000000"]
        # the rclpy wheels re-exec the interpreter once (os.execve: the same pid), so the pid
        # is the right one to signal; readiness is the driver's own "driver up" line
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        reader = threading.Thread(target=self._reader, args=(proc.stdout,), daemon=True)
        reader.start()
        info = {"delay": None, "double": False}
        if not self.up.wait(self.args.timeout):
            proc.kill()
            proc.wait()
            return "never said 'driver up'", info
        delay = self.rng.uniform(0.0, self.args.max_delay)
        info["delay"] = delay
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        if self.rng.random() < self.args.double:
            info["double"] = True
            time.sleep(self.rng.uniform(0.0, 0.3))
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=self.args.timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            reader.join(5)
            return f"did not exit within {self.args.timeout} s", info
        reader.join(5)
        out = "".join(self.lines)
        ops = self.writes.read_text().split("\n")[:-1] if self.writes.exists() else []
        writes = [float(op.split()[1]) for op in ops if op.startswith("write")]
        info["heated"] = HEAT_V in writes
        if proc.returncode != 0:
            return f"exit status {proc.returncode}", info
        if "Traceback" in out:
            return "traceback in the output", info
        if not ops or ops[-1] not in ("close", "write 0.0") or "close" not in ops:
            return f"heater not left at 0 V and closed (last operations: {ops[-3:]})", info
        if "heater at 0 V" not in out:
            return "no 'heater at 0 V' line", info
        return None, info


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        return child(argv[1])
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--max-delay", type=float, default=1.5,
                   help="longest wait after 'driver up' before SIGINT (s)")
    p.add_argument("--double", type=float, default=0.3,
                   help="fraction of runs that get a second SIGINT")
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "44")))
    args = p.parse_args(argv)
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**32)
    rng = random.Random(seed)
    failed, heated, doubled = [], 0, 0
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="sigint_stress_") as tmp:
        for k in range(args.runs):
            run = Run(k, args, rng, Path(tmp))
            reason, info = run.go()
            heated += bool(info.get("heated"))
            doubled += info["double"]
            if reason is not None:
                failed.append(k)
                tail = "".join(run.lines[-6:]).rstrip()
                print(f"run {k}: FAILED: {reason} (delay {info['delay']}, second SIGINT "
                      f"{info['double']})\n    " + tail.replace("\n", "\n    "), flush=True)
            elif (k + 1) % 10 == 0:
                print(f"  {k + 1}/{args.runs} runs, {len(failed)} failed", flush=True)
    print(f"sigint_stress: {args.runs} runs (seed {seed}, SIGINT 0..{args.max_delay} s after "
          f"'driver up', {doubled} with a second SIGINT, {heated} heating at 2 V when "
          f"interrupted), {len(failed)} failed, {time.monotonic() - start:.0f} s")
    return 0 if not failed else 1


if __name__ == "__main__":
    raise SystemExit(main())
