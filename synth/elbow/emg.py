"""Raw surface EMG from muscle activation: the amplitude-modulated noise model.

Model (Hogan & Mann 1980, IEEE Trans Biomed Eng 27:382; the standard AM model of sEMG): the raw
signal is zero-mean Gaussian noise, band-limited to the sEMG band (20-450 Hz, De Luca 1997), whose
standard deviation is proportional to the muscle's activation, times a per-subject electrode gain
(mV at full activation). Added to it: electrode / amplifier baseline noise (white) and a motion
artefact below 10 Hz whose amplitude grows with joint speed (De Luca et al. 2010, J Biomech 43:1573).
Each electrode also picks up a share of the other muscle group's signal through the tissue (volume-
conducted crosstalk, :func:`electrode_pair_emg`; Solomonow et al. 1994, J Electromyogr Kinesiol 4:131).
What an electrode records per unit of activation is not fixed over a session: each block has its own
factor on it (:func:`block_electrode_factors`; within-session variability of submaximal sEMG amplitude).
The paper's chain (10 Hz high-pass, rectification, 4 Hz low-pass, sec. 4.3.1) then recovers an
envelope proportional to activation (mean of ``|a n|`` is ``a sqrt(2/pi)`` for unit Gaussian ``n``).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import sosfiltfilt

from numba import njit

from rehab_core.filters import butter_sos

from synth.elbow.noise_filters import normal_from_standard, sosfilt_tail
from synth.elbow.normal_draws import standard_normal
from synth.elbow.params import load_params


def band_limited_noise(rng: np.random.Generator, n: int, fs_hz: float, *, low_hz: float, high_hz: float) -> np.ndarray:
    """Unit-variance Gaussian noise shaped by a 4th-order Butterworth band-pass, shape (n,)."""
    sos = butter_sos(4, [low_hz, min(high_hz, 0.49 * fs_hz)], "bandpass", fs_hz)
    return _filtered_unit_noise(rng, n, sos)


def _filtered_unit_noise(rng: np.random.Generator, n: int, sos: np.ndarray) -> np.ndarray:
    """``n + 2000`` standard normals through ``sos``, the filter's start-up transient (2000) dropped, scaled to unit variance."""
    shaped = sosfilt_tail(sos, standard_normal(rng, n + 2000), 2000)
    shaped /= shaped.std()
    return shaped


def simulate_emg(activation: np.ndarray, fs_hz: float, *, gain_mv: float, rng: np.random.Generator,
                 velocity_rad_s: np.ndarray | None = None, emg: dict | None = None) -> np.ndarray:
    """Raw sEMG (mV) of one electrode from its muscle's activation.

    Parameters
    ----------
    activation : ndarray, shape (n,)
        Muscle activation in [0, 1].
    fs_hz : float
        Sampling rate (1 kHz in the study).
    gain_mv : float
        RMS of the signal at full activation at this electrode.
    rng : numpy.random.Generator
        Draws, in order: band-limited carrier, baseline noise, artefact.
    velocity_rad_s : ndarray, shape (n,), optional
        Joint speed driving the motion artefact (none when omitted).
    emg : dict, optional
        Values of human.toml (``emg.*``), loaded when omitted.

    Returns
    -------
    ndarray, shape (n,)
    """
    muscle, rest = _electrode_parts(activation, fs_hz, gain_mv=gain_mv, rng=rng, velocity_rad_s=velocity_rad_s, emg=emg)
    return muscle + rest


def _electrode_parts(activation, fs_hz, *, gain_mv, rng, velocity_rad_s, emg):
    """(the muscle's own signal, baseline noise + motion artefact) of one electrode, both in mV."""
    a = np.asarray(activation, dtype=float)
    carrier, baseline, slow, artefact_mv_per_rad_s = _electrode_noises(a.size, fs_hz, rng=rng, emg=emg)
    speed = np.abs(velocity_rad_s) if velocity_rad_s is not None else np.zeros(a.size)
    return gain_mv * a * carrier, baseline + artefact_mv_per_rad_s * speed * slow


