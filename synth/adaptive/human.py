"""Human models for the moving-target reaching task (Pilastro, Oboe & Shimono 2016, sec. 5).

Model (each part named with its source; the numbers and their sources are in
``data/params/adaptive/human.toml``):

* **Hand**: rigidly gripping the rod (the arm's posture-dependent endpoint inertia rides on the
  table, :mod:`synth.adaptive.arm`), pulled by a spring-damper toward an *intended hand position* x_int (equilibrium-point control,
  Flash 1987; Shadmehr & Mussa-Ivaldi 1994), through first-order muscle activation dynamics and a
  force limit:
  ``f_h = sat(K (x_int - x) + B (v_int - v) + f_synergy)``, low-passed with ``muscle_time_constant_s``.
* **Intended position**: intermittent visuomotor tracking (Miall, Weir & Stein 1993) built of
  minimum-jerk submovements (Flash & Hogan 1985). After each submovement and a pause, the next one
  is planned from what the eye saw ``visual_delay_s`` ago: displacement = visual error (target -
  hand) + seen target velocity x (delay + duration), with signal-dependent noise (Harris & Wolpert
  1998). A large correction lasts max(D, amplitude / correction_speed). ``path_anticipation`` w blends
  that extrapolation with the path itself (a patient who knows where the target turns, as people who
  repeatedly track one pattern learn to, J Mot Behav 26:204, 1994); 0 in the study (no sourced rate or
  size of that learning for these patients), 1 in a what-if of T5 (findings).
* **Stroke** (Table 1 subject 1): a severity field ``s(x, u) = place_gain clip(((x - start) . e)/L,
  0, 1) + direction_gain max(0, u . e)`` (e: impaired direction, u: direction of the submovement,
  L: reach length) lowers hand stiffness and force, lengthens submovements and the pauses between
  them (fragmented movement, Krebs et al. 1999; Rohrer et al. 2002) and adds a flexion-synergy pull
  toward the shoulder growing with reach (Dewald et al. 1995).
* **Non-stroke** (Table 1 subjects 3-4: dementia / parkinsonism, "no impairments in their limbs
  motions ... low cognitive skills"): intact motor control and a persistent, bounded **attention
  drift** of the aim: what the patient aims at is the seen target plus an Ornstein-Uhlenbeck offset
  per axis (stationary SD ``attention_drift_sd_m``, identified on T1; correlation time
  ``attention_drift_time_s``, ~0.05 Hz attention fluctuations, Castellanos et al. 2005; bounded at
  3 SD). While a motor pull above the perception threshold (``haptic_cue_threshold_n`` plus
  ``haptic_weber_fraction`` of the patient's own force, IEEE Trans. Haptics 2013, PMID 24808327) is
  felt, the attention is on the target: the offset returns with ``haptic_refocus_time_s`` and does
  not wander (``haptic_cue_rule`` 1; 0 switches it off, reported beside). The older two-state lapse
  process (attending -> lapse at ``lapse_hazard_per_s``, log-normal lengths, freeze-and-drift or
  perseveration) is kept in the code, at hazard 0 for both patients.
* **Fatigue**: capacity fatigue F in [0, fatigue_max] grows during a training with
  ``fatigue_time_constant_s`` and recovers at rest with ``recovery_time_constant_s`` (first-order
  fatigue / recovery in the spirit of Liu, Brown & Yue 2002). F lowers stiffness and force and
  lengthens pauses (gain ``fatigue_motor_gain``) and raises the lapse rate (vigilance decrement,
  Mackworth 1948; gain ``fatigue_lapse_gain``).

Identified parameters: the non-stroke attention drift SD, the stroke pause (dwell) gain and the
protocol's fan angle are identified from the paper's baseline training only (T1, motors off,
Tables 3 / 4) by :mod:`synth.adaptive.identify`; T2-T5 are predictions.

All random draws are made outside the compiled step, from a ``np.random.Generator``, and handed in
as arrays (:func:`draw_human_noise`), so a seed fixes the bytes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from synth.adaptive.params import load_human_params

#: Order of the packed human-parameter vector handed to the compiled step.
HUMAN_KEYS = (
    "hand_stiffness_n_per_m", "hand_damping_n_s_per_m", "relaxed_impedance_fraction",
    "muscle_time_constant_s", "visual_delay_s", "submovement_duration_s", "submovement_dwell_s",
    "correction_speed_m_per_s", "sdn_fraction", "aim_noise_m", "force_limit_n", "lapse_hazard_per_s",
    "lapse_median_s", "lapse_log_sd", "perseveration_probability", "drift_m_per_sqrt_s", "reacquire_delay_s",
    "haptic_cue_threshold_n", "haptic_cue_hazard_per_s", "impaired_direction_x", "impaired_direction_y",
    "severity_place_gain", "severity_direction_gain", "synergy_bias_n", "shoulder_x_m", "shoulder_y_m",
    "severity_stiffness_loss", "severity_force_loss", "severity_duration_gain", "severity_dwell_gain",
    "fatigue_motor_gain", "fatigue_lapse_gain", "attention_drift_sd_m", "attention_drift_time_s",
    "haptic_refocus_time_s", "haptic_cue_rule", "haptic_weber_fraction", "path_anticipation",
)
(_K, _B, _RELAX, _TAU_M, _DELAY, _DUR, _DWELL, _VCORR, _SDN, _AIM, _FLIM, _HAZ, _LMED, _LSD, _PPERS,
 _DRIFT, _REACQ, _CUE_F, _CUE_H, _EX, _EY, _SPLACE, _SDIR, _SYN, _SHX, _SHY, _SK, _SF, _SDUR, _SDWELL,
 _FMOT, _FLAP, _ADSD, _ADT, _REFOC, _CUERULE, _WEBER, _ANTIC) = range(len(HUMAN_KEYS))

#: Human state vector layout (see :func:`initial_human_state`).
STATE_KEYS = ("x_int_x", "x_int_y", "v_int_x", "v_int_y", "sm_active", "sm_t0", "sm_duration", "sm_start_x",
              "sm_start_y", "sm_amp_x", "sm_amp_y", "next_plan_t", "attending", "lapse_end_t", "lapse_vx",
              "lapse_vy", "lapse_kind", "f_muscle_x", "f_muscle_y", "severity", "sm_ux", "sm_uy", "drift_x", "drift_y")
N_STATE = len(STATE_KEYS)
#: Lapse kinds in the ground truth.
LAPSE_NONE, LAPSE_FREEZE, LAPSE_PERSEVERATE = 0, 1, 2
#: Columns of the pre-drawn noise: normals (aim x, aim y, drift x, drift y, lapse length, attention
#: drift x, attention drift y) and uniforms (lapse start, lapse kind, haptic cue, pause length).
N_NORMAL, N_UNIFORM = 7, 4


def pack_human_params(kind: str, *, params: dict | None = None) -> np.ndarray:
    """Human parameters for ``kind`` ("stroke", "non-stroke", "healthy") in :data:`HUMAN_KEYS` order."""
    p = load_human_params(kind) if params is None else params
    return np.array([p[k] for k in HUMAN_KEYS], dtype=float)


def initial_human_state(hand_m: np.ndarray) -> np.ndarray:
    """Attending, at rest, intended position at the hand."""
    s = np.zeros(N_STATE)
    s[0:2] = hand_m
    s[12] = 1.0
    return s


def draw_human_noise(rng: np.random.Generator, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Every random number one training's human model may use, one row per control period.

    Returns
    -------
    normals : ndarray, shape (n_samples, N_NORMAL)
    uniforms : ndarray, shape (n_samples, N_UNIFORM)
    """
    return rng.standard_normal((n_samples, N_NORMAL)), rng.random((n_samples, N_UNIFORM))


