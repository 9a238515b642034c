"""The compiled standard normal draws are numpy's: the same numbers and the same generator state after."""

from __future__ import annotations

import numpy as np
import pytest

from synth.elbow import normal_draws


@pytest.mark.parametrize("seed", [0, 1, 3999, 2 ** 40 + 7])
def test_same_draws_and_state_as_numpy(seed):
    """Millions of draws (so the wedge and tail paths are taken thousands of times), in pieces of any length."""
    ours, numpy_s = np.random.default_rng(seed), np.random.default_rng(seed)
    for n in (0, 1, 5, 1000, 1_500_000):
        assert normal_draws.standard_normal(ours, n).tobytes() == numpy_s.standard_normal(n).tobytes()
    assert ours.bit_generator.state == numpy_s.bit_generator.state
    assert ours.random(3).tobytes() == numpy_s.random(3).tobytes()
    assert ours.integers(0, 1000, 5).tolist() == numpy_s.integers(0, 1000, 5).tolist()


def test_after_a_half_used_word_the_state_and_buffer_carry_on():
    """A 32-bit draw leaves half a word buffered in the generator; the buffer survives the compiled draws."""
    ours, numpy_s = np.random.default_rng(5), np.random.default_rng(5)
    for g in (ours, numpy_s):
        g.integers(0, 10, dtype=np.int32)
    assert normal_draws.standard_normal(ours, 10_000).tobytes() == numpy_s.standard_normal(10_000).tobytes()
    assert ours.integers(0, 10 ** 6, 4, dtype=np.int32).tolist() == numpy_s.integers(0, 10 ** 6, 4, dtype=np.int32).tolist()


def test_other_bit_generators_draw_numpys_numbers_too():
    ours, numpy_s = np.random.Generator(np.random.MT19937(4)), np.random.Generator(np.random.MT19937(4))
    assert normal_draws.standard_normal(ours, 1000).tobytes() == numpy_s.standard_normal(1000).tobytes()
