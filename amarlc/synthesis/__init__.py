"""Stages three and four: the Pareto front of a checked mission, its policies read back, and the masks of
the selected one: Checked -> Synthesised."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

from amarlc.encode.mdp import EncodedModel
from amarlc.front.mission import Mission
from amarlc.ir.english import plural
from amarlc.synthesis.front import (
    SURELY_DONE,
    Front,
    FrontBuilder,
    Scalarisation,
    SearchScalarisation,
    StormScalarisation,
    objectives_of,
)
from amarlc.synthesis.masks import MaskError, Masks, build_masks
from amarlc.synthesis.model_front import ModelFront, model_fronts, pareto_requirements
from amarlc.synthesis.policy import PolicyChain, ReadablePolicy, read_policy
from amarlc.synthesis.select import best, diagnose, randomised_optimum, selection_rule
from amarlc.verify import Checked, ModelSize, Prepared, RequirementResult


@dataclass(frozen=True)
class Synthesised:
    """A checked mission with what the synthesis stage made of it: the front (None when there is nothing
    to synthesise, see `wanted` and `why_no_front`), each vertex's policy and induced chain, and the masks
    of the selected policy or why there are none."""

    checked: Checked
    front: Front | None
    policies: Mapping[str, ReadablePolicy] = field(default_factory=dict)  # vertex id -> its policy, read back
    chains: Mapping[str, PolicyChain] = field(default_factory=dict)  # vertex id -> the chain it induces
    masks: Masks | None = None
    mask_problem: str | None = None  # why there are no masks (None when masks were not asked for)
    model_fronts: tuple[ModelFront, ...] = ()  # the trade-offs of a user's model (model_front.py)

    @property
    def prepared(self) -> Prepared:
        return self.checked.prepared

    @property
    def mission(self) -> Mission:
        return self.checked.prepared.mission

    @property
    def encoded(self) -> EncodedModel | None:
        return self.checked.prepared.encoded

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
    """Whether the synthesis stage has work: policies asked for, an engine with policies (Storm's sparse
    engine, or the search engine), a generated model (policies are read back through its encoding) and an
    objective."""
    o = prepared.options
    if prepared.encoded is None:  # a user's model: the policies of its trade-offs (model_front.py)
        return o.policies and o.engine != "dd" and bool(pareto_requirements(prepared.mission))
    return o.policies and o.engine != "dd" and prepared.encoded is not None and bool(objectives_of(prepared.mission))


def synthesise(checked: Checked, progress: Callable[[str], None] | None = None) -> Synthesised:
    """The front, its policies and the masks, when `wanted` (the model must then be built for policies)."""
    say = progress or (lambda _msg: None)
    prepared = checked.prepared
    masks_wanted = prepared.options.masks
    if prepared.encoded is None and pareto_requirements(prepared.mission):
        fronts = model_fronts(checked, wanted(prepared), prepared.options.storm_timeout, say)
        problem = "masks are made for domains; the mission uses an existing model" if masks_wanted else None
        return Synthesised(checked, None, mask_problem=problem, model_fronts=fronts)
    if not wanted(prepared):
        problem = f"{why_no_front(prepared)}, so there is no policy to turn into masks" if masks_wanted else None
        return Synthesised(checked, None, mask_problem=problem)
    backend = scalarisation(checked)
    front = build_front(checked, backend, say)
    policies, chains = {}, {}
    for v in front.vertices:
        chain = backend.chain(v.policy)
        chains[v.id] = chain
        policies[v.id] = read_policy(chain, prepared.encoded, prepared.mission.domain)
    masks, problem = None, None
    if masks_wanted:
        try:
            masks = build_masks(prepared.mission, prepared.encoded, front, chains, prepared.options.mask_policy)
        except MaskError as exc:
            problem = str(exc)
    return Synthesised(checked, front, policies, chains, masks, problem)


def why_no_front(prepared: Prepared) -> str:
    """Why the synthesis stage has no work (when not `wanted`), in one clause."""
    o = prepared.options
    if not o.policies:
        return "no policies were asked for (--no-policies)"
    if o.engine == "dd":
        return "policies need the sparse engine (schedulers) or the search engine, not the dd engine"
    if prepared.encoded is None:
        return ("the mission uses an existing model and states no trade-off: policies are synthesised for its "
                "trade-offs ('Trade off ... against ...')")
    return "the mission states no trade-off and no objective to minimise or maximise"


def scalarisation(checked: Checked) -> Scalarisation:
    """Storm's whole model when it was built (for policies), else the search engine's graph."""
    prepared = checked.prepared
    if checked.built is not None:
        return StormScalarisation(prepared.mission, set(prepared.encoded.moves), checked.built, checked.program,
                                  checked.properties)
    return SearchScalarisation(prepared.mission, checked.search, prepared.prism_text, prepared.encoded.ir)


def build_front(checked: Checked, backend: Scalarisation, say: Callable[[str], None]) -> Front:
    """The dichotomic search, the evidence per vertex, and the selection among them."""
    prepared = checked.prepared
    o = prepared.options
    builder = FrontBuilder(prepared.mission, backend, o.storm_timeout, os.cpu_count() or 1, say)
    rule = selection_rule(prepared.mission, builder.objectives)
    start = time.perf_counter()
    say(f"computing the Pareto front of {', '.join(x.name for x in builder.objectives)} ({backend.method}) ...")
    candidates = builder.run()
    seconds = time.perf_counter() - start
    say(f"{plural(len(candidates), 'vertex', 'vertices')} in {seconds:.1f} s; re-checking every requirement on each "
        "policy ...")
    vertices = builder.vertices(candidates, rule.quantities, o.storm_check)
    selected = best(vertices, rule)
    diagnosis = () if selected is not None else diagnose(vertices, rule, prepared.mission,
                                                          {r.requirement.id: r for r in checked.results})
    randomised = randomised_optimum(builder.objectives, vertices, rule, selected, backend.whole_model,
                                    checked.program, o.storm_timeout)
    return Front(builder.objectives, (SURELY_DONE,), vertices, seconds, rule, selected, diagnosis, randomised,
                 backend.method)


__all__ = ["Synthesised", "build_front", "synthesise", "wanted", "why_no_front"]
