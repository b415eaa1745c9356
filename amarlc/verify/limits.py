"""Limits, and the memory model behind them: a model over `--max-states` or `--memory` is refused before it is
built, with what to change, never left to run out of memory."""

from __future__ import annotations

import os
from dataclasses import dataclass

from amarlc.diagnostics import UserError
from amarlc.ir.english import plural
from amarlc.options import CompileOptions
from amarlc.search import engine as search
from amarlc.search.estimate import Size, relaxed_size
from amarlc.verify.values import Prepared

# Memory Storm's sparse engine needs, per state and per choice (deterministic models: a choice is a
# transition), building and checking; measured on infiltration, map C and map A (5.3 GB for map A's
# 7.7 M states and 48.8 M choices). Choice labels and state valuations (for policies) need FULL_FACTOR
# times as much (map A: 14 GB).
SPARSE_BYTES_PER_STATE = 100
SPARSE_BYTES_PER_CHOICE = 100
FULL_FACTOR = 2.6
BASE_MB = 600  # Python, Storm and numba themselves
DD_OVERHEAD_MB = 1024  # beyond Sylvan's own table (--dd-memory)
COUNT_BYTES_PER_STATE = 24  # the state count's own memory (amarlc.search.estimate)
STORM_MAX_STATES = 2**32 - 2  # the most states Storm's explicit builder explores (its limit is a 32-bit count)


class LimitError(UserError):
    """The model is too large for the limits (--max-states, --memory): refused before it is built."""

    code = "E0702"


class MemoryOptionError(UserError):
    """`--memory` above what the machine has: a limit the machine cannot keep is no limit."""

    code = "E0703"


