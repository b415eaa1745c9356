"""The flow bounds' kernels (amarlc.search.placements.ending_bounds) per call, on the calls the stochastic search
makes: R2 of the stochastic patrol (bench/scale.damage_family; the least expected battery until the mission is
over) searched in process with the flows taken for every team (damage.FLOW_SIZE raised to the team's agents x
locations), each call's arguments recorded; then a sample of them timed again, CPU time per call.

    python bench/flow_kernels.py                          # 12 points x 6 robots, 3,000 calls
    python bench/flow_kernels.py --points 8 --robots 4 --sample 1000 --save /tmp/calls.pkl
    python bench/flow_kernels.py --load /tmp/calls.pkl    # time a saved sample only (no search)
    python bench/flow_kernels.py --search-only            # R2's search alone, no call recorded (its CPU time)

The sample is the same whatever the kernels' code as long as their values are (the search's path depends on
nothing else), so runs of the code before (PYTHONPATH=<an old worktree>) and after time the same calls; --save
also keeps each call's answer, and --load compares the kernels' answers with them (== on every entry).
"""

from __future__ import annotations

import argparse
import os
import pickle
import random
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from amarlc import pipeline  # noqa: E402
from amarlc.options import CompileOptions  # noqa: E402
from amarlc.search import damage, placements, stochastic  # noqa: E402
from amarlc.search.damage import Stochastic  # noqa: E402
from amarlc.search.engine import requirement_formula  # noqa: E402
from bench.scale import damage_family  # noqa: E402


def record(points: int, robots: int, budget: int, keep: bool = True) -> tuple[list[tuple], float, str]:
    """Every call's arguments of R2's search (flows for the whole team; none unless `keep`), the search's CPU
    seconds and outcome."""
    calls: list[tuple] = []
    kernel = placements.ending_bounds

    def recording(*args):
        calls.append(tuple(a.copy() if hasattr(a, "copy") else a for a in args))
        return kernel(*args)

    with tempfile.TemporaryDirectory() as tmp:
        mission = damage_family(points, robots, Path(tmp))
        prepared = pipeline.prepare(mission, CompileOptions(engine="search"))
    problem = prepared.source.search_input()[0].problem
    st = Stochastic(problem, problem.encoded)
    f = requirement_formula(next(r for r in prepared.mission.requirements if r.id == "R2"))
    flow_size, damage.FLOW_SIZE = damage.FLOW_SIZE, len(problem.agents) * len(problem.locations)
    placements.ending_bounds = recording if keep else kernel
    try:
        objective = st.cost(f.structure, f.target)
        start = time.process_time()
        try:
            solved = stochastic.solve(st.model, objective, budget, decided=lambda lo, hi: True)
            outcome = f"[{solved.lower:.6g}, {solved.upper:.6g}], {solved.expanded:,} expanded"
        except stochastic.Budget:
            outcome = f"out of its budget ({budget:,} expansions)"
        seconds = time.process_time() - start
    finally:
        placements.ending_bounds = kernel
        damage.FLOW_SIZE = flow_size
    return calls, seconds, outcome


def per_call(calls: list[tuple], repeats: int) -> tuple[float, list]:
    """The least over `repeats` passes of the CPU time per call (microseconds), and the answers."""
    answers = [placements.ending_bounds(*c) for c in calls[:1]]  # compiled (or loaded from numba's cache) first
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        answers = [placements.ending_bounds(*c) for c in calls]
        best = min(best, time.process_time() - start)
    return best / max(1, len(calls)) * 1e6, answers


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=12)
    ap.add_argument("--robots", type=int, default=6)
    ap.add_argument("--budget", type=int, default=stochastic.OPEN_BUDGET)
    ap.add_argument("--sample", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--save", type=Path, help="keep the sample and its answers here (a pickle)")
    ap.add_argument("--load", type=Path, help="time this saved sample instead of searching")
    ap.add_argument("--search-only", action="store_true", help="time R2's search alone (no call recorded)")
    args = ap.parse_args()
    print(f"# bench/flow_kernels.py, load average {os.getloadavg()[0]:.1f}")
    expected = None
    if args.search_only:
        _, seconds, outcome = record(args.points, args.robots, args.budget, keep=False)
        print(f"{args.points} x {args.robots}: R2 searched {outcome}, {seconds:.1f} s CPU")
        print(f"# load average {os.getloadavg()[0]:.1f}")
        return
    if args.load is not None:
        with args.load.open("rb") as fh:
            sample, expected = pickle.load(fh)
    else:
        calls, seconds, outcome = record(args.points, args.robots, args.budget)
        print(f"{args.points} x {args.robots}: R2 searched {outcome}, {seconds:.1f} s CPU, {len(calls):,} calls")
        sample = random.Random(1).sample(calls, min(args.sample, len(calls)))
    us, answers = per_call(sample, args.repeats)
    print(f"ending_bounds: {us:.1f} us CPU per call over {len(sample):,} calls (least of {args.repeats} passes)")
    if expected is not None:
        differ = sum(1 for a, b in zip(answers, expected) if not (a == b).all())
        print(f"answers: {len(sample) - differ:,} of {len(sample):,} equal to the saved ones (==)")
    if args.save is not None:
        with args.save.open("wb") as fh:
            pickle.dump((sample, answers), fh)
    print(f"# load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
