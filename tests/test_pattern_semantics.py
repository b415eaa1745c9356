"""Every pattern x scope x time bound of the catalogue, checked against an independent semantics.

For each cell, random tree MDPs and DTMCs with random labellings: the value Storm computes for
amarlc's formula must equal the reference value of the English path semantics (tests/reference.py),
computed exactly by backward induction. bench/semantics.py runs the same check on 10,000 cases.
"""

from __future__ import annotations

import random
import zlib
from fractions import Fraction

import pytest
import reference as ref

from amarlc import storm
from amarlc.diagnostics import UnsupportedError
from amarlc.front.patterns import (
    DURATIONS,
    MODE_SCOPES,
    PATTERNS,
    SCOPES,
    TRIGGER_PATTERNS,
    PatternSpec,
    path_formula,
    trigger_formula,
)
from amarlc.ir.formula import Atom, Bound, LongRun, Prob, Reward, Steps
from amarlc.ir.pctl import storm_text

TIMED = ("existence", "absence", "universality", "until", "response", "constrained_response")
# the patterns that take no time bound of their own: a time bound on them is refused (check_supported)
UNTIMED = ("response_invariance", "recurrence")
WINDOWS = {"none": (None, None), "within": (None, 2), "after": (2, None), "between": (1, 3)}


def cells():
    out = []
    for pattern in TIMED:
        for scope in SCOPES:
            for window in WINDOWS:
                out.append((pattern, scope, window, "run"))
    for scope in SCOPES:
        out.append(("precedence", scope, "none", "run"))
    out.append(("bounded_existence", "globally", "none", "run"))
    out.append(("transient", "globally", "exact", "run"))
    for scope in ("globally", "after"):  # infinitely often: scopes that never end
        out.append(("recurrence", scope, "none", "run"))
    for scope in SCOPES:
        if scope not in MODE_SCOPES:
            out.append(("response_invariance", scope, "none", "run"))
    for pattern in TRIGGER_PATTERNS:
        for scope in ("globally", "before", "after", "after_until"):
            for window in (WINDOWS if pattern not in UNTIMED else ["none"]):
                out.append((pattern, scope, window, "trigger"))
    return out


CELLS = cells()

# a window on where triggers (durations: stretches) start, the leading time phrase of a nested time bound
OUTER = {"within": (None, 3), "after": (1, None), "between": (1, 2), "start": (None, 0)}


def nested_cells():
    """Events ("pattern@event": the trigger is p becoming true), FRET's mode scopes, windows on triggers (a window
    is "inner/outer": the response's bound and the triggers' window), and the duration patterns."""
    out = []
    for pattern in TRIGGER_PATTERNS:
        for event in (False, True):
            for scope in SCOPES:
                for inner in (WINDOWS if pattern not in UNTIMED else ["none"]):
                    for outer in ("none", *OUTER):
                        if not event and outer == "none" and scope not in MODE_SCOPES:
                            continue  # a classic cell
                        name = pattern + ("@event" if event else "")
                        out.append((name, scope, f"{inner}/{outer}", "run"))
                        if scope != "between":
                            out.append((name, scope, f"{inner}/{outer}", "trigger"))
    for pattern in DURATIONS:
        for scope in SCOPES:
            for outer in ("none", *OUTER):
                out.append((pattern, scope, f"none/{outer}", "run"))
                if scope in MODE_SCOPES:  # per entry to the mode
                    out.append((pattern, scope, f"none/{outer}", "trigger"))
    # the other patterns in the mode scopes, over the whole run and per entry to the mode (probabilistic FRET)
    for pattern in ("existence", "absence", "universality", "until", "precedence"):
        for scope in MODE_SCOPES:
            for window in (WINDOWS if pattern != "precedence" else ["none"]):
                out.append((pattern, scope, window, "run"))
                out.append((pattern, scope, window, "trigger"))
    out.append(("recurrence", "after_mode", "none", "run"))
    out.append(("recurrence", "after_mode", "none", "trigger"))
    return out


NESTED_CELLS = nested_cells()


