"""ASCII grid maps: rooms become locations, doors become crossings (which the domain builder turns into
routes), costs come from cell paths.

The same map later drives the learners' grid world, so the abstraction and the ground truth
cannot drift apart. A room is a 4-connected region of floor cells (letters, '.', flags,
starts); a passage is a 4-connected group of door cells and joins every room it touches.
A route's length in steps is the worst case over the source room's cells of the shortest
walk, through that passage, to the first cell of the target room (the thesis costs abstract
moves by their worst-case battery use); its risk is the sum of the door risks on the way.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Mapping, Protocol


from amarlc.diagnostics import AmarlcError, Collector, SourceLines, Span, printable, read_source
from amarlc.front.domain_syntax import legend_entries
from amarlc.numeric import decimal_text, read_value

Cell = tuple[int, int]  # (row, column), 0-based

DEFAULT_LEGEND = {"#": ("wall", None), " ": ("wall", None), ".": ("floor", None), "+": ("door", {}),
                  "*": ("flag", None)}


@dataclass(frozen=True)
class Room:
    name: str
    cells: tuple[Cell, ...]
    span: Span


@dataclass(frozen=True)
class Passage:
    cells: tuple[Cell, ...]
    rooms: tuple[str, ...]
    span: Span


@dataclass(frozen=True)
class Door:
    risk: Fraction = Fraction(0)
    damage: Fraction = Fraction(0)


@dataclass(frozen=True)
class Crossing:
    """Going from one room to another through one passage: the worst case over the source room's cells of
    the steps to the target room, and the risk and damage of the doors on the way."""

    source: str
    target: str
    passage: int  # index into GridMap.passages
    steps: int
    risk: Fraction
    damage: Fraction


class Starting(Protocol):
    """What a start cell needs to know of an agent (an amarlc.front.domain.Agent)."""

    name: str
    start: str


@dataclass(frozen=True)
class GridMap:
    file: str
    rows: tuple[str, ...]  # the map lines, padded to the same width
    first_line: int  # file line of rows[0]
    room_of: Mapping[Cell, str]  # floor cells only
    rooms: tuple[Room, ...]
    passages: tuple[Passage, ...]
    doors: Mapping[Cell, Door]
    flags: tuple[tuple[str, Cell], ...]  # (flag name, cell)
    starts: Mapping[str | int, Cell]  # agent name (legend 'start r0') or number (digit in the map) -> cell
    per_step: Mapping[str, Fraction]  # attribute -> value per step
    crossings: tuple[Crossing, ...]  # sorted by source, target, passage

    @property
    def height(self) -> int:
        return len(self.rows)

    @property
    def width(self) -> int:
        return len(self.rows[0]) if self.rows else 0

    def span_of_cell(self, cell: Cell) -> Span:
        return Span(self.file, self.first_line + cell[0], cell[1] + 1, self.first_line + cell[0], cell[1] + 2)

    def cell_span(self, flag_name: str) -> Span:
        return self.span_of_cell(dict(self.flags)[flag_name])

    def start_cell(self, agent: Starting, number: int) -> Cell:
        """An agent's start cell: its marker in the map (by name, or its number in the domain's order, from 1),
        else its start room's first cell."""
        if agent.name in self.starts:
            return self.starts[agent.name]
        if number in self.starts:
            return self.starts[number]
        return min(c for c, room in self.room_of.items() if room == agent.start)

    def flag_cells(self) -> list[tuple[str, str]]:
        return [(name, self.room_of[cell]) for name, cell in self.flags]


def load_gridmap(path: Path, import_span: Span, per_step: Mapping[str, Fraction], diag: Collector,
                 lines: SourceLines | None = None, read=None) -> GridMap | None:
    text = read_source(path, "map file", import_span, diag, read)
    if text is None:
        return None
    try:
        return parse_gridmap(text, str(path), per_step, lines, warnings=diag)
    except AmarlcError as exc:
        diag.extend(exc.diagnostics)
        return None


