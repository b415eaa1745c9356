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
