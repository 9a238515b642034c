"""The simulated Rehab-Exos as one object: joints, links, sensors, observers and gains, and a trial runner.

:func:`build_system` reads ``data/params/rehab_exos`` once; :func:`run_trial` runs
:func:`synth.rehab_exos.simulate.simulate_loop` for one controller and one user input and returns
named arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from synth.rehab_exos.controller import CONTROLLER_CODE, table7_gains
from synth.rehab_exos.dynamics import GRAVITY_M_S2, handle_position, inverse_dynamics_path
from synth.rehab_exos.links import LinkModel, average_inertias, link_model
from synth.rehab_exos.observer import acceleration_observer, full_state_filter
from synth.rehab_exos.params import section
from synth.rehab_exos.sensor import ann_residual_fraction, encoder_step_rad, sensitivity_lookup
from synth.rehab_exos.simulate import OUT_CART, OUT_JOINT, simulate_loop

JOINT_KEYS = ("k_n_m_per_rad", "c_n_m_s_per_rad", "motor_inertia_kg_m2", "motor_viscous_n_m_s_per_rad",
              "static_friction_n_m", "friction_velocity_rad_s", "gear_ratio", "kinematic_error_rad", "torque_constant_n_m_per_a",
              "winding_resistance_ohm", "supply_voltage_v", "max_torque_n_m", "torque_noise_n_m")


class ExoSystem(NamedTuple):
    """Everything the compiled loop needs about the device, as arrays over the 4 joints."""

    links: LinkModel
    joint: dict  #: JOINT_KEYS -> ndarray (4,)
    enc_step: np.ndarray  #: (4,) rad
    link_bar: np.ndarray  #: (4,) average link inertia M-bar (kg m^2), from the link model
    dt_s: float
    n_sub: int
    rb_every: int
    alpha: float
    beta_deriv: float
    force_noise_n: float
    kal_ad: np.ndarray
    kal_bd: np.ndarray
    kal_gain: np.ndarray
    acc_ad: np.ndarray
    acc_gain: np.ndarray
    lookup: np.ndarray
    ann_resid: float
    gains: dict  #: controller -> (kp (4,), kd (4,)), J3 the PD loop


def build_system() -> ExoSystem:
    """The device from its parameter files (links, joints, sensors, observers, Table 7 gains)."""
    act, j3 = section("joints", "actuated"), section("joints", "j3")
    joint = {key: np.array([act[key], act[key], j3[key], act[key]]) for key in JOINT_KEYS}
    enc = np.array([encoder_step_rad(p["encoder_counts_per_rev"], p["gear_ratio"]) for p in (act, act, j3, act)])
    links = link_model()
    link_bar = average_inertias(links)
    common = section("controller", "common")
    dt = 1.0 / common["control_rate_hz"]
    kal = section("controller", "kalman")
    aobs = section("controller", "acceleration_observer")
    kal_ad, kal_bd, kal_gain = np.zeros((4, 6, 6)), np.zeros((4, 6)), np.zeros((4, 6, 2))
    acc_ad, acc_gain = np.zeros((4, 3, 3)), np.zeros((4, 3, 2))
    for i in range(4):
        f = full_state_filter(dt_s=dt, k=joint["k_n_m_per_rad"][i], c=joint["c_n_m_s_per_rad"][i],
                              link_inertia=link_bar[i], motor_inertia=joint["motor_inertia_kg_m2"][i],
                              motor_viscous=joint["motor_viscous_n_m_s_per_rad"][i],
                              load_rate_psd=kal["load_rate_psd"], disturbance_rate_psd=kal["disturbance_rate_psd"],
                              torque_noise_n_m=joint["torque_noise_n_m"][i], encoder_step_rad=enc[i])
        kal_ad[i], kal_bd[i], kal_gain[i] = f.ad, f.bd, f.gain
        a = acceleration_observer(dt_s=dt, jerk_psd=aobs["jerk_psd_rad2_s5"], encoder_step_rad=enc[i],
                                  acceleration_noise=aobs["acceleration_noise_rad_s2"])
        acc_ad[i], acc_gain[i] = a.ad, a.gain
    pd3 = section("controller", "j3")
    gains = {}
    for name in CONTROLLER_CODE:
        if name == "OFF":
            gains[name] = (np.zeros(4), np.zeros(4))
            continue
        t7 = table7_gains(name)
        kp = np.array([t7["kp"][0], t7["kp"][1], pd3["kp"], t7["kp"][2]])
        kd = np.array([t7["kd"][0], t7["kd"][1], pd3["kd"], t7["kd"][2]])
        gains[name] = (kp, kd)
    cutoff = common["torque_derivative_cutoff_hz"]
    return ExoSystem(links, joint, enc, link_bar, dt, int(common["substeps"]), int(common["rigid_body_every"]),
                     float(common["alpha"]), float(1.0 - np.exp(-2 * np.pi * cutoff * dt)),
                     float(common["force_sensor_noise_n"]), kal_ad, kal_bd, kal_gain, acc_ad, acc_gain,
                     sensitivity_lookup(), ann_residual_fraction(), gains)


class UserInput(NamedTuple):
    """What the user does in one trial (mode 0: joint impedance; mode 1: hand at the handle, wall)."""

    mode: int
    q_int: np.ndarray  #: (n, 4) intended joint angles (mode 0)
    qd_int: np.ndarray  #: (n, 4)
    k_h: np.ndarray  #: (4,) N m/rad
    b_h: np.ndarray  #: (4,) N m s/rad
    human_noise: np.ndarray  #: (n, 4) unit-SD band-limited noise
    noise0_n_m: float
    noise_frac: float
    arm_on: bool  #: the subject's own arm is simulated, coupled by the cuffs (mode 0)
    h_mass: np.ndarray  #: (4,) the arm's link parameters (:class:`synth.rehab_exos.human.ArmModel`)
    h_com: np.ndarray  #: (4, 3)
    h_inertia: np.ndarray  #: (4, 3)
    tau_ff: np.ndarray  #: (n, 4) N m, the subject's feedforward of their own arm's dynamics along q_int
    arm_cuff_m: float
    k_arm: float
    b_arm: float
    k_gc: float  #: N/m, the grip spring (mode 0 with the arm)
    b_gc: float
    shoulder_offset: np.ndarray  #: (3,) m, the arm's shoulder centre from the exoskeleton's (mode 0 with the arm)
    hand_ref: np.ndarray  #: (n, 3) (mode 1)
    hand_ref_dot: np.ndarray
    k_hand: float
    b_hand: float
    k_grip: float  #: N m/rad, the grip's resistance to turning the handle (mode 1)
    b_grip: float  #: N m s/rad
    m_hand: float  #: kg, the hand's mass moving with the handle (mode 1)
    wall_n: np.ndarray  #: (3,) inward normal
    wall_p: np.ndarray  #: (3,) a point of the surface
    wall_k: float
    wall_d: float
    wall_on: bool


def joint_user(q_int, qd_int, k_h, b_h, human_noise, noise0, noise_frac, *, arm=None, dt_s: float = 1e-3,
               upper_arm_m: float = 0.0, forearm_m: float = 0.0, gravity: float = GRAVITY_M_S2,
               device_ff=None) -> UserInput:
    """A transparency-protocol user: a joint impedance about ``q_int``, acting on the links directly
    or, with ``arm`` (:class:`synth.rehab_exos.human.ArmModel`), on the subject's own arm, which
    also carries the feedforward of its own dynamics along ``q_int`` (an internal model; Shadmehr &
    Mussa-Ivaldi 1994) and reaches the links through the cuffs; ``device_ff`` (n, 4), the learned
    torque that moves the device's links (:func:`synth.rehab_exos.human.device_feedforward`), is added
    to that feedforward."""
    n = q_int.shape[0]
    z3 = np.zeros((n, 3))
    z4 = np.zeros(4)
    if arm is None:
        arm_args = (False, z4, np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((n, 4)), 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros(3))
    else:
        qdd_int = np.gradient(qd_int, dt_s, axis=0)
        ff = inverse_dynamics_path(np.ascontiguousarray(q_int), np.ascontiguousarray(qd_int), qdd_int, arm.mass,
                                   arm.com, arm.inertia, upper_arm_m, forearm_m, float(gravity))
        if device_ff is not None:
            ff = ff + device_ff
        arm_args = (True, arm.mass, arm.com, arm.inertia, ff, arm.arm_cuff_m, arm.k_arm, arm.b_arm, arm.k_grip,
                    arm.b_grip, np.asarray(arm.shoulder_offset_m, dtype=float))
    return UserInput(0, np.ascontiguousarray(q_int), np.ascontiguousarray(qd_int), np.asarray(k_h, float),
                     np.asarray(b_h, float), np.ascontiguousarray(human_noise), float(noise0), float(noise_frac),
                     *arm_args, z3, z3, 0.0, 0.0, 0.0, 0.0, 0.0, np.array([1.0, 0, 0]), np.zeros(3), 0.0, 0.0, False)


def hand_user(hand_ref, hand_ref_dot, *, k_hand, b_hand, wall_n, wall_p, wall_k, wall_d, k_grip=0.0,
              b_grip=0.0, m_hand=0.0) -> UserInput:
    """A haptic-rendering user (hand impedance about ``hand_ref``, grip stiffness about the handle's
    starting orientation) in front of a wall (eq. 39)."""
    n = hand_ref.shape[0]
    z4 = np.zeros((n, 4))
    return UserInput(1, z4, z4, np.zeros(4), np.zeros(4), z4, 0.0, 0.0, False, np.zeros(4), np.zeros((4, 3)),
                     np.zeros((4, 3)), z4, 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros(3), np.ascontiguousarray(hand_ref),
                     np.ascontiguousarray(hand_ref_dot), float(k_hand), float(b_hand), float(k_grip), float(b_grip),
                     float(m_hand),
                     np.asarray(wall_n, float),
                     np.asarray(wall_p, float), float(wall_k), float(wall_d), True)


def run_trial(system: ExoSystem, controller: str, user: UserInput, q0, rng: np.random.Generator, *,
              alpha: float | None = None, gravity: float = GRAVITY_M_S2) -> dict[str, np.ndarray]:
    """One trial; ``alpha`` overrides the JTFC1 compensation weight (0 switches it off).

    Returns
    -------
    dict
        :data:`OUT_JOINT` arrays of shape (n, 4) and :data:`OUT_CART` arrays of shape (n, 3)
        (``ee`` from the measured link angles, see below), plus ``t_s`` (n,). Draws: torque-sensor noise, then force-sensor noise, from ``rng``.
    """
    n = user.q_int.shape[0]
    s = system
    kp, kd = s.gains[controller]
    torque_noise = rng.standard_normal((n, 4)) * s.joint["torque_noise_n_m"]
    force_noise = rng.standard_normal((n, 3)) * s.force_noise_n
    j = s.joint
    joint, cart = simulate_loop(
        n, s.dt_s, s.n_sub, s.rb_every, np.asarray(q0, dtype=float),
        s.links.mass, s.links.com, s.links.inertia, s.links.upper_arm_m, s.links.forearm_m, float(gravity),
        j["k_n_m_per_rad"], j["c_n_m_s_per_rad"], j["motor_inertia_kg_m2"], j["motor_viscous_n_m_s_per_rad"],
        j["static_friction_n_m"], j["friction_velocity_rad_s"], j["gear_ratio"], j["kinematic_error_rad"],
        j["torque_constant_n_m_per_a"],
        j["winding_resistance_ohm"], j["supply_voltage_v"], j["max_torque_n_m"], s.enc_step, s.link_bar,
        CONTROLLER_CODE[controller], kp, kd, s.alpha if alpha is None else float(alpha), s.beta_deriv,
        s.kal_ad, s.kal_bd, s.kal_gain, s.acc_ad, s.acc_gain, s.lookup, s.ann_resid, torque_noise,
        user.mode, user.q_int, user.qd_int, user.k_h, user.b_h, user.human_noise, user.noise0_n_m, user.noise_frac,
        user.arm_on, user.h_mass, user.h_com, user.h_inertia, user.tau_ff, user.arm_cuff_m, user.k_arm, user.b_arm,
        user.k_gc, user.b_gc, user.shoulder_offset,
        user.hand_ref, user.hand_ref_dot, user.k_hand, user.b_hand, user.k_grip, user.b_grip, user.m_hand,
        user.wall_on, user.wall_n, user.wall_p,
        user.wall_k, user.wall_d, force_noise)
    out = {name: joint[i] for i, name in enumerate(OUT_JOINT)}
    out.update({name: cart[i] for i, name in enumerate(OUT_CART)})
    # the handle position the device logs: forward kinematics of its link-angle estimate theta_m + tau_s / k
    # (eq. 18, the recordings' joint angles), the only position measurement of the exoskeleton (Figs. 14-15);
    # it carries the encoder's quantisation, the torque sensor's noise and cross-talk over k, and the
    # harmonic drive's kinematic error, which the true link angles ``theta`` do not
    theta_hat = out["theta_m"] + out["tau_meas"] / j["k_n_m_per_rad"][None]
    out["ee"] = handle_position(theta_hat, upper_arm_m=s.links.upper_arm_m, forearm_m=s.links.forearm_m)
    out["t_s"] = np.arange(n) * s.dt_s
    return out
