"""The domain front end: typed declarations with spans, every independent error in one run (and no cascade),
a partial domain with its references for editors."""

from __future__ import annotations

import textwrap

import pytest
from helpers import SMALL_DOMAIN, location

from amarlc.diagnostics import AmarlcError, Span
from amarlc.front.domain import Reference
from amarlc.front.domain_builder import load_domain, parse_domain, read_domain
from amarlc.front.domain_syntax import (
    AgentDecl,
    AgentTypeDecl,
    KindDecl,
    MatrixImportDecl,
    MovementDecl,
    RouteDecl,
    domain_declarations,
    legend_entries,
    matrix_rows,
)
from amarlc.front.sources.gridmap import GridMap
from amarlc.front.syntax import parse

D = textwrap.dedent(SMALL_DOMAIN).lstrip("\n")


def at(text: str, needle: str, offset: int = 0) -> str:
    """line:column of `needle` in text."""
    return location({"f": text}, "f", needle, offset).split(":", 1)[1]


def where(span: Span) -> str:
    return f"{span.line}:{span.column}"


def text_at(text: str, span: Span) -> str:
    line = text.split("\n")[span.line - 1]
    return line[span.column - 1:span.end_column - 1]


RICH = textwrap.dedent("""
    domain "rich"
    locations a b c
    kind patrol point: a b
    cost battery
    agent type drone: battery * 2, avoids c
    agent r0: drone at a
    route north: a -> b: battery 1, risk 5% [drone: risk 0.2]
    agents may stop
    routes from matrix "w.txt" risk / 10 names a b c
""").lstrip("\n")


def test_declarations_are_typed_and_carry_spans():
    decls = domain_declarations(parse("domain", RICH, "d.domain"), "d.domain")
    assert [type(d).__name__ for d in decls] == ["DomainNameDecl", "LocationsDecl", "KindDecl", "CostsDecl",
                                                 "AgentTypeDecl", "AgentDecl", "RouteDecl", "MovementDecl",
                                                 "MatrixImportDecl"]
    kind = next(d for d in decls if isinstance(d, KindDecl))
    assert kind.words.text == "patrol point" and where(kind.words.span) == at(RICH, "patrol point")
    assert [m.text for m in kind.members] == ["a", "b"]
    drone = next(d for d in decls if isinstance(d, AgentTypeDecl))
    (factor,) = drone.factors
    assert (factor.key.text, factor.value.text) == ("battery", "2")
    assert where(factor.value.span) == at(RICH, "2, avoids")
    assert [a.text for a in drone.avoids] == ["c"] and where(drone.avoids[0].span) == at(RICH, "c\nagent r0")
    agent = next(d for d in decls if isinstance(d, AgentDecl))
    assert (agent.name.text, agent.type.text, agent.start.text) == ("r0", "drone", "a")
    assert where(agent.type.span) == at(RICH, "drone at") and where(agent.start.span) == at(RICH, "a\nroute")
    route = next(d for d in decls if isinstance(d, RouteDecl))
    assert (route.name.text, route.source.text, route.arrow, route.target.text) == ("north", "a", "->", "b")
    assert where(route.span) == at(RICH, "route north") and route.span.end_column == len(route_line(RICH)) + 1
    assert [(x.key.text, x.value.text) for x in route.attributes] == [("battery", "1"), ("risk", "5%")]
    assert where(route.attributes[1].value.span) == at(RICH, "5%")
    (override,) = route.overrides
    assert override.type.text == "drone" and where(override.type.span) == at(RICH, "drone: risk")
    assert text_at(RICH, override.attributes[0].value.span) == "0.2"
    movement = next(d for d in decls if isinstance(d, MovementDecl))
    assert movement.may_stop and where(movement.span) == at(RICH, "agents may stop")
    matrix = next(d for d in decls if isinstance(d, MatrixImportDecl))
    assert matrix.path.text == "w.txt" and text_at(RICH, matrix.path.span) == '"w.txt"'
    assert [(s.key.text, s.divisor.text) for s in matrix.scales] == [("risk", "10")]
    assert [n.text for n in matrix.names] == ["a", "b", "c"]


