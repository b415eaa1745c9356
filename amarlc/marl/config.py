"""Every hyperparameter of a training run, with its default and why (`amarlc train --set name=value`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from amarlc.diagnostics import UserError


class ConfigError(UserError):
    """A hyperparameter is unknown or out of range."""

    code = "E0804"


@dataclass(frozen=True)
class TrainConfig:
    # length
    episodes: int = 300  # the thesis's runs on maps A and B (experiments 1-5)
    max_steps: int = 200  # low-level time steps per episode (the thesis's C<=200, and 200 actions in chapter 5)
    # Q-learning
    alpha: float = 0.1  # learning rate
    alpha_decay: float = 1.0  # alpha_e = max(alpha_min, alpha * alpha_decay**episode); 1.0: constant
    alpha_min: float = 0.01
    gamma: float = 0.95  # discount per low-level step
    # exploration: epsilon falls linearly from epsilon_start to epsilon_end over the first
    # epsilon_fraction of the episodes, then stays (the thesis decays it to 0)
    epsilon_start: float = 1.0
    epsilon_end: float = 0.0
    epsilon_fraction: float = 0.8
    # WoLF-PHC policy steps (Bowling and Veloso: delta_lose > delta_win; ratio 4 here)
    delta_win: float = 0.01
    delta_lose: float = 0.04
    # the world
    battery: float = 100.0  # each agent's battery at the start of an episode, in the domain's battery units
    idle_battery: float = 0.5  # battery a powered robot uses per step while it stays put (time costs energy)
    battery_weight: float = 0.1  # reward lost per unit of battery used (the missions minimise battery)
    damage_penalty: float = 10.0  # reward lost when an agent is damaged (the thesis punishes damage)
    flag_reward: float = 1.0  # reward per new flag (the thesis: one per goal)
    complete_reward: float = 10.0  # to every acting agent when the mission is complete (amarlc's addition)
    # episodes
    policy_flags: int = 0  # 1: an episode completes only once the flags in the rooms the policy visits are collected
    # too (the thesis's chapters 5-6 count the policy's goals, e.g. six flags where the mission asks for four)
    reuse_exploit: int = 0  # 1: no exploration in the states partial policy reuse copied values into (the thesis
    # removes "previously optimised states from the learning process"; 0: they are explored like any other)
    # runs
    checkpoint_seconds: float = 5.0  # seconds between a seed's checkpoints (a killed run loses at most about these;
    # 0: after every call into the loop, a few hundred milliseconds at most)
    # adaptive runs (--adapt, docs/adapt.md)
    verify_episodes: int = 100  # episodes learned under the backup constraints before the new masks are awaited
    perceive_risk: int = 1  # 1: agents see a door's or route's risk and damage before crossing it; 0: they never do
    perceive_flags: int = 1  # 1: agents see the flags of the room or location they are in; 0: they never do
    greedy_every: int = 0  # adaptive runs: greedy checks every this many episodes (0: none)
    greedy_episodes: int = 20  # greedy episodes per check

    def __post_init__(self):
        import math

        for name, value in asdict(self).items():
            if not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number")
        if self.episodes < 1 or self.max_steps < 1:
            raise ConfigError("episodes and max_steps must be at least 1")
        if self.checkpoint_seconds < 0:
            raise ConfigError("checkpoint_seconds must not be negative")
        if self.max_steps > 100_000:
            raise ConfigError("max_steps must be at most 100,000 (time steps per episode)")
        if not 0.0 < self.epsilon_fraction <= 1.0 or not 0.0 < self.alpha_decay <= 1.0:
            raise ConfigError("epsilon_fraction and alpha_decay must be in (0, 1]")
        for name in ("idle_battery", "battery_weight", "damage_penalty", "flag_reward", "complete_reward"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must not be negative")
        for name in ("alpha", "gamma", "epsilon_start", "epsilon_end", "alpha_min"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must be between 0 and 1")
        if not self.delta_lose > self.delta_win > 0:
            raise ConfigError("WoLF-PHC needs delta_lose > delta_win > 0")
        if self.battery <= 0:
            raise ConfigError("battery must be positive")
        for name in ("policy_flags", "perceive_risk", "perceive_flags", "reuse_exploit"):
            if getattr(self, name) not in (0, 1):
                raise ConfigError(f"{name} is 0 or 1")
        if self.verify_episodes < 1 or self.greedy_every < 0 or self.greedy_episodes < 1:
            raise ConfigError("verify_episodes and greedy_episodes must be at least 1, greedy_every at least 0")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> "TrainConfig":
        """The config of a run.json; one written before checkpoints were timed (`checkpoint_every`, episodes)
        gets the default `checkpoint_seconds`: how often a seed saves never changes its numbers."""
        return cls(**{k: v for k, v in values.items() if k != "checkpoint_every"})

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    @classmethod
    def with_settings(cls, settings: list[str], **base) -> "TrainConfig":
        """`name=value` strings (from --set) over the defaults; unknown names suggest the closest."""
        import difflib

        values = dict(base)
        types = {f.name: f.type for f in fields(cls)}
        for s in settings:
            name, eq, text = s.partition("=")
            name = name.strip().replace("-", "_")
            if not eq:
                raise ConfigError(f"--set takes name=value, not {s!r}")
            if name not in types:
                close = difflib.get_close_matches(name, types, n=1)
                hint = f" (did you mean {close[0]}?)" if close else f" (known: {', '.join(types)})"
                raise ConfigError(f"no hyperparameter {name!r}{hint}")
            try:
                values[name] = int(text) if types[name] in (int, "int") else float(text)
            except ValueError:
                raise ConfigError(f"{name} takes a number, not {text!r}") from None
        return cls(**values)
