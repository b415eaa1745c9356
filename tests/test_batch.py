"""Seeds as one batch (`amarlc train --jobs J --batch`: threads of one process, the compiled loop without Python's
lock) against the per-seed mode: every file byte for byte as the seeds trained one after another, and each seed's
tables, metrics and evaluation as that seed trained alone; a stopped or killed batch resumes exactly."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import EXAMPLES

from amarlc.experiments import run
from amarlc.marl.config import TrainConfig
from amarlc.masks import MaskTable
from amarlc.synthesis.masks import masks_document

GRID = EXAMPLES / "search-rescue" / "mission-map.req"
MAP_B = EXAMPLES / "map-b" / "mission.req"
MAP_A = EXAMPLES / "map-a" / "mission.req"
MAP_A_MASKS = EXAMPLES / "map-a" / "masks.json"
SEEDS = [0, 1, 2]
ALONE = 2  # the seed also trained alone


def _run(folder, setup, algo, config, seeds, **train):
    run.start(folder, setup, algo, config, seeds, False)
    run.train(folder, seeds, **train)
    run.evaluate(folder, 40)
    return folder


def _rows(folder, seed):
    text = (folder / "metrics.csv").read_text()
    header, *rows = text.splitlines()
    return [header] + [r for r in rows if r.split(",", 1)[0] == str(seed)]


def _same_as_per_seed(tmp_path, setup, algo, config, seeds_differ=True):
    """The batch against one after another (every file) and against seed ALONE trained by itself (its tables, its
    rows of metrics.csv, its evaluation episodes)."""
    batch = _run(tmp_path / "batch", setup, algo, config, SEEDS, jobs=2, batch=True)
    serial = _run(tmp_path / "serial", setup, algo, config, SEEDS)
    alone = _run(tmp_path / "alone", setup, algo, config, [ALONE])
    files = ["metrics.csv", "summary.json", "evaluation.json", *(f"tables/seed-{s}.npz" for s in SEEDS)]
    for f in files:
        assert (batch / f).read_bytes() == (serial / f).read_bytes(), f
    assert (batch / f"tables/seed-{ALONE}.npz").read_bytes() == (alone / f"tables/seed-{ALONE}.npz").read_bytes()
    assert _rows(batch, ALONE) == _rows(alone, ALONE)
    assert len(_rows(alone, ALONE)) == config.episodes + 1
    _, batch_eval, _ = run.evaluate_metrics(batch, 40)
    _, alone_eval, _ = run.evaluate_metrics(alone, 40)
    assert np.array_equal(batch_eval[SEEDS.index(ALONE)], alone_eval[0])
    if seeds_differ:  # the comparison means something (strict masks on a graph world leave the learners no choice)
        with np.load(batch / "tables" / "seed-0.npz") as a, np.load(batch / "tables" / "seed-1.npz") as b:
            assert not np.array_equal(a["metrics"], b["metrics"])


WORLDS = {"grid, no masks": (GRID, None, "none"), "map B, no masks": (MAP_B, None, "none"),
          "map A, strict masks": (MAP_A, MAP_A_MASKS, "strict")}


@pytest.fixture
def no_pictures(monkeypatch):
    """curves.png drawn as nothing (the fast tier's runs would spend most of their time drawing it; no test here
    compares it, and the slow tests draw it)."""
    from amarlc.experiments import report

    monkeypatch.setattr(report, "curves_picture", lambda *a, **k: b"")


@pytest.mark.parametrize("algo", ["iql", "teamq", "wolf"])
@pytest.mark.parametrize("world", list(WORLDS))
def test_a_batch_gives_every_seed_the_numbers_of_the_per_seed_mode(tmp_path, no_pictures, world, algo):
    mission, masks, mode = WORLDS[world]
    _same_as_per_seed(tmp_path, run.set_up(mission, masks, mode), algo, TrainConfig(episodes=60), mode == "none")


@pytest.fixture(scope="module")
def masked(compiled_example):
    """The grid's and map B's strict masks, compiled once (Storm)."""
    def table(rel):
        return MaskTable.from_document(masks_document(compiled_example(rel).masks))
    return {"grid": (GRID, table("search-rescue/mission-map.req")), "map B": (MAP_B, table("map-b/mission.req"))}


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["iql", "teamq", "wolf"])
@pytest.mark.parametrize("world", ["grid", "map B"])
@pytest.mark.parametrize("mode", ["strict", "none"])
def test_a_longer_batch_gives_every_seed_the_numbers_of_the_per_seed_mode(tmp_path, masked, world, mode, algo):
    mission, table = masked[world]
    setup = run.set_up(mission, table if mode == "strict" else None, mode)
    # strict masks on map B leave every agent one move (a graph world): there every seed runs the same episodes
    _same_as_per_seed(tmp_path, setup, algo, TrainConfig(episodes=1500, checkpoint_seconds=0),
                      mode == "none" or world == "grid")


class _Killed(Exception):
    """Stands for a kill: raised by a seed's progress callback right after one of its checkpoints."""


