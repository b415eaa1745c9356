"""The lexicographic corner on Storm's whole model (amarlc.storm.lexicographic_corner, StormScalarisation's
`lexicographic`): the greatest probability of completing, then the least cost among the policies that keep it,
against an exact reference on random tree MDPs (backward induction in fractions, tests/reference.py's trees),
against the search engine's corner on random small missions, and on the mission where a weighted sum took a
shortcut failing one run in 100,000 (issue 23)."""

from __future__ import annotations

import random
from fractions import Fraction

import pytest
from reference import random_tree, to_prism
from test_search_stochastic_front import _fronts, _lexicographic_corner

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify
from amarlc.synthesis.front import StormScalarisation

SHORTCUT_DOMAIN = ("locations l0 l1 l2\ncost battery\nagent r0 at l0\nagents must move\n"
                   "route s: l0 -> l2: battery 1, damage 0.00001\n"
                   "route a: l0 -> l1: battery 6\nroute b: l1 -> l2: battery 6\nroute c: l2 -> l0: battery 1\n")
SHORTCUT_BODY = ("G1: l2 shall be visited.\nG2: No location shall be visited more than 2 times.\n"
                 "G3: When the mission is complete, no robot shall be in l2.\n"
                 "T1: Trade off the probability of completing against battery.\n")


def _corner(front):
    return max(front.vertices, key=lambda v: (v.values["completion"], -v.values["battery"]))


def test_the_sparse_front_selects_the_policy_that_completes_surely(mission):
    """Fails before: with `--engine sparse` the completion extreme was the weighted sum with the battery at EPSILON,
    which took the shortcut (completion 0.99999, battery 1.99999), the front's only vertex, and the verdict was
    DO NOT DEPLOY although a policy completes surely (battery 13). Now the corner is Storm's lexicographic one and
    that policy is selected."""
    m = mission(SHORTCUT_DOMAIN, SHORTCUT_BODY)
    c = verify(prepare(m, CompileOptions(engine="sparse", storm_check=False, pictures=False)))
    f = c.front
    assert f is not None and f.stochastic
    corner = _corner(f)
    assert corner.values["completion"] == pytest.approx(1.0, abs=1e-9)
    assert corner.values["battery"] == pytest.approx(13.0, abs=1e-6)
    # an independent computation of the corner: a weighted sum far below any trade of completion against battery
    completion, battery = _lexicographic_corner(c)
    assert (corner.values["completion"], corner.values["battery"]) == pytest.approx((completion, battery), abs=1e-6)
    assert f.selected == corner.id and f.deploy
    assert all(holds for _, holds in corner.checks.values())
    assert len(f.vertices) == 2  # and the shortcut is the other vertex, the least battery
    assert min(v.values["battery"] for v in f.vertices) == pytest.approx(1.99999, abs=1e-6)


@pytest.mark.parametrize("seeds", [pytest.param(4, id="fast"), pytest.param(12, marks=pytest.mark.slow, id="slow")])
def test_the_sparse_corner_is_the_search_engines_on_random_missions(mission, seeds):
    """On the random small missions with damage, the sparse front's vertex most likely to complete has the search
    engine's lexicographic corner's values, and completes with Storm's greatest probability on its chain."""
    compared = 0
    for domain, by_storm, by_search in _fronts(mission, seeds):
        if by_storm.front is None or not by_storm.front.vertices:
            continue
        program = storm.parse_prism(by_storm.prism_text)
        pmax = storm.check(by_storm.checked.built, storm.parse_property(program, 'Pmax=? [F "done"]')).value
        sparse, search = _corner(by_storm.front), _corner(by_search.front)
        assert sparse.values["completion"] == pytest.approx(pmax, abs=1e-6), domain
        assert sparse.values["completion"] == pytest.approx(search.values["completion"], abs=1e-9), domain
        assert sparse.values["battery"] == pytest.approx(search.values["battery"], abs=1e-6), domain
        compared += 1
    assert compared >= seeds // 2, compared


def _labelled(tree) -> str:
    """The tree as PRISM with the front's labels: "done" at the leaves labelled p, "end" at every leaf."""
    leaves = [n for n in range(tree.size) if tree.is_leaf(n)]
    done = " | ".join(f"x={n}" for n in leaves if "p" in tree.labels[n]) or "false"
    return (to_prism(tree) + f'label "done" = {done};\n' +
            'label "end" = ' + " | ".join(f"x={n}" for n in leaves) + ";\n")


def _exact_corner(tree) -> tuple[Fraction, Fraction]:
    """Backward induction: the greatest probability of ending in a leaf labelled p, then the least expected cost
    among the actions that keep it (on a tree a node is its history: memoryless is every policy)."""
    memo: dict[int, tuple[Fraction, Fraction]] = {}

    def best(n: int) -> tuple[Fraction, Fraction]:
        if n in memo:
            return memo[n]
        if tree.is_leaf(n):
            memo[n] = (Fraction(1 if "p" in tree.labels[n] else 0), Fraction(0))
            return memo[n]
        options = []
        for a, succ in enumerate(tree.children[n]):
            p = sum((q * best(c)[0] for q, c in succ), Fraction(0))
            cost = tree.reward[n][a] + sum((q * best(c)[1] for q, c in succ), Fraction(0))
            options.append((p, cost))
        top = max(p for p, _ in options)
        memo[n] = (top, min(cost for p, cost in options if p == top))
        return memo[n]

    return best(0)


