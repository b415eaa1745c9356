"""What every sentence family shares: what a translation is, what the mission's requirements are resolved
against, and one requirement's context (its labels, bounds, step bounds, conditions, reward names)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction

from amarlc.diagnostics import Collector, Span, did_you_mean
from amarlc.front.mission_syntax import BoundPhrase, Condition, ProbabilityPhrase, StateSet, StepBound, Words
from amarlc.front.objectives import Objective, Selection, TradeOff
from amarlc.front.vocabulary import ConditionReader, Vocabulary, phrase, singular
from amarlc.ir.cond import And, Cond, MissionDone, MissionOver, ModelExpression, ModelLabel, Not, Or
from amarlc.ir.english import Vocabulary as Wording
from amarlc.ir.formula import TRUE, Atom, Bound, Expression, F, Formula, G, Prob, Steps, conj, disj, implies, neg
from amarlc.numeric import MAX_STEPS, decimal_text, limit_words, parse_number, shown, too_large

RISK_WORDS = ("risk", "detection", "exposure", "danger", "damage")
GOAL_WORDS = ("flag", "goal", "reward", "number of flag", "collected flag", "flags collected", "item")


@dataclass(frozen=True)
class Reading:
    """How a requirement was read; shown by `amarlc explain` and stored in results.json."""

    pattern: str
    scope: str = "globally"
    probability: str = "run"  # "run" | "trigger" | "none"
    quantifier: str = "exists"  # "exists" | "forall" | "query" | "none"


@dataclass(frozen=True)
class Translation:
    """One English requirement, translated: its formula, verdict bound, reading, the labels it defines, notes,
    what it asks of the synthesis stage, and its read-back."""

    kind: str  # pattern | question | reward | objective | tradeoff | selection
    formula: Formula | None
    bound: Bound | None
    reading: Reading
    labels: tuple[tuple[str, Cond], ...] = ()
    notes: tuple[str, ...] = ()
    checked: bool = True
    objective: Objective | None = None  # an objective sentence: what to minimise or maximise
    tradeoff: TradeOff | None = None
    selection: Selection | None = None
    state_rewards: tuple[str, ...] = ()
    readback: str = ""


@dataclass(frozen=True)
class Setting:
    """What a mission's requirements are resolved against: a domain's vocabulary, a user's model (its type,
    labels and reward structures), or neither when that could not be read (then only what does not depend on
    it is checked)."""

    vocabulary: Vocabulary | None = None
    model_type: str = "mdp"  # "mdp" | "dtmc" | ...
    model_labels: frozenset[str] | None = None
    model_rewards: frozenset[str] | None = None
    model_names: frozenset[str] | None = None  # its variables and constants (what braces may name)

    @property
    def is_chain(self) -> bool:
        """A DTMC or CTMC: no policies, so probabilities and expectations have no minimum or maximum."""
        return self.model_type in ("dtmc", "ctmc")

    @property
    def continuous_time(self) -> bool:
        """A CTMC: step bounds are bounds on time, in the model's own time unit."""
        return self.model_type == "ctmc"

    @property
    def unavailable(self) -> bool:
        return self.vocabulary is None and self.model_labels is None


