"""The ground level refines the abstract model (issue 24): a user's own simulator under the masks, the
refinement rule (entering a passage commits its move), `ground_test` and the exact exploration of the grid."""

from __future__ import annotations

import copy
import functools
import textwrap

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.masks import MaskTable, MaskViolation
from amarlc.masks.ground import DELTAS, GRID_ACTIONS, WALL
from amarlc.masks.table import Monitor
from amarlc.synthesis.masks import masks_document

MAP = EXAMPLES / "search-rescue" / "search-rescue.map"
BOUND = 0.2  # R1 of mission-map.req, verified


@pytest.fixture(scope="module")
def grid_table(compiled_example):
    return MaskTable.from_document(masks_document(compiled_example("search-rescue/mission-map.req").masks))


def user_grid_class():
    """A PettingZoo grid world written here from the map's text alone, as a new user would: not amarlc's grid
    world. A robot stepping onto an `x` door cell is charged risk 0.1 (a simulator of unstable ground)."""
    from gymnasium import spaces
    from pettingzoo import ParallelEnv

    class UserGrid(ParallelEnv):
        metadata = {"name": "user_grid_v0"}

        def __init__(self, text: str):
            rows = [r for r in text.split("map\n", 1)[1].splitlines() if r.strip()]
            self.rows = [r.ljust(max(map(len, rows)), "#") for r in rows]
            self.possible_agents = ["r1", "r2"]
            self.start = {f"r{d}": self.find(str(d)) for d in (1, 2)}

        def find(self, ch):
            return next((r, c) for r, row in enumerate(self.rows) for c, x in enumerate(row) if x == ch)

        def kind(self, cell):
            r, c = cell
            inside = 0 <= r < len(self.rows) and 0 <= c < len(self.rows[0])
            return self.rows[r][c] if inside else "#"

        @functools.lru_cache(maxsize=None)
        def observation_space(self, agent):
            return spaces.Discrete(len(self.rows) * len(self.rows[0]))

        @functools.lru_cache(maxsize=None)
        def action_space(self, agent):
            return spaces.Discrete(5)

        def reset(self, seed=None, options=None):
            self.agents = list(self.possible_agents)
            self.cell = dict(self.start)
            self.t = 0
            return self.obs(), {a: {"cell": self.cell[a], "risk": 0.0} for a in self.agents}

        def obs(self):
            return {a: self.cell[a][0] * len(self.rows[0]) + self.cell[a][1] for a in self.agents}

        def step(self, actions):
            risk = dict.fromkeys(self.agents, 0.0)
            for a in self.agents:
                dr, dc = DELTAS[int(actions.get(a, 0))]
                nb = (self.cell[a][0] + dr, self.cell[a][1] + dc)
                if self.kind(nb) == "#":
                    continue
                if self.kind(nb) == "x" and nb != self.cell[a]:
                    risk[a] = 0.1  # unstable ground: charged on stepping onto it
                self.cell[a] = nb
            self.t += 1
            over = self.t >= 100
            infos = {a: {"cell": self.cell[a], "risk": risk[a]} for a in self.agents}
            out = self.obs(), dict(risk), dict.fromkeys(self.agents, False), dict.fromkeys(self.agents, over), infos
            if over:
                self.agents = []
            return out

    return UserGrid


