"""The lexicographic corner of a stochastic front on Storm's whole model: the greatest probability of completing,
then the least cost among the policies that keep it.

A weighted sum with the costs at a small weight takes a policy a little more likely to fail where that is much
cheaper, so the corner is computed in two exact steps instead. First Storm's Pmax of reaching the goal in every
state; a choice is *tight* in s when the sum over its outcomes of p x Pmax(t) is Pmax(s) (within Storm's
precision). Under tight choices Pmax(s_t) is a martingale, so a policy of tight choices that reaches the model's
over states surely completes with probability exactly Pmax(init); and every policy that completes with Pmax(init)
takes only tight choices in the states it reaches. Then the cost is minimised until the over states on the
sub-model that keeps only the tight choices (Storm's subsystem builder), and its scheduler is mapped back to the
whole model. The corner is checked on the chain it induces: its probability of completing must be Pmax(init) within
Storm's precision; if not, Pmax is computed again more precisely (fewer choices pass as tight), and then the corner
is refused rather than returned as the lexicographic one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import stormpy
import stormpy.developer as dev

from amarlc.diagnostics import InternalError
from amarlc.storm.build import Built, ModelStats
from amarlc.storm.errors import first_line
from amarlc.storm.model_file import ModelDescription, parse_property
from amarlc.storm.policies import Policy, induced_chain, minimise

PRECISIONS = (1e-6, 1e-10)  # Storm's relative precision for Pmax, the sound default first, then the escalation


@dataclass(frozen=True)
class Corner:
    """The lexicographic corner: a deterministic policy of the whole model (None: refused, `why` says why), Storm's
    greatest probability of completing at the initial state, the corner's own on its chain, and how many choices
    were tight of all."""

    policy: Policy | None
    pmax: float
    probability: float | None  # on the corner's chain
    tight: int
    choices: int
    precision: float  # Storm's relative precision of the Pmax values the tight choices were judged by
    why: str = ""


def state_pmax(built: Built, program: ModelDescription, goal: str, precision: float
               ) -> tuple[np.ndarray, stormpy.models.Scheduler]:
    """Pmax of reaching `goal` (a label) in every state, with Storm's sound settings at `precision` (relative), and
    its scheduler (a scheduler of the whole model: the corner's choices are written into it)."""
    env = stormpy.environments.sound()
    env.solver().min_max().precision = stormpy.Rational(f"1/{round(1 / precision)}")
    prop = parse_property(program, f'Pmax=? [F "{goal}"]')
    try:
        result = stormpy.model_checking(built.model, prop, extract_scheduler=True, environment=env)
    except RuntimeError as exc:
        raise InternalError(f"Storm could not compute the greatest probability of {goal}: {first_line(exc)}") from None
    return np.array(result.get_value_vector(), dtype=float), result.get_scheduler()


def tight_choices(built: Built, values: np.ndarray, tolerance: float) -> np.ndarray:
    """Per choice of the model, whether it is tight for `values` (Pmax per state): the sum over its outcomes of
    p x values(t) is at least the best such sum of its state minus `tolerance` (the best is Pmax(s) itself up to
    Storm's precision; judging against it keeps at least one choice in every state)."""
    m = built.model
    lengths, columns, probabilities = transitions(built)
    # every choice has an outcome and every state a choice (Storm fixes deadlocks), so no segment is empty
    sums = np.add.reduceat(probabilities * values[columns], _starts(lengths))
    groups = np.array(m.nondeterministic_choice_indices, dtype=np.int64)
    best = np.maximum.reduceat(sums, groups[:-1])
    return sums >= np.repeat(best, np.diff(groups)) - tolerance


def transitions(built: Built) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The transition matrix as arrays: per choice its number of outcomes, and per entry (choice by choice) the
    successor and the probability; read once per model, entry by entry over the matrix (a row at a time through
    stormpy is ten times slower)."""
    if "transitions" not in built._cache:
        matrix = built.model.transition_matrix
        choices = built.model.nr_choices
        lengths = np.fromiter((len(matrix.get_row(c)) for c in range(choices)), dtype=np.int64, count=choices)
        entries = int(lengths.sum())
        index = np.int32 if built.model.nr_states < 2**31 else np.int64
        columns = np.fromiter((e.column for e in matrix), dtype=index, count=entries)
        probabilities = np.fromiter((e.value for e in matrix), dtype=float, count=entries)
        built._cache["transitions"] = (lengths, columns, probabilities)
    return built._cache["transitions"]


def _starts(lengths: np.ndarray) -> np.ndarray:
    starts = np.zeros(len(lengths), dtype=np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    return starts


def lexicographic_corner(built: Built, program: ModelDescription, vector: np.ndarray, goal: str = "done",
                         target: str = "end") -> Corner:
    """The policy with the greatest probability of reaching `goal`, then the least expected `vector` (a reward per
    choice of the whole model) until `target` among the policies that keep that probability and reach `target`
    surely; checked on its chain (module docstring). `policy` is None when no policy of tight choices reaches
    `target` surely, or when the corner's chain does not attain Pmax even at the finer precision."""
    m = built.model
    init = m.initial_states[0]
    why = ""
    for precision in PRECISIONS:
        values, scheduler = state_pmax(built, program, goal, precision)
        pmax = float(values[init])
        # each computed value is within precision x value of the true one: a tight choice's sum is within twice that
        # of its state's best sum
        tolerance = 2 * precision * max(1.0, float(values.max(initial=0.0)))
        tight = tight_choices(built, values, tolerance)
        sub, to_old = _tight_submodel(built, tight)
        found = minimise(sub, program, vector[to_old], target)
        if found.scheduler is None:
            return Corner(None, pmax, None, int(tight.sum()), m.nr_choices, precision,
                          f'no policy of tight choices reaches "{target}" with probability 1')
        policy = Policy(_mapped_back(built, sub, to_old, found.scheduler, scheduler), found.value)
        chain = induced_chain(built, policy)
        probability = float(stormpy.model_checking(
            chain.model, parse_property(program, f'P=? [F "{goal}"]'),
            environment=built.environment).get_value_vector()[chain.model.initial_states[0]])
        if abs(probability - pmax) <= tolerance + 2 * built_precision(built) * max(1.0, pmax):
            return Corner(policy, pmax, probability, int(tight.sum()), m.nr_choices, precision)
        why = (f"the corner completes with {probability:.12g} on its chain, Storm's greatest probability is "
               f"{pmax:.12g} (relative precision {precision:g})")
    return Corner(None, pmax, probability, int(tight.sum()), m.nr_choices, PRECISIONS[-1], why)


def built_precision(built: Built) -> float:
    """The relative precision of the model's own sound settings (the chain's check)."""
    return float(built.environment.solver().min_max().precision)


def _tight_submodel(built: Built, tight: np.ndarray) -> tuple[Built, np.ndarray]:
    """The model with only the tight choices (every state kept, numbered as before), and for each of its choices the
    whole model's."""
    m = built.model
    options = dev.SubsystemBuilderOptions()
    options.build_action_mapping = True
    options.build_state_mapping = True
    kept = dev.storage.BitVector(m.nr_choices, [int(c) for c in np.flatnonzero(tight)])
    result = dev.build_subsystem(m, dev.storage.BitVector(m.nr_states, True), kept, True, options)
    sub = result.model
    states = list(result.new_to_old_state_index_mapping)
    if sub.nr_states != m.nr_states or states != list(range(m.nr_states)):
        raise InternalError("internal error: Storm's sub-model of the tight choices renumbered the states")
    to_old = np.array(list(result.new_to_old_action_index_mapping), dtype=int)
    stats = ModelStats(int(sub.nr_states), int(sub.nr_transitions), int(sub.nr_choices), "sparse", 0.0)
    return Built(sub, stats, "sparse", built.environment), to_old


def _mapped_back(built: Built, sub: Built, to_old: np.ndarray, chosen: stormpy.models.Scheduler,
                 whole: stormpy.models.Scheduler) -> stormpy.models.Scheduler:
    """The sub-model's scheduler as a scheduler of the whole model: `whole` (a memoryless deterministic scheduler of
    the whole model) with, in every state, the whole model's choice the sub-model's chose (its first tight choice where
    the sub-model's scheduler chose nothing: a state the policy does not reach, or one over)."""
    if not (whole.memoryless and whole.deterministic):
        raise InternalError("internal error: Storm's Pmax scheduler is not memoryless and deterministic")
    old = built.model.nondeterministic_choice_indices
    new = sub.model.nondeterministic_choice_indices
    choice_type = type(whole.get_choice(0))
    for s in range(built.model.nr_states):
        picked = chosen.get_choice(s)
        local = picked.get_deterministic_choice() if picked.defined else 0
        whole.set_choice(choice_type(int(to_old[new[s] + local]) - old[s]), s)
    return whole


__all__ = ["Corner", "PRECISIONS", "lexicographic_corner", "state_pmax", "tight_choices", "transitions"]
