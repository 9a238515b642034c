"""Joint torque controllers JTFC1-3 (eqs. 29-37), their gains (eq. 40, Table 7) and saturation (eq. 22).

All laws act on gravity-excluded quantities (sec. 4.2: "the torque sensor readings and the
commanded motor torques exclude the gravity compensation term u_g"): ``tau_s`` below is the
sensor torque plus G(D theta_m) and ``u_f`` the motor torque minus it (eqs. 29-30). Sign
convention: ``tau_s = k (theta - theta_m)`` (eq. 13), the transmission pushes the motor with
``+tau_s`` and the link with ``-tau_s``, so the motor equation is eq. 19.

Gains in Table 7 units (see ``controller.toml``): ``kp = K_p I_m / k`` (1) and ``kd = K_d I_m / k``
(s), with the error dynamics ``e'' + (c/I_i + K_d) e' + (k/I_i + K_p) e = 0`` of eq. 33.
"""

from __future__ import annotations

import numba
import numpy as np

from synth.rehab_exos.params import read_param_table, section

CONTROLLERS = ("JTFC1", "JTFC2", "JTFC3")
#: Integer codes used by the compiled simulation ("OFF": motors unpowered, for tests of the bare plant).
CONTROLLER_CODE = {**{name: i for i, name in enumerate(CONTROLLERS)}, "OFF": 3}


@numba.njit(cache=True, error_model="numpy")
def jtfc1(tau_d_des, tau_d_des_dot, tau_hat, tau_dot_hat, tau_l_hat, tau_d_hat, theta_m_dot_hat, kp, kd,
          motor_inertia, link_inertia, motor_viscous):
    """Eq. 31: desired torque, state feedback and unmodelled-dynamics compensation (Kalman estimates).

    ``u_f = -(I_m / I_i) tau^D + kd e' + kp e + (I_m / M) tau_l^ + b_m theta_m' - tau_d^``, with
    ``e = tau_s^ - tau^D``, ``e' = tau_s'^ - tau^D'`` and ``I_m / I_i = 1 + I_m / M``. Eq. 32 sets
    ``tau^D' = 0`` (a constant desired torque); a rendered wall's ``tau^D`` changes at the rate of
    the motion, so its rate ``tau_d_des_dot`` is kept in ``e'`` (0 reproduces eq. 32). ``tau^D''``
    (eq. 31) is taken as 0.
    """
    ratio = motor_inertia / link_inertia
    e = tau_hat - tau_d_des
    return (-(1.0 + ratio) * tau_d_des + kd * (tau_dot_hat - tau_d_des_dot) + kp * e + ratio * tau_l_hat
            + motor_viscous * theta_m_dot_hat - tau_d_hat)


@numba.njit(cache=True, error_model="numpy")
def jtfc2(tau_d_des, tau_d_des_dot, tau_s, tau_s_dot, kp, kd, motor_inertia, link_inertia):
    """Eq. 35 (Hashimoto, generalised): desired torque and state feedback only, ``e' = tau_s' - tau^D'``
    as in :func:`jtfc1`."""
    ratio = motor_inertia / link_inertia
    return -(1.0 + ratio) * tau_d_des + kd * (tau_s_dot - tau_d_des_dot) + kp * (tau_s - tau_d_des)


@numba.njit(cache=True, error_model="numpy")
def jtfc3(tau_d_des, tau_s, tau_s_dot, kp, kd):
    """Eq. 37 (Ott et al., passivity based) with ``I_m / I_theta = 1 + kp``:
    ``u_f = -(I_m / I_theta) tau^D - (1 - I_m / I_theta) tau_s - kd tau_s'`` (Table 7 kd on tau_s')."""
    return -(1.0 + kp) * tau_d_des + kp * tau_s + kd * tau_s_dot


def felt_motor_load(controller: str, kp: np.ndarray, joint: dict) -> dict[str, np.ndarray]:
    """What each joint's torque loop leaves of the motor side at low frequency, as the user feels it at the link.

    With ``tau^D = 0`` JTFC2 (eq. 35), JTFC3 (eq. 37) and J3's PD loop command ``u_f = kp tau_s + kd tau_s'``;
    the motor equation (eq. 19, ``I_m theta_m'' + b_m theta_m' + f = u_f + tau_s``) then gives, below the
    loop's bandwidth, ``tau_s = (I_m theta'' + b_m theta' + f) / (1 + kp)``: the motor's inertia, viscous loss
    and Coulomb friction divided by ``1 + kp``. JTFC1 (eq. 31) feeds the filter's load and disturbance
    estimates forward, which cancel them (its J3 is the PD loop). Returns ``inertia_kg_m2``,
    ``viscous_n_m_s_per_rad`` and ``coulomb_n_m``, shape (4,).
    """
    share = 1.0 / (1.0 + np.asarray(kp, dtype=float))
    if controller == "JTFC1":
        share = share * np.array([0.0, 0.0, 1.0, 0.0])
    return {"inertia_kg_m2": joint["motor_inertia_kg_m2"] * share,
            "viscous_n_m_s_per_rad": joint["motor_viscous_n_m_s_per_rad"] * share,
            "coulomb_n_m": joint["static_friction_n_m"] * share}