def adversary(env, episodes: int, seed: int) -> np.ndarray:
    """Independent tabular Q-learners inside the masks, rewarded with the risk the simulator charges (they seek
    the most risk the masks let them take); per episode, the simulator's risk."""
    rng = np.random.default_rng(seed)
    Q: dict = {}
    out = []
    for e in range(episodes):
        obs, infos = env.reset(seed=e)
        total = 0.0
        while env.agents:
            keys = {a: (a, infos[a]["cell"]) for a in env.agents}
            acts = {}
            for a in env.agents:
                allowed = np.flatnonzero(obs[a]["action_mask"])
                q = Q.setdefault(keys[a], np.ones(5))  # optimistic: every action is tried
                acts[a] = int(rng.choice(allowed)) if rng.random() < 0.2 else \
                    int(rng.choice(allowed[q[allowed] == q[allowed].max()]))
            agents = list(env.agents)
            obs, rewards, _, truncs, infos = env.step(acts)
            for a in agents:
                total += infos[a]["risk"]
                nxt = Q.setdefault((a, infos[a]["cell"]), np.ones(5))
                target = rewards[a] + (0.0 if truncs[a] else 0.9 * nxt[np.flatnonzero(obs[a]["action_mask"])].max())
                Q[keys[a]][acts[a]] += 0.5 * (target - Q[keys[a]][acts[a]])
        out.append(total)
    return np.array(out)


@pytest.mark.parametrize("mode", ["strict", "permissive"])
def test_a_users_simulator_charging_on_the_door_keeps_the_verified_bound(grid_table, mode):
    """Issue 24: inside the masks, a robot could step onto an unstable door and back as often as it liked (no
    abstract move), so a simulator charging risk on stepping onto `x` went over the verified 0.2. Entering a
    passage now commits its move: an adversarial learner never exceeds the bound (it fails on the old rule)."""
    pytest.importorskip("pettingzoo")
    from amarlc.masks.pettingzoo import MaskedParallelEnv

    env = MaskedParallelEnv(user_grid_class()(MAP.read_text()), grid_table, mode, level="grid",
                            on_violation="raise")
    risk = adversary(env, episodes=150, seed=3)
    assert risk.max() <= BOUND + 1e-9, f"{int((risk > BOUND + 1e-9).sum())} of {len(risk)} episodes over the bound"
    assert risk.max() == pytest.approx(BOUND)  # the policy's own crossings: D-E and E-F


CORRIDORS = {"SA": ("S", "A"), "SB": ("S", "B"), "SD": ("S", "D"), "CD": ("C", "D"), "DE": ("D", "E"),
             "EF": ("E", "F")}
RISKY = {"SA", "CD", "DE", "EF"}


@pytest.mark.parametrize("mode", ["strict", "permissive"])
def test_a_users_own_world_through_table_ground_keeps_the_bound(mode):
    """A user's world of rooms and one-state corridors for search and rescue (graph masks, `TableGround`): its
    simulator charges 0.1 on stepping into a risky corridor. Random walks inside the masks never exceed the
    verified 0.2 nor what the monitor counted (the old rule let corridors be entered and left freely)."""
    from amarlc.masks import TableGround, load

    table = load(EXAMPLES / "learners" / "masks.json")
    adjacent = {room: [c for c, ends in CORRIDORS.items() if room in ends] for room in "SABCDEF"}
    adjacent.update({c: list(ends) for c, ends in CORRIDORS.items()})
    where = {s: (None if s in CORRIDORS else s) for s in adjacent}

    def successor(s, a):
        return adjacent[s][a - 1] if 0 < a <= len(adjacent[s]) else s

    ground = TableGround(table, where, successor, 4, mode)
    assert ground.check(list(where)) == []
    rng = np.random.default_rng(4)
    most = 0.0
    for _ in range(100):
        ground.reset()
        state, risk = dict.fromkeys(table.agents, "S"), 0.0
        for _ in range(60):
            for agent in table.agents:
                k = int(rng.choice(np.flatnonzero(ground.mask(agent, state[agent]))))
                nxt = successor(state[agent], k)
                if nxt in RISKY and state[agent] not in CORRIDORS:
                    risk += 0.1  # the user's simulator: charged on stepping into the corridor
                ground.observe(agent, nxt)
                state[agent] = nxt
            assert risk <= ground.monitor.total("risk") + 1e-9
        most = max(most, risk)
    assert most == pytest.approx(BOUND)


