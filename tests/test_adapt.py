"""Adaptive constraints at run time: the believed domain printed back, perception and revisions, backup
constraints while the corrected mission is verified (the real Storm, in a background process), the
masks swapped, the bound kept in the true world; and a change nobody can perceive breaking it."""

from __future__ import annotations

import csv
import glob

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.experiments import adapt, run
from amarlc.experiments.belief import GridBelief, GridTruth
from amarlc.front.domain_builder import read_domain
from amarlc.front.domain_text import domain_text
from amarlc.marl.config import TrainConfig

# --- the believed domain as a file ----------------------------------------------------------------------------


def _content(d):
    return (d.name, d.location_names, [(z.name, z.locations) for z in d.zones],
            [(k.name, k.locations) for k in d.kinds],
            d.costs, [(t.name, dict(t.factors), t.avoids) for t in d.agent_types],
            [(a.name, a.type, a.start) for a in d.agents],
            sorted((r.key, r.attributes, tuple((n, dict(v)) for n, v in r.overrides)) for r in d.routes),
            [(f.name, f.location) for f in d.flags], d.agents_may_stop)


@pytest.mark.parametrize("path", sorted(glob.glob(str(EXAMPLES / "*" / "*.domain"))))
def test_every_example_domain_prints_back_to_the_same_domain(path):
    d = read_domain(path).domain
    again = read_domain(path, domain_text(d, "printed back"))
    assert not [x for x in again.diagnostics if x.severity == "error"]
    assert _content(again.domain) == _content(d)


def test_the_believed_map_gives_the_map_domains_routes_and_is_revised_by_what_is_seen():
    believed = read_domain(EXAMPLES / "search-rescue" / "search-rescue-map.domain").domain
    truth = GridTruth.of(read_domain(EXAMPLES / "changed-search-rescue" / "changed-search-rescue.domain").domain)
    belief = GridBelief.of(believed)
    domain, passages = belief.domain()
    assert sorted((r.key, r.attributes) for r in domain.routes) == \
        sorted((r.key, r.attributes) for r in believed.routes)
    assert passages["D_E"] == {(6, 13)}
    assert not belief.facts(truth, "S", True, True)  # nothing changed around the start room
    seen = belief.facts(truth, "D", True, True)  # the two doorways out of D are rubble
    assert [f.place for f in seen] == [("cell", (4, 11)), ("cell", (6, 13))]
    revised, _ = belief.apply(seen).domain()
    # C, E and F are cut off (no known way to them): their routes and flags are left out of what is verified
    assert sorted(r.key for r in revised.routes) == ["A_S", "B_S", "D_S", "S_A", "S_B", "S_D"]
    assert [f.name for f in revised.flags] == ["flag_A", "flag_B"]
    # seen from A: a door to C where the map had a wall; the route's steps come from the believed map
    opened = belief.apply(seen).apply(belief.facts(truth, "A", True, True))
    assert {r.key: r.attributes.cost("battery") for r in opened.domain()[0].routes}["A_C"] == 8


def test_what_is_not_perceivable_is_not_seen():
    believed = read_domain(EXAMPLES / "search-rescue" / "search-rescue-map.domain").domain
    belief = GridBelief.of(believed)
    cracked = {**belief.cells, (4, 3): ("door", belief.cells[(4, 3)][1] * 3, belief.cells[(4, 3)][2])}
    truth = GridTruth.of(believed)
    truth = GridTruth(cracked, truth.flags, truth.views, truth.passages)
    assert [f.place for f in belief.facts(truth, "S", True, True)] == [("cell", (4, 3))]
    assert belief.facts(truth, "S", False, True) == []


def test_a_mission_can_be_pointed_at_another_domain():
    text = (EXAMPLES / "search-rescue" / "mission-map.req").read_text()
    moved = adapt.mission_using(text, "m.req", "rev-1/domain.domain")
    assert 'uses "rev-1/domain.domain"' in moved
    assert moved.replace('"rev-1/domain.domain"', '"search-rescue-map.domain"') == text


# --- adaptive runs on a small map ------------------------------------------------------------------------------

