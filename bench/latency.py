"""Real-time loop latency and sample-period jitter of the PT326 graph.

What it measures
----------------
The driver in real time (``lockstep: false``, its timer at ``sample_time`` 0.1 s on wall
time, ``use_sim_time: false`` everywhere), the simulated backend, ``calibration``,
``switching_pi`` (defaults: eq. 3 gains, positional form) and a ``setpoint_profile``
(35 -> 45 -> 55 -> 45 -> 35 degC, 20 s steps, repeating, so the controller works in all three
regions). No bag recorder (it is not in the real-time path).

The driver is a subclass of ``DriverNode`` (bench/_timed_driver.py) that stamps
``time.perf_counter()`` right before ``voltage`` is published and at the entry of
``_on_command``; both stamps are taken in the driver's process, so no clocks need to agree.

* **latency**: from the publication of a sample to the receipt of the answering
  ``actuator_command`` (voltage -> calibration -> temperature -> switching_pi ->
  actuator_command -> driver): median, 99th percentile and maximum;
* **period jitter**: the intervals between the driver's timer callbacks: their standard
  deviation and largest deviation from Ts, and how many exceeded 1.5 Ts;
* **late answers**: answers received after the next sample had been published (a missed
  deadline), and **skipped samples** (the timer fell more than a period behind and rcl
  dropped a tick); each also counted when it overlapped a *machine stall* (below);
  **timer -> publish**: the driver's own time from its tick to the publication
  (reading the simulated bench and the interlock);
* CPU: the processes' CPU time (all threads) over the window, as % of one core;
* **the machine's own noise**: bare 10 Hz sleep loops with no ROS, one process pinned to
  each CPU (bench/_sleep_baseline.py), run over the same window: the wake-up jitter the graph
  cannot be blamed for (the worst CPU's figures); a *machine stall* is a wake-up of one of
  them more than 20 ms late.

Two configurations:

1. **in-process**: all nodes in one :class:`InProcessGraph`, on its one executor (the project's:
   rclpy's EventsExecutor; ``PT326_EXECUTOR=single`` for the SingleThreadedExecutor);
2. **separate process**: driver, calibration and setpoint in this process; ``switching_pi``
   started from ``.venv/bin/switching_pi`` as its own process (``run_node``: the same
   executor choice), on a ROS_DOMAIN_ID chosen for
   this run (220 + pid % 12) with discovery on this machine; the run waits for discovery by
   publisher/subscriber counts (no fixed sleep) and then for 20 answered samples.

Default: 3000 samples (300 s) per configuration, about 10.5 minutes in all.
``--quick``: 300 samples (30 s) per configuration — fewer than the 3000 the issue asks for,
and the output says so. ``--samples N`` sets it; ``--only in_process|separate_process``.

    .venv/bin/python bench/latency.py [--quick] [--samples N] [--only ...]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C
from _sleep_baseline import SleepBaseline, overlaps

TS = 0.1
FULL_SAMPLES = 3000
QUICK_SAMPLES = 300
WARMUP_ANSWERS = 20


def _quiet(names) -> None:
    """Keep the nodes' INFO lines out of the benchmark's output (warnings still show)."""
    import rclpy.logging
    for name in names:
        rclpy.logging.set_logger_level(name, rclpy.logging.LoggingSeverity.WARN)


def _profile():
    from pt326_control.setpoint_profile import SetpointProfile
    return SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0, 35.0), [20.0])


def _summary(driver, samples_wanted: int, cpu: dict, wall_s: float, noise: dict) -> dict:
    lat = [1e3 * v for v in driver.latencies[:samples_wanted]]
    periods = [1e3 * v for v in driver.periods()]
    dev = [abs(p - 1e3 * TS) for p in periods]
    stalls = noise.pop("stalls")
    skips = driver.skip_intervals()
    return {"samples": len(lat),
            "late_in_stall": sum(overlaps(iv, stalls) for iv in driver.late_intervals),
            "skipped": sum(k for _, _, k in skips),
            "skipped_in_stall": sum(k for a, b, k in skips if overlaps((a, b), stalls)),
            "latency_ms": {"median": C.median(lat), "p99": C.percentile(lat, 99),
                           "max": max(lat) if lat else float("nan"),
                           "min": min(lat) if lat else float("nan")},
            "period_ms": {"mean": statistics.fmean(periods) if periods else float("nan"),
                          "std": statistics.pstdev(periods) if len(periods) > 1 else float("nan"),
                          "max_deviation": max(dev) if dev else float("nan"),
                          "p99_deviation": C.percentile(dev, 99),
                          "over_1_5_Ts": sum(p > 1.5e3 * TS for p in periods)},
            "publish_delay_ms_median": C.median(1e3 * v for v in driver.publish_delays),
            "late_answers": driver.late, "unmatched_commands": driver.unmatched,
            "cpu_percent_of_core": {k: 100 * v / wall_s for k, v in cpu.items()},
            "wall_s": wall_s, "bare_sleep_loop": noise}


def _record(graph, driver, samples: int) -> tuple[float, dict]:
    """Arm the driver, spin until ``samples`` answers are recorded; return the wall time and
    the bare sleep loops' jitter over the same window."""
    baseline = SleepBaseline.start(TS)
    try:
        driver.arm()
        t0 = time.perf_counter()
        ok = graph.spin_until(lambda: len(driver.latencies) >= samples,
                              timeout=samples * TS * 1.5 + 30)
        driver.stop_recording()
        wall = time.perf_counter() - t0
    finally:
        machine_noise = baseline.stop()
    if not ok:
        raise TimeoutError(f"only {len(driver.latencies)} of {samples} samples answered")
    return wall, machine_noise


