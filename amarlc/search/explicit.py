"""The generated model's own semantics, state by state: its commands compiled to one Python function.

The stochastic engine (amarlc.search.stochastic) explores the model Storm would build, never the whole of it:
the states are valuations of the model's variables, in the order the model declares them, and a state's
choices are the model's enabled commands with their outcomes. Reading the commands of the ModelIR (the one
both PRISM and JANI are printed from) rather than re-implementing the encoding keeps the explored states
exactly Storm's, for every layout (sorted tuples, counted groups, the thesis's counters), and makes a
policy found here a policy of Storm's model: its states can be named in a PRISM module (`policy_module`)
by their valuations.

`stuck` is the encoding's formula (amarlc.encode.layout): not finished, and stopped or no command other
than `stop` enabled; it is computed from the enabled commands instead of re-evaluating every guard.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable

from amarlc.diagnostics import UnsupportedError
from amarlc.encode.ir import ModelIR
from amarlc.ir.expr import Expr, Lit, Op, Var

State = tuple[int, ...]
POLICY_FLAG = "amarlc_policy_on"  # the policy module's one variable (constant: it adds no state)
Choice = tuple[int, tuple[tuple[float, State], ...]]  # action index, (probability, successor) per outcome

_BINARY = {"=": "==", "!=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">=", "+": "+", "-": "-", "*": "*"}


class _Printer:
    """Expr -> Python source over the locals v0, v1, ... (one per variable), constants inlined."""

    def __init__(self, ir: ModelIR):
        self.index = {v.name: i for i, v in enumerate(ir.variables)}
        self.constants = {c.name: c.value for c in ir.constants}

    def py(self, e: Expr) -> str:
        if isinstance(e, Var):
            if e.name in self.index:
                return f"v{self.index[e.name]}"
            if e.name in self.constants:
                return str(int(self.constants[e.name]))
            if e.name in ("stuck",):
                return "stuck"
            raise UnsupportedError(f"the name {e.name} in the model's expressions")
        if isinstance(e, Lit):
            if isinstance(e.value, bool):
                return "1" if e.value else "0"
            if isinstance(e.value, Fraction):
                return repr(float(e.value))
            return str(e.value)
        assert isinstance(e, Op)
        a = [self.py(x) for x in e.args]
        if e.op == "and":
            return "(" + " and ".join(a) + ")"
        if e.op == "or":
            return "(" + " or ".join(a) + ")"
        if e.op == "not":
            return f"(not {a[0]})"
        if e.op == "ite":
            return f"({a[1]} if {a[0]} else {a[2]})"
        if e.op in ("min", "max"):
            return f"{e.op}({', '.join(a)})"
        if e.op == "neg":
            return f"(-{a[0]})"
        if e.op in _BINARY:
            return "(" + f" {_BINARY[e.op]} ".join(a) + ")"
        raise UnsupportedError(f"the operator {e.op} in the model's expressions")


@dataclass(frozen=True, eq=False)
class Explicit:
    """The model as functions of a state: its choices, its labels, its rewards per action."""

    ir: ModelIR
    names: tuple[str, ...]
    booleans: tuple[bool, ...]
    init: State
    actions: tuple[str, ...]
    expand: Callable[[State], list[Choice]]
    labels: dict[str, Callable[[State], bool]]
    rewards: dict[str, tuple[dict[int, list[tuple[Callable[[State], bool], float]]], bool]]  # per structure:
    # action index -> (guard, value) items, and whether it has state rewards (not searched)
    end_action: int

    def reward(self, structure: str, action: int, s: State) -> float:
        items, _ = self.rewards[structure]
        return sum(value for guard, value in items.get(action, ()) if guard(s))

    def valuation(self, s: State) -> str:
        """The state as a PRISM guard over the model's variables."""
        return " & ".join((n if v else f"!{n}") if b else f"{n}={v}" for n, b, v in zip(self.names, self.booleans, s))


