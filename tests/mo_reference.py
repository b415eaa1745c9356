"""A reference semantics for two-objective queries on small acyclic MDPs, independent of Storm and of amarlc.

On an MDP whose every path ends in an absorbing state with no reward (a DAG of transient states), the objectives
used here (the probability of reaching "goal", of never leaving "ok", the expected total of a reward) are linear
in the policy's occupation measure. The achievable set of value vectors is therefore a polytope whose vertices
are the values of deterministic memoryless policies (the basic feasible solutions of the occupation-measure LP),
and every point of it is reached by mixing such policies at the start. So enumerating the deterministic policies
of a small MDP (a few hundred) and taking convex combinations of pairs answers, exactly, the two-objective
questions amarlc asks Storm: the best value of one objective under a bound on the other, achievability of two
thresholds, and the vertices of the Pareto front.

`random_mdp(rng)` draws such an MDP; `prism(mdp)` prints it as a PRISM file (labels "goal", "ok", "end"; reward
structures "cost" and "gain" on actions).
"""

from __future__ import annotations

import itertools
import random
from dataclasses import dataclass
from fractions import Fraction

Q = Fraction


@dataclass(frozen=True)
class Action:
    name: str
    cost: Fraction
    gain: Fraction
    successors: tuple[tuple[int, Fraction], ...]  # (state, probability)


@dataclass(frozen=True)
class Mdp:
    transient: int  # states 0 .. transient-1 choose actions; then GOAL and FAIL, absorbing
    actions: tuple[tuple[Action, ...], ...]
    not_ok: frozenset[int]  # transient states where "ok" does not hold

    @property
    def goal(self) -> int:
        return self.transient

    @property
    def fail(self) -> int:
        return self.transient + 1


PROBABILITIES = ((Q(1),), (Q(1, 2), Q(1, 2)), (Q(3, 10), Q(7, 10)), (Q(1, 10), Q(9, 10)), (Q(1, 5), Q(4, 5)))


def random_mdp(rng: random.Random, transient: int | None = None) -> Mdp:
    """Up to 5 transient states in topological order, 1-3 actions each, each action going to one or two later
    states (or the absorbing goal and fail) with a small rational cost and gain."""
    n = transient or rng.randint(2, 5)
    actions = []
    for s in range(n):
        row = []
        for a in range(rng.randint(1, 3) if s else rng.randint(2, 3)):
            probs = rng.choice(PROBABILITIES)
            later = list(range(s + 1, n + 2))
            succ = rng.sample(later, len(probs)) if len(later) >= len(probs) else [later[0]] * len(probs)
            merged: dict[int, Fraction] = {}
            for t, p in zip(succ, probs):
                merged[t] = merged.get(t, Q(0)) + p
            row.append(Action(f"a{s}_{a}", Q(rng.randint(0, 8), 2), Q(rng.randint(0, 4)), tuple(sorted(merged.items()))))
        actions.append(tuple(row))
    not_ok = frozenset(s for s in range(1, n) if rng.random() < 0.3)
    return Mdp(n, tuple(actions), not_ok)


def values(mdp: Mdp, policy: tuple[int, ...]) -> dict[str, Fraction]:
    """Exact values from the initial state 0 of the deterministic memoryless policy choosing policy[s] in s."""
    goal, ok, cost, gain = ({mdp.goal: Q(1), mdp.fail: Q(0)}, {mdp.goal: Q(1), mdp.fail: Q(1)},
                            {mdp.goal: Q(0), mdp.fail: Q(0)}, {mdp.goal: Q(0), mdp.fail: Q(0)})
    for s in reversed(range(mdp.transient)):
        act = mdp.actions[s][policy[s]]
        goal[s] = sum(p * goal[t] for t, p in act.successors)
        ok[s] = Q(0) if s in mdp.not_ok else sum(p * ok[t] for t, p in act.successors)
        cost[s] = act.cost + sum(p * cost[t] for t, p in act.successors)
        gain[s] = act.gain + sum(p * gain[t] for t, p in act.successors)
    return {"goal": goal[0], "ok": ok[0], "cost": cost[0], "gain": gain[0]}


def policies(mdp: Mdp) -> list[tuple[tuple[int, ...], dict[str, Fraction]]]:
    return [(pol, values(mdp, pol)) for pol in itertools.product(*(range(len(row)) for row in mdp.actions))]


def best(mdp: Mdp, objective: str, maximise: bool, bound_on: str, bound: Fraction, at_least: bool) -> Fraction | None:
    """The optimum of `objective` over all (randomised) policies whose `bound_on` value is >= (at_least) or <=
    bound: over the deterministic policies' points and the segments between pairs of them. None if infeasible."""
    pts = [(v[objective], v[bound_on]) for _, v in policies(mdp)]
    sign = 1 if at_least else -1
    found: list[Fraction] = [x for x, y in pts if sign * (y - bound) >= 0]
    for (x1, y1), (x2, y2) in itertools.combinations(pts, 2):
        if sign * (y1 - bound) >= 0 > sign * (y2 - bound) or sign * (y2 - bound) >= 0 > sign * (y1 - bound):
            lam = (bound - y1) / (y2 - y1)  # the mixture meeting the bound exactly
            found.append(x1 + lam * (x2 - x1))
    if not found:
        return None
    return max(found) if maximise else min(found)


def pareto_vertices(mdp: Mdp, first: str, first_max: bool, second: str, second_max: bool) -> list[tuple]:
    """The vertices of the Pareto front of (first, second): the deterministic policies' points on the front's
    convex hull (supported and non-dominated), sorted by the first objective."""
    s1, s2 = (1 if first_max else -1), (1 if second_max else -1)
    pts = sorted({(s1 * v[first], s2 * v[second]) for _, v in policies(mdp)})  # both maximised now
    front = [p for p in pts if not any(q != p and q[0] >= p[0] and q[1] >= p[1] for q in pts)]
    hull: list[tuple] = []  # the upper-right hull of a front sorted by x (so y decreasing)
    for p in front:
        while len(hull) >= 2:
            (x1, y1), (x2, y2) = hull[-2], hull[-1]
            if (x2 - x1) * (p[1] - y1) - (y2 - y1) * (p[0] - x1) >= 0:  # hull[-1] not strictly above the chord
                hull.pop()
            else:
                break
        hull.append(p)
    return sorted((s1 * x, s2 * y) for x, y in hull)


def prism(mdp: Mdp) -> str:
    lines = ["// generated by tests/mo_reference.py", "mdp", "", "module m",
             f"  s : [0..{mdp.fail}] init 0;"]
    for s, row in enumerate(mdp.actions):
        for act in row:
            update = " + ".join(f"{p} : (s'={t})" for t, p in act.successors)
            lines.append(f"  [{act.name}] s={s} -> {update};")
    lines += [f"  [] s={mdp.goal} | s={mdp.fail} -> true;", "endmodule", "",
              f'label "goal" = s={mdp.goal};', f'label "end" = s={mdp.goal} | s={mdp.fail};']
    bad = " | ".join(f"s={s}" for s in sorted(mdp.not_ok))
    lines.append(f'label "ok" = {"!(" + bad + ")" if bad else "true"};')
    for name in ("cost", "gain"):
        lines += ["", f'rewards "{name}"']
        for row in mdp.actions:
            for act in row:
                r = getattr(act, name)
                if r:
                    lines.append(f"  [{act.name}] true : {float(r)};")
        lines.append("endrewards")
    return "\n".join(lines) + "\n"
