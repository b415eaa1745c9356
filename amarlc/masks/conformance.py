"""What a learner may rely on in a mask table, checked (modelled on PettingZoo's `api_test`).

    from amarlc.masks import load
    from amarlc.masks.conformance import check_table
    check_table(load("out/search-rescue/masks"))     # AssertionError naming the first broken invariant

The invariants: the table's structure (stay first, moves between known locations, automata and
budgets in range); in every mode, a mask is an int8 0/1 array over the agent's actions that always
allows stay (so it is never empty), allows only moves from where the agent is, and only stay to a
damaged agent; a monitor is a pure function of the moves it was told (asking changes nothing, a
forbidden move raises MaskViolation and changes nothing, reset gives back a fresh monitor, the same
moves give the same masks); on random episodes inside the masks every bound the file says is kept
"every episode" in that mode holds, and no episode accumulates more than the file's worst case
(by the monitor's account and by `world.explore`'s); for a table with a grid, no ground trace of the
grid under the masks (`ground_explore.explore_ground`, every one, charged by the refinement rule)
exceeds such a bound or the file's worst case; the arrays survive masks.npz, and a table read from
masks.json is the one its document makes. `amarlc.marl.conformance.check` adds the runner's world to
these.
"""

from __future__ import annotations

import io

import numpy as np

from amarlc.masks.modes import MaskMode
from amarlc.masks.table import MaskTable, MaskViolation, Monitor
from amarlc.masks.world import explore

TOLERANCE = 1e-9


def modes_of(table: MaskTable) -> list[MaskMode]:
    """The modes a table offers: strict always, the budget modes when it has permissive budgets."""
    return [m for m in MaskMode if not m.budgets or table.budget is not None]


def check_table(table: MaskTable, episodes: int = 200, seed: int = 0, same_as: MaskTable | None = None) -> None:
    """Every invariant of the module docstring, on `episodes` random episodes per mode; `same_as`: another
    reading of the same masks (the masks.npz beside a masks.json) that must be the same table."""
    check_structure(table)
    check_files(table, same_as)
    rng = np.random.default_rng(seed)
    for mode in modes_of(table):
        for _ in range(episodes):
            check_episode(table, mode, rng)
        check_exploration(table, mode, episodes, seed)
        if table.ground_cells is not None:
            check_ground_level(table, mode)


def check_structure(t: MaskTable) -> None:
    n, A = len(t.agents), t.action_source.shape[1]
    assert n > 0 and t.locations, "a mask table has agents and locations"
    L = len(t.locations)
    for i, agent in enumerate(t.agents):
        count = int(t.action_count[i])
        assert 1 <= count <= A and len(t.actions[agent]) == count, f"{agent}: action count {count}"
        assert t.actions[agent][0] == "stay" and t.action_source[i, 0] == -1, f"{agent}: action 0 is stay"
        for j in range(1, count):
            assert 0 <= t.action_source[i, j] < L and 0 <= t.action_target[i, j] < L, \
                f"{agent}: {t.actions[agent][j]} joins two known locations"
        assert 0 <= t.start[i] < L, f"{agent} starts at a known location"
    for k, comp in enumerate(t.components):
        S = len(comp.allowed)
        assert 0 <= comp.initial < S, f"strict automaton {k}: its initial state is one of its states"
        assert comp.allowed.dtype == np.int8 and set(np.unique(comp.allowed)) <= {0, 1}, \
            f"strict automaton {k}: allowed is int8 0/1"
        assert ((comp.next >= -1) & (comp.next < S)).all(), f"strict automaton {k}: successors are its states"
        for c, i in enumerate(comp.agents):
            assert t.component_of[i] == k and t.column_of[i] == c, f"{t.agents[i]}: its automaton and column"
            assert (comp.allowed[:, c, 0] == 1).all(), f"{t.agents[i]}: the strict automaton always allows stay"
            moves = comp.allowed[:, c, 1:t.action_count[i]] == 1
            assert ((comp.next[:, c, 1:t.action_count[i]] >= 0).any(axis=-1) | ~moves).all(), \
                f"{t.agents[i]}: every move its automaton allows has a successor state"
    if t.budget is not None:
        assert (t.budget[:, 0] == -1).all() and (t.budget[:, 1:] >= 0).all(), "budgets: -1 for stay, else >= 0"


