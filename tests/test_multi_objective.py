"""Multi-objective requirements in English, on any model (issue 15): achievability, constrained optimisation,
trade-offs over probabilities and rewards, Pareto questions, and the policies of a user's model's fronts.

Checked against an exact reference (tests/mo_reference.py: on generated acyclic MDPs, the deterministic policies'
values and their mixtures answer every two-objective question exactly, independently of Storm), within Storm's
multi-objective precision (1e-4); and against a small hand-made MDP (hand.nm) whose fronts are computed by hand."""

from __future__ import annotations

import json
import random
import tempfile
from fractions import Fraction

import mo_reference as ref
import pytest
import stormpy
from helpers import EXAMPLES, ROOT
from test_initial_states import MODEL as SEVERAL

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify

MODELS = ROOT / "tests" / "models" / "multiobjective"
PRECISION = 1e-4  # Storm's multi-objective precision (env.modelchecker().multi().getPrecision())


def _checked(write, model: str, body: str, **options):
    path = write("m.req", f'mission "t" uses model "{MODELS / model}"\n' + body)
    return verify(prepare(path, CompileOptions(**options)))


def _checked_generated(write, body: str):
    """A mission over gen.nm, the generated model written beside it."""
    return verify(prepare(write("m.req", 'mission "t" uses model "gen.nm"\n' + body.lstrip()), CompileOptions()))


def _results(s) -> dict:
    return {r.requirement.id: r for r in s.results}


# --- against an exact reference, on generated acyclic MDPs ---------------------------------------------------

GOAL_P = 'the probability that "goal" eventually holds'
COST = 'the expected cost until "end"'


def _generated(seed: int, write):
    rng = random.Random(seed)
    mdp = ref.random_mdp(rng)
    pts = [v for _, v in ref.policies(mdp)]
    while len({(v["goal"], v["cost"]) for v in pts}) < 3 or len({v["ok"] for v in pts}) < 2:
        mdp = ref.random_mdp(rng)
        pts = [v for _, v in ref.policies(mdp)]
    write("gen.nm", ref.prism(mdp))
    return mdp, pts


def _middle(pts, key):
    lo, hi = min(v[key] for v in pts), max(v[key] for v in pts)
    return lo + (hi - lo) * Fraction(2, 5)


def _num(x: Fraction) -> str:
    return f"{float(x):.6g}"


def _seeds(seeds: range, fast: int) -> list:
    """Generated models: the first `fast` in the fast tier, the rest slow (each is a whole compile, 0.3-1 s)."""
    return [s if k < fast else pytest.param(s, marks=pytest.mark.slow) for k, s in enumerate(seeds)]


@pytest.mark.parametrize("seed", _seeds(range(8), 4))
def test_numerical_and_achievability_queries_against_the_exact_reference(write, seed):
    """Each question's value equals the reference's optimum over randomised policies (tests/mo_reference.py:
    the deterministic policies' points and the mixtures of pairs), within Storm's multi-objective precision;
    each achievability verdict is the reference's. Covers eventually, always, until "end" and in total."""
    mdp, pts = _generated(seed, write)
    b, p, ok, g = (float(_num(_middle(pts, k))) for k in ("cost", "goal", "ok", "gain"))
    fb, fp, fok, fg = (Fraction(str(x)) for x in (b, p, ok, g))
    slack = (ref.best(mdp, "cost", False, "goal", fp, True) or 0) + Fraction(1, 4)
    tight = ref.best(mdp, "cost", False, "goal", fp, True) - Fraction(1, 4)
    s = _checked_generated(write, f"""
N1: What is the maximum probability that "goal" eventually holds while {COST} is at most {_num(fb)}?
N2: What is the minimum expected cost until "end" holds while {GOAL_P} is at least {_num(fp)}?
N3: What is the maximum probability that "goal" eventually holds while the probability that "ok" always holds is at least {_num(fok)}?
N4: What is the maximum probability that "goal" eventually holds while the expected gain in total is at least {_num(fg)}?
A1: There is a policy under which {GOAL_P} is at least {_num(fp)} and {COST} is at most {_num(slack)}.
A2: There is a policy under which {GOAL_P} is at least {_num(fp)} and {COST} is at most {_num(tight)}.
""")
    got = _results(s)
    assert got["N3"].requirement.formula == f'multi(Pmax=? [F "goal"], P>={_num(fok)} [G "ok"])'
    assert got["N4"].requirement.formula == f'multi(Pmax=? [F "goal"], R{{"gain"}}>={_num(fg)} [C])'
    expected = {"N1": ref.best(mdp, "goal", True, "cost", fb, False),
                "N2": ref.best(mdp, "cost", False, "goal", fp, True),
                "N3": ref.best(mdp, "goal", True, "ok", fok, True),
                "N4": ref.best(mdp, "goal", True, "gain", fg, True)}
    for rid, want in expected.items():
        assert got[rid].value == pytest.approx(float(want), abs=PRECISION * max(1, abs(float(want)))), rid
    assert (got["A1"].value, got["A2"].value) == (True, False)


