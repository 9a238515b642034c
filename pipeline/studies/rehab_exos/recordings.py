"""Recordings of the Rehab-Exos study: inventory, cohort key, simulate-if-stale, engine tasks, model tables.

The only module of :mod:`pipeline.studies.rehab_exos` that imports :mod:`synth`: it simulates the
study when its recordings are missing or stale, and it evaluates the device model's Table 6
(average link inertia and eq. 15 natural frequency) and the Table 7 gains (eq. 40), which are
properties of the model, not of any one recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.cache import digest, source_hash
from pipeline.engine import COHORT_FILE, RecordingTask, cohort_is_current, stamp_cohort
from pipeline.io.warm_up import warm_up_io
from pipeline.studies.rehab_exos.analysis import ANALYSER, analysis_key, circle_jerks
from rehab_core.errors import StudyError
from rehab_core.params import params_hash
from synth.anthropometry import table_sha256
from synth.rehab_exos import generate_study, study_tasks
from synth.rehab_exos.controller import CONTROLLERS, theoretical_gains
from synth.rehab_exos.dynamics import inverse_kinematics
from synth.rehab_exos.human import intended_handle
from synth.rehab_exos.links import table6
from synth.rehab_exos.params import section
from synth.rehab_exos.protocols import SPEEDS, circle_target
from synth.rehab_exos.stability import closed_loop_matrix, reflected_wall, spectral_radius
from synth.rehab_exos.system import build_system

__all__ = ["recording_paths", "cohort_key", "ensure_recordings", "recording_tasks", "model_table6", "model_table7",
           "model_stability", "model_smoothness"]


def _name(kind: str, args: tuple) -> str:
    if kind == "sinusoid":
        joint, comp = args
        return f"sinusoid/J{joint + 1}_{'comp' if comp else 'nocomp'}.mcap"
    if kind == "transparency":
        subject, controller, speed = args
        return f"transparency/S{subject + 1:02d}_{controller}_{speed}.mcap"
    wall, trial, controller = args
    kn = int(section("protocol", "wall")["stiffness_kn_m"][wall])
    return f"rendering/K{kn:02d}_{trial}_{controller}.mcap"


def recording_paths(sessions_dir: str | Path, *, n_subjects: int | None = None, walls=(0, 1, 2)) -> dict[tuple, Path]:
    """``{(kind, *args): path}`` of every recording of the study, in simulation order."""
    root = Path(sessions_dir)
    return {(kind, *args): root / _name(kind, args) for kind, args in study_tasks(n_subjects=n_subjects, walls=walls)}


def cohort_key(seed: int, n_subjects: int | None, walls=(0, 1, 2), repetitions: int | None = None) -> str:
    """Seed, cohort size, simulator source and parameter files (a change re-simulates)."""
    return digest("rehab-exos-cohort", int(seed), n_subjects, list(walls), repetitions,
                  source_hash(("synth.rehab_exos", "synth.anthropometry")), params_hash("rehab_exos"), table_sha256())


def ensure_recordings(sessions_dir: str | Path, *, seed: int, n_subjects: int | None = None, walls=(0, 1, 2),
                      repetitions: int | None = None, simulate: bool = True, jobs: int = 2,
                      progress: bool = False) -> bool:
    """Simulate the study into ``sessions_dir`` unless its stamp and recordings are current; True if it did.

    Before the simulation's pool forks, the simulator is compiled (or loaded from numba's cache), then
    the recording writer's and reader's kernels (:func:`pipeline.io.warm_up.warm_up_io`, the hook
    ``before_fork`` of :func:`synth.rehab_exos.generate_study`). In that order on a fresh clone, a study
    running beside this one (``make``'s other lane) has compiled and cached the shared MCAP kernels by
    the time this process needs them, so they are compiled once.
    """
    key = cohort_key(seed, n_subjects, walls, repetitions)
    paths = list(recording_paths(sessions_dir, n_subjects=n_subjects, walls=walls).values())
    if cohort_is_current(sessions_dir, key, paths):
        return False
    if not simulate:
        raise StudyError(f"rehab_exos study: recordings in {sessions_dir} are missing or stale "
                         f"({Path(sessions_dir) / COHORT_FILE}); run with simulate=True")
    if progress:
        print(f"rehab_exos: simulating {len(paths)} recordings into {sessions_dir} (seed {seed})")
    written = generate_study(sessions_dir, seed=seed, n_subjects=n_subjects, walls=walls, repetitions=repetitions,
                             jobs=jobs, progress=progress, before_fork=warm_up_io)
    if sorted(map(str, written)) != sorted(map(str, paths)):
        raise StudyError("rehab_exos study: the simulator wrote other recordings than the inventory lists")
    stamp_cohort(sessions_dir, key, seed=int(seed), n_subjects=n_subjects, recordings=len(paths))
    return True


def recording_tasks(sessions_dir: str | Path, *, cache_dir, n_subjects: int | None = None,
                    walls=(0, 1, 2)) -> dict[tuple, RecordingTask]:
    """One engine task per recording, keyed like :func:`recording_paths`."""
    key = analysis_key()
    cache = None if cache_dir is None else str(cache_dir)
    return {k: RecordingTask(str(p), analyser=ANALYSER, key=key, cache_dir=cache, label=str(p.relative_to(sessions_dir)))
            for k, p in recording_paths(sessions_dir, n_subjects=n_subjects, walls=walls).items()}


def model_table6() -> pd.DataFrame:
    """Table 6 from the link model: ``joint, link_inertia_kg_m2, natural_frequency_hz``."""
    return pd.DataFrame(table6())


def model_table7(link_inertia_kg_m2) -> pd.DataFrame:
    """Table 7 gains used and the theoretical (eq. 40) ones, per controller and joint."""
    return pd.DataFrame(theoretical_gains(link_inertia_kg_m2))


def model_stability() -> pd.DataFrame:
    """Linearised single-joint closed loop of each controller against each wall of the rendering protocol
    (:mod:`synth.rehab_exos.stability`): spectral radius of one control period with the wall's rate in
    ``e'`` (as simulated) and without it (eq. 32's constant ``tau^D``); < 1 is stable."""
    system = build_system()
    p, hand = section("protocol", "wall"), section("human", "hand")
    start = np.asarray(p["start_m"], float)
    q = inverse_kinematics(start[None], upper_arm_m=system.links.upper_arm_m, forearm_m=system.links.forearm_m)[0]
    rows = []
    for surface, normal in (("floor (T1, T2)", [0.0, 0.0, -1.0]), ("front (T3, T4)", [1.0, 0.0, 0.0])):
        k_e, b_e = reflected_wall(system.links, q, normal, stiffness_n_per_m=hand["stiffness_n_per_m"],
                                  damping_n_s_per_m=hand["damping_n_s_per_m"])
        for kx, dx in zip(p["stiffness_kn_m"], p["damping_n_s_m"]):
            k_w, d_w = reflected_wall(system.links, q, normal, stiffness_n_per_m=kx * 1e3, damping_n_s_per_m=dx)
            for name in CONTROLLERS:
                for joint in (0, 1, 3):
                    if k_w[joint] < 1.0:  # this wall does not load the joint
                        continue
                    kw = dict(wall_stiffness_n_m_per_rad=k_w[joint], wall_damping_n_m_s_per_rad=d_w[joint],
                              env_stiffness_n_m_per_rad=k_e[joint], env_damping_n_m_s_per_rad=b_e[joint])
                    rows.append({"surface": surface, "wall_kn_m": float(kx), "controller": name, "joint": f"J{joint + 1}",
                                 "wall_n_m_per_rad": float(k_w[joint]),
                                 "spectral_radius": spectral_radius(closed_loop_matrix(system, name, joint, **kw)),
                                 "spectral_radius_eq32": spectral_radius(closed_loop_matrix(
                                     system, name, joint, edot_with_wall_rate=False, **kw))})
    return pd.DataFrame(rows)


def model_smoothness(seed: int, *, circles: int = 10) -> pd.DataFrame:
    """Table 9's index of the paths the simulated subject means to draw, before any arm or exoskeleton.

    Per speed: ``circle`` (the displayed point itself, a uniform circle) and ``intended`` (the handle
    path the subject aims at, :func:`synth.rehab_exos.human.intended_handle`: the point seen with
    the visual delay plus the corrective submovements), ``circles`` circles each, the same per-circle
    analysis as the recordings (:func:`circle_jerks`: Table 9's index, and ``*_dimensionless`` the
    dimensionless squared jerk); mean over circles. This separates what the
    human model itself brings to Table 9 from what the arm, the cuffs and the controllers add.
    """
    p = section("protocol", "circle")
    fs = section("controller", "common")["control_rate_hz"]
    rows = []
    for i, (speed, w) in enumerate(zip(SPEEDS, p["speeds_deg_s"])):
        t = np.arange(int(round((p["lead_in_s"] + circles * 360.0 / w + p["lead_out_s"]) * fs))) / fs
        target, rep = circle_target(t, centre_m=[p["centre_forward_m"], p["centre_lateral_m"], 0.0],
                                    radius_m=p["diameter_m"] / 2, speed_deg_s=w, lead_in_s=p["lead_in_s"],
                                    repetitions=circles)
        hand = intended_handle(target, t, np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(7, i))))
        circle, intended = circle_jerks(target.T, rep, fs), circle_jerks(hand.T, rep, fs)
        rows.append({"speed": speed, "circle": float(circle.jerk.mean()), "intended": float(intended.jerk.mean()),
                     "circle_dimensionless": float(circle.dimensionless_jerk.mean()),
                     "intended_dimensionless": float(intended.dimensionless_jerk.mean())})
    return pd.DataFrame(rows)
