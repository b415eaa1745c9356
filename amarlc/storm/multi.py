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
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Callable, TypeVar

import numpy as np
import stormpy
import stormpy.developer as dev
from stormpy.developer import storage

from amarlc.diagnostics import InternalError
from amarlc.ir.formula import Bound, Multi, Prob, Reward
from amarlc.ir.pctl import storm_text
from amarlc.storm.build import Built
from amarlc.storm.errors import STORM_ERRORS, first_line
from amarlc.storm.model_file import ModelDescription
from amarlc.storm.policies import Policy
from amarlc.storm.settings import model_type

T = TypeVar("T")


@dataclass(frozen=True)
class MultiAnswer:
    """What Storm answered to one multi-objective query."""

    kind: str  # "value" | "truth" | "pareto" | "timeout" | "error"
    value: float | bool | None = None  # value: a number (NaN: infeasible); truth: a truth value
    points: tuple[tuple[float, ...], ...] = ()  # pareto: the front's vertices, objectives in the query's order
    error: str | None = None
    seconds: float = 0.0
    notes: tuple[str, ...] = ()  # what amarlc decided before or after asking Storm (guarded_multi_queries)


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


PRECISION = "1/100000"  # Storm's multi-objective precision for a checked query
MULTI_SETTINGS = "sound, multi-objective precision 1e-5"  # what results.json says answered a multi-objective query


def multi_queries(built: Built, program: ModelDescription, texts: list[str], timeout: float, jobs: int = 1,
                  precision: str = PRECISION) -> list[MultiAnswer]:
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


# --- thresholds of exactly 0 or 1 ------------------------------------------------------------------------
# Storm's multi-objective engine approximates the achievable set from inside and outside; a probability threshold
# of exactly 1 (or 0) lies on its boundary, and there Storm 2.0 answers wrongly (hand.nm: multi(Pmax=? [F "goal"],
# P>=1 [F "end"]) gave 0.5858 where every policy reaches "end" and the answer is 1; multi(P>=0.9 [F "goal"],
# P>=1 [F "end"]) false where it holds; multi(..., P<=0 [F ...]) may not terminate). Such a threshold is decided
# first on its own, by Storm's single-objective engine (whose qualitative graph analysis gives 0 and 1 exactly):
# met by every policy, it is dropped; by none, the query is infeasible; by some only, the query is refused.

QUALITATIVE_TOLERANCE = 1e-12  # a step-bounded probability summed in doubles: 1 - 1e-16 is 1


def qualitative(o) -> bool:
    """A probability threshold at 0 or 1 (at least 1, greater than 0, at most 0, less than 1, and the trivial
    or impossible at least 0, at most 1, greater than 1, less than 0)."""
    return isinstance(o, Prob) and o.bound is not None and o.bound.value in (0, 1)


def _extreme(built: Built, program: ModelDescription, o: Prob, direction: str) -> float:
    from amarlc.storm.check import check
    from amarlc.storm.model_file import parse_property

    res = check(built, parse_property(program, storm_text(Prob(o.path, direction, None))))
    if res.error or not isinstance(res.value, (int, float)):
        raise ValueError(f"Storm could not check the threshold {storm_text(o)} alone, as amarlc does before a "
                         f"multi-objective query with a threshold of exactly 0 or 1: {res.error}")
    v = float(res.value)
    return 0.0 if abs(v) <= QUALITATIVE_TOLERANCE else 1.0 if abs(v - 1) <= QUALITATIVE_TOLERANCE else v


def _meets(b: Bound, x: float) -> bool:
    v = float(b.value)
    return {">=": x >= v, ">": x > v, "<=": x <= v, "<": x < v}[b.op]


@dataclass(frozen=True)
class Guarded:
    """A multi-objective query after the objectives amarlc can decide alone were decided: `answer` when that
    settles it (or refuses it), else `text` to ask Storm (`single`: a single-objective property, a probability
    left alone), with `notes` saying what was decided. `constant`: the optimised objective has this value under
    every policy, so the query's value is `constant` when `text` (the thresholds left, an achievability query)
    holds, and there is none when it does not."""

    answer: MultiAnswer | None
    text: str = ""
    single: bool = False
    notes: tuple[str, ...] = ()
    asked: Multi | None = None  # the query `text` says, when it is a multi-objective one
    constant: float | None = None


