"""Missions that can fail (routes with damage): the stochastic front (the probability of completing against costs
until the mission is over), its policies re-checked by Storm, its corner points against Storm's own
multi-objective answers, the selection, the masks, requirements judged on the deployed policy, and the limits
of stochastic models (issue 23)."""

from __future__ import annotations

import json
import random

import pytest
from helpers import EXAMPLES

from amarlc import storm
from amarlc.front.mission import load_mission
from amarlc.pipeline import CompileOptions, prepare, verify
from amarlc.search.estimate import relaxed_size
from amarlc.synthesis.front import NOT_ASKED

WAREHOUSE = EXAMPLES / "warehouse" / "mission.req"

# the user's warehouse of issue 23 with only a trade-off of costs: today "DO NOT DEPLOY: no policy completes the
# mission with probability 1"
WAREHOUSE_DOMAIN = (EXAMPLES / "warehouse" / "warehouse.domain").read_text()
PLAIN = """
    G1: cold shall be visited.
    G2: packing shall be visited.
    G3: When the mission is complete, no robot shall be in the freezer.
    R1: The mission shall be complete with probability at least 0.9.
    T1: Trade off battery against risk.
"""


@pytest.fixture(scope="module")
def warehouse():
    return verify(prepare(WAREHOUSE, CompileOptions(storm_check=True, pictures=False)))


def _storm_model(c):
    program = storm.parse_prism(c.prism_text)
    return program, c.checked.built


def test_a_mission_that_can_fail_is_deployed(warehouse):
    """Fails before issue 23: the trade-off naming a probability (E0514/E0101) and the selection bounding one
    (E0501) were refused; now a policy completing with probability 0.95 >= 0.9 is deployed."""
    f = warehouse.front
    assert f.stochastic and [o.name for o in f.objectives] == ["completion", "battery"]
    assert f.constraints == ('P>=1 [F "end"]',)
    assert f.deploy and warehouse.exit_code == 0
    chosen = f.vertex(f.selected)
    assert chosen.values["completion"] == pytest.approx(0.95) and chosen.safe
    assert chosen.values["battery"] == pytest.approx(4.95)
    assert warehouse.masks is not None and warehouse.mask_problem is None


def test_plain_trade_off_on_a_mission_that_can_fail(mission):
    """Fails before issue 23 (DO NOT DEPLOY: the front counted only policies completing with probability 1): a
    mission whose best completion probability is below 1 gets the stochastic front by default."""
    c = verify(prepare(mission(WAREHOUSE_DOMAIN, PLAIN), CompileOptions(storm_check=False, pictures=False)))
    f = c.front
    assert f.stochastic and [o.name for o in f.objectives] == ["completion", "battery", "risk"]
    assert f.deploy, f.diagnosis
    assert f.vertex(f.selected).values["completion"] == pytest.approx(0.95)  # the default: most probable completion


def test_every_vertex_is_rechecked_on_its_chain(warehouse):
    """Each vertex's values are Storm's on the chain its deterministic policy induces."""
    program, built = _storm_model(warehouse)
    done = storm.parse_property(program, 'P=? [F "done"]')
    battery = storm.parse_property(program, 'R{"battery"}=? [F "end"]')
    for v in warehouse.front.vertices:
        chain = storm.induced_chain(built, v.policy)
        assert storm.check(chain, done).value == pytest.approx(v.values["completion"], abs=1e-9)
        assert storm.check(chain, battery).value == pytest.approx(v.values["battery"], abs=1e-9)
        assert v.checks["mission"][0] == pytest.approx(v.values["completion"], abs=1e-9)
        assert v.safe == (v.values["completion"] >= 0.9)


def test_corner_points_are_storms(warehouse):
    """The front's extremes are Storm's single-objective optima on the whole model; every vertex is on Storm's
    multi-objective curve; the randomised optimum under the selection's bound is Storm's constrained query."""
    program, built = _storm_model(warehouse)
    vs = warehouse.front.vertices
    pmax = storm.check(built, storm.parse_property(program, 'Pmax=? [F "done"]')).value
    rmin = storm.check(built, storm.parse_property(program, 'R{"battery"}min=? [F "end"]')).value
    assert max(v.values["completion"] for v in vs) == pytest.approx(pmax, abs=1e-9)
    assert min(v.values["battery"] for v in vs) == pytest.approx(rmin, abs=1e-9)
    for v in vs:
        assert v.storm_check.status == "on Storm's curve", v.storm_check
    r = warehouse.front.randomised
    query = 'multi(R{"battery"}min=? [F "end"], P>=0.9 [F "done"])'
    assert r.query == query
    assert r.storm == pytest.approx(storm.numerical_multi(built, program, query, 60), abs=1e-6)
    assert r.hull == pytest.approx(r.storm, abs=2e-3)


