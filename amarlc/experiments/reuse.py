"""Partial policy reuse (AMARL-PPR, thesis chapter 5, Algorithm 6): start a run on a corrected mission
from what an earlier run learned, where the two selected policies agree.

Algorithm 6 compares the two safe abstract policies line by line ("R1_roomE_roomF": an agent's move
from one abstract state to another) and, for every line both contain, copies the learned values of
every low-level state-action pair in its two abstract states. The runner's learners have richer
states (docs/runner.md, "Learners": a node, the team's progress and the agent's mask-automaton
state), so amarlc says which entries correspond, exactly (docs/adapt.md, "Which entries are copied"):

- **agents** are matched by name; an agent of one team only is skipped (it starts afresh, or its
  values are dropped); Team-Q's joint tables need the same team;
- **abstract moves**: a move both policies make (by route key) is *kept*; its k-th occurrence in
  one policy is paired with its k-th in the other (breadth first along the automaton, i.e. in the
  order the policy makes them). The stage *before* the move (the mask state that allows it) pairs
  the two source states, the stage *after* it (the state it leads to) the two target states. An
  agent both policies keep where it starts (no moves in either) pairs its two initial stages;
- **low-level states**: a state of the old run corresponds to one of the new run when the agent
  is the same, its node is the same place (`world.node_identity`: the same cell and room, or the
  same location or step along the same route) in the kept move's source (before) or target
  (after), its mask states are the paired stages, and the flags and visit counts of the move's two
  locations agree; the rest of the team's progress may differ (the old run never saw the new
  policy's other rooms). A new entry with several old counterparts gets their mean;
- **actions**: the same action with the same effect (the same successor place and the same
  abstract move begun or completed), allowed by the old masks there and by the new masks here.
  Values of moves the new masks forbid are never copied.

Copies are made before training (the new run's tables start with these rows), so a reuse run
gives the same numbers for the same seed. IQL copies Q, WoLF-PHC Q, the policy and the average
policy (renormalised over the new allowed actions) and the visit counts, Team-Q its joint Q.

What is written into the corresponding entries (`REUSE_AS`, `amarlc train --reuse-as`; docs/adapt.md,
"What is copied into them"): the values themselves (Algorithm 6, the default); each state's value as
the potential of potential-based shaping (which keeps the optimal policies); or the old greedy policy,
followed in those states where it moves the agent, while their values are learned again; or that policy with
a route potential under every state (`route.py`: what each agent alone could get in the runner's model of
its masked moves), the old run's preferences kept, explored nowhere (greedy on those values).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from amarlc.experiments import route
from amarlc.experiments.run import RunError, npz, read_run
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import Tables, allowed_at, mask_arrays, state_keys, width_of
from amarlc.marl.interface import MASK_STRICT, Keys
from amarlc.marl.teamq import joint_mask
from amarlc.marl.world import World, node_identity, strict_reach
from amarlc.output import dumps, write_atomic

LIMIT = 2_000_000  # new rows a transfer may create (each entry of the new run's table it fills is one value)

# What a transfer writes into the entries that correspond (docs/adapt.md, "What is copied into them"):
REUSE_AS = {
    "values": "the old values (Algorithm 6)",
    "potential": "each state's old value as a shaping potential (every allowed action starts at it)",
    "policy": "the old greedy policy, followed where values were copied and it moves (reuse_exploit=1)",
    "policy-route": "the old greedy policy (as for policy) over a route potential in every state (route.py: each "
                    "agent's own value in the runner's model of its masked moves); no state explored",
}
# "policy": how far every other allowed action trails the old greedy one. Only the action taken is
# updated in a copied state (reuse_exploit=1 explores nowhere there), and a value the runner learns
# stays within its bounded rewards over 1 - gamma, far below this, so the greedy choice never changes.
LEAD = 1e9


# --- the policies compared ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stage:
    """One side of a kept move: the abstract state (a location) and the paired mask states there."""

    location: str
    old: int  # the old run's mask state
    new: int  # the new run's
    local: frozenset[str]  # the move's two locations: their flags and visits must agree


@dataclass(frozen=True)
class AgentComparison:
    """One agent's two policies, as Algorithm 6 compares them."""

    agent: str
    old_moves: tuple[str, ...]  # the moves its old policy makes, in order ("" when it was not in the old team)
    new_moves: tuple[str, ...]
    kept: tuple[str, ...]  # the moves both make (each occurrence once)
    stages: tuple[Stage, ...]
    status: str  # "matched" | "new agent" (not in the old team) | "gone" (not in the new team)