@pytest.mark.parametrize("seed", _seeds(range(8, 14), 3))
def test_fronts_and_their_policies_against_the_exact_reference(write, seed):
    """Storm's front points are the reference's Pareto vertices (and nothing out of reach); every vertex amarlc reports is a deterministic
    policy whose values (re-checked on its chain) are exactly the reference's values of that policy, on the
    reference's front. Two probabilities (Storm's weight-vector checker; its own point for an invariant `G`
    objective is wrong in Storm 2.0, so amarlc re-checks), a probability against a cost, two costs (weighted sums)."""
    mdp, pts = _generated(seed, write)
    s = _checked_generated(write, f"T1: Trade off {GOAL_P} against {COST}.\n"
                 f'T2: Trade off {GOAL_P} against the probability that "ok" always holds.\n'
                 f'T3: Trade off {COST} against the expected gain until "end".\n')
    t1, t2, t3 = s.fronts
    for front, first, first_max, second, second_max in (
            (t1, "goal", True, "cost", False), (t2, "goal", True, "ok", True), (t3, "cost", False, "gain", False)):
        want = [tuple(map(float, w)) for w in ref.pareto_vertices(mdp, first, first_max, second, second_max)]
        for w in want:  # Storm finds every vertex ...
            assert any(p == pytest.approx(w, abs=1e-3) for p in front.storm_points), (w, front.storm_points)
        for x, y in front.storm_points:  # ... and claims nothing out of reach (its points may lie within its
            slack = Fraction(1, 1000) if first_max else -Fraction(1, 1000)  # precision
            reach = ref.best(mdp, second, second_max, first, Fraction(x) - slack, first_max)
            assert reach is not None and (y <= reach + 1e-3 if second_max else y >= reach - 1e-3), (x, y)
        assert front.vertices, front.no_policy
        for v in front.vertices:
            assert any(v.values == pytest.approx(w, abs=1e-9) for w in want), v.values
            assert v.on_storm_front and (bool(v.choices) if v.memory == 1 else not v.choices)
        extremes = (max(want, key=lambda w: w[0] if first_max else -w[0]),
                    max(want, key=lambda w: w[1] if second_max else -w[1]))
        for w in extremes:
            assert any(v.values == pytest.approx(w, abs=1e-9) for v in front.vertices), w
    assert all(v.memory == 1 for v in t1.vertices + t3.vertices)
    assert "weighted sums" in t3.method


# --- a hand-made MDP -----------------------------------------------------------------------------------------

GOAL = 'the probability that "goal" eventually holds'
TIME = 'the expected time until "end"'
HAND = f"""
A1: There is a policy under which {GOAL} is at least 0.7 and {TIME} is at most 2.1.
A2: There is a policy under which {GOAL} is at least 0.7 and {TIME} is at most 1.9.
Q1: What is the minimum expected time until "end" holds while {GOAL} is at least 0.7?
Q2: What is the maximum probability that "goal" eventually holds while {TIME} is at most 4.5?
O1: Maximise {GOAL} while {TIME} is at most 2.
T1: Trade off {TIME} against the expected risk until "end".
T2: What is the Pareto front of {GOAL} and {TIME}?
T3: Trade off the probability that "goal" holds within 1 steps against {TIME}.
R1: {GOAL[0].upper() + GOAL[1:]} shall be at least 0.8.
"""


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    path = tmp_path_factory.mktemp("hand") / "m.req"
    path.write_text(f'mission "hand" uses model "{MODELS / "hand.nm"}"\n' + HAND.lstrip())
    return path, verify(prepare(path, CompileOptions()))


