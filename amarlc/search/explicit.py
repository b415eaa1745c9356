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
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable

from amarlc.diagnostics import UnsupportedError
from amarlc.encode.ir import ModelIR
from amarlc.ir.expr import TRUE, Expr, Lit, Op, Var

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
    plain: "Explicit | None" = None  # a quotient (see `quotient`): the model it reduces
    canonical: Callable[[State], State] | None = None  # a plain state -> its class's representative
    merged: tuple[str, ...] = ()  # what the quotient merges, in words
    fixed: dict[str, dict[int, float]] = field(default_factory=dict)  # per structure, the actions whose reward
    # items are all guarded by `true`: their total (no guard to evaluate)

    def reward(self, structure: str, action: int, s: State) -> float:
        fixed = self.fixed.get(structure)
        if fixed is not None and action in fixed:
            return fixed[action]
        items, _ = self.rewards[structure]
        return sum(value for guard, value in items.get(action, ()) if guard(s))

    def valuation(self, s: State) -> str:
        """The state as a PRISM guard over the model's variables."""
        return " & ".join((n if v else f"!{n}") if b else f"{n}={v}" for n, b, v in zip(self.names, self.booleans, s))


def compile_model(ir: ModelIR, reduce: "_Reduction | None" = None) -> Explicit:
    """The ModelIR's commands as one generated function (a state's enabled choices, in the model's order); with
    `reduce` (see `quotient`), the successors an update can make outside the quotient are mapped to their
    representatives in the generated code itself."""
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
            succ = f"({', '.join(new)}{',' if n == 1 else ''})"
            if reduce is not None and reduce.touches(u):
                succ = f"_canonical({succ})"
            outs.append(f"({float(u.probability)!r}, {succ})")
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
    scope: dict = {"_canonical": reduce.canonical if reduce is not None else None}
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
    fixed: dict[str, dict[int, float]] = {}
    for r in ir.rewards:
        per: dict[int, list] = {}
        has_state = False
        guarded: set[int] = set()
        totals: dict[int, float] = {}
        for item in r.items:
            if item.action is None:
                has_state = True
                continue
            if item.guard == TRUE:
                totals[act[item.action]] = totals.get(act[item.action], 0.0) + float(item.value)
            else:
                guarded.add(act[item.action])
            code = f"def g(s):\n    {unpack}\n    return bool({p.py(item.guard)})"
            sc = {}
            exec(compile(code, f"<reward {r.name}>", "exec"), sc)  # noqa: S102
            per.setdefault(act[item.action], []).append((sc["g"], float(item.value)))
        rewards[r.name] = (per, has_state)
        fixed[r.name] = {a: v for a, v in totals.items() if a not in guarded}
    init = tuple(int(v.init) for v in ir.variables)
    return Explicit(ir, tuple(v.name for v in ir.variables), booleans, init, tuple(actions), expand, labels, rewards,
                    act.get("end", -1), fixed=fixed)


@dataclass(frozen=True)
class _Reduction:
    """What `quotient` merges: per sorted group its slots and code -> representative, per counted group the
    representative's slot and the slots merged into it."""

    sorted_maps: tuple[tuple[tuple[int, ...], dict[int, int]], ...]
    counted_maps: tuple[tuple[int, tuple[int, ...]], ...]
    names: tuple[str, ...]  # the model's variables

    def canonical(self, s: State) -> State:
        out = None
        for slots, rep in self.sorted_maps:
            values = [s[i] for i in slots]
            mapped = [rep.get(v, v) for v in values]
            if mapped != values:
                out = list(s) if out is None else out
                for i, v in zip(slots, sorted(mapped)):
                    out[i] = v
        for keep, others in self.counted_maps:
            extra = sum(s[i] for i in others)
            if extra:
                out = list(s) if out is None else out
                out[keep] += extra
                for i in others:
                    out[i] = 0
        return s if out is None else tuple(out)

    def touches(self, u) -> bool:
        """Whether an update can take a representative outside the quotient: it puts a merged code into a sorted
        group (a literal of its assignments), or a count into a merged code's variable. Every other update keeps
        a representative one (the search starts from one and only ever expands representatives)."""
        merged_slots = {self.names[i] for _, others in self.counted_maps for i in others}
        for name, e in u.assignments:
            if name in merged_slots:
                return True
            for slots, rep in self.sorted_maps:
                if name in {self.names[i] for i in slots} and any(isinstance(x, Lit) and not isinstance(x.value, bool)
                                                                    and x.value in rep for x in _walk(e)):
                    return True
        return False