def spec_of(pattern, scope, window, rng) -> tuple[PatternSpec, ref.Spec]:
    pattern, _, event = pattern.partition("@")
    window, _, outer = window.partition("/")
    low, high = WINDOWS.get(window, (None, None))
    wlow, whigh = OUTER.get(outer, (None, None))
    if window == "exact":
        low = high = rng.randint(1, 3)
    count = rng.randint(0, 2) if pattern == "bounded_existence" else None
    if pattern in (*DURATIONS, "response_invariance"):
        count = rng.randint(1, 3)
    atoms = {name: Atom(name) for name in ref.PROPS}
    spec = PatternSpec(pattern, scope, p=atoms["p"], s=atoms["s"], z=atoms["z"],
                       q=atoms["q"] if scope in ("after", "between", "after_until", *MODE_SCOPES) else None,
                       r=atoms["r"] if scope in ("before", "between", "after_until") else None,
                       steps=Steps(low, high), count=count, event=bool(event), window=Steps(wlow, whigh))
    return spec, ref.Spec(pattern, scope, low, high, count, bool(event), wlow, whigh)


def storm_value(tree, mdp: bool, formula) -> float:
    program = storm.parse_prism(ref.to_prism(tree, mdp))
    prop = storm.parse_property(program, storm_text(formula))
    built = storm.build(program, [prop])
    result = storm.check(built, prop)
    assert result.error is None, (storm_text(formula), result.error)
    return result.value


def compare(cell, rng: random.Random, mdp: bool, tree, ops=(">=", "<=")):
    """(Storm's value, the reference value, the formula) for one cell on one random model."""
    pattern, scope, window, reading = cell
    direction = rng.choice(["max", "min"]) if mdp else None
    spec, rspec = spec_of(pattern, scope, window, rng)
    if reading == "trigger":
        op = rng.choice(ops)
        value = Fraction(rng.choice([1, 2, 3]), 4)
        formula = trigger_formula(spec, Bound(op, value), direction)
        if pattern.partition("@")[0] not in TRIGGER_PATTERNS:  # a mode scope: per entry (after mode: at the exit)
            expected = ref.per_entry(tree, rspec, op, value, direction)
        elif spec.nested:
            expected = ref.per_trigger_general(tree, rspec, op, value, direction)
        else:
            expected = ref.per_trigger_probability(tree, rspec, op, value, direction)
    else:
        formula = Prob(path_formula(spec), direction)
        expected = ref.probability(tree, rspec, direction)
    return storm_value(tree, mdp, formula), float(expected), formula


def run_cell(pattern, scope, window, reading, seed):
    rng = random.Random(seed)
    mdp = seed % 3 != 0
    tree = ref.random_tree(rng, depth=4, mdp=mdp)
    got, expected, formula = compare((pattern, scope, window, reading), rng, mdp, tree)
    assert got == pytest.approx(expected, abs=1e-9), (storm_text(formula), ref.to_prism(tree, mdp))


def cell_seed(seed: int, cell) -> int:
    return seed * 1000 + zlib.crc32("-".join(cell).encode()) % 997


# three random models per cell (seed % 3 == 0 is a DTMC, else an MDP maximising or minimising): the fast tier
# checks every cell on the first, the slow tier on the other two (each Storm build costs ~10 ms, whatever its size)
@pytest.mark.parametrize("pattern, scope, window, reading", CELLS, ids=["-".join(c) for c in CELLS])
def test_cell_matches_reference(pattern, scope, window, reading):
    run_cell(pattern, scope, window, reading, cell_seed(11, (pattern, scope, window, reading)))


@pytest.mark.slow
@pytest.mark.parametrize("pattern, scope, window, reading", CELLS, ids=["-".join(c) for c in CELLS])
def test_cell_matches_reference_on_two_more_models(pattern, scope, window, reading):
    for seed in (23, 37):
        run_cell(pattern, scope, window, reading, cell_seed(seed, (pattern, scope, window, reading)))


# a sample of the nested cells (events, mode scopes, windows, durations): bench/semantics.py draws from all of them
NESTED_SAMPLE = random.Random(15).sample(NESTED_CELLS, 120)