def test_hand_made_values(hand):
    """Routes fast (time 1, risk 0.5, goal 0.5), safe (3, 0.1, 0.9), sure (6, 0, 1). Mixing fast and safe with
    weights 1/2 gives goal 0.7 in time 2 (so time 2.1 is achievable, 1.9 not, and 2 is the least time); mixing
    safe and sure half and half gives time 4.5 with goal 0.95; time 2 at most gives goal 0.7 at best (fast and
    safe half and half; fast and sure give 0.6). No deterministic policy reaches these: they need randomisation."""
    _, s = hand
    got = _results(s)
    assert (got["A1"].value, got["A2"].value) == (True, False)
    assert got["Q1"].value == pytest.approx(2, abs=PRECISION)
    assert got["Q2"].value == pytest.approx(0.95, abs=PRECISION)
    assert got["O1"].value == pytest.approx(0.7, abs=PRECISION)
    assert got["O1"].requirement.formula == 'multi(Pmax=? [F "goal"], R{"time"}<=2 [F "end"])'


def _route(v) -> str:
    """The action a vertex's policy takes in s=0."""
    return dict((tuple(sorted(st.items())), a) for st, a in v.choices)[(("s", 0),)]


def test_hand_made_fronts_and_policies(hand):
    """Storm's fronts are the three routes' points; the reward front gets a policy per vertex from weighted sums
    (the route taken from s=0), the probability front one from Storm's weight-vector checker, each re-checked on
    its chain; a step-bounded objective gets none, with the reason."""
    _, s = hand
    t1, t2, t3 = s.fronts
    hand_t1 = [(1, 0.5), (3, 0.1), (6, 0)]
    assert len(t1.storm_points) == 3
    for p, q in zip(sorted(t1.storm_points), hand_t1):
        assert p == pytest.approx(q, abs=1e-3)
    assert [v.values for v in t1.vertices] == [pytest.approx(q) for q in hand_t1]
    assert [_route(v) for v in t1.vertices] == ["fast", "safe", "sure"] and "weighted sums" in t1.method
    assert all(v.on_storm_front for v in t1.vertices)
    safe = t1.vertices[1]
    assert safe.checks["R1"] == (pytest.approx(0.9), True) and safe.checks["Q2"][0] == pytest.approx(0.9)
    assert safe.checks["A1"] == (False, False)  # a deterministic policy cannot reach (0.7, 2.1)
    assert t2.query == 'multi(Pmax=? [F "goal"], R{"time"}min=? [F "end"])'
    for p, q in zip(sorted(t2.storm_points), [(0.5, 1), (0.9, 3), (1, 6)]):
        assert p == pytest.approx(q, abs=1e-3)
    assert [_route(v) for v in t2.vertices] == ["sure", "safe", "fast"] and "weight-vector" in t2.method
    assert [v.values for v in t2.vertices] == [pytest.approx(q) for q in [(1, 6), (0.9, 3), (0.5, 1)]]
    assert all(v.on_storm_front and v.memory == 1 for v in t2.vertices)
    assert t3.query == 'multi(Pmax=? [F<=1 "goal"], R{"time"}min=? [F "end"])'
    assert not t3.vertices and "step or reward bound" in t3.no_policy and "probability" in t3.no_policy
    assert len(t3.storm_points) == 3


def test_hand_made_weighted_policies_match_storm_on_the_induced_chain(hand):
    """Each vertex's values are Storm's values of the objectives on the chain its policy induces."""
    _, s = hand
    t1 = s.fronts[0]
    mf = storm.load_model_file(MODELS / "hand.nm")
    props = [storm.parse_property(mf.description, f) for f in ('R{"time"}min=? [F "end"]',
                                                                'R{"risk"}min=? [F "end"]')]
    built = storm.build(mf.description, props)
    assert storm.check(built, props[0]).value == pytest.approx(t1.vertices[0].values[0])
    assert storm.check(built, props[1]).value == pytest.approx(t1.vertices[-1].values[1])


