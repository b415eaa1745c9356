"""The language server: the incremental reading it relies on (the same diagnostics and mission as
`read_mission`, edit after edit), its features on the examples, and end to end over stdio with pytest-lsp and
with Neovim."""

from __future__ import annotations

import asyncio
import json
import os
import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import pytest_lsp
from helpers import EXAMPLES, ROOT
from lsprotocol import types
from pytest_lsp import ClientServerConfig, LanguageClient

from amarlc.front.mission import read_mission
from amarlc.front.reader import Reader, Texts
from amarlc.front.symbols import domain_symbols, mission_uses
from amarlc.lsp import features
from amarlc.lsp.convert import Lines
from amarlc.lsp.project import Project

MISSIONS = sorted(EXAMPLES.glob("*/*.req"))
EDITS = ["shall", "eventually", "be at", "r0", "p1", "never", "with probability at least 0.9", ".", "\n", "R9: ",
         "G1: ", "\x00\x01\xff", "\r\n", "Whenever ", ",", " is ", "zone", '"', "{", "}", "PCTL ", "R1: ", "ééé"]


def edited(text: str, rnd: random.Random, original: str) -> str:
    """One random edit: an insertion of a word, a half-typed word or binary, a deletion, the file emptied or
    refilled, line ends made CRLF."""
    op = rnd.random()
    at = rnd.randrange(len(text) + 1)
    if op < 0.45:
        word = rnd.choice(EDITS)
        return text[:at] + (word[:rnd.randint(1, len(word))] if rnd.random() < 0.3 else word) + text[at:]
    if op < 0.85:
        return text[:at] + text[at + rnd.randint(1, 15):]
    if op < 0.9:
        return ""
    if op < 0.96:
        return original
    return text.replace("\n", "\r\n")


_BREAKS = re.compile("[\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]")  # line breaks to Python, not to amarlc