# --- ground_test ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["strict", "any-order", "permissive"])
def test_ground_test_passes_on_amarlcs_own_grid_and_abstract_environments(grid_table, mode):
    pytest.importorskip("pettingzoo")
    from amarlc.masks import ground_test
    from amarlc.masks.pettingzoo import AbstractParallelEnv, GridParallelEnv

    report = ground_test(GridParallelEnv(grid_table), grid_table, mode, episodes=20, adversarial=40)
    assert report.level == "grid" and report.most["risk"] == pytest.approx(BOUND)
    assert report.most_reported["risk"] == pytest.approx(BOUND)  # the simulator's own charges, the same
    assert "R1: risk <= 0.2: most 0.2" in report.text()
    report = ground_test(AbstractParallelEnv(grid_table), grid_table, mode, episodes=20, adversarial=40, steps=50)
    assert report.level == "abstract" and report.most["risk"] == pytest.approx(BOUND)


# The agents are named as the mission names them (the mask tables are keyed by those names), not "<descriptor>_<number>"
# as PettingZoo's api_test recommends: that recommendation is not part of the API it checks.
@pytest.mark.filterwarnings("ignore:We recommend agents to be named in the format:UserWarning")
def test_amarlcs_grid_simulator_passes_pettingzoos_api_tests(grid_table):
    pytest.importorskip("pettingzoo")
    from pettingzoo.test import api_test, parallel_api_test

    from amarlc.masks.pettingzoo import GridParallelEnv, grid_env, masked_aec

    parallel_api_test(GridParallelEnv(grid_table), num_cycles=300)
    parallel_api_test(grid_env(grid_table, "permissive"), num_cycles=300)
    api_test(masked_aec(GridParallelEnv(grid_table), grid_table, "strict", level="grid"), num_cycles=300)


def wrong_ground(table: MaskTable, cell: tuple[int, int], room: str) -> MaskTable:
    """The table with one cell of its grid said to be floor of `room`."""
    doc = copy.deepcopy(table.document)
    doc["ground"]["cells"][cell[0]][cell[1]] = doc["locations"].index(room)
    return MaskTable.from_document(doc)


def test_ground_test_fails_with_a_trace_on_a_wrong_ground_table(grid_table):
    """The risky S-A door at (4, 3) taken for floor of S: the masks let the robots step onto it freely, the
    simulator charges it, and ground_test shows the episode."""
    pytest.importorskip("pettingzoo")
    from amarlc.masks import GroundTestError, ground_test
    from amarlc.masks.pettingzoo import GridParallelEnv

    wrong = wrong_ground(grid_table, (4, 3), "S")
    with pytest.raises(GroundTestError) as info:
        ground_test(GridParallelEnv(grid_table), wrong, "strict", episodes=20, adversarial=40)
    text = str(info.value)
    assert "R1 (risk <= 0.2) exceeded" in text and "by the environment's own charges" in text
    assert text.count("-> (4, 3); the environment charged battery +8, risk +0.1") >= 3


def test_ground_test_fails_on_the_old_rule(grid_table, monkeypatch):
    """The grid monitor of the old rule (stepping back out of a passage free) under the wrapper: ground_test
    finds a ground trace the abstract one does not account for."""
    pytest.importorskip("pettingzoo")
    import amarlc.masks.pettingzoo as pz
    from amarlc.masks import GroundTestError, ground_test

    monkeypatch.setattr(pz, "GridMonitor", OldGridMonitor)
    with pytest.raises(GroundTestError, match="the ground trace incurs more than the abstract one|exceeded"):
        ground_test(pz.GridParallelEnv(grid_table), grid_table, "strict", episodes=20, adversarial=40)


