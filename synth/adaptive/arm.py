"""The patient's arm on the grip rod: its apparent (endpoint) inertia over the table's workspace.

The hand grips the rod, so the table carries the arm's inertia as well as its own. The arm is a
planar two-link chain (shoulder fixed at (``shoulder_x_m``, ``shoulder_y_m``), upper arm; forearm
and hand as one rigid link, the wrist held in the grip), with de Leva's (1996) segment masses,
lengths, centres of mass and radii of gyration of the patient's sex scaled by their stature and body
mass (:mod:`synth.anthropometry`, the project's one de Leva table). At a hand
position the elbow angle follows from the two link lengths (the elbow lateral to the shoulder-hand
line, mirrored for the left arm), and the endpoint inertia is

    Lambda(x) = J(q)^-T M(q) J(q)^-1                                               (Hogan 1985)

with M(q) the joint-space inertia of the two-link arm and J(q) its hand Jacobian. Lambda is a full
2 x 2 matrix: the arm is heavier along the forearm than across it (the inertia ellipse, Hogan 1985,
Biol Cybern 52:315; Gordon, Ghilardi, Cooper & Ghez 1994, Exp Brain Res 99:112), and in front of
the body the forearm lies across it, so the arm's apparent mass is larger along the table's X than
along Y. The velocity terms of the arm's
dynamics (Coriolis, centripetal, dLambda/dt v) scale with the squared hand speed and are neglected
at the task's 1.8 cm/s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from synth.anthropometry import de_leva_table, segment_parameters

#: Order of the packed arm-parameter vector (lengths m, masses kg, inertias kg m^2 about the centres).
ARM_KEYS = ("upper_arm_m", "forearm_to_grip_m", "upper_arm_kg", "forearm_hand_kg", "upper_arm_com_m",
            "forearm_hand_com_m", "upper_arm_inertia_kg_m2", "forearm_hand_inertia_kg_m2", "shoulder_x_m",
            "shoulder_y_m", "arm_side", "max_cos_elbow")
N_ARM = len(ARM_KEYS)


def pack_arm_params(human: dict) -> np.ndarray:
    """The two-link arm of a patient (``human.toml``: sex, stature, body mass, shoulder, side) in :data:`ARM_KEYS` order.

    The grip rod is held in the middle of the palm: link 2 runs from the elbow to the wrist plus half
    the hand's length; the hand's centre of mass is taken at the grip.
    """
    a = de_leva_table(human["sex"])
    seg = segment_parameters(human["stature_m"], human["body_mass_kg"], human["sex"])
    m_ua, l_ua, rt_ua, _ = seg["upper_arm"]
    m_fa, l_fa, rt_fa, _ = seg["forearm"]
    m_h, l_h, rt_h, _ = seg["hand"]
    grip = l_fa + 0.5 * l_h
    c_fa = a["forearm_com_fraction"] * l_fa
    m2 = m_fa + m_h
    c2 = (m_fa * c_fa + m_h * grip) / m2
    i2 = m_fa * (rt_fa**2 + (c_fa - c2) ** 2) + m_h * (rt_h**2 + (grip - c2) ** 2)
    values = {"upper_arm_m": l_ua, "forearm_to_grip_m": grip, "upper_arm_kg": m_ua, "forearm_hand_kg": m2,
              "upper_arm_com_m": a["upper_arm_com_fraction"] * l_ua, "forearm_hand_com_m": c2,
              "upper_arm_inertia_kg_m2": m_ua * rt_ua**2, "forearm_hand_inertia_kg_m2": i2,
              "shoulder_x_m": human["shoulder_x_m"], "shoulder_y_m": human["shoulder_y_m"],
              "arm_side": human["arm_side"], "max_cos_elbow": math.cos(math.radians(human["elbow_min_flexion_deg"]))}
    return np.array([values[k] for k in ARM_KEYS], dtype=float)


@njit(cache=True, error_model="numpy")
def endpoint_inertia_nb(x_m, y_m, arm_p, first=0):
    """Lambda = J^-T M J^-1 (Hogan 1985) of the arm with the hand at (x_m, y_m): (Lambda_xx, Lambda_xy, Lambda_yy).

    Beyond the reach of the links (or closer than ``max_cos_elbow`` allows) the elbow stays at its
    limit: the patient leans the trunk rather than lock the elbow straight. ``arm_p`` holds
    :data:`ARM_KEYS` from index ``first`` on (the plant's parameter vector holds them after its own).
    """
    o = first
    l1, l2, m1, m2 = arm_p[o], arm_p[o + 1], arm_p[o + 2], arm_p[o + 3]
    c1, c2, i1, i2 = arm_p[o + 4], arm_p[o + 5], arm_p[o + 6], arm_p[o + 7]
    dx = x_m - arm_p[o + 8]
    dy = y_m - arm_p[o + 9]
    r2 = dx * dx + dy * dy
    ce = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    ce = min(max(ce, -arm_p[o + 11]), arm_p[o + 11])
    q2 = arm_p[o + 10] * math.acos(ce)  # right arm (+1): elbow lateral, to the right of the shoulder-hand line
    q1 = math.atan2(dy, dx) - math.atan2(l2 * math.sin(q2), l1 + l2 * ce)
    m11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * ce)
    m12 = i2 + m2 * (c2 * c2 + l1 * c2 * ce)
    m22 = i2 + m2 * c2 * c2
    s1, co1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    j11, j12 = -l1 * s1 - l2 * s12, -l2 * s12
    j21, j22 = l1 * co1 + l2 * c12, l2 * c12
    det = j11 * j22 - j12 * j21
    # J^-1 = [[j22, -j12], [-j21, j11]] / det; Lambda = J^-T M J^-1
    a11, a12, a21, a22 = j22 / det, -j12 / det, -j21 / det, j11 / det
    t11 = m11 * a11 + m12 * a21
    t12 = m11 * a12 + m12 * a22
    t21 = m12 * a11 + m22 * a21
    t22 = m12 * a12 + m22 * a22
    return a11 * t11 + a21 * t21, a11 * t12 + a21 * t22, a12 * t12 + a22 * t22


def endpoint_inertia(hand_m: np.ndarray, arm_p: np.ndarray) -> np.ndarray:
    """:func:`endpoint_inertia_nb` at one hand position ``(2,)``; returns Lambda ``(2, 2)`` in kg."""
    lxx, lxy, lyy = endpoint_inertia_nb(float(hand_m[0]), float(hand_m[1]), np.ascontiguousarray(arm_p, dtype=float))
    return np.array([[lxx, lxy], [lxy, lyy]])
