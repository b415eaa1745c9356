"""Fixtures: run the CLI in-process, write small files, compile an example once per run; the runner's loop
compiled before pytest-xdist's workers start; plain helpers are in helpers.py."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from helpers import EXAMPLES
from typer.testing import CliRunner

from amarlc.cli import app

_COMPILED: dict = {}


def pytest_sessionstart(session):
    """A run of the whole folder with pytest-xdist's workers (pyproject's addopts): the controller first compiles
    the runner's loop where numba's cache lacks it (a clean clone, or loop.py changed), so that the workers and the
    CLI runs the tests start load it from the cache instead of each compiling it at the same time."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "tx", None):
        return  # a worker, or no workers: the first test that trains compiles it
    given = {(config.invocation_params.dir / a.split("::")[0]).resolve() for a in config.args}
    if given != {Path(__file__).resolve().parent}:
        return  # some files or tests: the first one that trains compiles it, if any does
    from helpers import compile_the_runners_loop

    compile_the_runners_loop()


def pytest_collection_modifyitems(config, items):
    """A test that needs a compiled example (its front, policies and masks: minutes for map C) is slow,
    whether it asks for `compiled_example` itself or through another fixture."""
    for item in items:
        if "compiled_example" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def compiled_example():
    """compiled_example("map-c/mission.req"): the example verified and synthesised once per test run
    (without Storm's curve check, which test_synthesis covers)."""
    from amarlc.pipeline import CompileOptions, prepare, verify

    def get(rel: str):
        if rel not in _COMPILED:
            _COMPILED[rel] = verify(prepare(EXAMPLES / rel, CompileOptions(storm_check=False, pictures=False)))
        return _COMPILED[rel]

    return get


@pytest.fixture
def cli():
    runner = CliRunner()

    def run(*args: str):
        return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)

    return run


@pytest.fixture
def write(tmp_path):
    """write(name, text) -> path of a dedented file in a temporary folder."""

    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
        return path

    return _write


@pytest.fixture
def mission(write):
    """mission(domain, body) -> path of a mission file "m.req" over the domain text "d.domain"."""

    def make(domain: str, body: str):
        write("d.domain", domain)
        return write("m.req", 'mission "t" uses "d.domain"\n' + body)

    return make