@numba.njit(cache=True, error_model="numpy")
def saturate(tau_m, theta_m_dot, gear_ratio, torque_constant, winding_resistance, supply_voltage, max_torque):
    """Eq. 22 at the joint output: ``N k_c (-V - N k_v w) / R < tau_m < N k_c (V - N k_v w) / R``
    (``w`` the motor speed at the output, ``k_v = k_c`` in SI units), and the current limit ``max_torque``."""
    back_emf = gear_ratio * torque_constant * theta_m_dot
    hi = gear_ratio * torque_constant * (supply_voltage - back_emf) / winding_resistance
    lo = gear_ratio * torque_constant * (-supply_voltage - back_emf) / winding_resistance
    hi = min(hi, max_torque)
    lo = max(lo, -max_torque)
    if hi < lo:  # beyond the no-load speed: only braking torque is available
        hi = lo
    return min(max(tau_m, lo), hi)


def reduced_inertia(link_inertia, motor_inertia):
    """``I_i = I_l I_m / (I_l + I_m)`` (eq. 14)."""
    return link_inertia * motor_inertia / (link_inertia + motor_inertia)


def gains_from_design(d, w0_hz, *, k, c, link_inertia, motor_inertia, with_transmission_damping: bool = False):
    """Table 7 units from a desired error polynomial ``s^2 + d w0 s + w0^2`` (eqs. 33 / 40).

    ``kp = (w0^2 - k / I_i) I_m / k``; ``kd = (d w0 - c / I_i) I_m / k`` when
    ``with_transmission_damping`` (the exact match of eq. 33), else ``d w0 I_m / k`` (the form the
    printed Table 7 values follow).
    """
    w0 = 2 * np.pi * np.asarray(w0_hz, dtype=float)
    ii = reduced_inertia(np.asarray(link_inertia, dtype=float), motor_inertia)
    kp = (w0**2 - k / ii) * motor_inertia / k
    kd = (np.asarray(d, dtype=float) * w0 - (c / ii if with_transmission_damping else 0.0)) * motor_inertia / k
    return kp, kd


def jtfc3_damping_ratio(w0_hz, *, k, c):
    """Eq. 38: ``2 zeta w0 = c (1/I_theta + 1/M)`` and ``w0^2 = k (1/I_theta + 1/M)`` give ``zeta = c w0 / (2 k)``."""
    return c * 2 * np.pi * np.asarray(w0_hz, dtype=float) / (2 * k)


def table7_gains(name: str) -> dict[str, np.ndarray]:
    """``d, w0_hz, kp, kd`` of Table 7 for one controller, joints J1, J2, J4."""
    return {k: np.asarray(e["value"], dtype=float) for k, e in read_param_table("controller")["table7"][name].items()}


def theoretical_gains(link_inertia_kg_m2) -> list[dict]:
    """Eq. 40 gains next to the Table 7 ones, per controller and joint (J1, J2, J4).

    JTFC1 / JTFC2: the ITAE polynomial (d = 3.2, eq. 40) at the Table 7 omega_0, exact match of
    eq. 33 (transmission damping included); also the Table 7 reading (printed d and omega_0).
    JTFC3 has one degree of freedom (eq. 38): the damping ratio follows from omega_0.
    """
    j = section("joints", "actuated")
    itae = section("controller", "common")["itae_damping"]
    rows = []
    for name in CONTROLLERS:
        t7 = table7_gains(name)
        kw = dict(k=j["k_n_m_per_rad"], c=j["c_n_m_s_per_rad"], link_inertia=np.asarray(link_inertia_kg_m2),
                  motor_inertia=j["motor_inertia_kg_m2"])
        kp_read, kd_read = gains_from_design(t7["d"], t7["w0_hz"], **kw)
        if name == "JTFC3":
            d_theory = jtfc3_damping_ratio(t7["w0_hz"], k=j["k_n_m_per_rad"], c=j["c_n_m_s_per_rad"])
            kp_th = kp_read
            kd_th = kp_read * j["c_n_m_s_per_rad"] / j["k_n_m_per_rad"]  # eq. 37: (1 - I_m/I_theta) C_t K_t^-1
        else:
            d_theory = np.full(3, itae)
            kp_th, kd_th = gains_from_design(d_theory, t7["w0_hz"], with_transmission_damping=True, **kw)
        for i, joint in enumerate(("J1", "J2", "J4")):
            rows.append({"controller": name, "joint": joint, "d": float(t7["d"][i]), "w0_hz": float(t7["w0_hz"][i]),
                         "kp": float(t7["kp"][i]), "kd_s": float(t7["kd"][i]),
                         "kp_from_d_w0": float(kp_read[i]), "kd_from_d_w0_s": float(kd_read[i]),
                         "d_theoretical": float(d_theory[i]), "kp_theoretical": float(kp_th[i]),
                         "kd_theoretical_s": float(kd_th[i])})
    return rows


def wall_force(penetration_m, penetration_rate_m_s, *, stiffness_n_per_m, damping_n_s_per_m):
    """Eq. 39: ``F = K_x (x - x_d) + D_x x'`` inside the wall (``x >= x_d``), 0 outside.

    The force is the one the user must push with (along the wall's inward normal); the damping
    opposes penetration (the paper prints ``- D_x x'`` with the opposite orientation of x).
    """
    pen = np.asarray(penetration_m, dtype=float)
    f = stiffness_n_per_m * pen + damping_n_s_per_m * np.asarray(penetration_rate_m_s, dtype=float)
    return np.where(pen >= 0, np.maximum(f, 0.0), 0.0)


@numba.njit(cache=True, error_model="numpy")
def wall_force_scalar(pen, pen_rate, stiffness, damping):
    """Compiled :func:`wall_force` for one sample."""
    if pen < 0.0:
        return 0.0
    f = stiffness * pen + damping * pen_rate
    return f if f > 0.0 else 0.0
