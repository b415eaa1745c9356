"""What the three examples share: the search-and-rescue mission's masks, with its task.

The examples read `masks.json` beside this file: the mask table `amarlc compile
examples/search-rescue/mission.req` writes to out/search-rescue/masks/masks.json, so they need the
masks runtime alone (`pip install ./runtime[pettingzoo]`, no Storm). `python common.py` writes it
again from the mission (needs the full amarlc); a test checks that it is what the compiler gives.

The table's `task` section (each flag's location, the visits and the completion condition the
rewards need) is written by the compiler; `task_document` builds the same section from the
mission for mask files written before the compiler wrote it.
"""

from __future__ import annotations

from pathlib import Path

from amarlc.masks import MaskTable

HERE = Path(__file__).resolve().parent
SEARCH_RESCUE = HERE.parent / "search-rescue" / "mission.req"


def condition_document(c) -> dict:
    """A mission condition (amarlc.ir.cond) as the task section writes it (docs/masks.md)."""
    from amarlc.ir.cond import AgentCount, And, FlagsCollected, Not, Or, Truth, Visited

    if isinstance(c, Truth):
        return {"true": bool(c.value)}
    if isinstance(c, Visited):
        return {"visited": c.location, "at_least": int(c.at_least)}
    if isinstance(c, FlagsCollected):
        return {"flags": list(c.flags), "at_least": int(c.at_least)}
    if isinstance(c, AgentCount) and c.what == "at":
        return {"agents": list(c.agents), "at": list(c.locations), "op": c.op, "n": int(c.n)}
    if isinstance(c, AgentCount) and c.what == "damaged":
        return {"agents": list(c.agents), "damaged": True, "op": c.op, "n": int(c.n)}
    if isinstance(c, Not):
        return {"not": condition_document(c.arg)}
    if isinstance(c, And):
        return {"all": [condition_document(x) for x in c.args]}
    if isinstance(c, Or):
        return {"any": [condition_document(x) for x in c.args]}
    raise ValueError(f"no task form for the condition {c!r}")


def task_document(mission) -> dict:
    """The mask file's `task` section of a mission: flags' locations, visits asked for, completion."""
    from amarlc.ir.cond import visit_needs

    done = mission.done_condition
    return {"flags": {f.name: f.location for f in mission.domain.flags},
            "visits": dict(sorted(visit_needs(done).items())),
            "complete": condition_document(done)}


def mission_table(mission: Path = SEARCH_RESCUE) -> MaskTable:
    """Compile the mission (no pictures) and return the selected policy's mask table, with its task."""
    from amarlc.pipeline import CompileOptions, prepare, verify
    from amarlc.synthesis.masks import masks_document

    compiled = verify(prepare(mission, CompileOptions(storm_check=False, pictures=False)))
    if compiled.masks is None:
        raise SystemExit(f"{mission}: no masks ({compiled.mask_problem})")
    doc = masks_document(compiled.masks)
    doc.setdefault("task", task_document(compiled.mission))
    return MaskTable.from_document(doc)


MASKS = HERE / "masks.json"


def table() -> MaskTable:
    """The search-and-rescue masks the examples learn in (masks.json beside this file)."""
    from amarlc.masks import load

    return load(MASKS)


if __name__ == "__main__":
    import json

    doc = mission_table().document
    MASKS.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {MASKS}")