@pytest.mark.slow
def test_output_folder_report_and_explain(hand, cli, tmp_path):
    path, _ = hand
    out = tmp_path / "out"
    result = cli("compile", path, "-o", out)
    assert result.exit_code == 1  # A2 fails
    doc = json.loads((out / "results.json").read_text())
    (t1, t2, t3) = doc["pareto"]
    assert t1["requirement"] == "T1" and [p["file"] for p in t1["policies"]] == [
        "policies/T1-P1.json", "policies/T1-P2.json", "policies/T1-P3.json"]
    assert "no_policy" in t3 and len(t2["storm"]["points"]) == 3 and len(t2["policies"]) == 3
    p1 = json.loads((out / "policies" / "T1-P1.json").read_text())
    assert {"state": {"s": 0}, "action": "fast"} in p1["policy"] and p1["values"] == [1.0, 0.5]
    entries = {e["id"]: e for e in doc["requirements"]}
    assert entries["A1"]["satisfied"] is True and entries["Q1"]["value"] == pytest.approx(2, abs=PRECISION)
    report = (out / "report.md").read_text()
    assert "## Pareto front of T1" in report and "| P2 | 3 | 0.1 |" in report and "No policy: an objective" in report
    assert (out / "policies" / "T2-P3.json").exists() and not (out / "policies" / "T3-P1.json").exists()
    check = cli("check", path)
    assert "Pareto front of T1" in check.output and "Storm's front (3 vertices" in check.output
    explained = cli("explain", path)
    assert explained.exit_code == 0
    assert 'multi(P>=0.7 [F "goal"], R{"time"}<=2.1 [F "end"])' in explained.output
    assert "there is a (possibly randomised) policy under which, at once, the probability that eventually " \
           "\"goal\" holds is at least 0.7" in " ".join(explained.output.split())
    assert "the Pareto front over policies of: maximise the probability" in " ".join(explained.output.split())


def test_time_limit(write):
    """Every multi-objective query runs in a forked process with its time limit (--storm-timeout)."""
    s = _checked(write, "hand.nm", 'Q1: What is the minimum expected time until "end" holds while the probability '
                 'that "goal" eventually holds is at least 0.7?\n', storm_timeout=0.0)
    got = _results(s)["Q1"]
    assert got.value is None and "no answer within" in got.error and s.exit_code == 3


# --- on a domain -------------------------------------------------------------------------------------------

DOMAIN = """
    locations a b c d
    cost battery
    cost time
    agent r0 at a
    route a -> b: battery 1, time 5
    route a -> c: battery 3, time 1
    route a -> d: battery 3, time 3
    route b -> d: battery 1, time 1
    route c -> d: battery 1, time 1
"""


def test_domain_achievability_and_constrained_optimisation(mission):
    """Three ways to d: via b (battery 2, time 6), via c (4, 2), straight (3, 3). Time at most 2.5 mixes via-c
    and straight half and half: battery 3.5 at least, so 3.6 is achievable and 3.4 not."""
    battery = "the expected battery until the mission is complete"
    time = "the expected time until the mission is complete is at most 2.5"
    m = mission(DOMAIN, f"""
        G1: d shall be visited.
        A1: There is a policy under which {battery} is at most 3.6 and {time}.
        A2: There is a policy under which {battery} is at most 3.4 and {time}.
        Q1: What is the minimum expected battery until the mission is complete while {time}?
        T1: Trade off the battery against time.
    """)
    s = verify(prepare(m, CompileOptions(storm_check=False)))
    got = _results(s)
    assert (got["A1"].value, got["A2"].value) == (True, False)
    assert got["Q1"].value == pytest.approx(3.5, abs=PRECISION)
    assert got["Q1"].requirement.formula == 'multi(R{"battery"}min=? [F "done"], R{"time"}<=2.5 [F "done"])'
    points = sorted((v.values["battery"], v.values["time"]) for v in s.front.vertices)  # the domain's front
    assert points == [(2, 6), (3, 3), (4, 2)]
    # A1 holds only under a randomised policy: every deterministic vertex fails it, and the diagnosis says why
    assert all("A1" in v.failed for v in s.front.vertices)
    assert any("A1 fails on every policy" in d and "randomised" in d for d in s.front.diagnosis)


# --- what Storm cannot take: located errors ----------------------------------------------------------------


@pytest.mark.parametrize("model, sentence, code, words", [
    (EXAMPLES / "knuth-yao" / "die.prism",
     'There is a policy under which the probability that "done" eventually holds is at least 0.5 and the expected '
     'coin_flips until "done" is at most 4.', "E0514", "Markov chain has no policies"),
    (MODELS / "hand.nm", 'What is the maximum probability that "goal" eventually holds while the maximum expected '
     'time until "end" is at most 3?', "E0514", "drop 'maximum'/'minimum'"),
    (MODELS / "hand.nm", 'There is a policy under which the probability that "goal" holds at step 2 is at least 0.5 '
     'and the expected time until "end" is at most 3.', "E0514", "multi-objective queries do not take"),
    (MODELS / "hand.nm", 'What is the maximum probability that "goal" eventually holds while the expected risk at '
     'step 2 is at most 3?', "E0514", "an expected reward at a step"),
    (MODELS / "hand.nm", 'PCTL multi(Pmax=? [F "goal"], R{"time"}min=? [F "end"], R{"risk"}<=0.2 [F "end"])',
     "E0606", "take one '=?' objective"),
    (MODELS / "hand.nm", 'PCTL multi(Pmax=? [F "goal"], R{"time"}min=? [F "end"])', "E0606", "trade-off sentence"),
])
def test_unsupported_forms_are_located_errors(cli, write, model, sentence, code, words):
    end = "" if sentence.startswith("PCTL") or sentence.endswith(("?", ".")) else "."
    path = write("m.req", f'mission "t" uses model "{model}"\nR1: {sentence}{end}\n')
    result = cli("check", path)
    assert result.exit_code == 2 and f"error[{code}]" in result.output and "m.req:2:" in result.output
    assert words in " ".join(result.output.split())
    assert "Traceback" not in result.output


