"""NumPy's standard normal draws (PCG64 + ziggurat) inside compiled code, one stream per robot.

Every simulated robot draws its slip from its own `np.random.default_rng(SeedSequence(seed))`,
so robot i of a batch is the lone robot with its seed. Asked from Python, the draws cost a call
per robot and block and a buffer to stream through (a third of a batch's time); here the
compiled internal steps draw them themselves, from each robot's PCG64 state held in an (N, 4)
array: the same numbers in the same order as the generator's `standard_normal` (a test pins it
over many seeds and draws, tails included), so the simulation does not move by a bit.

PCG64 is NumPy's: a 128-bit LCG (multiplier 0x2360ED051FC65DA44385DF649FCCF645), stepped before
each output, XSL-RR output (the two halves xor-ed, rotated right by the top six bits). The
normal is NumPy's `random_standard_normal` (Marsaglia and Tsang's ziggurat, 256 layers; the
tables are NumPy's, as numba ships them for its own Generator support).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from numba.np.random import _constants as zig

U64 = npt.NDArray[np.uint64]
STATE_HI, STATE_LO, INC_HI, INC_LO = range(4)
_MASK64 = (1 << 64) - 1
_MULT_HI = np.uint64(0x2360ED051FC65DA4)
_MULT_LO = np.uint64(0x4385DF649FCCF645)
_M32 = np.uint64(0xFFFFFFFF)
_KI = np.asarray(zig.ki_double, dtype=np.uint64)
_WI = np.asarray(zig.wi_double, dtype=np.float64)
_FI = np.asarray(zig.fi_double, dtype=np.float64)
_R = float(zig.ziggurat_nor_r)
_INV_R = float(zig.ziggurat_nor_inv_r)


def states(rngs: Sequence[np.random.Generator]) -> U64:
    """The PCG64 states of `rngs` as an (N, 4) array (state hi, lo; increment hi, lo)."""
    out = np.empty((len(rngs), 4), dtype=np.uint64)
    for i, rng in enumerate(rngs):
        state = rng.bit_generator.state
        if state["bit_generator"] != "PCG64":
            raise ValueError(f"rngs[{i}]: a PCG64 generator is needed, got {state['bit_generator']}")
        s, inc = state["state"]["state"], state["state"]["inc"]
        out[i] = (s >> 64, s & _MASK64, inc >> 64, inc & _MASK64)
    return out


def seeded(seeds: Sequence[int]) -> U64:
    """The PCG64 states of `default_rng(SeedSequence(seed))` for every seed, (N, 4), computed
    here rather than through N generator objects (8 µs each): SeedSequence's hash of the seed's
    32-bit words into a pool of four, four 64-bit words drawn from the pool, and PCG64's seeding
    from them (NumPy's algorithms, a test pins the states). Seeds of more than 128 bits, or not
    integers ≥ 0, go through NumPy itself (which also refuses the bad ones by their rule)."""
    words = np.zeros((len(seeds), 4), dtype=np.uint32)
    lengths = np.ones(len(seeds), dtype=np.int64)
    slow: list[int] = []
    for i, seed in enumerate(seeds):
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool) and 0 <= seed < 1 << 128:
            seed = int(seed)
            k = 0
            while seed >> (32 * k) and k < 4:
                words[i, k] = (seed >> (32 * k)) & 0xFFFFFFFF
                k += 1
            lengths[i] = max(k, 1)
        else:
            slow.append(i)
    out = np.empty((len(seeds), 4), dtype=np.uint64)
    _seed(words, lengths, out)
    if slow:
        out[slow] = states([np.random.default_rng(np.random.SeedSequence(seeds[i])) for i in slow])
    return out


def _hashmix(value: Any, const: Any) -> tuple[Any, Any]:
    value = (value ^ const) & _M32
    const = (const * np.uint64(0x931E8875)) & _M32
    value = (value * const) & _M32
    return value ^ (value >> np.uint64(16)), const


hashmix = numba.njit(inline="always")(_hashmix)


def _mix(x: Any, y: Any) -> Any:
    result = (np.uint64(0xCA01F9DD) * x - np.uint64(0x4973F715) * y) & _M32
    return result ^ (result >> np.uint64(16))


mix = numba.njit(inline="always")(_mix)


def _seed_rows(words: Any, lengths: Any, out: Any) -> None:
    """SeedSequence(entropy words).generate_state(4, uint64), then pcg64_set_seed, per row."""
    pool = np.empty(4, dtype=np.uint64)
    drawn = np.empty(8, dtype=np.uint64)
    for r in range(words.shape[0]):
        const = np.uint64(0x43B0D7E5)
        for i in range(4):  # mix_entropy, the entropy no longer than the pool
            value = np.uint64(words[r, i]) if i < lengths[r] else np.uint64(0)
            pool[i], const = hashmix(value, const)
        for i_src in range(4):
            for i_dst in range(4):
                if i_src != i_dst:
                    hashed, const = hashmix(pool[i_src], const)
                    pool[i_dst] = mix(pool[i_dst], hashed)
        const = np.uint64(0x8B51F9DD)
        for i in range(8):  # generate_state: 8 words of 32 bits from the pool, cycled
            value = (pool[i % 4] ^ const) & _M32
            const = (const * np.uint64(0x58F38DED)) & _M32
            value = (value * const) & _M32
            drawn[i] = value ^ (value >> np.uint64(16))
        seed_hi = drawn[0] | (drawn[1] << np.uint64(32))  # little-endian pairs → uint64
        seed_lo = drawn[2] | (drawn[3] << np.uint64(32))
        inc_hi = drawn[4] | (drawn[5] << np.uint64(32))
        inc_lo = drawn[6] | (drawn[7] << np.uint64(32))
        # pcg_setseq_128_srandom_r: state 0, inc = (initseq << 1) | 1, step, state += seed, step
        out[r, 2] = (inc_hi << np.uint64(1)) | (inc_lo >> np.uint64(63))
        out[r, 3] = (inc_lo << np.uint64(1)) | np.uint64(1)
        out[r, 0], out[r, 1] = np.uint64(0), np.uint64(0)
        next_uint64(out, r)
        lo = out[r, 1] + seed_lo
        out[r, 0] = out[r, 0] + seed_hi + (np.uint64(1) if lo < seed_lo else np.uint64(0))
        out[r, 1] = lo
        next_uint64(out, r)


_seed: Callable[[Any, Any, Any], None] = numba.njit(cache=True, nogil=True)(_seed_rows)


def _mulhi(a: Any, b: Any) -> Any:
    """The high 64 bits of the 128-bit product of two uint64."""
    a_lo, a_hi, b_lo, b_hi = a & _M32, a >> np.uint64(32), b & _M32, b >> np.uint64(32)
    lolo, hilo, lohi = a_lo * b_lo, a_hi * b_lo, a_lo * b_hi
    cross = (lolo >> np.uint64(32)) + (hilo & _M32) + lohi
    return a_hi * b_hi + (hilo >> np.uint64(32)) + (cross >> np.uint64(32))


mulhi = numba.njit(inline="always")(_mulhi)


def _next_uint64(state: Any, r: int) -> Any:
    """Step robot r's PCG64 (state = state · mult + inc mod 2¹²⁸), then its XSL-RR output."""
    hi, lo = state[r, 0], state[r, 1]
    new_lo = lo * _MULT_LO
    new_hi = mulhi(lo, _MULT_LO) + hi * _MULT_LO + lo * _MULT_HI
    lo = new_lo + state[r, 3]
    hi = new_hi + state[r, 2] + (np.uint64(1) if lo < new_lo else np.uint64(0))
    state[r, 0], state[r, 1] = hi, lo
    x = hi ^ lo
    rot = hi >> np.uint64(58)
    return (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63)))


