"""A mission file's syntax as typed, located values: what the builders resolve, so that none of them walks a
Lark tree.

`mission_file(tree, file, text)` turns the tree `syntax.parse_recovering("mission", ...)` returns into a
`MissionFile`: the header (when it parsed) and every requirement that parsed, each sentence as one of the
families below, conditions and noun phrases included. Every node has the `Span` of its text; spans are left
out of equality, so two nodes are equal when they say the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Union

from lark import Token, Transformer, Tree, v_args
from lark.visitors import Discard

from amarlc.diagnostics import Span, printable
from amarlc.front.syntax import MAX_NESTING, span_of, tokens, too_deep
from amarlc.numeric import MAX_DIGITS, shown, too_many_digits


@dataclass(frozen=True)
class Node:
    span: Span = field(compare=False)


# --- words, numbers, noun phrases -----------------------------------------------------------------


@dataclass(frozen=True)
class Words(Node):
    """A run of words: a noun phrase's noun, a place, a cost."""

    words: tuple[str, ...]


@dataclass(frozen=True)
class Integer(Node):
    value: int


@dataclass(frozen=True)
class NounPhrase(Node):
    """'every robot', 'no location', 'at least 6 of the 9 flags', 'the mission', 'r0'. `kind` is every, some
    (also for 'a robot'), none, at_least or named; `numbers` are the counts written ('6', '9')."""

    kind: str
    words: Words
    numbers: tuple[Integer, ...] = ()


@dataclass(frozen=True)
class Count(Node):
    """'3 times', 'once', 'twice', 'at least 3 times': a number of visits or occurrences."""

    value: int


# --- conditions ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class IsAt(Node):
    """'<agents> is [not] in/at <place>'."""

    subject: NounPhrase
    negated: bool
    place: Words


@dataclass(frozen=True)
class IsState(Node):
    """'<agents> is [not] damaged', '<flags> are collected', 'the mission is complete/over'."""

    subject: NounPhrase
    negated: bool
    state: str  # lower case: damaged, collected, complete, completed, over


@dataclass(frozen=True)
class BeenVisited(Node):
    """'<locations> has been visited [at least n times]'."""

    subject: NounPhrase
    times: Count | None


@dataclass(frozen=True)
class HasVisited(Node):
    """'<agents> has [not] visited <place>'."""

    subject: NounPhrase
    negated: bool
    place: Words


@dataclass(frozen=True)
class Label(Node):
    """'"elected"': a label of the model."""

    name: str


@dataclass(frozen=True)
class Expression(Node):
    """'{s = 7 & d = 1}': an expression over the model's variables, as written between the braces (blanks
    around it dropped; `text_span` is where that text starts). `amarlc.front.expression` parses it."""

    text: str
    text_span: Span = field(compare=False)


@dataclass(frozen=True)
class Negation(Node):
    arg: Condition


@dataclass(frozen=True)
class Conjunction(Node):
    args: tuple[Condition, ...]


@dataclass(frozen=True)
class Disjunction(Node):
    args: tuple[Condition, ...]


Atom = Union[IsAt, IsState, BeenVisited, HasVisited, Label, Expression]
Condition = Union[Atom, Negation, Conjunction, Disjunction]


# --- phrases of patterns and rewards --------------------------------------------------------------


@dataclass(frozen=True)
class BoundPhrase(Node):
    """'at least 0.9', 'below 5 %': a comparison with a number, kept as written."""

    op: str  # ">=", ">", "<=", "<"
    number: str
    number_span: Span = field(compare=False)


@dataclass(frozen=True)
class ProbabilityPhrase(Node):
    """'with probability at least 0.9', 'almost surely' (bound None), or ProProST's frame around one."""

    bound: BoundPhrase | None


@dataclass(frozen=True)
class PolicyPhrase(Node):
    """'under every policy' (every) or 'under some policy' / 'there is a policy such that'."""

    every: bool


@dataclass(frozen=True)
class StepBound(Node):
    """'within k steps' (within), 'after k steps' (after), 'between k and l steps' (between), 'in less than k
    steps' (less_than), 'at time t' (at); 'before the battery used exceeds 30' (cost: `cost` names the reward
    structure, `limit` is the number or the model's constant as written, `limit_name` when a constant) and 'after the
    utility accumulated reaches 5' (cost_reached: a lower bound on the reward accumulated)."""

    kind: str
    numbers: tuple[int, ...]  # the whole numbers written (empty when an amount is a decimal or a name)
    cost: Words | None = None
    limit: str | None = None
    limit_span: Span | None = field(default=None, compare=False)
    limit_name: bool = False
    # every amount as written: '5', '2.5', 'K' (a constant of the model); left out of equality like a span, as
    # `numbers` already says the whole numbers
    amounts: tuple[Amount, ...] = field(default=(), compare=False)
    unit: str = "steps"  # "steps" (the model's own unit: steps, moves, time units), else the word written
    unit_span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Duration(Node):
    """'for at least k steps' (at_least: every stretch of the condition lasts k states) or 'for k consecutive
    steps' (consecutive: a stretch of k states), said after a pattern; 'for [the next] k steps' (for: after a
    response, its reply lasts k states from the trigger)."""

    kind: str  # at_least | consecutive | at_least_consecutive (refused: two readings) | for (a response's reply)
    count: int
    count_span: Span = field(compare=False)
    amount: Amount | None = field(default=None, compare=False)  # a constant of the model ("for at least K steps")


@dataclass(frozen=True)
class Amount(Node):
    """A time or step amount as written: a whole number, a decimal, or a name (a constant of the model)."""

    text: str
    name: bool = False