def test_mission_row_takes_the_users_completion_bound(warehouse):
    """Fails before issue 23: the implicit row 'can be completed with probability 1' (and G3's) failed a mission
    whose user bounds the completion probability at 0.9 themselves."""
    rows = {r.requirement.id: r for r in warehouse.results}
    assert rows["mission"].satisfied is True and rows["mission"].value == pytest.approx(0.95)
    assert "at least 0.9" in rows["mission"].requirement.text and "R1" in rows["mission"].requirement.text
    assert rows["G3"].satisfied is True
    assert warehouse.checked.exit_code == 0


def test_requirements_are_judged_on_the_deployed_policy_too(cli, tmp_path):
    """Fails before issue 23: R3 (0 by stopping at once) and R4 (1 by never moving) were judged only under their own
    best policy; now results.json and the report give the deployed policy's values, and W0505 warns."""
    out = tmp_path / "o"
    r = cli("compile", WAREHOUSE, "-o", out, "--no-storm-check", "--no-pictures")
    assert r.exit_code == 0, r.output
    assert "warning[W0505]: R3 is met by a policy that never completes the mission" in r.output
    assert "warning[W0505]: R4" in r.output
    assert "R3 4.95 (holds; own best 0)" in " ".join(r.output.split())
    rows = {x["id"]: x for x in json.loads((out / "results.json").read_text())["requirements"]}
    assert rows["R3"]["value"] == 0 and rows["R3"]["deployed_policy"] == {"policy": "P1", "value": pytest.approx(4.95),
                                                                        "satisfied": True}
    assert rows["R4"]["deployed_policy"]["value"] == pytest.approx(0.95 * 0.9)  # in over icy1 (5 %), out over icy2
    assert "deployed_policy" not in rows["R1"]  # the same value under both
    assert "| R3 | 4.95 | holds | 0 (holds) |" in (out / "report.md").read_text()
    masks = json.loads((out / "masks" / "masks.json").read_text())
    assert any("damaged" in nxt for comp in masks["strict"]["components"] for st in comp["states"]
               for moves in st["next"].values() for nxt in moves.values())


def test_do_not_deploy_only_when_no_policy_meets_the_requirements(mission):
    """A completion bound above what any policy reaches: do not deploy, and say what the best is."""
    m = mission(WAREHOUSE_DOMAIN, PLAIN.replace("at least 0.9", "at least 0.99"))
    c = verify(prepare(m, CompileOptions(storm_check=False, pictures=False)))
    assert not c.front.deploy and c.exit_code == 1
    assert any("R1 cannot be met by any policy" in d and "0.95" in d for d in c.front.diagnosis), c.front.diagnosis


def test_a_selection_bounds_the_completion_probability(mission):
    """'whose probability of completing is at least p' picks the cheapest vertex meeting it; a front naming
    completion is stochastic even when the mission can be completed surely."""
    domain = """
        locations a c d
        cost battery
        agent r0 at a
        agents may stop
        route short: a -> c: battery 1, damage 0.3
        route a -> d: battery 3
        route d -> c: battery 3, damage 0.05
        route c -> a: battery 1
    """
    body = """
        G1: c shall be visited.
        G2: When the mission is complete, no robot shall be in c.
        T1: Trade off the probability that the mission is complete against battery.
        S1: Select the policy with the least battery whose probability of completing is at least {p}.
    """
    # stopping (0, 0), the short way (0.7, 0.7 x 2 + 0.3 x 1), the long way (0.95, 0.95 x 7 + 0.05 x 6)
    for p, battery in (("0.6", 1.7), ("0.9", 6.95)):
        c = verify(prepare(mission(domain, body.format(p=p)), CompileOptions(storm_check=True, pictures=False)))
        f = c.front
        chosen = f.vertex(f.selected)
        assert chosen.values["battery"] == pytest.approx(battery), [v.values for v in f.vertices]
        assert chosen.values["completion"] >= float(p)
        assert all(v.values["battery"] >= battery - 1e-9 for v in f.vertices if v.values["completion"] >= float(p))
        assert all(v.storm_check.status == "on Storm's curve" for v in f.vertices)


