"""The grammars' parsers kept as objects between runs (front/tables.py) are Lark's: the same trees, with the same
positions, for every shipped mission and domain, and the same expectations at a syntax error; a cache file that
does not load is built again."""

from __future__ import annotations

import functools
import pickle

import pytest
from helpers import EXAMPLES
from lark import Lark
from lark.exceptions import UnexpectedInput

from amarlc.front import tables
from amarlc.front.syntax import START_RULES
from amarlc.resources import data_file


def _options(name: str) -> dict:
    return dict(parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=False,
                start=START_RULES.get(name, ["start"]))


@functools.cache
def _lark(name: str) -> Lark:
    """Lark's own parser, built from the grammar (seconds: once per grammar for the whole module)."""
    return Lark(data_file("grammars", f"{name}.lark"), **_options(name))


def _both(name: str) -> tuple[Lark, Lark]:
    text = data_file("grammars", f"{name}.lark")
    tables.parser(text, **_options(name))  # the file written, if it was not there
    ours = tables.parser(text, **_options(name))
    assert isinstance(ours.parser.parser, tables._Loaded)  # from the file
    return _lark(name), ours


def _positions(tree) -> list:
    return [(t.data, t.meta.line, t.meta.column, t.meta.end_line, t.meta.end_column) for t in tree.iter_subtrees()
            if not t.meta.empty]


@pytest.mark.parametrize("name, pattern", [("mission", "*.req"), ("domain", "*.domain")])
def test_every_shipped_file_parses_to_the_tree_lark_gives(name, pattern):
    lark, ours = _both(name)
    files = sorted(EXAMPLES.rglob(pattern))
    assert files
    for f in files:
        text = f.read_text(encoding="utf-8")
        try:
            expected = lark.parse(text, start="start")
        except UnexpectedInput:
            with pytest.raises(UnexpectedInput):
                ours.parse(text, start="start")
            continue
        got = ours.parse(text, start="start")
        assert got == expected, f
        assert _positions(got) == _positions(expected), f


@pytest.mark.parametrize("text", ['mission "m" uses "d.domain"\nG1: Every room shall be visited at least on.\n',
                                  'mission "m" uses "d.domain"\nR1 The mission shall be complete.\n',
                                  'mission "m" uses\n'])
def test_a_syntax_error_expects_what_lark_expects(text):
    lark, ours = _both("mission")
    errors = []
    for parser in (lark, ours):
        with pytest.raises(UnexpectedInput) as caught:
            parser.parse(text, start="start")
        e = caught.value
        errors.append((type(e), e.line, e.column, sorted(getattr(e, "expected", ()) or ()),
                       sorted(getattr(e, "allowed", ()) or ())))
    assert errors[0] == errors[1]


def test_a_file_that_does_not_load_is_built_again(tmp_path, monkeypatch):
    text = data_file("grammars", "expression.lark")
    path = tables._path(text, _options("expression"))
    monkeypatch.setattr(tables, "_path", lambda *_: tmp_path / "tables.pickle")
    (tmp_path / "tables.pickle").write_bytes(b"not a pickle")
    built = tables.parser(text, **_options("expression"))
    assert not isinstance(built.parser.parser, tables._Loaded)
    data, memo = pickle.loads((tmp_path / "tables.pickle").read_bytes())  # written again, whole
    assert memo and path != tmp_path / "tables.pickle"
    assert tables.parser(text, **_options("expression")).parse("x + 1", start="start") == \
        built.parse("x + 1", start="start")


def test_a_kept_regular_expression_is_the_one_re_compiles(tmp_path, monkeypatch):
    """The lexers' scanners, kept in their compiled form (tables._Regexes), match as re.compile's do."""
    import re

    monkeypatch.setattr(tables, "_temp", lambda *_: tmp_path / "regex.pickle")
    first = tables._Regexes()
    mission = (EXAMPLES / "search-rescue" / "mission.req").read_text(encoding="utf-8")
    patterns = [r"(?P<NAME>[a-z_][a-z0-9_]*)|(?P<INT>[0-9]+)|(?P<WS>[ \t]+)", r"(?i:shall|must)\b", "a|b|(?P<C>c)"]
    for p in patterns:
        first.compile(p)
    first.save()
    kept = tables._Regexes()
    assert set(kept._known) == {(p, 0) for p in patterns}
    for p in patterns:
        ours, theirs = kept.compile(p), re.compile(p)
        assert (ours.pattern, ours.flags, ours.groups, ours.groupindex) == \
            (theirs.pattern, theirs.flags, theirs.groups, theirs.groupindex)
        for at in range(0, len(mission), 7):
            a, b = ours.match(mission, at), theirs.match(mission, at)
            assert (a and (a.span(), a.lastgroup)) == (b and (b.span(), b.lastgroup))
    with pytest.raises(re.error):
        kept.compile("(unclosed")
    (tmp_path / "regex.pickle").write_bytes(b"not a pickle")
    assert tables._Regexes().compile("a+").match("aaa").group() == "aaa"  # compiled again


def test_a_file_others_may_write_is_not_loaded(tmp_path, monkeypatch):
    """A pickle runs code as it loads: a cache file anyone else may write is built again instead."""
    text = data_file("grammars", "expression.lark")
    monkeypatch.setattr(tables, "_path", lambda *_: tmp_path / "tables.pickle")
    tables.parser(text, **_options("expression"))  # written
    assert isinstance(tables.parser(text, **_options("expression")).parser.parser, tables._Loaded)
    (tmp_path / "tables.pickle").chmod(0o666)
    assert not isinstance(tables.parser(text, **_options("expression")).parser.parser, tables._Loaded)


def test_lark_s_own_cache_is_never_written_or_read(tmp_path, monkeypatch):
    """Lark's cache unpickles a file at a predictable name in the shared temp folder without asking who wrote it:
    tables.parser never lets Lark use it, even when a caller asks for it."""
    import tempfile

    text = data_file("grammars", "expression.lark")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(tables, "_path", lambda *_: tmp_path / "tables.pickle")
    built = tables.parser(text, **_options("expression"), cache=True)
    assert built.parse("x + 1", start="start")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tables.pickle"]  # no .lark_cache_* beside it
