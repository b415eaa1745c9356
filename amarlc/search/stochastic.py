"""Heuristic search for missions that can fail (routes with damage): improved LAO* with two bounds per state.

The model searched is the generated model itself, state by state (amarlc.search.explicit): agents interleave,
damage is an outcome, every policy of Storm's model is a policy here. Only the states that the current best
partial policy reaches are expanded (Hansen and Zilberstein's improved LAO*: the whole fringe of the best
solution graph at once, then backups in depth-first post-order), and every explored state keeps a lower and
an upper bound of its optimal value:

* `Pmax [F T]`: the upper bound of a state not yet expanded is exp(-h), h the least total of -log(1 - d) over the
  moves into a location where T lets no agent end (a damaged agent there never leaves: T never holds), in the
  deterministic relaxation (amarlc.search.engine.heuristic_table: least entries per visit still needed); 0 where a
  damaged agent already stands in such a place. Admissible: damage only stops an agent, so a damaged state is
  worth no more than its undamaged twin, and a damage that makes T impossible must be avoided. Its lower bound
  is 0. Best first by the upper bound.
* `Rmin [F T]`: the lower bound of a state not yet expanded is the least cost to T in the deterministic
  relaxation (every path that reaches T is a run of the relaxation; the A* heuristic table); when T is the
  mission being over (a damaged team ends early), amarlc.search.damage.Stochastic.over_bounds; its upper bound is
  infinite. Best first by the lower bound. A state from which T is missed with positive probability under every
  policy is infinite (Storm's reading). A search that stops before a policy of finite upper bound is closed
  returns the lower bound's greedy policy closed to the end (`_completed`), with its exact value; a least cost asked
  for whose search did not converge also tries the damage-free plans replanned after each damage (`replanned`).
* `Rmax [F T]` (kind "rmax"): the upper bound of a state not yet expanded is what can still be collected (for every
  location, its visits left under its cap times the most a move into it pays, plus each flag not yet collected
  times the chance that some undamaged agent still enters its location: amarlc.search.damage.Stochastic.most);
  its lower bound 0 (rewards are non-negative). Searched only where every run is finite (every move uses a visit
  of a capped location: the explored graph is acyclic, so there is no end component and every policy reaches T,
  the mission being over, surely). Best first by the upper bound; the policy returned is the greedy one for the
  lower bound, closed (`_rmax_policy`), whose value is at least the interval's lower end.
  For another T (the mission complete) the upper bound is infinite until a state is expanded: a state over without
  T is infinite (Storm: some policy misses T), and the value is proven infinite once the lower bound of the initial
  state is.

For a probability, and for a greatest expected reward until the mission is over (its upper bound finite:
`_rmax_trials`), after LAO*'s first LAO_FIRST expansions, deterministic trials (`_trials`, bounded RTDP) take over on
the same graph: the upper bound is flat over the safe moves, so LAO*'s greedy graph is the whole plateau, while a
trial goes down it to the target, ties broken by the objective's `guide` (for a probability, the relaxation's moves
to go, then the least visited places; a reward has none) and then by the lower bound; LAO* goes on from there if
they stop. (Rmax on infiltration with damage: LAO* alone closed in 10,558 expansions and 14.5 s, the trials in
15,517 and 3-5 s: LAO*'s time goes to the backups of its whole greedy graph after each round.)

An objective may carry a sharper, dearer bound of the same kind (`Objective.refine`: over_bound's flows on teams
too large for them in every state). A search that stops open, out of its budget, takes it for the states of its
greedy graph, backs them up and goes on with the new greedy graph until every state in it has it or REFINE_STATES
have taken it (`_refined`: a count, not seconds, so that the answer does not depend on the machine's load). The
lower end of a least cost rises without an expansion (the patrol 12 x 6 with the flows kept from its states: from
35.27 to 43.66 over 1,680 states in 1.4 s). Taken lazily instead, for each tip about to be expanded, it cost more
than it saved on the patrols: most tips rise and leave the greedy graph, and LAO* took 3-7 times the rounds
(docs/encoding.md).

Bellman backups keep both bounds sound (the operator is monotone), so the optimum is in [lower, upper] of the
initial state at every moment. The search stops when the interval is within `precision` (relative); out of
its budget, it answers only if the interval decides the requirement's bound. The policy it returns is
deterministic and closed (every state it reaches is expanded); Storm builds the chain it induces
(amarlc.search.recheck) and that value is the one reported.
End components (cycles a policy can stay in) can keep an upper bound of a probability from coming down; the
search then reports the interval it has, and decides a verdict only if that interval does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable

from amarlc.diagnostics import InternalError
from amarlc.search.explicit import Explicit, State

INF = math.inf
BYTES_PER_EXPANDED = 2400  # an expanded state, its choices and the states they reach (measured on map A)
MAX_EXPANSIONS = 100_000  # about a minute of this Python search: beyond, Storm is asked (within the limits)
CLOSING = 20_000  # expansions allowed to close a policy greedily (`completed`)
OPEN_BUDGET = 20_000  # a least cost asked for (no verdict): the found policy's value and the interval after this many
RMAX_BUDGET = 5_000  # a greatest expected reward by LAO* alone: answered when its interval closes (or decides) within
# this many; with the trials (`rmax_budget`), the whole budget, as a probability


@dataclass(frozen=True)
class Objective:
    """What one search optimises: the greatest probability of reaching `target`, or the least expected
    `structure` until it."""

    kind: str  # "prob" (max), "cost" (min) or "rmax" (the greatest expected `structure`)
    target: Callable[[State], bool]
    heuristic: Callable[[State], float]  # prob, rmax: an upper bound; cost: a lower bound
    structure: str = ""
    reward: Callable[[int, State, tuple], float] | None = None  # instead of `structure`: (action, state, outcomes)
    guide: Callable[[State], float] | None = None  # an estimate of the moves to the target: orders choices whose
    # bounds tie in the search's trials (`_trials`); not a bound, so it never changes a value
    refine: Callable[[State], float] | None = None  # a sharper admissible bound of the same kind as `heuristic`,
    # dearer: taken only when the search stops open (`_refined`)

    def sharper(self, v: float, than: float) -> bool:
        """Whether the bound v is sharper than `than`: above it for a cost's lower bound, below it for an upper
        bound (a probability, a greatest reward)."""
        return v > than if self.kind == "cost" else v < than

    def bound(self, s: State) -> float:
        """The sharpest admissible bound of s this objective has (the heuristic, or refine's where sharper)."""
        h = self.heuristic(s)
        if self.refine is None:
            return h
        v = self.refine(s)
        return v if self.sharper(v, h) else h


@dataclass(frozen=True)
class Solved:
    """The initial state's proven interval, the policy (state -> action index) and the explored states."""

    lower: float
    upper: float
    policy: dict[State, int]
    value: float  # the policy's value on the explored graph (its exact value: the policy is closed)
    expanded: int
    seconds: float
    converged: bool  # the interval is within the precision
    kind: str = "prob"  # the objective's kind
    lows: Callable[[State], float | None] | None = None  # each explored state's proven lower bound (None: not explored)


def _reward(model: Explicit, obj: Objective, action: int, s: State, outcomes) -> float:
    return obj.reward(action, s, outcomes) if obj.reward is not None else model.reward(obj.structure, action, s)


class Budget(Exception):
    """The search expanded as many states as it may."""


class _Graph:
    """The explored states: ids, bounds, and each expanded state's choices as (action, reward, outcomes)."""

    def __init__(self, model: Explicit, objective: Objective):
        self.model = model
        self.obj = objective
        self.ids: dict[State, int] = {}
        self.keys: list[State] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.choices: list[list[tuple[int, float, tuple[tuple[float, int], ...]]] | None] = []
        self.best: list[int] = []  # index into choices of the greedy choice (-1: none)
        self.parents: list[list[int]] = []  # the expanded states with a choice that can lead to each state
        self.dirty: list[bool] = []  # a successor's bounds changed since the state's last backup (or never backed up)
        self.expanded = 0
        self.flat = None  # the expanded states as arrays, grown between compiled sweeps (`_flat_sweep`)

    def add(self, s: State) -> int:
        i = self.ids.get(s)
        if i is not None:
            return i
        i = len(self.keys)
        self.ids[s] = i
        self.keys.append(s)
        self.choices.append(None)
        self.best.append(-1)
        self.parents.append([])
        self.dirty.append(True)
        obj = self.obj
        if obj.target(s):
            lo = hi = 1.0 if obj.kind == "prob" else 0.0
            self.choices[i] = []  # absorbing: nothing to expand
        else:
            h = obj.heuristic(s)
            lo, hi = (0.0, h) if obj.kind != "cost" else (h, INF)
        self.lo.append(lo)
        self.hi.append(hi)
        return i

    def expand(self, i: int) -> None:
        s = self.keys[i]
        model, obj = self.model, self.obj
        choices = model.expand(s)
        self.expanded += 1
        if not choices or any(action == model.end_action for action, _ in choices):
            # over (a `stop` may still be enabled: it changes nothing a target reads) and not the target: the
            # target is never reached
            self.lo[i] = self.hi[i] = 0.0 if obj.kind == "prob" else INF
            self.choices[i] = []
            self._changed(i)
            return
        # each choice's reward, then its outcomes' states (added in this order: the ids), and i as their parent
        ids, add, parents = self.ids, self.add, self.parents
        paid = obj.kind != "prob"
        reward, structure = obj.reward, obj.structure
        cs = []
        for action, outcomes in choices:
            r = (reward(action, s, outcomes) if reward is not None else model.reward(structure, action, s)) \
                if paid else 0.0
            outs = []
            for p, t in outcomes:
                j = ids.get(t)
                if j is None:
                    j = add(t)
                outs.append((p, j))
                parents[j].append(i)
            cs.append((action, r, tuple(outs)))
        self.choices[i] = cs
        self.dirty[i] = True

    def _changed(self, i: int) -> None:
        """State i's bounds changed: every state with a choice that leads to it must be backed up again."""
        dirty = self.dirty
        for k in self.parents[i]:
            dirty[k] = True

    def q(self, i: int, c, bound: list[float]) -> float:
        _, r, outs = c
        return r + sum(p * bound[j] for p, j in outs) if self.obj.kind != "prob" else sum(p * bound[j] for p, j in outs)

    def backup(self, i: int) -> float:
        """Both bounds of state i from its successors; the greedy choice (by the optimistic bound, ties to the
        better pessimistic one); returns how much the optimistic bound changed."""
        cs = self.choices[i]
        self.dirty[i] = False
        if not cs:
            return 0.0
        lo, hi = self.lo, self.hi
        before = (lo[i], hi[i])
        change = self._backup_rmax(i, cs) if self.obj.kind == "rmax" else self._backup(i, cs)
        if (lo[i], hi[i]) != before:
            self._changed(i)
        return change

    def _backup(self, i: int, cs) -> float:
        """`backup` for a probability or a least cost."""
        lo, hi = self.lo, self.hi
        if self.obj.kind == "prob":
            best_hi = best_lo = -1.0
            tie_lo = -1.0
            arg = -1
            for k, (_, _, outs) in enumerate(cs):
                qh = ql = 0.0
                for p, j in outs:
                    qh += p * hi[j]
                    ql += p * lo[j]
                if qh > best_hi + 1e-15 or (qh >= best_hi - 1e-15 and ql > tie_lo):
                    best_hi, tie_lo, arg = max(qh, best_hi) if qh <= best_hi + 1e-15 else qh, ql, k
                if ql > best_lo:
                    best_lo = ql
            old = hi[i]
            if best_hi < old:
                hi[i] = best_hi
            if best_lo > lo[i]:
                lo[i] = best_lo
            self.best[i] = arg
            return old - hi[i]
        # (the sums of one and two outcomes unrolled, and the greedy test split into its cases: the same floating
        # point operations in the same order, the same choice; a quarter less time than the plain loop)
        best_lo = best_hi = tie_hi = INF
        arg = k = -1
        for _, r, outs in cs:
            k += 1
            n = len(outs)
            if n == 1:
                (p, j), = outs
                ql = r + p * lo[j]
                qh = r + p * hi[j]
            elif n == 2:
                (p, j), (p2, j2) = outs
                ql = r + p * lo[j] + p2 * lo[j2]
                qh = r + p * hi[j] + p2 * hi[j2]
            else:
                ql = qh = r
                for p, j in outs:
                    ql += p * lo[j]
                    qh += p * hi[j]
            if arg < 0 or ql < best_lo - 1e-12:
                best_lo, tie_hi, arg = ql, qh, k
            elif ql <= best_lo + 1e-12 and qh < tie_hi:
                if not best_lo < ql:  # min(ql, best_lo)
                    best_lo = ql
                tie_hi, arg = qh, k
            if qh < best_hi:
                best_hi = qh
        old = lo[i]
        if best_lo > old:
            lo[i] = best_lo
        if best_hi < hi[i]:
            hi[i] = best_hi
        self.best[i] = arg
        change = lo[i] - old
        return change if change == change else (0.0 if math.isinf(old) else INF)

    def _backup_rmax(self, i: int, cs) -> float:
        """`backup` for the greatest expected reward: both bounds are maxima over the choices (an infinite
        successor, a state over without the target, makes a choice infinite); greedy by the upper bound, ties to
        the better lower one."""
        lo, hi = self.lo, self.hi
        most_hi = best_hi = best_lo = tie_lo = -1.0
        arg = -1
        for k, (_, r, outs) in enumerate(cs):
            qh = ql = r
            for p, j in outs:
                qh += p * hi[j]
                ql += p * lo[j]
            if arg < 0 or qh > best_hi + 1e-12:
                best_hi, tie_lo, arg = qh, ql, k
            elif qh >= best_hi - 1e-12 and ql > tie_lo:
                best_hi, tie_lo, arg = max(qh, best_hi), ql, k
            most_hi = max(most_hi, qh)
            best_lo = max(best_lo, ql)
        old = hi[i]
        if most_hi < old:
            hi[i] = most_hi
        if best_lo > lo[i]:
            lo[i] = best_lo
        self.best[i] = arg
        change = old - hi[i]
        return change if change == change else 0.0


def solve(model: Explicit, objective: Objective, budget: int, precision: float = 1e-6,
          decided: Callable[[float, float], bool] | None = None, seconds: float = INF, extend: int = 0) -> Solved:
    """Improved LAO* from the initial state until the interval is within `precision` (relative); after `budget`
    expansions (or `seconds`), the interval it has if `decided` says it decides what is asked, else Budget. With
    `extend`, up to that many more expansions, a quarter of `budget` at a time, while the interval's narrowing
    over the last quarter says it closes within them (`_closing`): counted in expansions, so the answer does not
    depend on the machine's load."""
    start = time.perf_counter()
    g = _Graph(model, objective)
    root = g.add(model.init)
    step = max(1, budget // 4)
    cap = budget + extend
    widths: list[tuple[int, float]] = []  # (expansions, the root's interval's width) about every `step` expansions
    prob = objective.kind == "prob"
    converged = False
    settling = 0  # passes in a row that expanded nothing (values creeping in an end component)
    # a probability: LAO* alone for its first LAO_FIRST expansions (where it settles, as before the trials), then
    # the trials (`_trials`) on the same graph, then LAO* again with what is left of the budget
    trials_at = LAO_FIRST if (prob and objective.guide is not None) or _rmax_trials(g, root) else None
    while True:
        order, tips = _greedy_graph(g, root)
        settling = 0 if tips else settling + 1
        if settling > 1000 or time.perf_counter() - start > seconds:
            break  # the interval it has (an answer only if it decides the requirement)
        out_of_budget = handover = False
        for i in tips:
            if g.expanded >= budget or time.perf_counter() - start > seconds:
                out_of_budget = True
                break
            if trials_at is not None and g.expanded >= trials_at:
                handover = True
                break
            g.expand(i)
        change = 0.0
        dirty, backup = g.dirty, g.backup
        for i in order:
            if dirty[i]:
                c = backup(i)
                if c > change:
                    change = c
        lo, hi = g.lo[root], g.hi[root]
        if _close(lo, hi, precision):
            converged = True
            break
        if extend and g.expanded >= len(widths) * step:
            widths.append((g.expanded, hi - lo))
        if handover:
            trials_at = None
            _trials(g, root, budget, precision, start + seconds)
            if _close(g.lo[root], g.hi[root], precision):
                converged = True
                break
            continue
        if out_of_budget:
            if budget < cap and _closing(widths, cap - g.expanded):
                budget = min(cap, g.expanded + step)
                continue
            if objective.refine is not None:
                _refined(g, root, REFINE_STATES)
                lo, hi = g.lo[root], g.hi[root]
                if _close(lo, hi, precision):
                    converged = True
                    break
            if decided is not None and decided(lo, hi):
                break  # not the optimum, but an interval that decides the requirement
            raise Budget(f"the stochastic search expanded {g.expanded:,} states (its budget) without an answer "
                         f"(the optimum is in [{lo:.6g}, {hi:.6g}])")
        if not tips and change <= precision * 1e-3:
            # the greedy graph is closed and its values settled: either exact, or an end component holds the
            # optimistic bound up; sweep the explored states once more before giving up on convergence
            compiled = objective.kind == "cost" and g.dirty.count(True) >= FLAT_SWEEP
            if compiled:
                _flat_sweep(g, 50, precision * 1e-3)  # the passes below, compiled
            for _ in range(0 if compiled else 50):
                dirty = g.dirty  # (a state none of whose successors changed would not change: `backup`)
                sweep = 0.0
                for i in range(len(g.keys) - 1, -1, -1):
                    if dirty[i]:
                        c = backup(i)
                        if c > sweep:
                            sweep = c
                if sweep <= precision * 1e-3:
                    break
            if _close(g.lo[root], g.hi[root], precision):
                converged = True
                break
            _, again = _greedy_graph(g, root)
            if not again:
                break
    policy, value = _policy(g, root) if objective.kind != "rmax" else _rmax_policy(g, root)
    if objective.kind == "cost" and math.isinf(value) and not math.isinf(g.lo[root]):
        # no closed policy within the upper bounds yet (a large team's damage outcomes): the greedy one for the
        # lower bound, closed to the end, if that is done within CLOSING more expansions
        kept = {}  # where a choice's upper bound is finite (a closed policy below it is known), that choice
        for i, cs in enumerate(g.choices):
            if cs and not math.isinf(g.hi[i]):
                kept[g.keys[i]] = min(cs, key=lambda c: g.q(i, c, g.hi))[0]
        closed = _completed(g, root, g.expanded + CLOSING, kept)
        if closed is not None:
            policy, value = closed, evaluate(model, closed, objective)
    ids, lows = g.ids, g.lo

    def lower_of(s: State) -> float | None:
        i = ids.get(s)
        return None if i is None else lows[i]

    return Solved(g.lo[root], g.hi[root], policy, value, g.expanded, time.perf_counter() - start, converged,
                  objective.kind, lower_of)


def _closing(widths: list[tuple[int, float]], left: int) -> bool:
    """Whether the interval, narrowing as fast as over its last two widths, closes within `left` more expansions
    (an open least cost's extension, `solve`: 8 x 6's patrol closes at 49,043 expansions, narrowing ever slower;
    12 x 6's, whose upper bound is still infinite at 20,000, is not extended)."""
    if len(widths) < 2:
        return False
    (e1, w1), (e2, w2) = widths[-2], widths[-1]
    if not (math.isfinite(w1) and math.isfinite(w2)) or w2 >= w1 or e2 <= e1:
        return False
    return w2 / ((w1 - w2) / (e2 - e1)) <= left


REFINE_STATES = 10_000  # states `_refined` takes the refine of, at most (12 x 6 without the flows for every state:
# 1,680 in 1.4 s; a flow bound costs 0.1-1 ms)


def _refined(g: _Graph, root: int, limit: int) -> None:
    """The objective's `refine` for every state of the greedy graph (expanded or not, each once), where sharper its
    bound, then the backups; again for the new greedy graph, until every state in it has been refined or `limit`
    states have been. Sound in any order: both bounds are admissible, so the sharper one is, and a backup of
    admissible bounds is (`backup` keeps the sharper of a state's bound and its successors' Bellman value)."""
    obj = g.obj
    refine, sharper = obj.refine, obj.sharper
    bound = g.lo if obj.kind == "cost" else g.hi
    done: set[int] = set()
    while len(done) < limit:
        order, tips = _greedy_graph(g, root)
        sharpened = False
        for i in tips + order:
            if i in done:
                continue
            if len(done) >= limit:
                break
            done.add(i)
            if g.choices[i] == []:
                continue  # absorbing, or over: its bounds are exact
            v = refine(g.keys[i])
            if sharper(v, bound[i]):
                bound[i] = v
                g._changed(i)
                g.dirty[i] = True  # (an expanded state: backed up again, which keeps the sharper bound)
                sharpened = True
        if not sharpened:
            return
        dirty, backup = g.dirty, g.backup
        for i in order:
            if dirty[i]:
                backup(i)


FLAT_SWEEP = 1_000  # states to back up from which a least cost's sweep runs compiled (amarlc.search.sweeps: numba's
# import, and the copies of the bounds, cost more than a few backups: map A's sweeps with fewer took 10-25 ms compiled)


def _flat_sweep(g: _Graph, passes: int, settled: float) -> None:
    """`solve`'s sweeps of a least cost over every explored state, compiled (amarlc.search.sweeps.sweep): the same
    backups in the same order, so the same bounds, greedy choices and flags."""
    from amarlc.search.sweeps import Flat, sweep

    if g.flat is None:
        g.flat = Flat()
    sweep(g.flat, g.lo, g.hi, g.best, g.dirty, g.choices, passes, settled)


LAO_FIRST = 1_000  # expansions of LAO* alone before the trials (`solve`)
TRIALS_IDLE = 100  # trials in a row that expand nothing (a cycle holding bounds up) before LAO* takes over
TRIAL_DEPTH = 100_000  # steps of one trial at most (a cycle of the model is also cut where a trial meets itself)


def rmax_budget(model: Explicit, objective: Objective) -> int:
    """The expansions a greatest expected reward may take: with the trials (its upper bound finite: until the mission
    is over), as many as a probability (infiltration with damage closes in 15,517, in its thesis encoding in 73,096);
    by LAO* alone (until another target: infinite until proven finite), RMAX_BUDGET."""
    return MAX_EXPANSIONS if not math.isinf(objective.heuristic(model.init)) else RMAX_BUDGET


def _rmax_trials(g: _Graph, root: int) -> bool:
    """Whether a greatest expected reward is closed by trials: its upper bound is finite (every run is finite and
    the target is the mission being over, `damage.Stochastic.most`)."""
    return g.obj.kind == "rmax" and not math.isinf(g.hi[root])


def _trials(g: _Graph, root: int, budget: int, precision: float, deadline: float) -> None:
    """Trials from the initial state, before LAO* (bounded RTDP, McMahan, Likhachev and Gordon, 2005, made
    deterministic), for a probability or a greatest expected reward (the upper bound is the optimistic one, a
    choice's bounds include its reward): each follows the greedy choice for the optimistic bound, ties broken by the
    objective's `guide` (the relaxation's moves to the target, then the least visited places; none for a reward) and
    then by the pessimistic bound, into the successor that carries the most of the gap (probability x (upper -
    lower)), expanding the states it meets, until that gap is negligible (below the precision) or it meets a state
    already on it; then the states it went through are backed up, from the last. Each trial so either expands a
    state or closes one. A trial goes straight down the relaxation's plateau of equal upper bounds toward the
    target, where LAO*'s greedy graph would be every state on it; the lower bound then rises as the trials reach the
    target along each outcome that matters. Only backups change bounds, so they stay sound, and LAO* goes on from
    the same graph. Stops when the interval is within `precision`, at the budget or the deadline, when a trial
    neither expanded a state nor changed a bound (the next would be the same), or after TRIALS_IDLE trials in a row
    that expanded nothing (bounds creeping around a cycle of the model, where a counter saturates instead of
    capping: LAO* sweeps those)."""
    lo, hi = g.lo, g.hi
    guide = g.obj.guide
    guess: dict[int, float] = {}

    def guess_of(j: int) -> float:
        v = guess.get(j)
        if v is None:
            v = guess[j] = guide(g.keys[j]) if guide is not None else 0.0
        return v

    idle = 0  # trials in a row that expanded nothing (bounds creeping around a cycle of the model)
    while not _close(lo[root], hi[root], precision):
        if g.expanded >= budget or time.perf_counter() > deadline or idle > TRIALS_IDLE:
            return
        expanded = g.expanded
        threshold = precision * 1e-3 * max(1.0, hi[root])
        path: list[int] = []
        before: list[tuple[float, float]] = []  # each state's bounds when the trial reached it
        on_path: set[int] = set()
        i = root
        while len(path) < TRIAL_DEPTH:
            if g.choices[i] is None:
                if g.expanded >= budget:
                    break
                g.expand(i)
            cs = g.choices[i]
            if not cs:
                break
            before.append((lo[i], hi[i]))
            path.append(i)
            on_path.add(i)
            qhs = [r + sum([p * hi[j] for p, j in outs]) for _, r, outs in cs]
            top = max(qhs)
            tol = 1e-12 * max(1.0, top)
            pick, pick_key = -1, None
            for k, qh in enumerate(qhs):
                if qh < top - tol:
                    continue
                outs = cs[k][2]
                main = outs[0][1] if len(outs) == 1 else max(outs)[1]
                key = (guess_of(main), -cs[k][1] - sum([p * lo[j] for p, j in outs]))
                if pick_key is None or key < pick_key:
                    pick, pick_key = k, key
            if pick < 0:
                break
            nxt, weight, mass = -1, 0.0, 0.0
            for p, j in cs[pick][2]:
                w = p * (hi[j] - lo[j])
                mass += w
                if w > weight and j not in on_path:
                    nxt, weight = j, w
            if mass <= threshold or nxt < 0:
                break
            i = nxt
        changed = False
        for i, b in zip(reversed(path), reversed(before)):
            g.backup(i)
            changed = changed or (lo[i], hi[i]) != b
        if not changed and g.expanded == expanded:
            return
        idle = idle + 1 if g.expanded == expanded else 0


def close(lo: float, hi: float, precision: float = 1e-6) -> bool:
    """Whether an interval is within the precision (relative)."""
    return _close(lo, hi, precision)


def _close(lo: float, hi: float, precision: float) -> bool:
    if lo == hi:
        return True
    if math.isinf(hi) or math.isinf(lo):
        return False
    return hi - lo <= precision * max(1.0, abs(hi))


def _greedy_graph(g: _Graph, root: int) -> tuple[list[int], list[int]]:
    """The states the greedy choices reach from the root, in depth-first post-order, and those not yet expanded
    among them (the fringe). (A state expanded but never backed up is backed up when the walk first meets it.)"""
    order: list[int] = []
    tips: list[int] = []
    choices, best = g.choices, g.best
    none = ()
    cs = choices[root]
    if cs is None:
        return order, [root]
    b = best[root]
    if b < 0 and cs:
        g.backup(root)
        b = best[root]
    seen = {root}
    stack = [(root, iter(cs[b][2] if cs and b >= 0 else none))]
    visit, tip, push, pop, done = seen.add, tips.append, stack.append, stack.pop, order.append  # (bound once)
    while stack:
        i, it = stack[-1]
        for _, j in it:
            if j in seen:
                continue
            visit(j)
            cs = choices[j]
            if cs is None:
                tip(j)
                continue
            b = best[j]
            if b < 0 and cs:
                g.backup(j)
                b = best[j]
            push((j, iter(cs[b][2] if cs and b >= 0 else none)))
            break
        else:
            pop()
            done(i)
    return order, tips


def completed(model: Explicit, objective: Objective, prefer: dict[State, int], limit: int) -> dict[State, int] | None:
    """A policy that takes `prefer`'s action where it names one and elsewhere the greedy choice for the objective's
    bounds, closed to the end (a policy found for another objective, such as the most likely to complete, made a
    policy that ends the mission for this one); None past `limit` expansions."""
    g = _Graph(model, objective)
    return _completed(g, g.add(model.init), limit, prefer)


def _completed(g: _Graph, root: int, limit: int, prefer: dict[State, int] | None = None) -> dict[State, int] | None:
    """The greedy policy for the optimistic bound, made closed: from the root, each state takes its greedy choice,
    and a state it reaches that is not expanded yet is expanded (its choice then greedy for its successors'
    heuristic bounds), until every state it reaches is absorbing; None past `limit` expansions. Its value is
    evaluated exactly (`evaluate`): a policy of the model, so an upper bound of a least cost."""
    policy: dict[State, int] = {}
    seen = {root}
    todo = [root]
    while todo:
        i = todo.pop()
        if g.choices[i] is None:
            if g.expanded >= limit:
                return None
            g.expand(i)
            g.backup(i)
        cs = g.choices[i]
        if not cs:
            continue
        if g.best[i] < 0:
            g.backup(i)
        k = g.best[i]
        if prefer is not None and g.keys[i] in prefer:
            k = next((n for n, c in enumerate(cs) if c[0] == prefer[g.keys[i]]), k)
        _, _, outs = cs[k]
        policy[g.keys[i]] = cs[k][0]
        for _, j in outs:
            if j not in seen:
                seen.add(j)
                todo.append(j)
    return policy


def _rmax_policy(g: _Graph, root: int) -> tuple[dict[State, int], float]:
    """For the greatest expected reward: in every expanded state the greedy choice for the lower bound (ties to the
    upper), closed to the end (`_completed`, which expands what it reaches that the search did not and takes the
    greedy choice for the upper bound there), with its exact value (`evaluate`). Every run is finite
    (amarlc.search.damage.Stochastic.most), so the policy reaches the target surely, and it is worth at least the
    lower bound of the initial state (bounds only rise by backups, an unexpanded state's is 0 and rewards are
    non-negative: by induction from the end, each state's choice is worth at least its lower bound); with the
    search converged it is optimal within the precision. (The greedy choice for the upper bound is not: after the
    trials, states the last trial did not back up may keep a stale one.) Budget if it cannot be closed."""
    lo, hi = g.lo, g.hi
    prefer: dict[State, int] = {}  # every expanded state's greedy choice for the lower bound (ties: the upper)
    for i, cs in enumerate(g.choices):
        if cs:
            qs = [(r + sum([p * lo[j] for p, j in outs]), r + sum([p * hi[j] for p, j in outs]), -n)
                  for n, (_, r, outs) in enumerate(cs)]
            prefer[g.keys[i]] = cs[-max(qs)[2]][0]
    policy = _completed(g, root, g.expanded + CLOSING, prefer)
    if policy is None:
        raise Budget(f"the stochastic search could not close its policy within {CLOSING:,} more expansions (the "
                     f"optimum is in [{g.lo[root]:.6g}, {g.hi[root]:.6g}])")
    return policy, evaluate(g.model, policy, g.obj)


def _policy(g: _Graph, root: int) -> tuple[dict[State, int], float]:
    """The greedy policy for the pessimistic bound (the lower bound of a probability, the upper bound of a cost),
    made to progress: in each state, among the choices that keep that bound (within a tolerance), one that leads
    closer to the target (an end component never holds it). The pessimistic bound is a sub-solution, so this
    policy is worth at least it, and it reaches only expanded states where that bound is finite; with the search
    converged, it is optimal within the precision. Returned with its value on the explored graph."""
    prob = g.obj.kind == "prob"
    bound = g.lo if prob else g.hi
    target = g.obj.target
    # only the states the kept choices can lead to from the root matter (the policy takes a kept choice in each, and
    # a state's fewest steps to a target along kept choices go through such states only): the same ranks and choices
    # as over every explored state, taken in the same order (by index)
    keeps: dict[int, list[int]] = {}
    fallback: dict[int, int] = {}
    targets: list[int] = []
    todo = [root]
    keeps[root] = []
    while todo:
        i = todo.pop()
        cs = g.choices[i]
        if cs is None:
            continue
        if not cs:
            if target(g.keys[i]):
                targets.append(i)
            continue
        qs = [g.q(i, c, bound) for c in cs]
        best = max(qs) if prob else min(qs)
        fallback[i] = qs.index(best)
        tol = 1e-9 * max(1.0, abs(best)) if not math.isinf(best) else 0.0
        keeps[i] = kept = [k for k, q in enumerate(qs) if q == best or abs(q - best) <= tol]
        for k in kept:
            for _, j in cs[k][2]:
                if j not in keeps:
                    keeps[j] = []
                    todo.append(j)
    # breadth first backwards from the targets along kept choices: rank = fewest steps to a target, and the kept
    # choice that leads there
    choice: dict[int, int] = {}
    back: dict[int, list[tuple[int, int]]] = {}
    for i in sorted(keeps):
        for k in keeps[i]:
            for p, j in g.choices[i][k][2]:
                if p > 0:
                    back.setdefault(j, []).append((i, k))
    ranked = set(targets)
    frontier = sorted(targets)
    while frontier:
        nxt = []
        for j in frontier:
            for i, k in back.get(j, ()):
                if i not in ranked:
                    ranked.add(i)
                    choice[i] = k
                    nxt.append(i)
        frontier = nxt
    policy: dict[State, int] = {}
    seen = {root}
    todo = [root]
    reach: list[int] = []
    while todo:
        i = todo.pop()
        reach.append(i)
        cs = g.choices[i]
        if not cs:
            continue  # absorbing (the target, or over): `end`, which the policy module always allows
        k = choice[i] if i in choice else max(fallback.get(i, -1), 0)
        policy[g.keys[i]] = cs[k][0]
        for p, j in cs[k][2]:
            if j not in seen:
                seen.add(j)
                todo.append(j)
    # the policy's value on the explored graph, iterated up from 0 (the least fixed point); states it reaches
    # that are over without the target (or not expanded) are failures: 0, or an infinite cost
    value: dict[int, float] = {}
    chosen = {}
    for i in reach:
        cs = g.choices[i]
        if cs:
            chosen[i] = next(c for c in cs if c[0] == policy[g.keys[i]])
            value[i] = 0.0
        elif cs == [] and g.obj.target(g.keys[i]):
            value[i] = 1.0 if prob else 0.0
        else:
            value[i] = 0.0 if prob else INF
    for _ in range(100_000):
        delta = 0.0
        for i in reversed(reach):
            if i not in chosen:
                continue
            _, r, outs = chosen[i]
            v = sum(p * value[j] for p, j in outs) + (0.0 if prob else r)
            if v != value[i]:
                delta = max(delta, INF if math.isinf(v) else abs(v - value[i]))
            value[i] = v
        if delta <= 1e-14:
            break
    return policy, value[root]


LEX_TOLERANCE = 1e-9  # relative: a choice whose upper bound of the probability is this close to the state's keeps it


@dataclass(frozen=True)
class Lexicographic:
    """The least expected cost among the policies that reach the target with the greatest probability: the proven
    interval and the policy (`solved`, of the cost), that greatest probability, and whether the interval's lower end
    is proven (every expanded state's probability bound was consistent)."""

    solved: Solved
    probability: float  # the upper bound of the probability at the initial state, which the policy attains
    proven: bool


def lexicographic(model: Explicit, completes: Callable[[State], float], done: Callable[[State], bool],
                  second: Objective, budget: int, precision: float = 1e-6) -> Lexicographic | None:
    """First the greatest probability of reaching `done`, then the least expected cost `second` (until its target, the
    mission being over) among the policies that keep it: improved LAO* (`solve`) on the model restricted to the
    choices that keep `completes`, an upper bound U of that probability (amarlc.search.damage: the relaxation's),
    tight: sum of p x U(t) over the choice's outcomes at least U(s). A state over without `done` whose U is positive
    is a dead end (infinite), so a closed policy of tight choices ends where U is 1 or 0 and reaches `done` with
    probability exactly U(initial state); when that is the greatest probability of the model (else no tight
    policy ends and this returns None), such a policy is a lexicographic one. Out of its budget, the policy may not
    be closed (its value infinite): the caller tries others.

    Why the interval is the lexicographic optimum's: if U is consistent at every expanded state (no choice's sum of
    p x U(t) above U(s): checked at each expansion, `proven`), then a lexicographically optimal policy, whose value
    keeps the greatest probability P*, satisfies U = P* on every state it reaches from the initial state (U(t) >= P*(t)
    term by term and the sums are equal), so its choices are tight and it is a policy of the restricted model, and
    `second.heuristic` is a lower bound of its value where it may assume that the policy completes with probability
    U(s) from s (such as U(s) times the least cost of a run that completes). Without consistency the policy is still
    lexicographic (its probability is checked, `evaluate`), but the lower end is not proven."""
    consistent = [True]
    init_u = completes(model.init)
    if init_u <= 0:
        return None

    def tight(s: State):
        choices = model.expand(s)
        if not choices or any(action == model.end_action for action, _ in choices):
            return choices
        u = completes(s)
        qs = []
        for _, outcomes in choices:
            q = 0  # (as sum() adds: from the integer 0, outcome by outcome)
            for p, t in outcomes:
                q += p * completes(t)
            qs.append(q)
        if max(qs) > u * (1 + LEX_TOLERANCE) + 1e-15:
            consistent[0] = False
        return [c for c, q in zip(choices, qs) if q >= u * (1 - LEX_TOLERANCE) - 1e-15]

    over = second.target

    def target(s: State) -> bool:
        return over(s) and (done(s) or completes(s) <= 1e-12)

    restricted = replace(model, expand=tight)
    objective = replace(second, target=target)
    solved = solve(restricted, objective, budget, precision=precision, decided=lambda lo, hi: True)
    if math.isinf(solved.lower):
        return None  # no tight policy ends the mission: U at the initial state is not the greatest probability
    if solved.policy and not math.isinf(solved.value):
        p = evaluate(model, solved.policy, Objective("prob", done, lambda s: 1.0))
        if abs(p - init_u) > 1e-9 * max(1.0, init_u):  # cannot happen: the policy is closed and tight
            raise InternalError(f"a lexicographic policy completes with {p!r}, not {init_u!r}")
    return Lexicographic(solved, init_u, consistent[0])


PLAN_LIMIT = 60_000  # states a seed policy's deterministic plans may expand in all (`replanned`)
PLAN_WEIGHT = 1.5  # the plans' A* heuristic scaled by this (weighted A*: fewer expansions, plans a little dearer)


def replanned(model: Explicit, objective: Objective, limit: int = PLAN_LIMIT,
              seconds: float = INF) -> dict[State, int] | None:
    """A seed policy for a least cost (determinisation with replanning, as FF-Replan): from the initial state, the
    cheapest damage-free plan to the target (`_plan`: A* over the model where every move has its most likely
    outcome, the undamaged one), and from every other outcome of a move on a plan (a damage) a plan of its own,
    until every state the policy reaches takes a plan's action or is absorbing. Damage is rare on the routes that
    have it, so the damage-free plan is what an optimal policy mostly does, and each damage is answered by the
    cheapest way on from where it leaves the team (the others finishing, or, where the mission can no longer be
    completed, getting stuck as cheaply as they can). It is a policy of the model, not an optimum: its value
    (`evaluate`) is an upper bound of the least cost (`engine._seed` takes it where the search's is dearer). None
    past `limit` expansions in all or `seconds`."""
    start = time.perf_counter()
    policy: dict[State, int] = {}
    todo = [model.init]
    spent = 0
    while todo:
        s = todo.pop()
        if s in policy or objective.target(s):
            continue
        plan = _plan(model, objective, s, limit - spent, start + seconds)
        if plan is None:
            return None
        steps, used = plan
        spent += used
        for t, action, outcomes in steps:
            if t in policy:
                break  # the rest is the policy's already
            policy[t] = action
            best = max(range(len(outcomes)), key=lambda n: outcomes[n][0])
            todo.extend(u for n, (_, u) in enumerate(outcomes) if n != best and u not in policy)
    return policy


def _plan(model: Explicit, objective: Objective, s: State, limit: int, deadline: float = INF):
    """The cheapest run from s to the target where every move has its most likely outcome (A*, the objective's
    lower bound as its heuristic, weighted by PLAN_WEIGHT; ties to the deeper state): ([(state, action, outcomes)],
    the states it expanded), None past `limit` expansions or the `deadline`, or when no such run reaches the target."""
    import heapq

    if limit <= 0:
        return None
    h = objective.heuristic
    best_g = {s: 0.0}
    parent: dict[State, tuple[State, int, tuple] | None] = {s: None}
    heap = [(PLAN_WEIGHT * h(s), 0.0, 0, s)]
    count = 1
    expanded = 0
    while heap:
        _, negg, _, u = heapq.heappop(heap)
        g = -negg
        if g > best_g.get(u, INF):
            continue
        if objective.target(u):
            steps = []
            while parent[u] is not None:
                v, action, outcomes = parent[u]
                steps.append((v, action, outcomes))
                u = v
            return steps[::-1], expanded
        expanded += 1
        if expanded > limit or (expanded % 1000 == 0 and time.perf_counter() > deadline):
            return None
        choices = model.expand(u)
        if not choices or any(action == model.end_action for action, _ in choices):
            continue  # over without the target
        for action, outcomes in choices:
            p, t = max(outcomes, key=lambda o: o[0])
            gt = g + _reward(model, objective, action, u, outcomes)
            if gt < best_g.get(t, INF):
                hv = h(t)
                if math.isinf(hv):
                    continue
                best_g[t] = gt
                parent[t] = (u, action, outcomes)
                heapq.heappush(heap, (gt + PLAN_WEIGHT * hv, -gt, count, t))
                count += 1
    return None


def evaluate(model: Explicit, policy: dict[State, int], objective: Objective) -> float:
    """A deterministic policy's value for another objective, on the states it reaches (each named state takes its
    action; a state it does not name is absorbing, as in the chain Storm builds from its module): the probability
    of reaching the target, or the expected reward until it (infinite if it is missed with positive probability).
    It is a policy of the model, so its value bounds the optimum (below for a probability, above for a cost)."""
    prob = objective.kind == "prob"
    ids: dict[State, int] = {}
    keys: list[State] = []
    step: list[tuple[float, tuple[tuple[float, int], ...]] | None] = []
    fixed: list[float] = []

    def add(t: State) -> int:
        if t in ids:
            return ids[t]
        ids[t] = len(keys)
        keys.append(t)
        step.append(None)
        fixed.append(0.0)
        todo.append(t)
        return ids[t]

    todo: list[State] = []
    add(model.init)
    while todo:
        t = todo.pop()
        i = ids[t]
        if objective.target(t):
            fixed[i] = 1.0 if prob else 0.0
            continue
        if t not in policy:
            fixed[i] = 0.0 if prob else INF  # absorbing without the target
            continue
        action = policy[t]
        outs = next((o for a, o in model.expand(t) if a == action), None)
        if outs is None:
            fixed[i] = 0.0 if prob else INF
            continue
        r = 0.0 if prob else _reward(model, objective, action, t, outs)
        step[i] = (r, tuple((p, add(u)) for p, u in outs))
    n = len(keys)
    if not prob:  # the target missed with positive probability: an infinite expected reward
        back: list[list[int]] = [[] for _ in range(n)]
        for i in range(n):
            if step[i] is not None:
                for p, j in step[i][1]:
                    if p > 0:
                        back[j].append(i)

        def closure(seeds: list[int]) -> set[int]:
            seen, todo_ = set(seeds), list(seeds)
            while todo_:
                for k in back[todo_.pop()]:
                    if k not in seen:
                        seen.add(k)
                        todo_.append(k)
            return seen

        reaches = closure([i for i in range(n) if step[i] is None and fixed[i] == 0.0])
        for i in closure([i for i in range(n) if i not in reaches]):
            fixed[i], step[i] = INF, None
    value = [fixed[i] if step[i] is None else 0.0 for i in range(n)]
    for _ in range(100_000):
        delta = 0.0
        for i in reversed(range(n)):
            if step[i] is None:
                continue
            r, outs = step[i]
            v = r + sum(p * value[j] for p, j in outs)
            if math.isinf(v) or abs(v - value[i]) > delta:
                delta = INF if math.isinf(v) else abs(v - value[i])
            value[i] = v
        if delta <= 1e-14:
            break
    return value[0]


__all__ = ["Budget", "Lexicographic", "Objective", "Solved", "close", "completed", "evaluate", "lexicographic",
           "replanned", "rmax_budget", "solve"]
