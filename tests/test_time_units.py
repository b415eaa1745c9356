"""Time in requirements: bounds from the model's constants ("within K steps"), "in the next k steps", and on
CTMCs and Markov automata decimal times, units of time (`uses model "x.sm" with time in seconds`), intervals,
lower bounds, steady state and expected time. Values against closed forms (tests/ctmc_reference.py, numpy,
independent of amarlc), against random chains, and against Storm's value of the published formula on the
PRISM case studies' own models (as stormpy installs them) and on the QVBS streaming Markov automaton."""

from __future__ import annotations

import math
import random
import textwrap
from fractions import Fraction
from pathlib import Path

import ctmc_reference as ref
import pytest
import stormpy
import stormpy.examples.files
from helpers import SMALL_DOMAIN, location

from amarlc.diagnostics import AmarlcError
from amarlc.pipeline import CompileOptions, prepare, verify

# The PRISM case studies' CTMCs as stormpy installs them (stormpy/examples/files/ctmc, read, not copied):
# polling2.sm is Ibe and Trivedi's cyclic server polling system with 2 stations; embedded2.sm Muppala et al.'s
# embedded control system (rates per second, MAX_COUNT = 2). Their published properties are PRISM's own.
MODELS = Path(stormpy.examples.files.testfile_dir) / "ctmc"
KNUTH_YAO = Path(__file__).parent.parent / "examples" / "knuth-yao" / "die.prism"
COIN = Path(__file__).parent.parent / "examples" / "shared-coin" / "coin.prism"
STREAM = Path(stormpy.examples.files.prism_ma_simple).parent / "stream2.ma"

QUEUE = """ctmc
const double lambda = 2.0;
const double mu = 3.0;
const int CAP = 2;
const double half = 0.5;
module queue
  n : [0..CAP] init 0;
  [] n<CAP -> lambda : (n'=n+1);
  [] n>0 -> mu : (n'=n-1);
endmodule
label "full" = n=CAP;
label "busy" = n>0;
"""
# the same chain for the reference: states 0, 1, 2
QUEUE_CHAIN = ref.Chain(((0, 2.0, 0), (3.0, 0, 2.0), (0, 3.0, 0)), 0,
                        {"full": frozenset({2}), "busy": frozenset({1, 2}), "all": frozenset({0, 1, 2})})


def _check(tmp_path: Path, model: str | Path, name: str, mission: str):
    path = tmp_path / name
    if isinstance(model, Path):
        path.write_text(model.read_text())
    else:
        path.write_text(model)
    (tmp_path / "m.req").write_text(textwrap.dedent(mission).lstrip("\n"))
    checked = verify(prepare(tmp_path / "m.req", CompileOptions()))
    return {r.requirement.id: r for r in checked.results}


def _storm(path: Path, formula: str, constants: str = "") -> float:
    """Storm's value of a published formula in the initial state, straight from stormpy."""
    program = stormpy.parse_prism_program(str(path), prism_compatibility=True)
    if constants:
        program, _ = stormpy.instantiate_constants(program, constants)
    prop = stormpy.parse_properties(formula, program)[0]
    model = stormpy.build_model(program, [prop])  # an expression in the property becomes a label
    result = stormpy.model_checking(model, prop, only_initial_states=True)
    return float(result[model.initial_states[0]].value)


# --- units, decimals, intervals and lower bounds on a CTMC with closed forms -----------------------------------

