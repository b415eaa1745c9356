"""Pattern sentences, probability sentences and probability questions, and obligations said as patterns
("No robot shall ever be damaged"): each becomes a pattern and scope of the catalogue (amarlc.front.patterns),
read with what the sentence says around it (pattern_reading.py) over the whole run or for every trigger, under
some policy or every policy."""

from __future__ import annotations

from dataclasses import replace

from amarlc.diagnostics import Span
from amarlc.front.mission_syntax import (
    BeenVisited,
    Condition,
    Core,
    IsState,
    Obligation,
    PatternSentence,
    PolicyPhrase,
    ProbabilityQuestion,
    ProbabilitySentence,
    Scope,
)
from amarlc.front.patterns import (
    PatternSpec,
)
from amarlc.front.requirements.base import Context, Quantifier, Translation
from amarlc.front.requirements.pattern_reading import Phrasing, pattern
from amarlc.front.vocabulary import MODEL_CONDITIONS, phrase
from amarlc.ir.cond import MissionDone, MissionOver
from amarlc.ir.formula import UNBOUNDED, Atom, F, Given, Prob, Until

# obligations that are patterns said of agents or the mission, not mission goals
PATTERN_PREDICATES = ("eventually_be", "never_be", "ever_be", "always_be", "leave")


def pattern_sentence(cx: Context, node: PatternSentence) -> Translation | None:
    if isinstance(node.core, Obligation):  # "In mode X, r2 shall never be at d.": a pattern said of agents, scoped
        return obligation(cx, node.core, Phrasing(scope=node.scope, leads=node.leads))
    t = pattern(cx, node.span, node.core, Phrasing(scope=node.scope, leads=node.leads, tails=node.tails))
    return cx.over_states(t, node.states)


def obligation(cx: Context, node: Obligation, said: Phrasing = Phrasing()) -> Translation | None:
    """'The mission shall be complete within 40 steps', 'No robot shall ever be damaged'; after a scope ('In mode X,
    r2 shall never be at d'), only the predicates that are patterns. `said`: the sentence's scope and phrases, and
    (when the obligation's words are the subject of a probability) a forced bound, a quantifier or a question's
    direction."""
    np, predicate = node.subject, node.predicate
    if said.scope is not None and predicate.kind not in PATTERN_PREDICATES:
        cx.diag.error("after a scope, a sentence about agents is a pattern: 'r2 shall never be at d', 'r1 shall "
                      "eventually be at s', 'r1 shall always be in zone safe' or 'r1 shall leave a'", np.span,
                      hint="a mission goal ('... shall be visited', '... shall be at s') takes no scope; say 'r1 "
                      "shall eventually be at s' for the pattern", code="E0506")
        return None
    state = predicate.state
    reader = cx.reader
    if state in ("complete", "completed", "over"):
        if cx.v is None:  # a user's model has no mission to complete (its "done" label, if any, is its own)
            if not cx.setting.unavailable:
                cx.diag.error(MODEL_CONDITIONS, np.span, hint="a model's completion is one of its labels: say e.g. "
                              "'\"done\" shall eventually hold'", code="E0604")
            return None
        if " ".join(phrase(np.words)[1]).lower() != "mission":
            cx.diag.error(f"only the mission is {state}; say 'The mission shall be {state} ...'", np.words.span,
                          code="E0509")
            return None
        cond = MissionOver() if state == "over" else MissionDone()
        negative = False
    else:
        if cx.v is None:
            if not cx.setting.unavailable:
                cx.diag.error(MODEL_CONDITIONS, np.span, code="E0604")
            return None
        who = reader.agents(np)
        locs = reader.places(predicate.place) if predicate.place is not None else ()
        if who is None or locs is None:
            return None
        kinds, agents, n = who
        what = "at" if predicate.place is not None else "damaged"
        negative = kinds == "none"
        if negative:  # "No robot shall ever be S" = never (some robot is S)
            cond = reader.count("some", agents, None, what, locs)
        elif predicate.kind == "never_be" and kinds in ("every", "named") and len(agents) > 1:
            cond = reader.count("some", agents, None, what, locs)
        else:
            cond = reader.count(kinds, agents, n, what, locs)
    pred = predicate.kind
    if pred == "leave":  # "r0 shall leave a": eventually none of the agents named is there
        if negative or kinds not in ("named", "every"):
            cx.diag.error("say who shall leave: 'r0 shall leave a' or 'Every robot shall leave zone hot'",
                          np.span, hint="for 'no robot', say 'No robot shall enter ...' or '... shall avoid ...'",
                          code="E0510")
            return None
        cond = reader.count("none", agents, None, what, locs)
        return pattern(cx, node.span, None, replace(said, tails=(*node.tails, *said.tails)),
                       spec=PatternSpec("existence", p=cx.label("p", cond)))
    if negative and pred in ("never_be", "always_be"):
        cx.diag.error("a double negative: say 'No robot shall ever be ...' or 'Every robot shall always be ...'",
                      node.span, code="E0510")
        return None
    if negative or pred == "never_be":
        kind = "absence"
    elif pred == "always_be":
        kind = "universality"
    else:
        kind = "existence"
    if isinstance(cond, MissionDone):
        p = Atom("done")
    elif isinstance(cond, MissionOver):
        p = Atom("end")
    else:
        p = cx.label("p", cond)
    return pattern(cx, node.span, None, replace(said, tails=(*node.tails, *said.tails)), spec=PatternSpec(kind, p=p))


