"""Rigid-link dynamics of the Rehab-Exos shoulder-elbow chain: M(theta), C(theta, theta_dot) theta_dot, G(theta) of eq. 16.

The chain (chosen, after the paper's Fig. 2b; the shoulder is fixed in space): world frame x
forward, y to the user's left, z up, origin at the shoulder centre, right arm.

* J1 shoulder abduction about -x (positive raises the arm sideways to the right),
* J2 shoulder flexion about -y of link 1 (positive raises the arm forwards),
* J3 internal rotation about the upper-arm axis (z of link 2),
* J4 elbow flexion about -y of link 3, at ``(0, 0, -upper_arm_m)`` of link 3,
* the handle (end effector) at ``(0, 0, -forearm_m)`` of link 4.

At zero angles the arm hangs down and the forearm continues it; q4 = 90 deg puts the forearm
forwards. Each link ``i`` carries a mass, a centre of mass in its own frame and a diagonal
inertia about that centre. The joint-space terms come from one recursive Newton-Euler routine
(:func:`rnea`): inverse dynamics with gravity and an external force at the handle, plus the full
moment transmitted through every joint, whose component off the joint axis loads the torque
sensor's non-axial sensitivity (sec. 2.2).

Everything here is compiled with numba; arrays are float64, joints on the first axis.
"""

from __future__ import annotations

import math

import numba
import numpy as np

N_JOINTS = 4
#: Joint axes in their parent frames (a rotation about its own axis leaves the axis unchanged).
AXES = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
GRAVITY_M_S2 = 9.81


@numba.njit(cache=True, error_model="numpy")
def _rot_into(r, axis, angle):
    """The rotation of :func:`rot` written into ``r`` (3, 3)."""
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    v = 1.0 - c
    r[0, 0] = c + x * x * v
    r[0, 1] = x * y * v - z * s
    r[0, 2] = x * z * v + y * s
    r[1, 0] = y * x * v + z * s
    r[1, 1] = c + y * y * v
    r[1, 2] = y * z * v - x * s
    r[2, 0] = z * x * v - y * s
    r[2, 1] = z * y * v + x * s
    r[2, 2] = c + z * z * v


@numba.njit(cache=True, error_model="numpy")
def rot(axis, angle):
    """Rotation matrix about the unit vector ``axis`` by ``angle`` (Rodrigues)."""
    r = np.empty((3, 3))
    _rot_into(r, axis, angle)
    return r


@numba.njit(cache=True, error_model="numpy")
def _mv(r, v):
    out = np.empty(3)
    for i in range(3):
        out[i] = r[i, 0] * v[0] + r[i, 1] * v[1] + r[i, 2] * v[2]
    return out


@numba.njit(cache=True, error_model="numpy")
def _mm_into(out, a, b):
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@numba.njit(cache=True, error_model="numpy")
def _mm(a, b):
    out = np.empty((3, 3))
    _mm_into(out, a, b)
    return out