def test_units_decimals_intervals_and_lower_bounds_on_a_queue(tmp_path):
    got = _check(tmp_path, QUEUE, "q.sm", """
        mission "queue" uses model "q.sm" with time in minutes
        Q1: What is the probability that "full" holds within 30 seconds?
        Q2: What is the probability that "full" holds within 1.5 minutes?
        Q3: What is the probability that "full" holds between 1 and 2 hours?
        Q4: What is the probability that "full" holds between 0.25 and 0.75 time units?
        Q5: What is the probability that "full" holds after 0.5 minutes?
        Q6: What is the probability that "full" holds in the next 90 seconds?
        R7: "busy" shall hold until "full" between 0.5 and 1.5 minutes with probability at least 0.01.
        Q8: What is the probability that "full" holds within half time units?
        Q9: What is the probability that "full" holds in less than 1.5 minutes?
        Q10: What is the probability that "full" holds at time 42 seconds?
        """)
    full, busy, every = QUEUE_CHAIN.labels["full"], QUEUE_CHAIN.labels["busy"], QUEUE_CHAIN.labels["all"]
    want = {"Q1": ref.until(QUEUE_CHAIN, every, full, 0, 0.5), "Q2": ref.until(QUEUE_CHAIN, every, full, 0, 1.5),
            "Q3": ref.until(QUEUE_CHAIN, every, full, 60, 120), "Q4": ref.until(QUEUE_CHAIN, every, full, 0.25, 0.75),
            "Q5": ref.until(QUEUE_CHAIN, every, full, 0.5, None), "Q6": ref.until(QUEUE_CHAIN, every, full, 0, 1.5),
            "R7": ref.until(QUEUE_CHAIN, busy, full, 0.5, 1.5), "Q8": ref.until(QUEUE_CHAIN, every, full, 0, 0.5),
            "Q9": ref.until(QUEUE_CHAIN, every, full, 0, 1.5), "Q10": ref.at_time(QUEUE_CHAIN, full, 0.7)}
    for rid, value in want.items():
        assert got[rid].error is None and got[rid].value == pytest.approx(value, abs=1e-6), rid
    assert want["R7"] == 0 and got["R7"].satisfied is False  # the queue starts empty: "busy" fails at time 0
    formulas = {rid: r.requirement.formula for rid, r in got.items()}
    assert formulas["Q1"] == 'P=? [F<=0.5 "full"]'
    assert formulas["Q3"] == 'P=? [F[60,120] "full"]'
    assert formulas["Q5"] == 'P=? [F>=0.5 "full"]'  # Storm's own lower bound, not next-steps (those count jumps)
    assert formulas["R7"] == 'P=? ["busy" U[0.5,1.5] "full"]'
    assert formulas["Q10"] == 'P=? [F=0.7 "full"]'
    readbacks = {rid: r.requirement.readback for rid, r in got.items()}
    assert "within 30 seconds (= 0.5 minutes)" in readbacks["Q1"]
    assert "between 1 hours (= 60 minutes) and 2 hours (= 120 minutes)" in readbacks["Q3"]
    assert "within 1.5 minutes" in readbacks["Q2"] and "after at least 0.5 minutes" in readbacks["Q5"]
    assert "within half (= 0.5) minutes" in readbacks["Q8"]  # time units are the declared minutes


def test_always_during_the_first_t_is_checked_through_its_complement(tmp_path):
    """Storm's CSL has no time-bounded G, and its LTL engine would read a time bound as a number of jumps:
    P>=p [G<=t a] is checked as P<=1-p [F<=t !a]."""
    got = _check(tmp_path, QUEUE, "q.sm", """
        mission "queue" uses model "q.sm"
        R1: "full" shall never hold during the first 0.5 time units with probability at least 0.9.
        R2: "full" shall never hold during the first 0.5 time units with probability at least 0.8.
        """)
    never = ref.always_within(QUEUE_CHAIN, frozenset({0, 1}), 0.5)  # 0.8758...
    assert got["R1"].requirement.formula == 'P=? [F<=0.5 "full"]'
    assert got["R1"].value == pytest.approx(1 - never, abs=1e-6)
    assert got["R1"].satisfied is (never >= 0.9) and got["R2"].satisfied is (never >= 0.8)
    assert got["R1"].satisfied is False and got["R2"].satisfied is True
    assert "at most 0.1" in got["R1"].requirement.readback


LINE = """ctmc
module line
  s : [0..2] init 0;
  [] s=0 -> 1.0 : (s'=1);
  [] s=1 -> 2.0 : (s'=2);
endmodule
label "start" = s=0;
label "mid" = s=1;
"""
LINE_CHAIN = ref.Chain(((0, 1.0, 0), (0, 0, 2.0), (0, 0, 0)), 0, {"start": frozenset({0}), "mid": frozenset({1})})


