"""What a mask table and the runner's world promise, checked in one call (modelled on PettingZoo's
`api_test`): `check(table, world)` raises an AssertionError naming the first broken invariant.

The table's invariants are the masks runtime's (`amarlc.masks.conformance`). The world's: it is the
table's domain (agents, locations, every agent's moves in the table's order), its masks are the
table's, saving it as world.npz and reading it back changes nothing, the loop's allowed actions are
the monitor's masks (an action that starts an abstract move is allowed exactly when the mask allows
one of its moves, staying always unless the domain makes agents move) along random walks, on a grid
the loop's allowed actions at every step of random walks of cells are `GridMonitor`'s masks (the same
refinement rule: entering a passage commits its move, no stepping back), and on random episodes of
the compiled loop no bound the file keeps "every episode" in the world's mode is broken.
"""

from __future__ import annotations

import dataclasses
from ast import literal_eval

import numpy as np

from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import Tables, allowed_at, loop_inputs, mask_arrays, metric_columns, run_chunk, width_of
from amarlc.marl.interface import MASK_ANY_ORDER, MASK_NONE, MASK_PERMISSIVE, MASK_STRICT
from amarlc.marl.world import CheckedBound, World, node_identity
from amarlc.masks.conformance import check_table
from amarlc.masks.ground import GridMonitor
from amarlc.masks.modes import MaskMode
from amarlc.masks.table import MaskTable

MODE_OF = {MASK_STRICT: MaskMode.strict, MASK_PERMISSIVE: MaskMode.permissive, MASK_ANY_ORDER: MaskMode.any_order}


def check(table: MaskTable, world: World | None = None, episodes: int = 200, seed: int = 0,
          same_as: MaskTable | None = None) -> None:
    """The table's invariants (`amarlc.masks.conformance.check_table`), then, with a world built from it
    (`world.build_world` in any mode), the world's."""
    check_table(table, episodes, seed, same_as)
    if world is not None:
        check_world(table, world, episodes, seed)


def check_world(table: MaskTable, w: World, episodes: int = 200, seed: int = 0) -> None:
    assert w.agents == table.agents and w.locations == table.locations, "the world is the table's domain"
    assert all(w.action_names[i] == table.actions[a] for i, a in enumerate(w.agents)), \
        "the world's abstract moves are the table's, in its order"
    again = World.from_arrays(w.arrays())
    for f in dataclasses.fields(World):
        x, y = getattr(w, f.name), getattr(again, f.name)
        same = np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y
        assert same, f"world.npz gives back the world's {f.name}"
    if w.mask_mode == MASK_NONE:
        return
    _check_masks_on_world(table, w)
    rng = np.random.default_rng(seed)
    for _ in range(min(episodes, 50)):
        _check_walk(table, w, rng)
    if w.kind == "grid" and table.ground_cells is not None:
        for _ in range(min(episodes, 30)):
            _check_grid_walk(table, w, rng)
    _check_loop(table, w, episodes, seed)


def _check_masks_on_world(t: MaskTable, w: World) -> None:
    mode = MODE_OF[w.mask_mode]
    if mode is MaskMode.strict:
        for k, comp in enumerate(t.components):
            s, c, a = comp.allowed.shape
            assert np.array_equal(w.allowed[k, :s, :c, :a], comp.allowed), f"the world has automaton {k}'s moves"
            assert np.array_equal(w.nxt[k, :s, :c, :a], comp.next), f"the world has automaton {k}'s successors"
    else:
        A = t.budget.shape[1]
        assert np.array_equal(w.budget[:, :A], np.asarray(t.budget, np.int64)), "the world has the table's budgets"


def _check_walk(t: MaskTable, w: World, rng: np.random.Generator) -> None:
    """A random walk of abstract moves inside the masks, comparing at every step, for every agent and every
    node of its location, the loop's allowed actions with the monitor's mask."""
    mode = MODE_OF[w.mask_mode]
    monitor = t.monitor(mode)
    masks = mask_arrays(w)
    mstate = masks.comp_initial.copy()
    remaining = masks.budget.copy()
    for _ in range(3 * sum(len(c.allowed) for c in t.components) + 10):
        for i, agent in enumerate(t.agents):
            mask = monitor.mask(agent)
            if monitor.damaged[i]:
                continue  # the loop never asks: a damaged agent no longer acts
            here = int(monitor.location[i])
            for u in np.flatnonzero(w.node_loc[i, : w.node_count[i]] == here):
                got = allowed_at(w, masks, i, int(u), mstate, remaining)
                for k in range(1, w.n_actions):
                    if w.succ[i, u, k] < 0:
                        assert got[k] == 0, f"{agent} at {w.node_names[i][u]}: an impossible action is not allowed"
                        continue
                    gates = [int(j) for j in w.gate[i, u, k] if j >= 0]
                    want = any(mask[j] for j in gates) if gates else True
                    assert got[k] == want, f"{agent} at {w.node_names[i][u]}: action {k} allowed {bool(got[k])}, " \
                                           f"its moves {[t.actions[agent][j] for j in gates]} masked {mask[gates]}"
                moves = bool(got[1:].any())
                assert got[0] == (0 if w.must_move and moves else 1), f"{agent}: staying is allowed unless it must move"
        i = int(rng.integers(len(t.agents)))
        options = np.flatnonzero(monitor.mask(t.agents[i])[1:]) + 1
        if not len(options) or monitor.damaged[i]:
            continue
        j = int(rng.choice(options))
        hurt = 0
        if mode is MaskMode.strict:
            c = int(masks.comp_of[i])
            hurt = 0 if w.nxt[c, mstate[c], masks.col_of[i], j, 0] >= 0 else 1
            mstate[c] = w.nxt[c, mstate[c], masks.col_of[i], j, hurt]
        else:
            remaining[i, j] -= 1
        monitor.step(t.agents[i], j, bool(hurt))


