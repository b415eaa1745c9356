"""Storm's multi-objective queries, in forked processes: such a query may not terminate,
and Storm offers no safe per-call timeout (its alarm either kills the interpreter or returns 0). Several
queries run side by side, each with its own time limit; a forked child shares the built model.

Three kinds of query (Storm's own classification, by how many objectives are `=?`): achievability (none: a
truth value), numerical (one: a value, NaN when the thresholds cannot be met together) and Pareto (all: the
front). A Pareto answer's vertices are computed from the under-approximation's halfspaces, as its `vertices`
can miss Pareto points. Storm 2.0 gives no scheduler for any multi-objective result from Python, so policies
come from weighted sums (`weighted_policy`): one reward vector per weight vector, minimised with its
scheduler, which is deterministic and memoryless."""

from __future__ import annotations

import itertools
import math
import multiprocessing as mp
import time
from dataclasses import dataclass

import numpy as np
import stormpy
import stormpy.developer as dev
from stormpy.developer import storage

from amarlc.diagnostics import InternalError
from amarlc.storm.build import Built
from amarlc.storm.errors import STORM_ERRORS, first_line
from amarlc.storm.model_file import ModelDescription
from amarlc.storm.policies import Policy


@dataclass(frozen=True)
class MultiAnswer:
    """What Storm answered to one multi-objective query."""

    kind: str  # "value" | "truth" | "pareto" | "timeout" | "error"
    value: float | bool | None = None  # value: a number (NaN: infeasible); truth: a truth value
    points: tuple[tuple[float, ...], ...] = ()  # pareto: the front's vertices, objectives in the query's order
    error: str | None = None
    seconds: float = 0.0


def vertices(halfspaces: list[tuple[list[float], float]], tol: float = 1e-7) -> list[tuple[float, ...]]:
    """Every vertex of a polytope {x : n.x <= b for each (n, b)}: the feasible intersections of d halfspaces."""
    hs = [(np.array(n, dtype=float), float(b)) for n, b in halfspaces]
    if not hs:
        return []
    d = len(hs[0][0])
    out: set[tuple[float, ...]] = set()
    for combo in itertools.combinations(hs, d):
        a = np.array([n for n, _ in combo])
        if abs(np.linalg.det(a)) < 1e-12:
            continue
        x = np.linalg.solve(a, [b for _, b in combo])
        if all(n @ x <= b + tol * max(1.0, abs(b)) for n, b in hs):
            out.add(tuple(float(c) + 0.0 for c in x))
    distinct: list[tuple[float, ...]] = []
    for x in sorted(out):  # the same vertex, met through different halfspaces, differs in its last digits
        if not any(all(abs(a - b) <= 1e-6 * max(1.0, abs(b)) for a, b in zip(x, y)) for y in distinct):
            distinct.append(x)
    return distinct


def _answer(built: Built, program: ModelDescription, text: str, precision: str) -> tuple:
    prop = stormpy.parse_property(text, program)
    env = stormpy.environments.sound()
    env.modelchecker().multi().precision = stormpy.Rational(precision)
    result = stormpy.model_checking(built.model, prop, environment=env)
    if result.is_pareto_curve_check_result():
        under = result.get_under_approximation()
        if under is None:
            return ("error", "Storm returned no Pareto front")
        spaces = [(list(h.normal_vector), float(h.offset)) for h in under.halfspaces]
        return ("pareto", tuple(vertices(spaces)))
    s = built.model.initial_states[0]
    if not result.is_quantitative():  # achievability: a truth value
        return ("truth", bool(result[s]))
    return ("value", float(result.get_value(s)))


def _work(built: Built, program: ModelDescription, text: str, precision: str, child) -> None:
    try:
        child.send(_answer(built, program, text, precision))
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        child.send(("error", first_line(exc)))


def multi_queries(built: Built, program: ModelDescription, texts: list[str], timeout: float, jobs: int = 1,
                  precision: str = "1/100000") -> list[MultiAnswer]:
    """Several multi-objective queries, at most `jobs` at a time, each given `timeout` seconds."""
    ctx = mp.get_context("fork")
    answers: list[MultiAnswer] = [MultiAnswer("timeout", error=f"no answer within {timeout:g} s")] * len(texts)
    pending = list(range(len(texts)))
    running: dict[int, tuple] = {}
    while pending or running:
        while pending and len(running) < max(1, jobs):
            i = pending.pop(0)
            parent, child = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_work, args=(built, program, texts[i], precision, child), daemon=True)
            proc.start()
            running[i] = (proc, parent, time.monotonic(), time.monotonic() + timeout)
        for i, (proc, parent, started, deadline) in list(running.items()):
            if parent.poll(0.02):
                status, value = parent.recv()
                proc.join(5)
                del running[i]
                seconds = time.monotonic() - started
                if status == "error":
                    answers[i] = MultiAnswer("error", error=value, seconds=seconds)
                elif status == "pareto":
                    answers[i] = MultiAnswer("pareto", points=value, seconds=seconds)
                else:
                    answers[i] = MultiAnswer(status, value, seconds=seconds)
            elif time.monotonic() > deadline or not proc.is_alive():
                proc.kill()
                proc.join(5)
                del running[i]
    return answers