class Context:
    """One requirement being translated: its ID, the labels its conditions become, where diagnostics go."""

    def __init__(self, setting: Setting, diag: Collector, rid: str):
        self.setting = setting
        self.diag = diag
        self.rid = rid
        self.v = setting.vocabulary
        self.reader = ConditionReader(setting.vocabulary, diag, setting.model_labels, setting.model_names)
        self.labels: list[tuple[str, Cond]] = []

    def translation(self, kind: str, formula: Formula | None, bound: Bound | None, reading: Reading,
                    notes=(), **fields) -> Translation:
        """A translation with the labels defined so far."""
        return Translation(kind, formula, bound, reading, tuple(self.labels), tuple(notes), **fields)

    # --- conditions ----------------------------------------------------------------------------------
    def label(self, role: str, cond: Cond) -> Atom:
        """The label `<rid>_<role>` for a condition of the mission state (the encoding defines it)."""
        name = f"{self.rid}_{role}"
        self.labels.append((name, cond))
        return Atom(name)

    def atom(self, node: Condition, role: str) -> Formula | None:
        c = self.reader.cond(node)
        if c is None:
            return None
        if self.v is None and not self.setting.unavailable:
            return model_formula(c)  # a user's model: no labels can be added, so conditions stay inline
        if isinstance(c, ModelLabel):
            return Atom(c.label)
        if isinstance(c, ModelExpression):
            return Expression(c.expr)
        if isinstance(c, MissionDone):
            return Atom("done")
        if isinstance(c, MissionOver):
            return Atom("end")
        return self.label(role, c)

    def words(self) -> Wording:
        """How the read-back says this requirement's labels and reward structures."""
        conds = dict(self.labels)
        v = self.v

        def atom(label: str) -> str:
            if label in conds and v is not None:
                return v.say(conds[label])
            if v is not None and label in ("done", "end", "stuck"):
                return {"done": "the mission is complete", "end": "the mission is over",
                        "stuck": "the mission is stuck"}[label]
            return f'"{label}" holds'

        def negated(label: str) -> str | None:
            if label in conds and v is not None:
                return v.say_not(conds[label])
            return "the mission is not complete" if v is not None and label == "done" else None

        return Wording(atom, structure_words, negated)

    # --- sets of states ----------------------------------------------------------------------------------
    def over_states(self, t: Translation | None, states: StateSet | None, op: str | None = None
                    ) -> Translation | None:
        """A requirement checked from a set of states rather than the initial ones: 'from every state where X'
        holds when no reachable state where X fails it (Pmin=? [G (X -> Q)] is 1, Q the requirement as a state
        formula with its bound), 'from some state where X' when one is reachable (Pmax=? [F (X & Q)] > 0).
        Exact verdicts from nested operators; the least, greatest or average value over a set (Storm's filters,
        `op`) is refused with a located error: amarlc's Storm backend checks a property's formula in the
        initial states, and stormpy ignores a filter around it."""
        if t is None or states is None:
            return t
        if op is not None or t.bound is None:
            self.diag.error("the least, greatest or average value over a set of states is not computed (Storm's "
                            "filters are not applied by amarlc's Storm backend)", states.span,
                            hint="a question's value is reported for every initial state, with the least and the "
                            "greatest; over other states, state a requirement: 'From every state where X, ... with "
                            "probability at least p'", code="E0506")
            return None
        if states.kind == "initial":
            if not states.every:
                self.diag.error("'from some initial state' is not supported: a requirement must hold in every "
                                "initial state", states.span, hint="say 'From every initial state, ...' or drop it",
                                code="E0506")
                return None
            return replace(t, notes=t.notes + ("checked in every initial state, as every requirement is",))
        if states.kind == "where":
            where = self.atom(states.cond, "states")
            if where is None:
                return None
        else:
            where = TRUE
        formula, bound = from_states_formula(t.formula, t.bound, where, states.every, not self.setting.is_chain)
        which = {"where": "reachable state where the condition holds", "reachable": "reachable state"}
        reading = replace(t.reading, scope=f"{t.reading.scope}; from {'every' if states.every else 'some'} "
                                           f"{which[states.kind]}")
        return replace(t, formula=formula, bound=bound, reading=reading, labels=tuple(self.labels), notes=t.notes + (
            f"{'every' if states.every else 'some'} reachable state of the set must satisfy the requirement; the "
            "value shown is the " + ("least probability of never reaching one that fails it (1: none is "
                                     "reachable)" if states.every else "greatest probability of reaching one that "
                                     "satisfies it (above 0: one is reachable)"),))

    # --- phrases --------------------------------------------------------------------------------------
    def bound(self, t: BoundPhrase, probability: bool) -> Bound | None:
        if t.op == "=":  # a bare number: exactly 1 is at least 1, exactly 0 at most 0 (probabilities only)
            exact = parse_number(t.number)
            if not probability:
                self.diag.error(f"an expected value is bounded, not given exactly: say 'at most {shown(t.number)}' "
                                f"or 'at least {shown(t.number)}'", t.span, code="E0503")
                return None
            bound = self.bound(replace(t, op="<=" if exact == 0 else ">="), probability=True)
            if bound is None or bound.value in (0, 1):
                return bound
            p = decimal_text(bound.value)
            self.diag.error(f"a probability of exactly {p} is not a bound Storm checks", t.span,
                            hint=f"say 'at least {p}' or 'at most {p}'", code="E0502")
            return None
        op, text = t.op, t.number
        value = parse_number(text)
        if not probability and too_large(value):
            self.diag.error(f"{shown(text)} is too large: {limit_words()}", t.number_span, code="E0104")
            return None
        if probability:
            if value > 1 and not text.endswith("%") and value <= 100 and value == int(value):
                self.diag.error(f"a probability bound must be between 0 and 1, got {decimal_text(value)}",
                                t.number_span, hint=f"write {decimal_text(value)}% or {decimal_text(value / 100)}",
                                code="E0502")
                return None
            if not (0 <= value <= 1):
                self.diag.error(f"a probability bound must be between 0 and 1, got {decimal_text(value)}",
                                t.number_span, code="E0502")
                return None
            if (op == ">" and value == 1) or (op == "<" and value == 0):
                self.diag.error(f"no probability is {'greater than 1' if op == '>' else 'less than 0'}, so this "
                                "requirement can never hold", t.span, code="E0502")
                return None
            if (op == ">=" and value == 0) or (op == "<=" and value == 1):
                self.diag.warning("every probability satisfies this bound, so the requirement always holds",
                                  t.span, code="W0501")
        elif value < 0 and op in ("<", "<="):
            self.diag.warning("expected costs and rewards are never negative, so this cannot hold", t.span,
                              code="W0502")
        return Bound(op, value)

    def probability(self, t: ProbabilityPhrase) -> Bound | None:
        if t.bound is None:  # almost surely
            return Bound(">=", Fraction(1))
        return self.bound(t.bound, probability=True)

    def steps(self, t: StepBound) -> Steps | None:
        if t.kind == "cost":  # "before the battery used exceeds 30": reward-bounded, Storm's F{"battery"}<=30
            name = self.structure(t.cost)
            if parse_number(t.limit) < 0:
                self.diag.error("a cost or reward accumulated is never negative, so this bound cannot be met",
                                t.limit_span, code="E0504")
                return None
            limit = self.bound(BoundPhrase(t.span, "<=", t.limit, t.limit_span), probability=False)
            if name is None or limit is None:
                return None
            return Steps(None, limit.value, reward=name)
        ints = t.numbers
        if any(n > MAX_STEPS for n in ints):
            self.step_limit(t.span)
            return None
        if t.kind == "within":
            return Steps(None, ints[0])
        if t.kind == "after":
            return Steps(ints[0], None)
        if t.kind == "between":
            if ints[0] > ints[1]:
                self.diag.error(f"the step interval {ints[0]}..{ints[1]} is empty", t.span, code="E0504")
                return None
            return Steps(ints[0], ints[1])
        if ints[0] < 1:  # less than
            self.diag.error("no step happens in less than 0 steps", t.span, code="E0504")
            return None
        return Steps(None, ints[0] - 1)

    def step_limit(self, span: Span) -> None:
        self.diag.error(f"a step bound is at most {MAX_STEPS:,}", span,
                        hint="Storm computes a bounded property one step at a time", code="E0104")

    def outer_direction(self, quantifier: str, bound: Bound) -> str | None:
        """There is a policy with P >= p  <=>  Pmax >= p;  for every policy P >= p  <=>  Pmin >= p."""
        if self.setting.is_chain:
            return None
        lower = bound.is_lower
        if quantifier == "forall":
            return "min" if lower else "max"
        return "max" if lower else "min"

    def structure(self, words: Words) -> str | None:
        """The reward structure a phrase names: a cost of the domain, the risk, the flags ("goal"), or a
        reward structure of the user's model."""
        text, raw = phrase(words)
        norm = " ".join(singular(w) for w in raw)
        rewards = self.setting.model_rewards
        if rewards is not None:
            for name in sorted(rewards):
                if text == name or norm == singular(name):
                    return name
            self.diag.error(f"the model has no reward structure '{text}'", words.span,
                            hint=did_you_mean(text, rewards) or
                            f"its reward structures: {', '.join(sorted(rewards)) or 'none'}", code="E0603")
            return None
        if self.v is None:
            return None  # the domain could not be read
        costs = self.v.domain.costs
        for c in costs:
            if c in raw or singular(c) in norm.split():
                return c
        if any(w in norm for w in RISK_WORDS):
            return "risk"
        if any(w in norm for w in GOAL_WORDS):
            return "goal"
        self.diag.error(f"'{text}' is not a cost, the risk or the flags of this domain", words.span,
                        hint=did_you_mean(text, list(costs) + ["risk", "flags"]) or
                        (f"declared costs: {', '.join(costs)}" if costs else "the domain declares no cost"),
                        code="E0501")
        return None