# the first half of the sample in the fast tier (it has every kind test_nested_sample_covers_every_new_reading asks
# for), the second half slow
@pytest.mark.parametrize("pattern, scope, window, reading",
                         [c if k < len(NESTED_SAMPLE) // 2 else pytest.param(*c, marks=pytest.mark.slow)
                          for k, c in enumerate(NESTED_SAMPLE)], ids=["-".join(c) for c in NESTED_SAMPLE])
def test_nested_cell_matches_reference(pattern, scope, window, reading):
    run_cell(pattern, scope, window, reading, 7000 + zlib.crc32("-".join((pattern, scope, window, reading)).encode())
             % 997)


def test_nested_sample_covers_every_new_reading():
    kinds = {(c[0].partition("@")[2] == "event", c[1] in MODE_SCOPES, "/" in c[2] and not c[2].endswith("/none"),
              c[0] in DURATIONS, c[3]) for c in NESTED_SAMPLE}
    assert any(k[0] for k in kinds) and any(k[1] for k in kinds) and any(k[2] for k in kinds)
    assert any(k[3] for k in kinds) and any(k[0] and k[4] == "trigger" for k in kinds)
    assert {c[0] for c in NESTED_SAMPLE} >= {"min_duration", "consecutive", "response@event"}


def test_at_least_200_cases_over_the_catalogue():
    assert len(CELLS) * 3 >= 200
    covered = {c[0] for c in CELLS} | {c[0].partition("@")[0] for c in NESTED_CELLS} | {"steady_state"}
    assert covered == set(PATTERNS)


@pytest.mark.parametrize("seed", range(8))
def test_steady_state_matches_reference(seed):
    rng = random.Random(seed)
    mdp = seed % 2 == 0
    tree = ref.random_tree(rng, mdp=mdp)
    direction = rng.choice(["max", "min"]) if mdp else None
    got = storm_value(tree, mdp, LongRun(Atom("p"), direction))
    expected = ref.optimum(tree, lambda path: "p" in tree.labels[path[-1]], direction)
    assert got == pytest.approx(float(expected), abs=1e-9)


@pytest.mark.parametrize("kind", ["reach", "cumulative", "instant"])
@pytest.mark.parametrize("seed", range(6))
def test_reward_patterns_match_reference(kind, seed):
    rng = random.Random(100 + seed)
    mdp = seed % 3 != 0
    tree = ref.random_tree(rng, mdp=mdp)
    direction = rng.choice(["max", "min"]) if mdp else None
    steps = rng.randint(1, 3)
    if kind == "reach":
        formula = Reward("cost", "reach", direction, target=Atom("p"))
    elif kind == "cumulative":
        formula = Reward("cost", "cumulative", direction, steps=steps)
    else:
        formula = Reward("level", "instant", direction, steps=steps)
    expected = ref.expected_reward(tree, kind, direction, "p", steps)
    got = storm_value(tree, mdp, formula)
    if expected == ref.INF:
        assert got == float("inf")
    else:
        assert got == pytest.approx(float(expected), abs=1e-9), storm_text(formula)


UNSUPPORTED = [
    (PatternSpec("response", "between"), True, "conditional probability"),
    (PatternSpec("precedence", "globally", steps=Steps(None, 3)), False, "time bound on precedence"),
    (PatternSpec("bounded_existence", "after", count=2), False, "global scope only"),
    (PatternSpec("transient", "before"), False, "has no scope"),
    (PatternSpec("existence", "globally"), True, "only response patterns"),
    (PatternSpec("existence", "between", q=Atom("q"), r=Atom("q")), False, "same condition"),
    (PatternSpec("existence", "globally", steps=Steps(4, 2)), False, "empty"),
]


@pytest.mark.parametrize("spec, per_trigger, message", UNSUPPORTED, ids=[u[2] for u in UNSUPPORTED])
def test_unsupported_cells_say_why(spec, per_trigger, message):
    with pytest.raises(UnsupportedError, match=message):
        if per_trigger:
            trigger_formula(spec, Bound(">=", Fraction(1, 2)), "max")
        else:
            path_formula(spec)
