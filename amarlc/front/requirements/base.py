"""What every sentence family shares: what a translation is, what the mission's requirements are resolved
against, and one requirement's context (its labels, bounds, step bounds, conditions, reward names)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum
from fractions import Fraction

from amarlc.diagnostics import Collector, Span, did_you_mean
from amarlc.front.mission_syntax import (
    Amount,
    BoundPhrase,
    Condition,
    ProbabilityPhrase,
    StateSet,
    StepBound,
    Words,
)
from amarlc.front.objectives import Objective, Selection, TradeOff
from amarlc.front.vocabulary import ConditionReader, Vocabulary, phrase, singular
from amarlc.ir.cond import And, Cond, MissionDone, MissionOver, ModelExpression, ModelLabel, Not, Or
from amarlc.ir.english import Vocabulary as Wording
from amarlc.ir.english import english
from amarlc.ir.formula import (
    TRUE,
    Atom,
    Bound,
    Expression,
    F,
    Formula,
    G,
    Given,
    Prob,
    RewardUntil,
    Steps,
    conj,
    disj,
    implies,
    neg,
)
from amarlc.ir.pctl import (
    complement_bound,
    complement_nested,
    left_before_lower,
    storm_text,
    timed_complement,
    timed_ltl,
)
from amarlc.numeric import MAX_STEPS, decimal_text, limit_words, parse_number, shown, too_large

RISK_WORDS = ("risk", "detection", "exposure", "danger", "damage")
# a user's model's unnamed reward structure (`rewards ... endrewards`): Storm's name for it, and how it is said
UNNAMED = ""
UNNAMED_PHRASES = ("reward", "total reward")
GOAL_WORDS = ("flag", "goal", "reward", "number of flag", "collected flag", "flags collected", "item")


class RequirementKind(StrEnum):
    """Where a requirement comes from, which says how it is checked: the mission and its goals, a user's PCTL,
    an English sentence's family, the multi-objective forms. A StrEnum: it compares equal to, and prints as, its
    name in the documents (results.json's `kind`)."""

    MISSION = "mission"  # the mission can be completed
    VISITS = "visits"  # the goals: visits, caps, flags, where the agents end
    CAP = "cap"
    FLAGS = "flags"
    END = "end"
    PCTL = "pctl"  # the user's own PCTL
    PATTERN = "pattern"  # a pattern with a probability bound
    QUESTION = "question"  # a probability question
    REWARD = "reward"  # an expected reward, bounded or asked
    OBJECTIVE = "objective"  # what to minimise or maximise (the synthesis stage's)
    TRADEOFF = "tradeoff"  # a trade-off of a domain's costs (the synthesis stage's)
    SELECTION = "selection"  # how a policy of the front is selected
    ACHIEVABILITY = "achievability"  # thresholds one policy meets at once (Storm's multi-objective engine)
    MULTI = "multi"  # a constrained optimisation (the same)
    PARETO = "pareto"  # a trade-off as Storm's Pareto query (a user's model)


class Probability(StrEnum):
    """How a requirement's probability is read: over the whole run, for every trigger occurrence, or none."""

    RUN = "run"
    TRIGGER = "trigger"
    NONE = "none"


class Quantifier(StrEnum):
    """Which policies a requirement is about: some policy, every policy, the optimum (a question), none (a
    Markov chain, or no probability)."""

    EXISTS = "exists"
    FORALL = "forall"
    QUERY = "query"
    NONE = "none"


@dataclass(frozen=True)
class Reading:
    """How a requirement was read; shown by `amarlc explain` and stored in results.json."""

    pattern: str
    scope: str = "globally"
    probability: Probability = Probability.RUN
    quantifier: Quantifier = Quantifier.EXISTS

    def __post_init__(self):  # a reading's words, given as strings, are the members of those names
        object.__setattr__(self, "probability", Probability(self.probability))
        object.__setattr__(self, "quantifier", Quantifier(self.quantifier))


@dataclass(frozen=True)
class StateFilter:
    """A value aggregated over a set of states (Storm's and PRISM's filters): the least ("min"), greatest ("max")
    or average ("avg", the plain mean over the set's states) of the formula's value in each state of the set: the
    initial states, every reachable state, or the reachable states where `where` holds. Storm's reading is
    filter(op, formula, states); amarlc computes it from the per-state values (stormpy ignores filters)."""

    op: str  # "min" | "max" | "avg"
    kind: str  # "initial" | "reachable" | "where"
    where: Formula | None = None
    said: str = ""  # the condition in words, as the read-back says it ("r0 is at b")
    where_text: str | None = None  # the set as the user wrote it in PCTL (a filter's third argument)

    @property
    def states_text(self) -> str:
        """The set as a Storm state formula."""
        if self.kind == "initial":
            return '"init"'
        if self.where_text is not None:
            return self.where_text
        return "true" if self.where is None else storm_text(self.where)

    def storm(self, inner: str) -> str:
        """Storm's filter around the formula's text: filter(min, Pmax=? [F "a"], s<7)."""
        return f"filter({self.op}, {inner}, {self.states_text})"

    def words(self, say_where: str | None = None) -> str:
        """'the least, over all reachable states where X, of' (the read-back's lead)."""
        what = {"min": "the least", "max": "the greatest", "avg": "the average"}[self.op]
        states = {"initial": "all initial states", "reachable": "all reachable states"}.get(
            self.kind, f"all reachable states where {say_where}")
        return f"{what}, over {states}, of"


@dataclass(frozen=True)
class Translation:
    """One English requirement, translated: its formula, verdict bound, reading, the labels it defines, notes,
    what it asks of the synthesis stage, and its read-back."""

    kind: RequirementKind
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
    over: StateFilter | None = None  # the value is aggregated over a set of states (a filter)
    complement: bool = False  # the value reported is 1 minus Storm's value of the formula (Context.time_checked)

    def __post_init__(self):
        object.__setattr__(self, "kind", RequirementKind(self.kind))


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
    # its constants: name, type ("int", "real", "bool"), value (what "within K steps" may name)
    model_constants: tuple[tuple[str, str, int | Fraction | bool | None], ...] | None = None
    time_unit: str | None = None  # a continuous-time model's clock, declared `with time in seconds` (TIME_UNITS)

    @property
    def is_chain(self) -> bool:
        """A DTMC or CTMC: no policies, so probabilities and expectations have no minimum or maximum."""
        return self.model_type in ("dtmc", "ctmc")

    @property
    def continuous_time(self) -> bool:
        """A CTMC or a Markov automaton: step bounds are bounds on time, in the model's own time unit."""
        return self.model_type in ("ctmc", "ma")

    @property
    def time_words(self) -> str:
        """How read-backs say the unit of a bound: steps, the model's declared unit, or time units."""
        if not self.continuous_time:
            return "steps"
        return TIME_UNITS[self.time_unit][1] if self.time_unit in TIME_UNITS else "time units"

    @property
    def unavailable(self) -> bool:
        return self.vocabulary is None and self.model_labels is None


# units of time: the word (singular and plural, some abbreviations) -> (seconds, the plural the read-backs say)
TIME_UNITS: dict[str, tuple[Fraction, str]] = {}
for _words, _seconds in ((("millisecond", "milliseconds", "ms"), Fraction(1, 1000)),
                         (("second", "seconds", "sec", "secs", "s"), Fraction(1)),
                         (("minute", "minutes", "min", "mins"), Fraction(60)),
                         (("hour", "hours", "h", "hr", "hrs"), Fraction(3600)),
                         (("day", "days"), Fraction(86400)),
                         (("week", "weeks"), Fraction(604800))):
    for _w in _words:
        TIME_UNITS[_w] = (_seconds, _words[1])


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
        """A translation with the labels defined so far. On a Markov chain no reading speaks of policies."""
        if self.setting.is_chain and reading is not None and reading.quantifier != Quantifier.NONE:
            reading = replace(reading, quantifier=Quantifier.NONE)
        return Translation(kind, formula, bound, reading, tuple(self.labels), tuple(notes), **fields)

    def policy_warning(self, message: str, span: Span) -> None:
        """W0504: a question whose answer depends on the policy. Not said when the model could not be read:
        its type is unknown then, and the warning would guess that it is an MDP."""
        if not self.setting.unavailable:
            self.diag.warning(message, span, code="W0504")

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

        return Wording(atom, structure_words, negated, chain=self.setting.is_chain,
                       time_unit=self.setting.time_words if self.setting.continuous_time else None)

    # --- sets of states ----------------------------------------------------------------------------------
    def over_states(self, t: Translation | None, states: StateSet | None, op: str | None = None
                    ) -> Translation | None:
        """A requirement checked from a set of states rather than the initial ones: 'from every state where X'
        holds when no reachable state where X fails it (Pmin=? [G (X -> Q)] is 1, Q the requirement as a state
        formula with its bound), 'from some state where X' when one is reachable (Pmax=? [F (X & Q)] > 0).
        Exact verdicts from nested operators. The least, greatest or average value over a set (`op`: Storm's
        filter(op, formula, states)) is carried as a StateFilter: the Storm backend checks the formula in every
        state and aggregates over the set (stormpy ignores a filter around a formula)."""
        if t is None or states is None:
            return t
        if states.kind != "initial" or op is not None:
            if _reward_bounded(t.formula):
                self.diag.error("Storm computes a probability bounded by a cost or reward accumulated ('before the "
                                "battery used exceeds c') in the initial states only, not in every state of a set",
                                states.span, hint="ask it without the set of states ('What is the maximum probability "
                                "that P eventually holds before the battery used exceeds 30?')", code="E0506")
                return None
        if op is not None:
            return self.filtered(t, states, op)
        if t.bound is None:
            self.diag.error("a question over a set of states has one value per state: ask for the least, the "
                            "greatest or the average over the set", states.span, hint="say 'What is the minimum "
                            "(maximum, average), over all states where X, of the probability that ...?', or state a "
                            "requirement: 'From every state where X, ... with probability at least p'", code="E0506")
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

    def filtered(self, t: Translation, states: StateSet, op: str) -> Translation | None:
        """The least, greatest or average value of a query (or, with a bound, of the value the bound judges) over
        the initial states, every reachable state, or the reachable states where a condition holds."""
        where = None
        if states.kind == "where":
            where = self.atom(states.cond, "states")
            if where is None:
                return None
        if t.kind not in (RequirementKind.QUESTION, RequirementKind.PATTERN, RequirementKind.REWARD) or \
                t.reading.probability == Probability.TRIGGER:
            self.diag.error("a value over a set of states is the least, greatest or average of one probability or "
                            "expected value in each state", states.span, hint="say 'What is the minimum, over all "
                            "reachable states, of the probability that ...?'", code="E0506")
            return None
        if isinstance(t.formula, Prob) and isinstance(t.formula.path, Given):
            self.diag.error("a conditional probability is computed by Storm in the initial state only, not in every "
                            "state of a set", states.span, hint="drop 'given that ...' or the set of states",
                            code="E0506")
            return None
        over = StateFilter(op, states.kind, where, english(where, self.words()) if where is not None else "")
        which = {"initial": "all initial states", "reachable": "all reachable states",
                 "where": "all reachable states where the condition holds"}[states.kind]
        said = {"min": "least", "max": "greatest", "avg": "average"}[op]
        reading = replace(t.reading, scope=f"{t.reading.scope}; the {said} over {which}")
        note = (f"the {said} of the value in each state of the set (Storm's filter({op}, ..., {over.states_text}), "
                "computed from Storm's value in every state" + ("; the average is the plain mean over the set's "
                                                                 "states" if op == "avg" else "") + ")")
        return replace(t, reading=reading, labels=tuple(self.labels), over=over, notes=t.notes + (note,))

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
        if t.kind in ("cost", "cost_reached"):  # "before the battery used exceeds 30": Storm's F{"battery"}<=30;
            name = self.structure(t.cost)       # "after the utility accumulated reaches 5": F{"utility"}>=5
            limit, said = self.cost_limit(t)
            if name is None or limit is None:
                return None
            if t.kind == "cost":
                return Steps(None, limit, reward=name, high_text=said)
            return Steps(limit, None, reward=name, low_text=said)
        if t.amounts:
            return self.time_bound(t)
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

    def cost_limit(self, t: StepBound) -> tuple[Fraction | None, str | None]:
        """A reward bound's limit: a number, or a numeric constant of the user's model (then also how the read-back
        says it, "K (= 30)"); (None, None) after reporting why not."""
        if t.limit_name:
            if self.setting.unavailable:
                return None, None
            if self.setting.model_constants is None:
                self.diag.error(f"'{t.limit}' is not a number: a domain has no constants", t.limit_span,
                                hint="say the limit as a number, e.g. 'before the battery used exceeds 30'; constants "
                                "of a model are named in `uses model` missions", code="E0512")
                return None, None
            value = self.amount(Amount(t.limit_span, t.limit, True), timed=True)
            if value is None:
                return None, None
            text = f"{t.limit} (= {decimal_text(value)})"
        else:
            value, text = parse_number(t.limit), None
        if value < 0:
            self.diag.error("a cost or reward accumulated is never negative, so this bound cannot be met" if
                            t.kind == "cost" else "a cost or reward accumulated is never negative, so this bound is "
                            "always met: say 'eventually' instead", t.limit_span, code="E0504")
            return None, None
        if t.limit_name:
            return value, text
        limit = self.bound(BoundPhrase(t.span, "<=", t.limit, t.limit_span), probability=False)
        return (None, None) if limit is None else (limit.value, None)

    def time_bound(self, t: StepBound) -> Steps | None:
        """A step or time bound with its amounts as written: whole numbers, decimals (time on a CTMC or Markov
        automaton) or constants of the user's model ("within K steps", read back as "within K (= 5) steps"), in
        steps, in the model's own unit ("time units") or in a unit of time ("within 3 minutes", converted to the
        unit the model declares with `with time in seconds`)."""
        setting = self.setting
        if setting.unavailable:  # the domain or model could not be read (that is reported): a decimal, a unit or
            return None          # a name cannot be judged without it
        timed = setting.continuous_time
        scale, unit_words = self.time_unit(t)
        if scale is None:
            return None
        values: list[int | Fraction] = []
        texts: list[str | None] = []
        for a in t.amounts:
            value = self.amount(a, timed)
            if value is None:
                return None
            converted = value * scale
            if converted.denominator == 1 and not timed:
                converted = int(converted)
            values.append(converted if timed else int(converted))
            written = f"{a.text} (= {decimal_text(Fraction(value))})" if a.name else a.text
            said = f"{written} {t.unit if t.unit != 'steps' else unit_words}"
            if scale != 1:
                said += f" (= {decimal_text(Fraction(converted))} {unit_words})"
            texts.append(said if a.name or scale != 1 else None)
        if not timed and any(v > MAX_STEPS for v in values):
            self.step_limit(t.span)
            return None
        if timed and any(too_large(Fraction(v)) for v in values):
            self.diag.error(f"a time bound is too large: {limit_words()}", t.span, code="E0104")
            return None
        shown_as = {"time": timed, "unit": unit_words}
        if t.kind == "within":
            return Steps(None, values[0], high_text=texts[0], **shown_as)
        if t.kind == "at":  # at time t (at step t): the transient probability, F[t,t]
            return Steps(values[0], values[0], low_text=texts[0], high_text=texts[0], **shown_as)
        if t.kind == "after":
            if setting.model_type == "ma":
                self.diag.error("Storm checks a Markov automaton's time bounds only with an end: 'after t' has none",
                                t.span, hint=f"say 'between {t.amounts[0].text} and T {t.unit}' with an end T, or "
                                "'within T'", code="E0506")
                return None
            return Steps(values[0], None, low_text=texts[0], **shown_as)
        if t.kind == "between":
            if values[0] > values[1]:
                self.diag.error(f"the {'time' if timed else 'step'} interval {decimal_text(Fraction(values[0]))}.."
                                f"{decimal_text(Fraction(values[1]))} is empty", t.span, code="E0504")
                return None
            return Steps(values[0], values[1], low_text=texts[0], high_text=texts[1], **shown_as)
        if timed:  # in continuous time, "in less than t" and "within t" differ by a set of runs of measure 0
            if values[0] <= 0:
                self.diag.error("nothing happens in less than 0 time", t.span, code="E0504")
                return None
            return Steps(None, values[0], high_text=texts[0], **shown_as)
        if values[0] < 1:
            self.diag.error("no step happens in less than 0 steps", t.span, code="E0504")
            return None
        return Steps(None, values[0] - 1, unit=unit_words)

    def time_unit(self, t: StepBound) -> tuple[Fraction | None, str]:
        """The factor from the unit written to the model's (1 for steps and time units) and how read-backs say
        the model's unit; (None, ...) after reporting a unit that cannot be used here."""
        setting = self.setting
        words = setting.time_words
        if t.unit == "steps":
            return Fraction(1), words
        span = t.unit_span or t.span
        if t.unit not in TIME_UNITS:
            self.diag.error(f"'{t.unit}' is not a unit of time or steps", span,
                            hint=did_you_mean(t.unit, ["steps", "seconds", "minutes", "hours", "days"]) or
                            "say 'steps', 'time units' (the model's own unit), or 'seconds', 'minutes', 'hours'",
                            code="E0512")
            return None, words
        if setting.unavailable:  # the domain or model could not be read (that is reported): nothing to say here
            return None, words
        if not setting.continuous_time:
            kind = setting.model_type.upper()
            what = ("a domain's model" if setting.model_constants is None else
                    f"{'an' if kind[0] in 'AEFHILMNORSX' else 'a'} {kind}")
            self.diag.error(f"{what} counts steps, not {TIME_UNITS[t.unit][1]}: its time is discrete", span,
                            hint="say the bound in steps ('within 10 steps'); units of time are for CTMCs and "
                            "Markov automata", code="E0512")
            return None, words
        if setting.time_unit is None:
            self.diag.error(f"the model's time unit is not declared, so {TIME_UNITS[t.unit][1]} cannot be converted "
                            "to it", span, hint="declare it in the header: 'uses model \"...\" with time in "
                            "seconds', or say the bound in the model's own unit ('within 5 time units')",
                            code="E0512")
            return None, words
        return TIME_UNITS[t.unit][0] / TIME_UNITS[setting.time_unit][0], words

    def amount(self, a: Amount, timed: bool) -> Fraction | None:
        """One amount's value: a number, or a constant of the model (an integer one in discrete time)."""
        if a.name:
            constants = self.setting.model_constants
            if self.setting.unavailable:  # the domain or model could not be read (that is reported)
                return None
            if constants is None:
                self.diag.error(f"'{a.text}' is not a number: a domain has no constants, so a step bound is a whole "
                                "number here", a.span, hint="say e.g. 'within 10 steps'; constants of a model are "
                                "named in bounds of `uses model` missions", code="E0512")
                return None
            found = {name: (kind, value) for name, kind, value in constants}
            numeric = [n for n, (k, _) in found.items() if k != "bool" and (timed or k == "int")]
            if a.text not in found:
                self.diag.error(f"the model has no constant '{a.text}'", a.span,
                                hint=did_you_mean(a.text, numeric) or (f"its {'numeric' if timed else 'integer'} "
                                f"constants: {', '.join(sorted(numeric))}" if numeric else "it has no constants to "
                                "name; say the number"), code="E0512")
                return None
            kind, value = found[a.text]
            if kind == "bool" or value is None:
                self.diag.error(f"constant '{a.text}' " + ("is a Boolean, not a number" if kind == "bool" else
                                "has no value amarlc can read (a JANI constant defined by an expression)"), a.span,
                                hint=did_you_mean(a.text, [n for n in numeric if n != a.text]) or
                                "say the number", code="E0512")
                return None
            value = Fraction(value)
        else:
            value = Fraction(a.text)
        if not timed and value.denominator != 1:
            what = f"constant '{a.text}' is {decimal_text(value)}" if a.name else f"{a.text} is not a whole number"
            self.diag.error(f"{what}: steps are whole numbers on a discrete-time model", a.span,
                            hint="time in decimals and units of time are for CTMCs and Markov automata; say "
                            f"'{int(value) or 1} step{'s' if (int(value) or 1) != 1 else ''}'", code="E0512")
            return None
        return value

    def time_checked(self, t: Translation, span: Span) -> Translation | None:
        """On a CTMC or Markov automaton a time bound must sit in a plain CSL formula: Storm checks any other
        path formula with its LTL automata over the model's jumps, where a time bound would count jumps. A
        bounded absence or invariance ('P shall always hold during the first t', not F<=t not P) with a bound is
        checked as its complement (P>=p [G<=t P] is P<=1-p [F<=t !P]); None after reporting any other such
        requirement (with the forms that are checked)."""
        if not self.setting.continuous_time or t.formula is None:
            return t
        formula, bound, notes, over = complement_nested(t.formula), t.bound, t.notes, t.over
        complement = False
        if isinstance(formula, Prob) and formula.bound is None:
            inner = timed_complement(formula.path)
            if inner is not None:  # a bound is flipped; a question's value is 1 minus Storm's
                flip = {"min": "max", "max": "min"}.get(formula.direction or "")
                formula, complement = Prob(inner, flip, formula.bound), bound is None
                bound = None if bound is None else complement_bound(bound)
                if t.over is not None:  # the least of 1 - x over a set is 1 - the greatest of x
                    over = replace(t.over, op={"min": "max", "max": "min"}.get(t.over.op, t.over.op))
        if formula != t.formula:
            notes = notes + ("checked through the complement: Storm's CSL has no time-bounded 'always', and the "
                             "probability that P holds throughout a time interval is 1 minus that of not P at some "
                             "time in it" + ("; the value is 1 minus Storm's value of the formula shown"
                                             if complement else ""),)
        if self.setting.model_type == "ma" and left_before_lower(formula):
            self.diag.error("on a Markov automaton Storm computes an until with a lower time bound by a method that "
                            "ignores the until's left side, so its value would be that of 'eventually'", span,
                            hint="say 'S holds between t1 and t2' (no left side), or bound the until from 0: 'P holds "
                            "until S within t'", code="E0506")
            return None
        if not timed_ltl(formula):
            return replace(t, formula=formula, bound=bound, notes=notes, over=over, complement=complement)
        self.diag.error("on a continuous-time model Storm checks a time bound only in a formula with one 'until' or "
                        "'eventually' (CSL); in this one it would count jumps of the model, not time", span,
                        hint="time-bounded forms that are checked: 'P holds within t', 'P holds until S within t', "
                        "'P holds between t1 and t2', 'P shall always hold during the first t with probability at "
                        "least p', 'Whenever P, S shall eventually hold within t with probability at least p' (per "
                        "trigger), and questions on 'always P during the first t' or 'after t'", code="E0506")
        return None

    def step_limit(self, span: Span) -> None:
        self.diag.error(f"a step bound is at most {MAX_STEPS:,}", span,
                        hint="Storm computes a bounded property one step at a time", code="E0104")

    def outer_direction(self, quantifier: str, bound: Bound) -> str | None:
        """There is a policy with P >= p  <=>  Pmax >= p;  for every policy P >= p  <=>  Pmin >= p."""
        if self.setting.is_chain:
            return None
        lower = bound.is_lower
        if quantifier == Quantifier.FORALL:
            return "min" if lower else "max"
        return "max" if lower else "min"

    def unnamed_structure(self, text: str, span: Span, allowed: bool) -> str | None:
        """"the expected reward": the model's unnamed reward structure (`rewards ... endrewards`), said only when
        it is the model's one reward structure. Storm's property language has no name for it (`R{""}` does not
        parse): `R` without a name means it, and Storm's sparse checkers then take the built model's only
        reward model (FilteredRewardModel: getUniqueRewardModel), which fails ("The reward model is not unique")
        once a second structure is built (a policy's build builds them all). So with several structures the
        sentence must name one, and the unnamed one is refused."""
        rewards = self.setting.model_rewards or frozenset()
        named = sorted(r for r in rewards if r != UNNAMED)
        if UNNAMED not in rewards:
            self.diag.error(f"'{text}' names the model's unnamed reward structure, and the model has none", span,
                            hint=(f"its reward structures: {', '.join(named)}: say which ('the expected {named[0]} "
                                  "...')" if named else "the model declares no reward structure "
                                  "(rewards ... endrewards)"), code="E0609")
            return None
        if named:
            self.diag.error(f"the model has several reward structures (an unnamed one and {', '.join(named)}), and "
                            f"'{text}' does not say which", span,
                            hint=f"name one ('the expected {named[0]} ...'); Storm's R without a name is not one "
                            "structure once several are built: give the unnamed one a name in the model "
                            "(rewards \"r\" ... endrewards) to use it", code="E0609")
            return None
        if not allowed:
            # Storm reads F rew<=c with the unnamed structure, but its single-objective check of F rew>=c crashed
            # (a segmentation fault; F{"r"}>=c with the structure named gave the value)
            self.diag.error("a cost bound names its reward structure, and the model's is unnamed", span,
                            hint="give it a name in the model (rewards \"r\" ... endrewards) and say it: 'before "
                            "the r exceeds c'", code="E0609")
            return None
        return UNNAMED

    def structure(self, words: Words, unnamed: bool = False) -> str | None:
        """The reward structure a phrase names: a cost of the domain, the risk, the flags ("goal"), or a
        reward structure of the user's model; with `unnamed`, "reward" may be the model's unnamed structure
        (UNNAMED, Storm's R without a name: see unnamed_structure)."""
        text, raw = phrase(words)
        norm = " ".join(singular(w) for w in raw)
        rewards = self.setting.model_rewards
        if rewards is not None:
            named = sorted(r for r in rewards if r != UNNAMED)
            for name in named:
                if text == name or norm == singular(name):
                    return name
            if norm in UNNAMED_PHRASES:
                return self.unnamed_structure(text, words.span, unnamed)
            steps = " (to count steps, say 'the expected number of steps until ...')" if norm == "time" else ""
            listed = (f"its reward structures: {', '.join(named)}" + (" and an unnamed one" if UNNAMED in rewards
                                                                             else "") if named else
                      "its one reward structure is unnamed: say 'the expected reward ...'" if UNNAMED in rewards else
                      "its reward structures: none")
            self.diag.error(f"the model has no reward structure '{text}'", words.span,
                            hint=(did_you_mean(text, named) or listed) + steps, code="E0603")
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


def _reward_bounded(f: Formula | None) -> bool:
    """Whether f bounds a probability by a reward accumulated (RewardUntil): Storm checks that in the initial states
    only ("Checking non-trivial bounded until probabilities can only be computed for the initial states")."""
    todo = [f]
    while todo:
        g = todo.pop()
        if isinstance(g, RewardUntil):
            return True
        if isinstance(g, Formula):
            for name in ("arg", "left", "right", "path", "target", "condition"):
                todo.append(getattr(g, name, None))
            todo.extend(getattr(g, "args", ()))
    return False


def structure_words(name: str) -> str:
    return {"goal": "number of flags and rewards", "risk": "risk", "flags_collected": "number of flags collected",
            UNNAMED: "amount of the model's reward"}.get(name, name)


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
