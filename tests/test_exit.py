"""The console script ends without tearing the interpreter down (cli._exit): the same exit status, the whole of
its output on stdout and stderr, and what it wrote on disk, as the command gives in process."""

from __future__ import annotations

import os
import subprocess
import sys

from helpers import EXAMPLES

DIE = EXAMPLES / "knuth-yao" / "mission.req"


def _amarlc(*args, cwd=None):
    env = {k: v for k, v in os.environ.items() if k != "NO_COLOR"} | {"NO_COLOR": "1"}
    return subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=cwd)


def test_the_output_and_status_are_the_commands(cli):
    for args in (["explain", DIE, "--json"], ["explain", DIE], ["--version"]):
        done = _amarlc(*args)
        assert done.returncode == 0, done.stderr
        assert done.stdout == cli(*args).output and done.stdout.endswith("\n")


def test_a_users_mistake_exits_2_with_its_message(tmp_path):
    done = _amarlc("explain", tmp_path / "nope.req")
    assert done.returncode == 2
    assert "error[E0001]" in done.stderr and done.stdout == ""
    bad = _amarlc("compile", DIE, "--max-states", "abc", "-o", tmp_path / "out")
    assert bad.returncode == 2 and "Invalid value for '--max-states'" in bad.stderr
    assert not (tmp_path / "out").exists()


def test_compile_writes_its_folder_whole_before_it_exits(tmp_path):
    done = _amarlc("compile", DIE, "-o", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    marker = (tmp_path / "out" / ".amarlc-output").read_text(encoding="utf-8").splitlines()
    written = sorted(str(p.relative_to(tmp_path / "out")) for p in (tmp_path / "out").rglob("*") if p.is_file())
    assert sorted(marker[3:] + [".amarlc-output"]) == written
    assert done.stdout.rstrip().endswith(f"wrote {tmp_path / 'out'}/")


def test_under_a_profiler_it_exits_as_python_does_so_the_profile_is_written(tmp_path):
    out = tmp_path / "profile.out"
    done = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(out), "-m", "amarlc", "--version"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    import pstats

    assert pstats.Stats(str(out)).total_calls > 0
