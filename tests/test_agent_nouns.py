"""A domain's agent type named like a built-in noun (rover, drone, ...) means that type, not every agent."""

from __future__ import annotations

import re

import pytest

from amarlc.pipeline import CompileOptions, prepare

DOMAIN = """domain "mixed team"
locations a b s1
cost battery
agent type rover
agent type drone
agent r1: rover at a
agent d1: drone at a
route a <-> b: battery 1
route b <-> s1: battery 1
route a <-> s1: battery 3
"""


def _agents_in_label(tmp_path, sentence) -> set[str]:
    """The agents the generated model's label for S1 speaks of."""
    (tmp_path / "team.domain").write_text(DOMAIN)
    (tmp_path / "m.req").write_text(f'mission "m" uses "team.domain"\n'
                                    f'G1: Every location shall be visited at least once.\n{sentence}\n')
    prism = prepare(tmp_path / "m.req", CompileOptions()).prism_text
    label = next(line for line in prism.splitlines() if line.startswith('label "S1'))
    return set(re.findall(r"\b(r1|d1) =", label.split("//")[0]))


@pytest.mark.parametrize("noun, agents", [("The rover", {"r1"}), ("The drone", {"d1"}), ("Every rover", {"r1"}),
                                          ("No drone", {"d1"})])
def test_the_domains_type_name_wins(tmp_path, noun, agents):
    verb = "shall ever be" if noun.startswith("No") else "shall never be"
    assert _agents_in_label(tmp_path, f"S1: {noun} {verb} at s1.") == agents


@pytest.mark.parametrize("noun", ["No agent", "No robot", "No vehicle"])
def test_a_builtin_noun_the_domain_does_not_define_means_every_agent(tmp_path, noun):
    assert _agents_in_label(tmp_path, f"S1: {noun} shall ever be at s1.") == {"r1", "d1"}
