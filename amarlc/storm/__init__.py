"""The Storm backend: the only package that imports stormpy.

It parses generated PRISM/JANI text and users' model files (model_file), builds models, sparse or
symbolic (build), checks properties (check), reads policies back and re-checks them on their
induced chains (policies), and runs multi-objective queries with a time limit (multi); Storm's
answers come back as amarlc's own plain values. Storm's own WARN/ERROR lines are switched off here,
on import (they go to file descriptor 1, past Python's redirection); problems come back as
exceptions that amarlc reports in its own words. Import the names below from `amarlc.storm`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import stormpy
import stormpy.info
from stormpy.developer import LogLevel, set_log_level

from amarlc.lazy import lazy_names
from amarlc.storm.build import Built, ModelStats, TooLarge, build, build_for_policies, environment
from amarlc.storm.check import (
    CheckResult,
    StateSetProperty,
    check,
    check_over,
    deadlock_count,
    initial_state_count,
    note_deadlock_rewards,
    over_states,
    settings_for,
    state_values,
    variable_values,
)
from amarlc.storm.errors import PropertySyntaxError
from amarlc.storm.model_file import (
    ModelDescription,
    ModelFile,
    Property,
    load_model_file,
    parse_jani,
    parse_prism,
    parse_property,
    program_labels,
    program_rewards,
    program_variables,
    property_names,
)
from amarlc.storm.settings import SETTINGS, Choice, counts_state_rewards

if TYPE_CHECKING:
    from amarlc.storm.multi import (
        MULTI_SETTINGS,
        MultiAnswer,
        WeightVectorChecker,
        choice_rewards,
        each_initial_state,
        guarded_multi_queries,
        multi_queries,
        numerical_multi,
        numerical_multi_many,
        weighted_policy,
    )
    from amarlc.storm.lexicographic import Corner, lexicographic_corner, tight_choices, transitions
    from amarlc.storm.policies import (
        Policy,
        PolicyGraph,
        choice_vector,
        entry_vector,
        induced_chain,
        minimise,
        policy_graph,
        reward_vector,
        run_graph,
    )

set_log_level(LogLevel.OFF)

# Multi-objective queries and policies need numpy: they are imported on first use (PEP 562), so that a command
# that only parses (`amarlc explain`) does not load it.
_LAZY = {
    "multi": ("MULTI_SETTINGS", "MultiAnswer", "WeightVectorChecker", "choice_rewards", "each_initial_state",
              "guarded_multi_queries", "multi_queries", "numerical_multi", "numerical_multi_many", "weighted_policy"),
    "lexicographic": ("Corner", "lexicographic_corner", "tight_choices", "transitions"),
    "policies": ("Policy", "PolicyGraph", "choice_vector", "entry_vector", "induced_chain", "minimise",
                 "policy_graph", "reward_vector", "run_graph"),
}


__getattr__ = lazy_names(__name__, globals(), _LAZY)

__all__ = [
    "Built", "CheckResult", "Corner", "lexicographic_corner", "tight_choices", "transitions", "StateSetProperty",
    "check_over", "over_states",
    "ModelDescription", "ModelFile", "ModelStats", "Policy", "PolicyGraph",
    "Property", "PropertySyntaxError", "build", "build_for_policies", "check", "choice_vector", "entry_vector",
    "environment",
    "initial_state_count", "induced_chain", "load_model_file", "minimise", "MultiAnswer", "WeightVectorChecker",
    "choice_rewards", "each_initial_state", "guarded_multi_queries", "multi_queries", "numerical_multi",
    "weighted_policy",
    "numerical_multi_many", "parse_jani", "parse_prism",
    "parse_property", "policy_graph", "program_labels", "program_rewards", "program_variables",
    "property_names", "reward_vector", "run_graph", "storm_version", "TooLarge",
    "SETTINGS", "MULTI_SETTINGS", "Choice", "counts_state_rewards", "settings_for", "state_values", "deadlock_count",
    "note_deadlock_rewards", "variable_values",
]


def storm_version() -> str:
    return f"Storm {stormpy.info.storm_version()}, stormpy {stormpy.__version__}"
