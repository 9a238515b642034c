"""Unified compliant controller of Dalla Gasperina et al. 2021 (sec. 3, eqs. 2-14, Table 2).

Outer impedance loop at 1 kHz (eqs. 4, 7, 9-11) produces the torque reference ``tau_r``; the inner
PID loop at 5 kHz on the load-cell torque (eq. 2) with friction feed-forward (eq. 3) turns it into
the motor torque. The virtual damper acts on the absolute velocity (sec. 3.2.1: reference velocity
neglected, damper fixed to the ground). The seven modalities (sec. 3.3) differ only in the weight
factor ``W`` and the gains ``Ks``, ``Kd`` of Table 2.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from synth.elbow.params import load_params


class Modality(enum.Enum):
    """The human-robot interaction modalities of sec. 3.3, valued by the paper's codes (Table 2)."""

    P = "P"              # Passive
    C_PLUS_W = "C+W"     # Active Corrective with Weight counterbalance
    C = "C"              # Active Corrective without Weight counterbalance
    W = "W"              # Active Weight counterbalance
    T = "T"              # Active Transparent
    R = "R"              # Resistive
    CH = "Ch"            # Challenging
    # aliases, the paper's long names
    PASSIVE = "P"
    TRANSPARENT = "T"
    RESISTIVE = "R"
    CHALLENGING = "Ch"

    @classmethod
    def from_code(cls, code: "str | Modality") -> "Modality":
        """The modality of a code ("P", "C+W", "C", "W", "T", "R", "Ch") or a member name."""
        if isinstance(code, cls):
            return code
        for member in cls:
            if code in (member.value, member.name):
                return member
        raise ValueError(f"unknown modality {code!r}; use one of {[m.value for m in cls]}")

    @property
    def code(self) -> str:
        return self.value

    @property
    def file_code(self) -> str:
        """The code as used in file names (``C+W`` -> ``CpW``)."""
        return self.value.replace("+", "p")


class ModalityGains(NamedTuple):
    """One row of Table 2."""

    weight: float                    # W of eq. 11 (fraction)
    stiffness_n_m_per_rad: float     # Ks of eq. 7
    damping_n_m_s_per_rad: float     # Kd of eq. 7


def modality_gains(modality: "Modality | str", *, controller: dict | None = None) -> ModalityGains:
    """Table 2 parameters of a modality, from controller.toml."""
    c = controller if controller is not None else load_params("controller")
    code = Modality.from_code(modality).value
    return ModalityGains(float(c[f"modality.{code}.weight"]), float(c[f"modality.{code}.stiffness_n_m_per_rad"]),
                         float(c[f"modality.{code}.damping_n_m_s_per_rad"]))


def impedance_gains_for_stiffness(stiffness_n_m_per_rad: float, *, alpha: float = 5.0) -> ModalityGains:
    """Ks with ``Kd = Ks / alpha`` (eq. 12, alpha = 5) and no weight compensation."""
    return ModalityGains(0.0, float(stiffness_n_m_per_rad), float(stiffness_n_m_per_rad) / alpha)


def beta_p1(*, a0_rad: float, p2_s: float, p3: float, p4_s: float, p5: float) -> float:
    """Amplitude coefficient ``P1 = A0 / ((P4 - P2)/2)**(P3 + P5)`` (eq. 14)."""
    return a0_rad / ((p4_s - p2_s) / 2.0) ** (p3 + p5)


def beta_trajectory(t_s: np.ndarray, *, p0_rad: float = 0.0, p2_s: float = 0.0, p3: float = 5.0, p4_s: float = 8.0,
                    p5: float = 5.0, a0_rad: float = math.pi / 2) -> np.ndarray:
    """Reference trajectory, symmetric fifth-order beta function (eqs. 13-14).

    ``theta_r(t) = P0 + P1 (t - P2)**P3 (P4 - t)**P5`` for ``P2 <= t <= P4`` and ``P0`` outside, with
    ``P1`` from eq. 14. Defaults are the paper's (Fig. 6): P0 = P2 = 0, P4 = 8 s, A0 = 90 deg,
    P3 = P5 = 5. The peak ``P0 + A0`` is reached at the mid-point when P3 = P5.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Time within the repetition.

    Returns
    -------
    ndarray, shape (n,)
        Reference angle, rad.
    """
    return beta_trajectory_with_velocity(t_s, p0_rad=p0_rad, p2_s=p2_s, p3=p3, p4_s=p4_s, p5=p5, a0_rad=a0_rad)[0]


def beta_trajectory_velocity(t_s: np.ndarray, *, p0_rad: float = 0.0, p2_s: float = 0.0, p3: float = 5.0,
                             p4_s: float = 8.0, p5: float = 5.0, a0_rad: float = math.pi / 2) -> np.ndarray:
    """Time derivative of :func:`beta_trajectory` (eq. 13 differentiated), rad/s."""
    return beta_trajectory_with_velocity(t_s, p0_rad=p0_rad, p2_s=p2_s, p3=p3, p4_s=p4_s, p5=p5, a0_rad=a0_rad)[1]


