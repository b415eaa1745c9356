"""A user's PCTL on a domain as ir.formula, for the subset the search engine answers.

Every requirement amarlc translates carries its formula tree (goals included); a user's PCTL is Storm's language,
so Storm parses it and `storm.formulas` reads Storm's tree into ours: P and R operators over F, F<=k, G and U, on
state formulas over quoted labels. Anything else is UnsupportedError, with why.
"""

from __future__ import annotations

from amarlc.diagnostics import UnsupportedError
from amarlc.ir.formula import Formula
from amarlc.storm.formulas import NotRead, read_formula


def read_property(text: str) -> Formula:
    """A property of the engine's subset as a formula; UnsupportedError otherwise."""
    found = read_formula(text)
    if isinstance(found, NotRead):
        raise UnsupportedError(found.why)
    return found


__all__ = ["read_property"]