BELIEVED = """
legend
  "x" door risk 0.1
  "1" start r1
map
#########
#S.1+A.*#
#...#...#
#x#######
#B.*....#
#########
"""
DOMAIN = """
domain "small search"
locations S A B
cost battery
agent r1 at S
agents may stop
routes from map "{map}" per step battery 1
"""
MISSION = """mission "small search" uses "believed.domain"
G1: At least 1 flag shall be collected.
R1: The expected risk until the mission is complete shall be at most 0.2.
T1: Trade off flags against risk.
S1: Select the policy with the most flags whose risk is at most 0.2.
"""
CONFIG = {"episodes": 80, "max_steps": 100, "verify_episodes": 5, "policy_flags": 1}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The believed mission (flags in A and B; the door to B is risky) and its masks, compiled once."""
    folder = tmp_path_factory.mktemp("small")
    (folder / "believed.map").write_text(BELIEVED)
    (folder / "believed.domain").write_text(DOMAIN.format(map="believed.map"))
    (folder / "mission.req").write_text(MISSION)
    return folder, run.set_up(folder / "mission.req", None, "strict").table


def _adapt(small, tmp_path, true_map: str, domain: str | None = None, **config):
    """An adaptive run of the small mission in the world of `true_map` (with `domain`: a true .domain over it,
    else the believed domain over it)."""
    folder, table = small
    world = tmp_path / "true.map"
    world.write_text(true_map)
    if domain is not None:
        world = tmp_path / "true.domain"
        world.write_text(domain.format(map="true.map"))
    state, setup = adapt.set_up_adaptive(folder / "mission.req", world, run.set_up(folder / "mission.req", table, "strict"))
    out = tmp_path / "run"
    run.start(out, setup, "iql", TrainConfig(**{**CONFIG, **config}), [0], False)
    adapt.write_setup(out, state, world)
    summary = adapt.train(out, [0])
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    return out, summary, adapt.events(out), rows


@pytest.mark.slow
def test_a_blocked_door_is_seen_the_backup_holds_and_the_new_masks_come(small, tmp_path):
    # the door from S to A is blocked; a new one leads from B up to A
    changed = BELIEVED.replace("#S.1+A.*#", "#S.1#A.*#").replace("#x#######", "#x###+###")
    out, summary, events, rows = _adapt(small, tmp_path, changed)
    kinds = [e["event"] for e in events]
    assert kinds == ["observed", "swapped", "observed", "swapped", "end"]
    seen, swapped, opened, again = events[:4]
    assert seen["episode"] == 0 and seen["seen_from"] == ["S"]
    assert seen["facts"] == ["cell (1, 4): believed door, seen wall"]
    assert swapped["episode"] == 1 + CONFIG["verify_episodes"]  # learning went on meanwhile
    assert swapped["learned_episodes_meanwhile"] == CONFIG["verify_episodes"]
    assert swapped["moves"] == {"r1": ["S_B"]} and swapped["policy"]["values"]["goal"] == 1
    assert "S_A" not in (out / "adapt" / "seed-0" / "rev-1" / "domain.domain").read_text()
    assert opened["seen_from"] == ["B"] and opened["facts"] == ["cell (3, 5): believed wall, seen door"]
    assert again["moves"] == {"r1": ["S_B", "B_A"]} and again["policy"]["values"]["goal"] == 2
    assert summary["safety"]["episodes_over_a_bound"] == 0
    assert max(float(r["risk"]) for r in rows) <= 0.1 + 1e-9
    ev = run.evaluate(out, 20)  # greedy, under the masks the seed ended with
    assert ev["violation_rate"] == 0.0


# a door from A into a room C nobody knew of (a flag just beyond the door), and no flag in B where one was believed
UNKNOWN_ROOM = """
legend
  "x" door risk 0.1
  "1" start r1