def _holds_initially(built: Built, program: ModelDescription, state) -> bool:
    """Whether the state formula `state` holds in the (first) initial state."""
    from amarlc.storm.check import check
    from amarlc.storm.model_file import parse_property

    res = check(built, parse_property(program, storm_text(state)))
    if res.error or not isinstance(res.value, bool):
        raise ValueError(f"Storm could not check {storm_text(state)} in the initial state: {res.error}")
    return res.value


def _reached_at_once(built: Built, program: ModelDescription, o) -> bool:
    """An expected reward until a condition that already holds in the initial state: 0 under every policy. Storm's
    multi-objective engine refuses such an objective ("Unexpected type of sub-formula")."""
    return isinstance(o, Reward) and o.kind == "reach" and o.target is not None \
        and _holds_initially(built, program, o.target)


def _decided(b: Bound, x: float) -> bool:
    """A threshold is decided by a value computed alone only away from its edge, or where the value or the
    threshold is exactly 0 or 1 (the single-objective engine's graph analysis gives those exactly)."""
    limit = float(b.value)
    return b.value in (0, 1) or x in (0.0, 1.0) or abs(x - limit) > EDGE * max(1.0, abs(limit))


def guard(built: Built, program: ModelDescription, f: Multi, text: str, achievability: bool) -> Guarded:
    """Decide alone what Storm's multi-objective engine gets wrong or refuses: thresholds at 0 or 1 (see above),
    any probability threshold that every policy meets or none does (Storm refuses an objective whose target holds
    in the initial state: "currently not implemented"), an expected reward until a condition that holds at once
    (0), and an optimised probability that every policy gives the same value. A probability left alone is asked of
    Storm's single-objective engine (exact where the multi-objective one approximates: multi(Pmax=? [F "goal"])
    alone gave 0.99999625 on hand.nm, Pmax=? [F "goal"] gives 1)."""
    if len(f.objectives) == 1 and isinstance(f.objectives[0], Prob):
        # one probability: Storm's single-objective engine, exact at 0 and 1 (not a reward: there a single
        # objective counts only policies that reach the target, a multi-objective one all of them)
        return _alone(f.objectives[0], ())
    kept, notes = [], []
    free = [o for o in f.objectives if o.bound is None]
    constant: float | None = None
    for o in f.objectives:
        said = storm_text(o)
        try:
            if isinstance(o, Prob):
                lo, hi = _extreme(built, program, o, "min"), _extreme(built, program, o, "max")
            elif _reached_at_once(built, program, o):
                lo = hi = 0.0
            else:
                kept.append(o)
                continue
        except ValueError as exc:
            return Guarded(MultiAnswer("error", error=str(exc)), notes=tuple(notes))
        if o.bound is None:
            if len(free) == 1 and hi - lo <= QUALITATIVE_TOLERANCE:
                constant = lo
                notes.append(f"{said} is {lo:.6g} under every policy, so the value is {lo:.6g} wherever the other "
                             "thresholds can be met")
                continue
            kept.append(o)
            continue
        worst, best = (lo, hi) if o.bound.op in (">=", ">") else (hi, lo)
        lower = o.bound.op in (">=", ">")
        if _meets(o.bound, worst) and _decided(o.bound, worst):
            notes.append(f"{said} holds under every policy (its {'least' if lower else 'greatest'} value is "
                         f"{worst:.6g}), so it was dropped before asking Storm's multi-objective engine")
            continue
        if not _meets(o.bound, best) and _decided(o.bound, best):
            notes.append(f"no policy meets {said} (its {'greatest' if lower else 'least'} value is {best:.6g})")
            return Guarded(MultiAnswer("truth", False) if achievability else MultiAnswer("value", math.nan),
                           notes=tuple(notes))
        if qualitative(o):
            why = (f"{said} holds under some policies and not others (values from {lo:.6g} to {hi:.6g}), and Storm's "
                   "multi-objective engine is unreliable at a threshold of exactly 0 or 1 (it approximates the "
                   "achievable values and the threshold lies on their edge; on a small MDP it answered 0.59 where "
                   "the answer is 1), so amarlc does not report its number: bound it short of the edge ('at least "
                   "0.999', 'at most 0.001') for Storm's approximation")
            return Guarded(MultiAnswer("error", error=why), notes=tuple(notes))
        kept.append(o)
    if not kept:  # every threshold holds under every policy (and the optimised objective, if any, is constant)
        return Guarded(MultiAnswer("truth", True) if constant is None else MultiAnswer("value", constant),
                       notes=tuple(notes))
    if len(kept) == 1 and isinstance(kept[0], Prob):  # one probability left: Storm's single-objective engine
        return replace(_alone(kept[0], tuple(notes)), constant=constant)
    if len(kept) == len(f.objectives):
        return Guarded(None, text, asked=f)
    return Guarded(None, storm_text(Multi(tuple(kept))), False, tuple(notes), Multi(tuple(kept)), constant)


