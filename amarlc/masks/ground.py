"""Masks on low-level actions: free inside a location, and entering a passage commits the move through it.

The refinement rule (docs/masks.md, "Ground level"): a passage's attributes (its route's costs, risk and
damage) are incurred when an agent enters it, so entering a passage is the abstract move. It is allowed only
when the abstract mask allows a move from the agent's location through that passage, and it is reported to
the `Monitor` then (which checks and advances the masks; damage is drawn then). An agent in a passage may
then stay, walk inside the passage or enter the move's target room; stepping back into the room it came
from (or into any other room) is forbidden, since the model has no aborted crossing: a ground trace inside
the masks is a sequence of the model's moves whose costs, risk and damage draws are the ground's, and so
keeps every bound the masks keep.

For a grid map the mask file carries the cells (room index, wall, or passage), so no parser is needed.
Actions are, in this order: stay, up, down, left, right. An agent's abstract location is the room it is in,
or, in a passage, the target of the move it committed to. Where a passage joins more than two rooms and the
mask allows moves to several of them, entering commits the first of them in the agent's action order.

For other low-level worlds, `TableGround` takes the user's own table from low-level states to locations
and a successor function, with the same rule: a corridor (states between locations, one connected group,
or the states `route_of` names for one route) is a passage.

A move is always identified exactly: on the grid by its passage, in a `TableGround` by the corridor the
agent enters (`route_of`) or, when that is not given, by the locations the corridor joins, which must then
leave one route to each (two hallways between the same rooms raise `AmbiguousMove`).
"""

from __future__ import annotations

from typing import Callable, Hashable, Mapping, Sequence

import numpy as np

from amarlc.masks.modes import MaskMode
from amarlc.masks.table import AmbiguousMove, MaskTable, MaskViolation, Monitor

GRID_ACTIONS = ("stay", "up", "down", "left", "right")
DELTAS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))
WALL = -1


def _late_damage(agent: str) -> MaskViolation:
    return MaskViolation(f"{agent} was reported damaged without entering a passage: damage is drawn when an agent "
                         "enters a passage (the move is committed then) and must be reported in that step")


