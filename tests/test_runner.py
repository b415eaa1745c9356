"""The tabular MARL runner: update rules on hand-computed cases, the worlds, masks kept while
learning, determinism, resuming a killed run, and the command line."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.experiments import run
from amarlc.marl import iql, teamq, wolf
from amarlc.marl.config import TrainConfig
from amarlc.marl.loop import allowed_actions as _allowed
from amarlc.marl.loop import can_finish
from amarlc.masks import MaskTable
from amarlc.synthesis.masks import masks_document

MAP_A = EXAMPLES / "map-a" / "mission.req"
MAP_A_MASKS = EXAMPLES / "map-a" / "masks.json"
MAP_B = EXAMPLES / "map-b" / "mission.req"
GRID = EXAMPLES / "search-rescue" / "mission-map.req"


# --- update rules, by hand ------------------------------------------------------------------------


def test_iql_update_bootstraps_over_allowed_actions_only():
    Q = np.zeros((2, 3))
    Q[1] = [5.0, 9.0, 2.0]
    allowed = np.array([1, 0, 1], np.int8)  # the 9 is masked out
    iql.update(Q, 0, 2, 1.0, 1, allowed, False, 0.5, 0.9)
    assert Q[0, 2] == pytest.approx(0.5 * (1.0 + 0.9 * 5.0))  # 2.75
    iql.update(Q, 0, 2, 1.0, 1, allowed, True, 0.5, 0.9)  # terminal: no bootstrap
    assert Q[0, 2] == pytest.approx(2.75 + 0.5 * (1.0 - 2.75))
    Q2 = np.zeros((1, 2))
    iql.update(Q2, 0, 1, 2.0, -1, np.array([1, 1], np.int8), False, 0.1, 0.9)  # unseen next state: value 0
    assert Q2[0, 1] == pytest.approx(0.2)


def test_iql_choice_stays_inside_the_mask():
    np.random.seed(1)
    Q = np.array([[0.0, 10.0, 5.0, 7.0]])
    allowed = np.array([1, 0, 1, 0], np.int8)
    picks = {iql.choose(Q, 0, allowed, 1.0) for _ in range(200)}  # all exploration
    assert picks == {0, 2}
    assert {iql.choose(Q, 0, allowed, 0.0) for _ in range(50)} == {2}  # greedy: best allowed


def test_teamq_joint_actions_and_update():
    # two agents, K = 2: joint j = a0 + 2 a1
    Q = np.zeros((2, 4))
    Q[1] = [1.0, 7.0, 3.0, 4.0]
    only_a1_stays = np.array([[1, 1], [1, 0]], np.int8)  # joint 0 and 1 allowed
    only_a0_stays = np.array([[1, 0], [1, 1]], np.int8)  # joint 0 and 2 allowed
    assert teamq.best_value(Q, 1, only_a1_stays, 2) == 7.0
    assert teamq.best_value(Q, 1, only_a0_stays, 2) == 3.0
    teamq.update(Q, 0, 3, 2.0, 1, only_a1_stays, False, 0.1, 1.0, 2)
    assert Q[0, 3] == pytest.approx(0.1 * (2.0 + 7.0))
    np.random.seed(0)
    assert {teamq.choose(Q, 1, only_a0_stays, 0.0, 2) for _ in range(20)} == {2}
    assert {teamq.choose(Q, 1, only_a0_stays, 1.0, 2) for _ in range(200)} == {0, 2}


def _wolf_row(pi_row, avg_row, count, q_row):
    Q = np.array([q_row], float)
    pi, avg, c = np.array([pi_row], float), np.array([avg_row], float), np.array([count], float)
    return Q, pi, avg, c


def test_wolf_losing_moves_fast_towards_the_greedy_action():
    third = 1 / 3
    Q, pi, avg, c = _wolf_row([third] * 3, [third] * 3, 0.0, [1.0, 3.0, 2.0])
    wolf.climb(Q, pi, avg, c, 0, np.array([1, 1, 1], np.int8), 0.01, 0.04)
    # count 1, avg = pi, so not winning: delta_lose / (3 - 1) = 0.02 leaves each other action
    assert c[0] == 1.0
    assert pi[0] == pytest.approx([third - 0.02, third + 0.04, third - 0.02])
    assert avg[0] == pytest.approx([third] * 3)


def test_wolf_winning_moves_slowly():
    third = 1 / 3
    Q, pi, avg, c = _wolf_row([0.2, 0.6, 0.2], [third] * 3, 1.0, [1.0, 3.0, 2.0])
    wolf.climb(Q, pi, avg, c, 0, np.array([1, 1, 1], np.int8), 0.01, 0.04)
    # avg = 1/3 + (pi - 1/3) / 2; pi.Q = 2.4 > avg.Q = 2.2: winning, delta_win / 2 = 0.005
    assert avg[0] == pytest.approx([0.2666667, 0.4666667, 0.2666667])
    assert pi[0] == pytest.approx([0.195, 0.61, 0.195])


def test_wolf_respects_the_mask_and_the_simplex():
    Q, pi, avg, c = _wolf_row([0.5, 0.5, 0.0], [0.5, 0.5, 0.0], 0.0, [1.0, 3.0, 99.0])
    wolf.climb(Q, pi, avg, c, 0, np.array([1, 1, 0], np.int8), 0.01, 0.04)
    assert pi[0] == pytest.approx([0.46, 0.54, 0.0])  # the masked 99 is never the greedy action
    Q, pi, avg, c = _wolf_row([0.001, 0.998, 0.001], [1 / 3] * 3, 0.0, [1.0, 3.0, 2.0])
    wolf.climb(Q, pi, avg, c, 0, np.array([1, 1, 1], np.int8), 0.01, 0.04)
    assert pi[0] == pytest.approx([0.0, 1.0, 0.0])  # a step never takes more than an action has
    Q, pi, avg, c = _wolf_row([1.0, 0.0], [1.0, 0.0], 0.0, [0.0, 5.0])
    wolf.climb(Q, pi, avg, c, 0, np.array([1, 0], np.int8), 0.01, 0.04)
    assert pi[0] == pytest.approx([1.0, 0.0])  # one allowed action: nothing to climb


def test_wolf_step_table_holds_the_divisions_the_step_made():
    """The loop reads delta/(|M(s)|-1) from `wolf.step_table`: the same float64 divisions, bit for bit."""
    steps = wolf.step_table(0.01, 0.04, 5)
    assert steps.shape == (2, 6)
    for n in range(2, 6):
        assert steps[0, n] == 0.01 / (n - 1) and steps[1, n] == 0.04 / (n - 1)


def test_wolf_self_play_on_matching_pennies_averages_to_one_half():
    """Bowling and Veloso's headline result: the average policies approach (1/2, 1/2)."""
    np.random.seed(3)
    allowed = np.array([1, 1], np.int8)
    tabs = []
    for _ in range(2):
        Q, pi, avg, c = np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1)
        wolf.init_row(pi, avg, 0, allowed)
        tabs.append((Q, pi, avg, c))
    for t in range(40_000):
        a = [wolf.choose(tabs[i][1], 0, allowed, 0.05) for i in range(2)]
        r0 = 1.0 if a[0] == a[1] else -1.0
        for i, r in enumerate((r0, -r0)):
            Q, pi, avg, c = tabs[i]
            wolf.update(Q, pi, avg, c, 0, a[i], r, -1, allowed, allowed, True, 0.1, 0.9, 0.001, 0.004)
    for Q, pi, avg, c in tabs:
        assert avg[0] == pytest.approx([0.5, 0.5], abs=0.06)


