"""How good a fitted model is: fit %, parameter standard errors, residual whiteness, and the
choice between structures. No ROS.

* **fit %** (NRMSE fit): ``100 (1 - ||y - y_model|| / ||y - mean(y)||)``; 100 is perfect, 0 is
  no better than the mean.
* **standard errors** from the Jacobian J of the residuals at the optimum:
  ``cov = s^2 (J^T J)^-1`` with ``s^2 = SSR / (N - p)``. They assume white residuals: when the
  whiteness test fails they are optimistic (the report says so).
* **residual whiteness**: the Ljung-Box statistic ``Q = N (N + 2) sum_k r_k^2 / (N - k)``
  over lags 1..M of the residual's autocorrelation, against chi^2(M) at the 1 % level,
  **judged against the measurement noise**. At Ts = 0.1 s a bench is sampled some 100 times
  per time constant, so any model error, however small, is a slow wave that fills the
  autocorrelation at lags 1..20 (r_k near 1) and Ljung-Box rejects with p = 0: on the
  simulated bench every fit did, at 99.5 % fit, and a note that always fires is skipped. What
  a user needs to know is whether the model left structure that is *larger than the noise*:
  the residual e = n + s (white noise n, structure s); n's variance is half that of e's
  sample-to-sample difference (s, slow, hardly moves in a sample), so
  ``noise = std(diff e) / sqrt 2`` and ``structure = sqrt(max(0, var e - noise^2))``.
  The residual is called white when Ljung-Box accepts; when it rejects but the structure is
  no larger than the noise (:data:`STRUCTURE_TO_NOISE`), or than half a point of fit % (0.5 %
  of the output's standard deviation, :data:`STRUCTURE_TO_SIGNAL`: a noise-free record's
  0.006 degC), it is "coloured, below the noise" and no note is raised; only structure above
  both is "not white", a note that means
  the model misses something (e.g. one linear model per region on a staircase that comes back
  down: the time constant follows the level). Decimating the residual instead was rejected:
  the decimation factor that whitens the noise-free part depends on the plant's time
  constants, and a decimated test still rejects a tiny slow error.
* **choice between structures**: the highest validation fit after a penalty of
  :data:`POINTS_PER_PARAMETER` percentage points per parameter beyond FOPDT's three, so an
  extra parameter has to earn its place (SOPDT must beat FOPDT by 1 point, the two parallel
  lags by 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

POINTS_PER_PARAMETER = 1.0
BASE_PARAMETERS = 3  # FOPDT
WHITENESS_LEVEL = 0.01
#: structure in the residual (RMS) above this times the noise's standard deviation ...
STRUCTURE_TO_NOISE = 1.0
#: ... and above this fraction of the output's standard deviation (half a point of fit %) is
#: a note
STRUCTURE_TO_SIGNAL = 0.005


@dataclass(frozen=True)
class WhitenessTest:
    lags: int
    statistic: float  # Ljung-Box Q
    p_value: float
    largest_autocorrelation: float  # max |r_k|, k = 1..lags
    band: float  # 2.58 / sqrt(N): 99 % band of a white residual's r_k
    noise_std: float = 0.0  # the white part's standard deviation (see the module)
    structure_rms: float = 0.0  # the rest of the residual, RMS
    signal_std: float = 0.0  # the output's standard deviation (0: not known)

    @property
    def white(self) -> bool:
        return self.p_value >= WHITENESS_LEVEL

    @property
    def structure_above_noise(self) -> bool:
        """The model left structure larger than the measurement noise: worth a note."""
        return (not self.white and self.structure_rms > STRUCTURE_TO_NOISE * self.noise_std
                and self.structure_rms > STRUCTURE_TO_SIGNAL * self.signal_std)

    def describe(self) -> str:
        if self.white:
            verdict = "residual white"
        elif self.structure_above_noise:
            verdict = (f"residual not white: structure left behind, RMS {self.structure_rms:.3g}"
                       f" against noise {self.noise_std:.3g}")
        else:
            verdict = (f"residual coloured but below the noise or half a point of fit "
                       f"(structure RMS "
                       f"{self.structure_rms:.3g}, noise {self.noise_std:.3g})")
        return (f"{verdict} (Ljung-Box Q {self.statistic:.3g} over lags 1-"
                f"{self.lags}, p {self.p_value:.2g}; max |r_k| {self.largest_autocorrelation:.2f}"
                f", 99 % band {self.band:.2f})")

    def as_dict(self) -> dict:
        return {"white": bool(self.white), "lags": self.lags,
                "ljung_box_q": float(self.statistic), "p_value": float(self.p_value),
                "max_abs_autocorrelation": float(self.largest_autocorrelation),
                "band_99": float(self.band), "noise_std": float(self.noise_std),
                "signal_std": float(self.signal_std),
                "structure_rms": float(self.structure_rms),
                "structure_above_noise": bool(self.structure_above_noise)}


def noise_and_structure(residual, noise_std: float | None = None) -> tuple[float, float]:
    """(noise standard deviation, RMS of the rest) of a residual (see the module);
    ``noise_std``: the noise when known (e.g. from a record at rest)."""
    e = np.asarray(residual, dtype=float)
    e = e - e.mean()
    if len(e) < 3:
        return 0.0, 0.0
    noise = float(np.std(np.diff(e)) / math.sqrt(2)) if noise_std is None else float(noise_std)
    return noise, math.sqrt(max(0.0, float(np.mean(e ** 2)) - noise ** 2))


def whiteness_test(residual, lags: int = 20, noise_std: float | None = None,
                   signal_std: float = 0.0) -> WhitenessTest:
    """Ljung-Box on ``residual``, with its noise and structure (see the module);
    ``signal_std``: the output's standard deviation (structure below half a point of fit %
    is no note)."""
    e = np.asarray(residual, dtype=float)
    e = e - e.mean()
    n = len(e)
    m = max(1, min(lags, n // 5))
    denom = float(e @ e)
    noise, structure = noise_and_structure(e, noise_std)
    if denom == 0 or n < 10:
        return WhitenessTest(m, 0.0, 1.0, 0.0, 2.58 / math.sqrt(max(n, 1)), noise, structure,
                             signal_std)
    spectrum = np.fft.rfft(e, 2 * n)
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:m + 1] / denom
    r = acf[1:m + 1]
    q = float(n * (n + 2) * np.sum(r ** 2 / (n - np.arange(1, m + 1))))
    return WhitenessTest(m, q, float(chi2.sf(q, m)), float(np.max(np.abs(r))),
                         2.58 / math.sqrt(n), noise, structure, float(signal_std))


def covariance(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray | None:
    """``s^2 (J^T J)^-1`` with ``s^2 = SSR / (N - p)``; None where J^T J is singular."""
    n, p = jacobian.shape
    s2 = float(residual @ residual) / max(n - p, 1)
    try:
        return s2 * np.linalg.inv(jacobian.T @ jacobian)
    except np.linalg.LinAlgError:
        return None


def standard_errors(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Per parameter; ``inf`` where the data do not determine it (singular J^T J)."""
    cov = covariance(jacobian, residual)
    if cov is None:
        return np.full(jacobian.shape[1], math.inf)
    diag = np.diag(cov)
    return np.where(diag >= 0, np.sqrt(np.abs(diag)), math.inf)


def penalised_score(fit: float, parameters: int) -> float:
    return fit - POINTS_PER_PARAMETER * (parameters - BASE_PARAMETERS)


def choose_structure(scores: dict[str, tuple[float, int]]) -> tuple[str, str]:
    """``scores``: structure -> (validation fit %, number of parameters). Returns the winner
    and a sentence saying why."""
    usable = {k: v for k, v in scores.items() if math.isfinite(v[0])}
    if not usable:
        name = next(iter(scores))
        return name, f"no structure has a finite fit; {name} kept"
    ranked = sorted(usable, key=lambda k: (-penalised_score(*usable[k]), usable[k][1]))
    best = ranked[0]
    parts = ", ".join(f"{k} {usable[k][0]:.1f} % ({usable[k][1]} parameters, score "
                      f"{penalised_score(*usable[k]):.1f})" for k in ranked)
    return best, (f"{best} wins on validation fit less {POINTS_PER_PARAMETER:g} point per "
                  f"parameter beyond {BASE_PARAMETERS}: {parts}")
