"""A sweep file (SWEEP.toml): a grid of training runs, read and checked before any work.

Every mistake is reported at once, each located in the file (line and column): TOML syntax,
unknown keys (with the closest known one), values of the wrong kind, unknown algorithms or mask
modes, missing mission files, and hyperparameters that TrainConfig refuses.
"""

from __future__ import annotations

import itertools
import os
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from amarlc.diagnostics import AmarlcError, Collector, Diagnostic, Severity, Span, did_you_mean
from amarlc.marl.config import ConfigError, TrainConfig
from amarlc.marl.interface import ALGORITHMS, NO_MASKS
from amarlc.masks.modes import MaskMode

MODES = (*MaskMode, NO_MASKS)
KEYS = ("name", "out", "seeds", "algorithms", "modes", "missions", "hyperparameters")
MISSION_KEYS = ("file", "masks")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*\Z")
_CODE = "E0806"


@dataclass(frozen=True)
class MissionEntry:
    """One mission of the sweep: its file and, optionally, the mask file to use instead of compiling it."""

    name: str
    file: str  # relative to the working folder (the sweep file's own paths are relative to the sweep file)
    masks: str | None


@dataclass(frozen=True)
class RunSpec:
    """One run of the grid: a mission, an algorithm, a mask mode and the hyperparameters, with every seed."""

    name: str
    mission: str
    algorithm: str
    mode: str  # one of MODES
    config: TrainConfig
    seeds: tuple[int, ...]

    def document(self) -> dict:
        return {"name": self.name, "mission": self.mission, "algorithm": self.algorithm, "mode": self.mode,
                "config": self.config.to_dict(), "seeds": list(self.seeds)}


@dataclass(frozen=True)
class Sweep:
    file: str
    title: str
    out: Path
    missions: tuple[MissionEntry, ...]
    runs: tuple[RunSpec, ...]

    def mission(self, name: str) -> MissionEntry:
        return {m.name: m for m in self.missions}[name]


def run_name(mission: str, algorithm: str, mode: str, config: TrainConfig) -> str:
    """A run's folder name from its own content only (mission, algorithm, mode, every hyperparameter that
    is not the default), so adding values to a sweep never renames the runs already in its folder."""
    default = TrainConfig()
    extra = "".join(f"-{f.name}={getattr(config, f.name)!r}" for f in fields(TrainConfig)
                    if getattr(config, f.name) != getattr(default, f.name))
    return f"{mission}-{algorithm}-{'no-masks' if mode == NO_MASKS else mode}{extra}"