# --- worlds ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def grid_table(compiled_example):
    return MaskTable.from_document(masks_document(compiled_example("search-rescue/mission-map.req").masks))


def test_graph_world_routes_take_their_cost_in_steps():
    w = run.set_up(MAP_A, MAP_A_MASKS, "strict").world
    assert w.kind == "graph"
    i = w.agents.index("r0")
    p0 = w.locations.index("p0")
    j = w.action_names[i].index("p0_p5")  # battery 8: 7 waypoints
    k = [k for k in range(w.n_actions) if w.commit[i, p0, k] == j][0]
    node, steps, used = p0, 0, 0.0
    while True:
        kk = k if node == p0 else 0
        used += w.battery[i, node, kk]
        arrived = w.arrive[i, node, kk]
        node = w.succ[i, node, kk]
        steps += 1
        if arrived:
            break
    assert (steps, w.locations[node], used) == (8, "p5", pytest.approx(8.0))


def test_grid_doors_are_gated_by_the_strict_masks(grid_table):
    w = run.set_up(GRID, grid_table, "strict").world
    free = run.set_up(GRID, grid_table, "none").world
    assert w.kind == "grid" and w.n_actions == 5
    i = w.agents.index("r1")  # the policy sends r1 to B only, through the door below S
    below_sa_door = w.node_names[i].index("S(5, 3)")  # under the risky S-A door at (4, 3)
    above_sb_door = w.node_names[i].index("S(8, 3)")  # over the S-B door at (9, 3)
    up, down = 1, 2

    def allowed(world, node):
        out = np.zeros(world.n_actions, np.int8)
        mstate = world.comp_initial.copy()
        _allowed(i, node, world.succ, world.gate, world.mask_mode, world.allowed, world.comp_of, world.col_of,
                 mstate, np.zeros(world.route_target.shape, np.int64), np.zeros(2, np.int64), world.route_source,
                 world.route_target, world.must_move, len(world.locations), np.zeros(world.route_target.shape, np.int8),
                 out)
        return out

    assert allowed(w, below_sa_door)[up] == 0
    assert allowed(w, above_sb_door)[down] == 1
    assert allowed(free, below_sa_door)[up] == 1
    assert allowed(w, below_sa_door).tolist()[3:] == [1, 1]  # free inside the room


