"""The loop's own Mersenne Twister (`amarlc.marl.mt`) draws what numba's `np.random` draws after the same seed,
number for number: the runner's results stay byte for byte what they were with `np.random.seed` per episode."""

import numpy as np
from numba import njit

from amarlc.marl import mt
from amarlc.marl.loop import episode_seed


@njit(cache=True)
def _numba_draws(s, n):
    np.random.seed(s)
    out = np.zeros(n)
    for k in range(n):
        out[k] = np.random.random()
    return out


@njit(cache=True)
def _block_draws(seeds, count, n):
    block = np.zeros((mt.BLOCK, mt.N), np.uint32)
    rng = np.zeros(mt.STATE, np.uint32)
    mt.seed_block(block, seeds, count)
    out = np.zeros((count, n))
    for b in range(count):
        mt.start(rng, block, b)
        for k in range(n):
            out[b, k] = mt.random(rng)
    return out


def test_block_seeding_draws_numbas_numbers():
    # seeds as the loop makes them, and the edges of a 32-bit seed; 2,000 draws cross three regenerations
    seeds = np.array([episode_seed(s, e) for s, e in ((0, 0), (0, 1), (7, 11_999), (123, 5))] + [0, 1, 2 ** 31,
                     4294967294], np.int64)
    for count in (mt.BLOCK, 3, 1):  # a full block and the partial one a chunk can end with
        got = _block_draws(seeds[:count].copy(), count, 2000)
        for b in range(count):
            assert np.array_equal(got[b], _numba_draws(int(seeds[b]), 2000)), (count, b, int(seeds[b]))


def test_seed_matches_np_random_seed():
    rng = np.zeros(mt.STATE, np.uint32)
    mt.seed(rng, 4242)
    mine = np.array([_draw(rng) for _ in range(700)])
    assert np.array_equal(mine, _numba_draws(4242, 700))


@njit(cache=True)
def _draw(rng):
    return mt.random(rng)
