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
    """(e^(A h), int_0^h e^(A s) ds B)."""
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n] = a * h, b * h
    e = expm(m)
    return e[:n, :n], e[:n, n]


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
    num0, den = ss2tf(transition, g0[:, None], c[None, :], np.zeros((1, 1)))
    num1, _ = ss2tf(transition, g1[:, None], c[None, :], np.zeros((1, 1)))
    num = np.r_[num0[0], 0.0] + np.r_[0.0, num1[0]]
    return ZohFilter(num, np.asarray(den, float), d)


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
