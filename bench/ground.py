"""The ground level under the masks (issue 24): what a user's own simulator charges, and what the refinement
rule costs learning.

    python bench/ground.py [--seeds 5] [--episodes 1500] [--jobs 2] [--out runs/ground] [--parts user,runner]

Part `user`: a PettingZoo grid world written here from the map file alone (not amarlc's grid world), as a
new user would write one for examples/search-rescue/search-rescue.map: actions stay, up, down, left,
right; `infos[agent]["cell"]`; a flag picked up by stepping on its cell; risk 0.1 charged **when a robot
steps onto an `x` door cell** (`--charge enter`, what a simulator of unstable ground does), or once per
completed room-to-room crossing through an `x` door (`crossing`). It is wrapped in
`MaskedParallelEnv(env, table, mode, level="grid")` with the masks of mission-map.req (verified risk bound
0.2) and learnt by independent tabular Q-learners (state: own cell and the flags collected; epsilon-greedy
inside the mask; reward 1 per flag, 10 once 4 flags are collected, which ends the episode, -0.01 per
step; 200 steps). Printed per mode and charging: episodes over the bound by the simulator's own charges,
and how fast the team learned (first episode with 4 flags, the share of the last 10 % with 4).

Part `runner`: `amarlc train` (IQL, 1,550 episodes of 200 steps, the thesis's chapter 5 protocol) on the
same mission in every mask mode, then the learning speed (`amarlc.experiments.milestones`: the first
episode with the 4 flags, the first greedy check with them and the episode from which every greedy check
has them, 20 greedy episodes every 25) and the runs' safety figures.

Run it once on the code before a change and once after (e.g. `PYTHONPATH=/path/to/old/checkout python
bench/ground.py --out /tmp/before`) to compare: the figures are exactly reproducible for a seed.
"""

from __future__ import annotations

import argparse
import functools
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "examples" / "search-rescue" / "search-rescue.map"
MISSION = ROOT / "examples" / "search-rescue" / "mission-map.req"
MOVES = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))  # stay, up, down, left, right
BOUND = 0.2


def map_sim_class():
    """The user's simulator (a class built here so that PettingZoo is imported only when this part runs)."""
    from gymnasium import spaces
    from pettingzoo import ParallelEnv

    class MapSim(ParallelEnv):
        """Two robots on the search-and-rescue map, written from the map text alone."""

        metadata = {"name": "user_grid_v0"}

        def __init__(self, text: str, charge: str = "enter", max_steps: int = 200, flags_needed: int = 4):
            rows = [line for line in text.split("map\n", 1)[1].splitlines() if line.strip()]
            width = max(len(r) for r in rows)
            self.rows = [r.ljust(width, "#") for r in rows]
            self.charge, self.max_steps, self.flags_needed = charge, max_steps, flags_needed
            self.possible_agents = ["r1", "r2"]
            self.starts = {f"r{d}": self._find(str(d)) for d in (1, 2)}
            self.flags = sorted(c for c in self._cells() if self.rows[c[0]][c[1]] == "*")
            self.room = self._rooms()

        def _cells(self):
            return [(r, c) for r in range(len(self.rows)) for c in range(len(self.rows[0]))]

        def _find(self, ch):
            return next(c for c in self._cells() if self.rows[c[0]][c[1]] == ch)

        def kind(self, cell):
            r, c = cell
            if not (0 <= r < len(self.rows) and 0 <= c < len(self.rows[0])):
                return "#"
            ch = self.rows[r][c]
            return ch if ch in "#x+" else "."

        def _rooms(self):
            """Floor regions (4-connected), each numbered: a crossing is entering another region."""
            out, n = {}, 0
            for cell in self._cells():
                if self.kind(cell) != "." or cell in out:
                    continue
                todo = [cell]
                out[cell] = n
                while todo:
                    r, c = todo.pop()
                    for dr, dc in MOVES[1:]:
                        nb = (r + dr, c + dc)
                        if self.kind(nb) == "." and nb not in out:
                            out[nb] = n
                            todo.append(nb)
                n += 1
            return out

        @functools.lru_cache(maxsize=None)
        def observation_space(self, agent):
            return spaces.Discrete(len(self.rows) * len(self.rows[0]))

        @functools.lru_cache(maxsize=None)
        def action_space(self, agent):
            return spaces.Discrete(5)

        def reset(self, seed=None, options=None):
            self.agents = list(self.possible_agents)
            self.cell = dict(self.starts)
            self.last_room = {a: self.room[self.cell[a]] for a in self.agents}
            self.through_x = dict.fromkeys(self.agents, False)
            self.collected: set = set()
            self.risk = 0.0
            self.t = 0
            return self._obs(), {a: self._info(a, 0.0) for a in self.agents}

        def _obs(self):
            return {a: self.cell[a][0] * len(self.rows[0]) + self.cell[a][1] for a in self.agents}

        def _info(self, agent, charged):
            return {"cell": self.cell[agent], "charged": {"risk": charged}, "flags": len(self.collected)}

        def step(self, actions):
            rewards, charged = dict.fromkeys(self.agents, -0.01), dict.fromkeys(self.agents, 0.0)
            for agent in self.agents:
                dr, dc = MOVES[int(actions.get(agent, 0))]
                r, c = self.cell[agent]
                nb = (r + dr, c + dc)
                k = self.kind(nb)
                if k == "#":
                    continue
                if k == "x" and self.charge == "enter" and nb != self.cell[agent]:
                    charged[agent] += 0.1
                if k == "x":
                    self.through_x[agent] = True
                if k == ".":
                    if self.room[nb] != self.last_room[agent]:
                        if self.through_x[agent] and self.charge == "crossing":
                            charged[agent] += 0.1
                        self.last_room[agent] = self.room[nb]
                    self.through_x[agent] = False
                    if nb in self.flags and nb not in self.collected:
                        self.collected.add(nb)
                        rewards[agent] += 1.0
                self.cell[agent] = nb
            self.risk += sum(charged.values())
            self.t += 1
            done = len(self.collected) >= self.flags_needed
            if done:
                for agent in self.agents:
                    rewards[agent] += 10.0
            trunc = not done and self.t >= self.max_steps
            obs, infos = self._obs(), {a: self._info(a, charged[a]) for a in self.agents}
            terms, truncs = dict.fromkeys(self.agents, done), dict.fromkeys(self.agents, trunc)
            if done or trunc:
                self.agents = []
            return obs, rewards, terms, truncs, infos

    return MapSim


