"""The stochastic front's corner most likely to complete on Storm's whole model (`--engine sparse`): the weighted
sum with the costs at EPSILON (the extreme before) against Storm's lexicographic corner (amarlc.storm.lexicographic:
Pmax per state, the tight choices, the least cost on their sub-model, the check on the chain), same model.

    python bench/lexicographic.py             # the shortcut of issue 23, the warehouse, search-rescue with damage

Prints per mission: states and choices, how many choices are tight, each way's seconds, and each corner's
completion probability and costs (Storm's, on the chain its policy induces). Model building is excluded.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.damage_examples import with_damage  # noqa: E402

SHORTCUT = ("locations l0 l1 l2\ncost battery\nagent r0 at l0\nagents must move\n"
            "route s: l0 -> l2: battery 1, damage 0.00001\n"
            "route a: l0 -> l1: battery 6\nroute b: l1 -> l2: battery 6\nroute c: l2 -> l0: battery 1\n",
            'mission "t" uses "d.domain"\nG1: l2 shall be visited.\nG2: No location shall be visited more than 2 '
            "times.\nG3: When the mission is complete, no robot shall be in l2.\n"
            "T1: Trade off the probability of completing against battery.\n")


def missions(folder: Path) -> list[tuple[str, Path]]:
    (folder / "d.domain").write_text(SHORTCUT[0])
    (folder / "m.req").write_text(SHORTCUT[1])
    rescue = folder / "rescue"
    rescue.mkdir()
    return [("shortcut (issue 23)", folder / "m.req"),
            ("warehouse", ROOT / "examples" / "warehouse" / "mission.req"),
            ("search-rescue, damage on risky routes", with_damage("search-rescue", rescue)[0])]


def corner(name: str, path: Path) -> None:
    from amarlc.pipeline import CompileOptions, prepare
    from amarlc.synthesis import scalarisation, wanted
    from amarlc.synthesis.dichotomic import EPSILON, FrontBuilder
    from amarlc.synthesis.front import StormScalarisation
    from amarlc.verify import verify

    prepared = prepare(path, CompileOptions(engine="sparse", storm_check=False, pictures=False))
    backend = scalarisation(verify(prepared, wanted(prepared)), prepared.source.encoded)
    if not isinstance(backend, StormScalarisation) or not backend.stochastic:
        print(f"| {name} | no stochastic front on Storm's model ({type(backend).__name__}) |")
        return
    weights = [1.0] + [EPSILON] * (len(backend.objectives) - 1)
    builder = FrontBuilder(backend)
    coefficients = [w * s / x for w, s, x in zip(weights, builder.signs, builder.scale)]
    start = time.perf_counter()
    old = backend.weighted(coefficients)
    weighted = time.perf_counter() - start
    start = time.perf_counter()
    new = backend.lexicographic(0, coefficients)
    lexicographic = time.perf_counter() - start
    c = backend.corner
    stats = backend.built.stats

    def show(found) -> str:
        if found is None:
            return "none"
        return ", ".join(f"{k} {v:.6g}" for k, v in found[0].items())

    print(f"| {name} | {stats.states:,} | {stats.choices:,} | {c.tight:,} | {weighted:.3f} | {show(old)} | "
          f"{lexicographic:.3f} | {show(new)}{'' if c.policy else ' (refused: ' + c.why + ')'} |", flush=True)


def main() -> None:
    print("| mission | states | choices | tight | weighted s | weighted corner | lexicographic s "
          "| lexicographic corner |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in missions(Path(tmp)):
            corner(name, path)


if __name__ == "__main__":
    main()
