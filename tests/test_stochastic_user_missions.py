"""A user's review of missions that can fail (issue 23), with Storm as the judge: small missions written by hand
(both encodings; one to three robots, `agents may stop` or not, damage on some routes, visit counts, "until the mission is
complete" and "until it is over", probability bounds that hold, fail or sit on the optimum, "there is a policy",
"under every policy ... never", trade-offs and selections naming the probability of completing), each checked by
the search engine and by Storm's sparse engine on the whole model. Every verdict is Storm's; every value the search
gives is the value of the policy Storm re-checks, Storm's optimum lies in the interval it proves, and where that
interval is closed the value is Storm's."""

from __future__ import annotations

import math

import pytest

from amarlc.diagnostics import AmarlcError
from amarlc.pipeline import CompileOptions, prepare, verify
from amarlc.verify import verify as check_requirements

FORD = """domain "two robots, a ford"
locations camp river ford hill
zone wet: ford
cost battery
agent type robot
agent r0: robot at camp
agent r1: robot at hill
agents may stop
route camp <-> river: battery 2
route river <-> ford: battery 1, risk 0.1, damage 0.15
route ford <-> hill: battery 1, risk 0.1, damage 0.05
route camp <-> hill: battery 6
"""

MISSIONS = {
    # one robot; a safe long way and a damaging bridge; a goal visited twice; costs until complete and until over
    "bridge": ("""domain "one robot, a risky bridge"
locations base yard bridge depot
cost battery
agent type robot
agent r0: robot at base
agents may stop
route base <-> yard: battery 2
route yard <-> depot: battery 5
route base <-> bridge: battery 1, risk 0.1, damage 0.1
route bridge <-> depot: battery 1, risk 0.1, damage 0.2
""", """G1: depot shall be visited at least 2 times.
G2: When the mission is complete, no robot shall be in bridge.
Q1: What is the maximum probability that the mission is complete?
R1: The mission shall be complete with probability at least 0.9.
R2: Minimise the expected battery until the mission is over.
R3: The expected risk until the mission is over shall be at most 0.5.
R4: r0 shall eventually be at depot with probability at least 0.99.
R5: Minimise the expected battery until the mission is complete.
"""),
    # two robots that must move, caps; completion 0.9 fails "there is a policy ... at least 0.95"; a cost until
    # complete is infinite
    "ring": ("""domain "two robots on a ring"
locations a b c d
zone hot: c
cost battery
agent type robot
agent r0: robot at a
agent r1: robot at b
agents must move
route a <-> b: battery 1
route b <-> c: battery 2, risk 0.1, damage 0.1
route c <-> d: battery 2, risk 0.1, damage 0.3
route d <-> a: battery 3
""", """G1: Every location shall be visited at least 1 times.
G2: No location shall be visited more than 2 times.
G3: When the mission is complete, no robot shall be in a hot zone.
Q1: What is the maximum probability that the mission is complete?
R1: There is a policy under which the probability that the mission is complete is at least 0.95.
R2: Minimise the expected battery until the mission is complete.
R3: The expected risk until the mission is over shall be at most 0.15.
R4: Minimise the expected battery until the mission is over.
"""),
    # three robots that may stop; a trade-off and a selection bounding the probability of completing
    "passes": ("""domain "three robots, two passes"
locations dock hall lab vault
zone danger: vault
cost battery
agent type robot
agent r0: robot at dock
agent r1: robot at dock
agent r2: robot at hall
agents may stop
route dock <-> hall: battery 1
route hall <-> lab: battery 2
route lab -> vault: battery 1, risk 0.05, damage 0.05
route vault -> lab: battery 1, risk 0.05, damage 0.05
route hall <-> vault: battery 4, risk 0.2, damage 0.2
""", """G1: vault shall be visited at least 2 times.
G2: lab shall be visited.
G3: When the mission is complete, no robot shall be in a danger zone.
R1: The mission shall be complete with probability at least 0.8.
R2: What is the maximum probability that the mission is complete?
R3: The expected battery until the mission is over shall be at most 20.
T1: Trade off the probability of completing against battery.
S1: Select the policy with the least battery whose probability of completing is at least 0.85.
"""),
    # bounds on the optimum 0.9 itself: at least 0.9 holds, at least 0.9000001 and greater than 0.9 fail
    "borderline": ("""domain "one way in"
locations start gate goal
cost battery
agent type robot
agent r0: robot at start
agents may stop
route start <-> gate: battery 1
route gate -> goal: battery 1, damage 0.1
route goal -> gate: battery 1
""", """G1: goal shall be visited.
G2: When the mission is complete, no robot shall be in goal.
R1: The mission shall be complete with probability at least 0.9.
R2: The mission shall be complete with probability at least 0.9000001.
R3: The mission shall be complete with probability greater than 0.9.
R4: What is the maximum probability that the mission is complete?
R5: Minimise the expected battery until the mission is over.
R6: No robot shall ever be damaged with probability at least 0.9.
"""),
    # flags in damaging rooms: the most flags until over, the least risk until complete
    "flags": ("""domain "flags in risky rooms"
locations S A B C
cost battery
agent type robot
agent r1: robot at S
agent r2: robot at S
agents may stop
route S <-> A: battery 2, risk 0.1, damage 0.1
route S <-> B: battery 3
route B <-> C: battery 2, risk 0.2, damage 0.25
route A <-> C: battery 4, risk 0.1, damage 0.1
flags at A, B, C
""", """G1: At least 2 of the 3 flags shall be collected.
G2: No room shall be visited more than 2 times.
R1: What is the maximum expected number of flags collected until the mission is over?
R2: Minimise the expected risk until the mission is complete.
R3: The mission shall be complete with probability at least 0.95.
R4: Minimise the expected battery until the mission is over.
R5: r1 shall never be in C.
"""),
    # one robot that must move, every point three times: completion 0.849, a bound until over that holds
    "patrol": ("""domain "a patrol of three"
locations p0 p1 p2
kind point: p0 p1 p2
zone hot: p2
cost battery
agent type robot
agent r0: robot at p0
agents must move
route p0 <-> p1: battery 1
route p1 <-> p2: battery 2, risk 0.1, damage 0.02
route p0 <-> p2: battery 3, risk 0.1, damage 0.05
""", """G1: Every point shall be visited at least 3 times.
G2: No point shall be visited more than 3 times.
G3: When the mission is complete, no robot shall be in a hot zone.
Q1: What is the maximum probability that the mission is complete?
R1: The expected battery until the mission is over shall be at most 10.
R2: The expected risk until the mission is over shall be at most 0.5.
R3: The mission shall be complete with probability at least 0.84942578.
R4: Minimise the expected battery until the mission is complete.
T1: Trade off the probability of completing against battery.
"""),
    # a damaging short cut; the selection bounds the battery and maximises the probability of completing
    "short cut": ("""domain "a short cut"
locations home mid far
cost battery
agent type robot
agent r0: robot at home
agent r1: robot at home
agents may stop
route home <-> mid: battery 2
route mid <-> far: battery 3
route cut: home -> far: battery 1, damage 0.2
route far -> home: battery 2, damage 0.1
""", """G1: far shall be visited at least 2 times.
G2: When the mission is complete, no robot shall be in far.
R1: What is the maximum probability that the mission is complete?
R2: The mission shall be complete with probability at least 0.5.
T1: Trade off the probability of completing against battery.
S1: Select the policy with the highest probability of completing whose battery is at most 6.
"""),
    # two agent types, the forklift's damage doubled; completion 0.900125 fails at least 0.99
    "cold": ("""domain "pickers and a forklift"
locations dock aisle cold
zone freezer: cold
cost battery
agent type picker
agent type forklift: battery * 2, damage * 2
agent p1: picker at dock
agent f1: forklift at aisle
agents must move
route dock <-> aisle: battery 1
route aisle <-> cold: battery 2, risk 0.1, damage 0.1
route dock <-> cold: battery 4, risk 0.05, damage 0.05
""", """G1: cold shall be visited at least 2 times.
G2: No location shall be visited more than 3 times.
G3: When the mission is complete, no robot shall be in the freezer.
R1: The mission shall be complete with probability at least 0.99.
R2: What is the maximum probability that the mission is complete?
R3: p1 shall never be in cold with probability at least 0.5.
R4: Minimise the expected battery until the mission is over.
R5: The expected risk until the mission is complete shall be at most 0.3.
"""),
    # "never", under every policy (Pmin [G !X], searched as 1 - Pmax [F X])
    "ford": (FORD, """G1: ford shall be visited at least 2 times.
G2: No location shall be visited more than 3 times.
G3: When the mission is complete, no robot shall be in a wet zone.
R1: The mission shall be complete with probability at least 0.75.
R2: What is the maximum probability that the mission is complete?
R3: r0 shall never be in ford with probability at least 0.1 under every policy.
R4: Minimise the expected risk until the mission is over.
T1: Trade off the probability of completing against battery.
S1: Select the policy with the least battery whose probability of completing is at least 0.75.
"""),
    "ford, never": (FORD, """G1: ford shall be visited.
G2: No location shall be visited more than 2 times.
R1: No robot shall ever be damaged with probability at least 0.8 under every policy.
R2: r1 shall never be in ford with probability at least 0.5 under every policy.
R3: What is the minimum probability that r0 will never be in river?
R4: The mission shall be complete with probability at least 0.9.
"""),
}


