"""CTMCs (`uses model` of a PRISM `ctmc`, read in Storm's PRISM compatibility mode): bounds are time in
the model's unit, there are no policies, and the values are the closed-form ones of a birth-death queue."""

from __future__ import annotations

import math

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
    assert "within 1 time units" in got["Q2"].readback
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
