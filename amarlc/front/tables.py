"""The grammars' LALR parsers, kept between runs as Python objects. Lark's own cache (`cache=True`) keeps a
built parser serialised, and rebuilding the mission grammar's 1,300 rules and 2,800 states from it took about
0.15 s of every `amarlc explain`; this cache pickles the same objects once rebuilt (the rules, the terminals and
the parse table), and Lark makes its lexer and tree builders from them as it does from its own cache. The parser
is Lark's either way: the first run builds it, and a file that does not load is built again. Lark's own cache is
never used: it unpickles a file at a name anyone can predict in the shared temp folder without asking who wrote
it, and a pickle runs code as it loads (this cache's files are loaded only when this user wrote them, `_own`)."""

from __future__ import annotations

import atexit
import gc
import getpass
import hashlib
import io
import os
import pickle
import re
import sys
import tempfile
from pathlib import Path

import lark
from lark import Lark
from lark.grammar import Rule
from lark.lexer import BasicLexer, ContextualLexer, TerminalDef
from lark.parsers import lalr_analysis
from lark.parsers.lalr_analysis import IntParseTable
from lark.parsers.lalr_parser import LALR_Parser, _Parser
from lark.utils import SerializeMemoizer

try:
    import _sre
except ImportError:  # pragma: no cover - another Python: every pattern compiled by re
    _sre = None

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


class _Regexes:
    """The `re` of Lark's lexers, which compile a scanner (one large alternation) for each parser state a file
    reaches: 80 of them for search-rescue, a third of reading it. The compiled form of each pattern (the code
    Python's own compiler makes for it) is kept in a file between runs and handed to `_sre`, as `re.compile` hands
    it; a pattern not yet kept is compiled by `re.compile` itself, which raises what it raises. The file is keyed
    by the exact Python build (`_sre.MAGIC`, the version)."""

    def __init__(self) -> None:
        self._path = _temp(f"regex-{sys.version}-{getattr(_sre, 'MAGIC', '')}", "regex")
        self._known: dict = {}
        self._new = False
        try:
            with _own(self._path) as f:
                self._known = pickle.load(f)
        except Exception:  # noqa: BLE001 - none kept yet, or a file that does not load: compiled again
            self._known = {}

    def compile(self, pattern, flags=0):
        key = (pattern, int(flags))
        kept = self._known.get(key)
        if kept is not None:
            try:
                return _sre.compile(pattern, *kept)
            except Exception:  # noqa: BLE001 - compiled again below
                pass
        compiled = re.compile(pattern, flags)
        try:
            self._known[key] = _compiled_form(pattern, int(flags))
            if not self._new:
                self._new = True
                atexit.register(self.save)
        except Exception:  # noqa: BLE001 - not kept: compiled again next time
            pass
        return compiled

    def match(self, pattern, string, flags=0):
        return self.compile(pattern, flags).match(string)

    def __getattr__(self, name):  # re.error and the rest: Python's
        return getattr(re, name)

    def save(self) -> None:
        _write(self._path, pickle.dumps(self._known, protocol=pickle.HIGHEST_PROTOCOL))


def _compiled_form(pattern, flags: int) -> tuple:
    """What `re._compiler.compile` gives `_sre.compile` after the pattern (Python 3.11 to 3.13)."""
    from re import _compiler, _parser

    p = _parser.parse(pattern, flags)
    code = [int(c) for c in _compiler._code(p, flags)]  # its opcodes are named ints, which do not pickle
    groupindex = p.state.groupdict
    indexgroup = [None] * p.state.groups
    for k, i in groupindex.items():
        indexgroup[i] = k
    return flags | p.state.flags, code, p.state.groups - 1, groupindex, tuple(indexgroup)


_REGEXES: _Regexes | None = None


def _regexes() -> _Regexes:
    global _REGEXES
    if _REGEXES is None:
        _REGEXES = _Regexes()
    return _REGEXES


class _Lexer(BasicLexer):
    def __init__(self, conf, comparator=None) -> None:
        super().__init__(conf, comparator)
        self.re = _regexes()


class _States(ContextualLexer):
    """Lark's contextual lexer, its scanners compiled through `_Regexes` (Lark's plugin for its lexer class)."""

    BasicLexer = _Lexer

    def __init__(self, conf, states, always_accept=()) -> None:
        super().__init__(conf, states, always_accept)
        self.root_lexer.re = _regexes()


def _action(name: str):
    """Lark's Shift or Reduce: the parser tells them apart by identity, so they are pickled by name."""
    return getattr(lalr_analysis, name)


class _Pickler(pickle.Pickler):
    def reducer_override(self, obj):
        if isinstance(obj, lalr_analysis.Action):
            return _action, (obj.name,)
        return NotImplemented


def _path(text: str, options: dict) -> Path:
    return _temp("\0".join([FORMAT, text, repr(sorted(options.items())), lark.__version__, sys.version]), "lark")


def _temp(key: str, kind: str) -> Path:
    """A file of this cache in the temp folder, as Lark keeps its own: by user and by a digest of what it holds."""
    try:
        user = getpass.getuser()
    except Exception:  # noqa: BLE001 - as Lark's cache: any failure means no user name
        user = "unknown"
    return Path(tempfile.gettempdir()) / f".amarlc_{kind}_{user}_{hashlib.sha256(key.encode()).hexdigest()}.pickle"


def _symbol_key(sym) -> tuple:
    return type(sym), sym.name, getattr(sym, "filter_out", None)


_LEXER = {"ContextualLexer": _States} if _sre is not None else {}

# the options Lark takes again when it loads a parser (the others are in the file)
_LOAD_OPTIONS = ("propagate_positions",)


def parser(text: str, **options) -> Lark:
    """Lark(text, **options), its tables from this cache when they are there, built the first time (without Lark's
    own cache, even when the options ask for it: see the module's docstring)."""
    options = {k: v for k, v in options.items() if k != "cache"}
    path = _path(text, options)
    again = {k: options[k] for k in _LOAD_OPTIONS if k in options}
    collecting = gc.isenabled()
    gc.disable()  # tens of thousands of new objects: the collector would walk every live one many times over
    try:
        with _own(path) as f:
            data, memo = pickle.load(f)
        loaded = Lark._load_from_dict(data, memo, _plugins={"LALR_Parser": _Loaded, **_LEXER}, **again)
        loaded.source_grammar = text
        return loaded
    except Exception:  # noqa: BLE001 - no file, or one that does not load: built again
        pass
    finally:
        if collecting:
            gc.enable()
    built = Lark(text, **options, _plugins=dict(_LEXER))  # (plugins are not part of Lark's cache key)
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
    _write(path, out.getvalue())


def _own(path: Path):
    """The file opened for reading, if this user wrote it and no one else may (a pickle runs code as it loads)."""
    f = open(path, "rb")
    st = os.fstat(f.fileno())
    if st.st_uid != os.geteuid() or st.st_mode & 0o022:
        f.close()
        raise PermissionError(f"{path} is not this user's own")
    return f


def _write(path: Path, data: bytes) -> None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)  # whole or not at all: another run may be reading it
    except OSError:
        pass
