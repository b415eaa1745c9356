"""The mission front end: typed syntax trees with spans, and every independent error of a mission and its
domain reported in one run."""

from __future__ import annotations

import textwrap

import pytest
from helpers import EXAMPLES, SMALL_DOMAIN, location

from amarlc.diagnostics import AmarlcError, Span
from amarlc.front.mission import load_mission, read_mission
from amarlc.front.mission_syntax import (
    Core,
    IsAt,
    IsState,
    NounPhrase,
    PatternSentence,
    ProbabilityPhrase,
    RewardSentence,
    StepBound,
    UsesDomain,
    mission_file,
)
from amarlc.front.syntax import parse_recovering

D = textwrap.dedent(SMALL_DOMAIN).lstrip("\n")
HEAD = 'mission "e" uses "small.domain"\nG1: Every location shall be visited at least once.\n'


def at(text: str, needle: str, length: int | None = None, file: str = "m.req") -> Span:
    """The one-line span of `needle` in text (of `length` characters, default the needle's)."""
    where = location({file: text}, file, needle)
    line, column = map(int, where.split(":")[1:])
    return Span(file, line, column, line, column + (len(needle) if length is None else length))


def typed(text: str):
    parsed = parse_recovering("mission", text, "m.req")
    assert parsed.diagnostics == ()
    return mission_file(parsed.tree, "m.req", text)


def test_typed_nodes_carry_spans():
    text = HEAD + ("R1: Whenever r0 is at b, eventually no robot is damaged within 5 steps "
                   "with probability at least 0.9.\n"
                   "R2: The expected battery until the mission is complete shall be at most 12.\n")
    m = typed(text)
    assert isinstance(m.header.source, UsesDomain) and m.header.name == "e"
    assert m.header.source.path_span == at(text, '"small.domain"')
    g1, r1, r2 = m.requirements
    assert (g1.id, g1.id_span) == ("G1", at(text, "G1"))
    assert r1.text == ("Whenever r0 is at b, eventually no robot is damaged within 5 steps with probability at "
                       "least 0.9.")
    body = r1.body
    assert isinstance(body, PatternSentence) and body.scope is None and body.leads == ()
    core = body.core
    assert isinstance(core, Core) and core.kind == "response"
    trigger, reply = core.conds
    assert isinstance(trigger, IsAt) and trigger.span == at(text, "r0 is at b")
    assert trigger.subject == NounPhrase(Span("elsewhere", 9, 9), "named", trigger.subject.words)  # spans aside
    assert trigger.place.span == at(text, "b,", 1)
    assert isinstance(reply, IsState) and reply.state == "damaged" and reply.subject.kind == "none"
    assert reply.subject.span == at(text, "no robot")
    assert core.steps is None  # "within 5 steps" follows the core: a tail
    steps, probability = body.tails
    assert steps == StepBound(Span("elsewhere", 1, 1), "within", (5,)) and steps.span == at(text, "within 5 steps")
    assert isinstance(probability, ProbabilityPhrase) and probability.span == at(text, "with probability at least 0.9")
    assert (probability.bound.op, probability.bound.number) == (">=", "0.9")
    assert probability.bound.number_span == at(text, "0.9")
    reward = r2.body
    assert isinstance(reward, RewardSentence) and reward.expr.words.words == ("battery",)
    assert reward.expr.horizon.kind == "until" and reward.expr.horizon.cond.state == "complete"
    assert reward.bound.span == at(text, "at most 12")


def test_typed_nodes_of_a_recovered_file_keep_the_file_positions():
    text = HEAD + "R1: r0 shal eventually be at b.\nR2: Eventually, r0 is at c.\n"
    parsed = parse_recovering("mission", text, "m.req")
    assert len(parsed.diagnostics) == 1
    m = mission_file(parsed.tree, "m.req", text)
    assert [r.id for r in m.requirements] == ["G1", "R2"]
    assert m.requirements[1].body.core.conds[0].span == at(text, "r0 is at c")


BROKEN_DOMAIN = D.replace("risk 0.1", "risk 1.5")
# syntax errors in R2 and R4, a resolution error (a probability above 1) in R3 that needs no domain
BROKEN_MISSION = HEAD + textwrap.dedent("""\
    R1: Eventually, r0 is at b.
    R2: r0 shal eventually be at b.
    R3: Eventually, r0 is at c with probability at least 1.5.
    R4: The mission shall be finished within 5 steps.
    R5: Minimise the expected battery until the mission is complete.
""")


