"""A bound and a query of the same quantity are one Storm check on the whole model (infiltration's R1 "at most
0.3" and R2 "minimise" each took 8 s): the values are Storm's either way, the second reports no time."""

from __future__ import annotations

import textwrap

from helpers import SMALL_DOMAIN

from amarlc import storm
from amarlc.pipeline import CompileOptions, prepare, verify


def test_the_same_formula_is_checked_once(tmp_path, monkeypatch):
    (tmp_path / "small.domain").write_text(textwrap.dedent(SMALL_DOMAIN))
    (tmp_path / "m.req").write_text(textwrap.dedent("""\
        mission "small" uses "small.domain"
        G1: Every location shall be visited at least once.
        R1: The expected battery until the mission is complete shall be at most 5.
        R2: Minimise the expected battery until the mission is complete.
        R3: The expected risk until the mission is complete shall be at most 0.2.
        """))
    asked = []
    real = storm.check

    def counted(built, prop, *args, **kwargs):  # Storm itself answers; the test only counts the questions
        asked.append((built.stats.states, str(prop)))
        return real(built, prop, *args, **kwargs)

    monkeypatch.setattr(storm, "check", counted)
    s = verify(prepare(tmp_path / "m.req", CompileOptions(engine="sparse", storm_check=False)))
    got = {r.requirement.id: r for r in s.results}
    assert got["R1"].requirement.formula == got["R2"].requirement.formula
    assert got["R1"].value == got["R2"].value and got["R1"].value > 0
    assert got["R1"].satisfied is (got["R1"].value <= 5) and got["R2"].satisfied is None
    whole = max(n for n, _ in asked)  # the whole model (the other checks are on policies' chains)
    on_whole = [f for n, f in asked if n == whole]
    assert len([f for f in on_whole if "battery" in f]) == 1, on_whole
    assert any("risk" in f for f in on_whole)
