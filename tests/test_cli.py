"""The command line's contracts: where it writes, its defaults, its exit codes."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
from helpers import EXAMPLES


def _not_ours(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("my notes\n")
    return folder


def test_a_refused_destination_is_refused_before_any_work(tmp_path):
    """compile_to checks -o before parsing or building anything: no progress message is emitted."""
    from amarlc.diagnostics import AmarlcError
    from amarlc.pipeline import CompileOptions, compile_to

    folder = _not_ours(tmp_path)
    said: list[str] = []
    with pytest.raises(AmarlcError, match="was not written by amarlc"):
        compile_to(EXAMPLES / "map-c" / "mission.req", folder, CompileOptions(), said.append)
    assert said == []
    assert (folder / "notes.txt").read_text() == "my notes\n"


@pytest.mark.parametrize("command", [["compile"], ["masks"], ["train", "--episodes", "1", "--seeds", "1"]])
def test_every_writing_command_checks_its_destination_first(command, cli, tmp_path, write):
    """A mission with a mistake and a refused -o: the destination is what is reported (it is checked first)."""
    folder = _not_ours(tmp_path)
    mission = write("m.req", 'mission "x" uses "nowhere.domain"\nG1: Every location shall be visited.\n')
    result = cli(command[0], mission, *command[1:], "-o", folder)
    assert result.exit_code == 2
    assert "was not written by amarlc" in result.output
    assert "nowhere.domain" not in result.output
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("mission, out", [
    ("examples/map-a/mission.req", "out/map-a"), ("m.req", "out/m"), ("/mission.req", "out/mission"),
    ("..req", "out/mission"),
    # a bare "mission.req" is named after the folder it is in, however it is typed
    # (test_cli_conventions.test_the_default_output_folder_does_not_depend_on_how_the_path_is_typed)
])
def test_the_default_output_folder_is_one_folder_inside_out(mission, out):
    """Never out/ itself (a mission named '..req' once made it `out/.`, every example's output at once)."""
    from amarlc.cli import default_out

    assert default_out(Path(mission)) == Path(out)


def test_the_dd_memory_default_is_one_constant():
    from amarlc import cli, storm
    from amarlc import pipeline as compiler
    from amarlc.options import DD_MEMORY_MB

    assert compiler.CompileOptions().dd_memory_mb == DD_MEMORY_MB
    assert inspect.signature(storm.build).parameters["dd_memory_mb"].default == DD_MEMORY_MB
    assert inspect.signature(storm.environment).parameters["dd_memory_mb"].default == DD_MEMORY_MB
    assert cli.DdMemoryOpt.default == DD_MEMORY_MB
    docs = (EXAMPLES.parent / "docs" / "encoding.md").read_text()
    assert f"default\n{DD_MEMORY_MB}" in docs or f"default {DD_MEMORY_MB}" in docs


def test_pareto_without_an_objective_is_a_coded_error_before_any_build(cli, write):
    write("d.domain", """
        locations a b
        agent r0 at a
        route a -> b
    """)
    mission = write("m.req", 'mission "t" uses "d.domain"\nG1: b shall be visited.\n')
    result = cli("pareto", mission)
    assert result.exit_code == 2
    assert "error[E0005]: the mission states no trade-off and no objective to minimise or maximise" in result.output
    assert "model:" not in result.output


@pytest.mark.slow
def test_masks_of_a_mission_without_a_trade_off_say_why(cli, write, tmp_path):
    write("d.domain", """
        locations a b
        agent r0 at a
        route a -> b
    """)
    mission = write("m.req", 'mission "t" uses "d.domain"\nG1: b shall be visited.\n')
    result = cli("masks", mission, "-o", tmp_path / "out")
    assert result.exit_code == 1
    assert "no masks: the mission states no trade-off and no objective" in result.output


def test_every_package_folder_ships_in_the_wheel():
    """pyproject.toml lists packages explicitly (grammars/ and templates/ are mapped into the package):
    a new subpackage missing from the list would be left out of a plain `pip install .`."""
    import tomllib

    from helpers import ROOT

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "amarlc").rglob("__init__.py")}
    assert found - listed == set()
