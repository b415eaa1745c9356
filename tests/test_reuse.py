"""Partial policy reuse (Algorithm 6): the entries copied on a hand-made case, every learner's tables,
teams that differ, the run files, determinism, and the command line."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from amarlc.experiments import reuse, run
from amarlc.front.mission import load_mission
from amarlc.marl.interface import MASK_STRICT
from amarlc.marl.world import build_world

# A tiny graph world (every route one step): the old policy goes S -> A -> B; the corrected domain has no
# S -> A, and its policy goes S -> C -> A -> B. Algorithm 6 keeps the one line both share, A_B.
OLD_DOMAIN = """
domain "old"
locations S A B C
cost battery
agent r1 at S
agents may stop
route S -> A: battery 1
route A -> B: battery 1
route A -> S: battery 1
route S -> C: battery 1
flags at A, B, C
"""
NEW_DOMAIN = OLD_DOMAIN.replace('"old"', '"new"').replace("route S -> A: battery 1\n", "route C -> A: battery 1\n")
MISSION = """mission "t" uses "{domain}"
G1: At least 1 flag shall be collected.
R1: The expected risk until the mission is complete shall be at most 0.2.
"""


def _world(tmp_path, name, domain, automaton):
    """The world of `domain`, with a hand-made strict automaton for r1: per state, {move key: next state}."""
    (tmp_path / f"{name}.domain").write_text(domain)
    (tmp_path / f"{name}.req").write_text(MISSION.format(domain=f"{name}.domain"))
    w = build_world(load_mission(tmp_path / f"{name}.req"), None, "none", [])
    S, A = len(automaton), w.route_target.shape[1]
    w = dataclasses.replace(w, mask_mode=MASK_STRICT, comp_of=np.zeros(1, np.int64), col_of=np.zeros(1, np.int64),
                            comp_initial=np.zeros(1, np.int64), comp_states=np.array([S], np.int64),
                            allowed=np.zeros((1, S, 1, A), np.int8), nxt=np.full((1, S, 1, A, 2), -1, np.int64))
    w.allowed[0, :, 0, 0] = 1  # staying is always allowed
    for q, moves in enumerate(automaton):
        for key, q2 in moves.items():
            j = w.action_names[0].index(key)
            w.allowed[0, q, 0, j] = 1
            w.nxt[0, q, 0, j] = q2
    return w


def make_worlds(tmp_path):
    # the old automaton also allows A -> S at q1 (hand-made: two moves at one state), the new one does not
    old = _world(tmp_path, "old", OLD_DOMAIN, [{"S_A": 1}, {"A_B": 2, "A_S": 2}, {}])
    new = _world(tmp_path, "new", NEW_DOMAIN, [{"S_C": 1}, {"C_A": 2}, {"A_B": 3}, {}])
    return old, new


@pytest.fixture
def worlds(tmp_path):
    return make_worlds(tmp_path)


def _key(side_world, algo, node, prog, mask):
    k = run.state_keys(side_world, algo)
    return ((side_world.locations.index(node) * k.P + prog) * k.M + mask) * side_world.n_agents


def _old_tables(old, algo, rows):
    t = run.Tables(algo, run.width_of(old, algo), rows=16)
    for r, (node, prog, mask, q) in enumerate(rows):
        t.keys[_key(old, algo, node, prog, mask)] = r
        t.Q[r] = q
    t.used[0] = len(rows)
    return t


FLAG_A, FLAG_B, FLAG_C = 1, 2, 4  # progress: the flags collected, bit by bit (no visit goals)
ROWS = [  # old node, progress, mask state, Q over the old actions (at A: stay, A_B, A_S)
    ("A", FLAG_A, 1, [0.5, 2.0, 7.0]),
    ("A", FLAG_A | FLAG_C, 1, [0.3, 4.0, 1.0]),  # the same local progress (flags at A, B) as the row above
    ("B", FLAG_A | FLAG_B, 2, [1.5, 0.0, 0.0]),
    ("S", 0, 0, [0.1, 0.7, 0.2]),  # before S_A: a move the new policy does not make
    ("A", 0, 1, [0.2, 0.9, 0.4]),
    ("A", FLAG_A, 0, [9.0, 9.0, 9.0]),  # at A in a stage that is not A_B's
]


def test_the_policies_are_compared_line_by_line_and_only_shared_moves_kept(worlds):
    old, new = worlds
    [c] = reuse.compare(old, new)
    assert c.agent == "r1" and c.kept == ("A_B",)
    # A_S is allowed by the old automaton at A but is not one of the new policy's moves: not kept
    assert "A_S" in c.old_moves and "A_S" not in c.kept


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_algorithm_6_copies_exactly_the_entries_of_the_shared_move(worlds):
    old, new = worlds
    assert old.action_names[0] == ["stay", "A_B", "A_S", "S_A", "S_C"]
    assert new.action_names[0] == ["stay", "A_B", "A_S", "C_A", "S_C"]
    [c] = reuse.compare(old, new)
    assert c.kept == ("A_B",) and c.old_moves == ("S_A", "A_B", "A_S") and c.new_moves == ("S_C", "C_A", "A_B")
    tables, [report] = reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql")
    got = {k: tables.Q[r].tolist() for k, r in tables.keys.items()}
    # A before A_B (old mask state 1, new 2): the two rows with flags (A, not B) averaged; A_S is in the old
    # masks but not in the new, so its 7.0 and 1.0 are not copied. Flag C (at neither end of A_B) takes both
    # values in the new table.
    want = {}
    for c_flag in (0, FLAG_C):
        want[_key(new, "iql", "A", FLAG_A | c_flag, 2)] = [0.4, 3.0, 0.0]
        want[_key(new, "iql", "A", c_flag, 2)] = [0.2, 0.9, 0.0]
        want[_key(new, "iql", "B", FLAG_A | FLAG_B | c_flag, 3)] = [1.5, 0.0, 0.0]
    assert got.keys() == want.keys()
    for k in want:
        assert got[k] == pytest.approx(want[k])
    assert (report.rows, report.entries) == (6, 10)  # at B only staying is possible
    assert report.old_entries == 7  # (2 rows x 2) at A with flag A, 2 at A without it, 1 at B
    assert report.kept == ("A_B",)


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_wolf_copies_the_policy_and_its_average_over_the_new_allowed_actions(worlds):
    old, new = worlds
    t = _old_tables(old, "wolf", ROWS[:1])
    t.pi[0], t.avg[0], t.count[0] = [0.1, 0.6, 0.3], [0.2, 0.5, 0.3], 12
    tables, _ = reuse.transfer(old, t, new, "wolf")
    r = tables.keys[_key(new, "wolf", "A", FLAG_A, 2)]
    assert tables.Q[r].tolist() == pytest.approx([0.5, 2.0, 0.0])
    # A_S is forbidden by the new masks: its probability goes to the actions that are allowed, renormalised
    assert tables.pi[r].tolist() == pytest.approx([0.1 / 0.7, 0.6 / 0.7, 0.0])
    assert tables.avg[r].tolist() == pytest.approx([0.2 / 0.7, 0.5 / 0.7, 0.0])
    assert tables.count[r] == 12


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_a_team_q_joint_table_is_copied_where_every_agent_corresponds(tmp_path):
    two = OLD_DOMAIN.replace("agent r1 at S", "agent r1 at S\nagent r2 at S")
    old = _world(tmp_path, "old2", two, [{"S_A": 1}, {"A_B": 2}, {}])
    new = _world(tmp_path, "new2", NEW_DOMAIN.replace("agent r1 at S", "agent r1 at S\nagent r2 at S"),
                 [{"S_C": 1}, {"C_A": 2}, {"A_B": 3}, {}])
    # both agents follow the one automaton (one component, a column each)
    old, new = (dataclasses.replace(w, comp_of=np.zeros(2, np.int64), col_of=np.zeros(2, np.int64)) for w in (old, new))
    k = run.state_keys(old, "teamq")
    kn = run.state_keys(new, "teamq")

    def joint(keys, w, prog, parts):
        key = prog
        for node, mask in parts:
            key = (key * (2 * keys.N) + w.locations.index(node)) * keys.M + mask
        return key

    t = run.Tables("teamq", run.width_of(old, "teamq"), rows=4)
    t.keys[joint(k, old, FLAG_A, [("A", 1), ("A", 1)])] = 0
    t.keys[joint(k, old, FLAG_A, [("A", 1), ("S", 0)])] = 1  # r2 before S_A: no counterpart
    K = old.n_actions
    t.Q[0, 1 + 1 * K] = 5.0  # both take A_B
    t.Q[0, 2 + 0 * K] = 3.0  # r1 takes A_S (allowed at the old q1? no: the old automaton here has only A_B)
    t.Q[1, 1] = 8.0
    t.used[0] = 2
    tables, [team] = reuse.transfer(old, t, new, "teamq")
    keys = {joint(kn, new, FLAG_A | c, [("A", 2), ("A", 2)]) for c in (0, FLAG_C)}
    assert set(tables.keys.keys()) == keys
    for key in keys:
        q = tables.Q[tables.keys[key]]
        assert q[1 + 1 * new.n_actions] == 5.0 and q.sum() == 5.0
    assert team.agent == "team" and team.rows == 2


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_agents_are_matched_by_name_and_the_others_said(tmp_path):
    old = _world(tmp_path, "old", OLD_DOMAIN, [{"S_A": 1}, {"A_B": 2}, {}])
    renamed = NEW_DOMAIN.replace("agent r1 at S", "agent r9 at S")
    new = _world(tmp_path, "new", renamed, [{"S_C": 1}, {"C_A": 2}, {"A_B": 3}, {}])
    tables, reports = reuse.transfer(old, _old_tables(old, "iql", ROWS[:1]), new, "iql")
    assert len(tables.keys) == 0
    assert {r.agent: r.note for r in reports} == {"r9": "not in the old team: learns from scratch",
                                                  "r1": "not in the new team: dropped"}


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_reuse_refuses_runs_without_strict_masks(tmp_path):
    old = _world(tmp_path, "old", OLD_DOMAIN, [{"S_A": 1}, {}])
    free = build_world(load_mission(tmp_path / "old.req"), None, "none", [])
    with pytest.raises(run.RunError, match="strict masks"):
        reuse.compare(old, free)
    with pytest.raises(run.RunError, match="same learner"):
        reuse.transfer(old, run.Tables("wolf", old.n_actions), old, "iql")


# --- runs (Storm compiles the tiny missions' masks) -----------------------------------------------------------

GRID_OLD = """
legend
  "x" door risk 0.1
  "1" start r1