def _check_grid_walk(t: MaskTable, w: World, rng: np.random.Generator, steps: int = 300) -> None:
    """A random walk of cells inside the masks, each agent's step taken by the world (its node tables and the
    loop's choice of gate) and told to a `GridMonitor`: at every step the loop's allowed actions at the agent's
    node are the monitor's mask at its cell, and both commit the same moves."""
    from amarlc.marl.loop import gate_choice

    mode = MODE_OF[w.mask_mode]
    gm = GridMonitor(t, mode)
    masks = mask_arrays(w)
    mstate, remaining = masks.comp_initial.copy(), masks.budget.copy()
    cell_of = [[literal_eval(node_identity(w, i, u)[1]) for u in range(int(w.node_count[i]))]
               for i in range(w.n_agents)]
    node = [int(w.start[i]) for i in range(w.n_agents)]
    gm.reset({a: cell_of[i][node[i]] for i, a in enumerate(w.agents)})
    hurt = [False] * w.n_agents  # damage drawn: the loop lets the agent walk on into the room, the monitor not
    for _ in range(steps):
        i = int(rng.integers(w.n_agents))
        agent, u = w.agents[i], node[i]
        if hurt[i]:
            continue
        got = allowed_at(w, masks, i, u, mstate, remaining)
        want = gm.mask(agent)
        first = 1 if w.must_move else 0
        assert np.array_equal(got[first:], want[first:]), \
            f"{agent} at {w.node_names[i][u]}: the loop allows {got.tolist()}, GridMonitor {want.tolist()}"
        k = int(rng.choice(np.flatnonzero(got)))
        j, g = int(w.commit[i, u, k]), 0
        if w.gate.shape[3] > 1 and w.gate[i, u, k, 1] >= 0:  # the loop's own choice among several moves
            g = int(gate_choice(i, u, k, w.gate, masks.mode, masks.allowed, masks.comp_of, masks.col_of, mstate,
                                remaining, masks.live, w.route_source, w.route_target, len(w.locations),
                                np.zeros(w.route_target.shape, np.int8)))
            j = int(w.gate[i, u, k, g])
        damaged = False
        if j > 0:
            if mode is MaskMode.strict:
                c = int(masks.comp_of[i])
                damaged = bool(w.nxt[c, mstate[c], masks.col_of[i], j, 0] < 0)
                mstate[c] = w.nxt[c, mstate[c], masks.col_of[i], j, int(damaged)]
            else:
                remaining[i, j] -= 1
            hurt[i] = damaged
        node[i] = int(w.succ[i, u, k]) + g
        before = len(gm.monitor.moves)
        gm.observe(agent, cell_of[i][node[i]], damaged)
        made = [jj for _, jj, _ in gm.monitor.moves[before:]]
        assert made == ([j] if j > 0 else []), f"{agent}: the world commits {j}, GridMonitor {made}"


def _check_loop(t: MaskTable, w: World, episodes: int, seed: int) -> None:
    """Random episodes of the compiled loop (greedy on empty tables: uniform inside the masks) break no bound
    the file keeps every episode in the world's mode."""
    mode = MODE_OF[w.mask_mode]
    key = MaskMode.strict if mode is MaskMode.strict else MaskMode.permissive
    kept = {CheckedBound.of(b).name for b in (t.document or {}).get("bounds", [])
            if b.get("kept", {}).get(key) == "every episode"}
    rows = [b for b, name in enumerate(w.bound_names) if name in kept]
    checked = dataclasses.replace(w, bound_quantity=w.bound_quantity[rows], bound_location=w.bound_location[rows],
                                  bound_value=w.bound_value[rows], bound_strict=w.bound_strict[rows],
                                  bound_names=[w.bound_names[b] for b in rows])
    inputs = loop_inputs(checked, "iql", TrainConfig(episodes=episodes))
    cols = metric_columns(checked)
    m = np.zeros((episodes, len(cols)))
    run_chunk(inputs, Tables("iql", width_of(checked, "iql")), seed, 0, episodes, False, m)
    broken = np.flatnonzero(m[:, cols.index("violated")])
    assert not len(broken), f"{mode}: episode {broken[0] if len(broken) else -1} of the loop broke a bound the " \
                            f"masks keep every episode ({', '.join(checked.bound_names)})"