def test_ground_test_fails_on_an_environment_the_masks_cannot_follow(grid_table):
    """A simulator whose robot slips (one step in two goes the other way) leaves the masks: MaskViolation, as a
    failure with the trace."""
    pytest.importorskip("pettingzoo")
    from amarlc.masks import GroundTestError, ground_test
    from amarlc.masks.pettingzoo import GridParallelEnv

    class Slippery(GridParallelEnv):
        def step(self, actions):
            flip = {0: 0, 1: 2, 2: 1, 3: 4, 4: 3}
            return super().step({a: flip[int(k)] if self.t % 2 else k for a, k in actions.items()})

    with pytest.raises(GroundTestError, match="cannot follow"):
        ground_test(Slippery(grid_table), grid_table, "strict", episodes=20, adversarial=0)


# --- the exact exploration ---------------------------------------------------------------------------------


def test_exploring_the_grid_finds_the_hole_of_the_old_rule_and_none_now(grid_table):
    """Every ground trace of the search-rescue grid under the masks: with the old grid monitor a cycle (into
    the D-E door and back) charges risk for ever; with the rule, the most is the policy's 0.2 in every mode."""
    from amarlc.masks import explore_ground

    old = explore_ground(grid_table, "strict", monitor=OldGridMonitor)
    assert old.most("risk") == np.inf
    trace = "\n".join(old.worst["risk"].trace)
    assert "repeated for ever" in trace and "enters passage 3 (battery +8, risk +0.1)" in trace
    assert "NOT KEPT" in old.text(grid_table)
    for mode in ("strict", "any-order", "permissive"):
        e = explore_ground(grid_table, mode)
        assert e.ok and e.most("risk") == pytest.approx(BOUND) and e.most("battery") == pytest.approx(33)
        assert all(ok for _, _, ok in e.bounds(grid_table))
        assert max(w.value for w in e.visits.values()) == 1
        abstract = grid_table.document["worst_case"]["strict" if mode == "strict" else "permissive"]
        assert all(e.most(q) <= abstract[q] + 1e-9 for q in grid_table.quantities)


# --- a passage joining three rooms -------------------------------------------------------------------------

THREE = """\
    mission "three rooms" uses "three.domain"
    G1: B shall be visited.
    R1: The expected risk until the mission is complete shall be at most 0.1.
    T1: Trade off battery against risk.
    S1: Select the policy with the least battery.
"""


def test_a_passage_joining_three_rooms_commits_the_first_allowed_move(write, tmp_path):
    """A door cell touching S, A and B: entering it from S commits the first move through it the mask allows
    (S_B, the policy's, the second of S_A and S_B); the robot must then go on into B. The runner's world (which
    takes the door node of that second gate) and GridMonitor agree."""
    from amarlc.experiments.masks import table_bounds
    from amarlc.front.mission import load_mission
    from amarlc.marl.conformance import check
    from amarlc.marl.world import build_world
    from amarlc.masks import GridMonitor, explore_ground
    from amarlc.pipeline import CompileOptions, prepare, verify

    write("three.map", """\
        legend
          "x" door risk 0.1
        map
        #######
        #A.x.B#
        ###S###
        ###1###
        #######
        """)
    write("three.domain", """\
        domain "three"
        locations S A B
        cost battery
        agent type robot
        agent r1: robot at S
        agents may stop
        routes from map "three.map" per step battery 1
        """)
    mission = write("three.req", textwrap.dedent(THREE))
    c = verify(prepare(mission, CompileOptions(storm_check=False, pictures=False)))
    table = MaskTable.from_document(masks_document(c.masks))
    door = next(p for p in table.document["ground"]["passages"] if len(p["rooms"]) == 3)
    assert sorted(door["rooms"]) == ["A", "B", "S"]
    gm = GridMonitor(table, "strict")
    assert gm.monitor.allowed_names("r1") == ["stay", "S_B"]
    assert [table.actions["r1"][j] for j in gm.through[(0, table.locations.index("S"), 0)]] == ["S_A", "S_B"]
    gm.observe("r1", (2, 3))  # under the door
    assert gm.mask("r1").tolist() == [1, 1, 1, 1, 1]  # up into the door: S_B is allowed
    gm.observe("r1", (1, 3))  # entering commits S_B
    assert [table.actions["r1"][j] for _, j, _ in gm.monitor.moves] == ["S_B"]
    assert gm.monitor.total("risk") == pytest.approx(0.1)
    assert gm.mask("r1").tolist() == [1, 1, 0, 0, 1]  # on into B (right), not back into S nor into A
    with pytest.raises(MaskViolation, match="goes on into B"):
        gm.observe("r1", (1, 2))
    for mode in ("strict", "permissive"):
        e = explore_ground(table, mode)
        assert e.ok and e.most("risk") == pytest.approx(0.1)
        world = build_world(load_mission(mission), table, mode, table_bounds(table))
        check(table, world, episodes=30, seed=2)