map
#############
#S.1+A..+B.*#
#...#.*.#...#
#########+###
#####C.*..###
#############
"""
# the door from A to B is blocked, and a risky one opens from A down to C: S -> A is kept, A -> B is not
GRID_NEW = GRID_OLD.replace("#S.1+A..+B.*#", "#S.1+A..#B.*#").replace("#########+###", "#####x###+###")
GRID_DOMAIN = """
domain "tiny grid"
locations S A B C
cost battery
agent r1 at S
agents may stop
routes from map "{map}" per step battery 1
"""
@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_reuse_as_potential_and_as_policy_write_the_same_entries_otherwise(worlds):
    old, new = worlds
    values, _ = reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql")
    potential, _ = reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql", reuse_as="potential")
    policy, _ = reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql", reuse_as="policy")
    assert set(potential.keys.keys()) == set(policy.keys.keys()) == set(values.keys.keys())  # the same states
    k = _key(new, "iql", "A", FLAG_A, 2)  # Algorithm 6 copies [0.4, 3.0, 0.0] here (stay, A_B; A_S forbidden)
    assert values.Q[values.keys[k]].tolist() == pytest.approx([0.4, 3.0, 0.0])
    # the state's old value, 3.0, for every allowed action: no action preferred
    assert potential.Q[potential.keys[k]].tolist() == pytest.approx([3.0, 3.0, 0.0])
    # the old greedy action keeps its value, the other allowed action trails it by LEAD
    assert policy.Q[policy.keys[k]].tolist() == pytest.approx([0.4 - reuse.LEAD, 3.0, 0.0])
    b = _key(new, "iql", "B", FLAG_A | FLAG_B, 3)  # only staying is possible at B: nothing trails
    assert policy.Q[policy.keys[b]].tolist() == potential.Q[potential.keys[b]].tolist() == [1.5, 0.0, 0.0]
    waits = [("A", FLAG_A, 1, [2.5, 2.0, 7.0])]  # the old greedy policy stays (A_S is forbidden now): not followed
    waiting, _ = reuse.transfer(old, _old_tables(old, "iql", waits), new, "iql", reuse_as="policy")
    assert waiting.Q[waiting.keys[k]].tolist() == pytest.approx([2.5, 2.0, 0.0])
    wolf = _old_tables(old, "wolf", ROWS[:1])
    wolf.pi[0], wolf.avg[0], wolf.count[0] = [0.1, 0.6, 0.3], [0.2, 0.5, 0.3], 12
    w_policy, _ = reuse.transfer(old, wolf, new, "wolf", reuse_as="policy")
    r = w_policy.keys[k]
    assert w_policy.pi[r].tolist() == w_policy.avg[r].tolist() == [0.0, 1.0, 0.0]  # A_B, the greedy action
    w_potential, _ = reuse.transfer(old, wolf, new, "wolf", reuse_as="potential")
    r = w_potential.keys[k]
    assert w_potential.pi[r].tolist() == [0.5, 0.5, 0.0] and w_potential.count[r] == 0  # as a state never met
    with pytest.raises(run.RunError, match="unknown --reuse-as"):
        reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql", reuse_as="guess")


# A small deterministic MDP: states 0..3, 3 terminal; per state and action (next state, reward).
MDP = {0: {0: (1, -0.25), 1: (2, -0.5)}, 1: {0: (3, 1.0), 1: (0, -0.25)}, 2: {0: (3, 2.0), 1: (1, 0.0)}}
GAMMA = 0.5


def _returns(policy, reward):
    """Every state's discounted return under a deterministic policy (None: it never ends)."""
    out = {}
    for s0 in MDP:
        s, g, d, seen = s0, 0.0, 1.0, set()
        while s in MDP and s not in seen:
            seen.add(s)
            s2, r = MDP[s][policy[s]]
            g, d, s = g + d * reward(s, r, s2), d * GAMMA, s2
        out[s0] = g if s not in MDP else None
    return out


