"""The grammars' LALR parsers, kept between runs as Python objects. Lark's own cache (`cache=True`) keeps a
built parser serialised, and rebuilding the mission grammar's 1,300 rules and 2,800 states from it took about
0.15 s of every `amarlc explain`; this cache pickles the same objects once rebuilt (the rules, the terminals and
the parse table), and Lark makes its lexer and tree builders from them as it does from its own cache. The parser
is Lark's either way: the first run builds it with Lark's cache, and a file that does not load is built again."""

from __future__ import annotations

import getpass
import hashlib
import io
import os
import pickle
import sys
import tempfile
from pathlib import Path

import lark
from lark import Lark
from lark.grammar import Rule
from lark.lexer import TerminalDef
from lark.parsers import lalr_analysis
from lark.parsers.lalr_analysis import IntParseTable
from lark.parsers.lalr_parser import LALR_Parser, _Parser
from lark.utils import SerializeMemoizer

FORMAT = "amarlc-lark-tables/1"  # changed when what the file holds changes


class _Loaded(LALR_Parser):
    """Lark's LALR parser over a parse table that is already built (Lark's plugin for its parser class)."""

    @classmethod
    def deserialize(cls, data, memo, callbacks, debug=False):
        if not isinstance(data, IntParseTable):
            return LALR_Parser.deserialize(data, memo, callbacks, debug)
        inst = cls.__new__(cls)
        inst._parse_table = data
        inst.parser = _Parser(data, callbacks, debug)
        return inst


def _action(name: str):
    """Lark's Shift or Reduce: the parser tells them apart by identity, so they are pickled by name."""
    return getattr(lalr_analysis, name)


class _Pickler(pickle.Pickler):
    def reducer_override(self, obj):
        if isinstance(obj, lalr_analysis.Action):
            return _action, (obj.name,)
        return NotImplemented


def _path(text: str, options: dict) -> Path:
    key = hashlib.sha256("\0".join([FORMAT, text, repr(sorted(options.items())), lark.__version__,
                                     sys.version]).encode()).hexdigest()
    try:
        user = getpass.getuser()
    except Exception:  # noqa: BLE001 - as Lark's cache: any failure means no user name
        user = "unknown"
    return Path(tempfile.gettempdir()) / f".amarlc_lark_{user}_{key}.pickle"


def _symbol_key(sym) -> tuple:
    return type(sym), sym.name, getattr(sym, "filter_out", None)


# the options Lark takes again when it loads a parser (the others are in the file)
_LOAD_OPTIONS = ("propagate_positions",)


def parser(text: str, **options) -> Lark:
    """Lark(text, **options), its tables from this cache when they are there (Lark's own cache, `cache=True` among
    the options, builds them the first time)."""
    path = _path(text, options)
    again = {k: options[k] for k in _LOAD_OPTIONS if k in options}
    try:
        with open(path, "rb") as f:
            data, memo = pickle.load(f)
        loaded = Lark._load_from_dict(data, memo, _plugins={"LALR_Parser": _Loaded}, **again)
        loaded.source_grammar = text
        return loaded
    except Exception:  # noqa: BLE001 - no file, or one that does not load: built (or read from Lark's cache)
        pass
    built = Lark(text, **options)
    _store(built, path)
    return built


def _store(built: Lark, path: Path) -> None:
    data, serialised = built.memo_serialize([TerminalDef, Rule])
    memo = SerializeMemoizer.deserialize(serialised, {"Rule": Rule, "TerminalDef": TerminalDef}, {})
    table = IntParseTable.deserialize(data["parser"]["parser"], memo)
    # one object for each symbol and each action (Lark makes one per use): the file is 40 % smaller and loads in
    # a third of the time; a symbol is its class, name and filtering, a reduction is by its rule itself
    shared: dict = {}

    def one(key, obj):
        return shared.setdefault(key, obj)

    for rule in memo.values():
        if isinstance(rule, Rule):
            rule.origin = one(_symbol_key(rule.origin), rule.origin)
            rule.expansion = [one(_symbol_key(sym), sym) for sym in rule.expansion]
    table.states = {state: {token: one((action[0].name, action[1] if action[0] is lalr_analysis.Shift
                                        else id(action[1])), action) for token, action in actions.items()}
                    for state, actions in table.states.items()}
    data["parser"]["parser"] = table
    out = io.BytesIO()
    _Pickler(out, protocol=pickle.HIGHEST_PROTOCOL).dump((data, memo))
    try:
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            f.write(out.getvalue())
        os.replace(tmp, path)  # whole or not at all: another run may be reading it
    except OSError:
        pass
