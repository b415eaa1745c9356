"""The stochastic engine's greatest expected rewards (Rmax [F "end"]) against Storm's plain answer: random small
missions with damage and flags, each checked with `--engine search` and with Storm's sparse engine on the whole
model, every value and verdict compared; where the search answers, the optimum Storm finds is in its proven
interval and Storm's re-check of the found policy is the value reported. Also: a bound below the optimum (an
unsound one) is caught by the same comparison, missions whose agents can cycle (no visit cap: Storm's value is
infinite for a policy that never ends) are left to Storm, and a least expected reward that every policy makes
infinite is answered by the search (the mission can fail)."""

from __future__ import annotations

import math
import random
import re

import pytest
from helpers import EXAMPLES
from test_search import _same
from test_search_damage import _check, _domain, _in_interval, _random_models

from amarlc import pipeline
from amarlc.ir.formula import Atom
from amarlc.options import CompileOptions
from amarlc.search import stochastic
from amarlc.search.damage import Stochastic
from amarlc.search.stochastic import Objective


def _mission(rng: random.Random, capped: bool = True) -> str:
    need = rng.randint(1, 2)
    lines = ['mission "random" uses "random.domain"', f"G1: Every point shall be visited at least {need} times."]
    if capped:
        lines.append(f"G2: No point shall be visited more than {need + rng.randint(0, 1)} times.")
    lines += ["Q1: What is the maximum expected number of flags collected until the mission is over?",
              "Q2: What is the maximum expected battery until the mission is over?",
              "Q3: What is the maximum expected risk until the mission is over?",
              f"R1: The maximum expected battery until the mission is over shall be at least {rng.randint(4, 14)}.",
              f"R2: The expected number of flags collected until the mission is over shall be at least "
              f"{rng.choice(['1.5', '2.5', '2.9'])}.",
              "R3: Minimise the expected battery until the mission is complete.",
              "Q5: What is the maximum expected battery until the mission is complete?",
              "Q4: What is the maximum probability that eventually the mission is complete?"]
    return "\n".join(lines) + "\n"


def _write(folder, seed: int, capped: bool = True):
    rng = random.Random(seed)
    domain, locs = _domain(rng, rng.randint(3, 5))
    flags = rng.sample(locs, rng.randint(1, len(locs)))
    (folder / "random.domain").write_text(domain + f"flags at {', '.join(flags)}\n")
    path = folder / "random.req"
    path.write_text(_mission(rng, capped))
    return path


def _compare(tmp_path, seeds, encodings=("compact",), capped: bool = True) -> tuple[int, int]:
    """Every seed's requirements by search and by Storm; (greatest expected rewards answered by search, missions
    whose completion is uncertain)."""
    searched = uncertain = 0
    for seed in seeds:
        for encoding in encodings:
            folder = tmp_path / f"{seed}-{encoding}"
            folder.mkdir()
            path = _write(folder, seed, capped)
            context = f"seed {seed} ({encoding}):\n{path.read_text()}\n{(folder / 'random.domain').read_text()}"
            by_search = _check(path, engine="search", encoding=encoding)
            plain = {r.requirement.id: r for r in _check(path, engine="sparse", encoding=encoding).results}
            for r in by_search.results:
                if r.value is None and r.engine == "":
                    continue
                storm = plain[r.requirement.id]
                assert r.satisfied == storm.satisfied, (r.requirement.id, r.value, storm.value, r.method, context)
                assert _same(r.value, storm.value), (r.requirement.id, r.value, storm.value, r.method, context)
                if r.engine != "search" or r.lower is None:
                    continue
                if isinstance(r.value, float) and math.isinf(r.value):  # its note states no probability it lacks
                    assert not any("(the best is" in n or "(the least probability" in n for n in r.notes), r.notes
                _in_interval(r, storm.value, context)
                if "max" in r.requirement.formula and r.requirement.formula.startswith("R"):
                    searched += 1
            if 0 < plain["Q4"].value < 1:
                uncertain += 1
    return searched, uncertain


