"""CTMCs (`uses model` of a PRISM `ctmc`, read in Storm's PRISM compatibility mode): bounds are time in
the model's unit, there are no policies, and the values are the closed-form ones of a birth-death queue."""

from __future__ import annotations

import math
import random
from pathlib import Path

import ctmc_reference as ref
import numpy as np
import pytest

from amarlc.diagnostics import AmarlcError
from amarlc.pipeline import CompileOptions, prepare, verify

LAMBDA, MU = 2.0, 3.0
MODEL = f"""ctmc
const double lambda = {LAMBDA};
const double mu = {MU};
module queue
  n : [0..2] init 0;
  [] n<2 -> lambda : (n'=n+1);
  [] n>0 -> mu : (n'=n-1);
endmodule
label "full" = n=2;
"""

MISSION = """mission "queue" uses model "q.prism"
Q1: What is the probability that "full" eventually holds?
Q2: What is the probability that "full" holds within 1 time units?
Q3: In the long run, "full" holds with probability at most 0.3.
Q4: What is the expected number of steps until "full" holds?
"""


def _reach_within(t: float) -> float:
    """P(reach n=2 by time t from n=0): uniformisation of the chain with n=2 made absorbing."""
    q = np.array([[-LAMBDA, LAMBDA, 0.0], [MU, -(LAMBDA + MU), LAMBDA], [0.0, 0.0, 0.0]])
    rate = LAMBDA + MU
    p = np.eye(3) + q / rate
    term, total, vec = math.exp(-rate * t), 0.0, np.array([1.0, 0.0, 0.0])
    for k in range(200):
        total += term * vec[2]
        vec = vec @ p
        term *= rate * t / (k + 1)
    return total


@pytest.fixture
def checked(tmp_path):
    (tmp_path / "q.prism").write_text(MODEL)
    (tmp_path / "m.req").write_text(MISSION)
    return verify(prepare(tmp_path / "m.req", CompileOptions()))


def test_a_ctmc_loads_and_its_values_are_the_closed_form_ones(checked):
    got = {r.requirement.id: r for r in checked.results}
    assert checked.mission.model.model_type == "ctmc"
    assert got["Q1"].value == pytest.approx(1.0)
    assert got["Q2"].value == pytest.approx(_reach_within(1.0), abs=1e-6)
    steady = (LAMBDA / MU) ** 2 / (1 + LAMBDA / MU + (LAMBDA / MU) ** 2)  # 4/19
    assert got["Q3"].value == pytest.approx(steady, abs=1e-6) and got["Q3"].satisfied is True
    # expected time to fill from empty: T0 = 1/λ + T1, T1 = 1/(λ+μ) + μ/(λ+μ) T0
    t0 = (1 / LAMBDA + 1 / (LAMBDA + MU)) / (1 - MU / (LAMBDA + MU))
    assert got["Q4"].value == pytest.approx(t0, abs=1e-6)


def test_a_ctmc_has_no_policies_and_its_bounds_read_as_time(checked):
    got = {r.requirement.id: r.requirement for r in checked.results}
    assert got["Q1"].formula == 'P=? [F "full"]'  # no min or max: a chain
    assert "within 1 time unit," in got["Q2"].readback
    assert "expected number of time units" in got["Q4"].readback
    assert not [w for w in checked.mission.warnings if w.code == "W0504"]


def test_the_expected_time_until_is_storms_T_on_a_ctmc(tmp_path):
    """'the expected time until X' is T on a continuous-time model (it named a missing reward structure)."""
    (tmp_path / "q.prism").write_text(MODEL)
    (tmp_path / "m.req").write_text('mission "queue" uses model "q.prism"\n'
                                    'Q1: What is the expected time until "full" holds?\n'
                                    'Q2: The expected waiting time until "full" holds shall be at most 2.\n')
    got = {r.requirement.id: r for r in verify(prepare(tmp_path / "m.req", CompileOptions())).results}
    assert got["Q1"].requirement.formula == 'T=? [F "full"]'
    # first passage 0 -> 2: t0 = 1/lambda + t1, t1 = 1/(lambda+mu) + mu/(lambda+mu) t0
    t0 = (1 / LAMBDA + 1 / (LAMBDA + MU)) / (1 - MU / (LAMBDA + MU))
    assert got["Q1"].value == pytest.approx(t0) == pytest.approx(1.75)
    assert got["Q2"].satisfied is True


def test_a_per_trigger_note_on_a_chain_speaks_of_no_policy(tmp_path):
    (tmp_path / "q.prism").write_text(MODEL + 'label "busy" = n>0;\n')
    (tmp_path / "m.req").write_text('mission "queue" uses model "q.prism"\nB1: Whenever "busy" holds, "full" shall '
                                    'hold within 1 time units with probability at least 0.2.\n')
    (req,) = prepare(tmp_path / "m.req", CompileOptions()).mission.requirements
    assert "every trigger occurrence" in req.note and "policy" not in req.note