def test_potential_based_shaping_from_old_values_keeps_the_optimum():
    """The shaping _as_potential stands for (F = gamma phi(s') - phi(s), phi the old values, 0 at the end): every
    policy's return from s is its unshaped return minus phi(s), so the best policies are the same."""
    import itertools

    old_q = {0: np.array([1.5, 0.25]), 1: np.array([-1.0, 0.75]), 2: np.array([0.5, 3.0])}  # stale, misleading
    copied = np.array([True, True])
    allowed = np.array([True, True])
    phi = {s: reuse._as_potential(q, copied, allowed)[0][0] for s, q in old_q.items()}
    assert phi == {0: 1.5, 1: 0.75, 2: 3.0}
    phi[3] = 0.0  # where the episode ends

    def shaped(s, r, s2):
        return r + GAMMA * phi[s2] - phi[s]

    plain_best, shaped_best = {}, {}
    for choice in itertools.product((0, 1), repeat=len(MDP)):
        policy = dict(zip(MDP, choice))
        plain, with_f = _returns(policy, lambda s, r, s2: r), _returns(policy, shaped)
        for s in MDP:
            if plain[s] is None:
                continue
            assert with_f[s] == pytest.approx(plain[s] - phi[s])  # the F terms telescope
            plain_best.setdefault(s, []).append((plain[s], choice))
            shaped_best.setdefault(s, []).append((with_f[s], choice))
    for s in MDP:
        top = max(v for v, _ in plain_best[s])
        top_f = max(v for v, _ in shaped_best[s])
        assert {c for v, c in plain_best[s] if v == top} == {c for v, c in shaped_best[s] if v == pytest.approx(top_f)}
    # the stale old values prefer action 1 at state 2 (3.0 against 0.5), the optimum takes action 0 there
    assert max(plain_best[2])[1][2] == 0