def machine_total_mb() -> int | None:
    """The machine's physical memory in MB (None: unknown)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) // 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**20)
    except (ValueError, OSError, AttributeError):
        return None


@dataclass(frozen=True)
class Limits:
    memory_mb: int
    max_states: int  # for Storm's whole model
    given: str = "default"  # which option set the state limit: "--max-states", "--memory" or the default

    @staticmethod
    def of(options: CompileOptions) -> Limits:
        total = machine_total_mb()
        if options.memory_mb is not None and total is not None and options.memory_mb > total:
            raise MemoryOptionError(f"--memory {options.memory_mb:,} MB is more than this machine has "
                                    f"({total:,} MB)", hint=f"give at most --memory {total:,}, or leave it out (the "
                                    "default is 80 % of the memory available)")
        memory = options.memory_limit_mb
        per_state = SPARSE_BYTES_PER_STATE + 4 * SPARSE_BYTES_PER_CHOICE
        states = min(options.max_states or max(1, (memory - BASE_MB) * 2**20 // per_state), STORM_MAX_STATES)
        given = "--max-states" if options.max_states else ("--memory" if options.memory_mb is not None else "default")
        return Limits(memory, states, given)

    def states_words(self) -> str:
        """What allows `max_states`, in the words of the option the user gave."""
        if self.given == "--max-states":
            return f"--max-states allows ({self.max_states:,})"
        if self.given == "--memory":
            return f"--memory {self.memory_mb:,} MB allows for Storm's model ({plural(self.max_states, 'state')})"
        return (f"the memory available allows for Storm's model ({self.max_states:,} states in {self.memory_mb:,} MB, "
                "80 % of what is available; --memory and --max-states set other limits)")

    def memory_words(self) -> str:
        if self.given == "default":
            return f"the memory available allows ({self.memory_mb / 1024:.1f} GB, 80 % of it; --memory sets another)"
        return f"--memory allows ({self.memory_mb / 1024:.1f} GB)"

    def build_cap(self, size: Size, full: bool) -> int:
        """The most states Storm's sparse build may explore: `max_states`, and for a model whose size is known only
        within a range (counted without damage), no more than `memory_mb` holds with policies' labels too."""
        if size.at_least is None or not full:
            return self.max_states
        per_state = (SPARSE_BYTES_PER_STATE + 4 * SPARSE_BYTES_PER_CHOICE) * FULL_FACTOR
        return max(1, min(self.max_states, int((self.memory_mb - BASE_MB) * 2**20 // per_state)))

    @property
    def search_budget(self) -> int:
        return max(100_000, (self.memory_mb - BASE_MB) * 2**20 // search.BYTES_PER_STATE)


def storm_memory_mb(size: Size, engine: str, full: bool, dd_memory_mb: int) -> int:
    """Memory Storm would need for the whole model (MB), from its size."""
    if engine == "dd":
        return dd_memory_mb + DD_OVERHEAD_MB + BASE_MB
    states = size.best
    choices = size.choices if size.choices is not None else 4 * states
    need = states * SPARSE_BYTES_PER_STATE + choices * SPARSE_BYTES_PER_CHOICE
    if full:
        need *= FULL_FACTOR
    return int(need / 2**20) + BASE_MB


def advice(prepared: Prepared, searchable: bool, needs_storm: dict[str, str]) -> str:
    """What to change, for a model that is too large; `searchable`: the search engine takes the mission."""
    tips = prepared.source.size_advice()
    if prepared.options.encoding == "thesis":
        tips.append("use the compact encoding (the default)")
    if searchable:
        by_reason: dict[str, list[str]] = {}
        for rid, why in needs_storm.items():
            by_reason.setdefault(why, []).append(rid)
        gaps = "; ".join(f"{', '.join(rids)} need{'s' if len(rids) == 1 else ''} Storm ({why})"
                         for why, rids in by_reason.items())
        searched = prepared.options.engine == "search" or any("its budget" in why for why in needs_storm.values())
        if searched and needs_storm:
            tips.append(f"the search engine answered what it could; {gaps}")
            if any("its budget" in why for why in needs_storm.values()):
                tips.append("more --memory gives the search a larger budget")
        elif needs_storm:
            tips.append(f"`--engine search` answers the other requirements without building the model; {gaps}")
        elif prepared.options.engine != "search":
            tips.append("use `--engine search`, which answers every requirement without building the model")
    tips.append("or raise --max-states / --memory if the machine has room")
    return "; ".join(tips)


def over_limits(size: Size, engine: str, full: bool, limits: Limits, dd_memory_mb: int) -> bool:
    return size.best > limits.max_states or storm_memory_mb(size, engine, full, dd_memory_mb) > limits.memory_mb


def refined(prepared: Prepared, size: Size, engine: str, full: bool, limits: Limits) -> Size:
    """A stochastic model's size known only from its variables, over the limits: counted without damage
    (amarlc.search.estimate.relaxed_size) before it is refused."""
    if engine != "sparse" or size.states is not None or size.more_than is not None or size.without_damage \
            or not over_limits(size, engine, full, limits, prepared.options.dd_memory_mb):
        return size
    mission = prepared.mission
    if mission.domain is None or not mission.domain.has_damage:
        return size
    counted = relaxed_size(mission, prepared.encoding, limits.max_states, size.bound)
    return size if counted is None else counted


def check_limits(prepared: Prepared, searchable: bool, size: Size, engine: str, full: bool, limits: Limits,
                 needs_storm: dict[str, str]) -> Size:
    """Refuse a whole model that would not fit, before Storm builds it; the size it was judged by (a stochastic
    model's static bound refined by a count without damage)."""
    size = refined(prepared, size, engine, full, limits)
    # counted without damage: refused when the count alone is over the limits; else Storm builds it, stopped at
    # `Limits.build_cap` states (the bound above the count is loose by up to 2^d, the count is not)
    judged = size if size.at_least is None else Size(size.at_least, size.at_least)
    why = []
    if engine == "sparse":
        if size.states is None and size.more_than is not None:
            why.append(f"it has {size.text()}, more than {limits.states_words()}")
        elif judged.best > limits.max_states:
            why.append(f"it has {size.text()}, more than {limits.states_words()}")
        need = storm_memory_mb(judged, engine, full, prepared.options.dd_memory_mb)
        if not why and need > limits.memory_mb:
            why.append(f"Storm's sparse engine would need about {need / 1024:.1f} GB for its {size.text()}, more "
                       f"than {limits.memory_words()}")
    else:
        need = storm_memory_mb(size, engine, full, prepared.options.dd_memory_mb)
        if need > limits.memory_mb:
            why.append(f"the dd engine reserves {prepared.options.dd_memory_mb} MB (--dd-memory), more than --memory "
                       f"allows ({limits.memory_mb} MB) with what amarlc needs besides")
    if why:
        raise LimitError(f"the model is too large to build: {'; '.join(why)}",
                         hint=advice(prepared, searchable, needs_storm))
    return size
