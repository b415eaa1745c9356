"""amarlc's masks at run time: what external learners import (numpy only; PettingZoo and
Gymnasium wrappers live in `amarlc.masks.pettingzoo` and `amarlc.masks.gymnasium`).

    from amarlc.masks import load
    table = load("out/search-rescue/masks/masks.json")
    monitor = table.monitor("strict")        # one per episode; monitor.reset() to start again
    mask = monitor.mask("r1")                # int8, 1 = allowed, in table.actions["r1"] order
    monitor.step("r1", "S_B")                # tell it every move made (or monitor.observe(agent, location, action))
"""

from amarlc.masks.ground import GRID_ACTIONS, GridMonitor, TableGround
from amarlc.masks.table import FORMAT, MODES, AmbiguousMove, MaskFileError, MaskTable, MaskViolation, Monitor, load

__all__ = ["FORMAT", "GRID_ACTIONS", "MODES", "AmbiguousMove", "GridMonitor", "MaskFileError", "MaskTable",
           "MaskViolation", "Monitor", "TableGround", "load"]
