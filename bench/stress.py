"""Large inputs that once took minutes (issue 11, "Hangs and unbounded work"): how the front end and `explain`
scale with the size of a domain, measured at a size and at twice (or four times) that size in the same run.

    python bench/stress.py                 # every stress, at its issue size and smaller ones
    python bench/stress.py --only agents   # one of: lines, agents, locations
    PYTHONPATH=../old python bench/stress.py   # the same against another checkout (e.g. `git archive fe02ccb`)

Each row: the input's size, the seconds `read_mission` (parse, resolve, translate) took, the seconds all of
`amarlc explain` took in process (the encoder and Storm's parser of every formula; no model is built), the
size of the PRISM text, and the outcome (ok, or the code and first words of the error that refused it). The
ratio column is the time against the row before, over the ratio of their sizes (2x/2 is linear, 4x/2
quadratic). Run it on an idle machine for figures worth comparing; under load, say so next to them.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

MISSION = 'mission "stress" uses "stress.domain"\n{goal}\n'


def lines_domain(n: int) -> tuple[str, str]:
    """n lines: 1,000 locations in a chain, then routes repeated between them (a mutation that repeats a line);
    over syntax.MAX_LINES lines a file is refused before it is parsed."""
    locs = min(1000, n // 2)
    out = ['domain "stress"', "cost battery", "agent r0 at l0"]
    out += [f"location l{i}" for i in range(locs)]
    out += [f"route l{i} <-> l{i + 1}: battery 1" for i in range(locs - 1)]
    k = 0
    while len(out) < n:
        out.append(f"route l{k % (locs - 1)} <-> l{k % (locs - 1) + 1}: battery 1")
        k += 1
    return "\n".join(out) + "\n", "G1: l1 shall be visited."


def agents_domain(n: int) -> tuple[str, str]:
    """n interchangeable agents of one type on a four-location ring."""
    out = ['domain "stress"', "locations a b c d", "cost battery", "agent type robot"]
    out += [f"agent r{i}: robot at a" for i in range(n)]
    out += ["route a <-> b: battery 1", "route b <-> c: battery 1", "route c <-> d: battery 1",
            "route d <-> a: battery 1", "flags at c"]
    return "\n".join(out) + "\n", "G1: Every flag shall be collected."


def locations_domain(n: int) -> tuple[str, str]:
    """n locations in a chain, one agent, every location to be visited (fe02ccb grew quadratically here)."""
    out = ['domain "stress"', "cost battery", "agent r0 at l0"]
    out += [f"location l{i}" for i in range(n)]
    out += [f"route l{i} <-> l{i + 1}: battery 1" for i in range(n - 1)]
    return "\n".join(out) + "\n", "G1: Every location shall be visited."


STRESSES = {
    "lines": (lines_domain, [5_000, 10_000, 20_000, 100_000]),
    "agents": (agents_domain, [10, 25, 50, 100, 200]),
    "locations": (locations_domain, [500, 1000, 2000]),
}


def measure(make, n: int) -> tuple[float, float | None, int, str]:
    from amarlc.diagnostics import AmarlcError
    from amarlc.front.mission import read_mission
    from amarlc.options import CompileOptions
    from amarlc.pipeline import describe_model, explain

    domain, goal = make(n)
    with tempfile.TemporaryDirectory(prefix="amarlc-stress-") as tmp:
        folder = Path(tmp)
        (folder / "stress.domain").write_text(domain, encoding="utf-8")
        path = folder / "stress.req"
        path.write_text(MISSION.format(goal=goal), encoding="utf-8")
        start = time.perf_counter()
        result = read_mission(path, None, describe_model)
        front = time.perf_counter() - start
        if result.errors:
            d = result.errors[0]
            return front, None, 0, f"{d.code} {d.message[:90]}"
        start = time.perf_counter()
        try:
            prepared = explain(path, CompileOptions(pictures=False))
        except AmarlcError as exc:
            d = exc.diagnostics[0]
            return front, time.perf_counter() - start, 0, f"{d.code} {d.message[:90]}"
        return front, time.perf_counter() - start, len(prepared.prism_text or ""), "ok"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=list(STRESSES))
    args = ap.parse_args()
    for name, (make, sizes) in STRESSES.items():
        if args.only and name != args.only:
            continue
        print(f"{name}: {make.__doc__}")
        print(f"  {'size':>8} {'front s':>8} {'explain s':>10} {'ratio':>6} {'PRISM bytes':>12}  outcome")
        last = None
        for n in sizes:
            front, full, size, outcome = measure(make, n)
            total = front + (full or 0.0)
            ratio = f"{total / last[1]:.1f}x" if last else ""
            ratio = f"{ratio}/{n / last[0]:.0f}" if last else ""
            print(f"  {n:>8} {front:>8.2f} {'-' if full is None else f'{full:.2f}':>10} {ratio:>6} {size:>12,}  "
                  f"{outcome}", flush=True)
            last = (n, total)


if __name__ == "__main__":
    main()
