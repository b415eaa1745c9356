"""The conformance suite (amarlc.masks.conformance, amarlc.marl.conformance) over every example's masks,
in every mode, with the runner's world of each mode; and that it catches tables and worlds that break
what learners rely on."""

from __future__ import annotations

import copy
import dataclasses
import io

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.experiments import run
from amarlc.experiments.masks import table_bounds
from amarlc.front.mission import load_mission
from amarlc.marl.conformance import check, check_world
from amarlc.marl.world import build_world
from amarlc.masks import MaskTable, load
from amarlc.masks.conformance import check_episode, check_table, modes_of
from amarlc.masks.modes import MaskMode
from amarlc.synthesis.masks import mask_files

COMMITTED = {"map-a/masks.json": "map-a/mission.req", "learners/masks.json": "search-rescue/mission.req"}
SYNTHESISED = ["search-rescue/mission.req", "search-rescue/mission-map.req", "changed-search-rescue/mission.req",
               "infiltration/mission.req", "map-b/mission.req", "map-c/mission.req"]


def _conforms(table: MaskTable, mission_path, same_as: MaskTable | None = None, episodes: int = 60) -> None:
    """`check(table, world)` for the world of every mode, with the table's own invariants (which `check_table`
    already checks in every mode, on the same seeded episodes) checked once rather than once per world."""
    mission = load_mission(mission_path)
    check_table(table, episodes, 1, same_as)
    for mode in modes_of(table):
        check_world(table, build_world(mission, table, mode, table_bounds(table)), episodes, 1)


# map A's file, 60 episodes a mode, is slow (about 7 s); test_a_run_setup_conforms checks the same worlds of the same
# file (run.set_up builds them with build_world and table_bounds), 30 episodes a mode, in the fast tier
@pytest.mark.parametrize("rel", [pytest.param(rel, marks=pytest.mark.slow) if rel == "map-a/masks.json" else rel
                                 for rel in sorted(COMMITTED)])
def test_the_committed_mask_files_conform(rel):
    _conforms(load(EXAMPLES / rel), EXAMPLES / COMMITTED[rel])


@pytest.mark.parametrize("rel", SYNTHESISED)
def test_every_examples_masks_conform_and_their_two_files_agree(compiled_example, rel, tmp_path):
    c = compiled_example(rel)
    assert c.masks is not None, c.mask_problem
    for name, data in mask_files(c.masks).items():
        path = tmp_path / name
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
    _conforms(load(tmp_path / "masks" / "masks.json"), EXAMPLES / rel, load(tmp_path / "masks" / "masks.npz"),
              episodes=100)


def test_a_run_setup_conforms():
    """The world `amarlc train` builds (run.set_up) from a mask file, in every mode."""
    for mode in ("strict", "any-order", "permissive"):
        setup = run.set_up(EXAMPLES / "map-a" / "mission.req", EXAMPLES / "map-a" / "masks.json", mode)
        if mode == "strict":  # the table's invariants cover every mode: checked once, with the first world
            check(setup.table, setup.world, episodes=30)
        else:
            check_world(setup.table, setup.world, episodes=30)


# --- what the suite catches ---------------------------------------------------------------------------------


@pytest.fixture
def table():
    return load(EXAMPLES / "learners" / "masks.json")


def _broken(table: MaskTable, change) -> MaskTable:
    """The table with its arrays changed (its document, and so its bounds, as they were)."""
    arrays = {k: np.array(v, copy=True) for k, v in table.arrays().items()}
    change(arrays)
    return MaskTable(arrays, copy.deepcopy(table.document))


def test_a_strict_state_that_forbids_staying_is_caught(table):
    def no_stay(a):
        a["strict_0_allowed"][:, :, 0] = 0

    with pytest.raises(AssertionError, match="stay"):
        check_table(_broken(table, no_stay), episodes=5)


def test_a_move_from_elsewhere_is_caught(table):
    def elsewhere(a):  # agent 0's automaton, at its start, also allows a move that leaves from another location
        k, col = int(a["strict_component"][0]), int(a["strict_column"][0])
        q = int(a[f"strict_{k}_initial"])
        far = next(j for j in range(1, int(a["action_count"][0])) if a["action_source"][0, j] != a["agent_start"][0])
        a[f"strict_{k}_allowed"][q, col, far] = 1
        a[f"strict_{k}_next"][q, col, far, 0] = q

    broken, rng = _broken(table, elsewhere), np.random.default_rng(0)
    with pytest.raises(AssertionError, match="from where it is"):
        for _ in range(20):
            check_episode(broken, MaskMode.strict, rng)


def test_budgets_beyond_a_bound_are_caught(table):
    def generous(a):
        a["permissive_budget"][:, 1:] = 9

    broken, rng = _broken(table, generous), np.random.default_rng(0)
    with pytest.raises(AssertionError, match="kept every episode"):
        for _ in range(200):
            check_episode(broken, MaskMode.permissive, rng)


def test_an_npz_that_differs_is_caught(table):
    buffer = io.BytesIO()
    arrays = table.arrays()
    arrays["action_damage"] = arrays["action_damage"] + 0.5
    np.savez(buffer, **arrays)
    buffer.seek(0)
    with np.load(buffer) as z:
        other = MaskTable.from_arrays({k: z[k] for k in z.files})
    with pytest.raises(AssertionError, match="action_damage"):
        check_table(table, episodes=1, same_as=other)


def test_a_world_whose_masks_are_not_the_tables_is_caught(table):
    mission = load_mission(EXAMPLES / "search-rescue" / "mission.req")
    world = build_world(mission, table, "strict", table_bounds(table))
    allowed = world.allowed.copy()
    allowed[:, :, :, 1:] = 1 - allowed[:, :, :, 1:]
    with pytest.raises(AssertionError, match="automaton"):
        check(table, dataclasses.replace(world, allowed=allowed), episodes=5)
