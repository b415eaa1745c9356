"""The front end's reader (`amarlc.front.reader`): what it reads part by part is what the whole file's recovery
reads, it reads through a provider of texts and Domain values (editor buffers, an in-memory revision, a revised
domain verified with no file written), each reading quotes the lines it read (no process-wide cache), and what a
mission reads is what its reading read, not a search of its text."""

from __future__ import annotations

import dataclasses
import random
import shutil
from pathlib import Path

import pytest
from helpers import EXAMPLES

from amarlc.diagnostics import Diagnostic, SourceLines, Span, read_input, render, without_bom
from amarlc.encode.emit import emit_prism
from amarlc.encode.mdp import encode
from amarlc.front.domain import Domain
from amarlc.front.domain_builder import read_domain
from amarlc.front.domain_text import domain_text
from amarlc.front.mission import read_mission
from amarlc.front.mission_builder import build_mission, resolve_header, resolve_requirements, states_goal
from amarlc.front.mission_syntax import mission_file
from amarlc.front.reader import Domains, Reader, Texts
from amarlc.front.syntax import parse_recovering
from amarlc.pipeline import DomainSource, describe_model, input_files, properties_file

MISSIONS = sorted(EXAMPLES.glob("*/*.req"))
WORDS = ["shall", "eventually", "be at", "r0", "p1", "never", "with probability at least 0.9", ".", "\n", "R9: ",
         "G1: ", "R1: ", "Whenever ", ",", " is ", "zone", '"', "{", "}", "\x00", "\r\n", "uses "]


def whole_file(path: Path, text: str, describe=None) -> tuple[tuple[Diagnostic, ...], object]:
    """A mission as the whole file's recovery reads it: `parse_recovering` over the whole text, every requirement
    resolved in one run (what `read_mission` did before it read part by part, kept here as the reference)."""
    file = str(path)
    text = without_bom(text)
    parsed = parse_recovering("mission", text, file, what="mission file")
    syntax = mission_file(parsed.tree, file, text)

    def domains(p: Path, span: Span):
        found = read_input(p, "domain file", span)
        return found if isinstance(found, Diagnostic) else read_domain(p, found, False, SourceLines())

    against = resolve_header(syntax.header, file, domains, describe)
    resolved = resolve_requirements(syntax.requirements, against, file)
    mission, found = build_mission(file, syntax.header, against, [resolved],
                                   any(states_goal(d.body) for d in syntax.requirements), not parsed.diagnostics)

    def position(d: Diagnostic) -> tuple[int, int]:
        return (0, 0) if d.span is None or d.span.file != file else (d.span.line, d.span.column)

    domain = against.domain_result.diagnostics if against.domain_result is not None else ()
    return (*domain, *sorted([*parsed.diagnostics, *found], key=position)), mission


def edit(text: str, rnd: random.Random) -> str:
    at = rnd.randrange(len(text) + 1)
    if rnd.random() < 0.55:
        word = rnd.choice(WORDS)
        return text[:at] + word[:rnd.randint(1, len(word))] + text[at:]
    return text[:at] + text[at + rnd.randint(1, 12):]


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_reader_reads_what_the_whole_files_recovery_reads(path):
    """Part by part, with caches (the language server's reader) and without (read_mission): the diagnostics and
    the mission of the whole file's reading, edit after edit."""
    rnd = random.Random(path.name)
    kept = Reader(describe_model=describe_model, keep=True)
    text = path.read_text()
    for _ in range(8):
        diagnostics, mission = whole_file(path, text, describe_model)
        for result in (read_mission(path, text, describe_model), kept.mission(path, text).result):
            assert result.diagnostics == diagnostics
            assert result.mission == mission
        text = edit(text, rnd)


