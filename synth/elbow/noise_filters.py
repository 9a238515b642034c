"""Compiled filters and scalings of the elbow simulator's noise processes, the same arithmetic as numpy and scipy.

The simulator draws its noises from a numpy Generator and shapes them with scipy's filters. These
functions do the same operations in the same order in one compiled pass each, without the copies,
validation and temporaries of the library calls (no fused multiply-adds: numba compiles without
fast-math), so they give the same bytes: tests compare them with the library calls they stand for.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def normal_from_standard(z, loc, scale):
    """``loc + scale * z`` in place: what ``Generator.normal(loc, scale)`` returns for the standard normals ``z``.

    numpy's normal is ``loc + scale * standard_normal`` draw by draw (``random_normal`` in its
    distributions), so drawing ``standard_normal`` and scaling gives the same numbers, one pass fewer.
    """
    for i in range(z.size):
        z[i] = loc + scale * z[i]
    return z


@njit(cache=True, error_model="numpy")
def first_order_lowpass(x, beta, gain):
    """``gain * scipy.signal.lfilter([beta], [1, beta - 1], x)``: ``y_k = beta x_k + (1 - beta) y_(k-1)``, from rest.

    scipy's direct form II transposed with ``b`` padded to ``[beta, 0]``: ``y = z + b0 x``,
    ``z = x b1 - y a1``, each output then multiplied by ``gain``.
    """
    b0 = beta
    b1 = 0.0
    a1 = beta - 1.0
    z = 0.0
    out = np.empty(x.size)
    for k in range(x.size):
        xk = x[k]
        y = z + b0 * xk
        z = xk * b1 - y * a1
        out[k] = y * gain
    return out


@njit(cache=True, error_model="numpy")
def _biquad(sos, s, x_cur, z0, z1):
    """One sample through section ``s``: scipy's ``_sosfilt`` operations; returns the output and the new state."""
    x_new = sos[s, 0] * x_cur + z0
    return x_new, sos[s, 1] * x_cur - sos[s, 4] * x_new + z1, sos[s, 2] * x_cur - sos[s, 5] * x_new


@njit(cache=True, error_model="numpy")
def _four_sections(sos, s, x, out):
    """Sections ``s`` to ``s + 3`` over the whole signal, their states kept as scalars (``out`` may be ``x``)."""
    p0 = q0 = p1 = q1 = p2 = q2 = p3 = q3 = 0.0
    for n in range(x.size):
        y, p0, q0 = _biquad(sos, s, x[n], p0, q0)
        y, p1, q1 = _biquad(sos, s + 1, y, p1, q1)
        y, p2, q2 = _biquad(sos, s + 2, y, p2, q2)
        y, p3, q3 = _biquad(sos, s + 3, y, p3, q3)
        out[n] = y
    return out


@njit(cache=True, error_model="numpy")
def _one_section(sos, s, x, out):
    """Section ``s`` over the whole signal (``out`` may be ``x``)."""
    p = q = 0.0
    for n in range(x.size):
        out[n], p, q = _biquad(sos, s, x[n], p, q)
    return out


@njit(cache=True, error_model="numpy")
def sosfilt_tail(sos, x, skip):
    """``scipy.signal.sosfilt(sos, x)[skip:]`` (zero initial state): scipy's cascade, the same operations.

    A section's output depends only on its own input sequence, so the sections are run one after the
    other over the whole signal (four at a time, their states in registers) instead of sample by
    sample through all of them: the same numbers.
    """
    out = x.copy()
    s = 0
    while s + 4 <= sos.shape[0]:
        _four_sections(sos, s, out, out)
        s += 4
    while s < sos.shape[0]:
        _one_section(sos, s, out, out)
        s += 1
    return out[skip:]
