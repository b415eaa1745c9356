"""Where a run's masks and bounds come from: a mission compiled for its masks (the one place the
experiments call the pipeline), a mask file's verified bounds, or the mission's own bounds.

`compile_masks` serves `amarlc train` without --masks (`run.set_up`), a sweep's missions without a
mask file (`sweep.py`, once per mission) and an adaptive run's revisions (`adapt.verify_revision`, in
a background process).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from amarlc.front.mission import Mission
from amarlc.marl.world import CheckedBound
from amarlc.masks import MaskTable


@dataclass(frozen=True)
class CompiledMasks:
    """The masks of a mission's selected policy, as the mask file would hold them, or why there are none."""

    table: MaskTable | None
    bounds: tuple[CheckedBound, ...]  # the bounds the masks keep (the file's `bounds`)
    policy: dict | None  # the file's `policy`: its ID, values and requirements
    problem: str | None  # why there are no masks (the verdict is "do not deploy", ...)

    @property
    def document(self) -> dict | None:
        """What masks.json holds."""
        return self.table.document if self.table is not None else None


def compile_masks(mission: str | Path | Mission, sources=None) -> CompiledMasks:
    """Compile and verify a mission (a file, or a Mission already read) with Storm for its selected policy's
    masks; its files through `sources` (a `front.reader.Sources`, e.g. a revised Domain value; None: the disk).
    A mistake in the mission raises (AmarlcError); a mission without masks gives the reason in `problem`."""
    from amarlc.options import CompileOptions
    from amarlc.pipeline import prepare, prepare_mission, verify
    from amarlc.synthesis.masks import masks_document

    options = CompileOptions(pictures=False)
    synthesised = verify(prepare_mission(mission, options) if isinstance(mission, Mission) else
                         prepare(mission, options, sources))
    m = synthesised.masks
    if m is None:
        return CompiledMasks(None, (), None, synthesised.mask_problem)
    table = MaskTable.from_document(masks_document(m))
    return CompiledMasks(table, tuple(_checked(b) for b in m.bounds), table.document.get("policy"), None)


def table_bounds(table: MaskTable) -> tuple[CheckedBound, ...] | None:
    """The bounds a mask table's file states it keeps (None: a table without its document, read from npz)."""
    if table.document is None:
        return None
    return tuple(CheckedBound.of(entry) for entry in table.document["bounds"])


def mission_bounds(mission) -> tuple[CheckedBound, ...]:
    """The upper bounds a mission states that masks could keep (what a run without a mask file checks)."""
    from amarlc.synthesis.masks import mission_bounds as upper_bounds

    return tuple(_checked(b) for b in upper_bounds(mission)[0])


def _checked(b) -> CheckedBound:
    """A bound of the compiler's (`synthesis.masks.MaskBound`), as the loop checks it (its value as masks.json
    states it)."""
    return CheckedBound(b.requirement, b.quantity, b.op, float(b.value), b.location)
