"""The grammars' parsers kept as objects between runs (front/tables.py) are Lark's: the same trees, with the same
positions, for every shipped mission and domain, and the same expectations at a syntax error; a cache file that
does not load is built again."""

from __future__ import annotations

import pickle

import pytest
from helpers import EXAMPLES
from lark import Lark
from lark.exceptions import UnexpectedInput

from amarlc.front import tables
from amarlc.front.syntax import START_RULES
from amarlc.resources import data_file


def _options(name: str) -> dict:
    return dict(parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=False, cache=True,
                start=START_RULES.get(name, ["start"]))


def _both(name: str) -> tuple[Lark, Lark]:
    text = data_file("grammars", f"{name}.lark")
    tables.parser(text, **_options(name))  # the file written, if it was not there
    ours = tables.parser(text, **_options(name))
    assert isinstance(ours.parser.parser, tables._Loaded)  # from the file
    return Lark(text, **_options(name)), ours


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
