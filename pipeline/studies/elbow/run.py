"""``rehab run elbow`` and ``rehab run elbow-seeds``: compute every output of the elbow study, then write them.

:func:`run` simulates the cohort if needed (:mod:`.recordings`), analyses every recording through
the engine (:mod:`pipeline.engine`), builds every table, figure, comparison and finding
(:func:`build_outputs`, from :mod:`.results`), and only then writes them (:func:`write_outputs`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd

from pipeline.engine import EngineOptions, RecordingResult
from pipeline.studies import print_summary
from pipeline.studies.elbow import AGREEMENT_SEEDS, DEFAULT_SEED, PROTOCOLS, REFERENCE_DIR
from pipeline.studies.elbow.analysis import ANALYSIS, HEADLINE_ESTIMATOR, STIFFNESS_ESTIMATORS
from pipeline.studies.elbow.findings import make_findings
from pipeline.studies.elbow.recordings import cohort_outcomes
from pipeline.studies.elbow.results import (ALPHA, CLEAR_CUT, NORMALISATION, TOLERANCES, compare_posthoc,
                                            compare_scalars, friedman_posthoc, iemg_posthoc, lower_blocks,
                                            modality_frames, orient_pairs, per_subject,
                                            profile_summary, read_posthoc_reference, seed_agreement_row,
                                            summary_md, table2_frame)
from rehab_core.atomic import write_text_atomic
from rehab_core.errors import StudyError
from rehab_core.params import read_param_table
from rehab_core.reference import read_reference
from stats.tables import agreement_summary, compare_to_reference, mark_role, set_note, write_comparison, write_table

__all__ = ["DEFAULT_CACHE_DIR", "Outputs", "build_outputs", "write_outputs", "run", "run_seed_agreement"]

DEFAULT_CACHE_DIR = "data/cache/elbow"
#: Tracking RMSE is reported over the whole repetition and per phase (sec. 4.3.2).
TRACKING_PHASES = ("whole", "flexion", "extension")
#: Comparisons of values the model was set from (not predictions): quantity -> role. The torque-sine
#: amplitude of the Fig. 8 protocol (data/params/elbow/protocol.toml) was derived from the paper's RMSE
#: and Pearson r, so given the RMSE the regenerated r follows from it.
CALIBRATED_QUANTITIES = {"torque_pearson_r": "calibrated"}


@dataclass
class Outputs:
    """What :func:`build_outputs` computed and :func:`write_outputs` writes, in order."""

    tables: list = field(default_factory=list)      # (stem, frame, write_table options)
    compares: dict = field(default_factory=dict)    # stem -> comparison frame
    figures: list = field(default_factory=list)     # (stem, matplotlib Figure)
    numbers: dict = field(default_factory=dict)
    findings: pd.DataFrame | None = None

    def table(self, name: str, frame: pd.DataFrame, *, formats=("csv", "md"), caption=None, notes=None,
              float_format="{:.3f}") -> None:
        self.raw(name, frame.reset_index(drop=True), formats=formats, caption=caption, notes=notes,
                 float_format=float_format)

    def raw(self, name: str, frame: pd.DataFrame, **options) -> None:
        self.tables.append((name, frame, options))

    def compare(self, name: str, cmp: pd.DataFrame) -> None:
        if "quantity" in cmp.columns:
            for quantity, role in CALIBRATED_QUANTITIES.items():
                cmp = mark_role(cmp, cmp["quantity"] == quantity, role)
        self.compares[name] = cmp

    def figure(self, name: str, fig) -> None:
        self.figures.append((name, fig))

    @property
    def agreement(self) -> list[str]:
        """One agreement line per compared output."""
        return [agreement_summary(cmp, name) for name, cmp in self.compares.items()]


def pi_output_damping(f_hz: float) -> float:
    """Real part of the torque-controlled drive's output impedance on its reflected rotor inertia, N m s/rad.

    ``J s / (1 + Kp + Ki / s)`` at ``s = j 2 pi f`` (compliance, delays and the derivative term left
    out): ``-J w^2 Ki / (Ki^2 + w^2 (1 + Kp)^2)``, negative (the loop feeds energy) at every frequency;
    ``J = (J_rotor + J_gearhead) N^2`` from device.toml, Kp and Ki from controller.toml.
    """
    d, c = read_param_table("elbow", "device"), read_param_table("elbow", "controller")
    j = (d["motor"]["rotor_inertia_kg_m2"]["value"] + d["motor"]["gearhead_inertia_kg_m2"]["value"]) \
        * d["gear"]["ratio"]["value"] ** 2
    kp, ki, w = c["torque_pid"]["kp"]["value"], c["torque_pid"]["ki_per_s"]["value"], 2.0 * math.pi * f_hz
    return float(-j * w * w * ki / (ki * ki + w * w * (1.0 + kp) ** 2))


def _noted(compare: pd.DataFrame, why: dict) -> pd.DataFrame:
    """``compare`` with ``why[quantity]`` in the note of each of its rows that does not agree (docs/elbow_drivetrain.md)."""
    miss = ~compare["agree"].astype(bool) & compare["quantity"].isin(list(why))
    return set_note(compare, miss, compare.loc[miss, "quantity"].map(why))


def _row(outcome: RecordingResult, metric: str) -> float:
    """The value of one metric of a bench recording's ``rows`` frame."""
    return float(outcome.frames["rows"].set_index("metric").loc[metric, "value"])