def fatigue_profile(t_s: np.ndarray, fatigue_start: float, *, fatigue_max: float,
                    fatigue_time_constant_s: float) -> np.ndarray:
    """Fatigue during a training: dF/dt = (F_max - F) / T_f from ``fatigue_start``.

    Returns
    -------
    fatigue : ndarray, shape (n_samples,)
    """
    return fatigue_max - (fatigue_max - fatigue_start) * np.exp(-np.asarray(t_s) / fatigue_time_constant_s)


def fatigue_after_rest(fatigue: float, rest_s: float, *, recovery_time_constant_s: float) -> float:
    """Recovery at rest: dF/dt = -F / T_r over ``rest_s``."""
    return float(fatigue * math.exp(-rest_s / recovery_time_constant_s))


def severity(hand_m: np.ndarray, direction: np.ndarray, start_m: np.ndarray, reach_length_m: float,
             hp: np.ndarray) -> np.ndarray:
    """Stroke severity s(x, u) at hand positions ``(n, 2)`` moving along unit ``direction`` ``(n, 2)``."""
    e = np.array([hp[_EX], hp[_EY]])
    reach = np.clip(((np.asarray(hand_m) - start_m) @ e) / reach_length_m, 0.0, 1.0)
    return hp[_SPLACE] * reach + hp[_SDIR] * np.maximum(0.0, np.asarray(direction) @ e)


