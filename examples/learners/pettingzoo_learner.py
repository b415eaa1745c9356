"""A PettingZoo parallel learner: independent Q-learners, one per agent, inside the masks.

`parallel_env(table)` is search and rescue as a masked PettingZoo parallel environment with the
runner's rewards. Each agent learns a Q-table over (its location, the team's flags so far) and
picks epsilon-greedily among the actions its `action_mask` allows; the bootstrap maximum is over
the next mask, as in amarlc's runner. Both agents learn (no agent is scripted here).

    python examples/learners/pettingzoo_learner.py --episodes 300
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import table  # noqa: E402

from amarlc.masks.pettingzoo import parallel_env  # noqa: E402


def run(episodes: int = 300, seed: int = 0, alpha: float = 0.3, gamma: float = 0.95, learn: bool = True,
        q: dict | None = None) -> tuple[dict, list[dict]]:
    """Train (or, with learn=False, run greedily) for `episodes`; returns the Q-tables and per-episode rows."""
    env = parallel_env(table(), "strict", policy_flags=1, max_steps=50)
    flags = sorted(env.unwrapped.task.flags)
    rng = np.random.default_rng(seed)
    q = q if q is not None else {a: {} for a in env.possible_agents}

    def key(obs, info):
        return (int(obs["observation"]), tuple(f in info["flags"] for f in flags))

    def values(agent, k):
        return q[agent].setdefault(k, np.zeros(env.action_space(agent).n))

    rows = []
    for e in range(episodes):
        eps = max(0.0, 1.0 - e / (0.8 * episodes)) if learn else 0.0
        obs, infos = env.reset(seed=seed * 100_000 + e)
        total = dict.fromkeys(env.possible_agents, 0.0)
        while env.agents:
            actions = {}
            for a in env.agents:
                allowed = np.flatnonzero(obs[a]["action_mask"])
                if rng.random() < eps:
                    actions[a] = int(rng.choice(allowed))
                else:
                    v = values(a, key(obs[a], infos[a]))[allowed]
                    actions[a] = int(allowed[rng.choice(np.flatnonzero(v == v.max()))])
            obs2, rewards, terms, truncs, infos2 = env.step(actions)
            for a, j in actions.items():
                total[a] += rewards[a]
                if learn:
                    v = values(a, key(obs[a], infos[a]))
                    target = rewards[a]
                    if not (terms[a] or truncs[a]):
                        nxt = values(a, key(obs2[a], infos2[a]))[np.flatnonzero(obs2[a]["action_mask"])]
                        target += gamma * nxt.max()
                    v[j] += alpha * (target - v[j])
            obs, infos = obs2, infos2
        last = next(iter(infos.values()))
        bound = min(b["value"] for b in last["bounds"] if b["quantity"] == "risk")
        rows.append({"episode": e, "steps": env.unwrapped.t, "reward": sum(total.values()),
                     "flags": len(last["flags"]), "complete": bool(last["complete"]),
                     "risk": last["team"]["episode"]["risk"], "bound": bound,
                     "risk_by_agent": {a: i["costs"]["episode"]["risk"] for a, i in infos.items()},
                     "within": all(b["within"] for b in last["bounds"]), "outcome": last["outcome"]})
    return q, rows


def summary(rows: list[dict]) -> dict:
    return {"episodes": len(rows), "complete": sum(r["complete"] for r in rows),
            "mean_steps": float(np.mean([r["steps"] for r in rows])),
            "mean_team_reward": float(np.mean([r["reward"] for r in rows])),
            "most_risk": max(r["risk"] for r in rows), "risk_bound": rows[0]["bound"],
            "episodes_over_a_bound": sum(not r["within"] for r in rows)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    q, rows = run(args.episodes, args.seed)
    _, greedy = run(50, args.seed + 1, learn=False, q=q)
    tenth = max(1, len(rows) // 10)
    print(json.dumps({"first_tenth": summary(rows[:tenth]), "last_tenth": summary(rows[-tenth:]),
                      "greedy": summary(greedy)}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