def compile_model(ir: ModelIR) -> Explicit:
    """The ModelIR's commands as one generated function (a state's enabled choices, in the model's order)."""
    p = _Printer(ir)
    n = len(ir.variables)
    unpack = (", ".join(f"v{i}" for i in range(n)) + ("," if n == 1 else "")) + " = s"
    actions = ir.actions
    act = {a: i for i, a in enumerate(actions)}
    booleans = tuple(v.is_bool for v in ir.variables)
    body = ["def expand(s):", f"    {unpack}", "    out = []", "    en = False"]
    end_cmds = []
    for c in ir.commands:
        if c.action == "end":
            end_cmds.append(c)
            continue
        body.append(f"    if {p.py(c.guard)}:")
        outs = []
        for u in c.updates:
            new = [f"v{i}" for i in range(n)]
            for name, e in u.assignments:
                i = p.index[name]
                new[i] = f"(1 if {p.py(e)} else 0)" if booleans[i] else p.py(e)
            outs.append(f"({float(u.probability)!r}, ({', '.join(new)}{',' if n == 1 else ''}))")
        body.append(f"        out.append(({act[c.action]}, ({', '.join(outs)},)))")
        if c.action != "stop":
            body.append("        en = True")
    stopped = f"v{p.index['stopped']}" if "stopped" in p.index else "0"
    fin = f"v{p.index['finished']}" if "finished" in p.index else "0"
    body.append(f"    stuck = (not {fin}) and ({stopped} or not en)")
    for c in end_cmds:
        body.append(f"    if {p.py(c.guard)}:")
        body.append(f"        out.append(({act['end']}, ((1.0, s),)))")
    body.append("    return out")
    scope: dict = {}
    exec(compile("\n".join(body), "<amarlc model>", "exec"), scope)  # noqa: S102 - our own generated code
    expand = scope["expand"]

    # whether a command other than `stop` and `end` is enabled (stuck without building the outcomes)
    moving_body = ["def moving(s):", f"    {unpack}"]
    for c in ir.commands:
        if c.action not in ("end", "stop"):
            moving_body += [f"    if {p.py(c.guard)}:", "        return True"]
    moving_body.append("    return False")
    exec(compile("\n".join(moving_body), "<amarlc model: moving>", "exec"), scope)  # noqa: S102
    moving = scope["moving"]
    fin_i = p.index.get("finished")
    stop_i = p.index.get("stopped")

    def stuck_of(s: State) -> bool:
        if fin_i is not None and s[fin_i]:
            return False
        return bool(stop_i is not None and s[stop_i]) or not moving(s)

    labels: dict[str, Callable[[State], bool]] = {}
    for lab in ir.labels:
        src = p.py(lab.expr)
        code = f"def f(s, _stuck):\n    {unpack}\n    stuck = _stuck(s) if {'True' if 'stuck' in src else 'False'} " \
               f"else False\n    return bool({src})"
        sc: dict = {}
        exec(compile(code, f"<label {lab.name}>", "exec"), sc)  # noqa: S102
        fn = sc["f"]
        labels[lab.name] = (lambda fn: lambda s: fn(s, stuck_of))(fn)
    rewards = {}
    for r in ir.rewards:
        per: dict[int, list] = {}
        has_state = False
        for item in r.items:
            if item.action is None:
                has_state = True
                continue
            code = f"def g(s):\n    {unpack}\n    return bool({p.py(item.guard)})"
            sc = {}
            exec(compile(code, f"<reward {r.name}>", "exec"), sc)  # noqa: S102
            per.setdefault(act[item.action], []).append((sc["g"], float(item.value)))
        rewards[r.name] = (per, has_state)
    init = tuple(int(v.init) for v in ir.variables)
    return Explicit(ir, tuple(v.name for v in ir.variables), booleans, init, tuple(actions), expand, labels, rewards,
                    act.get("end", -1))


def policy_module(model: Explicit, policy: dict[State, int]) -> str:
    """A deterministic policy (state -> action index) as a PRISM module that synchronises on every action of the
    model and allows, in each state the policy names, only its action; composed with the model, Storm builds
    exactly the chain the policy induces, with the model's labels and rewards."""
    by_action: dict[int, list[State]] = {}
    for s, a in policy.items():
        by_action.setdefault(a, []).append(s)
    lines = [f"// a policy found by amarlc's stochastic search: {len(policy)} states", "module amarlc_policy",
             f"  {POLICY_FLAG} : bool init true;"]
    for i, action in enumerate(model.actions):
        states = sorted(by_action.get(i, []))
        if i == model.end_action:
            lines.append("  [end] true -> true;")
        elif states:
            guard = " | ".join(f"({model.valuation(s)})" for s in states)
            lines.append(f"  [{action}] {guard} -> true;")
        else:
            lines.append(f"  [{action}] false -> true;")
    lines.append("endmodule")
    return "\n".join(lines) + "\n"


def with_policy(model_text: str, module: str) -> str:
    """The generated model composed with a policy's module; every reward structure gets a state reward of 0, so that
    Storm keeps a structure the policy never collects (as amarlc.encode.run_module.with_run does for a run)."""
    zeros = re.sub(r'^(rewards "[^"\n]*"\n)', r"\1  true : 0;  // so that Storm keeps the structure under this policy\n",
                   model_text, flags=re.M)
    return zeros.rstrip("\n") + "\n\n" + module


__all__ = ["POLICY_FLAG", "Explicit", "State", "compile_model", "policy_module", "with_policy"]