@dataclass(frozen=True)
class Scope(Node):
    """globally, before R, after Q, between Q and R, after Q until R: `conds` in that order."""

    kind: str  # globally | before | after | between | after_until
    conds: tuple[Condition, ...] = ()


@dataclass(frozen=True)
class Core(Node):
    """A pattern's own words, without its scope, probability, policies and tails.

    `kind` is the grammar's name for the phrasing (existence, absence, universality, bounded_existence,
    until, precedence, precedence_if, response, event_response (the trigger becoming true), followed_by, transient,
    transient_after, steady_state, recurrence);
    `conds` are its conditions in the order written (for response, the trigger then the response);
    `steps` a time bound written inside it (existence, or a response's reply), `count` bounded existence's
    number of times, `step` a transient pattern's step, `constraint` a constrained response's condition."""

    kind: str
    conds: tuple[Condition, ...]
    steps: StepBound | None = None
    count: Count | None = None
    step: int | None = None
    constraint: Condition | None = None
    step_span: Span | None = field(default=None, compare=False)
    step_name: Amount | None = None  # "at step K": a constant of the model (then `step` is None)
    remains: bool = False  # a response's reply said with 'remain' ("S shall remain true"): it lasts, for a duration


Lead = Union[ProbabilityPhrase, PolicyPhrase]
Tail = Union[ProbabilityPhrase, PolicyPhrase, StepBound, Duration]


@dataclass(frozen=True)
class Horizon(Node):
    """How far an expected reward is counted: until a condition, within k steps, at step k or at time t, in total."""

    kind: str  # until | within | at_step | at_time | in_total
    cond: Condition | None = None
    steps: int | None = None  # k as a whole number (None when a decimal or a constant of the model)
    # 'within k <unit>' or 'at time t <unit>' as written (kinds within, at_time)
    time: StepBound | None = field(default=None, compare=False)
    # 'per <unit> within k <unit>': the average per unit of the horizon (kind within); the unit as said
    per: str | None = None
    per_span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class RewardExpr(Node):
    """'the [maximum] expected battery until ...', 'the long-run average risk'."""

    kind: str  # expected | long_run
    extremum: str | None  # "max" | "min"
    words: Words
    horizon: Horizon | None = None


@dataclass(frozen=True)
class SelectionCondition(Node):
    """'whose risk is at most 0.3'."""

    words: Words
    bound: BoundPhrase


# --- sentences ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Predicate(Node):
    """What an obligation says of its subject: visited [n times], visited more than / at most n times,
    collected, located (be in a place), or a pattern said of agents or the mission (eventually_be, never_be,
    ever_be, always_be) with a place or a state."""

    kind: str
    count: Count | None = None
    place: Words | None = None
    state: str | None = None  # lower case


@dataclass(frozen=True)
class Obligation(Node):
    """'<noun phrase> shall <predicate> [tails]': a mission goal, or a pattern said of agents."""

    subject: NounPhrase
    predicate: Predicate
    tails: tuple[Tail, ...] = ()


@dataclass(frozen=True)
class EndGoal(Node):
    """'When the mission is complete, <noun phrase> shall <predicate>'."""

    subject: NounPhrase
    predicate: Predicate


@dataclass(frozen=True)
class StateSet(Node):
    """'from every state where X', 'from some reachable state', 'over all initial states': the states a
    filter ranges over (`kind` where | reachable | initial), with `every` False for 'from some'."""

    kind: str
    cond: Condition | None = None
    every: bool = True


@dataclass(frozen=True)
class PatternSentence(Node):
    scope: Scope | None
    leads: tuple[Lead, ...]
    core: Core
    tails: tuple[Tail, ...]
    states: StateSet | None = None


@dataclass(frozen=True)
class ProbabilitySentence(Node):
    """'[scope,] the [maximum] probability that <core, condition or future> shall be <bound> [tails]'; `body` as in
    ProbabilityQuestion."""

    scope: Scope | None
    extremum: str | None
    body: Core | Condition | Obligation
    bound: BoundPhrase
    tails: tuple[Tail, ...]
    given: Condition | None = None  # "... given that Y is reached": a conditional probability
    states: StateSet | None = None
    over: str | None = None  # "The average, over all initial states, of the probability ...": "min" | "max" | "avg"
    leads: tuple[StepBound, ...] = ()  # "The probability that, within 20 steps, whenever X, ... shall be ..."


@dataclass(frozen=True)
class RewardSentence(Node):
    """'[scope,] [leads] the <reward> shall be <bound> [tails]'."""

    scope: Scope | None
    leads: tuple[Lead, ...]
    expr: RewardExpr
    bound: BoundPhrase
    tails: tuple[Tail, ...]
    states: StateSet | None = None
    over: str | None = None  # a value over `states`: "min" | "max" | "avg"


@dataclass(frozen=True)
class ObjectiveSentence(Node):
    """'Minimise the expected battery until ...'."""

    direction: str  # "min" | "max"
    expr: RewardExpr


@dataclass(frozen=True)
class ProbabilityQuestion(Node):
    """'What is the [maximum] probability that ...?'. `core` is a pattern, a bare condition (read as 'eventually'),
    or a sentence about agents or the mission in the future tense ('that the mission will be complete': an
    Obligation, read as the pattern it says); 'of completing the mission' / 'of reaching X' arrive as the pattern
    'eventually X'."""

    extremum: str | None
    core: Core | Condition | Obligation
    given: Condition | None = None
    over: str | None = None  # a filter question: "min" | "max" | "avg" over `states`
    states: StateSet | None = None
    scope: Scope | None = None  # "What is the probability that, in mode M, ...?"
    leads: tuple[StepBound, ...] = ()  # a leading time phrase: "..., within 20 steps, whenever X, ...?"
    tails: tuple[StepBound | Duration, ...] = ()  # "... that X always holds during the first 3 steps?"