def build_outputs(outcomes: list[RecordingResult], *, seed: int, n_repetitions: int) -> Outputs:
    """Every table, figure, comparison and finding of the study, computed from the recordings' results."""
    from figures import elbow as figs  # here: matplotlib takes ~1 s to import, and elbow-seeds draws no figure

    plan = Outputs()
    numbers = plan.numbers
    n_subj_found = len({o.info["metadata"]["subject"] for o in outcomes if o.label == "modalities"})
    ctx = f"seed {seed}; {n_subj_found} subjects x 7 modalities x {n_repetitions} repetitions (simulated cohort)"

    # ---- Table 2
    t2 = table2_frame(outcomes)
    plan.table("table2", t2, formats=("csv", "md", "tex"), caption="Table 2. Parameters of the unified compliant controller "
         "per modality (the simulator's values; `recorded` = what the recordings' metadata state)",
         notes="W in percent of the arm-weight compensation of eq. 11; Kd unit as printed in the paper (Nm/rad^2).",
         float_format="{:.2f}")
    ref2 = read_reference(REFERENCE_DIR / "table2.csv", keys=["modality", "parameter", "unit"])
    plan.compare("table2", compare_to_reference(t2, ref2, keys=["modality", "parameter"], value="value", role="input"))
    plan.figure("table2", figs.table2_figure(t2))

    # ---- Fig. 7
    tr = [o for o in outcomes if o.label == "transparency"]
    fig7 = fig8 = fig9 = None
    if tr:
        recs = []
        for o in tr:
            r = o.frames["rows"].set_index("metric")["value"]
            recs.append({"condition": o.info["condition"], **{f"{k}_{'rad_s' if 'velocity' in k else 'n_m'}": float(v)
                                                                  for k, v in r.items()}})
        fig7 = pd.DataFrame(recs)
        plan.table("fig7", fig7, caption="Fig. 7. Residual torque (commanded - measured) in Transparent mode",
             notes=["Both torques low-passed (3rd-order Butterworth, 20 Hz); `in_range` = samples with |velocity| <= 1 rad/s.",
                    "Where the residual exceeds the paper's +-0.3 N m, it is the reflected motor inertia (0.46 kg m^2 at the "
                    "output) times the accelerations of the simulated arm's reflex-driven corrections (several rad/s^2, "
                    "against under 1 rad/s^2 for the minimum-jerk sweep itself), plus gear friction at velocity reversals "
                    "(stick-slip, backlash) that the feed-forward of eq. 3 does not cancel."])
        reg = pd.DataFrame([{"quantity": "residual_torque_max", "condition": "transparent mode back-driving",
                             "value": fig7["residual_max_abs_in_range_n_m"].max()},
                            {"quantity": "transparency_velocity_range", "condition": "transparent mode back-driving",
                             "value": fig7["velocity_max_abs_rad_s"].max()}])
        plan.compare("fig7", compare_scalars(reg, ["residual_torque_max", "transparency_velocity_range"]))
        plan.figure("fig7", figs.fig7({o.info["condition"]: o.frames["traces"] for o in tr}))
    # ---- Fig. 8
    tt = sorted([o for o in outcomes if o.label == "torque_tracking"], key=lambda o: o.info["frequency_hz"])
    if tt:
        fig8 = pd.DataFrame([{"frequency_hz": o.info["frequency_hz"],
                              **{f"{k}{'_pct' if k == 'pearson_r' else '_n_m'}": float(v)
                                 for k, v in o.frames["rows"].set_index("metric")["value"].items()}} for o in tt])
        plan.table("fig8", fig8, caption="Fig. 8. Torque tracking of the inner loop (link at the end stop)",
             notes=["Measured = load-cell torque low-passed at 20 Hz; peak error = max |measured - commanded|.",
                    "The link rests on its one-sided end stop, so the command is offset by its amplitude (protocol.toml "
                    "torque_tracking.offset_n_m). At the 4.2 N m peaks of 0.5 Hz the drive supplies the command plus "
                    "the gearbox friction (Coulomb 0.6 N m + 24 % of the drive torque, stick-slip at each reversal), "
                    "which the integral can supply, since its anti-windup clamp is the drive's peak torque (18.5 N m, "
                    "Table 1; the earlier 5 N m clamp held the peaks back, docs/elbow_drivetrain.md). What is "
                    "left at 0.5 Hz is the integral's lag behind the command's ramp (eq. 2 has no feed-forward of the "
                    "reference) and the stick-slip at the peaks. The stick band, the backlash, the fieldbus cycle and the "
                    "load-cell amplifier each move it by about 0.01 N m or less (docs/elbow_drivetrain.md). The PI loop on the "
                    "reflected inertia J has the output damping -J w^2 Ki / (Ki^2 + w^2 (1 + Kp)^2), "
                    f"{pi_output_damping(2.0):.2f} N m s/rad at 2 Hz against T mode's 0.1."])
        reg = pd.concat([pd.DataFrame({"quantity": "torque_rmse", "condition": [f"{f:g}Hz" for f in fig8.frequency_hz],
                                       "value": fig8.rmse_n_m}),
                         pd.DataFrame({"quantity": "torque_pearson_r", "condition": [f"{f:g}Hz" for f in fig8.frequency_hz],
                                       "value": fig8.pearson_r_pct}),
                         pd.DataFrame({"quantity": "torque_peak_error_max", "condition": ["4Hz"],
                                       "value": [fig8.loc[fig8.frequency_hz == 4.0, "peak_error_n_m"].max()]})])
        plan.compare("fig8", _noted(compare_scalars(reg, ["torque_rmse", "torque_peak_error_max", "torque_pearson_r"]),
                                    {"torque_rmse": "outside the tolerance: see fig8 notes, docs/elbow_drivetrain.md",
                                     "torque_pearson_r": "above the paper's: smaller error than the paper's (torque_rmse)"}))
        plan.figure("fig8", figs.fig8({o.info["frequency_hz"]: o.frames["traces"] for o in tt}, fig8))
        numbers["fig8"] = fig8.to_dict("records")
    # ---- Fig. 9
    im = sorted([o for o in outcomes if o.label == "impedance"], key=lambda o: o.info["stiffness_n_m_per_rad"])
    if im:
        fig9 = pd.DataFrame([{"commanded_n_m_per_rad": o.info["stiffness_n_m_per_rad"],
                              "fitted_n_m_per_rad": float(o.frames["rows"].set_index("metric").loc["stiffness", "value"]),
                              "intercept_n_m": float(o.frames["rows"].set_index("metric").loc["intercept", "value"]),
                              "r_squared": float(o.frames["rows"].set_index("metric").loc["r_squared", "value"]),
                              "relative_error_pct": float(o.frames["rows"].set_index("metric").loc["relative_error", "value"]),
                              **{f"{kind}_{name}{unit}": float(o.frames["rows"].set_index("metric").loc[
                                  f"{metric}_{name}", "value"])
                                 for name in STIFFNESS_ESTIMATORS if name != HEADLINE_ESTIMATOR
                                 for kind, metric, unit in (("fitted", "stiffness", "_n_m_per_rad"),
                                                            ("relative_error", "relative_error", "_pct"))}}
                             for o in im])
        plan.table("fig9", fig9, caption="Fig. 9. Rendered torsional stiffness under each estimator; headline "
                   "(fitted_n_m_per_rad, relative_error_pct): least squares of torque on displacement",
             notes=[f"Headline estimator: {HEADLINE_ESTIMATOR}, the line fitted to the torque (y) against the displacement "
                    "(x) that Fig. 9 plots, over all the data ('the fitted values from the experimental data', sec. 5.1). "
                    "Fixed by the paper's words before any comparison; the other estimators are reported beside it "
                    "(displacement_on_torque: least squares of displacement on torque, inverted; total_least_squares: "
                    "orthogonal regression in rad and N m; loading_only: torque on displacement where |x| grows).",
                    f"Mean |relative error| {fig9.relative_error_pct.abs().mean():.2f} % (paper: 3.3 +- 0.3 %).",
                    "The bar hangs at its vertical equilibrium (sec. 4.2; protocol.toml impedance.gravity_angle_rad), so "
                    "its weight has no moment at theta = 0 and the intercept is near zero. r_squared is what the "
                    "damper's loops leave at the hand's push rates: the commanded torque itself on the same displacement "
                    "gives r^2 " + "/".join(f"{_row(o, 'r_squared_command'):.3f}" for o in im) + ".",
                    "The headline error split by where it comes from (least-squares slope of each part on the "
                    "displacement, % of Ks, Ks = " + "/".join(f"{o.info['stiffness_n_m_per_rad']:g}" for o in im)
                    + "): torque loop (measured - commanded torque) " + "/".join(
                        f"{_row(o, 'relative_error_part_torque_loop'):+.2f}" for o in im)
                    + "; the command's own damper and compensation terms " + "/".join(
                        f"{_row(o, 'relative_error_part_command'):+.2f}" for o in im) + ".",
                    "The command's part is the damper (Kd = Ks / 5) on a velocity estimate that lags the encoder (50 Hz "
                    "filter, 1 kHz hold, one fieldbus cycle): positive and the same share of every Ks, (Kd/Ks) x lag x "
                    "mean(v^2)/var(x), a few tenths of a percent at the hand's push rates (each push is whole, so the "
                    "undelayed damper adds nothing over the record), not enough for the paper's 3.3 %.",
                    "Where the headline error is negative (the paper's are all positive), it is the torque loop's: the PI "
                    "loop leaves part of the reflected rotor inertia (0.46 kg m^2 at the output) at the load cell, a "
                    "negative spring of fixed size (a larger share of a small Ks); the load-dependent static friction "
                    "holds the gear when the hand lets go, so the measured torque falls before the displacement does. "
                    "The pushing hand's own mass and damping act on the link (protocol.toml impedance.hand_*). "
                    "Each mechanism switched off in turn is in docs/elbow_drivetrain.md. The other estimators' positive "
                    "biases come from the damper and the torque-loop error, which they attribute to the spring."])
        reg = pd.concat([pd.DataFrame({"quantity": "rendered_stiffness",
                                       "condition": [f"Ks={k:g}" for k in fig9.commanded_n_m_per_rad],
                                       "value": fig9.fitted_n_m_per_rad}),
                         pd.DataFrame({"quantity": ["stiffness_relative_error_mean"], "condition": ["Ks=5|10|20|40"],
                                       "value": [fig9.relative_error_pct.abs().mean()]})])
        plan.compare("fig9", _noted(compare_scalars(reg, ["rendered_stiffness", "stiffness_relative_error_mean"]),
                                    dict.fromkeys(["rendered_stiffness", "stiffness_relative_error_mean"],
                                                  "misses: torque-loop error negative (gear held by friction at release, "
                                                  "reflected inertia); fig9 notes")))
        plan.figure("fig9", figs.fig9({o.info["stiffness_n_m_per_rad"]: o.frames["traces"] for o in im}, fig9))
        numbers["fig9"] = fig9.to_dict("records")

    # ---- modality study
    fr = modality_frames(outcomes)
    refs = fr["references"]
    ex = refs.iloc[0]
    norm_note = (f"EMG normalised per participant and muscle to 0.8 x the maximum of the envelope over all of the "
                 f"participant's modality recordings (the whole session). Example: {ex.subject} {ex.muscle}: session "
                 f"maximum {ex.session_max_mv:.4f} mV (in {ex.max_in_modality} mode), reference "
                 f"0.8 x {ex.session_max_mv:.4f} = {ex.reference_mv:.4f} mV.")
    plan.table("emg_normalisation", refs, formats=("csv",))
    # Fig. 10
    track = per_subject(fr["tracking"], "rmse_deg", [])
    fr10, ph10 = friedman_posthoc(track, "rmse_deg")
    ph10 = orient_pairs(ph10)
    # per phase beside the whole repetition (sec. 4.3.2), each with its own Friedman + post-hoc
    track_ph = per_subject(fr["tracking_phases"], "rmse_deg", ["phase"])
    track_ph["phase"] = pd.Categorical(track_ph["phase"], categories=list(TRACKING_PHASES), ordered=True)
    track_ph = track_ph.sort_values(["phase", "subject", "modality"], kind="stable")
    track_ph["phase"] = track_ph["phase"].astype(str)
    plan.table("fig10", track_ph[["subject", "modality", "phase", "rmse_deg"]], formats=("csv",))
    ph_parts, fr_parts = [], []
    for phase in TRACKING_PHASES:
        fr_p, ph_p = friedman_posthoc(track_ph[track_ph.phase == phase].drop(columns="phase"), "rmse_deg")
        ph_parts.append(orient_pairs(ph_p).assign(phase=phase))
        fr_parts.append({"phase": phase, "n": fr_p.n, "statistic": fr_p.statistic, "df": fr_p.df, "p_value": fr_p.p,
                         "kendall_w": fr_p.kendall_w})
    plan.table("fig10_phase_posthoc", pd.concat(ph_parts, ignore_index=True)[
        ["phase", "a", "b", "statistic", "p_unc", "p_corr", "mean_rank_a", "mean_rank_b"]], formats=("csv",))
    plan.table("fig10_friedman", pd.DataFrame(fr_parts), formats=("csv",))
    plan.raw("fig10", summary_md(track, "rmse_deg", []), formats=("md",),
                             caption="Fig. 10. Tracking RMSE (deg) per modality: median [IQR] of per-subject medians",
                             notes=[f"Friedman chi2({fr10.df}) = {fr10.statistic:.2f}, p = {fr10.p:.3g}, n = {fr10.n}.",
                                    ctx])
    plan.table("fig10_posthoc", ph10[["a", "b", "statistic", "p_unc", "p_corr", "mean_rank_a", "mean_rank_b"]], formats=("csv",))
    p_pairs = ph10[(ph10.a == "P") | (ph10.b == "P")]
    reg = pd.DataFrame([
        {"quantity": "tracking_rmse_mean", "condition": "all subjects and modalities", "value": track.rmse_deg.mean()},
        {"quantity": "tracking_rmse_max", "condition": "all subjects and modalities", "value": track.rmse_deg.max()},
        {"quantity": "friedman_p", "condition": "tracking_rmse", "value": fr10.p},
        {"quantity": "posthoc_p_max", "condition": "tracking_rmse P vs each other modality", "value": p_pairs.p_unc.max()}])
    plan.compare("fig10", compare_scalars(reg, ["tracking_rmse_mean", "tracking_rmse_max", "friedman_p", "posthoc_p_max"]))
    numbers["tracking"] = {"mean_deg": float(track.rmse_deg.mean()), "sd_deg": float(track.rmse_deg.std(ddof=1)),
                           "max_deg": float(track.rmse_deg.max()),
                           "max_repetition_deg": float(fr["tracking"].rmse_deg.max()),
                           "friedman_p": float(fr10.p), "P_pairs_p_unc_max": float(p_pairs.p_unc.max()),
                           "P_pairs_p_corr_max": float(p_pairs.p_corr.max())}
    plan.figure("fig10", figs.fig10(track, ph10))
    # Fig. 11
    prof = profile_summary(fr["profiles"])
    plan.table("fig11", prof, formats=("csv",))
    peak = prof.groupby(["modality", "signal", "phase"], sort=False)["mean"].agg(["max", "min"]).reset_index()
    plan.raw("fig11", peak, formats=("md",), caption="Fig. 11. Range of the mean profiles per "
                             "modality (normalised EMG, torque in N m)", notes=[norm_note, ctx])
    plan.figure("fig11", figs.fig11(prof))
    # Fig. 12 + Tables 3 / 4
    ie = per_subject(fr["iemg"], "iemg_s", ["phase", "muscle"])
    long, omni = iemg_posthoc(ie)
    plan.table("fig12", ie, formats=("csv",))
    plan.raw("fig12", summary_md(ie, "iemg_s", ["phase", "muscle"]), formats=("md",),
                             caption="Fig. 12. iEMG (s, normalised envelope x time) per muscle, phase and modality: "
                                     "median [IQR] of per-subject medians",
                             notes=[" ".join(f"{r.muscle} {r.phase}: Friedman chi2({r.df}) = {r.statistic:.1f}, "
                                             f"p = {r.p_value:.3g}." for r in omni.itertuples()), norm_note, ctx])
    plan.table("fig12_friedman", omni, formats=("csv",))
    reg = pd.DataFrame([{"quantity": "friedman_p", "condition": f"iemg {r.muscle} {r.phase}", "value": r.p_value}
                        for r in omni.itertuples()])
    plan.compare("fig12", compare_scalars(reg, ["friedman_p"]))
    plan.figure("fig12", figs.fig12(ie, long))
    ref = read_posthoc_reference()
    cmp_all = compare_posthoc(long, ref)
    for name, phase, num in (("table3", "flexion", 3), ("table4", "extension", 4)):
        sel = long[long.phase == phase][["phase", "muscle", "a", "b", "p_unc", "p_corr", "statistic"]]
        plan.table(name, sel, formats=("csv",))
        notes = ["Siegel-Castellan (1988, SPSS; often called Dunn) pairwise z on Friedman mean ranks, SE = sqrt(k(k+1)/(6n)), on per-subject medians "
                 "of the iEMG. p_unc = unadjusted, p_corr = Bonferroni x21 (capped at 1). The paper's printed "
                 "values fit the unadjusted column (49/56 exact values on the unadjusted Siegel-Castellan lattice vs 14/56 "
                 "x21-adjusted; tests/reference/test_elbow_reference.py): compare the paper's values and asterisks "
                 "with p_unc; p_corr is reported beside. * p < 0.05, ** p < 0.001.", norm_note, ctx]
        plan.raw(name, lower_blocks(long, phase), formats=("md", "tex"),
                                 caption=f"Table {num}. Post-hoc p-values of iEMG among modalities, elbow {phase}",
                                 notes=notes)
        plan.compare(name, cmp_all[cmp_all.phase == phase].reset_index(drop=True))
        plan.figure(name, figs.posthoc_figure(long[long.phase == phase], ref[ref.phase == phase], phase=phase))
    numbers["posthoc"] = seed_agreement_row(long, ref, seed=seed)
    # ---- findings
    findings = pd.DataFrame(make_findings(tracking_ph=ph10, iemg_subject=ie, posthoc=long,
                                          fig7=fig7 if fig7 is not None else pd.DataFrame(
                                              columns=["condition", "residual_max_abs_in_range_n_m"]),
                                          fig8=fig8, fig9=fig9, table2=t2) if fig7 is not None and fig8 is not None
                            and fig9 is not None else [], columns=["statement", "holds", "evidence"])
    plan.table("findings", findings)
    plan.findings = findings
    return plan

