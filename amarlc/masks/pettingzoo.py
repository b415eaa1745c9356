"""PettingZoo environments under amarlc's masks (needs the `pettingzoo` extra).

`MaskedParallelEnv(env, table)` wraps any PettingZoo parallel environment whose agents are the
mask table's agents. Each observation becomes `{"observation": ..., "action_mask": int8}` (the
PettingZoo convention; `infos[agent]["action_mask"]` holds the same array), and every action is
checked against the mask before the environment sees it: one the mask forbids is replaced by
"stay" (`infos[agent]["shield"]` says so), or raises `MaskViolation` with `on_violation="raise"`,
so a learner that ignores the mask still cannot break the guarantee. The wrapper learns where agents are
from the environment's infos, by this convention:

- `level="abstract"`: the environment's actions are the table's actions for that agent, and
  `infos[agent]["location"]` names its location (`"damaged": True` when it arrived damaged). A
  change of location is the move of the action the wrapper passed on, unless the environment says
  which action it took in `infos[agent]["action"]` (index or name; say it when the environment may
  take another action than the one it was given, e.g. one of two hallways joining the same rooms);
- `level="grid"`: actions are stay, up, down, left, right on the mask table's grid, and
  `infos[agent]["cell"]` is the agent's (row, column).

`AbstractParallelEnv(table)` is the abstract mission itself as a parallel environment (moves
along routes, costs and risk as negative rewards, damage drawn, `infos[agent]["action"]` the action
that moved the agent, 0 for none), useful on its own and to test.
`masked_aec(...)` gives the AEC (turn-based) API of the same environment.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import BaseParallelWrapper
from pettingzoo.utils.conversions import parallel_to_aec

from amarlc.masks.ground import GRID_ACTIONS, GridMonitor
from amarlc.masks.table import MaskTable, MaskViolation, Monitor


class AbstractParallelEnv(ParallelEnv):
    """The abstract mission: each agent's action is one of its table actions (0 = stay); a route
    not starting where the agent is does nothing. Reward: minus the move's costs and risk."""

    metadata = {"name": "amarlc_abstract_v0", "render_modes": ["ansi"]}

    def __init__(self, table: MaskTable, max_steps: int = 50, render_mode: str | None = None):
        self.table = table
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.possible_agents = list(table.agents)
        self.agents: list[str] = []
        self._rng = np.random.default_rng()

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
        self.taken = dict.fromkeys(self.possible_agents, 0)
        return {a: np.int64(self.location[a]) for a in self.agents}, {a: self._info(a) for a in self.agents}

    def _info(self, agent) -> dict:
        return {"location": self.table.locations[self.location[agent]], "damaged": self.damaged[agent],
                "action": self.taken[agent]}

    def step(self, actions):
        t = self.table
        rewards = dict.fromkeys(self.agents, 0.0)
        for agent in self.agents:
            j = int(actions.get(agent, 0))
            i = t.agent_index(agent)
            self.taken[agent] = 0
            if j == 0 or self.damaged[agent] or t.action_source[i, j] != self.location[agent]:
                continue
            self.taken[agent] = j
            self.location[agent] = int(t.action_target[i, j])
            self.damaged[agent] = bool(self._rng.random() < t.action_damage[i, j])
            rewards[agent] = -float(t.action_quantity[i, j].sum())
        self.t += 1
        done = self.t >= self.max_steps
        obs = {a: np.int64(self.location[a]) for a in self.agents}
        infos = {a: self._info(a) for a in self.agents}
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, done)
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self):
        if self.render_mode == "ansi":
            return ", ".join(f"{a} at {self.table.locations[self.location[a]]}" for a in self.possible_agents)
        return None

    def close(self):
        pass

    def state(self):
        return np.array([self.location[a] for a in self.possible_agents], dtype=np.int64)


class MaskedParallelEnv(BaseParallelWrapper):
    """A parallel environment whose agents see, and must keep to, amarlc's masks."""

    def __init__(self, env: ParallelEnv, table: MaskTable, mode: str = "strict", level: str = "abstract",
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

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        n = self.env.action_space(agent).n
        return spaces.Dict({"observation": self.env.observation_space(agent),
                            "action_mask": spaces.Box(0, 1, shape=(n,), dtype=np.int8)})

    def _wrap(self, obs, infos):
        out = {}
        for agent in obs:
            mask = self.monitor.mask(agent)
            out[agent] = {"observation": obs[agent], "action_mask": mask}
            infos.setdefault(agent, {})["action_mask"] = mask
        return out, infos

    def _observe(self, infos, executed=None):
        """Tell the monitor where each agent is now (at reset, executed is None: nothing has moved)."""
        for agent, info in infos.items():
            if self.level == "grid":
                if "cell" not in info:
                    raise KeyError(f"level='grid' needs infos[{agent!r}]['cell'] from the environment")
                if executed is None:
                    self.monitor.cell[agent] = tuple(int(x) for x in info["cell"])
                else:
                    self.monitor.observe(agent, info["cell"], bool(info.get("damaged", False)))
            else:
                if "location" not in info:
                    raise KeyError(f"level='abstract' needs infos[{agent!r}]['location'] from the environment")
                if executed is not None:
                    action = info.get("action")
                    if action is None:
                        action = self._explains(agent, executed.get(agent, 0), info["location"])
                    self.monitor.observe(agent, info["location"], bool(info.get("damaged", False)), action)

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
        self.monitor.reset()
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
        for agent, proposed in shielded.items():
            infos.setdefault(agent, {})["shield"] = {"proposed": proposed, "executed": 0}
        self._observe(infos, executed)
        obs, infos = self._wrap(obs, infos)
        return obs, rewards, terms, truncs, infos

    def action_masks(self) -> dict[str, np.ndarray]:
        """Per agent, the current mask (what maskable learners call)."""
        return {a: self.monitor.mask(a) for a in self.env.agents}


def masked_aec(env: ParallelEnv, table: MaskTable, mode: str = "strict", level: str = "abstract"):
    """The AEC (agent-by-agent) API of a masked parallel environment."""
    return parallel_to_aec(MaskedParallelEnv(env, table, mode, level))