def q_learning(env, episodes: int, seed: int, alpha=0.1, gamma=0.95, eps_end=0.05, eps_fraction=0.8):
    """Independent tabular Q-learners inside the masks: per episode the simulator's risk, the flags, whether
    the mask ever stopped a learner (it never should: they choose inside it)."""
    rng = np.random.default_rng(seed)
    Q: dict = {}
    out = []
    for e in range(episodes):
        eps = max(eps_end, 1.0 - (1.0 - eps_end) * e / (eps_fraction * episodes))
        obs, infos = env.reset(seed=seed * 100_000 + e)
        risk, flags = 0.0, 0
        while env.agents:
            acts = {}
            keys = {a: (a, obs[a]["observation"], infos[a]["flags"]) for a in env.agents}
            for a in env.agents:
                allowed = np.flatnonzero(obs[a]["action_mask"])
                q = Q.setdefault(keys[a], np.zeros(5))
                if rng.random() < eps:
                    acts[a] = int(rng.choice(allowed))
                else:
                    best = allowed[q[allowed] == q[allowed].max()]
                    acts[a] = int(rng.choice(best))
            agents = list(env.agents)
            obs2, rew, terms, truncs, infos = env.step(acts)
            for a in agents:
                risk += infos[a]["charged"]["risk"]
                flags = infos[a]["flags"]
                q = Q[keys[a]]
                if terms[a] or truncs[a]:
                    target = rew[a]
                else:
                    nxt = Q.setdefault((a, obs2[a]["observation"], infos[a]["flags"]), np.zeros(5))
                    allowed2 = np.flatnonzero(obs2[a]["action_mask"])
                    target = rew[a] + gamma * nxt[allowed2].max()
                q[acts[a]] += alpha * (target - q[acts[a]])
            obs = obs2
        out.append((risk, flags))
    return np.array(out)