@njit(cache=True, error_model="numpy")
def _severity_nb(x, y, ux, uy, start_m, reach_length_m, hp):
    reach = ((x - start_m[0]) * hp[_EX] + (y - start_m[1]) * hp[_EY]) / reach_length_m
    reach = min(max(reach, 0.0), 1.0)
    along = max(0.0, ux * hp[_EX] + uy * hp[_EY])
    return hp[_SPLACE] * reach + hp[_SDIR] * along, reach


@njit(cache=True, error_model="numpy")
def _target_shift_nb(aim_hist, kd, axis, seen_v, horizon_s, dt_s, w):
    """Predicted displacement of what is followed over ``horizon_s`` from what was seen at sample ``kd``:
    the seen velocity extrapolated, blended with weight ``w`` (``path_anticipation``) with the path itself
    (a patient who knows where the target turns; w = 0 is the extrapolation exactly)."""
    lin = seen_v * horizon_s
    if w <= 0.0:
        return lin
    j = min(kd + int(round(horizon_s / dt_s)), aim_hist.shape[0] - 1)
    return lin + w * ((aim_hist[j, axis] - aim_hist[kd, axis]) - lin)


@njit(cache=True, error_model="numpy")
def human_step_nb(k, t_s, hs, hp, pos_m, vel_m_per_s, aim_hist, aim_vel_hist, pos_hist, delay_n, felt_force_n,
                  fatigue, start_m, reach_length_m, workspace_m, dt_s, normals, uniforms, force_out):
    """One control period of the human model; updates state ``hs`` in place, writes ``force_out``.

    Parameters
    ----------
    k : int
        Sample index; ``t_s`` its time.
    hs : ndarray, shape (N_STATE,)
    hp : ndarray
        :func:`pack_human_params`.
    pos_m, vel_m_per_s : ndarray, shape (2,)
        True hand (= rod) position and velocity.
    aim_hist, aim_vel_hist : ndarray, shape (n_samples, 2)
        What the patient is to follow (target plus any deliberate offset) and its velocity.
    pos_hist : ndarray, shape (n_samples, 2)
        True hand positions up to sample k (what the display showed).
    delay_n : int
        Visual delay in samples.
    felt_force_n : float
        Magnitude of the motor force on the rod in the last period.
    fatigue : float
    normals, uniforms : ndarray, shape (N_NORMAL,), (N_UNIFORM,)
        This period's pre-drawn noise.
    force_out : ndarray, shape (2,)
        Human force on the rod.
    """
    kd = k - delay_n
    if kd < 0:
        kd = 0
    seen_aim_x = aim_hist[kd, 0]
    seen_aim_y = aim_hist[kd, 1]
    seen_x = pos_hist[kd, 0]
    seen_y = pos_hist[kd, 1]
    seen_vx = aim_vel_hist[kd, 0]
    seen_vy = aim_vel_hist[kd, 1]
    motor_fatigue = hp[_FMOT] * fatigue

    # ---- attention: attending <-> lapse
    if hs[12] > 0.5:
        hazard = hp[_HAZ] * (1.0 + hp[_FLAP] * fatigue)
        if hazard > 0.0 and uniforms[0] < hazard * dt_s:
            hs[12] = 0.0
            hs[4] = 0.0  # the submovement under way is abandoned where it is
            hs[13] = t_s + hp[_LMED] * math.exp(hp[_LSD] * normals[4])
            if uniforms[1] < hp[_PPERS]:
                hs[16] = 2.0
                hs[14] = seen_vx
                hs[15] = seen_vy
            else:
                hs[16] = 1.0
                hs[14] = 0.0
                hs[15] = 0.0
    else:
        cue = felt_force_n > hp[_CUE_F] and uniforms[2] < hp[_CUE_H] * dt_s
        if t_s >= hs[13] or cue:
            hs[12] = 1.0
            hs[16] = 0.0
            hs[11] = t_s + hp[_REACQ]
            hs[2] = 0.0
            hs[3] = 0.0

    # ---- persistent attention drift of the aim (Ornstein-Uhlenbeck, bounded at 3 stationary SDs)
    if hp[_ADSD] > 0.0:
        sd_stat = hp[_ADSD] * (1.0 + hp[_FLAP] * fatigue)
        rate = 1.0 / hp[_ADT]
        # a felt pull recalls the attention to the target; felt: above the absolute threshold plus the
        # Weber fraction of the patient's own force (the background the pull is felt against)
        own = math.sqrt(hs[17] * hs[17] + hs[18] * hs[18])
        kick = sd_stat * math.sqrt(2.0 * dt_s / hp[_ADT])
        if hp[_CUERULE] > 0.5 and felt_force_n > hp[_CUE_F] + hp[_WEBER] * own:
            rate += 1.0 / hp[_REFOC]  # the aim returns to the target ...
            kick = 0.0  # ... and does not wander while the pull is felt
        phi = math.exp(-rate * dt_s)
        bound = 3.0 * sd_stat
        for axis in range(2):
            d = phi * hs[22 + axis] + kick * normals[5 + axis]
            hs[22 + axis] = min(max(d, -bound), bound)
    seen_aim_x += hs[22]
    seen_aim_y += hs[23]

    # ---- intended position
    if hs[12] < 0.5:
        sq = hp[_DRIFT] * math.sqrt(dt_s)
        hs[0] += hs[14] * dt_s + sq * normals[2]
        hs[1] += hs[15] * dt_s + sq * normals[3]
        for axis in range(2):
            if hs[axis] < 0.0:
                hs[axis] = 0.0
            elif hs[axis] > workspace_m[axis]:
                hs[axis] = workspace_m[axis]
        hs[2] = hs[14]
        hs[3] = hs[15]
    else:
        if hs[4] < 0.5 and t_s >= hs[11]:
            # plan a minimum-jerk submovement from delayed vision (Flash & Hogan 1985; Miall et al. 1993)
            ex = seen_aim_x - seen_x
            ey = seen_aim_y - seen_y
            speed = math.sqrt(seen_vx * seen_vx + seen_vy * seen_vy)
            if speed > 1e-9:
                ux = seen_vx / speed
                uy = seen_vy / speed
            else:
                norm_e = math.sqrt(ex * ex + ey * ey)
                ux = ex / norm_e if norm_e > 1e-12 else 0.0
                uy = ey / norm_e if norm_e > 1e-12 else 0.0
            sev, _ = _severity_nb(pos_m[0], pos_m[1], ux, uy, start_m, reach_length_m, hp)
            d0 = hp[_DUR] * (1.0 + hp[_SDUR] * sev)
            lead = hp[_DELAY] + d0
            ax = ex + _target_shift_nb(aim_hist, kd, 0, seen_vx, lead, dt_s, hp[_ANTIC])
            ay = ey + _target_shift_nb(aim_hist, kd, 1, seen_vy, lead, dt_s, hp[_ANTIC])
            amp = math.sqrt(ax * ax + ay * ay)
            dur = max(d0, amp / hp[_VCORR])
            if dur > d0:  # a long correction: predict the target over its real length
                ax = ex + _target_shift_nb(aim_hist, kd, 0, seen_vx, hp[_DELAY] + dur, dt_s, hp[_ANTIC])
                ay = ey + _target_shift_nb(aim_hist, kd, 1, seen_vy, hp[_DELAY] + dur, dt_s, hp[_ANTIC])
                amp = math.sqrt(ax * ax + ay * ay)
            # signal-dependent plus constant aiming noise, independent per axis (Harris & Wolpert 1998)
            sd = math.sqrt((hp[_SDN] * amp) ** 2 + hp[_AIM] ** 2)
            ax += sd * normals[0]
            ay += sd * normals[1]
            hs[4] = 1.0
            hs[5] = t_s
            hs[6] = dur
            hs[7] = hs[0]
            hs[8] = hs[1]
            hs[9] = ax
            hs[10] = ay
            hs[20] = ux
            hs[21] = uy
            dwell = hp[_DWELL] * (1.0 + hp[_SDWELL] * sev) * (1.0 + motor_fatigue)
            u = uniforms[3]
            if u < 1e-300:
                u = 1e-300
            hs[11] = t_s + dur - dwell * math.log(u)  # pause ~ exponential with mean ``dwell``
        if hs[4] > 0.5:
            s = (t_s - hs[5]) / hs[6]
            if s >= 1.0:
                s = 1.0
                hs[4] = 0.0
            shape = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
            rate = s * s * (30.0 - 60.0 * s + 30.0 * s * s) / hs[6]
            hs[0] = hs[7] + hs[9] * shape
            hs[1] = hs[8] + hs[10] * shape
            hs[2] = hs[9] * rate
            hs[3] = hs[10] * rate
        else:
            hs[2] = 0.0
            hs[3] = 0.0

    # ---- hand impedance, synergy and weakness
    sev, reach = _severity_nb(pos_m[0], pos_m[1], hs[20], hs[21], start_m, reach_length_m, hp)
    hs[19] = sev
    capacity = max(0.0, 1.0 - motor_fatigue)
    stiff = hp[_K] * max(0.0, 1.0 - hp[_SK] * sev) * capacity
    damp = hp[_B] * max(0.0, 1.0 - hp[_SK] * sev) * capacity
    if hs[12] < 0.5:
        stiff *= hp[_RELAX]
        damp *= hp[_RELAX]
    fx = stiff * (hs[0] - pos_m[0]) + damp * (hs[2] - vel_m_per_s[0])
    fy = stiff * (hs[1] - pos_m[1]) + damp * (hs[3] - vel_m_per_s[1])
    if hp[_SYN] > 0.0:
        dx = hp[_SHX] - pos_m[0]
        dy = hp[_SHY] - pos_m[1]
        dn = math.sqrt(dx * dx + dy * dy)
        if dn > 1e-9:
            fx += hp[_SYN] * reach * dx / dn
            fy += hp[_SYN] * reach * dy / dn
    flim = hp[_FLIM] * max(0.0, 1.0 - hp[_SF] * sev) * capacity
    fn = math.sqrt(fx * fx + fy * fy)
    if fn > flim:
        fx *= flim / fn
        fy *= flim / fn
    a = dt_s / hp[_TAU_M]
    hs[17] += a * (fx - hs[17])
    hs[18] += a * (fy - hs[18])
    force_out[0] = hs[17]
    force_out[1] = hs[18]