# Storm decides an achievability query from approximations of the achievable set; a threshold on its edge (a
# policy meets it exactly: hand.nm's time 3 and risk 0.1 on the safe route) came out false. A false answer is
# therefore checked by the numerical query of its first objective under the other thresholds: when the best
# value lies within this (relative) distance of the threshold, the answer is undecided, not false.
EDGE = 1e-4


def edge_query(f: Multi) -> tuple[Multi, Bound] | None:
    """The numerical query behind achievability `f` (its first threshold optimised, the others kept), and that
    threshold; None when the first objective has no bound."""
    first = f.objectives[0]
    if first.bound is None:
        return None
    best = "max" if first.bound.op in (">=", ">") else "min"
    return Multi((replace(first, bound=None, direction=best), *f.objectives[1:])), first.bound


def _on_edge(answer: MultiAnswer, bound: Bound) -> bool:
    if answer.kind != "value" or not isinstance(answer.value, float) or math.isnan(answer.value):
        return False
    limit = float(bound.value)
    return abs(answer.value - limit) <= EDGE * max(1.0, abs(limit)) or _meets(bound, answer.value)


def _alone(o: Prob, notes: tuple[str, ...]) -> Guarded:
    """One probability left: asked of Storm's single-objective engine, a threshold as 'there is a policy' (the
    optimum in the threshold's direction meets it)."""
    if o.bound is None:
        return Guarded(None, storm_text(o), True, notes)
    best = "max" if o.bound.op in (">=", ">") else "min"
    return Guarded(None, storm_text(replace(o, direction=best)), True, notes)


def _single(built: Built, program: ModelDescription, text: str) -> MultiAnswer:
    from amarlc.storm.check import check
    from amarlc.storm.model_file import parse_property

    res = check(built, parse_property(program, text))
    if res.error:
        return MultiAnswer("error", error=res.error, seconds=res.seconds)
    if isinstance(res.value, bool):
        return MultiAnswer("truth", res.value, seconds=res.seconds)
    return MultiAnswer("value", float(res.value), seconds=res.seconds)


def _clamp(f: Multi, answer: MultiAnswer) -> MultiAnswer:
    """A value within Storm's precision of the range it must lie in, brought into it (a probability in [0, 1], an
    expected reward at least 0: Storm's multi-objective rewards are non-negative)."""
    if answer.kind != "value" or not isinstance(answer.value, float) or math.isnan(answer.value):
        return answer
    goal, v = f.objectives[0], answer.value
    if isinstance(goal, (Prob, Reward)) and -1e-4 < v < 0:
        v = 0.0
    if isinstance(goal, Prob) and 1 < v < 1 + 1e-4:
        v = 1.0
    return answer if v == answer.value else MultiAnswer(answer.kind, v, answer.points, answer.error, answer.seconds,
                                                        answer.notes)


NO_POLICY = ("no policy is written: Storm gives no scheduler for a multi-objective query, and the policy that meets "
             "the thresholds may have to be randomised (no deterministic one may); a trade-off ('Trade off A against "
             "B') gives a policy at each vertex of its front")


