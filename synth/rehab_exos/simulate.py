"""The compiled closed-loop simulation of the Rehab-Exos with a user: plant eq. 16, sensors, observers, JTFC1-3.

One control period (1 ms) of :func:`simulate_loop`:

1. sensors: encoder (quantised motor angle), torque sensors ``k (theta - theta_m)`` plus the
   non-axial cross-talk left after the ANN (:mod:`.sensor`) plus noise; link angle estimate
   ``theta^ = theta_m + tau_s / k`` (eq. 18) for the recordings;
2. model terms at the motor angles ``D theta_m`` (every ``rb_every`` periods, as eqs. 26 and 30 write them): G(theta^) (eq. 30), the gravity moments
   the ANN compensates, and for JTFC1 the dynamic torques of eq. 26 from the acceleration observer;
3. observers: the acceleration observer of each joint (eqs. 21-25) and, for JTFC1, the full-state
   Kalman filter (eqs. 27-28) on gravity-excluded torques;
4. control: desired torque ``tau^D = -alpha tau_dyn^`` (JTFC1) plus ``J^T F^D`` of the virtual wall
   (eq. 39), and the wall's rate ``tau^D'`` in the error rate ``e'`` of JTFC1, JTFC2 and the J3 loop; the law of the chosen controller on J1, J2, J4 and the PD loop on J3; gravity
   feedforward ``u_g``; saturation eq. 22;
5. the user: a joint impedance about an intended trajectory (transparency protocols; with
   ``arm_on`` it drives the subject's own arm, integrated beside the links and coupled to them by
   the arm cuff and the grip, :func:`cuff_torques`, whose joint torque on the links is the pHRI
   torque) or a hand impedance about a reference at the handle (haptic rendering);
6. plant: motors (eq. 11 with viscous and Coulomb friction as tau_d; the harmonic drive's kinematic
   error :func:`kinematic_error` between motor and elastic element) and links (eq. 16) with
   M(theta), C theta_dot + G held over the period, integrated in ``n_sub`` semi-implicit Euler steps.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from synth.rehab_exos.controller import jtfc1, jtfc2, jtfc3, saturate, wall_force_scalar
from synth.rehab_exos.dynamics import (AXES, frames, handle_jacobian, mass_matrix_jacobian, mtv_s, point_jacobian_into,
                                      point_position_s, rnea)
from synth.rehab_exos.sensor import crosstalk

N = 4
OUT_JOINT = ("theta", "theta_m", "tau_meas", "tau_true", "tau_m", "tau_human", "tau_des", "tau_l_hat",
             "tau_hat", "acc_hat", "crosstalk", "tau_g_ex")
OUT_CART = ("ee", "force_hand", "force_des")


@numba.njit(cache=True, error_model="numpy")
def kinematic_error(theta_m, amplitude_rad, gear):
    """Harmonic-drive kinematic error (rad at the output): twice per wave-generator turn,
    ``a sin(2 N theta_m)`` with ``theta_m`` the motor angle at the output and ``N`` the gear ratio
    (the flexspline's two-lobed engagement; Tuttle & Seering 1996). It adds to the motor side of the
    elastic element, so the torque sensor reads ``k (theta - theta_m - e)``."""
    return amplitude_rad * math.sin(2.0 * gear * theta_m)


@numba.njit(cache=True, error_model="numpy")
def kinematic_error_slope(theta_m, amplitude_rad, gear):
    """``d e / d theta_m`` of :func:`kinematic_error`: the output turns ``1 + e'`` times the motor (at the
    output), so the elastic torque reaches the motor ``1 + e'`` times as large (virtual work; the gear
    stays conservative)."""
    return 2.0 * gear * amplitude_rad * math.cos(2.0 * gear * theta_m)


@numba.njit(cache=True, error_model="numpy")
def grip_torque(q, qd, r_ref, k_grip, b_grip, upper_arm_m, forearm_m):
    """Joint torques of the grip holding the handle's orientation: ``Jw^T (k e - b w)``, with ``e`` the
    small-angle rotation from the forearm link's orientation to ``r_ref`` and ``w`` its angular velocity."""
    rots, _, _ = frames(q, upper_arm_m, forearm_m)
    r4 = rots[N - 1]
    d = r_ref @ r4.T  # rotation taking the link to the reference
    e = 0.5 * np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    zs = np.empty((N, 3))
    for j in range(N):
        z = rots[j] @ AXES[j]
        for a in range(3):  # element by element, like every copy in this module (see cuff_torques)
            zs[j, a] = z[a]
    w = zs.T @ qd
    m = k_grip * e - b_grip * w
    return zs @ m


