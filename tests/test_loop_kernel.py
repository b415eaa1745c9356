"""The compiled loop's ways of finding a state's row (`loop._compact_index`: Team-Q's compact index, used in a call
long enough to pay for building it, against the index itself, used in short calls) give the same numbers: the
same run in one call and in calls of a few episodes, table for table and metric for metric."""

from __future__ import annotations

import numpy as np
from helpers import EXAMPLES

from amarlc.experiments import run
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import Tables, _index_width, loop_inputs, metric_columns, run_chunk, width_of
from amarlc.marl.loop import _compact_index, index_fill

GRID = EXAMPLES / "search-rescue" / "mission-map.req"


def _prefilled(inputs, width, fake, rows):
    """Team-Q's tables with `fake` rows already used (random values, keys above every state's: never met), `rows`
    rows in all, so that the table is large enough to be prefetched, and a long call to use the compact index, from
    the start."""
    k = inputs.keys
    t = Tables("teamq", width, rows)
    t.Q[:fake] = np.random.default_rng(5).random((fake, width))
    keys = k.P * (2 * k.N * k.M) ** len(inputs.world.start) + np.arange(fake, dtype=np.int64)
    t.index = np.full((_index_width(rows), 2), -1, np.int64)
    index_fill(t.index, keys, np.arange(fake, dtype=np.int64))
    t.used[0], t.used[1] = fake, fake
    return t


def _train(w, episodes, chunk, evaluate):
    """Team-Q: episodes 0..episodes-1 of seed 3 in calls of `chunk` episodes, then `evaluate` greedy episodes (in
    calls of `chunk` too), from tables of 45,000 rows (`_prefilled`; 8 MB and more: `_prefetch_rows`'s)."""
    inputs = loop_inputs(w, "teamq", TrainConfig(episodes=episodes))
    width = width_of(w, "teamq")
    t = _prefilled(inputs, width, 45_000, 46_000)
    assert t.used[0] * width >= 1 << 20
    m = np.zeros((episodes + evaluate, len(metric_columns(w))))
    for e in range(0, episodes, chunk):
        run_chunk(inputs, t, 3, e, min(episodes, e + chunk), True, m[e:])
    for e in range(0, evaluate, chunk):
        run_chunk(inputs, t, 9, e, min(evaluate, e + chunk), False, m[episodes + e:])
    return t, m


def test_the_compact_index_holds_the_index_and_room_for_every_row_at_most_half_full():
    index = np.full((64, 2), -1, np.int64)
    keys = np.array([5, 70, 1 << 20, 3], np.int64)
    index_fill(index, keys, np.arange(4, dtype=np.int64))
    used = np.array([4, 4], np.int64)
    assert _compact_index(False, index, used, 10).shape == (1, 2)
    compact = _compact_index(True, index, used, 40)  # room for 36 more keys: 40 at most half full
    assert compact.dtype == np.int32 and compact.shape == (128, 2)
    full = compact[:, 0] >= 0
    assert sorted(zip(compact[full, 0].tolist(), compact[full, 1].tolist())) == [(3, 3), (5, 0), (70, 1), (1 << 20, 2)]


def test_team_q_with_the_compact_index_gives_the_numbers_of_the_index():
    """The grid without masks: calls of 3,000 episodes (the compact index, growing the tables on the way) against
    calls of 4 (too short to pay for building it: the index's path), learning and then greedy."""
    w = run.set_up(str(GRID), None, "none").world
    long_t, long_m = _train(w, 3000, 3000, 3000)
    assert long_t.Q.shape[0] > 46_000  # the tables grew: a call returned to grow them, the next built its own
    short_t, short_m = _train(w, 3000, 4, 3000)
    assert np.array_equal(long_m, short_m)
    a, b = long_t.arrays(), short_t.arrays()
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
