"""Checking one property in every initial state, Storm's failures kept as the result's error.

A model may have several initial states (a user's `init ... endinit`, or starts that are a choice):
a requirement must hold in each, so the result keeps every initial state's value (the sparse
engine) or their least and greatest (the dd engine, which gives no per-state values cheaply)."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

import stormpy

from amarlc.ir.pctl import reward_operator
from amarlc.storm.build import Built
from amarlc.storm.errors import STORM_ERRORS, first_line
from amarlc.storm.model_file import Property
from amarlc.storm.settings import SOUND_ABSOLUTE, TIME_PRECISION, Choice, choose, model_type

SMALL = 1e-6  # with an absolute error of 1e-12, a value below this has fewer than six sure digits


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
    settings: str = "sound"  # the solver settings that answered (amarlc.storm.settings)
    caveat: str = ""  # what the value's precision is when Storm cannot promise its usual one (said with the value)

    @property
    def is_infinite(self) -> bool:
        return isinstance(self.value, float) and math.isinf(self.value)


def initial_state_count(built: Built) -> int:
    """How many initial states the model has (both engines)."""
    if built.engine == "sparse":
        return len(built.model.initial_states)
    return _dd_count(built)


def _dd_count(built: Built, label: str = "init") -> int:
    prop = stormpy.parse_properties(f'"{label}"')[0]
    result = stormpy.model_checking(built.model, prop, engine=stormpy.Engine.DD, environment=built.environment)
    if label == "init":
        result.filter(stormpy.create_filter_initial_states(built.model))
    return int(result.count())


DEADLOCK_SECONDS = 10.0  # the symbolic build that reads deadlock states' rewards (it hung on a model with no command)


def note_deadlock_rewards(built: Built, description) -> None:
    """Find out, once per model, the greatest state reward that each reward structure gives a state without any
    command (a deadlock): Storm's explicit builder completes such a state with a self-loop and gives it no reward,
    whatever the structure says; its symbolic builder keeps the reward, so the structure's value there is read
    from a symbolic build (the hybrid engine's I=0, the state rewards, over the "deadlock" states), in a forked
    process given DEADLOCK_SECONDS (Storm's hybrid engine did not return on a model without any command). Unknown
    (None) when that fails: the caveat then says the value may leave a reward out."""
    if "deadlock_rewards" in built._cache:
        return
    rewards: dict[str, float] | None = {}
    names = list(built.model.reward_models) if built.engine == "sparse" else []
    if names and _deadlocks(built):
        kind = model_type(built.model)
        rewards = _forked(lambda: _symbolic_rewards(description, names, "max" if kind in ("mdp", "ma") else ""),
                          DEADLOCK_SECONDS)
    built._cache["deadlock_rewards"] = rewards


def _symbolic_rewards(description, names: list[str], op: str) -> dict[str, float]:
    props = stormpy.parse_properties(";".join([f'{reward_operator(n)}{op}=? [I=0]' for n in names] + ['"deadlock"']),
                                     description)
    env = stormpy.environments.sound()
    env.dd().sylvan().maximal_memory = 512
    symbolic = stormpy.build_symbolic_model(description, props, environment=env)
    where = stormpy.model_checking(symbolic, props[-1], engine=stormpy.Engine.HYBRID, environment=env)
    out = {}
    for name, prop in zip(names, props):
        result = stormpy.model_checking(symbolic, prop, engine=stormpy.Engine.HYBRID, environment=env)
        result.filter(where)
        out[name] = float(result.get_max())
    return out


def _forked(work, seconds: float):
    """work()'s value, computed in a forked process that is killed after `seconds`; None if it fails or runs over."""
    import multiprocessing as mp  # here: a command that checks nothing (explain) does not load it

    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)

    def run() -> None:
        try:
            child.send(work())
        except Exception:  # noqa: BLE001 - any failure is "not known"
            child.send(None)

    proc = ctx.Process(target=run, daemon=True)
    proc.start()
    try:
        value = parent.recv() if parent.poll(seconds) else None
    except EOFError:  # the process died without a word
        value = None
    proc.kill()
    proc.join(1)
    return value


def _deadlocks(built: Built) -> int:
    if "deadlocks" not in built._cache:  # counted once per model
        built._cache["deadlocks"] = deadlock_count(built)
    return built._cache["deadlocks"]


def deadlock_count(built: Built) -> int:
    """How many states of the model had no behaviour (Storm's "deadlock" label): Storm completes each with a
    self-loop and, by its builder's convention, gives it no state reward, whatever the reward structure says."""
    if built.engine == "sparse":
        labeling = built.model.labeling
        return labeling.get_states("deadlock").get_number_of_set_bits() if "deadlock" in labeling.get_labels() else 0
    try:
        return _dd_count(built, "deadlock")
    except STORM_ERRORS:
        return 0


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


def settings_for(built: Built, prop: Property) -> Choice:
    """The solver settings that answer `prop` on this model (amarlc.storm.settings.choose)."""
    count = _deadlocks(built) if built.engine == "sparse" else 0  # the symbolic builder keeps their rewards
    return choose(model_type(built.model), str(prop.get_raw_formula()), built.engine, count,
                  built._cache.get("deadlock_rewards"))


def _choice(built: Built, prop: Property, settings: str | None) -> Choice:
    """amarlc's choice, or the settings named (bench/settings.py compares them: Storm's value is then asked for even
    where amarlc refuses it)."""
    choice = settings_for(built, prop)
    return choice if settings is None else Choice(settings, choice.caveat)


def state_values(built: Built, prop: Property, settings: str | None = None) -> list[float | bool]:
    """The property's value in every state of a sparse model (Storm's errors pass through)."""
    settings = settings or settings_for(built, prop).settings
    result = stormpy.model_checking(built.model, prop, only_initial_states=False,
                                    environment=built.settings_environment(settings))
    if result is None:
        raise RuntimeError(_no_result(built))
    if result.is_quantitative():
        return [float(v) for v in result.get_value_vector()]
    return [bool(result[s]) for s in range(built.model.nr_states)]


def _small(choice: Choice, values) -> str:
    """The choice's caveat, and with an absolute error bound one for a value too small for six sure digits."""
    caveats = [choice.caveat] if choice.caveat else []
    if choice.settings == SOUND_ABSOLUTE and any(0 < abs(v) < SMALL for v in values if isinstance(v, float)):
        caveats.append(f"a value below {SMALL:g}: Storm's error bound here is {TIME_PRECISION} absolute, so it has "
                       "fewer than six sure digits")
    return "; ".join(caveats)


def _no_result(built: Built) -> str:
    kind = {"dtmc": "a DTMC", "mdp": "an MDP", "ctmc": "a CTMC", "ma": "a Markov automaton"}.get(
        model_type(built.model), "this model")
    return f"Storm gives no result for this formula on {kind}"


def variable_values(built: Built, name: str) -> list:
    """A variable's value in every state of a model built with its valuations (`build(..., full=True)`)."""
    m = built.model
    return [(json.loads(str(m.state_valuations.to_json(s))) or {}).get(name) for s in range(m.nr_states)]


def check_over(built: Built, prop: StateSetProperty, settings: str | None = None) -> CheckResult:
    """The least, greatest or average of the formula's value over a set of states, with the set's size (`states`);
    no value (None, no error) when the set is empty. Sparse engine only: the dd engine gives no per-state values
    cheaply."""
    start = time.perf_counter()
    choice = _choice(built, prop, settings)
    said = {"settings": choice.settings, "caveat": choice.caveat}
    if choice.refused:
        return CheckResult(None, seconds=0.0, error=choice.refused, **said)
    if built.engine != "sparse":
        return CheckResult(None, seconds=time.perf_counter() - start,
                           error="a value over a set of states needs each state's value, which Storm's dd engine does "
                           "not give cheaply: use --engine sparse", **said)
    try:
        where = stormpy.model_checking(built.model, prop.states, only_initial_states=False,
                                       environment=built.environment)
        members = list(where.get_truth_values_vector())
        if not members:
            return CheckResult(None, seconds=time.perf_counter() - start, states=0, **said)
        result = stormpy.model_checking(built.model, prop, only_initial_states=False,
                                        environment=built.settings_environment(choice.settings))
        if result is None:
            return CheckResult(None, seconds=time.perf_counter() - start, error=_no_result(built), **said)
        if not result.is_quantitative():
            return CheckResult(None, seconds=time.perf_counter() - start,
                               error="a value over a set of states is taken of a probability or expected value", **said)
        values = result.get_value_vector()
        each = [float(values[s]) for s in members]
        if prop.op == "min":
            value = min(each)
        elif prop.op == "max":
            value = max(each)
        else:
            value = math.fsum(each) / len(each)
        return CheckResult(value, seconds=time.perf_counter() - start, least=min(each), greatest=max(each),
                           states=len(each), **said)
    except STORM_ERRORS as exc:
        return CheckResult(None, seconds=time.perf_counter() - start, error=first_line(exc), **said)


def check(built: Built, prop: Property, settings: str | None = None) -> CheckResult:
    """Value of one property in every initial state: `value` (with `lower`/`upper`) is the first initial
    state's (sparse) or the least (dd); `least` and `greatest` range over all of them. A StateSetProperty's value
    is its aggregate over its set of states (check_over). The solver settings are those `settings_for` chooses
    for the property, unless `settings` names others (bench/settings.py compares them)."""
    if isinstance(prop, StateSetProperty):
        return check_over(built, prop, settings)
    choice = _choice(built, prop, settings)
    said = {"settings": choice.settings, "caveat": choice.caveat}
    if choice.refused:
        return CheckResult(None, error=choice.refused, **said)
    env = built.settings_environment(choice.settings)
    start = time.perf_counter()
    try:
        if built.engine == "sparse":
            result = stormpy.model_checking(built.model, prop, only_initial_states=True, environment=env)
            if result is None:  # e.g. an instantaneous reward on a Markov automaton: Storm gives no result
                return CheckResult(None, seconds=time.perf_counter() - start, error=_no_result(built), **said)
            inits = list(built.model.initial_states)
            if result.is_quantitative():
                values = [_number(result[s]) for s in inits]
                value, lower, upper = values[0]
                each = tuple(v for v, _, _ in values)
                said["caveat"] = _small(choice, each)
                return CheckResult(value, lower, upper, time.perf_counter() - start, initial=each,
                                   least=min(each), greatest=max(each), **said)
            each = tuple(bool(result[s]) for s in inits)
            return CheckResult(each[0], seconds=time.perf_counter() - start, initial=each, least=min(each),
                               greatest=max(each), **said)
        result = stormpy.model_checking(built.model, prop, only_initial_states=True, engine=stormpy.Engine.DD,
                                        environment=env)
        if result is None:  # e.g. conditional probabilities: the symbolic engines do not compute them
            return CheckResult(None, seconds=time.perf_counter() - start,
                               error="Storm's dd engine does not compute this formula; use --engine sparse", **said)
        result.filter(stormpy.create_filter_initial_states(built.model))
        if result.is_quantitative():
            least, greatest = float(result.get_min()), float(result.get_max())
            said["caveat"] = _small(choice, (least, greatest))
            return CheckResult(least, seconds=time.perf_counter() - start, least=least, greatest=greatest, **said)
        least, greatest = bool(result.forall_true()), bool(result.exists_true())
        return CheckResult(least, seconds=time.perf_counter() - start, least=least, greatest=greatest, **said)
    except STORM_ERRORS as exc:
        return CheckResult(None, seconds=time.perf_counter() - start, error=first_line(exc), **said)
