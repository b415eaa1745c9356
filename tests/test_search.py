"""The search engine against Storm's plain answer: random small deterministic missions, each checked with
`--engine search` and with Storm's sparse engine on the whole model (both encodings), every requirement's value
compared, the Pareto fronts compared, and the state count (amarlc.search.estimate) compared with Storm's.
Also the limits from the command line: a model over --max-states or --memory is refused before it is built,
with what to change, and nothing is written."""

from __future__ import annotations

import math
import random
import subprocess
import sys
import textwrap

import pytest
from helpers import EXAMPLES

from amarlc import pipeline
from amarlc.options import CompileOptions
from amarlc.search.estimate import count, static_bound
from amarlc.search.problem import build_problem
from amarlc.synthesis import synthesise
from amarlc.verify import verify as check_requirements

SEEDS = range(14)


def _domain(rng: random.Random, n: int) -> tuple[str, list[str], str, bool]:
    """A random connected domain of n locations: (text, locations, hot location, several agent types)."""
    locs = [f"l{i}" for i in range(n)]
    hot = rng.choice(locs[1:])
    edges = {tuple(sorted((locs[i], locs[rng.randrange(i)]))) for i in range(1, n)}  # a spanning tree
    for _ in range(rng.randint(0, n)):
        a, b = rng.sample(locs, 2)
        edges.add(tuple(sorted((a, b))))
    two_types = rng.random() < 0.25
    k = rng.randint(1, 3)
    lines = [f'domain "random {n}"', "locations " + " ".join(locs), "kind point: " + " ".join(locs),
             f"zone hot: {hot}", "cost battery"]
    if two_types:
        lines += ["agent type light: battery * 0.5", "agent type heavy: battery * 2"]
        types = ["light", "heavy"]
    else:
        lines += ["agent type robot"]
        types = ["robot"]
    for i in range(k):
        lines.append(f"agent r{i}: {types[i % len(types)]} at {rng.choice([x for x in locs if x != hot])}")
    lines.append(rng.choice(["agents must move", "agents may stop"]))
    for a, b in sorted(edges):
        risk = f", risk {rng.choice(['0.05', '0.1', '0.02'])}" if hot in (a, b) else ""
        arrow = "<->" if rng.random() < 0.8 else "->"
        lines.append(f"route {a} {arrow} {b}: battery {rng.randint(1, 4)}{risk}")
        if arrow == "->":
            lines.append(f"route {b} -> {a}: battery {rng.randint(1, 4)}{risk}")
    if rng.random() < 0.4:
        lines.append("flags at " + ", ".join(rng.sample(locs, 2)))
    return "\n".join(lines) + "\n", locs, hot, two_types


def _mission(rng: random.Random, locs: list[str], hot: str, flags: bool) -> str:
    need = rng.randint(1, 2)
    lines = ['mission "random" uses "random.domain"']
    if flags and rng.random() < 0.5:
        lines.append("G1: At least 1 of the 2 flags shall be collected.")
    else:
        lines.append(f"G1: Every point shall be visited at least {need} times.")
    if rng.random() < 0.7:
        lines.append(f"G2: No point shall be visited more than {need + rng.randint(0, 1)} times.")
    if rng.random() < 0.6:
        lines.append("G3: When the mission is complete, no robot shall be in a hot zone.")
    lines += ["R1: Minimise the expected battery until the mission is complete.",
              "R2: Minimise the expected risk until the mission is complete."]
    extra = rng.sample([
        f"R3: r0 shall eventually be at {rng.choice(locs)}.",
        "R4: r0 shall never be in a hot zone.",
        f"R5: The mission shall be complete within {rng.randint(3, 9)} steps with probability at least 0.9.",
        "R6: The expected risk until the mission is complete shall be at most 0.1.",
        'R7: PCTL R{"battery"}min=? [F "G1"]',
        f"R8: The expected battery until r0 is at {rng.choice(locs)} shall be at most 6.",
    ], 3)
    lines += extra
    lines += ["T1: Trade off battery against risk.",
              "S1: Select the policy with the least battery whose risk is at most 0.2."]
    return "\n".join(lines) + "\n"


def _write(tmp_path, seed: int):
    rng = random.Random(seed)
    domain, locs, hot, _ = _domain(rng, rng.randint(3, 5))
    (tmp_path / "random.domain").write_text(domain)
    mission = _mission(rng, locs, hot, "flags at" in domain)
    path = tmp_path / "random.req"
    path.write_text(mission)
    return path


