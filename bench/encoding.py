"""States, build and check seconds of the two encodings, on map A and on a patrol family.

    python bench/encoding.py                 # map A and the family with 2..5 robots
    python bench/encoding.py --family-only   # skip map A (its thesis model has 13 M states)
    python bench/encoding.py --timeout 600   # per-run limit in seconds
    python bench/encoding.py --examples      # both encodings on every bundled example (values compared)

Each configuration runs `amarlc check --json` in its own process, so memory and time do not
leak between runs; a run that exceeds the limit is reported as such. The family: n identical
robots start at p0 of a six-point ring with two chords; every point must be visited at least
twice (no cap, so counters saturate). It shows how the compact encoding's merging of
interchangeable agents grows with n where the thesis layout multiplies by 6 per robot.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

FAMILY_ROUTES = [("p0", "p1", 2), ("p1", "p2", 2), ("p2", "p3", 2), ("p3", "p4", 2), ("p4", "p5", 2),
                 ("p5", "p0", 2), ("p0", "p3", 3), ("p1", "p4", 3)]


def family(n: int, folder: Path) -> Path:
    lines = ['domain "patrol family"', "locations p0 p1 p2 p3 p4 p5", "kind patrol point: p0 p1 p2 p3 p4 p5",
             "zone hot: p2", "cost battery", "agent type robot"]
    lines += [f"agent r{i}: robot at p0" for i in range(n)]
    lines += [f"route {a} <-> {b}: battery {c}" + (", risk 0.05" if "p2" in (a, b) else "") for a, b, c in FAMILY_ROUTES]
    (folder / f"family{n}.domain").write_text("\n".join(lines) + "\n")
    mission = folder / f"family{n}.req"
    mission.write_text(f'mission "patrol family, {n} robots" uses "family{n}.domain"\n'
                       "G1: Every patrol point shall be visited at least 2 times.\n"
                       'R1: PCTL R{"battery"}min=? [F "done"]\n'
                       'R2: PCTL R{"risk"}min=? [F "done"]\n')
    return mission


def run(mission: Path, encoding: str, engine: str, timeout: float) -> dict:
    cmd = [sys.executable, "-m", "amarlc", "check", str(mission), "--json", "--encoding", encoding,
           "--engine", engine, "--dd-memory", "4096"]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"status": f"timeout after {timeout:.0f} s"}
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        return {"status": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"}
    doc = json.loads(proc.stdout)
    checks = {r["id"]: r for r in doc["requirements"]}
    return {
        "status": "ok",
        "states": doc["model"]["states"],
        "build": doc["model"]["build_seconds"],
        "check": sum(r["check_seconds"] for r in doc["requirements"]),
        "wall": wall,
        "values": {k: v["value"] for k, v in checks.items() if k.startswith("R")},
    }


def row(label: str, encoding: str, engine: str, r: dict) -> str:
    if r["status"] != "ok":
        return f"{label:<28} {encoding:<8} {engine:<7} {r['status']}"
    values = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in r["values"].items())
    return (f"{label:<28} {encoding:<8} {engine:<7} {r['states']:>12,} {r['build']:>9.2f} {r['check']:>9.2f}"
            f" {r['wall']:>9.2f}  {values}")


def compare_examples(timeout: float) -> None:
    """The compact and the thesis encodings on every example with a domain: states and values."""
    print(f"{'example':<40} {'compact states':>15} {'thesis states':>15}  same values")
    for mission in sorted((ROOT / "examples").glob("*/*.req")):
        if "uses model" in mission.read_text() or mission.name == "mission-3-visits.req":
            continue  # no encoding to compare; map C's full mission does not build (see its README)
        label = f"{mission.parent.name}/{mission.name}"
        engines = {"compact": "sparse", "thesis": "dd" if mission.parent.name == "map-a" else "sparse"}
        runs = {e: run(mission, e, engines[e], timeout) for e in engines}
        a, b = runs["compact"], runs["thesis"]
        if a["status"] != "ok" or b["status"] != "ok":
            print(f"{label:<40} {a.get('states', a['status'])!s:>15} {b.get('states', b['status'])!s:>15}")
            continue
        same = a["values"].keys() == b["values"].keys() and all(
            abs(float(a["values"][k]) - float(b["values"][k])) < 1e-6 for k in a["values"]
            if isinstance(a["values"][k], (int, float)))
        print(f"{label:<40} {a['states']:>15,} {b['states']:>15,}  {same}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--family-only", action="store_true")
    ap.add_argument("--robots", type=int, nargs="*", default=[2, 3, 4, 5])
    ap.add_argument("--examples", action="store_true", help="compare the encodings on every bundled example")
    args = ap.parse_args()
    if args.examples:
        compare_examples(args.timeout)
        return
    print(f"{'model':<28} {'encoding':<8} {'engine':<7} {'states':>12} {'build s':>9} {'check s':>9} {'wall s':>9}  values")
    if not args.family_only:
        mission = ROOT / "examples" / "map-a" / "mission.req"
        for encoding, engine in (("compact", "sparse"), ("compact", "dd"), ("thesis", "dd")):
            print(row("map A", encoding, engine, run(mission, encoding, engine, args.timeout)), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.robots:
            mission = family(n, Path(tmp))
            results = {}
            for encoding in ("compact", "thesis"):
                results[encoding] = run(mission, encoding, "sparse", args.timeout)
                print(row(f"patrol family, {n} robots", encoding, "sparse", results[encoding]), flush=True)
            a, b = results["compact"], results["thesis"]
            if a["status"] == b["status"] == "ok":
                same = all(abs(a["values"][k] - b["values"][k]) < 1e-6 for k in a["values"])
                print(f"{'':<28} states thesis/compact = {b['states'] / a['states']:.1f}, "
                      f"build thesis/compact = {b['build'] / max(a['build'], 1e-3):.1f}, same values: {same}",
                      flush=True)


if __name__ == "__main__":
    main()
