"""Wall time of one sweep on local processes and on a local Ray instance, and whether their files agree.

    python bench/sweep.py [--seeds 4] [--episodes 300] [--no-ray]

The sweep is map A (its mask file) x IQL and WoLF-PHC x strict masks and none: 4 runs of
`--seeds` seeds. It runs as `amarlc sweep` does, from the command line, with `--jobs 1`, `--jobs 2`,
then `--ray local --jobs 2` (when Ray is installed: `pip install 'amarlc[ray]'`). Each figure
includes starting the command (imports, reading the mission, the numba cache) and, for Ray,
starting the Ray instance; the ratios are against `--jobs 1` in the same run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SWEEP = """
seeds = {seeds}
algorithms = ["iql", "wolf"]
modes = ["strict", "none"]
[missions]
map-a = {{ file = "{root}/examples/map-a/mission.req", masks = "{root}/examples/map-a/masks.json" }}
[hyperparameters]
episodes = {episodes}
"""


def metrics(out: Path) -> dict[str, bytes]:
    return {p.parent.name: p.read_bytes() for p in sorted((out / "runs").glob("*/metrics.csv"))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--no-ray", action="store_true", help="Only the local processes.")
    args = ap.parse_args()
    ways = [("--jobs 1", ["--jobs", "1"]), ("--jobs 2", ["--jobs", "2"])]
    if not args.no_ray:
        try:
            import ray  # noqa: F401
            ways.append(("--ray local --jobs 2", ["--ray", "local", "--jobs", "2"]))
        except ImportError:
            print("Ray is not installed (pip install 'amarlc[ray]'): local processes only")
    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "bench.toml"
        sweep.write_text(SWEEP.format(seeds=args.seeds, episodes=args.episodes, root=ROOT))
        results = []
        for label, options in ways:
            out = Path(tmp) / label.replace(" ", "").replace("-", "")
            t = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "amarlc", "sweep", str(sweep), "-o", str(out), *options],
                               capture_output=True, text=True)
            seconds = time.perf_counter() - t
            if r.returncode:
                sys.exit(f"{label} failed:\n{r.stderr}")
            results.append((label, seconds, metrics(out)))
        base = results[0][1]
        print(f"map A, 4 runs x {args.seeds} seeds x {args.episodes} episodes")
        print(f"{'how':24s} {'seconds':>8s} {'ratio':>6s}  metrics.csv")
        for label, seconds, m in results:
            same = "same as --jobs 1" if m == results[0][2] else "DIFFERENT"
            print(f"{label:24s} {seconds:8.1f} {seconds / base:6.2f}  {same}")


if __name__ == "__main__":
    main()