def guarded_multi_queries(built: Built, program: ModelDescription, formulas: list[Multi | None], texts: list[str],
                          timeout: float, jobs: int = 1) -> list[MultiAnswer]:
    """multi_queries, with each English query's thresholds of exactly 0 or 1 decided first (`guard`) and its value
    kept in the range it must lie in; `formulas[i]` None (a user's PCTL multi(...)): asked as written.
    `achievability` is told by the formula: no objective without a bound."""
    answers: list[MultiAnswer | None] = [None] * len(texts)
    ask: list[int] = []
    asked: list[str] = []
    notes: dict[int, tuple[str, ...]] = {}
    single: set[int] = set()  # asked of the single-objective engine
    constants: dict[int, float] = {}  # the optimised objective is this under every policy (Guarded.constant)
    queried: dict[int, Multi] = {}  # achievability queries asked of the multi-objective engine
    for i, (f, text) in enumerate(zip(formulas, texts)):
        if not isinstance(f, Multi):
            ask.append(i)
            asked.append(text)
            continue
        g = guard(built, program, f, text, all(o.bound is not None for o in f.objectives))
        notes[i] = g.notes
        if g.answer is None and g.constant is not None:
            constants[i] = g.constant
        if g.answer is not None:
            answers[i] = g.answer
        elif g.single:
            answers[i] = _single(built, program, g.text)
            single.add(i)
            notes[i] = (*g.notes, f"one probability left: asked of Storm's single-objective engine as {g.text} "
                        "(exact where the multi-objective engine approximates)")
        else:
            ask.append(i)
            asked.append(g.text)
            if g.asked is not None and all(o.bound is not None for o in g.asked.objectives):
                queried[i] = g.asked
    for i, a in zip(ask, multi_queries(built, program, asked, timeout, jobs)):
        answers[i] = a
    # a false achievability: is a threshold on the edge of what the policies achieve?
    edges = {i: edge_query(queried[i]) for i in ask if i in queried and answers[i].kind == "truth"
             and answers[i].value is False and len(queried[i].objectives) > 1}
    edges = {i: e for i, e in edges.items() if e is not None}
    if edges:
        found = multi_queries(built, program, [storm_text(q) for q, _ in edges.values()], timeout, jobs)
        for (i, (q, bound)), best in zip(edges.items(), found):
            if _on_edge(best, bound):
                answers[i] = MultiAnswer(
                    "error", error=f"undecided: the best {storm_text(q.objectives[0])} under the other thresholds "
                    f"is {best.value:.6g}, within Storm's precision of the threshold {float(bound.value):g}, where "
                    "Storm's achievability answer is not reliable (it answered false where a policy meets the "
                    "thresholds exactly): bound it a little short of the edge", seconds=answers[i].seconds)
            elif best.kind == "value" and not math.isnan(best.value):
                notes[i] = (*notes.get(i, ()), f"the best {storm_text(q.objectives[0])} under the other thresholds "
                            f"is {best.value:.6g}")
    for i, c in constants.items():  # the thresholds left were asked as achievability: met, the value is c
        a = answers[i]
        if a.kind == "truth":
            answers[i] = MultiAnswer("value", c if a.value else math.nan, seconds=a.seconds)
            single.add(i)  # an exact value, not Storm's multi-objective approximation
    out = []
    for i, a in enumerate(answers):
        if isinstance(formulas[i], Multi):
            a = _clamp(formulas[i], a)
            met = (a.kind == "truth" and a.value is True) or (a.kind == "value" and not math.isnan(a.value))
            if met and i not in single:
                notes[i] = (*notes.get(i, ()), NO_POLICY)
            if a.kind == "value" and not math.isnan(a.value) and i not in single:
                notes[i] = (*notes.get(i, ()), f"Storm's multi-objective value, to within its precision "
                            f"({float(Fraction(PRECISION)):g}): its last digits are approximate")
        if notes.get(i):
            a = MultiAnswer(a.kind, a.value, a.points, a.error, a.seconds, (*a.notes, *notes[i]))
        out.append(a)
    return out


def each_initial_state(built: Built, run: Callable[[], T]) -> list[T]:
    """run() once per initial state of a sparse model, with its "init" label narrowed to that state (Storm's
    multi-objective engine takes a model with one initial state, and reads them from that label when it is
    called; forked queries inherit it); the label is restored afterwards."""
    labeling = built.model.labeling
    whole = labeling.get_states("init")
    out = []
    try:
        for s in list(built.model.initial_states):
            labeling.set_states("init", storage.BitVector(built.model.nr_states, [s]))
            out.append(run())
    finally:
        labeling.set_states("init", whole)
    return out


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
    weights = storage.SparseRewardModel(optional_state_action_reward_vector=[float(x) for x in vector])
    if "" in m.reward_models and model_type(m) == "mdp":  # a model's unnamed structure: see _scratch
        m = _scratch(m, name, weights)
    else:
        m.add_reward_model(name, weights)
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


def _scratch(m, name: str, weights):
    """The MDP m's states and choices with one reward model, `weights`, and nothing else: Storm's R without a name
    (a model's unnamed structure, "the expected reward") takes the model's only reward model and fails once there
    are two, so the weighted sums are not added to the model that requirements are checked on (nor to the chains
    its policies induce). The scheduler found on the copy is one of m (same states, same choices)."""
    components = storage.SparseModelComponents(transition_matrix=m.transition_matrix, state_labeling=m.labeling,
                                               reward_models={name: weights}, rate_transitions=False)
    return storage.SparseMdp(components)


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
