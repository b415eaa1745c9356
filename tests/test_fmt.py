"""`amarlc fmt` and the formatter the language server shares: whitespace only, idempotent, comments kept, and
a file that would read differently is refused."""

from __future__ import annotations

import random

import pytest
from helpers import EXAMPLES

from amarlc.front.format import _same_reading, format_text
from amarlc.front.mission import read_mission
from amarlc.front.syntax import parse_recovering

FILES = sorted(EXAMPLES.glob("*/*.req")) + sorted(EXAMPLES.glob("*/*.domain"))


def kind(path) -> str:
    return "mission" if path.suffix == ".req" else "domain"


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_examples_are_formatted_idempotently(path):
    text = path.read_text()
    once = format_text(kind(path), text)
    assert once is not None
    assert format_text(kind(path), once) == once
    assert "".join(once.split()) == "".join(text.split())


def test_a_messy_mission_is_laid_out_and_keeps_its_comments_and_meaning(tmp_path):
    (tmp_path / "m.domain").write_text((EXAMPLES / "map-b" / "map-b.domain").read_text())
    messy = ('  # a comment   \n\n\n\nmission   "m"   uses  "m.domain"\r\n'
             "G1 :   Every patrol point shall be visited at least once .\n"
             "R1:  ( r0 is at p1 )  shall eventually hold\n"
             "        with probability at least 90 %.   // why\n"
             'R2: PCTL   P>=0.5 [ F "G1" ]  \n\n')
    out = format_text("mission", messy)
    assert out == ('# a comment\n\nmission "m" uses "m.domain"\n'
                   "G1: Every patrol point shall be visited at least once.\n"
                   "R1: (r0 is at p1) shall eventually hold\n"
                   "    with probability at least 90 %.   // why\n"
                   'R2: PCTL   P>=0.5 [ F "G1" ]\n')
    assert format_text("mission", out) == out
    before = read_mission(tmp_path / "m.req", messy)
    after = read_mission(tmp_path / "m.req", out)
    assert [(r.id, r.formula) for r in before.mission.requirements] == \
        [(r.id, r.formula) for r in after.mission.requirements]


def test_a_messy_domain_is_laid_out():
    messy = ('domain "t"\nlocations a b\n   c   d\nroute a->b:battery 1,risk 5%[heavy:risk 1%]   # note\n'
             "agent type heavy : battery*2 , avoids a\n")
    assert format_text("domain", messy) == ('domain "t"\nlocations a b\n    c d\n'
                                            "route a -> b: battery 1, risk 5% [heavy: risk 1%] # note\n"
                                            "agent type heavy: battery * 2, avoids a\n")


def test_random_whitespace_is_undone():
    """Spaces added wherever the grammar ignores them (between tokens) are formatted back to the original."""
    rnd = random.Random(3)
    for path in [EXAMPLES / "map-b" / "mission.req", EXAMPLES / "infiltration" / "infiltration.domain"]:
        text = format_text(kind(path), path.read_text())
        tokens = parse_recovering(kind(path), text, "x").tree.scan_values(lambda v: hasattr(v, "type"))
        spots = sorted({t.start_pos for t in tokens if t.type not in ("PCTL_TEXT",)})
        noisy = text
        for at in sorted(rnd.sample(spots, min(40, len(spots))), reverse=True):
            noisy = noisy[:at] + rnd.choice(["  ", "\t", "   "]) + noisy[at:]
        assert format_text(kind(path), noisy) == text


def test_a_result_that_would_read_differently_is_refused():
    """The guard every result passes: in a domain '5%' is one number and '5 %' a syntax error."""
    domain = "locations a b\nagent r0 at a\nroute a -> b: risk 5%\n"
    assert _same_reading("domain", domain, domain.replace("  ", " "))
    assert not _same_reading("domain", domain, domain.replace("5%", "5 %"))
    assert not _same_reading("domain", domain, domain.replace("risk", "battery"))


def test_fmt_command_formats_in_place_and_checks(tmp_path, cli):
    path = tmp_path / "x.domain"
    path.write_text("locations  a b\nagent r0  at a\n")
    result = cli("fmt", str(path), "--check")
    assert result.exit_code == 1 and "would format" in result.output
    assert path.read_text() == "locations  a b\nagent r0  at a\n"
    result = cli("fmt", str(path))
    assert result.exit_code == 0 and path.read_text() == "locations a b\nagent r0 at a\n"
    assert cli("fmt", str(path), "--check").exit_code == 0
    wrong = tmp_path / "w.map"
    wrong.write_text("map\n#\n")
    result = cli("fmt", str(wrong))
    assert result.exit_code == 2 and "E0004" in result.output


def test_fmt_reads_files_as_check_does(tmp_path, cli):
    """The front end's reader and messages: a FIFO is refused (not waited on), bytes that are not UTF-8 are
    located, and nothing is written."""
    import os

    fifo = tmp_path / "f.req"
    os.mkfifo(fifo)
    result = cli("fmt", str(fifo))
    assert result.exit_code == 2 and "E0002" in result.output and "FIFO" in result.output
    binary = tmp_path / "b.domain"
    binary.write_bytes(b"locations  a\xff b\n")
    result = cli("fmt", str(binary))
    assert result.exit_code == 2 and "cannot read domain file" in result.output and "not UTF-8" in result.output
    assert binary.read_bytes() == b"locations  a\xff b\n"
    result = cli("fmt", str(tmp_path / "none.req"))
    assert result.exit_code == 2 and "E0001" in result.output and "mission file" in result.output


def test_fmt_refuses_a_file_with_a_syntax_error_located_and_changes_nothing(tmp_path, cli):
    """A broken line cannot be told from a continuation line: `fmt` reports the syntax error where `check` does,
    exits 2 and writes no file (not even the other files it was given that parse); the language server's
    formatting offers no edit either."""
    from amarlc.lsp.convert import Lines
    from amarlc.lsp.features import formatting

    (tmp_path / "d.domain").write_text("locations  a b\nagent r0 at a\nroute a -> b\n")
    bad = tmp_path / "bad.req"
    text = 'mission "m" uses "d.domain"\n\nG1: b shall be visited.\nG2 r0 shall never be at a.\n'
    bad.write_text(text)
    result = cli("fmt", str(bad), str(tmp_path / "d.domain"))
    assert result.exit_code == 2
    assert f"{bad}:4:1: error[E0101]: missing ':' after the requirement ID 'G2'" in result.output
    assert "formatted" not in result.output
    assert bad.read_text() == text
    assert (tmp_path / "d.domain").read_text() == "locations  a b\nagent r0 at a\nroute a -> b\n"
    assert cli("fmt", "--check", str(bad)).exit_code == 2
    assert formatting(str(bad), Lines(text.replace("G1: b", "G1:  b"))) == []