# --- learning under the masks ---------------------------------------------------------------------


def _train(tmp_path, name, mission, masks, mode, algo="iql", seeds=(0, 1), **config):
    folder = tmp_path / name
    setup = run.set_up(mission, masks, mode)
    run.start(folder, setup, algo, TrainConfig(**config), list(seeds), False)
    return folder, run.train(folder, list(seeds))


@pytest.mark.slow
def test_map_a_experiments_one_and_two(tmp_path):
    """Thesis experiments 1 and 2: without masks IQL breaks the verified risk bound; with masks
    never, and the final greedy policies complete the mission."""
    _, free = _train(tmp_path, "free", MAP_A, None, "none", episodes=150)
    assert free["safety"]["episodes_over_the_risk_bound"] > 0
    folder, masked = _train(tmp_path, "masked", MAP_A, MAP_A_MASKS, "strict", episodes=150)
    assert masked["safety"]["episodes_over_a_bound"] == 0
    assert masked["safety"]["most_risk_in_an_episode"] <= 1.5
    ev = run.evaluate(folder, 300)
    assert ev["complete_rate"] == 1.0 and ev["violation_rate"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["iql", "teamq", "wolf"])
def test_map_b_every_algorithm_keeps_the_bound(tmp_path, compiled_example, algo):
    table = MaskTable.from_document(masks_document(compiled_example("map-b/mission.req").masks))
    folder, s = _train(tmp_path, algo, MAP_B, table, "strict", algo=algo, episodes=120)
    assert s["safety"]["episodes_over_a_bound"] == 0
    assert s["safety"]["most_risk_in_an_episode"] <= 0.2 + 1e-9
    ev = run.evaluate(folder, 200)
    assert ev["violation_rate"] == 0.0 and ev["complete_rate"] == 1.0


@pytest.mark.slow
def test_map_b_without_masks_breaks_the_bound(tmp_path):
    _, s = _train(tmp_path, "free", MAP_B, None, "none", episodes=100)
    assert s["safety"]["episodes_over_the_risk_bound"] > 0


@pytest.mark.slow
def test_map_c_follows_the_partition(tmp_path, compiled_example):
    c = compiled_example("map-c/mission.req")
    table = MaskTable.from_document(masks_document(c.masks))
    folder, s = _train(tmp_path, "c", EXAMPLES / "map-c" / "mission.req", table, "strict", episodes=100)
    assert s["safety"]["episodes_over_a_bound"] == 0
    ev = run.evaluate(folder, 100)
    assert ev["complete_rate"] == 1.0
    for seed, routes in ev["routes_first_episode"].items():
        assert routes == {a: _policy_route(table, a) for a in table.agents}, seed
    assert routes["h1"] == ["p9", "p6", "p2"]  # the shielded robot takes the strongly irradiated centre
    assert all("p6" not in routes[a] for a in ("l1", "l2"))


def _policy_route(table: MaskTable, agent: str) -> list[str]:
    """The locations the selected policy sends an agent through (its strict automaton's one path)."""
    i = table.agent_index(agent)
    comp = table.components[table.component_of[i]]
    c, s = table.column_of[i], comp.initial
    out = [table.locations[table.start[i]]]
    while True:
        moves = np.flatnonzero(comp.allowed[s, c, 1:]) + 1
        if len(moves) != 1:
            return out
        out.append(table.locations[table.action_target[i, moves[0]]])
        s = comp.next[s, c, moves[0], 0]


