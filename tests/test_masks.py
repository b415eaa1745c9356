"""Policy-to-mask tables: exploring at random inside them never breaks a verified bound."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.front.mission import load_mission
from amarlc.ir.formula import Reward
from amarlc.masks import AmbiguousMove, GridMonitor, MaskTable, MaskViolation, TableGround, load
from amarlc.masks.world import explore, room_budgets
from amarlc.pipeline import CompileOptions, describe_model, prepare, verify
from amarlc.synthesis.masks import build_masks, mask_files, masks_document

SCHEMA = Path(__file__).resolve().parent.parent / "amarlc" / "masks" / "schema.json"
SYNTHESISED = ["search-rescue/mission.req", "search-rescue/mission-map.req", "changed-search-rescue/mission.req",
               "infiltration/mission.req", "map-b/mission.req", "map-c/mission.req"]
MAP_A_MASKS = EXAMPLES / "map-a" / "masks.json"


def upper_bounds(mission_path: Path) -> list[tuple[str, str, str | None, float]]:
    """(requirement, quantity, location, bound) for every upper bound the mission states, read from
    the mission itself (not from the mask file, so a bound the masks forgot is still tested)."""
    mission = load_mission(mission_path, describe_model)
    out = []
    quantities = set(mission.domain.costs) | {"risk"}
    for req in mission.requirements:
        f = req.ir
        if (isinstance(f, Reward) and f.structure in quantities and req.bound is not None
                and req.bound.op in ("<=", "<")):
            out.append((req.id, f.structure, None, float(req.bound.value)))
        if req.kind == "selection":
            for c in req.details["constraints"]:
                if c["op"] in ("<=", "<") and c["name"] in quantities:
                    out.append((req.id, c["name"], None, c["value"]))
    for loc, cap in mission.caps.items():
        out.append(("cap", "visits", loc, cap))
    return out


def assert_within(e, bounds, what: str) -> None:
    for rid, quantity, loc, value in bounds:
        most = e.most_visits(loc) if quantity == "visits" else e.most(quantity)
        assert most <= value + 1e-9, \
            f"{what}: {rid} bounds {quantity} {loc or ''} by {value}, an episode reached {most}"


@pytest.fixture(scope="module")
def tables(compiled_example):
    out = {}
    for rel in SYNTHESISED:
        c = compiled_example(rel)
        assert c.masks is not None, c.mask_problem
        out[rel] = MaskTable.from_document(masks_document(c.masks))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("rel", SYNTHESISED)
@pytest.mark.parametrize("mode", ["strict", "permissive"])
def test_random_exploration_inside_the_masks_keeps_every_bound(tables, rel, mode):
    table = tables[rel]
    bounds = upper_bounds(EXAMPLES / rel)
    assert any(q == "risk" for _, q, _, _ in bounds)
    e = explore(table, mode, episodes=10_000, seed=7)
    assert e.moves.mean() > 1  # the explorers do move
    assert_within(e, bounds, f"{rel} ({mode})")


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["strict", "permissive"])
def test_map_a_masks_keep_the_bound(mode):
    """Map A takes 8.5 minutes and 14 GB to compile, beyond CI, so its masks are committed as
    `amarlc masks examples/map-a/mission.req` wrote them; here they are checked against the domain
    as it is now and explored."""
    doc = json.loads(MAP_A_MASKS.read_text())
    mission = load_mission(EXAMPLES / "map-a" / "mission.req", describe_model)
    actions = mission.domain.actions()
    for agent in doc["agents"]:
        mine = actions[agent["name"]]
        assert [a["name"] for a in agent["actions"]] == [a.name for a in mine]
        for entry, act in zip(agent["actions"][1:], mine[1:]):
            assert entry["risk"] == pytest.approx(float(act.risk))
            assert entry["costs"] == {c: pytest.approx(float(v)) for c, v in act.costs.items()}
    table = MaskTable.from_document(doc)
    e = explore(table, mode, episodes=10_000, seed=7)
    assert_within(e, upper_bounds(EXAMPLES / "map-a" / "mission.req"), f"map A ({mode})")
    assert e.most("risk") == pytest.approx(1.2)  # the selected policy's own risk: the masks allow all of it


@pytest.mark.slow
def test_a_static_room_mask_is_not_enough(tables, compiled_example):
    """The thesis's grey areas (Figure 4.13) as a mask: each agent may move among the rooms of its
    partition as often as it likes. Crossing a risky doorway twice doubles the risk."""
    broken = []
    for rel in SYNTHESISED:
        c = compiled_example(rel)
        policy = c.policies[c.front.selected]
        rooms = {a.name: {a.start, *policy.partition[a.name]} for a in c.mission.domain.agents}
        e = explore(tables[rel], "permissive", episodes=2_000, seed=3, budgets=room_budgets(tables[rel], rooms))
        for rid, quantity, loc, value in upper_bounds(EXAMPLES / rel):
            most = e.most_visits(loc) if quantity == "visits" else e.most(quantity)
            if most > value + 1e-9:
                broken.append((rel, rid, quantity, most, value))
    assert any(rel.startswith("search-rescue") and q == "risk" for rel, _, q, _, _ in broken), broken
    assert len({rel for rel, *_ in broken}) >= 3, broken


@pytest.mark.slow
def test_the_policy_moves_are_what_the_strict_masks_allow(compiled_example):
    c = compiled_example("search-rescue/mission.req")
    table = MaskTable.from_document(masks_document(c.masks))
    mon = table.monitor("strict")
    policy = c.policies[c.front.selected]
    for agent, steps in policy.moves.items():
        for step in steps:
            assert mon.allowed_names(agent) == ["stay", step.route]
            mon.moved(agent, step.source, step.target)
        assert mon.allowed_names(agent) == ["stay"]
    assert mon.total("risk") == pytest.approx(c.front.vertex(c.front.selected).values["risk"])
    with pytest.raises(MaskViolation, match="may not take"):
        mon.step("r1", "B_S")


@pytest.mark.slow
def test_permissive_masks_allow_any_order_within_budgets(compiled_example):
    c = compiled_example("map-b/mission.req")
    table = MaskTable.from_document(masks_document(c.masks))
    budgets = c.masks.budgets
    assert any(n > 1 for routes in budgets.values() for n in routes.values())  # patrols revisit
    mon = table.monitor("permissive")
    agent = table.agents[0]
    rng = np.random.default_rng(0)
    crossed: dict[str, int] = {}
    for _ in range(200):
        allowed = np.flatnonzero(mon.mask(agent))
        j = int(rng.choice(allowed))
        if j:
            name = table.actions[agent][j]
            crossed[name] = crossed.get(name, 0) + 1
        mon.step(agent, j)
    assert crossed and all(n <= budgets[agent][r] for r, n in crossed.items())


@pytest.mark.slow
def test_json_validates_against_the_schema_and_the_npz_agrees(compiled_example, tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    for rel in ["search-rescue/mission-map.req", "map-c/mission.req"]:
        files = mask_files(compiled_example(rel).masks)
        doc = json.loads(files["masks/masks.json"])
        jsonschema.validate(doc, schema)
        (tmp_path / "masks.npz").write_bytes(files["masks/masks.npz"])
        (tmp_path / "masks.json").write_text(files["masks/masks.json"])
        a, b = load(tmp_path / "masks.json"), load(tmp_path / "masks.npz")
        assert sorted(a.arrays()) == sorted(b.arrays())
        for key, value in a.arrays().items():
            assert np.array_equal(value, b.arrays()[key]), key
        for mode in ("strict", "permissive"):
            ea, eb = explore(a, mode, episodes=500, seed=1), explore(b, mode, episodes=500, seed=1)
            assert np.array_equal(ea.totals, eb.totals)
    bad = dict(doc, format="amarlc-masks/0")
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(dict(doc, agents=[dict(doc["agents"][0], name="not an id")]), schema)


@pytest.mark.slow
def test_the_same_masks_give_the_same_bytes(compiled_example):
    c = compiled_example("infiltration/mission.req")
    first = mask_files(c.masks)
    again = mask_files(build_masks(c.mission, c.prepared.source.encoded, c.front, c.chains))
    assert first == again


def test_masks_are_int8_with_stay_first(tables):
    for table in tables.values():
        for mode in ("strict", "permissive"):
            mon = table.monitor(mode)
            for agent in table.agents:
                m = mon.mask(agent)
                assert m.dtype == np.int8 and m[0] == 1 and table.actions[agent][0] == "stay"


JOINT_DOMAIN = """
    locations a b c
    cost battery
    agent r0 at a
    agent r1 at a
    agents may stop
    flags at b, c
    route a -> b: battery 1, damage 0.5
    route b -> c: battery 1
    route a -> c: battery 3
