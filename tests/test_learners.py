"""External learners: the masked environments as a learning task (rewards, termination, info), the
wrappers' registration and checkers, and the examples in examples/learners/ run as tests."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.masks import MaskTable, load

pytest.importorskip("pettingzoo")

from amarlc.masks.gymnasium import ENV_ID, SingleAgentEnv, make_single_agent  # noqa: E402
from amarlc.masks.pettingzoo import AbstractParallelEnv, masked_aec, parallel_env  # noqa: E402

LEARNERS = EXAMPLES / "learners"
MASKS = LEARNERS / "masks.json"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def table() -> MaskTable:
    return load(MASKS)


def without_task(table: MaskTable) -> MaskTable:
    doc = copy.deepcopy(table.document)
    del doc["task"]
    return MaskTable.from_document(doc)


def act(table, agent, name) -> int:
    return table.actions[agent].index(name)


def test_the_wrappers_pass_pettingzoos_and_gymnasiums_checkers(table):
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import api_test, parallel_api_test

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for mode in ("strict", "any-order", "permissive"):
            parallel_api_test(parallel_env(table, mode), num_cycles=60)
            api_test(masked_aec(AbstractParallelEnv(table), table, mode), num_cycles=60)
            for others in ("policy", "random"):
                check_env(make_single_agent(table, "r2", mode, others=others), skip_render_check=True)
        env = gymnasium.make(ENV_ID, table=str(MASKS), agent="r2")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.spec.id == ENV_ID == "amarlc/SingleAgent-v0"
    assert env.spec.entry_point == "amarlc.masks.gymnasium:make_single_agent"
    assert env.spec.kwargs["agent"] == "r2"
    assert SingleAgentEnv.__doc__ and SingleAgentEnv.step.__doc__ and SingleAgentEnv.action_masks.__doc__


def test_rewards_are_the_runners_and_the_episode_ends_when_the_mission_is_complete(table):
    """search and rescue, P3: r1 S_B; r2 S_D, D_E, E_F. Battery 8 | 9, 8, 8; flags B, E, F (two); the
    mission completes with four flags (r2's arrival in F). Defaults: battery_weight 0.1, idle 0.5,
    flag_reward 1, complete_reward 10."""
    env = parallel_env(table)
    obs, infos = env.reset(seed=0)
    assert env.unwrapped.task.complete == {"flags": sorted(env.unwrapped.task.flags), "at_least": 4}
    steps = [({"r1": act(table, "r1", "S_B"), "r2": act(table, "r2", "S_D")}, {"r1": -0.8 + 1, "r2": -0.9}),
             ({"r1": 0, "r2": act(table, "r2", "D_E")}, {"r1": -0.05, "r2": -0.8 + 1}),
             ({"r1": 0, "r2": act(table, "r2", "E_F")}, {"r1": -0.05 + 10, "r2": -0.8 + 2 + 10})]
    for k, (actions, expected) in enumerate(steps):
        obs, rewards, terms, truncs, infos = env.step(actions)
        assert rewards == pytest.approx(expected), k
        assert terms == dict.fromkeys(["r1", "r2"], k == 2) and not any(truncs.values())
    assert infos["r2"]["outcome"] == "complete" and infos["r2"]["complete"] and env.agents == []
    assert infos["r1"]["battery"] == pytest.approx(100 - 8 - 0.5 - 0.5)
    # the runner's options, under the same names
    env = parallel_env(table, flag_reward=5, battery_weight=0, complete_reward=0)
    env.reset(seed=0)
    _, rewards, *_ = env.step(steps[0][0])
    assert rewards == {"r1": 5.0, "r2": 0.0}
    with pytest.raises(ValueError, match="flag_reward must not be negative"):
        parallel_env(table, flag_reward=-1)


def test_a_visit_goal_pays_the_runners_visit_reward_and_policy_flags_delay_completion(table):
    task = {"flags": table.document["task"]["flags"], "visits": {"D": 2}, "complete": {"visited": "D", "at_least": 1}}
    env = parallel_env(table, task=task)
    env.reset(seed=0)
    env.step({"r1": 0, "r2": 0})
    # r2 enters D at time 2, which was never visited: (2 - 0) / 1; the mission completes
    _, rewards, terms, _, _ = env.step({"r1": 0, "r2": act(table, "r2", "S_D")})
    assert rewards["r2"] == pytest.approx(-0.9 + 2.0 + 10) and rewards["r1"] == pytest.approx(-0.05 + 10)
    assert all(terms.values())
    # policy_flags=1: complete only once B, E and F's flags (the rooms the policy visits) are collected
    env = parallel_env(table, task=task, policy_flags=1)
    assert env.unwrapped.policy_flag_names == ["flag_B", "flag_E", "flag_F_1", "flag_F_2"]
    env.reset(seed=0)
    _, _, terms, _, infos = env.step({"r1": act(table, "r1", "S_B"), "r2": act(table, "r2", "S_D")})
    assert not any(terms.values()) and infos["r2"]["flags"] == ["flag_B"]
    env.step({"r1": 0, "r2": act(table, "r2", "D_E")})
    _, _, terms, _, infos = env.step({"r1": 0, "r2": act(table, "r2", "E_F")})
    assert all(terms.values()) and infos["r1"]["outcome"] == "complete"


def test_truncation_at_the_horizon_and_termination_when_nothing_can_change(table):
    env = parallel_env(table, max_steps=4)
    env.reset(seed=0)
    for k in range(4):
        _, _, terms, truncs, infos = env.step({"r1": 0, "r2": 0})
    assert truncs == {"r1": True, "r2": True} and terms == {"r1": False, "r2": False}
    assert infos["r1"]["outcome"] == "truncated: max_steps" and env.agents == []
    # a task that cannot complete: once the masks leave no agent a move, the episode is over
    env = parallel_env(table, task={"complete": {"true": False}})
    env.reset(seed=0)
    moves = [("S_B", "S_D"), ("stay", "D_E"), ("stay", "E_F")]
    for k, (a1, a2) in enumerate(moves):
        _, _, terms, truncs, infos = env.step({"r1": act(table, "r1", a1), "r2": act(table, "r2", a2)})
        assert all(terms.values()) == (k == 2) and not any(truncs.values())
    assert infos["r2"]["outcome"] == "over: the masks leave no agent a move" and env.agents == []


def test_info_carries_each_agents_and_the_teams_costs_risk_and_the_verified_bounds(table):
    env = parallel_env(table)
    _, infos = env.reset(seed=0)
    assert infos["r2"]["costs"] == {"step": {"battery": 0.0, "risk": 0.0}, "episode": {"battery": 0.0, "risk": 0.0}}
    env.step({"r1": act(table, "r1", "S_B"), "r2": act(table, "r2", "S_D")})
    _, _, _, _, infos = env.step({"r1": 0, "r2": act(table, "r2", "D_E")})
    r1, r2 = infos["r1"], infos["r2"]
    assert r1["costs"] == {"step": {"battery": 0.0, "risk": 0.0}, "episode": {"battery": 8.0, "risk": 0.0}}
    assert r2["costs"]["step"] == pytest.approx({"battery": 8.0, "risk": 0.1})
    assert r2["costs"]["episode"] == pytest.approx({"battery": 17.0, "risk": 0.1})
    assert r2["team"]["step"] == pytest.approx({"battery": 8.0, "risk": 0.1})
    assert r2["team"]["episode"] == pytest.approx({"battery": 25.0, "risk": 0.1})
    risk = [b for b in r2["bounds"] if b["quantity"] == "risk"]
    assert {b["requirement"] for b in risk} == {"R1", "S1"}
    assert all(b["value"] == 0.2 and b["op"] == "<=" and b["kept"] == "every episode" for b in risk)
    assert all(b["episode"] == pytest.approx(0.1) and b["within"] for b in risk)
    visits_d = next(b for b in r2["bounds"] if b["quantity"] == "visits" and b["location"] == "D")
    assert visits_d["episode"] == 1 and visits_d["value"] == 4 and visits_d["within"]


def test_others_follow_the_selected_policy_act_at_random_or_call_the_users_function(table):
    env = make_single_agent(table, "r2")  # others="policy"
    env.reset(seed=0)
    _, _, _, _, info = env.step(0)
    assert env.env.unwrapped.location["r1"] == table.locations.index("B")  # the policy's S_B
    assert info["team"]["episode"]["battery"] == 8.0
    seen = []

    def mine(agent, observation, mask):
        seen.append((agent, int(observation), mask.tolist()))
        return 0

    env = make_single_agent(table, "r2", others=mine)
    env.reset(seed=0)
    env.step(act(table, "r2", "S_D"))
    assert seen == [("r1", table.locations.index("S"), table.monitor().mask("r1").tolist())]
    where = set()
    for seed in range(30):
        env = make_single_agent(table, "r2", others="random")
        env.reset(seed=seed)
        env.step(0)
        where.add(table.locations[env.env.unwrapped.location["r1"]])
    assert where == {"S", "B"}  # stay or the one move its mask allows
    with pytest.raises(ValueError, match="others must be"):
        make_single_agent(table, "r2", others="scripted")


def test_without_a_task_section_the_environment_says_so(table):
    bare = without_task(table)
    with pytest.warns(UserWarning, match="no task section"):
        env = parallel_env(bare)
    env.reset(seed=0)
    for a1, a2 in [("S_B", "S_D"), ("stay", "D_E"), ("stay", "E_F")]:
        _, rewards, terms, _, infos = env.step({"r1": act(table, "r1", a1), "r2": act(table, "r2", a2)})
    assert infos["r2"]["outcome"] == "over: the masks leave no agent a move" and not infos["r2"]["complete"]


def test_a_missing_optional_dependency_says_what_to_install():
    code = ("import importlib, sys\n"
            "pairs = (('amarlc.masks.pettingzoo', 'pettingzoo'), ('amarlc.masks.gymnasium', 'gymnasium'))\n"
            "for module, name in pairs:\n"
            "    saved = sys.modules.get(name); sys.modules[name] = None\n"
            "    try:\n"
            "        importlib.import_module(module)\n"
            "    except ImportError as e:\n"
            "        print(module, '|', e)\n"
            "    sys.modules.pop(module, None); sys.modules[name] = saved\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    lines = out.splitlines()
    assert [x.split(" | ")[0] for x in lines] == ["amarlc.masks.pettingzoo", "amarlc.masks.gymnasium"], out
    assert all("pip install 'amarlc[pettingzoo]'" in x for x in lines), out


def test_the_test_extra_pins_the_cpu_torch():
    text = (ROOT / "pyproject.toml").read_text()
    test_extra = text[text.index("\ntest = ["):]
    test_extra = test_extra[: test_extra.index("]") + 1]
    assert '"torch==2.13.0"' in test_extra and "sb3-contrib" in test_extra


# --- the examples ------------------------------------------------------------------------------------


def example(name: str):
    sys.path.insert(0, str(LEARNERS))
    try:
        return __import__(name)
    finally:
        sys.path.remove(str(LEARNERS))


def test_gymnasium_loop_with_sample_mask_keeps_the_bound_in_every_episode():
    rows = example("gymnasium_loop").run(episodes=60, mode="permissive")
    assert len(rows) == 60 and all(r["within"] for r in rows)
    assert max(r["risk"] for r in rows) <= rows[0]["bound"] + 1e-9 == 0.2 + 1e-9
    assert {r["outcome"] for r in rows} <= {"complete", "over: the masks leave no agent a move", "truncated: max_steps"}


@pytest.mark.slow
def test_pettingzoo_parallel_learner_learns_the_shortest_completion():
    mod = example("pettingzoo_learner")
    q, rows = mod.run(episodes=200)
    _, greedy = mod.run(20, seed=1, learn=False, q=q)
    assert all(r["within"] for r in rows + greedy)
    assert np.mean([r["steps"] for r in rows[:20]]) > 3.5  # exploring: waits between moves
    assert all(r["complete"] and r["steps"] == 3 and r["flags"] == 4 for r in greedy)  # learned: no waiting


@pytest.mark.slow
def test_maskable_ppo_learns_to_reach_the_policys_flags_within_the_bound():
    pytest.importorskip("sb3_contrib")
    mod = example("maskable_ppo")
    model, train_eps = mod.train(3000, seed=0)
    eval_eps = mod.evaluate(model, episodes=20)
    out = mod.figures(train_eps, eval_eps, policy_flags=4)
    assert out["training"]["episodes_over_a_bound"] == 0 and out["evaluation"]["episodes_over_a_bound"] == 0
    assert out["training"]["most_risk"] <= 0.2 + 1e-9 and out["evaluation"]["most_risk"] <= 0.2 + 1e-9
    first = out["training_first_tenth"]
    assert first["policy_flags_reached"] < 0.8 * first["episodes"]  # at first it waits at random, and runs out of time
    ev = out["evaluation"]
    assert ev["policy_flags_reached"] == ev["complete"] == 20 and ev["mean_steps"] == 3.0  # learned: no waiting


@pytest.mark.slow
def test_maskable_ppo_writes_its_picture_into_a_folder_not_over_the_tracked_one(tmp_path, monkeypatch, capsys):
    """Running the example leaves the README's maskable-ppo.png as it is: the picture goes into out/learners/
    (from where it runs), or into --out."""
    pytest.importorskip("sb3_contrib")
    mod = example("maskable_ppo")
    tracked = EXAMPLES / "learners" / "maskable-ppo.png"
    before = tracked.read_bytes()
    monkeypatch.chdir(tmp_path)
    assert mod.main(["--timesteps", "256", "--eval-episodes", "2"]) == 0
    assert (tmp_path / "out" / "learners" / "maskable-ppo.png").read_bytes()[:4] == b"\x89PNG"
    assert mod.main(["--timesteps", "256", "--eval-episodes", "2", "--out", str(tmp_path / "mine")]) == 0
    assert (tmp_path / "mine" / "maskable-ppo.png").exists()
    assert tracked.read_bytes() == before


@pytest.mark.slow
def test_the_examples_masks_are_what_the_compiler_writes(compiled_example):
    from amarlc.synthesis.masks import masks_document

    c = compiled_example("search-rescue/mission.req")
    fresh = json.loads(json.dumps(masks_document(c.masks)))
    assert "task" in fresh  # the compiler writes the section the environments' rewards need
    shipped = json.loads(MASKS.read_text())
    for doc in (fresh, shipped):
        doc.pop("amarlc")
        # where the mission was compiled (an absolute path in a fresh compile, relative in the shipped file)
        doc["mission"].pop("file"), doc["mission"].pop("domain")
    assert shipped == fresh
