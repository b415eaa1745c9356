"""A plain Gymnasium loop: `gymnasium.make("amarlc/SingleAgent-v0", ...)` and random actions inside
the mask with `env.action_space.sample(mask=info["action_mask"])`.

No learner: this is what an exploring agent does at worst. Every episode's team risk stays within
the verified bound, which the info carries (`info["bounds"]`), whatever the agents do.

    python examples/learners/gymnasium_loop.py --episodes 1000
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import gymnasium
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import MASKS  # noqa: E402

import amarlc.masks.gymnasium  # noqa: E402, F401  (registers amarlc/SingleAgent-v0)


def run(episodes: int = 1000, mode: str = "permissive", seed: int = 0) -> list[dict]:
    env = gymnasium.make("amarlc/SingleAgent-v0", table=str(MASKS), agent="r2", mode=mode, others="random")
    env.action_space.seed(seed)
    rows = []
    for e in range(episodes):
        obs, info = env.reset(seed=seed + e)
        done, steps = False, 0
        while not done:
            action = env.action_space.sample(mask=info["action_mask"])
            obs, reward, terminated, truncated, info = env.step(action)
            done, steps = terminated or truncated, steps + 1
        risk = [b for b in info["bounds"] if b["quantity"] == "risk"]
        rows.append({"steps": steps, "flags": len(info["flags"]), "complete": info["complete"],
                     "risk": info["team"]["episode"]["risk"], "bound": min(b["value"] for b in risk),
                     "within": all(b["within"] for b in info["bounds"]), "outcome": info["outcome"]})
    env.close()
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--mode", default="permissive", choices=["strict", "any-order", "permissive"])
    args = parser.parse_args(argv)
    rows = run(args.episodes, args.mode)
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    print(json.dumps({"mode": args.mode, "episodes": len(rows), "complete": sum(r["complete"] for r in rows),
                      "mean_steps": float(np.mean([r["steps"] for r in rows])),
                      "most_risk": max(r["risk"] for r in rows), "risk_bound": rows[0]["bound"],
                      "episodes_over_a_bound": sum(not r["within"] for r in rows), "outcomes": outcomes}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
