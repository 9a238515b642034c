"""The elbow study's analysis and results functions on recordings with known answers (fast: no simulator).

Analytic cases, the expected values worked out below from the construction of the signals, not by
the functions under test:

* an sEMG carrier ``A(t) sin(2 pi fc t)`` with a mV offset and a 1 Hz motion artefact: the paper's
  envelope (sec. 4.3.1: 10 Hz high-pass, full-wave rectification, 4 Hz low-pass) removes offset and
  artefact (10 Hz high-pass, 3rd order zero-phase: |H(1 Hz)|^2 = 1 / (1 + 10^6)), and rectifying
  leaves the carrier's mean ``|sin|`` (2 / pi for a continuous sine; over the samples of a 150 Hz
  sine at 1 kHz, period 20 samples, 0.99176 x 2 / pi), so the envelope is ``mean|sin| LP[A](t)``.
  The carrier fades in and out over 1 s at the ends of the recording, so the filters' edge
  transients do not set the maximum; A modulation of ``A`` at 6 Hz is
  passed by a zero-phase 3rd-order 4 Hz low-pass with gain ``1 / (1 + (6 / 4)^6) = 0.081`` (an 8 Hz
  low-pass would pass 0.85 of it);
* the iEMG of a phase is the area of the envelope over its 4 s; it is normalised by 0.8 x the
  maximum envelope over all the subject's recordings (sec. 4.3.1, "80 % of the maximum");
* Dunn's z of a pair is ``(Rbar_a - Rbar_b) / sqrt(k (k + 1) / (6 n))`` on the Friedman within-subject
  mean ranks (Dunn 1964, the SPSS form), positive when the row modality ``a`` ranks higher.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.engine import RecordingResult
from pipeline.io.session import Session, new_metadata
from pipeline.studies.elbow import MODALITIES
from pipeline.studies.elbow.analysis import analyse_modality
from pipeline.studies.elbow.results import iemg_posthoc, modality_frames

FS = 1000.0
PHASE_S = 4.0
N_REP = 2
N = int(N_REP * 2 * PHASE_S * FS)
T = np.arange(N) / FS
CARRIER_HZ = {"biceps": 150.0, "triceps": 90.0}
#: mean |sin| over the samples of each carrier (its exact sample periods fit in the recording)
MEAN_ABS = {m: float(np.abs(np.sin(2 * np.pi * f * T)).mean()) for m, f in CARRIER_HZ.items()}
FADE = 0.5 - 0.5 * np.cos(np.pi * np.clip(np.minimum(T, T[-1] - T) / 1.0, 0.0, 1.0))


def _modality_session(subject: str, modality: str, biceps_amplitude, triceps_amplitude: float) -> Session:
    """Two repetitions of 4 s flexion + 4 s extension; EMG carriers with offset and 1 Hz artefact."""
    n, t = N, T
    amp_b = biceps_amplitude(t) if callable(biceps_amplitude) else np.full(n, float(biceps_amplitude))
    biceps = FADE * amp_b * np.sin(2 * np.pi * CARRIER_HZ["biceps"] * t) + 0.3 + 0.5 * np.sin(2 * np.pi * 1.0 * t)
    triceps = (FADE * triceps_amplitude * np.sin(2 * np.pi * CARRIER_HZ["triceps"] * t) - 0.2
               + 0.4 * np.sin(2 * np.pi * 0.7 * t))
    per_phase = int(PHASE_S * FS)
    repetition = np.repeat(np.arange(N_REP), 2 * per_phase)
    phase = np.tile(np.repeat(["flexion", "extension"], per_phase), N_REP)
    channels = {"emg.biceps_mv": biceps, "emg.triceps_mv": triceps, "elbow.angle_rad": np.zeros(n),
                "elbow.reference_rad": np.zeros(n), "elbow.torque_n_m": np.zeros(n)}
    meta = new_metadata(study="elbow", subject=subject, session="modalities", trial=modality, modality=modality,
                        seed=1)
    return Session(metadata=meta, t_s=t, fs_hz=FS, channels=channels, labels={"repetition": repetition, "phase": phase})


def _outcome(session: Session) -> RecordingResult:
    a = analyse_modality(session)
    return RecordingResult(path="x.mcap", label="modalities", sha256="0", frames=a.frames, info=a.info)


def _rows(session: Session) -> pd.DataFrame:
    return analyse_modality(session).frames["rows"]


def test_envelope_maximum_pins_the_studys_4_hz_lowpass_and_10_hz_highpass():
    """A(t) = 1 + 0.5 sin(2 pi 6 t): the envelope peaks at mean|sin| (1 + 0.5 x 0.081) = 0.657 mV.

    With the study's low-pass at 8 Hz it would peak at 0.90 mV (gain 0.85 at 6 Hz), at 5 Hz at 0.69
    (gain 0.21); without the high-pass the offset and artefact (0.3 + 0.5 sin) are rectified into it
    (0.90 mV)."""
    gain_6hz = 1.0 / (1.0 + (6.0 / 4.0) ** 6)
    s = _modality_session("S01", "T", lambda t: 1.0 + 0.5 * np.sin(2 * np.pi * 6.0 * t), 0.2)
    rows = _rows(s).set_index("metric")
    assert rows.loc["envelope_max_biceps", "value"] == pytest.approx(MEAN_ABS["biceps"] * (1 + 0.5 * gain_6hz),
                                                                     rel=2e-3)
    assert rows.loc["envelope_max_triceps", "value"] == pytest.approx(MEAN_ABS["triceps"] * 0.2, rel=2e-3)


def _middle(frame: pd.DataFrame) -> pd.DataFrame:
    """The phases away from the fades: extension of repetition 0 and flexion of repetition 1."""
    return frame[((frame.repetition == 0) & (frame.phase == "extension"))
                 | ((frame.repetition == 1) & (frame.phase == "flexion"))]


def test_raw_iemg_is_the_area_of_the_envelope_of_each_phase():
    """Constant carriers: envelope mean|sin| A, iEMG of a 4 s phase mean|sin| A x 4 s (mV s)."""
    rows = _rows(_modality_session("S01", "T", 1.5, 0.2))
    for muscle, amp in (("biceps", 1.5), ("triceps", 0.2)):
        ie = rows[rows.metric == f"iemg_raw_{muscle}"]
        assert len(ie) == 2 * N_REP and set(ie.phase) == {"flexion", "extension"}
        # trapezoid over 4000 samples: (4000 - 1) / 1000 s
        np.testing.assert_allclose(_middle(ie).value, MEAN_ABS[muscle] * amp * (PHASE_S - 1 / FS), rtol=2e-3)


def test_iemg_is_normalised_by_0_8_of_the_subjects_maximum_envelope():
    """Subject S01: biceps carriers of 1.0 mV (T) and 2.5 mV (C), so the reference is 0.8 x mean|sin| x
    2.5 mV and the T phases' iEMG is mean|sin| 1.0 x 4 s / (0.8 mean|sin| 2.5) = 4 / 2 = 2.0 s (the
    maximum instead of 0.8 x the maximum would give 1.6 s); subject S02 (one recording, 0.5 mV) has its
    own reference: 4 / 0.8 = 5.0 s."""
    outcomes = [_outcome(_modality_session("S01", "T", 1.0, 0.2)), _outcome(_modality_session("S01", "C", 2.5, 0.1)),
                _outcome(_modality_session("S02", "T", 0.5, 0.3))]
    fr = modality_frames(outcomes)
    ie = _middle(fr["iemg"]).set_index(["subject", "modality", "muscle"]).sort_index()
    span = PHASE_S - 1 / FS  # the trapezoid's span over a phase's 4000 samples
    np.testing.assert_allclose(ie.loc[("S01", "T", "biceps"), "iemg_s"], span / 2.0, rtol=2e-3)
    np.testing.assert_allclose(ie.loc[("S01", "C", "biceps"), "iemg_s"], 2.5 * span / 2.0, rtol=2e-3)
    np.testing.assert_allclose(ie.loc[("S01", "C", "triceps"), "iemg_s"], 0.1 * span / (0.8 * 0.2), rtol=2e-3)
    np.testing.assert_allclose(ie.loc[("S02", "T", "biceps"), "iemg_s"], span / 0.8, rtol=2e-3)
    refs = fr["references"].set_index(["subject", "muscle"])
    assert refs.loc[("S01", "biceps"), "max_in_modality"] == "C"
    assert refs.loc[("S01", "biceps"), "reference_mv"] == pytest.approx(0.8 * MEAN_ABS["biceps"] * 2.5, rel=2e-3)
    # the Fig. 11 profiles use the same reference: a 1.0 mV carrier sits at 1 / (0.8 x 2.5) = 0.5
    prof = fr["profiles"]
    sel = prof[(prof.subject == "S01") & (prof.modality == "T")]
    assert np.median(sel.biceps_norm) == pytest.approx(0.5, rel=0.01)


def _ranked_table(n_subjects: int, order: list[str]) -> pd.DataFrame:
    """Per-subject iEMG whose within-subject ranks follow ``order`` (lowest first) in every subject."""
    rows = []
    for s in range(n_subjects):
        for phase in ("flexion", "extension"):
            for muscle in ("biceps", "triceps"):
                for rank, m in enumerate(order, start=1):
                    rows.append({"subject": f"S{s:02d}", "modality": m, "phase": phase, "muscle": muscle,
                                 "iemg_s": rank + 0.01 * s})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("reverse", [False, True])
def test_posthoc_statistic_has_the_sign_of_the_mean_rank_difference(reverse):
    """Ranks 1..7 in table order (or reversed) in all 6 subjects: mean ranks are the ranks, and each
    pair's z = (Rbar_a - Rbar_b) / sqrt(7 x 8 / 36): positive for a later row modality a when the ranks
    rise along the table, negative when they fall."""
    order = list(MODALITIES)[::-1] if reverse else list(MODALITIES)
    long, omni = iemg_posthoc(_ranked_table(6, order))
    rank = {m: i for i, m in enumerate(order, start=1)}
    se = math.sqrt(7 * 8 / (6 * 6))
    assert len(long) == 4 * 21
    for r in long.itertuples():
        assert (r.mean_rank_a, r.mean_rank_b) == (rank[r.a], rank[r.b])
        assert r.statistic == pytest.approx((rank[r.a] - rank[r.b]) / se, rel=1e-12)
    assert (np.sign(long.statistic) == (-1.0 if reverse else 1.0)).all()
    # perfect agreement of the ranks: Friedman chi2 = n (k - 1) = 36, Kendall's W = 1
    assert len(omni) == 4 and np.allclose(omni.statistic, 36.0) and np.allclose(omni.kendall_w, 1.0)


def test_repetition_bounds_and_boundary_check_by_hand():
    """Segment tables written out by hand: repetition 1's first start is 40 and last stop 100; the
    label/reference check takes the largest |start| / |stop| difference over every pair with the
    same repetition and phase (here 0.25 s, the stop of repetition 1's extension), ignores segments
    the other table lacks, and a table with no match at all is a ValueError (recorded, not fatal)."""
    from pipeline.studies.elbow.analysis import _max_boundary_diff_s, _repetition_bounds

    seg = pd.DataFrame({"repetition": [1, 0, 1, 0], "phase": ["flexion", "flexion", "extension", "extension"],
                        "start_idx": [40, 0, 70, 20], "stop_idx": [70, 20, 100, 40],
                        "start_s": [4.0, 0.0, 7.0, 2.0], "stop_s": [7.0, 2.0, 10.0, 4.0]})
    ids, start, stop = _repetition_bounds(seg)
    assert ids.tolist() == [0, 1] and start.tolist() == [0, 40] and stop.tolist() == [40, 100]
    ref = pd.DataFrame({"repetition": [0, 1, 1, 5], "phase": ["flexion", "flexion", "extension", "flexion"],
                        "start_s": [0.1, 4.0, 6.9, 50.0], "stop_s": [2.0, 7.05, 10.25, 51.0]})
    assert _max_boundary_diff_s(seg, ref) == pytest.approx(0.25, abs=1e-12)
    with pytest.raises(ValueError):
        _max_boundary_diff_s(seg, ref.assign(repetition=[7, 8, 9, 10]))


def test_resample_segments_by_hand():
    """x[i] = 10 i: a segment [a, b) resampled to 4 points runs from x[a] to x[b - 1] in equal steps
    (segment [2, 5): 20, 26.67, 33.33, 40; [6, 12): 60, 76.67, 93.33, 110), one row per channel."""
    from pipeline.studies.elbow.analysis import _resample_segments

    x = 10.0 * np.arange(12)
    want = np.array([[20.0, 80 / 3, 100 / 3, 40.0], [60.0, 230 / 3, 280 / 3, 110.0]])
    got = _resample_segments(x, np.array([2, 6]), np.array([5, 12]), 4)
    assert got.shape == (2, 4)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    got2 = _resample_segments(np.vstack([x, -x]), np.array([2, 6]), np.array([5, 12]), 4)
    assert got2.shape == (2, 2, 4)
    np.testing.assert_allclose(got2, np.stack([want, -want]), rtol=1e-12)


def _tracking_session(subject: str, modality: str | None, err_flexion: float, err_extension: float,
                      delay_s: float = 0.0, condition: str | None = None) -> Session:
    """The EMG session with a reference 0.5 (1 - cos(2 pi (t - delay) / 8 s)) rad (minima at the
    repetition boundaries when delay = 0) and an angle off by a constant per labelled phase (rad)."""
    s = _modality_session(subject, modality, 1.0, 0.2)
    if modality is None:
        s.metadata["condition"] = condition
    ref = 0.5 * (1.0 - np.cos(2 * np.pi * (T - delay_s) / (2 * PHASE_S)))
    s.channels["elbow.reference_rad"] = ref
    s.channels["elbow.angle_rad"] = ref + np.where(s.labels["phase"] == "flexion", err_flexion, err_extension)
    return s


def test_rows_carry_the_tracking_rmse_per_phase_and_repetition_with_their_units():
    """Angle off by 0.01 rad in flexion and 0.03 rad in extension: RMSE 0.573 deg and 1.719 deg per
    phase, sqrt((0.01^2 + 0.03^2) / 2) rad = 1.281 deg over a repetition (equal halves); every row
    names its unit; the session-wide envelope maxima are repetition -1, phase "session"."""
    out = analyse_modality(_tracking_session("S01", "T", 0.01, 0.03)).frames
    rows = out["rows"]
    assert list(out["traces"].columns) == ["repetition", "phase", "point", "biceps_mv", "triceps_mv", "torque_n_m"]
    assert len(out["traces"]) == 2 * N_REP * 100  # ANALYSIS["profile_points_per_phase"] points per phase
    tr = rows[rows.metric == "tracking_rmse"].set_index(["repetition", "phase"]).value
    for r in range(N_REP):
        assert tr[(r, "flexion")] == pytest.approx(math.degrees(0.01), rel=1e-9)
        assert tr[(r, "extension")] == pytest.approx(math.degrees(0.03), rel=1e-9)
        assert tr[(r, "repetition")] == pytest.approx(math.degrees(math.sqrt(0.0005)), rel=1e-9)
    units = {"tracking_rmse": "deg", "iemg_raw_biceps": "mV s", "iemg_raw_triceps": "mV s",
             "envelope_max_biceps": "mV", "envelope_max_triceps": "mV"}
    assert rows.groupby("metric").unit.agg(set).to_dict() == {k: {v} for k, v in units.items()}
    session = rows[rows.metric.str.startswith("envelope_max_")]
    assert set(session.repetition) == {-1} and set(session.phase) == {"session"}
    assert list(rows.columns) == ["repetition", "phase", "metric", "value", "unit"]


def test_reference_segmentation_check_reports_its_boundary_difference():
    """Reference delayed 0.25 s: its minima at 0.25 s and 8.25 s (the next at 16.25 s is past the
    end) give one repetition (2 segments) whose boundaries lie 0.25 s after the labels'; without
    the delay they coincide (4 segments, 0 s)."""
    info = analyse_modality(_tracking_session("S01", "T", 0.0, 0.0, delay_s=0.25)).info
    assert (info["n_segments_labels"], info["n_segments_reference"]) == (4, 2)
    assert info["max_boundary_diff_s"] == pytest.approx(0.25, abs=1e-9)
    assert info["reference_segmentation_note"] == ""
    info = analyse_modality(_tracking_session("S01", "T", 0.0, 0.0)).info
    assert (info["n_segments_reference"], info["max_boundary_diff_s"]) == (4, 0.0)
    failed = analyse_modality(_modality_session("S01", "T", 1.0, 0.2)).info  # flat reference: no turning point
    assert failed["n_segments_reference"] == 0 and math.isnan(failed["max_boundary_diff_s"])
    assert failed["reference_segmentation_note"].startswith("reference segmentation failed")


def test_iemg_rows_keep_the_repetition_of_each_phase():
    """Labels starting in extension: extension of repetitions 0, 1 and flexion of repetitions 1, 2,
    so each phase's iEMG rows carry their own repetition numbers (not the other phase's)."""
    per = int(PHASE_S * FS)
    s = _modality_session("S01", "T", 1.0, 0.2)
    s.labels["repetition"] = np.repeat([0, 1, 1, 2], per)
    s.labels["phase"] = np.repeat(["extension", "flexion", "extension", "flexion"], per)
    rows = _rows(s)
    ie = rows[rows.metric == "iemg_raw_biceps"]
    assert sorted(ie[ie.phase == "flexion"].repetition) == [1, 2]
    assert sorted(ie[ie.phase == "extension"].repetition) == [0, 1]


def test_tracking_frames_and_references_of_modality_frames():
    """Two subjects given S02 first; S02's recording names its modality only as its condition.
    The tracking tables hold the hand-worked RMSEs (deg) of the rows test, whole repetitions as
    phase "whole"; the references are sorted by subject with the session maximum and the count."""
    outcomes = [_outcome(_tracking_session("S02", None, 0.02, 0.02, condition="C")),
                _outcome(_tracking_session("S01", "T", 0.01, 0.03)),
                _outcome(_tracking_session("S01", "P", 0.0, 0.04))]
    fr = modality_frames(outcomes)
    tr = fr["tracking"]
    assert list(tr.columns) == ["subject", "modality", "repetition", "rmse_deg"] and len(tr) == 3 * N_REP
    want = {("S01", "P"): math.degrees(math.sqrt(0.0008)), ("S01", "T"): math.degrees(math.sqrt(0.0005)),
            ("S02", "C"): math.degrees(0.02)}
    assert set(zip(tr.subject, tr.modality)) == set(want)
    np.testing.assert_allclose(tr.rmse_deg, [want[k] for k in zip(tr.subject, tr.modality)], rtol=1e-9)
    ph = fr["tracking_phases"]
    assert list(ph.columns) == ["subject", "modality", "repetition", "phase", "rmse_deg"]
    assert set(ph.phase) == {"whole", "flexion", "extension"} and len(ph) == 3 * 3 * N_REP
    sel = ph[(ph.subject == "S01") & (ph.modality == "P") & (ph.phase == "extension")]
    np.testing.assert_allclose(sel.rmse_deg, math.degrees(0.04), rtol=1e-9)
    assert list(fr["iemg"].columns) == ["subject", "modality", "repetition", "phase", "muscle", "iemg_s"]
    refs = fr["references"]
    assert list(refs.subject) == ["S01", "S01", "S02", "S02"]
    assert refs.n_recordings.tolist() == [2, 2, 1, 1]
    assert refs.session_max_mv.tolist() == pytest.approx(
        [MEAN_ABS["biceps"], 0.2 * MEAN_ABS["triceps"]] * 2, rel=2e-3)


def test_modality_frames_without_profiles_gives_the_same_other_tables():
    """``profiles=False`` (the seed agreement, the power populations) leaves out the phase profiles
    only: every other table equals the one built with them."""
    outcomes = [_outcome(_tracking_session("S02", None, 0.02, 0.02, condition="C")),
                _outcome(_tracking_session("S01", "T", 0.01, 0.03))]
    full, lean = modality_frames(outcomes), modality_frames(outcomes, profiles=False)
    assert "profiles" in full and len(full["profiles"]) > 0 and "profiles" not in lean
    assert sorted(lean) == sorted(k for k in full if k != "profiles")
    for name, frame in lean.items():
        pd.testing.assert_frame_equal(frame, full[name], check_exact=True)


def test_an_unknown_modality_code_is_an_error():
    from rehab_core.errors import StudyError

    with pytest.raises(StudyError, match="unknown modality"):
        modality_frames([_outcome(_modality_session("S01", "X", 1.0, 0.2))])


def test_iemg_posthoc_tests_each_phase_and_muscle_on_its_own_cell():
    """Each (phase, muscle) cell ranks the modalities in its own order (the table order, reversed,
    and two rotations): every cell's z = (Rbar_a - Rbar_b) / sqrt(7 x 8 / 36) from its own ranks, so
    a table that mixed cells (another phase's or muscle's values) would give other mean ranks."""
    mods = list(MODALITIES)
    orders = {("flexion", "biceps"): mods, ("flexion", "triceps"): mods[::-1],
              ("extension", "biceps"): mods[3:] + mods[:3], ("extension", "triceps"): mods[5:] + mods[:5]}
    rows = [{"subject": f"S{s:02d}", "modality": m, "phase": ph, "muscle": mu, "iemg_s": rank + 0.01 * s}
            for s in range(6) for (ph, mu), order in orders.items() for rank, m in enumerate(order, start=1)]
    long, omni = iemg_posthoc(pd.DataFrame(rows))
    se = math.sqrt(7 * 8 / (6 * 6))
    assert len(long) == 4 * 21
    for r in long.itertuples():
        rank = {m: i for i, m in enumerate(orders[(r.phase, r.muscle)], start=1)}
        assert (r.mean_rank_a, r.mean_rank_b) == (rank[r.a], rank[r.b])
        assert r.statistic == pytest.approx((rank[r.a] - rank[r.b]) / se, rel=1e-12)
    assert list(omni.columns) == ["phase", "muscle", "n", "statistic", "df", "p_value", "kendall_w"]
    assert set(zip(omni.phase, omni.muscle)) == set(orders)
    assert (omni.n == 6).all() and (omni.df == 6).all() and np.allclose(omni.statistic, 36.0)
    assert (omni.p_value < 1e-5).all()