BARE_NOTE = "read as the probability that the condition eventually holds"


def future(cx: Context, node: Obligation, said: Phrasing) -> Translation | None:
    """'the probability that the mission will be complete', '... that every location will be visited', '... that
    no robot will be damaged': an obligation's words after 'the probability that', read as the pattern they say (as
    the sentence 'No robot shall be damaged.' is absence). Being somewhere ('r0 will be at p1') is eventually being
    there; being visited or collected is the condition 'has been visited' / 'are collected' eventually holding (never,
    for 'no ...')."""
    predicate, np = node.predicate, node.subject
    if predicate.kind == "located":
        return obligation(cx, replace(node, predicate=replace(predicate, kind="eventually_be")), said)
    if predicate.kind in ("visited", "collected"):
        some = replace(np, kind="some") if np.kind == "none" else np
        cond = (BeenVisited(node.span, some, predicate.count) if predicate.kind == "visited" else
                IsState(node.span, some, False, "collected"))
        core = Core(node.span, "absence" if np.kind == "none" else "existence", (cond,))
        return pattern(cx, node.span, core, replace(said, tails=(*node.tails, *said.tails)))
    if predicate.kind in ("visited_more_than", "visited_at_most"):
        times = predicate.count.value
        cx.diag.error("a cap on visits is a mission goal, not the subject of a probability", predicate.span,
                      hint=f"ask for the condition: 'the probability that p1 has been visited {times + 1} times' (more "
                      f"than {times}), or state the goal 'No location shall be visited more than {times} times.'",
                      code="E0506")
        return None
    return obligation(cx, node, said)


def asked(cx: Context, span: Span, body: Core | Condition | Obligation, *, scope: Scope | None = None, leads=(),
          tails=(), given=None, direction: str | None = None) -> Translation | None:
    """A probability asked for (a question, an objective, one objective of a multi-objective query): of a pattern, of
    a bare condition (that it eventually holds, as 'The probability that P shall be ...' reads it), or of a sentence
    about agents or the mission in the future; `direction` is the query's ("max", "min", or None on a chain)."""
    said = Phrasing(scope=scope, leads=leads, tails=tails, asked=True, direction=direction)
    if isinstance(body, Obligation):
        t = future(cx, body, said)
    else:
        core = body if isinstance(body, Core) else Core(body.span, "existence", (body,))
        t = pattern(cx, span, core, said)
        if t is not None and not isinstance(body, Core):
            t = replace(t, notes=t.notes + (BARE_NOTE,))
    if t is not None and given is not None:
        t = conditional(cx, t, given, span)
    return t


