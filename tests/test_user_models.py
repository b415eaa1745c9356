"""Requirements in English against existing models (`uses model`): the English gives what Storm
gives for the published formula on the same model."""

from __future__ import annotations

import pytest
from helpers import EXAMPLES

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify

PUBLISHED = {
    "knuth-yao": ({}, {
        "K1": "P=? [F s=7 & d=1]",
        "K2": "P=? [F s=7 & d=6]",
        "K3": 'P=? [F "done"]',
        "K4": 'R{"coin_flips"}=? [F "done"]',
        "K5": "P=? [F s=7 & d=3]",
        "K6": "P=? [F<=3 s=7]",
    }),
    "shared-coin": ({"K": "2"}, {
        "C1": 'Pmin=? [F "finished"]',
        "C2": 'Pmin=? [F "finished" & "all_coins_equal_1"]',
        "C3": 'Pmin=? [F "finished" & "all_coins_equal_0"]',
        "C4": 'Pmin=? [F "finished" & "all_coins_equal_1"]',
        "C5": 'R{"steps"}max=? [F "finished"]',
        "C6": 'R{"steps"}min=? [F "finished"]',
    }),
}


@pytest.mark.parametrize("example", sorted(PUBLISHED))
def test_english_matches_published_formulas(example):
    constants, formulas = PUBLISHED[example]
    compiled = verify(prepare(EXAMPLES / example / "mission.req", CompileOptions()))
    got = {r.requirement.id: r.value for r in compiled.results}
    model_path = compiled.mission.model.path
    mf = storm.load_model_file(model_path, constants)
    props = [storm.parse_property(mf.description, f) for f in formulas.values()]
    built = storm.build(mf.description, props)
    for (rid, text), prop in zip(formulas.items(), props):
        assert got[rid] == pytest.approx(storm.check(built, prop).value, abs=1e-6), (rid, text)
    assert compiled.exit_code == 0


def test_knuth_yao_values():
    compiled = verify(prepare(EXAMPLES / "knuth-yao" / "mission.req", CompileOptions()))
    got = {r.requirement.id: r for r in compiled.results}
    assert got["K1"].value == pytest.approx(1 / 6)
    assert got["K4"].value == pytest.approx(11 / 3)
    assert got["K3"].satisfied and got["K5"].satisfied and got["K6"].satisfied
    assert got["K1"].requirement.formula == "P=? [F (s = 7 & d = 1)]"  # a DTMC: no min or max


def test_shared_coin_is_an_mdp_with_min_and_max():
    compiled = verify(prepare(EXAMPLES / "shared-coin" / "mission.req", CompileOptions()))
    got = {r.requirement.id: r for r in compiled.results}
    assert got["C5"].value == pytest.approx(75, abs=1e-4) and got["C6"].value == pytest.approx(48, abs=1e-4)
    assert got["C4"].requirement.formula.startswith("Pmin=?")  # "under every policy"
    assert got["C2"].value >= 0.25  # Aspnes and Herlihy's bound (K-1)/(2K)


def test_user_model_errors_are_located(cli, write, tmp_path):
    (tmp_path / "die.prism").write_text((EXAMPLES / "knuth-yao" / "die.prism").read_text())
    bad_label = write("m.req", 'mission "d" uses model "die.prism"\nK1: "dnoe" shall eventually hold.\n')
    result = cli("check", bad_label)
    assert result.exit_code == 2 and 'no label "dnoe"' in result.output and "did you mean 'done'?" in result.output
    bad_var = write("m2.req", 'mission "d" uses model "die.prism"\nK1: {ss = 7} shall eventually hold.\n')
    result = cli("check", bad_var)
    assert result.exit_code == 2 and "'ss' is not a variable" in result.output and "did you mean 's'?" in result.output
    open_constant = write("m3.req", 'mission "c" uses model "coin.prism"\nC1: "finished" shall eventually hold.\n')
    (tmp_path / "coin.prism").write_text((EXAMPLES / "shared-coin" / "coin.prism").read_text())
    result = cli("check", open_constant)
    assert result.exit_code == 2 and "leaves constants undefined: K" in result.output
    wrong_constant = write("m4.req", 'mission "c" uses model "coin.prism" with L = 2\nC1: "finished" shall eventually hold.\n')
    result = cli("check", wrong_constant)
    assert result.exit_code == 2 and "no constant 'L'" in result.output
    goal = write("m5.req", 'mission "d" uses model "die.prism"\nG1: Every location shall be visited.\n')
    result = cli("check", goal)
    assert result.exit_code == 2 and "mission goals need a domain" in result.output


def test_a_global_variable_of_the_model_is_a_condition(write):
    """The shared coin's counter is a PRISM `global` variable: an expression over it was refused as 'not a
    variable or constant of the model' (module variables only were listed)."""
    mission = write("coin.req", f'mission "c" uses model "{EXAMPLES / "shared-coin" / "coin.prism"}" with K = 2\n'
                    "C1: What is the maximum probability that {counter = 2} eventually holds?\n")
    compiled = verify(prepare(mission, CompileOptions()))
    got = compiled.results[0]
    mf = storm.load_model_file(compiled.mission.model.path, {"K": "2"})
    prop = storm.parse_property(mf.description, "Pmax=? [F counter=2]")
    assert got.value == pytest.approx(storm.check(storm.build(mf.description, [prop]), prop).value, abs=1e-6)
    assert 0 < got.value <= 1


def test_header_settings_join_with_and_and_a_broken_header_gives_no_mdp_warning(write, cli):
    write("q.sm", "ctmc\nconst int N;\nmodule q n : [0..N] init 0; [] n<N -> 2 : (n'=n+1); endmodule\n"
          'label "full" = n=N;\n')
    mission = write("a.req", 'mission "q" uses model "q.sm" with N = 2 and time in seconds\n'
                    'C1: What is the probability that "full" holds within 1 minutes?\n')
    got = verify(prepare(mission, CompileOptions())).results[0]
    assert got.requirement.formula == 'P=? [F<=60 "full"]' and got.value == pytest.approx(1.0, abs=1e-6)
    # a header in error: the model's type is unknown, so no warning may speak of an MDP's policies
    broken = write("b.req", 'mission "q" uses model "q.sm" with J = 2\n'
                   'C1: What is the probability that "full" eventually holds?\n')
    result = cli("check", broken)
    assert result.exit_code == 2 and "E0601" in result.output and "W0504" not in result.output