def test_the_greatest_expected_rewards_are_storms_on_small_missions_with_damage(tmp_path):
    searched, uncertain = _compare(tmp_path, range(5))
    assert searched >= 5 * 4 and uncertain >= 1, (searched, uncertain)


def test_the_trials_alone_give_storms_greatest_expected_rewards(tmp_path, monkeypatch):
    """The same missions with the trials (`stochastic._trials`) from the first expansion (these small models close
    within LAO*'s first 1,000 expansions, before the trials take over): every value and interval still Storm's."""
    runs = []
    trials = stochastic._trials
    monkeypatch.setattr(stochastic, "LAO_FIRST", 0)
    monkeypatch.setattr(stochastic, "_trials", lambda g, *a: runs.append(g.obj.kind) or trials(g, *a))
    searched, uncertain = _compare(tmp_path, range(5, 12))
    assert searched >= 7 * 4 and uncertain >= 1 and runs.count("rmax") >= 7 * 3, (searched, uncertain, runs)


@pytest.mark.slow
def test_the_greatest_expected_rewards_are_storms_on_random_missions_with_damage(tmp_path):
    """Both encodings (the engine reads the caps and flags from the model amarlc generates, whichever layout)."""
    seeds = range(5, 25)
    searched, uncertain = _compare(tmp_path, seeds, encodings=("compact", "thesis"))
    assert searched >= 2 * 4 * len(seeds) and uncertain >= len(seeds) // 3, (searched, uncertain)


def test_agents_that_can_cycle_are_left_to_storm(tmp_path):
    """No visit cap: a run may never end, and the engine does not search the maximum (every value is still Storm's);
    where a policy can move forever without damage, Storm's maximum is infinite."""
    _compare(tmp_path, range(3), capped=False)
    (tmp_path / "loop.domain").write_text('domain "loop"\nlocations a b c\ncost battery\nagent type robot\n'
                                          "agent r0: robot at a\nagents must move\nroute a <-> b: battery 1\n"
                                          "route b <-> c: battery 1, damage 0.1\n")
    path = tmp_path / "loop.req"
    path.write_text('mission "loop" uses "loop.domain"\nG1: c shall be visited at least 1 times.\n'
                    "Q1: What is the maximum expected battery until the mission is over?\n")
    rows = {r.requirement.id: r for r in _check(path, engine="search").results}
    storm = {r.requirement.id: r for r in _check(path, engine="sparse").results}
    assert rows["Q1"].engine != "search" and math.isinf(float(rows["Q1"].value)), rows["Q1"]
    assert math.isinf(float(storm["Q1"].value))


def _solved_with(path, structure: str, scale: float):
    prepared = pipeline.prepare(path, CompileOptions(engine="search", pictures=False, masks=False))
    problem = prepared.source.search_input()[0].problem
    st = Stochastic(problem, problem.encoded)
    obj = st.most(structure, Atom("end"))
    shrunk = Objective(obj.kind, obj.target, lambda s: scale * obj.heuristic(s), obj.structure)
    return stochastic.solve(st.model, shrunk, 10**5)


def test_an_unsound_bound_is_caught_by_storms_answer(tmp_path):
    """The comparison has teeth: the search run with the bound scaled below what can be collected (no longer an
    upper bound) proves an interval that misses Storm's optimum on some of these missions, while the real bound's
    interval contains it on every one."""
    missed = 0
    for seed in range(5):
        folder = tmp_path / str(seed)
        folder.mkdir()
        path = _write(folder, seed)
        optimum = next(r.value for r in _check(path, engine="sparse").results if r.requirement.id == "Q2")
        sound = _solved_with(path, "battery", 1.0)
        assert sound.lower - 1e-6 <= optimum <= sound.upper + 1e-6, (seed, sound.lower, sound.upper, optimum)
        unsound = _solved_with(path, "battery", 0.5)
        missed += not (unsound.lower - 1e-6 <= optimum <= unsound.upper + 1e-6)
    assert missed >= 1