# --- the old rule, for the tests that show what it let through ----------------------------------------------


class OldGridMonitor:
    """The grid monitor before issue 24: the abstract move is entering another room, so stepping into a passage
    and back is free (amarlc/masks/ground.py at d00092d, with what exploring needs)."""

    actions = GRID_ACTIONS

    def __init__(self, table: MaskTable, mode: str = "strict"):
        self.table, self.cells, self.monitor = table, table.ground_cells, Monitor(table, mode)
        self.starts = {a: tuple(c) for a, c in table.document["ground"]["starts"].items()}
        self.via: dict = {}
        for i in range(len(table.agents)):
            for j in range(1, table.action_count[i]):
                key = (i, int(table.action_source[i, j]), int(table.action_target[i, j]),
                       int(table.action_passage[i, j]))
                self.via.setdefault(key, []).append(j)
        self.reset()

    def reset(self, cells=None):
        self.monitor.reset()
        self.cell = {a: tuple((cells or {}).get(a, self.starts[a])) for a in self.table.agents}
        self.passage = dict.fromkeys(self.table.agents)

    def code(self, cell):
        r, c = cell
        inside = 0 <= r < self.cells.shape[0] and 0 <= c < self.cells.shape[1]
        return int(self.cells[r, c]) if inside else WALL

    def _allows(self, i, target, passage, abstract):
        hits = self.via.get((i, int(self.monitor.location[i]), target, passage), [])
        return bool(hits) and bool(abstract[hits[0]])

    def mask(self, agent):
        t = self.table
        i = t.agent_index(agent)
        out = np.zeros(5, dtype=np.int8)
        out[0] = 1
        if self.monitor.damaged[i]:
            return out
        abstract = self.monitor.mask(agent)
        here, cur = int(self.monitor.location[i]), self.cell[agent]
        for k, (dr, dc) in enumerate(DELTAS[1:], start=1):
            code = self.code((cur[0] + dr, cur[1] + dc))
            if code == WALL:
                out[k] = 1
            elif code >= 0:
                out[k] = code == here or (self.code(cur) <= -2 and self._allows(i, code, -2 - self.code(cur), abstract))
            else:
                out[k] = self.code(cur) == code or any(r >= 0 and r != here and self._allows(i, int(r), -2 - code,
                                                                                              abstract)
                                                       for r in t.passage_rooms[-2 - code])
        return out

    def observe(self, agent, cell, damaged=False):
        cell = tuple(int(x) for x in cell)
        code, i = self.code(cell), self.table.agent_index(agent)
        if code <= -2:
            self.passage[agent] = -2 - code
        elif code != int(self.monitor.location[i]):
            p = self.passage[agent] if self.passage[agent] is not None else -1
            hits = self.via.get((i, int(self.monitor.location[i]), code, p), [])
            if not hits:
                raise MaskViolation("no route")
            self.monitor.step(agent, hits[0], damaged)
            self.passage[agent] = None
        else:
            self.passage[agent] = None
        self.cell[agent] = cell

    def state_key(self, agent):
        return self.passage[agent]

    def snapshot(self):
        m = self.monitor
        return (dict(self.cell), dict(self.passage), list(m.state), m.location.copy(), m.damaged.copy(),
                None if m.remaining is None else m.remaining.copy(), m.totals.copy(), m.visits.copy(), list(m.moves))

    def restore(self, snap):
        m = self.monitor
        cell, passage, state, location, damaged, remaining, totals, visits, moves = snap
        self.cell, self.passage = dict(cell), dict(passage)
        m.state, m.location, m.damaged = list(state), location.copy(), damaged.copy()
        m.remaining = None if remaining is None else remaining.copy()
        m.totals, m.visits, m.moves = totals.copy(), visits.copy(), list(moves)


