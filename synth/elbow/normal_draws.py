"""Standard normal draws of a numpy ``Generator``, the same numbers, made by numba's compiled ``Generator``.

``Generator.standard_normal`` from Python is about 10 ns a draw here; a modality block draws about
1.6 million normals. numba compiles ``Generator`` methods (numba >= 0.56, "Generator objects" in its
supported numpy features) with numpy's own algorithms on the generator's bit generator, so the draws
and the generator's state after them are numpy's, about three times faster. Before its first use in a
process :func:`standard_normal` compares itself with ``Generator.standard_normal`` on 200,000 draws
(the ziggurat's wedge and tail included); if they differ (another numpy or numba) it uses numpy's own
draws from then on, so the bytes of a recording never depend on which path ran.
"""

from __future__ import annotations

import numpy as np
from numba import config, njit


@njit(cache=True)
def _compiled_draws(rng, n):
    return rng.standard_normal(n)


_AGREES: bool | None = None


def _agrees_with_numpy() -> bool:
    """Whether the compiled draws equal this numpy's (200,000 draws and the state after them), checked once."""
    global _AGREES
    if _AGREES is None:
        ours, theirs = np.random.default_rng(20261222), np.random.default_rng(20261222)
        same = _compiled_draws(ours, 200_000).tobytes() == theirs.standard_normal(200_000).tobytes()
        _AGREES = same and ours.bit_generator.state == theirs.bit_generator.state
    return _AGREES


def standard_normal(rng: np.random.Generator, n: int) -> np.ndarray:
    """``rng.standard_normal(n)``: the same numbers and the same state after, faster.

    numpy's own draws with ``NUMBA_DISABLE_JIT`` or when the compiled draws differ from numpy's.
    """
    if config.DISABLE_JIT or not _agrees_with_numpy():
        return rng.standard_normal(n)
    return _compiled_draws(rng, int(n))