def write_outputs(out: Path, outputs: Outputs) -> list[Path]:
    """Write every table, comparison and figure of ``outputs`` into ``out`` (each file atomically)."""
    from figures.style import save_figure

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for name, frame, options in outputs.tables:
        paths += write_table(frame, out / name, **options)
    for name, cmp in outputs.compares.items():
        paths.append(write_comparison(cmp, out / name))
    for name, fig in outputs.figures:
        paths += save_figure(fig, out / name)
    return paths


def _provenance(outcomes: list[RecordingResult], *, seed: int, status: dict) -> str:
    recs = [{"recording": str(Path(o.path).name), "protocol": o.label, "sha256": o.sha256,
             "seed": o.info["metadata"].get("seed")} for o in outcomes]
    doc = {"study": "elbow", "paper": "Dalla Gasperina et al. 2021", "seed": int(seed), "analysis": ANALYSIS,
           "normalisation": NORMALISATION, "tolerances": {k: list(v) for k, v in TOLERANCES.items()},
           "recordings": recs}  # run state (simulated now or not, cache hits) is not recorded: same seed, same bytes
    return json.dumps(doc, indent=1, sort_keys=True) + "\n"


def _with_cache(options: EngineOptions) -> EngineOptions:
    """``options`` with the study's default cache when none is given (the cohort index lives there)."""
    return options if options.cache_dir is not None else replace(options, cache_dir=DEFAULT_CACHE_DIR)


