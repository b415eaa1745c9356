"""Command-line values converted without pydantic (amarlc/cli_values.py) are converted as typer's own adapter
converts them, and refused with its words: compared on every parameter of every command, over values written
in many ways; and `amarlc explain` imports no pydantic."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import typer.main
from helpers import EXAMPLES

from amarlc.cli import app

typer_coercion = pytest.importorskip("typer._coercion")  # the typer versions that coerce through pydantic
from amarlc import cli_values  # noqa: E402

VALUES = ["12", "007", " 12", "12 ", "1_000", "1.5", "1.0", "-3", "+3", "1e3", "inf", "nan", "0", "", "x",
          "compact", "thesis", "Compact", "sparse", "never", "NEVER", "auto", "iql", "values",
          str(EXAMPLES / "knuth-yao" / "mission.req"), "no/such/file.req", "-", "\u0661\u0662"]


def _commands():
    group = typer.main.get_command(app)
    yield group
    for name in sorted(group.commands):
        command = group.commands[name]
        yield command
        if hasattr(command, "commands"):
            yield from (command.commands[n] for n in sorted(command.commands))


def _outcome(runtime, value, param, ctx):
    try:
        got = runtime._coerce_value(value, param, ctx)
        return "value", type(got), repr(got)  # repr: nan is nan
    except Exception as exc:  # noqa: BLE001 - the refusal itself is compared
        return type(exc).__name__, str(exc)


def test_every_plain_parameter_converts_and_refuses_as_typer_does():
    compared = 0
    for command in _commands():
        ctx = command.make_context(command.name or "amarlc", [], resilient_parsing=True)
        for param in cli_values.plain(command.get_params(ctx)):
            runtime = getattr(param, "_runtime_param", None)
            if not isinstance(runtime, cli_values._Plain):
                continue
            typers = typer_coercion.build_runtime_param(param.type_descriptor)
            for value in [*VALUES, param.default]:
                if value is None:
                    continue
                assert _outcome(runtime, value, param, ctx) == _outcome(typers, value, param, ctx), \
                    (command.name, param.name, value)
                compared += 1
    assert compared > 500


@pytest.mark.parametrize("args", [["explain", "M", "--encoding", "Compact"], ["explain", "M", "--encoding", ""],
                                  ["--color", "sometimes", "explain", "M"], ["compile", "M", "--max-states", "abc"],
                                  ["compile", "M", "--max-states", "0"], ["compile", "M", "--storm-timeout", "x"],
                                  ["compile", "M", "--dd-memory", "1.5"], ["compile", "M", "--engine", "nope"],
                                  ["explain", "no/such.req"]])
def test_a_refused_value_gets_typers_message(args, cli, monkeypatch):
    args = [str(EXAMPLES / "knuth-yao" / "mission.req") if a == "M" else a for a in args]
    ours = cli(*args)
    monkeypatch.setattr(cli_values, "RuntimeParam", None)  # typer's own coercion, pydantic and all
    theirs = cli(*args)
    assert (ours.exit_code, ours.output) == (theirs.exit_code, theirs.output)
    assert ours.exit_code == 2


def test_explain_imports_no_pydantic():
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    done = subprocess.run([sys.executable, "-c", "import sys; from amarlc.cli import app; sys.argv = ['amarlc', "
                           f"'explain', {str(EXAMPLES / 'knuth-yao' / 'mission.req')!r}]\n"
                           "try:\n    app()\nexcept SystemExit:\n    pass\n"
                           "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pydantic', 'matplotlib', "
                           "'numba', 'networkx')))"],
                          capture_output=True, text=True, env=env)
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout + done.stderr