def change_event(old: str, new: str):
    """The change from `old` to `new` as an editor sends it: the range replaced (in UTF-16 units), or the whole
    text where the two sides could count lines differently (a lone CR, a form feed)."""
    if _BREAKS.search(old) or _BREAKS.search(new):
        return types.TextDocumentContentChangeWholeDocument(text=new)
    lo, hi = 0, min(len(old), len(new))  # the longest common prefix, then suffix, by bisection
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if old[:mid] == new[:mid] else (lo, mid - 1)
    prefix = lo
    lo, hi = 0, min(len(old), len(new)) - prefix
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if old[len(old) - mid:] == new[len(new) - mid:] else (lo, mid - 1)
    suffix = lo

    def position(offset: int) -> types.Position:
        start = old.rfind("\n", 0, offset) + 1
        return types.Position(line=old.count("\n", 0, offset),
                              character=len(old[start:offset].encode("utf-16-le")) // 2)

    return types.TextDocumentContentChangePartial(
        range=types.Range(start=position(prefix), end=position(len(old) - suffix)),
        text=new[prefix:len(new) - suffix])


def same_reading(path, text, reader: Reader):
    from amarlc.pipeline import describe_model

    whole = read_mission(path, text, describe_model)
    again = reader.mission(path, text).result
    assert again.diagnostics == whole.diagnostics
    assert again.mission == whole.mission


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_incremental_reading_is_read_mission(path):
    from amarlc.pipeline import describe_model

    rnd = random.Random(path.name)
    original = path.read_text()
    reader = Reader(describe_model=describe_model, keep=True)
    text = original
    for _ in range(5):
        same_reading(path, text, reader)
        text = edited(text, rnd, original)


@pytest.mark.slow
def test_incremental_reading_is_read_mission_over_many_edits():
    from amarlc.pipeline import describe_model

    for path in MISSIONS:
        rnd = random.Random(7)
        original = path.read_text()
        reader = Reader(describe_model=describe_model, keep=True)
        text = original
        for _ in range(40):  # (the robustness test below replays 10,000 more over stdio)
            same_reading(path, text, reader)
            text = edited(text, rnd, original)


def test_incremental_reading_handles_ids_used_twice_and_lines_moved(tmp_path):
    (tmp_path / "d.domain").write_text((EXAMPLES / "map-b" / "map-b.domain").read_text())
    path = tmp_path / "m.req"
    base = ('mission "m" uses "d.domain"\nG1: Every patrol point shall be visited at least once.\n'
            "R1: r0 shall eventually be at p1.\nR2: r1 shall eventually be at p9.\n")
    reader = Reader(keep=True)
    for text in [base, base + "R1: r1 shall never be at p5.\n", "\n\n" + base, base.replace("R2", "R1"),
                 base.replace("\nR2", "\n\nR2"), base.replace("p1.", "p1")]:
        same_reading(path, text, reader)
    twice = reader.mission(path, base + "R1: r1 shall never be at p5.\n").result
    assert [d.code for d in twice.diagnostics] == ["E0501", "E0406"]
    assert "first used at line 3" in twice.diagnostics[1].message


def test_a_domain_buffer_is_read_instead_of_the_file(tmp_path):
    domain = tmp_path / "d.domain"
    domain.write_text((EXAMPLES / "map-b" / "map-b.domain").read_text())
    path = tmp_path / "m.req"
    text = 'mission "m" uses "d.domain"\nG1: Every patrol point shall be visited at least once.\n' \
           "R1: r0 shall eventually be at p7.\n"
    buffers = {}
    reader = Reader(Texts(lambda p: buffers.get(str(p))), keep=True)
    assert [d.code for d in reader.mission(path, text).result.diagnostics] == ["E0501"]
    buffers[str(domain)] = domain.read_text().replace("locations p0", "locations p7 p0")
    assert reader.mission(path, text).result.diagnostics == ()


def test_mission_uses_find_names_kinds_and_plurals():
    path = EXAMPLES / "map-b" / "mission.req"
    text = path.read_text() + "R9: Whenever r0 is at p3, eventually no robots are in an irradiated zone.\n"
    read = Reader().mission(path, text)
    domain = read.domain.domain
    uses = mission_uses(read.requirements, text, domain)
    found = {(u.kind, u.name, u.text) for u in uses}
    assert ("kind", "patrol point", "patrol point") in found
    assert ("agent", "r0", "r0") in found and ("location", "p3", "p3") in found
    assert ("agent type", "robot", "robots") in found and ("zone", "irradiated", "irradiated") in found
    assert {s.kind for s in domain_symbols(domain)} == {"location", "zone", "kind", "cost", "agent type", "agent"}


# --- features, without a client ----------------------------------------------------------------------------------


@pytest.fixture
def project(tmp_path):
    for name in ("map-b", "search-rescue", "knuth-yao"):
        shutil.copytree(EXAMPLES / name, tmp_path / name)
    p = Project()
    p.root = tmp_path
    return p


def open_file(project, path: Path, text: str | None = None) -> tuple[str, Lines]:
    text = path.read_text() if text is None else text
    project.set_buffer(str(path), text)
    return str(path), Lines(text)


def at(lines: Lines, needle: str, offset: int = 0, nth: int = 0) -> types.Position:
    start = -1
    for _ in range(nth + 1):
        start = lines.text.index(needle, start + 1)
    start += offset
    line = lines.text.count("\n", 0, start)
    return types.Position(line=line, character=start - (lines.text.rfind("\n", 0, start) + 1))


def test_completion_offers_the_grammars_words_and_the_domains_names(project):
    mission = project.root / "map-b" / "mission.req"
    text = mission.read_text() + "R9: r0 shall \nR10: r1 shall eventually be at \nR11: The expected \n\n"
    path, lines = open_file(project, mission, text)
    index = features.Index(project)

    def labels(needle: str, offset: int) -> list[str]:
        return [i.label for i in features.completion(project, index, path, lines, at(lines, needle, offset)).items]

    after_shall = labels("R9: r0 shall ", len("R9: r0 shall "))
    assert {"eventually", "never", "always", "be"} <= set(after_shall)
    places = labels("R10: r1 shall eventually be at ", len("R10: r1 shall eventually be at "))
    assert {"p0", "p5", "patrol point", "irradiated zone"} <= set(places) and "r0" not in places
    assert "battery" in labels("R11: The expected ", len("R11: The expected "))
    whole = labels("R11: The expected \n\n", len("R11: The expected \n\n"))
    assert any(label.startswith("R12: ") for label in whole) and any(label.startswith("G4: ") for label in whole)
    start = labels("R9: ", len("R9: "))
    assert {"Whenever", "Globally", "Eventually"} <= set(start)


def test_completion_offers_a_user_models_labels_and_reward_structures(project):
    """With `uses model`, the names are the model's: its reward structures where a cost goes, its labels as
    quoted conditions and inside a quote."""
    mission = project.root / "knuth-yao" / "mission.req"
    text = mission.read_text() + 'K7: What is the expected \nK8: "\nK9: '
    path, lines = open_file(project, mission, text)
    index = features.Index(project)

    def labels(needle: str) -> list[str]:
        return [i.label for i in features.completion(project, index, path, lines,
                                                     at(lines, needle, len(needle))).items]

    assert labels("K7: What is the expected ") == ["coin_flips"]
    assert labels('K8: "') == ["done"]
    start = labels("K9: ")
    assert '"done"' in start and "coin_flips" in start and "What" in start
    assert "r0" not in start and "p1" not in start  # no domain names: there is no domain


def test_requirement_snippets_read_as_requirements(project):
    """Every whole-requirement snippet, with its placeholders as offered, is a requirement the front end takes."""
    mission = project.root / "map-b" / "mission.req"
    path, lines = open_file(project, mission, mission.read_text() + "\n")
    items = features.completion(project, features.Index(project), path, lines,
                                types.Position(line=len(lines.lines) - 1, character=0)).items
    snippets = [i.insert_text for i in items if i.insert_text and ":" in i.label and "header" not in i.label]
    assert len(snippets) >= 10

    for k, snippet in enumerate(snippets):
        sentence = re.sub(r"\$\{\d+:([^}]*)\}", r"\1", snippet)
        sentence = re.sub(r"^[RG]\d+:", f"X{k}:", sentence).replace("FLAGS", "1")
        result = read_mission(mission, mission.read_text() + sentence + "\n")
        assert [d.message for d in result.errors] in ([], ["the domain has no flags to collect"]), sentence


def test_sentence_starters_read_as_requirements(project):
    """The phrases offered after `R9: ` (scopes, questions, rewards, trade-offs, selections), completed as
    offered, are sentences the front end takes."""
    mission = project.root / "map-b" / "mission.req"
    text = mission.read_text() + "R9: "
    path, lines = open_file(project, mission, text)
    items = features.completion(project, features.Index(project), path, lines, at(lines, "R9: ", 4)).items
    phrases = [i.insert_text for i in items if i.insert_text and i.label[0].isupper()]
    assert {"Trade", "Select", "Minimise", "What", "Whenever", "Between"} <= {p.split()[0] for p in phrases}
    for k, phrase in enumerate(phrases):
        conditions = iter(["r0 is at p1", "r1 is at p3"])
        sentence = re.sub(r"\$\{\d+:([^}]*)\}", r"\1", phrase)
        sentence = re.sub("condition", lambda _m: next(conditions), sentence)
        if sentence.endswith(", "):  # a scope: the sentence goes on
            sentence += "it is always the case that r1 is at p2"
        sentence = sentence if sentence.endswith("?") else sentence + "."
        result = read_mission(mission, mission.read_text() + f"X{k}: {sentence}\n")
        assert [d.message for d in result.errors] == [], sentence


def test_hover_explains_a_requirement_and_describes_a_name(project, tmp_path):
    mission = project.root / "map-b" / "mission.req"
    path, lines = open_file(project, mission)
    index = features.Index(project)
    h = features.hover(project, index, path, lines, at(lines, "R1: The expected", 8), {}, [str(tmp_path)])
    assert "pattern:" not in h.contents.value or "formula:" in h.contents.value
    assert 'R{"risk"}min=? [F "done"]' in h.contents.value and "reads:" in h.contents.value
    h = features.hover(project, index, path, lines, at(lines, "patrol point", 2), {}, [])
    assert "kind" in h.contents.value and "p0 p1 p2 p3 p4 p5" in h.contents.value
    out = tmp_path / "out" / "map-b"
    out.mkdir(parents=True)
    entry = {"id": "R1", "text": "The expected risk until the mission is complete shall be at most 0.2.",
             "value": 0.12, "satisfied": True}
    (out / "results.json").write_text(json.dumps({"mission": {"file": str(mission.relative_to(tmp_path))},
                                                  "requirements": [entry]}))
    h = features.hover(project, index, path, lines, at(lines, "R1: The expected", 8), {}, [str(tmp_path)])
    assert "**last verified**: holds, value 0.12 (out/map-b/results.json)" in h.contents.value


def test_definition_references_and_rename_across_mission_and_domain(project):
    mission = project.root / "map-b" / "mission.req"
    text = mission.read_text() + "R9: r0 shall eventually be at p5.\n"
    path, lines = open_file(project, mission, text)
    index = features.Index(project)
    [target] = features.definition(project, index, path, lines, at(lines, "at p5", 4), "utf-16")
    assert target.uri.endswith("map-b.domain")
    assert (target.range.start.line, target.range.start.character) == (7, 25)  # locations p0 ... p5
    refs = features.references(project, index, path, lines, at(lines, "at p5", 4), True, [], "utf-16")
    assert {Path(r.uri).name for r in refs} == {"mission.req", "map-b.domain"} and len(refs) >= 5
    edit = features.rename(project, index, path, lines, at(lines, "at p5", 4), "hot", [], "utf-16")
    domain_uri = next(u for u in edit.changes if u.endswith("map-b.domain"))
    # locations, kind, zone and two routes; in the mission, R9
    assert [e.new_text for e in edit.changes[domain_uri]] == ["hot"] * 5
    [in_mission] = edit.changes[mission.as_uri()]
    assert (in_mission.range.start.line, in_mission.new_text) == (16, "hot")
    with pytest.raises(features.RenameRefused):
        features.rename(project, index, path, lines, at(lines, "at p5", 4), "p1", [], "utf-16")
    with pytest.raises(features.RenameRefused):
        features.rename(project, index, path, lines, at(lines, "at p5", 4), "9x", [], "utf-16")
    [uses] = [features.definition(project, index, path, lines, at(lines, '"map-b.domain"', 3), "utf-16")]
    assert uses[0].uri.endswith("map-b.domain")


def test_code_actions_fix_names_declare_costs_and_add_ids(project):
    domain = project.root / "map-b" / "map-b.domain"
    mission = project.root / "map-b" / "mission.req"
    text = mission.read_text() + ("R9: r0 shall eventually be at p55.\nR10: The expected fuel until the mission is "
                                  "complete shall be at most 3.\nR11: Every patrol pont shall be visited.\n"
                                  "R12: r0 shall eventually be at p1.\nThe expected risk until the mission is "
                                  "complete shall be at most 0.2.\n")
    path, lines = open_file(project, mission, text)
    from amarlc.lsp.convert import diagnostic

    diags = [diagnostic(r.diagnostic, lines) for r in project.mission_diagnostics(path)[path]]
    actions = features.code_actions(project, path, lines, diags, "utf-16")
    titles = [a.title for a in actions]
    assert "Change to 'patrol point'" in titles
    assert "Declare cost 'fuel' in map-b.domain" in titles
    fix = next(a for a in actions if a.title == "Change to 'patrol point'")
    [edit] = fix.edit.changes[next(iter(fix.edit.changes))]
    assert lines.line(edit.range.start.line)[edit.range.start.character:edit.range.end.character] == "patrol pont"
    declare = next(a for a in actions if a.title.startswith("Declare cost"))
    [(uri, [edit])] = declare.edit.changes.items()
    assert uri.endswith("map-b.domain") and edit.new_text == "cost fuel\n"
    # the line without an ID
    text2 = mission.read_text() + "The expected risk until the mission is complete shall be at most 0.2.\n"
    path, lines = open_file(project, mission, text2)
    diags = [diagnostic(r.diagnostic, lines) for r in project.mission_diagnostics(path)[path]]
    add = [a for a in features.code_actions(project, path, lines, diags, "utf-16") if a.title.startswith("Add the ID")]
    assert add and add[0].title == "Add the ID 'R4:'"
    domain_text = domain.read_text().replace("route p0 <-> p1: battery 2", "route p0 <-> p1: fuel 2, batery 1")
    dpath, dlines = open_file(project, domain, domain_text)
    diags = [diagnostic(r.diagnostic, dlines) for r in project.domain_diagnostics(dpath)[dpath]]
    titles = [a.title for a in features.code_actions(project, dpath, dlines, diags, "utf-16")]
    assert "Declare cost 'fuel' in map-b.domain" in titles and "Change to 'battery'" in titles


def test_a_mission_shows_that_its_domain_has_errors(project):
    domain = project.root / "map-b" / "map-b.domain"
    mission = project.root / "map-b" / "mission.req"
    open_file(project, domain, domain.read_text().replace("route p0 <-> p1", "route p0 <-> p9"))
    path, _ = open_file(project, mission)
    by_file = project.mission_diagnostics(path)
    [shown] = by_file[path]
    assert shown.diagnostic.code == "E0201" and shown.diagnostic.message.startswith("map-b.domain:20:")
    assert shown.elsewhere.file.endswith("map-b.domain")
    assert [r.diagnostic.code for r in by_file[str(domain)]] == ["E0201"]


def test_a_domain_path_that_cannot_be_read_is_a_diagnostic_not_a_failure(tmp_path):
    """`uses` naming a FIFO or a path with a NUL (typed, or pasted binary): the server reads what the mission
    depends on as the front end does (never blocking on a FIFO, never raising), and shows the CLI's E0002."""
    from amarlc.lsp.server import AmarlcServer

    os.mkfifo(tmp_path / "w.domain")
    server = AmarlcServer()
    path = str(tmp_path / "m.req")
    for name in ("a\x00b.domain", "w.domain"):
        server.project.set_buffer(path, f'mission "m" uses "{name}"\nR1: r0 shall eventually be at p1.\n')
        assert server._affected(path)[0] == path
        assert [r.diagnostic.code for r in server.diagnostics_of(path)] == ["E0002"]


def test_semantic_tokens_symbols_and_formatting(project):
    mission = project.root / "map-b" / "mission.req"
    path, lines = open_file(project, mission, mission.read_text().replace("G1: Every", "G1:   Every"))
    index = features.Index(project)
    data = features.semantic_tokens(project, index, path, lines).data
    assert len(data) % 5 == 0 and len(data) > 50
    kinds = {features.TOKEN_TYPES[data[i + 3]] for i in range(0, len(data), 5)}
    assert {"label", "keyword", "type", "comment", "number"} <= kinds
    names = [s.name for s in features.document_symbols(project, index, path, lines)]
    assert names[0].startswith("mission") and names[1:4] == ["G1", "G2", "G3"]
    [edit] = features.formatting(path, lines)
    assert "G1: Every" in edit.new_text
    dpath, dlines = open_file(project, project.root / "map-b" / "map-b.domain")
    dnames = [s.name for s in features.document_symbols(project, index, dpath, dlines)]
    assert {"p0", "irradiated", "patrol point", "battery", "robot", "r0", "p0 -> p1"} <= set(dnames)


EXAMPLE_FILES = sorted(EXAMPLES.glob("*/*.req")) + sorted(EXAMPLES.glob("*/*.domain")) + \
    sorted(EXAMPLES.glob("*/*.map"))


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_feature_answers_on_every_example(path, tmp_path):
    """On every example file: the CLI's diagnostics, symbols, tokens, and at words across the file a hover,
    a completion and a definition that lands on a declaration of that name."""
    shutil.copytree(path.parent, tmp_path / path.parent.name)
    path = tmp_path / path.parent.name / path.name
    project = Project()
    file, lines = open_file(project, path)
    index = features.Index(project)
    if path.suffix == ".req":
        from amarlc.pipeline import describe_model

        expected = [d for d in read_mission(path, None, describe_model).diagnostics]
        assert [r.diagnostic for r in project.mission_diagnostics(file)[file]] == expected
    symbols = features.document_symbols(project, index, file, lines)
    assert symbols
    data = features.semantic_tokens(project, index, file, lines).data
    assert len(data) % 5 == 0
    names = index.names(file)
    for use in (names.uses if names else ())[:12]:
        position = types.Position(line=use.span.line - 1, character=use.span.column - 1)
        hover = features.hover(project, index, file, lines, position, {}, [])
        assert hover is not None and use.name in hover.contents.value
        [target] = features.definition(project, index, file, lines, position, "utf-16")
        declared = next(s for s in names.symbols if (s.kind, s.name) == (use.kind, use.name))
        assert Path(target.uri).name == Path(declared.span.file).name
        assert target.range.start.line == declared.span.line - 1
    rnd = random.Random(0)
    for _ in range(5):
        line = rnd.randrange(len(lines.lines))
        position = types.Position(line=line, character=rnd.randint(0, len(lines.line(line))))
        assert isinstance(features.completion(project, index, file, lines, position), types.CompletionList)
    if path.suffix in (".req", ".domain"):
        edits = features.formatting(file, lines)
        formatted = edits[0].new_text if edits else lines.text
        assert features.formatting(file, Lines(formatted)) == []


def test_positions_count_utf16_code_units():
    lines = Lines("R1: 𝒳é r0\n")
    assert lines.position(1, 7).character == 7  # '𝒳' is two UTF-16 units
    assert lines.column(types.Position(line=0, character=7)) == (1, 7)
    assert Lines("R1: 𝒳é r0\n", types.PositionEncodingKind.Utf8).position(1, 7).character == 10


# --- end to end, over stdio ---------------------------------------------------------------------------------------

SERVER = [sys.executable, "-m", "amarlc.lsp"]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp("workspace")
    for name in ("map-b", "knuth-yao", "search-rescue"):
        shutil.copytree(EXAMPLES / name, root / name)
    shutil.copytree(ROOT / "tests" / "lsp", root / "tiny")
    return root


@pytest_lsp.fixture(config=ClientServerConfig(server_command=SERVER), scope="module")
async def client(lsp_client: LanguageClient, workspace):
    await lsp_client.initialize_session(types.InitializeParams(
        capabilities=pytest_lsp.client_capabilities("visual-studio-code"), root_uri=workspace.as_uri(),
        workspace_folders=[types.WorkspaceFolder(uri=workspace.as_uri(), name="w")],
        initialization_options={"deepCheck": False}))
    yield
    await lsp_client.shutdown_session()


async def diagnostics_after(client: LanguageClient, uri: str, send) -> list[types.Diagnostic]:
    """Send a notification and wait for the diagnostics of `uri` it causes."""
    while True:
        waiter = asyncio.ensure_future(client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS))
        if send is not None:
            send()
            send = None
        await asyncio.wait_for(waiter, 20)
        if uri in client.diagnostics:
            return list(client.diagnostics[uri])


