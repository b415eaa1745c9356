"""Where the stochastic engine's time goes on the stochastic patrol (bench/scale.damage_family): the state generator
(amarlc.search.explicit: one expansion of the plain model and of its quotient, one reward, one canonicalisation,
over the first states breadth first) and one search of Q1 (the greatest probability of completing) under
cProfile, split into the generator, the heuristic, and the search's own bookkeeping (backups, greedy graph).

    python bench/stochastic_profile.py                         # ring of 8, 1 to 3 robots
    python bench/stochastic_profile.py --points 12 --robots 1 6 --budget 20000
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from amarlc import pipeline  # noqa: E402
from amarlc.options import CompileOptions  # noqa: E402
from amarlc.search import stochastic  # noqa: E402
from amarlc.search.damage import Stochastic  # noqa: E402
from amarlc.search.engine import requirement_formula  # noqa: E402
from bench.scale import damage_family  # noqa: E402


def _per(fn, items, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for x in items:
            fn(x)
        best = min(best, time.perf_counter() - start)
    return best / max(1, len(items)) * 1e6


def generator(st: Stochastic, sample: int) -> str:
    q = st.model
    plain = q.plain or q
    seen = {q.init}
    todo = [q.init]
    order = []
    while todo and len(order) < sample:
        s = todo.pop(0)
        order.append(s)
        for _, outcomes in q.expand(s):
            for _, t in outcomes:
                if t not in seen:
                    seen.add(t)
                    todo.append(t)
    pairs = [(a, s) for s in order for a, _ in q.expand(s)]
    text = (f"expansion: plain {_per(plain.expand, order):.1f} us, quotient {_per(q.expand, order):.1f} us; "
            f"reward {_per(lambda p: q.reward('battery', p[0], p[1]), pairs):.2f} us")
    if q.canonical is not None:
        text += f"; canonical {_per(q.canonical, order):.2f} us ({', '.join(q.merged)})"
    return text + f" (over {len(order):,} states)"


def search(st: Stochastic, objective, budget: int) -> str:
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    try:
        solved = stochastic.solve(st.model, objective, budget)
        outcome = f"[{solved.lower:.6g}, {solved.upper:.6g}], {solved.expanded:,} expanded"
    except stochastic.Budget:
        outcome = f"out of its budget ({budget:,} expansions)"
    profile.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profile).stats
    own: dict[str, float] = {"generator": 0.0, "heuristic": 0.0}
    for (filename, _, name), (_, _, tottime, _, _) in stats.items():
        if filename.startswith("<amarlc model>") or filename.startswith("<reward") or \
                (filename.endswith("explicit.py") and name in ("reward", "canonical")):
            own["generator"] += tottime
        elif filename.endswith("damage.py"):
            own["heuristic"] += tottime
    rest = total - own["generator"] - own["heuristic"]
    return (f"{outcome}, {total:.1f} s: generator {own['generator'] / total:.0%}, heuristic "
            f"{own['heuristic'] / total:.0%}, the search's own bookkeeping {rest / total:.0%} (cProfile's overhead "
            "included)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, nargs="+", default=[8])
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--budget", type=int, default=30_000)
    ap.add_argument("--sample", type=int, default=20_000)
    args = ap.parse_args()
    print(f"# bench/stochastic_profile.py, load average {os.getloadavg()[0]:.1f}\n")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.points:
            for k in args.robots:
                mission = damage_family(n, k, Path(tmp))
                prepared = pipeline.prepare(mission, CompileOptions(engine="search"))
                problem = prepared.source.search_input()[0].problem
                st = Stochastic(problem, problem.encoded)
                q1 = next(r for r in prepared.mission.requirements if r.id == "Q1")
                objective = st.probability(requirement_formula(q1).path.right)
                print(f"ring of {n}, {k} robot(s): {generator(st, args.sample)}", flush=True)
                print(f"ring of {n}, {k} robot(s): Q1 searched {search(st, objective, args.budget)}", flush=True)


if __name__ == "__main__":
    main()
