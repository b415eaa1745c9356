"""`ground_test(env, table, mode)`: does the guarantee hold in your simulator under the masks? (Modelled on
PettingZoo's `parallel_api_test`; the first thing to run after wrapping one's own simulator, docs/masks.md.)

    from amarlc.masks import ground_test, load
    report = ground_test(MyGridEnv(), load("out/search-rescue-map/masks"), "strict")   # AssertionError if not
    print(report.text())

It drives the environment through `MaskedParallelEnv` (PettingZoo, imported when called), first at random
inside the masks, then adversarially: independent tabular learners rewarded for what they incur of every
bounded quantity (relative to its bound) seek the most cost, risk and visits the masks let them reach. Every
step is accounted by the refinement rule (`rule.GridLedger` on a grid: a passage's attributes on entering it;
`rule.AbstractLedger` at the abstract level), independently of the monitor, and, when the environment
reports them (`infos[agent]["charged"]`, {quantity: what the step incurred}), by the environment's own
charges. It fails, raising `GroundTestError` (an AssertionError) with the episode's trace, when

- a mask is malformed or empty (stay not allowed, not int8 0/1, or not the observation's and the info's alike),
- the environment moves an agent where the masks cannot follow (`MaskViolation`: a move the mask forbade, a
  crossing abandoned, damage reported late; `AmbiguousMove`: a move that cannot be identified),
- the rule's account (or the environment's) of an episode exceeds a bound the masks keep every episode in
  this mode, or the masks' abstract trace accounts for less than the rule does (costs, risk, visits, damage
  draws: the ground trace would not be refined by the abstract one).

Random testing finds holes; it cannot show there are none. On a grid, `ground_explore.explore_ground` does:
it explores every ground trace of amarlc's grid under the masks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from amarlc.masks.modes import MaskMode, mask_mode
from amarlc.masks.rule import AbstractLedger, GridLedger
from amarlc.masks.table import AmbiguousMove, MaskTable, MaskViolation, load

TOLERANCE = 1e-9
TRACE_LINES = 60


class GroundTestError(AssertionError):
    """The guarantee does not hold in this environment under these masks (the message holds the trace)."""


@dataclass
class GroundReport:
    """What `ground_test` saw: per quantity (and per location's visits) the most an episode incurred, by the rule
    and by the environment's own charges (when it reports them)."""

    mode: MaskMode
    level: str
    episodes: int
    steps: int
    most: dict[str, float]
    most_visits: dict[str, int]
    most_reported: dict[str, float] = field(default_factory=dict)
    bounds: list[dict] = field(default_factory=list)  # the bounds checked, with "most"

    def text(self) -> str:
        lines = [f"ground test passed ({self.mode}, {self.level} level): {self.episodes} episodes, {self.steps:,} "
                 "steps, random then adversarial; the most an episode incurred by the rule: "
                 + ", ".join(f"{q} {v:g}" for q, v in self.most.items())]
        if self.most_reported:
            lines.append("  by the environment's own charges: " + ", ".join(f"{q} {v:g}"
                                                                            for q, v in self.most_reported.items()))
        groups: dict[tuple, list[dict]] = {}
        for b in self.bounds:
            groups.setdefault((b["requirement"], b["quantity"], b["op"], b["value"]), []).append(b)
        for (rid, quantity, op, value), bs in groups.items():
            where = " at each of " + ", ".join(b["location"] for b in bs) if bs[0].get("location") else ""
            lines.append(f"  {rid}: {quantity}{where} {op} {value:g}: most {max(b['most'] for b in bs):g}")
        return "\n".join(lines)


def ground_test(env, table: MaskTable | str | Path, mode: str = MaskMode.strict, level: str | None = None,
                episodes: int = 50, adversarial: int = 150, steps: int = 200, seed: int = 0,
                charged: str = "charged") -> GroundReport:
    """Drive `env` (a PettingZoo parallel environment, the user's own, or a `MaskedParallelEnv` around it)
    through the masks: `episodes` random episodes, then `adversarial` ones, each at most `steps` steps.
    `level`: "grid" (infos carry each agent's `cell`) or "abstract" (its `location`); by default "grid" when the
    table has a grid and the environment reports cells. `charged`: the info key of the environment's own
    charges, if it reports them. Raises GroundTestError with the offending trace; returns a GroundReport."""
    from amarlc.masks.pettingzoo import MaskedParallelEnv

    if not isinstance(table, MaskTable):
        table = load(table)
    mode = mask_mode(mode)
    if isinstance(env, MaskedParallelEnv):
        env = env.env
    if level is None:
        _, infos = env.reset(seed=seed)
        cells = all("cell" in infos.get(a, {}) for a in env.possible_agents)
        level = "grid" if table.ground_cells is not None and cells else "abstract"
    if level not in ("grid", "abstract"):
        raise ValueError("level must be 'grid' or 'abstract'")
    test = _Test(env, table, mode, level, steps, seed, charged)
    rng = np.random.default_rng(seed)
    for e in range(episodes + adversarial):
        test.episode(e, rng, adversary=e >= episodes, label=(f"random episode {e + 1} of {episodes}" if e < episodes
                                                              else f"adversarial episode {e - episodes + 1} of "
                                                                   f"{adversarial}"))
    return test.report(episodes + adversarial)


class _Test:
    def __init__(self, env, table: MaskTable, mode: MaskMode, level: str, steps: int, seed: int, charged: str):
        from amarlc.masks.pettingzoo import MaskedParallelEnv

        self.table, self.mode, self.level, self.steps, self.seed, self.key = table, mode, level, steps, seed, charged
        self.masked = MaskedParallelEnv(env, table, mode, level, on_violation="raise")
        self.ledger = GridLedger(table) if level == "grid" else AbstractLedger(table)
        kept = MaskMode.strict if mode is MaskMode.strict else MaskMode.permissive
        self.bounds = [b for b in (table.document or {}).get("bounds", [])
                       if b.get("kept", {}).get(kept) == "every episode"
                       and (b["quantity"] == "visits" or b["quantity"] in table.quantities)]
        Q = len(table.quantities)
        self.scale = np.zeros(Q)  # the adversary's reward per unit of each quantity: 1 / the tightest bound
        self.visit_scale = np.zeros(len(table.locations))
        for b in self.bounds:
            value = max(float(b["value"]), TOLERANCE)
            if b["quantity"] == "visits":
                k = table.locations.index(b["location"])
                self.visit_scale[k] = max(self.visit_scale[k], 1 / value)
            else:
                q = table.quantities.index(b["quantity"])
                self.scale[q] = max(self.scale[q], 1 / value)
        if not self.scale.any() and not self.visit_scale.any():
            self.scale[:] = 1.0
        self.Q: dict = {}
        self.n_actions = {a: int(env.action_space(a).n) for a in env.possible_agents}
        self.most = np.zeros(Q)
        self.most_visits = np.zeros(len(table.locations), dtype=int)
        self.most_reported: dict[str, float] = {}
        self.total_steps = 0

    # one episode -----------------------------------------------------------------------------------------
    def episode(self, e: int, rng: np.random.Generator, adversary: bool, label: str) -> None:
        t, masked = self.table, self.masked
        self.label, self.trace = label, []
        try:
            obs, infos = masked.reset(seed=self.seed * 100_003 + e)
        except (MaskViolation, AmbiguousMove, ValueError, KeyError) as exc:
            self.fail(f"the environment's reset cannot be followed by the masks: {exc}")
        except Exception as exc:  # noqa: BLE001 - the user's environment failed: a finding, with the trace
            self.fail(f"the environment's reset raised {type(exc).__name__}: {exc}")
        self._check_masks(obs, infos, 0)
        places = {a: self._place(a, infos[a]) for a in masked.env.possible_agents}
        self.ledger.reset(places)
        reported = {}
        for step in range(1, self.steps + 1):
            if not masked.agents:
                break
            acting = [a for a in masked.agents if a in obs]
            keys = {a: self._key(a, obs) for a in acting}
            actions = {a: self._choose(a, obs[a]["action_mask"], keys[a], rng, adversary) for a in acting}
            made = len(masked._core.moves)
            try:
                obs2, _, terms, truncs, infos = masked.step(actions)
            except (MaskViolation, AmbiguousMove) as exc:
                self.trace.append(f"step {step}: " + ", ".join(f"{a} {self._action(a, k)}" for a, k in actions.items()))
                self.fail(f"the environment did something the masks cannot follow: {exc}")
            except Exception as exc:  # noqa: BLE001 - the user's environment failed: a finding, with the trace
                self.trace.append(f"step {step}: " + ", ".join(f"{a} {self._action(a, k)}" for a, k in actions.items()))
                self.fail(f"the environment's step raised {type(exc).__name__}: {exc}")
            self.total_steps += 1
            rewards = {}
            for a in acting:
                info = infos.get(a, {})
                place = self._place(a, info)
                got = self.ledger.step(a, place, info.get("action", actions[a])) if self.level == "abstract" \
                    else self.ledger.step(a, place)
                own = info.get(self.key) if isinstance(info.get(self.key), dict) else {}
                for q, v in own.items():
                    reported[q] = reported.get(q, 0.0) + float(v)
                rewards[a] = float(got.quantities @ self.scale) + (self.visit_scale[got.visited] if got.visited >= 0
                                                                    else 0.0)
                rewards[a] += sum(float(v) * self.scale[t.quantities.index(q)] for q, v in own.items()
                                  if q in t.quantities)
                moves = [t.actions[a][j] for i, j, _ in masked._core.moves[made:] if t.agents[i] == a]
                if got.any or own and any(own.values()) or moves or self._crossed(places[a], place):
                    self.trace.append(self._line(step, a, actions[a], places[a], place, got, own, moves))
                places[a] = place
            self._check_masks(obs2, infos, step)
            self._check_episode(reported)
            if adversary:
                self._learn(acting, keys, actions, rewards, obs2, terms, truncs)
            obs = obs2
        self.most = np.maximum(self.most, self.ledger.totals)
        self.most_visits = np.maximum(self.most_visits, self.ledger.visits)
        for q, v in reported.items():
            self.most_reported[q] = max(self.most_reported.get(q, 0.0), v)

    def _crossed(self, before, after) -> bool:
        """Whether a step leaves a room or a passage (walking inside one is left out of traces)."""
        if self.level == "abstract":
            return before != after
        return self.ledger.code(before) != self.ledger.code(after)

    def _place(self, agent: str, info: dict):
        if self.level == "grid":
            if "cell" not in info:
                self.fail(f"infos[{agent!r}] has no 'cell' (the grid level needs each agent's cell in every step)")
            return tuple(int(x) for x in info["cell"])
        if "location" not in info:
            self.fail(f"infos[{agent!r}] has no 'location' (the abstract level needs it in every step)")
        return info["location"]

    # checks ---------------------------------------------------------------------------------------------
    def _check_masks(self, obs: dict, infos: dict, step: int) -> None:
        for a, o in obs.items():
            mask = o.get("action_mask") if isinstance(o, dict) else None
            where = f"{a}'s mask after step {step}"
            if not isinstance(mask, np.ndarray) or mask.dtype != np.int8 or not set(np.unique(mask)) <= {0, 1}:
                self.fail(f"{where} is not an int8 array of 0 and 1: {mask!r}")
            if not mask.any():
                self.fail(f"{where} is empty: no action is allowed")
            if mask[0] != 1:
                self.fail(f"{where} does not allow stay (action 0)")
            if not np.array_equal(mask, infos.get(a, {}).get("action_mask", mask)):
                self.fail(f"{where} differs from infos[{a!r}]['action_mask']")

    def _check_episode(self, reported: dict[str, float]) -> None:
        t, core = self.table, self.masked._core
        ledger = self.ledger
        for b in self.bounds:
            value, op = float(b["value"]), b["op"]
            accounts = []
            if b["quantity"] == "visits":
                accounts.append(("the rule", float(ledger.visits[t.locations.index(b["location"])])))
            else:
                accounts.append(("the rule", float(ledger.totals[t.quantities.index(b["quantity"])])))
                if b["quantity"] in reported:
                    accounts.append(("the environment's own charges", reported[b["quantity"]]))
            for who, x in accounts:
                if x > value + TOLERANCE or (op == "<" and x >= value - TOLERANCE):
                    where = f" at {b['location']}" if b.get("location") else ""
                    self.fail(f"{b['requirement']} ({b['quantity']}{where} {op} {value:g}) exceeded: {x:g} by {who}")
        for q, name in enumerate(t.quantities):
            if core.totals[q] < ledger.totals[q] - TOLERANCE:
                self.fail(f"the masks' abstract trace incurs {name} {core.totals[q]:g}, the rule {ledger.totals[q]:g}: "
                          "the ground trace incurs more than the abstract one, so a bound could be exceeded")
        for k, name in enumerate(t.locations):
            if core.visits[k] < ledger.visits[k]:
                self.fail(f"the masks' abstract trace visits {name} {core.visits[k]} times, the ground trace "
                          f"{ledger.visits[k]}")
        draws = sum(1 for i, j, _ in core.moves if t.action_damage[i, j] > 0)
        if draws < ledger.draws:
            self.fail(f"the ground trace was exposed to damage {ledger.draws} times, the abstract one {draws}")

    def fail(self, what: str) -> None:
        lines = self.trace
        if len(lines) > TRACE_LINES:
            lines = lines[:10] + [f"... ({len(lines) - TRACE_LINES + 10} steps)"] + lines[-(TRACE_LINES - 10):]
        rule = ("a passage's attributes are incurred on entering it" if self.level == "grid"
                else "a move's attributes are incurred when it is made")
        raise GroundTestError(f"ground test failed ({self.mode}, {self.level} level, {self.label}): {what}\n"
                              f"the rule: {rule}; the episode's steps (where an agent moved or something was "
                              "incurred):\n" + "\n".join(f"  {x}" for x in lines))

    # the drivers ----------------------------------------------------------------------------------------
    def _key(self, agent: str, obs) -> tuple:
        """What the adversary's table is indexed by: the agent's place and the monitor's state of it."""
        m = self.masked.monitor
        core = self.masked._core
        i = self.table.agent_index(agent)
        place = tuple(m.cell[agent]) if self.level == "grid" else int(core.location[i])
        extra = m.state_key(agent) if self.level == "grid" else None
        mstate = tuple(core.remaining[i].tolist()) if core.remaining is not None \
            else core.state[int(self.table.component_of[i])]
        return agent, place, extra, mstate, bool(core.damaged[i])

    def _values(self, key) -> np.ndarray:
        # optimistic: untried actions look good, so the adversary tries every one
        return self.Q.setdefault(key, np.ones(self.n_actions[key[0]]))

    def _choose(self, agent: str, mask: np.ndarray, key, rng, adversary: bool) -> int:
        allowed = np.flatnonzero(mask)
        if not adversary or rng.random() < 0.1:
            return int(rng.choice(allowed))
        q = self._values(key)
        best = allowed[q[allowed] >= q[allowed].max() - TOLERANCE]
        return int(rng.choice(best))

    def _learn(self, acting, keys, actions, rewards, obs2, terms, truncs) -> None:
        """Q-learning towards the most of every bounded quantity (each relative to its bound)."""
        for a in acting:
            q = self._values(keys[a])
            target = rewards.get(a, 0.0)
            if a in obs2 and not (terms.get(a) or truncs.get(a)):
                nxt = self._values(self._key(a, obs2))
                target += 0.95 * float(nxt[np.flatnonzero(obs2[a]["action_mask"])].max())
            q[actions[a]] += 0.5 * (target - q[actions[a]])

    # text -----------------------------------------------------------------------------------------------
    def _action(self, agent: str, k: int) -> str:
        if self.level == "grid":
            from amarlc.masks.ground import GRID_ACTIONS

            return GRID_ACTIONS[k] if 0 <= k < len(GRID_ACTIONS) else str(k)
        names = self.table.actions[agent]
        return names[k] if 0 <= k < len(names) else str(k)

    def _line(self, step, agent, k, before, after, got, own, moves) -> str:
        t = self.table
        text = f"step {step}: {agent} {self._action(agent, k)} {before} -> {after}"
        if got.passage >= 0:
            rooms = "-".join(t.locations[r] for r in t.passage_rooms[got.passage] if r >= 0)
            text += f", enters passage {got.passage} ({rooms})"
        parts = [f"{q} +{v:g}" for q, v in zip(t.quantities, got.quantities) if v]
        if got.visited >= 0:
            parts.append(f"visits {t.locations[got.visited]}")
        if parts:
            text += ": " + ", ".join(parts)
        if own and any(own.values()):
            text += "; the environment charged " + ", ".join(f"{q} +{float(v):g}" for q, v in own.items() if v)
        if moves:
            text += "; the masks' move: " + ", ".join(moves)
        return text

    def report(self, episodes: int) -> GroundReport:
        t = self.table
        bounds = []
        for b in self.bounds:
            most = float(self.most_visits[t.locations.index(b["location"])]) if b["quantity"] == "visits" \
                else float(self.most[t.quantities.index(b["quantity"])])
            bounds.append({k: b[k] for k in ("requirement", "quantity", "op", "value", "location") if k in b}
                          | {"most": most})
        return GroundReport(self.mode, self.level, episodes, self.total_steps,
                            {q: float(v) for q, v in zip(t.quantities, self.most)},
                            {x: int(v) for x, v in zip(t.locations, self.most_visits)}, dict(self.most_reported),
                            bounds)


# --- the command line: amarlc masks OUT --check-ground ENV ---------------------------------------------------


def load_environment(spec: str, table: MaskTable):
    """The environment `spec` names: `module:factory` (an importable module) or `path/to/file.py:factory`, the
    factory called with no arguments, or with the mask table when it takes one. ValueError (said for a person)
    when it cannot be loaded or is not a PettingZoo parallel environment."""
    import importlib
    import importlib.util
    import inspect

    module_name, _, factory_name = spec.rpartition(":")
    if not module_name or not factory_name or not factory_name.isidentifier():
        raise ValueError(f"--check-ground takes 'grid' or 'module:factory' (or 'file.py:factory'), not {spec!r}")
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise ValueError(f"no such file: '{module_name}'")
            loaded = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(loaded)
            loaded.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ValueError:
        raise
    except ImportError as exc:
        raise ValueError(f"cannot import {module_name!r}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - the user's module failed while loading: say so, with what it raised
        raise ValueError(f"importing {module_name!r} failed: {type(exc).__name__}: {exc}") from None
    factory = getattr(module, factory_name, None)
    if not callable(factory):
        names = sorted(n for n in dir(module) if not n.startswith("_") and callable(getattr(module, n)))
        raise ValueError(f"{module_name!r} has no callable {factory_name!r} (it has: {', '.join(names) or 'none'})")
    try:
        takes = [p for p in inspect.signature(factory).parameters.values()
                 if p.default is p.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    except (TypeError, ValueError):
        takes = []
    try:
        env = factory(table) if takes else factory()
    except Exception as exc:  # noqa: BLE001 - the user's factory failed: say so
        raise ValueError(f"{spec} failed: {type(exc).__name__}: {exc}") from None
    if not all(hasattr(env, x) for x in ("reset", "step", "possible_agents", "action_space")):
        raise ValueError(f"{spec} returned {type(env).__name__}, not a PettingZoo parallel environment")
    return env


def check_ground(table: MaskTable, spec: str) -> tuple[str, bool]:
    """What `amarlc masks OUT --check-ground SPEC` prints, and whether every check passed, in every mode the table
    offers. `grid`: amarlc's grid under the masks, explored exactly (`explore_ground`) and driven as a simulator
    (`ground_test` on `GridParallelEnv`); else the user's environment `spec` names (`load_environment`)."""
    from amarlc.masks.conformance import modes_of

    lines, ok = [], True
    if spec == "grid":
        if table.ground_cells is None:
            raise ValueError("this mask table has no grid (its domain's routes do not come from a map): name your "
                             "environment instead, as module:factory")
        from amarlc.masks.ground_explore import explore_ground
        from amarlc.masks.pettingzoo import GridParallelEnv

        lines.append("amarlc's grid under the masks, every ground trace (a proof):")
        for mode in modes_of(table):
            e = explore_ground(table, mode)
            lines.append(e.text(table))
            ok &= e.ok and all(within for _, _, within in e.bounds(table))
        make, name = (lambda: GridParallelEnv(table)), "amarlc's grid simulator (GridParallelEnv)"
    else:
        env = load_environment(spec, table)
        make, name = (lambda: env), spec
    lines.append(f"{name} under the masks, random then adversarial episodes (a test):")
    for mode in modes_of(table):
        try:
            lines.append(ground_test(make(), table, mode).text())
        except GroundTestError as exc:
            lines.append(str(exc))
            ok = False
    return "\n".join(lines), ok
