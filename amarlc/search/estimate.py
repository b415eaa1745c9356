"""How large the whole model is, before Storm builds it: a bound from the variables' ranges, and an exact
count of the reachable states and choices (a breadth-first walk of the model's own semantics, without
storing transitions), stopped at a limit.

The count follows the encoding's state exactly: every agent's location (interchangeable agents as
the multiset the compact encoding keeps), that encoding's counters (the thesis layout counts every
location up to N), flags, visit bits, `finished` and `stopped`. It is a few times faster than Storm's
build and needs 24 bytes per state, so a model that would not fit is refused before it is built.

A domain with damage (a stochastic model) is counted without its damage (`relaxed_size`): every state of the
stochastic model is a state of the model without damage with some agents marked damaged (a damaged agent
arrives as an undamaged one would, and only stops moving), and every state of the model without damage is
reached with every move succeeding; so the count n without damage gives n <= states <= n x 2^d, d the agents a
route can damage (interchangeable agents merged as the encoding merges them count the same or fewer).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from amarlc.diagnostics import UnsupportedError
from amarlc.encode.layout import EncodedModel
from amarlc.front.domain import reachable
from amarlc.search import space
from amarlc.search.problem import KEY_BITS, Problem, bits_for
from amarlc.search.space import Full


@dataclass(frozen=True)
class Size:
    """The whole model's size: `bound` always (an upper bound from the variables' ranges); `states` and
    `choices` when counted (None when the count stopped at `more_than` or was not made)."""

    bound: int
    states: int | None = None
    choices: int | None = None
    more_than: int | None = None
    seconds: float = 0.0
    at_least: int | None = None  # a stochastic model counted without damage: at least this many (and `bound`)
    without_damage: bool = False  # the count is of the model without damage (a stochastic model's estimate)

    @property
    def best(self) -> int:
        """The best estimate of the reachable states: the count, else at least what was counted, else the bound
        (a stochastic model counted without damage: the bound that count gives)."""
        if self.states is not None:
            return self.states
        return self.more_than if self.more_than is not None else self.bound

    def text(self) -> str:
        if self.states is not None:
            return f"{self.states:,} states"
        how = ", counted without damage" if self.without_damage else ""
        if self.more_than is not None:
            return f"more than {self.more_than:,} states (at most {_big(self.bound)}{how})"
        if self.at_least is not None:
            return f"{self.at_least:,} to {_big(self.bound)} states{how}"
        return f"at most {_big(self.bound)} states" + (f" ({how[2:]})" if how else "")

    def document(self) -> dict:
        out: dict = {"bound": self.bound}
        if self.states is not None:
            out.update(states=self.states, choices=self.choices)
        if self.more_than is not None:
            out["more_than"] = self.more_than
        if self.at_least is not None:
            out["at_least"] = self.at_least
        if self.without_damage:
            out["counted"] = "without damage"
        return out


def _big(n: int) -> str:
    return f"{n:,}" if n < 10**12 else f"{n:.2e}"


def static_bound(encoded: EncodedModel, mission) -> int:
    """The product of the variables' ranges, interchangeable agents counted as multisets, over the
    locations an agent can reach (a counter of a location nobody reaches stays 0)."""
    d = mission.domain
    reach: set[str] = set()
    total = 1
    statuses = len(encoded.status_codes)
    for g in encoded.groups:
        agents = [next(a for a in d.agents if a.name == name) for name in g.agents]
        t = d.type_of(agents[0])
        moves = d.movement(t)  # plain adjacency: networkx takes longer to import than this takes
        where: set[str] = set()
        for a in agents:
            where |= reachable(moves, a.start)
        reach |= where
        codes = len(where) * statuses
        total *= math.comb(codes + len(agents) - 1, len(agents))
    for loc, counter in encoded.counters.items():
        if loc in reach:
            total *= counter.high + 1
    total *= 2 ** sum(1 for loc in d.flag_locations if loc in reach)
    total *= 2 ** sum(1 for v in encoded.ir.variables if v.name.startswith("visited_"))
    return total * (3 if d.agents_may_stop else 2)  # running, finished, stopped copies


def full_space(problem: Problem, encoded: EncodedModel) -> tuple[Full, int]:
    """The whole model's layout for the count, and its initial key; UnsupportedError when a state does not fit
    one key."""
    sp = problem.space
    A = len(problem.agents)
    L = len(problem.locations)
    index = {a: i for i, a in enumerate(problem.agents)}
    counters = list(encoded.counters.items())
    enc_index = {loc: i for i, (loc, _) in enumerate(counters)}
    widths = [bits_for(L - 1)] * A + [bits_for(c.high) for _, c in counters]
    widths += [1] * len(problem.flags) + [1] * len(problem.bits) + [1]
    may_stop = problem.mission.domain.agents_may_stop
    if may_stop:
        widths.append(1)
    if sum(widths) > KEY_BITS:
        raise UnsupportedError(f"a state of the whole model needs {sum(widths)} bits")
    members: list[int] = []
    ptr = [0]
    group_of = [0] * A
    for g, group in enumerate(encoded.groups):
        for name in group.agents:
            members.append(index[name])
            group_of[index[name]] = g
        ptr.append(len(members))
    off_cnt = A
    off_flag = off_cnt + len(counters)
    off_bit = off_flag + len(problem.flags)
    off_fin = off_bit + len(problem.bits)
    full = Full(
        shifts=np.cumsum([0] + widths[:-1]).astype(np.uint64),
        masks=np.array([(1 << w) - 1 for w in widths], np.uint64),
        member_ptr=np.array(ptr, np.int64), members=np.array(members, np.int64),
        group_of=np.array(group_of, np.int64),
        off_cnt=off_cnt, off_flag=off_flag, off_bit=off_bit, off_fin=off_fin,
        off_stop=off_fin + 1 if may_stop else -1,
        counter_of=np.array([enc_index.get(loc, -1) for loc in problem.locations], np.int64),
        counter_high=np.array([c.high for _, c in counters], np.int64),
        counter_capped=np.array([1 if c.capped else 0 for _, c in counters], np.int64),
        reads=np.array([enc_index[loc] for loc in problem.counters], np.int64),
    )
    start = [int(x) for x in sp.starts]
    for g in range(len(encoded.groups)):
        ids = members[ptr[g]:ptr[g + 1]]
        for i, v in zip(ids, sorted(start[i] for i in ids)):
            start[i] = v
    key = sum(v << int(s) for v, s in zip(start, full.shifts))
    return full, key


def count(problem: Problem, encoded: EncodedModel, limit: int, bound: int) -> Size:
    """The whole model's reachable states and choices, counted up to `limit`."""
    full, key = full_space(problem, encoded)
    start = time.perf_counter()
    from amarlc.search import kernel  # numba: loaded only when a count runs

    status, states, choices = kernel.count_full(problem.space, full, np.uint64(key), limit)
    seconds = time.perf_counter() - start
    if status == space.BUDGET:
        return Size(bound, more_than=int(states), seconds=seconds)
    return Size(bound, int(states), int(choices), seconds=seconds)