@pytest.mark.slow  # compiles the Q-learning rule
def test_reuse_as_potential_learns_as_q_learning_with_the_shaping_reward():
    """Wiewiora (2003): Q-learning from Q(s, .) = phi(s) without shaping and from Q = 0 with F take the same
    actions and keep Q_init - Q_shaped = phi(s). Exact arithmetic (dyadic numbers), the project's own rule."""
    from amarlc.marl import iql

    phi = {0: 1.5, 1: 0.75, 2: 3.0, 3: 0.0}
    init = np.zeros((4, 2))
    for s in MDP:
        init[s] = reuse._as_potential(np.array([phi[s], phi[s] - 1]), np.array([True, True]),
                                      np.array([True, True]))[0]
    shaped = np.zeros((4, 2))
    allowed = np.ones(2, np.int8)
    rng = np.random.default_rng(7)
    for _episode in range(40):
        s = 0
        for _t in range(6):
            explore, pick = rng.random() < 0.3, int(rng.integers(2))

            def act(q):
                best = np.flatnonzero(q[s] == q[s].max())
                return pick if explore else int(best[pick % len(best)])

            a = act(init)
            assert a == act(shaped)
            s2, r = MDP[s][a]
            end = s2 not in MDP
            iql.update(init, s, a, r, s2, allowed, end, 0.5, GAMMA)
            iql.update(shaped, s, a, r + GAMMA * phi[s2] - phi[s], s2, allowed, end, 0.5, GAMMA)
            assert init[s].tolist() == (shaped[s] + phi[s]).tolist()
            if end:
                break
            s = s2


