"""The compiled loop's interface: the integer codes the world's arrays hold, and the groups of
arrays and numbers `loop.run_episodes` takes.

The codes are named here once (the completion condition's in `amarlc.ir.cond_program`, shared with
the search engine): `world.py` writes them, `loop.py` compares them (numba reads module-level ints
as constants) and `episodes.py` picks them. The groups are NamedTuples, which numba
compiles as plain structs; `episodes.py` builds them, in the dtypes the loop is compiled for, so that
one compiled loop serves every world, mask mode and learner.

numba's cache follows loop.py's own source only: after changing a code here (or in
`amarlc.ir.cond_program`, or `amarlc/jit.py`), clear the cache (`amarlc/marl/__pycache__/*.nbi`) or
touch loop.py.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from amarlc.masks.modes import MaskMode

# how masks apply (World.mask_mode): the masks runtime's modes, and none (the unconstrained baseline)
MASK_NONE, MASK_STRICT, MASK_PERMISSIVE, MASK_ANY_ORDER = 0, 1, 2, 3
NO_MASKS = "none"  # what run.json, sweep files and `amarlc train --no-masks` call the baseline
MASK_MODES = {NO_MASKS: MASK_NONE, MaskMode.strict: MASK_STRICT, MaskMode.permissive: MASK_PERMISSIVE,
              MaskMode.any_order: MASK_ANY_ORDER}

# the learners
IQL, TEAMQ, WOLF = 0, 1, 2
ALGORITHMS = {"iql": IQL, "teamq": TEAMQ, "wolf": WOLF}

# the completion condition (World.cond_ops, World.atoms) is a program of `amarlc.ir.cond_program`, whose codes
# (OP_*, AT_*, CMP_*) loop.py compares

# the metrics columns of run_episodes, then one "battery_<agent>" column per agent
METRICS = ("steps", "time", "battery", "risk", "goals", "complete", "violated", "depleted", "damaged", "reward")


class WorldArrays(NamedTuple):
    """The world's tables (see `world.World` for each), and the index of "risk" among its quantities (-1: none)."""

    start: np.ndarray
    node_loc: np.ndarray
    node_flags: np.ndarray
    succ: np.ndarray
    battery: np.ndarray
    commit: np.ndarray
    arrive: np.ndarray
    gate: np.ndarray
    route_source: np.ndarray
    route_target: np.ndarray
    route_quantity: np.ndarray
    route_damage: np.ndarray
    need: np.ndarray
    cond_ops: np.ndarray
    atoms: np.ndarray
    bound_quantity: np.ndarray
    bound_location: np.ndarray
    bound_value: np.ndarray
    bound_strict: np.ndarray
    risk_q: int
    must_move: bool


class MaskArrays(NamedTuple):
    """The masks: a MASK_* mode, the strict automata (per component) and the crossing budgets (per agent)."""

    mode: int
    comp_of: np.ndarray  # (n,) each agent's component
    col_of: np.ndarray  # (n,) its column in that component
    comp_initial: np.ndarray  # (C,)
    allowed: np.ndarray  # (C, S, columns, A) int8
    nxt: np.ndarray  # (C, S, columns, A, 2) the state after a move, unharmed or damaged (-1: none)
    budget: np.ndarray  # (n, A) crossings allowed per abstract move
    live: np.ndarray  # (n,) any-order: 1 where the agent's budgets are one trail, so the check applies


class Keys(NamedTuple):
    """How a learner's state becomes one integer (mixed radix; see docs/runner.md and episodes.state_keys)."""

    N: int  # nodes per agent
    P: int  # team progress values
    M: int  # mask states per agent
    vstride: np.ndarray  # (L,) the progress digit of each location's visits
    fstride: int  # the progress digit of the flags
    bstride: np.ndarray  # (n, A) the mask digit of each remaining budget


class Learner(NamedTuple):
    """A learner's tables (rows are states met, in the order met) and whether it learns or only acts."""

    algo: int  # IQL, TEAMQ or WOLF
    Q: np.ndarray
    pi: np.ndarray  # WoLF-PHC only (else 1 x 1)
    avg: np.ndarray
    count: np.ndarray
    index: np.ndarray  # (W, 2) int64: state key -> row, an open-addressing hash table (`loop.index_slot`)
    used: np.ndarray  # (2,) rows used, keys in the index
    learn: bool
    copied: int  # rows 0..copied-1: values copied by partial policy reuse (Schedule.reuse_exploit)


class Watch(NamedTuple):
    """What agents perceive while they learn (adaptive runs, `adapt.py`): alarms raised where the world
    differs from the believed domain, and the moves forbidden once an alarm is raised (backup constraints).

    Ordinary runs pass `quiet_watch(...)`: no alarms, nothing forbidden."""

    seen: np.ndarray  # (n, N) alarm raised when agent i is at node u (an episode's start, or on arriving); -1: none
    crossed: np.ndarray  # (n, A) alarm raised when agent i completes move j (what only a crossing shows); -1
    veto_of: np.ndarray  # (alarms, n, A) int8: the moves an alarm forbids, from the step it is raised
    veto: np.ndarray  # (n, A) int8: the moves forbidden now (the loop adds those of the alarms it raises)
    raised: np.ndarray  # (alarms,) first episode each alarm was raised in (-1: not yet); set by the loop
    stop: bool  # return after the episode in which an alarm is first raised


def quiet_watch(n: int, N: int, A: int) -> Watch:
    return Watch(np.full((n, N), -1, np.int64), np.full((n, A), -1, np.int64), np.zeros((1, n, A), np.int8),
                 np.zeros((n, A), np.int8), np.full(1, -1, np.int64), False)


class Schedule(NamedTuple):
    """The hyperparameters the loop reads (TrainConfig's, as the loop's types)."""

    episodes: int
    max_steps: int
    alpha: float
    alpha_decay: float
    alpha_min: float
    gamma: float
    epsilon_start: float
    epsilon_end: float
    epsilon_fraction: float
    delta_win: float
    delta_lose: float
    battery: float
    idle_battery: float
    battery_weight: float
    damage_penalty: float
    flag_reward: float
    complete_reward: float
    reuse_exploit: float  # 1: no exploration in the rows reuse copied
