"""Loading a mask file and following it during an episode (numpy only: no compiler, no Storm).

A `MaskTable` holds, per agent, its fixed action order (index 0 is "stay", then its routes),
the strict automata and the permissive budgets as arrays. A `Monitor` is one episode: tell it
every abstract move (or every location an agent is in) and ask it which actions are allowed
now, as `int8` arrays (1 = allowed), which is what Gymnasium's `Discrete.sample(mask=...)`,
PettingZoo's `action_mask` and maskable policy-gradient learners take.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from amarlc.masks.modes import MaskMode, mask_mode, no_budgets
from amarlc.masks.trail import one_trail

FORMAT = "amarlc-masks/1"
OUTCOMES = ("ok", "damaged")


class MaskFileError(ValueError):
    """A file is not a readable `amarlc-masks/1` table (missing, damaged, or another format)."""


class MaskViolation(RuntimeError):
    """An agent made a move its mask did not allow: the verified guarantee no longer holds."""


class AmbiguousMove(ValueError):
    """A move given by its two locations when the agent has several routes between them (two hallways, two
    doors): the monitor cannot tell which was taken, and guessing could under-count risk and costs."""


@dataclass
class Component:
    """One strict automaton: its agents (indices into the table's agents) and its tables."""

    agents: np.ndarray  # (k,) int
    initial: int
    allowed: np.ndarray  # (states, k, A) int8
    next: np.ndarray  # (states, k, A, 2) int32, -1 where there is no successor


class MaskTable:
    """The masks of one policy, as arrays. Build with `load(path)` (a .json or .npz file)."""

    def __init__(self, arrays: dict[str, np.ndarray], document: dict | None = None):
        self.document = document
        a = {k: np.asarray(v) for k, v in arrays.items()}
        self._arrays = a
        if str(a["format"]) != FORMAT:
            raise ValueError(f"not an {FORMAT} mask table (format {str(a['format'])!r})")
        self.agents: list[str] = [str(x) for x in a["agents"]]
        self.locations: list[str] = [str(x) for x in a["locations"]]
        self.quantities: list[str] = [str(x) for x in a["quantities"]]
        self.action_count = a["action_count"].astype(int)
        self.actions: dict[str, list[str]] = {
            name: [str(x) for x in a["actions"][i, : self.action_count[i]]] for i, name in enumerate(self.agents)}
        self.action_source = a["action_source"]
        self.action_target = a["action_target"]
        self.action_quantity = a["action_quantity"]
        self.action_damage = a["action_damage"]
        self.action_passage = a["action_passage"]
        self.start = a["agent_start"]
        self.components: list[Component] = []
        for k in range(int(a["strict_count"])):
            self.components.append(Component(a[f"strict_{k}_agents"], int(a[f"strict_{k}_initial"]),
                                             a[f"strict_{k}_allowed"], a[f"strict_{k}_next"]))
        self.component_of = a["strict_component"]
        self.column_of = a["strict_column"]
        self.factored = bool(a["strict_factored"])
        self.budget = a["permissive_budget"] if "permissive_budget" in a else None
        self.ground_cells = a["ground_cells"] if "ground_cells" in a else None
        self.passage_rooms = a["ground_passage_rooms"] if "ground_passage_rooms" in a else None

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_document(cls, doc: dict) -> "MaskTable":
        """The arrays of an `amarlc-masks/1` document (the JSON file's content)."""
        if doc.get("format") != FORMAT:
            raise ValueError(f"not an {FORMAT} document (format {doc.get('format')!r})")
        agents = doc["agents"]
        locations = doc["locations"]
        loc = {name: i for i, name in enumerate(locations)}
        quantities = doc["quantities"]
        n, A, Q = len(agents), max(len(x["actions"]) for x in agents), len(quantities)
        names = np.full((n, A), "", dtype=object)
        source = np.full((n, A), -1, dtype=np.int32)
        target = np.full((n, A), -1, dtype=np.int32)
        quantity = np.zeros((n, A, Q))
        damage = np.zeros((n, A))
        passage = np.full((n, A), -1, dtype=np.int32)
        index: list[dict[str, int]] = []
        for i, agent in enumerate(agents):
            index.append({})
            for j, act in enumerate(agent["actions"]):
                names[i, j] = act["name"]
                index[i][act["name"]] = j
                if "from" in act:
                    source[i, j], target[i, j] = loc[act["from"]], loc[act["to"]]
                    for q, qname in enumerate(quantities):
                        quantity[i, j, q] = act["risk"] if qname == "risk" else act["costs"].get(qname, 0.0)
                    damage[i, j] = act.get("damage", 0.0)
                    passage[i, j] = act.get("passage", -1)
        agent_index = {x["name"]: i for i, x in enumerate(agents)}
        arrays: dict[str, np.ndarray] = {
            "format": np.array(FORMAT),
            "agents": np.array([x["name"] for x in agents]),
            "agent_types": np.array([x["type"] for x in agents]),
            "agent_start": np.array([loc[x["start"]] for x in agents], dtype=np.int32),
            "locations": np.array(locations),
            "quantities": np.array(quantities),
            "actions": names.astype(str),
            "action_count": np.array([len(x["actions"]) for x in agents], dtype=np.int32),
            "action_source": source, "action_target": target, "action_quantity": quantity,
            "action_damage": damage, "action_passage": passage,
        }
        strict = doc["strict"]
        component_of = np.zeros(n, dtype=np.int32)
        column_of = np.zeros(n, dtype=np.int32)
        for k, comp in enumerate(strict["components"]):
            members = [agent_index[a] for a in comp["agents"]]
            S = len(comp["states"])
            allowed = np.zeros((S, len(members), A), dtype=np.int8)
            nxt = np.full((S, len(members), A, 2), -1, dtype=np.int32)
            allowed[:, :, 0] = 1  # stay
            for c, i in enumerate(members):
                component_of[i], column_of[i] = k, c
                name = comp["agents"][c]
                nxt[:, c, 0, :] = np.arange(S)[:, None]  # staying changes nothing
                for s, state in enumerate(comp["states"]):
                    for act in state["allowed"].get(name, []):
                        allowed[s, c, index[i][act]] = 1
                    for act, succ in state["next"].get(name, {}).items():
                        for o, outcome in enumerate(OUTCOMES):
                            if outcome in succ:
                                nxt[s, c, index[i][act], o] = succ[outcome]
            arrays[f"strict_{k}_agents"] = np.array(members, dtype=np.int32)
            arrays[f"strict_{k}_initial"] = np.array(comp["initial"], dtype=np.int32)
            arrays[f"strict_{k}_allowed"] = allowed
            arrays[f"strict_{k}_next"] = nxt
        arrays["strict_count"] = np.array(len(strict["components"]), dtype=np.int32)
        arrays["strict_component"] = component_of
        arrays["strict_column"] = column_of
        arrays["strict_factored"] = np.array(bool(strict["factored"]))
        perm = doc["permissive"]
        if perm.get("available"):
            budget = np.zeros((n, A), dtype=np.int32)
            budget[:, 0] = -1  # stay: no budget
            for name, routes in perm["budgets"].items():
                i = agent_index[name]
                for route, count in routes.items():
                    budget[i, index[i][route]] = count
            arrays["permissive_budget"] = budget
        ground = doc.get("ground")
        if ground and ground.get("kind") == "grid":
            arrays["ground_cells"] = np.array(ground["cells"], dtype=np.int32)
            P = len(ground["passages"])
            width = max([len(p["rooms"]) for p in ground["passages"]] + [1])
            rooms = np.full((P, width), -1, dtype=np.int32)
            for k, p in enumerate(ground["passages"]):
                rooms[k, : len(p["rooms"])] = [loc[r] for r in p["rooms"]]
            arrays["ground_passage_rooms"] = rooms
        return cls(arrays, doc)

    @classmethod
    def from_arrays(cls, arrays) -> "MaskTable":
        return cls({k: arrays[k] for k in arrays})

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything as arrays (what masks.npz holds)."""
        return dict(self._arrays)

    # -- questions ----------------------------------------------------------------------------

    def agent_index(self, agent: str) -> int:
        try:
            return self.agents.index(agent)
        except ValueError:
            raise KeyError(f"no agent {agent!r} in this mask table (agents: {', '.join(self.agents)})") from None

    def action_index(self, agent: str, action: str | int) -> int:
        if isinstance(action, (int, np.integer)):
            if not 0 <= int(action) < self.action_count[self.agent_index(agent)]:
                raise KeyError(f"{agent} has no action {int(action)} (it has {len(self.actions[agent])})")
            return int(action)
        try:
            return self.actions[agent].index(action)
        except ValueError:
            raise KeyError(f"{agent} has no action {action!r}") from None

    def routes(self, agent: str, source: str, target: str, passage: int | None = None,
               name: str | None = None) -> list[int]:
        """The action indices of every route of the agent from source to target (through `passage`, for maps;
        named `name` in the domain, as `route h5: C <-> I` names h5)."""
        i = self.agent_index(agent)
        s, t = self.locations.index(source), self.locations.index(target)
        return [j for j in range(1, self.action_count[i])
                if self.action_source[i, j] == s and self.action_target[i, j] == t
                and (passage is None or self.action_passage[i, j] == passage)
                and (name is None or self.actions[agent][j] == f"{source}_{target}_{name}")]

    def route_between(self, agent: str, source: str, target: str, passage: int | None = None,
                      name: str | None = None) -> int:
        """The action index of the agent's one route from source to target. Raises MaskViolation when there is
        none, AmbiguousMove when there are several (say which: by action, passage or name)."""
        hits = self.routes(agent, source, target, passage, name)
        if not hits:
            named = f" named {name}" if name is not None else ""
            raise MaskViolation(f"{agent} has no route from {source} to {target}{named}")
        if len(hits) > 1:
            raise AmbiguousMove(
                f"{agent} has {len(hits)} routes from {source} to {target} "
                f"({', '.join(self.actions[agent][j] for j in hits)}): the two locations do not say which it took; "
                f"tell the monitor the action (monitor.step(agent, action), monitor.observe(agent, location, "
                f"action=...), or infos[agent][\"action\"] from the environment)")
        return hits[0]

    def describe(self) -> str:
        """The masks, readably, per agent (what `amarlc masks --show` prints)."""
        lines = []
        doc = self.document or {}
        if doc:
            pol = doc["policy"]
            vals = ", ".join(f"{k} {v:g}" for k, v in sorted(pol["values"].items()))
            lines.append(f"masks of policy {pol['id']} ({vals}) for {doc['mission']['name']!r}")
        joint = None if self.factored else (doc.get("strict", {}).get("joint") or "one team automaton, turn by turn")
        for i, agent in enumerate(self.agents):
            acts = self.actions[agent]
            lines.append(f"{agent} (starts at {self.locations[self.start[i]]}); actions: "
                         + ", ".join(f"{j} {a}" for j, a in enumerate(acts)))
            if self.factored:
                lines.append("  strict:     " + self._strict_text(i))
            if self.budget is not None:
                spent = [f"{acts[j]} x{self.budget[i, j]}" for j in range(1, len(acts)) if self.budget[i, j] > 0]
                lines.append("  permissive: " + (", ".join(spent) + " (any order)" if spent else "stays"))
        if joint:
            lines.append(f"strict (joint): {joint}")
            comp = self.components[0]
            for s in range(len(comp.allowed)):
                for c, i in enumerate(comp.agents):
                    agent = self.agents[i]
                    for j in np.flatnonzero(comp.allowed[s, c, 1:]) + 1:
                        succ = [f"{o} -> {comp.next[s, c, j, k]}" for k, o in enumerate(OUTCOMES)
                                if comp.next[s, c, j, k] >= 0]
                        lines.append(f"  state {s}: {agent} {self.actions[agent][j]} ({', '.join(succ)})")
        if doc.get("permissive", {}).get("available") is False:
            lines.append(f"permissive: not available: {doc['permissive']['reason']}")
        if doc.get("bounds"):
            lines.append("bounds the masks keep (the most any episode inside them can accumulate):")
            groups: dict[tuple, list[dict]] = {}
            for b in doc["bounds"]:
                groups.setdefault((b["requirement"], b["quantity"], b["op"], b["value"]), []).append(b)
            for (rid, quantity, op, value), bs in groups.items():
                where = ""
                if bs[0].get("location"):
                    where = " at " + (bs[0]["location"] if len(bs) == 1 else "each of " + ", ".join(
                        b["location"] for b in bs))
                worst = []
                for mode in bs[0]["worst_case"]:
                    ws = [b["worst_case"][mode] for b in bs]
                    worst.append(f"{mode} {'unbounded' if None in ws else f'{max(ws):g}'}")
                kept = sorted({f"{m}: {v}" for b in bs for m, v in b["kept"].items()})
                lines.append(f"  {rid}: {quantity}{where} {op} {value:g}; most: {', '.join(worst)}; "
                             f"kept ({', '.join(kept)})")
        if doc.get("not_kept"):
            lines.append("not kept by masks alone:")
        for nk in doc.get("not_kept", []):
            lines.append(f"  {nk['requirement']}: {nk['why']}")
        return "\n".join(lines)

    def _strict_text(self, i: int) -> str:
        comp = self.components[self.component_of[i]]
        c = self.column_of[i]
        agent = self.agents[i]
        # a single run reads as a sequence; branching (damage) as states
        seq, s, seen = [], comp.initial, set()
        while s not in seen:
            seen.add(s)
            moves = np.flatnonzero(comp.allowed[s, c, 1:]) + 1
            if len(moves) != 1:
                break
            j = moves[0]
            seq.append(self.actions[agent][j])
            if comp.next[s, c, j, 1] >= 0:
                seq.append("(branches on damage)")
                break
            s = int(comp.next[s, c, j, 0])
        return (", then ".join(seq) + ", then stay") if seq else "stays"

    def monitor(self, mode: str = MaskMode.strict) -> "Monitor":
        return Monitor(self, mode)

    def __repr__(self) -> str:
        return f"MaskTable(agents={self.agents}, components={len(self.components)}, factored={self.factored})"


class Monitor:
    """One episode under the masks: `mask(agent)`, then `step(agent, action)` for every move made."""

    def __init__(self, table: MaskTable, mode: str = MaskMode.strict):
        mode = mask_mode(mode)
        if mode.budgets and table.budget is None:
            raise ValueError(no_budgets(mode, (table.document or {}).get("permissive", {}).get("reason", "")))
        self.table = table
        self.mode = mode
        # any-order: the check applies to agents whose budgets are one walk from their start
        self.live = [mode is MaskMode.any_order and one_trail(table.action_source[i], table.action_target[i],
                                                       table.budget[i], int(table.start[i]), len(table.locations))
                     for i in range(len(table.agents))]
        self.reset()

    def reset(self) -> None:
        t = self.table
        self.state = [c.initial for c in t.components]
        self.location = t.start.astype(int).copy()
        self.damaged = np.zeros(len(t.agents), dtype=bool)
        self.remaining = t.budget.copy() if t.budget is not None else None
        self.totals = np.zeros(len(t.quantities))
        self.visits = np.zeros(len(t.locations), dtype=int)
        self.moves: list[tuple[int, int, bool]] = []  # the episode's abstract trace: (agent, action, damaged)

    def _mask_of(self, i: int) -> np.ndarray:
        t = self.table
        A = t.action_count[i]
        if self.damaged[i]:
            out = np.zeros(A, dtype=np.int8)
        elif self.mode is MaskMode.strict:
            comp = t.components[t.component_of[i]]
            out = comp.allowed[self.state[t.component_of[i]], t.column_of[i], :A].copy()
        else:
            here = t.action_source[i, :A] == self.location[i]
            out = (here & (self.remaining[i, :A] > 0)).astype(np.int8)
            if self.live[i]:
                for j in np.flatnonzero(out[1:]) + 1:
                    left = self.remaining[i].copy()
                    left[j] -= 1
                    out[j] = one_trail(t.action_source[i], t.action_target[i], left, int(t.action_target[i, j]),
                                       len(t.locations))
        out[0] = 1  # staying is always allowed: no mask is ever empty
        return out

    def mask(self, agent: str) -> np.ndarray:
        """The agent's allowed actions now, as int8 (1 = allowed), in the table's action order."""
        return self._mask_of(self.table.agent_index(agent))

    def masks(self) -> dict[str, np.ndarray]:
        return {a: self._mask_of(i) for i, a in enumerate(self.table.agents)}

    def step(self, agent: str, action: str | int, damaged: bool = False) -> None:
        """The agent took `action` (index or name; "stay" or 0 is no move); `damaged`: it arrived damaged."""
        t = self.table
        i = t.agent_index(agent)
        j = t.action_index(agent, action)
        if j == 0:
            return
        if not self._mask_of(i)[j]:
            raise MaskViolation(f"{agent} may not take {t.actions[agent][j]} now "
                                f"(allowed: {', '.join(self.allowed_names(agent))})")
        if self.mode is MaskMode.strict:
            k = t.component_of[i]
            nxt = t.components[k].next[self.state[k], t.column_of[i], j, int(damaged)]
            if nxt < 0:
                raise MaskViolation(f"{agent} arrived {'damaged' if damaged else 'unharmed'} after "
                                    f"{t.actions[agent][j]}, which the policy's runs never do")
            self.state[k] = int(nxt)
        else:
            self.remaining[i, j] -= 1
        self.location[i] = t.action_target[i, j]
        self.damaged[i] = bool(damaged)
        self.totals += t.action_quantity[i, j]
        self.visits[t.action_target[i, j]] += 1
        self.moves.append((i, j, bool(damaged)))

    def moved(self, agent: str, source: str, target: str, damaged: bool = False, passage: int | None = None) -> None:
        """The agent went from one location to another; the route is found from the two (and the passage), which
        must leave only one (AmbiguousMove otherwise: use `step` or `observe(..., action=...)`)."""
        self.step(agent, self.table.route_between(agent, source, target, passage), damaged)

    def observe(self, agent: str, location: str, damaged: bool = False, action: str | int | None = None) -> None:
        """The agent is now in `location`; a change of location is a move. `action` (index or name) is the
        action it took, which identifies the move exactly; without it the two locations must, and two routes
        between them (two hallways) raise AmbiguousMove."""
        t = self.table
        i = t.agent_index(agent)
        here = t.locations[self.location[i]]
        if location == here:
            return
        if action is None:
            self.moved(agent, here, location, damaged)
            return
        j = t.action_index(agent, action)
        goes = (t.locations[t.action_source[i, j]], t.locations[t.action_target[i, j]]) if j else None
        if goes != (here, location):
            what = "does not move" if goes is None else f"goes from {goes[0]} to {goes[1]}"
            raise MaskViolation(f"{agent} went from {here} to {location}, but the action it took, "
                                f"{t.actions[agent][j]}, {what}")
        self.step(agent, j, damaged)

    def allowed_names(self, agent: str) -> list[str]:
        m = self.mask(agent)
        return [a for a, ok in zip(self.table.actions[agent], m) if ok]

    def total(self, quantity: str) -> float:
        """What the episode has accumulated so far of a cost or of "risk"."""
        return float(self.totals[self.table.quantities.index(quantity)])


def load(path: str | Path) -> MaskTable:
    """A mask table from masks.json, masks.npz, or the output folder (or its masks/ folder) holding them.

    Raises MaskFileError (a ValueError) when there is none or it is not a valid table."""
    p = Path(path)
    if p.is_dir():
        for candidate in (p / "masks.json", p / "masks" / "masks.json", p / "masks.npz", p / "masks" / "masks.npz"):
            if candidate.exists():
                p = candidate
                break
        else:
            raise MaskFileError(f"no masks.json or masks.npz in '{path}'")
    try:
        if p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                return MaskTable.from_arrays({k: z[k] for k in z.files})
        return MaskTable.from_document(json.loads(p.read_text(encoding="utf-8")))
    except MaskFileError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        raise MaskFileError(f"'{path}' is not an amarlc mask file: {type(exc).__name__}: {exc}") from None
