"""What amarlc promises about the folders it writes (docs/files.md): it replaces only the files it wrote,
never an input of the run; it refuses a place it cannot write before any work, as the user's error; and a
killed run leaves the previous output or the new one (never a mix), with leftovers the next run cleans."""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from helpers import EXAMPLES, ROOT

from amarlc.diagnostics import AmarlcError
from amarlc.output import MARKER, check_destination, write_folder

DOMAIN = "locations a b\nagent r0 at a\nroute a -> b\n"
MISSION = 'mission "t" uses "d.domain"\nG1: b shall be visited.\n'
OTHER = 'mission "other" uses "d.domain"\nG1: b shall be visited at least once.\n'
MAP_B = EXAMPLES / "map-b" / "mission.req"


def _mission(folder: Path, text: str = MISSION, name: str = "m.req") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "d.domain").write_text(DOMAIN)
    (folder / name).write_text(text)
    return folder / name


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under `folder`, hidden ones included, by relative path."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def _marked(out: Path) -> list[str]:
    """The files the marker of `out` says amarlc wrote."""
    return [line for line in (out / MARKER).read_text().splitlines()[1:] if line and not line.startswith("#")]


# --- never an input, never a file amarlc did not write --------------------------------------------


def test_a_mission_kept_in_its_default_output_folder_is_refused(cli, tmp_path, monkeypatch):
    """`amarlc compile out/rescue/mission.req` once deleted the mission and its domain."""
    monkeypatch.chdir(tmp_path)
    source = _mission(tmp_path / "rescue", name="mission.req")
    assert cli("compile", source, "--no-pictures").exit_code == 0
    kept = _mission(tmp_path / "out" / "rescue", name="mission.req")
    before = _files(kept.parent)
    result = cli("compile", "out/rescue/mission.req", "--no-pictures")
    assert result.exit_code == 2, result.output
    assert "error[E0003]" in result.output and "'out/rescue/mission.req', an input of this run" in result.output
    assert _files(kept.parent) == before


def test_an_output_folder_holding_the_inputs_is_refused_before_parsing(cli, tmp_path):
    """-o on the folder of the inputs once deleted the user's notes.txt; the mission is refused even when it
    has a mistake (the destination is checked before parsing)."""
    folder = tmp_path / "work"
    assert cli("compile", _mission(tmp_path / "src"), "-o", folder, "--no-pictures").exit_code == 0
    mission = _mission(folder, "this is not a mission\n")
    (folder / "notes.txt").write_text("my notes\n")
    before = _files(folder)
    result = cli("compile", mission, "-o", folder)
    assert result.exit_code == 2
    assert "an input of this run" in result.output and "error[E0101]" not in result.output
    assert _files(folder) == before


def test_a_model_inside_the_output_folder_is_refused_before_building(tmp_path):
    """A model amarlc wrote, used as a mission's model: known only once the mission is read, it is refused then,
    before anything is built."""
    from amarlc.pipeline import CompileOptions, compile_to

    out = tmp_path / "out"
    compile_to(_mission(tmp_path / "a"), out, CompileOptions(pictures=False))
    mission = tmp_path / "m.req"
    mission.write_text('mission "t" uses model "out/model.prism"\nR1: PCTL Pmax=? [F "done"]\n')
    before = _files(out)
    said: list[str] = []
    with pytest.raises(AmarlcError, match=r"holds '.*out/model\.prism', an input of this run") as caught:
        compile_to(mission, out, CompileOptions(pictures=False), said.append)
    assert caught.value.diagnostics[0].code == "E0003" and caught.value.diagnostics[0].span is None
    assert said == [] and _files(out) == before


