"""Coupled robot + human simulation: 5 kHz torque loop, 1 kHz impedance loop and human, outputs at 1 kHz.

One compiled loop (:func:`simulate_kernel`, numba ``@njit(cache=True, error_model="numpy")``) per trial; trials run in a
process pool (:mod:`synth.elbow.protocols`). Every random draw is made in numpy before the loop,
from a generator seeded by ``np.random.SeedSequence(seed, spawn_key=...)`` whose key is recorded, so
the same seed gives the same bytes. Running the loop with ``NUMBA_DISABLE_JIT=1`` gives the pure-Python
reference it is tested against.

Timing of one 1 kHz tick ``k`` (time ``k / 1000`` s): the drive samples encoder, velocity estimate and
load cell; the outer loop computes ``tau_r`` (eqs. 4, 7, 9-11) and holds it; the person updates their
motor command and muscle activations; then five 5 kHz steps of the PID (eq. 2 + eq. 3) and the plant.
Recorded values are those sampled at the start of the tick.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pandas as pd
from numba import njit

from pipeline.io.profile import unit_from_name
from pipeline.io.session import Session, new_metadata
from synth.elbow.controller import (
    Modality,
    ModalityGains,
    beta_trajectory_with_velocity,
    compensation_torque_n_m,
    friction_feedforward_n_m,
    impedance_torque_n_m,
    modality_gains,
    torque_pid_step,
)
from synth.elbow.emg import block_electrode_factors, electrode_pair_emg, electrode_shares
from synth.elbow.human import (
    Subject,
    activation_step,
    active_force_length,
    draw_subject,
    extensor_fibre_length,
    extensor_moment_arm_m,
    flexor_fibre_length,
    flexor_moment_arm_m,
    force_velocity,
    ilc_update,
    cocontraction_update,
    muscle_excitations,
    passive_elbow_torque_n_m,
    prior_feedforward_n_m,
)
from synth.elbow.noise_filters import first_order_lowpass, normal_from_standard
from synth.elbow.normal_draws import standard_normal
from synth.elbow.params import load_params
from synth.elbow.plant import (
    coupling_torque_n_m,
    device_constants,
    encoder_angle_rad,
    end_stop_torque_n_m,
    gravity_torque_n_m,
    plant_step_scalars,
)
from synth.elbow.reflexes import relaxed_stretch_reflex_n_m

#: Output rate (Hz) and inner steps per output sample (5 kHz / 1 kHz, Table 1).
FS_HZ = 1000.0
SUBSTEPS = 5
#: Settling time simulated before t = 0 with the reference and target held (s); chosen, dropped.
PREROLL_S = 1.0

# ---- parameter vector layout (module constants: numba freezes them at compile time) ----
_NAMES = """dt ratio gear_j gear_b coulomb viscous load_coef static_ratio stick_vel backlash lc_k lc_b lc_alpha link_j
link_moment arm_moment g link_visc stop_min stop_max stop_k stop_b counts vel_alpha tau_peak tau_cont thermal_tau
bus_delay kp ki kd d_alpha i_lim ff_tc ff_wc ff_fv fl_hat link_moment_hat arm_moment_hat weight ks kdamp torque_mode
locked human_on voluntary visual delay kp_h kd_h band band_gain learn_rate q_window cc noise_cv f_flex f_ext lopt_f
lopt_e qopt_f qopt_e rf_base rf_peak re_mean tau_act tau_deact fl_width vmax hill_a ecc_max pe_strain pe_shape
q_offset p_damp p_limit p_rate q_min q_max reflex_k reflex_b reflex_kmax slr_delay llr_delay slr_share
cc_gain passive_share ff_retention cc_err_gain cc_retention gravity_angle cc_share_b cc_share_t""".split()
P = {name: i for i, name in enumerate(_NAMES)}
N_PARAMS = len(_NAMES)
(I_DT, I_RATIO, I_GEAR_J, I_GEAR_B, I_COULOMB, I_VISCOUS, I_LOAD_COEF, I_STATIC_RATIO, I_STICK_VEL, I_BACKLASH,
 I_LC_K, I_LC_B, I_LC_ALPHA, I_LINK_J, I_LINK_MOMENT, I_ARM_MOMENT, I_G, I_LINK_VISC, I_STOP_MIN, I_STOP_MAX,
 I_STOP_K, I_STOP_B, I_COUNTS, I_VEL_ALPHA, I_TAU_PEAK, I_TAU_CONT, I_THERMAL_TAU, I_BUS_DELAY, I_KP, I_KI, I_KD,
 I_D_ALPHA, I_I_LIM, I_FF_TC, I_FF_WC, I_FF_FV, I_FL_HAT, I_LINK_MOMENT_HAT, I_ARM_MOMENT_HAT, I_WEIGHT, I_KS,
 I_KDAMP, I_TORQUE_MODE, I_LOCKED, I_HUMAN_ON, I_VOLUNTARY, I_VISUAL, I_DELAY, I_KP_H, I_KD_H, I_BAND, I_BAND_GAIN,
 I_LEARN_RATE, I_Q_WINDOW, I_CC, I_NOISE_CV, I_F_FLEX, I_F_EXT, I_LOPT_F, I_LOPT_E, I_QOPT_F, I_QOPT_E, I_RF_BASE,
 I_RF_PEAK, I_RE_MEAN, I_TAU_ACT, I_TAU_DEACT, I_FL_WIDTH, I_VMAX, I_HILL_A, I_ECC_MAX, I_PE_STRAIN, I_PE_SHAPE,
 I_Q_OFFSET, I_P_DAMP, I_P_LIMIT, I_P_RATE, I_Q_MIN, I_Q_MAX, I_REFLEX_K, I_REFLEX_B, I_REFLEX_KMAX, I_SLR_DELAY,
 I_LLR_DELAY, I_SLR_SHARE, I_CC_GAIN, I_PASSIVE_SHARE, I_FF_RETENTION, I_CC_ERR_GAIN, I_CC_RETENTION,
 I_GRAVITY_ANGLE, I_CC_SHARE_B, I_CC_SHARE_T) = range(N_PARAMS)

#: Rows of the kernel's output array.
OUTPUTS = ("angle_rad", "velocity_rad_s", "torque_n_m", "command_torque_n_m", "link_angle_rad",
           "link_velocity_rad_s", "human_torque_n_m", "activation_biceps", "activation_triceps",
           "excitation_biceps", "excitation_triceps", "drive_torque_n_m", "feedforward_torque_n_m",
           "feedback_torque_n_m", "reflex_torque_n_m", "electrode_activation_biceps", "electrode_activation_triceps")
N_OUT = len(OUTPUTS)


@njit(cache=True, error_model="numpy")
def _muscle_geometry(p, q):
    """Moment arms and active force-length factors ``r_f, r_e, fl_f, fl_e`` at anatomical angle ``q``."""
    r_f = flexor_moment_arm_m(q, p[I_RF_BASE], p[I_RF_PEAK])
    r_e = extensor_moment_arm_m(q, p[I_RE_MEAN])
    fl_f = active_force_length(flexor_fibre_length(q, p[I_QOPT_F], p[I_RF_BASE], p[I_RF_PEAK], p[I_LOPT_F]),
                               p[I_FL_WIDTH])
    fl_e = active_force_length(extensor_fibre_length(q, p[I_QOPT_E], p[I_RE_MEAN], p[I_LOPT_E]), p[I_FL_WIDTH])
    return r_f, r_e, fl_f, fl_e


@njit(cache=True, error_model="numpy")
def _muscle_torque_from(p, q, qd, a_f, a_e, r_f, r_e, fl_f, fl_e):
    """:func:`_muscle_torque` given the geometry :func:`_muscle_geometry` returned for the same ``q``."""
    v_f = -r_f * qd / (p[I_VMAX] * p[I_LOPT_F])
    v_e = r_e * qd / (p[I_VMAX] * p[I_LOPT_E])
    # Passive fibre forces are lumped into the joint-level passive moment (no double counting): a
    # rigid-tendon fibre would be stretched 25 % at mid-range and give several N m of passive torque
    # that real elbows do not show.
    force_f = p[I_F_FLEX] * a_f * fl_f * force_velocity(v_f, p[I_HILL_A], p[I_ECC_MAX])
    force_e = p[I_F_EXT] * a_e * fl_e * force_velocity(v_e, p[I_HILL_A], p[I_ECC_MAX])
    passive = passive_elbow_torque_n_m(q, qd, p[I_P_DAMP], p[I_P_LIMIT], p[I_P_RATE], p[I_Q_MIN], p[I_Q_MAX])
    return force_f * r_f - force_e * r_e + passive


@njit(cache=True, error_model="numpy")
def _muscle_torque(p, q, qd, a_f, a_e):
    """Net muscle + passive elbow torque at anatomical angle ``q`` (Hill model, see synth.elbow.human)."""
    r_f, r_e, fl_f, fl_e = _muscle_geometry(p, q)
    return _muscle_torque_from(p, q, qd, a_f, a_e, r_f, r_e, fl_f, fl_e)


@njit(cache=True, error_model="numpy")
def _copy_into(dest, src):
    """``dest[:] = src`` element by element (a slice assignment compiles numba's shape-check message)."""
    for i in range(dest.size):
        dest[i] = src[i]


@njit(cache=True, error_model="numpy")
def visual_weight(error_rad, band_rad, inside_gain):
    """Weight of the visual correction: ``inside_gain`` at zero error rising linearly to 1 at the band's edge.

    The display shows a tolerance band (Fig. 10 caption, sec. 6.2): inside it the person is on target
    and corrects little; outside they correct fully.
    """
    if band_rad <= 0.0:
        return 1.0
    x = abs(error_rad) / band_rad
    if x >= 1.0:
        return 1.0
    return inside_gain + (1.0 - inside_gain) * x


@njit(cache=True, error_model="numpy")
def simulate_kernel(p, reference, display, display_velocity, plan, plan_velocity, ff_index, tau_open, tau_ext,
                    lc_noise, noise_f, noise_t, feedforward0, rep_len, n_pre, prior):
    """Simulate the coupled robot + human; see the module docstring for the timing.

    Parameters
    ----------
    p : tuple of N_PARAMS floats (or ndarray)
        Parameter vector (layout ``P``).
    reference : ndarray, shape (n,)
        Robot reference ``theta_r`` at 1 kHz (pre-roll included).
    display, display_velocity : ndarray, shape (n,)
        The target shown on the screen and its velocity (used only when ``visual``).
    plan, plan_velocity : ndarray, shape (n,)
        The person's own plan (what their reflexes hold them to).
    ff_index : ndarray of int64, shape (n,)
        Index into the feed-forward profile at each sample (the person's own clock).
    tau_open : ndarray, shape (n,)
        Torque reference used instead of the impedance loop when ``torque_mode`` (N m).
    tau_ext : ndarray, shape (5 n,)
        External torque on the link (N m), at 5 kHz.
    lc_noise : ndarray, shape (5 n,)
        Load-cell noise (N m), at 5 kHz, before the amplifier's low-pass.
    noise_f, noise_t : ndarray, shape (n,)
        Unit-variance motor-noise processes of the flexor / extensor commands.
    feedforward0 : ndarray, shape (rep_len,)
        Feed-forward torque profile the person starts with.
    rep_len : int
        Samples per repetition (learning happens at the end of each).
    n_pre : int
        Pre-roll samples: the first repetition starts at sample ``n_pre``.
    prior : ndarray, shape (rep_len,)
        The person's own-limb feed-forward, toward which what they learn decays (:func:`synth.elbow.human.ilc_update`).

    Returns
    -------
    out : ndarray, shape (N_OUT, n)
        Rows named by ``OUTPUTS``.
    feedforward : ndarray, shape (rep_len,)
        The feed-forward profile after the last repetition.
    """
    n = reference.size
    dt = p[I_DT]
    out = np.zeros((N_OUT, n))
    # the plant's state [theta_g, omega_g, theta_l, omega_l] as scalars, so that the loop keeps it in registers
    theta_g = reference[0]
    omega_g = 0.0
    theta_l = reference[0]
    omega_l = 0.0
    pid = np.zeros(3)
    ff = feedforward0.copy()
    rec = np.zeros(rep_len)
    cc_learned = np.zeros(rep_len)
    rec_err = np.zeros(rep_len)
    link_j = p[I_LINK_J]
    ratio = p[I_RATIO]
    counts = p[I_COUNTS]
    enc_prev = encoder_angle_rad(theta_g, counts, ratio)
    vel = 0.0
    heat = 0.0
    a_f = 0.0
    a_e = 0.0
    delay = int(p[I_DELAY])
    d_s = int(p[I_SLR_DELAY])
    d_l = int(p[I_LLR_DELAY])
    window = int(p[I_Q_WINDOW])
    bus = int(p[I_BUS_DELAY])
    human_on = p[I_HUMAN_ON] > 0.5
    voluntary = p[I_VOLUNTARY] > 0.5
    visual = p[I_VISUAL] > 0.5
    locked = p[I_LOCKED] > 0.5
    total_moment = p[I_LINK_MOMENT] + p[I_ARM_MOMENT]
    lc_meas = 0.0
    cmd_hist = np.zeros(bus + 1)
    q = r_f = r_e = fl_f = fl_e = 0.0
    for k in range(n):
        # ---- 1 kHz: sensors (load cell through its amplifier), outer impedance loop
        theta_hat = enc_prev  # the encoder read at the end of the last 5 kHz step (the gear has not moved since)
        if p[I_TORQUE_MODE] > 0.5:
            tau_r = tau_open[k]
        else:
            tau_r = (impedance_torque_n_m(reference[k], theta_hat, vel, p[I_KS], p[I_KDAMP])
                     + compensation_torque_n_m(theta_hat, vel, p[I_FL_HAT], p[I_LINK_MOMENT_HAT], p[I_WEIGHT],
                                               p[I_ARM_MOMENT_HAT], p[I_G]))
        if tau_r > p[I_TAU_PEAK]:
            tau_r = p[I_TAU_PEAK]
        elif tau_r < -p[I_TAU_PEAK]:
            tau_r = -p[I_TAU_PEAK]
        # fieldbus: the drive receives the set-point ``bus`` cycles after the real-time unit computed it
        for b in range(bus):
            cmd_hist[b] = cmd_hist[b + 1]
        cmd_hist[bus] = tau_r
        tau_drive_ref = cmd_hist[0] if k >= bus else tau_r
        out[0, k] = theta_hat
        out[1, k] = vel
        out[2, k] = lc_meas
        out[3, k] = tau_r
        out[4, k] = theta_l
        out[5, k] = omega_l
        # ---- 1 kHz: the person
        if human_on:
            kr = k - n_pre
            j = kr % rep_len if kr >= 0 else 0
            jf = ff_index[k]
            fb = 0.0
            rs = 0.0
            rl = 0.0
            err = 0.0
            q = theta_l + p[I_Q_OFFSET]
            r_f, r_e, fl_f, fl_e = _muscle_geometry(p, q)
            if voluntary:
                if visual:
                    kv = max(k - delay, 0)
                    e = display[kv] - out[0, kv]
                    w = visual_weight(e, p[I_BAND], p[I_BAND_GAIN])
                    fb = w * (p[I_KP_H] * e + p[I_KD_H] * (display_velocity[kv] - out[1, kv]))
                    err = w * abs(e)
                # stretch reflexes toward the person's own plan, gain scaled by the muscles' activation
                # (automatic gain scaling): short-latency (spinal) and long-latency (transcortical) parts
                k_eq = p[I_REFLEX_K] * (a_f * r_f * p[I_F_FLEX] * fl_f + a_e * r_e * p[I_F_EXT] * fl_e)
                if k_eq > p[I_REFLEX_KMAX]:
                    k_eq = p[I_REFLEX_KMAX]
                b_eq = p[I_REFLEX_B] * k_eq
                ks_ = max(k - d_s, 0)
                kl_ = max(k - d_l, 0)
                rs = p[I_SLR_SHARE] * (k_eq * (plan[ks_] - out[4, ks_]) + b_eq * (plan_velocity[ks_] - out[5, ks_]))
                rl = (1.0 - p[I_SLR_SHARE]) * (k_eq * (plan[kl_] - out[4, kl_])
                                               + b_eq * (plan_velocity[kl_] - out[5, kl_]))
                tau_des = ff[jf] + fb + rs + rl
                tau_ff = ff[jf]
                # co-contraction: a base level, a part learned from the error's size and antagonist
                # co-activation growing with the net torque wanted (added to both groups, so the net
                # torque is unchanged)
                cc = p[I_CC] + cc_learned[jf] + p[I_CC_GAIN] * abs(tau_des)
            else:
                # told to relax (Passive): no voluntary corrections, no learning; the person still expresses a
                # share of their own-limb feed-forward (they "help" the robot a little), and the stretched
                # group's spinal stretch reflex, which an instruction cannot switch off, resists the stretch
                tau_ff = p[I_PASSIVE_SHARE] * ff[jf]
                cc = p[I_CC] + p[I_CC_GAIN] * abs(tau_ff)
                ks_ = max(k - d_s, 0)
                rs = relaxed_stretch_reflex_n_m(out[5, ks_], max(tau_ff, 0.0) + cc, max(-tau_ff, 0.0) + cc,
                                                p[I_REFLEX_K], p[I_REFLEX_B], p[I_REFLEX_KMAX])
                tau_des = tau_ff + rs
            u_f, u_e = muscle_excitations(tau_ff, tau_des - tau_ff, cc, r_f * p[I_F_FLEX] * fl_f, r_e * p[I_F_EXT] * fl_e)
            u_f *= 1.0 + p[I_NOISE_CV] * noise_f[k]
            u_e *= 1.0 + p[I_NOISE_CV] * noise_t[k]
            u_f = min(max(u_f, 0.0), 1.0)
            u_e = min(max(u_e, 0.0), 1.0)
            a_f = activation_step(a_f, u_f, 1.0 / 1000.0, p[I_TAU_ACT], p[I_TAU_DEACT])
            a_e = activation_step(a_e, u_e, 1.0 / 1000.0, p[I_TAU_ACT], p[I_TAU_DEACT])
            out[7, k] = a_f
            out[8, k] = a_e
            # what the electrodes see: the sampled muscle's share of its group's co-contraction is the person's own
            s_b, s_t = electrode_shares(tau_ff, tau_des - tau_ff, cc, p[I_CC_SHARE_B], p[I_CC_SHARE_T])
            out[15, k] = a_f * s_b
            out[16, k] = a_e * s_t
            out[9, k] = u_f
            out[10, k] = u_e
            out[12, k] = tau_ff
            out[13, k] = fb
            out[14, k] = rs + rl
            if kr >= 0 and voluntary:
                # feedback-error learning: every correction teaches the feed-forward at the time the
                # command that needed it was issued, i.e. advanced by its own latency (one time base)
                if jf - delay >= 0:
                    rec[jf - delay] += fb
                    rec_err[jf - delay] += err
                if jf - d_s >= 0:
                    rec[jf - d_s] += rs
                if jf - d_l >= 0:
                    rec[jf - d_l] += rl
                if j == rep_len - 1:
                    # copied into the arrays the loop holds: an array variable reassigned inside the loop
                    # makes numba count its references at every use (atomic increments, each tick)
                    if p[I_LEARN_RATE] > 0.0:
                        _copy_into(ff, ilc_update(ff, rec, p[I_LEARN_RATE], window, prior, p[I_FF_RETENTION]))
                    if p[I_CC_ERR_GAIN] > 0.0:
                        _copy_into(cc_learned, cocontraction_update(cc_learned, rec_err, p[I_CC_ERR_GAIN], window,
                                                                    p[I_CC_RETENTION]))
                    rec[:] = 0.0
                    rec_err[:] = 0.0
        # ---- 5 kHz: torque loop and plant
        for s in range(SUBSTEPS):
            i = SUBSTEPS * k + s
            tau_lc = coupling_torque_n_m(theta_g, omega_g, theta_l, omega_l, p[I_LC_K], p[I_LC_B], p[I_BACKLASH])
            lc_meas += p[I_LC_ALPHA] * (tau_lc + lc_noise[i] - lc_meas)  # amplifier's first-order low-pass
            u = (torque_pid_step(pid, tau_drive_ref - lc_meas, dt, p[I_KP], p[I_KI], p[I_KD], p[I_D_ALPHA], p[I_I_LIM])
                 + friction_feedforward_n_m(vel, p[I_FF_TC], p[I_FF_WC], p[I_FF_FV]))
            limit = p[I_TAU_PEAK] if heat < p[I_TAU_CONT] * p[I_TAU_CONT] else p[I_TAU_CONT]
            if u > limit:
                u = limit
            elif u < -limit:
                u = -limit
            heat += (u * u - heat) * dt / p[I_THERMAL_TAU]
            # the link's angle from the horizontal is theta + gravity_angle (0 but on the stiffness bench)
            link = (gravity_torque_n_m(theta_l + p[I_GRAVITY_ANGLE], total_moment, p[I_G]) - p[I_LINK_VISC] * omega_l
                    + end_stop_torque_n_m(theta_l, omega_l, p[I_STOP_MIN], p[I_STOP_MAX], p[I_STOP_K], p[I_STOP_B])
                    + tau_ext[i])
            if human_on:
                if s == 0:
                    # the link has not moved since the person's 1 kHz step: same q, same geometry
                    tau_h = _muscle_torque_from(p, q, omega_l, a_f, a_e, r_f, r_e, fl_f, fl_e)
                    out[6, k] = tau_h
                else:
                    tau_h = _muscle_torque(p, theta_l + p[I_Q_OFFSET], omega_l, a_f, a_e)
                link += tau_h
            if s == 0:
                out[11, k] = u
            theta_g, omega_g, theta_l, omega_l, _ = plant_step_scalars(
                theta_g, omega_g, theta_l, omega_l, u, link, dt, p[I_GEAR_J], p[I_GEAR_B], p[I_COULOMB], p[I_VISCOUS],
                p[I_LOAD_COEF], p[I_STATIC_RATIO], p[I_STICK_VEL], p[I_LC_K], p[I_LC_B], p[I_BACKLASH], link_j, locked)
            enc = encoder_angle_rad(theta_g, counts, ratio)
            vel += p[I_VEL_ALPHA] * ((enc - enc_prev) / dt - vel)
            enc_prev = enc
    return out, ff


# --------------------------------------------------------------------------------------------------
# Building the parameter vector


class TrialSetup(NamedTuple):
    """What a trial needs besides its input signals: the parameter vector and what went into it."""
    p: np.ndarray
    description: dict


def build_parameters(*, gains: ModalityGains, subject: Subject | None, voluntary: bool = True, locked: bool = False,
                     torque_mode: bool = False, visual: bool = True, fatigue_blocks: int = 0,
                     cocontraction_scale: float = 1.0, device: dict | None = None, controller: dict | None = None,
                     human: dict | None = None) -> TrialSetup:
    """The kernel's parameter vector for one trial.

    Parameters
    ----------
    gains : ModalityGains
        W, Ks, Kd (Table 2, or eq. 12 for the impedance protocol).
    subject : Subject or None
        The person strapped to the link; None for the bare link.
    voluntary : bool
        False when the person is told to relax (Passive mode).
    locked : bool
        Link held at its end stop (torque-tracking protocol).
    torque_mode : bool
        Inner loop driven by an explicit torque reference instead of the impedance loop.
    visual : bool
        A target is displayed (the person corrects visually); False for free, self-paced movement.
    fatigue_blocks : int
        Modality blocks the person has already done (their maximal force is reduced accordingly).
    cocontraction_scale : float
        This block's factor on the person's co-contraction (base level and gain): the impedance a
        person sets is chosen anew for each block (:func:`block_cocontraction_scale`).
    """
    d = device if device is not None else load_params("device")
    c = controller if controller is not None else load_params("controller")
    h = human if human is not None else load_params("human")
    dc = device_constants(d)
    fs_inner = float(c["rates.torque_loop_hz"])
    if abs(fs_inner / float(c["rates.impedance_loop_hz"]) - SUBSTEPS) > 1e-9 or float(c["rates.impedance_loop_hz"]) != FS_HZ:
        raise ValueError("controller.toml rates must be 5 kHz / 1 kHz for this kernel")
    dt = 1.0 / fs_inner
    p = np.zeros(N_PARAMS)
    p[I_DT] = dt
    p[I_RATIO] = dc.ratio
    p[I_GEAR_J] = dc.gear_inertia_kg_m2
    p[I_GEAR_B] = dc.gear_damping_n_m_s_per_rad
    p[I_COULOMB] = d["gear.coulomb_torque_n_m"]
    p[I_VISCOUS] = d["gear.viscous_n_m_s_per_rad"]
    p[I_LOAD_COEF] = dc.load_coefficient
    p[I_STATIC_RATIO] = d["gear.static_to_kinetic_ratio"]
    p[I_STICK_VEL] = d["gear.stick_velocity_rad_s"]
    p[I_BACKLASH] = math.radians(d["gear.backlash_deg"])
    p[I_LC_K] = d["load_cell.stiffness_n_m_per_rad"]
    p[I_LC_B] = d["load_cell.damping_n_m_s_per_rad"]
    p[I_LC_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * d["load_cell.amplifier_bandwidth_hz"] * dt)
    p[I_BUS_DELAY] = round(c["rates.fieldbus_delay_cycles"])
    p[I_LINK_J] = d["link.inertia_kg_m2"] + (subject.segments.inertia_kg_m2 if subject is not None else 0.0)
    p[I_LINK_MOMENT] = d["link.mass_kg"] * d["link.com_m"]
    p[I_ARM_MOMENT] = subject.segments.mass_moment_kg_m if subject is not None else 0.0
    p[I_G] = d["link.gravity_m_s2"]
    p[I_LINK_VISC] = d["link.viscous_n_m_s_per_rad"]
    p[I_STOP_MIN] = d["limits.range_min_rad"]
    p[I_STOP_MAX] = d["limits.range_max_rad"]
    p[I_STOP_K] = d["limits.end_stop_stiffness_n_m_per_rad"]
    p[I_STOP_B] = d["limits.end_stop_damping_n_m_s_per_rad"]
    p[I_COUNTS] = d["encoder.counts_per_rev"]
    p[I_VEL_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * d["encoder.velocity_cutoff_hz"] * dt)
    p[I_TAU_PEAK] = d["limits.peak_torque_n_m"]
    p[I_TAU_CONT] = d["limits.continuous_torque_n_m"]
    p[I_THERMAL_TAU] = d["motor.winding_thermal_time_constant_s"]
    p[I_KP] = c["torque_pid.kp"]
    p[I_KI] = c["torque_pid.ki_per_s"]
    p[I_KD] = c["torque_pid.kd_s"]
    p[I_D_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * c["torque_pid.derivative_cutoff_hz"] * dt)
    p[I_I_LIM] = c["torque_pid.integral_limit_n_m"]
    p[I_FF_TC] = c["friction_feedforward.coulomb_torque_n_m"]
    p[I_FF_WC] = c["friction_feedforward.coulomb_velocity_rad_s"]
    p[I_FF_FV] = c["friction_feedforward.viscous_n_m_s_per_rad"]
    p[I_FL_HAT] = c["compensation.link_viscous_n_m_s_per_rad"]
    p[I_LINK_MOMENT_HAT] = c["compensation.link_mass_kg"] * c["compensation.link_com_m"]
    p[I_ARM_MOMENT_HAT] = subject.table_segments(h).mass_moment_kg_m if subject is not None else 0.0
    p[I_WEIGHT] = gains.weight
    p[I_KS] = gains.stiffness_n_m_per_rad
    p[I_KDAMP] = gains.damping_n_m_s_per_rad
    p[I_TORQUE_MODE] = float(torque_mode)
    p[I_LOCKED] = float(locked)
    p[I_HUMAN_ON] = float(subject is not None)
    if subject is not None:
        strength = subject.strength_factor * (1.0 - subject.fatigue_per_block * fatigue_blocks)
        p[I_VOLUNTARY] = float(voluntary)
        p[I_VISUAL] = float(visual)
        p[I_BAND] = h["behaviour.tolerance_band_rad"]
        p[I_BAND_GAIN] = h["behaviour.visual_gain_inside_band"]
        p[I_SLR_DELAY] = round(subject.reflex_delay_s * FS_HZ)
        p[I_LLR_DELAY] = round(subject.long_latency_delay_s * FS_HZ)
        p[I_SLR_SHARE] = h["behaviour.short_latency_share"]
        p[I_DELAY] = round(subject.visual_delay_s * FS_HZ)
        p[I_KP_H] = subject.feedback_stiffness_n_m_per_rad
        p[I_KD_H] = subject.feedback_damping_n_m_s_per_rad
        p[I_LEARN_RATE] = subject.learning_rate
        p[I_Q_WINDOW] = max(1, round(h["behaviour.learning_window_s"] * FS_HZ))
        p[I_CC] = cocontraction_scale * (subject.cocontraction_n_m if voluntary else subject.relaxed_cocontraction_n_m)
        p[I_NOISE_CV] = subject.motor_noise_cv
        p[I_F_FLEX] = h["muscle.flexor_max_force_n"] * strength
        p[I_F_EXT] = h["muscle.extensor_max_force_n"] * strength
        p[I_LOPT_F] = h["muscle.flexor_optimal_length_m"]
        p[I_LOPT_E] = h["muscle.extensor_optimal_length_m"]
        p[I_QOPT_F] = h["muscle.flexor_optimal_angle_rad"]
        p[I_QOPT_E] = h["muscle.extensor_optimal_angle_rad"]
        p[I_RF_BASE] = h["muscle.flexor_moment_arm_base_m"]
        p[I_RF_PEAK] = h["muscle.flexor_moment_arm_peak_m"]
        p[I_RE_MEAN] = h["muscle.extensor_moment_arm_m"]
        p[I_TAU_ACT] = h["muscle.activation_time_constant_s"]
        p[I_TAU_DEACT] = h["muscle.deactivation_time_constant_s"]
        p[I_FL_WIDTH] = h["muscle.force_length_width"]
        p[I_VMAX] = h["muscle.max_velocity_optimal_lengths_per_s"]
        p[I_HILL_A] = h["muscle.hill_curvature"]
        p[I_ECC_MAX] = h["muscle.eccentric_force_max"]
        p[I_PE_STRAIN] = h["muscle.passive_strain_at_fmax"]
        p[I_PE_SHAPE] = h["muscle.passive_shape"]
        p[I_Q_OFFSET] = h["elbow.angle_offset_rad"]
        p[I_P_DAMP] = h["elbow.passive_damping_n_m_s_per_rad"]
        p[I_P_LIMIT] = h["elbow.passive_limit_torque_n_m"]
        p[I_P_RATE] = h["elbow.passive_limit_rate_per_rad"]
        p[I_Q_MIN] = h["elbow.anatomical_min_rad"]
        p[I_Q_MAX] = h["elbow.anatomical_max_rad"]
        p[I_REFLEX_K] = h["behaviour.reflex_stiffness_per_rad"]
        p[I_REFLEX_B] = h["behaviour.reflex_damping_to_stiffness_s"]
        p[I_REFLEX_KMAX] = subject.reflex_stiffness_limit_n_m_per_rad
        p[I_CC_GAIN] = cocontraction_scale * subject.cocontraction_per_net_torque
        p[I_PASSIVE_SHARE] = 0.0 if voluntary else subject.passive_participation
        p[I_FF_RETENTION] = subject.feedforward_retention
        p[I_CC_SHARE_B] = subject.cocontraction_share_biceps
        p[I_CC_SHARE_T] = subject.cocontraction_share_triceps
        # error-driven co-contraction: the gain that settles it at cocontraction_at_band_edge_n_m when
        # the weighted error stays at the band's edge (synth.elbow.human.cocontraction_update)
        p[I_CC_RETENTION] = h["behaviour.cocontraction_retention"]
        p[I_CC_ERR_GAIN] = (cocontraction_scale * subject.cocontraction_at_band_edge_n_m
                            * (1.0 - p[I_CC_RETENTION]) / h["behaviour.tolerance_band_rad"])
    description = {"gains": gains._asdict(), "voluntary": voluntary, "locked": locked, "torque_mode": torque_mode,
                   "human": subject is not None, "visual": visual, "fatigue_blocks": int(fatigue_blocks),
                   "cocontraction_scale": float(cocontraction_scale)}
    return TrialSetup(p, description)


def block_cocontraction_scale(rng: np.random.Generator, *, human: dict | None = None) -> float:
    """One block's factor on the person's co-contraction: ``exp(sd z)``, z standard normal, clipped.

    A person does not bring one fixed arm impedance to every block: they set it anew for each new
    dynamics (``behaviour.block_cocontraction_sd`` in human.toml gives the spread and its source).
    """
    h = human if human is not None else load_params("human")
    sd, lim = float(h["behaviour.block_cocontraction_sd"]), float(h["behaviour.block_cocontraction_limit"])
    return float(math.exp(float(np.clip(sd * rng.standard_normal(), -lim, lim))))


def motor_noise(white: np.ndarray, *, cutoff_hz: float, fs_hz: float = FS_HZ) -> np.ndarray:
    """Unit-variance first-order low-passed Gaussian noise (the motor-command noise process) from standard normals ``white``."""
    beta = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / fs_hz)
    return first_order_lowpass(white, beta, math.sqrt((2.0 - beta) / beta))


