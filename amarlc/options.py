"""The knobs of a compile run and their defaults, defined once (the CLI and the backend read them here)."""

from __future__ import annotations

import os
from dataclasses import dataclass

# Memory (MB) that Sylvan, the dd engine's BDD package, may reserve: Storm's own default. With 1 GB the
# thesis's map A model aborts ("BDD Unique table full"); see examples/map-a/README.md.
DD_MEMORY_MB = 4096

STORM_TIMEOUT = 60.0
"""Seconds one multi-objective query of Storm may take before amarlc stops waiting (at most: the budget
also shrinks with the model's size, see amarlc.synthesis.front)."""

ENGINES = ("auto", "sparse", "dd", "search")
"""auto: Storm's sparse engine for models up to 250,000 states, the search engine above for what it
answers (deterministic domains), Storm for the rest; sparse, dd: Storm only; search: the search engine
for what it answers, Storm for the rest."""


def machine_memory_mb() -> int:
    """The memory a run may use by default: 80 % of what the machine has available now."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(int(line.split()[1]) / 1024 * 0.8)
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**20 * 0.8)
    except (ValueError, OSError, AttributeError):
        return 4096


@dataclass(frozen=True)
class CompileOptions:
    """Every knob of a compile run. Each command-line option of the same name sets one (`--encoding`,
    `--engine`, `--max-states`, `--memory`, `--dd-memory`, `--pictures`, `--policies`, `--storm-check`, `--storm-timeout`; `amarlc masks
    --policy` sets `mask_policy`); a command offers only the options it uses. `masks` has no option: the
    commands that write a folder (compile, masks) make masks, check and pareto do not."""

    encoding: str = "compact"
    """'compact' (no more state than the mission needs) or 'thesis' (the layout of the thesis's models)."""
    engine: str = "auto"
    """'auto', 'sparse' (Storm, explicit; schedulers), 'dd' (Storm, symbolic) or 'search' (see ENGINES)."""
    max_states: int | None = None
    """The most states Storm may build (None: as many as `memory_mb` allows); counted before building."""
    memory_mb: int | None = None
    """The memory amarlc may use (None: machine_memory_mb()); a larger model is refused before it is built."""
    dd_memory_mb: int = DD_MEMORY_MB
    """Memory Sylvan may reserve for the dd engine (Storm's default; too little aborts large models)."""
    pictures: bool = True
    """Draw the abstraction graph, the Pareto front and the routes (PNG and SVG)."""
    policies: bool = True
    """Synthesise the Pareto front and its policies when the mission states a trade-off or objectives."""
    storm_check: bool = False
    """Also ask Storm's multi-objective engine whether each vertex lies on its Pareto curve and what randomised
    policies could reach (`--storm-check`). Both are cross-checks of what amarlc computed itself (a vertex of the
    weighted-sum search is optimal for its weights, so on the convex curve; the convex hull of the vertices is
    what randomisation reaches), and Storm's queries take seconds to minutes, or give no answer: asked for, not
    waited on by default."""
    storm_timeout: float = STORM_TIMEOUT
    """Seconds each of those multi-objective queries may take before amarlc stops waiting."""
    masks: bool = True
    """Turn the selected policy into masks for the learners (masks/masks.json and masks.npz)."""
    mask_policy: str | None = None
    """Make the masks from this vertex of the front instead of the selected policy."""

    @property
    def memory_limit_mb(self) -> int:
        return self.memory_mb if self.memory_mb is not None else machine_memory_mb()