class GridMonitor:
    """One episode on the grid: `observe(agent, cell)` after every step, `mask(agent)` before it.

    `committed[agent]` is the move (an action index of the table) of an agent in a passage, None in a room."""

    actions = GRID_ACTIONS

    def __init__(self, table: MaskTable, mode: str = MaskMode.strict,
                 starts: Mapping[str, tuple[int, int]] | None = None):
        if table.ground_cells is None:
            raise ValueError("this mask table has no grid (its domain's routes do not come from a map)")
        self.table = table
        self.cells = table.ground_cells
        self.monitor = Monitor(table, mode)
        doc_starts = ((table.document or {}).get("ground") or {}).get("starts", {})
        self.starts = {a: tuple(starts[a]) if starts and a in starts else tuple(doc_starts[a]) for a in table.agents}
        # (agent, source room, passage) -> the moves through it, in the agent's action order; passage -1: a
        # route of the domain between two rooms that is not one of the map's passages
        self.through: dict[tuple[int, int, int], list[int]] = {}
        for i in range(len(table.agents)):
            for j in range(1, table.action_count[i]):
                key = (i, int(table.action_source[i, j]), int(table.action_passage[i, j]))
                self.through.setdefault(key, []).append(j)
        self.reset()

    def reset(self, cells: Mapping[str, tuple[int, int]] | None = None) -> None:
        """A new episode, every agent at its start cell (or at `cells`, which must be in its start room)."""
        self.monitor.reset()
        self.cell = {a: tuple(int(x) for x in (cells or {}).get(a, self.starts[a])) for a in self.table.agents}
        self.committed: dict[str, int | None] = dict.fromkeys(self.table.agents)
        for i, agent in enumerate(self.table.agents):
            code, start = self.code(self.cell[agent]), int(self.table.start[i])
            if code != start:
                where = "a wall" if code == WALL else "a passage" if code <= -2 else self.table.locations[code]
                raise ValueError(f"{agent} starts at {self.cell[agent]}, in {where}, but the masks start it in "
                                 f"{self.table.locations[start]}")

    def code(self, cell) -> int:
        r, c = cell
        if not (0 <= r < self.cells.shape[0] and 0 <= c < self.cells.shape[1]):
            return WALL
        return int(self.cells[r, c])

    def entry(self, agent: str, passage: int) -> int | None:
        """The move entering `passage` now commits the agent to: the first move from its location through the
        passage that its mask allows (None: entering it is not allowed)."""
        i = self.table.agent_index(agent)
        moves = self.through.get((i, int(self.monitor.location[i]), passage), ())
        if not moves:
            return None
        abstract = self.monitor.mask(agent)
        return next((j for j in moves if abstract[j]), None)

    def _direct(self, agent: str, room: int) -> int | None:
        """An allowed route of the domain from the agent's room into a neighbouring room with no passage."""
        i = self.table.agent_index(agent)
        hits = [j for j in self.through.get((i, int(self.monitor.location[i]), -1), ())
                if self.table.action_target[i, j] == room]
        if len(hits) > 1:
            names = ", ".join(self.table.actions[agent][j] for j in hits)
            raise AmbiguousMove(f"{agent} has {len(hits)} routes into {self.table.locations[room]} with no passage "
                                f"({names})")
        return hits[0] if hits and self.monitor.mask(agent)[hits[0]] else None

    def mask(self, agent: str) -> np.ndarray:
        """int8 over (stay, up, down, left, right)."""
        t = self.table
        i = t.agent_index(agent)
        out = np.zeros(len(GRID_ACTIONS), dtype=np.int8)
        out[0] = 1
        if self.monitor.damaged[i]:
            return out
        here = int(self.monitor.location[i])
        cur = self.cell[agent]
        cur_code = self.code(cur)
        j = self.committed[agent]
        entries: dict[int, bool] = {}
        for k, (dr, dc) in enumerate(DELTAS[1:], start=1):
            code = self.code((cur[0] + dr, cur[1] + dc))
            if code == WALL:
                out[k] = 1  # bumping into a wall changes nothing
            elif j is not None:  # in a passage, committed: inside it, or on into the move's target
                out[k] = code == cur_code or code == int(t.action_target[i, j])
            elif code >= 0:
                out[k] = code == here or self._direct(agent, code) is not None
            else:
                p = -2 - code
                if p not in entries:
                    entries[p] = self.entry(agent, p) is not None
                out[k] = entries[p]
        return out

    def masks(self) -> dict[str, np.ndarray]:
        return {a: self.mask(a) for a in self.table.agents}

    def observe(self, agent: str, cell: tuple[int, int], damaged: bool = False) -> None:
        """The agent is now at `cell` (`damaged`: it was damaged in this step); entering a passage is the
        abstract move (checked), leaving it is only into that move's target."""
        t = self.table
        cell = tuple(int(x) for x in cell)
        code = self.code(cell)
        if code == WALL:
            raise MaskViolation(f"{agent} is in a wall at {cell}")
        i = t.agent_index(agent)
        here = int(self.monitor.location[i])
        j = self.committed[agent]
        hurt_now = bool(damaged) and not self.monitor.damaged[i]
        if code <= -2:
            p = -2 - code
            if j is not None:
                if int(t.action_passage[i, j]) != p:
                    raise MaskViolation(f"{agent} went from one passage into another at {cell}")
                if hurt_now:
                    raise _late_damage(agent)
            else:
                j = self.entry(agent, p)
                if j is None:
                    rooms = "-".join(t.locations[r] for r in t.passage_rooms[p] if r >= 0)
                    raise MaskViolation(f"{agent} entered the passage at {cell} ({rooms}) from {t.locations[here]}, "
                                        f"but its mask allows no move through it (allowed: "
                                        f"{', '.join(self.monitor.allowed_names(agent))})")
                self.monitor.step(agent, j, damaged)
                self.committed[agent] = j
        elif j is not None:
            if code != here:
                raise MaskViolation(f"{agent} entered the passage of {t.actions[agent][j]} and left it into "
                                    f"{t.locations[code]}: a crossing once begun goes on into "
                                    f"{t.locations[here]}")
            if hurt_now:
                raise _late_damage(agent)
            self.committed[agent] = None
        elif code != here:
            move = self._direct(agent, code)
            if move is None:
                raise MaskViolation(f"{agent} reached {t.locations[code]} from {t.locations[here]} without a route")
            self.monitor.step(agent, move, damaged)
        elif hurt_now:
            raise _late_damage(agent)
        self.cell[agent] = cell

    def state_key(self, agent: str):
        """What the grid monitor holds of the agent beyond its cell and the abstract `Monitor`: its move in a
        passage."""
        return self.committed[agent]

    def snapshot(self) -> tuple:
        """Everything the monitor holds, to `restore` later (what exploring the ground level needs)."""
        m = self.monitor
        return (dict(self.cell), dict(self.committed), list(m.state), m.location.copy(), m.damaged.copy(),
                None if m.remaining is None else m.remaining.copy(), m.totals.copy(), m.visits.copy(), list(m.moves))

    def restore(self, snap: tuple) -> None:
        m = self.monitor
        cell, committed, state, location, damaged, remaining, totals, visits, moves = snap
        self.cell, self.committed = dict(cell), dict(committed)
        m.state, m.location, m.damaged = list(state), location.copy(), damaged.copy()
        m.remaining = None if remaining is None else remaining.copy()
        m.totals, m.visits, m.moves = totals.copy(), visits.copy(), list(moves)