def parse_gridmap(text: str, file: str, per_step: Mapping[str, Fraction] | None = None,
                  lines: SourceLines | None = None, warnings: Collector | None = None) -> GridMap:
    """A map's rooms, passages, flags, starts and crossings; AmarlcError with every diagnostic of the step that
    failed. Its lines may be quoted once it is seen to be a map (a `map` line, or every cell a map symbol): that
    goes to the reading's `lines`; without them, the errors raised are quoted here. The warnings of a map that
    reads go to `warnings` (a map read without errors keeps them: a door that leads nowhere is said)."""
    diag = Collector()
    own = lines is None
    lines = SourceLines() if own else lines

    def fail() -> None:
        if diag.errors:
            raise AmarlcError(lines.quote(diag.diagnostics) if own else diag.diagnostics)

    grid = _rows(text, file, diag, lines)
    if not grid.rows:
        fail()
    kinds = _cell_kinds(grid, diag)
    if diag.errors and grid.legend_at is None:
        lines.forget(file)  # no `map` line and an odd symbol: this may not be a map at all, do not quote
    fail()
    lines.remember(file, text)  # every cell is a map symbol: it is a map, its lines may be quoted
    floor = {cell for cell, (kind, _) in kinds.items() if kind in ("floor", "room", "flag", "start")}
    doors = {cell: Door(arg.get("risk", Fraction(0)), arg.get("damage", Fraction(0)))
             for cell, (kind, arg) in kinds.items() if kind == "door"}
    room_of, rooms = _rooms(grid, kinds, floor, diag)
    fail()
    passages = _passages(grid, doors, room_of, diag)
    _check_connected(rooms, passages, diag)
    fail()
    crossings = _crossings(rooms, passages, doors, grid.neighbours)
    if warnings is not None:
        warnings.extend(diag.warnings)
    return GridMap(file, grid.rows, grid.first_line, room_of, tuple(rooms), tuple(passages), doors,
                   tuple(_flags(floor, kinds, room_of)), _starts(floor, kinds), dict(per_step or {}), crossings)


@dataclass(frozen=True)
class _Rows:
    """The rows of a map being read, padded to one width, and where they are in the file."""

    file: str
    legend: Mapping[str, tuple]  # symbol -> what it is, the default legend with the map's own
    legend_at: int | None  # the index of the `map` line (None: no legend)
    rows: tuple[str, ...]
    first_line: int  # file line of rows[0]

    @property
    def width(self) -> int:
        return len(self.rows[0]) if self.rows else 0

    def span(self, cell: Cell) -> Span:
        return Span(self.file, self.first_line + cell[0], cell[1] + 1, self.first_line + cell[0], cell[1] + 2)

    def neighbours(self, cell: Cell):
        r, c = cell
        for nb in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nb[0] < len(self.rows) and 0 <= nb[1] < self.width:
                yield nb


def _rows(text: str, file: str, diag: Collector, lines: SourceLines) -> _Rows:
    """The map's legend (the lines before its `map` line, if it has one: its lines may then be quoted, it was
    written as an amarlc map) and its rows, blank lines around them dropped; "the map has no rows" at the line after
    the legend, or at the end of the file when there is none."""
    text_lines = text.split("\n")
    legend = dict(DEFAULT_LEGEND)
    map_at = next((i for i, line in enumerate(text_lines) if line.strip().lower() == "map"), None)
    if map_at is not None:
        legend_text = "\n".join(text_lines[:map_at]) + "\n"
        if legend_text.strip():
            legend.update(_parse_legend(legend_text, file, diag))
        lines.remember(file, text)
        grid_lines, first_line = text_lines[map_at + 1:], map_at + 2
    else:
        grid_lines, first_line = text_lines, 1
    while grid_lines and not grid_lines[-1].strip():
        grid_lines = grid_lines[:-1]
    while grid_lines and not grid_lines[0].strip():
        grid_lines = grid_lines[1:]
        first_line += 1
    if not grid_lines:
        at = Span(file, first_line, 1) if first_line <= len(text_lines) else \
            Span(file, len(text_lines), len(text_lines[-1]) + 1)
        diag.error("the map has no rows", at, code="E0307")
        return _Rows(file, legend, map_at, (), first_line)
    width = max(len(line.rstrip("\r")) for line in grid_lines)
    return _Rows(file, legend, map_at, tuple(line.rstrip("\r").ljust(width) for line in grid_lines), first_line)


def _cell_kinds(grid: _Rows, diag: Collector) -> dict[Cell, tuple[str, object]]:
    """What every cell is: a legend symbol, a room's letter, a start marker (a digit); an unknown symbol is an
    error."""
    legend = grid.legend
    kinds: dict[Cell, tuple[str, object]] = {}
    for r, row in enumerate(grid.rows):
        for c, ch in enumerate(row):
            if ch in legend:
                kinds[(r, c)] = legend[ch]
            elif ch.isascii() and ch.isalpha():
                kinds[(r, c)] = ("room", ch)
            elif ch in "0123456789":  # not str.isdigit: '²' is a digit to Python, and no start marker
                kinds[(r, c)] = ("start", int(ch))
            else:
                shown = printable(ch)
                diag.error(f"unknown map symbol '{shown}'", grid.span((r, c)),
                           hint="declare it in the legend, e.g. '\"" + shown + "\" door'", code="E0301")
    return kinds