def _padded(x: np.ndarray, n_pre: int, fill=None, dtype=np.float64) -> np.ndarray:
    """``x`` after ``n_pre`` samples of ``fill`` (default: its first value), as a new array of ``dtype``."""
    out = np.empty(n_pre + len(x), dtype)
    out[:n_pre] = x[0] if fill is None else fill
    out[n_pre:] = x
    return out


class KernelResult(NamedTuple):
    """Kernel outputs with the pre-roll removed; ``signals`` maps ``OUTPUTS`` names to shape (n,) arrays."""
    signals: dict
    feedforward: np.ndarray


def run_trial(setup: TrialSetup, *, reference: np.ndarray, rng: np.random.Generator, target: np.ndarray | None = None,
              target_velocity: np.ndarray | None = None, plan: np.ndarray | None = None,
              plan_velocity: np.ndarray | None = None, ff_index: np.ndarray | None = None,
              tau_open: np.ndarray | None = None, tau_ext: np.ndarray | None = None,
              feedforward0: np.ndarray | None = None, rep_len: int | None = None, device: dict | None = None,
              human: dict | None = None, preroll_s: float = PREROLL_S,
              feedforward_prior: np.ndarray | None = None) -> KernelResult:
    """Draw the noises, add the pre-roll, run :func:`simulate_kernel`, drop the pre-roll.

    Parameters
    ----------
    reference, tau_open : ndarray, shape (n,)
        Robot reference and open-loop torque reference at 1 kHz.
    target, target_velocity : ndarray, shape (n,), optional
        The displayed target (default: the reference; velocity: its gradient). Ignored by a person
        whose setup has ``visual`` off.
    plan, plan_velocity : ndarray, shape (n,), optional
        The person's own plan (default: the target).
    ff_index : ndarray of int, shape (n,), optional
        Index into the feed-forward profile at each sample (default: time within the repetition).
    tau_ext : ndarray, shape (5 n,), optional
        External torque on the link at 5 kHz.
    feedforward_prior : ndarray, shape (rep_len,), optional
        The person's own-limb feed-forward, toward which what they learn decays (default: ``feedforward0``).
    rng : numpy.random.Generator
        Source of the load-cell and motor noise (drawn in this order: load cell, flexor, extensor).
    """
    d = device if device is not None else load_params("device")
    h = human if human is not None else load_params("human")
    n = reference.size
    n_pre = int(round(preroll_s * FS_HZ))
    target = reference if target is None else target
    if target_velocity is None:
        target_velocity = np.gradient(target, 1.0 / FS_HZ)
    plan = target if plan is None else plan
    if plan_velocity is None:
        plan_velocity = target_velocity if plan is target else np.gradient(plan, 1.0 / FS_HZ)
    rep_len = n if rep_len is None else int(rep_len)
    if ff_index is None:
        ff_index = np.arange(n) % rep_len
    ref_p, tgt_p, plan_p = _padded(reference, n_pre), _padded(target, n_pre), _padded(plan, n_pre)
    tvel_p, pvel_p = _padded(target_velocity, n_pre, 0.0), _padded(plan_velocity, n_pre, 0.0)
    idx_p = _padded(np.clip(np.asarray(ff_index), 0, rep_len - 1), n_pre, 0, np.int64)
    topen_p = _padded(tau_open, n_pre) if tau_open is not None else np.zeros(n + n_pre)
    text_p = (np.concatenate([np.full(SUBSTEPS * n_pre, tau_ext[0]), tau_ext]) if tau_ext is not None
              else np.zeros(SUBSTEPS * (n + n_pre)))
    m = n + n_pre
    # the load cell's normal draws and the two motor-noise processes' in one call, in the same order
    # (compiled, synth.elbow.normal_draws): the same numbers as rng.normal(0, sd, 5 m) and two
    # rng.standard_normal(m) calls
    z = standard_normal(rng, (SUBSTEPS + 2) * m)
    lc_noise = normal_from_standard(z[:SUBSTEPS * m], 0.0, float(d["load_cell.noise_n_m"]))
    cutoff = float(h["population.motor_noise_cutoff_hz"])
    noise_f = motor_noise(z[SUBSTEPS * m:(SUBSTEPS + 1) * m], cutoff_hz=cutoff, fs_hz=FS_HZ)
    noise_t = motor_noise(z[(SUBSTEPS + 1) * m:], cutoff_hz=cutoff, fs_hz=FS_HZ)
    ff0 = np.zeros(rep_len) if feedforward0 is None else np.asarray(feedforward0, dtype=np.float64)
    prior = ff0 if feedforward_prior is None else np.asarray(feedforward_prior, dtype=np.float64)
    # the parameters as a tuple, not an array: the compiled loop then holds them as constants and hoists
    # what depends only on them out of the loop (an array could alias the outputs); same values, 17 % less time
    out, ff = simulate_kernel(tuple(setup.p.tolist()), ref_p, tgt_p, tvel_p, plan_p, pvel_p, idx_p, topen_p,
                              np.asarray(text_p, np.float64), lc_noise, noise_f, noise_t, ff0, rep_len, n_pre,
                              prior)
    return KernelResult({name: out[i, n_pre:] for i, name in enumerate(OUTPUTS)}, ff)