def _moves(w: World, i: int) -> list[tuple[str, int, int]]:
    """(route key, mask state before, move index) of every move agent i's strict automaton allows, in order."""
    return [(w.action_names[i][j], q, j) for q, j in strict_reach(w, i)]


def compare(old: World, new: World) -> list[AgentComparison]:
    """Per agent (the new team's, then agents of the old team only), the two policies and their kept moves."""
    for w, which in ((old, "old"), (new, "new")):
        if w.mask_mode != MASK_STRICT:
            raise RunError(f"reuse compares the selected policies' strict masks, and the {which} run has "
                           f"{'no masks' if w.mask_mode == 0 else 'other masks'}: train both with strict masks")
    out = []
    for i, agent in enumerate(new.agents):
        new_moves = _moves(new, i)
        if agent not in old.agents:
            out.append(AgentComparison(agent, (), tuple(m for m, _, _ in new_moves), (), (), "new agent"))
            continue
        io = old.agents.index(agent)
        old_moves = _moves(old, io)
        stages, kept = [], []
        for key in dict.fromkeys(m for m, _, _ in old_moves):
            mine = [(q, j) for m, q, j in old_moves if m == key]
            theirs = [(q, j) for m, q, j in new_moves if m == key]
            for (qo, jo), (qn, jn) in zip(mine, theirs):
                source = old.locations[old.route_source[io, jo]]
                target = old.locations[old.route_target[io, jo]]
                if (new.locations[new.route_source[i, jn]], new.locations[new.route_target[i, jn]]) != (source, target):
                    continue
                kept.append(key)
                local = frozenset((source, target))
                stages.append(Stage(source, qo, qn, local))
                co, cn = int(old.comp_of[io]), int(new.comp_of[i])
                for outcome in (0, 1):
                    ao = int(old.nxt[co, qo, old.col_of[io], jo, outcome])
                    an = int(new.nxt[cn, qn, new.col_of[i], jn, outcome])
                    if ao >= 0 and an >= 0:
                        stages.append(Stage(target, ao, an, local))
        start_old = old.locations[old.node_loc[io, old.start[io]]]
        start_new = new.locations[new.node_loc[i, new.start[i]]]
        if not old_moves and not new_moves and start_old == start_new:  # both policies keep it where it starts
            co, cn = int(old.comp_of[io]), int(new.comp_of[i])
            stages.append(Stage(start_old, int(old.comp_initial[co]), int(new.comp_initial[cn]),
                                frozenset((start_old,))))
        out.append(AgentComparison(agent, tuple(m for m, _, _ in old_moves), tuple(m for m, _, _ in new_moves),
                                   tuple(kept), tuple(dict.fromkeys(stages)), "matched"))
    for io, agent in enumerate(old.agents):
        if agent not in new.agents:
            out.append(AgentComparison(agent, tuple(m for m, _, _ in _moves(old, io)), (), (), (), "gone"))
    return out


# --- the low-level correspondence -------------------------------------------------------------------------


