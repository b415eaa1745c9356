"""PettingZoo environments under amarlc's masks (needs the `pettingzoo` extra).

`AbstractParallelEnv(table)` is the abstract mission as a learning task: each agent's action is
one of its table actions (0 = stay), rewarded as amarlc's runner rewards its learners (visits,
flags, battery, damage, completion: `TaskRewards`, the runner's defaults), terminated when the
mission is complete or over, truncated after `max_steps` steps. What the mission asks for comes
from the mask file's `task` section (`Task`), or from `task=...`.

`MaskedParallelEnv(env, table)` wraps any PettingZoo parallel environment whose agents are the
mask table's agents. Each observation becomes `{"observation": ..., "action_mask": int8}` (the
PettingZoo convention; `infos[agent]["action_mask"]` holds the same array), and every action is
checked against the mask before the environment sees it: one the mask forbids is replaced by
"stay" (`infos[agent]["shield"]` says so), or raises `MaskViolation` with `on_violation="raise"`,
so a learner that ignores the mask still cannot break the guarantee. `infos[agent]` also carries
the step's and the episode's costs and risk, the agent's (`"costs"`) and the team's (`"team"`),
and every verified bound with the episode's value (`"bounds"`). The wrapper learns where agents
are from the environment's infos, by this convention:

- `level="abstract"`: the environment's actions are the table's actions for that agent, and
  `infos[agent]["location"]` names its location (`"damaged": True` when it arrived damaged). A
  change of location is the move of the action the wrapper passed on, unless the environment says
  which action it took in `infos[agent]["action"]` (index or name; say it when the environment may
  take another action than the one it was given, e.g. one of two hallways joining the same rooms);
- `level="grid"`: actions are stay, up, down, left, right on the mask table's grid, and
  `infos[agent]["cell"]` is the agent's (row, column).

`parallel_env(table, mode, ...)` builds both at once; `GridParallelEnv(table)` is amarlc's own grid
simulator of a table with a grid (following the refinement rule, docs/masks.md), `grid_env(table, mode)`
the same under the masks; `masked_aec(...)` gives the AEC (turn-based) API of the same environment.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
    from pettingzoo.utils import BaseParallelWrapper
    from pettingzoo.utils.conversions import parallel_to_aec
except ImportError as exc:  # pragma: no cover - exercised in a subprocess by the tests
    raise ImportError(f"amarlc.masks.pettingzoo needs PettingZoo and Gymnasium ({exc.name} is not installed): "
                      "pip install 'amarlc[pettingzoo]' (or 'amarlc-masks[pettingzoo]' for the masks runtime "
                      "alone)") from None

from amarlc.masks.ground import DELTAS, GRID_ACTIONS, GridMonitor
from amarlc.masks.modes import MaskMode
from amarlc.masks.rule import GridLedger
from amarlc.masks.table import MaskTable, MaskViolation, Monitor, load

# --- the mission's task ------------------------------------------------------------------------------


@dataclass(frozen=True)
class TaskRewards:
    """What the abstract environment pays, with the defaults of amarlc's runner (`amarlc train`,
    docs/runner.md, amarlc/marl/config.py), under the same names:

    - visits: an agent arriving at a location that still needs visits (the completion condition asks
      for them) gets `steps since the location was last visited (or since the start) / times visited`;
    - `flag_reward` per new flag, to the agent that collects it (on entering the flag's location);
    - minus `battery_weight` per unit of battery used (the route's battery cost, `idle_battery` per
      step while staying), to the agent using it; an agent starts with `battery` units and stops at 0;
    - minus `damage_penalty` to an agent that arrives damaged;
    - `complete_reward` to every acting agent when the mission completes;
    - `policy_flags=1`: the mission completes only once the flags in the locations the selected
      policy visits are collected too (the flags the masks let the team reach).
    """

    battery: float = 100.0
    idle_battery: float = 0.5
    battery_weight: float = 0.1
    damage_penalty: float = 10.0
    flag_reward: float = 1.0
    complete_reward: float = 10.0
    policy_flags: int = 0

    def __post_init__(self):
        for f in fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"{f.name} must not be negative")
        if self.battery <= 0:
            raise ValueError("battery must be positive")
        if self.policy_flags not in (0, 1):
            raise ValueError("policy_flags is 0 or 1")


@dataclass
class Task:
    """What the mission asks for, as the mask file's optional `task` section says it:

    ```json
    "task": {"flags": {"flag_A": "A", "flag_F_1": "F"},      // each flag's location
             "visits": {"A": 3},                              // visits the completion condition asks for
             "complete": {"flags": ["flag_A", "flag_F_1"], "at_least": 2}}
    ```

    `complete` is a condition: `{"true": bool}`, `{"visited": L, "at_least": n}`, `{"flags": [...],
    "at_least": n}`, `{"agents": [...], "at": [L, ...], "op": ">=" | "<=" | "=", "n": k}`, `{"agents":
    [...], "damaged": true, "op": ..., "n": k}`, `{"not": c}`, `{"all": [c, ...]}`, `{"any": [c, ...]}`;
    null when not known (the episode then never completes: it ends when it is over or at the horizon).
    """

    flags: dict[str, str] = field(default_factory=dict)
    visits: dict[str, int] = field(default_factory=dict)
    complete: dict | None = None

    @classmethod
    def from_document(cls, doc: dict) -> "Task":
        return cls(dict(doc.get("flags") or {}), {k: int(v) for k, v in (doc.get("visits") or {}).items()},
                   doc.get("complete"))

    @classmethod
    def of(cls, table: MaskTable) -> "Task | None":
        """The task the table's file carries; for a grid table without one, its flags (no goal)."""
        doc = table.document or {}
        if doc.get("task") is not None:
            return cls.from_document(doc["task"])
        ground = doc.get("ground") or {}
        if ground.get("flags") and table.ground_cells is not None:
            return cls({f["name"]: table.locations[int(table.ground_cells[f["cell"][0], f["cell"][1]])]
                        for f in ground["flags"]})
        return None

    def holds(self, state: "_State", c: dict | None = None) -> bool:
        """Whether the completion condition holds in the state (False when there is none)."""
        c = self.complete if c is None else c
        if c is None:
            return False
        if "true" in c:
            return bool(c["true"])
        if "visited" in c:
            return int(state.visits[state.loc[c["visited"]]]) >= int(c["at_least"])
        if "flags" in c:
            return len(state.collected & set(c["flags"])) >= int(c["at_least"])
        if "not" in c:
            return not self.holds(state, c["not"])
        if "all" in c:
            return all(self.holds(state, x) for x in c["all"])
        if "any" in c:
            return any(self.holds(state, x) for x in c["any"])
        if "agents" in c:
            if c.get("damaged"):
                count = sum(bool(state.damaged[a]) for a in c["agents"])
            else:
                where = {state.loc[x] for x in c["at"]}
                count = sum(state.location[a] in where for a in c["agents"])
            n = int(c["n"])
            return count >= n if c["op"] == ">=" else count <= n if c["op"] == "<=" else count == n
        raise ValueError(f"unknown condition in the task section: {c!r}")


def policy_locations(table: MaskTable) -> set[str]:
    """The locations the selected policy visits: every agent's start and the target of every move its
    strict automaton allows from its initial state on."""
    out = {table.locations[int(s)] for s in table.start}
    for comp in table.components:
        seen, todo = {comp.initial}, [comp.initial]
        while todo:
            s = todo.pop()
            for c, i in enumerate(comp.agents):
                for j in np.flatnonzero(comp.allowed[s, c, 1:]) + 1:
                    out.add(table.locations[int(table.action_target[i, j])])
                    for s2 in comp.next[s, c, j]:
                        if s2 >= 0 and int(s2) not in seen:
                            seen.add(int(s2))
                            todo.append(int(s2))
    return out


@dataclass
class _State:
    loc: dict[str, int]
    location: dict[str, int]
    damaged: dict[str, bool]
    visits: np.ndarray
    collected: set[str]


# --- the abstract mission ---------------------------------------------------------------------------


class AbstractParallelEnv(ParallelEnv):
    """The abstract mission as a learning task, one step = every agent takes one of its table actions.

    Observation: the agent's location (index into `table.locations`). Action: an index into
    `table.actions[agent]` (0 = stay); a route not starting where the agent is does nothing, and a
    damaged or depleted agent does nothing. A move arrives in the same step; it leaves the agent
    damaged with the route's damage probability.

    Rewards (`reward="task"`, the default): `TaskRewards` (the runner's, with its defaults; pass any of
    its fields as keyword arguments, e.g. `policy_flags=1`). `reward="costs"`: minus the move's costs
    and risk (the quantities the masks bound).

    Terminated (every agent at once) when the mission is complete (the task's completion condition,
    and with `policy_flags=1` the policy's flags too) or over: no agent can act any more (damaged or
    out of battery), or, under `MaskedParallelEnv`, no agent's mask allows a move. Truncated after
    `max_steps` steps (default 50; the selected policy of search and rescue needs 3).

    `task`: a `Task` (or its JSON dict, or a path to a masks.json); by default the table's own `task`
    section. Without one the episode cannot complete (a warning says so).
    """

    metadata = {"name": "amarlc_abstract_v1", "render_modes": ["ansi"]}

    def __init__(self, table: MaskTable | str | Path, max_steps: int = 50, render_mode: str | None = None,
                 task: Task | dict | None = None, reward: str = "task", **rewards):
        if not isinstance(table, MaskTable):
            table = load(table)
        if reward not in ("task", "costs"):
            raise ValueError("reward must be 'task' (the runner's rewards) or 'costs' (minus costs and risk)")
        if max_steps < 1:
            raise ValueError("max_steps must be at least 1")
        self.table = table
        self.max_steps = int(max_steps)
        self.render_mode = render_mode
        self.reward_kind = reward
        self.rewards = TaskRewards(**rewards)
        if isinstance(task, dict):
            task = Task.from_document(task)
        self.task = task if task is not None else Task.of(table)
        if self.task is None or self.task.complete is None:
            warnings.warn("the mask table carries no task section (compile the mission again with this amarlc, "
                          "or pass task=...): episodes end only when the mission is over or at max_steps",
                          stacklevel=2)
        self.possible_agents = list(table.agents)
        self.agents: list[str] = []
        self._loc = {name: k for k, name in enumerate(table.locations)}
        self._flags_at: dict[int, list[str]] = {}
        for flag, where in (self.task.flags if self.task else {}).items():
            self._flags_at.setdefault(self._loc[where], []).append(flag)
        places = {self._loc[x] for x in policy_locations(table)}
        self.policy_flag_names = sorted(f for k, fs in self._flags_at.items() if k in places for f in fs)
        self._need = np.zeros(len(table.locations), dtype=int)
        for where, n in (self.task.visits if self.task else {}).items():
            self._need[self._loc[where]] = n
        q = [x for x in table.quantities if x != "risk"]
        self._battery_q = table.quantities.index("battery" if "battery" in q else q[0]) if q else None
        self._rng = np.random.default_rng()
        self.t = 0

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Discrete(len(self.table.locations))

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(int(self.table.action_count[self.table.agent_index(agent)]))

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.t = 0
        self.location = {a: int(self.table.start[i]) for i, a in enumerate(self.possible_agents)}
        self.damaged = dict.fromkeys(self.possible_agents, False)
        self.battery = dict.fromkeys(self.possible_agents, float(self.rewards.battery))
        self.taken = dict.fromkeys(self.possible_agents, 0)
        self.visits = np.zeros(len(self.table.locations), dtype=int)
        self.last_visit = np.zeros(len(self.table.locations), dtype=int)
        self.collected: set[str] = set()
        self.complete = False
        self.outcome = ""
        self._stuck = False
        return {a: np.int64(self.location[a]) for a in self.agents}, {a: self._info(a) for a in self.agents}

    def _info(self, agent) -> dict:
        return {"location": self.table.locations[self.location[agent]], "damaged": self.damaged[agent],
                "action": self.taken[agent], "battery": self.battery[agent], "flags": sorted(self.collected),
                "complete": self.complete}

    def _active(self, agent) -> bool:
        return not self.damaged[agent] and self.battery[agent] > 1e-9

    def mission_complete(self) -> bool:
        """The task's completion condition holds (and, with policy_flags=1, the policy's flags are collected)."""
        if self.task is None:
            return False
        wants_flags = bool(self.rewards.policy_flags and self.policy_flag_names)
        if self.task.complete is None and not wants_flags:
            return False
        state = _State(self._loc, self.location, self.damaged, self.visits, self.collected)
        if self.task.complete is not None and not self.task.holds(state):
            return False
        return not wants_flags or set(self.policy_flag_names) <= self.collected

    def step(self, actions):
        t, r = self.table, self.rewards
        rewards = dict.fromkeys(self.agents, 0.0)
        acted = {a: self._active(a) for a in self.agents}
        for agent in self.agents:
            j = int(actions.get(agent, 0))
            i = t.agent_index(agent)
            self.taken[agent] = 0
            if not acted[agent]:
                continue
            moves = j != 0 and t.action_source[i, j] == self.location[agent]
            if self.reward_kind == "costs":
                if moves:
                    rewards[agent] = -float(t.action_quantity[i, j].sum())
            else:
                used = float(t.action_quantity[i, j, self._battery_q]) if moves and self._battery_q is not None \
                    else (0.0 if moves else r.idle_battery)
                self.battery[agent] = max(0.0, self.battery[agent] - used)
                rewards[agent] -= r.battery_weight * used
            if not moves:
                continue
            self.taken[agent] = j
            k = int(t.action_target[i, j])
            self.location[agent] = k
            before = int(self.visits[k])
            self.visits[k] += 1
            hurt = bool(self._rng.random() < t.action_damage[i, j])
            self.damaged[agent] = hurt
            if self.reward_kind == "task":
                if self._need[k] > 0 and before < self._need[k]:
                    rewards[agent] += (self.t + 1 - self.last_visit[k]) / (before + 1.0)
                fresh = [f for f in self._flags_at.get(k, ()) if f not in self.collected]
                rewards[agent] += r.flag_reward * len(fresh)
                if hurt:
                    rewards[agent] -= r.damage_penalty
            self.collected |= set(self._flags_at.get(k, ()))
            self.last_visit[k] = self.t + 1
        self.t += 1
        self.complete = self.mission_complete()
        if self.complete and self.reward_kind == "task":
            for agent in self.agents:
                if acted[agent]:
                    rewards[agent] += r.complete_reward
        over = not any(self._active(a) for a in self.agents)
        ended = self.complete or over
        truncated = not ended and self.t >= self.max_steps
        self.outcome = ("complete" if self.complete else "over: no agent can act" if over
                        else "truncated: max_steps" if truncated else "")
        obs = {a: np.int64(self.location[a]) for a in self.agents}
        infos = {a: self._info(a) for a in self.agents}
        for a in infos:
            infos[a]["outcome"] = self.outcome
        terminations = dict.fromkeys(self.agents, ended)
        truncations = dict.fromkeys(self.agents, truncated)
        if ended or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def end(self, why: str) -> None:
        """End the episode now (the masks leave no agent a move): the last step's agents terminate."""
        self.outcome = why
        self.agents = []

    def render(self):
        if self.render_mode == "ansi":
            return ", ".join(f"{a} at {self.table.locations[self.location[a]]}" for a in self.possible_agents)
        return None

    def close(self):
        pass

    def state(self):
        return np.array([self.location[a] for a in self.possible_agents], dtype=np.int64)


# --- the grid ---------------------------------------------------------------------------------------------


class GridParallelEnv(ParallelEnv):
    """amarlc's own grid simulator, from a mask table's grid (its `ground` section): a simulator that follows the
    refinement rule (docs/masks.md, "Ground level"), the reference for one's own.

    Actions: stay, up, down, left, right (walking into a wall changes nothing). Observation: the agent's cell as
    one number, row * width + column. An agent entering a passage from a room incurs the passage's attributes,
    its route's costs, risk and damage (`rule.GridLedger`: the most over the routes from the room it was last
    in through that passage), and is damaged with the route's damage probability (it then no longer moves);
    stepping back out of a passage is possible, as in any simulator: the masks forbid it. A flag is collected
    by stepping on its cell (`flag_reward`, 1, to that agent; minus `damage_penalty`, 10, to an agent damaged).
    Terminated when every flag is collected (a map with flags) or no agent can move; truncated after
    `max_steps` steps.

    `infos[agent]`: `cell`, `damaged`, `charged` ({quantity: what the step incurred}, by the rule), `flags`
    (the team's, collected so far).
    """

    metadata = {"name": "amarlc_grid_v1", "render_modes": ["ansi"]}

    def __init__(self, table: MaskTable | str | Path, max_steps: int = 200, flag_reward: float = 1.0,
                 damage_penalty: float = 10.0, render_mode: str | None = None):
        if not isinstance(table, MaskTable):
            table = load(table)
        if table.ground_cells is None:
            raise ValueError("this mask table has no grid (its domain's routes do not come from a map)")
        if max_steps < 1:
            raise ValueError("max_steps must be at least 1")
        self.table = table
        self.max_steps, self.flag_reward, self.damage_penalty = int(max_steps), flag_reward, damage_penalty
        self.render_mode = render_mode
        ground = (table.document or {}).get("ground") or {}
        if "starts" not in ground:
            raise ValueError("GridParallelEnv needs the table read from masks.json (its ground section: the start "
                             "cells and the flags)")
        self.starts = {a: tuple(ground["starts"][a]) for a in table.agents}
        self.flag_cells = {tuple(f["cell"]): f["name"] for f in ground.get("flags", [])}
        self.possible_agents = list(table.agents)
        self.agents: list[str] = []
        self.ledger = GridLedger(table)
        self.height, self.width = table.ground_cells.shape
        self._rng = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Discrete(int(self.height * self.width))

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(len(GRID_ACTIONS))

    def _obs(self):
        return {a: np.int64(self.cell[a][0] * self.width + self.cell[a][1]) for a in self.agents}

    def _info(self, agent, charged=None):
        zero = dict.fromkeys(self.table.quantities, 0.0)
        return {"cell": self.cell[agent], "damaged": self.damaged[agent], "charged": charged or zero,
                "flags": sorted(self.collected)}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.cell = dict(self.starts)
        self.damaged = dict.fromkeys(self.agents, False)
        self.collected: set[str] = set()
        self.t = 0
        self.ledger.reset(self.cell)
        return self._obs(), {a: self._info(a) for a in self.agents}

    def step(self, actions):
        rewards = dict.fromkeys(self.agents, 0.0)
        charged = {}
        for agent in self.agents:
            k = int(actions.get(agent, 0))
            charged[agent] = dict.fromkeys(self.table.quantities, 0.0)
            if self.damaged[agent] or k == 0:
                continue
            r, c = self.cell[agent]
            nb = (r + DELTAS[k][0], c + DELTAS[k][1])
            if self.ledger.code(nb) == -1:
                continue
            got = self.ledger.step(agent, nb)
            charged[agent] = {q: float(v) for q, v in zip(self.table.quantities, got.quantities)}
            self.cell[agent] = nb
            if got.damage > 0 and self._rng.random() < got.damage:
                self.damaged[agent] = True
                rewards[agent] -= self.damage_penalty
            flag = self.flag_cells.get(nb)
            if flag is not None and flag not in self.collected:
                self.collected.add(flag)
                rewards[agent] += self.flag_reward
        self.t += 1
        ended = bool(self.flag_cells) and len(self.collected) == len(self.flag_cells) or all(self.damaged.values())
        truncated = not ended and self.t >= self.max_steps
        obs = self._obs()
        infos = {a: self._info(a, charged[a]) for a in self.agents}
        terms, truncs = dict.fromkeys(self.agents, ended), dict.fromkeys(self.agents, truncated)
        if ended or truncated:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode == "ansi":
            return ", ".join(f"{a} at {self.cell[a]}" for a in self.possible_agents)
        return None

    def close(self):
        pass


# --- masks on any parallel environment ------------------------------------------------------------------


class MaskedParallelEnv(BaseParallelWrapper):
    """A parallel environment whose agents see, and must keep to, amarlc's masks.

    `infos[agent]` gains: `action_mask`; `shield` when a forbidden action was replaced by stay;
    `costs` = {"step": {quantity: value}, "episode": {...}} (the agent's own costs and risk, from the
    abstract moves it made); `team` = the same for the whole team; `bounds` = one entry per bound the
    masks keep (the mask file's `bounds`: requirement, quantity, op, value, location for visit caps,
    `kept`, what the masks keep in this mode) with `episode`, the episode's value so far, and `within`,
    whether it is inside the bound (it always is under the masks: that is the guarantee).
    """

    def __init__(self, env: ParallelEnv, table: MaskTable, mode: str = MaskMode.strict, level: str = "abstract",
                 on_violation: str = "stay"):
        super().__init__(env)
        if level not in ("abstract", "grid"):
            raise ValueError("level must be 'abstract' or 'grid'")
        if on_violation not in ("stay", "raise"):
            raise ValueError("on_violation must be 'stay' (replace the action by stay) or 'raise'")
        self.on_violation = on_violation
        missing = set(env.possible_agents) - set(table.agents)
        if missing:
            raise ValueError(f"the mask table has no agent {sorted(missing)[0]!r} (it has {', '.join(table.agents)})")
        self.table = table
        self.mode = mode
        self.level = level
        self.monitor = GridMonitor(table, mode) if level == "grid" else Monitor(table, mode)
        for agent in env.possible_agents:
            n = env.action_space(agent).n
            expected = len(GRID_ACTIONS) if level == "grid" else int(table.action_count[table.agent_index(agent)])
            if n != expected:
                raise ValueError(f"{agent} has {n} actions, but the masks ({level} level) have {expected}")
        self.bounds = [dict(b) for b in (table.document or {}).get("bounds", [])]
        self._reset_totals()

    @property
    def _core(self) -> Monitor:
        return self.monitor.monitor if self.level == "grid" else self.monitor

    def _reset_totals(self) -> None:
        Q = len(self.table.quantities)
        self.agent_totals = {a: np.zeros(Q) for a in self.table.agents}
        self.agent_step = {a: np.zeros(Q) for a in self.table.agents}

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        n = self.env.action_space(agent).n
        return spaces.Dict({"observation": self.env.observation_space(agent),
                            "action_mask": spaces.Box(0, 1, shape=(n,), dtype=np.int8)})

    def _named(self, values: np.ndarray) -> dict[str, float]:
        return {q: float(v) for q, v in zip(self.table.quantities, values)}

    def _accounts(self) -> dict:
        """The bounds with the episode's values (what infos[agent]["bounds"] holds)."""
        core = self._core
        out = []
        for b in self.bounds:
            if b["quantity"] == "visits":
                value = float(core.visits[self.table.locations.index(b["location"])])
            elif b["quantity"] in self.table.quantities:
                value = core.total(b["quantity"])
            else:
                continue
            op, bound = b["op"], float(b["value"])
            within = {"<": value < bound - 1e-9, "<=": value <= bound + 1e-9, ">": value > bound + 1e-9,
                      ">=": value >= bound - 1e-9}.get(op, True)
            entry = {k: b[k] for k in ("requirement", "quantity", "op", "value", "location") if k in b}
            kept_in = MaskMode.strict if self.mode == MaskMode.strict else MaskMode.permissive
            entry["kept"] = b.get("kept", {}).get(kept_in)
            entry.update(episode=value, within=bool(within))
            out.append(entry)
        return out

    def _wrap(self, obs, infos):
        out = {}
        team_step = sum(self.agent_step.values())
        team = {"step": self._named(team_step), "episode": self._named(self._core.totals)}
        bounds = self._accounts()
        for agent in obs:
            mask = self.monitor.mask(agent)
            out[agent] = {"observation": obs[agent], "action_mask": mask}
            info = infos.setdefault(agent, {})
            info["action_mask"] = mask
            info["costs"] = {"step": self._named(self.agent_step[agent]),
                             "episode": self._named(self.agent_totals[agent])}
            info["team"] = team
            info["bounds"] = bounds
        return out, infos

    def _observe(self, infos, executed=None):
        """Tell the monitor where each agent is now (at reset, executed is None: nothing has moved)."""
        core = self._core
        for agent, info in infos.items():
            before = core.totals.copy()
            if self.level == "grid":
                if "cell" not in info:
                    raise KeyError(f"level='grid' needs infos[{agent!r}]['cell'] from the environment")
                if executed is not None:
                    self.monitor.observe(agent, info["cell"], bool(info.get("damaged", False)))
            else:
                if "location" not in info:
                    raise KeyError(f"level='abstract' needs infos[{agent!r}]['location'] from the environment")
                if executed is not None:
                    action = info.get("action")
                    if action is None:
                        action = self._explains(agent, executed.get(agent, 0), info["location"])
                    self.monitor.observe(agent, info["location"], bool(info.get("damaged", False)), action)
            if agent in self.agent_step:
                self.agent_step[agent] = core.totals - before
                self.agent_totals[agent] += self.agent_step[agent]

    def _explains(self, agent: str, action, location: str) -> int | None:
        """The action passed on when it leads from where the agent was to where it is; None otherwise (the
        move is then found from the two locations, which must leave one route)."""
        t = self.table
        i = t.agent_index(agent)
        j = int(action)
        if 0 < j < t.action_count[i] and t.action_source[i, j] == self.monitor.location[i] \
                and t.locations[t.action_target[i, j]] == location:
            return j
        return None

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        if self.level == "grid":
            missing = [a for a in self.env.possible_agents if "cell" not in infos.get(a, {})]
            if missing:
                raise KeyError(f"level='grid' needs infos[{missing[0]!r}]['cell'] from the environment")
            self.monitor.reset({a: infos[a]["cell"] for a in self.env.possible_agents})
        else:
            self.monitor.reset()
        self._reset_totals()
        self._observe(infos)
        return self._wrap(obs, {a: dict(i) for a, i in infos.items()})

    def step(self, actions):
        executed, shielded = {}, {}
        for agent, action in actions.items():
            executed[agent] = action
            if not self.monitor.mask(agent)[int(action)]:
                if self.on_violation == "raise":
                    raise MaskViolation(f"{agent} took action {int(action)}, which its mask does not allow")
                executed[agent] = type(action)(0) if isinstance(action, (int, np.integer)) else 0
                shielded[agent] = int(action)
        obs, rewards, terms, truncs, infos = self.env.step(executed)
        infos = {a: dict(i) for a, i in infos.items()}
        for agent in self.agent_step:
            self.agent_step[agent] = np.zeros(len(self.table.quantities))
        for agent, proposed in shielded.items():
            infos.setdefault(agent, {})["shield"] = {"proposed": proposed, "executed": 0}
        self._observe(infos, executed)
        obs, infos = self._wrap(obs, infos)
        if isinstance(self.env, AbstractParallelEnv) and self.env.agents and self.level == "abstract" \
                and not any(self.monitor.mask(a)[1:].any() for a in self.env.agents):
            # nothing can change any more: the masks leave no agent a move
            why = "over: the masks leave no agent a move"
            self.env.end(why)
            terms = dict.fromkeys(terms, True)
            truncs = dict.fromkeys(truncs, False)
            for info in infos.values():
                info["outcome"] = why
        return obs, rewards, terms, truncs, infos

    def action_masks(self) -> dict[str, np.ndarray]:
        """Per agent, the current mask (what maskable learners call)."""
        return {a: self.monitor.mask(a) for a in self.env.agents}


def parallel_env(table: MaskTable | str | Path, mode: str = MaskMode.strict, max_steps: int = 50,
                 on_violation: str = "stay", task: Task | dict | None = None, reward: str = "task",
                 render_mode: str | None = None, **rewards) -> MaskedParallelEnv:
    """The abstract mission of a mask table (or a masks.json / masks.npz / output folder) as a masked
    PettingZoo parallel environment: `MaskedParallelEnv(AbstractParallelEnv(table, ...), table, mode)`."""
    if not isinstance(table, MaskTable):
        table = load(table)
    return MaskedParallelEnv(AbstractParallelEnv(table, max_steps, render_mode, task, reward, **rewards), table, mode,
                             on_violation=on_violation)


def grid_env(table: MaskTable | str | Path, mode: str = MaskMode.strict, max_steps: int = 200,
             on_violation: str = "stay", **kwargs) -> MaskedParallelEnv:
    """amarlc's grid simulator of a mask table under its masks: `MaskedParallelEnv(GridParallelEnv(table, ...),
    table, mode, level="grid")`."""
    if not isinstance(table, MaskTable):
        table = load(table)
    return MaskedParallelEnv(GridParallelEnv(table, max_steps, **kwargs), table, mode, level="grid",
                             on_violation=on_violation)


def masked_aec(env: ParallelEnv, table: MaskTable, mode: str = MaskMode.strict, level: str = "abstract"):
    """The AEC (agent-by-agent) API of a masked parallel environment."""
    return parallel_to_aec(MaskedParallelEnv(env, table, mode, level))
