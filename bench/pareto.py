"""The Pareto front with policies (amarlc) against Storm's own multi(...) Pareto query, same model.

    python bench/pareto.py                    # search-rescue and map A
    python bench/pareto.py --limit 600        # seconds Storm's Pareto query may take

For each mission: amarlc's front (dichotomic weighted sums, one deterministic policy per vertex,
each evaluated on its induced chain), timed inside `amarlc pareto`; and Storm's Pareto query over
the same objectives on the same model.prism, in its own process with a time limit (it has no
scheduler for the vertices, and it cannot take the mission's P>=1 [F "done"] constraint). Model
building is excluded from both. Prints both times and their ratio.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

STORM_CHILD = textwrap.dedent("""
    import json, sys, time, stormpy
    from stormpy.developer import set_log_level, LogLevel
    set_log_level(LogLevel.OFF)
    program = stormpy.parse_prism_program(sys.argv[1])
    prop = stormpy.parse_property(sys.argv[2], program)
    model = stormpy.build_model(program, [prop])
    start = time.perf_counter()
    result = stormpy.model_checking(model, prop)
    seconds = time.perf_counter() - start
    under = result.get_under_approximation()
    print(json.dumps({"seconds": seconds, "vertices": [list(v) for v in under.vertices] if under else None}))
""")


def amarlc_front(mission: Path, timeout: float) -> dict:
    cmd = [sys.executable, "-m", "amarlc", "pareto", str(mission), "--json", "--no-storm-check"]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - start
    doc = json.loads(proc.stdout)
    return {"seconds": doc["seconds"], "wall": wall, "vertices": len(doc["vertices"]),
            "objectives": doc["objectives"]}


def storm_pareto(mission: Path, objectives: list[dict], limit: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        subprocess.run([sys.executable, "-m", "amarlc", "compile", str(mission), "-o", str(out), "--no-policies",
                        "--no-pictures"], capture_output=True, text=True, check=False)
        query = "multi(" + ", ".join(o["formula"] for o in objectives) + ")"
        try:
            proc = subprocess.run([sys.executable, "-c", STORM_CHILD, str(out / "model.prism"), query],
                                  capture_output=True, text=True, timeout=limit + 600)
        except subprocess.TimeoutExpired:
            return {"status": f"no answer within {limit:.0f} s", "query": query}
    # the limit applies to the query; building is not counted
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if not lines:
        return {"status": f"failed: {proc.stderr.strip().splitlines()[-1:] }", "query": query}
    doc = json.loads(lines[-1])
    if doc["seconds"] > limit:
        return {"status": f"answered after {doc['seconds']:.0f} s (over the {limit:.0f} s limit)", **doc,
                "query": query}
    return {"status": "ok", **doc, "query": query}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--limit", type=float, default=600, help="seconds Storm's Pareto query may take")
    ap.add_argument("missions", nargs="*", default=["examples/search-rescue/mission.req", "examples/map-a/mission.req"])
    args = ap.parse_args()
    print(f"{'mission':<40} {'amarlc front s':>14} {'vertices':>8} {'Storm multi s':>14} {'ratio':>8}")
    for m in args.missions:
        mission = ROOT / m
        ours = amarlc_front(mission, timeout=7200)
        theirs = storm_pareto(mission, ours["objectives"], args.limit)
        if theirs["status"] == "ok":
            ratio = f"{ours['seconds'] / theirs['seconds']:.2f}"
            storm_s = f"{theirs['seconds']:.2f}"
        else:
            ratio, storm_s = "-", theirs["status"]
        print(f"{m:<40} {ours['seconds']:>14.2f} {ours['vertices']:>8} {storm_s:>14} {ratio:>8}", flush=True)
        if theirs.get("vertices") is not None:
            pts = sorted(tuple(round(x, 4) for x in v) for v in theirs["vertices"])
            print(f"{'':<40} Storm's under-approximation vertices (no P>=1 constraint): {pts}")
        print(f"{'':<40} query: {theirs['query']}")


if __name__ == "__main__":
    main()