class TableGround:
    """Low-level masks for any discrete world, from the user's table of states to locations.

    `location_of[state]` names the location of every low-level state (None: between locations, e.g. a
    corridor); `successor(state, action)` is where an action leads. A corridor is a passage: the corridor
    states connected to each other (by some action, either way), or those `route_of` gives the same route
    name (`h5` for `route h5: C <-> I`), where two routes join the same locations. Entering a corridor from a
    location is the abstract move through it (allowed when the mask allows one; then committed); in it an
    agent may stay in the corridor or enter the move's target. An action that leads from a location straight
    into another location is the move between them.
    """

    def __init__(self, table: MaskTable, location_of: Mapping[Hashable, str | None],
                 successor: Callable[[Hashable, int], Hashable], n_actions: int, mode: str = MaskMode.strict,
                 route_of: Mapping[Hashable, str] | None = None):
        self.table = table
        self.location_of = location_of
        self.successor = successor
        self.n_actions = n_actions
        self.route_of = route_of or {}
        self.monitor = Monitor(table, mode)
        self._corridors()
        self.reset()

    def _corridors(self) -> None:
        """Each corridor state's passage (an index) and the locations each passage joins."""
        parent: dict[Hashable, Hashable] = {}

        def root(s):
            while parent[s] != s:
                parent[s] = parent[parent[s]]
                s = parent[s]
            return s

        corridor = [s for s, where in self.location_of.items() if where is None]
        for s in corridor:
            parent[s] = s
        touches: dict[Hashable, set[str]] = {s: set() for s in corridor}
        for s, where in self.location_of.items():
            for a in range(self.n_actions):
                nxt = self.successor(s, a)
                if nxt not in self.location_of:
                    raise ValueError(f"successor({s!r}, {a}) is {nxt!r}, which location_of does not name")
                there = self.location_of[nxt]
                if where is None and there is None:
                    if self.route_of.get(s) == self.route_of.get(nxt):
                        parent[root(s)] = root(nxt)
                elif where is None:
                    touches[s].add(there)
                elif there is None:
                    touches[nxt].add(where)
        ids: dict[Hashable, int] = {}
        self.passage_of: dict[Hashable, int] = {}
        self.rooms_of: list[set[str]] = []
        for s in corridor:
            r = root(s)
            if r not in ids:
                ids[r] = len(self.rooms_of)
                self.rooms_of.append(set())
            self.passage_of[s] = ids[r]
            self.rooms_of[ids[r]] |= touches[s]
        self.route_of_passage = {self.passage_of[s]: name for s, name in self.route_of.items() if s in self.passage_of}

    def reset(self) -> None:
        self.monitor.reset()
        self.committed: dict[str, int | None] = dict.fromkeys(self.table.agents)  # the move of an agent in a corridor
        self.corridor: dict[str, int | None] = dict.fromkeys(self.table.agents)  # the passage it is in

    def _here(self, agent: str) -> str:
        return self.table.locations[self.monitor.location[self.table.agent_index(agent)]]

    def moves_into(self, agent: str, state: Hashable) -> list[int]:
        """The moves entering corridor state `state` from the agent's location could be: one per location the
        corridor joins (of the corridor's route, with `route_of`); AmbiguousMove when two routes lead to the same
        location and nothing says which this corridor is."""
        t = self.table
        here = self._here(agent)
        p = self.passage_of[state]
        name = self.route_of_passage.get(p)
        out = []
        for where in sorted(self.rooms_of[p] - {here}, key=t.locations.index):
            hits = t.routes(agent, here, where, name=name)
            if len(hits) > 1:
                t.route_between(agent, here, where, name=name)  # raises AmbiguousMove, saying which
            out += hits
        return sorted(out)

    def entry(self, agent: str, state: Hashable) -> int | None:
        """The move entering corridor state `state` now commits the agent to: the first the mask allows."""
        allowed = self.monitor.mask(agent)
        return next((j for j in self.moves_into(agent, state) if allowed[j]), None)

    def mask(self, agent: str, state: Hashable) -> np.ndarray:
        """int8 over the world's actions, for the agent in `state` (the state `observe` was last told)."""
        t = self.table
        i = t.agent_index(agent)
        here = self._here(agent)
        j = self.committed[agent]
        if (self.location_of[state] is None) != (j is not None):
            raise ValueError(f"{agent} is in {state!r}, but the monitor was told otherwise: observe(agent, state) "
                             "every state an agent enters")
        allowed = self.monitor.mask(agent)
        out = np.zeros(self.n_actions, dtype=np.int8)
        for a in range(self.n_actions):
            nxt = self.successor(state, a)
            where = self.location_of[nxt]
            if self.monitor.damaged[i]:
                out[a] = nxt == state
            elif j is not None:
                out[a] = (where is None and self.passage_of[nxt] == self.corridor[agent]) or where == here
            elif where is None:
                out[a] = self.entry(agent, nxt) is not None
            elif where == here:
                out[a] = 1
            else:
                hits = t.routes(agent, here, where)
                if len(hits) > 1:
                    t.route_between(agent, here, where)  # raises AmbiguousMove
                out[a] = bool(hits) and bool(allowed[hits[0]])
        if not out.any():
            raise MaskViolation(f"{agent} has no allowed action in state {state!r}: the world needs a no-op action")
        return out

    def observe(self, agent: str, state: Hashable, damaged: bool = False) -> None:
        """The agent is now in `state` (`damaged`: it was damaged in this step)."""
        if state not in self.location_of:
            raise ValueError(f"location_of does not name the state {state!r}")
        where = self.location_of[state]
        i = self.table.agent_index(agent)
        here = self._here(agent)
        j = self.committed[agent]
        hurt_now = bool(damaged) and not self.monitor.damaged[i]
        if where is None:
            p = self.passage_of[state]
            if j is not None:
                if p != self.corridor[agent]:
                    raise MaskViolation(f"{agent} went from one corridor into another ({state!r})")
                if hurt_now:
                    raise _late_damage(agent)
                return
            j = self.entry(agent, state)
            if j is None:
                names = [self.table.actions[agent][x] for x in self.moves_into(agent, state)]
                raise MaskViolation(f"{agent} may not take {' or '.join(names) or 'a move'} now: it entered "
                                    f"{state!r} from {here} (allowed: {', '.join(self.monitor.allowed_names(agent))})")
            self.monitor.step(agent, j, damaged)
            self.committed[agent], self.corridor[agent] = j, p
        elif j is not None:
            if where != here:
                raise MaskViolation(f"{agent} entered the corridor of {self.table.actions[agent][j]} and left it "
                                    f"into {where}: a crossing once begun goes on into {here}")
            if hurt_now:
                raise _late_damage(agent)
            self.committed[agent] = self.corridor[agent] = None
        elif where != here:
            self.monitor.step(agent, self.table.route_between(agent, here, where), damaged)
        elif hurt_now:
            raise _late_damage(agent)

    def check(self, states: Sequence[Hashable]) -> list:
        """States where a mask could be empty: a location state with no action that stays in its location or
        enters a corridor, a corridor state from which some location it joins cannot be entered and no action
        keeps the agent in its corridor."""
        bad = []
        for s in states:
            here = self.location_of.get(s)
            nexts = [self.successor(s, a) for a in range(self.n_actions)]
            if here is not None:
                if not any(self.location_of.get(x) in (None, here) for x in nexts):
                    bad.append(s)
                continue
            p = self.passage_of[s]
            stays = any(self.location_of.get(x) is None and self.passage_of.get(x) == p for x in nexts)
            if not stays and not all(any(self.location_of.get(x) == r for x in nexts) for r in self.rooms_of[p]):
                bad.append(s)
        return bad