def _rooms(grid: _Rows, kinds: Mapping[Cell, tuple], floor: set[Cell],
           diag: Collector) -> tuple[dict[Cell, str], list[Room]]:
    """Rooms: connected floor regions, named by the letters inside them (one name each, one region per name)."""
    span = grid.span
    room_of: dict[Cell, str] = {}
    rooms: list[Room] = []
    seen: set[Cell] = set()
    name_first_region: dict[str, Cell] = {}
    for cell in sorted(floor):
        if cell in seen:
            continue
        region = _flood(cell, floor, grid.neighbours)
        seen |= region
        names = sorted({kinds[c][1] for c in region if kinds[c][0] == "room"})
        first = min(region)
        if not names:
            diag.error("this room has no name: put its letter in one of its cells", span(first),
                       hint="or declare a symbol with 'room NAME' in the legend", code="E0302")
            continue
        if len(names) > 1:
            where = min(c for c in region if kinds[c][0] == "room" and kinds[c][1] == names[1])
            diag.error(f"one room carries two names, {names[0]!r} and {names[1]!r}", span(where),
                       hint="a wall or a door is probably missing between them", code="E0302")
            continue
        name = names[0]
        if name in name_first_region:
            other = name_first_region[name]
            diag.error(f"room {name!r} is split into separate areas (first at line {span(other).line})", span(first),
                       hint="connect the areas, or give them different names", code="E0302")
            continue
        name_first_region[name] = first
        label_cell = min(c for c in region if kinds[c][0] == "room")
        for c in region:
            room_of[c] = name
        rooms.append(Room(name, tuple(sorted(region)), span(label_cell)))
    rooms.sort(key=lambda room: room.cells[0])
    return room_of, rooms


def _passages(grid: _Rows, doors: Mapping[Cell, Door], room_of: Mapping[Cell, str],
              diag: Collector) -> list[Passage]:
    """Passages: connected door regions joining the rooms they touch (a door touching fewer than two rooms is a
    warning, and no passage)."""
    passages: list[Passage] = []
    seen: set[Cell] = set()
    for cell in sorted(doors):
        if cell in seen:
            continue
        region = _flood(cell, set(doors), grid.neighbours)
        seen |= region
        touched = sorted({room_of[nb] for c in region for nb in grid.neighbours(c) if nb in room_of})
        if len(touched) < 2:
            diag.warning("this door leads nowhere: it touches fewer than two rooms", grid.span(min(region)),
                         code="W0301")
            continue
        passages.append(Passage(tuple(sorted(region)), tuple(touched), grid.span(min(region))))
    return passages


def _check_connected(rooms: list[Room], passages: list[Passage], diag: Collector) -> None:
    """Every room reachable from every other through the passages (networkx), else an error per component."""
    import networkx as nx  # loaded when a map is read, not by every command

    g = nx.Graph()
    g.add_nodes_from(room.name for room in rooms)
    for p in passages:
        for a in p.rooms:
            for b in p.rooms:
                if a < b:
                    g.add_edge(a, b)
    if rooms and not nx.is_connected(g):
        components = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: (-len(c), c))
        main = components[0]
        for comp in components[1:]:
            room = next(r for r in rooms if r.name == comp[0])
            diag.error(f"the rooms of this map are not connected: {', '.join(comp)} cannot be reached from "
                       f"{', '.join(main)}", room.span, hint="add a door between them", code="E0303")


def _flags(floor: set[Cell], kinds: Mapping[Cell, tuple], room_of: Mapping[Cell, str]) -> list[tuple[str, Cell]]:
    """The flag cells, named by the legend, else after their room (numbered when a room holds several)."""
    flag_cells = [cell for cell in sorted(floor) if kinds[cell][0] == "flag"]
    unnamed_per_room: dict[str, list[Cell]] = {}
    for cell in flag_cells:
        if not kinds[cell][1]:
            unnamed_per_room.setdefault(room_of[cell], []).append(cell)
    flags: list[tuple[str, Cell]] = []
    for cell in flag_cells:
        name = kinds[cell][1]
        if not name:
            room = room_of[cell]
            same = unnamed_per_room[room]
            name = f"flag_{room}" if len(same) == 1 else f"flag_{room}_{same.index(cell) + 1}"
        flags.append((name, cell))
    return flags