def doc(uri: str) -> types.TextDocumentIdentifier:
    return types.TextDocumentIdentifier(uri=uri)


@pytest.mark.slow  # the server's start (lsprotocol, the front end) takes seconds
@pytest.mark.asyncio(loop_scope="module")
async def test_end_to_end_over_stdio(client: LanguageClient, workspace):
    init = client.protocol  # the server's capabilities as it advertised them
    mission = workspace / "map-b" / "mission.req"
    uri = mission.as_uri()
    text = mission.read_text() + "R9: r9 shall eventually be at p1.\n"
    item = types.TextDocumentItem(uri=uri, language_id="amarl-mission", version=1, text=text)
    diags = await diagnostics_after(client, uri, lambda: client.text_document_did_open(
        types.DidOpenTextDocumentParams(text_document=item)))
    assert [(d.code, d.range.start.line) for d in diags] == [("E0501", 16)]
    assert "did you mean 'r0'?" in diags[0].message and diags[0].source == "amarlc"
    assert init is not None

    # an edit that fixes it, one that breaks two requirements: every independent error
    change = types.TextDocumentContentChangePartial(
        range=types.Range(start=types.Position(line=16, character=5), end=types.Position(line=16, character=6)),
        text="0")
    client.diagnostics.pop(uri, None)
    diags = await diagnostics_after(client, uri, lambda: client.text_document_did_change(
        types.DidChangeTextDocumentParams(text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=2),
                                          content_changes=[change])))
    assert diags == []
    broken = text.replace("r9", "r0").replace("R1: The expected risk", "R1: The expectd risk") + \
        "R10: r1 shal eventually be at p2.\n"
    client.diagnostics.pop(uri, None)
    diags = await diagnostics_after(client, uri, lambda: client.text_document_did_change(
        types.DidChangeTextDocumentParams(text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=3),
                                          content_changes=[types.TextDocumentContentChangeWholeDocument(
                                              text=broken)])))
    assert [(d.code, d.range.start.line) for d in diags] == [("E0103", 10), ("E0103", 17)]

    lines = Lines(broken)
    completion = await client.text_document_completion_async(types.CompletionParams(
        text_document=doc(uri), position=at(lines, "R9: r0 shall eventually be at ", 30)))
    assert {"p1", "patrol point"} <= {i.label for i in completion.items}

    hover = await client.text_document_hover_async(types.HoverParams(text_document=doc(uri),
                                                                     position=at(lines, "R2: Minimise", 6)))
    assert 'R{"battery"}min=? [F "done"]' in hover.contents.value

    [definition] = await client.text_document_definition_async(types.DefinitionParams(
        text_document=doc(uri), position=at(lines, "be at p1", 7)))
    assert definition.uri.endswith("map-b.domain")

    edit = await client.text_document_rename_async(types.RenameParams(
        text_document=doc(uri), position=at(lines, "be at p1", 7), new_name="dock"))
    assert {Path(u).name for u in edit.changes} == {"mission.req", "map-b.domain"}

    symbols = await client.text_document_document_symbol_async(types.DocumentSymbolParams(text_document=doc(uri)))
    assert [s.name for s in symbols][1:4] == ["G1", "G2", "G3"]

    tokens = await client.text_document_semantic_tokens_full_async(types.SemanticTokensParams(
        text_document=doc(uri)))
    assert len(tokens.data) % 5 == 0 and tokens.data

    actions = await client.text_document_code_action_async(types.CodeActionParams(
        text_document=doc(uri), range=diags[0].range, context=types.CodeActionContext(diagnostics=diags)))
    assert any(a.title.startswith("Change to") for a in actions)

    client.text_document_did_change(types.DidChangeTextDocumentParams(
        text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=4),
        content_changes=[types.TextDocumentContentChangeWholeDocument(text=text.replace("G1: Every",
                                                                                        "G1:    Every"))]))
    edits = await client.text_document_formatting_async(types.DocumentFormattingParams(
        text_document=doc(uri), options=types.FormattingOptions(tab_size=4, insert_spaces=True)))
    assert len(edits) == 1 and "G1: Every patrol point" in edits[0].new_text