def test_whole_number_times_are_time_not_jumps(tmp_path):
    """Before continuous time had its own bounds, 'after 1 time units' was written as one next-step (X (F "mid"):
    1 here) and 'always during the first 1' went to Storm's LTL engine, which counts jumps (0 here)."""
    got = _check(tmp_path, LINE, "line.sm", """
        mission "line" uses model "line.sm"
        L1: What is the probability that "mid" holds after 1 time units?
        L2: "start" shall always hold during the first 1 time units with probability at least 0.3.
        L3: What is the probability that "mid" holds between 1 and 2 time units?
        """)
    mid, start = LINE_CHAIN.labels["mid"], LINE_CHAIN.labels["start"]
    assert got["L1"].value == pytest.approx(ref.until(LINE_CHAIN, frozenset({0, 1, 2}), mid, 1, None), abs=1e-6)
    assert got["L1"].value < 0.7  # in s=0 or s=1 at time 1: e^-1 + 2 (e^-1 - e^-2) = 0.60, not 1
    assert got["L2"].satisfied is True and got["L2"].value == pytest.approx(1 - math.exp(-1), abs=1e-6)
    assert ref.always_within(LINE_CHAIN, start, 1) == pytest.approx(math.exp(-1))
    assert got["L3"].value == pytest.approx(ref.until(LINE_CHAIN, frozenset({0, 1, 2}), mid, 1, 2), abs=1e-6)


def test_steady_state_bounds_and_questions_match_the_closed_form(tmp_path):
    got = _check(tmp_path, QUEUE, "q.sm", """
        mission "queue" uses model "q.sm"
        S1: In the long run, "busy" shall hold with probability at most 0.3.
        S2: What is the long-run probability that "busy" holds?
        S3: The long-run probability that "busy" holds shall be at most 0.6.
        S4: What is the steady-state probability that "full" holds?
        S5: The steady-state probability that "full" shall not exceed 0.2.
        S6: What is the expected number of steps until "full" holds?
        """)
    pi = [9 / 19, 6 / 19, 4 / 19]  # birth-death: pi_n proportional to (lambda/mu)^n
    assert got["S1"].value == pytest.approx(pi[1] + pi[2], abs=1e-6) and got["S1"].satisfied is False
    assert got["S2"].value == pytest.approx(10 / 19, abs=1e-6)
    assert got["S3"].satisfied is True and got["S5"].satisfied is False
    assert got["S4"].value == pytest.approx(4 / 19, abs=1e-6)
    assert got["S2"].requirement.formula == 'LRA=? ["busy"]'
    assert got["S6"].value == pytest.approx(ref.expected_time(QUEUE_CHAIN, QUEUE_CHAIN.labels["full"]), abs=1e-6)
    assert "expected number of time units" in got["S6"].requirement.readback


def test_random_chains_agree_with_the_reference(tmp_path):
    """20 random chains, 15 readings each (bench/ctmc.py runs more): every value and verdict as the reference's,
    or Storm's own failure on an until with a time interval (reported to the user as Storm's message)."""
    rng = random.Random(2027)
    outcomes = [o for _ in range(20) for _, o, _ in _chain_outcomes(ref.random_chain(rng), rng, tmp_path)]
    assert outcomes.count("ok") >= 200 and set(outcomes) <= {"ok", "storm"}


def _chain_outcomes(chain, rng, folder):
    cases = ref.cases(chain, rng)
    got = _check(folder, chain.prism(), "chain.sm", ref.mission(cases))
    for i, case in enumerate(cases):
        r = got[f"C{i}"]
        if r.error is not None:  # Storm 2.0's a U[l,u] b when no a-and-not-b state has a transition among them
            assert "uniformization rate must be positive" in r.error, r.error
            yield case, "storm", None
            continue
        ok = ref.agree(float(r.value), case.value)
        if ok and case.bound is not None and abs(case.value - case.bound[1]) > 1e-6:
            ok = r.satisfied == ref.holds(case.bound, case.value)
        yield case, "ok" if ok else "wrong", r.value


# --- the PRISM case studies' CTMCs, against Storm's value of the published formulas ------------------------

