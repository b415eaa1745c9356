"""How the command line talks to a person: help in the conventions of Unix tools, the global
`-q/-v/--progress/--color` settings, and colour for verdicts. Kept apart from `cli.py` so that the
commands only say what they do, and so that the language server never inherits terminal habits."""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass
from enum import Enum
from typing import TextIO

import typer
from typer.core import TyperCommand, TyperGroup


class Colour(str, Enum):
    auto = "auto"
    always = "always"
    never = "never"


@dataclass
class Settings:
    """The global options (`amarlc -q compile ...`), set once by the app's callback."""

    quiet: bool = False  # no progress and no notes on stderr (errors and warnings still)
    verbose: bool = False  # progress and notes on stderr, also when it is not a terminal
    progress: bool = False  # progress on stderr, also when it is not a terminal
    colour: Colour = Colour.auto

    def shows_progress(self, stream: TextIO) -> bool:
        if self.quiet:
            return False
        return self.progress or self.verbose or _isatty(stream)

    def shows_notes(self) -> bool:
        return not self.quiet


SETTINGS = Settings()


def _isatty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def colour_enabled(stream: TextIO | None = None) -> bool:
    """`--color always|never` decide; `auto` colours a terminal unless NO_COLOR is set (no-color.org)."""
    if SETTINGS.colour == Colour.always:
        return True
    if SETTINGS.colour == Colour.never or os.environ.get("NO_COLOR"):
        return False
    return _isatty(stream if stream is not None else sys.stdout)


_BAD = re.compile(r"\b(FAILS|DO NOT DEPLOY|ERROR)\b")
_GOOD_VERDICT = re.compile(r"^(\S+ +)(holds|deploy)(?= )", re.MULTILINE)


def colour_verdicts(text: str) -> str:
    """Verdicts in colour: failures red and bold, "holds" green (only in the verdict column, so a
    requirement's own words are never coloured)."""
    text = _BAD.sub(lambda m: typer.style(m.group(0), fg="red", bold=True), text)
    return _GOOD_VERDICT.sub(lambda m: m.group(1) + typer.style(m.group(2), fg="green"), text)


class _UnixHelp:
    """Help that reads like a Unix tool's: `MISSION` rather than `{mission}` in the usage line, and no
    `<bool>` after a flag."""

    def get_params(self, ctx) -> list:
        params = super().get_params(ctx)
        for p in params:  # typer may carry its own copy of click: test by kind, not by class
            if p.param_type_name == "option" and getattr(p, "is_flag", False):
                p.metavar = ""
            elif p.param_type_name == "argument" and p.metavar is None:
                p.metavar = (p.name or "").upper()
        return params

    def _usage_pieces(self, ctx) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for p in self.get_params(ctx):
            if p.param_type_name == "argument":
                name = (p.metavar or p.name or "").upper() + ("..." if p.nargs != 1 else "")
                pieces.append(name if p.required else f"[{name}]")
            else:
                pieces.extend(p.get_usage_pieces(ctx))
        return pieces


class _PlainValues:
    """Plain values converted without pydantic (cli_values.py): it is imported only for the others."""

    def get_params(self, ctx) -> list:
        from amarlc.cli_values import plain

        return plain(super().get_params(ctx))  # the list parse_args processes (its help option made for it)


class AmarlcCommand(_UnixHelp, _PlainValues, TyperCommand):
    def collect_usage_pieces(self, ctx) -> list[str]:
        return self._usage_pieces(ctx)


class AmarlcGroup(_UnixHelp, _PlainValues, TyperGroup):
    pass