GRID_MISSION = """mission "t" uses "{domain}"
G1: At least 1 flag shall be collected.
R1: The expected risk until the mission is complete shall be at most 0.2.
T1: Trade off flags against risk.
S1: Select the policy with the most flags whose risk is at most 0.2.
"""


def _grid(tmp_path, name, grid):
    (tmp_path / f"{name}.map").write_text(grid)
    (tmp_path / f"{name}.domain").write_text(GRID_DOMAIN.format(map=f"{name}.map"))
    (tmp_path / f"{name}.req").write_text(GRID_MISSION.format(domain=f"{name}.domain"))
    return tmp_path / f"{name}.req"


@pytest.mark.slow
def test_a_reuse_run_from_the_command_line_is_the_same_for_the_same_seed(tmp_path, cli):
    old, new = _grid(tmp_path, "old", GRID_OLD), _grid(tmp_path, "new", GRID_NEW)
    common = ["--seeds", "2", "--episodes", "60", "--set", "max_steps=60", "--set", "policy_flags=1"]
    assert cli("train", old, *common, "-o", tmp_path / "old-run").exit_code == 0
    assert cli("masks", new, "-o", tmp_path / "new-out").exit_code == 0
    masks = tmp_path / "new-out" / "masks" / "masks.json"
    common += ["--masks", masks]
    shown = cli("reuse", tmp_path / "old-run", new, "--show", "--masks", masks)
    assert shown.exit_code == 0, shown.output
    assert "kept: " in shown.output and "paired stages" in shown.output
    outputs = []
    for name in ("a", "b"):
        r = cli("train", new, *common, "--reuse", tmp_path / "old-run", "-o", tmp_path / name)
        assert r.exit_code == 0, r.output
        assert "partial policy reuse from" in r.output
        assert "r1: old policy S_A -> A_B -> B_C; new policy S_A -> A_C -> C_B; kept: S_A" in r.output
        assert "seed 1: r1 " in r.output and " % of its old table)" in r.output  # the summary printed
        outputs.append((tmp_path / name / "metrics.csv").read_bytes())
    assert outputs[0] == outputs[1]
    for f in ("reuse.json", "reuse/seed-0.npz", "reuse/seed-1.npz", "tables/seed-0.npz", "tables/seed-1.npz",
              "summary.json"):  # the copies, and what was learned from them, byte for byte
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    doc = json.loads((tmp_path / "a" / "reuse.json").read_text())
    [agent] = doc["agents"]
    assert agent["status"] == "matched" and agent["old_policy"] != agent["new_policy"]
    assert set(doc["seeds"]) == {"0", "1"} and doc["seeds"]["0"][0]["entries_copied"] > 0
    scratch = cli("train", new, *common, "-o", tmp_path / "scratch")
    assert scratch.exit_code == 0
    assert (tmp_path / "scratch" / "metrics.csv").read_bytes() != outputs[0]  # the copies made a difference