def test_the_bound_for_flags_is_above_storms_value_in_every_state(tmp_path):
    """The upper bound of the greatest expected flags (`damage.Stochastic.most`: each flag not yet collected at most
    the chance that some undamaged agent still enters its location) is admissible: in every state of the model
    Storm builds, at least Storm's Rmax from that state (both encodings); and sharper than counting every flag not
    yet collected in many of them (damage and caps make the chance below 1), exact in some."""
    sharper = exact = 0
    for st, states, where in _random_models(tmp_path, _write, range(10), 'R{"goal"}max=? [F "end"]'):
        bound = st.most("goal", Atom("end")).heuristic
        flags = [i for i, n in enumerate(st.model.names) if n.startswith(("flag_", "goal"))]
        assert flags, st.model.names
        for state, value in states():
            h = bound(state)
            assert h >= value - 1e-9, (where, state, h, value)
            left = sum(1 for i in flags if not state[i])
            sharper += value < left and h < left - 1e-9
            exact += 0 < value < left and abs(h - value) <= 1e-9
    assert sharper > 100 and exact > 10, (sharper, exact)


def _infiltration(folder, cap: int) -> object:
    """The shipped infiltration with damage on its risky doors (the probability of its risk, as
    bench/damage_examples.py does), rooms capped at `cap` visits, asked the greatest expected flags."""
    text = (EXAMPLES / "infiltration" / "infiltration.domain").read_text()
    text = re.sub(r"^(route .*\brisk (\d*\.?\d+))\s*$", r"\1, damage \2", text, flags=re.M)
    assert text.count("damage") == 7
    (folder / "infiltration.domain").write_text(text)
    path = folder / "mission.req"
    path.write_text('mission "Infiltration" uses "infiltration.domain"\n'
                    "G1: At least 6 of the 9 flags shall be collected.\n"
                    f"G2: No room shall be visited more than {cap} times.\n"
                    "R3: What is the maximum expected number of flags collected until the mission is over?\n")
    return path


def test_infiltration_with_damage_has_its_greatest_expected_flags_by_search(tmp_path):
    """Three robots, rooms capped at 2 visits: the interval closes by the trials with the flags' bound (before them,
    LAO* alone had [8.91995, 8.97384] after its 5,000 expansions and the row went to Storm's whole model); the value
    is Storm's plain answer on the whole model, and Storm's re-check of the found policy."""
    path = _infiltration(tmp_path, 2)
    row = next(r for r in _check(path, engine="search").results if r.requirement.id == "R3")
    storm = next(r for r in _check(path, engine="sparse").results if r.requirement.id == "R3")
    assert row.engine == "search" and stochastic.close(row.lower, row.upper), (row.engine, row.lower, row.upper)
    assert _same(row.value, storm.value) and 8.9 < storm.value < 9, (row.value, storm.value)
    _in_interval(row, storm.value, "infiltration, cap 2")


@pytest.mark.slow
def test_infiltration_with_damage_as_shipped_has_its_greatest_expected_flags_by_search(tmp_path):
    """The shipped caps (3 visits): the search closes the interval (before, [8.93648, 8.99118] after 20,000
    expansions), so `check` answers every row without the whole model; Storm's plain answer on it (1.8 M states,
    about 0.7 GB) is the value."""
    path = _infiltration(tmp_path, 3)
    result = _check(path)
    row = next(r for r in result.results if r.requirement.id == "R3")
    assert row.engine == "search" and stochastic.close(row.lower, row.upper), (row.engine, row.lower, row.upper)
    assert all(r.engine in ("search", "") for r in result.results), [(r.requirement.id, r.engine) for r in
                                                                     result.results]
    storm = next(r for r in _check(path, engine="sparse").results if r.requirement.id == "R3")
    assert _same(row.value, storm.value), (row.value, storm.value)
    _in_interval(row, storm.value, "infiltration as shipped")
