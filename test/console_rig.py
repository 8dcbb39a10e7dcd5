"""A real-time simulated bench with a console, spun in a background thread (test helper).

driver (real time, no lock-step) + calibration + switching_pi + the console and its web
server, in one process and one isolated DDS participant, all on wall-clock time, as on a real
bench. The test's thread is free to act as the operator (a browser, an HTTP client).
"""

from __future__ import annotations

import json
import threading
import time
import urllib.error
import urllib.request

from pt326_control.console.graph import add_console
from pt326_control.controller_node import ControllerNode
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.bench.driver_node import DriverNode
from pt326_driver.ros.in_process_graph import InProcessGraph


class ConsoleRig:
    """One bench (in ``namespace``), or one in each of ``namespaces``, and (unless
    ``console=False``: then :meth:`start_console`) a console watching them."""

    def __init__(self, runs_dir, driver_params=None, host="127.0.0.1", token=None,
                 namespace="", namespaces=None, console=True, students_file=None,
                 lab_dir=None):
        self.graph = g = InProcessGraph(namespace=namespace)
        self.runs_dir = runs_dir
        self.drivers, self.controllers = {}, {}
        try:
            for ns in namespaces or [namespace]:
                g.namespace = ns  # InProcessGraph.add builds each node in graph.namespace
                self.drivers[ns or "/"] = g.add(DriverNode, use_sim_time=False, parameters={
                    "lockstep": False, **(driver_params or {})})
                g.add(CalibrationNode, use_sim_time=False)
                self.controllers[ns or "/"] = g.add(ControllerNode, use_sim_time=False)
            g.namespace = namespace
            self.driver = next(iter(self.drivers.values()))
            self.controller = next(iter(self.controllers.values()))
            if console:
                self.start_console(host=host, token=token, students_file=students_file,
                                   lab_dir=lab_dir)
        except BaseException:
            g.close()
            raise
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def start_console(self, host="127.0.0.1", token=None, students_file=None, lab_dir=None):
        self.console, self.server = add_console(self.graph, use_sim_time=False, host=host,
                                                port=0, token=token, runs_dir=self.runs_dir,
                                                students_file=students_file,
                                                lab_dir=lab_dir)

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.graph.executor.spin_once(timeout_sec=0.05)

    @property
    def url(self) -> str:
        return self.server.url

    def close(self) -> None:
        self._stop.set()
        self._thread.join(10)
        self.graph.close()

    # ---- a plain HTTP client -------------------------------------------------------------
    def get(self, path: str):
        with urllib.request.urlopen(self.url + path.lstrip("/"), timeout=15) as resp:
            return json.loads(resp.read())

    def post(self, kind: str, body: dict, headers: dict | None = None,
             content_type: str = "application/json") -> tuple[int, dict]:
        req = urllib.request.Request(self.url + "api/" + kind, data=json.dumps(body).encode(),
                                     headers={"Content-Type": content_type, **(headers or {})})
        try:
            with urllib.request.urlopen(req, timeout=15) as resp:
                return resp.status, json.loads(resp.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    def wait(self, done, timeout: float = 20.0, poll: float = 0.1):
        deadline = time.monotonic() + timeout
        while True:
            value = done()
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"not within {timeout} s (last: {value!r})")
            time.sleep(poll)

    def state(self, bench: str = "/") -> dict:
        return self.get(f"api/state?bench={bench}")

    def wait_for_bench(self, bench: str = "/", timeout: float = 20.0) -> dict:
        """Until the console has the bench, its samples and the controller's parameters."""
        def ready():
            if bench not in self.get("api/benches")["benches"]:
                return None
            s = self.state(bench)
            return s if s["readouts"]["temperature"] is not None and \
                s["controller"]["known"] and s["trip"]["known"] else None
        return self.wait(ready, timeout)