def test_only_the_files_amarlc_wrote_are_replaced(cli, tmp_path):
    out = tmp_path / "out"
    mission = _mission(tmp_path / "src")
    assert cli("compile", mission, "-o", out).exit_code == 0
    assert sorted(_marked(out)) == sorted(set(_files(out)) - {MARKER})
    (out / "notes.txt").write_text("my notes\n")
    before = _files(out)
    result = cli("compile", mission, "-o", out, "--no-pictures")
    assert result.exit_code == 2
    assert "holds 'notes.txt', which amarlc did not write" in result.output
    assert _files(out) == before
    (out / "notes.txt").unlink()
    (out / "policies").mkdir()
    result = cli("compile", mission, "-o", out, "--no-pictures")
    assert result.exit_code == 2 and "holds 'policies/'" in result.output
    (out / "policies").rmdir()
    assert cli("compile", mission, "-o", out, "--no-pictures").exit_code == 0
    assert "graph.png" not in _files(out)  # written by the last run, not by this one: replaced
    assert sorted(_marked(out)) == sorted(set(_files(out)) - {MARKER})


def test_a_folder_whose_marker_lists_nothing_is_refused(tmp_path):
    """An older amarlc's marker says only that the folder is its own: what it wrote cannot be told apart."""
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("written by amarlc; the whole folder is replaced on the next run\n")
    (out / "model.prism").write_text("mdp\n")
    with pytest.raises(AmarlcError, match="does not list the files it wrote"):
        check_destination(out)
    assert (out / "model.prism").exists()


def test_a_run_folder_is_replaced_only_when_amarlc_wrote_everything_in_it(tmp_path):
    """`amarlc train -o` once removed the whole folder."""
    from amarlc.experiments import run
    from amarlc.marl.config import TrainConfig

    folder = tmp_path / "run"
    setup = run.set_up(MAP_B, None, "none")
    run.start(folder, setup, "iql", TrainConfig(episodes=5), [0], False)
    assert {"run.json", "world.npz"} <= set(_files(folder))
    (folder / "tables").mkdir()
    (folder / "tables" / "notes.txt").write_text("mine\n")
    with pytest.raises(AmarlcError, match="holds 'tables/notes.txt', which amarlc did not write"):
        run.start(folder, setup, "iql", TrainConfig(episodes=5), [0], False)
    assert (folder / "tables" / "notes.txt").read_text() == "mine\n"
    (folder / "tables" / "notes.txt").unlink()
    (folder / "tables" / "seed-0.npz").write_bytes(b"")  # a name amarlc writes there: replaced
    run.start(folder, setup, "iql", TrainConfig(episodes=5), [0], False)
    assert sorted(_files(folder)) == [MARKER, "run.json", "world.npz"]


def test_a_run_folder_holding_the_mission_is_refused(cli, tmp_path):
    from amarlc.experiments import run
    from amarlc.marl.config import TrainConfig

    folder = tmp_path / "run"
    run.start(folder, run.set_up(MAP_B, None, "none"), "iql", TrainConfig(episodes=5), [0], False)
    for f in MAP_B.parent.iterdir():
        if f.suffix in (".req", ".domain"):
            shutil.copy(f, folder)
    before = _files(folder)
    result = cli("train", folder / "mission.req", "--no-masks", "--episodes", "1", "--seeds", "1", "-o", folder)
    assert result.exit_code == 2 and "an input of this run" in result.output
    assert _files(folder) == before


def test_the_temporaries_of_a_killed_write_are_removed_and_nothing_else(tmp_path):
    from amarlc.experiments.run import RUN_FILES
    from amarlc.output import marker_text, remove_temporaries

    folder = tmp_path / "run"
    (folder / "checkpoints").mkdir(parents=True)
    (folder / MARKER).write_text(marker_text(RUN_FILES))
    left = [folder / "checkpoints" / ".seed-0.npz.k3j_x9a2", folder / ".metrics.csv.00aa11bb"]
    kept = [folder / "checkpoints" / "seed-0.npz", folder / "checkpoints" / ".notes.txt.abcdefgh",
            folder / ".seed-0.npz.abcdefgh", folder / "checkpoints" / ".seed-0.npz.short"]
    for f in left + kept:
        f.write_bytes(b"")
    remove_temporaries(folder)
    assert [f.exists() for f in left] == [False, False] and all(f.exists() for f in kept)