def route_line(text: str) -> str:
    return next(line for line in text.split("\n") if line.startswith("route"))


def test_matrix_and_legend_are_typed_too():
    text = "[0,0,0] [1,2,1]\n[1,0,1] [0,0,0]\n"
    rows = matrix_rows(text, "w.txt")
    assert [len(r.cells) for r in rows] == [2, 2]
    cell = rows[0].cells[1]
    assert (cell.feasible.text, cell.reward.text, cell.risk.text) == ("1", "2", "1")
    assert where(cell.span) == at(text, "[1,2,1]") and where(rows[1].span) == "2:1"
    legend = 'legend\n  "x" door risk 0.1\n  "1" start r0\n  "f" flag\n'
    entries = legend_entries(legend, "g.map")
    assert [(e.symbol.text, e.meaning.kind) for e in entries] == [("x", "door"), ("1", "start"), ("f", "flag")]
    assert where(entries[0].symbol.span) == at(legend, '"x"')
    assert entries[0].meaning.attributes[0].value.text == "0.1" and entries[1].meaning.name.text == "r0"
    assert entries[2].meaning.name is None


def test_independent_errors_are_all_reported_in_file_order():
    """A syntax error in one statement, an unknown location in another, a range error in a third: one run
    reports the three, in file order, and nothing else."""
    text = D.replace("route a <-> b: battery 1", "route a <-> x: battery 1")
    text = text.replace("route d <-> c: battery 1, risk 0.05", "route d <-> c: battery 1, risk 1.5")
    text = text.replace("agent type robot", "agent type robot:")  # so 'agent r0' is unexpected
    result = read_domain("d.domain", text)
    found = [(where(d.span), d.code, d.message) for d in result.diagnostics]
    assert found == [
        (at(text, "r0: robot"), "E0101", "unexpected 'r0'; expected '*'"),
        (at(text, "x: battery"), "E0201", "unknown location 'x'"),
        (at(text, "1.5"), "E0206", "risk must be a probability in [0, 1], got 1.5"),
    ], found
    with pytest.raises(AmarlcError) as exc:
        parse_domain(text, "d.domain")
    assert tuple(exc.value.diagnostics) == result.diagnostics


@pytest.mark.parametrize("old, new, message", [
    ("locations a b c d", "locations a b c d,,", "unexpected ','"),  # no route reports unknown locations
    ("cost battery", "cost battery:", "unexpected ':'"),  # no attribute reports an unknown cost
    ("agent type robot", "agent type robot avoids", "unexpected 'avoids'"),  # no agent reports an unknown type
    ("flags at b, c, d", "flags b, c, d", "unexpected 'b'"),  # nothing else: the flags are simply not there
])
def test_a_statement_that_does_not_parse_causes_no_cascade(old, new, message):
    text = D.replace(old, new)
    result = read_domain("d.domain", text)
    assert [d.message.split(";")[0] for d in result.diagnostics] == [message]


def test_a_map_that_cannot_be_read_hides_no_other_error_and_causes_no_cascade(write):
    path = write("g.domain", 'cost battery\nagent r0 at A\nagent r1 at B\nroute A -> B: batery 1\n'
                             'routes from map "g.map" per step battery 1\n')
    result = read_domain(path)
    assert [(d.code, d.message) for d in result.diagnostics] == [
        ("E0203", "unknown cost 'batery'"), ("E0001", f"map file '{path.parent / 'g.map'}' not found")]


