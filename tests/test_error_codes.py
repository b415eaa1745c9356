"""Every code the masks and the runner raise is the one docs/errors.md documents for its cause: each cause is
made to happen through the command line, and the code printed is the one whose documented title names that cause
(the titles are amarlc.codes', from which docs/errors.md is generated, test_diagnostics)."""

from __future__ import annotations

import json
import re

import pytest
from helpers import EXAMPLES

from amarlc.codes import CODES

DOMAIN = """
    locations a b
    cost battery
    agent r0 at a
    route a <-> b: battery 1
"""


def _codes(output: str) -> list[str]:
    return re.findall(r"error\[([EW]\d{4})\]", output)


def _no_budgets(tmp_path, name="masks.json"):
    """The search-rescue masks with the permissive crossing budgets taken out (as for a policy whose runs cycle)."""
    doc = json.loads((EXAMPLES / "learners" / "masks.json").read_text())
    doc["permissive"] = {"available": False, "reason": "the policy's chain has a cycle"}
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _expect(result, title: str, exit_code: int = 2) -> str:
    """The command failed with the code documented for `title`, and only with it."""
    code = next(c for c, (t, _) in CODES.items() if t == title)
    assert result.exit_code == exit_code, result.output
    assert set(_codes(result.output)) == {code}, result.output
    return result.output


def test_train_on_a_mission_with_no_masks_is_no_masks(cli, mission, tmp_path):
    m = mission(DOMAIN, "G1: b shall be visited.\n")
    out = _expect(cli("train", m, "--episodes", "2", "--seeds", "1", "-o", tmp_path / "run"), "no masks")
    assert "no masks for" in out and "--no-masks" in out


@pytest.mark.parametrize("mode", ["permissive", "any-order"])
def test_a_mode_the_table_has_no_budgets_for_is_no_masks_in_that_mode(cli, tmp_path, mode):
    result = cli("train", EXAMPLES / "search-rescue" / "mission.req", "--masks", _no_budgets(tmp_path), "--mode", mode,
                 "--episodes", "2", "--seeds", "1", "-o", tmp_path / "run")
    out = _expect(result, "no masks")
    assert f"this mask table has no {mode} mode" in out
    if mode == "any-order":
        assert "no permissive mode" not in out and "crossing budgets" in out


def test_masks_with_no_policy_says_no_masks_with_its_verdict(cli, mission, tmp_path):
    m = mission(DOMAIN, "G1: b shall be visited.\n")
    out = _expect(cli("masks", m, "-o", tmp_path / "out"), "no masks", exit_code=1)
    assert "no masks: the mission states no trade-off" in out


def test_train_on_a_users_model_is_no_learners_world(cli, tmp_path):
    _expect(cli("train", EXAMPLES / "knuth-yao" / "mission.req", "--episodes", "2", "-o", tmp_path / "run"),
            "no learners' world")


def test_evaluate_a_folder_that_is_not_a_run_is_run_folder(cli, tmp_path):
    _expect(cli("evaluate", tmp_path), "run folder")


def test_an_unknown_hyperparameter_is_hyperparameter(cli, tmp_path):
    _expect(cli("train", EXAMPLES / "search-rescue" / "mission.req", "--masks", EXAMPLES / "learners" / "masks.json",
                "--set", "learning_rte=0.1", "--episodes", "2", "-o", tmp_path / "run"), "hyperparameter")


def test_a_file_that_is_not_masks_is_not_a_mask_file(cli, tmp_path):
    bad = tmp_path / "masks.json"
    bad.write_text('{"format": "something else"}')
    _expect(cli("masks", bad), "not a mask file")


def test_an_environment_that_cannot_be_loaded_is_environment_to_check(cli):
    _expect(cli("masks", EXAMPLES / "learners" / "masks.json", "--check-ground", "no_such_module:make"),
            "environment to check")


def test_an_unknown_key_in_a_sweep_file_is_sweep_file(cli, tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('missions = ["m.req"]\nalgoritms = ["iql"]\n')
    _expect(cli("sweep", sweep, "--dry-run"), "sweep file")
