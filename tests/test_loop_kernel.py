"""The compiled loop's ways of finding a state's values (`loop._team_row`: Team-Q's tables by slot, used in a call
long enough to pay for them, against the index and the table rows used in short calls) give the same numbers:
the same run in one call and in calls of a few episodes, table for table and metric for metric."""

from __future__ import annotations

import numpy as np
from helpers import EXAMPLES

from amarlc.experiments import run
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import Tables, _index_width, loop_inputs, metric_columns, run_chunk, width_of
from amarlc.marl.loop import _slot_tables, index_fill

GRID = EXAMPLES / "search-rescue" / "mission-map.req"


def _prefilled(inputs, width, fake, rows):
    """Team-Q's tables with `fake` rows already used (random values, keys above every state's: never met), `rows`
    rows in all, so that the table is large enough to be prefetched, and by slot in a long call, from the start."""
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


def test_slot_tables_are_placeholders_unless_asked_for_and_at_most_half_full():
    Q = np.zeros((100, 7))
    slots, T = _slot_tables(False, Q)
    assert slots.shape[0] == 1 and T.shape == (1, 1)
    slots, T = _slot_tables(True, Q)
    assert slots.shape[0] == 256 and T.shape == (256, 7) and (slots == -1).all()


def test_team_q_by_slot_gives_the_numbers_of_the_index():
    """The grid without masks: calls of 3,000 episodes (by slot, growing the tables on the way) against calls of 4
    (too short to pay for the slots: the index's path), learning and then greedy."""
    w = run.set_up(str(GRID), None, "none").world
    long_t, long_m = _train(w, 3000, 3000, 3000)
    assert long_t.Q.shape[0] > 46_000  # the tables grew: a call returned (and copied its slots back) to grow them
    short_t, short_m = _train(w, 3000, 4, 3000)
    assert np.array_equal(long_m, short_m)
    a, b = long_t.arrays(), short_t.arrays()
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k]), k