@numba.njit(cache=True, error_model="numpy")
def cuff_torques(th, thd, qh, qhd, arm_pt, grip_pt, k_arm, b_arm, k_grip, b_grip, upper_arm_m, forearm_m, offset):
    """Joint torques of the arm cuff and the grip, each a spring-damper between the same point of
    the arm and of the exoskeleton (``arm_pt`` on link 3, ``grip_pt`` on link 4, link frames); the
    arm's shoulder centre is ``offset`` (world, m) from the exoskeleton's.

    Returns the torque on the links, J_e^T f, on the arm, -J_h^T f, with
    f = k (p_arm - p_exo) + b (v_arm - v_exo) for each attachment, and the moment those forces put
    through each joint of the exoskeleton (the convention of :func:`synth.rehab_exos.dynamics.rnea`:
    what the joint transmits onto its link, link frame, shape (4, 3); its axial part is -J_e^T f).
    """
    on_exo, on_arm, moments = np.empty(N), np.empty(N), np.empty((N, 3))
    cuff_torques_into(th, thd, qh, qhd, arm_pt, grip_pt, k_arm, b_arm, k_grip, b_grip, upper_arm_m, forearm_m, offset,
                      on_exo, on_arm, moments)
    return on_exo, on_arm, moments


@numba.njit(cache=True, error_model="numpy")
def cuff_torques_into(th, thd, qh, qhd, arm_pt, grip_pt, k_arm, b_arm, k_grip, b_grip, upper_arm_m, forearm_m, offset,
                      on_exo, on_arm, moments):
    """:func:`cuff_torques` written into ``on_exo`` (4,), ``on_arm`` (4,) and ``moments`` (4, 3), on scalars.

    The products of the Jacobians are summed in the order the BLAS calls of the array form summed them
    on this machine (``J v`` as (j0 + j2) + (j1 + j3), ``J^T f`` and ``R^T m`` left to right; checked
    bit for bit against the array form on random inputs), so the recordings keep their bytes.
    """
    for i in range(N):
        on_exo[i] = on_arm[i] = 0.0
        moments[i, 0] = moments[i, 1] = moments[i, 2] = 0.0
    rots_e, org_e, _ = frames(th, upper_arm_m, forearm_m)
    rots_h, org_h, _ = frames(qh, upper_arm_m, forearm_m)
    j_e, j_h, f = np.empty((3, N)), np.empty((3, N)), np.empty(3)
    for link in (2, 3):
        pt, kk, bb = (arm_pt, k_arm, b_arm) if link == 2 else (grip_pt, k_grip, b_grip)
        pe0, pe1, pe2 = point_position_s(rots_e, org_e, link, pt[0], pt[1], pt[2])
        ph0, ph1, ph2 = point_position_s(rots_h, org_h, link, pt[0], pt[1], pt[2])
        point_jacobian_into(j_e, rots_e, org_e, link, pe0, pe1, pe2)
        point_jacobian_into(j_h, rots_h, org_h, link, ph0, ph1, ph2)
        for a in range(3):
            v_h = (j_h[a, 0] * qhd[0] + j_h[a, 2] * qhd[2]) + (j_h[a, 1] * qhd[1] + j_h[a, 3] * qhd[3])
            v_e = (j_e[a, 0] * thd[0] + j_e[a, 2] * thd[2]) + (j_e[a, 1] * thd[1] + j_e[a, 3] * thd[3])
            p_h = ph0 if a == 0 else (ph1 if a == 1 else ph2)
            p_e = pe0 if a == 0 else (pe1 if a == 1 else pe2)
            f[a] = kk * (p_h + offset[a] - p_e) + bb * (v_h - v_e)
        for j in range(N):
            on_exo[j] += j_e[0, j] * f[0] + j_e[1, j] * f[1] + j_e[2, j] * f[2]
            on_arm[j] -= j_h[0, j] * f[0] + j_h[1, j] * f[1] + j_h[2, j] * f[2]
        for i in range(link + 1):
            r0, r1, r2 = pe0 - org_e[i, 0], pe1 - org_e[i, 1], pe2 - org_e[i, 2]
            m0, m1, m2 = mtv_s(rots_e[i], r1 * f[2] - r2 * f[1], r2 * f[0] - r0 * f[2], r0 * f[1] - r1 * f[0])
            moments[i, 0] -= m0  # no slice assignment: numba would compile its shape-mismatch message
            moments[i, 1] -= m1
            moments[i, 2] -= m2