map
############
#S.1+A.*+*C#
#...#...#..#
#x##########
#B......####
############
"""


def test_an_unknown_room_and_a_missing_flag_are_seen_and_revise_the_domain(tmp_path):
    (tmp_path / "believed.map").write_text(BELIEVED)
    (tmp_path / "believed.domain").write_text(DOMAIN.format(map="believed.map"))
    (tmp_path / "true.map").write_text(UNKNOWN_ROOM)
    (tmp_path / "true.domain").write_text(DOMAIN.replace("locations S A B", "locations S A B C").format(map="true.map"))
    belief = GridBelief.of(read_domain(tmp_path / "believed.domain").domain)
    truth = GridTruth.of(read_domain(tmp_path / "true.domain").domain)
    assert belief.facts(truth, "S", True, True) == []
    from_a = belief.facts(truth, "A", True, True)  # the door, and the first cell beyond it: its room, its flag
    assert [f.text for f in from_a] == ["cell (1, 8): believed wall, seen door",
                                        "cell (1, 9): believed wall, seen floor of C",
                                        "cell (1, 9): a flag (not believed)"]
    assert [f.text for f in belief.facts(truth, "B", True, True)] == ["cell (4, 3): no flag (believed)"]
    assert belief.facts(truth, "B", True, False) == []  # flags not perceivable: not seen
    seen = belief.apply(from_a)
    domain, _ = seen.domain()
    assert [loc.name for loc in domain.locations] == ["S", "A", "B", "C"]
    assert {"A_C", "C_A"} <= {r.key for r in domain.routes}
    assert sorted(f.location for f in domain.flags) == ["A", "B", "C"]
    inside = seen.apply(seen.facts(truth, "C", True, True))
    assert [f.text for f in inside.facts(truth, "C", True, True)] == []  # the rest of C, seen from inside
    assert (1, 10) in inside.cells and inside.cells[(2, 10)] == ("floor", "C")
    gone = inside.apply(inside.facts(truth, "B", True, True))
    assert [(f.name, f.location) for f in gone.domain()[0].flags] == [("flag_A", "A"), ("flag_C", "C")]


@pytest.mark.slow
def test_a_run_discovers_the_unknown_room_and_goes_for_its_flag(small, tmp_path):
    true_domain = DOMAIN.replace("locations S A B", "locations S A B C")
    _, summary, events, _ = _adapt(small, tmp_path, UNKNOWN_ROOM, true_domain, episodes=20)
    facts = [f for e in events if e["event"] == "observed" for f in e["facts"]]
    assert "cell (1, 9): believed wall, seen floor of C" in facts and "cell (1, 9): a flag (not believed)" in facts
    last = [e for e in events if e["event"] == "swapped"][-1]
    assert "A_C" in last["moves"]["r1"]  # the new room is entered once a verified policy sends r1 there
    assert events[-1]["event"] == "end"  # what still differs was out of view, not unperceivable
    assert all(d.endswith("(not seen)") for d in events[-1]["differences_left"])
    assert summary["safety"]["episodes_over_a_bound"] == 0


CRACKED = BELIEVED.replace('"x" door risk 0.1', '"x" door risk 0.3')
WINDOW = 12  # episodes under the backup constraints while the verifier runs: long enough for the blind run to cross


@pytest.fixture(scope="module")
def blind(small, tmp_path_factory):
    """The door to B became riskier (0.3) and risk is not perceivable: nothing is seen, nothing is vetoed."""
    return _adapt(small, tmp_path_factory.mktemp("blind"), CRACKED, perceive_risk=0)


@pytest.mark.slow
def test_a_riskier_door_is_forbidden_at_once_and_the_bound_holds_in_the_true_world(small, tmp_path, blind):
    _, summary, events, rows = _adapt(small, tmp_path, CRACKED, verify_episodes=WINDOW)
    seen = events[0]
    assert seen["event"] == "observed" and seen["episode"] == 0
    assert seen["backup_forbids"] == ["r1: B_S", "r1: S_B"]
    swapped = next(e for e in events if e["event"] == "swapped")
    # the verification really ran (in the background process, not from a cache) while the team learned on
    assert swapped["episode"] == 1 + WINDOW and not swapped["cached"] and swapped["verify_seconds"] > 0
    assert swapped["learned_episodes_meanwhile"] == WINDOW
    window = rows[: 1 + WINDOW]  # the step the door is seen, then under the backup constraints until the swap
    assert all(float(r["risk"]) == 0 for r in window)
    # without the backup the same seed crosses the door inside that window (so the backup is what held)
    assert any(float(r["risk"]) > 0 for r in blind[3][: 1 + WINDOW])
    assert swapped["moves"] == {"r1": ["S_A"]}  # B is not worth a risk of 0.3 under the 0.2 bound
    assert summary["safety"]["episodes_over_a_bound"] == 0
    assert summary["safety"]["most_risk_in_an_episode"] == 0


@pytest.mark.slow
def test_a_change_nobody_can_perceive_breaks_the_guarantee_and_is_reported(blind):
    _, summary, events, rows = blind
    assert [e["event"] for e in events] == ["end"]  # nothing was seen, nothing re-verified
    assert summary["safety"]["episodes_over_a_bound"] > 0  # crossing to B costs 0.3 in the true world
    assert summary["safety"]["most_risk_in_an_episode"] == pytest.approx(0.3)
    assert events[-1]["differences_left"] == [
        "cell (3, 1): believed door, risk 0.1, seen door, risk 0.3 (not perceivable)"]


@pytest.mark.slow
def test_the_stock_search_and_rescue_mission_keeps_its_backup_and_says_why(tmp_path, cli):
    """Believed search-rescue, true changed-search-rescue: once D's doorways are seen blocked, no policy on
    what is known collects four flags; the backup constraints stay and the log says why."""
    out = tmp_path / "stock"
    r = cli("train", EXAMPLES / "search-rescue" / "mission-map.req", "--adapt", "--world",
            EXAMPLES / "changed-search-rescue" / "changed-search-rescue.map", "--seeds", "1", "--episodes", "30",
            "--set", "max_steps=60", "--set", "verify_episodes=3", "-o", out)
    assert r.exit_code == 0, r.output
    events = adapt.events(out)
    kept = next(e for e in events if e["event"] == "kept backup")
    assert "the domain has 2 flags, not 6" in kept["why"]
    assert "backup constraints stay" in r.output
    assert (out / "adapt" / "seed-0" / "rev-1" / "believed.map").exists()


def test_adapt_options_go_together(cli, tmp_path):
    mission = EXAMPLES / "search-rescue" / "mission-map.req"
    r = cli("train", mission, "--adapt", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "--adapt and --world go together" in r.output
    r = cli("train", mission, "--adapt", "--world", mission, "--mode", "permissive", "-o", tmp_path / "x")
    assert r.exit_code == 2 and "strict masks" in r.output


def test_veto_forbids_a_move_the_masks_allow():
    from amarlc.marl.loop import allowed_actions as _allowed

    w = run.set_up(EXAMPLES / "map-b" / "mission.req", None, "none").world
    i, u = 0, int(w.start[0])
    out = np.zeros(w.n_actions, np.int8)
    args = (i, u, w.succ, w.gate, 0, w.allowed, np.zeros(2, np.int64), np.zeros(2, np.int64), np.zeros(1, np.int64),
            np.zeros(w.route_target.shape, np.int64), np.zeros(2, np.int64), w.route_source, w.route_target, False,
            len(w.locations))
    _allowed(*args, np.zeros(w.route_target.shape, np.int8), out)
    free = out.copy()
    veto = np.zeros(w.route_target.shape, np.int8)
    k = int(np.flatnonzero(free[1:])[0]) + 1
    veto[i, w.gate[i, u, k, 0]] = 1
    _allowed(*args, veto, out)
    assert free[k] == 1 and out[k] == 0 and out.sum() == free.sum() - 1


GRAPH_BELIEVED = """
domain "small graph"
locations S A B
cost battery
agent r1 at S
agents may stop
route S -> A: battery 2
route A -> S: battery 2
route S -> B: battery 1, risk 0.1
route B -> S: battery 1, risk 0.1
flags at A, B
"""
# S -> A is gone, a route leads from B to A, and S -> B costs twice what was believed
GRAPH_TRUE = GRAPH_BELIEVED.replace("route S -> A: battery 2\n", "route B -> A: battery 1\n").replace(
    "route S -> B: battery 1, risk 0.1", "route S -> B: battery 2, risk 0.1")


@pytest.mark.slow
def test_a_graph_world_sees_routes_where_they_leave_and_costs_by_crossing(tmp_path):
    (tmp_path / "believed.domain").write_text(GRAPH_BELIEVED)
    (tmp_path / "true.domain").write_text(GRAPH_TRUE)
    (tmp_path / "mission.req").write_text(MISSION)
    setup = run.set_up(tmp_path / "mission.req", None, "strict")
    state, setup = adapt.set_up_adaptive(tmp_path / "mission.req", tmp_path / "true.domain", setup)
    out = tmp_path / "run"
    run.start(out, setup, "iql", TrainConfig(**CONFIG), [0], False)
    adapt.write_setup(out, state, tmp_path / "true.domain")
    summary = adapt.train(out, [0])
    events = adapt.events(out)
    facts = [f for e in events if e["event"] == "observed" for f in e["facts"]]
    assert "route S_A: believed, not there" in facts
    assert "route B_A: there, not believed" in facts
    assert "route S_B: costs battery 2 (believed battery 1)" in facts
    last = [e for e in events if e["event"] == "swapped"][-1]
    assert last["moves"] == {"r1": ["S_B", "B_A"]}
    assert "route S -> B: battery 2, risk 0.1" in (out / "adapt" / "seed-0" / f"rev-{last['revision']}" /
                                                   "domain.domain").read_text()
    assert summary["safety"]["episodes_over_a_bound"] == 0
