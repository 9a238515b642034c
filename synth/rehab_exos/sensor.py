"""The strain-gauge torque sensor: non-axial moment cross-talk (sec. 2.2, Table 4, eqs. 5-10), noise, encoder.

The sensor of joint i (J1, J2, J4, which carry it, sec. 2.1; the tendon-driven J3 reads ``tau_s + noise``)
reads ``tau_s + S(phi) |M_na| + noise``, where ``M_na`` is the part of the
moment transmitted through the joint that is off the joint axis and ``phi`` its direction in the
link frame. ``S(phi)`` comes from Table 4 (least-squares slope through zero of reading against
applied moment at each of the four angles, interpolated periodically). The ANN of eq. 10 removes
the part due to gravity at the current pose; what it leaves is a residual of relative size
``sqrt(1 - R^2)`` of that part (R = 0.99, sec. 2.2), plus all of the part due to the user's load
and the link dynamics, which the ANN never saw (it was trained on static poses).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from synth.rehab_exos.params import section

#: Two unit vectors spanning the plane normal to each joint axis (link frames), for the angle phi.
PLANE_BASES = np.array([[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
                        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
#: Resolution of the tabulated S(phi) handed to the compiled loop.
LOOKUP_POINTS = 360


def table4_slopes() -> tuple[np.ndarray, np.ndarray]:
    """Angles (deg) and sensitivity per angle: slope through zero of Table 4's readings vs applied moment."""
    ct = section("joints", "crosstalk")
    applied = ct["applied_n_m"]
    readings = ct["readings_n_m"]
    slopes = readings.T @ applied / float(applied @ applied)
    return ct["angles_deg"], slopes


def sensitivity_lookup(n: int = LOOKUP_POINTS) -> np.ndarray:
    """S(phi) on ``n`` equal steps of [0, 360) deg, periodic linear interpolation of :func:`table4_slopes`."""
    ang, s = table4_slopes()
    phi = np.arange(n) * 360.0 / n
    return np.interp(phi, np.append(ang, 360.0), np.append(s, s[0]))


def ann_residual_fraction() -> float:
    """``sqrt(1 - R^2)`` of the ANN fit (sec. 2.2)."""
    r = section("joints", "crosstalk")["ann_regression_r"]
    return math.sqrt(max(0.0, 1.0 - r * r))


@numba.njit(cache=True, error_model="numpy")
def crosstalk(moment, joint, lookup):
    """``S(phi) |M_na|`` for the moment through ``joint`` (link frame, shape (3,)); returns (value, phi)."""
    e1 = PLANE_BASES[joint, 0]
    e2 = PLANE_BASES[joint, 1]
    m1 = moment[0] * e1[0] + moment[1] * e1[1] + moment[2] * e1[2]
    m2 = moment[0] * e2[0] + moment[1] * e2[1] + moment[2] * e2[2]
    mag = math.sqrt(m1 * m1 + m2 * m2)
    phi = math.atan2(m2, m1) % (2.0 * math.pi)
    n = lookup.shape[0]
    x = phi / (2.0 * math.pi) * n
    i = int(x) % n
    f = x - math.floor(x)
    s = lookup[i] * (1.0 - f) + lookup[(i + 1) % n] * f
    return s * mag, phi


def encoder_step_rad(counts_per_rev: float, gear_ratio: float) -> float:
    """Quantisation of the motor angle at the joint output, ``2 pi / (counts N)``."""
    return 2.0 * math.pi / (counts_per_rev * gear_ratio)
