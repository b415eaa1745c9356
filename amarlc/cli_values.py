"""Command-line values turned into Python values without pydantic for the plain cases. typer (0.2x) coerces every
option through a pydantic TypeAdapter, and importing pydantic and building the adapters was a fifth of
`amarlc explain` (0.1 s). The values amarlc's options take are mostly plain (a path, a name from a list, a whole
number, a default), and for those typer's adapter only wraps typer's own functions (`coerce_cli_path`,
`coerce_cli_choice`) or Python's `int` and `float`: this module calls them directly. Any other value (a number
written otherwise, a bounded number, a choice that is not one, a type not listed) goes to typer's own adapter, so
what is accepted, and every message about what is not, stays typer's.

Installed by `plain(params)` on the parameters a command parses its arguments with (console.py); with a typer whose internals differ (one
that does not use pydantic), it does nothing."""

from __future__ import annotations

import re
from enum import Enum
from pathlib import Path

try:  # typer's internals of the versions that coerce through pydantic
    from typer._coercion import RuntimeParam, build_runtime_param
    from typer._param_types import coerce_cli_choice, coerce_cli_path
    from typer.core import _TyperParameter
except ImportError:  # pragma: no cover - another typer: its own coercion, unchanged
    RuntimeParam = None

_WHOLE = re.compile(r"[0-9]{1,18}")
_DECIMAL = re.compile(r"[0-9]{1,15}(\.[0-9]{1,15})?")


def plain(params: list) -> list:
    """Give each of a command's parameters whose type is plain a coercion without pydantic."""
    if RuntimeParam is None:
        return params
    for p in params:
        if isinstance(p, _TyperParameter) and getattr(p, "_runtime_param", False) is None:
            descriptor = p.type_descriptor
            if _kind(descriptor) is not None:
                p._runtime_param = _Plain(annotation=descriptor.annotation, parameter_info=descriptor.parameter_info)
    return params


def _kind(descriptor) -> str | None:
    info = descriptor.parameter_info
    if descriptor.file_annotation is not None or info.parser is not None or descriptor.validation_annotation \
            is not descriptor.annotation and not _optional_of(descriptor.validation_annotation, descriptor.annotation):
        return None
    t = descriptor.annotation
    if not isinstance(t, type):
        return None
    if issubclass(t, Enum):
        return "choice"
    if issubclass(t, Path) and info.path_type is None:
        return "path"
    if t in (int, float):  # a bounded number: only its default (None) here, a value is typer's adapter's
        return t.__name__ if info.min is None and info.max is None and not info.clamp else "bounded"
    if t is bool:  # typer converts a flag itself; a value that is not True or False is the adapter's
        return "bool"
    if t is str and not (info.allow_dash or info.resolve_path or info.path_type is not None):
        return "str"
    return None


def _optional_of(annotation, base) -> bool:
    """`Optional[base]` (typer validates None before any coercion)."""
    args = getattr(annotation, "__args__", None)
    return bool(args) and set(args) == {base, type(None)}


if RuntimeParam is not None:

    class _Plain(RuntimeParam):
        """A plain value converted as typer's adapter converts it; anything else left to the adapter."""

        def _coerce_value(self, value, param, ctx):
            t = self.annotation
            if issubclass(t, Enum):
                if isinstance(value, t) or isinstance(value, str):
                    try:
                        return coerce_cli_choice(value, choices=tuple(t),
                                                 case_sensitive=self.parameter_info.case_sensitive, ctx=ctx)
                    except ValueError:
                        pass  # typer's adapter says why
            elif issubclass(t, Path):
                if isinstance(value, (str, t)):
                    return coerce_cli_path(t(value), self.parameter_info, path_type=t, param=param, ctx=ctx)
            elif t is bool or _kind(param.type_descriptor) == "bounded":
                pass
            elif t is int:
                if type(value) is int:
                    return value
                if isinstance(value, str) and _WHOLE.fullmatch(value):
                    return int(value)
            elif t is float:
                if type(value) is float:
                    return value
                if isinstance(value, str) and _DECIMAL.fullmatch(value):
                    return float(value)
            elif t is str and type(value) is str:
                return value
            return build_runtime_param(param.type_descriptor)._coerce_value(value, param, ctx)
