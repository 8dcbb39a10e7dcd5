"""A teaching lab in network namespaces, for the multi-host test (needs root and ``ip netns``).

Each *host* is a network namespace with one veth link to a *switch*: a bridge in a namespace
of its own, with no uplink, so nothing reaches or leaves the machine's own network (the root
namespace is not touched: every link is made inside the test's namespaces, and addresses
exist only there). A host's processes also get a hostname (a UTS namespace) and a /dev/shm
(a mount namespace) of their own, as a separate PC has, so Fast DDS cannot take a shortcut
through shared memory between two "hosts". Everything is removed by :meth:`close`, also
after a failure.

As a script, what runs on a host::

    python test/lab_network.py bench /bench2       # one bench, real time, in one process
    python test/lab_network.py bench /bench2 driver      # its driver and calibration only
    python test/lab_network.py bench /bench2 controller  # its switching_pi only
    python test/lab_network.py probe URL           # GET URL every 0.2 s, print each answer
    python test/lab_network.py post URL TOKEN JSON # POST a control, print its status, answer
    python test/lab_network.py browser URL DIR N   # chromium on URL until N live tiles

The bench prints ``bench {json}`` twice a second (samples, the watchdog, the setpoint, the
temperature, the volts the driver holds, whether it is held off): the test reads the loop of
a host it cannot reach over the network. A host with the driver also prints ``sample {json}``
after every sample the driver takes: the driver's own record (its sample count, the samples
since the last command, the volts it holds over the coming sample), read from its loop on its
own host, so a cut cable does not touch it.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SUBNET = "10.241.0"  # 10.241.0.0/24, inside the test's namespaces only


def netns_available() -> str | None:
    """Why the test cannot make namespaces here (None: it can)."""
    if os.geteuid() != 0:
        return "needs root (network namespaces)"
    if shutil.which("ip") is None or shutil.which("unshare") is None:
        return "needs iproute2's ip and util-linux's unshare"
    probe = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"ip netns is not available: {probe.stderr.strip()}"
    return None


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


class HostProc:
    """A process on a host, its output collected line by line (as bench_processes.Proc)."""

    def __init__(self, name: str, argv: list[str], env: dict) -> None:
        self.name = name
        self.lines: list[tuple[float, str]] = []  # (monotonic time read, line)
        self._changed = threading.Condition()
        self.proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append((time.monotonic(), line.rstrip("\n")))
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    @property
    def output(self) -> str:
        return "\n".join(line for _, line in self.lines[-80:])

    def wait_for(self, predicate, timeout: float, after: int = 0):
        """(index, time read, line) of the first line from ``after`` with
        ``predicate(line)``; AssertionError with the output if the process ends or
        ``timeout`` passes first."""
        deadline = time.monotonic() + timeout
        seen = after
        with self._changed:
            while True:
                for i in range(seen, len(self.lines)):
                    if predicate(self.lines[i][1]):
                        return i, *self.lines[i]
                seen = len(self.lines)
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise AssertionError(f"{self.name}: no such line within {timeout} s; "
                                         f"output:\n{self.output}")
                self._changed.wait(min(left, 0.5))

    def stop(self, timeout: float = 30.0) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return None


class LabNetwork:
    """Namespaces ``<prefix>-sw`` (the switch) and one per host, each host ``10.241.0.N/24``
    on its ``eth0``."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.switch = f"{prefix}-sw"
        self.hosts: dict[str, str] = {}  # name -> address
        self.procs: list[HostProc] = []
        self._namespaces: list[str] = []
        self._add_namespace(self.switch)
        ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        ip("-n", self.switch, "link", "set", "br0", "up")

    def _add_namespace(self, ns: str) -> None:
        ip("netns", "add", ns)
        self._namespaces.append(ns)
        ip("-n", ns, "link", "set", "lo", "up")

    def netns(self, host: str) -> str:
        return f"{self.prefix}-{host}"

    def add_host(self, host: str, number: int) -> str:
        ns, port = self.netns(host), f"p{number}"
        self._add_namespace(ns)
        ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port,
           "netns", self.switch)
        ip("-n", self.switch, "link", "set", port, "master", "br0", "up")
        address = f"{SUBNET}.{number}"
        ip("-n", ns, "addr", "add", f"{address}/24", "dev", "eth0")
        ip("-n", ns, "link", "set", "eth0", "up")
        self.hosts[host] = address
        return address

    def link(self, host: str, up: bool) -> None:
        """Cut (or mend) the host's cable: its end of the veth down (or up)."""
        ip("-n", self.netns(host), "link", "set", "eth0", "up" if up else "down")

    def run(self, host: str, argv: list[str], env: dict) -> HostProc:
        """``argv`` on ``host``, named ``lab-<host>``, with a /dev/shm of its own."""
        wrapped = ["ip", "netns", "exec", self.netns(host), "unshare", "--uts", "--mount",
                   "sh", "-c", 'mount -t tmpfs tmpfs /dev/shm && hostname "$0" && exec "$@"',
                   f"lab-{host}", *argv]
        proc = HostProc(host, wrapped, env)
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()
        for ns in reversed(self._namespaces):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._namespaces.clear()


