"""Form ``predictive``: the paper's three PI laws on the predicted temperature, with a
predictive brake and a feedforward map that learns the plant's gain. Plain Python; no ROS.

Per sample k, with the law of the region of u[k-1] (``switching_pi.py``) and the model of
``predictive_config.py``::

    y_p[k] = y_f[k] + (x^[k] - s_f[k])                 Smith predictor (predictor.py)
    e[k]   = r - y_p[k]
    I[k]   = I[k-1] + Ki Ts/2 (e[k] + e[k-1])          Tustin integrator (volts)
    b[k]   = b[k-1] exp(-Ts/T_b)                       bumpless transfer term
    u[k]   = clamp(Kp e[k] + I[k] + b[k])              conditional integration as ``positional``

* **Smith predictor.** The PI sees the temperature the sensor will read once its lag and
  delay have passed, computed from the input through the model, not by differentiating the
  noisy measurement: the brake comes on time and the actuator is as quiet as the paper's PI.
* **Feedforward with a learnt gain.** The integrator holds the input the setpoint needs. At a
  setpoint change it moves by u_ff(r_new) - u_ff(r_old) (the first: preset to u_ff(r)),
  u_ff(r) = map^-1(T_map(0) + (r - T_amb)/g): the map as a rise over ambient (T_amb: measured
  at the first setpoint, heater at rest), divided by the plant's gain relative to the map, g.
  g is learnt at every sample by the predictor (least squares of the model against the
  measurement, ``learn_time``, within ``gain_limits``), except while braking (a bang's slope
  is the gain over the time scale, not the hold's gain); when it changes, the integrator
  moves by u_ff(r; g_new) - u_ff(r; g_old). The model's rise stops at ``heater_input_max``.
* **Predictive brake.** A setpoint step of at least ``brake_threshold`` runs at the actuator
  limit towards it (the integrator holding the preset) until the predicted temperature, one
  command ahead, reaches the setpoint: y_p + h dx^/dt >= r (h = ``brake_lookahead``, dx^/dt
  the model's slope under that limit). Then the PI takes over from the preset: near the
  minimum-time response of the bound (bang, then the holding input), with the PI correcting
  whatever the model got wrong.
* **The fall's time constant, learnt during each fall** (``learn_fall_time``): at 0 V the
  heater falls towards the ambient, which is known, so the decay rate tells tau(0) apart from
  the gain. A bank of copies of the predictor, one per scale of tau(0) within
  ``fall_scale_limits`` (``predictor.FallBank``), runs from the fall's start; the least-squares
  scale gives the prediction and the brake's slope, and is kept for later 0 V samples and as
  the next fall's prior.
* **Bumpless switching** without touching the integrator (so it keeps meaning "the input
  that holds r"): at a region change the transfer term b takes the difference the new Kp
  would make, b = u_old - Kp_new e - I (as far as the clamp allows), and decays with
  ``bumpless_decay`` T_b. The same at a run-time gain change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pt326_control.controllers.base import check_finite
from pt326_control.controllers.predictive_config import PredictiveConfig
from pt326_control.controllers.predictor import FallBank, SmithPredictor
from pt326_control.controllers.switching_pi import SwitchingLaw, SwitchingPIStep, region_of

#: the longest brake pulse (samples) the rollout considers: 6 s, beyond any useful brake
PULSE_MAX = 60
#: how many more samples of bang the brake pulse's plan looks at (1 s)
BANG_AHEAD = 10
#: a rollout that has not settled within its horizon (the bang is far from done)
PULSE_UNSETTLED = 10**6
#: the fractions of a sample the bang's last sample and the pulse's last may carry
SWITCH_FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def settling_samples(out, setpoint: float, band: float) -> float:
    """Samples until ``out`` stays within ``band`` of ``setpoint``, interpolated between the
    last sample outside and the next (a plan that settles a fraction of a sample sooner is
    told apart: whole samples would tie, and noise would break the tie); PULSE_UNSETTLED if
    it is still outside at its end."""
    for i in range(len(out) - 1, -1, -1):
        e = abs(out[i] - setpoint)
        if e > band:
            if i == len(out) - 1:
                return PULSE_UNSETTLED
            nxt = abs(out[i + 1] - setpoint)
            return i + (e - band) / (e - nxt)
    return 0.0


def transfer_term(term: float, u_old: float, free: float, lo: float, hi: float) -> float:
    """The transfer term for which ``free + term`` clamps to ``u_old`` (the old law's clamped
    output), as close to ``term`` as possible; ``free``: the new law's output without it."""
    if lo < u_old < hi:
        return u_old - free
    if u_old >= hi:
        return max(term, hi - free)
    return min(term, lo - free)


