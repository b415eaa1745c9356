"""`amarlc sweep`: the sweep file's checks (located, every mistake at once), the grid and its run folders,
local processes and Ray giving the same files byte for byte, resuming a killed sweep, and the rules for a
changed sweep file."""

from __future__ import annotations

import glob
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from helpers import EXAMPLES, SMALL_DOMAIN

from amarlc.experiments.sweep_file import read_sweep

MISSION = """
    mission "small" uses "small.domain"
    G1: Every location shall be visited at least once.
    G2: No location shall be visited more than 2 times.
    G3: When the mission is complete, no robot shall be in a hot zone.
    R1: Minimise the expected battery until the mission is complete.
    R2: Minimise the expected risk until the mission is complete.
    T1: Trade off battery against risk.
    S1: Select the policy with the least battery whose risk is at most 0.2.
"""

# four runs of two seeds: the mission's masks compiled once (strict) and the baseline (none)
GRID = """
    name = "small grid"
    seeds = 2
    algorithms = ["iql", "wolf"]
    modes = ["strict", "none"]

    [missions]
    small = "mission.req"

    [hyperparameters]
    episodes = 30
"""


def _files(folder: Path, sweep: str = GRID, name: str = "s.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "small.domain").write_text(textwrap.dedent(SMALL_DOMAIN).lstrip())
    (folder / "mission.req").write_text(textwrap.dedent(MISSION).lstrip())
    path = folder / name
    path.write_text(textwrap.dedent(sweep).lstrip())
    return path


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True, **kw)


def _metrics(out: Path) -> dict[str, bytes]:
    return {p.parent.name: p.read_bytes() for p in sorted((out / "runs").glob("*/metrics.csv"))}


# --- the sweep file --------------------------------------------------------------------------------


def test_the_grid_is_every_combination_with_stable_names(tmp_path):
    path = _files(tmp_path, """
        seeds = [3, 7]
        algorithms = ["iql", "teamq", "wolf"]
        modes = ["strict", "none"]
        [missions]
        small = "mission.req"
        again = { file = "mission.req", masks = "mission.req" }
        [hyperparameters]
        alpha = [0.1, 0.3]
        gamma = 0.9
        episodes = 50
    """)
    s = read_sweep(path)
    assert len(s.runs) == 2 * 3 * 2 * 2
    assert s.out == Path("runs") / "s" and s.title == "s"
    assert {r.seeds for r in s.runs} == {(3, 7)}
    assert s.mission("again").masks == str(tmp_path / "mission.req")
    names = [r.name for r in s.runs]
    assert len(set(names)) == len(names)
    # only what differs from the defaults (in TrainConfig's order), so adding an axis value never renames a run
    assert names[:4] == ["small-iql-strict-episodes=50-gamma=0.9", "small-iql-strict-episodes=50-alpha=0.3-gamma=0.9",
                         "small-iql-no-masks-episodes=50-gamma=0.9",
                         "small-iql-no-masks-episodes=50-alpha=0.3-gamma=0.9"]
    assert all(isinstance(r.config.alpha, float) for r in s.runs)
    assert read_sweep(path, tmp_path / "elsewhere").out == tmp_path / "elsewhere"


@pytest.mark.parametrize("text, where, message", [
    ('seeds = 2\nmodes = ["strict",\n', "s.toml:3:1", "error[E0101]: not valid TOML: invalid value at the end"),
    ('seeds = 2\nseeds = 3\n', "s.toml:2:1", "error[E0101]: not valid TOML: cannot overwrite a value"),
    ('algorithms = [iql]\n', "s.toml:1:15", "error[E0101]: not valid TOML: invalid value"),
])
def test_toml_mistakes_are_located(tmp_path, cli, text, where, message):
    r = cli("sweep", _files(tmp_path, text), "--dry-run")
    assert r.exit_code == 2, r.output
    assert f"{where}: {message}" in r.output and "Traceback" not in r.output