def test_the_corner_is_exact_on_random_trees():
    """Storm's corner on random tree MDPs is the exact lexicographic optimum (ties of the greatest probability are
    common: subtrees that complete surely or never), and its policy is a scheduler of the whole model."""
    rng = random.Random(29)
    differ = 0
    for _ in range(30):
        tree = random_tree(rng, depth=5, density=0.5)
        program = storm.parse_prism(_labelled(tree))
        props = [storm.parse_property(program, 'Pmax=? [F "done"]'),
                 storm.parse_property(program, 'R{"cost"}min=? [F "end"]')]
        built = storm.build(program, props, full=True)
        lengths, columns, probabilities = storm.transitions(built)  # the matrix read entry by entry, as row by row
        matrix = built.model.transition_matrix
        rows = [r for r, n in enumerate(lengths) for _ in range(n)]
        assert [(r, int(c), float(p)) for r, c, p in zip(rows, columns, probabilities, strict=True)] == \
            [(r, e.column, e.value) for r in range(built.model.nr_choices) for e in matrix.get_row(r)]
        probability, cost = _exact_corner(tree)
        corner = storm.lexicographic_corner(built, program, storm.reward_vector(built, "cost"), "done", "end")
        assert corner.policy is not None, corner.why
        assert corner.pmax == pytest.approx(float(probability), abs=1e-6)
        assert corner.probability == pytest.approx(float(probability), abs=1e-6)
        chain = storm.induced_chain(built, corner.policy)
        assert storm.check(chain, storm.parse_property(program, 'R{"cost"}=? [F "end"]')).value == \
            pytest.approx(float(cost), abs=1e-6)
        least = storm.check(built, props[1]).value  # the least cost, completing or not
        differ += least < float(cost) - 1e-9
    assert differ >= 3, differ  # the corner is not merely the least cost


REFUSED = """mdp
module m
  x : [0..3] init 0;
  [go]   x=0 -> 0.5:(x'=1) + 0.5:(x'=2);
  [quit] x=0 -> (x'=3);
  [over] x=1 | x=3 -> true;
  [wait] x=2 -> true;
endmodule
label "done" = x=1;
label "end" = x=1 | x=3;
rewards "cost"
  [go] true : 1;
endrewards
"""


def test_a_corner_no_ending_policy_attains_is_refused():
    """The greatest probability of completing (0.5, by going) is kept only by policies that may wait forever: no
    policy of tight choices ends surely, so there is no lexicographic corner (the weighted sum is solved instead),
    rather than one that does not attain it."""
    program = storm.parse_prism(REFUSED)
    props = [storm.parse_property(program, 'Pmax=? [F "done"]'),
             storm.parse_property(program, 'R{"cost"}min=? [F "end"]')]
    built = storm.build(program, props, full=True)
    corner = storm.lexicographic_corner(built, program, storm.reward_vector(built, "cost"), "done", "end")
    assert corner.policy is None
    assert corner.pmax == pytest.approx(0.5, abs=1e-9)
    assert "reaches \"end\" with probability 1" in corner.why


def test_the_hook_offers_only_the_completion_extreme(mission):
    """Another objective's extreme, and a deterministic front's, are the weighted sums as before."""
    m = mission(SHORTCUT_DOMAIN, SHORTCUT_BODY)
    c = verify(prepare(m, CompileOptions(engine="sparse", storm_check=False, pictures=False)))
    backend = StormScalarisation.__new__(StormScalarisation)
    backend.stochastic, backend.objectives = True, c.front.objectives
    assert backend.lexicographic(1, [-1.0, 1e-4]) is None  # the battery's extreme
    backend.stochastic = False
    assert backend.lexicographic(0, [-1.0, 1e-4]) is None


def test_a_refused_corner_is_said_in_the_method():
    """When Storm has no lexicographic corner the extreme is a weighted sum, and the front's method says so (it does
    not claim Storm's greatest probability)."""
    backend = StormScalarisation.__new__(StormScalarisation)
    backend.corner = None
    assert backend.method == StormScalarisation.BASE
    program = storm.parse_prism(REFUSED)
    props = [storm.parse_property(program, 'Pmax=? [F "done"]'),
             storm.parse_property(program, 'R{"cost"}min=? [F "end"]')]
    built = storm.build(program, props, full=True)
    backend.corner = storm.lexicographic_corner(built, program, storm.reward_vector(built, "cost"), "done", "end")
    assert "not the lexicographic corner" in backend.method and "greatest probability of completing is 0.5" in \
        backend.method
