"""Running the compiled loop from Python: what it reads, built from a `World`, and the learner's tables,
grown as states are met.

`loop_inputs` turns a world (and a TrainConfig) into the loop's argument groups (`interface.py`);
`Tables` holds a learner's tables and their state index; `run_chunk` runs episodes, enlarging the
tables when the loop stops for room. Everything about runs (seeds, checkpoints, files) is the
experiments package's (`amarlc.experiments.run`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from amarlc.marl.config import TrainConfig
from amarlc.marl.interface import (
    ALGORITHMS,
    MASK_NONE,
    MASK_STRICT,
    METRICS,
    Keys,
    Learner,
    MaskArrays,
    Schedule,
    Watch,
    WorldArrays,
    quiet_watch,
)
from amarlc.marl.world import World, WorldError, with_policy_flags


def state_keys(w: World, algo: str) -> Keys:
    """The learners' state keys, or a WorldError when they would not fit in 62 bits."""
    N = int(w.node_count.max())
    vstride = np.zeros(len(w.locations), np.int64)
    s = 1
    for l, need in enumerate(w.need):
        if need > 0:
            vstride[l] = s
            s *= int(need) + 1
    fstride = s
    P = s * (1 << len(w.flag_names))
    bstride = np.zeros(w.route_target.shape, np.int64)
    if w.mask_mode == MASK_STRICT:
        M = int(w.comp_states.max())
    elif w.mask_mode != MASK_NONE:
        M = 1
        for i in range(w.n_agents):
            m = 1
            for j in range(w.budget.shape[1]):
                if w.budget[i, j] > 0:
                    bstride[i, j] = m
                    m *= int(w.budget[i, j]) + 1
            M = max(M, m)
    else:
        M = 1
    size = P * (2 * N * M) ** w.n_agents if algo == "teamq" else N * P * M * w.n_agents
    if size >= 2 ** 62:
        raise WorldError(f"the learners' state space is too large for the runner's keys ({math.log2(size):.0f} bits)")
    return Keys(N, P, M, vstride, fstride, bstride)


def world_arrays(w: World, policy_flags: bool = False) -> WorldArrays:
    """The world's tables (World's fields of the same names), the index of its risk and `must_move`;
    `policy_flags`: episodes complete only once the flags the masks' policy goes for are collected too."""
    fixed = {"risk_q": w.quantities.index("risk") if "risk" in w.quantities else -1, "must_move": bool(w.must_move)}
    if policy_flags:
        fixed["cond_ops"], fixed["atoms"] = with_policy_flags(w)
    return WorldArrays(**{f: fixed[f] if f in fixed else getattr(w, f) for f in WorldArrays._fields})


def mask_arrays(w: World) -> MaskArrays:
    """The world's masks in the loop's dtypes (a world without masks has placeholders of the right shape)."""
    n = w.n_agents
    per_agent = np.zeros(n, np.int64)
    return MaskArrays(
        w.mask_mode,
        w.comp_of.astype(np.int64) if len(w.comp_of) else per_agent,
        w.col_of.astype(np.int64) if len(w.col_of) else per_agent,
        w.comp_initial.astype(np.int64),
        w.allowed.astype(np.int8),
        w.nxt.astype(np.int64),
        w.budget.astype(np.int64) if w.budget.shape == w.route_target.shape else np.zeros_like(w.route_target),
        w.live.astype(np.int64) if len(w.live) == n else per_agent)


def schedule(config: TrainConfig) -> Schedule:
    """The hyperparameters the loop reads, in its types."""
    counts = ("episodes", "max_steps")
    return Schedule(**{f: (int if f in counts else float)(getattr(config, f)) for f in Schedule._fields})


@dataclass(frozen=True)
class LoopInputs:
    """Everything the loop reads besides the learner's tables, built once per seed."""

    world: WorldArrays
    masks: MaskArrays
    keys: Keys
    schedule: Schedule
    watch: Watch


