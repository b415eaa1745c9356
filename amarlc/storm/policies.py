"""Policies of a sparse model built with choice labels: weighted objectives minimised with their
scheduler, the chain a policy induces, and the states it reaches (for reading it back)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import stormpy
from stormpy.developer import storage

from amarlc.diagnostics import InternalError
from amarlc.storm.build import Built, ModelStats
from amarlc.storm.errors import first_line
from amarlc.storm.model_file import ModelDescription

Valuation = dict[str, int | bool]
PolicyGraph = dict[int, tuple[Valuation, str, list[tuple[float, int]]]]  # state -> (valuation, action, successors)


@dataclass(frozen=True)
class Policy:
    """A deterministic memoryless policy of a built model; no scheduler when the objective is infinite."""

    scheduler: stormpy.models.Scheduler | None
    value: float


def reward_vector(built: Built, name: str) -> np.ndarray:
    """Per-choice rewards of a reward structure (amarlc's structures are action rewards)."""
    rm = built.model.get_reward_model(name)
    if not rm.has_state_action_rewards:
        return np.zeros(built.model.nr_choices)
    return np.array(rm.state_action_rewards, dtype=float)


def choice_vector(built: Built, actions: set[str]) -> np.ndarray:
    """1 for every choice labelled with one of `actions` (a move counter for tie-breaking)."""
    m = built.model
    out = np.zeros(m.nr_choices)
    labels = m.choice_labeling
    for c in range(m.nr_choices):
        if labels.get_labels_of_choice(c) & actions:
            out[c] = 1.0
    return out


def entry_vector(built: Built, label: str) -> np.ndarray:
    """Per choice, the probability of entering a state with `label` from one without it: as a reward minimised
    until the model's over states, its expectation is the probability of ever entering a `label` state (the
    probability of failing, with "stuck"; each run enters the over states at most once)."""
    m = built.model
    inside = m.labeling.get_states(label)
    matrix = m.transition_matrix
    nci = m.nondeterministic_choice_indices
    out = np.zeros(m.nr_choices)
    for s in range(m.nr_states):
        if inside.get(s):
            continue
        for c in range(nci[s], nci[s + 1]):
            out[c] = sum(float(e.value) for e in matrix.get_row(c) if inside.get(int(e.column)))
    return out


def minimise(built: Built, program: ModelDescription, vector: np.ndarray, target: str) -> Policy:
    """Add `vector` as a reward model and minimise it until `target` (a label), with the policy.

    Rmin [F target] only counts policies that reach the target with probability 1."""
    m = built.model
    name = f"__amarlc_ws_{len(m.reward_models)}"
    m.add_reward_model(name, storage.SparseRewardModel(optional_state_action_reward_vector=list(vector)))
    prop = stormpy.parse_property(f'R{{"{name}"}}min=? [F "{target}"]', program)
    try:
        result = stormpy.model_checking(m, prop, extract_scheduler=True, environment=built.environment)
    except RuntimeError as exc:
        raise InternalError(f"Storm could not optimise a weighted objective: {first_line(exc)}") from None
    value = result.get_value(m.initial_states[0])
    if math.isinf(value):
        return Policy(None, value)
    return Policy(result.get_scheduler(), value)


def induced_chain(built: Built, policy: Policy) -> Built:
    """The Markov chain a policy induces (reachable part), for re-checking every requirement on it."""
    dtmc = built.model.apply_scheduler(policy.scheduler, True)
    stats = ModelStats(int(dtmc.nr_states), int(dtmc.nr_transitions), int(dtmc.nr_states), "sparse", 0.0)
    return Built(dtmc, stats, "sparse", built.environment)


def policy_graph(built: Built, policy: Policy) -> tuple[int, PolicyGraph]:
    """The initial state, and the states a policy reaches from it with their valuation, the action
    taken and the successors as (probability, state)."""
    nci = built.model.nondeterministic_choice_indices
    return _reached(built, lambda s: nci[s] + policy.scheduler.get_choice(s).get_deterministic_choice())


def run_graph(built: Built, hidden: frozenset[str] = frozenset()) -> tuple[int, PolicyGraph]:
    """The states of a model built for one run (the model composed with a module that allows one action
    at a time: one choice per state), as a policy graph; `hidden` variables are left out of valuations."""
    nci = built.model.nondeterministic_choice_indices

    def only_choice(s: int) -> int:
        if nci[s + 1] - nci[s] != 1:
            raise InternalError(f"internal error: a run's model has {nci[s + 1] - nci[s]} choices in state {s}")
        return nci[s]

    return _reached(built, only_choice, hidden)


def _reached(built: Built, choice_of, hidden: frozenset[str] = frozenset()) -> tuple[int, PolicyGraph]:
    """Walk from the initial state taking `choice_of(state)` (a row of the transition matrix) in each."""
    m = built.model
    labels = m.choice_labeling
    matrix = m.transition_matrix
    out: PolicyGraph = {}
    todo = [m.initial_states[0]]
    while todo:
        s = todo.pop()
        if s in out:
            continue
        choice = choice_of(s)
        action = sorted(labels.get_labels_of_choice(choice))
        succ = [(float(e.value), int(e.column)) for e in matrix.get_row(choice)]
        # Storm leaves out variables that are constant over the model: a one-state run has "null"
        valuation = {k: v for k, v in (json.loads(str(m.state_valuations.to_json(s))) or {}).items() if k not in hidden}
        out[s] = (valuation, action[0] if action else "", succ)
        todo.extend(t for _, t in succ if t not in out)
    return m.initial_states[0], out