@numba.njit(cache=True, error_model="numpy")
def _gravity_crosstalk(g_mom, lookup, ann_resid, x_g, x_g_left):
    """The gravity part of each sensor's cross-talk, ``x_g = S(phi_g) |M_g|``, and what the ANN leaves of it,
    ``sqrt(1 - R^2) x_g cos(2 phi_g)``, into ``x_g`` and ``x_g_left`` (J3, without the sensor, is skipped)."""
    for i in range(N):
        if i != 2:
            xg, phi_g = crosstalk(g_mom[i], i, lookup)
            x_g[i] = xg
            x_g_left[i] = ann_resid * xg * math.cos(2.0 * phi_g)


@numba.njit(cache=True, error_model="numpy")
def simulate_loop(n_steps, dt, n_sub, rb_every, q0,
                  mass, com, inertia, upper_arm_m, forearm_m, g,
                  k, c, im, bm, tau_a, w_fric, gear, kin_err, kc, res, volt, tmax, enc_step, link_bar,
                  controller, kp, kd, alpha, beta_deriv,
                  kal_ad, kal_bd, kal_gain, acc_ad, acc_gain,
                  lookup, ann_resid, torque_noise,
                  mode, q_int, qd_int, k_h, b_h, human_noise, noise0, noise_frac,
                  arm_on, h_mass, h_com, h_inertia, tau_ff, arm_cuff_m, k_arm, b_arm, k_gc, b_gc, shoulder_offset,
                  hand_ref, hand_ref_dot, k_hand, b_hand, k_grip, b_grip, m_hand, wall_on, wall_n, wall_p, wall_k, wall_d,
                  force_noise):
    """Simulate ``n_steps`` control periods; see the module docstring. Returns joint and Cartesian outputs.

    Returns
    -------
    joint : ndarray, shape (11, n_steps, 4)
        In the order of :data:`OUT_JOINT`.
    cart : ndarray, shape (3, n_steps, 3)
        Handle position (filled by the caller from the measured link angles, eq. 18), hand force on the
        handle (measured), desired wall force.
    """
    h = dt / n_sub
    joint = np.zeros((len(OUT_JOINT), n_steps, N))
    cart = np.zeros((3, n_steps, 3))
    th = q0.copy()
    thd = np.zeros(N)
    thm = q0.copy()
    thmd = np.zeros(N)
    zero3 = np.zeros(3)
    zero4 = np.zeros(N)
    # static start: motor deflected so the transmission holds gravity
    g0, _ = rnea(th, zero4, zero4, mass, com, inertia, upper_arm_m, forearm_m, g, zero3)
    for i in range(N):
        thm[i] = th[i] + g0[i] / k[i]
        for _ in range(4):  # with the kinematic error the output is theta_m + e(theta_m) (|e'| << 1: contraction)
            thm[i] = th[i] + g0[i] / k[i] - kinematic_error(thm[i], kin_err[i], gear[i])
    g_hat, g_mom = rnea(thm, zero4, zero4, mass, com, inertia, upper_arm_m, forearm_m, g, zero3)
    kal = np.zeros((N, 6))
    acc = np.zeros((N, 3))
    for i in range(N):
        kal[i, 3] = thm[i]
        acc[i, 0] = thm[i]
    u_prev = np.zeros(N)
    tau_prev = np.zeros(N)
    tau_dot_f = np.zeros(N)
    minv = np.eye(N)
    bias = np.zeros(N)
    moments = np.zeros((N, 3))
    tau_dyn = np.zeros(N)
    f_hand = np.zeros(3)
    f_contact = np.zeros(3)  # hand on handle: the arm's force less the hand's own inertia, what the sensor reads
    xd_prev = np.zeros(3)
    first = True
    rhs = np.empty(N)
    rots0, _, _ = frames(q0, upper_arm_m, forearm_m)
    r_grip = rots0[N - 1].copy()  # the handle's orientation when the user takes hold of it
    # the subject's own arm (mode 0 with arm_on): its joint angles, coupled to the links by the cuffs
    qh = q0.copy()
    qhd = np.zeros(N)
    minv_h = np.eye(N)
    bias_h = np.zeros(N)
    tau_mus = np.zeros(N)
    tau_cuff = np.zeros(N)
    tau_on_arm = np.zeros(N)
    cuff_moments = np.zeros((N, 3))  # the cuff loads' moments through the joints, of the last period
    arm_pt = np.zeros(3)
    arm_pt[2] = -arm_cuff_m
    grip_pt = np.zeros(3)
    grip_pt[2] = -forearm_m
    # the loop's per-period arrays, allocated once (every element is written before it is read, or reset)
    thm_meas = np.empty(N)
    tau_meas = np.empty(N)
    tau_true = np.empty(N)
    ke0 = np.empty(N)  # e(theta_m) at the period's start, used again by the first substep
    xt = np.zeros(N)  # J3 (no strain-gauge sensor) stays 0
    tau_g_ex = np.empty(N)
    pr = np.empty(3)
    pk = np.empty(6)
    tau_des = np.empty(N)
    f_des = np.empty(3)
    tau_des_dot = np.empty(N)
    tau_m = np.empty(N)
    tau_h_joint = np.empty(N)
    rhs_h = np.empty(N)
    vel = np.empty(N)
    acl = np.empty(N)
    m_sum = np.empty(3)
    # the ANN's gravity part of the cross-talk depends only on g_mom, updated every rb_every periods
    x_g = np.empty(N)
    x_g_left = np.empty(N)
    _gravity_crosstalk(g_mom, lookup, ann_resid, x_g, x_g_left)
    for step in range(n_steps):
        # ---- 1. sensors
        for i in range(N):
            thm_meas[i] = math.floor(thm[i] / enc_step[i] + 0.5) * enc_step[i]
            ke0[i] = kinematic_error(thm[i], kin_err[i], gear[i])
            tau_true[i] = k[i] * (th[i] - thm[i] - ke0[i])
        # ---- 2. rigid-body terms of the plant, every rb_every periods (held in between)
        if step % rb_every == 0:
            mm = mass_matrix_jacobian(th, mass, com, inertia, upper_arm_m, forearm_m)
            if mode == 1 and m_hand > 0.0:  # the user's hand moves with the handle: m_hand J^T J (J' q' neglected)
                jh = handle_jacobian(th, upper_arm_m, forearm_m)
                mm = mm + m_hand * (jh.T @ jh)
            minv = np.linalg.inv(mm)
            if mode == 0 and arm_on:
                minv_h = np.linalg.inv(mass_matrix_jacobian(qh, h_mass, h_com, h_inertia, upper_arm_m, forearm_m))
                bias_h, _ = rnea(qh, qhd, zero4, h_mass, h_com, h_inertia, upper_arm_m, forearm_m, g, zero3)
            f_ext = f_hand if mode == 1 else zero3
            bias, moments = rnea(th, thd, zero4, mass, com, inertia, upper_arm_m, forearm_m, g, f_ext)
            if mode == 1:  # keep the hand force out of the held bias: it is applied fresh every period
                bias = bias + handle_jacobian(th, upper_arm_m, forearm_m).T @ f_ext
        for i in range(N):
            if i != 2:  # the strain-gauge sensor of Table 4 is J1's, J2's and J4's (sec. 2.1); J3 is tendon-driven
                for a in range(3):  # cuff loads: zero unless mode 0, arm on
                    m_sum[a] = moments[i, a] + cuff_moments[i, a]
                x_all, _ = crosstalk(m_sum, i, lookup)
                # the ANN removes the gravity part it was trained on, leaving sqrt(1 - R^2) of it
                xt[i] = x_all - x_g[i] + x_g_left[i]
            tau_meas[i] = tau_true[i] + xt[i] + torque_noise[step, i]
        # model terms at the motor angles D theta_m (eqs. 26, 30) and the gravity moments the ANN compensates
        if step % rb_every == 0:
            g_hat, g_mom = rnea(thm_meas, zero4, zero4, mass, com, inertia, upper_arm_m, forearm_m, g, zero3)
            _gravity_crosstalk(g_mom, lookup, ann_resid, x_g, x_g_left)
        # ---- 3. observers
        for i in range(N):
            tau_g_ex[i] = tau_meas[i] + g_hat[i]
            # acceleration observer, eq. 21 pseudo-measurement
            net = u_prev[i] + g_hat[i] + tau_meas[i]
            a_meas = 0.0 if abs(net) < tau_a[i] else (net - bm[i] * acc[i, 1]) / im[i]
            for a in range(3):
                pr[a] = 0.0
                for b in range(3):
                    pr[a] += acc_ad[i, a, b] * acc[i, b]
            r0 = thm_meas[i] - pr[0]
            r1 = a_meas - pr[2]
            for j in range(3):
                acc[i, j] = pr[j] + acc_gain[i, j, 0] * r0 + acc_gain[i, j, 1] * r1
            if controller == 0 and i != 2:
                for a in range(6):
                    v = kal_bd[i, a] * u_prev[i]
                    for b in range(6):
                        v += kal_ad[i, a, b] * kal[i, b]
                    pk[a] = v
                e0 = tau_g_ex[i] - pk[1]
                e1 = thm_meas[i] - pk[3]
                for j in range(6):
                    kal[i, j] = pk[j] + kal_gain[i, j, 0] * e0 + kal_gain[i, j, 1] * e1
            d_raw = (tau_g_ex[i] - tau_prev[i]) / dt if not first else 0.0
            tau_dot_f[i] += beta_deriv * (d_raw - tau_dot_f[i])
            tau_prev[i] = tau_g_ex[i]
        # ---- 4. control
        for i in range(N):
            tau_des[i] = 0.0
            tau_des_dot[i] = 0.0
        for a in range(3):
            f_des[a] = 0.0
        if controller == 0 and alpha > 0.0 and (step % rb_every == 0 or first):
            for i in range(N):
                vel[i] = acc[i, 1]
                acl[i] = acc[i, 2]
            tau_dyn, _ = rnea(thm_meas, vel, acl, mass, com, inertia, upper_arm_m, forearm_m, 0.0, zero3)
        if controller == 0 and alpha > 0.0:
            for i in range(N):
                if i != 2:
                    tau_des[i] = -alpha * tau_dyn[i]
        if wall_on:
            # the wall is rendered from the motor encoders (collocated with the motor torque, as eq. 30 uses D theta_m)
            _, _, x_hat = frames(thm_meas, upper_arm_m, forearm_m)
            jac = handle_jacobian(thm_meas, upper_arm_m, forearm_m)
            # motor velocities: JTFC1's full-state filter (eqs. 27-28) where it runs, else the acceleration observer
            vel_m = np.array([acc[0, 1], acc[1, 1], acc[2, 1], acc[3, 1]])
            if controller == 0:
                for i in range(N):
                    if i != 2:
                        vel_m[i] = kal[i, 2]
            xd_hat = jac @ vel_m
            pen = (x_hat[0] - wall_p[0]) * wall_n[0] + (x_hat[1] - wall_p[1]) * wall_n[1] + (x_hat[2] - wall_p[2]) * wall_n[2]
            pen_rate = xd_hat[0] * wall_n[0] + xd_hat[1] * wall_n[1] + xd_hat[2] * wall_n[2]
            fmag = wall_force_scalar(pen, pen_rate, wall_k, wall_d)
            # rate of the desired torque, J^T K_x x' n (the damper's D_x x'' and dJ/dt neglected)
            fdot = wall_k * pen_rate if fmag > 0.0 else 0.0
            for a in range(3):
                f_des[a] = fmag * wall_n[a]
            tw = jac.T @ f_des
            tw_dot = jac.T @ (fdot * wall_n)
            for i in range(N):
                tau_des[i] += tw[i]
                tau_des_dot[i] = tw_dot[i]
        for i in range(N):
            if i == 2:
                u = -tau_des[i] + kp[i] * (tau_g_ex[i] - tau_des[i]) + kd[i] * (tau_dot_f[i] - tau_des_dot[i])
            elif controller == 0:
                u = jtfc1(tau_des[i], tau_des_dot[i], kal[i, 1], kal[i, 0], kal[i, 4], kal[i, 5], kal[i, 2], kp[i],
                          kd[i], im[i], link_bar[i], bm[i])
            elif controller == 1:
                u = jtfc2(tau_des[i], tau_des_dot[i], tau_g_ex[i], tau_dot_f[i], kp[i], kd[i], im[i], link_bar[i])
            else:
                u = jtfc3(tau_des[i], tau_g_ex[i], tau_dot_f[i], kp[i], kd[i])
            tau_m[i] = saturate(u + g_hat[i], acc[i, 1], gear[i], kc[i], res[i], volt[i], tmax[i])
            if controller == 3:  # motors unpowered
                tau_m[i] = 0.0
            u_prev[i] = tau_m[i] - g_hat[i]
        # ---- 5. the user
        if mode == 0:
            tau_h = tau_h_joint  # every element written below
            q_self = qh if arm_on else th
            qd_self = qhd if arm_on else thd
            for i in range(N):
                imp = k_h[i] * (q_int[step, i] - q_self[i]) + b_h[i] * (qd_int[step, i] - qd_self[i])
                tau_mus[i] = tau_ff[step, i] + imp + (noise0 + noise_frac * abs(imp)) * human_noise[step, i]
                tau_h[i] = tau_mus[i]
        else:
            _, _, x_ee = frames(th, upper_arm_m, forearm_m)
            jac_t = handle_jacobian(th, upper_arm_m, forearm_m)
            xd = jac_t @ thd
            for a in range(3):
                f_hand[a] = k_hand * (hand_ref[step, a] - x_ee[a]) + b_hand * (hand_ref_dot[step, a] - xd[a])
            tau_h = jac_t.T @ f_hand
            for a in range(3):
                f_contact[a] = f_hand[a] - m_hand * ((xd[a] - xd_prev[a]) / dt if not first else 0.0)
                xd_prev[a] = xd[a]
            if k_grip > 0.0 or b_grip > 0.0:
                tau_h += grip_torque(th, thd, r_grip, k_grip, b_grip, upper_arm_m, forearm_m)
        # ---- 6. plant (with the arm: the muscles drive the arm, the cuffs carry tau_cuff to the links)
        if mode == 0 and arm_on:
            # the cuffs' soft tissue (a few Hz against the segments' masses) changes little within a period:
            # their torques are evaluated once per period and held over the substeps, like C and G
            cuff_torques_into(th, thd, qh, qhd, arm_pt, grip_pt, k_arm, b_arm, k_gc, b_gc, upper_arm_m, forearm_m,
                              shoulder_offset, tau_cuff, tau_on_arm, cuff_moments)
            for i in range(N):
                tau_h[i] = tau_cuff[i]
        for sub in range(n_sub):
            for i in range(N):
                s_k = 1.0 + kinematic_error_slope(thm[i], kin_err[i], gear[i])
                e_k = ke0[i] if sub == 0 else kinematic_error(thm[i], kin_err[i], gear[i])
                ts = k[i] * (th[i] - thm[i] - e_k) + c[i] * (thd[i] - s_k * thmd[i])
                fr = tau_a[i] * math.tanh(thmd[i] / w_fric[i]) + bm[i] * thmd[i]
                thmd[i] += h * (tau_m[i] + s_k * ts - fr) / im[i]
                rhs[i] = tau_h[i] - ts - bias[i]
            if mode == 0 and arm_on:
                for i in range(N):
                    rhs_h[i] = tau_mus[i] + tau_on_arm[i] - bias_h[i]
                for i in range(N):
                    qhd[i] += h * (minv_h[i, 0] * rhs_h[0] + minv_h[i, 1] * rhs_h[1] + minv_h[i, 2] * rhs_h[2]
                                   + minv_h[i, 3] * rhs_h[3])
                    qh[i] += h * qhd[i]
            for i in range(N):
                thd[i] += h * (minv[i, 0] * rhs[0] + minv[i, 1] * rhs[1] + minv[i, 2] * rhs[2] + minv[i, 3] * rhs[3])
                th[i] += h * thd[i]
                thm[i] += h * thmd[i]
        first = False
        # ---- outputs
        for i in range(N):
            joint[0, step, i] = th[i]
            joint[1, step, i] = thm_meas[i]
            joint[2, step, i] = tau_meas[i]
            joint[3, step, i] = tau_true[i]
            joint[4, step, i] = tau_m[i]
            joint[5, step, i] = tau_h[i]
            joint[6, step, i] = tau_des[i]
            joint[7, step, i] = kal[i, 4]
            joint[8, step, i] = kal[i, 1]
            joint[9, step, i] = acc[i, 2]
            joint[10, step, i] = xt[i]
            joint[11, step, i] = tau_g_ex[i]
        for a in range(3):
            cart[1, step, a] = f_contact[a] + force_noise[step, a]
            cart[2, step, a] = f_des[a]
    return joint, cart