def _close(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def _options(engine: str, encoding: str = "compact") -> CompileOptions:
    return CompileOptions(engine=engine, storm_check=False, pictures=False, masks=False, encoding=encoding)


def _compare(path, encoding: str = "compact") -> int:
    """Every requirement of the mission by search and by Storm's whole model: the search's rows that answer (the
    others are Storm's) against Storm's; how many rows the search answered."""
    by_search = check_requirements(prepare(path, _options("search", encoding)))
    by_storm = {r.requirement.id: r for r in check_requirements(prepare(path, _options("sparse", encoding))).results}
    searched = 0
    for r in by_search.results:
        storm = by_storm[r.requirement.id]
        rid = r.requirement.id
        assert r.satisfied == storm.satisfied, (rid, r.value, storm.value, r.method, r.notes)
        if r.value is None or isinstance(r.value, bool):
            assert r.value == storm.value, rid
            continue
        if r.engine != "search":
            assert _close(r.value, storm.value), (rid, r.value, storm.value)
            continue
        searched += 1
        if "by construction" in r.method:
            assert _close(r.value, storm.value), rid
            continue
        assert r.recheck is not None and _close(r.recheck.value, r.value), (rid, r.value)  # Storm on its policy
        lower, upper, optimum = r.lower, r.upper, float(storm.value)
        assert lower is not None and upper is not None, rid
        assert lower - 1e-6 * max(1.0, abs(lower)) <= optimum <= upper + 1e-6 * max(1.0, abs(upper)) or (
            math.isinf(optimum) and math.isinf(upper)), (rid, lower, upper, optimum)
        if _close(lower, upper):
            assert _close(r.value, optimum), (rid, r.value, optimum)
    return searched


# how many rows the search answers itself (the others Storm answers): on "passes" and "short cut" the probabilities'
# search stops with [0, optimum] (the upper bound's greedy choices cycle where agents may go back and forth, an end
# component), so Storm answers them; "short cut" as a whole is Storm's
SEARCHED = {"borderline": 4, "bridge": 9, "cold": 8, "flags": 7, "ford": 8, "ford, never": 7, "passes": 2,
            "patrol": 9, "ring": 8, "short cut": 0}


@pytest.mark.parametrize("encoding", ["compact", "thesis"])
@pytest.mark.parametrize("name", sorted(MISSIONS))
def test_a_users_mission_that_can_fail_is_answered_as_storm_answers_it(mission, name, encoding):
    domain, body = MISSIONS[name]
    searched = _compare(mission(domain, body), encoding)
    assert searched >= SEARCHED[name], (name, searched)


def test_never_under_every_policy_is_searched_with_storms_value(mission):
    """`Pmin [G !X]` (the requirements' "never", under every policy) is the stochastic engine's 1 - Pmax [F X]:
    answered by search, as Storm answers it (before: left to Storm, "only the greatest probability of reaching a
    state and the least of staying in one are searched")."""
    path = mission(*MISSIONS["ford, never"])
    rows = {r.requirement.id: r for r in check_requirements(prepare(path, _options("search"))).results}
    storm = {r.requirement.id: r for r in check_requirements(prepare(path, _options("sparse"))).results}
    for rid in ("R1", "R2", "R3"):
        assert rows[rid].engine == "search", (rid, rows[rid].notes)
        assert _close(rows[rid].value, storm[rid].value) and rows[rid].satisfied == storm[rid].satisfied, rid
    assert 0.5 < rows["R1"].value < 0.6 and rows["R1"].satisfied is False  # 0.58341875: not a trivial 0 or 1


def test_an_interval_that_decides_the_bound_is_not_said_to_decide_nothing(mission):
    """On "borderline" the search stops with [0, 0.9] (an end component) and Storm answers the rows; for the bounds
    that interval decides (at least 0.9000001, greater than 0.9) the note says it decides them and why Storm still
    answers, where it said "which decides nothing"."""
    path = mission(*MISSIONS["borderline"])
    rows = {r.requirement.id: r for r in check_requirements(prepare(path, _options("search"))).results}
    for rid in ("R2", "R3"):
        note = " ".join(rows[rid].notes)
        assert rows[rid].engine != "search" and rows[rid].satisfied is False, rid
        assert "decides nothing" not in note and "decides the bound" in note, (rid, note)
    assert "decides nothing" in " ".join(rows["R1"].notes)  # at least 0.9: [0, 0.9] does not decide it


def test_the_front_by_search_is_storms_on_a_users_patrol(mission):
    """"patrol": every requirement answered by search, so the stochastic front is the search engine's (no Storm
    model); its vertices are the front Storm finds on the whole model."""
    path = mission(*MISSIONS["patrol"])
    fronts = [verify(prepare(path, CompileOptions(engine=e, storm_check=False, pictures=False))).front
              for e in ("search", "sparse")]
    points = [sorted((round(v.values["completion"], 6), round(v.values["battery"], 6)) for v in f.vertices)
              for f in fronts]
    assert "stochastic search engine" in fronts[0].method and points[0] == points[1], (fronts[0].method, points)


SHORT_CUT = ("""domain "a safe way and a risky short cut"
locations a b
cost battery
agent type robot
agent r0: robot at a
agents must move
route safe: a -> b: battery 5
route risky: a -> b: battery 1, damage 0.1
route b -> a: battery 1
""", """G1: b shall be visited.
G2: When the mission is complete, no robot shall be in b.
R1: Minimise the expected battery until the mission is complete.
""")


def test_a_front_with_damage_that_can_be_completed_surely_is_storms_or_refused(mission):
    """A mission with damage that can be completed surely has a front over its costs until complete; the search
    engine's deterministic front is on the damage-free relaxation (its cheapest run takes the damaging short cut,
    battery 2, whose damaged outcome never completes), so under --engine search it is refused with E0005 (found by
    this review: it crashed with KeyError ''), and Storm's front is the safe way, battery 6."""
    path = mission(*SHORT_CUT)
    with pytest.raises(AmarlcError) as refused:
        verify(prepare(path, CompileOptions(engine="search", storm_check=False, pictures=False)))
    (d,) = refused.value.diagnostics
    assert d.code == "E0005" and "--engine sparse" in d.hint
    front = verify(prepare(path, CompileOptions(engine="sparse", storm_check=False, pictures=False))).front
    assert [round(v.values["battery"], 6) for v in front.vertices] == [6.0]


def test_never_under_every_policy_is_storms_on_random_missions_with_damage(tmp_path):
    """The same on random small missions with damage (test_search_damage's domains; both encodings): "never" under
    every policy, of a zone, of a place and of damage, by search and by Storm."""
    import random

    from test_search_damage import _domain

    searched = 0
    for seed in range(6):
        rng = random.Random(seed)
        domain, locs = _domain(rng, rng.randint(3, 5))
        for encoding in ("compact", "thesis"):
            folder = tmp_path / f"{seed}-{encoding}"
            folder.mkdir()
            (folder / "random.domain").write_text(domain)
            path = folder / "random.req"
            path.write_text('mission "random" uses "random.domain"\n'
                            "G1: Every point shall be visited at least 1 times.\n"
                            "G2: No point shall be visited more than 2 times.\n"
                            "R1: r0 shall never be in a hot zone with probability at least 0.5 under every policy.\n"
                            f"R2: What is the minimum probability that r0 will never be at {rng.choice(locs[1:])}?\n"
                            "R3: No robot shall ever be damaged with probability at least 0.9 under every policy.\n")
            by_search = {r.requirement.id: r for r in check_requirements(prepare(path, CompileOptions(
                engine="search", encoding=encoding, pictures=False, masks=False))).results}
            by_storm = {r.requirement.id: r for r in check_requirements(prepare(path, CompileOptions(
                engine="sparse", encoding=encoding, pictures=False, masks=False))).results}
            for rid in ("R1", "R2", "R3"):
                r, storm = by_search[rid], by_storm[rid]
                assert r.satisfied == storm.satisfied and _close(r.value, storm.value), (
                    seed, encoding, rid, r.value, storm.value, domain)
                searched += r.engine == "search"
    assert searched >= 6 * 2 * 2, searched


def test_a_bound_is_said_with_every_digit_it_has(mission):
    """`amarlc explain` and results.json say when a row holds: a bound of 0.9000001 read as "at least 0.9" (six
    digits) contradicted the row's own verdict, 0.9 FAILS (Storm's value on "borderline")."""
    from amarlc.report.terminal import verdict_rule

    prepared = prepare(mission(*MISSIONS["borderline"]), _options("sparse"))
    rules = {r.id: verdict_rule(r) for r in prepared.mission.requirements}
    assert rules["R2"] == "holds when the value is at least 0.9000001" and rules["R1"].endswith("at least 0.9")
    assert rules["R3"] == "holds when the value is greater than 0.9"


PENTAGON = ("""domain "a pentagon with a hot chord"
locations q0 q1 q2 q3 q4
kind point: q0 q1 q2 q3 q4
zone hot: q2
cost battery
agent type robot
agent type heavy: battery * 2, damage * 2
agent r0: robot at q0
agent r1: robot at q0
agent h0: heavy at q3
agents must move
route q0 <-> q1: battery 1
route q1 <-> q2: battery 2, risk 0.1, damage 0.05
route q2 <-> q3: battery 2, risk 0.1, damage 0.1
route q3 <-> q4: battery 1
route q4 <-> q0: battery 2
route q0 <-> q2: battery 3, risk 0.2, damage 0.02
""", """G1: Every point shall be visited at least 3 times.
G2: No point shall be visited more than 4 times.
G3: When the mission is complete, no agent shall be in a hot zone.
R1: The mission shall be complete with probability at least 0.9.
R2: What is the maximum probability that the mission is complete?
R3: Minimise the expected battery until the mission is over.
R4: The expected risk until the mission is over shall be at most 1.
R5: What is the maximum expected number of steps until the mission is over?
T1: Trade off the probability of completing against battery.
S1: Select the policy with the least battery whose probability of completing is at least 0.9.
""")


@pytest.mark.slow
def test_a_found_policys_value_is_not_called_the_best_beside_the_deployed_one(mission, monkeypatch):
    """Three robots on a pentagon (201,931 states): the search stops R3 (the least battery until over) after its
    20,000 expansions with the interval [22.16, 24.74] around Storm's 24.2836 and its policy's 24.7447; Storm's
    front (R5 needs the whole model) deploys P6 with 24.3588. The terminal and report.md compared P6's value with
    "own best 24.7447", a value P6 beats; they now say it is the found policy's, with the interval. (The search
    extended past its budget closes R3 on Storm's 24.2836: the extension is turned off here, for an open one.)"""
    from amarlc.report.markdown import report_markdown
    from amarlc.report.terminal import results_table
    from amarlc.search import stochastic

    monkeypatch.setattr(stochastic, "_closing", lambda widths, left: False)
    path = mission(*PENTAGON)
    s = verify(prepare(path, CompileOptions(engine="search", storm_check=False, pictures=False)))
    storm = {r.requirement.id: r for r in check_requirements(prepare(path, _options("sparse"))).results}
    rows = {r.requirement.id: r for r in s.results}
    r3 = rows["R3"]
    assert r3.engine == "search" and r3.lower < float(storm["R3"].value) < r3.upper, (r3.lower, r3.upper)
    judged = {j.requirement: j for j in s.front.judged}
    assert judged["R3"].deployed < judged["R3"].own  # the deployed policy beats the row's found policy
    text, md = " ".join(results_table(s).split()), report_markdown(s)
    assert f"own {r3.value:.6g}, a found policy's, the optimum in [{r3.lower:.6g}, {r3.upper:.6g}]" in text
    assert f"own best {r3.value:.6g}" not in text
    assert "a found policy's, the optimum in [" in md and "the search left the optimum open" in md


def test_a_requirement_for_every_policy_has_no_own_best_beside_the_deployed_one(mission):
    """"ford": R3 (r0 never in the ford, under every policy) is 0 over every policy (Storm's Pmin: some policy
    sends r0 there) and 1 on the deployed policy; the terminal and report.md called that 0 its "own best"."""
    from amarlc.report.markdown import report_markdown
    from amarlc.report.terminal import results_table

    s = verify(prepare(mission(*MISSIONS["ford"]), CompileOptions(storm_check=False, pictures=False)))
    judged = {j.requirement: j for j in s.front.judged}
    assert judged["R3"].own == 0 and judged["R3"].deployed == 1, judged.get("R3")
    text = " ".join(results_table(s).split())
    assert "R3 1 (holds; own 0, over every policy)" in text and "own best 0)" not in text.split("R3 1", 1)[1][:30]
    assert "| R3 | 1 | holds | 0 (fails; over every policy) |" in report_markdown(s)
