"""The command line as users of typer/rich tools expect: --version, -h, completion, global -q/-v/--progress,
colour for verdicts only on a terminal (or when asked) and never with NO_COLOR, Unix-style help, plurals."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from helpers import EXAMPLES
from typer.testing import CliRunner

from amarlc import __version__
from amarlc.cli import app
from amarlc.console import SETTINGS, Colour

KNUTH_YAO = str(EXAMPLES / "knuth-yao" / "mission.req")
ANSI = "\x1b["


@pytest.fixture(autouse=True)
def fresh_settings():
    yield
    SETTINGS.quiet = SETTINGS.verbose = SETTINGS.progress = False
    SETTINGS.colour = Colour.auto


def run(*args, env=None):
    return CliRunner().invoke(app, list(args), env=env, prog_name="amarlc")


def test_version_and_short_help():
    result = run("--version")
    assert result.exit_code == 0 and result.stdout.startswith(f"amarlc {__version__} (Storm ")
    for args in (["-h"], ["compile", "-h"], ["train", "-h"]):
        assert run(*args).exit_code == 0
    assert "--install-completion" in run("--help").stdout


@pytest.mark.parametrize("command", ["compile", "check", "explain", "masks", "pareto", "train", "fmt", "lsp"])
def test_help_reads_like_a_unix_tool(command):
    text = run(command, "--help", env={"COLUMNS": "200"}).stdout
    assert "<bool>" not in text
    assert not re.search(r"\{[a-z_]+\}", text.split("\n\n")[0] + text[:400]), text[:400]
    usage = next(line for line in text.splitlines() if "Usage:" in line)
    assert usage.strip().startswith(f"Usage: amarlc {command} [OPTIONS]")
    assert not re.search(r"\{[a-z_]+\}", usage)


def test_progress_when_piped_only_when_asked_and_never_when_quiet():
    plain = run("check", KNUTH_YAO)
    assert plain.exit_code == 0 and "amarlc: checking" not in plain.stderr
    asked = run("--progress", "check", KNUTH_YAO)
    assert asked.exit_code == 0 and "amarlc: checking K1" in asked.stderr
    verbose = run("-v", "check", KNUTH_YAO)
    assert "amarlc: checking K1" in verbose.stderr
    quiet = run("-q", "--progress", "check", KNUTH_YAO)
    assert quiet.exit_code == 0 and "amarlc:" not in quiet.stderr
    strip = lambda text: re.sub(r"built in [0-9.]+ s", "", text)  # noqa: E731
    assert strip(quiet.stdout) == strip(plain.stdout)  # quiet silences stderr's chatter, not the result


def test_colour_only_on_request_or_a_terminal_and_never_with_no_color(tmp_path):
    (tmp_path / "m.prism").write_text("dtmc\nmodule m s:[0..1] init 0; [] s=0 -> 0.5:(s'=1) + 0.5:(s'=0);"
                                      " [] s=1 -> true; endmodule\nlabel \"one\" = s=1;\n")
    (tmp_path / "m.req").write_text('mission "c" uses model "m.prism"\n'
                                    'P1: The probability that "one" eventually holds shall be at least 0.5.\n'
                                    'P2: The probability that "one" holds within 1 steps shall be at least 0.9.\n'
                                    'Q1: What is the probability that "one" eventually holds?\n')
    mission = str(tmp_path / "m.req")
    piped = run("check", mission)
    assert piped.exit_code == 1 and "FAILS" in piped.stdout and ANSI not in piped.stdout
    always = run("--color", "always", "check", mission)
    assert f"{ANSI}31m" in always.stdout or f"{ANSI}1m{ANSI}31m" in always.stdout or "\x1b[31" in always.stdout
    assert re.search(r"\x1b\[[0-9;]*m(FAILS)", always.stdout)
    assert re.search(r"\x1b\[[0-9;]*mholds", always.stdout)
    assert ANSI not in run("check", mission, env={"NO_COLOR": "1"}).stdout
    assert ANSI not in run("--color", "never", "check", mission).stdout
    # the summary's plurals
    assert "1 holds, 1 fails, 1 query" in piped.stdout


@pytest.mark.slow
def test_train_never_replaces_a_finished_run_without_force(tmp_path, cli):
    mission = EXAMPLES / "map-b" / "mission.req"
    folder = tmp_path / "run"
    first = cli("train", mission, "--no-masks", "--seeds", "1", "--episodes", "5", "-o", folder)
    assert first.exit_code == 0, first.output
    metrics = (folder / "metrics.csv").read_bytes()
    again = cli("train", mission, "--no-masks", "--seeds", "1", "--episodes", "5", "-o", folder)
    assert again.exit_code == 2 and "finished run" in again.output and "--force" in again.output
    assert (folder / "metrics.csv").read_bytes() == metrics
    forced = cli("train", mission, "--no-masks", "--seeds", "1", "--episodes", "7", "-o", folder, "--force")
    assert forced.exit_code == 0, forced.output
    assert (folder / "metrics.csv").read_bytes() != metrics


def test_the_default_output_folder_does_not_depend_on_how_the_path_is_typed(monkeypatch):
    from amarlc.cli import default_out

    folder = EXAMPLES / "search-rescue"
    monkeypatch.chdir(folder)
    typed = [Path("mission.req"), Path("./mission.req"), Path("../search-rescue/mission.req"), folder / "mission.req"]
    assert {default_out(p) for p in typed} == {Path("out") / "search-rescue"}


def test_compile_help_names_every_file_compile_writes(compiled_example):
    import dataclasses
    import re as _re

    from amarlc.pipeline import output_files

    synthesised = compiled_example("search-rescue/mission.req")
    options = dataclasses.replace(synthesised.prepared.options, pictures=True)
    prepared = dataclasses.replace(synthesised.prepared, options=options)
    checked = dataclasses.replace(synthesised.checked, prepared=prepared)
    files = output_files(dataclasses.replace(synthesised, checked=checked))
    text = " ".join(run("compile", "--help", env={"COLUMNS": "300"}).stdout.split())
    for name in files:
        shown = _re.sub(r"policies/.*\.json", "policies/<id>.json", name)
        stem, _, ext = shown.rpartition(".")
        assert shown in text or f"{stem}.json/png/svg" in text or f"{stem}.png/svg" in text \
            or (ext == "npz" and "masks.npz" in text), (name, text[:600])
