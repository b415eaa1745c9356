"""Stages three and four: the Pareto fronts of a checked mission, their policies read back, and the masks of
the selected one: Checked -> Synthesised.

What the fronts are of depends on the input, and the mission's Source (verify/source.py) chooses:
`synthesise_domain` (one front of the domain's trade-off or objectives, its policies read back through the
encoding, a policy selected, its masks) or `synthesise_model` (the trade-offs of a user's model, with
Storm's own front and, where Storm gives one, a policy per vertex). Both search their fronts with the one
dichotomic search (dichotomic.py).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

from amarlc.diagnostics import AmarlcError
from amarlc.encode.mdp import EncodedModel
from amarlc.front.mission import Mission
from amarlc.ir.english import plural
from amarlc.synthesis.dichotomic import FrontBuilder
from amarlc.synthesis.front import (
    SURELY_DONE,
    SURELY_ENDS,
    DomainScalarisation,
    Evidence,
    Front,
    SearchScalarisation,
    StochasticSearchScalarisation,
    StormScalarisation,
    is_stochastic,
)
from amarlc.synthesis.masks import MaskError, Masks, build_masks
from amarlc.synthesis.model_front import ModelFront, model_fronts
from amarlc.synthesis.policy import PolicyChain, ReadablePolicy, read_policy
from amarlc.synthesis.select import best, diagnose, judged_on_deployed, randomised_optimum, selection_rule
from amarlc.verify import Checked, ModelSize, Prepared, RequirementResult

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Synthesised:
    """A checked mission with what the synthesis stage made of it: its fronts (none when there is nothing to
    synthesise, see `wanted` and `why_no_front`), each selectable vertex's policy and induced chain, and the
    masks of the selected policy or why there are none."""

    checked: Checked
    fronts: tuple[Front | ModelFront, ...] = ()
    policies: Mapping[str, ReadablePolicy] = field(default_factory=dict)  # vertex id -> its policy, read back
    chains: Mapping[str, PolicyChain] = field(default_factory=dict)  # vertex id -> the chain it induces
    masks: Masks | None = None
    mask_problem: str | None = None  # why there are no masks (None when masks were not asked for)

    @property
    def front(self) -> Front | None:
        """The front a policy is selected from (the one with a selection rule), or None."""
        return next((f for f in self.fronts if f.selection is not None), None)

    @property
    def prepared(self) -> Prepared:
        return self.checked.prepared

    @property
    def mission(self) -> Mission:
        return self.checked.prepared.mission

    @property
    def prism_text(self) -> str | None:
        return self.checked.prepared.prism_text

    @property
    def properties_text(self) -> str:
        return self.checked.prepared.properties_text

    @property
    def stats(self) -> ModelSize:
        return self.checked.stats

    @property
    def results(self) -> tuple[RequirementResult, ...]:
        return self.checked.results

    @property
    def exit_code(self) -> int:
        """The checks' code (3 a requirement could not be checked, 1 one fails), else 1 for "do not deploy"."""
        code = self.checked.exit_code
        if code == 0 and self.front is not None and not self.front.deploy:
            return 1
        return code


def wanted(prepared: Prepared) -> bool:
    """Whether the synthesis stage has policies to find: policies asked for, an engine with policies (Storm's
    sparse engine, or the search engine), and a mission that says what a front is of."""
    o = prepared.options
    return o.policies and o.engine != "dd" and prepared.source.has_front()


def why_no_front(prepared: Prepared) -> str:
    """Why the synthesis stage has no work (when not `wanted`), in one clause."""
    o = prepared.options
    if not o.policies:
        return "no policies were asked for (--no-policies)"
    if o.engine == "dd":
        return "policies need the sparse engine (schedulers) or the search engine, not the dd engine"
    return prepared.source.no_front


def synthesise(checked: Checked, progress: Progress | None = None) -> Synthesised:
    """The fronts, their policies and the masks, as the mission's Source has them made (the model must then be
    built for policies when `wanted`)."""
    return checked.prepared.source.synthesise(checked, progress or (lambda _msg: None))


def without_front(checked: Checked) -> Synthesised:
    """Nothing to synthesise (not `wanted`), and why there are no masks when they were asked for."""
    prepared = checked.prepared
    problem = f"{why_no_front(prepared)}, so there is no policy to turn into masks" if prepared.options.masks else None
    return Synthesised(checked, mask_problem=problem)