def _starts(floor: set[Cell], kinds: Mapping[Cell, tuple]) -> dict[str | int, Cell]:
    """The start markers: an agent's name (legend 'start r0') or number (a digit in the map) -> its cell."""
    starts: dict[str | int, Cell] = {}
    for cell in sorted(floor):
        kind, arg = kinds[cell]
        if kind == "start":
            starts[arg] = cell
    return starts


def _flood(start: Cell, allowed: set[Cell], neighbours) -> set[Cell]:
    region = {start}
    todo = deque([start])
    while todo:
        cell = todo.popleft()
        for nb in neighbours(cell):
            if nb in allowed and nb not in region:
                region.add(nb)
                todo.append(nb)
    return region


def _crossings(room_list: list[Room], passages: list[Passage], doors: dict[Cell, Door],
               neighbours) -> tuple[Crossing, ...]:
    rooms = {room.name: set(room.cells) for room in room_list}
    out = []
    for index, passage in enumerate(passages):
        pcells = set(passage.cells)
        for src in passage.rooms:
            for dst in passage.rooms:
                if src == dst:
                    continue
                allowed = rooms[src] | pcells | rooms[dst]
                # BFS from the target room back through the passage into the source room
                dist: dict[Cell, int] = {c: 0 for c in rooms[dst]}
                todo = deque(sorted(rooms[dst]))
                while todo:
                    cell = todo.popleft()
                    for nb in neighbours(cell):
                        if nb in allowed and nb not in dist and nb not in rooms[dst]:
                            dist[nb] = dist[cell] + 1
                            todo.append(nb)
                reachable = [dist[c] for c in rooms[src] if c in dist]
                if len(reachable) < len(rooms[src]):
                    continue  # cannot happen for connected rooms; be safe
                steps = max(reachable)
                # risk: door cells on one shortest crossing of the passage
                risk, damage = _door_risks(doors, passage, rooms[src], rooms[dst], neighbours)
                out.append(Crossing(src, dst, index, steps, risk, damage))
    return tuple(sorted(out, key=lambda c: (c.source, c.target, c.passage)))


def _door_risks(doors: dict[Cell, Door], passage: Passage, src: set[Cell], dst: set[Cell], neighbours):
    import networkx as nx

    g = nx.Graph()
    pcells = sorted(passage.cells)
    g.add_nodes_from(pcells)
    for c in pcells:
        for nb in neighbours(c):
            if nb in passage.cells:
                g.add_edge(c, nb)
            if nb in src:
                g.add_edge("SRC", c)
            if nb in dst:
                g.add_edge(c, "DST")
    path = nx.shortest_path(g, "SRC", "DST")
    cells = [c for c in path if c not in ("SRC", "DST")]
    risk = sum((doors[c].risk for c in cells), Fraction(0))
    survive = Fraction(1)
    for c in cells:
        survive *= 1 - doors[c].damage
    return min(risk, Fraction(1)), 1 - survive


def _parse_legend(text: str, file: str, diag: Collector) -> dict:
    try:
        entries = legend_entries(text, file)
    except AmarlcError as exc:
        diag.extend(exc.diagnostics)
        return {}
    legend: dict = {}
    for entry in entries:
        symbol, meaning = entry.symbol.text, entry.meaning
        if symbol in legend:
            diag.error(f"symbol {symbol!r} is defined twice in the legend", entry.symbol.span, code="E0304")
            continue
        if meaning.kind == "door":
            attrs = {}
            for attr in meaning.attributes:
                key = attr.key.text.lower()
                if key not in ("risk", "damage"):
                    diag.error(f"a door takes 'risk' and 'damage', not {key!r}", attr.span, code="E0304")
                    continue
                q = read_value(attr.value.text)
                if isinstance(q, str):
                    diag.error(q, attr.value.span, code="E0207" if q.endswith("is not a number") else "E0104")
                    continue
                if not (0 <= q <= 1):
                    diag.error(f"{key} must be a probability in [0, 1], got {decimal_text(q)}", attr.value.span,
                               code="E0206")
                    continue
                attrs[key] = q
            legend[symbol] = ("door", attrs)
        else:
            legend[symbol] = (meaning.kind, meaning.name.text if meaning.name else None)
    return legend
