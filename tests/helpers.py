"""Plain helpers shared by the tests (fixtures live in conftest.py): paths, small files, locations."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
CASES = Path(__file__).resolve().parent / "cases"


def compile_the_runners_loop() -> None:
    """Compile the runner's loop into numba's cache unless it is there (one episode of map A, strict masks)."""
    import tempfile

    from amarlc.marl import loop

    try:  # numba's index of what the cache holds for this loop.py (empty when loop.py changed since)
        if loop.run_episodes._cache._cache_file._load_index():
            return
    except Exception:  # noqa: BLE001 - another numba: compile (or load) it
        pass
    from amarlc.experiments import run
    from amarlc.marl.config import TrainConfig

    setup = run.set_up(EXAMPLES / "map-a" / "mission.req", EXAMPLES / "map-a" / "masks.json", "strict")
    with tempfile.TemporaryDirectory() as tmp:
        run.start(Path(tmp) / "run", setup, "iql", TrainConfig(episodes=1), [0], False)
        run.train(Path(tmp) / "run", [0])


def storm_value(tmp_path, model: str, constants: dict, formula: str) -> float:
    """Storm's value of a published formula on tmp_path/model in the initial state (amarlc's Storm backend only
    loads, builds and checks it: no English involved)."""
    from amarlc import storm

    mf = storm.load_model_file(tmp_path / model, constants)
    prop = storm.parse_property(mf.description, formula)
    return storm.check(storm.build(mf.description, [prop]), prop).value


def die_diagnostic(tmp_path, line: str):
    """The one diagnostic a requirement line gets in a mission over the Knuth-Yao die (line 2 of the file);
    the mission must be refused."""
    import pytest

    from amarlc.diagnostics import AmarlcError
    from amarlc.pipeline import CompileOptions, prepare

    (tmp_path / "die.prism").write_text((EXAMPLES / "knuth-yao" / "die.prism").read_text())
    (tmp_path / "m.req").write_text(f'mission "die" uses model "die.prism"\n{line}\n')
    with pytest.raises(AmarlcError) as err:
        prepare(tmp_path / "m.req", CompileOptions())
    (d,) = err.value.diagnostics
    return d


def location(files: dict, name: str, needle: str, offset: int = 0) -> str:
    """file:line:column of `needle` (+offset) in files[name]; offset -1: the end of the text."""
    text = files[name]
    if offset == -1:
        lines = text.rstrip("\n").split("\n")
        return f"{name}:{len(lines)}:{len(lines[-1]) + 1}"
    at = text.index(needle) + offset
    line = text.count("\n", 0, at) + 1
    col = at - (text.rfind("\n", 0, at) + 1) + 1
    return f"{name}:{line}:{col}"

SMALL_DOMAIN = """
    domain "small"
    locations a b c d
    zone hot: c
    cost battery
    agent type robot
    agent r0: robot at a
    agent r1: robot at a
    route a <-> b: battery 1
    route b <-> c: battery 2, risk 0.1
    route a <-> d: battery 3
    route d <-> c: battery 1, risk 0.05
    flags at b, c, d
"""

SMALL_MISSION = """
    mission "small" uses "small.domain"
    G1: Every location shall be visited at least once.
    G2: No location shall be visited more than 2 times.
    G3: When the mission is complete, no robot shall be in a hot zone.
    R1: PCTL R{"battery"}min=? [F "done"]
    R2: PCTL R{"risk"}min=? [F "done"]
"""