def read_sweep(path: str | Path, out: Path | None = None) -> Sweep:
    """The sweep of a file, or one AmarlcError with every mistake in it (`out` overrides the file's `out`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise AmarlcError.of(f"no such sweep file: '{path}'", "E0001") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AmarlcError.of(f"cannot read the sweep file '{path}': {exc}", "E0002") from None
    where = _Locator(str(path), text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise AmarlcError(where.toml_error(str(exc))) from None
    return _Reader(path, where, out).read(data)


class _Reader:
    def __init__(self, path: Path, where: "_Locator", out: Path | None):
        self.path = path
        self.where = where
        self.out = out
        self.c = Collector()

    def error(self, message: str, key: tuple[str, ...], needle: str | None = None, hint: str | None = None,
              code: str = _CODE) -> None:
        self.c.error(message, self.where.span(key, needle), hint, code=code)

    def unknown_keys(self, table: dict, known: tuple[str, ...], prefix: tuple[str, ...], what: str) -> None:
        for key in table:
            if key not in known:
                hint = did_you_mean(key, known) or f"known keys: {', '.join(known)}"
                self.error(f"unknown key '{key}' in {what}", prefix + (key,), hint=hint)

    def read(self, data: dict) -> Sweep:
        self.unknown_keys(data, KEYS, (), "a sweep file")
        title = self.string(data, "name") or self.path.stem
        out_text = self.string(data, "out")
        out = self.out or Path(out_text or Path("runs") / self.path.stem)
        seeds = self.seeds(data.get("seeds", 5))
        algorithms = self.choices(data, "algorithms", ALGORITHMS, ("iql",))
        modes = self.choices(data, "modes", MODES, (MaskMode.strict,))
        missions = self.missions(data.get("missions"))
        configs = self.hyperparameters(data.get("hyperparameters", {}))
        self.c.diagnostics.sort(key=lambda d: (d.span.line, d.span.column) if d.span else (0, 0))  # in file order
        self.c.raise_if_errors()
        runs, seen = [], {}
        for m, algo, mode, config in itertools.product(missions, algorithms, modes, configs):
            spec = RunSpec(run_name(m.name, algo, mode, config), m.name, algo, mode, config, seeds)
            if spec.name in seen:
                self.error(f"two runs would share the folder name '{spec.name}'", ("missions", m.name),
                           hint="rename one of the missions")
            seen[spec.name] = spec
            runs.append(spec)
        self.c.raise_if_errors()
        return Sweep(str(self.path), title, out, tuple(missions), tuple(runs))

    def string(self, data: dict, key: str) -> str | None:
        value = data.get(key)
        if value is not None and (not isinstance(value, str) or not value.strip()):
            self.error(f"'{key}' takes a non-empty string, not {_show(value)}", (key,))
            return None
        return value

    def seeds(self, value) -> tuple[int, ...]:
        if _is_int(value):
            if value >= 1:
                return tuple(range(value))
            self.error(f"'seeds' must be at least 1 (a count) or a list of seeds, not {value}", ("seeds",))
        elif isinstance(value, list) and value and all(_is_int(s) and s >= 0 for s in value):
            if len(set(value)) == len(value):
                return tuple(value)
            twice = next(s for s in value if value.count(s) > 1)
            self.error(f"seed {twice} is listed twice", ("seeds",), str(twice))
        else:
            self.error(f"'seeds' takes a count (seeds 0..K-1) or a non-empty list of seeds (integers >= 0), "
                       f"not {_show(value)}", ("seeds",))
        return (0,)

    def choices(self, data: dict, key: str, known: tuple[str, ...], default: tuple[str, ...]) -> tuple[str, ...]:
        value = data.get(key, list(default))
        values = [value] if isinstance(value, str) else value
        if not isinstance(values, list) or not values or not all(isinstance(v, str) for v in values):
            self.error(f"'{key}' takes a name or a non-empty list of names ({', '.join(known)}), not "
                       f"{_show(value)}", (key,))
            return default
        for v in values:
            if v not in known:
                hint = did_you_mean(v, known) or f"choose from {', '.join(known)}"
                self.error(f"unknown {key[:-1]} '{v}'", (key,), f'"{v}"', hint)
            elif values.count(v) > 1:
                self.error(f"'{v}' is listed twice in '{key}'", (key,), f'"{v}"')
                break
        return tuple(dict.fromkeys(v for v in values if v in known)) or default

    def missions(self, table) -> list[MissionEntry]:
        if not isinstance(table, dict) or not table:
            self.error("a sweep needs a [missions] table naming at least one mission file "
                       '(name = "path/mission.req")', ("missions",) if table is not None else ())
            return []
        base = self.path.parent
        out = []
        for name, value in table.items():
            key = ("missions", name)
            if not _NAME.match(name):
                self.error(f"mission name '{name}' cannot name a folder", key,
                           hint="use letters, digits, '-', '_' and '.'")
            if isinstance(value, str):
                value = {"file": value}
            if not isinstance(value, dict):
                self.error(f"mission '{name}' takes a file name or a table {{file = ..., masks = ...}}, not "
                           f"{_show(value)}", key)
                continue
            self.unknown_keys(value, MISSION_KEYS, key, f"mission '{name}'")
            paths = {}
            for k in MISSION_KEYS:
                v = value.get(k)
                if v is None:
                    continue
                if not isinstance(v, str) or not v:
                    self.error(f"'{k}' of mission '{name}' takes a path, not {_show(v)}", key + (k,))
                    continue
                p = os.path.normpath(base / v)
                if not Path(p).exists():
                    self.error(f"no such file: '{p}'", key + (k,), v,
                               hint="paths in a sweep file are relative to the sweep file's folder", code="E0001")
                paths[k] = p
            if "file" not in value:
                self.error(f"mission '{name}' has no 'file'", key)
            elif "file" in paths:
                out.append(MissionEntry(name, paths["file"], paths.get("masks")))
        return out

    def hyperparameters(self, table) -> list[TrainConfig]:
        if not isinstance(table, dict):
            self.error(f"'hyperparameters' takes a table (name = value, or name = [values] for an axis of the "
                       f"grid), not {_show(table)}", ("hyperparameters",))
            return [TrainConfig()]
        kinds = {f.name: f.type for f in fields(TrainConfig)}
        axes: dict[str, list] = {}
        for name, value in table.items():
            key = ("hyperparameters", name)
            if name not in kinds:
                self.error(f"no hyperparameter '{name}'", key,
                           hint=did_you_mean(name, kinds) or f"known: {', '.join(kinds)}", code="E0804")
                continue
            values = value if isinstance(value, list) else [value]
            whole = kinds[name] in (int, "int")
            if not values:
                self.error(f"'{name}' has an empty list of values", key, code="E0804")
                continue
            bad = [v for v in values if not (_is_int(v) if whole else _is_number(v))]
            if bad:
                self.error(f"{name} takes {'an integer' if whole else 'a number'}, not {_show(bad[0])}", key,
                           code="E0804")
                continue
            values = [v if whole else float(v) for v in values]
            if len(set(values)) < len(values):
                self.error(f"a value of {name} is listed twice", key, code="E0804")
                continue
            axes[name] = values
        configs, problems = [], {}
        for combo in itertools.product(*axes.values()):
            values = dict(zip(axes, combo))
            try:
                configs.append(TrainConfig(**values))
            except ConfigError as exc:
                message = exc.diagnostics[0].message
                if message not in problems:
                    problems[message] = next((n for n in axes if n in message), None)
        for message, name in problems.items():
            self.error(message, ("hyperparameters",) + ((name,) if name else ()), code="E0804")
        return configs or [TrainConfig()]


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _show(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an empty list" if not v else f"a list ({_show(v[0])}, ...)"
    return repr(v)


# --- where things are written --------------------------------------------------------------------------

_BARE = r"[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*'"
_DOTTED = rf"(?:{_BARE})(?:\s*\.\s*(?:{_BARE}))*"
_HEADER = re.compile(rf"\s*\[\[?\s*({_DOTTED})\s*\]\]?")
_KEY = re.compile(rf"\s*({_DOTTED})\s*=")
_PART = re.compile(_BARE)
_TOML_AT = re.compile(r"\s*\(at line (\d+), column (\d+)\)$")


def _parts(dotted: str) -> tuple[str, ...]:
    return tuple(p.strip("\"'") for p in _PART.findall(dotted))


class _Locator:
    """Where each table and key of a TOML text is written (tomllib keeps no positions). A light scan of
    headers, `key =` lines and inline tables: a key it cannot place is reported at its table."""

    def __init__(self, file: str, text: str):
        self.file = file
        self.text = text
        self.offsets: dict[tuple[str, ...], int] = {}
        table: tuple[str, ...] = ()
        at = 0
        for line in text.splitlines(keepends=True):
            header = _HEADER.match(line)
            if header:
                table = _parts(header.group(1))
                self.offsets.setdefault(table, at + header.start(1))
            else:
                key = _KEY.match(line)
                if key:
                    path = table + _parts(key.group(1))
                    self.offsets.setdefault(path, at + key.start(1))
                    rest = line[key.end():]
                    if rest.lstrip().startswith("{"):
                        base = at + key.end()
                        for inner in re.finditer(rf"[{{,]\s*({_BARE})\s*=", rest):
                            self.offsets.setdefault(path + _parts(inner.group(1)), base + inner.start(1))
            at += len(line)

    def _span(self, offset: int, length: int) -> Span:
        line = self.text.count("\n", 0, offset) + 1
        column = offset - (self.text.rfind("\n", 0, offset) + 1) + 1
        return Span(self.file, line, column, line, column + max(1, length))

    def span(self, key: tuple[str, ...], needle: str | None = None) -> Span:
        for n in range(len(key), 0, -1):
            if key[:n] in self.offsets:
                at = self.offsets[key[:n]]
                if needle:
                    found = self.text.find(needle, at, at + 4000)
                    if found >= 0:
                        return self._span(found, len(needle))
                return self._span(at, len(key[n - 1]))
        return Span(self.file, 1, 1)

    def toml_error(self, message: str) -> Diagnostic:
        m = _TOML_AT.search(message)
        if m:
            line, column = int(m.group(1)), int(m.group(2))
            if message.startswith(("Cannot overwrite", "Cannot declare")):  # tomllib points past the value
                text = self.text.split("\n")[line - 1]
                column = len(text) - len(text.lstrip()) + 1
            span = Span(self.file, line, column)
            message = message[:m.start()]
        else:
            lines = self.text.split("\n")
            span = Span(self.file, len(lines), len(lines[-1]) + 1)
            message = message.replace(" (at end of document)", " at the end of the file")
        return Diagnostic(f"not valid TOML: {message[0].lower()}{message[1:]}", span, Severity.ERROR,
                          "see docs/runner.md (Sweeps) for the sweep file's format", "E0101")
