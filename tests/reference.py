"""An independent semantics of the pattern catalogue, to check amarlc's translations against Storm.

Nothing here uses amarlc's formulas: each pattern and scope is evaluated on paths straight from
its English definition (docs/requirements.md). Models are random tree-shaped MDPs (a DTMC has one
action per node) whose leaves loop forever; on a tree a node determines the history, so optimising
over memoryless choices at nodes is optimising over all policies, and exact backward induction
gives the maximum and minimum probability of a path property.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from fractions import Fraction

PROPS = ("p", "s", "z", "q", "r")
TRIGGERED = ("response", "constrained_response", "response_invariance")  # patterns with a trigger p and a reply


@dataclass
class Tree:
    """Node 0 is the root. children[n] is a list of actions, each a list of (probability, child)."""

    children: list[list[list[tuple[Fraction, int]]]]
    labels: list[frozenset[str]]
    reward: list[list[int]]  # reward[n][action] (leaves: [0] for their loop)
    state_reward: list[int]

    @property
    def size(self) -> int:
        return len(self.labels)

    def is_leaf(self, n: int) -> bool:
        return not self.children[n]


def random_tree(rng: random.Random, depth: int = 4, mdp: bool = True, density: float = 0.4) -> Tree:
    children: list = []
    labels: list = []
    reward: list = []
    state_reward: list = []

    def node(d: int) -> int:
        n = len(labels)
        children.append([])
        labels.append(frozenset(p for p in PROPS if rng.random() < density))
        reward.append([])
        state_reward.append(rng.randint(0, 3))
        if d == depth or (d > 1 and rng.random() < 0.25):
            reward[n] = [0]
            return n
        actions = []
        for _ in range(rng.randint(1, 2) if mdp else 1):
            k = rng.randint(1, 2)
            weights = [rng.randint(1, 4) for _ in range(k)]
            total = sum(weights)
            succ = []
            for w in weights:
                succ.append((Fraction(w, total), node(d + 1)))
            actions.append(succ)
        children[n] = actions
        reward[n] = [rng.randint(0, 3) for _ in actions]
        return n

    node(0)
    return Tree(children, labels, reward, state_reward)


def to_prism(t: Tree, mdp: bool = True, unnamed: str | None = None) -> str:
    """The tree as a PRISM model: labels p, q, r, ..., the reward structures "cost" (per action) and "level" (per
    state); with `unnamed` ("cost" or "level"), that one is the model's only reward structure, without a name
    (`rewards ... endrewards`, as many PRISM case studies write it) and the other is left out."""
    lines = ["mdp" if mdp else "dtmc", "module tree", f"  x : [0..{t.size - 1}] init 0;"]
    for n in range(t.size):
        if t.is_leaf(n):
            lines.append(f"  [loop{n}] x={n} -> true;")
            continue
        for a, succ in enumerate(t.children[n]):
            body = " + ".join(f"{p.numerator}/{p.denominator}:(x'={c})" for p, c in succ)
            lines.append(f"  [a{n}_{a}] x={n} -> {body};")
    lines.append("endmodule")
    for p in PROPS:
        states = [n for n in range(t.size) if p in t.labels[n]]
        expr = " | ".join(f"x={n}" for n in states) or "false"
        lines.append(f'label "{p}" = {expr};')
    if unnamed in (None, "cost"):
        lines.append('rewards "cost"' if unnamed is None else "rewards")
        for n in range(t.size):
            for a, r in enumerate(t.reward[n]):
                if r and not t.is_leaf(n):
                    lines.append(f"  [a{n}_{a}] true : {r};")
        lines.append("  false : 0;")
        lines.append("endrewards")
    if unnamed in (None, "level"):
        lines.append('rewards "level"' if unnamed is None else "rewards")
        for n in range(t.size):
            if t.state_reward[n]:
                lines.append(f"  x={n} : {t.state_reward[n]};")
        lines.append("  false : 0;")
        lines.append("endrewards")
    return "\n".join(lines) + "\n"


# --- paths ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Spec:
    pattern: str
    scope: str = "globally"
    low: int | None = None
    high: int | None = None
    count: int | None = None
    event: bool = False  # response: triggers are the positions where p becomes true (and the segment's start)
    wlow: int | None = None  # a window on where triggers (durations: stretches) start, from the segment's start
    whigh: int | None = None

    @property
    def extra(self) -> int:
        """How far past the tree's depth a time bound can look."""
        return sum(x or 0 for x in (self.low, self.high, self.wlow, self.whigh, self.count))


