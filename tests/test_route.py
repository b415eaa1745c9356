"""The route potential (experiments/route.py): each agent's own value in the runner's model of its masked
moves, checked by hand on a tiny graph world, and what --reuse-as policy-route writes from it."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from test_reuse import FLAG_A, FLAG_B, FLAG_C, GRID_NEW, ROWS, _grid, _key, _old_tables, make_worlds

from amarlc.experiments import reuse, route, run
from amarlc.marl.config import TrainConfig

CONFIG = TrainConfig()  # gamma 0.95, 0.1 reward lost per battery unit (1 a route, 0.5 staying), flags 1


@pytest.fixture
def worlds(tmp_path):
    return make_worlds(tmp_path)  # test_reuse's hand-made case: S -> C -> A -> B, a flag at each of C, A, B


def _step(flags_gained: int) -> float:
    return -CONFIG.battery_weight * 1 + CONFIG.flag_reward * flags_gained


def test_the_route_potential_is_the_agents_own_optimal_value(worlds):
    """By hand on the new policy S -> C -> A -> B (every route one step, a flag at each of C, A, B): each move
    costs 0.1 and picks up a flag, the last one ends the agent's part (the completion reward is not counted: it
    comes when the team is done)."""
    _, new = worlds
    V, allowed, goals = route.agent_values(new, 0, CONFIG)
    loc = new.locations.index
    g = CONFIG.gamma
    at_a = _step(1)  # A, mask state 2 (before A_B), flags C and A in: A_B ends its part
    at_c = _step(1) + g * at_a
    at_s = _step(1) + g * at_c
    assert goals == FLAG_A | FLAG_B | FLAG_C  # the flags the masks let it reach
    assert V[loc("A"), 2, FLAG_A | FLAG_C] == pytest.approx(at_a)
    assert V[loc("C"), 1, FLAG_C] == pytest.approx(at_c)
    assert V[loc("S"), 0, 0] == pytest.approx(at_s)
    # C's flag already in (another agent's doing): the move to C gains nothing
    assert V[loc("S"), 0, FLAG_C] == pytest.approx(_step(0) + g * at_c)
    # holding all its flags, its part is over: one step, staying, the best it can do
    assert V[loc("B"), 3, FLAG_A | FLAG_B | FLAG_C] == pytest.approx(-CONFIG.battery_weight * CONFIG.idle_battery)
    # never in S once S_C is made (S in the mask state after it): never met, 0
    assert V[loc("S"), 1, 0] == 0.0
    assert allowed[loc("S"), 0].sum() == 2 and allowed[loc("S"), 1].sum() == 1  # stay and S_C; stay


def test_the_potential_follows_the_rewards_of_the_run(worlds):
    _, new = worlds
    cheap = TrainConfig(complete_reward=50.0, flag_reward=2.0, gamma=0.5)  # the completion reward is not counted
    V, _, _ = route.agent_values(new, 0, cheap)
    a = -0.1 + 2.0
    assert V[new.locations.index("S"), 0, 0] == pytest.approx(a + 0.5 * (a + 0.5 * a))


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_policy_route_writes_the_old_preferences_over_the_potential_in_every_state(worlds):
    old, new = worlds
    policy, _ = reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql", reuse_as="policy")
    routed, [report] = reuse.transfer(old, _old_tables(old, "iql", ROWS), new, "iql", reuse_as="policy-route",
                                      config=CONFIG)
    V, allowed, _ = route.agent_values(new, 0, CONFIG)
    keys = run.state_keys(new, "iql")
    N, M, P = V.shape
    assert len(routed.keys) == int(routed.used[0]) == routed.copied == N * M * P  # every state, none explored
    assert "route potential: " in report.note
    for k, r in policy.keys.items():  # a copied state: its old advantages (best 0, LEAD behind) plus phi
        prog, [part] = reuse._decode(reuse._Side(new, "iql"), k)
        ok = allowed[part.node, part.mask]
        q = policy.Q[r]
        want = np.where(ok, q - q[ok].max() + V[part.node, part.mask, prog], 0.0)
        assert routed.Q[routed.keys[k]].tolist() == pytest.approx(want.tolist())
    a = _key(new, "iql", "A", FLAG_A, 2)  # Algorithm 6: [0.4, 3.0, -] there; policy: A_B leads by LEAD
    phi = V[new.locations.index("A"), 2, FLAG_A]
    assert routed.Q[routed.keys[a]].tolist() == pytest.approx([0.4 - reuse.LEAD - 3.0 + phi, phi, 0.0])
    s = _key(new, "iql", "S", 0, 0)  # nothing copied at S: every allowed action starts at the potential
    assert s not in policy.keys
    loc_s = new.locations.index("S")
    phi = V[loc_s, 0, 0]
    assert routed.Q[routed.keys[s]].tolist() == pytest.approx(np.where(allowed[loc_s, 0], phi, 0.0).tolist())
    assert allowed[loc_s, 0].sum() == 2 and keys.P == 8


@pytest.mark.slow  # the tables are numba dictionaries: their first use compiles
def test_policy_route_is_for_iql_on_flag_progress(worlds):
    old, new = worlds
    with pytest.raises(run.RunError, match="for IQL"):
        reuse.transfer(old, _old_tables(old, "wolf", ROWS[:1]), new, "wolf", reuse_as="policy-route")
    with pytest.raises(run.RunError, match="counts visits"):
        route.check(dataclasses.replace(new, need=np.ones_like(new.need)), "iql")


@pytest.mark.slow
def test_a_run_over_the_route_potential_end_to_end(tmp_path, cli):
    new = _grid(tmp_path, "new", GRID_NEW)
    plain = ["--seeds", "2", "--episodes", "40", "--set", "max_steps=60", "--set", "policy_flags=1"]
    assert cli("masks", new, "-o", tmp_path / "new-out").exit_code == 0
    masks = ["--masks", tmp_path / "new-out" / "masks" / "masks.json"]
    r = cli("train", new, *plain, *masks, "--route-potential", "-o", tmp_path / "a")
    assert r.exit_code == 0, r.output
    assert "route potential (every state starts" in r.output
    folder = tmp_path / "a"
    doc = json.loads((folder / "route.json").read_text())
    assert doc["agents"]["r1"]["rows_added"] > 0
    assert json.loads((folder / "run.json").read_text())["config"]["reuse_exploit"] == 1
    with np.load(folder / "reuse" / "seed-0.npz") as z:
        start, copied = np.array(z["Q"]), int(z["copied_rows"])
    assert copied == len(start) == doc["agents"]["r1"]["rows_added"]
    assert (folder / "reuse" / "seed-0.npz").read_bytes() == (folder / "reuse" / "seed-1.npz").read_bytes()
    assert cli("train", new, *plain, *masks, "--route-potential", "-o", tmp_path / "b").exit_code == 0
    assert (folder / "metrics.csv").read_bytes() == (tmp_path / "b" / "metrics.csv").read_bytes()  # reproducible
    scratch = cli("train", new, *plain, *masks, "-o", tmp_path / "s")
    assert scratch.exit_code == 0
    assert (tmp_path / "s" / "metrics.csv").read_bytes() != (folder / "metrics.csv").read_bytes()
    r = cli("train", new, *plain, *masks, "--route-potential", "--algo", "teamq", "-o", tmp_path / "t")
    assert r.exit_code == 2 and "for IQL" in r.output and not (tmp_path / "t").exists()
    r = cli("train", new, *plain, *masks, "--route-potential", "--set", "reuse_exploit=0", "-o", tmp_path / "u")
    assert r.exit_code == 2 and "needs reuse_exploit=1" in r.output and not (tmp_path / "u").exists()
    r = cli("train", new, *plain, "--route-potential", "--no-masks", "-o", tmp_path / "v")
    assert r.exit_code == 2 and "strict masks" in r.output and not (tmp_path / "v").exists()