# ---- what runs on a host ------------------------------------------------------------------
def run_bench(namespace: str, role: str = "all") -> int:
    """A bench's nodes on this host: all of them (``all``), the driver and calibration
    (``driver``: the calibration beside the DAQ it converts), or switching_pi alone
    (``controller``)."""
    sys.path.insert(0, str(HERE))
    from pt326_control.controller_node import ControllerNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    graph = InProcessGraph(namespace=namespace, isolated=False, discovery="SUBNET",
                           domain_id=int(os.environ["ROS_DOMAIN_ID"]), executor="single")
    driver = controller = None
    try:
        if role in ("all", "driver"):
            driver = graph.add(DriverNode, use_sim_time=False, parameters={"lockstep": False})
            graph.add(CalibrationNode, use_sim_time=False)
            il = driver.loop.interlock
            print("driver " + json.dumps({
                "sample_time": driver.loop.sample_time,
                "command_timeout_samples": il.config.command_timeout_samples}), flush=True)
        if role in ("all", "controller"):
            controller = graph.add(ControllerNode, use_sim_time=False)
            controller.loop.offer_setpoint(float(os.environ.get("LAB_SETPOINT", "40.0")))
        said, recorded = 0.0, 0
        while not stop:
            graph.executor.spin_once(timeout_sec=0.05)
            if driver is not None and role == "driver" and driver.loop.samples != recorded:
                recorded = driver.loop.samples
                il = driver.loop.interlock
                print("sample " + json.dumps({
                    "sample": recorded, "since_command": il.samples_since_command,
                    "applied": driver.loop.applied, "watchdog": il.watchdog_expired}),
                    flush=True)
            if time.monotonic() - said >= 0.5:
                said = time.monotonic()
                state = {}
                if driver is not None:
                    il = driver.loop.interlock
                    state.update(samples=driver.loop.samples, started=driver.loop.started,
                                 watchdog=il.watchdog_expired,
                                 since_command=il.samples_since_command,
                                 temperature=il.last_temperature,
                                 applied=driver.loop.applied, held=il.held)
                if controller is not None:
                    state.update(setpoint=controller.loop.setpoint)
                print("bench " + json.dumps(state), flush=True)
    finally:
        graph.close()
    return 0


def run_probe(url: str) -> int:
    import urllib.request

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    while not stop:
        try:
            with urllib.request.urlopen(url, timeout=5) as r:
                print("answer " + r.read().decode(), flush=True)
        except OSError as exc:
            print(f"no answer {exc}", flush=True)
        time.sleep(0.2)
    return 0


def run_post(url: str, token: str, body: str) -> int:
    """POST a control as the console's page would (JSON, ``Authorization: Bearer TOKEN``;
    "-": none) and print ``status CODE {answer}``."""
    import urllib.error
    import urllib.request

    headers = {"Content-Type": "application/json"}
    if token != "-":
        headers["Authorization"] = f"Bearer {token}"
    request = urllib.request.Request(url, data=body.encode(), headers=headers, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=30) as r:
            status, answer = r.status, r.read().decode()
    except urllib.error.HTTPError as exc:
        status, answer = exc.code, exc.read().decode()
    print(f"status {status} {answer}", flush=True)
    return 0


def run_browser(url: str, out_dir: str, tiles: int) -> int:
    """Open the console's front page in headless chromium (test/cdp_browser.py) on this
    host, wait for ``tiles`` live tiles with a temperature, print them as ``tiles {json}``
    and keep a screenshot in ``out_dir``."""
    sys.path.insert(0, str(HERE))
    from cdp_browser import HeadlessChromium

    out = Path(out_dir)
    browser = HeadlessChromium(out / "chromium-profile")
    try:
        browser.open(url)
        seen = browser.wait_for(f"""(() => {{
            const t = [...document.querySelectorAll('.tile')].map((el) => ({{
                namespace: el.dataset.namespace,
                state: el.querySelector('.state').textContent,
                temperature: el.querySelector('.tile-temp').textContent,
                host: el.querySelector('.host').textContent}}));
            return t.length === {tiles} && t.every((x) => x.state === 'live' &&
                /^\\d+\\.\\d °C$/.test(x.temperature)) && JSON.stringify(t); }})()""",
                                timeout=60)
        browser.screenshot(out / "lab-fleet.png")
        print("tiles " + seen, flush=True)
    finally:
        browser.close()
    return 0


if __name__ == "__main__":
    kind = sys.argv[1]
    if kind == "bench":
        raise SystemExit(run_bench(*sys.argv[2:4]))
    if kind == "browser":
        raise SystemExit(run_browser(sys.argv[2], sys.argv[3], int(sys.argv[4])))
    if kind == "post":
        raise SystemExit(run_post(*sys.argv[2:5]))
    raise SystemExit(run_probe(sys.argv[2]))