"""


def test_a_choice_that_depends_on_another_agent_gives_a_turn_by_turn_team_automaton(mission):
    """If r0 is damaged on its way to b, r1 must fetch c's flag; so r1's mask depends on r0."""
    m = mission(JOINT_DOMAIN, """
        G1: At least 2 of the 2 flags shall be collected.
        R1: The expected battery until the mission is complete shall be at most 3.5.
        T1: Trade off battery against risk.
    """)
    c = verify(prepare(m, CompileOptions(storm_check=False, pictures=False)))
    masks = c.masks
    assert masks is not None and not masks.factored
    assert "depends on the other agents" in masks.joint_reason
    doc = masks_document(masks)
    assert "turn-by-turn" in doc["strict"]["joint"]
    # budgets from different runs add up to 5 > 3.5 on one episode: no permissive mode
    assert doc["permissive"]["available"] is False and "R1" in doc["permissive"]["reason"]
    table = MaskTable.from_document(doc)
    with pytest.raises(ValueError, match="no permissive mode"):
        table.monitor("permissive")
    mon = table.monitor("strict")
    mover = next(a for a in table.agents if mon.allowed_names(a) == ["stay", "a_b"])
    other = next(a for a in table.agents if a != mover)
    assert mon.allowed_names(other) == ["stay"]  # turn by turn
    mon.moved(mover, "a", "b", damaged=True)
    assert mon.allowed_names(mover) == ["stay"]  # damaged: moves no more
    assert mon.allowed_names(other) == ["stay", "a_c"]
    mon.reset()
    mon.moved(mover, "a", "b")
    assert mon.allowed_names(mover) == ["stay", "b_c"] and mon.allowed_names(other) == ["stay"]
    e = explore(table, "strict", episodes=10_000, seed=2)
    assert e.most("battery") <= 4  # per episode at most the worst run of the policy
    mean = e.totals[:, table.quantities.index("battery")][e.moves == e.moves.max()].mean()
    assert mean == pytest.approx(3.0, abs=0.1)  # complete episodes: as the policy, 0.5 * 2 + 0.5 * 4


@pytest.mark.slow
def test_grid_masks_keep_the_bound_at_the_ground_level(compiled_example):
    """Random walks on the search-and-rescue grid, inside the ground masks: entering a passage only
    towards an allowed move, never more risk than the bound."""
    c = compiled_example("search-rescue/mission-map.req")
    table = MaskTable.from_document(masks_document(c.masks))
    rng = np.random.default_rng(5)
    deltas = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
    for mode in ("strict", "permissive"):
        gm = GridMonitor(table, mode)
        most = 0.0
        for _ in range(150):
            gm.reset()
            for _ in range(300):
                for agent in table.agents:
                    m = gm.mask(agent)
                    assert m.dtype == np.int8 and m[0] == 1
                    k = int(rng.choice(np.flatnonzero(m)))
                    r, col = gm.cell[agent]
                    nb = (r + deltas[k][0], col + deltas[k][1])
                    if gm.code(nb) != -1:
                        gm.observe(agent, nb)
            most = max(most, gm.monitor.total("risk"))
        assert 0 < most <= 0.2 + 1e-9
    with pytest.raises(MaskViolation):
        gm.reset()
        gm.observe("r1", gm.cell["r1"])
        wall = next((r, col) for r in range(table.ground_cells.shape[0]) for col in range(table.ground_cells.shape[1])
                    if table.ground_cells[r, col] == -1)
        gm.observe("r1", wall)


@pytest.mark.slow
def test_table_ground_for_a_user_world(compiled_example):
    """A user's own world: states 0..9 on a line, rooms by a table, actions stay/left/right."""
    c = compiled_example("search-rescue/mission.req")
    table = MaskTable.from_document(masks_document(c.masks))
    where = {0: "S", 1: "S", 2: None, 3: "B", 4: "B", 5: None, 6: "A"}

    def successor(s, a):
        return max(0, min(6, s + (0, -1, 1)[a]))

    ground = TableGround(table, where, successor, 3)
    assert ground.rooms_of[ground.passage_of[2]] == {"S", "B"}
    assert ground.mask("r1", 1).tolist() == [1, 1, 1]  # into the corridor towards B: S -> B is r1's move
    ground.observe("r1", 2)  # entering the corridor is the move (the refinement rule)
    assert ground.monitor.total("battery") == 8 and ground.monitor.allowed_names("r1") == ["stay"]
    assert ground.mask("r1", 2).tolist() == [1, 0, 1]  # on into B, not back into S
    with pytest.raises(MaskViolation, match="goes on into B"):
        ground.observe("r1", 1)
    ground.observe("r1", 3)
    assert ground.monitor.total("battery") == 8  # arriving costs nothing more
    assert ground.mask("r1", 3).tolist() == [1, 0, 1]  # back into the corridor would be B -> S: not allowed
    assert ground.mask("r1", 4).tolist() == [1, 1, 0]  # B -> A is not allowed
    with pytest.raises(ValueError, match="observe"):
        ground.mask("r1", 5)  # the monitor was never told r1 entered that corridor
    assert ground.check(range(7)) == []
    assert TableGround(table, {0: "S", 1: "B"}, lambda s, a: 1 - s, 1).check([0, 1]) == [0, 1]