def _electrode_noises(n, fs_hz, *, rng, emg):
    """One electrode's draws, in order: the unit band-limited carrier, the baseline noise (mV), the unit artefact process.

    Also returns the artefact's mV per rad/s. The draws are compiled (:func:`synth.elbow.normal_draws.standard_normal`)
    and the baseline scaled from standard normals (:func:`synth.elbow.noise_filters.normal_from_standard`): the same
    numbers as ``rng.standard_normal`` and ``rng.normal``.
    """
    h = emg if emg is not None else load_params("human")
    carrier = band_limited_noise(rng, n, fs_hz, low_hz=float(h["emg.band_low_hz"]), high_hz=float(h["emg.band_high_hz"]))
    baseline = normal_from_standard(standard_normal(rng, n), 0.0, float(h["emg.baseline_noise_mv"]))
    slow = _filtered_unit_noise(rng, n, butter_sos(2, float(h["emg.artefact_cutoff_hz"]), "lowpass", fs_hz))
    return carrier, baseline, slow, float(h["emg.artefact_mv_per_rad_s"])


def block_electrode_factors(rng: np.random.Generator, *, emg: dict | None = None) -> tuple[float, float]:
    """One block's factors on what the biceps and the triceps electrode record per unit of activation.

    Over the seven 4-minute blocks of a session the electrodes stay on, but the electrode-skin
    impedance (sweat), small shifts of the electrode over the muscle and the muscle's own recruitment
    change, so the same task gives a different sEMG amplitude from block to block. Each factor is
    log-normal with mean 1 and coefficient of variation ``cv`` (``emg.block_gain_cv`` in human.toml,
    with its source): ``exp(s z - s**2 / 2)``, ``s**2 = ln(1 + cv**2)``, z standard normal, biceps first.
    """
    h = emg if emg is not None else load_params("human")
    s = float(np.sqrt(np.log1p(float(h["emg.block_gain_cv"]) ** 2)))
    z = rng.standard_normal(2)
    f = np.exp(s * z - 0.5 * s * s)
    return float(f[0]), float(f[1])