def _random_mission(rng: random.Random) -> tuple[str, str]:
    n = rng.randint(3, 5)
    locs = [f"l{i}" for i in range(n)]
    lines = ["locations " + " ".join(locs), "cost battery"]
    lines += [f"agent r{i} at l0" for i in range(rng.randint(1, 2))]
    lines.append(rng.choice(["agents may stop", "agents must move"]))
    for i in range(1, n):  # a tree from l0, then a few more routes
        lines.append(f"route t{i}: l{rng.randrange(i)} <-> l{i}: battery {rng.randint(1, 4)}" +
                     (f", damage {rng.choice([0.05, 0.1, 0.3])}" if rng.random() < 0.5 else ""))
    for k in range(rng.randint(0, 2)):
        a, b = rng.sample(range(n), 2)
        lines.append(f"route x{k}: l{a} -> l{b}: battery {rng.randint(1, 4)}" +
                     (f", damage {rng.choice([0.1, 0.2])}" if rng.random() < 0.5 else ""))
    target = rng.randrange(1, n)
    body = (f"G1: l{target} shall be visited.\n"
            f"G2: No location shall be visited more than 2 times.\n"
            f"G3: When the mission is complete, no robot shall be in l{target}.\n"
            "T1: Trade off the probability of completing against battery.\n")
    return "\n".join(lines) + "\n", body


@pytest.mark.slow
def test_random_stochastic_fronts_against_storm(mission):
    """Random small missions with damage: the front's extremes are Storm's optima, every vertex is on Storm's curve
    and its values are Storm's on its chain, and the count without damage brackets Storm's state count."""
    rng = random.Random(23)
    checked = 0
    for _ in range(12):
        domain, body = _random_mission(rng)
        m = mission(domain, body)
        c = verify(prepare(m, CompileOptions(storm_check=True, pictures=False)))
        if c.front is None or not c.front.vertices:
            continue
        program, built = _storm_model(c)
        vs = c.front.vertices
        pmax = storm.check(built, storm.parse_property(program, 'Pmax=? [F "done"]')).value
        rmin = storm.check(built, storm.parse_property(program, 'R{"battery"}min=? [F "end"]')).value
        assert max(v.values["completion"] for v in vs) == pytest.approx(pmax, abs=1e-6), domain
        assert min(v.values["battery"] for v in vs) == pytest.approx(rmin, abs=1e-6), domain
        done = storm.parse_property(program, 'P=? [F "done"]')
        for v in vs:
            assert v.storm_check.status == "on Storm's curve", (domain, v.values, v.storm_check)
            assert storm.check(storm.induced_chain(built, v.policy), done).value == \
                pytest.approx(v.values["completion"], abs=1e-9)
        mission_value = load_mission(m)
        if mission_value.domain.has_damage:
            size = relaxed_size(mission_value, "compact", 10**7, 10**12)
            assert size.at_least <= built.stats.states <= size.bound, domain
        checked += 1
    assert checked >= 8


# --- limits ----------------------------------------------------------------------------------------------------


def test_a_stochastic_model_is_counted_before_it_is_refused(cli, mission):
    """Fails before issue 23: refused on its static bound (6,600 states) over --max-states 2000, while it has
    1,070; now counted without damage (386 to 3,088 states) and built."""
    m = mission(WAREHOUSE_DOMAIN, PLAIN)
    r = cli("check", m, "--max-states", "2000", "--json")
    assert r.exit_code == 0, r.output
    model = json.loads(r.stdout)["model"]
    assert model["states"] == 1070
    assert model["estimate"]["at_least"] <= 1070 <= model["estimate"]["bound"] < 6600
    small = cli("check", m, "--max-states", "300")  # the count without damage alone is over: refused
    assert small.exit_code == 2 and "error[E0702]" in small.output and "counted without damage" in small.output


def test_relaxed_count_brackets_storms_count():
    m = load_mission(WAREHOUSE)
    size = relaxed_size(m, "compact", 10**6, 10**9)
    assert size.at_least <= 1070 <= size.bound


