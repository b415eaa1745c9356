"""amarlc's own fuzzing, short: a seeded campaign per grammar (tests/fuzzing.py; `bench/fuzz.py` runs the long
ones) finds no crash, no hang and no unlocated error, in process and through the command line, and the golden
fuzz cases (tests/cases/fuzz-*: the reproducers of earlier campaigns) run through all of `amarlc explain`."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import pytest
from fuzzing import FAILURES, KINDS, Case, Pool, Settings, campaign, make_case, run_cases
from helpers import CASES

SEED = 11
# inputs per grammar: 240 in all, a third of them through everything `amarlc explain` does
INPUTS = {"mission": 60, "domain": 60, "map": 60, "matrix": 60}


@pytest.fixture(scope="module")
def pool():
    with Pool(2, Settings(timeout=10.0, memory_mb=2048)) as p:
        yield p


def listing(failures) -> str:
    return "\n".join(f"{f.outcome.kind} {f.outcome.detail} at {f.outcome.place} ({f.count} inputs; first: "
                     f"python bench/fuzz.py --grammar {f.case.kind} --seed {SEED} --input {f.case.index})"
                     for f in failures)


@pytest.mark.parametrize("kind", KINDS)
def test_a_short_campaign_finds_no_crash_hang_or_unlocated_error(pool, kind):
    result = campaign(INPUTS[kind], kind, SEED, full_share=0.3, shrink=False, pool=pool)
    assert result.inputs == INPUTS[kind]
    assert result.stages["explain"] > 0 and result.counts["rejected"] > 0 and result.counts["ok"] > 0
    assert not result.failures, listing(result.failures)


@pytest.mark.slow
def test_inputs_through_the_command_line_exit_0_1_or_2_without_a_traceback(pool):
    """A subprocess per input (the interpreter and the imports: seconds each), so a few only."""
    cases = [replace(make_case(kind, SEED, i), stage="explain", cli=True) for kind in KINDS for i in range(2)]
    failed = [(c.kind, c.index, cli.detail) for c, outcome, cli in run_cases(cases, pool)
              if outcome.kind in FAILURES or cli is None or cli.kind in FAILURES]
    assert not failed


def fuzz_cases() -> list[Case]:
    out = []
    for folder in sorted(CASES.glob("fuzz-*")):
        if not (folder / "case.toml").exists():
            continue
        mission = tomllib.loads((folder / "case.toml").read_text(encoding="utf-8"))["mission"]
        files = {p.name: p.read_text(encoding="utf-8") for p in folder.iterdir()
                 if p.name not in ("case.toml", "error.txt", "model.prism", "model.jani", "properties.props")}
        out.append(Case("mission", folder.name, files, mission, mission, stage="explain"))
    return out


def test_the_golden_fuzz_cases_run_through_all_of_explain(pool):
    """tests/test_golden.py pins what they print; here they also go through Storm's parser of every formula and
    the explanation (text and JSON), where some of them crashed."""
    cases = fuzz_cases()
    assert cases
    failed = [(c.origin, o.kind, o.detail) for c, o, _ in run_cases(cases, pool) if o.kind in FAILURES]
    assert not failed