@pytest.mark.slow  # the server's start (lsprotocol, the front end) takes seconds
@pytest.mark.asyncio(loop_scope="module")
async def test_end_to_end_domain_errors_show_in_the_domain_and_the_mission(client: LanguageClient, workspace):
    domain = workspace / "tiny" / "tiny.domain"
    mission = workspace / "tiny" / "mission.req"
    client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
        uri=mission.as_uri(), language_id="amarl-mission", version=1, text=mission.read_text())))
    broken = domain.read_text().replace("route a <-> b", "route a <-> bb")
    client.diagnostics.pop(mission.as_uri(), None)
    await diagnostics_after(client, mission.as_uri(), lambda: client.text_document_did_open(
        types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
            uri=domain.as_uri(), language_id="amarl-domain", version=1, text=broken))))
    for _ in range(50):
        if client.diagnostics.get(domain.as_uri()) and client.diagnostics.get(mission.as_uri()):
            break
        await asyncio.sleep(0.1)
    [in_domain] = client.diagnostics[domain.as_uri()]
    assert in_domain.code == "E0201" and "did you mean 'b'?" in in_domain.message
    [in_mission] = client.diagnostics[mission.as_uri()]
    assert in_mission.code == "E0201" and in_mission.related_information[0].location.uri == domain.as_uri()
    # closed, the domain is the file again: the mission has no error
    client.diagnostics.pop(mission.as_uri(), None)
    client.text_document_did_close(types.DidCloseTextDocumentParams(text_document=doc(domain.as_uri())))
    client.text_document_did_change(types.DidChangeTextDocumentParams(
        text_document=types.VersionedTextDocumentIdentifier(uri=mission.as_uri(), version=2),
        content_changes=[types.TextDocumentContentChangeWholeDocument(text=mission.read_text())]))
    for _ in range(50):
        if client.diagnostics.get(mission.as_uri()) is not None:
            break
        await asyncio.sleep(0.1)
    assert list(client.diagnostics[mission.as_uri()]) == []