def test_every_mistake_is_reported_at_once_with_its_place(tmp_path, cli):
    path = _files(tmp_path, """
        seeds = 2
        algoritms = ["iql"]
        modes = ["strict", "any_order"]
        algorithms = ["iql", "dqn"]

        [missions]
        small = { file = "mission.req", mask = "masks.json" }
        gone = "nowhere/mission.req"

        [hyperparameters]
        alpah = 0.2
        episodes = 0.5
        gamma = [0.9, 2]
    """)
    r = cli("sweep", path, "--dry-run", "-o", tmp_path / "out")
    assert r.exit_code == 2, r.output
    out = r.output
    for where, message, hint in [
        ("s.toml:2:1", "error[E0806]: unknown key 'algoritms' in a sweep file", "did you mean 'algorithms'?"),
        ("s.toml:3:20", "error[E0806]: unknown mode 'any_order'", "did you mean 'any-order'?"),
        ("s.toml:4:22", "error[E0806]: unknown algorithm 'dqn'", "choose from iql, teamq, wolf"),
        ("s.toml:7:33", "error[E0806]: unknown key 'mask' in mission 'small'", "did you mean 'masks'?"),
        ("s.toml:8:9", "error[E0001]: no such file:", "relative to the sweep file's folder"),
        ("s.toml:11:1", "error[E0804]: no hyperparameter 'alpah'", "did you mean 'alpha'?"),
        ("s.toml:12:1", "error[E0804]: episodes takes an integer, not 0.5", None),
        ("s.toml:13:1", "error[E0804]: gamma must be between 0 and 1", None),  # TrainConfig's own check
    ]:
        assert f"{where}: {message}" in out, (where, out)
        if hint:
            assert hint in out
    assert not (tmp_path / "out").exists()


def test_hyperparameters_are_checked_together(tmp_path, cli):
    path = _files(tmp_path, """
        [missions]
        small = "mission.req"
        [hyperparameters]
        delta_win = [0.01, 0.05]
        delta_lose = 0.04
    """)
    r = cli("sweep", path, "--dry-run")
    assert r.exit_code == 2
    assert "s.toml:4:1: error[E0804]: WoLF-PHC needs delta_lose > delta_win > 0" in r.output


def test_missions_the_runner_cannot_train_are_refused_before_any_work(tmp_path, cli):
    knuth = EXAMPLES / "knuth-yao" / "mission.req"
    path = _files(tmp_path, f'[missions]\nk = "{knuth}"\nsmall = "mission.req"\n')
    r = cli("sweep", path, "-o", tmp_path / "out")
    assert r.exit_code == 2 and "needs a domain" in r.output
    assert not (tmp_path / "out").exists()


def test_without_ray_the_ray_option_says_how_to_install_it(tmp_path, cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as it does where Ray is not installed
    r = cli("sweep", _files(tmp_path), "--ray", "auto", "-o", tmp_path / "out")
    assert r.exit_code == 2, r.output
    assert "error[E0807]: --ray needs Ray" in r.output and "pip install 'amarlc[ray]'" in r.output
    assert not (tmp_path / "out").exists()


def test_a_sweep_refuses_a_folder_amarlc_did_not_write(tmp_path, cli):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    r = cli("sweep", _files(tmp_path), "-o", mine, "--dry-run")
    assert r.exit_code == 2 and "error[E0003]" in r.output


def test_the_dry_run_lists_the_runs(tmp_path, cli):
    r = cli("sweep", _files(tmp_path), "--dry-run", "-o", tmp_path / "out")
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0] == f"4 run(s), 8 seed(s) in all, in {tmp_path / 'out'}: 0 finished, 0 to resume, 4 new"
    assert lines[1] == "  new       small-iql-strict-episodes=30  (seeds 0, 1)"
    assert not (tmp_path / "out").exists()


# --- running it ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The grid, trained in two local processes: (sweep file, folder, the command's result)."""
    base = tmp_path_factory.mktemp("sweep")
    path = _files(base)
    out = base / "local"
    r = _cli("sweep", path, "-o", out, "--jobs", "2", "--progress")
    assert r.returncode == 0, r.stderr
    return path, out, r