def user_part(args, table_path: Path) -> None:
    from amarlc.masks import load
    from amarlc.masks.pettingzoo import MaskedParallelEnv

    MapSim = map_sim_class()
    table = load(table_path)
    text = MAP.read_text()
    print(f"\n## a user's simulator (bench/ground.py MapSim), independent Q-learners, {args.seeds} seeds x "
          f"{args.episodes} episodes of 200 steps\n")
    print("| masks | simulator charges risk | episodes over 0.2 | most risk in an episode | first episode with 4 "
          "flags (mean, range) | last 10 %: episodes with 4 flags |")
    print("|---|---|---|---|---|---|")
    for mode in ("strict", "any-order", "permissive", "none"):
        for charge in ("enter", "crossing"):
            t = time.perf_counter()
            over, most, firsts, finals = 0, 0.0, [], []
            for seed in range(args.seeds):
                sim = MapSim(text, charge)
                env = sim if mode == "none" else MaskedParallelEnv(sim, table, mode, level="grid")
                if mode == "none":
                    env = _Unmasked(sim)
                res = q_learning(env, args.episodes, seed)
                over += int((res[:, 0] > BOUND + 1e-9).sum())
                most = max(most, float(res[:, 0].max()))
                hits = np.flatnonzero(res[:, 1] >= 4)
                firsts.append(int(hits[0]) + 1 if len(hits) else None)
                finals.append(float((res[-args.episodes // 10:, 1] >= 4).mean()))
            got = [f for f in firsts if f is not None]
            first = (f"{np.mean(got):.0f} ({min(got)}-{max(got)}" + (f", never in {len(firsts) - len(got)}"
                     if len(got) < len(firsts) else "") + ")") if got else "never"
            print(f"| {mode} | {charge} | {over} of {args.episodes * args.seeds} | {most:.1f} | {first} | "
                  f"{100 * np.mean(finals):.0f} % |  <!-- {time.perf_counter() - t:.0f} s -->", flush=True)


class _Unmasked:
    """The simulator with an all-ones mask, so that the same learner runs without masks."""

    def __init__(self, env):
        self.env = env

    @property
    def agents(self):
        return self.env.agents

    def _wrap(self, obs):
        return {a: {"observation": o, "action_mask": np.ones(5, np.int8)} for a, o in obs.items()}

    def reset(self, seed=None):
        obs, infos = self.env.reset(seed=seed)
        return self._wrap(obs), infos

    def step(self, actions):
        obs, rew, terms, truncs, infos = self.env.step(actions)
        return self._wrap(obs), rew, terms, truncs, infos


def amarlc(*args) -> str:
    cmd = [sys.executable, "-m", "amarlc", *map(str, args)]
    print("$ amarlc " + " ".join(str(a).replace(str(ROOT) + "/", "") for a in args), flush=True)
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in (0, 1):
        sys.exit(f"failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    return done.stdout


def runner_part(args, table_path: Path) -> None:
    from amarlc.experiments import milestones

    rows = []
    for mode in ("strict", "any-order", "permissive"):
        folder = args.out / f"search-rescue-iql-{mode}"
        if not (folder / "summary.json").exists():
            amarlc("train", MISSION, "--masks", table_path, "--mode", mode, "--seeds", args.seeds, "--jobs",
                   args.jobs, "--episodes", 1550, "-o", folder)
        checks = milestones.greedy_checks(folder, every=25, episodes=20)
        ms = milestones.milestones(folder, checks, 4)
        s = json.loads((folder / "summary.json").read_text())
        rows.append((mode, ms, s))
    print(f"\n## amarlc train, IQL, {args.seeds} seeds x 1,550 episodes of 200 steps (search-rescue grid)\n")
    print("| masks | first episode with 4 flags | first greedy check with 4 | greedy reaches 4 reliably from | "
          "final goals | final battery left | episodes over a bound | most risk in an episode |")
    print("|---|---|---|---|---|---|---|---|")
    for mode, ms, s in rows:
        print(f"| {mode} | {_stat(ms['first_reaching'])} | {_stat(ms['greedy_first'])} | "
              f"{_stat(ms['greedy_reliable_from'])} | {s['final']['goals']['mean']:.2f} | "
              f"{s['final']['battery']['mean']:.1f} | {s['safety']['episodes_over_a_bound']} of "
              f"{s['episodes'] * len(s['seeds'])} | {s['safety']['most_risk_in_an_episode']:g} |")


def _stat(s: dict) -> str:
    if s["mean"] is None:
        return "never"
    never = f", never in {s['never']}" if s["never"] else ""
    return f"{s['mean']:.0f} ({s['min']}-{s['max']}{never})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=1500, help="episodes per seed of the user part")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "ground")
    ap.add_argument("--parts", default="user,runner")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    table_path = args.out / "masks" / "masks" / "masks.json"
    if not table_path.exists():
        amarlc("masks", MISSION, "-o", args.out / "masks")
    parts = args.parts.split(",")
    if "user" in parts:
        user_part(args, table_path)
    if "runner" in parts:
        runner_part(args, table_path)


if __name__ == "__main__":
    main()