@pytest.mark.slow
def test_a_run_removes_the_empty_checkpoints_a_kill_left(tmp_path):
    from amarlc.experiments import run
    from amarlc.marl.config import TrainConfig

    folder = tmp_path / "run"
    setup = run.set_up(MAP_B, None, "none")
    run.start(folder, setup, "iql", TrainConfig(episodes=20), [0], False)
    (folder / "checkpoints").mkdir()
    left = folder / "checkpoints" / ".seed-0.npz.x1y2z3w4"  # mkstemp's file, killed before anything was written
    left.write_bytes(b"")
    run.start(folder, setup, "iql", TrainConfig(episodes=20), [0], True)
    run.train(folder, [0])
    assert not left.exists() and (folder / "tables" / "seed-0.npz").exists()


# --- places amarlc cannot write -------------------------------------------------------------------


def _not_writable(tmp_path: Path) -> Path:
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    return folder / "x"


@pytest.mark.parametrize("where, says", [
    (lambda t: Path("/proc/amarlc-x"), "cannot create folders in '/proc'"),
    (lambda t: Path("/sys/amarlc-x"), "cannot create folders in '/sys'"),
    (lambda t: t / "notes.txt" / "x", "is a file, not a folder"),
    (lambda t: t / "notes.txt", "exists and is not a folder"),
    (_not_writable, "cannot create folders in"),
    (lambda t: Path("."), "is (or holds) the current folder"),
], ids=["proc", "sys", "through a file", "a file", "read-only", "the current folder"])
def test_places_amarlc_cannot_write_are_the_users_errors(cli, tmp_path, monkeypatch, where, says):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("my notes\n")
    mission = _mission(tmp_path / "src")
    for command in (["compile"], ["masks"], ["train", "--episodes", "1", "--seeds", "1"]):
        result = cli(command[0], mission, *command[1:], "-o", where(tmp_path))
        assert result.exit_code == 2, result.output
        assert says in result.output and "internal error" not in result.output
        assert "error[E000" in result.output
    assert (tmp_path / "notes.txt").read_text() == "my notes\n"