def synthesise_domain(checked: Checked, encoded: EncodedModel, say: Progress) -> Synthesised:
    """A domain's front (when `wanted`), each vertex's policy read back through the encoding, and the masks of
    the selected one."""
    prepared = checked.prepared
    if not wanted(prepared):
        return without_front(checked)
    backend = scalarisation(checked, encoded)
    front = build_front(checked, backend, say)
    policies, chains = {}, {}
    for v in front.vertices:
        chain = backend.chain(v.policy)
        chains[v.id] = chain
        policies[v.id] = read_policy(chain, encoded, prepared.mission.domain)
    masks, problem = None, None
    if prepared.options.masks:
        try:
            masks = build_masks(prepared.mission, encoded, front, chains, prepared.options.mask_policy)
        except MaskError as exc:
            problem = str(exc)
    return Synthesised(checked, (front,), policies, chains, masks, problem)


def synthesise_model(checked: Checked, say: Progress) -> Synthesised:
    """The trade-offs of a user's model: Storm's own front of each, even when no policy is asked for (`amarlc
    check` reports them), and a policy per vertex when `wanted`; masks are made for domains only."""
    prepared = checked.prepared
    if not prepared.source.has_front():
        return without_front(checked)
    fronts = model_fronts(checked, wanted(prepared), prepared.options.storm_timeout, say)
    problem = "masks are made for domains; the mission uses an existing model" if prepared.options.masks else None
    return Synthesised(checked, fronts, mask_problem=problem)


def completion_value(checked: Checked) -> float | None:
    """The best probability of completing the mission (the mission row's value; None: not checked)."""
    row = next((r for r in checked.results if r.requirement.id == "mission"), None)
    return row.value if row is not None and isinstance(row.value, float) else None


def scalarisation(checked: Checked, encoded: EncodedModel) -> DomainScalarisation:
    """Storm's whole model when it was built (for policies), else the search engine's graph; a mission that can
    fail gets a stochastic front (front.py), on Storm's model or, with damage, by the stochastic search engine."""
    prepared = checked.prepared
    stochastic = is_stochastic(prepared.mission, completion_value(checked))
    if checked.built is not None:
        return StormScalarisation(prepared.mission, set(encoded.moves), checked.built, checked.program,
                                  checked.properties, stochastic)
    if stochastic and checked.search is not None and checked.search.problem.damage:
        return StochasticSearchScalarisation(prepared.mission, checked.search)
    if stochastic:
        raise AmarlcError.of("a front over the probability of completing the mission (it can fail) needs Storm's "
                             "whole model, which the search engine answered without", "E0005",
                             hint="use --engine sparse, within --max-states and --memory")
    if checked.search is not None and checked.search.problem.damage:
        # the search engine's deterministic front is on the relaxation, which has no damage: its cheapest runs may
        # take a damaging route whose damaged outcome never completes
        raise AmarlcError.of("a front of a mission whose routes can damage an agent, and that can still be completed "
                             "surely, needs Storm's whole model, which the search engine answered without", "E0005",
                             hint="use --engine sparse, within --max-states and --memory")
    return SearchScalarisation(prepared.mission, checked.search)


def build_front(checked: Checked, backend: DomainScalarisation, say: Progress) -> Front:
    """The dichotomic search, the evidence per vertex, and the selection among them."""
    prepared = checked.prepared
    o = prepared.options
    objectives = backend.objectives
    builder = FrontBuilder(backend)
    rule = selection_rule(prepared.mission, objectives)
    start = time.perf_counter()
    say(f"computing the Pareto front of {', '.join(x.name for x in objectives)} ({backend.method}) ...")
    candidates = builder.run()
    seconds = time.perf_counter() - start
    say(f"{plural(len(candidates), 'vertex', 'vertices')} in {seconds:.1f} s; re-checking every requirement on each "
        "policy ...")
    vertices = Evidence(backend, o.storm_timeout, os.cpu_count() or 1, say).vertices(candidates, rule.quantities,
                                                                                    o.storm_check)
    selected = best(vertices, rule)
    diagnosis = () if selected is not None else diagnose(vertices, rule, prepared.mission,
                                                          {r.requirement.id: r for r in checked.results},
                                                          backend.stochastic)
    randomised = randomised_optimum(objectives, vertices, rule, selected, backend.whole_model,
                                    checked.program, o.storm_timeout, backend.stochastic, o.storm_check)
    constraint = SURELY_ENDS if backend.stochastic else SURELY_DONE
    return Front(objectives, (constraint,), vertices, seconds, rule, selected, diagnosis, randomised,
                 backend.method, backend.stochastic, judged_on_deployed(vertices, selected, checked.results))


__all__ = ["Synthesised", "build_front", "synthesise", "synthesise_domain", "synthesise_model", "wanted",
           "why_no_front", "without_front"]