def test_a_probability_trade_off_on_a_domain_is_refused(cli, mission):
    m = mission(DOMAIN, 'G1: d shall be visited.\nT1: Trade off the probability that d has been visited '
                'against the expected battery until the mission is complete.\n')
    result = cli("check", m)
    assert result.exit_code == 2 and "error[E0514]" in result.output and "Trade off battery against risk" in \
        " ".join(result.output.split())


def test_a_pctl_numerical_query_is_checked_with_the_time_limit(write):
    """A user's PCTL multi(...) with one '=?' goes through the same forked, time-limited query."""
    s = _checked(write, "hand.nm", 'P1: PCTL multi(R{"time"}min=? [F "end"], P>=0.7 [F "goal"])\n')
    got = _results(s)["P1"]
    assert got.value == pytest.approx(2, abs=PRECISION) and "multi-objective" in got.engine


def _storm_from(start: int, formula: str):
    """Storm's answer on the same model with `start` its one initial state (stormpy directly)."""
    with tempfile.NamedTemporaryFile("w", suffix=".prism", delete=False) as f:
        f.write(SEVERAL.replace("init s=0 | s=1 | s=4 endinit", f"init s={start} endinit"))
    program = stormpy.parse_prism_program(f.name)
    prop = stormpy.parse_properties(formula, program)[0]
    model = stormpy.build_model(program, [prop])
    env = stormpy.environments.sound()
    env.modelchecker().multi().precision = stormpy.Rational("1/100000")
    result = stormpy.model_checking(model, prop, environment=env)
    s0 = model.initial_states[0]
    return bool(result[s0]) if not result.is_quantitative() else float(result.get_value(s0))


def test_several_initial_states_are_asked_one_by_one(write):
    """Storm's multi-objective engine takes one initial state: with three (s=0, 1, 4), each is asked on its own
    and a requirement holds only if it holds from each (it was refused: 'take a model with one initial state').
    From s=4 the goal cannot be reached, so A1 fails there though it holds from s=0 and s=1; each answer is
    Storm's on the model with that state its only initial one."""
    write("m.prism", SEVERAL)
    path = write("m.req", 'mission "t" uses model "m.prism"\n'
                 'A1: There is a policy under which the probability that "goal" eventually holds is at least 0.4 and '
                 'the expected cost in total is at most 3.\n'
                 'Q1: What is the maximum probability that "goal" eventually holds while the expected cost in total '
                 'is at most 1.5?\nT1: Trade off the probability that "goal" eventually '
                 'holds against the expected cost in total.\n')
    s = verify(prepare(path, CompileOptions()))
    got = _results(s)
    a1 = 'multi(P>=0.4 [F "goal"], R{"cost"}<=3 [C])'
    q1 = 'multi(Pmax=? [F "goal"], R{"cost"}<=1.5 [C])'
    assert got["A1"].requirement.formula == a1 and got["Q1"].requirement.formula == q1
    expected = [_storm_from(k, a1) for k in (0, 1, 4)]
    assert sorted(expected) == [False, True, True]
    assert sorted(got["A1"].initial.values) == sorted(expected) and got["A1"].satisfied is False
    values = [_storm_from(k, q1) for k in (0, 1, 4)]
    assert sorted(got["Q1"].initial.values) == pytest.approx(sorted(values), abs=PRECISION)
    assert sorted(values) == pytest.approx([0.0, 0.5, 0.8], abs=PRECISION) and got["Q1"].value is None
    # a Pareto front is one picture for one start: still refused, and said
    assert "one initial state" in s.fronts[0].storm_status and not s.fronts[0].vertices


# --- thresholds of exactly 0 or 1 (Storm's engine is unreliable there) -------------------------------------

