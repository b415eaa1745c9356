"""A Domain value printed back as a `.domain` file (and a grid map as a `.map` file).

Adaptive runs keep the believed domain as a value and write each revision as a file people can
diff; the front end reads the file back, so what is verified is what is written. Routes are
printed one per line with their exact attributes (a route that came from a map or a matrix is
printed as a plain route unless `imports` keeps the import statement), flags by name.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Iterable, Mapping

from amarlc.front.domain import Domain, Route
from amarlc.numeric import decimal_text, is_terminating


def number(q: Fraction) -> str:
    """A value as the domain language writes it (exact: a decimal); ValueError for a value no decimal writes."""
    if not is_terminating(q):
        raise ValueError(f"{q} has no exact decimal: the domain language cannot write it")
    return decimal_text(q)


def _attributes(values: Iterable[tuple[str, Fraction]]) -> str:
    return ", ".join(f"{key} {number(v)}" for key, v in values)


def _route_values(domain: Domain, route: Route) -> list[tuple[str, Fraction]]:
    a = route.attributes
    out = [(c, a.cost(c)) for c in domain.costs if a.cost(c) != 0]
    out += [(key, getattr(a, key)) for key in ("risk", "damage", "reward") if getattr(a, key) != 0]
    return out


def route_line(domain: Domain, route: Route) -> str:
    head = f"route {route.name}: " if route.name else "route "
    attrs = _attributes(_route_values(domain, route))
    line = f"{head}{route.source} -> {route.target}" + (f": {attrs}" if attrs else "")
    for type_name, values in route.overrides:
        line += f" [{type_name}: {_attributes(sorted(values.items()))}]"
    return line


def domain_text(domain: Domain, header: str = "", imports: Mapping[str, str] | None = None) -> str:
    """The `.domain` text of `domain`. `header`: comment lines to open the file with. `imports` maps an
    import kind ("map" or "matrix") to the path to write in its `routes from ...` statement; routes of that
    origin are then left to the import, others are printed one per line."""
    imports = dict(imports or {})
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    lines.append(f'domain "{domain.name}"')
    lines.append("")
    lines.append("locations " + " ".join(domain.location_names))
    for k in domain.kinds:
        lines.append(f"kind {k.name}: " + " ".join(k.locations))
    for z in domain.zones:
        lines.append(f"zone {z.name}: " + " ".join(z.locations))
    if domain.costs:
        lines.append(("cost " if len(domain.costs) == 1 else "costs ") + " ".join(domain.costs))
    lines.append("")
    for t in domain.agent_types:
        if t.implicit:
            continue
        parts = [f"{key} * {number(v)}" for key, v in t.factors.items()]
        if t.avoids:
            parts.append("avoids " + " ".join(sorted(t.avoids, key=lambda n: domain.location(n).index)))
        lines.append(f"agent type {t.name}" + (": " + ", ".join(parts) if parts else ""))
    for a in domain.agents:
        implicit = domain.agent_type(a.type).implicit
        lines.append(f"agent {a.name}" + ("" if implicit else f": {a.type}") + f" at {a.start}")
    lines.append("")
    lines.append("agents may stop" if domain.agents_may_stop else "agents must move")
    lines.append("")
    if "map" in imports and domain.grid is not None:
        per_step = _attributes(sorted(domain.grid.per_step.items()))
        lines.append(f'routes from map "{imports["map"]}"' + (f" per step {per_step}" if per_step else ""))
    if "matrix" in imports:
        lines.append(f'routes from matrix "{imports["matrix"]}"')
    for r in domain.routes:
        if r.origin in imports:
            continue
        lines.append(route_line(domain, r))
    from_map = {name for name, _ in domain.grid.flags} if domain.grid is not None and "map" in imports else set()
    flags = [f for f in domain.flags if f.name not in from_map]
    if flags:
        lines.append("")
    runs: list[tuple[str, list[str]]] = []  # consecutive flags at one location: one statement (order kept)
    for f in flags:
        if runs and runs[-1][0] == f.location:
            runs[-1][1].append(f.name)
        else:
            runs.append((f.location, [f.name]))
    for location, names in runs:
        lines.append(f"flag {', '.join(names)} at {location}")
    return "\n".join(lines) + "\n"


def map_text(rows: Iterable[str], legend: Iterable[str] = (), header: str = "") -> str:
    """A `.map` file: comment lines, the legend entries (e.g. '"x" door risk 0.1'), then the rows."""
    lines = [f"// {line}".rstrip() for line in header.splitlines()]
    legend = list(legend)
    if legend:
        lines.append("legend")
        lines += [f"  {entry}" for entry in legend]
        lines.append("map")
    lines += list(rows)
    return "\n".join(lines) + "\n"

