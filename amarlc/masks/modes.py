"""The modes in which a mask table applies (docs/masks.md, "The modes"): the one place their names are
declared. numpy-free, so that the command line names them without loading the runtime."""

from __future__ import annotations

from enum import StrEnum


class MaskMode(StrEnum):
    strict = "strict"  # the policy's own moves, in its order (the strict automata)
    any_order = "any-order"  # the permissive budgets, keeping every remaining crossing makeable (one trail)
    permissive = "permissive"  # per-route crossing budgets, in any order

    @property
    def budgets(self) -> bool:
        """Whether the mode reads the permissive crossing budgets (not the strict automata)."""
        return self is not MaskMode.strict


MODES = tuple(MaskMode)


def no_budgets(mode: MaskMode, reason: str = "") -> str:
    """Why a table without crossing budgets has no masks in `mode` (any-order and permissive both read them),
    said of the mode asked for."""
    text = f"this mask table has no {mode} mode"
    if mode is MaskMode.any_order:
        text += " (any-order keeps the permissive crossing budgets, and the table has none)"
    return text + (f": {reason}" if reason else "")


def mask_mode(mode: str) -> MaskMode:
    """A mode by name, or a ValueError listing the modes."""
    try:
        return MaskMode(mode)
    except ValueError:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, not {mode!r}") from None
