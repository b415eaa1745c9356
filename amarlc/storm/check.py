"""Checking one property in every initial state, Storm's failures kept as the result's error.

A model may have several initial states (a user's `init ... endinit`, or starts that are a choice):
a requirement must hold in each, so the result keeps every initial state's value (the sparse
engine) or their least and greatest (the dd engine, which gives no per-state values cheaply)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import stormpy

from amarlc.storm.build import Built
from amarlc.storm.errors import STORM_ERRORS, first_line
from amarlc.storm.model_file import Property


@dataclass(frozen=True)
class CheckResult:
    value: float | bool | None  # a number, a truth value, or None when Storm could not answer
    lower: float | None = None
    upper: float | None = None
    seconds: float = 0.0
    error: str | None = None
    initial: tuple[float | bool, ...] = ()  # the value in each initial state (sparse engine), in Storm's order
    least: float | bool | None = None  # over the initial states (False < True for truth values)
    greatest: float | bool | None = None
    states: int | None = None  # a value over a set of states (a filter): how many states the set has

    @property
    def is_infinite(self) -> bool:
        return isinstance(self.value, float) and math.isinf(self.value)


def initial_state_count(built: Built) -> int:
    """How many initial states the model has (both engines)."""
    if built.engine == "sparse":
        return len(built.model.initial_states)
    return _dd_count(built)


def _dd_count(built: Built) -> int:
    init = stormpy.parse_properties('"init"')[0]
    result = stormpy.model_checking(built.model, init, engine=stormpy.Engine.DD, environment=built.environment)
    result.filter(stormpy.create_filter_initial_states(built.model))
    return int(result.count())


def _number(bounded) -> tuple[float, float | None, float | None]:
    value = float(bounded.value) if hasattr(bounded, "value") else float(bounded)
    lower = float(bounded.lower) if getattr(bounded, "has_lower", False) else None
    upper = float(bounded.upper) if getattr(bounded, "has_upper", False) else None
    return value, lower, upper


class StateSetProperty(Property):
    """A property whose value is aggregated over a set of states (Storm's filter(op, formula, states), which
    stormpy does not apply): the formula (this property's own) checked in every state, then the least ("min"),
    greatest ("max") or plain mean ("avg") over the states where `states`, a state formula, holds. `states` must
    be built with the model (verify builds it), which also keeps every reachable state: with one property Storm
    would make its targets absorbing and leave out the states beyond them."""

    def __init__(self, prop: Property, op: str, states: Property):
        super().__init__(prop)
        self.op = op
        self.states = states


def over_states(prop: Property, op: str, states: Property) -> StateSetProperty:
    """`prop` (its formula) aggregated by `op` over the states where the state formula `states` holds."""
    if op not in ("min", "max", "avg"):
        raise ValueError(f"unknown aggregate {op!r}")
    return StateSetProperty(prop, op, states)


def check_over(built: Built, prop: StateSetProperty) -> CheckResult:
    """The least, greatest or average of the formula's value over a set of states, with the set's size (`states`);
    no value (None, no error) when the set is empty. Sparse engine only: the dd engine gives no per-state values
    cheaply."""
    start = time.perf_counter()
    if built.engine != "sparse":
        return CheckResult(None, seconds=time.perf_counter() - start,
                           error="a value over a set of states needs each state's value, which Storm's dd engine does "
                           "not give cheaply: use --engine sparse")
    try:
        where = stormpy.model_checking(built.model, prop.states, only_initial_states=False,
                                       environment=built.environment)
        members = list(where.get_truth_values_vector())
        if not members:
            return CheckResult(None, seconds=time.perf_counter() - start, states=0)
        result = stormpy.model_checking(built.model, prop, only_initial_states=False, environment=built.environment)
        if not result.is_quantitative():
            return CheckResult(None, seconds=time.perf_counter() - start,
                               error="a value over a set of states is taken of a probability or expected value")
        values = result.get_value_vector()
        each = [float(values[s]) for s in members]
        if prop.op == "min":
            value = min(each)
        elif prop.op == "max":
            value = max(each)
        else:
            value = math.fsum(each) / len(each)
        return CheckResult(value, seconds=time.perf_counter() - start, least=min(each), greatest=max(each),
                           states=len(each))
    except STORM_ERRORS as exc:
        return CheckResult(None, seconds=time.perf_counter() - start, error=first_line(exc))


def check(built: Built, prop: Property) -> CheckResult:
    """Value of one property in every initial state: `value` (with `lower`/`upper`) is the first initial
    state's (sparse) or the least (dd); `least` and `greatest` range over all of them. A StateSetProperty's value
    is its aggregate over its set of states (check_over)."""
    if isinstance(prop, StateSetProperty):
        return check_over(built, prop)
    start = time.perf_counter()
    try:
        if built.engine == "sparse":
            result = stormpy.model_checking(built.model, prop, only_initial_states=True, environment=built.environment)
            inits = list(built.model.initial_states)
            if result.is_quantitative():
                values = [_number(result[s]) for s in inits]
                value, lower, upper = values[0]
                each = tuple(v for v, _, _ in values)
                return CheckResult(value, lower, upper, time.perf_counter() - start, initial=each,
                                   least=min(each), greatest=max(each))
            each = tuple(bool(result[s]) for s in inits)
            return CheckResult(each[0], seconds=time.perf_counter() - start, initial=each, least=min(each),
                               greatest=max(each))
        result = stormpy.model_checking(built.model, prop, only_initial_states=True, engine=stormpy.Engine.DD,
                                        environment=built.environment)
        if result is None:  # e.g. conditional probabilities: the symbolic engines do not compute them
            return CheckResult(None, seconds=time.perf_counter() - start,
                               error="Storm's dd engine does not compute this formula; use --engine sparse")
        result.filter(stormpy.create_filter_initial_states(built.model))
        if result.is_quantitative():
            least, greatest = float(result.get_min()), float(result.get_max())
            return CheckResult(least, seconds=time.perf_counter() - start, least=least, greatest=greatest)
        least, greatest = bool(result.forall_true()), bool(result.exists_true())
        return CheckResult(least, seconds=time.perf_counter() - start, least=least, greatest=greatest)
    except STORM_ERRORS as exc:
        return CheckResult(None, seconds=time.perf_counter() - start, error=first_line(exc))