def run(out_dir: str | Path = "results/elbow", *, options: EngineOptions = EngineOptions(jobs=2),
        sessions_dir: str | Path = "data/sessions/elbow", seed: int = DEFAULT_SEED, n_subjects: int = 14,
        n_repetitions: int = 15, simulate: bool = True) -> dict:
    """Regenerate Table 2-4, Figs. 7-12 and the findings of the elbow paper.

    Parameters
    ----------
    out_dir : path
        Where the outputs go (see the module docstring).
    sessions_dir : path
        Recordings ``<protocol>/*.mcap`` (simulated here when missing or made with another seed / size).
    seed : int
        Seed of the simulated study.
    n_subjects, n_repetitions : int
        Cohort size (paper: 14 subjects, 15 repetitions per modality).
    options : EngineOptions
        Executor (simulation and analysis), progress, and the cache (per-recording results and the
        cohort index; default ``data/cache/elbow``).
    simulate : bool
        False: analyse whatever recordings are in ``sessions_dir`` (a lab's own), never simulate.

    Returns
    -------
    dict
        ``study, seed, simulated, out_dir, outputs, agreement`` (summary lines), ``findings``
        (records), ``numbers`` (key regenerated values), ``timing`` (s), ``status``.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    options = _with_cache(options)
    outcomes, status = cohort_outcomes(sessions_dir, seed=seed, options=options, protocols=PROTOCOLS,
                                       n_subjects=n_subjects, n_repetitions=n_repetitions, simulate=simulate,
                                       keep_recordings=True)
    outputs = build_outputs(outcomes, seed=seed, n_repetitions=n_repetitions)
    provenance = _provenance(outcomes, seed=seed, status=status)
    paths = write_outputs(out, outputs)
    paths.append(write_text_atomic(out / "provenance.json", provenance))
    lines, findings, numbers = outputs.agreement, outputs.findings, outputs.numbers
    print_summary(lines, findings, progress=options.progress)
    status["total_s"] = time.perf_counter() - t0
    return {"study": "elbow", "seed": int(seed), "simulated": bool(status["simulated"]), "out_dir": str(out),
            "outputs": [str(p) for p in paths], "agreement": lines, "findings": findings.to_dict("records"),
            "numbers": numbers, "timing": {k: v for k, v in status.items() if k.endswith("_s")}, "status": status}


def run_seed_agreement(out_dir: str | Path = "results/elbow", *, options: EngineOptions = EngineOptions(jobs=2),
                       seeds=AGREEMENT_SEEDS, sessions_root: str | Path = "data/sessions/elbow_seeds",
                       n_subjects: int = 14, n_repetitions: int = 15, keep_recordings: bool = False) -> dict:
    """Simulate one independent cohort per seed (modality protocol only) and score Tables 3 / 4 against the paper.

    Writes ``out_dir/seed_agreement.{csv,md}``: one row per seed with ``clear_cut_agree`` (fraction of
    the 58 cells published p < 0.01 or p > 0.2 whose significance at unadjusted p < 0.05 agrees),
    ``all_agree`` (all 84 cells), ``spearman_rho`` (regenerated -log10 p_unc vs published -log10 p over
    the 84 cells, both floored at 0.001 as printed), then a ``mean`` row. Recordings are deleted
    after their metrics are cached unless ``keep_recordings``; a later run reads the cache.
    """
    options = _with_cache(options)
    seeds = [int(s) for s in seeds]
    if len(seeds) < 1:
        raise StudyError("run_seed_agreement needs at least one seed")
    out = Path(out_dir)
    ref = read_posthoc_reference()
    rows, timing = [], {}
    for seed in seeds:
        t0 = time.perf_counter()
        outcomes, status = cohort_outcomes(Path(sessions_root) / f"seed{seed}", seed=seed, options=options,
                                           protocols=("modalities",), n_subjects=n_subjects,
                                           n_repetitions=n_repetitions, simulate=True, keep_recordings=keep_recordings)
        fr = modality_frames(outcomes, profiles=False)  # the agreement needs no phase profiles
        long, _ = iemg_posthoc(per_subject(fr["iemg"], "iemg_s", ["phase", "muscle"]))
        row = seed_agreement_row(long, ref, seed=seed)
        track = per_subject(fr["tracking"], "rmse_deg", [])
        row["tracking_rmse_mean_deg"] = float(track.rmse_deg.mean())
        row["tracking_rmse_sd_deg"] = float(track.rmse_deg.std(ddof=1))
        rows.append(row)
        timing[seed] = {"simulate_s": status["simulate_s"], "analyse_s": status["analyse_s"],
                        "total_s": time.perf_counter() - t0, "from_cache": bool(status["from_index"] or status["cached"])}
        if options.progress:
            print(f"seed {seed}: clear-cut {row['clear_cut_agree']:.3f}, all {row['all_agree']:.3f}, "
                  f"rho {row['spearman_rho']:.3f} ({timing[seed]['total_s']:.1f} s)")
    df = pd.DataFrame(rows)
    mean = {c: (df[c].mean() if c != "seed" else "mean") for c in df.columns}
    table = pd.concat([df.astype({"seed": object}), pd.DataFrame([mean])], ignore_index=True)

    paths = write_table(table, out / "seed_agreement", formats=("csv", "md"),
                        caption="Seed agreement: Tables 3 / 4 significance pattern per simulated cohort",
                        notes=[f"Clear-cut cells: published p < {CLEAR_CUT[0]} or p > {CLEAR_CUT[1]} ({int(df.n_clear_cut.iloc[0])} of "
                               f"84). Agreement = same decision at unadjusted p < {ALPHA}. Spearman rho of -log10(p) "
                               "over the 84 cells; '<0.001' read as 0.001 and regenerated p below 0.001 set to 0.001.",
                               f"{n_subjects} subjects x 7 modalities x {n_repetitions} repetitions per cohort."])
    line = (f"seed_agreement: mean clear_cut_agree {table.iloc[-1].clear_cut_agree:.3f}, all_agree "
            f"{table.iloc[-1].all_agree:.3f}, spearman_rho {table.iloc[-1].spearman_rho:.3f} over {len(seeds)} seeds")
    print(line)
    return {"seeds": seeds, "outputs": [str(p) for p in paths], "table": table.to_dict("records"), "agreement": [line],
            "timing": timing}