@pytest.mark.slow
def test_a_sweep_writes_ordinary_run_folders_and_one_table(local_sweep, tmp_path, cli):
    path, out, r = local_sweep
    names = [s.name for s in read_sweep(path).runs]
    assert sorted(_metrics(out)) == sorted(names)
    # the masks were compiled once, for both strict runs
    assert (out / "masks" / "small.json").exists()
    assert "compiling" in r.stderr and r.stderr.count("compiling") == 1
    assert r.stderr.count("finished: small-") == 4  # --progress off a terminal: a line per run
    # each run is what `amarlc train` writes with the same options
    alone = tmp_path / "alone"
    t = cli("train", path.parent / "mission.req", "--algo", "wolf", "--no-masks", "--seeds", "2", "--episodes", "30",
            "-o", alone)
    assert t.exit_code == 0, t.output
    assert (alone / "metrics.csv").read_bytes() == (out / "runs" / "small-wolf-no-masks-episodes=30" / "metrics.csv"
                                                    ).read_bytes()
    # one table over every run, named by folder, printed and written; one overlay
    table = (out / "summary.md").read_text().splitlines()
    assert table[0].startswith("| run | final battery | final risk |") and len(table) == 2 + 4
    assert [line.split(" | ")[0][2:] for line in table[2:]] == names
    assert "| 0 of 60 |" in table[2]  # strict masks keep the bound
    assert r.stdout.startswith("\n".join(table))
    assert (out / "curves.png").read_bytes()[:4] == b"\x89PNG"
    # evaluate and compare work on the runs
    run = out / "runs" / names[0]
    assert cli("evaluate", run, "--episodes", "20").exit_code == 0
    assert cli("compare", *[out / "runs" / n for n in names]).exit_code == 0


@pytest.mark.slow
def test_a_rerun_redoes_nothing_and_a_changed_file_only_adds(local_sweep, tmp_path, cli):
    path, out, _ = local_sweep
    stamp = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in sorted(out.glob("runs/*/*")) if p.is_file()}
    again = _cli("sweep", path, "-o", out, "--progress")
    assert again.returncode == 0, again.stderr
    assert "4 of 4 run(s) finished before" in again.stderr and "compiling" not in again.stderr
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in stamp} == stamp

    grown = path.parent / "grown.toml"
    grown.write_text(path.read_text().replace('["iql", "wolf"]', '["iql", "wolf", "teamq"]'))
    r = cli("sweep", grown, "-o", out, "--dry-run")
    assert r.exit_code == 0, r.output
    assert r.output.splitlines()[0].endswith("4 finished, 0 to resume, 2 new")
    assert "  new       small-teamq-strict-episodes=30" in r.output

    for text, message in [(path.read_text().replace("episodes = 30", "episodes = 40"), "is no longer in the sweep"),
                          (path.read_text().replace("seeds = 2", "seeds = [0, 1, 2]"), "would change"),
                          (path.read_text().replace('["strict", "none"]', '["strict"]'), "is no longer in the sweep")]:
        grown.write_text(text)
        r = cli("sweep", grown, "-o", out, "--dry-run")
        assert r.exit_code == 2 and message in r.output and "a sweep folder only grows" in r.output, r.output

    edited = tmp_path / "edited"
    edited.mkdir()
    for name in ("small.domain", "s.toml"):
        (edited / name).write_bytes((path.parent / name).read_bytes())
    (edited / "mission.req").write_text((path.parent / "mission.req").read_text().replace("at most 0.2", "at most 0.3"))
    r = cli("sweep", edited / "s.toml", "-o", out, "--dry-run")
    assert r.exit_code == 2 and "the files of mission 'small' changed" in r.output


