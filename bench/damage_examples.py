"""The shipped examples with damage on their risky doors (issue 23): `amarlc check` on infiltration and search-rescue
as shipped and with `, damage <risk>` on every route that has a risk (the thesis: risk is the probability of
damage), each in its own process, in the same run; the goal is the variant within 3 times the time of the
example as shipped.

    python bench/damage_examples.py                  # both examples, once each
    python bench/damage_examples.py --repeat 3       # the least of 3 runs each (under load)

The variant keeps the example's mission: its rows "until the mission is complete" become infinite (damage makes
completion uncertain) and its verdicts change; what is compared is the time and memory of answering it.
bench/scale.py prints this table after the patrol tables.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.scale import amarlc, measure  # noqa: E402

EXAMPLES = {"infiltration": ("infiltration.domain", "mission.req"),
            "search-rescue": ("search-rescue.domain", "mission.req")}


def with_damage(example: str, folder: Path) -> tuple[Path, int]:
    """A copy of the example whose risky routes can damage a robot with the probability of their risk; the mission
    path and how many routes got damage."""
    domain, mission = EXAMPLES[example]
    src = ROOT / "examples" / example
    for f in (domain, mission):
        shutil.copy(src / f, folder / f)
    text = (folder / domain).read_text()
    risky = re.compile(r"^(route .*\brisk (\d*\.?\d+))\s*$")
    lines, n = [], 0
    for line in text.splitlines():
        m = risky.match(line)
        if m and "damage" not in line:
            line, n = f"{m.group(1)}, damage {m.group(2)}", n + 1
        lines.append(line)
    (folder / domain).write_text("\n".join(lines) + "\n")
    return folder / mission, n


def _row(m: dict) -> tuple[str, float | None]:
    if m["rc"] not in (0, 1):
        return ("time limit" if m["timed_out"] else f"exit {m['rc']}: {m['stderr'].strip().splitlines()[-1:]}"), None
    doc = json.loads(m["stdout"])
    model = doc["model"]
    states = f"{model['states']:,} states" if model.get("states") is not None else "states not built"
    values = ", ".join(f"{r['id']} {r['value']:.6g}" if isinstance(r["value"], float) else f"{r['id']} {r['value']}"
                       for r in doc["requirements"] if r.get("value") is not None)
    engines = sorted({r.get("engine") or "" for r in doc["requirements"]} - {""})
    return f"{states} ({model.get('engine', '?')}; {', '.join(engines)}); {values}", m["seconds"]


def damage_examples(timeout: float, repeat: int = 1) -> None:
    print(f"## Infiltration and search-rescue with damage on their risky doors (limit {timeout:.0f} s)\n")
    print(f"{'example':<14} {'variant':<22} {'seconds':>8} {'CPU s':>7} {'peak MB':>8}  states (engine); values")
    with tempfile.TemporaryDirectory() as tmp:
        for example in EXAMPLES:
            folder = Path(tmp) / example
            folder.mkdir()
            mission, routes = with_damage(example, folder)
            shipped = ROOT / "examples" / example / EXAMPLES[example][1]
            best: dict[str, tuple[dict, str, float | None]] = {}
            for _ in range(repeat):
                for variant, path in (("as shipped", shipped), (f"damage on {routes} routes", mission)):
                    m = measure(amarlc("check", str(path), "--json"), timeout)
                    text, seconds = _row(m)
                    if variant not in best or (seconds is not None and (best[variant][2] is None
                                                                        or seconds < best[variant][2])):
                        best[variant] = (m, text, seconds)
            for variant, (m, text, _) in best.items():
                print(f"{example:<14} {variant:<22} {m['seconds']:>8.1f} {m['cpu']:>7.1f} {m['peak_mb']:>8.0f}  {text}",
                      flush=True)
            (ma, _, a), (mb, _, b) = best.values()
            if a and b:
                cpu = mb["cpu"] / ma["cpu"] if ma["cpu"] else float("nan")
                print(f"{example:<14} {'ratio':<22} {b / a:>8.2f} {cpu:>7.2f} {'':>8}  "
                      f"{'within' if max(b / a, cpu) <= 3 else 'outside'} the goal (3 times the time as shipped)",
                      flush=True)
    print(f"\nload average {os.getloadavg()[0]:.1f} (seconds: wall time, CPU s: the process's user and system time, "
          f"less disturbed by other load; the least of {repeat} run(s) each by wall time)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    damage_examples(args.timeout, args.repeat)


if __name__ == "__main__":
    main()