def _without_places(value):
    """A value with every position and file name left out: what a mission means, not where it is written."""
    if isinstance(value, Span):
        return None
    if isinstance(value, Domain):
        value = dataclasses.replace(value, file="", spans={}, references=(), imports=())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return (type(value).__name__,) + tuple(_without_places(getattr(value, f.name))
                                               for f in dataclasses.fields(value) if f.compare)
    if isinstance(value, (tuple, list)):
        return tuple(_without_places(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((repr(k), _without_places(v)) for k, v in value.items()))
    return value


def test_a_mission_read_against_a_revised_domain_value_is_the_mission_read_from_its_text(tmp_path):
    """An adaptation's revision (a Domain value: here the direct route into the irradiated zone gone), given to the
    reader for the domain file the mission names, is read instead of that file (no file written, no text edited),
    and gives the same mission, the same model and the same properties for Storm as the revision printed over the
    domain file and read from disk."""
    shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
    folder = tmp_path / "map-b"
    mission, domain = folder / "mission.req", folder / "map-b.domain"
    believed = read_mission(mission).mission
    revised = dataclasses.replace(believed.domain, routes=tuple(r for r in believed.domain.routes
                                                                if {r.source, r.target} != {"p3", "p5"}))
    assert len(revised.routes) == len(believed.domain.routes) - 2
    given = Reader(Domains({str(domain): revised})).mission(mission).result
    assert given.errors == () and given.mission.domain is revised
    domain.write_text(domain_text(revised, "the revision, printed"))
    on_disk = read_mission(mission)
    assert on_disk.errors == ()
    assert _without_places(given.mission) == _without_places(on_disk.mission)
    assert emit_prism(encode(given.mission).ir) == emit_prism(encode(on_disk.mission).ir)
    assert properties_file(DomainSource.encode(given.mission, "compact")) == \
        properties_file(DomainSource.encode(on_disk.mission, "compact"))
    assert _without_places(believed) != _without_places(given.mission)  # the revision is what was read


def test_texts_held_in_memory_are_read_instead_of_the_files(tmp_path):
    """Editor buffers or an in-memory revision, for the mission and its domain; the files on disk for the rest."""
    shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
    folder = tmp_path / "map-b"
    domain = (folder / "map-b.domain").read_text().replace("locations p0", "locations p9 p0")
    texts = {str(folder / "map-b.domain"): domain}
    read = Reader(Texts(texts)).mission(folder / "mission.req")
    assert read.result.errors == () and "p9" in read.result.mission.domain.location_names
    assert "p9" not in read_mission(folder / "mission.req").mission.domain.location_names
    texts[str(folder / "mission.req")] = "\ufeff" + (folder / "mission.req").read_text() + \
        "R9: r0 shall eventually be at p9.\n"
    assert [r.id for r in Reader(Texts(texts)).mission(folder / "mission.req").result.mission.requirements][-1] == "R9"


def test_a_diagnostic_quotes_the_line_its_own_reading_read(tmp_path):
    """Quoted lines belong to the reading that read them: a file read again (changed, or read as something that
    is not one of amarlc's inputs) does not change how an earlier reading's diagnostics render. (With one
    process-wide cache by path, the first result below rendered the second text's line.)"""
    shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
    path = tmp_path / "map-b" / "m.req"
    header = 'mission "m" uses "map-b.domain"\nG1: Every patrol point shall be visited at least once.\n'
    path.write_text(header + "R1: r0 shall eventually be at p77.\n")
    first = read_mission(path)
    path.write_text(header + "R1: r1 shall never be at p88.\n")
    second = read_mission(path)
    read_domain(path, explicit=False)  # the same file read as a domain: not an amarlc input, so not quoted there
    assert "r0 shall eventually be at p77" in render(first.errors[0])
    assert "r1 shall never be at p88" in render(second.errors[0])
    assert render(Diagnostic("elsewhere", Span(str(path), 3, 1), code="E0101")).count("\n") == 0


def test_what_a_mission_reads_is_what_its_reading_read(tmp_path):
    """Mission.inputs(): the domain and the map it imports, or the model; pipeline.input_files adds the mission.
    The language server asks the reading too, so a comment that mentions another domain does not mislead it."""
    from amarlc.lsp.project import Project

    sr = EXAMPLES / "search-rescue"
    mission = read_mission(sr / "mission-map.req").mission
    assert mission.inputs() == (str(sr / "search-rescue-map.domain"), str(sr / "search-rescue.map"))
    assert input_files(mission) == (str(sr / "mission-map.req"), *mission.inputs())
    model = read_mission(EXAMPLES / "knuth-yao" / "mission.req", None, describe_model).mission
    assert model.inputs() == (str(EXAMPLES / "knuth-yao" / "die.prism"),)

    shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
    folder = tmp_path / "map-b"
    text = '# this mission once said: uses "old.domain"\n' + (folder / "mission.req").read_text()
    project = Project()
    project.set_buffer(str(folder / "mission.req"), text)
    assert project.domain_path(str(folder / "mission.req")) == str(folder / "map-b.domain")
    shutil.copytree(sr, tmp_path / "sr")
    assert project.imports_of(str(tmp_path / "sr" / "search-rescue-map.domain")) == \
        [str(tmp_path / "sr" / "search-rescue.map")]
    assert project.domains_importing(str(tmp_path / "sr" / "search-rescue.map")) == \
        [str(tmp_path / "sr" / "search-rescue-map.domain")]
