"""Fuzzing the pure cores with random streams (Hypothesis), non-finite values included.

* BenchLoop + HeaterInterlock: commands, samples, measured signals (NaN, inf, rails, junk),
  graph changes (several commanders), trip resets, heater holds, limit changes and I/O
  faults in any order: every value written to the DAQ is 0 V or finite within the limits
  in force, and while tripped, blocked or held off the heater gets 0 V.
* ControlLoop + every registered controller: setpoints, temperatures, applied values (NaN,
  inf, absurd magnitudes), gaps, gain changes: every command is finite within the output
  limits and the controller's state (integrator, filter, previous error) stays finite.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from pt326_control.control_loop import ControlLoop, LoopConfig
from pt326_control.controllers import all_parameters, controller_class, forms
from pt326_driver.bench.bench_loop import BenchLoop
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig

from fakes import ScriptedBench

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: measured signal: ordinary, hot enough to trip (eq. 1: 75 degC at about 8.1 V), at the
#: rails (a broken sensor), anything
SIGNAL = st.one_of(st.floats(-3.0, 8.0), st.floats(8.0, 9.5), ANY_FLOAT,
                   st.sampled_from([9.99, -9.99, 10.0]))
NAMES = st.lists(st.sampled_from(["/switching_pi", "/rogue", "/_ros2cli_1", "/b2/x"]),
                 max_size=3)


BENCH_OPS = st.one_of(
    st.tuples(st.just("command"), st.one_of(ANY_FLOAT, st.floats(-1.0, 5.0))),
    st.tuples(st.just("samples"), st.lists(SIGNAL, min_size=1, max_size=5)),
    st.tuples(st.just("commanders"), NAMES),
    st.tuples(st.just("reset"), st.none()),
    st.tuples(st.just("limits"), st.tuples(st.floats(-1.0, 5.0), st.floats(-1.0, 5.0))),
    st.tuples(st.just("fail"), st.booleans()),
    st.tuples(st.just("reopen"), st.none()),
    st.tuples(st.just("hold"), st.booleans()),
)


def apply(loop, backend, op, value, k):
    now = 100.0 * k  # wall seconds: every lock-step wait below has timed out
    if op == "command":
        loop.command(value, now)
    elif op == "samples":
        for i, signal in enumerate(value, start=1):
            backend.readings.append(signal)
            (loop.watch(now + i) if loop.lockstep else loop.step(now + i))
    elif op == "commanders":
        loop.commanders(value)
    elif op == "reset":
        loop.reset_trip()
    elif op == "hold":
        loop.hold_heater_off(value, "the fuzzer")
    elif op == "limits":
        try:
            config = InterlockConfig(output_min=value[0], output_max=value[1])
        except ValueError:
            return  # refused whole, as the node's parameter callback would
        loop.interlock.config = config
    elif op == "fail":
        backend.fail_all(value)
    else:
        loop.reopen_if_faulted()


@settings(max_examples=150, deadline=None)
@given(ops=st.lists(BENCH_OPS, max_size=80), lockstep=st.booleans())
def test_the_heater_never_leaves_its_limits_whatever_arrives(ops, lockstep):
    backend = ScriptedBench()
    loop = BenchLoop(backend, HeaterInterlock(), 0.1, lockstep=lockstep, lockstep_timeout=0.5)
    loop.open()
    loop.start(0.0)
    for k, (op, value) in enumerate(ops):
        held_off = loop.interlock.tripped or loop.arbiter.blocked or loop.interlock.held
        n = len(backend.heater)
        apply(loop, backend, op, value, k)
        cfg = loop.interlock.config
        for v in backend.heater[n:]:
            assert v == 0.0 or (math.isfinite(v) and cfg.output_min <= v <= cfg.output_max), v
            if held_off and (loop.interlock.tripped or loop.arbiter.blocked
                             or loop.interlock.held):
                assert v == 0.0
    loop.shutdown()
    assert loop.command(4.0, 1e6).applied is None and loop.step(1e6).voltage is None


# ---- the controller side ------------------------------------------------------------------
TEMPERATURE = st.one_of(st.floats(0.0, 100.0), ANY_FLOAT, st.sampled_from([1e308, -1e308]))
CONTROL_OPS = st.one_of(
    st.tuples(st.just("setpoint"), st.one_of(st.floats(20.0, 75.0), ANY_FLOAT)),
    st.tuples(st.just("temperature"), TEMPERATURE),
    st.tuples(st.just("applied"), st.one_of(st.floats(-1.0, 5.0), ANY_FLOAT)),
    st.tuples(st.just("gap"), st.none()),
    st.tuples(st.just("gains"), st.tuples(st.floats(0.0, 50.0), st.floats(0.0, 5.0))),
)


def finite_state(controller):
    for name, value in vars(controller).items():
        if isinstance(value, float):
            assert math.isfinite(value), f"{type(controller).__name__}.{name} = {value}"


@settings(max_examples=200, deadline=None)
@given(form=st.sampled_from(forms()), ops=st.lists(CONTROL_OPS, max_size=80))
def test_the_controller_output_and_state_stay_finite(form, ops):
    cls = controller_class(form)
    defaults = all_parameters().defaults()
    loop = ControlLoop(cls(cls.config_from_parameters(defaults)), LoopConfig())
    for k, (op, value) in enumerate(ops):
        now = 0.1 * k
        if op == "setpoint":
            loop.offer_setpoint(value)
        elif op == "temperature":
            answer = loop.on_temperature(value, now)
            lo, hi = loop.controller.config.output_min, loop.controller.config.output_max
            assert answer.output is None or (math.isfinite(answer.output)
                                             and lo <= answer.output <= hi)
        elif op == "applied":
            loop.offer_applied(value)
        elif op == "gap":
            loop.watch(now + 10.0)
        else:
            n = len(defaults["kp"])
            values = {**defaults, "kp": [value[0]] * n, "ki": [value[1]] * n}
            loop.controller.reconfigure(cls.config_from_parameters(values))
        finite_state(loop.controller)
        assert math.isfinite(loop.controller.output)