class Word:
    """A lasso: the states of a root-to-leaf path, the last one repeated forever."""

    def __init__(self, labels: list[frozenset[str]], horizon: int):
        self.labels = labels
        self.length = len(labels)  # from position length - 1 on, every suffix is the same
        self.horizon = max(horizon, len(labels) + 1)  # far enough for every time bound

    def __call__(self, prop: str, i: int) -> bool:
        return prop in self.labels[min(i, len(self.labels) - 1)]

    def positions(self, a: int, b: int | None):
        end = self.horizon if b is None else min(b, self.horizon)
        return range(a, end)


def _in_window(spec: Spec, offset: int) -> bool:
    if spec.low is not None and offset < spec.low:
        return False
    if spec.high is not None and offset > spec.high:
        return False
    return True


def _first(w: Word, prop: str, start: int = 0) -> int | None:
    for i in range(start, w.horizon):
        if w(prop, i):
            return i
    return None


def _first_not(w: Word, prop: str, start: int = 0) -> int | None:
    for i in range(start, w.horizon):
        if not w(prop, i):
            return i
    return None


def _in_trigger_window(spec: Spec, offset: int) -> bool:
    return (spec.wlow is None or offset >= spec.wlow) and (spec.whigh is None or offset <= spec.whigh)


def _starts(spec: Spec, w: Word, a: int, b: int | None) -> range:
    """Positions of the segment [a, b) worth looking at as triggers or starts: to b, or (b None) until every later
    position repeats one already seen (the lasso) with the same standing in the window."""
    return range(a, b if b is not None else max(w.length, a + (spec.wlow or 0) + 1))


def triggers(spec: Spec, w: Word, a: int, b: int | None) -> list[int]:
    """The segment's triggers: positions where p holds (with `event`: where p holds and did not one position
    before, the segment's start counting), at an offset from a inside the window."""
    out = []
    for i in _starts(spec, w, a, b):
        if not w("p", i) or not _in_trigger_window(spec, i - a):
            continue
        if spec.event and i > a and w("p", i - 1):
            continue
        out.append(i)
    return out


def mode_segments(spec: Spec, w: Word) -> list[tuple[int, int | None]]:
    """FRET's mode scopes, the mode being q: 'in mode' every maximal stretch of q-positions [a, b) (b the first
    position after it without q, None if q never stops); 'after mode' [a, forever) from the first position where q
    stops holding after having held."""
    if spec.scope == "in_mode":
        return [(a, _first_not(w, "q", a)) for a in range(w.length)
                if w("q", a) and (a == 0 or not w("q", a - 1))]
    for a in range(1, w.length):
        if w("q", a - 1) and not w("q", a):
            return [(a, None)]
    return []


def _segment_holds(spec: Spec, w: Word, a: int, b: int | None, answered=None) -> bool:
    """The pattern on the stretch [a, b) (b None: to the end), time measured from a."""
    P = lambda i: w("p", i)  # noqa: E731
    S = lambda i: w("s", i)  # noqa: E731
    Z = lambda i: w("z", i)  # noqa: E731
    pos = list(w.positions(a, b))
    pat = spec.pattern
    if pat == "existence":
        return any(P(i) and _in_window(spec, i - a) for i in pos)
    if pat == "absence":
        return not any(P(i) and _in_window(spec, i - a) for i in pos)
    if pat == "universality":
        return all(P(i) for i in pos if _in_window(spec, i - a))
    if pat == "until":
        for j in pos:
            if S(j) and _in_window(spec, j - a) and all(P(i) for i in range(a, j)):
                return True
        return False
    if pat == "precedence":
        for i in pos:
            if S(i):
                return True
            if P(i):
                return False
        return True
    def replied(i: int) -> bool:
        """The trigger at i is answered: S within the reply's bound, before any Z (constrained response); for a
        response invariance, S at the `count` positions from i on (i included) that lie in the segment."""
        if answered is not None:
            return answered(i, b)
        if pat == "response_invariance":
            return all(S(j) for j in range(i, i + spec.count if b is None else min(i + spec.count, b)))
        for j in w.positions(i, b):
            if pat == "constrained_response" and any(Z(k) for k in range(i, j)):
                return False
            if S(j) and _in_window(spec, j - i):
                return True
        return False

    if pat in TRIGGERED and (spec.event or spec.wlow is not None or spec.whigh is not None):
        return all(replied(i) for i in triggers(spec, w, a, b))
    if pat == "min_duration":  # every stretch of p starting in the segment lasts k positions, or to the end
        k = spec.count
        return all(all(P(j) for j in range(i, i + k if b is None else min(i + k, b)))
                   for i in triggers(Spec("response", event=True, wlow=spec.wlow, whigh=spec.whigh), w, a, b))
    if pat == "consecutive":  # k consecutive p-positions inside the segment, the first in the window
        k = spec.count
        return any(_in_trigger_window(spec, i - a) and (b is None or i + k <= b) and all(P(j) for j in range(i, i + k))
                   for i in _starts(spec, w, a, b))
    if pat in TRIGGERED:
        for i in pos:
            if i >= w.length:  # the suffixes from here on are all the same as from length - 1
                break
            if P(i) and not replied(i):
                return False
        return True
    if pat == "bounded_existence":
        blocks, inside = 0, False
        for i in pos:
            if P(i) and not inside:
                blocks += 1
            inside = P(i)
        return blocks <= spec.count
    if pat == "transient":
        return P(spec.high)
    if pat == "recurrence":  # p at infinitely many positions: on a lasso, at a position of the part that repeats
        assert b is None, "a segment that ends has no 'infinitely often'"
        return any(P(i) for i in range(max(a, w.length - 1), w.horizon))
    raise ValueError(pat)