def test_polling_system_published_properties(tmp_path):
    got = _check(tmp_path, MODELS / "polling2.sm", "polling2.sm", """
        mission "polling" uses model "polling2.sm"
        P1: What is the long-run probability that {s1=1 & !(s=1 & a=1)} holds?
        P2: What is the probability that {s=1 & a=0} holds within 0.5 time units?
        P3: {!(s=2 & a=1)} shall hold until {s=1 & a=1} with probability at least 0.5.
        P4: In the long run, {s1=1 & !(s=1 & a=1)} shall hold with probability at most 0.3.
        P5: What is the probability that {s=1 & a=0} holds within N time units?
        P6: What is the probability that {s=1 & a=1} holds between 0.5 and 1.5 time units?
        P7: What is the expected waiting within 2.5 time units?
        P8: The expected served within N time units shall be at most 2.
        """)
    poll = MODELS / "polling2.sm"
    s1 = _storm(poll, "S=? [ s1=1 & !(s=1 & a=1) ]")  # s1.csl
    assert got["P1"].value == pytest.approx(s1, abs=1e-6)
    assert got["P4"].satisfied is (s1 <= 0.3)
    assert got["P2"].value == pytest.approx(_storm(poll, "P=? [ F<=0.5 (s=1 & a=0) ]"), abs=1e-9)  # T = 0.5
    assert got["P3"].value == pytest.approx(_storm(poll, "P=? [ !(s=2 & a=1) U (s=1 & a=1) ]"), abs=1e-9)
    assert got["P5"].value == pytest.approx(_storm(poll, "P=? [ F<=2 (s=1 & a=0) ]"), abs=1e-9)  # N = 2
    assert "within N (= 2) time units" in got["P5"].requirement.readback
    assert got["P6"].value == pytest.approx(_storm(poll, "P=? [ F[0.5,1.5] (s=1 & a=1) ]"), abs=1e-9)
    # waiting.csl and served.csl: R{"waiting"}=? [ C<=T ], R{"served"}=? [ C<=T ]
    assert got["P7"].requirement.formula == 'R{"waiting"}=? [C<=2.5]'
    assert got["P7"].value == pytest.approx(_storm(poll, 'R{"waiting"}=? [ C<=2.5 ]'), abs=1e-9)
    served = _storm(poll, 'R{"served"}=? [ C<=2 ]')
    assert got["P8"].value == pytest.approx(served, abs=1e-9) and got["P8"].satisfied is (served <= 2)


def test_embedded_control_system_in_hours_on_a_model_in_seconds(tmp_path):
    """The published failure_T.csl says `P=? [ F<=(T*3600) "down" ]`: T in hours, the model's rates per second."""
    got = _check(tmp_path, MODELS / "embedded2.sm", "embedded2.sm", """
        mission "embedded" uses model "embedded2.sm" with time in seconds
        E1: What is the probability that "down" holds within 24 hours?
        E2: The probability that "down" holds within 1.5 days shall be at most 0.05.
        E3: What is the probability that "down" holds between 12 and 24 hours?
        """)
    path = MODELS / "embedded2.sm"
    day = _storm(path, 'P=? [ F<=(T*3600) "down" ]'.replace("T", "24"))
    assert got["E1"].value == pytest.approx(day, rel=1e-6)
    assert got["E1"].requirement.formula == 'P=? [F<=86400 "down"]'
    assert "within 24 hours (= 86400 seconds)" in got["E1"].requirement.readback
    longer = _storm(path, 'P=? [ F<=(36*3600) "down" ]')
    assert got["E2"].value == pytest.approx(longer, rel=1e-6) and got["E2"].satisfied is (longer <= 0.05)
    assert got["E3"].value == pytest.approx(_storm(path, 'P=? [ F[43200,86400] "down" ]'),
                                            rel=1e-6)


# --- Markov automata (PRISM `ma` and JANI): time bounds with an end, expected time, long run, min/max ------

STREAM_MISSION = """
    mission "stream" uses model "{name}" with time in seconds
    M1: What is the maximum probability that "done" holds within 1.5 seconds?
    M2: What is the minimum probability that "done" holds within 1500 ms?
    M3: What is the minimum expected number of steps until "done" holds?
    M5: What is the minimum long-run probability that {{s=3}} holds?
    M6: The probability that "done" holds within 1.5 seconds shall be at least 0.5 under every policy.
    """
# an interval makes Storm discretise the automaton's time (about 0.6 s for this one): asked of the PRISM file only
INTERVAL = 'M4: What is the maximum probability that "done" holds between 0.25 and 0.5 seconds?\n'


