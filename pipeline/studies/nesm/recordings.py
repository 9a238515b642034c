"""Recordings of the NESM-gamma study: inventory, cohort key, simulate-if-stale, engine tasks, and the
model curves of Fig. 8a (the only module of :mod:`pipeline.studies.nesm` that imports :mod:`synth`).

Fig. 8a is a simulation in the paper too ("by calculating the transfer functions in TABLE I ...
based on the identified open-loop system"): :func:`model_curves` evaluates TABLE I with the
identification model (only I_M and B_F, sec. II-E) and, as a sensitivity, with the full lumped model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.cache import digest, source_hash
from pipeline.engine import RecordingTask, cohort_is_current, stamp_cohort
from pipeline.studies.nesm import JOINTS, SPEEDS_BPM, TASKS
from pipeline.studies.nesm.analysis import ANALYSER, analysis_key
from rehab_core.errors import StudyError
from rehab_core.params import params_hash
from synth.nesm.controller import loop_delay_s
from synth.nesm.design import FIG8A_FREQ_HZ, discrete_loop_response, fig8a_impedance_parting_hz, sine_peak_current_a
from synth.nesm.params import values
from synth.nesm.plant import load_units
from synth.nesm.protocols import generate_study
from synth.nesm.simulate import controller_for
from synth.nesm.transfer import (first_crossing, identification_unit, impedance_parting_hz, parting_frequency_hz,
                                 table_i)

SUBJECTS = tuple(f"S{i}" for i in range(1, 6))


def recording_paths(sessions_dir, *, subjects=SUBJECTS) -> dict[tuple, Path]:
    """``{(protocol, name): path}``: steps T1-T3, the chirp, impedance T1-T4, and subject x task x speed."""
    root = Path(sessions_dir)
    paths = {("step", f"T{k}"): root / "bench" / f"step_T{k}.mcap" for k in (1, 2, 3)}
    paths[("chirp", "T1")] = root / "bench" / "chirp.mcap"
    paths.update({("impedance", f"T{k}"): root / "bench" / f"impedance_T{k}.mcap" for k in (1, 2, 3, 4)})
    for s in subjects:
        for task in TASKS:
            for bpm in SPEEDS_BPM:
                paths[("multi", f"{s}_{task}_{bpm}")] = root / "multi" / f"{s}_{task}_{bpm}.mcap"
    return paths


def cohort_key(seed: int, subjects: int, repetitions: int) -> str:
    return digest("nesm-cohort", int(seed), int(subjects), int(repetitions), source_hash(("synth.nesm",)),
                  params_hash("nesm"))


def ensure_recordings(sessions_dir, *, seed: int, subjects: int = 5, repetitions: int = 12, simulate: bool = True,
                      progress: bool = True) -> bool:
    """Simulate the study into ``sessions_dir`` unless a current cohort is there; True if it simulated."""
    paths = list(recording_paths(sessions_dir, subjects=SUBJECTS[:subjects]).values())
    key = cohort_key(seed, subjects, repetitions)
    if cohort_is_current(sessions_dir, key, paths):
        return False
    if not simulate:
        raise StudyError(f"nesm study: recordings in {sessions_dir} are missing or stale for seed {seed}")
    if progress:
        print(f"nesm: simulating the study into {sessions_dir} (seed {seed})")
    generate_study(sessions_dir, seed=seed, subjects=subjects, repetitions=repetitions)
    stamp_cohort(sessions_dir, key, seed=int(seed), subjects=int(subjects), repetitions=int(repetitions))
    return True


def recording_tasks(sessions_dir, *, cache_dir, subjects: int = 5) -> dict[tuple, RecordingTask]:
    key = analysis_key()
    cache = None if cache_dir is None else str(cache_dir)
    return {k: RecordingTask(str(p), analyser=ANALYSER, key=key, cache_dir=cache, label=f"{k[0]}/{k[1]}")
            for k, p in recording_paths(sessions_dir, subjects=SUBJECTS[:subjects]).items()}


def model_curves(joint: str = "eF/E") -> tuple[pd.DataFrame, dict]:
    """Fig. 8a: TABLE I on 0.1-100 Hz (identification model and full model), the 10 %-parting
    frequencies, the model chirp Bode (HLCL hand-over included) and the current-saturation frequency
    of a 1 N m sine.

    Returns
    -------
    curves : DataFrame
        ``model, freq_hz, tracking_spring_db, tracking_output_db, impedance_spring_db, impedance_output_db``
        (impedances normalised by K_s), ``tracking_measured_db, tracking_measured_deg`` (spring
        torque to the HLCL command).
    facts : dict
        ``tracking_10pct_hz``, ``impedance_10pct_hz`` (identification model, the difference of the two
        amplitudes reaching 10 % of the plot's normalisation) and ``*_full_model``, ``*_relative`` (10 % of
        the spring curve), ``impedance_10pct_hz_vector`` and ``impedance_10pct_hz_no_delay``,
        ``current_saturation_1nm_hz``, ``impedance_2hz_model_db`` (TABLE I spring impedance of the
        simulated 1 kHz loop at 2 Hz, normalised), and the unit's ``gear_ratio``, ``spring_stiffness_n_m_per_rad``, ``i_m_kg_m2``.
    """
    rates = values("controller", "rates")
    u = load_units()[joint]
    ctrl = controller_for(u)
    f = FIG8A_FREQ_HZ
    delay = loop_delay_s(llcl_hz=rates["llcl_hz"])
    frames, facts, tables = [], {}, {}
    for name, unit in (("identification", identification_unit(u)), ("full", u)):
        t = tables[name] = table_i(unit, ctrl, f, loop_delay_s=delay)
        hand = np.exp(-2j * np.pi * f * rates["hlcl_transport_periods"] / rates["hlcl_hz"])  # vs the logged command
        trk_d, imp_d = discrete_loop_response(unit, ctrl, f, llcl_hz=rates["llcl_hz"])
        frames.append(pd.DataFrame({"model": name, "freq_hz": f,
                                    "tracking_spring_db": 20 * np.log10(np.abs(t.tracking_spring)),
                                    "tracking_output_db": 20 * np.log10(np.abs(t.tracking_output)),
                                    "impedance_spring_db": 20 * np.log10(np.abs(t.impedance_spring) / u.k_s),
                                    "impedance_output_db": 20 * np.log10(np.abs(t.impedance_output) / u.k_s),
                                    "impedance_spring_discrete_db": 20 * np.log10(np.abs(imp_d) / u.k_s),
                                    "tracking_measured_db": 20 * np.log10(np.abs(t.tracking_spring * hand)),
                                    "tracking_measured_deg": np.degrees(np.angle(t.tracking_spring * hand)),
                                    "tracking_measured_discrete_db": 20 * np.log10(np.abs(trk_d * hand))}))
        suffix = "" if name == "identification" else "_full_model"
        # the 10 % of each plot's normalisation: tau_d for tracking, K_s for the impedances (sec. III-A)
        facts[f"tracking_10pct_hz{suffix}"] = parting_frequency_hz(f, t.tracking_spring, t.tracking_output, scale=1.0)
        facts[f"impedance_10pct_hz{suffix}"] = impedance_parting_hz(f, t.impedance_spring, t.impedance_output, k_s=u.k_s)
    # the relative reading (10 % of the spring curve itself), identification model
    t = tables["identification"]
    facts["tracking_10pct_hz_relative"] = parting_frequency_hz(f, t.tracking_spring, t.tracking_output)
    facts["impedance_10pct_hz_relative"] = impedance_parting_hz(f, t.impedance_spring, t.impedance_output)
    dev = np.abs(np.abs(t.impedance_output) - np.abs(t.impedance_spring)) / np.abs(t.impedance_spring)
    facts["impedance_relative_agree_from_hz"] = float(f[np.flatnonzero(dev < 0.1)[0]]) if np.any(dev < 0.1) else float("nan")
    z_s, z_o = (np.interp(22.2, f, np.abs(z)) / u.k_s for z in (t.impedance_spring, t.impedance_output))
    facts["impedance_spring_at_22_2hz"], facts["impedance_difference_at_22_2hz"] = float(z_s), float(z_o - z_s)
    facts["impedance_10pct_hz_vector"] = fig8a_impedance_parting_hz(u, ctrl, llcl_hz=rates["llcl_hz"], reading="vector")
    facts["impedance_10pct_hz_no_delay"] = fig8a_impedance_parting_hz(u, ctrl, llcl_hz=rates["llcl_hz"], with_delay=False)
    # current of a 1 N m sine, output locked: the simulated loop (HLCL steps included) and the smooth sine
    f_i = np.geomspace(2.0, 80.0, 33)
    peak = sine_peak_current_a(u, f_i, llcl_hz=rates["llcl_hz"])
    facts["current_saturation_1nm_hz"] = first_crossing(f_i, peak, u.i_max_a)
    facts["current_1nm_10hz_a"] = float(np.interp(10.0, f_i, peak))
    t10 = table_i(u, ctrl, [10.0], loop_delay_s=delay)
    facts["current_1nm_10hz_smooth_a"] = float(abs(ctrl(2j * np.pi * 10.0) * (1 - t10.tracking_spring[0])) / u.k_c)
    facts["driver_current_limit_a"] = u.i_max_a
    # the impedance parting: above 1 Hz |Z_o / Z_s| is about (N + 1) / N |1 + C| (identification model); C at the paper's 22.2 Hz
    c_22 = ctrl(2j * np.pi * 22.2) * np.exp(-2j * np.pi * 22.2 * delay)
    facts["one_plus_c_at_22_2hz"] = float(abs(1 + c_22))
    facts["c_at_22_2hz"], facts["c_phase_at_22_2hz_deg"] = float(abs(c_22)), float(np.degrees(np.angle(c_22)))
    # |C| that would give |1 + C| = 1.1 N / (N + 1) at the model's phase there: the root of |C|^2 + 2 |C| cos(phi) + 1 - g^2
    g, cos_phi = 1.1 * u.n / (u.n + 1), np.cos(np.angle(c_22))
    facts["c_needed_at_22_2hz"] = float(-cos_phi + np.sqrt(cos_phi**2 + g**2 - 1))
    # the plant numbers the tracking parting depends on (identification model: N I_M w^2 / K_s = 0.1)
    facts.update({"gear_ratio": u.n, "spring_stiffness_n_m_per_rad": u.k_s, "i_m_kg_m2": u.i_m})
    imp_2hz = discrete_loop_response(u, ctrl, [2.0], llcl_hz=rates["llcl_hz"])[1][0]
    facts["impedance_2hz_model_db"] = float(20 * np.log10(abs(imp_2hz) / u.k_s))
    facts["units"] = {j: {"k": c.k, "a1": c.a1, "b1": str(np.round(c.b1, 3)), "b2": str(np.round(c.b2, 3))}
                      for j, c in ((j, controller_for(x)) for j, x in load_units().items())}
    return pd.concat(frames, ignore_index=True), facts


def joints() -> tuple:
    return JOINTS