def _check_mask(t: MaskTable, monitor: Monitor, i: int) -> np.ndarray:
    agent = t.agents[i]
    mask = monitor.mask(agent)
    assert isinstance(mask, np.ndarray) and mask.dtype == np.int8, f"{agent}: a mask is an int8 array"
    assert mask.shape == (int(t.action_count[i]),), f"{agent}: a mask covers the agent's actions"
    assert set(np.unique(mask)) <= {0, 1}, f"{agent}: a mask is 0/1"
    assert mask[0] == 1, f"{agent}: stay (action 0) is always allowed, so a mask is never empty"
    moves = np.flatnonzero(mask[1:]) + 1
    assert (t.action_source[i, moves] == monitor.location[i]).all(), f"{agent}: masks allow moves from where it is"
    assert not (monitor.damaged[i] and len(moves)), f"{agent}: a damaged agent may only stay"
    return mask


def _snapshot(monitor: Monitor) -> tuple:
    remaining = None if monitor.remaining is None else monitor.remaining.copy()
    return (list(monitor.state), monitor.location.copy(), monitor.damaged.copy(), remaining, monitor.totals.copy(),
            monitor.visits.copy())


def _same(a: tuple, b: tuple) -> bool:
    return all((x is None and y is None) or np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b))


def check_episode(t: MaskTable, mode: MaskMode, rng: np.random.Generator, steps: int | None = None) -> None:
    """One random episode inside the masks (each step a random agent takes a random allowed action, and
    arrives damaged with its route's damage probability), checking the masks, the monitor and the bounds."""
    monitor = t.monitor(mode)
    fresh = _snapshot(monitor)
    steps = steps if steps is not None else 3 * sum(len(c.allowed) for c in t.components) + 3 * len(t.agents) + 10
    made, masks, totals = [], [], np.zeros(len(t.quantities))
    for _ in range(steps):
        i = int(rng.integers(len(t.agents)))
        agent = t.agents[i]
        before = _snapshot(monitor)
        mask = _check_mask(t, monitor, i)
        assert _same(before, _snapshot(monitor)), f"{agent}: asking for a mask changes nothing"
        assert np.array_equal(mask, monitor.mask(agent)), f"{agent}: the same state gives the same mask"
        forbidden = np.flatnonzero(mask == 0)
        if len(forbidden):
            try:
                monitor.step(agent, int(rng.choice(forbidden)))
            except MaskViolation:
                pass
            else:
                raise AssertionError(f"{agent}: a move its mask forbids raises MaskViolation")
            assert _same(before, _snapshot(monitor)), f"{agent}: a refused move changes nothing"
        j = int(rng.choice(np.flatnonzero(mask)))
        hurt = bool(j and rng.random() < t.action_damage[i, j])
        if j and mode is MaskMode.strict:
            k = t.component_of[i]
            hurt = hurt if t.components[k].next[monitor.state[k], t.column_of[i], j, int(hurt)] >= 0 else not hurt
        monitor.step(agent, j, hurt)
        if j:
            totals += t.action_quantity[i, j]
        made.append((agent, j, hurt))
        masks.append(monitor.masks())
    assert np.allclose(monitor.totals, totals), "the monitor's totals are the sum of the moves made"
    _check_bounds(t, mode, monitor)
    monitor.reset()
    assert _same(fresh, _snapshot(monitor)), "reset gives back the monitor's start"
    for (agent, j, hurt), seen in zip(made, masks):  # the same moves, the same masks
        monitor.step(agent, j, hurt)
        now = monitor.masks()
        assert all(np.array_equal(now[a], seen[a]) for a in t.agents), "the same moves give the same masks"


def _kept(bound: dict, mode: MaskMode) -> bool:
    key = MaskMode.strict if mode is MaskMode.strict else MaskMode.permissive
    return bound.get("kept", {}).get(key) == "every episode"


