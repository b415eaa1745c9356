"""The thesis's experiments 1-6 (section 4.3) and the search-and-rescue grid, with amarlc's runner.

    python bench/experiments.py [--seeds 5] [--jobs 2] [--out runs/experiments]

Each experiment is the `amarlc` commands a user would type (printed as they run): masks are
compiled once per example (`amarlc masks`; map A's are the committed examples/map-a/masks.json),
then `amarlc train`, `amarlc evaluate` (10,000 greedy episodes per seed) and `amarlc compare`.
Prints the Markdown tables the example READMEs quote and leaves the runs and pictures in --out.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"


def amarlc(*args) -> str:
    cmd = ["amarlc", *map(str, args)]
    print("$ " + " ".join(str(a).replace(str(ROOT) + "/", "") for a in cmd), flush=True)
    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in (0, 1):
        sys.exit(f"failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    print(f"  ({time.perf_counter() - t:.1f} s)", flush=True)
    return done.stdout


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--evaluate", type=int, default=10_000)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    common = ["--seeds", args.seeds, "--jobs", args.jobs]

    masks = {"map-a": EX / "map-a" / "masks.json"}
    for ex, mission in [("map-b", "mission.req"), ("map-c", "mission.req"), ("search-rescue", "mission-map.req")]:
        folder = out / "masks" / ex
        if not (folder / "masks" / "masks.json").exists():
            amarlc("masks", EX / ex / mission, "-o", folder)
        masks[ex] = folder / "masks" / "masks.json"

    def train(name, mission, *extra, episodes=300):
        folder = out / name
        amarlc("train", mission, *common, "--episodes", episodes, *extra, "-o", folder)
        amarlc("evaluate", folder, "--episodes", args.evaluate)
        return folder

    tables = {}
    # experiments 1 and 2: map A, IQL without and with masks
    a = EX / "map-a" / "mission.req"
    e1 = train("map-a-iql-no-masks", a, "--no-masks")
    e2 = train("map-a-iql", a, "--masks", masks["map-a"])
    tables["map A: experiments 1 and 2"] = amarlc("compare", e1, e2, "-o", out / "map-a-experiments-1-2.png")
    # experiments 3-5: map B, IQL, Team-Q and WoLF-PHC under the 20 % bound
    b = EX / "map-b" / "mission.req"
    runs_b = [train(f"map-b-{algo}", b, "--algo", algo, "--masks", masks["map-b"]) for algo in ("iql", "teamq", "wolf")]
    free_b = train("map-b-iql-no-masks", b, "--no-masks")
    tables["map B: experiments 3-5"] = amarlc("compare", *runs_b, free_b, "-o", out / "map-b-experiments-3-5.png")
    # experiment 6: map C, the heterogeneous team
    c = EX / "map-c" / "mission.req"
    e6 = train("map-c-iql", c, "--masks", masks["map-c"], episodes=200)
    free_c = train("map-c-iql-no-masks", c, "--no-masks", episodes=200)
    tables["map C: experiment 6"] = amarlc("compare", e6, free_c, "-o", out / "map-c-experiment-6.png")
    routes = json.loads((e6 / "evaluation.json").read_text())["routes_first_episode"]
    # the search-and-rescue grid (thesis chapter 5: 1550 episodes)
    g = EX / "search-rescue" / "mission-map.req"
    sr = train("search-rescue-iql", g, "--masks", masks["search-rescue"], episodes=1550)
    free_sr = train("search-rescue-iql-no-masks", g, "--no-masks", episodes=1550)
    tables["search-and-rescue grid"] = amarlc("compare", sr, free_sr, "-o", out / "search-rescue.png")
    # the other mask modes: the policy's crossings in any order that can still make them all, and
    # crossing budgets alone
    runs_other = []
    for ex, mission in (("map-a", a), ("map-b", b)):
        for mode in ("any-order", "permissive"):
            runs_other.append(train(f"{ex}-iql-{mode}", mission, "--masks", masks[ex], "--mode", mode))
    tables["other mask modes (map A, then map B)"] = amarlc("compare", *runs_other)

    for title, table in tables.items():
        print(f"\n## {title}\n\n{table}")
    print("\nmap C, greedy policies' routes (first evaluation episode of each seed):")
    for seed, r in routes.items():
        print(f"  seed {seed}: " + "; ".join(f"{agent} {' -> '.join(seq)}" for agent, seq in sorted(r.items())))


if __name__ == "__main__":
    main()