def holds(spec: Spec, w: Word, answered=None) -> bool:
    """Does the path satisfy the pattern under its scope (English definitions)."""
    if spec.scope == "globally":
        return _segment_holds(spec, w, 0, None, answered)
    if spec.scope == "before":
        end = _first(w, "r")
        return _segment_holds(spec, w, 0, end, answered)
    if spec.scope == "after":
        start = _first(w, "q")
        return True if start is None else _segment_holds(spec, w, start, None, answered)
    if spec.scope in ("in_mode", "after_mode"):
        return all(_segment_holds(spec, w, a, b, answered) for a, b in mode_segments(spec, w))
    if spec.scope in ("between", "after_until"):
        for i in range(w.length):
            if w("q", i) and not w("r", i):
                end = _first(w, "r", i)
                if end is None and spec.scope == "between":
                    continue
                if not _segment_holds(spec, w, i, end, answered):
                    return False
        return True
    raise ValueError(spec.scope)


# --- probabilities on trees ---------------------------------------------------------------------------


def horizon_for(t: Tree, extra: int) -> int:
    return _depth(t) + extra + 3


def _depth(t: Tree, n: int = 0) -> int:
    if t.is_leaf(n):
        return 0
    return 1 + max(_depth(t, c) for succ in t.children[n] for _, c in succ)


def optimum(t: Tree, indicator, direction: str | None, start: int = 0, prefix=None) -> Fraction:
    """max/min over policies of P(indicator(path)), on the subtree of `start` (prefix: labels before it)."""
    prefix = prefix or []

    def go(n: int, path: list[int]) -> Fraction:
        if t.is_leaf(n):
            return Fraction(1) if indicator(path + [n]) else Fraction(0)
        values = [sum((p * go(c, path + [n]) for p, c in succ), Fraction(0)) for succ in t.children[n]]
        return max(values) if direction in ("max", None) else min(values)

    return go(start, list(prefix))


def probability(t: Tree, spec: Spec, direction: str | None) -> Fraction:
    h = horizon_for(t, spec.extra)

    def indicator(path):
        return holds(spec, Word([t.labels[n] for n in path], h))

    return optimum(t, indicator, direction)


def _paths(t: Tree, node: int) -> list[list[int]]:
    """Every path of the subtree from node to a leaf, through every action and every outcome."""
    out = []

    def go(n, path):
        if t.is_leaf(n):
            out.append(path + [n])
            return
        for succ in t.children[n]:
            for _, c in succ:
                go(c, path + [n])

    go(node, [])
    return out