next_uint64 = numba.njit(inline="always")(_next_uint64)


def _next_double(state: Any, r: int) -> Any:
    return float(np.int64(next_uint64(state, r) >> np.uint64(11))) * (1.0 / 9007199254740992.0)


next_double = numba.njit(inline="always")(_next_double)


def _standard_normal(state: Any, r: int) -> Any:
    """One draw of robot r's `Generator.standard_normal` (NumPy's `random_standard_normal`)."""
    while True:
        bits = next_uint64(state, r)
        idx = bits & np.uint64(0xFF)
        bits = bits >> np.uint64(8)
        rabs = (bits >> np.uint64(1)) & np.uint64(0x000FFFFFFFFFFFFF)
        x = float(np.int64(rabs)) * _WI[idx]  # rabs < 2⁵²: exact either way
        if bits & np.uint64(1):
            x = -x
        if rabs < _KI[idx]:
            return x  # 99.3 % of the draws
        if idx == 0:  # the tail beyond r
            while True:
                xx = -_INV_R * np.log1p(-next_double(state, r))
                yy = -np.log1p(-next_double(state, r))
                if yy + yy > xx * xx:
                    return -(_R + xx) if (rabs >> np.uint64(8)) & np.uint64(1) else _R + xx
        elif (_FI[idx - 1] - _FI[idx]) * next_double(state, r) + _FI[idx] < np.exp(-0.5 * x * x):
            return x


standard_normal: Callable[[Any, int], Any] = numba.njit(inline="always")(_standard_normal)


def _fill(state: Any, out: Any) -> None:
    """out[r, :] ← robot r's next draws, in order (for tests and Python callers)."""
    for r in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[r, j] = standard_normal(state, r)


fill: Callable[[Any, Any], None] = numba.njit(cache=True, nogil=True)(_fill)


def _fill_uniform(state: Any, out: Any) -> None:
    """out[r, :] ← robot r's next `Generator.uniform()` draws (0 + 1 · next_double)."""
    for r in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[r, j] = next_double(state, r)


fill_uniform: Callable[[Any, Any], None] = numba.njit(cache=True, nogil=True)(_fill_uniform)