@pytest.mark.slow
def test_search_rescue_grid_reaches_the_policy_flags(tmp_path, grid_table):
    folder, s = _train(tmp_path, "grid", GRID, grid_table, "strict", seeds=(0,), episodes=1500)
    assert s["safety"]["episodes_over_a_bound"] == 0
    ev = run.evaluate(folder, 200)
    assert ev["goals"]["mean"] == 4.0  # the selected policy's four flags
    assert ev["complete_rate"] == 1.0


@pytest.mark.slow
def test_permissive_masks_keep_the_bound_too(tmp_path):
    _, s = _train(tmp_path, "perm", MAP_A, MAP_A_MASKS, "permissive", seeds=(0,), episodes=100)
    assert s["safety"]["episodes_over_a_bound"] == 0


def test_any_order_allows_a_crossing_only_when_the_rest_can_still_be_made():
    # locations a=0, b=1, c=2; routes: 0 stay, 1 a->b, 2 b->a, 3 a->c
    source = np.array([[-1, 0, 1, 0]], np.int64)
    target = np.array([[-1, 1, 0, 2]], np.int64)
    budgets = np.array([[0, 1, 1, 1]], np.int64)
    assert can_finish(0, 1, budgets, source, target, 3)  # a->b, then b->a, a->c
    assert not can_finish(0, 3, budgets, source, target, 3)  # a->c strands a->b and b->a
    assert budgets.tolist() == [[0, 1, 1, 1]]  # the check leaves the budgets as they were
    source2 = np.array([[-1, 0, 1, 1]], np.int64)  # 3 is now b->c: from b, b->a and b->c cannot both be made
    target2 = np.array([[-1, 1, 0, 2]], np.int64)
    assert can_finish(0, 2, np.array([[0, 0, 1, 0]], np.int64), source2, target2, 3)
    assert not can_finish(0, 1, np.array([[0, 1, 1, 1]], np.int64), source2, target2, 3)


def test_the_runner_and_the_masks_runtime_agree_on_any_order():
    from amarlc.masks import load
    from amarlc.masks.trail import one_trail

    table = load(MAP_A_MASKS)
    w = run.set_up(MAP_A, table, "any-order").world
    rng = np.random.default_rng(0)
    for _ in range(300):
        i = int(rng.integers(2))
        left = (rng.random(w.budget.shape[1]) < 0.7) * w.budget[i]
        for j in np.flatnonzero(left[1:] > 0) + 1:
            remaining = np.zeros_like(w.budget)
            remaining[i] = left
            after = left.copy()
            after[j] -= 1
            assert can_finish(i, j, remaining, w.route_source, w.route_target, len(w.locations)) == \
                one_trail(table.action_source[i], table.action_target[i], after, int(w.route_target[i, j]),
                          len(table.locations))


@pytest.mark.slow
def test_any_order_masks_keep_the_bound_and_complete(tmp_path):
    folder, s = _train(tmp_path, "any", MAP_A, MAP_A_MASKS, "any-order", seeds=(0, 1), episodes=100)
    assert s["safety"]["episodes_over_a_bound"] == 0
    ev = run.evaluate(folder, 100)
    assert ev["complete_rate"] == 1.0


# --- runs: determinism, files, resume -------------------------------------------------------------


@pytest.mark.slow
def test_same_seed_same_numbers_and_jobs_do_not_matter(tmp_path):
    a, _ = _train(tmp_path, "a", MAP_B, None, "none", seeds=(0, 1), episodes=60)
    b, _ = _train(tmp_path, "b", MAP_B, None, "none", seeds=(0, 1), episodes=60)
    folder = tmp_path / "c"
    run.start(folder, run.set_up(MAP_B, None, "none"), "iql", TrainConfig(episodes=60), [0, 1], False)
    run.train(folder, [0, 1], jobs=2)
    first = (a / "metrics.csv").read_bytes()
    assert first == (b / "metrics.csv").read_bytes() == (folder / "metrics.csv").read_bytes()
    rows = list(csv.DictReader(open(a / "metrics.csv")))
    assert len(rows) == 120
    assert {"seed", "episode", "steps", "battery", "risk", "goals", "complete", "violated"} <= set(rows[0])
    assert all(int(r["time"]) <= int(r["steps"]) <= 2 * int(r["time"]) for r in rows)  # agent-steps
    assert {r["seed"] for r in rows} == {"0", "1"}
    for f in ("summary.json", "curves.png", "tables/seed-0.npz", "run.json", "world.npz"):
        assert (a / f).exists(), f
    with np.load(a / "tables" / "seed-0.npz") as z:
        assert z["Q"].shape[0] == len(z["state_key"]) > 0


