"""numba's Mersenne Twister (the generator behind `np.random` in compiled code), in an array the loop owns.

Why: the loop reseeds the generator at every episode, from (seed, episode), so that a resumed run draws what
the uninterrupted one drew. numba's `np.random.seed` runs MT19937's 624-step serial initialisation and the
first draw its full 624-word regeneration, about 2.5 us an episode, as long as a short episode's learning;
every `np.random.random()` also fetches the thread's generator through a call (about 15 ns a draw). Here
the same generator, word for word (tests/test_mt.py checks it against `np.random`):

- `seed_block` initialises the states of a block of BLOCK consecutive episodes at once (the serial
  recurrence of each is independent of the others', so they run side by side in vector lanes);
- the regeneration (the "twist") is done lazily, WORDS words at a time as they are drawn, in the order and
  in place as the reference implementation does it all at once, so an episode pays for the words it uses;
- `random` is inlined where it is drawn and reads the state from `rng`, an array of STATE uint32: the 624
  words, the position of the next word to draw, and how many words of the current generation exist.
"""

from __future__ import annotations

import numpy as np
from numba import njit

N = 624  # words of state
STATE = N + 2  # rng: the words, then the next word's position (POS), then the words generated so far (FILLED)
POS, FILLED = N, N + 1
BLOCK = 8  # episodes seeded together (`seed_block`)
WORDS = 16  # words regenerated at a time (divides N)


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
def start(rng, block, b):
    """The generator as `np.random.seed` leaves it, from row b of a seeded block: the next draw regenerates."""
    for i in range(N):
        rng[i] = block[b, i]
    rng[POS] = 0
    rng[FILLED] = 0


@njit(cache=True)
def seed(rng, s):
    """`np.random.seed(s)` on `rng` (one state; the loop seeds blocks)."""
    block = np.zeros((BLOCK, N), np.uint32)
    seed_block(block, np.array([s], np.int64), 1)
    start(rng, block, 0)


@njit(cache=True, inline="always")
def regenerate(rng):
    """The next WORDS words of the twist, in place, after the previous ones (a new generation after the last);
    word k reads words k + 1 and k + 397 (mod N) as the reference implementation's loop finds them."""
    f = rng[FILLED]
    if f >= N:  # the generation is used up: the next one starts
        f = 0
        rng[POS] = 0
    for k in range(f, f + WORDS):
        k1 = k + 1 if k + 1 < N else 0
        km = k + 397 if k + 397 < N else k + 397 - N
        y = (np.int64(rng[k]) & 0x80000000) | (np.int64(rng[k1]) & 0x7FFFFFFF)
        v = np.int64(rng[km]) ^ (y >> 1)
        if y & 1:
            v ^= 0x9908B0DF
        rng[k] = v
    rng[FILLED] = f + WORDS


@njit(cache=True, inline="always")
def next_word(rng):
    """The next 32-bit output (tempered), as numba's `get_next_int32`."""
    if rng[POS] >= rng[FILLED]:
        regenerate(rng)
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