def _stream_values() -> dict[str, float]:
    program = stormpy.parse_prism_program(str(STREAM))

    def value(formula: str) -> float:
        prop = stormpy.parse_properties(formula, program)[0]
        model = stormpy.build_model(program, [prop])
        return float(stormpy.model_checking(model, prop, only_initial_states=True)[model.initial_states[0]].value)

    return {"M1": value('Pmax=? [F<=1.5 "done"]'), "M2": value('Pmin=? [F<=1.5 "done"]'),
            "M3": value('Tmin=? [F "done"]'), "M4": value('Pmax=? [F[0.25,0.5] "done"]'),
            "M5": value("LRAmin=? [s=3]")}


def test_a_markov_automaton_from_prism_and_from_jani(tmp_path):
    want = _stream_values()
    prism_got = _check(tmp_path, STREAM, "stream.ma", STREAM_MISSION.format(name="stream.ma") + INTERVAL)
    program = stormpy.parse_prism_program(str(STREAM))
    jani, props = program.to_jani([])
    stormpy.io.export_jani_to_file(str(tmp_path / "stream.jani"), jani, props)
    jani_got = _check(tmp_path, tmp_path / "stream.jani", "stream.jani", STREAM_MISSION.format(name="stream.jani"))
    assert prism_got["M4"].value == pytest.approx(want.pop("M4"), rel=1e-6)
    for got in (prism_got, jani_got):
        for rid, value in want.items():
            assert got[rid].error is None and got[rid].value == pytest.approx(value, rel=1e-6), rid
        assert got["M1"].requirement.formula == 'Pmax=? [F<=1.5 "done"]'
        assert got["M6"].requirement.formula == 'Pmin=? [F<=1.5 "done"]'  # under every policy: the minimum
        assert got["M6"].satisfied is (want["M2"] >= 0.5)
        assert "expected number of seconds" in got["M3"].requirement.readback
    assert want["M2"] < want["M1"]  # a choice matters: min and max differ


# --- symbolic bounds and "in the next k steps" on discrete-time models ----------------------------------

def test_symbolic_bounds_from_the_models_constants(tmp_path):
    """`K` is given in the header, `range` (2*(K+1)*N) is derived in the model: both resolve to their values."""
    got = _check(tmp_path, COIN, "coin.prism", """
        mission "coin" uses model "coin.prism" with K = 2
        C1: What is the minimum probability that "finished" holds within range steps?
        C2: What is the minimum probability that "finished" holds within 12 steps?
        C3: The probability that "finished" holds in the next K steps shall be at least 0.5 under every policy.
        """)
    assert got["C1"].requirement.formula == got["C2"].requirement.formula == 'Pmin=? [F<=12 "finished"]'
    assert got["C1"].value == pytest.approx(_storm(COIN, 'Pmin=? [F<=12 "finished"]', "K=2"), abs=1e-12)
    assert "within range (= 12) steps" in got["C1"].requirement.readback
    assert got["C3"].requirement.formula == 'Pmin=? [F<=2 "finished"]'
    assert "within K (= 2) steps" in got["C3"].requirement.readback


def test_a_constant_names_the_step_of_a_transient_pattern(tmp_path):
    """'at step K' and 'after exactly range steps' took whole numbers only."""
    got = _check(tmp_path, COIN, "coin.prism", """
        mission "coin" uses model "coin.prism" with K = 2
        C1: What is the maximum probability that "finished" holds at step range?
        C2: After exactly range steps, "finished" shall hold with probability at least 0.1.
        """)
    assert got["C1"].requirement.formula == got["C2"].requirement.formula == 'Pmax=? [F=12 "finished"]'
    published = _storm(COIN, 'Pmax=? [F=12 "finished"]', "K=2")
    assert got["C1"].value == pytest.approx(published, abs=1e-12) and published > 0.1
    assert got["C2"].satisfied is True
    assert "after exactly range (= 12) steps" in got["C1"].requirement.readback