@pytest.mark.parametrize("algo", ["iql", "wolf"])
def test_a_stopped_batch_stops_every_seed_and_resumes_exactly(tmp_path, no_pictures, algo):
    """Seed 0 fails right after its first checkpoint: the batch raises that, seed 1 stops after its chunk, seed 2
    (waiting for a thread) never starts; resumed as a batch, every file is the uninterrupted run's."""
    setup = run.set_up(MAP_B, None, "none")
    config = TrainConfig(episodes=1200, checkpoint_seconds=0)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    for folder in (whole, cut):
        run.start(folder, setup, algo, config, SEEDS, False)
    run.train(whole, SEEDS)
    seen = []

    def kill(seed, e):
        seen.append((seed, e))
        if seed == 0 and 0 < e < config.episodes:
            seen.append("failed")
            raise _Killed

    with pytest.raises(_Killed):
        run.train(cut, SEEDS, jobs=2, progress=kill, batch=True)
    assert not (cut / "tables" / "seed-0.npz").exists() and (cut / "checkpoints" / "seed-0.npz").exists()
    assert (2, 0) not in seen[seen.index("failed"):]  # nothing starts once a seed has failed
    if (2, 0) not in seen:
        assert not (cut / "checkpoints" / "seed-2.npz").exists()
    assert not (cut / "summary.json").exists()
    run.train(cut, SEEDS, jobs=2, batch=True)
    for f in ("metrics.csv", "summary.json", *(f"tables/seed-{s}.npz" for s in SEEDS)):
        assert (cut / f).read_bytes() == (whole / f).read_bytes(), f
    assert not (cut / "checkpoints").exists()


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True, **kw)


@pytest.mark.slow
def test_a_killed_batch_resumes_exactly(tmp_path):
    """`amarlc train --jobs 2 --batch` killed (SIGKILL) once two seeds have checkpoints, then `--resume` as a batch:
    every file as the run trained one seed after another in one go."""
    args = ["-q", "train", MAP_B, "--no-masks", "--seeds", "3", "--episodes", "20000", "--set", "checkpoint_seconds=0"]
    whole = tmp_path / "whole"
    done = _cli(*args, "-o", whole)
    assert done.returncode == 0, done.stderr
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "amarlc", *map(str, args), "--jobs", "2", "--batch",
                             "-o", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoints = [killed / "checkpoints" / f"seed-{s}.npz" for s in (0, 1)]
    deadline = time.time() + 300
    while not all(c.exists() for c in checkpoints) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.002)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert all(c.exists() for c in checkpoints), "the batch ended before the kill"
    assert not (killed / "summary.json").exists()
    again = _cli(*args, "-o", killed, "--resume", "--jobs", "2", "--batch")
    assert again.returncode == 0, again.stderr
    for f in ("metrics.csv", "summary.json", *(f"tables/seed-{s}.npz" for s in SEEDS)):
        assert (killed / f).read_bytes() == (whole / f).read_bytes(), f
    rows = list(csv.DictReader(io.StringIO((killed / "metrics.csv").read_text())))
    assert len(rows) == 3 * 20000