def from_states_formula(query: Formula, bound: Bound, where: Formula, every: bool, mdp: bool
                        ) -> tuple[Formula, Bound]:
    """A query with its verdict bound, required from every (some) reachable state where `where` holds: the
    query as a state formula Q with its bound (Storm: Pmax>=p, R{..}min<=c), then Pmin=? [G (where -> Q)] = 1
    (Pmax=? [F (where & Q)] > 0)."""
    q = replace(query, bound=bound)
    if every:
        return Prob(G(implies(where, q)), "min" if mdp else None), Bound(">=", Fraction(1))
    return Prob(F(conj(where, q)), "max" if mdp else None), Bound(">", Fraction(0))


def structure_words(name: str) -> str:
    return {"goal": "number of flags and rewards", "risk": "risk", "flags_collected": "number of flags collected"
            }.get(name, name)


def model_formula(c: Cond) -> Formula:
    """A condition over a user's model (labels, expressions, and/or/not) as a state formula."""
    if isinstance(c, ModelLabel):
        return Atom(c.label)
    if isinstance(c, ModelExpression):
        return Expression(c.expr)
    if isinstance(c, Not):
        return neg(model_formula(c.arg))
    if isinstance(c, And):
        return conj(*[model_formula(a) for a in c.args])
    if isinstance(c, Or):
        return disj(*[model_formula(a) for a in c.args])
    raise TypeError(c)


def position(span: Span) -> tuple[int, int]:
    return span.line, span.column