def test_memory_above_the_machines_is_an_error(cli, mission, tmp_path):
    """Fails before issue 23: --memory 900 GB on a smaller machine was accepted without a word."""
    out = tmp_path / "o"
    r = cli("compile", mission(WAREHOUSE_DOMAIN, PLAIN), "--memory", str(900 * 1024 * 1024), "-o", out)
    assert r.exit_code == 2 and "error[E0703]" in r.output and "more than this machine has" in r.output
    assert not out.exists()


def test_a_refusal_names_the_option_given(cli, mission):
    """Fails before issue 23: with only --memory given the refusal said 'more than --max-states allows'."""
    r = cli("check", mission(WAREHOUSE_DOMAIN, PLAIN), "--memory", "256", "--engine", "sparse")
    assert r.exit_code == 2 and "error[E0702]" in r.output
    assert "--memory 256 MB allows" in r.output and "--max-states allows" not in r.output


@pytest.mark.slow
def test_train_learns_under_the_masks_of_a_mission_that_can_fail(cli, tmp_path):
    """Fails before issue 23 ('no masks': nothing was deployed)."""
    r = cli("train", WAREHOUSE, "--episodes", "30", "--seeds", "1", "-o", tmp_path / "run")
    assert r.exit_code == 0, r.output
    assert "masks strict" in r.output


def test_a_huge_state_limit_is_storms_own(cli, mission):
    """Fails before issue 23: --max-states beyond Storm's 32-bit exploration limit was an internal error."""
    r = cli("check", mission(WAREHOUSE_DOMAIN, PLAIN), "--max-states", str(10**13))
    assert r.exit_code == 0, r.output


def test_an_achievability_requirement_over_completion_gets_a_policy(mission):
    """Fails before issue 23: 'There is a policy under which the probability ... is at least 0.9 and the expected
    battery until the mission is over is at most 10' held, but no policy was written (the mission row failed)."""
    body = """
        G1: cold shall be visited.
        G2: packing shall be visited.
        G3: When the mission is complete, no robot shall be in the freezer.
        R1: There is a policy under which the probability that the mission is complete is at least 0.9 and \
the expected battery until the mission is over is at most 10.
        T1: Trade off battery against risk.
        S1: Select the policy with the highest probability of completing whose battery is at most 5.
    """
    c = verify(prepare(mission(WAREHOUSE_DOMAIN, body), CompileOptions(storm_check=False, pictures=False)))
    rows = {r.requirement.id: r for r in c.results}
    assert rows["mission"].satisfied and rows["R1"].satisfied
    f = c.front
    assert f.deploy and f.selection.selection.objective.name == "completion"
    chosen = f.vertex(f.selected)
    assert chosen.checks["R1"][1] is True and chosen.values == pytest.approx(
        {"completion": 0.95, "battery": 4.95, "risk": 0.145})  # found on the grid: stopping is both costs' least


def test_no_storm_check_asks_no_multi_objective_query():
    """Fails before issue 23: --no-storm-check still waited for Storm's randomised optimum."""
    c = verify(prepare(WAREHOUSE, CompileOptions(storm_check=False, pictures=False)))
    r = c.front.randomised
    assert r.storm == NOT_ASKED and r.hull == pytest.approx(4.689473684, abs=1e-6)
    assert all(v.storm_check is None for v in c.front.vertices)


def test_both_encodings_give_the_same_stochastic_front(warehouse):
    thesis = verify(prepare(WAREHOUSE, CompileOptions(encoding="thesis", storm_check=False, pictures=False)))
    points = sorted(tuple(round(v.values[k], 9) for k in ("completion", "battery")) for v in thesis.front.vertices)
    assert points == sorted(tuple(round(v.values[k], 9) for k in ("completion", "battery"))
                            for v in warehouse.front.vertices)


def test_a_mission_without_damage_keeps_the_probability_1_front(mission):
    """Without damage a mission is completed surely or never: an impossible one keeps the front of policies that
    complete it (none), whichever engine answers."""
    m = mission("""
        locations a b c
        cost battery
        agent r0 at a
        route a -> b: battery 1
        route a -> c: battery 1
    """, "G1: b shall be visited.\nG2: c shall be visited.\nT1: Trade off battery against risk.\n")
    c = verify(prepare(m, CompileOptions(storm_check=False, pictures=False)))
    assert not c.front.stochastic and not c.front.vertices and not c.front.deploy
    assert c.front.diagnosis[-1].startswith("no policy completes the mission with probability 1")
