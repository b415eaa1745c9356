"""An expected reward per unit of time over a horizon ("the expected cost per step within 10 steps": PRISM's
R=? [C<=T]/T, issue 21's arithmetic over values): Storm computes the total, amarlc divides by the horizon's length
(Storm's properties have no arithmetic over values). Checked against the reference semantics on random trees and
against Storm's total on a CTMC with time in hours; refusals located."""

from __future__ import annotations

import random
import textwrap
from fractions import Fraction
from pathlib import Path

import pytest
import reference as ref
import stormpy

from amarlc.diagnostics import AmarlcError
from amarlc.pipeline import CompileOptions, prepare, verify


def _mission(tmp_path: Path, model: str, name: str, lines: str) -> Path:
    (tmp_path / name).write_text(model)
    (tmp_path / "m.req").write_text(f'mission "m" uses model "{name}"\n' + textwrap.dedent(lines).lstrip("\n"))
    return tmp_path / "m.req"


def _results(tmp_path: Path, model: str, name: str, lines: str) -> dict:
    checked = verify(prepare(_mission(tmp_path, model, name, lines), CompileOptions()))
    return {r.requirement.id: r for r in checked.results}


@pytest.mark.parametrize("seed", range(6))
def test_the_average_per_step_is_the_references_total_divided_by_the_horizon(tmp_path, seed):
    rng = random.Random(2100 + seed)
    mdp = seed % 2 == 0
    tree = ref.random_tree(rng, mdp=mdp)
    direction = rng.choice(["max", "min"]) if mdp else None
    k = rng.randint(1, 4)
    said = {"max": "maximum ", "min": "minimum ", None: ""}[direction]
    total = ref.expected_reward(tree, "cumulative", direction, "p", k)
    bound = total / k + Fraction(1, 10) * rng.choice([-1, 1])
    got = _results(tmp_path, ref.to_prism(tree, mdp), "t.nm", f"""
        Q1: What is the {said}expected cost per step within {k} steps?
        R1: The {said}expected cost per step within {k} steps shall be at most {float(bound):.6g}.
    """)
    for rid in ("Q1", "R1"):
        assert got[rid].error is None, got[rid].error
        assert got[rid].value == pytest.approx(float(total / k), abs=1e-9), rid
        assert got[rid].requirement.formula.endswith(f"[C<={k}]") and got[rid].requirement.divisor == k
    assert got["R1"].satisfied is (total / k <= Fraction(f"{float(bound):.6g}"))
    assert f"divided by {k}" in got["Q1"].requirement.readback


CTMC = """ctmc
module queue
  n : [0..3] init 0;
  [] n<3 -> 0.002:(n'=n+1);
  [] n>0 -> 0.001:(n'=n-1);
endmodule
rewards "waiting"
  true : n;
endrewards
"""


def test_per_hour_over_hours_on_a_model_in_seconds_is_storms_total_divided_by_the_hours(tmp_path):
    """`with time in seconds`: 'per hour within 2 hours' is Storm's R=? [C<=7200] divided by 2, not by 7200;
    'per second within 60 seconds' divides by 60."""
    (tmp_path / "q.sm").write_text(CTMC)
    program = stormpy.parse_prism_program(str(tmp_path / "q.sm"), prism_compatibility=True)

    def storm(formula: str) -> float:
        prop = stormpy.parse_properties(formula, program)[0]
        model = stormpy.build_model(program, [prop])
        return stormpy.model_checking(model, prop, only_initial_states=True).get_value(model.initial_states[0])

    (tmp_path / "m.req").write_text(textwrap.dedent("""\
        mission "m" uses model "q.sm" with time in seconds
        H1: What is the expected waiting per hour within 2 hours?
        S1: What is the expected waiting per second within 60 seconds?
    """))
    got = {r.requirement.id: r for r in verify(prepare(tmp_path / "m.req", CompileOptions())).results}
    assert got["H1"].requirement.formula.endswith("[C<=7200]")
    assert got["H1"].value == pytest.approx(storm('R{"waiting"}=? [C<=7200]') / 2, rel=1e-6)
    assert got["S1"].value == pytest.approx(storm('R{"waiting"}=? [C<=60]') / 60, rel=1e-6)
    assert "per hour" in got["H1"].requirement.readback


DTMC = """dtmc
module m
  s : [0..1] init 0;
  [go] s=0 -> 0.5:(s'=1) + 0.5:(s'=0);
  [go] s=1 -> true;
endmodule
rewards "cost"
  [go] true : 1;
endrewards
"""


@pytest.mark.parametrize("line, column, says", [
    ("Q1: What is the expected cost per hour within 10 steps?", 35, "needs a horizon in steps"),
    ("Q1: What is the expected cost per step within 0 steps?", 31, "longer than 0"),
    ('Q1: What is the maximum probability that "x" eventually holds while the expected cost per step within 3 '
     'steps is at most 2?', 1, "on its own"),
])
def test_an_average_that_cannot_be_computed_is_refused_where_it_is_said(tmp_path, line, column, says):
    path = _mission(tmp_path, DTMC.replace("dtmc", "mdp") + 'label "x" = s=1;\n', "m.nm", line + "\n")
    with pytest.raises(AmarlcError) as err:
        prepare(path, CompileOptions())
    (d,) = [d for d in err.value.diagnostics if d.severity == "error"]
    assert says in d.message and d.code in ("E0506", "E0514")
    if column > 1:
        assert (d.span.line, d.span.column) == (2, column)
