"""A policy given as a run of actions, as a PRISM module that composes with the generated model.

The module synchronises on every action of the model and allows exactly the run's next action, so
Storm builds only the states of that run, with the model's own labels and rewards: the chain the
policy induces. This is how a policy found by search is re-checked by Storm without building the
whole model.
"""

from __future__ import annotations

import re

from amarlc.encode.ir import ModelIR

STEP = "amarlc_run_step"
MODULE = "amarlc_run"


def run_module(ir: ModelIR, actions: tuple[str, ...]) -> str:
    """The module for a run of the model's actions; after the last one it allows only `end`, so a run
    ending with `done` loops once the mission is complete."""
    n = len(actions)
    lines = [f"// the run of a policy found by amarlc's search: {n} actions, then only 'end'",
             f"module {MODULE}", f"  {STEP} : [0..{n}] init 0;"]
    for i, action in enumerate(actions):
        lines.append(f"  [{action}] {STEP} = {i} -> ({STEP}' = {i + 1});")
    lines.append(f"  [end] {STEP} = {n} -> true;")
    used = set(actions) | {"end"}
    for action in ir.actions:
        if action not in used:
            lines.append(f"  [{action}] false -> true;")
    lines.append("endmodule")
    return "\n".join(lines) + "\n"


def with_run(model_text: str, ir: ModelIR, actions: tuple[str, ...]) -> str:
    """The generated model composed with the run's module. Every reward structure gets a state reward of 0:
    a run that takes none of a structure's rewarded actions would otherwise leave Storm's reward model empty,
    which Storm refuses to check (the value there is that of zero rewards, which this keeps it)."""
    zeros = re.sub(r'^(rewards "[^"\n]*"\n)', r"\1  true : 0;  // so that Storm keeps the structure on this run\n",
                   model_text, flags=re.M)
    return zeros.rstrip("\n") + "\n\n" + run_module(ir, actions)