class _Killed(Exception):
    """Stands for a kill: raised by a progress callback right after a checkpoint."""


def _files(folder):
    return {p: (folder / p).read_bytes() for p in ("metrics.csv", "summary.json", "tables/seed-0.npz")}


@pytest.mark.parametrize("algo", ["iql", "teamq", "wolf"])
def test_a_run_stopped_after_a_checkpoint_resumes_exactly(tmp_path, algo):
    """A checkpoint after every chunk of 37 episodes (checkpoint_seconds=0), the run stopped right after the one
    at episode 111 and resumed: the same metrics, summary and tables as the run trained in one go."""
    setup = run.set_up(MAP_A, MAP_A_MASKS, "strict")
    config = TrainConfig(episodes=150, checkpoint_seconds=0)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    for folder in (whole, cut):
        run.start(folder, setup, algo, config, [0], False)
    run.train(whole, [0])

    def kill(seed, e):
        if e == 111:
            raise _Killed

    with pytest.raises(_Killed):
        run.train_seed(cut, 0, kill, chunk=37)
    checkpoint, metrics = run.checkpoint_paths(cut, 0)
    with np.load(checkpoint) as z:
        assert int(z["episode"]) == 111 and "metrics" not in z.files
    assert metrics.stat().st_size == 111 * len(run.metric_columns(setup.world)) * 8
    assert not (cut / "tables" / "seed-0.npz").exists()
    run.train(cut, [0])
    assert _files(cut) == _files(whole)
    assert not checkpoint.exists() and not metrics.exists()


def _stopped_after(folder, episodes, at, chunk):
    """A seed of MAP_B without masks trained in `folder` and stopped right after its checkpoint at episode `at`."""
    run.start(folder, run.set_up(MAP_B, None, "none"), "iql", TrainConfig(episodes=episodes, checkpoint_seconds=0),
              [0], False)

    def kill(seed, e):
        if e == at:
            raise _Killed

    with pytest.raises(_Killed):
        run.train_seed(folder, 0, kill, chunk=chunk)


def test_checkpoints_do_not_grow_with_the_episodes(tmp_path):
    """A checkpoint holds the tables and the next episode, not the metrics so far: those are added to
    checkpoints/seed-K.metrics, each checkpoint the rows since the one before, and are the run's own."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    run.start(whole, run.set_up(MAP_B, None, "none"), "iql", TrainConfig(episodes=400), [0], False)
    m = run.train_seed(whole, 0)
    seen = {}

    def note(seed, e):
        ck, metrics = run.checkpoint_paths(cut, 0)
        if 0 < e < 400:
            with np.load(ck) as z:
                seen[e] = (sorted(z.files), metrics.stat().st_size, run.read_checkpoint_metrics(metrics, e, m.shape[1]))

    run.start(cut, run.set_up(MAP_B, None, "none"), "iql", TrainConfig(episodes=400, checkpoint_seconds=0), [0],
              False)
    run.train_seed(cut, 0, note, chunk=50)
    assert sorted(seen) == [50, 100, 150, 200, 250, 300, 350]
    assert {tuple(files) for files, _, _ in seen.values()} == {("Q", "episode", "row", "state_key")}
    for e, (_, size, rows) in seen.items():
        assert size == e * m.shape[1] * 8 and np.array_equal(rows, m[:e])


def _uninterrupted(folder, episodes):
    """A seed of MAP_B without masks trained in `folder` from start to end, checkpointed after every chunk."""
    run.start(folder, run.set_up(MAP_B, None, "none"), "iql", TrainConfig(episodes=episodes, checkpoint_seconds=0),
              [0], False)
    run.train(folder, [0])
    return folder


def test_a_run_killed_while_adding_to_its_checkpoint_metrics_resumes_exactly(tmp_path):
    """Killed after the metrics' rows of a chunk were written and before the checkpoint counting them: the rows
    past the checkpoint's count are not the run's; resumed, every file is the uninterrupted run's."""
    whole, cut = _uninterrupted(tmp_path / "whole", 150), tmp_path / "cut"
    _stopped_after(cut, 150, 111, 37)
    _, metrics = run.checkpoint_paths(cut, 0)
    with open(metrics, "ab") as f:
        f.write(np.full((20, len(run.metric_columns(run.read_run(cut)[1]))), 7.0).tobytes() + b"\x01\x02")
    run.train(cut, [0])
    assert _files(cut) == _files(whole)