def _walk(e: Expr):
    yield e
    if isinstance(e, Op):
        for a in e.args:
            yield from _walk(a)


def policy_module(model: Explicit, policy: dict[State, int]) -> str:
    """A deterministic policy (state -> action index) as a PRISM module that synchronises on every action of the
    model and allows, in each state the policy names, only its action; composed with the model, Storm builds
    exactly the chain the policy induces, with the model's labels and rewards. A policy of a quotient is written
    as the policy of the plain model it induces (each plain state takes its representative's action), so that
    Storm's re-check is on the plain model, independent of the reduction."""
    if model.plain is not None:
        policy = plain_policy(model, policy)
        model = model.plain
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


# --- the quotient: codes of agents that nothing tells apart ---------------------------------------------------

_COMPARE = {"=", "!=", "<", "<=", ">", ">="}
_HOLDS = {"=": lambda a, b: a == b, "!=": lambda a, b: a != b, "<": lambda a, b: a < b, "<=": lambda a, b: a <= b,
          ">": lambda a, b: a > b, ">=": lambda a, b: a >= b}
_FLIP = {"=": "=", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}


def _reads(e: Expr) -> set[str]:
    if isinstance(e, Var):
        return {e.name}
    if isinstance(e, Op):
        return set().union(*(_reads(a) for a in e.args))
    return set()


def _literal(e: Expr, constants: dict[str, int]) -> int | None:
    if isinstance(e, Lit) and not isinstance(e.value, bool) and isinstance(e.value, int):
        return e.value
    if isinstance(e, Var) and e.name in constants:
        return int(constants[e.name])
    return None