def test_pettingzoo_and_gymnasium_checks(tables):
    pytest.importorskip("pettingzoo")
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import api_test, parallel_api_test

    from amarlc.masks.gymnasium import SingleAgentEnv
    from amarlc.masks.pettingzoo import AbstractParallelEnv, MaskedParallelEnv, masked_aec

    table = tables["search-rescue/mission.req"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for mode in ("strict", "permissive"):
            parallel_api_test(MaskedParallelEnv(AbstractParallelEnv(table), table, mode), num_cycles=100)
            api_test(masked_aec(AbstractParallelEnv(table), table, mode), num_cycles=100)
            check_env(SingleAgentEnv(MaskedParallelEnv(AbstractParallelEnv(table), table, mode), "r2"))
    env = SingleAgentEnv(MaskedParallelEnv(AbstractParallelEnv(table), table), "r2")
    obs, info = env.reset(seed=0)
    assert info["action_mask"].dtype == np.int8
    action = env.action_space.sample(mask=info["action_mask"])
    assert table.actions["r2"][action] in ("stay", "S_D")
    # an action the mask forbids becomes "stay", and the info says so
    _, _, _, _, info = env.step(table.actions["r2"].index("S_A"))
    assert info["shield"] == {"proposed": table.actions["r2"].index("S_A"), "executed": 0}
    assert info["location"] == "S"


@pytest.mark.slow
def test_masks_cli(cli, tmp_path):
    out = tmp_path / "sr"
    result = cli("masks", EXAMPLES / "search-rescue" / "mission.req", "-o", out, "--no-storm-check", "--show",
                 "--explore", "1000")
    assert result.exit_code == 0, result.output
    assert (out / "masks" / "masks.json").exists() and (out / "masks" / "masks.npz").exists()
    assert "r2 (starts at S)" in result.output and "strict:     S_D, then D_E, then E_F, then stay" in result.output
    assert "permissive: D_E x1, E_F x1, S_D x1 (any order)" in result.output
    assert "the most any accumulated: battery 33, risk 0.2" in result.output
    shown = cli("masks", out / "masks" / "masks.npz")
    assert shown.exit_code == 0 and "r1 (starts at S)" in shown.output
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    result = cli("masks", bad)
    assert result.exit_code == 2 and "not an amarlc mask file" in result.output


@pytest.mark.slow
def test_no_masks_when_the_verdict_is_do_not_deploy(cli, tmp_path):
    result = cli("masks", EXAMPLES / "map-b" / "mission-unreachable.req", "-o", tmp_path / "x", "--no-storm-check")
    assert result.exit_code == 1
    assert "no masks: the verdict is 'do not deploy'" in result.output


@pytest.mark.slow
def test_any_order_masks_always_leave_a_way_to_make_every_crossing():
    """any-order: the policy's crossings in any order, but never one that strands the rest, so
    every maximal episode makes all of them (visits and end positions are the policy's)."""
    import random

    table = load(MAP_A_MASKS)
    strict = table.monitor("strict")
    for _ in range(30):
        for a in table.agents:
            moves = np.flatnonzero(strict.mask(a)[1:]) + 1
            if len(moves):
                strict.step(a, int(moves[0]))
    stranded = {"any-order": 0, "permissive": 0}
    for mode in stranded:
        for e in range(200):
            m, rng = table.monitor(mode), random.Random(e)
            while True:
                options = [(a, j) for a in table.agents for j in np.flatnonzero(m.mask(a)[1:]) + 1]
                if not options:
                    break
                m.step(*rng.choice(options))
            if m.remaining[:, 1:].clip(0).sum() > 0:
                stranded[mode] += 1
            elif mode == "any-order":
                assert m.visits.tolist() == strict.visits.tolist()
                assert m.location.tolist() == strict.location.tolist()
            assert m.total("risk") <= 1.2 + 1e-9
    assert stranded["any-order"] == 0
    assert stranded["permissive"] > 0  # budgets alone can strand an agent


@pytest.mark.slow
def test_explore_rejects_unknown_modes_and_explores_any_order_as_the_monitor_does():
    """explore(table, mode): a misspelt mode is an error (it used to run as strict), and any-order runs the
    any-order masks: on map A every episode makes all of the policy's crossings (none is stranded, unlike
    permissive), which strict masks do too, but in other orders."""
    from amarlc.masks.world import explore

    table = load(MAP_A_MASKS)
    with pytest.raises(ValueError, match="mode must be one of"):
        explore(table, "any_order", episodes=10)
    with pytest.raises(ValueError, match="mode must be one of"):
        explore(table, "strickt", episodes=10)
    steps = 400
    strict = explore(table, "strict", episodes=300, steps=steps, seed=1)
    any_order = explore(table, "any-order", episodes=300, steps=steps, seed=1)
    permissive = explore(table, "permissive", episodes=300, steps=steps, seed=1)
    crossings = int(table.budget[:, 1:].clip(0).sum())
    assert (strict.moves == crossings).all()
    assert (any_order.moves == crossings).all()  # never stranded: every crossing is made
    assert (permissive.moves < crossings).any()  # budgets alone strand some episodes
    # every any-order episode visits each location as often as the policy does
    assert (any_order.visits == strict.visits[0]).all()
    assert any_order.most("risk") <= 1.2 + 1e-9


# two routes from a to b, the safer one first in the action order (a_b_lit < a_b_shortcut)
PARALLEL_DOMAIN = """
    locations a b c
    cost battery
    agent r0 at a
    agents may stop
    route lit: a -> b: battery 4, risk 0.01
    route shortcut: a -> b: battery 1, risk 0.2
    route b -> c: battery 1
"""


def parallel_table(mission, select: str) -> MaskTable:
    m = mission(PARALLEL_DOMAIN, f"""
        G1: c shall be visited.
        T1: Trade off battery against risk.
        S1: Select the policy with {select}.
    """)
    c = verify(prepare(m, CompileOptions(storm_check=False, pictures=False)))
    table = MaskTable.from_document(masks_document(c.masks))
    assert table.actions["r0"] == ["stay", "a_b_lit", "a_b_shortcut", "b_c"]
    return table


def test_a_move_between_locations_joined_by_two_routes_is_identified_exactly(mission):
    """The policy takes the safe route, listed first; an agent that takes the risky one must not be recorded
    as having taken the safe one (risk under-counted, budgets exceeded): the two locations alone are an
    error, the action says which route it was."""
    table = parallel_table(mission, "the least risk")
    for mode in ("strict", "permissive"):
        mon = table.monitor(mode)
        with pytest.raises(AmbiguousMove, match="2 routes from a to b .a_b_lit, a_b_shortcut."):
            mon.moved("r0", "a", "b")
        with pytest.raises(AmbiguousMove):
            mon.observe("r0", "b")
        with pytest.raises(MaskViolation, match="may not take a_b_shortcut"):
            mon.observe("r0", "b", action="a_b_shortcut")
        with pytest.raises(MaskViolation, match="a_b_lit, goes from a to b"):
            mon.observe("r0", "c", action="a_b_lit")
        assert mon.total("risk") == 0 and mon.location.tolist() == [0]  # nothing was recorded
        mon.observe("r0", "b", action=table.actions["r0"].index("a_b_lit"))
        mon.observe("r0", "c")  # one route from b to c: the locations are enough
        assert mon.total("risk") == pytest.approx(0.01) and mon.total("battery") == pytest.approx(5)
        assert mon.allowed_names("r0") == ["stay"]


def test_the_policys_second_route_between_two_locations_is_allowed(mission):
    """The policy takes the second of two routes from a to b (infiltration: C to I via h5, not h4): through
    the PettingZoo wrapper the move is the action passed on (it used to be taken as the first route and
    raise MaskViolation on an allowed move); an environment that took another one says so in its infos."""
    pytest.importorskip("pettingzoo")
    from amarlc.masks.pettingzoo import AbstractParallelEnv, MaskedParallelEnv

    table = parallel_table(mission, "the least battery whose risk is at most 0.3")
    shortcut, lit, b_c = (table.actions["r0"].index(a) for a in ("a_b_shortcut", "a_b_lit", "b_c"))
    for mode in ("strict", "permissive"):
        env = MaskedParallelEnv(AbstractParallelEnv(table), table, mode, on_violation="raise")
        obs, infos = env.reset(seed=0)
        assert obs["r0"]["action_mask"].tolist() == [1, 0, 1, 0]  # the shortcut only (and stay)
        _, _, _, _, infos = env.step({"r0": shortcut})
        assert infos["r0"]["location"] == "b" and infos["r0"]["action"] == shortcut
        env.step({"r0": b_c})
        assert env.monitor.total("risk") == pytest.approx(0.2) and env.monitor.total("battery") == pytest.approx(2)

    class Slippery(AbstractParallelEnv):
        """Takes the lit route when asked for the shortcut, and says so."""

        def step(self, actions):
            return super().step({a: lit if int(j) == shortcut else j for a, j in actions.items()})

    env = MaskedParallelEnv(Slippery(table), table, "strict")
    env.reset(seed=0)
    with pytest.raises(MaskViolation, match="may not take a_b_lit"):
        env.step({"r0": shortcut})


def test_table_ground_tells_parallel_corridors_apart(mission):
    """A user's world with two corridors from a to b: `route_of` names the route of each corridor; without it
    the move into b cannot be identified and the mask says so instead of guessing."""
    table = parallel_table(mission, "the least risk")  # the lit route, then b to c
    where = {"a": "a", "lit": None, "dark": None, "b": "b", "c": "c"}
    moves = {("a", 1): "lit", ("a", 2): "dark", ("lit", 1): "b", ("lit", 2): "a", ("dark", 1): "b", ("dark", 2): "a",
             ("b", 1): "c"}

    def successor(s, a):
        return moves.get((s, a), s)

    ground = TableGround(table, where, successor, 3, route_of={"lit": "lit", "dark": "shortcut"})
    assert ground.mask("r0", "a").tolist() == [1, 1, 0]  # into the lit corridor (the policy's move), not the dark
    with pytest.raises(MaskViolation, match="may not take a_b_shortcut"):
        ground.observe("r0", "dark")  # entering the corridor is its move
    ground.observe("r0", "lit")
    assert ground.monitor.total("risk") == pytest.approx(0.01)  # incurred on entering it
    assert ground.mask("r0", "lit").tolist() == [1, 1, 0]  # on into b, not back into a
    for s in ("b", "c"):
        ground.observe("r0", s)
    assert ground.monitor.total("risk") == pytest.approx(0.01)
    with pytest.raises(AmbiguousMove):
        TableGround(table, where, successor, 3).mask("r0", "a")


@pytest.mark.slow
def test_infiltration_random_episodes_through_the_wrapper_keep_to_the_masks(compiled_example):
    """Infiltration: r1's moves from C to I go through h4 or h5. Random episodes inside the masks through
    MaskedParallelEnv(AbstractParallelEnv(table), table) raise nothing (the third step used to raise
    MaskViolation on the policy's own move via h5) and accumulate what the environment charged."""
    pytest.importorskip("pettingzoo")
    from amarlc.masks.pettingzoo import AbstractParallelEnv, MaskedParallelEnv

    table = MaskTable.from_document(masks_document(compiled_example("infiltration/mission.req").masks))
    assert {"C_I_h4", "C_I_h5"} <= set(table.actions["r1"])
    with pytest.raises(AmbiguousMove):
        table.monitor("strict").moved("r1", "C", "I")
    rng = np.random.default_rng(11)
    for mode in ("strict", "permissive"):
        env = MaskedParallelEnv(AbstractParallelEnv(table, max_steps=30, reward="costs"), table, mode,
                                on_violation="raise")
        used = set()
        for episode in range(150):
            obs, _ = env.reset(seed=episode)
            charged = 0.0
            while env.agents:
                actions = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
                obs, rewards, _, _, infos = env.step(actions)
                charged -= sum(rewards.values())
                used |= {table.actions[a][i["action"]] for a, i in infos.items()}
            assert env.monitor.total("risk") <= 0.3 + 1e-9
            totals = sum(env.monitor.total(q) for q in table.quantities)
            assert totals == pytest.approx(charged)
        assert "C_I_h5" in used
