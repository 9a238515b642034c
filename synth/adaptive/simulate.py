"""The 1 kHz loop: encoder -> adaptive compliance controller -> motors + human -> X-Y table.

Per control period k (time t_k = k dt):

1. encoder reading q_k of the true rod position (quantised), velocity estimate by a low-passed
   backward difference;
2. controller (eqs. 5, 13, 2, 8, then the eq. 11 update of the heights, which runs whether or not
   the motors are enabled, as in the paper's motors-off trainings);
3. motor force: f_c saturated, or 0 with motors disabled;
4. human force from the human model (:mod:`synth.adaptive.human`);
5. the table advances one period under motor + human force (:mod:`synth.adaptive.plant`).

The loop is compiled with numba (``run_training_nb``); ``run_training_nb.py_func`` is the same code
run by the Python interpreter, used by the tests to check the compiled loop to 1e-9.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from synth.adaptive.controller import ControllerConfig, controller_step_nb
from synth.adaptive.human import HUMAN_KEYS, N_STATE, human_step_nb, initial_human_state
from synth.adaptive.plant import plant_step_nb

_DELAY_INDEX = HUMAN_KEYS.index("visual_delay_s")


@dataclass(frozen=True)
class TrainingResult:
    """Everything one simulated training produced (recorded channels and ground truth).

    Attributes
    ----------
    t_s : ndarray, shape (n,)
    position_m : ndarray, shape (n, 2)
        Encoder readings.
    true_position_m, true_velocity_m_per_s : ndarray, shape (n, 2)
    reference_m, reference_velocity_m_per_s : ndarray, shape (n, 2)
    force_command_n : ndarray, shape (n, 2)
        Force sent to the drivers (0 with motors disabled).
    assistive_force_n : ndarray, shape (n, 2)
        f_c of eq. 8 as computed (also with motors disabled).
    kp_n_per_m : ndarray, shape (n, 2)
        Current stiffness gains from the map (eq. 13).
    intended_position_m, human_force_n : ndarray, shape (n, 2)
    attending, lapse_kind, submovement_active : ndarray, shape (n,), int8
    severity, fatigue : ndarray, shape (n,)
    map_t_s : ndarray, shape (n_map,)
    map_heights_n_per_m : ndarray, shape (n_map, 2, P)
        Heights a(t) at each map sample (before that period's update).
    final_heights_n_per_m : ndarray, shape (2, P)
    final_human_state : ndarray, shape (N_STATE,)
    """

    t_s: np.ndarray
    position_m: np.ndarray
    true_position_m: np.ndarray
    true_velocity_m_per_s: np.ndarray
    reference_m: np.ndarray
    reference_velocity_m_per_s: np.ndarray
    force_command_n: np.ndarray
    assistive_force_n: np.ndarray
    kp_n_per_m: np.ndarray
    intended_position_m: np.ndarray
    human_force_n: np.ndarray
    attending: np.ndarray
    lapse_kind: np.ndarray
    submovement_active: np.ndarray
    severity: np.ndarray
    fatigue: np.ndarray
    map_t_s: np.ndarray
    map_heights_n_per_m: np.ndarray
    final_heights_n_per_m: np.ndarray
    final_human_state: np.ndarray


@njit(cache=True, error_model="numpy")
def run_training_nb(reference_m, reference_vel, aim_m, aim_vel, motors_on, heights0, centers_m, width_m,
                    normalising_gain_m2, tau_s, k_gain, damping_factor, ctrl_mass_kg, gg_floor, a_min, plant_p, hp,
                    human_state0, fatigue, normals, uniforms, start_m, reach_length_m, map_every):
    """Compiled loop over one training; see the module docstring. Inputs are not modified."""
    n = reference_m.shape[0]
    n_rbf = heights0.shape[1]
    dt = plant_p[10]
    res = plant_p[6]
    alpha_v = plant_p[7]
    flim = plant_p[5]
    delay_n = int(round(hp[_DELAY_INDEX] / dt))

    heights = heights0.copy()
    hs = human_state0.copy()
    pos = np.empty(2)
    pos[0] = human_state0[0]
    pos[1] = human_state0[1]
    vel = np.zeros(2)
    q = np.empty(2)
    q_prev = np.empty(2)
    for a in range(2):
        q_prev[a] = round(pos[a] / res) * res
    v_est = np.zeros(2)
    g = np.empty(n_rbf)
    kp = np.empty(2)
    fc = np.empty(2)
    fh = np.empty(2)
    ftot = np.empty(2)
    # this period's rows of the inputs, copied element by element into arrays held by the loop (the
    # reference) or tuples (the human model's draws): a row view (``reference_m[k]``) is a new array each
    # period, whose reference counting (atomic operations in numba's runtime) cost more than the copies;
    # the start and the workspace reach the human model as tuples too, since it counts its array
    # arguments up and down every period (docs/performance.md); same values
    ref_k = np.empty(2)
    ref_vel_k = np.empty(2)
    start_t = (start_m[0], start_m[1])
    workspace_t = (plant_p[8], plant_p[9])

    out_q = np.empty((n, 2))
    out_pos = np.empty((n, 2))
    out_vel = np.empty((n, 2))
    out_cmd = np.empty((n, 2))
    out_fc = np.empty((n, 2))
    out_kp = np.empty((n, 2))
    out_xint = np.empty((n, 2))
    out_fh = np.empty((n, 2))
    out_att = np.empty(n, np.int8)
    out_lapse = np.empty(n, np.int8)
    out_sm = np.empty(n, np.int8)
    out_sev = np.empty(n)
    n_map = (n + map_every - 1) // map_every
    out_map = np.empty((n_map, 2, n_rbf))

    for k in range(n):
        t = k * dt
        for a in range(2):
            q[a] = round(pos[a] / res) * res
            v_est[a] += alpha_v * ((q[a] - q_prev[a]) / dt - v_est[a])
            q_prev[a] = q[a]
            out_q[k, a] = q[a]
            out_pos[k, a] = pos[a]
            out_vel[k, a] = vel[a]
        if k % map_every == 0:  # a(t_k), before this period's update (element by element: no slice
            for a in range(2):    # assignment, whose shape-check message numba compiles for seconds)
                for i in range(n_rbf):
                    out_map[k // map_every, a, i] = heights[a, i]
        for a in range(2):
            ref_k[a] = reference_m[k, a]
            ref_vel_k[a] = reference_vel[k, a]
        controller_step_nb(q, v_est, ref_k, ref_vel_k, heights, centers_m, width_m,
                           normalising_gain_m2, tau_s, k_gain, damping_factor, ctrl_mass_kg, dt, gg_floor, a_min, g, kp, fc)
        felt = 0.0
        for a in range(2):
            cmd = 0.0
            if motors_on:
                cmd = min(max(fc[a], -flim), flim)
            out_cmd[k, a] = cmd
            out_fc[k, a] = fc[a]
            out_kp[k, a] = kp[a]
            felt += cmd * cmd
        felt = math.sqrt(felt)
        normals_k = (normals[k, 0], normals[k, 1], normals[k, 2], normals[k, 3], normals[k, 4], normals[k, 5],
                     normals[k, 6])
        uniforms_k = (uniforms[k, 0], uniforms[k, 1], uniforms[k, 2], uniforms[k, 3])
        human_step_nb(k, t, hs, hp, pos, vel, aim_m, aim_vel, out_pos, delay_n, felt, fatigue[k], start_t,
                      reach_length_m, workspace_t, dt, normals_k, uniforms_k, fh)
        for a in range(2):
            out_xint[k, a] = hs[a]
            out_fh[k, a] = fh[a]
            ftot[a] = out_cmd[k, a] + fh[a]
        out_att[k] = np.int8(hs[12] > 0.5)
        out_lapse[k] = np.int8(hs[16])
        out_sm[k] = np.int8(hs[4] > 0.5)
        out_sev[k] = hs[19]
        plant_step_nb(pos, vel, ftot, plant_p)
    return (out_q, out_pos, out_vel, out_cmd, out_fc, out_kp, out_xint, out_fh, out_att, out_lapse, out_sm,
            out_sev, out_map, heights, hs)


def _as_tuple(values) -> tuple[float, ...]:
    """A parameter vector as a tuple of floats: the compiled loop then holds the values as constants
    (an array could alias the loop's outputs, so every use would be a load; docs/performance.md)."""
    return tuple(float(v) for v in np.asarray(values, dtype=float))


def simulate_training(reference_m: np.ndarray, reference_velocity_m_per_s: np.ndarray, *, motors_on: bool,
                      heights_n_per_m: np.ndarray, config: ControllerConfig, plant_p: np.ndarray, human_p: np.ndarray,
                      fatigue: np.ndarray, normals: np.ndarray, uniforms: np.ndarray, start_m: np.ndarray,
                      reach_length_m: float, map_rate_hz: float, aim_offset_m: np.ndarray | None = None,
                      human_state: np.ndarray | None = None, compiled: bool = True) -> TrainingResult:
    """Simulate one training (pure: inputs are copied).

    Parameters
    ----------
    reference_m, reference_velocity_m_per_s : ndarray, shape (n, 2)
        Target r(t) and dr/dt at the control rate.
    motors_on : bool
        False: the drives are disabled (no force), the map still adapts.
    heights_n_per_m : ndarray, shape (2, P)
        Map state a at the start (eq. 12: alpha0 [1 ... 1] for every training of the study).
    config : ControllerConfig
    plant_p, human_p : ndarray
        :func:`synth.adaptive.plant.pack_plant_params`, :func:`synth.adaptive.human.pack_human_params`.
    fatigue : ndarray, shape (n,)
    normals, uniforms : ndarray
        :func:`synth.adaptive.human.draw_human_noise`.
    start_m : ndarray, shape (2,)
        Start of the reaching path (hand starts there unless ``human_state`` says otherwise).
    reach_length_m, map_rate_hz : float
    aim_offset_m : ndarray, shape (n, 2), optional
        Deliberate offset of what the subject follows (the Fig. 7 demonstration).
    human_state : ndarray, shape (N_STATE,), optional
    compiled : bool
        False runs the same loop in the Python interpreter (slow; for tests).
    """
    ref = np.ascontiguousarray(reference_m, dtype=float)
    ref_v = np.ascontiguousarray(reference_velocity_m_per_s, dtype=float)
    n = ref.shape[0]
    if aim_offset_m is None:
        aim, aim_v = ref, ref_v
    else:
        off = np.ascontiguousarray(aim_offset_m, dtype=float)
        aim = ref + off
        aim_v = ref_v + np.gradient(off, config.dt_s, axis=0)
    hs0 = initial_human_state(np.asarray(start_m, dtype=float)) if human_state is None else np.array(human_state)
    assert hs0.shape == (N_STATE,)
    map_every = max(1, int(round(1.0 / (map_rate_hz * config.dt_s))))
    fn = run_training_nb if compiled else run_training_nb.py_func
    out = fn(ref, ref_v, aim, aim_v, bool(motors_on), np.array(heights_n_per_m, dtype=float), config.centers_m,
             config.width_m, config.normalising_gain_m2, config.tau_s, config.k_n_per_m2_s, config.damping_factor,
             np.asarray(config.mass_kg, dtype=float), config.gg_floor, config.a_min_n_per_m, _as_tuple(plant_p),
             _as_tuple(human_p), hs0,
             np.ascontiguousarray(fatigue, dtype=float), normals, uniforms, np.asarray(start_m, dtype=float),
             float(reach_length_m), map_every)
    (q, pos, vel, cmd, fc, kp, xint, fh, att, lapse, sm, sev, amap, a_end, hs_end) = out
    t_s = np.arange(n) * config.dt_s
    return TrainingResult(t_s=t_s, position_m=q, true_position_m=pos, true_velocity_m_per_s=vel, reference_m=ref,
                          reference_velocity_m_per_s=ref_v, force_command_n=cmd, assistive_force_n=fc,
                          kp_n_per_m=kp, intended_position_m=xint, human_force_n=fh, attending=att,
                          lapse_kind=lapse, submovement_active=sm, severity=sev, fatigue=np.array(fatigue, float),
                          map_t_s=t_s[::map_every], map_heights_n_per_m=amap, final_heights_n_per_m=a_end,
                          final_human_state=hs_end)


def warm_up() -> None:
    """Compile :func:`run_training_nb` (or load it from numba's cache) with a two-sample training, so that
    worker processes forked afterwards share the compiled loop instead of each compiling it."""
    from synth.adaptive.controller import initial_heights, make_controller_config
    from synth.adaptive.human import draw_human_noise, pack_human_params
    from synth.adaptive.params import load_human_params
    from synth.adaptive.plant import pack_plant_params

    cfg = make_controller_config()
    hp = pack_human_params("healthy")
    plant_p = pack_plant_params(load_human_params("healthy"))
    ref = np.full((2, 2), 0.2)
    normals, uniforms = draw_human_noise(np.random.default_rng(0), 2)
    simulate_training(ref, np.zeros((2, 2)), motors_on=True, heights_n_per_m=initial_heights(2, cfg.n_rbf, 1.0),
                      config=cfg, plant_p=plant_p, human_p=hp, fatigue=np.zeros(2), normals=normals,
                      uniforms=uniforms, start_m=ref[0], reach_length_m=0.1, map_rate_hz=1000.0)