def loop_inputs(w: World, algo: str, config: TrainConfig, watch: Watch | None = None) -> LoopInputs:
    if watch is None:
        watch = quiet_watch(w.n_agents, w.succ.shape[1], w.route_target.shape[1])
    return LoopInputs(world_arrays(w, bool(config.policy_flags)), mask_arrays(w), state_keys(w, algo),
                      schedule(config), watch)


def _index_width(keys: int) -> int:
    """A power of two at least twice `keys` (the state index is at most half full)."""
    return 1 << max(4, int(2 * keys - 1).bit_length())


def _by_row(rows: np.ndarray) -> np.ndarray:
    """The keys' order by their rows, `np.argsort(rows, kind="stable")`: where the rows are 0..n-1 (a row a key, as
    the loop makes them), the inverse permutation, in one pass instead of a sort."""
    n = len(rows)
    if n and 0 <= int(rows.min()) and int(rows.max()) < n:
        seen = np.zeros(n, np.bool_)
        seen[rows] = True
        if seen.all():
            order = np.empty(n, np.int64)
            order[rows] = np.arange(n)
            return order
    return np.argsort(rows, kind="stable")


class StateIndex:
    """The tables' state index as a mapping (state key -> row) for Python: the compiled loop reads and extends the
    same arrays (`Tables.index`, `Tables.used[1]`)."""

    def __init__(self, tables: "Tables"):
        self._t = tables

    def __len__(self) -> int:
        return int(self._t.used[1])

    def __contains__(self, key) -> bool:
        return self.get(key) is not None

    def get(self, key, default=None):
        from amarlc.marl.loop import index_find

        row = int(index_find(self._t.index, np.int64(key)))
        return default if row < 0 else row

    def __getitem__(self, key) -> int:
        row = self.get(key)
        if row is None:
            raise KeyError(key)
        return row

    def __setitem__(self, key, row) -> None:
        from amarlc.marl.loop import index_put

        t = self._t
        if 2 * (int(t.used[1]) + 1) > t.index.shape[0]:
            t.reindex(_index_width(int(t.used[1]) + 1))
        if index_put(t.index, np.int64(key), np.int64(row)):
            t.used[1] += 1

    def items(self) -> list[tuple[int, int]]:
        idx = self._t.index
        full = idx[:, 0] >= 0
        return list(zip(idx[full, 0].tolist(), idx[full, 1].tolist()))

    def keys(self) -> list[int]:
        return [k for k, _ in self.items()]

    def __iter__(self):
        return iter(self.keys())


