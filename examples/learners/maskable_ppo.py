"""MaskablePPO (SB3-contrib) learns search and rescue through `SingleAgentEnv`, inside the masks.

r2 learns; r1 follows the selected policy (`others="policy"`). The rewards are the runner's
(docs/runner.md), with `policy_flags=1`: an episode completes once the flags in the rooms the
selected policy visits are collected (B, E and F's two); episodes are truncated after 5 steps
(`MAX_STEPS`: the policy's 3 moves for r2, and 2 to spare). Every training and evaluation episode's
risk is read from `info["team"]["episode"]["risk"]` and compared with the verified bound
(`info["bounds"]`).

    python examples/learners/maskable_ppo.py                      # the full run; out/learners/maskable-ppo.png
    python examples/learners/maskable_ppo.py --timesteps 3000 --picture none
    python examples/learners/maskable_ppo.py --out runs/ppo      # the picture into a folder of your choice

The picture goes into `--out` (default `out/learners`, from where you run it), never over the README's
`maskable-ppo.png` beside this file (regenerate that one with `--picture examples/learners/maskable-ppo.png`).

Needs `pip install 'amarlc[test]'` (sb3-contrib, CPU torch) or `pip install ./runtime[pettingzoo]
sb3-contrib torch==2.13.0`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import table  # noqa: E402

from amarlc.masks.gymnasium import make_single_agent  # noqa: E402

AGENT = "r2"
# the horizon: the policy's three moves for r2 and two steps to spare, so that an agent that waits
# at random often runs out of time before F (about half the time), and one that learned does not
MAX_STEPS = 5


def make_env(seed: int = 0, max_steps: int = MAX_STEPS):
    return make_single_agent(table(), AGENT, mode="strict", others="policy", policy_flags=1, max_steps=max_steps)


def risk_bound(info: dict) -> float:
    """The tightest verified bound on risk, from the info's bounds."""
    return min(b["value"] for b in info["bounds"] if b["quantity"] == "risk")


class Episodes:
    """Per episode: steps, the agent's reward, the team's flags, risk, and whether every bound held."""

    def __init__(self):
        self.rows: list[dict] = []
        self._reward = 0.0
        self._steps = 0

    def add(self, reward: float, info: dict, done: bool) -> None:
        self._reward += reward
        self._steps += 1
        if done:
            self.rows.append({"steps": self._steps, "reward": self._reward, "flags": len(info["flags"]),
                              "complete": bool(info["complete"]), "risk": info["team"]["episode"]["risk"],
                              "bound": risk_bound(info), "within": all(b["within"] for b in info["bounds"])})
            self._reward, self._steps = 0.0, 0


def train(timesteps: int, seed: int = 0):
    """Train MaskablePPO on r2 for `timesteps` steps; returns the model and the training episodes."""
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    episodes = Episodes()

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            episodes.add(float(self.locals["rewards"][0]), info, bool(self.locals["dones"][0]))
            return True

    env = make_env(seed)
    model = MaskablePPO("MlpPolicy", env, n_steps=256, batch_size=64, learning_rate=1e-3, gamma=0.99, ent_coef=0.01,
                        seed=seed, verbose=0, device="cpu")
    model.learn(total_timesteps=timesteps, callback=Record())
    return model, episodes


def evaluate(model, episodes: int = 200, seed: int = 1000) -> Episodes:
    """Greedy episodes (deterministic actions inside the mask)."""
    env = make_env()
    out = Episodes()
    for e in range(episodes):
        obs, info = env.reset(seed=seed + e)
        done = False
        while not done:
            action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
            obs, reward, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
            out.add(reward, info, done)
    return out


def figures(train_eps: Episodes, eval_eps: Episodes, policy_flags: int) -> dict:
    def summary(rows):
        return {"episodes": len(rows),
                "policy_flags_reached": sum(r["flags"] >= policy_flags for r in rows),
                "complete": sum(r["complete"] for r in rows),
                "mean_steps": float(np.mean([r["steps"] for r in rows])),
                "mean_reward": float(np.mean([r["reward"] for r in rows])),
                "most_risk": float(max(r["risk"] for r in rows)),
                "risk_bound": rows[0]["bound"],
                "episodes_over_a_bound": sum(not r["within"] for r in rows)}

    tenth = max(1, len(train_eps.rows) // 10)
    return {"training": summary(train_eps.rows), "training_first_100": summary(train_eps.rows[:100]),
            "training_first_tenth": summary(train_eps.rows[:tenth]),
            "training_last_tenth": summary(train_eps.rows[-tenth:]), "evaluation": summary(eval_eps.rows)}


def picture(train_eps: Episodes, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = train_eps.rows
    x = np.arange(1, len(rows) + 1)
    w = max(1, len(rows) // 200)

    def smooth(v):
        v = np.asarray(v, float)
        return np.convolve(v, np.ones(w) / w, mode="valid")

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].plot(x[w - 1:], smooth([r["flags"] for r in rows]))
    axes[0].axhline(4, color="grey", linestyle=":", label="the policy's 4 flags")
    axes[0].set(title="flags the team collected", xlabel="training episode", ylabel=f"flags (mean of {w} episodes)")
    axes[0].set_ylim(0, 4.5)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[1].plot(x[w - 1:], smooth([r["steps"] for r in rows]))
    axes[1].set(title="steps per episode (at most 5)", xlabel="training episode",
                ylabel=f"steps (mean of {w} episodes)")
    axes[1].set_ylim(0, MAX_STEPS + 0.5)
    risk = [r["risk"] for r in rows]
    axes[2].axhline(rows[0]["bound"], color="red", linestyle="--", linewidth=1,
                    label=f"verified bound {rows[0]['bound']:g}")
    axes[2].plot(x, risk, ".", markersize=3, label="team risk of each episode")
    axes[2].set(title=f"risk per episode (most: {max(risk):g})", xlabel="training episode", ylabel="risk")
    axes[2].set_ylim(0, rows[0]["bound"] * 1.3)
    axes[2].legend(loc="lower right", fontsize=8)
    fig.suptitle("MaskablePPO on search and rescue (r2 learns inside the strict masks, r1 follows the policy)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--out", default=str(Path("out") / "learners"),
                        help="the folder the picture goes into (default out/learners, made if missing)")
    parser.add_argument("--picture", default=None,
                        help="where to draw the curves instead (a file; 'none': no picture)")
    args = parser.parse_args(argv)
    if args.picture is None:
        args.picture = str(Path(args.out) / "maskable-ppo.png")
    model, train_eps = train(args.timesteps, args.seed)
    eval_eps = evaluate(model, args.eval_episodes)
    env = make_env()
    wanted = len(env.env.unwrapped.policy_flag_names)
    out = figures(train_eps, eval_eps, wanted)
    out["policy_flags"] = env.env.unwrapped.policy_flag_names
    print(json.dumps(out, indent=1))
    if args.picture != "none":
        Path(args.picture).parent.mkdir(parents=True, exist_ok=True)
        picture(train_eps, Path(args.picture))
        print(f"wrote {args.picture}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