@pytest.mark.slow  # the server's start (lsprotocol, the front end) takes seconds
@pytest.mark.asyncio(loop_scope="module")
async def test_end_to_end_a_maps_errors_show_in_the_map_until_it_is_saved_fixed(client: LanguageClient, workspace):
    folder = workspace / "search-rescue"
    grid, domain = folder / "search-rescue.map", folder / "search-rescue-map.domain"
    original = grid.read_text()
    grid.write_text(original.replace("#A.....#C", "#A..?..#C"))
    client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
        uri=domain.as_uri(), language_id="amarl-domain", version=1, text=domain.read_text())))
    for _ in range(100):
        if client.diagnostics.get(grid.as_uri()):
            break
        await asyncio.sleep(0.1)
    [unknown] = client.diagnostics[grid.as_uri()]
    assert unknown.code == "E0301" and unknown.range.start.line == original.split("\n").index("#A.....#C...........#")
    grid.write_text(original)
    client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
        uri=grid.as_uri(), language_id="amarl-map", version=1, text=original)))
    client.text_document_did_save(types.DidSaveTextDocumentParams(text_document=doc(grid.as_uri())))
    for _ in range(100):
        if not client.diagnostics.get(grid.as_uri()):
            break
        await asyncio.sleep(0.1)
    assert list(client.diagnostics[grid.as_uri()]) == []
    symbols = await client.text_document_document_symbol_async(types.DocumentSymbolParams(
        text_document=doc(grid.as_uri())))
    assert {"A", "S", "flag_A"} <= {s.name for s in symbols}


