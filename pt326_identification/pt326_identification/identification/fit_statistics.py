"""How good a fitted model is: fit %, parameter standard errors, residual whiteness, and the
choice between structures. No ROS.

* **fit %** (NRMSE fit): ``100 (1 - ||y - y_model|| / ||y - mean(y)||)``; 100 is perfect, 0 is
  no better than the mean.
* **standard errors** from the Jacobian J of the residuals at the optimum:
  ``cov = s^2 (J^T J)^-1`` with ``s^2 = SSR / (N - p)``. They assume white residuals: when the
  whiteness test fails they are optimistic (the report says so).
* **residual whiteness**: the Ljung-Box statistic ``Q = N (N + 2) sum_k r_k^2 / (N - k)``
  over lags 1..M of the residual's autocorrelation, against chi^2(M) at the 1 % level.
  Output-error fits of real plants usually fail it (the disturbances are coloured); it says
  whether a model has left structure in the residual.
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


@dataclass(frozen=True)
class WhitenessTest:
    lags: int
    statistic: float  # Ljung-Box Q
    p_value: float
    largest_autocorrelation: float  # max |r_k|, k = 1..lags
    band: float  # 2.58 / sqrt(N): 99 % band of a white residual's r_k

    @property
    def white(self) -> bool:
        return self.p_value >= WHITENESS_LEVEL

    def describe(self) -> str:
        verdict = "white" if self.white else "not white"
        return (f"residual {verdict} (Ljung-Box Q {self.statistic:.3g} over lags 1-"
                f"{self.lags}, p {self.p_value:.2g}; max |r_k| {self.largest_autocorrelation:.2f}"
                f", 99 % band {self.band:.2f})")

    def as_dict(self) -> dict:
        return {"white": bool(self.white), "lags": self.lags,
                "ljung_box_q": float(self.statistic), "p_value": float(self.p_value),
                "max_abs_autocorrelation": float(self.largest_autocorrelation),
                "band_99": float(self.band)}


def whiteness_test(residual, lags: int = 20) -> WhitenessTest:
    e = np.asarray(residual, dtype=float)
    e = e - e.mean()
    n = len(e)
    m = max(1, min(lags, n // 5))
    denom = float(e @ e)
    if denom == 0 or n < 10:
        return WhitenessTest(m, 0.0, 1.0, 0.0, 2.58 / math.sqrt(max(n, 1)))
    spectrum = np.fft.rfft(e, 2 * n)
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:m + 1] / denom
    r = acf[1:m + 1]
    q = float(n * (n + 2) * np.sum(r ** 2 / (n - np.arange(1, m + 1))))
    return WhitenessTest(m, q, float(chi2.sf(q, m)), float(np.max(np.abs(r))),
                         2.58 / math.sqrt(n))


def standard_errors(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Per parameter; ``inf`` where the data do not determine it (singular J^T J)."""
    n, p = jacobian.shape
    s2 = float(residual @ residual) / max(n - p, 1)
    try:
        cov = s2 * np.linalg.inv(jacobian.T @ jacobian)
    except np.linalg.LinAlgError:
        return np.full(p, math.inf)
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
