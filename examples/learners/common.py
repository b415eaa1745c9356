"""What the three examples share: the search-and-rescue mission's masks, with its task.

The examples read `masks.json` beside this file: the mask table `amarlc compile
examples/search-rescue/mission.req` writes to out/search-rescue/masks/masks.json, so they need the
masks runtime alone (`pip install ./runtime[pettingzoo]`, no Storm). `python common.py` writes it
again from the mission (needs the full amarlc); a test checks that it is what the compiler gives.

The table's `task` section (each flag's location, the visits and the completion condition the
rewards need) is written by the compiler (`amarlc.synthesis.masks.task_document`).
"""

from __future__ import annotations

from pathlib import Path

from amarlc.masks import MaskTable

HERE = Path(__file__).resolve().parent
SEARCH_RESCUE = HERE.parent / "search-rescue" / "mission.req"


def mission_table(mission: Path = SEARCH_RESCUE) -> MaskTable:
    """Compile the mission (no pictures) and return the selected policy's mask table, with its task."""
    from amarlc.pipeline import CompileOptions, prepare, verify
    from amarlc.synthesis.masks import masks_document

    compiled = verify(prepare(mission, CompileOptions(storm_check=False, pictures=False)))
    if compiled.masks is None:
        raise SystemExit(f"{mission}: no masks ({compiled.mask_problem})")
    return MaskTable.from_document(masks_document(compiled.masks))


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