END = 'the probability that "end" eventually holds is at least 1'


def test_a_threshold_every_policy_meets_is_dropped_before_asking_storm(write):
    """Every route of hand.nm ends in s=3, so P>=1 [F "end"] holds under every policy and constrains nothing: the
    maximum probability of "goal" is then 1 (the sure route), and 0.9, 0.95 and 0.99 are achievable. Storm's
    multi-objective engine alone answered 0.585775 and false, true, false (amarlc reported those before)."""
    s = _checked(write, "hand.nm", f'E1: What is the maximum {GOAL[4:]} while {END}?\n' + "".join(
        f"D{i}: There is a policy under which {GOAL} is at least {p} and {END}.\n"
        for i, p in enumerate(("0.9", "0.95", "0.99"))))
    got = _results(s)
    assert got["E1"].value == pytest.approx(1, abs=1e-9)
    assert any('P>=1 [F "end"] holds under every policy' in n for n in got["E1"].notes)
    assert [got[f"D{i}"].satisfied for i in range(3)] == [True, True, True]


def test_a_threshold_no_policy_meets_makes_the_query_infeasible(write):
    """{s=2} is reached with probability 0.5 at most (the fast route): P>=1 of it is met by no policy."""
    never = 'the probability that {s = 2} eventually holds is at least 1'
    s = _checked(write, "hand.nm", f"A1: There is a policy under which {GOAL} is at least 0.1 and {never}.\n"
                 f"Q1: What is the maximum {GOAL[4:]} while {never}?\n")
    got = _results(s)
    assert got["A1"].value is False and got["A1"].satisfied is False
    assert got["Q1"].value is None and any("cannot be met together" in n for n in got["Q1"].notes)
    assert any("no policy meets P>=1 [F (s = 2)] (its greatest value is 0.5)" in n for n in got["A1"].notes)


def test_a_threshold_of_one_some_policies_meet_is_refused_not_guessed(write):
    """P>=1 [F "goal"] holds under the sure route only (the others give 0.5 and 0.9); P<=0 [F "stuck"] on a variant
    where the fast route may get stuck (Storm's engine did not terminate on that one): both refused with the
    reason, no number."""
    write("h2.nm", """mdp
module route
  s : [0..4] init 0;
  [fast] s=0 -> 0.95 : (s'=1) + 0.05 : (s'=4);
  [safe] s=0 -> 0.9 : (s'=1) + 0.1 : (s'=2);
  [arrive] s=1 | s=2 -> (s'=3);
  [rest] s=3 -> true;
  [stuck] s=4 -> true;
endmodule
label "goal" = s=1;
label "stuck" = s=4;
""")
    s = _checked(write, "hand.nm", 'E3: What is the minimum expected time until "end" while the probability that '
                 '"goal" eventually holds is at least 1?\n')
    got = _results(s)["E3"]
    assert got.value is None and "unreliable at a threshold of exactly 0 or 1" in got.error
    assert "values from 0.5 to 1" in got.error and s.exit_code == 3
    path = write("m2.req", 'mission "t" uses model "h2.nm"\nQ1: What is the maximum probability that "goal" '
                 'eventually holds while the probability that "stuck" eventually holds is at most 0?\n')
    got = _results(verify(prepare(path, CompileOptions(storm_timeout=20))))["Q1"]
    assert got.value is None and "unreliable at a threshold of exactly 0 or 1" in got.error


def test_values_stay_in_their_range(write):
    """Nothing is collected within 0 steps: Storm's multi-objective engine said -5e-06 (its precision)."""
    s = _checked(write, "hand.nm", "Q1: What is the maximum expected time within 0 steps while the expected risk in "
                 "total is at most 0?\n")
    got = _results(s)["Q1"]
    assert got.value == 0 and any("to within its precision (1e-05)" in n for n in got.notes)