def quotient(model: Explicit, groups, locations: int) -> Explicit:
    """The model with the codes of each agent group merged where no guard, label or reward can tell them apart (a
    damaged agent stands where it was damaged; unless a requirement reads that place, where it stands is
    irrelevant): a state's representative replaces each merged code by the least code of its class. `groups` are
    the layout's agent groups (amarlc.encode.layout.AgentGroup), `locations` the number of locations (a code is a
    location plus `locations` times a status: codes merge only within one status).

    Sound because a group's variables hold a multiset of codes (a single agent, a sorted tuple, or counts per
    code: amarlc.encode.layout.Group) that the commands move one member at a time, and two codes of one class give
    every guard, label and reward guard the same truth value (they read a sorted slot only by comparing it with a
    literal, a counted code's variable not at all): a state and its representative have the same labels, the
    same enabled actions with the same rewards, and successors with the same representatives, so the quotient is
    a probabilistic bisimulation of the plain model and every probability and expected reward is the same in
    both. A group whose variables are read any other way (or whose variables feed another variable's update) is
    left as it is."""
    ir = model.ir
    constants = {c.name: c.value for c in ir.constants}
    index = {v.name: i for i, v in enumerate(ir.variables)}
    observed = [c.guard for c in ir.commands] + [lab.expr for lab in ir.labels] + [f.expr for f in ir.formulas] + \
        [item.guard for r in ir.rewards for item in r.items]
    owner = {v: g for g in groups for v in g.variables}
    comparisons: dict[str, set[tuple[str, int]]] = {g.name: set() for g in groups}
    opaque: set[str] = set()  # groups read in a way this analysis does not follow
    mentioned: set[str] = set()  # variables read by guards, labels or rewards

    def visit(e: Expr) -> None:
        if isinstance(e, Var):
            mentioned.add(e.name)
            if e.name in owner and not owner[e.name].counted:
                opaque.add(owner[e.name].name)
            return
        if not isinstance(e, Op):
            return
        if e.op in _COMPARE and len(e.args) == 2:
            a, b = e.args
            for x, y, op in ((a, b, e.op), (b, a, _FLIP[e.op])):
                k = _literal(y, constants)
                if isinstance(x, Var) and x.name in owner and not owner[x.name].counted and k is not None:
                    mentioned.add(x.name)
                    comparisons[owner[x.name].name].add((op, k))
                    return
        for x in e.args:
            visit(x)

    for e in observed:
        visit(e)
    for c in ir.commands:
        for u in c.updates:
            for name, e in u.assignments:
                for v in _reads(e):
                    if v in owner and (name not in owner or owner[name] is not owner[v]):
                        opaque.add(owner[v].name)
    sorted_maps: list[tuple[tuple[int, ...], dict[int, int]]] = []  # slots, code -> representative
    counted_maps: list[tuple[int, tuple[int, ...]]] = []  # the representative's slot, the slots merged into it
    merged: list[str] = []
    for g in groups:
        if g.name in opaque:
            continue
        slots = tuple(index[v] for v in g.variables)
        if g.counted:
            free = [c for c, v in enumerate(g.variables) if v not in mentioned and c >= locations]
            by_status: dict[int, list[int]] = {}
            for c in free:
                by_status.setdefault(c // locations, []).append(c)
            for codes in by_status.values():
                if len(codes) > 1:
                    counted_maps.append((slots[codes[0]], tuple(slots[c] for c in codes[1:])))
                    merged.append(f"{g.name}: {len(codes)} codes")
            continue
        variable = ir.variables[slots[0]]
        tests = sorted(comparisons[g.name])
        classes: dict[tuple, list[int]] = {}
        for code in range(int(variable.low or 0), int(variable.high or 0) + 1):
            key = (code // locations, tuple(_HOLDS[op](code, k) for op, k in tests))
            classes.setdefault(key, []).append(code)
        rep = {code: codes[0] for codes in classes.values() if len(codes) > 1 for code in codes[1:]}
        if rep:
            sorted_maps.append((slots, rep))
            merged.append(f"{g.name}: {sum(len(c) for c in classes.values() if len(c) > 1)} codes into "
                          f"{sum(1 for c in classes.values() if len(c) > 1)}")
    if not sorted_maps and not counted_maps:
        return model
    reduction = _Reduction(tuple(sorted_maps), tuple(counted_maps), model.names)
    reduced = compile_model(ir, reduction)
    return Explicit(ir, model.names, model.booleans, reduction.canonical(model.init), model.actions, reduced.expand,
                    model.labels, model.rewards, model.end_action, model, reduction.canonical, tuple(merged),
                    model.fixed)


def plain_policy(model: Explicit, policy: dict[State, int]) -> dict[State, int]:
    """A quotient's policy as a policy of the plain model: from the plain initial state, each state takes its
    representative's action (the same action: a state and its representative enable the same ones), and the plain
    states that reaches are explored; a representative the policy does not name is absorbing there too."""
    plain, canonical = model.plain, model.canonical
    assert plain is not None and canonical is not None
    out: dict[State, int] = {}
    seen = {plain.init}
    todo = [plain.init]
    while todo:
        s = todo.pop()
        action = policy.get(canonical(s))
        if action is None:
            continue
        out[s] = action
        for a, outcomes in plain.expand(s):
            if a != action:
                continue
            for _, t in outcomes:
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
    return out


__all__ = ["POLICY_FLAG", "Explicit", "State", "compile_model", "plain_policy", "policy_module", "quotient",
           "with_policy"]
