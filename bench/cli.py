"""Latency of the command line as a person feels it: each command run as a fresh process, as typed.

Prints, per command, the best and the median wall-clock seconds of a few runs (after a warm-up run, with
Python's bytecode cached as in an installation) and their ratio to `python -c pass`
measured in the same run (the ratio says how much of a loaded machine's slowness is amarlc's). Goals (a quiet
machine): `--version` and `explain` on an example under 0.5 s, `compile` of search-rescue under 3 s. With
`--imports`, also the ten slowest top-level imports of each command (`python -X importtime`).

    python bench/cli.py [--runs 5] [--imports] [--only explain]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def commands(out: Path) -> list[tuple[str, list[str], float | None]]:
    """(label, arguments after `python -m amarlc`, goal in seconds)."""
    rows: list[tuple[str, list[str], float | None]] = [
        ("--version", ["--version"], 0.5),
        ("explain knuth-yao (the die)", ["explain", str(EXAMPLES / "knuth-yao" / "mission.req")], 0.5),
        ("explain search-rescue", ["explain", str(EXAMPLES / "search-rescue" / "mission.req")], 0.5),
        ("compile search-rescue", ["compile", str(EXAMPLES / "search-rescue" / "mission.req"), "-o",
                                   str(out / "search-rescue")], 3.0),
        ("compile search-rescue --storm-check", ["compile", str(EXAMPLES / "search-rescue" / "mission.req"),
                                                 "--storm-check", "-o", str(out / "search-rescue-checked")], None),
    ]
    warehouse = sorted(p for p in (EXAMPLES / "warehouse", ROOT / "bench" / "warehouse") if (p / "mission.req").exists())
    for folder in warehouse:  # none ships today; measured when one does
        rows.append((f"compile {folder.name}", ["compile", str(folder / "mission.req"), "-o", str(out / folder.name)],
                     None))
    return rows


def timed(argv: list[str], env: dict[str, str]) -> tuple[float, int]:
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - start, done.returncode


def slowest_imports(argv: list[str], env: dict[str, str], n: int = 10) -> list[tuple[str, float]]:
    """The top-level imports (as the command first imports them) with the most cumulative time."""
    done = subprocess.run([sys.executable, "-X", "importtime", *argv[1:]], cwd=ROOT, env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rows = []
    for line in done.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        _, cumulative, name = line.split("|")
        depth = (len(name) - len(name.lstrip())) // 2
        if depth <= 1:
            rows.append((name.strip(), int(cumulative) / 1e6))
    return sorted(rows, key=lambda r: -r[1])[:n]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5, help="runs per command (best and median are printed)")
    parser.add_argument("--imports", action="store_true", help="also list each command's slowest imports")
    parser.add_argument("--only", default="", help="only the commands whose label contains this")
    args = parser.parse_args()
    # as a user's installation runs: with its bytecode cached (pip compiles it on install; PYTHONDONTWRITEBYTECODE
    # would recompile every module of amarlc on every run), after one warm-up run of each command
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["NO_COLOR"] = "1"
    baseline = [timed([sys.executable, "-c", "pass"], env)[0] for _ in range(max(args.runs, 5))]
    base = min(baseline)
    print(f"python -c pass: {base:.3f} s (best of {len(baseline)}); load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    print()
    print(f"| {'command':<40} | best s | median s | ratio to python -c pass | goal |")
    print(f"|{'-' * 42}|--------|----------|-------------------------|------|")
    with tempfile.TemporaryDirectory() as tmp:
        for label, rest, goal in commands(Path(tmp)):
            if args.only not in label:
                continue
            argv = [sys.executable, "-m", "amarlc", *rest]
            timed(argv, env)  # warm-up: bytecode written, the disk cache filled
            times = []
            for _ in range(args.runs):
                seconds, code = timed(argv, env)
                if code not in (0, 1):
                    sys.exit(f"{label}: exit {code}")
                times.append(seconds)
            best, median = min(times), statistics.median(times)
            mark = "" if goal is None else (f"< {goal:g} s " + ("met" if best < goal else "NOT met"))
            print(f"| {label:<40} | {best:6.2f} | {median:8.2f} | {best / base:23.0f} | {mark} |")
            if args.imports:
                for name, seconds in slowest_imports(argv, env):
                    print(f"|   import {name:<31} | {seconds:6.3f} |          |                         |      |")


if __name__ == "__main__":
    main()