def test_a_checkpoint_with_its_metrics_inside_still_resumes(tmp_path):
    """A checkpoint written before checkpoints/seed-K.metrics (the metrics so far inside it) resumes exactly."""
    whole, cut = _uninterrupted(tmp_path / "whole", 150), tmp_path / "cut"
    _stopped_after(cut, 150, 74, 37)
    ck, metrics = run.checkpoint_paths(cut, 0)
    cols = len(run.metric_columns(run.read_run(cut)[1]))
    with np.load(ck) as z:
        old = {k: z[k] for k in z.files} | {"metrics": run.read_checkpoint_metrics(metrics, 74, cols)}
    ck.write_bytes(run.npz(old, False))
    metrics.unlink()
    run.train(cut, [0])
    assert _files(cut) == _files(whole)


def test_resuming_a_folder_of_an_older_amarlc_lists_the_files_this_one_adds(tmp_path):
    """A run folder whose marker lists an older amarlc's files (no checkpoints/seed-K.metrics) is re-marked on
    resume: else the metrics file it then writes would be a file amarlc did not write, and a later run there
    would be refused."""
    from amarlc.output import MARKER, marker_text, owned_by_marker

    folder = tmp_path / "old"
    setup = run.set_up(MAP_B, None, "none")
    config = TrainConfig(episodes=150, checkpoint_seconds=0)
    run.start(folder, setup, "iql", config, [0], False)
    older = tuple(f for f in run.RUN_FILES if not f.endswith(".metrics"))
    (folder / MARKER).write_text(marker_text(older), encoding="utf-8")
    run.start(folder, setup, "iql", config, [0], True)
    assert owned_by_marker(folder) == run.RUN_FILES


def test_a_checkpoint_whose_metrics_are_short_is_refused(tmp_path):
    _stopped_after(tmp_path / "cut", 150, 74, 37)
    _, metrics = run.checkpoint_paths(tmp_path / "cut", 0)
    metrics.write_bytes(metrics.read_bytes()[:-8])
    with pytest.raises(run.RunError, match="73 episodes' metrics, the checkpoint beside it 74"):
        run.train(tmp_path / "cut", [0])


def test_the_final_tables_are_compressed_at_level_1_and_hold_the_same_arrays(tmp_path):
    """tables/seed-K.npz is deflated at zlib's level 1 (run.TABLES_LEVEL; the arrays are the results, the zip's
    bytes are not), and holds every array as it was trained; world.npz keeps zlib's default level."""
    import zipfile

    folder = tmp_path / "r"
    setup = run.set_up(MAP_B, None, "none")
    run.start(folder, setup, "wolf", TrainConfig(episodes=300), [0], False)
    run.train(folder, [0])
    path = folder / "tables" / "seed-0.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    assert set(arrays) == {"Q", "pi", "average_pi", "visits", "state_key", "row", "metrics", "seed"}
    with zipfile.ZipFile(path) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
    assert path.read_bytes() == run.npz(arrays, level=1) != run.npz(arrays)
    assert (folder / "world.npz").read_bytes() == run.npz(setup.world.arrays())
    csv_rows = (folder / "metrics.csv").read_text().splitlines()[1:]
    assert [float(r.split(",")[2]) for r in csv_rows] == arrays["metrics"][:, 0].tolist()


def test_checkpoints_are_written_by_time_not_by_episodes(tmp_path):
    """With checkpoint_seconds far away a seed writes no checkpoint at all, however many chunks it runs; with 0,
    one after every chunk but the last."""
    setup = run.set_up(MAP_B, None, "none")
    for seconds, expected in ((1e9, []), (0, [20, 40, 60])):
        folder = tmp_path / f"s{seconds}"
        run.start(folder, setup, "iql", TrainConfig(episodes=80, checkpoint_seconds=seconds), [0], False)
        seen = []

        def note(seed, e, folder=folder, seen=seen):
            ck = folder / "checkpoints" / "seed-0.npz"
            if ck.exists():
                with np.load(ck) as z:
                    seen.append(int(z["episode"]))

        run.train_seed(folder, 0, note, chunk=20)
        assert sorted(set(seen)) == expected
        assert (folder / "tables" / "seed-0.npz").exists()