def _within(value: float, op: str, bound: float) -> bool:
    return value < bound - TOLERANCE if op == "<" else value <= bound + TOLERANCE


def _check_bounds(t: MaskTable, mode: MaskMode, monitor: Monitor) -> None:
    doc = t.document or {}
    key = MaskMode.strict if mode is MaskMode.strict else MaskMode.permissive
    for b in doc.get("bounds", []):
        if b["quantity"] == "visits":
            value = float(monitor.visits[t.locations.index(b["location"])])
        elif b["quantity"] in t.quantities:
            value = monitor.total(b["quantity"])
        else:
            continue
        if _kept(b, mode):
            assert _within(value, b["op"], float(b["value"])), \
                f"{mode}: {b['requirement']} ({b['quantity']} {b['op']} {b['value']}) is kept every episode, " \
                f"an episode reached {value}"
        worst = b.get("worst_case", {}).get(key)
        if isinstance(worst, (int, float)):
            assert value <= worst + TOLERANCE, f"{mode}: {b['requirement']}: {value} beyond the worst case {worst}"
    for q, worst in doc.get("worst_case", {}).get(key, {}).items():
        if isinstance(worst, (int, float)) and q in t.quantities:
            assert monitor.total(q) <= worst + TOLERANCE, f"{mode}: {q} {monitor.total(q)} beyond the worst case"


def check_exploration(t: MaskTable, mode: MaskMode, episodes: int, seed: int) -> None:
    """`world.explore`, the runtime's vectorised exploration, stays inside what the file says is kept."""
    e = explore(t, mode, episodes=episodes, seed=seed)
    for b in (t.document or {}).get("bounds", []):
        if not _kept(b, mode):
            continue
        if b["quantity"] == "visits":
            most = float(e.most_visits(b["location"]))
        elif b["quantity"] in t.quantities:
            most = e.most(b["quantity"])
        else:
            continue
        assert _within(most, b["op"], float(b["value"])), \
            f"explore, {mode}: {b['requirement']} is kept every episode, an episode reached {most}"


def check_ground_level(t: MaskTable, mode: MaskMode) -> None:
    """Every ground trace of the table's grid under the masks keeps what the file says is kept, and stays within
    its worst case: the refinement rule, proved on the grid (`ground_explore`)."""
    from amarlc.masks.ground_explore import explore_ground

    e = explore_ground(t, mode)
    assert e.ok, f"ground, {mode}: the grid monitor cannot follow a step of the grid: {e.problems[0]}"
    for b, worst, within in e.bounds(t):
        assert within, f"ground, {mode}: {b['requirement']} is kept every episode, a ground trace reaches " \
                       f"{worst.value} ({'; '.join(worst.trace)})"
    key = MaskMode.strict if mode is MaskMode.strict else MaskMode.permissive
    for q, most in (t.document or {}).get("worst_case", {}).get(key, {}).items():
        if isinstance(most, (int, float)) and q in e.worst:
            assert e.most(q) <= most + TOLERANCE, f"ground, {mode}: {q} {e.most(q)} beyond the worst case {most}"


def check_files(t: MaskTable, same_as: MaskTable | None = None) -> None:
    """The arrays survive masks.npz unchanged; a table with its document is the one the document makes;
    `same_as` is the same table."""
    buffer = io.BytesIO()
    np.savez(buffer, **t.arrays())
    buffer.seek(0)
    with np.load(buffer, allow_pickle=False) as z:
        _same_arrays(t, MaskTable.from_arrays({k: z[k] for k in z.files}), "the table read back from masks.npz")
    if t.document is not None:
        _same_arrays(t, MaskTable.from_document(t.document), "the table its masks.json document makes")
    if same_as is not None:
        _same_arrays(t, same_as, "the other file of the same masks")


def _same_arrays(t: MaskTable, other: MaskTable, what: str) -> None:
    a, b = t.arrays(), other.arrays()
    assert sorted(a) == sorted(b), f"{what} has other arrays: {sorted(set(a) ^ set(b))}"
    for k in a:
        assert a[k].dtype.kind == b[k].dtype.kind and np.array_equal(a[k], b[k]), f"{what} differs in {k}"
