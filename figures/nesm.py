"""Figures of the NESM-gamma study (Pan et al. 2022): Fig. 8a-f and Fig. 9."""

from __future__ import annotations

import numpy as np
import pandas as pd

from figures.style import new_figure

JOINT_ORDER = ("sA/A", "sF/E", "sI/E", "eF/E")


def fig8a(curves: pd.DataFrame, facts: dict):
    """Simulated torque tracking and normalised impedance, spring vs output (TABLE I)."""
    fig, axes = new_figure(6.5, 2.6, ncols=2)
    m = curves[curves.model == "identification"]
    ax = axes[0]
    ax.semilogx(m.freq_hz, m.tracking_spring_db, label="spring")
    ax.semilogx(m.freq_hz, m.tracking_output_db, "--", label="output")
    ax.axvline(facts["tracking_10pct_hz"], color="grey", lw=0.8)
    ax.set(xlabel="frequency (Hz)", ylabel="torque tracking (dB)", title=f"10 % at {facts['tracking_10pct_hz']:.1f} Hz")
    ax.legend()
    ax = axes[1]
    ax.semilogx(m.freq_hz, m.impedance_spring_db, label="spring")
    ax.semilogx(m.freq_hz, m.impedance_output_db, "--", label="output")
    ax.axvline(facts["impedance_10pct_hz"], color="grey", lw=0.8)
    ax.set(xlabel="frequency (Hz)", ylabel="normalised impedance (dB)", title=f"10 % at {facts['impedance_10pct_hz']:.1f} Hz")
    ax.legend()
    return fig


def fig8b(mean_step: pd.DataFrame):
    fig, ax = new_figure()
    ax.plot(mean_step.t_s, mean_step.normalised)
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set(xlabel="time from the step (s)", ylabel="spring torque / step (-)")
    return fig


def fig8c(trace: pd.DataFrame):
    fig, ax = new_figure(6.5, 2.4)
    ax.plot(trace.t_s, trace.desired_n_m, lw=0.6, label="desired")
    ax.plot(trace.t_s, trace.measured_n_m, lw=0.6, label="measured")
    ax.set(xlabel="time (s)", ylabel="torque (N m)")
    ax.legend()
    return fig


def fig8d(bode: pd.DataFrame, curves: pd.DataFrame):
    fig, axes = new_figure(3.4, 3.6, nrows=2, sharex=True)
    m = curves[(curves.model == "identification") & (curves.freq_hz <= 12)]
    axes[0].semilogx(bode.freq_hz, bode.gain_db, "o", ms=2, label="simulated recording")
    axes[0].semilogx(m.freq_hz, m.tracking_measured_db, label="model")
    axes[0].axhline(-3, color="grey", lw=0.8)
    axes[0].set(ylabel="gain (dB)")
    axes[0].legend()
    axes[1].semilogx(bode.freq_hz, bode.phase_deg, "o", ms=2)
    axes[1].semilogx(m.freq_hz, m.tracking_measured_deg)
    axes[1].set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    return fig


def fig8e(trace: pd.DataFrame):
    fig, ax = new_figure(6.5, 2.4)
    ax.plot(trace.metronome_hz, trace.parasitic_n_m, lw=0.4)
    ax.set(xlabel="metronome frequency (Hz)", ylabel="parasitic torque (N m)")
    return fig


def fig8f(mean: pd.DataFrame):
    fig, axes = new_figure(3.4, 3.6, nrows=2, sharex=True)
    axes[0].plot(mean.freq_hz, mean.gain_db, "o-", ms=3, label="recordings (mean)")
    axes[0].plot(mean.freq_hz, mean.model_db, label="model")
    axes[0].set(ylabel="|Z| / K_s (dB)")
    axes[0].legend()
    axes[1].plot(mean.freq_hz, mean.phase_deg, "o-", ms=3)
    axes[1].set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    return fig


def fig9(fig9_table: pd.DataFrame, paths: dict):
    """(a) fist paths, (c) median peak parasitic torque per task, speed and joint across subjects."""
    fig, axes = new_figure(7.0, 4.6, nrows=2, ncols=2)
    for ax, task in zip(axes[0], ("pouring", "circle")):
        for subject, p in sorted(paths.get(task, {}).items()):
            ax.plot(p.x_m, p.z_m if task == "circle" else p.y_m, lw=0.5, label=subject)
        ax.set(xlabel="x (m)", ylabel="z (m)" if task == "circle" else "y (m)", title=task)
        ax.set_aspect("equal", adjustable="datalim")
    for ax, task in zip(axes[1], ("pouring", "circle")):
        d = fig9_table[fig9_table.task == task]
        speeds = sorted(d.speed_bpm.unique())
        for k, bpm in enumerate(speeds):
            data = [d[(d.speed_bpm == bpm) & (d.joint == j)].median_peak_n_m.to_numpy() for j in JOINT_ORDER]
            pos = np.arange(len(JOINT_ORDER)) + (k - 1) * 0.25
            ax.boxplot(data, positions=pos, widths=0.2, manage_ticks=False)
        ax.set_xticks(np.arange(len(JOINT_ORDER)), JOINT_ORDER)
        ax.set(xlabel="joint", ylabel="median peak parasitic torque (N m)",
               title=f"{task}: 22 / 32 / 42 bpm (left to right)")
    return fig