def per_trigger_probability(t: Tree, spec: Spec, inner_op: str, inner_value: Fraction, direction: str | None
                            ) -> Fraction:
    """Grunske/FRET reading: every trigger P is answered with probability ~ value, under every policy."""
    extra = (spec.high or 0) + (spec.low or 0) + (spec.count or 0)
    h = horizon_for(t, extra)

    def answered_at(node: int, end_prop: str | None) -> bool:
        """From `node`: P(the response comes, before end_prop if any) compared with the bound, for every policy; for
        a response invariance, P(s at the `count` positions from node on, up to end_prop if it comes first)."""
        def ind(path):
            w = Word([t.labels[n] for n in path], h)
            if spec.pattern == "response_invariance":
                for j in range(spec.count):
                    if end_prop and w(end_prop, j):
                        return True
                    if not w("s", j):
                        return False
                return True
            for j in range(h):
                if end_prop and w(end_prop, j):
                    return False
                if w("s", j) and _in_window(spec, j):
                    return True
                if spec.pattern == "constrained_response" and w("z", j):
                    return False
            return False
        lower = inner_op in (">=", ">")
        value = optimum(t, ind, "min" if lower else "max", start=node)
        return {">=": value >= inner_value, ">": value > inner_value, "<=": value <= inner_value,
                "<": value < inner_value}[inner_op]

    def node_at(path, i):
        return path[min(i, len(path) - 1)]

    def all_paths(node: int, check) -> bool:
        """Every path of the subtree (every action, every outcome) satisfies check(path from node)."""
        return all(check(p) for p in _paths(t, node))

    scope = spec.scope

    def indicator(path):
        w = Word([t.labels[n] for n in path], h)
        n = len(path)
        if scope == "globally":
            return all(not w("p", i) or answered_at(node_at(path, i), None) for i in range(n))
        if scope == "before":
            end = _first(w, "r")
            stop = n if end is None else min(end, n)
            return all(not w("p", i) or answered_at(node_at(path, i), "r") for i in range(stop))
        if scope == "after":
            def good_from(node):
                return all_paths(node, lambda sub: all(
                    not Word([t.labels[m] for m in sub], h)("p", i) or answered_at(node_at(sub, i), None)
                    for i in range(len(sub))))
            return all(not w("q", i) or good_from(node_at(path, i)) for i in range(n))
        if scope == "after_until":
            def good_until(node):
                def check(sub):
                    ws = Word([t.labels[m] for m in sub], h)
                    for j in range(len(sub)):
                        if ws("r", j):
                            return True
                        if ws("p", j) and not answered_at(node_at(sub, j), "r"):
                            return False
                    return True
                return all_paths(node, check)
            return all(not (w("q", i) and not w("r", i)) or good_until(node_at(path, i)) for i in range(n))
        raise ValueError(scope)

    return optimum(t, indicator, direction)


# --- rewards ----------------------------------------------------------------------------------------


INF = float("inf")


def expected_reward(t: Tree, kind: str, direction: str | None, target: str = "p", steps: int = 0):
    """R{"cost"} [F target] / [C<=k]; R{"level"} [I=k]; Storm's conventions for infinity."""
    def go(n: int, depth: int, reached: bool):
        here = target in t.labels[n]
        if kind == "reach":
            if here:
                return Fraction(0)
            if t.is_leaf(n):
                return INF
        if kind == "cumulative" and depth >= steps:
            return Fraction(0)
        if kind == "instant":
            if depth == steps:
                return Fraction(t.state_reward[n])
            if t.is_leaf(n):
                return Fraction(t.state_reward[n])
        if t.is_leaf(n):
            return Fraction(0)
        values = []
        for a, succ in enumerate(t.children[n]):
            r = Fraction(t.reward[n][a]) if kind != "instant" else Fraction(0)
            total = r
            for p, c in succ:
                v = go(c, depth + 1, reached)
                if v == INF:
                    total = INF
                    break
                total += p * v
            values.append(total)
        if direction in ("max", None):
            return max(values)
        return min(values)

    return go(0, 0, False)


@dataclass
class Case:
    """One random check: a tree, a spec, how it is read, and the reference value."""

    seed: int
    spec: Spec
    mdp: bool
    direction: str | None
    trigger: tuple[str, Fraction] | None = None
    tree: Tree = field(default=None, repr=False)


# --- issue 15: steps, cost bounds, conditional probabilities, sets of states -------------------------------------
# Each straight from its English reading, on the same trees (reward[n][a] is the "cost" of action a at node n).


def _choose(values: list, direction: str | None):
    return max(values) if direction in ("max", None) else min(values)


def initially(t: Tree, prop: str = "p") -> Fraction:
    """'Initially, P': P holds in the initial state."""
    return Fraction(1 if prop in t.labels[0] else 0)