# --- phrasings ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sentence, value", [
    # mixing fast (time 1, goal 0.5) and safe (3, 0.9) half and half: time 2, goal 0.7 (as O1 above)
    (f"What is the maximum {GOAL[4:]} while the expected time in total is at most 2?", 0.7),
    (f"What is the maximum {GOAL[4:]} while the expected time within 1 steps is at most 2?", 0.7),
    # risk is paid once, so its long-run average is 0 under every policy: the sure route, goal 1
    (f"What is the maximum {GOAL[4:]} while the expected risk in the long run is at most 1?", 1),
    (f"What is the maximum {GOAL[4:]} while the long-run average risk is at most 1?", 1),
    # goal 0.9 needs time 3 at least (safe; mixing with sure costs more)
    (f"There is a policy such that {GOAL} is at least 0.9, and the expected time in total does not exceed 3.", True),
    (f"There is a policy under which {GOAL} is at least 0.9 and the expected time in total shall not exceed 2.9.",
     False),
    (f"There is a policy under which {GOAL} is at least 0.85, the expected risk until \"end\" is at most 0.2, "
     f"and the expected time within 1 steps is at most 3.5.", True),  # the safe route, with room
    (f"There is a policy under which {GOAL} is at least 0.95.", True),  # one threshold: Pmax>=0.95
    (f"Maximise {GOAL}.", 1),  # no 'while': the single objective it is
    # {s=2} is reached with probability 0.5 at most: 'less than 1' holds under every policy (dropped)
    (f"There is a policy under which {GOAL} is at least 0.95 and the probability that {{s = 2}} eventually holds "
     "is less than 1.", True),
])
def test_multi_objective_phrasings(write, sentence, value):
    got = _results(_checked(write, "hand.nm", f"R1: {sentence}\n"))["R1"]
    if isinstance(value, bool):
        assert got.value is value
    else:
        assert got.value == pytest.approx(value, abs=PRECISION)


MA = """ma
module m
  s : [0..2] init 0;
  [go] s=0 -> (s'=1);
  [skip] s=0 -> (s'=2);
  <> s=1 -> 2 : (s'=2);
  <> s=2 -> 1 : true;
endmodule
label "done" = s=2;
rewards "cost" s=1 : 1; endrewards
"""


@pytest.mark.parametrize("model, sentence, column, words", [
    ("hand.nm", 'There is a policy under which the probability that whenever "goal" holds, "end" eventually holds '
     'is at least 0.9 and the expected time in total is at most 3.', 56, "nested or scoped pattern (a response"),
    ("hand.nm", f'There is a policy under which the maximum {GOAL[4:]} is at least 0.9 and the expected time in '
     'total is at most 2.', 35, "drop 'maximum'/'minimum'"),
    ("hand.nm", f'There is a policy under which the minimum expected risk in total is at most 0.9 and {GOAL} is at '
     'least 0.5.', 35, "drop 'maximum'/'minimum'"),
    ("hand.nm", f'There is a policy under which {GOAL} is greater than 0.5 and the expected time in total is at '
     'most 3.', 35, "reads a strict threshold as 'at least'"),  # Storm's WARN: treated as non-strict
    ("ma.ma", 'What is the maximum probability that "done" eventually holds while the expected cost within 1 '
     'seconds is at most 1?', 76, "cumulative reward formulas are not supported"),
    ("ma.ma", 'What is the maximum probability that "done" holds at time 1 while the expected cost until "done" is '
     'at most 1?', 42, "a lower time bound"),
])
def test_refusals_name_the_construct(cli, write, model, sentence, column, words):
    write("ma.ma", MA)
    where = MODELS / model if model == "hand.nm" else "ma.ma"
    unit = " with time in seconds" if model == "ma.ma" else ""
    path = write("m.req", f'mission "t" uses model "{where}"{unit}\nR1: {sentence}\n')
    result = cli("check", path)
    assert result.exit_code == 2 and "error[E0514]" in result.output, result.output
    assert f"m.req:2:{column}:" in result.output and words in " ".join(result.output.split())


def test_compile_says_why_no_policy_and_names_the_users_model(cli, write, tmp_path):
    path = write("m.req", f'mission "t" uses model "{MODELS / "hand.nm"}"\nA1: There is a policy under which {GOAL} '
                 f'is at least 0.7 and {TIME} is at most 2.1.\n')
    out = tmp_path / "out"
    assert cli("compile", path, "-o", out).exit_code == 0
    (entry,) = json.loads((out / "results.json").read_text())["requirements"]
    assert "Storm gives no scheduler for a multi-objective query" in entry["note"]
    props = (out / "properties.props").read_text()
    assert "hand.nm" in props.splitlines()[1] and "model.prism" not in props


