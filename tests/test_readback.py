"""Read-backs are English a domain expert can check: no doubled verbs, whatever the condition."""

from __future__ import annotations

import textwrap

import pytest
from helpers import SMALL_DOMAIN

from amarlc.pipeline import CompileOptions, prepare

SENTENCES = [
    'U1: not (r0 is in a hot zone) shall hold until the mission is complete.',
    'U2: r1 is at a shall hold until r0 is at b.',
    'U3: not (every location has been visited) shall hold until the mission is complete.',
]


@pytest.mark.parametrize("sentence", SENTENCES)
def test_until_with_negated_or_plain_condition_reads_once(tmp_path, sentence):
    (tmp_path / "small.domain").write_text(textwrap.dedent(SMALL_DOMAIN))
    text = f'mission "m" uses "small.domain"\nG1: Every location shall be visited at least once.\n{sentence}\n'
    (tmp_path / "m.req").write_text(text)
    mission = prepare(tmp_path / "m.req", CompileOptions()).mission
    req = next(r for r in mission.requirements if r.id == sentence.split(":")[0])
    assert "until" in req.readback
    assert "holds holds" not in req.readback and " holds until" not in req.readback.replace('" holds until', "")


def test_until_on_a_model_label_reads_once(tmp_path):
    (tmp_path / "m.prism").write_text('dtmc\nmodule m s:[0..1]; [] s=0 -> (s\'=1); [] s=1 -> true; endmodule\n'
                                      'label "goal" = s=1;\n')
    text = 'mission "m" uses model "m.prism"\nU1: not "goal" shall hold until "goal" with probability at least 0.1.\n'
    (tmp_path / "m.req").write_text(text)
    mission = prepare(tmp_path / "m.req", CompileOptions()).mission
    assert 'not "goal" holds until "goal" holds' in mission.requirements[0].readback


SCOPED = [
    ('B1: Before "b" holds, "a" shall eventually hold.', '"a" holds at some point before "b" holds'),
    ('B2: Before "b", "a" shall never hold.', '"a" holds at no point before "b" holds'),
    ('B3: Between "a" holds and "b" holds, "a" shall eventually hold.', 'in every stretch that starts when "a" holds'),
    ('B4: After "a" is true until "b" holds, "a" shall never hold.', 'runs until "b" holds'),
]


@pytest.mark.parametrize("sentence, fragment", SCOPED)
def test_scoped_patterns_read_without_doubled_verbs(tmp_path, sentence, fragment):
    """A scope's condition may end in 'holds' ('Before "b" holds, ...'), and the read-back said '"a" holds
    happens before "b" holds happens'."""
    (tmp_path / "m.prism").write_text('dtmc\nmodule m s:[0..2]; [] s<2 -> (s\'=s+1); [] s=2 -> true; endmodule\n'
                                      'label "a" = s=1;\nlabel "b" = s=2;\n')
    (tmp_path / "m.req").write_text(f'mission "m" uses model "m.prism"\n{sentence}\n')
    req = prepare(tmp_path / "m.req", CompileOptions()).mission.requirements[0]
    assert fragment in req.readback
    assert "holds happen" not in req.readback and "holds holds" not in req.readback


DIE_MODES = [
    ('A1: In mode {s < 7}, "done" shall never hold.', '"done" holds at no point in the stretch'),
    ("A2: In mode {s < 7}, {s = 3} shall precede {s = 4}.",
     "{s = 4} holds at no point in the stretch before the first point where {s = 3} holds"),
    ("A3: In mode {s < 7}, whenever {s = 1} holds, {s = 3} shall eventually hold within 2 steps with probability at "
     "least 0.4.", "every time {s = 1} holds in the stretch, with probability at least 0.4 from then on, {s = 3} "
     "holds at some point within 2 steps in the stretch"),
    ("A4: In mode {s < 7}, {s = 3} shall eventually hold.", "{s = 3} holds at some point in the stretch"),
    ("A5: In mode {s < 7}, {s = 3} shall hold until {s = 4}.",
     "{s = 3} holds until {s = 4} holds, which must happen in the stretch"),
    ("A6: In mode {s < 7}, when {s = 1} becomes true, {s = 3} shall hold within 2 steps.",
     "every time it becomes true that {s = 1} holds (holding at the start counts) in the stretch, {s = 3} holds at "
     "some point within 2 steps in the stretch"),
    ("A7: In mode {s < 7}, {s = 1} shall hold for at least 2 steps.",
     "it goes on holding in at least 2 consecutive states (or until the stretch ends)"),
    ("A8: In mode {s < 7}, {s < 4} shall always hold.", "every time {s < 7} holds, {s < 4} holds"),
    ("A9: When {s = 1} becomes true, {s = 3} shall hold within 1 steps with probability at least 0.9.",
     "with probability at least 0.9 from then on, within 1 step, {s = 3} holds"),
]


def test_mode_scopes_read_as_stretches_without_policies_on_a_chain(tmp_path):
    """In a mode scope the read-back spoke of the segment's end as a formula ('"done" holds at no point before not
    {s < 7} holds', '{s = 4} holds at no point before if {s < 7} holds then {s = 3} holds') and of policies on a
    DTMC ('under every policy from then on')."""
    from helpers import EXAMPLES

    from amarlc.report.terminal import explanation_text

    (tmp_path / "die.prism").write_text((EXAMPLES / "knuth-yao" / "die.prism").read_text())
    lines = [s for s, _ in DIE_MODES] + ['L1: In the long run, "done" shall hold with probability at least 0.5.']
    (tmp_path / "m.req").write_text('mission "die" uses model "die.prism"\n' + "\n".join(lines) + "\n")
    mission = prepare(tmp_path / "m.req", CompileOptions()).mission
    got = {r.id: " ".join(r.readback.split()) for r in mission.requirements}
    for sentence, fragment in DIE_MODES:
        rid = sentence.split(":")[0]
        assert fragment in got[rid], (rid, got[rid])
    for rid, text in got.items():
        assert "not {s < 7}" not in text and "if {s < 7} holds then" not in text, (rid, text)
        assert "policy" not in text and "holds holds" not in text, (rid, text)
    shown = explanation_text(mission)
    assert "pattern:  steady state, scope globally" in shown and "steady_state" not in shown
    assert "there is a policy" not in shown and "policies: not applicable" in shown


def test_a_question_on_a_chain_speaks_of_no_policy(tmp_path):
    """On a DTMC a question's reading said 'optimum over policies' (a chain has none)."""
    (tmp_path / "m.prism").write_text('dtmc\nmodule m s:[0..1]; [] s=0 -> (s\'=1); [] s=1 -> true; endmodule\n'
                                      'label "goal" = s=1;\n')
    (tmp_path / "m.req").write_text('mission "m" uses model "m.prism"\nQ1: What is the probability that "goal" '
                                    'eventually holds?\nQ2: What is the minimum, over all reachable states, of the '
                                    'probability that "goal" eventually holds?\n')
    for req in prepare(tmp_path / "m.req", CompileOptions()).mission.requirements:
        assert req.reading.quantifier == "none", req.id