def cost_bounded(t: Tree, target: str, limit: Fraction, direction: str | None, left: str | None = None) -> Fraction:
    """'target eventually holds before the cost accumulated exceeds limit' (with `left`: left holds until then):
    some position has target while the cost of the moves made so far is at most limit. (amarlc does not emit the
    until form: Storm 2.0's "p" U{"cost"}<=c "s" disagrees with this definition, it ignores the left side.)"""
    def go(n: int, acc: Fraction) -> Fraction:
        if acc > limit:
            return Fraction(0)  # costs are never negative: the bound is lost for good
        if target in t.labels[n]:
            return Fraction(1)
        if t.is_leaf(n) or (left is not None and left not in t.labels[n]):
            return Fraction(0)
        return _choose([sum((p * go(c, acc + t.reward[n][a]) for p, c in succ), Fraction(0))
                        for a, succ in enumerate(t.children[n])], direction)

    return go(0, Fraction(0))


def cost_reached(t: Tree, target: str, limit: Fraction, direction: str | None) -> Fraction:
    """'target eventually holds after the cost accumulated reaches limit': some position has target while the cost of
    the moves made so far is at least limit (Storm's F{"cost"}>=limit target)."""
    def go(n: int, acc: Fraction) -> Fraction:
        if target in t.labels[n] and acc >= limit:
            return Fraction(1)
        if t.is_leaf(n):  # the leaf loops forever at no cost: the cost stays below the limit
            return Fraction(0)
        return _choose([sum((p * go(c, acc + t.reward[n][a]) for p, c in succ), Fraction(0))
                        for a, succ in enumerate(t.children[n])], direction)

    return go(0, Fraction(0))


def expected_steps(t: Tree, target: str, direction: str | None):
    """'the expected number of steps until target': infinite under a policy that misses it with positive
    probability (a leaf loops forever), as Storm counts it."""
    def go(n: int):
        if target in t.labels[n]:
            return Fraction(0)
        if t.is_leaf(n):
            return INF
        values = []
        for succ in t.children[n]:
            total = Fraction(1)
            for p, c in succ:
                v = go(c)
                if v == INF:
                    total = INF
                    break
                total += p * v
            values.append(total)
        return _choose(values, direction)

    return go(0)


def _policies(t: Tree):
    """Every deterministic policy of a tree (a node fixes the history, so these are all the pure policies)."""
    choosers = [n for n in range(t.size) if len(t.children[n]) > 1]
    import itertools

    for picks in itertools.product(*[range(len(t.children[n])) for n in choosers]):
        yield dict(zip(choosers, picks))


def _reach(t: Tree, policy: dict, test) -> Fraction:
    """The probability, under a deterministic policy, that some node on the path satisfies test(set of labels
    seen so far)."""
    def go(n: int, seen: frozenset) -> Fraction:
        seen = seen | t.labels[n]
        if test(seen):
            return Fraction(1)
        if t.is_leaf(n):
            return Fraction(0)
        return sum((p * go(c, seen) for p, c in t.children[n][policy.get(n, 0)]), Fraction(0))

    return go(0, frozenset())


def conditional(t: Tree, goal: str, cond: str, direction: str | None) -> Fraction | None:
    """'the probability that goal eventually holds given that cond is reached': P(F goal & F cond) / P(F cond),
    optimised over the policies under which cond is reached with positive probability (the ratio is
    linear-fractional in each choice, so deterministic policies attain its extremes). None if no policy reaches
    cond."""
    best = None
    for policy in _policies(t):
        reach = _reach(t, policy, lambda seen: cond in seen)
        if reach == 0:
            continue
        value = _reach(t, policy, lambda seen: goal in seen and cond in seen) / reach
        best = value if best is None else (max(best, value) if direction in ("max", None) else min(best, value))
    return best


def from_states(t: Tree, where: str, inner, every: bool) -> bool:
    """'From every (some) state where `where` holds, inner': inner(n) is the requirement's verdict from node n;
    the states are those reachable from the root."""
    verdicts = [inner(n) for n in range(t.size) if where in t.labels[n]]  # every node of a tree is reachable
    return all(verdicts) if every else any(verdicts)


def reach_from(t: Tree, n: int, target: str, direction: str | None) -> Fraction:
    """max/min probability of eventually `target` from node n (its subtree)."""
    return optimum(t, lambda path: any(target in t.labels[m] for m in path), direction, start=n)