def without_damage(mission):
    """The mission over its domain with every damage probability 0 (types' multipliers 0, overrides dropped)."""
    d = mission.domain
    types = tuple(dataclasses.replace(t, factors={**t.factors, "damage": Fraction(0)}) for t in d.agent_types)
    routes = tuple(dataclasses.replace(r, overrides=tuple((name, {k: v for k, v in o.items() if k != "damage"})
                                                          for name, o in r.overrides)) for r in d.routes)
    return dataclasses.replace(mission, domain=dataclasses.replace(d, agent_types=types, routes=routes))


def damageable(mission) -> int:
    """How many agents a route they can reach can damage."""
    d = mission.domain
    out = 0
    for a in d.agents:
        t = d.type_of(a)
        where = reachable(d.movement(t), a.start)
        if any(d.attributes_for(r, t).damage > 0 and r.source in where for r in d.usable_routes(t)):
            out += 1
    return out


def relaxed_size(mission, encoding: str, limit: int, bound: int) -> Size | None:
    """A stochastic model's size from the count of the same model without damage (the module docstring): at
    least that count and at most 2^d times it; `more_than` when that count alone passes `limit`. None: the
    domain has no damage, or the model without damage is out of the count's reach."""
    from amarlc.encode.mdp import encode
    from amarlc.search.problem import build_problem

    if mission.domain is None or not mission.domain.has_damage:
        return None
    relaxed = without_damage(mission)
    try:
        encoded = encode(relaxed, encoding)
        problem = build_problem(relaxed, encoded)
        counted = count(problem, encoded, limit, bound)
    except UnsupportedError:
        return None
    if counted.states is None:
        return Size(bound, more_than=counted.more_than, seconds=counted.seconds, without_damage=True)
    upper = min(bound, counted.states * 2 ** damageable(mission))
    d = mission.domain
    sure = any(d.attributes_for(r, t).damage >= 1 for t in d.agent_types for r in d.usable_routes(t))
    # a route that always damages: the undamaged arrival is never reached, so the count is no lower bound
    return Size(upper, seconds=counted.seconds, at_least=None if sure else counted.states, without_damage=True)


__all__ = ["Size", "count", "full_space", "relaxed_size", "static_bound"]