def test_the_domain_of_a_file_in_error_is_partial_and_has_references():
    text = D.replace("route a <-> d: battery 3", "route a <-> e: battery 3")
    result = read_domain("d.domain", text)
    assert [d.message for d in result.errors] == ["unknown location 'e'"]
    domain = result.domain
    assert domain is not None and domain.location_names == ("a", "b", "c", "d")
    assert [a.name for a in domain.agents] == ["r0", "r1"]
    assert {(r.source, r.target) for r in domain.routes} == {("a", "b"), ("b", "a"), ("b", "c"), ("c", "b"),
                                                            ("d", "c"), ("c", "d")}
    assert [f.name for f in domain.flags] == ["flag_b", "flag_c", "flag_d"]
    assert Reference("location", "b", Span("d.domain", 8, 13, 8, 14)) in domain.references  # route a <-> b
    assert not any(r.name == "e" for r in domain.references)
    # the routes that resolved are there, the one in error is not, and neither is its unknown location
    route_refs = [r for r in domain.references if r.span.line == text.split("\n").index("route a <-> e: battery 3") + 1]
    assert [(r.kind, r.name) for r in route_refs] == [("location", "a"), ("cost", "battery")]


def test_references_point_at_the_uses_of_declared_names():
    text = textwrap.dedent("""
        locations a b c
        zone hot: c
        cost battery
        agent type robot: battery * 2, avoids b
        agent type drone
        agent r0: robot at a
        agent r1: drone at c
        route a <-> c: battery 1 [drone: battery 3]
        flag f1 at c
        flags at a
    """).lstrip("\n")
    domain = parse_domain(text, "d.domain")
    found = [(r.kind, r.name, where(r.span)) for r in domain.references]
    assert found == [
        ("location", "c", at(text, "c\ncost")),
        ("cost", "battery", at(text, "battery * 2")),
        ("location", "b", at(text, "b\nagent type drone")),
        ("agent type", "robot", at(text, "robot at a")),
        ("location", "a", at(text, "a\nagent r1")),
        ("agent type", "drone", at(text, "drone at c")),
        ("location", "c", at(text, "c\nroute")),
        ("location", "a", at(text, "a <-> c")),
        ("location", "c", at(text, "c: battery 1")),
        ("cost", "battery", at(text, "battery 1")),
        ("agent type", "drone", at(text, "drone: battery")),
        ("cost", "battery", at(text, "battery 3")),
        ("location", "c", at(text, "c\nflags")),
        ("location", "a", at(text, "flags at a", len("flags at "))),
    ]
    assert all(text_at(text, r.span) == r.name for r in domain.references)
    assert domain.spans["robot"] == Span("d.domain", 4, 12, 4, 17)  # go-to-definition of a reference


def test_read_domain_never_raises_for_a_user_mistake(tmp_path):
    missing = read_domain(tmp_path / "nope.domain")
    assert missing.domain is None and [d.code for d in missing.diagnostics] == ["E0001"]
    empty = read_domain("e.domain", "# nothing here\n")
    assert empty.domain is None and [d.message for d in empty.errors] == ["the domain declares no locations",
                                                                          "the domain declares no agents"]
    with pytest.raises(AmarlcError, match="domain file not found"):
        load_domain(tmp_path / "nope.domain")


def test_a_map_domain_has_its_grid(write):
    write("g.map", "#######\n#A.+B.#\n#######\n")
    path = write("g.domain", 'agent r0 at A\nroutes from map "g.map"\n')
    grid = load_domain(path).grid
    assert isinstance(grid, GridMap) and [room.name for room in grid.rooms] == ["A", "B"]
    assert [(c.source, c.target, c.steps) for c in grid.crossings] == [("A", "B", 3), ("B", "A", 3)]


def test_a_door_that_leads_nowhere_is_said_on_a_map_that_reads(write):
    """W0301 reached the user only when the map had an error too (a map that read dropped its warnings)."""
    write("g.map", "#######\n#A.+B.+\n#######\n")
    path = write("g.domain", 'agent r0 at A\nroutes from map "g.map"\n')
    result = read_domain(path)
    assert result.domain is not None and not result.errors
    assert [(d.code, d.span.line, d.span.column) for d in result.diagnostics] == [("W0301", 2, 7)]
