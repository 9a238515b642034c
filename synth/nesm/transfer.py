"""Transfer functions of the RFSEA (Pan et al. 2022, eq. 3, eq. 11, TABLE I).

Polynomials are coefficient arrays, highest power first (``numpy.polyval`` / ``scipy.signal``).
The controller ``C(s)`` maps the torque error to the motor torque ``tau_m`` (the driver turns it
into the current ``tau_m / k_c``); then ``K_s C G_sm - 1 = -(1 + C P)`` with ``P`` of eq. 11.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from synth.nesm.plant import Rfsea


class Poly(NamedTuple):
    num: np.ndarray
    den: np.ndarray

    def __call__(self, s):
        return np.polyval(self.num, s) / np.polyval(self.den, s)


def _den(u: Rfsea) -> np.ndarray:
    n = u.n
    return np.array([n**2 * u.i_m + u.i_s_total, (n + 1) ** 2 * u.b_f + u.b_fc + u.b_s, u.k_s])


def g_sm(u: Rfsea) -> Poly:
    """``theta_s / tau_m`` (eq. 3)."""
    return Poly(np.array([-(u.n + 1.0)]), _den(u))


def g_sq(u: Rfsea) -> Poly:
    """``theta_s / theta_o`` (eq. 3)."""
    n = u.n
    return Poly(np.array([n * (n + 1) * u.i_m, (n + 1) ** 2 * u.b_f + u.b_fc, 0.0]), _den(u))


def g_os(u: Rfsea) -> np.ndarray:
    """``tau_o / theta_s`` at fixed output (eq. 3), a polynomial."""
    return np.array([u.n * u.i_m - u.i_s_total, -u.b_s, -u.k_s])


def g_oq(u: Rfsea) -> np.ndarray:
    """``tau_o / theta_o`` at fixed housing (eq. 3), a polynomial."""
    return np.array([-((u.n + 1) * u.i_m + u.i_cs), -u.b_cg, 0.0])


def identification_unit(u: Rfsea) -> Rfsea:
    """The unit as the identification model of eq. 11 sees it: I_S, I_cs, B_fc, B_s and B_cg set to zero
    (sec. II-E), only I_M and B_F left; Fig. 8a evaluates TABLE I on it (sec. III-A)."""
    return dataclasses.replace(u, i_s=0.0, i_ms=0.0, i_fs=0.0, i_cs=0.0, b_s=0.0, b_fc=0.0, b_cg=0.0)


def identification_plant(u: Rfsea) -> Poly:
    """Eq. 11: ``tau / tau_m = K_s (N + 1) / (N^2 I_M s^2 + (N + 1)^2 B_F s + K_s)``, the model the
    controller is designed on (I_S, I_cs, B_fc, B_s, B_cg neglected, sec. II-E)."""
    n = u.n
    return Poly(np.array([u.k_s * (n + 1)]), np.array([n**2 * u.i_m, (n + 1) ** 2 * u.b_f, u.k_s]))


class TableI(NamedTuple):
    """TABLE I on a frequency grid, complex, shape (n_freq,)."""

    freq_hz: np.ndarray
    tracking_spring: np.ndarray
    tracking_output: np.ndarray
    impedance_spring: np.ndarray
    impedance_output: np.ndarray


def table_i(u: Rfsea, controller, freq_hz, *, loop_delay_s: float = 0.0) -> TableI:
    """The four transfer functions of TABLE I at ``s = j 2 pi f``.

    Parameters
    ----------
    u : Rfsea
    controller : callable
        ``C(s)``, complex, torque error -> motor torque (N m / N m).
    freq_hz : array_like, shape (n_freq,)
    loop_delay_s : float
        Pure delay in the loop (computation and hold of the digital controller), ``exp(-s T)``.
    """
    f = np.asarray(freq_hz, dtype=float)
    s = 2j * np.pi * f
    c = controller(s) * np.exp(-s * loop_delay_s)
    ksgsm = u.k_s * g_sm(u)(s)
    track_s = ksgsm * c / (ksgsm * c - 1.0)
    ratio = -np.polyval(g_os(u), s) / u.k_s
    track_o = ratio * track_s
    imp_s = u.k_s * g_sq(u)(s) / (ksgsm * c - 1.0)
    imp_o = ratio * imp_s + np.polyval(g_oq(u), s)
    return TableI(f, track_s, track_o, imp_s, imp_o)


def first_crossing(x, y, level: float) -> float:
    """Smallest ``x`` where ``y`` reaches ``level`` (linear interpolation); NaN if it never does on the grid."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    above = np.flatnonzero(y >= level)
    if above.size == 0:
        return float("nan")
    k = int(above[0])
    if k == 0:
        return float(x[0])
    return float(x[k - 1] + (level - y[k - 1]) * (x[k] - x[k - 1]) / (y[k] - y[k - 1]))


def parting_frequency_hz(freq_hz, a, b, *, fraction: float = 0.1, scale: float | None = None) -> float:
    """Lowest frequency where ``| |b| - |a| | / scale`` reaches ``fraction`` (linear interpolation); NaN if it
    never does on the grid. ``scale`` is the normalisation the two amplitude plots share (1 for ``tau / tau_d``,
    K_s for the impedances, "normalized to the spring stiffness", sec. III-A), so the 10 % is of that unit;
    ``None`` takes ``|a|``, the spring curve itself (the relative reading)."""
    ref = np.abs(a) if scale is None else float(scale)
    return first_crossing(freq_hz, np.abs(np.abs(b) - np.abs(a)) / ref, fraction)


def impedance_parting_hz(freq_hz, z_spring, z_output, *, k_s: float | None = None, vector: bool = False,
                         fraction: float = 0.1) -> float:
    """Fig. 8a's impedance parting ("the difference between the two amplitude plots is lower than 10 % under
    22.2 Hz", sec. III-A).

    ``k_s`` given: the normalised reading, ``| |Z_o| - |Z_s| | / K_s``, the difference of the two curves as
    plotted (both normalised by K_s), from the bottom of the grid (:func:`parting_frequency_hz`).
    ``k_s=None``: relative to ``|Z_s|``, taken above the band where the curves agree best, because at low
    frequency the rotor term G_oq is more than 10 % of the small closed-loop ``|Z_s|``; ``vector=True`` then
    takes the complex difference ``|Z_o - Z_s|`` (a reading that also counts the phase, which the amplitude
    plots do not show)."""
    if k_s is not None:
        return parting_frequency_hz(freq_hz, z_spring, z_output, fraction=fraction, scale=k_s)
    f, a, b = (np.asarray(x) for x in (freq_hz, z_spring, z_output))
    dev = (np.abs(b - a) if vector else np.abs(np.abs(b) - np.abs(a))) / np.abs(a)
    lo = int(np.argmin(dev))
    return first_crossing(f[lo:], dev[lo:], fraction)