@dataclass(frozen=True)
class RewardQuestion(Node):
    expr: RewardExpr
    over: str | None = None  # "What is the minimum, over all reachable states, of the expected ...?"
    states: StateSet | None = None


@dataclass(frozen=True)
class ObjectivePhrase(Node):
    """One objective of a multi-objective sentence: 'the [maximum] probability that <core or condition>' (kind
    probability, `body`) or 'the [minimum] expected <reward> ...' (kind reward, `expr`)."""

    kind: str  # probability | reward
    extremum: str | None = None
    body: Core | Condition | Obligation | None = None  # as ProbabilityQuestion.core
    expr: RewardExpr | None = None
    # what a probability is of besides its pattern, as in a question: a scope, a leading time phrase, time bounds
    # and durations after the pattern, 'given that Y'
    scope: Scope | None = None
    leads: tuple[StepBound, ...] = ()
    tails: tuple[StepBound | Duration, ...] = ()
    given: Condition | None = None


@dataclass(frozen=True)
class BoundedObjective(Node):
    """'the probability that "a" eventually holds is at least 0.9': an objective with its threshold."""

    objective: ObjectivePhrase
    bound: BoundPhrase


@dataclass(frozen=True)
class MultiSentence(Node):
    """Storm's multi-objective queries in words: 'There is a policy under which A is at least p and B is at most c'
    (kind achievability, no target), 'What is the maximum A while B is at most c?' (query) and 'Maximise A while
    B is at most c' (objective, `direction` the verb's)."""

    kind: str  # achievability | query | objective
    target: ObjectivePhrase | None
    constraints: tuple[BoundedObjective, ...]
    direction: str | None = None


@dataclass(frozen=True)
class TradeOffSentence(Node):
    """'Trade off battery against risk [and time]', 'Trade off the probability that ... against the expected ...'
    and 'What is the Pareto front of ...?' (question): costs in words, or probabilities and expected rewards."""

    objectives: tuple[Words | ObjectivePhrase, ...]
    question: bool = False


@dataclass(frozen=True)
class SelectionSentence(Node):
    """'Select the policy with the most flags whose risk is at most 0.3' or '... that satisfies every
    requirement' (every)."""

    extremum: str
    target: Words
    conditions: tuple[SelectionCondition, ...] = ()
    every: bool = False


@dataclass(frozen=True)
class Pctl(Node):
    """'PCTL <formula>': Storm's text, to the end of the line."""

    text: str
    text_span: Span = field(compare=False)


@dataclass(frozen=True)
class Refused(Node):
    """A requirement that parsed but is not typed: it nests deeper than syntax.MAX_NESTING, or a number in it
    has more than numeric.MAX_DIGITS digits. The builder reports `message` at `span` (what is refused)."""

    message: str
    code: str
    hint: str | None = None


Sentence = Union[Obligation, EndGoal, PatternSentence, ProbabilitySentence, RewardSentence, ObjectiveSentence,
                 ProbabilityQuestion, RewardQuestion, TradeOffSentence, SelectionSentence, MultiSentence, Pctl,
                 Refused]


# --- the file -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Constant(Node):
    name: str
    value: str


@dataclass(frozen=True)
class UsesDomain(Node):
    path: str
    path_span: Span = field(compare=False)


@dataclass(frozen=True)
class UsesModel(Node):
    path: str
    path_span: Span = field(compare=False)
    constants: tuple[Constant, ...] = ()
    time_unit: Words | None = None  # `with time in seconds`: the unit of the model's clock, as written


@dataclass(frozen=True)
class Header(Node):
    name: str | None
    source: UsesDomain | UsesModel
    name_span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class RequirementDecl(Node):
    """'R1: <sentence>'. `text` is the sentence as written, on one line, with its final '.' or '?'."""

    id: str
    id_span: Span = field(compare=False)
    body: Sentence
    text: str


@dataclass(frozen=True)
class MissionFile(Node):
    """What parsed: the header (None when it did not) and the requirements, in file order."""

    header: Header | None
    requirements: tuple[RequirementDecl, ...]


# --- from Lark's tree -------------------------------------------------------------------------------


def mission_file(tree: Tree, file: str, text: str) -> MissionFile:
    """The typed mission of a `start` tree of the mission grammar (positions as in `text`)."""
    build = _Builder(file)
    header = None
    requirements = []
    for child in tree.children:
        if child.data == "header":
            header = build.transform(child)
            continue
        id_tok, body = child.children
        typed = _refused(body, file) or build.transform(body)
        requirements.append(RequirementDecl(span_of(child, file), str(id_tok), span_of(id_tok, file), typed,
                                            _source_text(body, text)))
    return MissionFile(Span(file, 1, 1), header, tuple(requirements))


# the rules that nest conditions (parentheses make no node of their own)
_NESTING = frozenset({"negation", "conjunction", "disjunction"})


def _refused(body: Tree, file: str) -> Refused | None:
    """Why a requirement's tree is not typed (it would take the typing, resolution and printing stages deeper
    than Python's stack allows, or a number in it is too long to read), or None."""
    long = next((t for t in tokens(body) if t.type in ("INT", "NUMBER", "DECIMAL") and too_many_digits(str(t))), None)
    if long is not None:
        return Refused(span_of(long, file), f"{shown(str(long))} has more than {MAX_DIGITS} digits", "E0104",
                       "docs/missions.md gives the limits on numbers")
    deep = too_deep(body, _NESTING)
    if deep is not None:
        return Refused(span_of(deep, file), f"the conditions nest more than {MAX_NESTING} levels deep", "E0105",
                       "split the condition into simpler ones")
    return None


