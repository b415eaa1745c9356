"""Storm's parse of a property read into amarlc's formula tree (`amarlc.storm.formulas`), the search engine's reader
of a user's PCTL: what it reads means to Storm what the text meant (Storm's own printing of amarlc's printing of
the tree is Storm's printing of the text), on every requirement of every example mission and on generated texts;
on the forms the regex reader it replaced read, it gives that reader's tree; and goals carry the tree of the
formula they are checked with."""

from __future__ import annotations

import random
from fractions import Fraction

import pytest
import stormpy
from helpers import EXAMPLES
from pctl_reference import Unsupported as ReferenceUnsupported
from pctl_reference import read_property as reference

from amarlc import storm
from amarlc.diagnostics import UnsupportedError
from amarlc.ir.formula import Formula
from amarlc.ir.pctl import storm_text
from amarlc.options import CompileOptions
from amarlc.pipeline import prepare
from amarlc.search.formula import read_property
from amarlc.storm.formulas import NotRead, read_formula

MISSIONS = sorted(EXAMPLES.glob("*/*.req"))


def storm_printing(description, text: str) -> str:
    return str(storm.parse_property(description, text).get_raw_formula())


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_requirement_read_means_to_storm_what_its_formula_means(path):
    prepared = prepare(path, CompileOptions(pictures=False))
    description = prepared.description()
    read = 0
    for req in prepared.mission.requirements:
        if not req.checked or not req.formula:
            continue
        if req.kind in ("mission", "visits", "cap", "flags", "end"):  # goals: read, and the tree they carry
            assert read_formula(req.formula) == req.ir and storm_text(req.ir) == req.formula, req.id
        f = read_formula(req.formula, literal=True)
        if isinstance(f, NotRead):
            continue
        read += 1
        assert storm_printing(description, storm_text(f)) == storm_printing(description, req.formula), req.id
    if prepared.mission.domain is not None:
        assert read >= 1 + len(prepared.mission.goals)  # the mission requirement and every goal


LABELS = ('"a"', '"b"', '"done"', '"G1"', '"r0_at_p1"')


def _state(rnd: random.Random, depth: int) -> str:
    """A state formula over labels, true and false. (Storm reads a Boolean combination of constants alone, `!true`
    or `(true & false)`, as an expression, not as a formula: the walk leaves those to Storm, and they are not
    generated.)"""
    if depth <= 0 or rnd.random() < 0.35:
        return rnd.choice(LABELS + ("true", "false"))
    kind = rnd.choice(["not", "and", "or", "parens"])
    if kind == "parens":
        return f"({_state(rnd, depth - 1)})"
    if kind == "not":
        return "!" + _labelled(rnd, depth - 1, constant=False)
    op = " & " if kind == "and" else rnd.choice([" | ", "|"])
    return _labelled(rnd, depth - 1) + op + _labelled(rnd, depth - 1)


def _labelled(rnd: random.Random, depth: int, constant: bool = True) -> str:
    """An operand: parenthesised unless atomic, with a label in it (or, where `constant`, true or false alone)."""
    inner = _state(rnd, depth)
    if '"' not in inner and not (constant and inner in ("true", "false")):
        inner = rnd.choice(LABELS)
    return inner if inner.startswith(('"', "(")) and " " not in inner or inner in ("true", "false") else f"({inner})"


def _wrapped(rnd: random.Random, depth: int) -> str:
    return _labelled(rnd, depth)


def _path(rnd: random.Random) -> str:
    s = lambda: _wrapped(rnd, 2)  # noqa: E731
    return rnd.choice([lambda: f"F {s()}", lambda: f"F<={rnd.randint(0, 40)} {s()}", lambda: f"G {s()}",
                       lambda: f"{s()} U {s()}", lambda: f"{s()} U<={rnd.randint(1, 9)} {s()}"])()


def _bound(rnd: random.Random) -> str:
    if rnd.random() < 0.5:
        return "=?"
    return rnd.choice([">=", ">", "<=", "<"]) + rnd.choice(["0", "1", "0.5", "0.25", "0.9", "0.125", "0.333"])


def generated(rnd: random.Random) -> str:
    if rnd.random() < 0.25:
        head = 'R{"battery"}' + rnd.choice(["", "min", "max"])
        return f"{head}{_bound(rnd)} [F {_wrapped(rnd, 2)}]"
    return f"P{rnd.choice(['', 'min', 'max'])}{_bound(rnd)} [{_path(rnd)}]"


def test_generated_properties_read_as_storm_reads_them_and_as_the_old_reader_read_them():
    rnd = random.Random(22)
    for _ in range(300):
        text = generated(rnd)
        f = read_formula(text, literal=True)
        assert isinstance(f, Formula), (text, f)
        theirs = str(stormpy.parse_properties(text)[0].get_raw_formula())
        assert str(stormpy.parse_properties(storm_text(f))[0].get_raw_formula()) == theirs, text
        assert read_property(text) == reference(text), text


@pytest.mark.parametrize("text", [
    'T=? [F "a"]', 'LRA=? ["a"]', 'multi(Pmax=? [F "a"], Pmax=? [F "b"])', 'filter(min, P=? [F "a"], true)',
    'P=? [X "a"]', 'Pmax=? [F (P>0.5 [F "a"])]', 'P=? [F<5 "a"]', 'P=? [F>=3 "a"]', 'P=? [F[2,5] "a"]',
    'P=? [F{"battery"}<=5 "a"]', 'Rmin=? [F "a"]', 'R{"battery"}=? [C<=5]', '"named": P=? [F "a"]',
    'P=? [F x=1]', 'P=? [F "a" U "b"]', 'P=? [(F "a") || (F "b")]', 'P=? [!(F "a")]', '"a" & "b"',
])
def test_what_the_search_engine_does_not_answer_is_not_read(text):
    """(Neither did the regex reader read these.)"""
    with pytest.raises(UnsupportedError):
        read_property(text)
    try:  # nor did the regex reader read it (where Storm reads the text at all)
        reference(text)
    except (ReferenceUnsupported, ValueError):
        return
    pytest.fail(f"the old reader read {text!r}")


def test_a_bound_written_as_a_division_is_left_to_storm():
    """Storm reads `P<1/3` as the integer expression (1 / 3), not the number 1/3 the regex reader took it for: the
    search engine leaves it to Storm."""
    with pytest.raises(UnsupportedError, match="not a number"):
        read_property('P<1/3 [F "a"]')
    assert reference('P<1/3 [F "a"]').bound.value == Fraction(1, 3)