def electrode_pair_emg(activation_biceps: np.ndarray, activation_triceps: np.ndarray, fs_hz: float, *,
                       gains_mv: tuple[float, float], crosstalk: tuple[float, float], rng: np.random.Generator,
                       velocity_rad_s: np.ndarray | None = None, emg: dict | None = None,
                       electrode_factors: tuple[float, float] = (1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Raw sEMG (mV) of the biceps and the triceps electrodes, each with crosstalk from the other group.

    ``raw_b = f_b (g_b a_b n_b + x_b g_t a_t n_t) + noise_b`` and the same with b and t swapped (``f``: the
    block's electrode factor, 1 by default): the
    crosstalk ``x`` is the share of the other muscle's signal, as its own electrode records it, that
    reaches this electrode through the tissue (volume conduction; Solomonow et al. 1994, J
    Electromyogr Kinesiol 4:131, define it the same way, as a share of the active muscle's mean
    absolute value). The two carriers are independent, so a silent muscle's electrode reads ``x``
    times the active one's envelope, while an active muscle's reading grows only by about
    ``x**2 / 2`` of the other's in relative terms (amplitudes add in quadrature). The random draws are
    those of two :func:`simulate_emg` calls, biceps first, so zero crosstalk gives the same bytes.

    Parameters
    ----------
    gains_mv : (float, float)
        RMS at full activation at the biceps and the triceps electrode.
    crosstalk : (float, float)
        Share of the triceps signal at the biceps electrode, and of the biceps signal at the triceps one.
    electrode_factors : (float, float)
        This block's factor on all the muscle signal each electrode records (its own muscle and the
        crosstalk; :func:`block_electrode_factors`), not on the amplifier noise or the motion artefact.
    """
    a_b = np.asarray(activation_biceps, dtype=float)
    a_t = np.asarray(activation_triceps, dtype=float)
    carrier_b, baseline_b, slow_b, artefact_gain = _electrode_noises(a_b.size, fs_hz, rng=rng, emg=emg)
    carrier_t, baseline_t, slow_t, _ = _electrode_noises(a_t.size, fs_hz, rng=rng, emg=emg)
    speed = np.abs(velocity_rad_s) if velocity_rad_s is not None else np.zeros(a_b.size)
    return _mix_pair(a_b, a_t, carrier_b, carrier_t, baseline_b, baseline_t, slow_b, slow_t, speed, artefact_gain,
                     float(gains_mv[0]), float(gains_mv[1]), float(crosstalk[0]), float(crosstalk[1]),
                     float(electrode_factors[0]), float(electrode_factors[1]))


@njit(cache=True, error_model="numpy")
def _mix_pair(a_b, a_t, carrier_b, carrier_t, baseline_b, baseline_t, slow_b, slow_t, speed, artefact_gain, g_b, g_t,
              x_b, x_t, f_b, f_t):
    """Both electrodes' raw signals from their draws, in one pass: the operations of :func:`_electrode_parts`.

    ``own = g a n``, ``rest = baseline + artefact_gain |v| slow``, ``raw_b = f_b (own_b + x_b own_t) + rest_b``
    (and the same with b and t swapped), each in numpy's order of evaluation, so the same bytes.
    """
    n = a_b.size
    raw_b = np.empty(n)
    raw_t = np.empty(n)
    for i in range(n):
        own_b = g_b * a_b[i] * carrier_b[i]
        own_t = g_t * a_t[i] * carrier_t[i]
        art = artefact_gain * speed[i]
        raw_b[i] = f_b * (own_b + x_b * own_t) + (baseline_b[i] + art * slow_b[i])
        raw_t[i] = f_t * (own_t + x_t * own_b) + (baseline_t[i] + art * slow_t[i])
    return raw_b, raw_t


@njit(cache=True, error_model="numpy")
def electrode_shares(tau_feedforward, tau_correction, cocontraction, share_flexor, share_extensor):
    """Activation of the muscle under each electrode per unit of its group's activation.

    A group's drive is its torque part (the feed-forward and corrections of its sign,
    :func:`synth.elbow.human.muscle_excitations`) plus the co-contraction ``cc``. The biceps (or the triceps long head) carries its
    usual share of the torque part and ``share`` times that share of the co-contraction, the synergists (brachialis,
    brachioradialis; the lateral and medial heads) the rest: ``s = (torque part + share cc) / (torque part + cc)``
    (1 with no drive). The group's torque is unchanged; only what the electrode samples moves.
    """
    pos_f = max(tau_feedforward, 0.0) + max(tau_correction, 0.0)
    pos_e = max(-tau_feedforward, 0.0) + max(-tau_correction, 0.0)
    s_f = (pos_f + share_flexor * cocontraction) / (pos_f + cocontraction) if pos_f + cocontraction > 0.0 else 1.0
    s_e = (pos_e + share_extensor * cocontraction) / (pos_e + cocontraction) if pos_e + cocontraction > 0.0 else 1.0
    return s_f, s_e


def emg_envelope(raw_mv: np.ndarray, fs_hz: float, *, highpass_hz: float = 10.0, lowpass_hz: float = 4.0,
                 order: int = 3) -> np.ndarray:
    """The paper's envelope (sec. 4.3.1): 3rd-order Butterworth high-pass 10 Hz, rectify, low-pass 4 Hz (zero phase).

    Here for tests and sanity checks; the analysis has its own in :mod:`pipeline`.
    """

    hp = butter_sos(order, highpass_hz, "highpass", fs_hz)
    lp = butter_sos(order, lowpass_hz, "lowpass", fs_hz)
    return sosfiltfilt(lp, np.abs(sosfiltfilt(hp, raw_mv)))
