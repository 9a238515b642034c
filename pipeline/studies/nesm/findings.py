"""The paper's statements of the NESM-gamma study, each checked on the regenerated results (pure: dicts and frames in, a frame out)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.studies.nesm import JOINTS, SPEEDS_BPM, TASKS


def findings(ch: dict, fig9: pd.DataFrame, model_facts: dict) -> pd.DataFrame:
    """The paper's statements, each with evidence computed from the results."""
    rows = []

    def add(statement, holds, evidence):
        rows.append({"statement": statement, "holds": bool(holds), "evidence": evidence})

    i_m_paper = 0.1 * model_facts["spring_stiffness_n_m_per_rad"] / (model_facts["gear_ratio"] * (2 * np.pi * 21.4) ** 2)
    add("Spring and output torque-tracking amplitudes part by 10 % at 21.4 Hz (Fig. 8a)",
        abs(ch["tracking_10pct_hz"] - 21.4) <= 2.14,
        f"identification model: | |tau_o / tau_d| - |tau / tau_d| | reaches 0.1 (10 % of the reference) at "
        f"{ch['tracking_10pct_hz']:.1f} Hz, where |T| N I_M w^2 / K_s = 0.1 (TABLE I: tau_o / tau = 1 + N I_M w^2 / K_s). "
        f"Read as 10 % of the spring curve the parting is {ch['tracking_10pct_hz_relative']:.1f} Hz, where "
        f"N I_M w^2 / K_s = 0.1 whatever the controller; datasheet I_M = {model_facts['i_m_kg_m2'] * 1e6:.2f}e-6 kg m^2 "
        f"(rotor + wave generator), the paper's 21.4 Hz would imply {i_m_paper * 1e6:.2f}e-6 in that reading. Full "
        f"lumped model (chosen I_S): {model_facts['tracking_10pct_hz_full_model']:.1f} Hz")
    add("Spring and output impedance amplitudes differ by < 10 % under 22.2 Hz (Fig. 8a)",
        abs(ch["impedance_10pct_hz"] - 22.2) <= 2.22,
        f"the two curves as Fig. 8a plots them, both normalised by K_s, differ by 0.1 (10 % of the spring stiffness) "
        f"first at {ch['impedance_10pct_hz']:.1f} Hz, and by less at every frequency below (identification model, C "
        f"with the 1 kHz loop's 1.5 ms delay; at 22.2 Hz |Z_s| / K_s = {model_facts['impedance_spring_at_22_2hz']:.2f}, "
        f"difference {model_facts['impedance_difference_at_22_2hz']:.3f}). Nothing was fitted to it: the controller is "
        "the one calibrated on the step, chirp and 2 Hz impedance. Readings that miss: 10 % of |Z_s| itself, "
        f"{ch['impedance_10pct_hz_relative']:.1f} Hz (above 1 Hz |Z_o / Z_s| is about (N + 1) / N |1 + C|, "
        f"{model_facts['one_plus_c_at_22_2hz']:.3f} at 22.2 Hz), and in that reading the curves already differ by more than "
        f"10 % below {model_facts['impedance_relative_agree_from_hz']:.2f} Hz, where Z_o - Z_s is about the rotor "
        "term (N + 1) I_M w^2 (G_oq of eq. 3, felt at the output, not by the spring), which contradicts 'under 22.2 Hz'; "
        f"the complex difference over |Z_s|, {model_facts['impedance_10pct_hz_vector']:.1f} Hz; C(s) without the loop delay, "
        f"{model_facts['impedance_10pct_hz_no_delay']:.1f} Hz; the full lumped model, "
        f"{model_facts['impedance_10pct_hz_full_model']:.1f} Hz (docs/nesm.md, seventh round)")
    add("Step overshoot about 10.3 % (Fig. 8b)", abs(ch["step_overshoot_pct"] - 10.3) <= 3,
        f"{ch['step_overshoot_pct']:.1f} % (trial average over +-2-5 N m; the pole pattern was calibrated on it, so "
        "this is not a prediction)")
    add("Rise time (10-90 %) below 0.05 s (Fig. 8b)", ch["step_rise_time_s"] < 0.05, f"{ch['step_rise_time_s']:.3f} s")
    add("Chirp: error 13.4 % and lag 71.5 deg at 10 Hz (Figs. 8c-d)",
        abs(ch["chirp_error_10hz_pct"] - 13.4) <= 5 and abs(ch["chirp_lag_10hz_deg"] - 71.5) <= 10,
        f"{ch['chirp_error_10hz_pct']:.1f} %, {ch['chirp_lag_10hz_deg']:.1f} deg (1 kHz loop, HLCL hand-over included)")
    add("The closed loop does not reach -3 dB before 10 Hz (Fig. 8d)", ch["chirp_min_gain_db_below_10hz"] > -3,
        f"lowest gain below 10 Hz {ch['chirp_min_gain_db_below_10hz']:.2f} dB")
    add("Theoretical and measured chirp Bode amplitudes differ by at most 1.24 dB (sec. III-B.2)",
        abs(ch["chirp_model_max_deviation_db"] - 1.24) <= 0.5,
        f"{ch['chirp_model_max_deviation_db']:.2f} dB at {ch['chirp_model_max_deviation_at_hz']:.1f} Hz, the recording "
        "against the continuous TABLE I (what the paper's theoretical Bode is); against the simulated 1 kHz loop's own "
        f"response the same recording is within {ch['chirp_discrete_max_deviation_db']:.2f} dB: the LLCL runs C(s) by "
        "Tustin, so the 1 kHz loop is TABLE I with its 1.5 ms delay (tests/synth/test_nesm_physics.py), and what is left is the "
        "estimator (demodulation windows sliding over the lightly damped closed-loop pair at f1 of controller.toml, "
        "near 8 Hz). The simulated plant is the linear model itself, so nothing of what the real actuator does beyond it "
        "(the paper's 1.24 dB) can appear (docs/nesm.md: the earlier LLCL discretisation that moved the notch zeros)")
    sat, lim = model_facts["current_saturation_1nm_hz"], model_facts["driver_current_limit_a"]
    add("Current saturation limits the chirp near 10 Hz (sec. IV)", bool(np.isfinite(sat) and sat <= 15),
        f"a 1 N m sine, output locked, draws {model_facts['current_1nm_10hz_a']:.2f} A peak at 10 Hz in the simulated "
        "loop: the 100 Hz HLCL hands the command over in 10 ms steps and the proportional gain k turns each into a "
        f"current spike (the smooth sine alone needs {model_facts['current_1nm_10hz_smooth_a']:.2f} A). With the "
        f"{lim:.2f} A driver limit (actuators.toml: the paper names no driver) it first saturates at "
        + (f"{sat:.1f} Hz" if np.isfinite(sat) else "no frequency below 80 Hz")
        + f". Saturation at 10 Hz needs a limit near {model_facts['current_1nm_10hz_a']:.1f} A, but the impedance test "
        f"draws {ch['impedance_peak_current_2hz_a']:.1f} A near 2 Hz (rotor and wave generator (N + 1) I_M at the chosen "
        "amplitude, plus the gear friction), and the paper reports it unsaturated: with the datasheet I_M and a "
        "viscous gear friction both statements cannot hold for one limit. A no-load torque rising more slowly than "
        "speed (its speed law was not read from the catalogue) would draw less at the impedance test's 7400 rpm")
    add("Normalised impedance -43.1 dB at 2 Hz (Fig. 8f)", abs(ch["impedance_2hz_db"] + 43.1) <= 3,
        f"{ch['impedance_2hz_db']:.1f} dB (trial mean, demodulated on the metronome's 2 Hz plateau); TABLE I of the "
        f"simulated loop: {model_facts['impedance_2hz_model_db']:.1f} dB, the rest is the lag of the gravity "
        f"compensation. The pole pattern was calibrated on this number (controller.toml: the best loop under the damping "
        f"bound, which the gear friction sets: with the Harmonic Drive efficiency data's friction, actuators.toml), so it is "
        f"not a prediction; docs/nesm.md gives the earlier rounds. A Welch H1 estimate, "
        f"biased low at the sweep's top, reads {ch.get('impedance_2hz_welch_db', float('nan')):.1f} dB on the same trials")
    add("Measured impedance within 11.8 % of the simulated one up to 2 Hz (Fig. 8f)", ch["impedance_max_deviation_pct"] <= 16.8,
        f"max deviation {ch['impedance_max_deviation_pct']:.1f} % over 0.5-2 Hz (largest at "
        f"{ch.get('impedance_max_deviation_at_hz', float('nan')):.2f} Hz) against the "
        "simulated loop's TABLE I impedance (tau_d = 0): the recordings carry the gravity compensation of the "
        "forearm link, applied one HLCL period plus half a hold late, a term growing as f while |Z| grows as "
        "f^2.5, so it weighs most at 0.5 Hz, the more so the lower the loop's own |Z|; without gravity the simulated "
        "loop is within 0.3 dB of TABLE I (tests/studies/test_nesm_study.py)")
    add("Parasitic torque slightly over 1 N m only near 2 Hz (Fig. 8e)", 1.0 <= ch["parasitic_peak_near_2hz_n_m"] <= 1.3,
        f"median over trials of the peak |tau - tau_G| at >= 1.9 Hz: {ch['parasitic_peak_near_2hz_n_m']:.2f} N m, about "
        "|Z(2 Hz)| times the chosen amplitude (protocol.toml [impedance]) plus the lag of the gravity compensation (100 Hz HLCL, one "
        "period of hand-over), which TABLE I (tau_d = 0) leaves out")
    med = fig9.groupby(["task", "speed_bpm", "joint"]).median_peak_n_m.median()
    slow = med.xs(22, level="speed_bpm")
    add("Every joint's median peak parasitic torque is below 0.5 N m at 22 bpm (sec. IV)", bool((slow < 0.5).all()),
        "; ".join(f"{t} {j} {v:.2f}" for (t, j), v in slow.items()))
    for task in TASKS:
        s = fig9[fig9.task == task].groupby("speed_bpm").median_peak_n_m.mean().reindex(SPEEDS_BPM)
        add(f"{task}: parasitic torque rises with speed (Fig. 9c)", bool(s.is_monotonic_increasing),
            ", ".join(f"{b} bpm {v:.3f} N m" for b, v in s.items()))
        top = med.xs((task, max(SPEEDS_BPM)), level=("task", "speed_bpm"))
        add(f"{task}: sA/A and sF/E above sI/E and eF/E (Fig. 9c)",
            bool(min(top["sA/A"], top["sF/E"]) > max(top["sI/E"], top["eF/E"])),
            ", ".join(f"{j} {top[j]:.3f}" for j in JOINTS) + " N m at 42 bpm (median over subjects)")
    return pd.DataFrame(rows, columns=["statement", "holds", "evidence"])
