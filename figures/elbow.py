"""Figures of Dalla Gasperina et al. 2021 (elbow unified compliant controller), one function per figure.

Each function takes tidy data computed in :mod:`pipeline.studies.elbow` and returns a matplotlib
Figure; :func:`figures.style.save_figure` writes it (vector PDF + 300 dpi PNG). No I/O here.

* :func:`table2_figure`: Table 2 parameters (W, Ks, Kd) per modality.
* :func:`fig7`: residual torque (commanded - measured) against velocity, Transparent mode.
* :func:`fig8`: commanded and measured torque at 0.5, 1, 2, 4 Hz.
* :func:`fig9`: torque against displacement per commanded stiffness, with the fitted lines.
* :func:`fig10`: tracking RMSE per modality (per-subject medians), 0.1 rad tolerance line.
* :func:`fig11`: mean +- SD of normalised biceps / triceps envelopes and torque per modality.
* :func:`fig12`: iEMG per muscle and phase per modality.
* :func:`posthoc_figure`: Tables 3 / 4 as lower-triangle maps, regenerated vs published.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from figures.style import COLUMN_IN, PAGE_IN, PALETTE, new_figure
from rehab_core.params import read_param_table
from stats.tables import parse_published

MODALITIES = tuple(read_param_table("elbow", "controller")["modality"])  # the paper's table order
#: One colour per modality (PALETTE without the first, black, entry for the seven modes).
MODALITY_COLOURS = dict(zip(MODALITIES, PALETTE[1:]))


def table2_figure(table2: pd.DataFrame, /):
    """Table 2 as bars: W (%), Ks (N m/rad), Kd (N m s/rad) per modality.

    Parameters
    ----------
    table2 : DataFrame
        ``modality, parameter, value, unit`` (:func:`pipeline.studies.elbow.table2_frame`).
    """
    fig, axes = new_figure(PAGE_IN, 1.9, ncols=3)
    labels = {"W": "weight compensation W (%)", "Ks": "stiffness $K_s$ (N m/rad)", "Kd": "damping $K_d$ (N m s/rad)"}
    x = np.arange(len(MODALITIES))
    for ax, p in zip(axes, ("W", "Ks", "Kd")):
        v = table2[table2.parameter == p].set_index("modality").loc[list(MODALITIES), "value"].to_numpy()
        ax.bar(x, v, color=[MODALITY_COLOURS[m] for m in MODALITIES], edgecolor="0.2", lw=0.4)
        ax.axhline(0, color="0.3", lw=0.5)
        ax.set_xticks(x, MODALITIES)
        ax.set_xlabel("modality")
        ax.set_ylabel(labels[p])
    fig.suptitle("Table 2: controller parameters per modality", fontsize=8)
    return fig


def fig7(traces: dict[str, pd.DataFrame], /, *, band_n_m: float = 0.3):
    """Fig. 7: residual torque against joint velocity in Transparent mode.

    Parameters
    ----------
    traces : dict of condition -> DataFrame
        ``velocity_rad_s, residual_n_m`` per condition ("free", "tracking").
    band_n_m : float
        The paper's "about +-0.3 N m", drawn as dashed lines.
    """
    conds = list(traces)
    fig, axes = new_figure(PAGE_IN, 2.4, ncols=len(conds), sharey=True, squeeze=False)
    titles = {"free": "(a) free motion", "tracking": "(b) trajectory tracking"}
    for ax, c in zip(axes[0], conds):
        t = traces[c]
        ax.plot(t["velocity_rad_s"], t["residual_n_m"], ".", ms=0.8, color=PALETTE[5], alpha=0.4, rasterized=True,
                label="residual torque")
        for s in (-1, 1):
            ax.axhline(s * band_n_m, color=PALETTE[6], ls="--", lw=0.8, label="paper: $\\pm$0.3 N m" if s > 0 else None)
        ax.set_xlabel("joint velocity (rad/s)")
        ax.set_title(titles.get(c, c))
        ax.set_xlim(-1.2, 1.2)
    axes[0, 0].set_ylabel("residual torque (N m)")
    axes[0, 0].legend(loc="upper left", frameon=False, markerscale=8)
    fig.suptitle("Transparent mode: commanded minus measured torque", fontsize=8)
    return fig


def fig8(traces: dict[float, pd.DataFrame], summary: pd.DataFrame, /):
    """Fig. 8: sinusoidal torque response at each frequency (two periods after 2 s).

    Parameters
    ----------
    traces : dict of frequency (Hz) -> DataFrame
        ``t_s, command_n_m, measured_n_m``.
    summary : DataFrame
        ``frequency_hz, rmse_n_m, peak_error_n_m, pearson_r_pct``.
    """
    freqs = sorted(traces)
    fig, axes = new_figure(PAGE_IN, 2.0, ncols=len(freqs), sharey=True, squeeze=False)
    s = summary.set_index("frequency_hz")
    for ax, f in zip(axes[0], freqs):
        t = traces[f]
        ax.plot(t["t_s"], t["command_n_m"], color=PALETTE[6], lw=1.6, alpha=0.45, label="commanded")
        ax.plot(t["t_s"], t["measured_n_m"], color=PALETTE[5], lw=0.9, label="measured (load cell)")
        ax.set_title(f"{f:g} Hz")
        ax.set_xlabel("time (s)")
        r = s.loc[f]
        ax.text(0.02, 0.03, f"RMSE {r.rmse_n_m:.2f} N m\nr = {r.pearson_r_pct:.1f} %", transform=ax.transAxes,
                fontsize=6, va="bottom")
    axes[0, 0].set_ylabel("torque (N m)")
    axes[0, 0].legend(loc="upper right", frameon=False, fontsize=6)
    fig.suptitle("Inner torque loop: sinusoidal torque tracking", fontsize=8)
    return fig


def fig9(traces: dict[float, pd.DataFrame], fits: pd.DataFrame, /):
    """Fig. 9: torque against displacement from theta = 0 per commanded stiffness, fitted lines.

    Parameters
    ----------
    traces : dict of Ks -> DataFrame
        ``displacement_rad, torque_n_m``.
    fits : DataFrame
        ``commanded_n_m_per_rad, fitted_n_m_per_rad, intercept_n_m``.
    """
    fig, ax = new_figure(COLUMN_IN, 2.6)
    f = fits.set_index("commanded_n_m_per_rad")
    for i, ks in enumerate(sorted(traces)):
        t = traces[ks]
        c = PALETTE[1 + i]
        ax.plot(t["displacement_rad"], t["torque_n_m"], ".", ms=0.6, color=c, alpha=0.3, rasterized=True)
        x = np.linspace(t["displacement_rad"].min(), t["displacement_rad"].max(), 2)
        k, b = f.loc[ks, "fitted_n_m_per_rad"], f.loc[ks, "intercept_n_m"]
        ax.plot(x, -k * x + b, color=c, lw=1.2, label=f"$K_s$ = {ks:g}: fit {k:.2f} N m/rad")
    ax.set_xlabel("displacement from equilibrium (rad)")
    ax.set_ylabel("measured torque (N m)")
    ax.legend(frameon=False, fontsize=6)
    ax.set_title("Rendered torsional stiffness")
    return fig


def _box_strip(ax, groups: list[np.ndarray], colours, *, seed: int = 0):
    bp = ax.boxplot(groups, positions=np.arange(len(groups)), widths=0.55, showfliers=False, patch_artist=True,
                    medianprops={"color": "k", "lw": 1.0}, whiskerprops={"lw": 0.6}, capprops={"lw": 0.6},
                    boxprops={"lw": 0.6})
    for patch, c in zip(bp["boxes"], colours):
        patch.set_facecolor(c)
        patch.set_alpha(0.45)
    rng = np.random.default_rng(seed)  # jitter only: fixed, so the figure is byte-stable
    for i, g in enumerate(groups):
        ax.plot(i + rng.uniform(-0.15, 0.15, len(g)), g, "o", ms=2.0, mfc="none", mec="0.2", mew=0.4)


def fig10(per_subject: pd.DataFrame, posthoc: pd.DataFrame, /, *, threshold_deg: float = math.degrees(0.1)):
    """Fig. 10: tracking RMSE per modality, box + per-subject points, 0.1 rad tolerance line.

    Parameters
    ----------
    per_subject : DataFrame
        ``subject, modality, rmse_deg`` (median over repetitions).
    posthoc : DataFrame
        ``a, b, p_corr``; a modality differing from all others (p_corr < 0.05) gets an asterisk.
    """
    fig, ax = new_figure(COLUMN_IN, 2.4)
    groups = [per_subject.loc[per_subject.modality == m, "rmse_deg"].to_numpy() for m in MODALITIES]
    _box_strip(ax, groups, [MODALITY_COLOURS[m] for m in MODALITIES])
    ax.axhline(threshold_deg, color=PALETTE[6], lw=0.9, label="tolerance 0.1 rad")
    top = max(float(np.max(g)) for g in groups if len(g))
    for i, m in enumerate(MODALITIES):
        sel = posthoc[(posthoc.a == m) | (posthoc.b == m)]
        if len(sel) and (sel.p_corr < 0.05).all():
            ax.text(i, max(top, threshold_deg) * 1.04, "*", ha="center", fontsize=10)
    ax.set_xticks(np.arange(len(MODALITIES)), MODALITIES)
    ax.set_xlabel("modality")
    ax.set_ylabel("tracking RMSE (deg)")
    ax.set_ylim(0, max(top, threshold_deg) * 1.15)
    ax.legend(loc="upper right", frameon=False)
    return fig


def fig11(profiles: pd.DataFrame, /):
    """Fig. 11: mean +- SD profiles per modality (rows) of biceps, triceps (normalised) and torque.

    Parameters
    ----------
    profiles : DataFrame
        ``modality, signal (biceps|triceps|torque_n_m), time_pct, mean, sd``.
    """
    cols = (("biceps", "EMG (norm.)"), ("triceps", "EMG (norm.)"), ("torque_n_m", "torque (N m)"))
    fig, axes = new_figure(PAGE_IN, 7.6, nrows=len(MODALITIES), ncols=3, sharex=True, squeeze=False)
    for j, (sig, label) in enumerate(cols):
        sel = profiles[profiles.signal == sig]
        lo = float((sel["mean"] - sel["sd"]).min())
        hi = float((sel["mean"] + sel["sd"]).max())
        for i, m in enumerate(MODALITIES):
            ax = axes[i, j]
            p = sel[sel.modality == m].sort_values("time_pct")
            x, mu, sd = p["time_pct"].to_numpy(), p["mean"].to_numpy(), p["sd"].to_numpy()
            ax.fill_between(x, mu - sd, mu + sd, color="0.8", lw=0)
            ax.plot(x, mu, color=PALETTE[5], lw=1.2)
            ax.axvline(50, color="0.5", lw=0.5, ls=":")
            ax.set_ylim(min(lo, 0.0) if sig != "torque_n_m" else lo, hi)
            ax.set_xlim(0, 100)
            ax.set_ylabel(f"{m}\n{label}" if j == 0 else label, fontsize=6)
            if i == 0:
                ax.set_title({"biceps": "biceps (normalised EMG)", "triceps": "triceps (normalised EMG)",
                              "torque_n_m": "interaction torque (N m)"}[sig])
        axes[-1, j].set_xlabel("repetition time (%): flexion | extension")
    return fig


def fig12(per_subject: pd.DataFrame, posthoc: pd.DataFrame, /):
    """Fig. 12: iEMG per modality, biceps / triceps (columns) x flexion / extension (rows).

    Parameters
    ----------
    per_subject : DataFrame
        ``subject, phase, muscle, modality, iemg_s``.
    posthoc : DataFrame
        ``phase, muscle, a, b, p_corr``; modalities differing from all others (Bonferroni p < 0.05)
        get an asterisk, as in the paper's figure.
    """
    fig, axes = new_figure(PAGE_IN, 4.2, nrows=2, ncols=2, sharex=True, squeeze=False)
    for i, phase in enumerate(("flexion", "extension")):
        for j, muscle in enumerate(("biceps", "triceps")):
            ax = axes[i, j]
            d = per_subject[(per_subject.phase == phase) & (per_subject.muscle == muscle)]
            groups = [d.loc[d.modality == m, "iemg_s"].to_numpy() for m in MODALITIES]
            _box_strip(ax, groups, [MODALITY_COLOURS[m] for m in MODALITIES], seed=2 * i + j)
            ph = posthoc[(posthoc.phase == phase) & (posthoc.muscle == muscle)]
            top = max(float(np.max(g)) for g in groups if len(g))
            for k, m in enumerate(MODALITIES):
                sel = ph[(ph.a == m) | (ph.b == m)]
                if len(sel) and (sel.p_corr < 0.05).all():
                    ax.text(k, top * 1.03, "*", ha="center", fontsize=10)
            ax.set_ylim(0, top * 1.15)
            ax.set_title(f"{muscle}, {phase}")
            ax.set_ylabel("iEMG (normalised EMG x s)")
            ax.set_xticks(np.arange(len(MODALITIES)), MODALITIES)
        axes[-1, 0].set_xlabel("modality")
        axes[-1, 1].set_xlabel("modality")
    return fig


def posthoc_figure(regenerated: pd.DataFrame, published: pd.DataFrame, /, *, phase: str):
    """Tables 3 / 4 as maps: -log10 p per pair, regenerated (p_unc, lower) vs published (upper triangle).

    Parameters
    ----------
    regenerated : DataFrame
        ``muscle, a, b, p_unc``.
    published : DataFrame
        ``muscle, a, b, published`` (text, ``<0.001`` read as 0.001).
    """

    fig, axes = new_figure(PAGE_IN, 3.0, ncols=2, squeeze=False)
    k = len(MODALITIES)
    idx = {m: i for i, m in enumerate(MODALITIES)}
    image = None
    for ax, muscle in zip(axes[0], ("biceps", "triceps")):
        grid = np.full((k, k), np.nan)
        r = regenerated[regenerated.muscle == muscle]
        for a, b, p in zip(r.a, r.b, r.p_unc):
            i, j = max(idx[a], idx[b]), min(idx[a], idx[b])
            grid[i, j] = -math.log10(max(p, 1e-3))
        pub = published[published.muscle == muscle]
        for a, b, v in zip(pub.a, pub.b, pub.published):
            i, j = max(idx[a], idx[b]), min(idx[a], idx[b])
            grid[j, i] = -math.log10(max(parse_published(v).value, 1e-3))
        image = ax.imshow(grid, cmap="viridis", vmin=0, vmax=3)
        for i in range(k):
            for j in range(k):
                if not np.isnan(grid[i, j]):
                    sig = grid[i, j] > -math.log10(0.05)
                    ax.text(j, i, "*" if sig else "", ha="center", va="center", color="w", fontsize=8)
        ax.set_xticks(range(k), MODALITIES)
        ax.set_yticks(range(k), MODALITIES)
        ax.set_title(f"{muscle}, {phase}\nlower = regenerated $p_{{unc}}$, upper = paper")
        ax.set_xlabel("modality")
        ax.set_ylabel("modality")
    cb = fig.colorbar(image, ax=axes[0].tolist(), shrink=0.85)
    cb.set_label("$-\\log_{10}$ p (floored at 0.001; * p < 0.05)")
    return fig
