"""Malformed or meaningless English requirements: located, helpful errors, exit code 2."""

from __future__ import annotations

import textwrap

import pytest
from helpers import SMALL_DOMAIN, location

D = textwrap.dedent(SMALL_DOMAIN).lstrip("\n") + "route d -> b: battery 1, damage 0.1\n"
HEAD = 'mission "e" uses "small.domain"\nG1: Every location shall be visited at least once.\n'

# (id, requirement line, (text at the error, offset), message fragments)
CASES = [
    ("misspelt-verb", "R1: Minimse the expected battery until the mission is complete.", ("Minimse", 0),
     ["did you mean 'minimise'?"]),
    ("misspelt-modal", "R1: r0 shal eventually be at b.", ("shal eventually", 0), ["did you mean 'shall'?"]),
    ("unknown-location", "R1: r0 shall eventually be at bb.", ("bb", 0), ["'bb' is not a location", "did you mean 'b'?"]),
    ("unknown-agent", "R1: Whenever r9 is at b, eventually r0 is at c.", ("r9", 0),
     ["'r9' is not an agent", "did you mean 'r0'?"]),
    ("unknown-cost", "R1: Minimise the expected batery until the mission is complete.", ("batery", 0),
     ["'batery' is not a cost", "did you mean 'battery'?"]),
    ("probability-above-one", "R1: No robot shall ever be damaged with probability at least 1.5.", ("1.5", 0),
     ["between 0 and 1, got 1.5"]),
    ("percent-without-sign", "R1: No robot shall ever be damaged with probability at least 90.", ("90", 0),
     ["between 0 and 1, got 90", "write 90% or 0.9"]),
    ("impossible-strict", "R1: No robot shall ever be damaged with probability greater than 1.", ("greater", 0),
     ["can never hold"]),
    ("empty-interval", "R1: The mission shall be complete between 5 and 2 steps.", ("between 5", 0),
     ["interval 5..2 is empty"]),
    ("same-scope-ends", "R1: Between r0 is at b and r0 is at b, r1 is damaged shall never hold.", ("Between", 0),
     ["opens and closes on the same condition"]),
    ("two-probabilities", "R1: With probability at least 0.5, eventually r0 is at b with probability at least 0.9.",
     ("With", 0), ["two probability bounds"]),
    ("two-time-bounds", "R1: r0 is at b shall eventually hold within 3 steps within 4 steps.", ("within 4", 0),
     ["two time bounds"]),
    ("trigger-between", "R1: Between r0 is at b and r1 is at d, whenever r0 is at c, eventually r1 is at b "
     "with probability at least 0.9.", ("Between", 0), ["not supported", "conditional probability"]),
    ("timed-precedence", "R1: r0 is at b shall precede r1 is at c within 3 steps.", ("r0 is", 0),
     ["not supported", "time bound on precedence"]),
    ("never-after-a-trigger", "R1: Whenever r0 is at b, r1 shall never be at c.", ("never be", 0),
     ["unexpected 'never'", "use a scope: 'After r1 is at A, r1 shall never be at S.'"]),
    ("scoped-bounded-existence", "R1: After r0 is at b, r1 is at c shall hold at most 2 times.", ("After", 0),
     ["not supported", "global scope only"]),
    ("missing-period", "R1: r0 shall eventually be at b", ("", -1), ["ends too early", "'.'"]),
    ("unknown-noun", "R1: Every robto shall eventually be at b.", ("robto", 0), ["did you mean 'robot'?"]),
    ("complete-not-mission", "R1: The robot shall be complete within 5 steps.", ("robot", 0),
     ["only the mission is complete"]),
    ("double-negative", "R1: No robot shall never be damaged.", ("No robot", 0), ["double negative"]),
    ("reward-with-probability", "R1: The expected battery until the mission is complete shall be at most 9 "
     "with probability at least 0.9.", ("The expected", 0), ["takes no probability bound"]),
    ("scoped-reward", "R1: Before r0 is at b, the expected battery until the mission is complete shall be at most 9.",
     ("Before", 0), ["apply to patterns, not to expected rewards"]),
    ("tradeoff-same", "R1: Trade off battery against battery.", ("Trade", 0), ["different objectives"]),
    ("question-mark", "R1: What is the maximum probability that the mission is complete shall eventually hold.",
     ("hold.", 4), ["'?'"]),
    ("cost-at-step", "R1: What is the expected battery at step 3?", ("at step", 0), ["paid per move"]),
    ("less-than-zero-steps", "R1: The mission shall be complete in less than 0 steps.", ("in less", 0),
     ["less than 0 steps"]),
    ("goal-with-probability", "G2: Every location shall be visited at least twice with probability at least 0.5.",
     ("with probability", 0), ["mission goal takes no probability"]),
    ("unknown-flag", "R1: Eventually, flag fx is collected.", ("flag fx", 0), ["not a flag"]),
    ("too-many-agents", "R1: Eventually, at least 3 robots are in a hot zone.", ("at least 3", 0),
     ["only 2 such agents"]),
    ("selection-unknown", "S1: Select the policy with the most cookies whose risk is at most 0.3.", ("cookies", 0),
     ["'cookies' is not a cost"]),
    ("label-in-domain", 'R1: "elected" shall eventually hold.', ('"elected"', 0), ["not a label amarlc knows"]),
    ("flags-too-many", "R1: Eventually, at least 5 flags are collected.", ("5", 0), ["only 3 flags exist"]),
    ("mission-word", "R1: The mission shall be finished within 5 steps.", ("finished", 0), ["unexpected 'finished'"]),
    ("bad-bound-word", "R1: No robot shall ever be damaged with probability at leest 0.9.", ("leest", 0),
     ["did you mean 'least'?"]),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_malformed_english_is_located_and_helpful(case, tmp_path, cli):
    _, line, where, fragments = case
    text = HEAD + line + "\n"
    (tmp_path / "small.domain").write_text(D)
    (tmp_path / "m.req").write_text(text)
    out = tmp_path / "out"
    result = cli("compile", tmp_path / "m.req", "-o", out)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert location({"m.req": text}, "m.req", *where) in result.output, result.output
    for fragment in fragments:
        assert fragment in result.output, result.output
    assert not out.exists()


def test_at_least_30_cases():
    assert len(CASES) >= 30