def in_process(samples: int) -> dict:
    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.ros.in_process_graph import wait_for_subscribers

    from _timed_driver import TimedDriverNode

    with C.make_graph() as graph:
        _quiet(["driver", "calibration", "switching_pi", "setpoint_profile"])
        driver = graph.add(TimedDriverNode, use_sim_time=False, parameters={"lockstep": False})
        graph.add(CalibrationNode, use_sim_time=False)
        graph.add(ControllerNode, use_sim_time=False)
        graph.add(SetpointProfileNode, _profile(), use_sim_time=False,
                  parameters={"repeat": True})
        wait_for_subscribers(graph, driver, {"voltage": 1, "actuator_command": 1})
        if not graph.spin_until(lambda: driver.commands_received >= WARMUP_ANSWERS, 30):
            raise TimeoutError("the controller did not answer")
        with C.CpuWindow() as w:
            wall, noise = _record(graph, driver, samples)
        return _summary(driver, samples, {"this process (all nodes)": w.cpu_s}, wall, noise)


def separate_process(samples: int) -> dict:
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode

    from _timed_driver import TimedDriverNode

    domain = 220 + os.getpid() % 12
    exe = Path(sys.executable).parent / "switching_pi"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([str(exe), "--ros-args", "--log-level", "warn"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with C.make_graph(domain_id=domain, discoverable=True) as graph:
            _quiet(["driver", "calibration", "setpoint_profile"])
            driver = graph.add(TimedDriverNode, use_sim_time=False,
                               parameters={"lockstep": False})
            cal = graph.add(CalibrationNode, use_sim_time=False)
            sp = graph.add(SetpointProfileNode, _profile(), use_sim_time=False,
                           parameters={"repeat": True})
            t0 = time.monotonic()
            connected = graph.spin_until(
                lambda: (driver.count_publishers("actuator_command") >= 1
                         and cal.count_subscribers("temperature") >= 1
                         and sp.count_subscribers("setpoint") >= 1
                         and proc.poll() is None), timeout=60)
            if not connected:
                raise TimeoutError(f"switching_pi (pid {proc.pid}) was not discovered in 60 s "
                                   f"(exit status {proc.poll()})")
            discovery_s = time.monotonic() - t0
            if not graph.spin_until(lambda: driver.commands_received >= WARMUP_ANSWERS, 30):
                raise TimeoutError("the controller process did not answer")
            cpu0 = C.proc_cpu_seconds(proc.pid)
            with C.CpuWindow() as w:
                wall, noise = _record(graph, driver, samples)
            cpu_ctrl = C.proc_cpu_seconds(proc.pid) - cpu0
            result = _summary(driver, samples, {"driver process (driver, calibration, "
                                                "setpoint)": w.cpu_s,
                                                "switching_pi process": cpu_ctrl}, wall, noise)
            result["discovery_s"] = discovery_s
            result["domain_id"] = domain
            return result
    finally:
        proc.send_signal(signal.SIGINT)  # our own child, by its pid
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


CONFIGS = {"in_process": ("in-process (one executor)", in_process),
           "separate_process": ("controller in its own process", separate_process)}


def run(quick: bool = False, samples: int | None = None, only: str | None = None) -> dict:
    m = C.print_header("real-time latency and sample-period jitter", quick)
    samples = samples or (QUICK_SAMPLES if quick else FULL_SAMPLES)
    short = samples < FULL_SAMPLES
    if short:
        print(f"NOTE: {samples} samples per configuration ({samples * TS:.0f} s), fewer than the "
              f"{FULL_SAMPLES} the issue asks for (a short run: tails are less certain)")
    results = {}
    for key, (label, fn) in CONFIGS.items():
        if only and key != only:
            continue
        print(f"-- {label}: {samples} samples at Ts {TS} s ({samples * TS:.0f} s)...", flush=True)
        try:
            r = fn(samples)
        except Exception as exc:
            print(f"   FAILED: {type(exc).__name__}: {exc}")
            results[key] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        results[key] = r
        la, pe = r["latency_ms"], r["period_ms"]
        print(f"   latency sample -> answer: median {la['median']:.3f} ms, p99 {la['p99']:.3f} "
              f"ms, max {la['max']:.3f} ms over {r['samples']} samples; late answers "
              f"{r['late_answers']} ({r['late_in_stall']} during a machine stall), skipped "
              f"samples {r['skipped']} ({r['skipped_in_stall']} during a machine stall), "
              f"unmatched {r['unmatched_commands']}")
        print(f"   sample period: mean {pe['mean']:.3f} ms, std {pe['std']:.3f} ms, max deviation "
              f"{pe['max_deviation']:.3f} ms (p99 {pe['p99_deviation']:.3f} ms), periods > 1.5 Ts: "
              f"{pe['over_1_5_Ts']}; timer -> publish median {r['publish_delay_ms_median']:.3f} ms")
        b = r["bare_sleep_loop"]
        print(f"   same window, bare 10 Hz sleep loops (no ROS, one pinned per CPU; worst CPU): "
              f"std {b['std_ms']:.3f} ms, max deviation {b['max_deviation_ms']:.3f} ms, periods "
              f"> 1.5 Ts: {b['over_1_5_Ts']} (~{b['periods']} periods per CPU); stalls (woke "
              f"> 20 ms late) per CPU {b['stalls_per_cpu']}, max lateness "
              f"{b['max_lateness_ms']:.1f} ms")
        print("   CPU: " + ", ".join(f"{k} {v:.1f} % of a core"
                                     for k, v in r["cpu_percent_of_core"].items())
              + (f"; discovery took {r['discovery_s']:.2f} s" if "discovery_s" in r else ""))

    rows = []
    for key, (label, _) in CONFIGS.items():
        r = results.get(key)
        if r is None:
            continue
        if "error" in r:
            rows.append([label, "failed: " + r["error"]] + ["-"] * 10)
            continue
        la, pe = r["latency_ms"], r["period_ms"]
        cpu = "; ".join(f"{k}: {v:.1f} %" for k, v in r["cpu_percent_of_core"].items())
        b = r["bare_sleep_loop"]
        rows.append([label, r["samples"], f"{la['median']:.3f}", f"{la['p99']:.3f}",
                     f"{la['max']:.3f}", f"{pe['std']:.3f}", f"{pe['max_deviation']:.3f}",
                     pe["over_1_5_Ts"], f"{r['late_answers']} ({r['late_in_stall']})",
                     f"{r['skipped']} ({r['skipped_in_stall']})",
                     f"{b['std_ms']:.3f} / {b['max_deviation_ms']:.3f} / {b['over_1_5_Ts']} / "
                     f"{b['stall_count']}", cpu])
    md = [f"Driver in real time (timer at Ts = {TS} s on wall time), simulated backend, "
          "calibration, switching_pi, setpoint profile (no bag). Stamps by a `DriverNode` "
          "subclass (`bench/_timed_driver.py`): right before `voltage` is published and at the "
          "entry of `_on_command`. Latency = sample published -> answering command received. "
          "Jitter = intervals between the driver's timer callbacks. Late = an answer received "
          "after the next sample was published. *Bare sleep loops*: a 10 Hz `time.sleep` loop "
          "with no ROS pinned to each CPU, run in the same window: the machine's own wake-up "
          "jitter (worst CPU); a *machine stall* is a wake-up of one of them > 20 ms late, and a "
          "late answer or "
          "skipped sample whose interval overlaps one is counted *in a machine stall*. "
          "*Skipped*: the driver's timer fell more than a period behind and rcl dropped a "
          "tick.", ""]
    if short:
        md += [f"**Short run: {samples} samples per configuration, fewer than the "
               f"{FULL_SAMPLES} the issue asks for** (regenerate without `--quick`).", ""]
    md.append(C.md_table(["configuration", "samples", "latency median (ms)", "p99 (ms)",
                          "max (ms)", "period std (ms)", "max period deviation (ms)",
                          "periods > 1.5 Ts", "late answers (in a machine stall)",
                          "skipped samples (in a machine stall)",
                          "bare sleep loops, same window: std / max dev (ms) / > 1.5 Ts / stalls",
                          "CPU (% of one core)"], rows))
    return {"name": "latency", "machine": m, "quick": quick, "samples": samples,
            "results": results, "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_SAMPLES} samples per configuration instead of {FULL_SAMPLES}")
    p.add_argument("--samples", type=int, default=None, help="samples per configuration")
    p.add_argument("--only", choices=tuple(CONFIGS), default=None)
    args = p.parse_args(argv)
    run(args.quick, args.samples, args.only)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
