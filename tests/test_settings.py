"""Storm's solver settings per query kind (amarlc.storm.settings), and the wrong values bench/settings.py found:
each cell is a test with the real Storm, and the audit itself (a few models of each kind) is a slow test."""

from __future__ import annotations

import math
import random
import sys
from pathlib import Path

import pytest
import stormpy.examples.files

from amarlc import storm
from amarlc.diagnostics import AmarlcError
from amarlc.pipeline import CompileOptions, prepare, verify

ROOT = Path(__file__).resolve().parent.parent


def _results(tmp_path, model: str, name: str, lines: str, header: str = "", **options):
    (tmp_path / name).write_text(model)
    (tmp_path / "m.req").write_text(f'mission "s" uses model "{name}"{header}\n{lines}')
    return {r.requirement.id: r for r in verify(prepare(tmp_path / "m.req", CompileOptions(**options))).results}


# a Markov automaton whose states are all Markovian: a CTMC, 0 -> 1 at 1.45, 1 -> 0 at 1.09
MA = """ma
module chain
  s : [0..2] init 2;
  <> s=0 -> 1.45 : (s'=1);
  <> s=1 -> 1.09 : (s'=0);
  <> s=2 -> 2 : (s'=0);
endmodule
label "a" = s=1;
label "b" = s=1;
"""


def test_an_until_with_a_lower_time_bound_on_a_markov_automaton_is_refused(tmp_path):
    """Storm's Markov automaton engine computes a U[t1,t2] b by IMCA's method, which ignores a: it gave 0.886
    where the value is 0 (bench/settings.py). In English it is E0506; in PCTL an error, not that value."""
    (tmp_path / "m.ma").write_text(MA)
    (tmp_path / "m.req").write_text('mission "s" uses model "m.ma"\n'
                                    'Q1: What is the maximum probability that "a" holds until "b" between 0.3 and 1.5 '
                                    'time units?\n')
    with pytest.raises(AmarlcError) as err:
        prepare(tmp_path / "m.req", CompileOptions())
    (d,) = err.value.diagnostics
    assert d.code == "E0506" and "ignores the until's left side" in d.message
    got = _results(tmp_path, MA, "m.ma", 'Q1: PCTL Pmax=? ["a" U[0.3,1.5] "b"]\n'
                   'Q2: What is the maximum probability that "b" holds between 0.3 and 1.5 time units?\n')
    assert got["Q1"].value is None and "ignores the until's left side" in got["Q1"].error
    assert 0 < got["Q2"].value < 1 and got["Q2"].error is None  # eventually (true U) is computed


def test_a_markov_automatons_interval_is_said_with_its_precision(tmp_path):
    """IMCA's discretisation is accurate to about 1e-6 absolute: 0.3044260 for 0.3044246 (bench/settings.py)."""
    got = _results(tmp_path, MA.replace("init 2", "init 0"), "m.ma",
                   'Q1: What is the maximum probability that "b" holds at time 0.3?\n')
    want = 1.45 / 2.54 * (1 - math.exp(-2.54 * 0.3))
    assert got["Q1"].value == pytest.approx(want, abs=1e-5)
    assert any("about 1e-6 absolute" in n for n in got["Q1"].notes)


# a DTMC that leaves a loop with probability 1/1000: value iteration that stops on a small change stops early
STIFF = """dtmc
module m
  x : [0..3] init 2;
  [] x=0 -> 1:(x'=0);
  [] x=1 -> 1/2:(x'=1) + 1/2:(x'=0);
  [] x=2 -> 1:(x'=3);
  [] x=3 -> 999/1000:(x'=2) + 1/1000:(x'=1);
endmodule
label "b" = x=1;
"""


