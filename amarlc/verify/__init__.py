"""Stage two and a half: every requirement's property parsed by Storm (a mistake is located in the mission
file), then answered: by Storm on the model built once for all of them, or by the search engine on the
mission's graph (deterministic domains; amarlc.search) with Storm re-checking every run it reports.
Prepared -> Checked.

Which engine answers is decided before anything is built, from the model's size: a bound from its
variables, then an exact count of its states up to the limit (amarlc.search.estimate). A model over
`--max-states` or `--memory` is refused with what to change, never left to run out of memory.

By concern: values.py (Prepared, Checked, each requirement's result), source.py (the Source: what each stage
needs from the kind of input), properties.py (properties parsed, located diagnostics), engine.py (the engine
chosen, the model's size), limits.py (the limits and the memory model), multi.py (multi-objective queries,
per initial state), check.py (the checking itself).
"""

from typing import TYPE_CHECKING

from amarlc.lazy import lazy_names
from amarlc.verify.properties import STORM_WORDS, parse_requirements, requirement_property
from amarlc.verify.source import SearchInput, Source, Vocabulary
from amarlc.verify.values import (
    Checked,
    InitialValues,
    ModelSize,
    Prepared,
    Recheck,
    RequirementResult,
    SearchSession,
    StateSetValue,
    decide,
)

# The checking itself needs the search engine (numpy, networkx): imported on first use (PEP 562), so that
# `amarlc explain`, which only parses, does not load it.
_LAZY = {
    "check": ("check_requirement", "infinite_reward_note", "reachability_helpers", "state_set_helpers", "verify"),
    "engine": ("AUTO_SEARCH_FROM", "NOTICE"),
    "limits": ("LimitError", "Limits", "storm_memory_mb"),
    "multi": ("MULTI_KINDS", "is_multi", "multi_on_chain"),
}

if TYPE_CHECKING:
    from amarlc.verify.check import (
        check_requirement,
        infinite_reward_note,
        reachability_helpers,
        state_set_helpers,
        verify,
    )
    from amarlc.verify.engine import AUTO_SEARCH_FROM, NOTICE
    from amarlc.verify.limits import LimitError, Limits, storm_memory_mb
    from amarlc.verify.multi import MULTI_KINDS, is_multi, multi_on_chain


__getattr__ = lazy_names(__name__, globals(), _LAZY)


__all__ = ["AUTO_SEARCH_FROM", "Checked", "InitialValues", "LimitError", "Limits", "MULTI_KINDS", "ModelSize",
           "NOTICE", "Prepared", "Recheck", "RequirementResult", "STORM_WORDS", "SearchInput", "SearchSession",
           "Source", "StateSetValue", "Vocabulary", "check_requirement", "decide", "infinite_reward_note",
           "is_multi", "multi_on_chain", "parse_requirements", "reachability_helpers", "requirement_property",
           "state_set_helpers", "storm_memory_mb", "verify"]