@pytest.fixture(scope="module")
def killed_sweep(tmp_path_factory):
    """A sweep killed with SIGKILL while one run is finished and another has checkpoints, and the same sweep
    uninterrupted: (sweep file, whole, killed, the run finished before the kill). The killed one trains in one
    process, so its runs end in order and the kill falls inside the second."""
    base = tmp_path_factory.mktemp("killed")
    path = _files(base, """
        seeds = 2
        algorithms = ["iql", "wolf"]
        modes = ["none"]
        [missions]
        small = "mission.req"
        [hyperparameters]
        episodes = [300, 2000]  # a short run finishes first; the next gives the kill its time
        checkpoint_seconds = 0
    """)
    whole = base / "whole"
    assert _cli("sweep", path, "-o", whole, "--jobs", "2").returncode == 0
    killed = base / "killed"
    log = base / "killed.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "amarlc", "sweep", str(path), "-o", str(killed)],
                                stdout=subprocess.DEVNULL, stderr=err)
    deadline, done = time.time() + 300, []
    while time.time() < deadline and proc.poll() is None:
        done = glob.glob(str(killed / "runs" / "*" / "curves.png"))
        if done and glob.glob(str(killed / "runs" / "*" / "checkpoints" / "seed-*.npz")):
            break
        time.sleep(0.002)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert done and not (killed / "summary.md").exists(), f"the sweep ended before the kill: {log.read_text()}"
    assert glob.glob(str(killed / "runs" / "*" / "checkpoints" / "seed-*.npz"))
    return path, whole, killed, Path(done[0]).parent.name


def _resume(killed_sweep, tmp_path, *options):
    """Rerun the killed sweep (on a copy) with `options`: the finished run is kept as it is, the others resume,
    and every file matches the uninterrupted sweep's."""
    path, whole, killed, first = killed_sweep
    again = tmp_path / "again"
    shutil.copytree(killed, again)  # file times kept
    stamp = {p: p.stat().st_mtime_ns for p in (again / "runs" / first).rglob("*") if p.is_file()}
    r = _cli("sweep", path, "-o", again, "--progress", *options)
    assert r.returncode == 0, r.stderr
    assert f"finished: {first}" not in r.stderr  # not redone
    assert {p: p.stat().st_mtime_ns for p in stamp} == stamp
    assert _metrics(again) == _metrics(whole) and len(_metrics(whole)) == 4
    for table in whole.glob("runs/*/tables/seed-*.npz"):
        assert (again / table.relative_to(whole)).read_bytes() == table.read_bytes()
    assert not list(again.glob("runs/*/checkpoints/*"))


@pytest.mark.slow
def test_a_killed_sweep_resumes_with_the_same_numbers(killed_sweep, tmp_path):
    _resume(killed_sweep, tmp_path, "--jobs", "2")


@pytest.mark.slow
def test_a_killed_sweep_resumes_on_ray_from_its_checkpoints(killed_sweep, tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'amarlc[ray]'")
    _resume(killed_sweep, tmp_path, "--ray", "local", "--jobs", "2")


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_local_workers_die_with_a_killed_sweep(tmp_path):
    """A sweep killed with SIGKILL leaves no worker training on into its folder (racing the rerun)."""
    script = textwrap.dedent("""
        import multiprocessing as mp, os, time
        from concurrent.futures import ProcessPoolExecutor
        from amarlc.experiments.sweep import _init_worker
        pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                   initargs=(None, os.getpid()))
        print(pool.submit(os.getpid).result(), flush=True)
        pool.submit(time.sleep, 600)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    worker = int(proc.stdout.readline())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 60  # the worker's task sleeps 600 s: only the parent's death can end it sooner
    while time.time() < deadline:
        try:
            state = Path(f"/proc/{worker}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            break
        if state in ("Z", "X"):
            break
        time.sleep(0.05)
    else:
        os.kill(worker, signal.SIGKILL)
        pytest.fail("the worker outlived the sweep")


@pytest.mark.slow
def test_ray_gives_the_local_files_byte_for_byte(local_sweep, tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'amarlc[ray]'")
    path, local, _ = local_sweep
    out = tmp_path / "ray"
    r = _cli("sweep", path, "-o", out, "--ray", "local", "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert _metrics(out) == _metrics(local) and len(_metrics(out)) == 4
    for table in local.glob("runs/*/tables/seed-*.npz"):
        assert (out / table.relative_to(local)).read_bytes() == table.read_bytes()
    for summary in local.glob("runs/*/summary.json"):
        assert (out / summary.relative_to(local)).read_bytes() == summary.read_bytes()
