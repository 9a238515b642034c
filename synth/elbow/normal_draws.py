"""Standard normal draws of a numpy ``Generator(PCG64)``, the same numbers, made in one compiled loop.

``Generator.standard_normal`` calls its bit generator through a function pointer for every 64-bit
word and the ziggurat through another; a modality block draws about 1.6 million normals that way.
:func:`standard_normal` makes the same draws from the same state: PCG64's step (128-bit LCG,
XSL-RR output, numpy's ``pcg64.h``) and numpy's ziggurat (``random_standard_normal`` in
``distributions.c``, with its tables, :mod:`synth.elbow.ziggurat_tables`, and its tail and wedge
tests through libm's ``log1p`` and ``exp``, as numpy calls them), then writes the advanced state back
into the generator, so that every later draw is the one numpy would have made. Before its first use
in a process it compares itself with ``Generator.standard_normal`` on 200,000 draws (slow paths
included); if they differ (another numpy) it uses numpy's own draws from then on.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import config, njit, types
from numba.extending import intrinsic

from synth.elbow.ziggurat_tables import FI, KI, WI

#: PCG64's 128-bit multiplier (``PCG_DEFAULT_MULTIPLIER_128``), high and low words.
_MUL_HI = 2549297995355413924
_MUL_LO = 4865540595714422341
#: numpy's ziggurat constants: the base layer's edge and its inverse.
_NOR_R = 3.6541528853610087963519472518
_NOR_INV_R = 0.27366123732975827203338247596
_MASK64 = (1 << 64) - 1


@intrinsic
def _mulhi_u64(typingctx, a, b):
    """High 64 bits of the 128-bit product of two uint64 (one ``mul`` instruction)."""
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i128 = ir.IntType(128)
        prod = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        return builder.trunc(builder.lshr(prod, ir.Constant(i128, 64)), ir.IntType(64))
    return sig, codegen


@njit(cache=True, error_model="numpy")
def _next64(state):
    """PCG64's next word: ``state = state * M + inc`` (mod 2**128), output ``rotr(hi ^ lo, hi >> 58)``."""
    hi, lo = state[0], state[1]
    m_hi, m_lo = np.uint64(_MUL_HI), np.uint64(_MUL_LO)
    prod_lo = lo * m_lo
    new_hi = _mulhi_u64(lo, m_lo) + lo * m_hi + hi * m_lo
    new_lo = prod_lo + state[3]
    new_hi += state[2] + (np.uint64(1) if new_lo < prod_lo else np.uint64(0))
    state[0], state[1] = new_hi, new_lo
    x = new_hi ^ new_lo
    rot = new_hi >> np.uint64(58)
    return (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63)))


@njit(cache=True, error_model="numpy")
def _next_double(state):
    """numpy's ``pcg64_next_double``: the top 53 bits of the next word over 2**53."""
    return float(_next64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, error_model="numpy")
def _fill_standard_normal(state, out, ki, wi, fi):
    """``out[:] = `` numpy's ``random_standard_normal`` draw by draw; ``state`` = [hi, lo, inc_hi, inc_lo], advanced."""
    mask52 = np.uint64(0x000fffffffffffff)
    for i in range(out.size):
        while True:
            r = _next64(state)
            idx = np.int64(r & np.uint64(0xff))
            r >>= np.uint64(8)
            rabs = (r >> np.uint64(1)) & mask52
            x = float(rabs) * wi[idx]
            if r & np.uint64(1):
                x = -x
            if rabs < ki[idx]:
                break
            if idx == 0:
                while True:
                    xx = -_NOR_INV_R * math.log1p(-_next_double(state))
                    yy = -math.log1p(-_next_double(state))
                    if yy + yy > xx * xx:
                        break
                x = -(_NOR_R + xx) if (rabs >> np.uint64(8)) & np.uint64(1) else _NOR_R + xx
                break
            if (fi[idx - 1] - fi[idx]) * _next_double(state) + fi[idx] < math.exp(-0.5 * x * x):
                break
        out[i] = x
    return out


def _compiled_draws(rng: np.random.Generator, n: int) -> np.ndarray:
    st = rng.bit_generator.state
    s, inc = int(st["state"]["state"]), int(st["state"]["inc"])
    state = np.array([s >> 64, s & _MASK64, inc >> 64, inc & _MASK64], dtype=np.uint64)
    out = _fill_standard_normal(state, np.empty(int(n)), KI, WI, FI)
    st["state"]["state"] = (int(state[0]) << 64) | int(state[1])
    rng.bit_generator.state = st
    return out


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
    """``rng.standard_normal(n)``: the same numbers and the same state after, faster for a PCG64 generator.

    numpy's own draws for other bit generators, and with ``NUMBA_DISABLE_JIT`` (the 128-bit product is an
    LLVM intrinsic, which pure Python has not got).
    """
    if config.DISABLE_JIT or type(rng) is not np.random.Generator or type(rng.bit_generator) is not np.random.PCG64 or not _agrees_with_numpy():
        return rng.standard_normal(n)
    return _compiled_draws(rng, n)
