"""The elbow simulator's compiled noise filters give the same bytes as the numpy and scipy calls they replace."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter, sosfilt

from rehab_core.filters import butter_sos
from synth.elbow.noise_filters import first_order_lowpass, normal_from_standard, sosfilt_tail


@pytest.mark.parametrize("seed", range(6))
def test_first_order_lowpass_is_scipys_lfilter(seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(int(rng.integers(1, 50_000))) * 10.0 ** rng.uniform(-3, 3)
    beta = float(rng.uniform(1e-4, 0.95))
    gain = math.sqrt((2.0 - beta) / beta)
    expected = lfilter([beta], [1.0, beta - 1.0], x) * gain
    assert first_order_lowpass(x, beta, gain).tobytes() == expected.tobytes()


@pytest.mark.parametrize("design", [(4, [20.0, 450.0], "bandpass"), (2, 10.0, "lowpass"), (3, 40.0, "highpass"),
                                    (5, [5.0, 120.0], "bandstop"), (1, 7.0, "lowpass")])
def test_sosfilt_tail_is_scipys_sosfilt(design):
    """Cascades of 1 to 5 sections (four at a time, then one at a time), with and without a dropped start."""
    order, cutoff, kind = design
    sos = butter_sos(order, cutoff, kind, 1000.0)
    x = np.random.default_rng(order).standard_normal(30_000)
    for skip in (0, 2000):
        assert sosfilt_tail(sos, x, skip).tobytes() == sosfilt(sos, x)[skip:].tobytes()


@pytest.mark.parametrize("loc, scale", [(0.0, 0.02), (1.5, 3.0), (-2.0, 0.0)])
def test_normal_from_standard_is_generator_normal(loc, scale):
    expected = np.random.default_rng(11).normal(loc, scale, 10_001)
    got = normal_from_standard(np.random.default_rng(11).standard_normal(10_001), loc, scale)
    assert got.tobytes() == expected.tobytes()
