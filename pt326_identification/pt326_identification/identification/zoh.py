"""Exact zero-order-hold discretisation of a delayed linear system, and its response by
``scipy.signal.lfilter`` (linear cost in the record length). No ROS.

A continuous system ``dx/dt = A x + B v``, ``y = C x`` whose input is the held input delayed,
``v(t) = u(t - theta)``, with ``u[k]`` held over ``[t_k, t_k + Ts)`` and ``y[k]`` sampled at
``t_k`` (the driver's timing: ``y[k]`` depends on ``u[..k-1]``). With ``theta = d Ts + phi``,
``0 <= phi < Ts``, the delayed input over one sample interval is ``u[k-d-1]`` for the first
``phi`` seconds and ``u[k-d]`` for the rest, so exactly::

    x[k+1] = Phi x[k] + G1 u[k-d-1] + G0 u[k-d]
    Phi = e^(A Ts),  G0 = int_0^(Ts-phi) e^(A s) ds B,  G1 = e^(A (Ts-phi)) int_0^phi e^(A s) ds B

(the matrix exponentials of the augmented matrix ``[[A, B], [0, 0]]``), whose transfer
function ``C (zI - Phi)^-1 (G0 + G1 z^-1) z^-d`` is what :func:`zoh_filter` returns and
:func:`delayed_response` runs through ``lfilter`` from rest. For a first-order lag it is the
modified z-transform of the textbooks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.signal import lfilter, ss2tf


@dataclass(frozen=True)
class ZohFilter:
    """``y = z^-delay_samples b(z^-1)/a(z^-1) u`` (coefficients in powers of z^-1)."""

    b: np.ndarray
    a: np.ndarray
    delay_samples: int


def _hold(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^(A h), int_0^h e^(A s) ds B): in closed form for the structures of
    :mod:`process_models` (diagonal: lags in parallel; 2x2 lower triangular: two lags in
    series), by the matrix exponential of the augmented matrix otherwise. (The closed forms
    also keep LAPACK out of the fit's inner loop, where its thread start-up on a busy machine
    costs more than the arithmetic.)"""
    n = a.shape[0]
    if (n == 1 or (n == 2 and a[0, 1] == 0)) and np.all(np.diag(a) < 0):
        return _lags(a, b, h)
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = a * h, b * h
    e = expm(m)
    return e[:n, :n], e[:n, n]


def _lags(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed form of :func:`_hold` for one lag, two in parallel or two in series."""
    d = np.diag(a)
    e = np.exp(d * h)
    integral = -np.expm1(d * h) / -d  # int_0^h e^(a s) ds, per diagonal entry
    phi, gamma = np.diag(e), b * integral
    if a.shape[0] == 2 and a[1, 0] != 0:
        a1, a2, c = d[0], d[1], a[1, 0]
        if abs(a1 - a2) <= 1e-6 * abs(a1):  # a double pole
            phi[1, 0] = c * h * e[0]
            gamma[1] += c * b[0] * (e[0] * (a1 * h - 1) + 1) / a1 ** 2
        else:
            phi[1, 0] = c * (e[0] - e[1]) / (a1 - a2)
            gamma[1] += c * b[0] / (a1 - a2) * (integral[0] - integral[1])
    return phi, gamma


def _transfer(phi: np.ndarray, g: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``C (zI - Phi)^-1 G`` as (numerator, denominator) in powers of z^-1 (same length)."""
    if phi.shape[0] == 1:
        return np.array([0.0, c[0] * g[0]]), np.array([1.0, -phi[0, 0]])
    if phi.shape[0] == 2:
        # rows of adj(zI - Phi) G: z G - [[p22, -p12], [-p21, p11]] G, as coefficients
        first = np.array([0.0, g[0], -phi[1, 1] * g[0] + phi[0, 1] * g[1]])
        second = np.array([0.0, g[1], phi[1, 0] * g[0] - phi[0, 0] * g[1]])
        den = np.array([1.0, -(phi[0, 0] + phi[1, 1]),
                        phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]])
        return c[0] * first + c[1] * second, den
    num, den = ss2tf(phi, g[:, None], c[None, :], np.zeros((1, 1)))
    return num[0], np.asarray(den, float)


def zoh_filter(a, b, c, theta: float, sample_time: float) -> ZohFilter:
    """The exact discretisation above for the state-space (A, B, C) with dead time theta."""
    a, b, c = (np.atleast_2d(np.asarray(a, float)), np.asarray(b, float).ravel(),
               np.asarray(c, float).ravel())
    ts = float(sample_time)
    d = int(math.floor(theta / ts + 1e-9))
    phi = min(max(theta - d * ts, 0.0), ts)
    phi_rest, g0 = _hold(a, b, ts - phi)
    phi_part, g_phi = _hold(a, b, phi)
    transition = phi_rest @ phi_part
    g1 = phi_rest @ g_phi
    num0, den = _transfer(transition, g0, c)
    num1, _ = _transfer(transition, g1, c)
    num = np.r_[num0, 0.0] + np.r_[0.0, num1]
    return ZohFilter(num, den, d)


def delayed_response(filt: ZohFilter, v: np.ndarray) -> np.ndarray:
    """The filter's response to the deviation input ``v`` (zero before the record: at rest)."""
    y = lfilter(filt.b, filt.a, v)
    d = filt.delay_samples
    if d <= 0:
        return y
    out = np.zeros_like(y)
    if d < len(y):
        out[d:] = y[:len(y) - d]
    return out
