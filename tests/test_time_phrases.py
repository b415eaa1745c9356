"""'during the first k steps' and 'in no more than k steps' (issue 15's time phrasings) give Storm's
value of the published formula on the Knuth-Yao die."""

from __future__ import annotations

import pytest
from helpers import EXAMPLES

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify

SENTENCES = {
    "T1": ('not {s = 7} shall always hold during the first 3 steps with probability at least 0.5.',
           "P=? [F<=3 s=7]"),  # G<=3 !a (Storm's parser takes no bounded G): 1 - P[F<=3 a]
    "T2": ('{s = 7} shall eventually hold in no more than 4 steps with probability at least 0.5.',
           "P=? [F<=4 s=7]"),
}


def test_during_the_first_and_in_no_more_than(tmp_path):
    die = EXAMPLES / "knuth-yao" / "die.prism"
    (tmp_path / "die.prism").write_text(die.read_text())
    lines = [f"{rid}: {text}" for rid, (text, _) in SENTENCES.items()]
    (tmp_path / "m.req").write_text('mission "t" uses model "die.prism"\n' + "\n".join(lines) + "\n")
    checked = verify(prepare(tmp_path / "m.req", CompileOptions()))
    got = {r.requirement.id: r for r in checked.results}
    mf = storm.load_model_file(str(tmp_path / "die.prism"))
    props = {rid: storm.parse_property(mf.description, f) for rid, (_, f) in SENTENCES.items()}
    built = storm.build(mf.description, list(props.values()))
    for rid, prop in props.items():
        want = storm.check(built, prop).value
        want = 1 - want if rid == "T1" else want
        assert got[rid].value == pytest.approx(want, abs=1e-9), rid
        assert got[rid].satisfied == (want >= 0.5)
    assert 0 < got["T1"].value < 1 and 0 < got["T2"].value < 1  # neither is trivial
    assert "never (within 3 steps) {s = 7} holds" in got["T1"].requirement.readback