def _synthesise(path, **options):
    options = CompileOptions(pictures=False, masks=False, storm_check=False, **options)
    prepared = pipeline.prepare(path, options)
    return synthesise(check_requirements(prepared, True))


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    a, b = float(a), float(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-6 * max(1.0, abs(b))


def _front(s) -> list[tuple[float, ...]]:
    """The front's extreme points: a vertex on the segment between two others (a tie of the weighted sums,
    which each engine may break its own way) is left out."""
    if s.front is None:
        return []
    names = [o.name for o in s.front.objectives]
    points = sorted({tuple(round(float(v.values[n]), 6) for n in names) for v in s.front.vertices})
    if len(names) != 2:
        return points
    extreme = []
    for p in points:
        while len(extreme) >= 2:
            (x0, y0), (x1, y1) = extreme[-2], extreme[-1]
            if (x1 - x0) * (p[1] - y0) - (y1 - y0) * (p[0] - x0) > 1e-9:
                break  # a strict turn: the middle point is extreme
            extreme.pop()
        extreme.append(p)
    return extreme


@pytest.mark.slow
def test_search_answers_what_storm_answers_on_random_missions(tmp_path):
    """Every requirement the search engine answers has Storm's value on the whole model (compact and thesis
    encodings); the Pareto fronts have the same vertices; the count before building is Storm's state count.
    Across the missions every method of the engine is used, so each one is compared."""
    methods: set[str] = set()
    searched = fronts = 0
    for seed in SEEDS:
        folder = tmp_path / str(seed)
        folder.mkdir()
        path = _write(folder, seed)
        context = f"seed {seed}:\n{path.read_text()}\n{(folder / 'random.domain').read_text()}"
        by_search = _synthesise(path, engine="search")
        by_storm = _synthesise(path, engine="sparse")
        thesis = _synthesise(path, engine="sparse", encoding="thesis") if seed % 3 == 0 else None
        plain = {r.requirement.id: r for r in by_storm.checked.results}
        for r in by_search.checked.results:
            if r.value is None and r.engine == "":
                continue
            assert _same(r.value, plain[r.requirement.id].value), (r.requirement.id, r.engine, r.method, context)
            assert r.satisfied == plain[r.requirement.id].satisfied, (r.requirement.id, context)
            if thesis is not None:
                other = next(x for x in thesis.checked.results if x.requirement.id == r.requirement.id)
                assert _same(r.value, other.value), (r.requirement.id, "thesis", context)
            if r.engine == "search":
                searched += 1
                methods.add(r.method.split(" (")[-1].rstrip(")") if "(" in r.method else r.method)
                if r.recheck is not None and not isinstance(r.value, bool) and not math.isinf(float(r.value)) \
                        and "witness" not in r.method and "violat" not in r.method:
                    assert _same(r.recheck.value, r.value), (r.requirement.id, context)
        assert _front(by_search) == _front(by_storm), context
        if by_search.front is not None and "search engine" in by_search.front.method:
            fronts += 1
        prepared = by_storm.checked.prepared
        encoded = prepared.source.encoded
        problem = build_problem(prepared.mission, encoded)
        size = count(problem, encoded, 10**7, static_bound(encoded, prepared.mission))
        assert (size.states, size.choices) == (by_storm.checked.size.states, by_storm.checked.size.choices), context
        assert size.states <= size.bound
    assert searched >= 4 * len(SEEDS) and fronts >= len(SEEDS) // 3, (searched, fronts)
    joined = " | ".join(sorted(methods))
    for method in ("minimum-cost flow", "A*", "by construction", "witness"):
        assert method in joined, (method, joined)


# --- limits from the command line ----------------------------------------------------------------------

SMALL = """
    domain "small"
    locations a b c d
    kind point: a b c d
    zone hot: c
    cost battery
    agent type robot
    agent r0: robot at a
    agent r1: robot at a
    route a <-> b: battery 1
    route b <-> c: battery 2, risk 0.1
    route a <-> d: battery 3
    route d <-> c: battery 1, risk 0.05
"""

MISSION = """
    mission "small" uses "small.domain"
    G1: Every point shall be visited at least 2 times.
    G2: No point shall be visited more than 3 times.
    R1: Minimise the expected battery until the mission is complete.
    R2: PCTL Pmax=? [ !"G2" U "done" ]
    T1: Trade off battery against risk.
"""


def _small(tmp_path):
    (tmp_path / "small.domain").write_text(textwrap.dedent(SMALL).lstrip())
    path = tmp_path / "m.req"
    path.write_text(textwrap.dedent(MISSION).lstrip())
    return path


def test_a_model_over_max_states_is_refused_before_it_is_built_with_what_to_change(tmp_path, cli):
    path = _small(tmp_path)
    out = tmp_path / "out"
    r = cli("compile", path, "--engine", "sparse", "--max-states", "50", "-o", out)
    assert r.exit_code == 2, r.output
    assert "error[E0702]: the model is too large to build" in r.output, r.output
    assert "more than --max-states allows (50)" in r.output
    assert "ask for fewer visits" in r.output and "raise --max-states / --memory" in r.output
    assert "Traceback" not in r.output and "building the model (" not in r.output
    assert not out.exists()
    # the same model within the limit is built and checked
    ok = cli("check", path, "--engine", "sparse", "--max-states", "100000")
    assert ok.exit_code in (0, 1), ok.output


def test_a_refusal_names_the_search_engine_and_what_needs_storm(tmp_path, cli):
    """R2 (until with a left side) needs Storm: the refusal says the search engine answers the others, and
    which requirement needs Storm."""
    path = _small(tmp_path)
    r = cli("check", path, "--engine", "sparse", "--memory", "256", "--max-states", "10")
    assert r.exit_code == 2 and "error[E0702]" in r.output, r.output
    assert "`--engine search` answers the other requirements" in r.output and "R2 needs Storm" in r.output, r.output


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True)


@pytest.mark.slow
def test_map_c_three_visits_is_refused_with_what_to_change_never_killed():
    """The issue's example: map C with three visits (at most 7e10 states). Storm's engine is refused at once
    (its states counted up to the limit, not built); with too little memory for the search's budget too,
    `auto` searches within that budget and then refuses, naming what needs Storm and what to change."""
    mission = EXAMPLES / "map-c" / "mission-3-visits.req"
    r = _cli("check", mission, "--engine", "sparse", "--memory", "2048")
    assert r.returncode == 2, r.stderr
    assert "error[E0702]: the model is too large to build: it has more than" in r.stderr
    assert "ask for fewer visits" in r.stderr and "--engine search" in r.stderr
    assert "Traceback" not in r.stderr and "building the model (" not in r.stderr
    r = _cli("check", mission, "--memory", "700")
    assert r.returncode == 2, r.stderr
    assert "answering by search" in r.stderr and "error[E0702]" in r.stderr
    assert "the search engine answered what it could; R1, mission, G1, G3 need Storm (the search explored" \
        in r.stderr and "more --memory gives the search a larger budget" in r.stderr