def test_a_conditional_probability_on_a_ctmc_is_a_located_error(tmp_path):
    """It was an internal error (exit 3): Storm's conditional engine gives no result on a CTMC."""
    (tmp_path / "q.prism").write_text(MODEL + 'label "busy" = n>0;\n')
    line = 'C1: What is the probability that "full" eventually holds given that "busy" is reached?'
    (tmp_path / "m.req").write_text(f'mission "queue" uses model "q.prism"\n{line}\n')
    with pytest.raises(AmarlcError) as err:
        prepare(tmp_path / "m.req", CompileOptions())
    (d,) = err.value.diagnostics
    assert d.code == "E0506" and "DTMCs and MDPs only" in d.message and (d.span.line, d.span.column) == (2, 5)


# --- issue 21: instantaneous rewards, rewards at a time, questions on a time-bounded 'always' ---------------------

QUEUE21 = """ctmc
module m
  s : [0..1] init 0;
  [] s=0 -> 1:(s'=1);
endmodule
rewards "up"
  s=0 : 1;
endrewards
"""


def _results(tmp_path, model: str, lines: str, name: str = "q.prism", header: str = ""):
    (tmp_path / name).write_text(model)
    (tmp_path / "m.req").write_text(f'mission "q" uses model "{name}"{header}\n{lines}')
    checked = verify(prepare(tmp_path / "m.req", CompileOptions()))
    return {r.requirement.id: r for r in checked.results}


def test_an_instantaneous_reward_on_a_ctmc_is_the_transient_value(tmp_path):
    """Storm's sound settings gave 1.7e-319 for e^-2 (their relative criterion shrinks the Fox-Glynn error without
    end while a state's value is 0); the reward at time 2 is the probability of being in s=0 then."""
    got = _results(tmp_path, QUEUE21, "R1: What is the expected up at step 2?\n"
                   "R2: What is the probability that {s = 0} holds at time 2?\n"
                   "R3: What is the expected up at time 0.5?\n")
    assert got["R1"].value == pytest.approx(math.exp(-2), abs=1e-6)
    assert got["R2"].value == pytest.approx(math.exp(-2), abs=1e-6)
    assert got["R3"].value == pytest.approx(math.exp(-0.5), abs=1e-6)
    assert got["R1"].requirement.formula == 'R{"up"}=? [I=2]' and got["R1"].solver == "sound-absolute-time"
    assert got["R1"].requirement.readback == "the expected up at time 2 time units"
    assert "not after 2 jumps" in got["R1"].requirement.note
    # s=1 has no command (Storm completes it with a self-loop and no reward), but "up" gives it none anyway
    assert not [n for r in got.values() for n in r.notes if "without any command" in n]


def test_a_reward_at_a_time_says_the_time_as_a_decimal_a_constant_or_a_unit(tmp_path):
    model = QUEUE21.replace("ctmc\n", "ctmc\nconst double T = 1.5;\n")
    got = _results(tmp_path, model, "R1: What is the expected up at time 2.5?\n"
                   "R2: What is the expected up at time T?\nR3: What is the expected up at time 30 seconds?\n"
                   "R4: The expected up at time T shall be at most 0.2.\n", header=" with time in minutes")
    assert got["R1"].value == pytest.approx(math.exp(-2.5), abs=1e-9)
    assert got["R2"].value == pytest.approx(math.exp(-1.5), abs=1e-9) and got["R2"].requirement.formula == \
        'R{"up"}=? [I=1.5]'
    assert got["R3"].value == pytest.approx(math.exp(-0.5), abs=1e-9)
    assert got["R3"].requirement.readback == "the expected up at time 0.5 minutes"
    assert got["R4"].satisfied is (math.exp(-1.5) <= 0.2)


def test_a_reward_at_a_time_on_a_markov_automaton_is_refused_where_storm_gives_none(tmp_path):
    """Storm returns no result for I=t on a Markov automaton (amarlc failed on it with an internal error)."""
    (tmp_path / "a.ma").write_text("ma\nmodule m\n s : [0..1] init 0;\n <> s=0 -> 2 : (s'=1);\n <> s=1 -> 1 : true;\n"
                                   "endmodule\nrewards \"r\"\n s=0 : 1;\nendrewards\n")
    (tmp_path / "m.req").write_text('mission "a" uses model "a.ma"\nR1: What is the maximum expected r at time 1?\n')
    with pytest.raises(AmarlcError) as err:
        prepare(tmp_path / "m.req", CompileOptions())
    (d,) = err.value.diagnostics
    assert d.code == "E0506" and "not on a Markov automaton" in d.message