def probability_sentence(cx: Context, node: ProbabilitySentence) -> Translation | None:
    """'The probability that ... shall be at most p'."""
    bound = cx.bound(node.bound, probability=True)
    if bound is None:
        return None
    policies = [p for p in node.tails if isinstance(p, PolicyPhrase)]
    quantifier = None
    if node.extremum is not None:
        exists = (node.extremum == "max") == bound.is_lower
        if policies:
            cx.diag.error("say either 'maximum/minimum probability' or 'under every/some policy', not both",
                          policies[0].span, code="E0503")
            return None
        quantifier = Quantifier.EXISTS if exists else Quantifier.FORALL
    core = node.body
    said = Phrasing(scope=node.scope, leads=node.leads, tails=node.tails, forced_bound=bound, quantifier=quantifier)
    if isinstance(core, Obligation):  # "the probability that the mission will be complete within 40 steps"
        t = future(cx, core, said)
    else:
        # a bare condition: "the probability that a robot is damaged" = that it ever holds
        t = pattern(cx, node.span, core if isinstance(core, Core) else Core(core.span, "existence", (core,)), said)
        if t is not None and not isinstance(core, Core):
            t = replace(t, notes=t.notes + (BARE_NOTE,))
    if t is not None and node.given is not None:
        t = conditional(cx, t, node.given, node.span)
    return cx.over_states(t, node.states, node.over)


def conditional(cx: Context, t: Translation, given, span: Span) -> Translation | None:
    """'... given that Y is reached': P [F X || F Y], the probability of X among the runs that reach Y (on an MDP,
    its maximum or minimum over policies). Storm computes conditional probabilities for reachability given
    reachability, on its sparse engine (DTMCs and MDPs)."""
    f = t.formula
    path = f.path if isinstance(f, Prob) else None
    if cx.setting.continuous_time:  # Storm's conditional engine is for DTMCs and MDPs: it gave no result here
        cx.diag.error("a conditional probability ('given that Y is reached') is computed by Storm on DTMCs and "
                      "MDPs only, not on a CTMC or a Markov automaton", span, hint="an untimed conditional "
                      "probability on a CTMC is that of its embedded jump chain, which can be written as a dtmc "
                      "(each state's rates divided by their sum) and asked there", code="E0506")
        return None
    if t.reading.scope != "globally" or not (isinstance(path, Until) and path == F(path.right, UNBOUNDED)):
        cx.diag.error("a conditional probability ('given that Y is reached') is computed by Storm for 'X eventually "
                      "holds' given 'Y eventually holds' only, with no scope, time bound or other pattern", span,
                      hint="say 'The probability that X eventually holds given that Y is reached ...'", code="E0506")
        return None
    y = cx.atom(given, "given")
    if y is None:
        return None
    reading = replace(t.reading, pattern="conditional existence")
    return replace(t, formula=replace(f, path=Given(path, F(y))), reading=reading, labels=tuple(cx.labels),
                   notes=t.notes + (
        "a conditional probability: of the runs that reach the condition, the share that also reach the goal "
        "(Storm's P [F X || F Y], sparse engine)",))


def probability_question(cx: Context, node: ProbabilityQuestion) -> Translation | None:
    if cx.setting.is_chain:
        direction = None
    elif node.extremum is None:
        cx.policy_warning("on an MDP the probability depends on the policy; amarlc reports the maximum "
                          "(say 'the minimum probability' for the least)", node.span)
        direction = "max"
    else:
        direction = node.extremum
    t = asked(cx, node.span, node.core, scope=node.scope, leads=node.leads, tails=node.tails, given=node.given,
              direction=direction)
    return cx.over_states(t, node.states, node.over)