# --- a pattern in a mode scope, its probability per entry to the mode (probabilistic FRET) ----------------------------


def per_entry(t: Tree, spec: Spec, inner_op: str, inner_value: Fraction, direction: str | None) -> Fraction:
    """'In mode M, PATTERN with probability ~ v': at the first position of every stretch of the mode (in mode; after
    mode: at the first position after the first stretch), the probability that the pattern holds on that stretch
    (after mode: from there on) is ~ v under every policy from there; the value is the optimum over policies of the
    probability that every entry meets it (amarlc requires 1)."""
    h = horizon_for(t, spec.extra)
    lower = inner_op in (">=", ">")

    def met_from(node: int) -> bool:
        def ind(sub):
            w = Word([t.labels[n] for n in sub], h)
            end = _first_not(w, "q", 0) if spec.scope == "in_mode" else None
            return _segment_holds(spec, w, 0, end)
        value = optimum(t, ind, "min" if lower else "max", start=node)
        return {">=": value >= inner_value, ">": value > inner_value, "<=": value <= inner_value,
                "<": value < inner_value}[inner_op]

    def indicator(path):
        w = Word([t.labels[n] for n in path], h)
        return all(met_from(path[min(a, len(path) - 1)]) for a, _ in mode_segments(spec, w))

    return optimum(t, indicator, direction)


# --- events, mode scopes, windows on triggers: the per-trigger reading ---------------------------------------------


def per_trigger_general(t: Tree, spec: Spec, inner_op: str, inner_value: Fraction, direction: str | None
                        ) -> Fraction:
    """The per-trigger reading for every scope but between, straight from its definition: every trigger of a
    segment (`triggers`: events and windows) is answered with probability ~ value under every policy from the
    trigger on; for a scope that opens on a condition (after, after until, in mode, after mode), from each opening
    on every path (every policy). Independent of per_trigger_probability (the classic cells), which it also
    covers."""
    h = horizon_for(t, spec.extra)
    lower = inner_op in (">=", ">")

    def answered_at(node: int, end) -> bool:
        def ind(path):
            w = Word([t.labels[n] for n in path], h)
            if spec.pattern == "response_invariance":  # s at the `count` positions from here, or until the end comes
                for j in range(spec.count):
                    if end is not None and end(w, j):
                        return True
                    if not w("s", j):
                        return False
                return True
            for j in range(h):
                if end is not None and end(w, j):
                    return False
                if w("s", j) and _in_window(spec, j):
                    return True
                if spec.pattern == "constrained_response" and w("z", j):
                    return False
            return False
        value = optimum(t, ind, "min" if lower else "max", start=node)
        return {">=": value >= inner_value, ">": value > inner_value, "<=": value <= inner_value,
                "<": value < inner_value}[inner_op]

    def at(path, i):
        return path[min(i, len(path) - 1)]

    def segment_ok(path, b_of, end) -> bool:
        """Every trigger of the segment starting at path[0] (b_of(w): its end) is answered."""
        w = Word([t.labels[n] for n in path], h)
        return all(answered_at(at(path, i), end) for i in triggers(spec, w, 0, b_of(w)))

    def every_path(node, b_of, end) -> bool:
        return all(segment_ok(sub, b_of, end) for sub in _paths(t, node))

    never = lambda w: None  # noqa: E731
    until_r = lambda w: _first(w, "r")  # noqa: E731
    until_not_q = lambda w: _first_not(w, "q")  # noqa: E731
    end_r = lambda w, j: w("r", j)  # noqa: E731
    end_not_q = lambda w, j: not w("q", j)  # noqa: E731
    scope = spec.scope

    def indicator(path):
        w = Word([t.labels[n] for n in path], h)
        n = len(path)
        if scope == "globally":
            return segment_ok(path, never, None)
        if scope == "before":
            return segment_ok(path, until_r, end_r)
        if scope == "after":
            a = _first(w, "q")
            return a is None or every_path(at(path, a), never, None)
        if scope == "after_until":
            return all(every_path(at(path, i), until_r, end_r) for i in range(n) if w("q", i) and not w("r", i))
        if scope in ("in_mode", "after_mode"):
            segs = mode_segments(spec, w)
            if scope == "in_mode":
                return all(every_path(at(path, a), until_not_q, end_not_q) for a, _ in segs)
            return all(every_path(at(path, a), never, None) for a, _ in segs)
        raise ValueError(scope)

    return optimum(t, indicator, direction)