@pytest.mark.parametrize("algo", ["iql", "wolf"])
def test_a_batch_of_seeds_gives_each_seed_its_own_numbers(tmp_path, algo):
    """Seeds as one batch (threads in this process, the loop without Python's lock) against one after another:
    the same files byte for byte."""
    setup = run.set_up(MAP_B, None, "none")
    one, batch = tmp_path / "one", tmp_path / "batch"
    for folder in (one, batch):
        run.start(folder, setup, algo, TrainConfig(episodes=200), [0, 1, 2], False)
    run.train(one, [0, 1, 2])
    run.train(batch, [0, 1, 2], jobs=2, batch=True)
    for p in ("metrics.csv", "summary.json", *(f"tables/seed-{s}.npz" for s in (0, 1, 2))):
        assert (batch / p).read_bytes() == (one / p).read_bytes(), p


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True, **kw)


@pytest.mark.slow
def test_a_killed_run_resumes_from_its_checkpoint(tmp_path):
    args = ["train", MAP_B, "--no-masks", "--seeds", "1", "--episodes", "6000", "--set", "checkpoint_seconds=0"]
    whole = tmp_path / "whole"
    done = _cli(*args, "-o", whole)
    assert done.returncode == 0, done.stderr
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "amarlc", *map(str, args), "-o", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoint = killed / "checkpoints" / "seed-0.npz"
    deadline = time.time() + 120
    while not checkpoint.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.002)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert checkpoint.exists() and not (killed / "tables" / "seed-0.npz").exists(), "the run ended before the kill"
    with np.load(checkpoint) as z:
        assert 0 < int(z["episode"]) < 6000
    again = _cli(*args, "-o", killed, "--resume")
    assert again.returncode == 0, again.stderr
    assert (killed / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()
    with np.load(whole / "tables" / "seed-0.npz") as a, np.load(killed / "tables" / "seed-0.npz") as b:
        assert np.array_equal(a["Q"], b["Q"])


@pytest.mark.slow
def test_resume_refuses_a_different_run(tmp_path, cli):
    folder = tmp_path / "r"
    assert cli("train", MAP_B, "--no-masks", "--seeds", "1", "--episodes", "30", "-o", folder).exit_code == 0
    r = cli("train", MAP_B, "--no-masks", "--seeds", "1", "--episodes", "40", "-o", folder, "--resume")
    assert r.exit_code == 2 and "different run" in r.output


# --- the command line -----------------------------------------------------------------------------


@pytest.mark.slow
def test_train_and_evaluate_from_the_command_line(tmp_path, cli):
    folder = tmp_path / "run"
    r = cli("train", MAP_A, "--masks", MAP_A_MASKS, "--seeds", "2", "--episodes", "50", "-o", folder)
    assert r.exit_code == 0, r.output
    assert "episodes over a verified bound: 0" in r.output
    r = cli("evaluate", folder, "--episodes", "100", "--json")
    assert r.exit_code == 0
    ev = json.loads(r.output)
    assert ev["episodes_per_seed"] == 100 and ev["violation_rate"] == 0.0
    assert (folder / "evaluation.json").exists()
    free = tmp_path / "free"
    assert cli("train", MAP_A, "--no-masks", "--seeds", "2", "--episodes", "50", "-o", free).exit_code == 0
    r = cli("compare", folder, free, "--picture", tmp_path / "both.png")
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0].startswith("| run | final battery | final risk | last battery depletion")
    assert "| iql (masks strict) |" in lines[2] and "| 0 of 100 |" in lines[2]
    assert "| iql (no masks) |" in lines[3] and "| 0 of 100 |" not in lines[3]
    assert (tmp_path / "both.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    (["--set", "alpah=0.2"], "did you mean alpha?"),
    (["--set", "alpha=fast"], "takes a number"),
    (["--set", "gamma=2"], "between 0 and 1"),
    (["--masks", "nowhere.json"], "is not an amarlc mask file"),
    (["--masks", str(MAP_A_MASKS)], "another domain"),
    (["--seeds", "0"], "at least 1"),
    (["--set", "battery=nan"], "finite"),
    (["--set", "idle_battery=-1"], "must not be negative"),
])
def test_bad_train_options_are_clear(tmp_path, cli, args, message):
    folder = tmp_path / "out"
    r = cli("train", MAP_B, *args, "-o", folder)
    assert r.exit_code == 2, r.output
    assert message in r.output and "Traceback" not in r.output
    assert not folder.exists()