def numerical_multi(built: Built, program: ModelDescription, text: str, timeout: float) -> float | None:
    """The value of a numerical `multi(...)` query in the initial state: None on timeout, NaN when the
    constraints cannot be met together."""
    return numerical_multi_many(built, program, [text], timeout, 1)[0]


def numerical_multi_many(built: Built, program: ModelDescription, texts: list[str], timeout: float,
                         jobs: int) -> list[float | None]:
    """Several numerical queries, at most `jobs` at a time, each given `timeout` seconds (None: no answer in
    time); Storm failing on one is an internal error (amarlc wrote the query)."""
    out: list[float | None] = []
    for answer in multi_queries(built, program, texts, timeout, jobs):
        if answer.kind == "error":
            raise InternalError(f"Storm's multi-objective query failed: {answer.error}")
        if answer.kind == "truth":  # the constraints cannot be met together
            out.append(float("nan"))
        else:
            out.append(answer.value if answer.kind == "value" else None)
    return out


def weighted_policy(built: Built, program: ModelDescription, vector: np.ndarray, target: str | None) -> Policy:
    """Add `vector` (one reward per choice) as a reward model and minimise it until the state formula `target`
    (Storm's text; None: in total), with its scheduler (deterministic and memoryless). Rmin [F target] counts
    only the policies that reach the target with probability 1; no scheduler when the minimum is infinite."""
    m = built.model
    name = f"__amarlc_mo_{len(m.reward_models)}"
    m.add_reward_model(name, storage.SparseRewardModel(optional_state_action_reward_vector=[float(x) for x in vector]))
    body = "C" if target is None else f"F {target}"
    prop = stormpy.parse_property(f'R{{"{name}"}}min=? [{body}]', program)
    try:
        result = stormpy.model_checking(m, prop, extract_scheduler=True, environment=built.environment)
    except STORM_ERRORS as exc:
        raise InternalError(f"Storm could not optimise a weighted objective: {first_line(exc)}") from None
    value = float(result.get_value(m.initial_states[0]))
    if math.isinf(value) or math.isnan(value) or not result.has_scheduler():
        return Policy(None, value)
    return Policy(result.get_scheduler(), value)


def choice_rewards(built: Built, name: str) -> np.ndarray:
    """A reward structure as one reward per choice: its action rewards, plus the state's reward on each choice
    of that state (what an expected reward until a condition or in total counts the same way)."""
    m = built.model
    rm = m.get_reward_model(name)
    out = np.zeros(m.nr_choices)
    if rm.has_state_action_rewards:
        out += np.array(rm.state_action_rewards, dtype=float)
    if rm.has_state_rewards:
        nci = m.nondeterministic_choice_indices
        state = np.array(rm.state_rewards, dtype=float)
        counts = np.diff(np.array(list(nci)))
        out += np.repeat(state, counts)
    if rm.has_transition_rewards:
        raise InternalError(f"the reward structure {name!r} has transition rewards, which amarlc does not weigh")
    return out


class WeightVectorChecker:
    """Storm's own weighted-sum checker for a Pareto query (developer API): for a weight vector (over the
    objectives in their own directions, on their raw values), a point of the front that is optimal for it and
    a deterministic scheduler reaching it, with the memory Storm's preprocessing added (mapped back to the
    model). Same semantics as Storm's Pareto query, probabilities included; Storm refuses objectives with a
    step bound here (its scheduler retrieval is for objectives without time bound)."""

    def __init__(self, built: Built, program: ModelDescription, text: str):
        prop = stormpy.parse_property(text, program)
        self.model = built.model
        self.env = stormpy.environments.sound()
        try:
            self.checker, self.reverse = dev.create_weight_vector_checker(self.env, built.model,
                                                                          prop.get_raw_formula(), True)
            self.checker.set_weighted_precision(1e-6)
        except STORM_ERRORS as exc:
            raise ValueError(first_line(exc)) from None

    def solve(self, weights) -> tuple[tuple[float, ...], Policy, int]:
        """The point, the policy (memoryless when Storm's scheduler, restricted to its first memory state, is
        one that reaches the same point: `memory` is then 1) and the memory it needs."""
        try:
            self.checker.check(self.env, [float(w) for w in weights])
            point = tuple(float(x) for x in self.checker.get_achievable_point())
            sched = self.checker.compute_scheduler()
            if self.reverse is not None:
                sched = self.reverse.create_memory_scheduler_from_product_scheduler(sched)
        except STORM_ERRORS as exc:
            raise ValueError(first_line(exc)) from None
        if sched.memoryless:
            return point, Policy(sched, math.nan), 1
        return point, Policy(sched, math.nan), int(sched.memory_size)

    def memoryless(self, policy: Policy) -> Policy:
        """The scheduler restricted to its first memory state (to be checked against the point)."""
        return Policy(policy.scheduler.get_memoryless_scheduler_for_memory_state(0), math.nan)