@numba.njit(cache=True, error_model="numpy")
def cross_s(a0, a1, a2, b0, b1, b2):
    """The cross product ``a x b`` on scalars (no allocation)."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True, error_model="numpy")
def mv_s(r, v0, v1, v2):
    """:func:`_mv` on scalars."""
    return (r[0, 0] * v0 + r[0, 1] * v1 + r[0, 2] * v2, r[1, 0] * v0 + r[1, 1] * v1 + r[1, 2] * v2,
            r[2, 0] * v0 + r[2, 1] * v1 + r[2, 2] * v2)


@numba.njit(cache=True, error_model="numpy")
def mtv_s(r, v0, v1, v2):
    """``r^T v`` on scalars (no allocation)."""
    return (r[0, 0] * v0 + r[1, 0] * v1 + r[2, 0] * v2, r[0, 1] * v0 + r[1, 1] * v1 + r[2, 1] * v2,
            r[0, 2] * v0 + r[1, 2] * v1 + r[2, 2] * v2)


@numba.njit(cache=True, error_model="numpy")
def rnea(q, qd, qdd, mass, com, inertia, upper_arm_m, forearm_m, g, f_ee):
    """Recursive Newton-Euler inverse dynamics of the chain (eq. 16, link side).

    Parameters
    ----------
    q, qd, qdd : ndarray, shape (4,)
        Joint angles (rad), velocities (rad/s), accelerations (rad/s^2).
    mass : ndarray, shape (4,)
    com : ndarray, shape (4, 3)
        Centre of mass of each link in its own frame (m).
    inertia : ndarray, shape (4, 3)
        Principal inertias about the centre of mass, in the link frame (kg m^2).
    upper_arm_m, forearm_m : float
        Shoulder-elbow and elbow-handle distances.
    g : float
        Gravity (m/s^2), 0 for the inertial terms alone.
    f_ee : ndarray, shape (3,)
        Force the environment (the user's hand) applies to the handle, world frame (N).

    Returns
    -------
    tau : ndarray, shape (4,)
        Joint torques that produce ``qdd``: ``M qdd + C qd + G - J^T f_ee``.
    moment : ndarray, shape (4, 3)
        Moment transmitted through each joint onto its link, in the link's frame (N m); computed on
        scalars, without temporary arrays (it runs several times per simulated period).
    """
    rots = np.empty((N_JOINTS, 3, 3))
    forces = np.empty((N_JOINTS, 3))
    torques = np.empty((N_JOINTS, 3))
    w0 = w1 = w2 = 0.0
    dw0 = dw1 = dw2 = 0.0
    a00, a01, a02 = 0.0, 0.0, g  # base accelerating upwards = gravity
    for i in range(N_JOINTS):
        ax0, ax1, ax2 = AXES[i, 0], AXES[i, 1], AXES[i, 2]
        ri = rots[i]
        _rot_into(ri, AXES[i], q[i])
        o0, o1, o2 = 0.0, 0.0, (-upper_arm_m if i == 3 else 0.0)  # joint_origins
        c0, c1, c2 = cross_s(dw0, dw1, dw2, o0, o1, o2)
        e0, e1, e2 = cross_s(w0, w1, w2, o0, o1, o2)
        d0, d1, d2 = cross_s(w0, w1, w2, e0, e1, e2)
        a00, a01, a02 = mtv_s(ri, a00 + c0 + d0, a01 + c1 + d1, a02 + c2 + d2)
        p0, p1, p2 = mtv_s(ri, w0, w1, w2)
        w0, w1, w2 = p0 + qd[i] * ax0, p1 + qd[i] * ax1, p2 + qd[i] * ax2
        m0, m1, m2 = mtv_s(ri, dw0, dw1, dw2)
        x0, x1, x2 = cross_s(p0, p1, p2, ax0, ax1, ax2)
        dw0, dw1, dw2 = m0 + qdd[i] * ax0 + qd[i] * x0, m1 + qdd[i] * ax1 + qd[i] * x1, m2 + qdd[i] * ax2 + qd[i] * x2
        c0, c1, c2 = cross_s(dw0, dw1, dw2, com[i, 0], com[i, 1], com[i, 2])
        e0, e1, e2 = cross_s(w0, w1, w2, com[i, 0], com[i, 1], com[i, 2])
        d0, d1, d2 = cross_s(w0, w1, w2, e0, e1, e2)
        forces[i, 0], forces[i, 1], forces[i, 2] = mass[i] * (a00 + c0 + d0), mass[i] * (a01 + c1 + d1), \
            mass[i] * (a02 + c2 + d2)
        iw0, iw1, iw2 = inertia[i, 0] * w0, inertia[i, 1] * w1, inertia[i, 2] * w2
        x0, x1, x2 = cross_s(w0, w1, w2, iw0, iw1, iw2)
        torques[i, 0], torques[i, 1], torques[i, 2] = inertia[i, 0] * dw0 + x0, inertia[i, 1] * dw1 + x1, \
            inertia[i, 2] * dw2 + x2
    r_world = np.eye(3)
    for i in range(N_JOINTS):
        r_world = _mm(r_world, rots[i])
    # external force at the handle, expressed in link-4 frame (reaction on the chain: -f_ee is what
    # the chain must supply, so it enters as the force the link exerts on the environment)
    f0, f1, f2 = mtv_s(r_world, f_ee[0], f_ee[1], f_ee[2])
    f0, f1, f2 = -f0, -f1, -f2
    n0, n1, n2 = cross_s(0.0, 0.0, -forearm_m, f0, f1, f2)
    tau = np.empty(N_JOINTS)
    moment = np.empty((N_JOINTS, 3))
    eye = np.eye(3)
    for i in range(N_JOINTS - 1, -1, -1):
        r_next = eye if i == N_JOINTS - 1 else rots[i + 1]
        h0, h1, h2 = mv_s(r_next, f0, f1, f2)
        g0, g1, g2 = mv_s(r_next, n0, n1, n2)
        c0, c1, c2 = cross_s(com[i, 0], com[i, 1], com[i, 2], forces[i, 0], forces[i, 1], forces[i, 2])
        o2 = -upper_arm_m if i + 1 == 3 else 0.0  # org_next: joint_origins[i + 1], zero past the last joint
        e0, e1, e2 = cross_s(0.0, 0.0, o2, h0, h1, h2)
        n0, n1, n2 = torques[i, 0] + g0 + c0 + e0, torques[i, 1] + g1 + c1 + e1, torques[i, 2] + g2 + c2 + e2
        tau[i] = n0 * AXES[i, 0] + n1 * AXES[i, 1] + n2 * AXES[i, 2]
        moment[i, 0], moment[i, 1], moment[i, 2] = n0, n1, n2
        f0, f1, f2 = h0 + forces[i, 0], h1 + forces[i, 1], h2 + forces[i, 2]
    return tau, moment


@numba.njit(cache=True, error_model="numpy")
def mass_matrix(q, mass, com, inertia, upper_arm_m, forearm_m):
    """Joint-space inertia M(theta) of eq. 16, shape (4, 4), column j = rnea(qdd = e_j), no gravity."""
    m = np.empty((N_JOINTS, N_JOINTS))
    z = np.zeros(N_JOINTS)
    f0 = np.zeros(3)
    for j in range(N_JOINTS):
        e = np.zeros(N_JOINTS)
        e[j] = 1.0
        col, _ = rnea(q, z, e, mass, com, inertia, upper_arm_m, forearm_m, 0.0, f0)
        m[:, j] = col
    return m


@numba.njit(cache=True, error_model="numpy")
def bias_torque(q, qd, mass, com, inertia, upper_arm_m, forearm_m, g):
    """C(theta, theta_dot) theta_dot + G(theta) of eq. 16, shape (4,)."""
    tau, _ = rnea(q, qd, np.zeros(N_JOINTS), mass, com, inertia, upper_arm_m, forearm_m, g, np.zeros(3))
    return tau


@numba.njit(cache=True, error_model="numpy")
def gravity_torque(q, mass, com, inertia, upper_arm_m, forearm_m, g):
    """G(theta) of eq. 16 (and the gravity moments through each joint), shapes (4,), (4, 3)."""
    z = np.zeros(N_JOINTS)
    return rnea(q, z, z, mass, com, inertia, upper_arm_m, forearm_m, g, np.zeros(3))


@numba.njit(cache=True, error_model="numpy")
def frames(q, upper_arm_m, forearm_m):
    """World rotation of each link, origin of each joint and the handle position.

    Returns
    -------
    rots : ndarray, shape (4, 3, 3)
    origins : ndarray, shape (4, 3)
    p_ee : ndarray, shape (3,)
    """
    rots = np.empty((N_JOINTS, 3, 3))
    origins = np.empty((N_JOINTS, 3))
    eye, ri = np.eye(3), np.empty((3, 3))
    p0 = p1 = p2 = 0.0
    for i in range(N_JOINTS):
        r = eye if i == 0 else rots[i - 1]
        m0, m1, m2 = mv_s(r, 0.0, 0.0, -upper_arm_m if i == 3 else 0.0)  # joint_origins
        p0, p1, p2 = p0 + m0, p1 + m1, p2 + m2
        _rot_into(ri, AXES[i], q[i])
        _mm_into(rots[i], r, ri)
        origins[i, 0], origins[i, 1], origins[i, 2] = p0, p1, p2
    m0, m1, m2 = mv_s(rots[N_JOINTS - 1], 0.0, 0.0, -forearm_m)
    return rots, origins, np.array([p0 + m0, p1 + m1, p2 + m2])


@numba.njit(cache=True, error_model="numpy")
def handle_jacobian(q, upper_arm_m, forearm_m):
    """Linear Jacobian of the handle, shape (3, 4): column j = z_j x (p_ee - o_j) (world frame)."""
    rots, origins, p_ee = frames(q, upper_arm_m, forearm_m)
    jac = np.empty((3, N_JOINTS))
    for j in range(N_JOINTS):
        z0, z1, z2 = mv_s(rots[j], AXES[j, 0], AXES[j, 1], AXES[j, 2])
        jac[0, j], jac[1, j], jac[2, j] = cross_s(z0, z1, z2, p_ee[0] - origins[j, 0], p_ee[1] - origins[j, 1],
                                                   p_ee[2] - origins[j, 2])
    return jac


@numba.njit(cache=True, error_model="numpy")
def point_jacobian(q, link, local_m, upper_arm_m, forearm_m):
    """World position of a point fixed to ``link`` (``local_m`` in its frame) and its linear Jacobian.

    Returns
    -------
    p : ndarray, shape (3,)
    jac : ndarray, shape (3, 4)
        Column j = z_j x (p - o_j) for the joints up to ``link``, zero beyond it.
    """
    rots, origins, _ = frames(q, upper_arm_m, forearm_m)
    return point_jacobian_in_frames(rots, origins, link, local_m)


@numba.njit(cache=True, error_model="numpy")
def point_position_s(rots, origins, link, l0, l1, l2):
    """World position of the point ``(l0, l1, l2)`` of ``link``'s frame, from :func:`frames`' rotations and origins (scalars)."""
    m0, m1, m2 = mv_s(rots[link], l0, l1, l2)
    return origins[link, 0] + m0, origins[link, 1] + m1, origins[link, 2] + m2


@numba.njit(cache=True, error_model="numpy")
def point_jacobian_into(jac, rots, origins, link, p0, p1, p2):
    """Linear Jacobian of the world point ``p`` fixed to ``link`` into ``jac`` (3, 4): column j = z_j x (p - o_j),
    zero beyond ``link`` (no allocation)."""
    for j in range(N_JOINTS):
        if j <= link:
            z0, z1, z2 = mv_s(rots[j], AXES[j, 0], AXES[j, 1], AXES[j, 2])
            jac[0, j], jac[1, j], jac[2, j] = cross_s(z0, z1, z2, p0 - origins[j, 0], p1 - origins[j, 1],
                                                       p2 - origins[j, 2])
        else:
            jac[0, j] = jac[1, j] = jac[2, j] = 0.0


@numba.njit(cache=True, error_model="numpy")
def point_jacobian_in_frames(rots, origins, link, local_m):
    """:func:`point_jacobian` from the link rotations and joint origins of :func:`frames`."""
    p0, p1, p2 = point_position_s(rots, origins, link, local_m[0], local_m[1], local_m[2])
    jac = np.empty((3, N_JOINTS))
    point_jacobian_into(jac, rots, origins, link, p0, p1, p2)
    return np.array([p0, p1, p2]), jac


@numba.njit(cache=True, error_model="numpy")
def inverse_dynamics_path(q, qd, qdd, mass, com, inertia, upper_arm_m, forearm_m, g):
    """M q'' + C q' + G along a path (eq. 16 applied sample by sample), shape (n, 4)."""
    out = np.empty(q.shape)
    f0 = np.zeros(3)
    for s in range(q.shape[0]):
        tau, _ = rnea(q[s], qd[s], qdd[s], mass, com, inertia, upper_arm_m, forearm_m, g, f0)
        out[s, 0], out[s, 1], out[s, 2], out[s, 3] = tau[0], tau[1], tau[2], tau[3]  # (see mass_matrix_jacobian)
    return out


def _rot_batch(axis, angle):
    """Rodrigues rotations about a fixed ``axis`` for angles of shape (n,), shape (n, 3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3)[None] + s * k[None] + (1 - c) * (k @ k)[None]


def handle_position(q, *, upper_arm_m: float, forearm_m: float) -> np.ndarray:
    """Handle position (vectorised forward kinematics) for ``q`` of shape (4,) or (n, 4); shape (3,) or (n, 3)."""
    q = np.asarray(q, dtype=float)
    qq = np.atleast_2d(q)
    r = np.repeat(np.eye(3)[None], qq.shape[0], axis=0)
    p = np.zeros((qq.shape[0], 3))
    origins = np.zeros((N_JOINTS, 3))
    origins[3, 2] = -upper_arm_m
    for i in range(N_JOINTS):
        p = p + np.einsum("nij,j->ni", r, origins[i])
        r = r @ _rot_batch(AXES[i], qq[:, i])
    p = p + np.einsum("nij,j->ni", r, np.array([0.0, 0.0, -forearm_m]))
    return p[0] if q.ndim == 1 else p


def inverse_kinematics(p_m, *, upper_arm_m: float, forearm_m: float, q3_rad: float = 0.0) -> np.ndarray:
    """Joint angles reaching handle positions ``p_m`` (shape (n, 3)) with J3 held at ``q3_rad = 0``.

    With J3 at zero, J2 and J4 are parallel: J1 turns the arm's plane, J2 / J4 solve the planar
    two-link problem in it (elbow flexed forwards, q4 > 0). Unreachable points raise ValueError.
    """
    if q3_rad != 0.0:
        raise ValueError("inverse_kinematics solves the J3 = 0 arm plane only")
    p = np.atleast_2d(np.asarray(p_m, dtype=float))
    rho = np.hypot(p[:, 1], p[:, 2])
    q1 = np.arctan2(-p[:, 1], -p[:, 2])
    r2 = p[:, 0] ** 2 + rho**2
    cos4 = (r2 - upper_arm_m**2 - forearm_m**2) / (2 * upper_arm_m * forearm_m)
    if np.any(np.abs(cos4) > 1):
        raise ValueError(f"handle position out of reach (|p| up to {np.sqrt(r2.max()):.3f} m)")
    q4 = np.arccos(cos4)
    phi = np.arctan2(p[:, 0], rho)
    q2 = phi - np.arctan2(forearm_m * np.sin(q4), upper_arm_m + forearm_m * np.cos(q4))
    return np.column_stack([q1, q2, np.zeros_like(q1), q4])


def inverse_kinematics_swivel(p_m, swivel_rad, *, upper_arm_m: float, forearm_m: float) -> np.ndarray:
    """Joint angles reaching handle positions ``p_m`` (shape (n, 3)) with the elbow at a swivel angle.

    The elbow lies on the circle of points ``upper_arm_m`` from the shoulder and ``forearm_m`` from
    the handle, around the shoulder-handle line; ``swivel_rad`` (shape (n,) or scalar) is its angle
    on that circle from the lowest point (the elbow hanging as low as the handle allows), positive by
    the right-hand rule about the shoulder-to-handle direction (for a handle in front: the elbow
    towards the body's midline). From the elbow direction
    ``u = R_1(q1) R_2(q2) (0, 0, -1) = (sin q2, -cos q2 sin q1, -cos q2 cos q1)`` follow q1 and q2; from
    the forearm direction in the link-2 frame, ``(sin q4 cos q3, sin q4 sin q3, -cos q4)``, q3 and q4.
    Unreachable points and handles straight below the shoulder (no lowest elbow) raise ValueError.
    """
    p = np.atleast_2d(np.asarray(p_m, dtype=float))
    d = np.linalg.norm(p, axis=1)
    a = (upper_arm_m**2 - forearm_m**2 + d**2) / (2 * d)
    if np.any(np.abs(a) > upper_arm_m) or np.any(d > upper_arm_m + forearm_m):
        raise ValueError(f"handle position out of reach (|p| up to {d.max():.3f} m)")
    n = p / d[:, None]
    down = np.array([0.0, 0.0, -1.0])
    w_low = down[None] - (n @ down)[:, None] * n
    norm = np.linalg.norm(w_low, axis=1)
    if np.any(norm < 1e-9):
        raise ValueError("handle straight below or above the shoulder: the lowest elbow is not defined")
    w_low /= norm[:, None]
    psi = np.broadcast_to(np.asarray(swivel_rad, dtype=float), d.shape)
    w = np.cos(psi)[:, None] * w_low + np.sin(psi)[:, None] * np.cross(n, w_low)
    elbow = a[:, None] * n + np.sqrt(upper_arm_m**2 - a**2)[:, None] * w
    u = elbow / upper_arm_m
    q2 = np.arcsin(np.clip(u[:, 0], -1.0, 1.0))
    q1 = np.arctan2(-u[:, 1], -u[:, 2])
    f = (p - elbow) / forearm_m
    r12 = _rot_batch(AXES[0], q1) @ _rot_batch(AXES[1], q2)
    f2 = np.einsum("nji,nj->ni", r12, f)  # (R1 R2)^T f
    q4 = np.arccos(np.clip(-f2[:, 2], -1.0, 1.0))
    q3 = np.arctan2(f2[:, 1], f2[:, 0])
    return np.column_stack([q1, q2, q3, q4])


def average_link_inertia(mass, com, inertia, *, upper_arm_m: float, forearm_m: float, grid_rad) -> np.ndarray:
    """Average of the diagonal of M(theta) over a grid of poses (Table 6 'Avg. Link Inertia').

    Parameters
    ----------
    grid_rad : sequence of 4 ndarrays
        Angles of each joint on the grid (the average is over their Cartesian product).

    Returns
    -------
    ndarray, shape (4,)
        kg m^2, one per joint.
    """
    mass, com, inertia = (np.asarray(a, dtype=float) for a in (mass, com, inertia))
    total = np.zeros(N_JOINTS)
    count = 0
    for q1 in grid_rad[0]:
        for q2 in grid_rad[1]:
            for q3 in grid_rad[2]:
                for q4 in grid_rad[3]:
                    m = mass_matrix_jacobian(np.array([q1, q2, q3, q4]), mass, com, inertia, upper_arm_m, forearm_m)
                    total += np.diag(m)
                    count += 1
    return total / count


def natural_frequency_hz(k_n_m_per_rad, link_inertia_kg_m2, motor_inertia_kg_m2):
    """Eq. 15: ``sqrt(k / I) / (2 pi)`` with ``I = I_l I_m / (I_l + I_m)`` (eq. 14)."""
    i_l = np.asarray(link_inertia_kg_m2, dtype=float)
    i_m = np.asarray(motor_inertia_kg_m2, dtype=float)
    reduced = i_l * i_m / (i_l + i_m)
    return np.sqrt(np.asarray(k_n_m_per_rad, dtype=float) / reduced) / (2 * np.pi)


@numba.njit(cache=True, error_model="numpy")
def mass_matrix_jacobian(q, mass, com, inertia, upper_arm_m, forearm_m):
    """M(theta) as sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i (centre-of-mass Jacobians), shape (4, 4).

    The same matrix as :func:`mass_matrix` by another road (one kinematic pass, no Newton-Euler),
    used in the simulation loop because it is several times faster.
    """
    rots, origins, _ = frames(q, upper_arm_m, forearm_m)
    zs = np.empty((N_JOINTS, 3))  # no slice assignments: numba would compile their error message (seconds)
    for j in range(N_JOINTS):
        zs[j, 0], zs[j, 1], zs[j, 2] = mv_s(rots[j], AXES[j, 0], AXES[j, 1], AXES[j, 2])
    m = np.zeros((N_JOINTS, N_JOINTS))
    for i in range(N_JOINTS):
        p_c = origins[i] + _mv(rots[i], com[i])
        jv = np.zeros((3, N_JOINTS))
        jw = np.zeros((3, N_JOINTS))
        for j in range(i + 1):
            d = p_c - origins[j]
            jv[0, j], jv[1, j], jv[2, j] = cross_s(zs[j, 0], zs[j, 1], zs[j, 2], d[0], d[1], d[2])
            jw[0, j], jw[1, j], jw[2, j] = zs[j, 0], zs[j, 1], zs[j, 2]
        r = rots[i]
        wl = np.empty((N_JOINTS, 3))
        for a in range(i + 1):
            wl[a, 0], wl[a, 1], wl[a, 2] = mtv_s(r, jw[0, a], jw[1, a], jw[2, a])
        for a in range(i + 1):
            for b in range(a, i + 1):
                v = mass[i] * (jv[0, a] * jv[0, b] + jv[1, a] * jv[1, b] + jv[2, a] * jv[2, b])
                v += inertia[i, 0] * wl[a, 0] * wl[b, 0] + inertia[i, 1] * wl[a, 1] * wl[b, 1] \
                    + inertia[i, 2] * wl[a, 2] * wl[b, 2]
                m[a, b] += v
                if b != a:
                    m[b, a] += v
    return m