def test_a_threshold_on_the_edge_is_undecided_not_false(write):
    """The safe route has time exactly 3 and risk exactly 0.1: Storm's achievability answered false for 'time at
    most 3 and risk at most 0.1', which a policy meets. A false answer is now checked by the numerical query of
    its first objective under the others: on the edge it is undecided (with the reason); well inside it stays
    false, with the best value as evidence; a single probability threshold of 1 is Storm's single-objective
    engine's exact answer (the sure route reaches the goal surely)."""
    both = "There is a policy under which the expected time in total is at most {} and the expected risk in total is " \
           "at most 0.1."
    s = _checked(write, "hand.nm", "".join(f"{rid}: {both.format(t)}\n" for rid, t in (("H1", 3), ("H2", 2),
                                                                                     ("H3", 3.5))) +
                 'M1: There is a policy under which the probability that "goal" eventually holds is at least 1.\n')
    got = _results(s)
    assert got["H1"].value is None and "undecided" in got["H1"].error and "is 3" in got["H1"].error
    assert got["H2"].satisfied is False and any('the best R{"time"}min=? [C]' in n and "is 3" in n
                                                for n in got["H2"].notes)
    assert got["H3"].satisfied is True
    assert got["M1"].satisfied is True and got["M1"].value is True


# --- objectives decided in the initial state (issue 21, item 2) ----------------------------------------------

START = """mdp
module m
  s : [0..3] init 0;
  [a] s=0 -> 1/2:(s'=1) + 1/2:(s'=2);
  [b] s=0 -> 1:(s'=3);
  [] s>0 -> 1:(s'=s);
endmodule
label "goal" = s=1;
label "start" = s=0;
label "three" = s=3;
rewards "r"
  [a] true : 2;
  [b] true : 1;
endrewards
"""


def _start_results(write, body: str) -> dict:
    write("start.prism", START)
    path = write("m.req", 'mission "t" uses model "start.prism"\n' + body)
    return _results(verify(prepare(path, CompileOptions())))


def test_objective_met_in_the_initial_state_is_decided_alone(write):
    """Storm refuses a multi-objective query one of whose probabilities has its target true in the initial state
    ("NotImplementedException: ... is always one ... currently not implemented"): before, amarlc reported that
    error (exit 3). Every policy meets P>=0.5 [F "start"], so the value is Pmax=? [F "goal"] = 0.5 and the
    achievability holds (checked against Storm's single-objective value)."""
    got = _start_results(write, 'M1: What is the maximum probability that "goal" eventually holds while the '
                         'probability that "start" eventually holds is at least 0.5?\n'
                         'M2: There is a policy under which the probability that "goal" eventually holds is at '
                         'least 0.4 and the probability that "start" eventually holds is at least 0.5.\n'
                         'M3: There is a policy under which the probability that "goal" eventually holds is at '
                         'least 0.6 and the probability that "start" eventually holds is at least 0.5.\n')
    assert got["M1"].error is None and got["M1"].value == pytest.approx(0.5, abs=1e-9)
    assert got["M2"].error is None and got["M2"].value is True and got["M2"].satisfied is True
    assert got["M3"].error is None and got["M3"].value is False and got["M3"].satisfied is False


def test_constant_optimised_objective_and_reward_reached_at_once(write):
    """An optimised probability that every policy gives the same value (its target holds at once: 1), and an
    expected reward until a condition that holds at once (0; Storm: "Unexpected type of sub-formula"). The
    value is the constant where the other thresholds can be met, none where they cannot; with a threshold left
    beside the trivial one, the value is Storm's own query without it (0.35: a randomised policy takes a with
    probability 0.7)."""
    got = _start_results(write, 'N1: What is the maximum probability that "start" eventually holds while the '
                         'probability that "goal" eventually holds is at least 0.4?\n'
                         'N2: What is the maximum probability that "start" eventually holds while the '
                         'probability that "goal" eventually holds is at least 0.7?\n'
                         'N3: What is the maximum probability that "goal" eventually holds while the expected r '
                         'until "start" is at most 1?\n'
                         'N4: What is the maximum probability that "goal" eventually holds while the expected r '
                         'until "start" is at most 1 and the probability that "three" eventually holds is at '
                         'least 0.3?\n')
    assert got["N1"].error is None and got["N1"].value == pytest.approx(1.0)
    assert got["N2"].error is None and got["N2"].value is None  # no policy reaches "goal" with 0.7
    assert got["N3"].error is None and got["N3"].value == pytest.approx(0.5, abs=1e-9)
    description = storm.load_model_file(write("start.prism", START)).description
    query = 'multi(Pmax=? [F "goal"], P>=0.3 [F "three"])'
    direct = storm.numerical_multi(storm.build(description, [storm.parse_property(description, query)]),
                                   description, query, 20)
    assert got["N4"].error is None and got["N4"].value == pytest.approx(direct, abs=PRECISION)
    assert direct == pytest.approx(0.35, abs=PRECISION)
