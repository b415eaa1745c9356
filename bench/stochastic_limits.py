"""How tight the size estimate of a stochastic model is: the static bound, the count without damage (at least n, at
most n x 2^d states) and Storm's own count, on the patrol ring with `damage 0.02` on its risky routes (issue 23),
and the warehouse example's front.

    python bench/stochastic_limits.py                # ring of 8 points, 1 and 2 robots, Storm's count for 1
    python bench/stochastic_limits.py --storm 2      # Storm's count up to 2 robots (minutes, GBs)
    python bench/stochastic_limits.py --robots 1 2 3 --points 8 12

Storm's count is `amarlc check --json --engine sparse` in its own process (states, seconds, peak memory); the
estimate runs in this process. Before issue 23 a stochastic model was judged by its static bound alone.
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
sys.path.insert(0, str(ROOT))

from amarlc.encode.mdp import encode  # noqa: E402
from amarlc.front.mission import load_mission  # noqa: E402
from amarlc.search.estimate import relaxed_size, static_bound  # noqa: E402
from bench.scale import damage_family as ring  # noqa: E402


def storm_count(mission: Path, timeout: float) -> tuple[str, float, float]:
    """Storm's states, the seconds and the peak MB of `amarlc check` in its own process."""
    start = time.perf_counter()
    cmd = ["/usr/bin/time", "-f", "%M", sys.executable, "-m", "amarlc", "check", str(mission), "--json",
           "--engine", "sparse"]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return f"over {timeout:.0f} s", timeout, float("nan")
    seconds = time.perf_counter() - start
    peak = float(p.stderr.strip().splitlines()[-1]) / 1024 if p.stderr.strip() else float("nan")
    if p.returncode not in (0, 1):
        return f"exit {p.returncode}", seconds, peak
    return f"{json.loads(p.stdout)['model']['states']:,}", seconds, peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, nargs="+", default=[8])
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--storm", type=int, default=1, help="Storm's count for teams up to this size")
    ap.add_argument("--timeout", type=float, default=900)
    args = ap.parse_args()
    print("## Stochastic patrol ring (damage 0.02 on the risky routes): size estimates\n")
    print(f"{'points':>6} {'robots':>6} {'static bound':>14} {'without damage':>15} {'estimate bound':>15} "
          f"{'est. s':>7} {'Storm states':>14} {'Storm s':>8} {'peak MB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.points:
            for k in args.robots:
                path = ring(n, k, Path(tmp))
                m = load_mission(path)
                bound = static_bound(encode(m, "compact"), m)
                start = time.perf_counter()
                size = relaxed_size(m, "compact", 10**9, bound)
                seconds = time.perf_counter() - start
                states, storm_s, peak = ("-", float("nan"), float("nan"))
                if k <= args.storm:
                    states, storm_s, peak = storm_count(path, args.timeout)
                low = f"{size.at_least:,}" if size is not None and size.at_least is not None else "-"
                high = f"{size.bound:,}" if size is not None else "-"
                print(f"{n:>6} {k:>6} {bound:>14,} {low:>15} {high:>15} {seconds:>7.1f} {states:>14} "
                      f"{storm_s:>8.1f} {peak:>8.0f}", flush=True)
    print("\nStorm's states lie between the count without damage and its bound (x 2^robots); before issue 23 the "
          "static bound alone decided, against --max-states.")


if __name__ == "__main__":
    main()
