"""amarlc's masks at run time: what external learners import (numpy only; PettingZoo and
Gymnasium wrappers live in `amarlc.masks.pettingzoo` and `amarlc.masks.gymnasium`).

    from amarlc.masks import load
    table = load("out/search-rescue/masks/masks.json")
    monitor = table.monitor("strict")        # one per episode; monitor.reset() to start again
    mask = monitor.mask("r1")                # int8, 1 = allowed, in table.actions["r1"] order
    monitor.step("r1", "S_B")                # tell it every move made (or monitor.observe(agent, location, action))

    ground_test(my_env, table, "strict")     # the guarantee in your own simulator, under the masks (PettingZoo)

The names below load their module (and numpy) when first used, so that naming a mode (`MaskMode`,
from `amarlc.masks.modes`) costs nothing.
"""

from __future__ import annotations

import importlib

from amarlc.masks.modes import MODES, MaskMode

_MODULE_OF = {"GRID_ACTIONS": "ground", "GridMonitor": "ground", "TableGround": "ground", "FORMAT": "table",
              "AmbiguousMove": "table", "MaskFileError": "table", "MaskTable": "table", "MaskViolation": "table",
              "Monitor": "table", "load": "table", "ground_test": "ground_check", "GroundTestError": "ground_check",
              "explore_ground": "ground_explore"}


def __getattr__(name: str):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'amarlc.masks' has no attribute {name!r}")
    return getattr(importlib.import_module(f"amarlc.masks.{module}"), name)


__all__ = ["FORMAT", "GRID_ACTIONS", "MODES", "AmbiguousMove", "GridMonitor", "GroundTestError", "MaskFileError",
           "MaskMode", "MaskTable", "MaskViolation", "Monitor", "TableGround", "explore_ground", "ground_test", "load"]
