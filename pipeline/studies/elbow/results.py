"""Statistics, tables, comparisons with the paper of the elbow study (pure: frames in, frames out).

Statistics (sec. 4.3.2): repetitions -> per-subject median; Friedman over the seven modalities;
Siegel-Castellan (1988) pairwise rank-mean z-tests (SPSS; often called "Dunn") (:func:`friedman_posthoc`). Comparisons follow the
agreement rules of :data:`TOLERANCES` (see the package docstring).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from pipeline.signal import normalisation_reference
from pipeline.studies.elbow import MODALITIES, MUSCLES, PHASES, REFERENCE_DIR
from pipeline.studies.elbow.analysis import ANALYSIS
from rehab_core.errors import StudyError
from rehab_core.params import read_param_table
from rehab_core.reference import read_reference
from stats.nonparametric import run_friedman, run_posthoc
from stats.summaries import summarize
from stats.tables import compare_to_reference, lower_triangle, parse_published

#: EMG normalisation (sec. 4.3.1): fraction of the session maximum, per participant and muscle.
NORMALISATION = {"method": "peak_fraction", "fraction": 0.8, "scope": "all modality recordings of the participant"}
#: Significance level of the post-hoc decisions; "clear-cut" published cells for the seed agreement.
ALPHA = 0.05
CLEAR_CUT = (0.01, 0.2)
#: Agreement tolerances of the scalar results (see the module docstring): quantity -> (atol, rtol).
TOLERANCES = {
    "torque_rmse": (0.0, 0.20), "torque_peak_error_max": (0.0, 0.20), "torque_pearson_r": (1.0, 0.0),
    "rendered_stiffness": (0.0, 0.05), "residual_torque_max": (0.05, 0.0), "transparency_velocity_range": (0.0, 0.20),
    "tracking_rmse_max": (0.0, 0.20),
}


def _tagged(frames: list[pd.DataFrame], tags: list[tuple[str, str]]) -> pd.DataFrame:
    """The frames one after the other, with each one's ``(subject, modality)`` as two last columns
    (one concatenation and two repeated arrays, not one ``assign`` copy per recording)."""
    out = pd.concat(frames, ignore_index=True)
    lengths = [len(f) for f in frames]
    for k, name in enumerate(("subject", "modality")):
        out[name] = np.repeat(np.array([t[k] for t in tags], dtype=object), lengths)
    return out


def modality_frames(outcomes: list, *, profiles: bool = True) -> dict[str, pd.DataFrame]:
    """Tidy tables of the modality protocol: tracking, iEMG (normalised), profiles, references.

    ``profiles=False``: no ``profiles`` table (the ~300,000 rows of phase profiles of a cohort, which
    the seed agreement does not use: about 0.1 CPU s of the parent's serial work after the pool).
    """
    mods = [o for o in outcomes if o.label == "modalities"]
    if not mods:
        raise StudyError("elbow study: no modality recordings to analyse")
    tags = [(str(o.info["metadata"]["subject"]), str(o.info["metadata"]["modality"] or o.info["metadata"]["condition"]))
            for o in mods]
    rows = _tagged([o.frames["rows"] for o in mods], tags)
    unknown = set(rows["modality"]) - set(MODALITIES)
    if unknown:
        raise StudyError(f"elbow study: unknown modality code(s) {sorted(unknown)} in the recordings")
    # normalisation reference per subject and muscle: 0.8 x max over all the subject's recordings

    refs = []
    for subject, grp in rows[rows["metric"].str.startswith("envelope_max_")].groupby("subject", sort=True):
        for muscle in MUSCLES:
            peaks = grp.loc[grp["metric"] == f"envelope_max_{muscle}", "value"].to_numpy()
            ref = float(normalisation_reference(peaks, method=NORMALISATION["method"], fraction=NORMALISATION["fraction"]))
            argmax = grp.loc[grp["metric"] == f"envelope_max_{muscle}"].iloc[int(np.argmax(peaks))]["modality"]
            refs.append({"subject": subject, "muscle": muscle, "session_max_mv": float(peaks.max()),
                         "max_in_modality": argmax, "reference_mv": ref, "n_recordings": int(peaks.size)})
    refs = pd.DataFrame(refs)
    ref_of = {(r.subject, r.muscle): r.reference_mv for r in refs.itertuples()}
    tracking_all = rows[rows["metric"] == "tracking_rmse"][["subject", "modality", "repetition", "phase", "value"]]
    tracking_all = tracking_all.rename(columns={"value": "rmse_deg"}).reset_index(drop=True)
    tracking_all["phase"] = tracking_all["phase"].replace({"repetition": "whole"})
    tracking = tracking_all[tracking_all["phase"] == "whole"].drop(columns="phase").reset_index(drop=True)
    ie = rows[rows["metric"].str.startswith("iemg_raw_")].copy()
    ie["muscle"] = ie["metric"].str.replace("iemg_raw_", "", regex=False)
    ie["iemg_s"] = ie["value"] / [ref_of[(s, m)] for s, m in zip(ie["subject"], ie["muscle"])]
    ie = ie[["subject", "modality", "repetition", "phase", "muscle", "iemg_s"]].reset_index(drop=True)
    out = {"tracking": tracking, "tracking_phases": tracking_all, "iemg": ie, "references": refs}
    if profiles:
        out["profiles"] = _normalised_profiles(_tagged([o.frames["traces"] for o in mods], tags), ref_of)
    return out


def _normalised_profiles(profiles: pd.DataFrame, ref_of: dict) -> pd.DataFrame:
    """``profiles`` with ``<muscle>_norm`` columns: each envelope over its subject's reference."""
    # the subject's reference looked up once per subject and spread onto the rows by its code (a
    # Series.map over the ~300,000 rows of text took ~70 ms per muscle)
    codes, subjects = pd.factorize(profiles["subject"])
    for muscle in MUSCLES:
        per_subject_ref = np.array([ref_of[(s, muscle)] for s in subjects], dtype=float)
        profiles[f"{muscle}_norm"] = profiles[f"{muscle}_mv"] / per_subject_ref[codes]
    return profiles


def per_subject(df: pd.DataFrame, dv: str, by: list[str]) -> pd.DataFrame:
    """Median over repetitions per subject x modality (x ``by``), modalities in table order."""
    out = df.groupby(["subject", *by, "modality"], sort=True)[dv].median().reset_index()
    out["modality"] = pd.Categorical(out["modality"], categories=list(MODALITIES), ordered=True)
    out = out.sort_values(["subject", *by, "modality"]).reset_index(drop=True)
    out["modality"] = out["modality"].astype(str)
    return out


def friedman_posthoc(data: pd.DataFrame, dv: str) -> tuple[object, pd.DataFrame]:
    """Friedman over the modalities and Siegel-Castellan rank-mean z post-hoc (Bonferroni x21 in ``p_corr``) on per-subject values."""
    kw = dict(dv=dv, within="modality", subject="subject", aggregate="median", order=list(MODALITIES))
    return run_friedman(data, **kw), run_posthoc(data, method="siegel_castellan", padjust="bonferroni", **kw)


def orient_pairs(posthoc: pd.DataFrame) -> pd.DataFrame:
    """Post-hoc rows keyed as the paper's lower triangle: ``a`` = row (later modality), ``b`` = column."""
    rows, by_pair = [], {}
    for record in posthoc.to_dict("records"):  # one pass (a boolean mask per pair took 20 ms each)
        by_pair.setdefault((record["a"], record["b"]), []).append(record)
    for i, a in enumerate(MODALITIES):
        for b in MODALITIES[:i]:
            hit = by_pair.get((a, b), []) + by_pair.get((b, a), [])
            if len(hit) != 1:
                raise StudyError(f"post-hoc table has {len(hit)} rows for pair {a} vs {b}")
            h = hit[0]
            sign = 1.0 if h["a"] == a else -1.0
            rows.append({"a": a, "b": b, "statistic": sign * float(h["statistic"]), "p_unc": float(h["p_unc"]),
                         "p_corr": float(h["p_corr"]), "mean_rank_a": float(h["mean_rank_a"] if sign > 0 else h["mean_rank_b"]),
                         "mean_rank_b": float(h["mean_rank_b"] if sign > 0 else h["mean_rank_a"])})
    return pd.DataFrame(rows)


def iemg_posthoc(iemg_subject: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Tables 3 + 4 long form (``phase, muscle, a, b, p_unc, p_corr, statistic``) and Friedman per cell."""
    posthoc, omnibus = [], []
    for phase in PHASES:
        for muscle in MUSCLES:
            sel = iemg_subject[(iemg_subject["phase"] == phase) & (iemg_subject["muscle"] == muscle)]
            fr, ph = friedman_posthoc(sel, "iemg_s")
            posthoc.append(orient_pairs(ph).assign(phase=phase, muscle=muscle))
            omnibus.append({"phase": phase, "muscle": muscle, "n": fr.n, "statistic": fr.statistic, "df": fr.df,
                            "p_value": fr.p, "kendall_w": fr.kendall_w})
    cols = ["phase", "muscle", "a", "b", "p_unc", "p_corr", "statistic", "mean_rank_a", "mean_rank_b"]
    return pd.concat(posthoc, ignore_index=True)[cols], pd.DataFrame(omnibus)


def read_posthoc_reference() -> pd.DataFrame:

    keys = ["phase", "muscle", "a", "b"]
    return pd.concat([read_reference(REFERENCE_DIR / "table3.csv", keys=keys),
                      read_reference(REFERENCE_DIR / "table4.csv", keys=keys)], ignore_index=True)


def compare_posthoc(regenerated: pd.DataFrame, reference: pd.DataFrame) -> pd.DataFrame:
    """Compare file of Tables 3 / 4: ``agree`` = same decision at unadjusted p < 0.05; numeric diff beside."""
    keys = ["phase", "muscle", "a", "b"]
    cmp = compare_to_reference(regenerated, reference, keys=keys, value="p_unc")
    reg = regenerated.set_index(keys)
    idx = list(zip(*[cmp[k] for k in keys]))
    sig_reg = np.array([reg.loc[i, "p_unc"] < ALPHA for i in idx])
    pub = [parse_published(v) for v in reference.set_index(keys).loc[idx, "published"]]
    sig_pub = np.array([(p.value < ALPHA) if p.relation == "=" else (p.value <= ALPHA) for p in pub])
    cmp = cmp.rename(columns={"agree": "numeric_agree"})
    pos = list(cmp.columns).index("numeric_agree")
    cmp.insert(pos, "agree", sig_reg == sig_pub)
    cmp.insert(pos + 1, "significant_regenerated", sig_reg)
    cmp.insert(pos + 2, "significant_published", sig_pub)
    cmp.insert(pos + 3, "p_corr", [reg.loc[i, "p_corr"] for i in idx])
    cmp["note"] = [("; ".join(x for x in (n, "agree = same significance at unadjusted p < 0.05; numeric_agree = "
                                         "p_unc rounds to the printed value") if x)) for n in cmp["note"]]
    return cmp


def seed_agreement_row(posthoc: pd.DataFrame, reference: pd.DataFrame, *, seed: int) -> dict:
    """Clear-cut / all-cell significance agreement and Spearman rho of -log10 p for one cohort.

    ``<0.001`` cells are read as 0.001, and regenerated p-values below 0.001 are set to 0.001 too
    (both sides on the printed scale, so that the 26 printed bounds tie with what would have been
    printed for the regenerated cohort).
    """

    keys = ["phase", "muscle", "a", "b"]
    reg = posthoc.set_index(keys)["p_unc"]
    ref = reference.set_index(keys)["published"]
    p_reg = reg.loc[ref.index].to_numpy(dtype=float)
    parsed = [parse_published(v) for v in ref]
    p_pub = np.array([p.value for p in parsed])
    sig_pub = np.array([(p.value < ALPHA) if p.relation == "=" else (p.value <= ALPHA) for p in parsed])
    agree = (p_reg < ALPHA) == sig_pub
    clear = (p_pub < CLEAR_CUT[0]) | (p_pub > CLEAR_CUT[1])
    floor = 0.001
    rho = spearmanr(-np.log10(np.maximum(p_reg, floor)), -np.log10(np.maximum(p_pub, floor))).statistic
    return {"seed": int(seed), "clear_cut_agree": float(agree[clear].mean()), "all_agree": float(agree.mean()),
            "spearman_rho": float(rho), "n_clear_cut": int(clear.sum()), "n_cells": int(agree.size),
            "n_significant_regenerated": int((p_reg < ALPHA).sum()), "n_significant_published": int(sig_pub.sum())}


def _scalar_reference() -> pd.DataFrame:

    return read_reference(REFERENCE_DIR / "results.csv", keys=["quantity", "condition"])


def compare_scalars(regenerated: pd.DataFrame, quantities: list[str]) -> pd.DataFrame:
    """``regenerated`` (``quantity, condition, value``) next to results.csv rows of ``quantities``.

    Each quantity's tolerance is :data:`TOLERANCES` unless the paper prints a spread (``tolerance``
    column of results.csv); bounds (``<0.0001``) are checked as bounds.
    """

    ref = _scalar_reference()
    ref = ref[ref["quantity"].isin(quantities)].copy()
    parts = []
    for q in quantities:
        g = regenerated[regenerated["quantity"] == q]
        r = ref[(ref["quantity"] == q) & ref["condition"].isin(g["condition"])]
        if r.empty:
            continue
        atol, rtol = TOLERANCES.get(q, (None, None))
        has_spread = "tolerance" in r.columns and r["tolerance"].notna().any()
        kw = {} if has_spread or atol is None else {"atol": atol, "rtol": rtol}
        parts.append(compare_to_reference(g, r, keys=["quantity", "condition"], value="value", **kw))
    return pd.concat(parts, ignore_index=True)


def table2_frame(outcomes: list) -> pd.DataFrame:
    """Table 2 from the parameter file the simulator used (data/params/elbow/controller.toml), the values
    the recordings state beside."""
    ref = read_reference(REFERENCE_DIR / "table2.csv", keys=["modality", "parameter", "unit"])
    pub = {(m, p): parse_published(v).value for m, p, v in zip(ref["modality"], ref["parameter"], ref["published"])}
    recorded = {}
    for o in outcomes:
        if o.label != "modalities":
            continue
        c = o.info["metadata"]["controller"] or {}
        m = o.info["metadata"]["modality"]
        vals = {"W": 100.0 * float(c.get("weight", math.nan)), "Ks": float(c.get("stiffness_n_m_per_rad", math.nan)),
                "Kd": float(c.get("damping_n_m_s_per_rad", math.nan))}
        for p, v in vals.items():
            recorded.setdefault((m, p), set()).add(v)
    rows = []
    table = read_param_table("elbow", "controller")["modality"]
    for m in MODALITIES:
        g = {k: float(table[m][k]["value"]) for k in ("weight", "stiffness_n_m_per_rad", "damping_n_m_s_per_rad")}
        for p, v, unit in (("W", 100.0 * g["weight"], "%"), ("Ks", g["stiffness_n_m_per_rad"], "Nm/rad"),
                           ("Kd", g["damping_n_m_s_per_rad"], "Nm/rad^2")):
            rec = recorded.get((m, p), set())
            rows.append({"modality": m, "parameter": p, "value": float(v), "unit": unit,
                         "recorded": float(next(iter(rec))) if len(rec) == 1 else math.nan,
                         "matches_recorded": len(rec) == 1 and math.isclose(next(iter(rec)), v, abs_tol=1e-9),
                         "matches_published": math.isclose(pub.get((m, p), math.nan), v, abs_tol=1e-9)})
    return pd.DataFrame(rows)


def profile_summary(profiles: pd.DataFrame) -> pd.DataFrame:
    """Fig. 11 data: mean and SD over subjects x repetitions per modality, signal, phase and point."""
    long = profiles.melt(id_vars=["subject", "modality", "repetition", "phase", "point"],
                         value_vars=["biceps_norm", "triceps_norm", "torque_n_m"], var_name="signal", value_name="v")
    g = long.groupby(["modality", "signal", "phase", "point"], sort=False)["v"]
    out = g.agg(["mean", "std", "count"]).reset_index().rename(columns={"std": "sd", "count": "n"})
    n_pts = int(ANALYSIS["profile_points_per_phase"])
    out["time_pct"] = np.where(out["phase"] == "flexion", 0.0, 50.0) + 50.0 * out["point"] / (n_pts - 1)
    out["modality"] = pd.Categorical(out["modality"], categories=list(MODALITIES), ordered=True)
    out["signal"] = out["signal"].map({"biceps_norm": "biceps", "triceps_norm": "triceps", "torque_n_m": "torque_n_m"})
    out = out.sort_values(["modality", "signal", "time_pct"], kind="stable").reset_index(drop=True)
    out["modality"] = out["modality"].astype(str)
    return out[["modality", "signal", "phase", "point", "time_pct", "mean", "sd", "n"]]


def lower_blocks(long: pd.DataFrame, phase: str) -> pd.DataFrame:
    """Paper layout: per muscle, the lower triangle of p_unc (paper's reading), then of p_corr."""
    blocks = []
    for muscle in MUSCLES:
        sel = long[(long["phase"] == phase) & (long["muscle"] == muscle)]
        for value, label in (("p_unc", "regenerated, unadjusted (the column the paper prints)"),
                             ("p_corr", "regenerated, Bonferroni x21")):
            lt = lower_triangle(sel, order=list(MODALITIES), value=value, diagonal="1.000")
            lt = lt.reset_index()
            lt = lt.rename(columns={lt.columns[0]: "row"})
            lt.insert(0, "block", f"{muscle.title()}, {label}")
            blocks.append(lt)
    return pd.concat(blocks, ignore_index=True)


def summary_md(frame: pd.DataFrame, dv: str, by: list[str]) -> pd.DataFrame:

    s = summarize(frame, dv=dv, by=by + ["modality"], decimals=3)
    return s[by + ["modality", "n", "median_iqr", "mean_sd"]]