# --------------------------------------------------------------------------------------------------
# The modality study's trial


class TrialTruth(NamedTuple):
    """What the simulator knows and the recording does not.

    Attributes
    ----------
    frame : DataFrame
        ``t_s``, true link angle / velocity, true human torque, true activation / excitation per
        muscle, feed-forward and feedback parts of the person's torque, drive torque, repetition and
        phase.
    scalars : dict
        Subject, controller gains, seeds, phase boundaries.
    """

    frame: pd.DataFrame
    scalars: dict


def subject_seed_sequence(seed: int, subject_index: int) -> np.random.SeedSequence:
    """Seed of everything about one subject (their parameters, their modality order)."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(subject_index), 0))


def trial_seed_sequence(seed: int, subject_index: int, modality: Modality) -> np.random.SeedSequence:
    """Seed of one subject x modality block's noise."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(subject_index), 1 + list(Modality).index(modality)))


def subject_from_seed(subject_index: int, seed: int, *, human: dict | None = None) -> Subject:
    """Subject ``subject_index`` (1-based) of the study with this seed."""
    rng = np.random.default_rng(subject_seed_sequence(seed, subject_index))
    return draw_subject(subject_index, rng, human=human)


def repetition_reference(n_repetitions: int, *, protocol: dict | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """The beta-function reference (eqs. 13-14) repeated back to back at 1 kHz: angle, velocity, samples per repetition."""
    pr = protocol if protocol is not None else load_params("protocol")
    kw = dict(p0_rad=pr["beta_trajectory.p0_rad"], p2_s=pr["beta_trajectory.p2_s"], p3=pr["beta_trajectory.p3"],
              p4_s=pr["beta_trajectory.p4_s"], p5=pr["beta_trajectory.p5"], a0_rad=pr["beta_trajectory.a0_rad"])
    rep_len = int(round(kw["p4_s"] * FS_HZ))
    t = np.arange(rep_len) / FS_HZ
    one, one_v = beta_trajectory_with_velocity(t, **kw)
    return np.tile(one, n_repetitions), np.tile(one_v, n_repetitions), rep_len


def repetition_plans(n_repetitions: int, subject: Subject, rng: np.random.Generator, *, protocol: dict | None = None,
                     human: dict | None = None, sees_timing_error: bool = True,
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
    """The person's own plan of each repetition: the displayed beta movement shifted and scaled.

    Repetition ``r`` is ``a_r theta_beta(t - lag_r)`` with ``lag_r = habit_r + sd_t z`` (s, > 0 =
    late) and ``a_r = amplitude_bias a_block (1 + sd_a z')`` (clipped to the ranges in human.toml);
    ``habit_0 = timing_bias + lag_block`` and ``a_block`` are drawn once per block (the person's habit
    shifts from block to block). A person who sees the displayed target (``sees_timing_error``)
    corrects the habit after every repetition by a share ``alpha`` of the lag they saw, the linear
    phase correction of sensorimotor synchronisation (Vorberg & Wing 1996; reviewed by Repp 2005, Psychon
    Bull Rev 12:969: ``A_{n+1} = (1 - alpha) A_n + noise``): ``habit_{r+1} = habit_r - alpha
    lag_r``, so without the repetition noise the lag decays as ``(1 - alpha)^r``. The lag they see is
    their own plan's (the arm's lag caused by the robot is what the visual loop and the feed-forward
    learning handle). Without the display the habit stays put. The person's feed-forward runs on the
    same shifted clock.

    Returns
    -------
    plan, plan_velocity : ndarray, shape (n_repetitions * rep_len,)
    ff_index : ndarray of int64, same shape
        Index into the feed-forward profile (time within the repetition minus the lag, clipped).
    deviations : list of dict
        ``lag_s`` and ``amplitude`` of each repetition.
    """
    pr = protocol if protocol is not None else load_params("protocol")
    h = human if human is not None else load_params("human")
    kw = dict(p0_rad=pr["beta_trajectory.p0_rad"], p2_s=pr["beta_trajectory.p2_s"], p3=pr["beta_trajectory.p3"],
              p4_s=pr["beta_trajectory.p4_s"], p5=pr["beta_trajectory.p5"], a0_rad=pr["beta_trajectory.a0_rad"])
    rep_len = int(round(kw["p4_s"] * FS_HZ))
    t = np.arange(rep_len) / FS_HZ
    sd_t, sd_a = float(h["behaviour.repetition_timing_sd_s"]), float(h["behaviour.repetition_amplitude_sd"])
    lim_t, lim_a = float(h["behaviour.repetition_timing_limit_s"]), float(h["behaviour.repetition_amplitude_limit"])
    habit = subject.timing_bias_s + float(h["behaviour.block_timing_sd_s"]) * rng.standard_normal()
    amp_block = subject.amplitude_bias * (1.0 + float(h["behaviour.block_amplitude_sd"]) * rng.standard_normal())
    alpha = float(h["behaviour.timing_correction_per_repetition"]) if sees_timing_error else 0.0
    plans, vels, idx, devs = [], [], [], []
    for _ in range(n_repetitions):
        lag = float(np.clip(habit + sd_t * rng.standard_normal(), -lim_t, lim_t))
        habit -= alpha * lag
        amp = float(amp_block * np.clip(1.0 + sd_a * rng.standard_normal(), 1.0 - lim_a, 1.0 + lim_a))
        angle, velocity = beta_trajectory_with_velocity(t - lag, **kw)
        plans.append(kw["p0_rad"] + amp * (angle - kw["p0_rad"]))
        vels.append(amp * velocity)
        idx.append(np.clip(np.arange(rep_len) - int(round(lag * FS_HZ)), 0, rep_len - 1))
        devs.append({"lag_s": lag, "amplitude": amp})
    return np.concatenate(plans), np.concatenate(vels), np.concatenate(idx).astype(np.int64), devs


def simulate_trial(subject: "Subject | int", modality: "Modality | str", *, n_repetitions: int = 15, seed: int,
                   start_time_ns: int | None = None, block_index: int = 0, feedforward0: np.ndarray | None = None,
                   device: dict | None = None, controller: dict | None = None,
                   human: dict | None = None, protocol: dict | None = None, truth_frame: bool = True):
    """One subject x modality block of the modality study (sec. 4.3): ``n_repetitions`` of 8 s back to back.

    Parameters
    ----------
    subject : Subject or int
        A subject, or the 1-based index of the study's subject drawn from ``seed``.
    modality : Modality or str
    n_repetitions : int
    seed : int
        Study seed; the block's noise comes from ``trial_seed_sequence(seed, subject.index, modality)``.
    start_time_ns : int, optional
        Session clock origin (default: the study start in protocol.toml).
    block_index : int
        Position of the block in the subject's randomised order (0 = first): blocks already done
        fatigue the muscles.
    feedforward0 : ndarray, optional
        The feed-forward the person brings into the block (carried over from the previous block);
        default: their own-limb model (:func:`synth.elbow.human.prior_feedforward_n_m`).
    truth_frame : bool
        Build the per-sample truth frame (False: ``truth.frame`` is None, for a block whose truth
        nothing reads; the simulation is the same).

    Returns
    -------
    session : pipeline.io.session.Session
        1 kHz channels ``elbow.*`` and ``emg.*``; labels ``repetition``, ``phase``, ``modality``.
    truth : TrialTruth
        ``scalars["final_feedforward_n_m"]`` is the feed-forward at the block's end.
    """

    modality = Modality.from_code(modality)
    d = device if device is not None else load_params("device")
    c = controller if controller is not None else load_params("controller")
    h = human if human is not None else load_params("human")
    pr = protocol if protocol is not None else load_params("protocol")
    if isinstance(subject, (int, np.integer)):
        subject = subject_from_seed(int(subject), seed, human=h)
    gains = modality_gains(modality, controller=c)
    voluntary = modality is not Modality.P
    seq = trial_seed_sequence(seed, subject.index, modality)
    rng = np.random.default_rng(seq)
    emg_seq, plan_seq, cc_seq, gain_seq = seq.spawn(4)  # a fourth child leaves the first three's draws as they were
    cc_scale = block_cocontraction_scale(np.random.default_rng(cc_seq), human=h)
    setup = build_parameters(gains=gains, subject=subject, voluntary=voluntary, fatigue_blocks=block_index,
                             cocontraction_scale=cc_scale, device=d, controller=c, human=h)
    reference, reference_velocity, rep_len = repetition_reference(n_repetitions, protocol=pr)
    plan, plan_velocity, ff_index, deviations = repetition_plans(n_repetitions, subject, np.random.default_rng(plan_seq),
                                                                 protocol=pr, human=h, sees_timing_error=voluntary)
    prior = prior_feedforward_n_m(reference[:rep_len], FS_HZ, subject, g_m_s2=float(d["link.gravity_m_s2"]))
    ff0 = prior if feedforward0 is None else np.asarray(feedforward0, dtype=np.float64)
    result = run_trial(setup, reference=reference, target=reference, target_velocity=reference_velocity, plan=plan,
                       plan_velocity=plan_velocity, ff_index=ff_index, rng=rng, feedforward0=ff0, rep_len=rep_len,
                       device=d, human=h, feedforward_prior=prior)
    sig = result.signals
    n = reference.size
    t_s = np.arange(n) / FS_HZ
    emg_rng = np.random.default_rng(emg_seq)
    electrode_factors = block_electrode_factors(np.random.default_rng(gain_seq), emg=h)
    biceps, triceps = electrode_pair_emg(sig["electrode_activation_biceps"], sig["electrode_activation_triceps"], FS_HZ,
                                         gains_mv=(subject.emg_gain_biceps_mv, subject.emg_gain_triceps_mv),
                                         crosstalk=(subject.emg_crosstalk_biceps, subject.emg_crosstalk_triceps),
                                         velocity_rad_s=sig["link_velocity_rad_s"], rng=emg_rng, emg=h,
                                         electrode_factors=electrode_factors)
    repetition = (np.arange(n) // rep_len).astype(np.int64)
    half = rep_len // 2
    phase = np.where((np.arange(n) % rep_len) < half, "flexion", "extension")
    channels = {"elbow.angle_rad": sig["angle_rad"], "elbow.velocity_rad_s": sig["velocity_rad_s"],
                "elbow.torque_n_m": sig["torque_n_m"], "elbow.reference_rad": reference,
                "elbow.command_torque_n_m": sig["command_torque_n_m"], "emg.biceps_mv": biceps,
                "emg.triceps_mv": triceps}
    controller_meta = {"kind": "unified compliant controller (Dalla Gasperina et al. 2021)", "modality": modality.code,
                       "weight": gains.weight, "stiffness_n_m_per_rad": gains.stiffness_n_m_per_rad,
                       "damping_n_m_s_per_rad": gains.damping_n_m_s_per_rad,
                       "torque_pid": {k.split(".", 1)[1]: v for k, v in c.items() if k.startswith("torque_pid.")},
                       "torque_loop_hz": c["rates.torque_loop_hz"], "impedance_loop_hz": c["rates.impedance_loop_hz"]}
    start = int(pr["modalities.study_start_ns"]) if start_time_ns is None else int(start_time_ns)
    metadata = new_metadata(study="dalla_gasperina_2021_elbow", subject=subject.code, session="1",
                            trial=f"{subject.code}_{modality.file_code}", condition=modality.code,
                            modality=modality.code, device="1-DOF elbow: EC-45 flat + GP-42-C 156:1 + TRT-200 (simulated)",
                            controller=controller_meta, seed=int(seed), start_time_ns=start,
                            synth={"generator": "synth.elbow", "spawn_key": list(seq.spawn_key),
                                   "n_repetitions": n_repetitions, "subject": {
                                       "body_mass_kg": subject.body_mass_kg, "forearm_length_m": subject.forearm_length_m}})
    session = Session(metadata=metadata, t_s=t_s, fs_hz=FS_HZ, channels=channels,
                      units={k: unit_from_name(k) for k in channels},
                      labels={"repetition": repetition, "phase": phase, "modality": np.full(n, modality.code)})
    frame = None if not truth_frame else pd.DataFrame({"t_s": t_s, "link_angle_rad": sig["link_angle_rad"],
                          "link_velocity_rad_s": sig["link_velocity_rad_s"], "human_torque_n_m": sig["human_torque_n_m"],
                          "activation_biceps": sig["activation_biceps"], "activation_triceps": sig["activation_triceps"],
                          "electrode_activation_biceps": sig["electrode_activation_biceps"],
                          "electrode_activation_triceps": sig["electrode_activation_triceps"],
                          "excitation_biceps": sig["excitation_biceps"], "excitation_triceps": sig["excitation_triceps"],
                          "feedforward_torque_n_m": sig["feedforward_torque_n_m"],
                          "feedback_torque_n_m": sig["feedback_torque_n_m"], "reflex_torque_n_m": sig["reflex_torque_n_m"],
                          "drive_torque_n_m": sig["drive_torque_n_m"], "plan_rad": plan,
                          "repetition": repetition, "phase": phase})
    boundaries = [{"repetition": r, "start_s": r * rep_len / FS_HZ, "flexion_end_s": (r * rep_len + half) / FS_HZ,
                   "end_s": (r + 1) * rep_len / FS_HZ} for r in range(n_repetitions)]
    scalars = {"protocol": "modalities", "subject": subject.to_dict(), "modality": modality.code,
               "gains": gains._asdict(), "seed": int(seed), "spawn_key": list(seq.spawn_key),
               "voluntary": voluntary, "phase_boundaries": boundaries, "block_index": int(block_index),
               "cocontraction_scale": cc_scale, "electrode_factors": list(electrode_factors),
               "plan_deviations": deviations, "final_feedforward_n_m": result.feedforward,
               "initial_feedforward_n_m": ff0,
               "controller_arm_mass_moment_kg_m": float(setup.p[I_ARM_MOMENT_HAT]),
               "true_arm_mass_moment_kg_m": float(setup.p[I_ARM_MOMENT])}
    return session, TrialTruth(frame, scalars)