def test_the_dd_engines_expected_steps_are_said_to_be_unsound(tmp_path):
    """The dd engine gave 1996.01 for 2000 expected steps, with every method Storm offers it (its symbolic solvers
    have no sound one): the value comes with that caveat; the sparse engine's is sound."""
    lines = 'Q1: What is the expected number of steps until "b" holds?\n'
    dd = _results(tmp_path, STIFF, "s.prism", lines, engine="dd")
    sparse = _results(tmp_path, STIFF, "s.prism", lines)
    assert sparse["Q1"].value == pytest.approx(2000, rel=1e-6) and not sparse["Q1"].notes
    assert abs(dd["Q1"].value - 2000) > 1  # Storm's dd value, off by more than its precision
    assert any("--engine sparse gives sound values" in n for n in dd["Q1"].notes)


def test_a_model_over_the_state_limit_is_a_limit_error(tmp_path, cli):
    """It was an internal error: the builder's state limit read a BitVector method stormpy 2.0 does not have."""
    (tmp_path / "poll.sm").write_text((Path(stormpy.examples.files.testfile_dir) / "ctmc" / "polling2.sm").read_text())
    (tmp_path / "m.req").write_text('mission "p" uses model "poll.sm"\nQ1: What is the long-run probability that '
                                    '{s = 1} holds?\n')
    result = cli("check", tmp_path / "m.req", "--max-states", "5")
    assert result.exit_code == 2 and "error[E0702]" in result.output and "more than 5 states" in result.output
    # the advice fits a model of one's own: no locations to merge nor agents to leave out
    assert "narrower variable ranges in poll.sm" in result.output and "merge locations" not in result.output


def test_settings_are_chosen_per_query_kind():
    choose = storm.settings.choose
    assert choose("ctmc", 'R{"up"}=? [I=2]').settings == "sound-absolute-time"
    assert choose("ctmc", 'P=? [true U<=2 "b"]').settings == "sound-absolute-time"
    assert choose("ctmc", 'P=? [F "b"]').settings == "sound"
    assert choose("dtmc", 'R{"up"}=? [I=2]').settings == "sound"
    assert choose("ma", 'Pmax=? [true U[1, 2] "b"]').settings == "sound"  # IMCA at 1e-12 does not end
    assert choose("ma", 'Pmax=? ["a" U[1, 2] "b"]').refused
    assert choose("mdp", 'Rmin=? [F "b"]', "dd").caveat and not choose("mdp", 'Pmax=? [true U<=3 "b"]', "dd").caveat
    assert choose("ctmc", 'R{"r"}=? [LRA]', deadlocks=2).caveat.startswith("the model has 2 states without")


@pytest.mark.slow
def test_the_audit_finds_no_wrong_value_in_amarlcs_settings(capsys, monkeypatch):
    """bench/settings.py on 3 random models of each kind: amarlc's column has no wrong value without a caveat, no
    crash and no timeout (Storm's own settings do: its sound settings on CTMC instantaneous rewards)."""
    sys.path.insert(0, str(ROOT / "bench"))
    from collections import Counter, defaultdict

    import settings as audit

    # the checks that time out are expected ones (below); each of these small models' other checks ends in well
    # under a second, so 8 s per check instead of the bench's 20 keeps every verdict and saves a minute of CI
    monkeypatch.setattr(audit, "LIMIT", 8.0)
    counts: dict = defaultdict(Counter)
    examples: list = []
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for model in audit.models(random.Random(7), 3):
            audit.run_model(model, Path(tmp), counts, examples)
    mine = Counter()
    for (kind, query, engine, settings), c in counts.items():
        if settings == "amarlc":
            mine.update(c)
    assert mine["ok"] > 200
    # Storm's dd engine stops its value iteration by a relative criterion, and where a value is 0 it goes on until
    # the numbers underflow (70 s on a 2-state MDP for an expected reward of 0, 2.5e-321); amarlc says with every
    # such dd value that it is not sound and to use the sparse engine (docs/encoding.md): a dd timeout is that
    slow = [e for e in examples if e[0] == "timeout" and e[4] == "amarlc"]
    assert all(e[3] == "dd" for e in slow), slow
    assert mine["wrong"] == 0 and mine["crash"] == 0, [e[:7] for e in examples]