@dataclass(frozen=True)
class PredictiveStep(SwitchingPIStep):
    """One update of form ``predictive``."""

    predicted: float = 0.0  # y_p[k], degC
    braking: int = 0  # +1 / -1 while at the actuator limit towards the setpoint, else 0
    gain: float = 1.0  # the learnt plant gain relative to the map
    transfer: float = 0.0  # b[k], V

    def telemetry(self) -> dict[str, object]:
        return {**super().telemetry(), "predicted_degC": f"{self.predicted:.3f}",
                "braking": self.braking, "learnt_gain": f"{self.gain:.3f}"}


class PredictiveSwitchingPI(SwitchingLaw):
    """Switching PI on the Smith-predicted temperature; call :meth:`update` once per sample."""

    summary = ("the three PI laws on the Smith-predicted temperature, with "
               "a predictive brake and a learnt gain")

    config_type = PredictiveConfig
    #: its predictor starts at rest and learns the gain from the samples: a step check from a
    #: held state first runs it there (10 learn_time of 3 s)
    settle_time = 30.0
    tuner = "pt326_identification.tuning.predictive_tuner:tune_predictive"
    config: PredictiveConfig

    def __init__(self, config: PredictiveConfig | None = None) -> None:
        super().__init__(config or PredictiveConfig())

    def reset(self, output: float = 0.0, error: float | None = None) -> None:
        super().reset(output, error)
        c = self.config
        kp = c.kp[self._region]
        self._integral = c.clamp(self._u - (0.0 if error is None else kp * error))
        self._transfer = 0.0
        self._braking = self._pulse = self._pulse_hint = 0
        self._step_size = 1.0
        self._ambient: float | None = None
        self._setpoint: float | None = None
        self._fall_scale = 1.0  # the learnt scale of tau(0)
        self._bank: FallBank | None = None
        self._new_predictor(1.0)

    def _new_predictor(self, gain: float) -> None:
        """A model at rest from the next sample, with ``gain`` as the learning's prior."""
        c = self.config
        self._predictor = SmithPredictor(
            c.sample_time, c.sensor_lag, c.delay_samples, c.measurement_filter,
            learn_time=c.learn_time if c.learn_gain else 0.0,
            gain=min(max(gain, c.gain_min), c.gain_max), gain_limits=(c.gain_min, c.gain_max))

    @property
    def _gain(self) -> float:
        return self._predictor.gain

    @property
    def fall_time_scale(self) -> float:
        """The learnt scale of the model's time constant at 0 V (1 before any fall)."""
        return self._fall_scale

    def forget_history(self) -> None:
        """After a gap: the predictor starts again at the next sample, no previous error."""
        super().forget_history()
        self._bank = None
        self._new_predictor(self._gain)

    def reconfigure(self, config: PredictiveConfig) -> None:
        """New gains or model at run time: the transfer term keeps the output continuous."""
        old = self.config
        if self._e_prev is not None:  # (divided by the decay the next sample applies first)
            region = min(self._region, config.regions - 1)
            self._transfer += (old.kp[min(self._region, old.regions - 1)]
                               - config.kp[region]) * self._e_prev / self._decay(config)
        gain = self._gain
        super().reconfigure(config)
        model = ("sensor_lag", "delay_samples", "measurement_filter", "learn_gain",
                 "learn_time", "gain_min", "gain_max")
        if any(getattr(config, n) != getattr(old, n) for n in model):
            self._bank = None
            self._new_predictor(gain)
        if not (config.learn_fall_time and old.learn_fall_time) or \
                (config.fall_scale_min, config.fall_scale_max) != (old.fall_scale_min,
                                                                   old.fall_scale_max):
            self._end_fall()
            self._fall_scale = 1.0

    @staticmethod
    def _decay(c: PredictiveConfig) -> float:
        """exp(-Ts/T_b): what is left of the transfer term after one sample."""
        return math.exp(-c.sample_time / c.bumpless_decay) if c.bumpless_decay > 0 else 1e-12

    # ---- the model -------------------------------------------------------------------------
    @property
    def _model_ambient(self) -> float:
        """The ambient the model runs towards: measured at the first setpoint, else the map's."""
        return self.config.feedforward_temperatures[0] if self._ambient is None else \
            self._ambient

    @property
    def _bang_limits(self) -> tuple[float, float]:
        """(the limit a bang runs at, the opposite one) for the step in hand."""
        c = self.config
        return (c.output_max, c.output_min) if self._braking > 0 else (c.output_min, c.output_max)

    def model_temperature(self, u: float) -> float:
        """T_model(u) = T_amb + g (T_map(u) - T_map(0)): where input ``u`` settles."""
        ambient = self._model_ambient
        return ambient + self._gain * self._rise(u)

    def holding_input(self, temperature: float, gain: float | None = None) -> float:
        """u_ff(r) with the learnt gain (or ``gain``) and the measured ambient."""
        c = self.config
        ambient = self._model_ambient
        g = self._gain if gain is None else gain
        return c.feedforward(c.map_temperature(0.0) + (temperature - ambient) / g)

    def _tau(self, u: float) -> float:
        """tau(u) of the model: the law's, at 0 V scaled by the learnt fall scale."""
        c = self.config
        return c.time_constant(u) * (self._fall_scale if u <= c.output_min else 1.0)

    def _end_fall(self) -> None:
        """The fall's bank ends: its best member goes on as the model, its scale is kept."""
        if self._bank is not None:
            self._fall_scale = self._bank.scale
            self._predictor = self._bank.nearest
            self._bank = None

    def _rise(self, u: float) -> float:
        """R(u) = T_map(u) - T_map(0): the map's rise over ambient at input ``u``."""
        c = self.config
        return c.map_temperature(min(u, c.heater_input_max)) - c.map_temperature(0.0)

    def _predict(self, measurement: float) -> float:
        """Advance the model by the sample that passed (input u[k-1]), then y_p[k]; the
        integrator follows the learnt gain (it holds u_ff(r) as the gain sees it)."""
        p, c = self._predictor, self.config
        ambient = self._model_ambient
        if self._bank is not None:  # a fall at 0 V: its time constant is being learnt
            self._bank.advance(c.time_constant(self._u), ambient, self._rise(self._u))
            predicted = self._bank.predict(measurement)
            self._fall_scale, self._predictor = self._bank.scale, self._bank.nearest
            return predicted
        if p.started:
            p.advance(self._tau(self._u), ambient, self._rise(self._u))
        before = self._gain
        p.learning = not self._braking  # a bang's slope is not the hold's gain
        predicted = p.predict(measurement)
        if self._setpoint is not None and self._gain != before:
            self._integral = c.clamp(self._integral + self.holding_input(self._setpoint)
                                     - self.holding_input(self._setpoint, before))
        return predicted

    # ---- setpoint changes ------------------------------------------------------------------
    def _new_setpoint(self, setpoint: float, measurement: float, predicted: float) -> None:
        """The integrator preset and whether to brake."""
        c = self.config
        self._end_fall()
        if self._setpoint is None:
            if self._u <= c.output_min and self._ambient is None:
                self._ambient = measurement  # at rest with the heater off: the ambient
                self._integral = self.holding_input(setpoint)
            else:
                self._integral += self.holding_input(setpoint) - self.holding_input(predicted)
        else:
            self._integral += self.holding_input(setpoint) - self.holding_input(self._setpoint)
        self._integral = c.clamp(self._integral)
        step = setpoint - predicted
        self._braking = self._pulse = self._pulse_hint = 0
        self._step_size = max(abs(step), 1e-6)
        if c.brake_threshold > 0 and abs(step) >= c.brake_threshold:
            self._braking = 1 if step > 0 else -1
        if self._braking < 0 and c.learn_fall_time and self._predictor.started:
            self._bank = FallBank(self._predictor, self._fall_scale,
                                  (c.fall_scale_min, c.fall_scale_max))
        self._setpoint = setpoint

    def _still_braking(self, setpoint: float, predicted: float, limited: bool) -> bool:
        """At the limit until y_p, one command ahead, reaches the setpoint."""
        if not self._braking or limited:
            return False
        c = self.config
        limit = c.output_max if self._braking > 0 else c.output_min
        ambient = self._model_ambient
        slope = self._predictor.slope(self._tau(limit), ambient, self._rise(limit))
        ahead = predicted + c.brake_lookahead * slope
        return self._braking * (setpoint - ahead) > 0

    # ---- one sample ------------------------------------------------------------------------
    # ---- the brake pulse (brake_pulse) -----------------------------------------------------
    def _pulse_plan(self, setpoint: float, bang: int, pulse: int,
                    lead: float | None = None, end: float | None = None
                    ) -> tuple[float, float]:
        """The model rolled forward: ``bang`` more samples at the limit, ``pulse`` at the
        opposite one, then the holding input (``lead``: one sample at that value first;
        ``end``: one after the bang's): (overshoot degC, samples until it stays in the 2 %
        band)."""
        c = self.config
        limit, other = self._bang_limits
        ambient = self._model_ambient
        hold = self._hold(setpoint)
        segments = [(1, self._tau(v), self._rise(v)) for v in (lead,) if v is not None]
        segments.append((bang, self._tau(limit), self._rise(limit)))
        segments += [(1, self._tau(v), self._rise(v)) for v in (end,) if v is not None]
        segments += [(pulse, self._tau(other), self._rise(other)),
                     (1, self._tau(hold), self._rise(hold))]
        tail = max(30, math.ceil(6.0 * (c.sensor_lag + c.transport_delay) / c.sample_time))
        out = self._predictor.rollout(segments, ambient, bang + pulse + tail + (
            lead is not None) + (end is not None))
        over = max(self._braking * (y - setpoint) for y in out)
        return over, settling_samples(out, setpoint, 0.02 * self._step_size)

    def _hold(self, setpoint: float) -> float:
        """The holding input of ``setpoint`` within the output's limits (a plan's last
        segment)."""
        return self.config.clamp(self.holding_input(setpoint))

    @property
    def _tolerance(self) -> float:
        """The overshoot a plan may have (degC): pulse_overshoot of the step."""
        return self.config.pulse_overshoot / 100.0 * self._step_size

    def _shortest_pulse(self, setpoint: float, bang: int, hint: int,
                        lead: float | None = None, longest: int = PULSE_MAX,
                        end: float | None = None) -> tuple[int, float] | None:
        """(the shortest pulse after ``bang`` more samples (``lead``, ``end``: and one at that
        value before, after them) that overshoots at most pulse_overshoot, its settling
        samples); None if none within ``longest`` samples. The overshoot falls as the pulse
        grows: searched from ``hint``."""
        tol = self._tolerance
        j = max(0, hint)
        over, settle = self._pulse_plan(setpoint, bang, j, lead, end)
        if over <= tol:
            while j > 0:
                o, st = self._pulse_plan(setpoint, bang, j - 1, lead, end)
                if o > tol:
                    break
                j, settle = j - 1, st
            return j, settle
        while j < longest:
            j += 1
            over, settle = self._pulse_plan(setpoint, bang, j, lead, end)
            if over <= tol:
                return j, settle
        return None

    def _least_overshoot_pulse(self, setpoint: float) -> int:
        """When no pulse keeps the overshoot within pulse_overshoot (the sensor's lag already
        holds more heat than any input can take back): the shortest pulse whose overshoot is
        within a tenth of the tolerance of the least any pulse up to PULSE_MAX gives. A longer
        one takes nothing more off the peak and only undershoots after it."""
        overs = [self._pulse_plan(setpoint, 0, j)[0] for j in range(PULSE_MAX + 1)]
        least = min(overs)
        return next(j for j, o in enumerate(overs) if o <= least + 0.1 * self._tolerance)

    def _partial_bang_values(self) -> list[float]:
        """The values a sample that carries a fraction of the bang takes, the most bang
        first: other + f (limit - other) for f of SWITCH_FRACTIONS."""
        limit, other = self._bang_limits
        return [other + f * (limit - other) for f in sorted(SWITCH_FRACTIONS, reverse=True)]

    def _bang_end(self, setpoint: float, now) -> tuple[float, tuple[int, float]] | None:
        """The sample that ends a bang, carrying as much of it as the plan allows: (its
        value, the plan after it), or None (the bang ends at the sample's start). A sampled
        law cannot switch between samples, but one sample at a value between the limits does
        nearly what a switch within it would (the heater integrates it), so the bang's end
        is not rounded down to a whole sample: the largest fraction f of SWITCH_FRACTIONS
        (the value other + f (limit - other)) after which the shortest pulse still keeps the
        overshoot within pulse_overshoot and settles no later than ending now."""
        hint = now[0] if now else self._pulse_hint
        base = now[1] if now else PULSE_UNSETTLED
        # a fraction of one more sample of bang needs at most the pulse of a whole one (a
        # few samples more than now's): searched that far, so a fraction that cannot be
        # brought back costs BANG_AHEAD rollouts, not PULSE_MAX (the sample's time budget)
        longest = min(PULSE_MAX, hint + BANG_AHEAD)
        for value in self._partial_bang_values():
            plan = self._shortest_pulse(setpoint, 0, hint, value, longest)
            if plan is not None and plan[1] <= base:
                return value, plan
        return None

    def _pulse_end(self, setpoint: float, now) -> float | None:
        """The pulse's last sample, carrying as little of it as the plan needs: the value
        hold + f (other - hold) with the smallest f of SWITCH_FRACTIONS after which the
        hold overshoots at most pulse_overshoot and settles no later than a whole sample;
        None: a whole sample of the pulse."""
        other = self._bang_limits[1]
        hold, tol = self._hold(setpoint), self._tolerance
        for f in sorted(SWITCH_FRACTIONS):
            value = hold + f * (other - hold)
            over, settle = self._pulse_plan(setpoint, 0, 0, value)
            if over <= tol and settle <= now[1]:
                return value
        return None

    def _bang_settles_sooner(self, setpoint: float, now) -> bool:
        """Whether a longer bang (1..BANG_AHEAD more samples, each with its shortest pulse)
        settles sooner than ending it now: looked at that far, not one sample, because a
        sample more of bang can gain nothing until a few more do (the settling is counted
        in whole samples)."""
        hint = now[0] if now else self._pulse_hint
        for more in range(1, BANG_AHEAD + 1):
            later = self._shortest_pulse(setpoint, more, hint)
            if later is None:
                return False  # a longer bang cannot be brought back: end it now
            if now is None or now[1] == PULSE_UNSETTLED or later[1] < now[1]:
                if more == 1:
                    self._pulse_hint = later[0]
                return True
            hint = later[0]
        return False

    def _next_end_settles_sooner(self, setpoint: float, now, end) -> bool:
        """Whether a whole sample more of bang, then the next sample's best partial one,
        settles sooner than the best end of the bang at this sample (``end``, else ``now``):
        the choice the next sample will have, weighed as this one's is. (Whole samples of
        bang ahead, :meth:`_bang_settles_sooner`, miss it: on a 2 degC step their plans
        settled 5-15 samples later than the same bang ended by a fraction.)"""
        best = end[1][1] if end is not None else now[1] if now is not None else PULSE_UNSETTLED
        if best == PULSE_UNSETTLED:
            return False
        hint = end[1][0] if end is not None else now[0]
        longest = min(PULSE_MAX, hint + BANG_AHEAD)
        for value in self._partial_bang_values():  # each pulse the next one's hint
            plan = self._shortest_pulse(setpoint, 1, hint, longest=longest, end=value)
            if plan is not None:
                if plan[1] < best:
                    return True
                hint = plan[0]
        return False

    def _pulse_command(self, setpoint: float) -> float | None:
        """brake_pulse: the limit (bang on), the opposite limit (the pulse) or None (the PI
        takes over), decided on the model's rollout at every sample of a bang."""
        limit, other = self._bang_limits
        now = self._shortest_pulse(setpoint, 0, self._pulse_hint)
        if self._pulse:  # in the pulse: until a hold from here overshoots no more
            if now is None:  # none is enough: on while a longer pulse overshoots less
                self._pulse += 1
                return other if self._pulse <= PULSE_MAX and \
                    self._least_overshoot_pulse(setpoint) > 0 else None
            self._pulse_hint = now[0]
            if now[0] == 1:  # its last sample
                end = self._pulse_end(setpoint, now)
                return other if end is None else end
            return other if now[0] > 0 else None
        if self._bang_settles_sooner(setpoint, now):
            return limit
        end = self._bang_end(setpoint, now)
        if self._next_end_settles_sooner(setpoint, now, end):
            return limit
        if end is not None:  # the bang's last, partial sample; then the plan goes on
            self._end_fall()
            self._pulse, self._pulse_hint = 1, end[1][0]
            return end[0]
        if now is not None and now[0] == 0:
            return None
        # a pulse: the planned one, or (none is enough: the bang ran long) the pulse that
        # overshoots least, re-planned at every sample
        self._end_fall()  # the fall's bank learns tau(0) only: the pulse is not at 0 V
        self._pulse, self._pulse_hint = 1, now[0] if now else PULSE_MAX
        return other

    # ---- one sample ------------------------------------------------------------------------
    def update(self, setpoint: float, measurement: float,
               applied: float | None = None) -> PredictiveStep:
        check_finite(setpoint, measurement)
        limited = self._track_applied(applied)
        predicted = self._predict(measurement)
        if setpoint != self._setpoint:
            self._new_setpoint(setpoint, measurement, predicted)
        c = self.config
        if c.brake_pulse and self._braking and not limited:
            u = self._pulse_command(setpoint)
        elif self._still_braking(setpoint, predicted, limited):
            u = c.output_max if self._braking > 0 else c.output_min
        else:
            u = None
        if u is None:
            self._braking = self._pulse = 0
            self._end_fall()
            return self._pi_step(setpoint, measurement, predicted, limited)
        old, e = self._region, setpoint - predicted
        region = region_of(self._u, c.region_bounds, old, c.hysteresis)
        self._u, self._e_prev, self._region, self._transfer = u, e, region, 0.0
        return self._step(u, region, setpoint - measurement, predicted, 0.0, u, old)

    def _pi_step(self, setpoint: float, measurement: float, predicted: float,
                 limited: bool) -> PredictiveStep:
        c = self.config
        e = setpoint - predicted
        e_prev = 0.0 if self._e_prev is None else self._e_prev
        old = self._region
        region = region_of(self._u, c.region_bounds, old, c.hysteresis)
        kp, ki, ts = c.kp[region], c.ki[region], c.sample_time
        held = self._integral
        b = self._transfer * self._decay(c)
        if region != old:  # bumpless: the new law continues the old one's output
            u_old = c.clamp(c.kp[old] * e + held + b)
            b = transfer_term(b, u_old, kp * e + held, c.output_min, c.output_max)
        integral = held + ki * ts / 2 * (e + e_prev)
        v = kp * e + integral + b
        u = c.clamp(v)
        if limited or (v != u and (v - u) * e > 0):  # held off by the bench, or clamped
            integral = held                          # with the error pushing further out
        self._integral, self._transfer = c.clamp(integral), b
        self._u, self._e_prev, self._region = u, e, region
        return self._step(u, region, setpoint - measurement, predicted, kp * e, v, old)

    def _step(self, u, region, error, predicted, proportional, v, old) -> PredictiveStep:
        return PredictiveStep(output=u, region=region, error=error, proportional=proportional,
                              integral=self._integral, unsaturated=v, switched=region != old,
                              predicted=predicted, braking=self._braking, gain=self._gain,
                              transfer=self._transfer)
