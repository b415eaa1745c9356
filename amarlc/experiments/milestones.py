"""How fast a run learned (thesis Figures 5.6-5.8): the first episode whose goals were all reached, and
the episode from which the greedy policy reaches them reliably (in every greedy episode of every check
from then on).

Greedy checks need the tables as they were during training. A run keeps only its final tables, but
training is exactly reproducible (every episode reseeds from (seed, episode)), so `greedy_checks`
replays each seed from its starting tables (empty, or what reuse copied) and, every `every`
episodes, runs greedy episodes on the side (no exploration, no learning: the tables are not
touched). The replay must give the run's own metrics back, byte for byte; it checks that it does.
Adaptive runs record their greedy checks while they train (`adapt.py`, TrainConfig.greedy_every).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amarlc.experiments.run import RunError, initial_tables, load_metrics, read_run
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import loop_inputs, metric_columns, run_chunk

EVALUATION_SEED = 2_000_000  # greedy checks draw from seeds of their own (this + the run's seed)


def greedy_check(inputs, tables, seed: int, episodes: int, columns: list[str]) -> dict:
    """`episodes` greedy episodes of the current tables: mean goals, completion and violation rates."""
    m = np.zeros((episodes, len(columns)))
    run_chunk(inputs, tables, EVALUATION_SEED + seed, 0, episodes, False, m)
    col = columns.index
    return {"goals": float(m[:, col("goals")].mean()), "complete": float(m[:, col("complete")].mean()),
            "violated": float(m[:, col("violated")].mean())}


def greedy_checks(folder: Path, every: int = 25, episodes: int = 20) -> dict[int, list[dict]]:
    """Per seed: a greedy check (greedy_check's figures, and its `episode`: after how many training episodes)
    every `every` episodes of the run in `folder`, from 0 to the end."""
    run, w = read_run(folder)
    algo = run["algorithm"]
    config = TrainConfig.from_dict(run["config"])
    inputs = loop_inputs(w, algo, config)
    cols = metric_columns(w)
    seeds, recorded, _ = load_metrics(folder, run, w)
    out: dict[int, list[dict]] = {}
    for si, seed in enumerate(seeds):
        tables = initial_tables(folder, seed, algo, w)
        metrics = np.zeros((config.episodes, len(cols)))
        checks = [{"episode": 0, **greedy_check(inputs, tables, seed, episodes, cols)}]
        e = 0
        while e < config.episodes:
            stop = min(config.episodes, e + every)
            run_chunk(inputs, tables, seed, e, stop, True, metrics[e:stop])
            e = stop
            checks.append({"episode": e, **greedy_check(inputs, tables, seed, episodes, cols)})
        if not np.array_equal(metrics, recorded[si]):
            raise RunError(f"replaying seed {seed} of '{folder}' did not give its metrics back: the run was not "
                           "made by this version of amarlc, or its files were changed")
        out[seed] = checks
    return out


def first_reaching(goals: np.ndarray, target: float) -> int | None:
    """The first episode (1-based: after how many episodes) whose goals reached `target`, or None."""
    hits = np.flatnonzero(goals >= target - 1e-9)
    return int(hits[0]) + 1 if len(hits) else None


def reliable_from(checks: list[dict], target: float) -> int | None:
    """The first check's episode from which every check (that one and all later) reaches `target` goals in
    every greedy episode, or None."""
    found = None
    for c in checks:
        if c["goals"] >= target - 1e-9:
            if found is None:
                found = c["episode"]
        else:
            found = None
    return found


def greedy_first(checks: list[dict], target: float) -> int | None:
    """The first check's episode whose greedy episodes all reached `target` goals (later ones may not), or None."""
    return next((c["episode"] for c in checks if c["goals"] >= target - 1e-9), None)


def milestones(folder: Path, checks: dict[int, list[dict]], target: float) -> dict:
    """Per seed and over seeds (mean, min, max, and how many never did): the first episode reaching `target`
    goals, the first greedy check reaching them, and the episode from which the greedy policy reaches them in
    every check."""
    seeds, m, cols = load_metrics(folder)
    goals = m[..., cols.index("goals")]
    per_seed = {}
    for si, seed in enumerate(seeds):
        per_seed[str(seed)] = {"first_reaching": first_reaching(goals[si], target),
                               "greedy_first": greedy_first(checks[seed], target),
                               "greedy_reliable_from": reliable_from(checks[seed], target)}

    def stats(key: str) -> dict:
        xs = [v[key] for v in per_seed.values()]
        known = [x for x in xs if x is not None]
        return {"mean": float(np.mean(known)) if known else None, "min": min(known, default=None),
                "max": max(known, default=None), "never": len(xs) - len(known)}

    return {"target": target, "per_seed": per_seed, "first_reaching": stats("first_reaching"),
            "greedy_first": stats("greedy_first"), "greedy_reliable_from": stats("greedy_reliable_from")}