@pytest.mark.slow
@pytest.mark.asyncio(loop_scope="module")
async def test_end_to_end_verify_with_progress(client: LanguageClient, workspace):
    mission = workspace / "tiny" / "mission.req"
    uri = mission.as_uri()
    client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
        uri=uri, language_id="amarl-mission", version=1, text=mission.read_text())))
    result = await asyncio.wait_for(client.workspace_execute_command_async(types.ExecuteCommandParams(
        command="amarlc.verify", arguments=[uri])), 120)
    assert result["status"] == "verified" and result["summary"] == "4 hold, 0 fail, 0 queries"
    assert {r["id"]: r["verdict"] for r in result["requirements"]}["R1"] == "holds"
    reports = [p for token in client.progress_reports for p in client.progress_reports[token]]
    kinds = [r.kind for r in reports]
    assert kinds[0] == "begin" and "report" in kinds and kinds[-1] == "end"
    assert any(r.kind == "report" and r.message for r in reports)  # what `amarlc check` says as it goes
    assert reports[-1].message == "4 hold, 0 fail, 0 queries"
    hints = await client.text_document_inlay_hint_async(types.InlayHintParams(
        text_document=doc(uri), range=types.Range(start=types.Position(line=0, character=0),
                                                  end=types.Position(line=20, character=0))))
    assert any(str(h.label).startswith("holds") for h in hints)
    info = [d for d in client.diagnostics[uri] if d.severity == types.DiagnosticSeverity.Information]
    assert any(d.message.startswith("R1 holds") for d in info)

    # cancelled from the progress notification: the worker is killed, the server goes on
    before = set(client.progress_reports)
    second = asyncio.ensure_future(client.workspace_execute_command_async(types.ExecuteCommandParams(
        command="amarlc.verify", arguments=[uri])))
    for _ in range(200):
        started = set(client.progress_reports) - before
        if started:
            break
        await asyncio.sleep(0.05)
    [token] = started
    client.window_work_done_progress_cancel(types.WorkDoneProgressCancelParams(token=token))
    assert (await asyncio.wait_for(second, 60)) == {"status": "cancelled"}
    assert client.progress_reports[token][-1].message == "cancelled"
    hover = await client.text_document_hover_async(types.HoverParams(
        text_document=doc(uri), position=types.Position(line=4, character=6)))
    assert "formula:" in hover.contents.value


@pytest.mark.slow
def test_the_checks_that_need_storm_run_in_the_background_on_open(tmp_path):
    """A label the generated model does not have is found by Storm's parse of the property (as `amarlc explain`
    finds it): the diagnostic comes from the background check, after the front end's (none)."""
    shutil.copytree(ROOT / "tests" / "lsp", tmp_path / "tiny")
    mission = tmp_path / "tiny" / "mission.req"
    mission.write_text(mission.read_text() + 'R9: PCTL P>=0.5 [F "nosuch"]\n')

    async def run():
        from pygls.lsp.client import LanguageClient as Client

        client = Client("deep", "1")
        published: list[list[types.Diagnostic]] = []
        client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)(lambda params: published.append(params.diagnostics))
        await client.start_io(*SERVER)
        await client.initialize_async(types.InitializeParams(capabilities=types.ClientCapabilities()))
        client.initialized(types.InitializedParams())
        client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
            uri=mission.as_uri(), language_id="amarl-mission", version=1, text=mission.read_text())))
        for _ in range(600):
            if any(d.code == "E0603" for p in published for d in p):
                break
            await asyncio.sleep(0.1)
        await client.shutdown_async(None)
        client.exit(None)
        await client.stop()
        return published

    published = asyncio.run(run())
    assert list(published[0]) == []
    [found] = [d for d in published[-1]]
    assert found.code == "E0603" and 'no label "nosuch"' in found.message and found.range.start.line == 6


@pytest.mark.slow
def test_a_verification_whose_process_dies_is_reported_and_the_server_goes_on(tmp_path):
    """The server's side of a failed verification: the command answers "failed" with why, the progress ends,
    the user is told (window/showMessage), and the next requests are answered."""
    shutil.copytree(ROOT / "tests" / "lsp", tmp_path / "tiny")
    mission = tmp_path / "tiny" / "mission.req"
    dies = [sys.executable, "-c", "import os; os.kill(os.getpid(), 9)"]

    async def run():
        from pytest_lsp.client import make_test_lsp_client

        client = make_test_lsp_client()  # records progress and messages
        await client.start_io(*SERVER)
        await client.initialize_session(types.InitializeParams(
            capabilities=types.ClientCapabilities(window=types.WindowClientCapabilities(work_done_progress=True)),
            initialization_options={"deepCheck": False, "worker": dies}))
        client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
            uri=mission.as_uri(), language_id="amarl-mission", version=1, text=mission.read_text())))
        result = await asyncio.wait_for(client.workspace_execute_command_async(types.ExecuteCommandParams(
            command="amarlc.verify", arguments=[mission.as_uri()])), 60)
        completion = await asyncio.wait_for(client.text_document_completion_async(types.CompletionParams(
            text_document=doc(mission.as_uri()), position=types.Position(line=5, character=30))), 30)
        progress = [p for token in client.progress_reports for p in client.progress_reports[token]]
        shown = [m.message for m in client.messages]
        await client.shutdown_session()
        return result, completion, shown, progress

    result, completion, shown, progress = asyncio.run(run())
    assert result == {"status": "failed", "message": "the check was killed (SIGKILL)"}
    assert any("verifying mission.req failed: the check was killed" in m for m in shown)
    assert [p.kind for p in progress][0] == "begin" and progress[-1].kind == "end"
    assert progress[-1].message.startswith("failed")
    assert {"c", "a", "b"} & {i.label for i in completion.items}