def test_every_independent_error_is_reported_once(tmp_path):
    (tmp_path / "small.domain").write_text(BROKEN_DOMAIN)
    path = tmp_path / "m.req"
    path.write_text(BROKEN_MISSION)
    result = read_mission(path)
    assert result.mission is None  # the domain is in error: nothing is resolved against it
    got = [(d.code, d.span.file.rsplit("/", 1)[-1], d.span.line, d.message) for d in result.diagnostics]
    assert [g[:3] for g in got] == [
        ("E0206", "small.domain", 9),  # risk 1.5
        ("E0103", "m.req", 4),  # 'shal'
        ("E0502", "m.req", 5),  # probability 1.5
        ("E0101", "m.req", 6),  # 'finished'
    ], got
    assert "risk must be a probability" in got[0][3] and "'shal'" in got[1][3]
    assert "between 0 and 1, got 1.5" in got[2][3] and "unexpected 'finished'" in got[3][3]
    with pytest.raises(AmarlcError) as caught:
        load_mission(path)
    assert caught.value.diagnostics == list(result.diagnostics)


def test_a_domain_error_does_not_hide_the_missions_own_errors(tmp_path):
    """docs/design.md: a domain's errors do not hide the mission's. The mission is resolved against the part of
    the domain that could be read; what it finds missing is reported unless the domain's files mention it (then
    the domain's own error is the likely cause, and it is reported instead)."""
    (tmp_path / "d.domain").write_text("locations a b\ncost battery\nagent r0 at a\nroute a -> c: battery 1\n"
                                       "route a -> b: time x\n")
    path = tmp_path / "m.req"
    path.write_text('mission "m" uses "d.domain"\n\nG1: z shall be visited.\nR1: r9 shall never be at b.\n'
                    "R2: c shall be visited.\nR3: The expected time until the mission is complete shall be at most 3.\n"
                    "R4: The expected fuel until the mission is complete shall be at most 3.\n")
    result = read_mission(path)
    assert result.mission is None
    got = [(d.code, d.span.file.rsplit("/", 1)[-1], d.span.line) for d in result.errors]
    assert got == [("E0201", "d.domain", 4), ("E0101", "d.domain", 5),  # the domain's: 'c', 'time x'
                   ("E0501", "m.req", 3), ("E0501", "m.req", 4), ("E0501", "m.req", 7)], result.errors
    assert ["'z'" in result.errors[2].message, "'r9'" in result.errors[3].message,
            "'fuel'" in result.errors[4].message] == [True] * 3


def test_read_mission_returns_the_requirements_that_resolved(tmp_path):
    (tmp_path / "small.domain").write_text(D)
    path = tmp_path / "m.req"
    path.write_text(BROKEN_MISSION.replace("r0 is at c", "r0 is at cc"))
    result = read_mission(path)
    assert [(d.code, d.span.line) for d in result.errors] == [("E0103", 4), ("E0501", 5), ("E0101", 6)]
    assert "'cc' is not a location" in result.errors[1].message
    mission = result.mission
    assert [r.id for r in mission.requirements] == ["mission", "G1", "R1", "R5"]
    assert [g.id for g in mission.goals] == ["G1"]
    assert mission.requirement("R1").formula == 'Pmax=? [F "R1_p"]'
    with pytest.raises(AmarlcError) as caught:
        load_mission(path)
    assert caught.value.diagnostics == list(result.diagnostics)


def test_a_missing_domain_still_reports_the_mission_syntax_errors(tmp_path):
    path = tmp_path / "m.req"
    path.write_text(BROKEN_MISSION)
    result = read_mission(path)
    assert result.mission is None
    assert [(d.code, d.span.line) for d in result.diagnostics] == [("E0001", 1), ("E0103", 4), ("E0502", 5),
                                                                   ("E0101", 6)]
    assert "domain file" in result.diagnostics[0].message


def test_a_broken_goal_hides_no_goal_and_is_not_reported_twice(tmp_path):
    (tmp_path / "small.domain").write_text(D)
    only = 'mission "e" uses "small.domain"\nG1: Every locaton shall be visited.\n'
    result = read_mission(tmp_path / "m.req", only)
    assert [d.message for d in result.errors] == [
        "'locaton' is not a location, a kind of location or a zone of this domain"]
    none = 'mission "e" uses "small.domain"\nR1: PCTL Pmax=? [F "done"]\n'
    assert [d.code for d in read_mission(tmp_path / "m.req", none).errors] == ["E0401"]
    broken = 'mission "e" uses "small.domain"\nG1: Every location shall be visted.\n'
    assert [d.code for d in read_mission(tmp_path / "m.req", broken).errors] == ["E0101"]


def test_read_mission_never_raises_for_a_missing_file(tmp_path):
    result = read_mission(tmp_path / "nope.req")
    assert result.mission is None and [d.code for d in result.diagnostics] == ["E0001"]


def test_agents_on_a_users_model_are_an_error_not_a_crash(tmp_path):
    from amarlc.pipeline import describe_model

    text = (f'mission "d" uses model "{EXAMPLES / "knuth-yao" / "die.prism"}"\n'
            "K1: No robot shall ever be damaged.\nK2: \"done\" shall eventually hold.\n")
    result = read_mission(tmp_path / "m.req", text, describe_model)
    assert [(d.code, d.span.line, d.span.column) for d in result.errors] == [("E0604", 2, 5)]
    assert [r.id for r in result.mission.requirements] == ["K2"]