def test_a_question_on_always_after_a_time_is_one_minus_its_complement(tmp_path):
    """Issue 21, item 7: the question was E0506 while the bounded requirement was checked."""
    model = ("ctmc\nmodule m\n  x : [0..2] init 1;\n  [] x=1 -> 0.001 : (x'=0) + 0.02 : (x'=2);\n"
             "  [] x=2 -> 0.05 : (x'=1);\n  [] x=0 -> 0.01 : (x'=1);\nendmodule\nlabel \"up\" = x>0;\n")
    got = _results(tmp_path, model, 'Q1: What is the probability that {x > 0} always holds after 200 seconds?\n'
                   'Q2: What is the probability that "up" always holds after 200 seconds?\n'
                   'Q3: "up" shall always hold after 200 seconds with probability at least 0.1.\n'
                   'Q4: What is the probability that "up" always holds during the first 200 seconds?\n',
                   header=" with time in seconds")
    chain = ref.Chain(((0, 0.01, 0), (0.001, 0, 0.02), (0, 0.05, 0)), 1, {"up": frozenset({1, 2})})
    every = frozenset(range(3))
    after = 1 - ref.until(chain, every, frozenset({0}), 200, None)
    assert got["Q1"].value == pytest.approx(after, abs=1e-6) == got["Q2"].value
    assert got["Q1"].requirement.formula == "P=? [F>=200 !(x > 0)]" and got["Q1"].requirement.complement
    assert got["Q1"].requirement.readback.startswith("1 minus the probability that")
    assert got["Q3"].value == pytest.approx(1 - after, abs=1e-6) and got["Q3"].satisfied is (after >= 0.1)
    assert got["Q4"].value == pytest.approx(ref.always_within(chain, frozenset({1, 2}), 200), abs=1e-6)


def test_the_expected_time_on_a_chain_with_a_constant_named_t(tmp_path):
    """Storm's parser read the T of T=? as the model's constant T ("Expected expression T to be of boolean type"),
    and amarlc blamed the user's expression (E0602)."""
    got = _results(tmp_path, MODEL.replace("ctmc\n", "ctmc\nconst double T = 2;\n"),
                   'Q1: What is the expected time until "full" holds?\nQ2: What is the probability that "full" holds '
                   'within T time units?\n')
    t0 = (1 / LAMBDA + 1 / (LAMBDA + MU)) / (1 - MU / (LAMBDA + MU))
    assert got["Q1"].value == pytest.approx(t0) and got["Q1"].requirement.formula == 'Tmin=? [F "full"]'
    assert "minimum" not in got["Q1"].requirement.readback and "policy" not in got["Q1"].requirement.readback
    assert got["Q2"].value == pytest.approx(_reach_within(2.0), abs=1e-6)


def test_a_deadlock_states_reward_is_noted(tmp_path):
    """Storm's builder gives a state without any command (completed with a self-loop) no reward: the value leaves
    the reward of s=1 out, and amarlc says so; with a command looping there, the reward counts."""
    model = ("ctmc\nmodule m\n  s : [0..1] init 0;\n  [] s=0 -> 2 : (s'=1);\nendmodule\n"
             "rewards \"r\"\n  s=1 : 1;\nendrewards\n")
    got = _results(tmp_path, model, "R1: What is the expected r at time 1?\n"
                   "R2: What is the expected r until {s = 1}?\n")
    assert got["R1"].value == 0.0 and "gives it a reward of up to 1, which this value leaves out" in \
        " ".join(got["R1"].notes)
    assert not got["R2"].notes  # the reward until s=1 does not count s=1's own
    looped = model.replace("endmodule", "  [] s=1 -> 1 : (s'=1);\nendmodule")
    got = _results(tmp_path, looped, "R1: What is the expected r at time 1?\n")
    assert got["R1"].value == pytest.approx(1 - math.exp(-2), abs=1e-9) and not got["R1"].notes


def test_random_chains_agree_with_the_reference_on_every_reading(tmp_path):
    """bench/ctmc.py's 25 readings (rewards at a time, within a time, until, in total and in the long run among
    them) on 8 seeded chains: no disagreement (the bench runs 420 chains)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    from ctmc import check_chain

    rng = random.Random(21)
    outcomes = [o for _ in range(8)
                for _, o, _ in check_chain(ref.random_chain(rng, rewards=True, impulses=True), rng, tmp_path)]
    assert len(outcomes) == 200 and outcomes.count("ok") >= 190
    assert all(o == "ok" or o.startswith("storm: InvalidStateException: The uniformization rate") for o in outcomes)