# --- the command line ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("spec, says", [
    ("grid", "has no grid"),
    ("make", "takes 'grid' or 'module:factory'"),
    ("amarlc_no_such_module:make", "cannot import 'amarlc_no_such_module'"),
    ("{tmp}/envs.py:nothing", "has no callable 'nothing' (it has: broken, make, not_an_env)"),
    ("{tmp}/envs.py:broken", "envs.py:broken failed: RuntimeError: no simulator today"),
    ("{tmp}/envs.py:not_an_env", "returned int, not a PettingZoo parallel environment"),
    ("{tmp}/missing.py:make", "no such file"),
])
def test_check_ground_says_what_is_wrong_with_the_environment_named(cli, tmp_path, spec, says):
    (tmp_path / "envs.py").write_text(textwrap.dedent("""
        def make(table):
            from amarlc.masks.pettingzoo import AbstractParallelEnv
            return AbstractParallelEnv(table)
        def broken():
            raise RuntimeError("no simulator today")
        def not_an_env():
            return 3
    """))
    out = cli("masks", EXAMPLES / "learners" / "masks.json", "--check-ground", spec.format(tmp=tmp_path))
    assert out.exit_code == 2 and "error[E0808]: --check-ground: " in out.output and says in out.output, out.output


@pytest.mark.slow
def test_check_ground_on_the_command_line(cli, write, tmp_path):
    """`amarlc masks MISSION --check-ground grid` proves the bound on amarlc's grid and tests its simulator;
    `--check-ground file.py:factory` tests the user's environment, and exits 1 with the trace when it fails."""
    pytest.importorskip("pettingzoo")
    write("three.map", "legend\n  \"x\" door risk 0.1\nmap\n#######\n#A.x.B#\n###S###\n###1###\n#######\n")
    write("three.domain", "domain \"three\"\nlocations S A B\ncost battery\nagent type robot\nagent r1: robot at S\n"
                          "agents may stop\nroutes from map \"three.map\" per step battery 1\n")
    mission = write("three.req", textwrap.dedent(THREE))
    out = cli("masks", mission, "-o", tmp_path / "out", "--check-ground", "grid")
    assert out.exit_code == 0, out.output
    assert "R1: risk <= 0.1: most 0.1, kept" in out.output
    assert "ground test passed (strict, grid level): 200 episodes, 40,000 steps" in out.output
    assert "the most an episode incurred by the rule: battery 3, risk 0.1" in out.output
    (tmp_path / "envs.py").write_text(textwrap.dedent("""
        from amarlc.masks.pettingzoo import GridParallelEnv

        class Slippery(GridParallelEnv):  # every other step goes the other way
            def step(self, actions):
                flip = {0: 0, 1: 2, 2: 1, 3: 4, 4: 3}
                return super().step({a: flip[int(k)] if self.t % 2 else k for a, k in actions.items()})

        def make(table):
            return GridParallelEnv(table)

        def slippery(table):
            return Slippery(table)
    """))
    masks = tmp_path / "out" / "masks" / "masks.json"
    out = cli("masks", masks, "--check-ground", f"{tmp_path}/envs.py:make")
    assert out.exit_code == 0 and "ground test passed (any-order, grid level)" in out.output, out.output
    out = cli("masks", masks, "--check-ground", f"{tmp_path}/envs.py:slippery")
    assert out.exit_code == 1 and "ground test failed (strict, grid level" in out.output, out.output
    assert "the environment did something the masks cannot follow" in out.output
