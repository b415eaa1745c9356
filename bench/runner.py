"""Agent-steps per second of amarlc's compiled runner against a plain-Python loop of the same learner.

    python bench/runner.py [--episodes 300] [--mission M ...]   (default: map B and the grid)

Both run independent Q-learning without masks on the same world (the mission's graph or grid
world as `amarlc.marl.world` builds it), with the same rewards, schedules and hyperparameters.
The reference is the straightforward implementation: a Python loop per step, a numpy row per
state in a dict for the Q-table, `random` for exploration. The runner's figure is measured
after its compilation (which numba caches on disk), and the compile time is printed apart.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from amarlc.experiments import run  # noqa: E402
from amarlc.ir.cond_program import (  # noqa: E402
    AT_COUNT_AT,
    AT_COUNT_DAMAGED,
    AT_FLAGS,
    AT_TRUE,
    AT_VISITED,
    CMP_AT_LEAST,
    CMP_AT_MOST,
    OP_AND,
    OP_ATOM,
    OP_NOT,
)
from amarlc.marl.config import TrainConfig  # noqa: E402
from amarlc.marl.episodes import Tables, loop_inputs, metric_columns, run_chunk, width_of  # noqa: E402


def reference_iql(w, config: TrainConfig, episodes: int, seed: int) -> tuple[int, list[float]]:
    """Plain Python: returns (agent-steps, battery left per episode)."""
    rng = random.Random(seed)
    n, K = w.n_agents, w.n_actions
    Q: dict[tuple, np.ndarray] = {}
    steps_total, batteries = 0, []

    def row(state):
        if state not in Q:
            Q[state] = np.zeros(K)
        return Q[state]

    def legal(i, u):
        moves = [k for k in range(K) if w.succ[i, u, k] >= 0]
        if w.must_move and len(moves) > 1:
            moves.remove(0)  # agents must move: no staying where a move is possible
        return moves

    for e in range(episodes):
        eps = config.epsilon_end + (config.epsilon_start - config.epsilon_end) * max(
            0.0, 1 - e / max(1.0, config.epsilon_fraction * config.episodes))
        node = [int(x) for x in w.start]
        active = [True] * n
        left = [config.battery] * n
        visits = [0] * len(w.locations)
        last = [0] * len(w.locations)
        collected = 0
        totals = np.zeros(len(w.quantities))

        def state(i):
            prog = tuple(min(v, int(need)) for v, need in zip(visits, w.need)) + (collected,)
            return (i, node[i], prog)

        states = [state(i) for i in range(n)]
        for t in range(config.max_steps):
            acts = [0] * n
            acted = list(active)
            rewards = [0.0] * n
            for i in range(n):
                if not active[i]:
                    continue
                options = legal(i, node[i])
                if rng.random() < eps:
                    acts[i] = rng.choice(options)
                else:
                    q = row(states[i])
                    best = max(q[k] for k in options)
                    acts[i] = rng.choice([k for k in options if q[k] == best])
            for i in range(n):
                if not acted[i]:
                    continue
                u, k = node[i], acts[i]
                v = int(w.succ[i, u, k])
                steps_total += 1
                used = config.idle_battery if (v == u and k == 0) else float(w.battery[i, u, k])
                left[i] -= used
                node[i] = v
                j = int(w.arrive[i, u, k])
                if j > 0:
                    loc = int(w.route_target[i, j])
                    before = visits[loc]
                    visits[loc] += 1
                    if w.need[loc] > 0 and before < w.need[loc]:
                        rewards[i] += (t + 1 - last[loc]) / (before + 1)
                    last[loc] = t + 1
                    totals += w.route_quantity[i, j]
                fresh = int(w.node_flags[i, v]) & ~collected
                if fresh:
                    collected |= fresh
                    rewards[i] += config.flag_reward * bin(fresh).count("1")
                if left[i] <= 1e-9 and used > 0:
                    left[i] = 0.0
                    active[i] = False
            complete = condition_holds(w, visits, collected, node)
            finished = complete or not any(active)
            for i in range(n):
                if not acted[i]:
                    continue
                if complete:
                    rewards[i] += config.complete_reward
                s2 = state(i)
                target = rewards[i]
                if not (finished or not active[i]):
                    q2 = row(s2)
                    target += config.gamma * max(q2[k] for k in legal(i, node[i]))
                q = row(states[i])
                q[acts[i]] += config.alpha * (target - q[acts[i]])
                states[i] = s2
            if finished:
                break
        batteries.append(sum(left))
    return steps_total, batteries


def condition_holds(w, visits, collected, node) -> bool:
    """The mission's completion condition, read from the world's postfix program in Python."""
    stack: list[bool] = []
    for op, arg in w.cond_ops:
        if op == OP_ATOM:
            kind, a, b, cmp, n = (int(x) for x in w.atoms[arg])
            if kind == AT_VISITED:
                stack.append(visits[a] >= n)
            elif kind == AT_FLAGS:
                stack.append(bin(collected & a).count("1") >= n)
            elif kind in (AT_COUNT_AT, AT_COUNT_DAMAGED):
                count = sum(1 for i in range(w.n_agents) if (a >> i) & 1 and (b >> int(w.node_loc[i, node[i]])) & 1) \
                    if kind == AT_COUNT_AT else 0
                stack.append(count >= n if cmp == CMP_AT_LEAST else count <= n if cmp == CMP_AT_MOST else count == n)
            else:
                stack.append(kind == AT_TRUE)
        elif op == OP_NOT:
            stack.append(not stack.pop())
        else:
            args = [stack.pop() for _ in range(arg)]
            stack.append(all(args) if op == OP_AND else any(args))
    return stack[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission", action="append")
    ap.add_argument("--episodes", type=int, default=300)
    args = ap.parse_args()
    for mission in args.mission or ["examples/map-b/mission.req", "examples/search-rescue/mission-map.req"]:
        measure(mission, args.episodes)


def measure(mission: str, episodes: int) -> None:
    setup = run.set_up(mission, None, "none")
    w = setup.world
    config = TrainConfig(episodes=episodes)
    inputs = loop_inputs(w, "iql", config)
    cols = metric_columns(w)
    steps_col = cols.index("steps")

    t0 = time.perf_counter()
    tables = Tables("iql", width_of(w, "iql"))
    warm = np.zeros((1, len(cols)))
    run_chunk(inputs, tables, 99, 0, 1, True, warm)
    compile_s = time.perf_counter() - t0

    times = []
    for _ in range(5):  # the median of 5 runs (one run takes hundredths of a second)
        tables = Tables("iql", width_of(w, "iql"))
        m = np.zeros((episodes, len(cols)))
        t0 = time.perf_counter()
        run_chunk(inputs, tables, 0, 0, episodes, True, m)
        times.append(time.perf_counter() - t0)
    fast_s = sorted(times)[2]
    fast_steps = int(m[:, steps_col].sum())

    t0 = time.perf_counter()
    ref_steps, ref_battery = reference_iql(w, config, episodes, 0)
    ref_s = time.perf_counter() - t0

    fast_rate, ref_rate = fast_steps / fast_s, ref_steps / ref_s
    tail = max(1, episodes // 10)
    print(f"world: {mission} ({w.kind}, {w.n_agents} agents, {int(w.node_count.max())} nodes per agent); "
          f"IQL without masks, {episodes} episodes")
    print(f"amarlc runner : {fast_steps:>9,} agent-steps in {fast_s:7.3f} s = {fast_rate:>12,.0f} agent-steps/s "
          f"(median of 5; compile or cache load before: {compile_s:.1f} s); battery left, last {tail} episodes: "
          f"{m[-tail:, cols.index('battery')].mean():.1f}")
    print(f"plain Python  : {ref_steps:>9,} agent-steps in {ref_s:7.3f} s = {ref_rate:>12,.0f} agent-steps/s; "
          f"battery left, last {tail} episodes: {np.mean(ref_battery[-tail:]):.1f}")
    print(f"ratio         : {fast_rate / ref_rate:.1f}x (goal: at least 20x)")


if __name__ == "__main__":
    main()