def test_in_the_next_k_steps_is_within_k_steps(tmp_path):
    got = _check(tmp_path, KNUTH_YAO, "die.prism", """
        mission "die" uses model "die.prism"
        D1: What is the probability that "done" holds in the next 4 steps?
        D2: "done" shall hold in the next 4 steps with probability at least 0.7.
        """)
    value = _storm(KNUTH_YAO, 'P=? [F<=4 "done"]')
    assert got["D1"].requirement.formula == 'P=? [F<=4 "done"]' and got["D1"].value == pytest.approx(value)
    assert got["D2"].satisfied is (value >= 0.7)


# --- located errors ----------------------------------------------------------------------------------------

DTMC = """dtmc
const int N = 3;
const double w = 2.5;
const bool b = true;
module m
  x : [0..N] init 0;
  [] x<N -> 0.5 : (x'=x+1) + 0.5 : (x'=x);
  [] x=N -> true;
endmodule
label "top" = x=N;
"""

ERRORS = [
    # (id, model file, header tail, requirement, text at the error, code, message fragments)
    ("unknown-constant", "d.pm", DTMC, "", 'R1: "top" shall hold within M steps.', "M", "E0512",
     ["no constant 'M'", "N"]),
    ("misspelt-constant", "q.sm", QUEUE, "", 'R1: "full" shall hold within hallf time units.', "hallf", "E0512",
     ["no constant 'hallf'", "did you mean 'half'?"]),
    ("real-constant-in-steps", "d.pm", DTMC, "", 'R1: "top" shall hold within w steps.', "w steps", "E0512",
     ["constant 'w' is 2.5", "whole numbers"]),
    ("boolean-constant", "d.pm", DTMC, "", 'R1: "top" shall hold within b steps.', "b steps", "E0512",
     ["is a Boolean"]),
    ("decimal-steps", "d.pm", DTMC, "", 'R1: "top" shall hold within 2.5 steps.', "2.5", "E0512",
     ["2.5 is not a whole number"]),
    ("unit-on-dtmc", "d.pm", DTMC, "", 'R1: "top" shall hold within 5 seconds.', "seconds", "E0512",
     ["a DTMC counts steps, not seconds"]),
    ("unit-undeclared", "q.sm", QUEUE, "", 'R1: "full" shall hold within 5 seconds.', "seconds", "E0512",
     ["time unit is not declared", "with time in seconds"]),
    ("unknown-unit", "q.sm", QUEUE, " with time in seconds", 'R1: "full" shall hold within 5 fortnites.',
     "fortnites", "E0512", ["'fortnites' is not a unit"]),
    ("unknown-model-unit", "q.sm", QUEUE, " with time in secs0nds", 'R1: "full" shall hold within 5 seconds.',
     "secs0nds", "E0512", ["'secs0nds' is not a unit of time", "did you mean 'seconds'?"]),
    ("clock-on-dtmc", "d.pm", DTMC, " with time in seconds", 'R1: "top" shall hold within 5 steps.', "seconds",
     "E0512", ["a DTMC has no clock"]),
    ("timed-ltl-on-ctmc", "q.sm", QUEUE, "",
     'R1: With probability at least 0.1, whenever "busy", "full" shall eventually hold within 1 time units.',
     "With probability", "E0506", ["count jumps of the model, not time", "per trigger"]),
    ("empty-time-interval", "q.sm", QUEUE, "", 'R1: "full" shall hold between 2.5 and 1.5 time units.',
     "between", "E0504", ["interval 2.5..1.5 is empty"]),
]


@pytest.mark.parametrize("case", ERRORS, ids=[c[0] for c in ERRORS])
def test_time_bound_mistakes_are_located(case, tmp_path, cli):
    _, name, model, header, line, needle, code, fragments = case
    text = f'mission "e" uses model "{name}"{header}\n{line}\n'
    (tmp_path / name).write_text(model)
    (tmp_path / "m.req").write_text(text)
    out = tmp_path / "out"
    result = cli("check", tmp_path / "m.req")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert location({"m.req": text}, "m.req", needle) + f": error[{code}]" in result.output, result.output
    for fragment in fragments:
        assert fragment in result.output, result.output
    assert not out.exists()