def test_damaged_files_are_user_errors(tmp_path, cli):
    bad = tmp_path / "masks.json"
    bad.write_text("[1, 2, 3]")
    r = cli("train", MAP_B, "--masks", bad, "-o", tmp_path / "out")
    assert r.exit_code == 2 and "is not an amarlc mask file" in r.output
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "run.json").write_text('{"format": "amarlc-run/1"}')
    r = cli("evaluate", folder)
    assert r.exit_code == 2 and "damaged training run" in r.output
    (folder / "summary.json").write_text("{not json")
    r = cli("compare", folder)
    assert r.exit_code == 2 and "damaged" in r.output


def test_runner_errors_for_missions_it_cannot_run(tmp_path, cli):
    r = cli("train", EXAMPLES / "knuth-yao" / "mission.req", "-o", tmp_path / "k")
    assert r.exit_code == 2 and "needs a domain" in r.output
    r = cli("evaluate", tmp_path / "nothing")
    assert r.exit_code == 2 and "not a training run" in r.output
    r = cli("train", MAP_B, "--no-masks", "-o", tmp_path / "x", "--resume")
    assert r.exit_code == 2 and "nothing to resume" in r.output


DAMAGE_DOMAIN = """domain "damage"
locations a b c
cost battery
agent type robot
agent r1: robot at a
agent r2: robot at a
agents may stop
route a <-> b: battery 2, damage 0.5
route a <-> c: battery 2
flags at b c
"""


@pytest.mark.slow
def test_evaluate_says_how_often_a_robot_was_damaged(tmp_path, cli):
    """On a world whose routes can damage a robot, `evaluate` reports the damage (not only a battery depleted):
    the greedy policy crosses a -> b, which damages with probability 0.5, so about half the episodes."""
    (tmp_path / "d.domain").write_text(DAMAGE_DOMAIN)
    (tmp_path / "m.req").write_text('mission "damage" uses "d.domain"\n'
                                    "G1: At least 2 of the 2 flags shall be collected.\n"
                                    "R1: Minimise the expected battery until the mission is over.\n")
    folder = tmp_path / "run"
    assert cli("train", tmp_path / "m.req", "--no-masks", "--episodes", "30", "--seeds", "1", "-o", folder).exit_code == 0
    r = cli("evaluate", folder, "--episodes", "400")
    assert r.exit_code == 0, r.output
    ev = json.loads((folder / "evaluation.json").read_text())
    assert ev["can_damage"] is True and 0.35 < ev["damage_rate"] < 0.65
    assert ev["depletion_after_damage_rate"] <= min(ev["damage_rate"], ev["depletion_rate"])
    assert f"a robot damaged in {100 * ev['damage_rate']:.2f} % of episodes" in r.output


def test_the_keys_order_by_row_is_the_stable_sorts():
    """`Tables.arrays` puts the state keys in row order by inverting the rows' permutation where the rows are
    0..n-1 (one a key, as the loop makes them), else by a stable sort: the same order as np.argsort either way."""
    from amarlc.marl.episodes import _by_row

    rng = np.random.default_rng(7)
    cases = [rng.permutation(n) for n in (0, 1, 2, 17, 5000)]
    cases += [np.array([3, 3, 1]), np.array([0, 5, 2]), np.array([2, 0, 0, 1]), np.array([1, 2, 3]),
              rng.integers(0, 50, 200)]
    for rows in cases:
        rows = np.asarray(rows, np.int64)
        assert np.array_equal(_by_row(rows), np.argsort(rows, kind="stable")), rows


def test_growing_the_tables_keeps_every_row_and_zeroes_the_new_ones():
    from amarlc.marl.episodes import Tables

    t = Tables("wolf", 3, rows=4)
    for i, key in enumerate((11, 22, 33)):
        t.keys[key] = i
    t.used[0] = 3
    for a, v in ((t.Q, 1.5), (t.pi, 0.25), (t.avg, 0.5), (t.count, 2.0)):
        a[:] = v
    before = {k: v.copy() for k, v in t.arrays().items()}
    t.grow()
    assert len(t.Q) == len(t.pi) == len(t.avg) == len(t.count) == 8
    assert not t.Q[4:].any() and not t.pi[4:].any() and not t.avg[4:].any() and not t.count[4:].any()
    assert (t.Q[:4] == 1.5).all() and (t.count[:4] == 2.0).all()
    after = t.arrays()
    assert all(np.array_equal(before[k], after[k]) and before[k].dtype == after[k].dtype for k in before)
    assert dict(t.keys.items()) == {11: 0, 22: 1, 33: 2}
