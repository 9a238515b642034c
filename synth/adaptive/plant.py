"""The X-Y table of Pilastro, Oboe & Shimono 2016, sec. 3, with the patient's hand on its grip rod.

Two independent direct-drive linear axes (X carries the Y stage), low friction and back-drivable,
about 40 cm x 40 cm of travel, 1 ms control period, optical linear encoders. The hand grips the
rod, so the table moves its axis masses plus the arm's endpoint inertia Lambda(x), a full 2 x 2
matrix that depends on where the hand is (:mod:`synth.adaptive.arm`):

    (diag(m_X, m_Y) + Lambda(x)) dv/dt = f_motor + f_human - b v - F_c tanh(v / v_s)

(friction per axis), Lambda evaluated once per control period at the period's start position,
integrated with semi-implicit Euler at ``plant_substeps`` sub-steps of a 1 ms zero-order-hold
command. The motor force saturates at ``force_limit_n``; the workspace ends are hard stops
(position clipped, velocity zeroed). Encoders quantise position to ``encoder_resolution_m``; the
controller's velocity is the encoder backward difference through a first-order low-pass.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from synth.adaptive.arm import endpoint_inertia_nb, pack_arm_params
from synth.adaptive.params import load_plant_params

#: Order of the packed plant-parameter vector handed to the compiled loop; the arm's
#: :data:`synth.adaptive.arm.ARM_KEYS` follow from index ``len(PLANT_KEYS)``.
PLANT_KEYS = ("mass_x_kg", "mass_y_kg", "viscous_friction_n_s_per_m", "coulomb_friction_n",
              "coulomb_smoothing_m_per_s", "force_limit_n", "encoder_resolution_m", "velocity_filter_alpha",
              "workspace_x_m", "workspace_y_m", "dt_s", "plant_substeps")
_ARM0 = len(PLANT_KEYS)


def pack_plant_params(human: dict, *, plant: dict | None = None) -> np.ndarray:
    """Plant parameters as a float vector: :data:`PLANT_KEYS` (table axes), then the arm on the rod.

    Parameters
    ----------
    human : dict
        The patient's parameters (:func:`synth.adaptive.params.load_human_params`); their arm's
        segments and shoulder give the endpoint inertia (:func:`synth.adaptive.arm.pack_arm_params`).
    plant : dict, optional
        Overrides :func:`load_plant_params`.
    """
    p = load_plant_params() if plant is None else plant
    dt = p["control_period_s"]
    # first-order low-pass discretised exactly: y += alpha (u - y), alpha = 1 - exp(-2 pi fc dt)
    alpha = 1.0 - math.exp(-2.0 * math.pi * p["velocity_filter_cutoff_hz"] * dt)
    values = {"mass_x_kg": p["moving_mass_x_kg"], "mass_y_kg": p["moving_mass_y_kg"],
              "viscous_friction_n_s_per_m": p["viscous_friction_n_s_per_m"],
              "coulomb_friction_n": p["coulomb_friction_n"], "coulomb_smoothing_m_per_s": p["coulomb_smoothing_m_per_s"],
              "force_limit_n": p["force_limit_n"], "encoder_resolution_m": p["encoder_resolution_m"],
              "velocity_filter_alpha": alpha, "workspace_x_m": p["workspace_x_m"], "workspace_y_m": p["workspace_y_m"],
              "dt_s": dt, "plant_substeps": p["plant_substeps"]}
    return np.concatenate([np.array([values[k] for k in PLANT_KEYS], dtype=float), pack_arm_params(human)])


def quantise_encoder(x_m: np.ndarray, resolution_m: float) -> np.ndarray:
    """Linear-encoder reading: position rounded to the nearest count of ``resolution_m``."""
    return np.round(np.asarray(x_m) / resolution_m) * resolution_m


@njit(cache=True, error_model="numpy")
def plant_step_nb(pos_m, vel_m_per_s, force_n, plant_p):
    """Advance both axes by one control period under constant ``force_n`` (motor + human), in place.

    Parameters
    ----------
    pos_m, vel_m_per_s : ndarray, shape (2,)
        True position and velocity, updated in place.
    force_n : ndarray, shape (2,)
        Total applied force (saturated motor command plus human force), held over the period.
    plant_p : ndarray
        :func:`pack_plant_params`.
    """
    n_sub = int(plant_p[11])
    h = plant_p[10] / n_sub
    b = plant_p[2]
    fc = plant_p[3]
    vs = plant_p[4]
    lxx, m12, lyy = endpoint_inertia_nb(pos_m[0], pos_m[1], plant_p, _ARM0)
    m11 = plant_p[0] + lxx
    m22 = plant_p[1] + lyy
    det = m11 * m22 - m12 * m12
    for _ in range(n_sub):
        f0 = force_n[0] - b * vel_m_per_s[0] - fc * math.tanh(vel_m_per_s[0] / vs)
        f1 = force_n[1] - b * vel_m_per_s[1] - fc * math.tanh(vel_m_per_s[1] / vs)
        acc0 = (m22 * f0 - m12 * f1) / det
        acc1 = (m11 * f1 - m12 * f0) / det
        for axis in range(2):
            v = vel_m_per_s[axis] + h * (acc0 if axis == 0 else acc1)
            x = pos_m[axis] + h * v
            upper = plant_p[8 + axis]
            if x < 0.0:
                x = 0.0
                v = 0.0
            elif x > upper:
                x = upper
                v = 0.0
            vel_m_per_s[axis] = v
            pos_m[axis] = x


def simulate_plant(pos0_m: np.ndarray, vel0_m_per_s: np.ndarray, force_n: np.ndarray, plant_p: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop response to a force sequence (pure: inputs are copied).

    Parameters
    ----------
    pos0_m, vel0_m_per_s : ndarray, shape (2,)
    force_n : ndarray, shape (n_samples, 2)
        Force held over each control period.

    Returns
    -------
    pos_m, vel_m_per_s : ndarray, shape (n_samples, 2)
        State at the end of each period.
    """
    pos = np.array(pos0_m, dtype=float)
    vel = np.array(vel0_m_per_s, dtype=float)
    out_p = np.empty((force_n.shape[0], 2))
    out_v = np.empty_like(out_p)
    for k in range(force_n.shape[0]):
        plant_step_nb(pos, vel, np.ascontiguousarray(force_n[k], dtype=float), plant_p)
        out_p[k] = pos
        out_v[k] = vel
    return out_p, out_v