def test_a_markov_automaton_refuses_a_time_bound_without_an_end(tmp_path):
    (tmp_path / "stream.ma").write_text(STREAM.read_text())
    (tmp_path / "m.req").write_text('mission "s" uses model "stream.ma"\n'
                                    'M1: What is the maximum probability that "done" holds after 1 time units?\n')
    with pytest.raises(AmarlcError) as exc:
        prepare(tmp_path / "m.req", CompileOptions())
    [d] = exc.value.diagnostics
    assert d.code == "E0506" and "only with an end" in d.message and (d.span.line, d.span.column) == (2, 55)


def test_a_domain_has_no_constants_nor_clock(tmp_path):
    domain = textwrap.dedent(SMALL_DOMAIN).lstrip("\n")
    (tmp_path / "small.domain").write_text(domain)
    text = ('mission "e" uses "small.domain"\nG1: Every location shall be visited at least once.\n'
            "R1: The mission shall be complete within K steps.\nR2: The mission shall be complete within 5 minutes.\n"
            "R3: The mission shall be complete within 2.5 steps.\n")
    (tmp_path / "m.req").write_text(text)
    with pytest.raises(AmarlcError) as exc:
        prepare(tmp_path / "m.req", CompileOptions())
    found = {f"m.req:{d.span.line}:{d.span.column}": d for d in exc.value.diagnostics}
    name, unit, decimal = (found[location({"m.req": text}, "m.req", n)] for n in ("K steps", "minutes", "2.5"))
    assert name.code == "E0512" and "a domain has no constants" in name.message and "within 10 steps" in name.hint
    assert unit.code == "E0512" and "counts steps, not minutes" in unit.message
    assert decimal.code == "E0512" and "not a whole number" in decimal.message


def test_time_arithmetic_is_exact():
    """A unit conversion stays a fraction until printed (1/60 hours is not rounded before Storm reads it)."""
    from amarlc.ir.formula import TRUE, Atom, Prob, Steps, Until
    from amarlc.ir.pctl import storm_text
    third = Prob(Until(TRUE, Atom("x"), Steps(None, Fraction(1, 3), time=True)))
    assert storm_text(third) == f'P=? [F<={float(Fraction(1, 3))!r} "x"]'
    assert storm_text(Prob(Until(TRUE, Atom("x"), Steps(Fraction(1, 4), None, time=True)))) == 'P=? [F>=0.25 "x"]'


def test_a_model_that_cannot_be_read_gives_no_second_error_for_its_constants(tmp_path):
    (tmp_path / "m.req").write_text('mission "x" uses model "missing.sm"\nR1: "a" shall hold within K seconds.\n')
    with pytest.raises(AmarlcError) as exc:
        prepare(tmp_path / "m.req", CompileOptions())
    assert [d.code for d in exc.value.diagnostics] == ["E0001"]


def test_the_dd_engine_is_refused_for_continuous_time(tmp_path, cli):
    """Storm 2.0's dd engine builds no CTMC ("not supported by the dd engine") nor Markov automaton ("Cannot
    translate model of this type"): that was an internal error (exit 3), it is now the user's choice to change."""
    (tmp_path / "q.sm").write_text(QUEUE)
    (tmp_path / "m.req").write_text('mission "q" uses model "q.sm"\nQ1: What is the probability that "full" holds '
                                    "within 1 time units?\n")
    result = cli("check", "--engine", "dd", tmp_path / "m.req")
    assert result.exit_code == 2 and "dd engine does not check a CTMC" in result.output, result.output
    assert "--engine sparse" in result.output


def test_symbolic_bounds_on_a_jani_model(tmp_path):
    """stormpy gives no JANI constant's value: amarlc reads it from the file, arithmetic over earlier constants
    included (the coin's `range` is {"op": "*", ...} over K)."""
    program = stormpy.parse_prism_program(str(COIN))
    jani, props = program.to_jani([])
    stormpy.io.export_jani_to_file(str(tmp_path / "coin.jani"), jani, props)
    got = _check(tmp_path, tmp_path / "coin.jani", "coin.jani", """
        mission "coin" uses model "coin.jani" with K = 2
        C1: What is the minimum probability that "finished" holds within range steps?
        """)
    assert got["C1"].requirement.formula == 'Pmin=? [F<=12 "finished"]'
    assert got["C1"].value == pytest.approx(_storm(COIN, 'Pmin=? [F<=12 "finished"]', "K=2"), abs=1e-12)
