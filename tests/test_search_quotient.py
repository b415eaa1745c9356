"""The stochastic engine's quotient (amarlc.search.explicit.quotient: an agent's codes that no guard, label or reward
tells apart, such as the places a damaged robot can stand, merged) against the plain model: on random small
missions with identical robots and damage (sorted and counted groups, both encodings), every reachable plain state
and its representative have the same labels, the same choices with the same rewards and the same distributions
over representatives (a probabilistic bisimulation); the engine on the quotient answers what Storm answers on the
plain model, and the policy it writes back is a policy of the plain model, which Storm re-checks."""

from __future__ import annotations

import random
from collections import Counter

import pytest
from test_search import _same

from amarlc import pipeline
from amarlc.options import CompileOptions
from amarlc.search import engine, stochastic
from amarlc.search.damage import Stochastic
from amarlc.search.explicit import compile_model, plain_policy, quotient
from amarlc.search.recheck import recheck_all
from amarlc.verify import verify as check_requirements


def _write(folder, seed: int):
    """A random small domain (3 or 4 locations, a hot zone whose routes can damage) with 1 to 5 identical robots,
    and a mission that can fail; some missions name one robot, or ask that no robot is ever damaged."""
    rng = random.Random(seed)
    n = rng.randint(3, 4)
    locs = [f"l{i}" for i in range(n)]
    hot = rng.sample(locs[1:], rng.randint(1, 2))
    edges = {tuple(sorted((locs[i], locs[rng.randrange(i)]))) for i in range(1, n)}
    for _ in range(rng.randint(0, n)):
        a, b = rng.sample(locs, 2)
        edges.add(tuple(sorted((a, b))))
    k = rng.choice([1, 2, 2, 3, 4, 5])
    lines = [f'domain "random {n}"', "locations " + " ".join(locs), "kind point: " + " ".join(locs),
             f"zone hot: {' '.join(hot)}", "cost battery", "agent type robot"]
    lines += [f"agent r{i}: robot at {rng.choice([x for x in locs if x not in hot])}" for i in range(k)]
    lines.append(rng.choice(["agents must move", "agents may stop"]))
    for a, b in sorted(edges):
        risky = a in hot or b in hot
        extra = f", risk 0.1, damage {rng.choice(['0.05', '0.2', '0.5'])}" if risky else ""
        if not risky and rng.random() < 0.3:
            extra = ", damage 0.1"
        lines.append(f"route {a} <-> {b}: battery {rng.randint(1, 3)}{extra}")
    (folder / "random.domain").write_text("\n".join(lines) + "\n")
    mission = ['mission "random" uses "random.domain"', "G1: Every point shall be visited at least 1 times.",
               f"G2: No point shall be visited more than {rng.randint(1, 2)} times."]
    if rng.random() < 0.7:
        mission.append("G3: When the mission is complete, no robot shall be in a hot zone.")
    mission += ["Q1: What is the maximum probability that eventually the mission is complete?",
                "R2: Minimise the expected battery until the mission is complete."]
    extra = rng.random()
    if extra < 0.2:
        mission.append(f"R4: r0 shall eventually be at {rng.choice(locs)}.")
    elif extra < 0.4:
        mission.append("R6: What is the maximum probability that eventually a robot is damaged?")
    path = folder / "random.req"
    path.write_text("\n".join(mission) + "\n")
    return path


def _models(path, encoding: str):
    prepared = pipeline.prepare(path, CompileOptions(encoding=encoding, pictures=False, masks=False))
    encoded = prepared.source.encoded
    plain = compile_model(encoded.ir)
    return prepared, plain, quotient(plain, encoded.groups, len(prepared.mission.domain.locations))


def _reachable(model):
    seen = {model.init}
    todo = [model.init]
    while todo:
        s = todo.pop()
        for _, outcomes in model.expand(s):
            for _, t in outcomes:
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
    return seen


def _step(model, s, canonical):
    """A state's choices as a multiset of (action, rewards, distribution over representatives)."""
    out = Counter()
    for action, outcomes in model.expand(s):
        dist = Counter()
        for p, t in outcomes:
            dist[canonical(t)] += round(p, 12)
        rewards = tuple(round(model.reward(r, action, s), 12) for r in sorted(model.rewards))
        out[(action, rewards, tuple(sorted(dist.items())))] += 1
    return out


def test_the_quotient_is_a_bisimulation_of_the_plain_model(tmp_path):
    merged = plain_total = reduced_total = 0
    for seed in range(12):
        for encoding in ("compact", "thesis"):
            folder = tmp_path / f"{seed}-{encoding}"
            folder.mkdir()
            path = _write(folder, seed)
            _, plain, reduced = _models(path, encoding)
            if reduced is plain:
                continue
            merged += 1
            canonical = reduced.canonical
            states = _reachable(plain)
            representatives = _reachable(reduced)
            assert all(canonical(c) == c for c in representatives), (seed, encoding)
            assert {canonical(s) for s in states} == representatives, (seed, encoding)
            for s in states:
                c = canonical(s)
                for name, label in plain.labels.items():
                    assert label(s) == label(c), (seed, encoding, name, s, c)
                assert _step(plain, s, canonical) == _step(reduced, c, canonical), (seed, encoding, s, c)
            plain_total += len(states)
            reduced_total += len(representatives)
    assert merged >= 6 and reduced_total < plain_total, (merged, reduced_total, plain_total)




def model_objective(search, req):
    return Stochastic(search.problem, search.encoded).probability(engine.requirement_formula(req).path.right)


def _answers(tmp_path, seeds) -> int:
    """The engine on the quotient against Storm on the plain model; its policies written for the plain model and
    re-checked there by Storm. Returns how many answers came from a quotient that merged something."""
    reduced_answers = 0
    for seed in seeds:
        folder = tmp_path / str(seed)
        folder.mkdir()
        path = _write(folder, seed)
        prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False))
        search = prepared.source.search_input()[0]
        reqs = [r for r in prepared.mission.requirements if r.id in ("Q1", "R6")]
        report = engine.answer(search.problem, reqs, 10**8)
        chains = recheck_all(search.model_text, search.encoded.ir, report.runs, reqs)
        storm = {r.requirement.id: r.value for r in check_requirements(
            pipeline.prepare(path, CompileOptions(engine="sparse", pictures=False, masks=False))).results}
        model = Stochastic(search.problem, search.encoded).model
        plain = model.plain or model
        for r in reqs:
            a = report.answers.get(r.id)
            if a is None:
                continue
            assert _same(a.value, storm[r.id]), (seed, r.id, a.value, storm[r.id], path.read_text())
            assert _same(chains[a.run].values[r.id], a.value), (seed, r.id)
            if model.plain is not None:
                reduced_answers += 1
        if model.plain is not None:
            # the policy written back names plain states only, each reachable in the plain model, from its start
            objective = model_objective(search, reqs[0])
            solved = stochastic.solve(model, objective, 10**5)
            written = plain_policy(model, solved.policy)
            assert set(written) <= _reachable(plain), seed
            assert not solved.policy or plain.init in written, seed
    return reduced_answers


def test_the_engine_on_the_quotient_answers_what_storm_answers_on_the_plain_model(tmp_path):
    assert _answers(tmp_path, range(6)) >= 3


@pytest.mark.slow
def test_the_engine_on_the_quotient_answers_what_storm_answers_on_more_missions(tmp_path):
    assert _answers(tmp_path, range(6, 30)) >= 12
