"""Storm re-checks what the search found: each run (or, with damage, each policy), composed with the model as a
module that allows only the run's next action (the policy's action in each state), is built by Storm (the
states of that run alone, with the model's own labels and rewards) and every requirement is checked on it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

from amarlc import storm
from amarlc.diagnostics import InternalError
from amarlc.encode.ir import ModelIR
from amarlc.encode.run_module import STEP, with_run
from amarlc.search.explicit import POLICY_FLAG, with_policy
from amarlc.front.mission import Requirement
from amarlc.search.engine import Run

Value = float | bool | None


@dataclass(frozen=True)
class RunChain:
    """A run as Storm built it: the chain its policy induces, and every requirement's value there."""

    run: Run
    built: storm.Built
    values: Mapping[str, Value]  # requirement id -> Storm's value on the chain
    graph: tuple[int, storm.PolicyGraph]  # initial state, and each state's valuation, action and successor

    @property
    def states(self) -> int:
        return self.built.stats.states


def recheck(model_text: str, ir: ModelIR, run: Run, requirements: list[Requirement]) -> RunChain:
    """The run (or a policy of the stochastic engine) composed with the model, built by Storm (the chain it
    induces) and every requirement checked on it."""
    if run.policy:
        text, what, flag = with_policy(model_text, run.policy), "a policy", POLICY_FLAG
    else:
        text, what, flag = with_run(model_text, ir, run.actions), "a run", STEP
    program = storm.parse_prism(text)
    props = [storm.parse_property(program, r.formula) for r in requirements]
    built = storm.build_for_policies(program, props)
    values: dict[str, Value] = {}
    for req, prop in zip(requirements, props):
        res = storm.check(built, prop)
        if res.error:
            raise InternalError(f"internal error: Storm could not check {req.id} on {what} found by search: "
                                f"{res.error}")
        values[req.id] = res.value
    return RunChain(run, built, values, storm.run_graph(built, frozenset({flag})))


def recheck_all(model_text: str, ir: ModelIR, runs: tuple[Run, ...], requirements: list[Requirement],
                progress: Callable[[str], None] | None = None) -> tuple[RunChain, ...]:
    say = progress or (lambda _m: None)
    out = []
    for i, run in enumerate(runs, start=1):
        say(f"Storm re-checks every requirement on run {i} of {len(runs)} ({run.describe}) ...")
        out.append(recheck(model_text, ir, run, requirements))
    return tuple(out)


__all__ = ["RunChain", "recheck", "recheck_all"]
