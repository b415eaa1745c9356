"""numba's Mersenne Twister (the generator behind `np.random` in compiled code), in an array the loop owns.

Why: the loop reseeds the generator at every episode, from (seed, episode), so that a resumed run draws what
the uninterrupted one drew. numba's `np.random.seed` runs MT19937's 624-step serial initialisation and the
first draw its full 624-word regeneration, about 2.5 us an episode, as long as a short episode's learning;
every `np.random.random()` also fetches the thread's generator through a call (about 15 ns a draw). Here
the same generator, word for word (tests/test_mt.py checks it against `np.random`):

- `seed_block` initialises the states of a block of BLOCK consecutive episodes at once (the serial
  recurrence of each is independent of the others', so they run side by side in vector lanes);
- the regeneration (the "twist") is done a whole generation at a time, in three loops without a modulo or a
  branch, which the compiler vectorises (about a word a cycle, where one word at a time took several); an
  episode's first generation is twisted straight from its seeded block row (`start`: no copy of the state);
- `random` is inlined where it is drawn and reads the state from `rng`, an array of STATE uint32: the 624
  words, the position of the next word to draw, and how many words of the current generation exist (N).
"""

from __future__ import annotations

import numpy as np
from numba import njit

N = 624  # words of state
STATE = N + 2  # rng: the words, then the next word's position (POS), then the words generated so far (FILLED)
POS, FILLED = N, N + 1
BLOCK = 8  # episodes seeded together (`seed_block`)
M = 397  # the twist reads word k + M (mod N)


@njit(cache=True)
def seed_block(block, seeds, count):
    """Rows b < count of `block` (BLOCK x N) become the state numba's `np.random.seed(seeds[b])` sets (Knuth's
    recurrence of MT19937's reference `init_genrand`), all rows advanced together."""
    x = np.zeros(BLOCK, np.int64)
    for b in range(count):
        x[b] = seeds[b] & 0xFFFFFFFF
        block[b, 0] = x[b]
    for i in range(1, N):
        for b in range(BLOCK):
            x[b] = (1812433253 * (x[b] ^ (x[b] >> 30)) + i) & 0xFFFFFFFF
        for b in range(count):
            block[b, i] = x[b]


@njit(cache=True, inline="always")
def _twisted(a, b, c):
    """MT19937's twist of one word, from the word (a), the next one (b) and the one M further on (c), as the
    reference implementation's loop finds them (branch-free: the matrix's row xored where y is odd)."""
    y = (np.int64(a) & 0x80000000) | (np.int64(b) & 0x7FFFFFFF)
    return np.int64(c) ^ (y >> 1) ^ ((y & 1) * 0x9908B0DF)


@njit(cache=True, inline="always")
def start(rng, block, b):
    """The generator as `np.random.seed` leaves it, from row b of a seeded block, with its first generation
    already twisted (`twist`, reading the seeded words from the block row, writing them into `rng`)."""
    for k in range(N - M):  # words k + 1 and k + M are the seeded ones
        rng[k] = _twisted(block[b, k], block[b, k + 1], block[b, k + M])
    for k in range(N - M, N - 1):  # word k + M - N is already twisted
        rng[k] = _twisted(block[b, k], block[b, k + 1], rng[k + M - N])
    rng[N - 1] = _twisted(block[b, N - 1], rng[0], rng[M - 1])
    rng[POS] = 0
    rng[FILLED] = N


@njit(cache=True)
def seed(rng, s):
    """`np.random.seed(s)` on `rng` (one state; the loop seeds blocks)."""
    block = np.zeros((BLOCK, N), np.uint32)
    seed_block(block, np.array([s], np.int64), 1)
    start(rng, block, 0)


@njit(cache=True)
def twist(rng):
    """The next generation, in place, as the reference implementation's loop makes it: word k reads words k + 1
    and k + M (mod N) as that loop finds them (k + M - N already twisted), split where the indices wrap. Called,
    not inlined: once in N / 2 draws, and inlined into every draw it would only make the loop longer to compile."""
    for k in range(N - M):
        rng[k] = _twisted(rng[k], rng[k + 1], rng[k + M])
    for k in range(N - M, N - 1):
        rng[k] = _twisted(rng[k], rng[k + 1], rng[k + M - N])
    rng[N - 1] = _twisted(rng[N - 1], rng[0], rng[M - 1])
    rng[POS] = 0
    rng[FILLED] = N


@njit(cache=True, inline="always")
def next_word(rng):
    """The next 32-bit output (tempered), as numba's `get_next_int32`."""
    if rng[POS] >= N:  # the generation is used up: the next one
        twist(rng)
    p = rng[POS]
    rng[POS] = p + 1
    y = np.int64(rng[p])
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y ^= y >> 18
    return y


@njit(cache=True, inline="always")
def random(rng):
    """A double in [0, 1) from two words, as numba's `np.random.random()`."""
    a = next_word(rng) >> 5
    b = next_word(rng) >> 6
    return (a * 67108864.0 + b) / 9007199254740992.0


@njit(cache=True)
def from_numpy():
    """A generator seeded from numba's `np.random` (for the learners' plain rules, which tests seed that way)."""
    rng = np.zeros(STATE, np.uint32)
    seed(rng, np.random.randint(0, 4294967295))
    return rng