def test_compare_replaces_no_file_but_its_own_pictures(cli, tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    for target, says in ((notes, "is not a PNG picture"), (Path("/proc/x.png"), "cannot create files in '/proc'")):
        result = cli("compare", tmp_path / "no-run", "--picture", target)
        assert result.exit_code == 2 and says in result.output, result.output
    assert notes.read_text() == "my notes\n"


def test_a_full_disk_is_the_users_error_and_keeps_the_previous_output(tmp_path, monkeypatch):
    import errno

    out = tmp_path / "out"
    write_folder(out, {"a.txt": "previous"})
    before = _files(out)
    fsync = os.fsync

    def full(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith("b.txt"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        fsync(fd)

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(AmarlcError, match="No space left on device") as caught:
        write_folder(out, {"a.txt": "new", "b.txt": "new"})
    assert caught.value.diagnostics[0].code == "E0006"
    assert _files(out) == before and _leftovers(out) == []


def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        write_folder(tmp_path / "out", {"a.txt": "a", "sub/b.txt": "b"})
    finally:
        os.umask(old)
    out = tmp_path / "out"
    assert stat.S_IMODE(out.stat().st_mode) == 0o750
    assert stat.S_IMODE((out / "sub").stat().st_mode) == 0o750
    assert {stat.S_IMODE(p.stat().st_mode) for p in out.rglob("*") if p.is_file()} == {0o640}


def test_every_file_and_folder_is_flushed_before_the_folder_is_renamed(tmp_path, monkeypatch):
    flushed: list[str] = []
    renamed: list[tuple[str, str]] = []
    fsync, rename = os.fsync, os.rename

    def record_fsync(fd):
        flushed.append(os.readlink(f"/proc/self/fd/{fd}"))
        fsync(fd)

    def record_rename(a, b):
        renamed.append((str(a), str(b)))
        assert {str(a), str(Path(a) / MARKER), str(Path(a) / "a.txt"), str(Path(a) / "sub"),
                str(Path(a) / "sub" / "b.txt")} <= set(flushed)
        rename(a, b)

    monkeypatch.setattr(os, "fsync", record_fsync)
    monkeypatch.setattr(os, "rename", record_rename)
    write_folder(tmp_path / "out", {"a.txt": "a", "sub/b.txt": "b"})
    assert renamed and renamed[-1][1] == str(tmp_path / "out")
    assert str(tmp_path) in flushed[-1:]  # and the rename itself


# --- kills ------------------------------------------------------------------------------------------


def test_the_leftovers_of_killed_runs_are_cleaned_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    write_folder(out, {"a.txt": "1"})
    half = tmp_path / ".out.tmp-1x2y3z4w"  # killed while writing
    half.mkdir()
    (half / MARKER).write_text("amarlc-output/1\na.txt\nb.txt\n")
    (half / "a.txt").write_text("2")
    (tmp_path / ".out.tmp-empty000").mkdir()  # killed right after creating it
    old = tmp_path / ".out.old-5a6b7c8d"  # killed after the swap, before the old folder was removed
    shutil.copytree(out, old / "previous")
    mine = tmp_path / ".out.tmp-mine"  # the name is not enough: nothing in it says amarlc wrote it
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes\n")
    write_folder(out, {"a.txt": "3"})
    assert _leftovers(out) == [".out.tmp-mine"]
    assert (mine / "notes.txt").exists() and (out / "a.txt").read_text() == "3"


def test_a_kill_between_the_two_renames_leaves_the_previous_output_restored(tmp_path):
    out = tmp_path / "out"
    write_folder(tmp_path / "elsewhere", {"a.txt": "previous"})
    old = tmp_path / ".out.old-1a2b3c4d"
    old.mkdir()
    os.rename(tmp_path / "elsewhere", old / "previous")
    new = tmp_path / ".out.tmp-5e6f7a8b"
    write_folder(tmp_path / "new", {"a.txt": "new"})
    os.rename(tmp_path / "new", new)
    check_destination(out)  # the next run: before any work
    assert (out / "a.txt").read_text() == "previous" and _leftovers(out) == []


def _hook_output(at: int, events: list[str]) -> None:
    """Record amarlc.output's file-system calls in `events`, and kill this process (SIGKILL) before the
    `at`-th (at 0: never)."""
    from amarlc import output

    class Hooked:
        def __init__(self, module, names):
            self.module, self.names = module, names

        def __getattr__(self, name):
            real = getattr(self.module, name)
            if name not in self.names:
                return real

            def call(*args, **kwargs):
                if name != "open" or args[1] & os.O_CREAT:  # opening a folder to flush it is no step
                    events.append(name)
                    if len(events) == at:
                        os.kill(os.getpid(), signal.SIGKILL)
                return real(*args, **kwargs)

            return call

    output.os = Hooked(os, {"fsync", "rename", "open", "rmdir", "unlink"})
    output.tempfile = Hooked(tempfile, {"mkdtemp"})


def _forked(at: int, write, log: Path) -> int:
    """Run `write()` in a forked process killed before its `at`-th step; its exit status (-9: killed). The
    steps it made are written to `log` when it ends by itself."""
    pid = os.fork()
    if pid == 0:
        try:
            events: list[str] = []
            _hook_output(at, events)
            write()
            log.write_text(json.dumps(events))
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    return -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)


def _state(out: Path, previous: dict, new: dict) -> str:
    """'previous' or 'new' when `out` holds one of them whole; 'hidden' when `out` is missing and the previous
    output is whole in a hidden .old folder beside it (a kill between the two renames)."""
    if out.exists():
        files = _files(out)
        assert files in (previous, new), sorted(files)
        return "previous" if files == previous else "new"
    hidden = [_files(p / "previous") for p in out.parent.glob(f".{out.name}.old-*") if (p / "previous").exists()]
    assert previous in hidden
    return "hidden"


def test_write_folder_killed_at_every_step_leaves_a_whole_output(tmp_path):
    out, log = tmp_path / "out", tmp_path / "steps.json"

    def write():
        write_folder(out, {"a.txt": "new", "sub/b.txt": "new b"})

    write_folder(out, {"a.txt": "previous"})
    previous = _files(out)
    assert _forked(0, write, log) == 0
    new = _files(out)
    seen = set()
    for at in range(1, len(json.loads(log.read_text())) + 1):
        shutil.rmtree(out)
        write_folder(out, {"a.txt": "previous"})
        assert _forked(at, write, log) == -signal.SIGKILL
        seen.add(_state(out, previous, new))
        check_destination(out)  # the next run cleans up
        assert _leftovers(out) == [] and _files(out) in (previous, new)
    assert seen == {"previous", "new", "hidden"}


_KILLED_COMPILE = """
import atexit, json, sys
at, log, tests, args = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4:]
sys.path.insert(0, tests)
from test_output_folders import _hook_output
events = []
_hook_output(at, events)

def _log():
    with open(log, "w") as f:
        json.dump(events, f)

atexit.register(_log)  # main() ends the process itself (cli._exit) after the exit handlers
sys.argv = ["amarlc", "compile", *args]
from amarlc.cli import main
main()
"""


@pytest.mark.slow
def test_a_killed_compile_leaves_the_previous_output_or_the_new_one(cli, tmp_path):
    """A real `amarlc compile` killed at the moments that matter: while it writes, between the two renames,
    and while it removes the old folder; the next run cleans up what it left."""
    out, log = tmp_path / "out", tmp_path / "steps.json"
    previous_mission, new_mission = _mission(tmp_path / "a"), _mission(tmp_path / "b", OTHER)

    def killed(at: int) -> int:
        args = [sys.executable, "-c", _KILLED_COMPILE, str(at), str(log), str(Path(__file__).parent), str(new_mission),
                "-o", str(out), "--no-pictures"]
        done = subprocess.run(args, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert done.returncode in (0, -signal.SIGKILL), done.stderr
        return done.returncode

    def timeless(files):  # results.json and report.md carry timings
        return {k: v for k, v in files.items() if k not in ("results.json", "report.md")}

    assert cli("compile", previous_mission, "-o", out, "--no-pictures").exit_code == 0
    previous = timeless(_files(out))
    assert killed(0) == 0
    new = timeless(_files(out))
    steps = json.loads(log.read_text())
    second_rename = [i + 1 for i, e in enumerate(steps) if e == "rename"][1]
    moments = {"writing": [i + 1 for i, e in enumerate(steps) if e == "fsync"][3], "swapping": second_rename,
               "removing": second_rename + 3}
    for moment, at in moments.items():
        assert cli("compile", previous_mission, "-o", out, "--no-pictures").exit_code == 0
        assert _leftovers(out) == [] and timeless(_files(out)) == previous
        assert killed(at) == -signal.SIGKILL, moment
        hidden = [timeless(_files(p / "previous")) for p in tmp_path.glob(".out.old-*") if (p / "previous").exists()]
        if moment == "swapping":  # between the two renames: the previous output is whole, beside
            assert not out.exists() and previous in hidden
        else:
            assert timeless(_files(out)) == (previous if moment == "writing" else new), moment
            assert _leftovers(out), moment  # what the next run cleans
    assert cli("compile", new_mission, "-o", out, "--no-pictures").exit_code == 0
    assert _leftovers(out) == [] and timeless(_files(out)) == new