@pytest.mark.slow
def test_every_reuse_as_trains_end_to_end(tmp_path, cli):
    old, new = _grid(tmp_path, "old", GRID_OLD), _grid(tmp_path, "new", GRID_NEW)
    plain = ["--seeds", "1", "--episodes", "60", "--set", "max_steps=60", "--set", "policy_flags=1"]
    assert cli("train", old, *plain, "-o", tmp_path / "old-run").exit_code == 0
    assert cli("masks", new, "-o", tmp_path / "new-out").exit_code == 0
    masks = ["--masks", tmp_path / "new-out" / "masks" / "masks.json"]
    common = [*plain, *masks, "--reuse", tmp_path / "old-run"]
    metrics, starts = {}, {}
    for how in ("values", "potential", "policy", "policy-route"):
        r = cli("train", new, *common, "--reuse-as", how, "-o", tmp_path / how)
        assert r.exit_code == 0, r.output
        folder = tmp_path / how
        assert json.loads((folder / "reuse.json").read_text())["reuse_as"] == how
        assert json.loads((folder / "run.json").read_text())["config"]["reuse_exploit"] == how.startswith("policy")
        metrics[how] = (folder / "metrics.csv").read_bytes()
        with np.load(folder / "reuse" / "seed-0.npz") as z:
            start, copied = np.array(z["Q"]), int(z["copied_rows"])
        starts[how] = start.tobytes()
        with np.load(folder / "tables" / "seed-0.npz") as z:
            final = np.array(z["Q"])
        assert copied > 0
        if how == "policy-route":  # every state has a row, none is explored
            assert copied == len(start) > len(np.load(tmp_path / "policy" / "reuse" / "seed-0.npz")["Q"])
        if how == "potential":  # a row's allowed actions start alike (the others at 0)
            assert all(len(set(row[row != 0].tolist())) <= 1 for row in start[:copied])
        if how == "policy":  # only the old greedy actions were taken where values were copied: the others, which
            trailing = start[:copied] < -reuse.LEAD / 2  # trail them, were never updated
            assert trailing.any() and (final[:copied][trailing] == start[:copied][trailing]).all()
    # four different starts, and runs that differ (on this tiny grid policy-route's greedy moves are policy's)
    assert len(set(starts.values())) == 4 and len(set(metrics.values())) >= 3
    for algo in ("wolf", "teamq"):  # the other learners' tables, both variants
        assert cli("train", old, *plain, "--algo", algo, "-o", tmp_path / f"old-{algo}").exit_code == 0
        mine = [*plain, *masks, "--reuse", tmp_path / f"old-{algo}", "--algo", algo]
        for how in ("potential", "policy"):
            r = cli("train", new, *mine, "--reuse-as", how, "-o", tmp_path / f"{algo}-{how}")
            assert r.exit_code == 0, r.output
            with np.load(tmp_path / f"{algo}-{how}" / "reuse" / "seed-0.npz") as z:
                start, copied = np.array(z["Q"]), int(z["copied_rows"])
            with np.load(tmp_path / f"{algo}-{how}" / "tables" / "seed-0.npz") as z:
                final = np.array(z["Q"])
            assert copied > 0
            if how == "policy":
                trailing = start[:copied] < -reuse.LEAD / 2
                assert trailing.any() and (final[:copied][trailing] == start[:copied][trailing]).all()
    r = cli("train", new, *common, "--reuse-as", "policy", "--set", "reuse_exploit=0", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "needs reuse_exploit=1" in r.output and not (tmp_path / "x").exists()
    r = cli("train", new, *plain, *masks, "--reuse", tmp_path / "old-wolf", "--algo", "wolf", "--reuse-as",
            "policy-route", "-o", tmp_path / "y")
    assert r.exit_code == 2 and "for IQL" in r.output and not (tmp_path / "y").exists()


@pytest.mark.slow
def test_train_reuse_refuses_a_seed_the_old_run_does_not_have(tmp_path, cli):
    old, new = _grid(tmp_path, "old", GRID_OLD), _grid(tmp_path, "new", GRID_NEW)
    assert cli("train", old, "--seeds", "1", "--episodes", "5", "-o", tmp_path / "old-run").exit_code == 0
    r = cli("train", new, "--seeds", "2", "--episodes", "5", "--reuse", tmp_path / "old-run", "-o", tmp_path / "n")
    assert r.exit_code == 2 and "no finished seed 1" in r.output
    assert not (tmp_path / "n").exists()  # a user's mistake writes nothing
    r = cli("train", new, "--episodes", "5", "--reuse", tmp_path, "-o", tmp_path / "m")
    assert r.exit_code == 2 and "is not a training run" in r.output and not (tmp_path / "m").exists()


def test_train_reuse_refuses_other_masks(cli, tmp_path):
    r = cli("train", tmp_path / "m.req", "--reuse", tmp_path, "--no-masks")
    assert r.exit_code == 2 and "strict masks" in r.output
    r = cli("train", tmp_path / "m.req", "--reuse-as", "policy")
    assert r.exit_code == 2 and "give it with --reuse" in r.output


def test_learning_speed_milestones():
    from amarlc.experiments.milestones import first_reaching, greedy_first, reliable_from

    goals = np.array([1, 4, 6, 2, 6, 6])
    assert first_reaching(goals, 6) == 3 and first_reaching(goals, 7) is None  # after how many episodes
    checks = [{"episode": e, "goals": g} for e, g in [(0, 0), (25, 6), (50, 5.9), (75, 6), (100, 6)]]
    assert greedy_first(checks, 6) == 25  # reached once, then lost again
    assert reliable_from(checks, 6) == 75  # from then on every check reaches all of them
    assert reliable_from(checks[:3], 6) is None