def _source_text(body: Tree, text: str) -> str:
    """The sentence as written, without its ID, on one line, with its final period or question mark; hidden
    characters (control characters in a string or a comment) escaped, as they would be shown."""
    end = body.meta.end_pos
    rest = text[end:end + 1]
    return printable(" ".join((text[body.meta.start_pos:end] + (rest if rest in (".", "?") else "")).split()),
                     10**9)


_EXTREMA = ("maximum", "highest", "most", "largest")


class _Negated:
    """The word 'not' inside an atom."""


_NEGATED = _Negated()


def _by_kind(method: str, kind: str):
    """The callback of a rule whose node the builder `method` makes, for this kind of phrase."""

    def callback(self, meta, children):
        return getattr(self, method)(kind, meta, children)

    return callback


@v_args(meta=True)
class _Builder(Transformer):
    """Lark Transformer: one method per rule or alias of grammars/mission.lark, bottom up."""

    def __init__(self, file: str):
        super().__init__()
        self.file = file

    def _span(self, meta) -> Span:
        if getattr(meta, "empty", True):
            return Span(self.file, 1, 1)
        end_col = meta.end_column if meta.end_line == meta.line else None
        return Span(self.file, meta.line, meta.column, meta.end_line, end_col)

    def _token_span(self, tok: Token) -> Span:
        return span_of(tok, self.file)

    # words that only shape a sentence
    def verb(self, meta, children):
        return Discard

    trigger = be_verb = verb

    def negated(self, meta, children):
        return _NEGATED

    # --- header ---------------------------------------------------------------------------------
    def header(self, meta, children):
        token = next((c for c in children if isinstance(c, Token)), None)
        name = None if token is None else str(token).strip('"')
        return Header(self._span(meta), name, children[-1], None if token is None else self._token_span(token))

    def uses_domain(self, meta, children):
        return UsesDomain(self._span(meta), str(children[0]).strip('"'), self._token_span(children[0]))

    def uses_model(self, meta, children):
        path, *settings = children
        unit = next((c for c in settings if isinstance(c, Words)), None)
        return UsesModel(self._span(meta), str(path).strip('"'), self._token_span(path),
                         tuple(c for c in settings if isinstance(c, Constant)), unit)

    def time_in(self, meta, children):
        return Words(self._token_span(children[0]), (str(children[0]),))

    def constant(self, meta, children):
        name, value = children
        return Constant(self._span(meta), str(name), str(value).replace(" ", ""))

    def pctl(self, meta, children):
        tok = children[0]
        return Pctl(self._span(meta), str(tok), self._token_span(tok))

    # --- words and numbers ------------------------------------------------------------------------
    def words(self, meta, children):
        return Words(self._span(meta), tuple(str(t) for t in children))

    def number(self, meta, children):
        return Count(self._span(meta), int(children[0]))

    def once(self, meta, children):
        return Count(self._span(meta), 1)

    def twice(self, meta, children):
        return Count(self._span(meta), 2)

    def at_least_times(self, meta, children):
        return Count(self._span(meta), children[0].value)

    exactly_times = at_least_times

    def extremum(self, meta, children):
        return "max" if str(children[0]).lower() in _EXTREMA else "min"

    def direction(self, meta, children):
        return "min" if str(children[0]).lower().startswith("minim") else "max"

    # --- noun phrases -------------------------------------------------------------------------------
    def _np(self, kind: str, meta, children) -> NounPhrase:
        words = children[-1]
        numbers = tuple(Integer(self._token_span(t), int(t)) for t in children if isinstance(t, Token))
        if kind == "named" and len(words.words) > 1 and words.words[0].lower() in ("a", "an"):
            kind = "some"  # "a robot" is read as some robot
        return NounPhrase(self._span(meta), kind, words, numbers)

    every = _by_kind("_np", "every")
    some = _by_kind("_np", "some")
    none = _by_kind("_np", "none")
    at_least = _by_kind("_np", "at_least")
    named = _by_kind("_np", "named")

    # --- conditions ----------------------------------------------------------------------------------
    def is_at(self, meta, children):
        return IsAt(self._span(meta), children[0], _NEGATED in children, children[-1])

    def is_state(self, meta, children):
        return IsState(self._span(meta), children[0], _NEGATED in children, str(children[-1]).lower())

    def been_visited(self, meta, children):
        return BeenVisited(self._span(meta), children[0], children[1] if len(children) > 1 else None)

    def has_visited(self, meta, children):
        return HasVisited(self._span(meta), children[0], _NEGATED in children, children[-1])

    def label(self, meta, children):
        return Label(self._span(meta), str(children[0]).strip('"'))

    def expression(self, meta, children):
        tok = children[0]
        raw = str(tok)
        at = self._token_span(tok)
        lead = len(raw) - len(raw.lstrip())
        return Expression(self._span(meta), raw.strip(), Span(at.file, at.line, at.column + lead))

    def negation(self, meta, children):
        return Negation(self._span(meta), children[0])

    def conjunction(self, meta, children):
        return Conjunction(self._span(meta), tuple(children))

    def disjunction(self, meta, children):
        return Disjunction(self._span(meta), tuple(children))

    # --- bounds, probabilities, policies, steps ------------------------------------------------------
    def _bound(self, op: str, meta, children) -> BoundPhrase:
        tok = children[0]
        return BoundPhrase(self._span(meta), op, _number_text(str(tok)), self._token_span(tok))

    ge = _by_kind("_bound", ">=")
    le = _by_kind("_bound", "<=")
    gt = _by_kind("_bound", ">")
    lt = _by_kind("_bound", "<")
    eq = _by_kind("_bound", "=")  # the translation takes exactly 1 and 0, and says why not others

    def probability_bound(self, meta, children):
        return ProbabilityPhrase(self._span(meta), children[0])

    def almost_surely(self, meta, children):
        return ProbabilityPhrase(self._span(meta), None)

    def proprost(self, meta, children):
        return children[-1]  # the probability inside Grunske's frame

    def every_policy(self, meta, children):
        return PolicyPhrase(self._span(meta), True)

    def some_policy(self, meta, children):
        return PolicyPhrase(self._span(meta), False)

    def _steps(self, kind: str, meta, children) -> StepBound:
        amounts = tuple(c for c in children if isinstance(c, Amount))
        unit = next((c for c in children if isinstance(c, _Unit)), _Unit("steps", None))
        numbers = tuple(int(a.text) for a in amounts) if all(a.text.isdigit() for a in amounts) else ()
        return StepBound(self._span(meta), kind, numbers, amounts=amounts, unit=unit.word, unit_span=unit.span)

    def amount(self, meta, children):
        tok = children[0]
        return Amount(self._token_span(tok), str(tok), tok.type == "WORD")

    def step_unit(self, meta, children):  # steps, moves, time units: the model's own unit
        return _Unit("steps", self._span(meta))

    def unit_word(self, meta, children):
        return _Unit(str(children[0]).lower(), self._token_span(children[0]))

    def _duration(self, kind: str, meta, children) -> Duration:
        a = next(c for c in children if isinstance(c, Amount))
        count = int(a.text) if a.text.isdigit() else 0  # a decimal or a name is read against the model later
        return Duration(self._span(meta), kind, count, a.span, amount=None if a.text.isdigit() else a)

    min_duration = _by_kind("_duration", "at_least")
    consecutive = _by_kind("_duration", "consecutive")
    at_least_consecutive = _by_kind("_duration", "at_least_consecutive")
    for_steps = _by_kind("_duration", "for")

    def _cost(self, kind: str, meta, children) -> StepBound:
        words, tok = children
        name = tok.type == "WORD"
        return StepBound(self._span(meta), kind, (), words, str(tok) if name else _number_text(str(tok)),
                         self._token_span(tok), limit_name=name)

    def cost_limit(self, meta, children):
        return children[0]

    before_cost = _by_kind("_cost", "cost")
    after_cost = _by_kind("_cost", "cost_reached")

    within = _by_kind("_steps", "within")
    after_steps = _by_kind("_steps", "after")
    between_steps = _by_kind("_steps", "between")
    less_than_steps = _by_kind("_steps", "less_than")
    at_time = _by_kind("_steps", "at")  # "at time t": CSL's transient probability

    # --- scopes and pattern cores -----------------------------------------------------------------------
    def _scope(self, kind: str, meta, children) -> Scope:
        return Scope(self._span(meta), kind, tuple(children))

    globally = _by_kind("_scope", "globally")
    before = _by_kind("_scope", "before")
    after = _by_kind("_scope", "after")
    between = _by_kind("_scope", "between")
    after_until = _by_kind("_scope", "after_until")
    in_mode = _by_kind("_scope", "in_mode")
    after_mode = _by_kind("_scope", "after_mode")

    def _core(self, kind: str, meta, children) -> Core:
        conds = [c for c in children if isinstance(c, Condition)]
        steps = next((c for c in children if isinstance(c, StepBound)), None)
        count = next((c for c in children if isinstance(c, Count)), None)
        amount = next((c for c in children if isinstance(c, Amount)), None)
        constraint = next((c.arg for c in children if isinstance(c, _Constraint)), None)
        remains = False
        for reply in (c for c in children if isinstance(c, _Reply)):
            conds.append(reply.cond)
            steps, remains = reply.steps, reply.remains
        number = amount is not None and amount.text.isdigit()
        return Core(self._span(meta), kind, tuple(conds), steps, count, int(amount.text) if number else None,
                    constraint, None if amount is None else amount.span,
                    None if amount is None or number else amount, remains)

    def response_clause(self, meta, children):
        return _Reply(children[0], next((c for c in children if isinstance(c, StepBound)), None))

    def remaining_clause(self, meta, children):  # "S shall remain true": the reply lasts (a duration says how long)
        return _Reply(children[0], None, remains=True)

    def agent_reply(self, meta, children):  # "r1 shall [eventually] be at s [within 3 steps]": "r1 is at s" as a reply
        np, words = children[0], next(c for c in children if isinstance(c, Words))
        return _Reply(IsAt(self._span(meta), np, False, words), next((c for c in children if isinstance(c, StepBound)),
                                                                     None))

    def constraint(self, meta, children):
        return _Constraint(children[0])

    existence = _by_kind("_core", "existence")
    recurrence = _by_kind("_core", "recurrence")
    absence = _by_kind("_core", "absence")
    universality = _by_kind("_core", "universality")
    bounded_existence = _by_kind("_core", "bounded_existence")
    until = _by_kind("_core", "until")
    precedence = _by_kind("_core", "precedence")
    precedence_if = _by_kind("_core", "precedence_if")
    response = _by_kind("_core", "response")
    event_response = _by_kind("_core", "event_response")
    followed_by = _by_kind("_core", "followed_by")
    transient = _by_kind("_core", "transient")
    transient_after = _by_kind("_core", "transient_after")
    steady_state = _by_kind("_core", "steady_state")
    initially = _by_kind("_core", "initially")

    # --- sentences -------------------------------------------------------------------------------------
    def visited(self, meta, children):
        return Predicate(self._span(meta), "visited", children[0] if children else None)

    def visited_more_than(self, meta, children):
        return Predicate(self._span(meta), "visited_more_than", children[0])

    def visited_at_most(self, meta, children):
        return Predicate(self._span(meta), "visited_at_most", children[0])

    def collected(self, meta, children):
        return Predicate(self._span(meta), "collected")

    def place(self, meta, children):
        return children[-1]

    def located(self, meta, children):
        return Predicate(self._span(meta), "located", place=children[0])

    def _said_as_pattern(self, kind: str, meta, children) -> Predicate:
        arg = children[0]
        if isinstance(arg, Words):
            return Predicate(self._span(meta), kind, place=arg)
        return Predicate(self._span(meta), kind, state=str(arg).lower())

    def enter_place(self, meta, children):
        return Predicate(self._span(meta), "eventually_be", place=children[0])

    def avoid_place(self, meta, children):
        return Predicate(self._span(meta), "never_be", place=children[0])

    def leave_place(self, meta, children):
        return Predicate(self._span(meta), "leave", place=children[0])

    def visit_goal(self, meta, children):
        """'Visit every shelf twice': the goal 'Every shelf shall be visited twice'."""
        np = children[0]
        count = children[1] if len(children) > 1 else None
        return Obligation(self._span(meta), np, Predicate(self._span(meta), "visited", count))

    def collect_goal(self, meta, children):
        return Obligation(self._span(meta), children[0], Predicate(self._span(meta), "collected"))

    eventually_be = _by_kind("_said_as_pattern", "eventually_be")
    never_be = _by_kind("_said_as_pattern", "never_be")
    ever_be = _by_kind("_said_as_pattern", "ever_be")
    always_be = _by_kind("_said_as_pattern", "always_be")

    def obligation(self, meta, children):
        subject, _modal, predicate, *tails = children
        return Obligation(self._span(meta), subject, predicate, tuple(tails))

    def scoped_obligation(self, meta, children):  # "In mode X, r2 shall never be at d.": the obligation in the scope
        scope, *rest = children
        at = next(i for i, c in enumerate(rest) if isinstance(c, Token) and c.type == "MODAL") - 1
        subject, predicate, tails = rest[at], rest[at + 2], tuple(rest[at + 3:])
        span = self._span(meta)
        return PatternSentence(span, scope, tuple(rest[:at]), Obligation(span, subject, predicate, tails), ())

    def end_goal(self, meta, children):
        subject, _modal, predicate = children
        return EndGoal(self._span(meta), subject, predicate)

    def pattern_sentence(self, meta, children):
        children = list(children)
        scope = children.pop(0) if isinstance(children[0], Scope) else None
        states = children.pop(0) if isinstance(children[0], StateSet) else None
        at = next(i for i, c in enumerate(children) if isinstance(c, Core))
        return PatternSentence(self._span(meta), scope, tuple(children[:at]), children[at], tuple(children[at + 1:]),
                               states)

    def _from_states(self, every: bool, meta, children) -> StateSet:
        return replace(children[0], span=self._span(meta), every=every)

    from_every = _by_kind("_from_states", True)
    from_some = _by_kind("_from_states", False)

    def states_where(self, meta, children):
        return StateSet(self._span(meta), "where", children[0])

    def reachable_states(self, meta, children):
        return StateSet(self._span(meta), "reachable")

    def initial_states(self, meta, children):
        return StateSet(self._span(meta), "initial")

    def filter_question(self, meta, children):
        over = "avg" if isinstance(children[0], Token) else children[0]  # AVERAGE, or the extremum's "min"/"max"
        states = next(c for c in children if isinstance(c, StateSet))
        rest = children[children.index(states) + 1:]
        inner = self.probability_question(meta, rest)
        return replace(inner, over=over, states=states)

    def _over_states(self, meta, children, inner):
        """A value over a set of states: the aggregate (AVERAGE, or the extremum's "min"/"max"), the set, and the
        sentence or question that follows 'of'."""
        over = "avg" if isinstance(children[0], Token) else children[0]
        states = next(c for c in children if isinstance(c, StateSet))
        return replace(inner(meta, children[children.index(states) + 1:]), over=over, states=states)

    def filter_sentence(self, meta, children):
        return self._over_states(meta, children, self.probability_sentence)

    def filter_reward_sentence(self, meta, children):
        return self._over_states(meta, children, self.reward_sentence)

    def filter_reward_question(self, meta, children):
        return self._over_states(meta, children, self.reward_question)

    def from_states_question(self, meta, children):
        """'From every state where X, what is ...?': the set without an aggregate (the translation refuses it)."""
        return replace(self.probability_question(meta, children[1:]), states=children[0])

    def probability_sentence(self, meta, children):
        parts = [c for c in children if not isinstance(c, Token)]  # the modal
        scope = parts.pop(0) if isinstance(parts[0], Scope) else None
        states = parts.pop(0) if isinstance(parts[0], StateSet) else None
        extremum = parts.pop(0) if isinstance(parts[0], str) else None
        at = next(i for i, c in enumerate(parts) if isinstance(c, BoundPhrase))
        asked = self._asked(parts[:at])
        if scope is not None and asked["scope"] is not None:
            return Refused(asked["scope"].span, "this requirement gives two scopes", "E0503",
                           "say the scope once: 'After Q, the probability that P ...' or 'The probability that, after "
                           "Q, P ...'")
        tails = asked["tails"] + tuple(parts[at + 1:])  # time bounds before the bound, then the tails after it
        return ProbabilitySentence(self._span(meta), scope or asked["scope"], extremum, asked["body"], parts[at], tails,
                                   asked["given"], states, leads=asked["leads"])

    def given(self, meta, children):
        return _Given(children[0])

    def reward_sentence(self, meta, children):
        parts = [c for c in children if not isinstance(c, Token)]
        scope = parts.pop(0) if isinstance(parts[0], Scope) else None
        states = parts.pop(0) if isinstance(parts[0], StateSet) else None
        at = next(i for i, c in enumerate(parts) if isinstance(c, RewardExpr))
        return RewardSentence(self._span(meta), scope, tuple(parts[:at]), parts[at], parts[at + 1],
                              tuple(parts[at + 2:]), states)

    def objective(self, meta, children):
        return ObjectiveSentence(self._span(meta), children[0], children[-1])

    def _asked(self, children) -> dict:
        """What a probability is of (grammar's _asked and _bounded): its body (a pattern, a bare condition or a future
        sentence), the scope and leading time phrase before it, the time bounds and durations after it (before the
        bound, in a sentence), 'given that'."""
        at = next(i for i, c in enumerate(children) if isinstance(c, (Core, Obligation)) or _is_condition(c))
        return {"body": children[at], "given": next((c.cond for c in children if isinstance(c, _Given)), None),
                "scope": next((c for c in children[:at] if isinstance(c, Scope)), None),
                "leads": tuple(c for c in children[:at] if isinstance(c, StepBound)),
                "tails": tuple(c for c in children[at + 1:] if isinstance(c, (StepBound, Duration)))}

    def probability_question(self, meta, children):
        extremum = children[0] if isinstance(children[0], str) else None
        asked = self._asked(children)
        return ProbabilityQuestion(self._span(meta), extremum, asked["body"], asked["given"], scope=asked["scope"],
                                   leads=asked["leads"], tails=asked["tails"])

    def future(self, meta, children):
        """'the mission will be complete [within 40 steps]', 'r0 will eventually be at p1': an obligation's words
        after 'the probability that', read as the pattern they say."""
        subject, _modal, predicate, *tails = children
        return Obligation(self._span(meta), subject, predicate, tuple(tails))

    def completing(self, meta, children):  # 'of completing the mission [within k steps]'
        span = self._span(meta)
        done = IsState(span, NounPhrase(span, "named", Words(span, ("mission",))), False, "complete")
        return Core(span, "existence", (done,), next((c for c in children if isinstance(c, StepBound)), None))

    def reaching(self, meta, children):  # 'of reaching X [within k steps]'
        return Core(self._span(meta), "existence", (children[0],),
                    next((c for c in children if isinstance(c, StepBound)), None))

    # "the long-run (steady-state) probability that X": the steady-state pattern (CSL's S, Storm's LRA)
    def long_run(self, meta, children):
        return Discard

    def _long_run_core(self, meta, children) -> Core:
        cond = next(c for c in children if not isinstance(c, (str, Token, BoundPhrase, ProbabilityPhrase,
                                                                  PolicyPhrase, StepBound)))
        return Core(self._span(meta), "steady_state", (cond,))

    def long_run_question(self, meta, children):
        extremum = children[0] if isinstance(children[0], str) else None
        return ProbabilityQuestion(self._span(meta), extremum, self._long_run_core(meta, children))

    def long_run_sentence(self, meta, children):
        parts = [c for c in children if not isinstance(c, Token)]
        extremum = parts.pop(0) if isinstance(parts[0], str) else None
        cond, bound, *tails = parts
        return ProbabilitySentence(self._span(meta), None, extremum, self._long_run_core(meta, [cond]), bound,
                                   tuple(tails))

    def reward_question(self, meta, children):
        return RewardQuestion(self._span(meta), children[0])

    def _reward(self, kind: str, meta, children) -> RewardExpr:
        extremum = children[0] if isinstance(children[0], str) else None
        words = next(c for c in children if isinstance(c, Words))
        horizon = next((c for c in children if isinstance(c, Horizon)), None)
        return RewardExpr(self._span(meta), kind, extremum, words, horizon)

    expected_reward = _by_kind("_reward", "expected")
    long_run_average = _by_kind("_reward", "long_run")

    def until_horizon(self, meta, children):
        return Horizon(self._span(meta), "until", cond=children[0])

    def within_horizon(self, meta, children):
        bound = self._steps("within", meta, children)
        return Horizon(self._span(meta), "within", steps=bound.numbers[0] if bound.numbers else None, time=bound)

    def per_within_horizon(self, meta, children):  # "per step within 100 steps": the first unit is the average's
        per, rest = children[0], children[1:]
        if isinstance(per, Tree):  # time_unit over step_unit: the model's own unit
            per = per.children[0]
        bound = self._steps("within", meta, rest)
        return Horizon(self._span(meta), "within", steps=bound.numbers[0] if bound.numbers else None, time=bound,
                       per=per.word, per_span=per.span)

    def at_step(self, meta, children):
        return Horizon(self._span(meta), "at_step", steps=int(children[0]))

    def at_time_horizon(self, meta, children):  # "at time t [unit]": the reward at an instant, its time as written
        bound = self._steps("at", meta, children)
        return Horizon(self._span(meta), "at_time", steps=bound.numbers[0] if bound.numbers else None, time=bound)

    def in_total(self, meta, children):
        return Horizon(self._span(meta), "in_total")

    def in_long_run(self, meta, children):  # 'the expected risk in the long run': the long-run average
        return Horizon(self._span(meta), "long_run")

    def tradeoff(self, meta, children):
        return TradeOffSentence(self._span(meta), tuple(children))

    # --- multi-objective sentences (Storm's multi(...)) --------------------------------------------------
    def _objective_phrase(self, span: Span, extremum: str | None, children) -> ObjectivePhrase:
        asked = self._asked(children)
        return ObjectivePhrase(span, "probability", extremum, body=asked["body"], scope=asked["scope"],
                               leads=asked["leads"], tails=asked["tails"], given=asked["given"])

    def trade_probability(self, meta, children):
        extremum = children[0] if isinstance(children[0], str) else None
        return self._objective_phrase(self._span(meta), extremum, children)

    def completion_words(self, meta, children):  # a selection's 'probability of completing': the reading knows it
        return Words(self._span(meta), ("probability", "of", "completing"))

    def trade_completion(self, meta, children):  # 'the probability of completing': the words the reading knows
        return Words(self._span(meta), ("probability", "of", "completing"))

    def trade_reward(self, meta, children):
        return ObjectivePhrase(self._span(meta), "reward", children[0].extremum, expr=children[0])

    def pareto_question(self, meta, children):
        return TradeOffSentence(self._span(meta), tuple(c for c in children if not isinstance(c, Token)), True)

    def multi_probability(self, meta, children):
        extremum = children[0] if isinstance(children[0], str) else None  # refused in a threshold (E0514)
        parts = [c for c in children if not isinstance(c, (Token, str))]
        at = next(i for i, c in enumerate(parts) if isinstance(c, BoundPhrase))
        body = self._asked(parts[:at])["body"]
        return BoundedObjective(self._span(meta), self._objective_phrase(body.span, extremum, parts[:at]), parts[at])

    def multi_reward(self, meta, children):
        expr, bound = [c for c in children if not isinstance(c, Token)]
        return BoundedObjective(self._span(meta), ObjectivePhrase(expr.span, "reward", expr.extremum, expr=expr),
                                bound)

    def multi_reward_until(self, meta, children):
        extremum = children[0] if isinstance(children[0], str) else None
        parts = [c for c in children if not isinstance(c, (Token, str))]
        if len(parts) == 2:  # "the expected time until ...": "time" is a keyword
            parts.insert(0, Words(self._span(meta), ("time",)))
        words, cond, bound = parts
        span = Span(self.file, words.span.line, words.span.column, cond.span.end_line, cond.span.end_column)
        expr = RewardExpr(span, "expected", extremum, words, Horizon(cond.span, "until", cond=cond))
        return BoundedObjective(self._span(meta), ObjectivePhrase(span, "reward", extremum, expr=expr), bound)

    def multi_while(self, meta, children):
        return _While(tuple(children))

    def multi_sentence(self, meta, children):
        return MultiSentence(self._span(meta), "achievability", None, tuple(children))

    def _target(self, extremum, parts) -> ObjectivePhrase:
        """The objective a multi-objective sentence optimises: an expected reward, or a probability (as asked)."""
        if len(parts) == 1 and isinstance(parts[0], RewardExpr):
            return ObjectivePhrase(parts[0].span, "reward", parts[0].extremum, expr=parts[0])
        return self._objective_phrase(self._asked(parts)["body"].span, extremum, parts)

    def multi_question(self, meta, children):
        extremum = children[0] if isinstance(children[0], str) else None
        parts = [c for c in children[:-1] if not isinstance(c, str)]
        return MultiSentence(self._span(meta), "query", self._target(extremum, parts), children[-1].parts)

    def multi_objective(self, meta, children):
        direction = children[0]
        if isinstance(children[-1], _While):
            parts, constraints = list(children[1:-1]), children[-1].parts
        else:  # 'Maximise the probability that P.': the single objective it is
            parts, constraints = list(children[1:]), ()
        return MultiSentence(self._span(meta), "objective", self._target(direction, parts), constraints, direction)

    def selection(self, meta, children):
        extremum, target, *conditions = children
        return SelectionSentence(self._span(meta), extremum, target, tuple(conditions))

    def selection_all(self, meta, children):
        extremum, target = children
        return SelectionSentence(self._span(meta), extremum, target, (), True)

    def selection_condition(self, meta, children):
        return SelectionCondition(self._span(meta), children[0], children[1])


def _is_condition(node) -> bool:
    return isinstance(node, (IsAt, IsState, BeenVisited, HasVisited, Label, Expression, Negation, Conjunction,
                             Disjunction))


def _number_text(raw: str) -> str:
    """A number as written, without spaces and with 'percent' / 'per cent' as '%'."""
    text = raw.replace(" ", "").replace("\t", "")
    return text[:-len("percent")] + "%" if text.lower().endswith("percent") else text


@dataclass(frozen=True)
class _Given:
    """'given that Y is reached', folded into its probability sentence or question."""

    cond: Condition


@dataclass(frozen=True)
class _While:
    """'while B is at most c and ...': the thresholds of a constrained optimisation."""

    parts: tuple[BoundedObjective, ...]


@dataclass(frozen=True)
class _Unit:
    """A time bound's unit, folded into its StepBound."""

    word: str
    span: Span | None


@dataclass(frozen=True)
class _Reply:
    """A response's reply, folded into its Core."""

    cond: Condition
    steps: StepBound | None
    remains: bool = False


@dataclass(frozen=True)
class _Constraint:
    """'without Z in between', folded into its Core."""

    arg: Condition