@pytest.mark.slow
def test_a_failing_or_killed_verification_is_reported(tmp_path):
    """A worker that runs out of memory, and one that is cancelled (killed), end as outcomes, not failures of
    the server."""
    from amarlc.lsp.verification import Worker

    shutil.copytree(ROOT / "tests" / "lsp", tmp_path / "tiny")
    mission = str(tmp_path / "tiny" / "mission.req")

    async def run():
        starved = await Worker(memory_mb=150).run("check", mission, lambda _m: None)
        assert starved.kind == "failed" and starved.message
        # a worker that would run for ten minutes (a real check of the tiny mission now ends within 0.5 s)
        slow = Worker(command=[sys.executable, "-c", "import time; time.sleep(600)"])
        task = asyncio.ensure_future(slow.run("check", mission, lambda _m: None))
        await asyncio.sleep(0.5)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        killed = await Worker(command=[sys.executable, "-c", "import os, signal; os.kill(os.getpid(), 9)"]).run(
            "check", mission, lambda _m: None)
        assert killed.kind == "failed" and "killed (SIGKILL)" in killed.message
        mistakes = await Worker().run("explain", str(EXAMPLES / "map-b" / "mission-unreachable.req"), lambda _m: None)
        assert mistakes.kind == "diagnostics"

    asyncio.run(run())


# --- robustness ---------------------------------------------------------------------------------------------------


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


@pytest.mark.slow
def test_ten_thousand_random_edits_are_all_answered_without_growing(tmp_path):
    async def run():
        from pygls.lsp.client import LanguageClient as Client

        shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
        mission = tmp_path / "map-b" / "mission.req"
        uri = mission.as_uri()
        client = Client("robustness", "1")
        published = []
        waiting: dict[int, asyncio.Future] = {}

        def on_publish(params: types.PublishDiagnosticsParams) -> None:
            if params.uri != uri:  # the domain's, when an edit of the header names it again
                return
            published.append((params.version, params.diagnostics))
            if params.version in waiting and not waiting[params.version].done():
                waiting[params.version].set_result(None)

        client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)(on_publish)
        await client.start_io(*SERVER)
        await client.initialize_async(types.InitializeParams(capabilities=types.ClientCapabilities(),
                                                             initialization_options={"deepCheck": False}))
        client.initialized(types.InitializedParams())
        original = mission.read_text()
        text = original
        client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
            uri=uri, language_id="amarl-mission", version=0, text=text)))
        rnd = random.Random(11)
        answered = 0
        sizes = []
        burst = 0
        for version in range(1, 10_001):
            new = edited(text, rnd, original)
            client.text_document_did_change(types.DidChangeTextDocumentParams(
                text_document=types.VersionedTextDocumentIdentifier(uri=uri, version=version),
                content_changes=[change_event(text, new)]))
            text = new
            burst -= 1
            if burst <= 0:  # as a typist would: a few changes, then the server's diagnostics of the last one
                burst = rnd.randint(1, 16)
                waiting[version] = asyncio.get_running_loop().create_future()
                if published and published[-1][0] == version:
                    waiting[version].set_result(None)
                await asyncio.wait_for(waiting[version], 30)
                del waiting[version]
                answered += 1
            if version % 50 == 0:
                lines = Lines(text)
                pos = lines.position(rnd.randint(1, len(lines.lines)), rnd.randint(1, 40))
                await asyncio.wait_for(client.text_document_completion_async(types.CompletionParams(
                    text_document=doc(uri), position=pos)), 30)
                await asyncio.wait_for(client.text_document_hover_async(types.HoverParams(
                    text_document=doc(uri), position=pos)), 30)
                await asyncio.wait_for(client.text_document_semantic_tokens_full_async(types.SemanticTokensParams(
                    text_document=doc(uri))), 30)
                answered += 3
            if version in (2_000, 10_000):
                sizes.append(rss_kb(client._server.pid))
        for _ in range(300):  # the last version's diagnostics (a burst of changes is read once, at its end)
            if published and published[-1][0] == 10_000:
                break
            await asyncio.sleep(0.1)
        await asyncio.wait_for(client.shutdown_async(None), 30)
        client.exit(None)
        await client.stop()
        return answered, sizes, published, mission, text

    answered, (early, late), published, mission, text = asyncio.run(run())
    assert published and published[-1][0] == 10_000
    assert answered > 600 + 900, answered  # and the diagnostics at the end of each burst (one in 8.5 edits)
    # after all those edits, what the server shows is what the CLI reads in the final text
    from amarlc.lsp.convert import message
    from amarlc.pipeline import describe_model

    expected = [(d.code, message(d)) for d in read_mission(mission, text, describe_model).diagnostics]
    assert [(d.code, d.message) for d in published[-1][1]] == expected
    print(f"{len(published)} publications for 10,000 edits, {answered} answers")
    assert late < early * 1.2 + 20_000, (early, late)


# --- a real client -------------------------------------------------------------------------------------------------