class _Progress:
    """The team's progress digits of one world (docs/runner.md): visit counts and flags, by name."""

    def __init__(self, w: World, keys: Keys):
        where = {}
        for b, f in enumerate(w.flag_names):
            for i in range(w.n_agents):
                nodes = np.flatnonzero((w.node_flags[i, : w.node_count[i]] >> b) & 1)
                if len(nodes):
                    where[f] = w.locations[int(w.node_loc[i, nodes[0]])]
                    break
        self.digits: list[tuple[tuple[str, str], str | None, int, int]] = []  # (name, location, stride, radix)
        for l, need in enumerate(w.need):
            if need > 0:
                self.digits.append((("visits", w.locations[l]), w.locations[l], int(keys.vstride[l]), int(need) + 1))
        for b, f in enumerate(w.flag_names):
            self.digits.append((("flag", f), where.get(f), int(keys.fstride) << b, 2))

    def decode(self, p: int) -> dict[tuple[str, str], int]:
        return {name: (p // stride) % radix for name, _, stride, radix in self.digits}

    def local(self, values: dict[tuple[str, str], int], places: frozenset[str]) -> tuple[int, ...]:
        """The digits at `places`, in this world's terms, from another world's decoded progress (a digit
        that world lacks counts 0; a visit count beyond this world's need is clipped to it)."""
        return tuple(min(values.get(name, 0), radix - 1) for name, loc, _, radix in self.digits if loc in places)

    def completions(self, local: tuple[int, ...], places: frozenset[str]):
        """Every progress value whose digits at `places` are `local` (the others take all their values)."""
        fixed = sum(v * stride for v, (_, _, stride, _) in
                    zip(local, [d for d in self.digits if d[1] in places]))
        free = [(stride, radix) for _, loc, stride, radix in self.digits if loc not in places]
        for combo in itertools.product(*(range(radix) for _, radix in free)):
            yield fixed + sum(v * stride for v, (stride, _) in zip(combo, free))

    def count(self, places: frozenset[str]) -> int:
        return int(np.prod([radix for _, loc, _, radix in self.digits if loc not in places], dtype=object))


class _Side:
    """One run's world, keys and (for the old run) tables, with the per-node look-ups a transfer needs."""

    def __init__(self, w: World, algo: str):
        self.w, self.algo = w, algo
        self.keys = state_keys(w, algo)
        self.progress = _Progress(w, self.keys)
        self.masks = mask_arrays(w)
        self.ids = [{node_identity(w, i, u): u for u in range(int(w.node_count[i]))} for i in range(w.n_agents)]
        self._allowed: dict[tuple[int, int, int], np.ndarray] = {}

    def allowed(self, i: int, u: int, q: int) -> np.ndarray:
        """The actions agent i may take at node u in mask state q (the loop's own rule)."""
        got = self._allowed.get((i, u, q))
        if got is None:
            mstate = self.masks.comp_initial.copy()
            mstate[self.masks.comp_of[i]] = q
            got = allowed_at(self.w, self.masks, i, u, mstate)
            self._allowed[(i, u, q)] = got
        return got

    def effect(self, i: int, u: int, k: int) -> tuple | None:
        """What action k does at node u: the place it leads to and the abstract moves it begins and ends."""
        w = self.w
        v = int(w.succ[i, u, k])
        if v < 0:
            return None
        name = w.action_names[i]
        return (node_identity(w, i, v), name[w.commit[i, u, k]] if w.commit[i, u, k] else None,
                name[w.arrive[i, u, k]] if w.arrive[i, u, k] else None)


@dataclass(frozen=True)
class _Part:
    """One agent's part of a state key: its node, whether it can still act (Team-Q), its mask state."""

    agent: int
    node: int
    active: bool
    mask: int


def _decode(side: _Side, key: int) -> tuple[int, list[_Part]]:
    k = side.keys
    n = side.w.n_agents
    if side.algo != "teamq":
        i = key % n
        key //= n
        mask = key % k.M
        key //= k.M
        return key % k.P, [_Part(i, key // k.P, True, mask)]
    parts = []
    for i in reversed(range(n)):
        mask = key % k.M
        key //= k.M
        digit = key % (2 * k.N)
        key //= 2 * k.N
        parts.append(_Part(i, digit % k.N, digit < k.N, mask))
    return key, parts[::-1]


def _encode(side: _Side, prog: int, parts: list[_Part]) -> int:
    k = side.keys
    n = side.w.n_agents
    if side.algo != "teamq":
        (p,) = parts
        return ((p.node * k.P + prog) * k.M + p.mask) * n + p.agent
    key = prog
    for p in parts:
        key = (key * (2 * k.N) + (p.node if p.active else p.node + k.N)) * k.M + p.mask
    return key


@dataclass(frozen=True)
class AgentReuse:
    """What a transfer copied for one agent (Team-Q: the team, under the name "team")."""

    agent: str
    kept: tuple[str, ...]
    rows: int  # new rows created with copied values
    entries: int  # new (state, action) entries filled
    old_entries: int  # distinct old entries read
    old_table: int  # the old table's learned entries (rows x allowed actions) of this agent
    note: str = ""

    @property
    def fraction(self) -> float:
        return self.old_entries / self.old_table if self.old_table else 0.0

    def document(self) -> dict:
        return {"agent": self.agent, "abstract_moves_kept": list(self.kept), "rows_created": self.rows,
                "entries_copied": self.entries, "old_entries_reused": self.old_entries,
                "old_table_entries": self.old_table, "fraction_of_old_table": round(self.fraction, 6),
                **({"note": self.note} if self.note else {})}


def transfer(old: World, tables: Tables, new: World, algo: str, limit: int = LIMIT, reuse_as: str = "values",
             config: TrainConfig | None = None) -> tuple[Tables, list[AgentReuse]]:
    """A new run's starting tables: the entries of `tables` (learned on `old`) that correspond to entries of
    `new` (module docstring), copied as `reuse_as` says (REUSE_AS; "policy-route" reads the new run's rewards
    and discount from `config`, the defaults when None); and what was copied, per agent."""
    if reuse_as not in REUSE_AS:
        raise RunError(f"unknown --reuse-as {reuse_as!r} (choose {', '.join(REUSE_AS)})")
    if reuse_as == "policy-route":
        route.check(new, algo)
    if tables.algo != algo:
        raise RunError(f"the old run trained {tables.algo}, this one {algo}: reuse copies one learner's tables "
                       "into the same learner")
    t = _Transfer(old, new, algo)
    t.group(tables)
    rows = sum(t.nw.progress.count(t.group_places[g]) for g in t.groups)
    if rows > limit:
        raise RunError(f"reuse would create {rows:,} rows (more than {limit:,}): the new mission's progress "
                       "space is too large to fill every combination; train it from scratch")
    out = Tables(algo, width_of(new, algo))
    while out.Q.shape[0] < rows + 1:
        out.grow()
    if reuse_as != "policy-route":
        return out, t.fill(tables, out, reuse_as)
    report = t.fill(tables, out, "policy")
    added = route.add_potential(out, new, config or TrainConfig())
    return out, [replace(r, note="; ".join(x for x in (r.note, f"route potential: {added[r.agent]['rows_added']:,} "
                                                     f"rows added, {added[r.agent]['potential_at_start']:g} at "
                                                     "the start") if x)) if r.agent in added else r
                 for r in report]


class _Transfer:
    """One transfer's correspondence (module docstring): the paired stages, and the old rows grouped by the new
    state they speak for."""

    def __init__(self, old: World, new: World, algo: str):
        self.old, self.new, self.algo = old, new, algo
        self.comparison = compare(old, new)
        self.o, self.nw = _Side(old, algo), _Side(new, algo)
        # (new agent, location, new mask state) -> (old mask states, local places)
        self.classes: dict[tuple[int, str, int], tuple[set[int], set[str]]] = {}
        for c in self.comparison:
            if c.status != "matched":
                continue
            i = new.agents.index(c.agent)
            for s in c.stages:
                olds, places = self.classes.setdefault((i, s.location, s.new), (set(), set()))
                olds.add(s.old)
                places |= s.local
        self.old_of_new = {a: old.agents.index(a) for a in new.agents if a in old.agents}
        self.same_team = sorted(old.agents) == sorted(new.agents)
        self.groups: dict[tuple, list[tuple[int, np.ndarray]]] = {}
        self.group_places: dict[tuple, frozenset[str]] = {}
        self.learned: dict[str, int] = {}
        self.used_old: dict[str, set[tuple[int, int]]] = {}

    def candidates(self, part: _Part) -> list[tuple[_Part, frozenset[str]]]:
        """The new parts an old part corresponds to, with their local places."""
        old, new = self.old, self.new
        name = old.agents[part.agent]
        if name not in new.agents:
            return []
        i = new.agents.index(name)
        place = node_identity(old, part.agent, part.node)
        u = self.nw.ids[i].get(place)
        if u is None:
            return []
        loc = new.locations[int(new.node_loc[i, u])]
        out = []
        for (ci, cl, cq), (olds, places) in self.classes.items():
            if ci == i and cl == loc and part.mask in olds:
                out.append((_Part(i, u, part.active, cq), frozenset(places)))
        return out

    def action_map(self, op: _Part, np_: _Part) -> np.ndarray:
        """Per new action: the old action with the same effect, allowed on both sides (-1: none)."""
        o, nw = self.o, self.nw
        ko, kn = self.old.n_actions, self.new.n_actions
        result = np.full(kn, -1, np.int64)
        if not np_.active:  # an agent that can no longer act only stays
            if op.active:
                return result
            result[0] = 0
            return result
        a_old = o.allowed(op.agent, op.node, op.mask)
        a_new = nw.allowed(np_.agent, np_.node, np_.mask)
        effects = {o.effect(op.agent, op.node, k): k for k in range(ko) if a_old[k]}
        effects.pop(None, None)
        for k in range(kn):
            if a_new[k]:
                result[k] = effects.get(nw.effect(np_.agent, np_.node, k), -1)
        return result

    def group(self, tables: Tables) -> None:
        """Group the old rows by the new state they speak for (its local progress digits left open)."""
        old, new, algo, o = self.old, self.new, self.algo, self.o
        o_arrays = tables.arrays()
        for key, row in zip(o_arrays["state_key"].tolist(), o_arrays["row"].tolist()):
            prog, parts = _decode(o, key)
            owner = "team" if algo == "teamq" else old.agents[parts[0].agent]
            self.learned[owner] = self.learned.get(owner, 0) + int(_allowed_row(o, parts, algo).sum())
            if algo == "teamq" and not self.same_team:
                continue
            options = [self.candidates(p) for p in parts]
            if not all(options):
                continue
            values = o.progress.decode(prog)
            for combo in itertools.product(*options):
                new_parts = sorted((np_ for np_, _ in combo), key=lambda p: p.agent)
                places = frozenset().union(*(pl for _, pl in combo))
                maps = [self.action_map(op, np_) for op, (np_, _) in zip(parts, combo)]
                if algo == "teamq":
                    order = [next(m for (np_, _), m in zip(combo, maps) if np_.agent == i) for i in range(new.n_agents)]
                    amap = _joint_map(order, old, new, self.old_of_new)
                else:
                    amap = maps[0]
                if not (amap >= 0).any():
                    continue
                gk = (tuple(new_parts), self.nw.progress.local(values, places))
                self.groups.setdefault(gk, []).append((row, amap))
                self.group_places[gk] = places

    def fill(self, tables: Tables, out: Tables, reuse_as: str = "values") -> list[AgentReuse]:
        """One new row per completion of each group's progress, its values the mean of the group's rows (or
        what `reuse_as` makes of them: `_as_potential`, `_as_policy`); what was copied, per agent."""
        algo, new, nw = self.algo, self.new, self.nw
        report: dict[str, dict] = {a: {"rows": 0, "entries": 0} for a in (new.agents if algo != "teamq" else ["team"])}
        for gk, members in self.groups.items():
            parts, local = gk
            places = self.group_places[gk]
            width = out.Q.shape[1]
            total = np.zeros(width)
            hits = np.zeros(width)
            pi = np.zeros(width)
            avg = np.zeros(width)
            count = 0.0
            for row, amap in members:
                there = np.flatnonzero(amap >= 0)
                total[there] += tables.Q[row, amap[there]]
                hits[there] += 1
                if algo == "wolf":
                    pi[there] += tables.pi[row, amap[there]]
                    avg[there] += tables.avg[row, amap[there]]
                    count += float(tables.count[row])
                owner = "team" if algo == "teamq" else new.agents[parts[0].agent]
                self.used_old.setdefault(owner, set()).update((row, int(a)) for a in amap[there])
            copied = hits > 0
            allowed_new = _allowed_row(nw, list(parts), algo)
            values = np.zeros(width)
            values[copied] = total[copied] / hits[copied]
            if algo == "wolf":
                pi, avg = _distribution(pi, hits, allowed_new), _distribution(avg, hits, allowed_new)
                count /= len(members)
            if reuse_as == "potential":
                values, pi, avg, count = _as_potential(values, copied, allowed_new)
            elif reuse_as == "policy" and _best(values, copied) != 0:  # where the old policy waited: _as_policy
                values, pi, avg = _as_policy(values, copied, allowed_new)
            for prog in nw.progress.completions(local, places):
                key = _encode(nw, prog, list(parts))
                assert key not in out.keys, "two groups of old rows for one new state"
                r = int(out.used[0])
                out.used[0] += 1
                out.keys[key] = r
                out.Q[r] = values
                if algo == "wolf":
                    out.pi[r], out.avg[r], out.count[r] = pi, avg, count
                owner = "team" if algo == "teamq" else new.agents[parts[0].agent]
                report[owner]["rows"] += 1
                report[owner]["entries"] += int(copied.sum())
        out.copied = int(out.used[0])
        return self.reports(report)

    def reports(self, report: dict[str, dict]) -> list[AgentReuse]:
        learned, used_old = self.learned, self.used_old
        result = []
        for c in self.comparison:
            if self.algo == "teamq":
                continue
            if c.status == "gone":
                result.append(AgentReuse(c.agent, (), 0, 0, 0, learned.get(c.agent, 0), "not in the new team: dropped"))
                continue
            r = report[c.agent]
            note = "not in the old team: learns from scratch" if c.status == "new agent" else ""
            result.append(AgentReuse(c.agent, c.kept, r["rows"], r["entries"], len(used_old.get(c.agent, ())),
                                     learned.get(c.agent, 0), note))
        if self.algo == "teamq":
            kept = tuple(f"{c.agent}: {m}" for c in self.comparison for m in c.kept)
            result.append(AgentReuse("team", kept, report["team"]["rows"], report["team"]["entries"],
                                     len(used_old.get("team", ())), learned.get("team", 0),
                                     "" if self.same_team else "the teams differ: Team-Q's joint tables cannot be "
                                                              "matched, nothing copied"))
        return result


def _joint_map(per_new: list[np.ndarray], old: World, new: World, old_of_new: dict[str, int]) -> np.ndarray:
    """Team-Q: per new joint action (sum a_i K^i), the old joint action whose parts correspond (-1: none)."""
    kn, ko = new.n_actions, old.n_actions
    out = np.full(kn ** new.n_agents, -1, np.int64)
    for j in range(len(out)):
        a, jj, ok = 0, j, True
        parts = []
        for i in range(new.n_agents):
            parts.append(jj % kn)
            jj //= kn
        for i in range(new.n_agents):
            mine = per_new[i][parts[i]]
            if mine < 0:
                ok = False
                break
            a += int(mine) * ko ** old_of_new[new.agents[i]]
        if ok:
            out[j] = a
    return out


def _allowed_row(side: _Side, parts: list[_Part], algo: str) -> np.ndarray:
    """The allowed actions of a new state (Team-Q: joint actions), as the loop computes them."""
    if algo != "teamq":
        (p,) = parts
        return side.allowed(p.agent, p.node, p.mask).astype(bool)
    per = np.zeros((len(parts), side.w.n_actions), np.int8)
    for p in parts:
        if p.active:
            per[p.agent] = side.allowed(p.agent, p.node, p.mask)
        else:
            per[p.agent, 0] = 1
    return joint_mask(per, side.w.n_actions).astype(bool)


def _as_potential(values: np.ndarray, copied: np.ndarray, allowed: np.ndarray):
    """Potential-based shaping from the old values (Ng, Harada and Russell 1999): a reward
    F(s, s') = gamma * phi(s') - phi(s) added to every step keeps the optimal policies, since along an episode
    the F terms telescope to -phi(start) (phi is 0 where an episode ends and in every state no value was copied
    into). Here phi(s) is the old value of s, max over its copied entries, and the shaping is made as its
    equivalent initialisation (Wiewiora 2003): Q-learning with F from Q = 0 and Q-learning without F from
    Q(s, .) = phi(s) take the same actions and their values differ by phi(s) throughout. So every allowed action
    of s starts at phi(s), none preferred: the old run's action preferences are not copied, only how good its
    states were. WoLF-PHC's policies start uniform, as in a state never met (its rule looks at Q through its
    greedy action and Q-weighted sums over pi, both shifted alike by phi(s))."""
    phi = values[copied].max()
    q = np.where(allowed, phi, 0.0)
    uniform = np.where(allowed, 1.0 / allowed.sum(), 0.0)
    return q, uniform, uniform.copy(), 0.0


def _best(values: np.ndarray, there: np.ndarray) -> int:
    """The first best of `values` among the entries `there` (an index array or a mask)."""
    idx = np.flatnonzero(there) if there.dtype == bool else there
    return int(idx[np.argmax(values[idx])])


def _as_policy(values: np.ndarray, copied: np.ndarray, allowed: np.ndarray):
    """The old greedy policy (the first best copied entry) keeps its value; every other allowed action trails it
    by LEAD, so that with reuse_exploit=1 (no exploring where values were copied) the agent follows the old
    greedy action there while its value is learned again (the thesis: "no further exploration is required within
    these rooms as the optimal policy was found"). WoLF-PHC's policies are that action.

    Only where that action moves the agent (not action 0, staying): the old run's waiting was for its own team
    (its episodes ended once four flags were in), and a copied state speaks for every value of the progress
    elsewhere, its values the mean of old states that waited for different things; followed there, the old
    greedy choice can hold an agent for good (on the changed grid, seed 8: r2 on E's flag cell). Where the old
    policy stayed, the values are copied as they are."""
    best = _best(values, copied)
    q = np.where(allowed, values - LEAD, 0.0)
    q[best] = values[best]
    onehot = np.zeros(len(values))
    onehot[best] = 1.0
    return q, onehot, onehot.copy()


def _distribution(mass: np.ndarray, hits: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """WoLF-PHC's policy over a new state's allowed actions: the copied probabilities (means), the mass left
    shared equally by the allowed actions with no counterpart (or, if every allowed action has one, the copied
    probabilities renormalised)."""
    p = np.zeros(len(mass))
    copied = (hits > 0) & allowed
    p[copied] = mass[copied] / hits[copied]
    rest = allowed & ~copied
    left = max(0.0, 1.0 - p.sum())
    if rest.any():
        p[rest] = left / rest.sum()
    elif p.sum() > 0:
        p /= p.sum()
    else:
        p[allowed] = 1.0 / allowed.sum()
    return p


# --- runs ----------------------------------------------------------------------------------------------------


def old_tables(folder: Path, seed: int) -> tuple[dict, World, Tables]:
    """An earlier run's run.json, world and one seed's final tables."""
    run, w = read_run(folder)
    path = folder / "tables" / f"seed-{seed}.npz"
    if not path.exists():
        have = ", ".join(str(s) for s in run["seeds"])
        raise RunError(f"'{folder}' has no finished seed {seed} to reuse (its seeds: {have}); a reuse run's seed "
                       "K starts from the old run's seed K")
    with np.load(path, allow_pickle=False) as z:
        return run, w, Tables.from_arrays(run["algorithm"], z)


def plan(old_folder: Path, new: World, algo: str, seeds: list[int], reuse_as: str = "values",
         config: TrainConfig | None = None) -> tuple[dict, dict[int, Tables]]:
    """reuse.json's document and each seed's starting tables, for a new run on `new` (with its masks, trained
    with `config`), the corresponding entries written as `reuse_as` says (REUSE_AS)."""
    old_run, old_world, _ = old_tables(old_folder, seeds[0])
    comparison = compare(old_world, new)
    per_seed: dict[int, Tables] = {}
    copied: dict[str, list[dict]] = {}
    for seed in seeds:
        _, _, tables = old_tables(old_folder, seed)
        per_seed[seed], report = transfer(old_world, tables, new, algo, reuse_as=reuse_as, config=config)
        copied[str(seed)] = [r.document() for r in report]
    doc = {
        "format": "amarlc-reuse/1",
        "old_run": str(old_folder),
        "old_mission": old_run["mission"],
        "algorithm": algo,
        "reuse_as": reuse_as,
        "agents": [{"agent": c.agent, "status": c.status, "old_policy": list(c.old_moves),
                    "new_policy": list(c.new_moves), "abstract_moves_kept": list(c.kept),
                    "stages": [{"location": s.location, "old_mask_state": s.old, "new_mask_state": s.new}
                               for s in c.stages]} for c in comparison],
        "seeds": copied,
        "rule": "per agent (by name) and kept move (in both selected policies, k-th occurrence with k-th): "
                "states of the move's source in the stage before it and of its target in the stage after it, "
                "at the same node, with the same flags and visits at the move's two locations; actions with "
                "the same effect, allowed by both masks; several old entries for one new entry: their mean; "
                f"written as {REUSE_AS[reuse_as]}",
    }
    return doc, per_seed


def write_plan(folder: Path, doc: dict, per_seed: dict[int, Tables]) -> None:
    """Write `plan`'s result into a run folder made by `run.start`: reuse/seed-K.npz (read by
    `run.initial_tables`) and reuse.json."""
    for seed, tables in per_seed.items():
        write_atomic(folder / "reuse" / f"seed-{seed}.npz", npz(tables.arrays()))
    write_atomic(folder / "reuse.json", dumps(doc))


def prepare_run(folder: Path, old_folder: Path, new: World, algo: str, seeds: list[int]) -> dict:
    """Write a new run's starting tables (reuse/seed-K.npz) and reuse.json (`plan`, then `write_plan`); a
    caller that must write nothing when the old run cannot be reused calls `plan` before `run.start`."""
    doc, per_seed = plan(old_folder, new, algo, seeds)
    write_plan(folder, doc, per_seed)
    return doc


def summary_text(doc: dict) -> str:
    """What reuse.json says, for people: the policies compared, then what each seed copied."""
    how = doc.get("reuse_as", "values")
    lines = [f"partial policy reuse from {doc['old_run']} ({doc['old_mission']['name']}, {doc['algorithm']}"
             + ("" if how == "values" else f"; copied as {REUSE_AS[how]}") + "):"]
    for a in doc["agents"]:
        if a["status"] == "new agent":
            lines.append(f"  {a['agent']}: not in the old team; learns from scratch")
            continue
        if a["status"] == "gone":
            lines.append(f"  {a['agent']}: not in the new team; its values are dropped")
            continue
        kept = ", ".join(a["abstract_moves_kept"]) or "none"
        lines.append(f"  {a['agent']}: old policy {' -> '.join(a['old_policy']) or '(stays)'}; new policy "
                     f"{' -> '.join(a['new_policy']) or '(stays)'}; kept: {kept}")
    for seed, reports in doc["seeds"].items():
        parts = []
        for r in reports:
            parts.append(f"{r['agent']} {r['entries_copied']:,} entries in {r['rows_created']:,} rows "
                         f"({100 * r['fraction_of_old_table']:.0f} % of its old table)"
                         + (f" [{r['note']}]" if r.get("note") else ""))
        lines.append(f"  seed {seed}: " + "; ".join(parts))
    return "\n".join(lines)


def stages_text(doc: dict) -> str:
    """Which mask states are paired at which locations (the states whose values are copied), per agent."""
    lines = ["paired stages (location: old mask state -> new mask state):"]
    for a in doc["agents"]:
        if a["stages"]:
            lines.append(f"  {a['agent']}: " + ", ".join(f"{s['location']}: {s['old_mask_state']} -> "
                                                         f"{s['new_mask_state']}" for s in a["stages"]))
    return "\n".join(lines)