def beta_trajectory_with_velocity(t_s: np.ndarray, *, p0_rad: float = 0.0, p2_s: float = 0.0, p3: float = 5.0,
                                  p4_s: float = 8.0, p5: float = 5.0, a0_rad: float = math.pi / 2,
                                  ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`beta_trajectory` (eq. 13) and its time derivative, sharing the powers ``(t - P2)**P3`` and ``(P4 - t)**P5``.

    ``d theta_r / dt = P1 (P3 u**(P3 - 1) v**P5 - P5 u**P3 v**(P5 - 1))``, ``u = t - P2``, ``v = P4 - t``.
    """
    t = np.asarray(t_s, dtype=float)
    p1 = beta_p1(a0_rad=a0_rad, p2_s=p2_s, p3=p3, p4_s=p4_s, p5=p5)
    inside = (t >= p2_s) & (t <= p4_s)
    tc = np.clip(t, p2_s, p4_s)
    u, v = tc - p2_s, p4_s - tc
    u_p3, v_p5 = u ** p3, v ** p5
    angle = np.where(inside, p0_rad + p1 * u_p3 * v_p5, p0_rad)
    d = p1 * (p3 * u ** (p3 - 1) * v_p5 - p5 * u_p3 * v ** (p5 - 1))
    return angle, np.where(inside, d, 0.0)


def minimum_jerk(t_s: np.ndarray, *, start_rad: float, stop_rad: float, duration_s: float) -> np.ndarray:
    """Minimum-jerk point-to-point movement (Flash & Hogan 1985), held at the ends outside ``[0, duration]``."""
    tau = np.clip(np.asarray(t_s, dtype=float) / duration_s, 0.0, 1.0)
    return start_rad + (stop_rad - start_rad) * (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)


@njit(cache=True, error_model="numpy")
def impedance_torque_n_m(theta_ref_rad, theta_rad, omega_rad_s, stiffness, damping):
    """Feedback impedance term, eq. 7 with the reference velocity neglected (sec. 3.2.1).

    ``tau_imp = Ks (theta_d - theta) - Kd omega``: the damper acts on the absolute velocity.
    """
    return stiffness * (theta_ref_rad - theta_rad) - damping * omega_rad_s


@njit(cache=True, error_model="numpy")
def compensation_torque_n_m(theta_rad, omega_rad_s, link_viscous_hat, link_mass_moment_hat, weight,
                            arm_mass_moment_hat, g_m_s2):
    """Feed-forward compensation, eq. 9 with eqs. 10 and 11.

    ``tau_comp = f_l_hat omega + m l g cos(theta) + W (m_f l_f + m_h l_h) g cos(theta)``.
    """
    c = math.cos(theta_rad)
    return link_viscous_hat * omega_rad_s + link_mass_moment_hat * g_m_s2 * c + weight * arm_mass_moment_hat * g_m_s2 * c


@njit(cache=True, error_model="numpy")
def friction_feedforward_n_m(omega_rad_s, coulomb_n_m, coulomb_velocity_rad_s, viscous_n_m_s_per_rad):
    """Gearbox friction feed-forward, eq. 3: ``tau_c tanh(omega / omega_c) + f_v omega``."""
    return coulomb_n_m * math.tanh(omega_rad_s / coulomb_velocity_rad_s) + viscous_n_m_s_per_rad * omega_rad_s


@njit(cache=True, error_model="numpy")
def torque_pid_step(pid_state, error_n_m, dt_s, kp, ki, kd, derivative_alpha, integral_limit_n_m):
    """One step of the load-cell torque PID, eq. 2 ``F(s) = Kp + Ki/s + Kd s``.

    The derivative is taken on the error through a first-order filter (``derivative_alpha`` =
    ``1 - exp(-2 pi f_c dt)``); the integral is clamped (anti-windup).

    Parameters
    ----------
    pid_state : ndarray, shape (3,)
        ``[integral, previous error, filtered derivative]``; updated in place.

    Returns
    -------
    float
        PID output torque at the gearbox output, N m.
    """
    pid_state[0] += error_n_m * dt_s
    lim = integral_limit_n_m / ki if ki > 0.0 else 0.0
    if pid_state[0] > lim:
        pid_state[0] = lim
    elif pid_state[0] < -lim:
        pid_state[0] = -lim
    raw = (error_n_m - pid_state[1]) / dt_s
    pid_state[2] += derivative_alpha * (raw - pid_state[2])
    pid_state[1] = error_n_m
    return kp * error_n_m + ki * pid_state[0] + kd * pid_state[2]