NVIM_CHECK = """
local buf = vim.api.nvim_get_current_buf()
vim.wait(20000, function() return #vim.diagnostic.get(buf) > 0 end, 100)
local diags = {}
for _, d in ipairs(vim.diagnostic.get(buf)) do table.insert(diags, {code = d.code, lnum = d.lnum}) end
local last = vim.api.nvim_buf_line_count(buf)
local line = vim.api.nvim_buf_get_lines(buf, last - 1, last, false)[1]
local params = {textDocument = {uri = vim.uri_from_bufnr(buf)}, position = {line = last - 1, character = #line}}
local answers = vim.lsp.buf_request_sync(buf, 'textDocument/completion', params, 20000) or {}
local labels = {}
for _, answer in pairs(answers) do
  local items = answer.result and (answer.result.items or answer.result) or {}
  for _, item in ipairs(items) do table.insert(labels, item.label) end
end
vim.fn.writefile({vim.fn.json_encode({diagnostics = diags, completion = labels})}, vim.g.amarlc_test_out)
vim.cmd('qall!')
"""


@pytest.mark.slow
def test_neovim_attaches_and_reads_diagnostics_and_completion(tmp_path):
    nvim = shutil.which("nvim")
    if nvim is None:
        pytest.skip("Neovim is not installed (apt-get install neovim); .ci/run installs it where apt works")
    shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
    mission = tmp_path / "map-b" / "mission.req"
    mission.write_text(mission.read_text() + "R9: r9 shall eventually be at p1.\nR10: r0 shall eventually be at ")
    check = tmp_path / "check.lua"
    check.write_text(NVIM_CHECK)
    out = tmp_path / "out.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    setup = (f"lua vim.g.amarlc_command = {{{json.dumps(sys.executable)}, '-m', 'amarlc.lsp'}}; "
             f"vim.g.amarlc_init_options = {{deepCheck = false}}; vim.g.amarlc_test_out = {json.dumps(str(out))}")
    # the set-up snippet the README gives, then the mission, then the checks
    snippet = ROOT / "editors" / "neovim.lua"
    subprocess.run([nvim, "--headless", "--clean", "-n", "-c", setup, "-c", f"luafile {snippet}",
                    "-c", f"edit {mission}", "-c", f"luafile {check}"], env=env, timeout=120, check=True,
                   stdin=subprocess.DEVNULL, capture_output=True)
    seen = json.loads(out.read_text())
    assert [(d["code"], d["lnum"]) for d in seen["diagnostics"]] == [("E0501", 16), ("E0102", 17)]
    assert {"p1", "p5", "patrol point"} <= set(seen["completion"])


NVIM_HOVER = """
local seen = {desc = '', hover = '', error = ''}
local ok, err = pcall(function()
  local buf = vim.api.nvim_get_current_buf()
  vim.wait(20000, function() local c = vim.lsp.buf_get_clients(buf)[1]; return c ~= nil and c.initialized end, 100)
  vim.wait(500)
  seen.desc = vim.fn.maparg('K', 'n', false, true).desc or ''
  local line = vim.fn.search('expected battery')
  vim.api.nvim_win_set_cursor(0, {line, vim.fn.col('.') + #'expected '})
  pcall(vim.cmd, 'normal K')
  vim.wait(20000, function()
    for _, win in ipairs(vim.api.nvim_list_wins()) do
      if vim.api.nvim_win_get_config(win).relative ~= '' then
        seen.hover = table.concat(vim.api.nvim_buf_get_lines(vim.api.nvim_win_get_buf(win), 0, -1, false), ' ')
        return true
      end
    end
    return false
  end, 100)
end)
if not ok then seen.error = tostring(err) end
vim.fn.writefile({vim.fn.json_encode(seen)}, vim.g.amarlc_test_out)
vim.cmd('qall!')
"""


@pytest.mark.slow
def test_neovim_maps_hover_on_k(tmp_path):
    """editors/neovim.lua promises hover on K: on Neovim 0.7, which maps nothing itself (K runs 'keywordprg',
    man), pressing K on a word of a mission shows the server's hover in a floating window."""
    nvim = shutil.which("nvim")
    if nvim is None:
        pytest.skip("Neovim is not installed (apt-get install neovim); .ci/run installs it where apt works")
    shutil.copytree(EXAMPLES / "map-b", tmp_path / "map-b")
    mission = tmp_path / "map-b" / "mission.req"
    check = tmp_path / "hover.lua"
    check.write_text(NVIM_HOVER)
    out = tmp_path / "out.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    setup = (f"lua vim.g.amarlc_command = {{{json.dumps(sys.executable)}, '-m', 'amarlc.lsp'}}; "
             f"vim.g.amarlc_init_options = {{deepCheck = false}}; vim.g.amarlc_test_out = {json.dumps(str(out))}; "
             "vim.o.keywordprg = ':echo'")  # what K does without the mapping (not man)
    snippet = ROOT / "editors" / "neovim.lua"
    subprocess.run([nvim, "--headless", "--clean", "-n", "-c", setup, "-c", f"luafile {snippet}",
                    "-c", f"edit {mission}", "-c", f"luafile {check}"], env=env, timeout=120, check=True,
                   stdin=subprocess.DEVNULL, capture_output=True)
    seen = json.loads(out.read_text())
    assert seen["error"] == "" and "hover" in seen["desc"], seen
    assert "battery" in seen["hover"] and "cost" in seen["hover"], seen


def test_the_incremental_reader_refuses_a_mission_over_the_size_limit_as_read_mission_does(tmp_path):
    from amarlc.front.mission import read_mission
    from amarlc.front.syntax import MAX_LINES

    path = tmp_path / "big.req"
    text = 'mission "big" uses model "m.prism"\n' + "# a comment\n" * (MAX_LINES + 5)
    path.write_text(text)
    got = Reader(keep=True).mission(path, text).result.diagnostics
    want = read_mission(path, text).diagnostics
    assert [d.code for d in got] == [d.code for d in want] == ["E0002"]
    assert got[0].message == want[0].message and "20,000 lines" in got[0].message
