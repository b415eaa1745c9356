"""`explain` prints the same lints as `check` (all of the front end's warnings), before building anything."""

from __future__ import annotations

import re

from typer.testing import CliRunner

from amarlc.cli import app

MODEL = """mdp
module m
  s : [0..2] init 0;
  [a] s=0 -> 0.5:(s'=1) + 0.5:(s'=2);
  [b] s=0 -> 1:(s'=2);
  [a] s>0 -> 1:(s'=s);
endmodule
label "goal" = s=1;
rewards "cost" [a] true : 1; endrewards
"""

MISSION = """mission "lints" uses model "m.prism"

U1: The maximum probability that "goal" eventually holds shall be at least 0.
U2: PCTL !"goal" | P>=0.5 [F "goal"]
U3: What is the probability that "goal" eventually holds?
"""

DOMAIN = """domain "d"
locations a b
zone hot: b b
cost battery
agent type robot
agent r1: robot at a
route a <-> b: battery 1
"""

DOMAIN_MISSION = """mission "d" uses "d.domain"
G1: Every location shall be visited at least once.
R1: The expected battery until the mission is complete shall be at most 5.
"""


def _codes(output: str) -> list[str]:
    return re.findall(r"warning\[(W\d{4})\]", output)


def test_explain_and_check_print_the_same_lints(tmp_path):
    (tmp_path / "m.prism").write_text(MODEL)
    (tmp_path / "mission.req").write_text(MISSION)
    (tmp_path / "d.domain").write_text(DOMAIN)
    (tmp_path / "d.req").write_text(DOMAIN_MISSION)
    runner = CliRunner()
    for name, expected in [("mission.req", {"W0501", "W0504", "W0601"}), ("d.req", {"W0201"})]:
        explain = runner.invoke(app, ["explain", str(tmp_path / name)])
        check = runner.invoke(app, ["check", str(tmp_path / name)])
        assert explain.exit_code == 0, explain.output
        assert set(_codes(explain.output)) == expected, explain.output
        assert _codes(explain.output) == _codes(check.output), (explain.output, check.output)