class Tables:
    """A learner's tables, grown as states are met (rows are states, columns actions), and their state index."""

    def __init__(self, algo: str, width: int, rows: int = 4096):
        self.algo = algo
        self.width = width
        self.Q = np.zeros((rows, width))
        wolf = algo == "wolf"
        self.pi = np.zeros((rows, width) if wolf else (1, 1))
        self.avg = np.zeros((rows, width) if wolf else (1, 1))
        self.count = np.zeros(rows if wolf else 1)
        self.index = np.full((_index_width(rows), 2), -1, np.int64)  # state key -> row (loop.index_slot)
        self.used = np.zeros(2, np.int64)  # rows used, keys in the index
        self.copied = 0  # rows 0..copied-1 hold values partial policy reuse copied (experiments/reuse.py)

    @property
    def keys(self) -> StateIndex:
        return StateIndex(self)

    def reindex(self, width: int) -> None:
        """The state index rebuilt `width` wide (rows keep their numbers: the tables do not change)."""
        from amarlc.marl.loop import index_fill

        full = self.index[:, 0] >= 0
        index = np.full((width, 2), -1, np.int64)
        index_fill(index, self.index[full, 0].copy(), self.index[full, 1].copy())
        self.index = index

    def grow(self) -> None:
        def bigger(a):  # twice as many rows, the new ones zero (np.zeros: pages the system zeroes when first used)
            out = np.zeros((2 * len(a), *a.shape[1:]), a.dtype)
            out[:len(a)] = a
            return out

        self.Q = bigger(self.Q)
        if self.algo == "wolf":
            self.pi, self.avg, self.count = bigger(self.pi), bigger(self.avg), bigger(self.count)
        self.reindex(max(_index_width(len(self.Q)), _index_width(2 * int(self.used[1]))))

    def learner(self, learn: bool) -> Learner:
        return Learner(ALGORITHMS[self.algo], self.Q, self.pi, self.avg, self.count, self.index, self.used, learn,
                       self.copied)

    def arrays(self) -> dict[str, np.ndarray]:
        u = int(self.used[0])
        full = self.index[:, 0] >= 0
        keys, rows = self.index[full, 0], self.index[full, 1]
        order = _by_row(rows)
        out = {"Q": self.Q[:u], "state_key": keys[order], "row": rows[order]}
        if self.algo == "wolf":
            out.update(pi=self.pi[:u], average_pi=self.avg[:u], visits=self.count[:u])
        if self.copied:
            out["copied_rows"] = np.array(self.copied)
        return out

    @classmethod
    def from_arrays(cls, algo: str, a) -> "Tables":
        from amarlc.marl.loop import index_fill

        Q = np.asarray(a["Q"])
        t = cls(algo, Q.shape[1], max(4096, 2 * len(Q)))
        u = len(Q)
        t.Q[:u] = Q
        if algo == "wolf":
            t.pi[:u], t.avg[:u], t.count[:u] = a["pi"], a["average_pi"], a["visits"]
        t.copied = int(a["copied_rows"]) if "copied_rows" in getattr(a, "files", a) else 0
        keys, rows = np.asarray(a["state_key"], np.int64), np.asarray(a["row"], np.int64)
        t.index = np.full((max(t.index.shape[0], _index_width(len(keys))), 2), -1, np.int64)
        index_fill(t.index, keys, rows)
        t.used[0], t.used[1] = u, len(keys)
        return t


def width_of(w: World, algo: str) -> int:
    return w.n_actions ** w.n_agents if algo == "teamq" else w.n_actions


def metric_columns(w: World) -> list[str]:
    return list(METRICS) + [f"battery_{a}" for a in w.agents]


def run_chunk(inputs: LoopInputs, t: Tables, seed: int, e0: int, e1: int, learn: bool, metrics: np.ndarray,
              trace: np.ndarray | None = None) -> int:
    """Episodes e0..e1-1 into metrics (rows 0..), growing the tables when needed; `trace`
    (max_steps + 1 rows, one column per agent) receives episode e0's nodes, step by step. Returns the
    first episode not run: e1, or the episode after one in which an alarm stopped the run (`Watch.stop`)."""
    from amarlc.marl.loop import run_episodes

    no_trace = np.zeros((1, len(inputs.world.start)), np.int64)
    raised = inputs.watch.raised
    e = e0
    while e < e1:
        before = int((raised >= 0).sum())
        done = run_episodes(inputs.world, inputs.masks, inputs.keys, t.learner(learn), inputs.schedule,
                            inputs.watch, seed, e, e1, metrics[e - e0:],
                            trace if trace is not None and e == e0 else no_trace)
        if inputs.watch.stop and int((raised >= 0).sum()) > before:
            return done
        if done < e1:
            t.grow()
        e = done
    return e1


def allowed_at(w: World, masks: MaskArrays, i: int, u: int, mstate: np.ndarray, remaining: np.ndarray | None = None,
               veto: np.ndarray | None = None) -> np.ndarray:
    """The actions agent i may take at node u with the masks in states `mstate` (per component) and budgets
    `remaining` (default: the full budgets), as the loop computes them (`loop.allowed_actions`)."""
    from amarlc.marl.loop import allowed_actions

    out = np.zeros(w.n_actions, np.int8)
    allowed_actions(i, u, w.succ, w.gate, masks.mode, masks.allowed, masks.comp_of, masks.col_of, mstate,
                    masks.budget.copy() if remaining is None else remaining, masks.live, w.route_source,
                    w.route_target, bool(w.must_move), len(w.locations),
                    np.zeros(w.route_target.shape, np.int8) if veto is None else veto, out)
    return out
