"""Pictures: the abstraction graph, the Pareto front, and each agent's route on the map.

Each picture is drawn on its own `Figure` with the Agg canvas: no pyplot, no backend switch and no
change to the global rcParams, so a notebook that imports amarlc keeps its own. PNG and SVG bytes are
deterministic (no dates, no software tag, a fixed SVG id salt)."""

from __future__ import annotations

import io
import math

import networkx as nx
from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from amarlc.encode.graph import abstraction_graph, layout
from amarlc.front.domain import Domain
from amarlc.ir.english import plural
from amarlc.report.canvas import COLORS, new_figure, png_bytes
from amarlc.synthesis.front import Front
from amarlc.synthesis.policy import ReadablePolicy


def _figure(width: float = 6.5, height: float = 4.8) -> tuple[Figure, Axes]:
    fig = new_figure(width, height)
    return fig, fig.subplots()


def _save(fig: Figure) -> tuple[bytes, bytes]:
    png = png_bytes(fig)
    svg = io.BytesIO()
    with rc_context({"svg.hashsalt": "amarlc"}):  # SVG ids from a fixed salt, for this one save
        fig.savefig(svg, format="svg", metadata={"Date": None, "Creator": None})
    return png, svg.getvalue()


# what a reward structure counts, in the words a mission uses for it ("Trade off flags against risk")
QUANTITY_WORDS = {"goal": "flags collected"}


def quantity_label(objective) -> str:
    """An objective's axis label: the mission's word for it, and whether it is minimised or maximised."""
    word = QUANTITY_WORDS.get(objective.name, objective.name)
    return f"{word} ({'minimise' if objective.direction == 'min' else 'maximise'})"


def pareto_picture(front: Front, title: str) -> tuple[bytes, bytes]:
    """The front in the plane of its first two objectives (a third one is written beside each point)."""
    return _save(pareto_figure(front, title))


def pareto_figure(front: Front, title: str) -> Figure:
    """pareto_picture's figure; its legend lists only what it draws (no front line for a single vertex, no
    "fails" marker when every vertex meets the requirements)."""
    fig, ax = _figure()
    objs = front.objectives
    xs = [v.values[objs[0].name] for v in front.vertices]
    ys = [v.values[objs[1].name] for v in front.vertices] if len(objs) > 1 else [0.0] * len(xs)
    order = sorted(range(len(xs)), key=lambda i: xs[i])
    if len(xs) > 1:  # a segment between vertices: what mixing them (randomised policies) reaches
        ax.plot([xs[i] for i in order], [ys[i] for i in order], "-", color="#999999", lw=1, zorder=1,
                label="convex front (randomised policies)")
    for i, v in enumerate(front.vertices):
        color = "#2ca02c" if v.safe else "#d62728"
        ax.scatter([xs[i]], [ys[i]], s=60, color=color, zorder=3, edgecolors="black", linewidths=0.5)
        label = v.id if len(objs) < 3 else f"{v.id} ({objs[2].name} {v.values[objs[2].name]:.3g})"
        ax.annotate(label, (xs[i], ys[i]), textcoords="offset points", xytext=(6, 6), fontsize=8)
    if front.selected:
        i = [v.id for v in front.vertices].index(front.selected)
        ax.scatter([xs[i]], [ys[i]], s=260, marker="*", color="#ffbf00", edgecolors="black", zorder=4,
                   label=f"selected: {front.selected}")
    if any(v.safe for v in front.vertices):
        ax.scatter([], [], color="#2ca02c", edgecolors="black", label="meets every requirement")
    if not all(v.safe for v in front.vertices):
        ax.scatter([], [], color="#d62728", edgecolors="black", label="fails a requirement")
    ax.set_xlabel(quantity_label(objs[0]))
    if len(objs) > 1:
        ax.set_ylabel(quantity_label(objs[1]))
    ax.set_title(f"{title}: Pareto front" + (" (one vertex)" if len(xs) == 1 else ""), fontsize=10)
    ax.legend(fontsize=7, frameon=False)
    ax.grid(alpha=0.3)
    _no_negative_axis(ax, xs, ys, single=len(front.vertices) == 1)
    return fig


def _no_negative_axis(ax: Axes, xs: list[float], ys: list[float], single: bool) -> None:
    """Costs, risk and goals are never negative: an axis over such values starts at 0 at the least (a
    single vertex or an all-zero front would otherwise be centred on a range reaching below 0)."""
    for values, get, put in ((xs, ax.get_xlim, ax.set_xlim), (ys, ax.get_ylim, ax.set_ylim)):
        if not values or min(values) < 0:
            continue
        low, high = get()
        top = max(values)
        if single or top == min(values):
            high = top * 1.25 if top > 0 else 1.0
        put(max(0.0, low) if low >= 0 else 0.0, max(high, top * 1.05 if top > 0 else 1.0))


def routes_picture(domain: Domain, policy: ReadablePolicy, title: str) -> tuple[bytes, bytes]:
    """Each agent's route in its own colour; locations no agent enters are grey (thesis Figures 4.10, 4.13)."""
    return _save(routes_figure(domain, policy, title))


def routes_figure(domain: Domain, policy: ReadablePolicy, title: str) -> Figure:
    """routes_picture's figure: the most likely run's routes; when the run branches on damage, a caption says
    who takes over after each damage (synthesis.policy.after_damage)."""
    from amarlc.synthesis.policy import after_damage

    takeovers = after_damage(policy)
    fig, ax = _figure(7, 5.5 + 0.22 * len(takeovers))
    g = abstraction_graph(domain)
    pos = layout(g, domain)
    if domain.grid is not None:
        grid = domain.grid
        for (r, c), room in grid.room_of.items():
            ax.add_patch(_cell(c, -r, "#f2f2f2"))
        for (r, c) in grid.doors:
            ax.add_patch(_cell(c, -r, "#d9d9d9"))
    for u, v in sorted({tuple(sorted((a, b))) for a, b in g.edges()}):
        (x1, y1), (x2, y2) = pos[u], pos[v]
        ax.plot([x1, x2], [y1, y2], color="#cccccc", lw=1, zorder=1)
    used = {loc for locs in policy.partition.values() for loc in locs}
    used |= {a.start for a in domain.agents}
    agent_names = [a.name for a in domain.agents]
    starts = {a.name: a.start for a in domain.agents}
    for k, agent in enumerate(agent_names):
        color = COLORS[k % len(COLORS)]
        offset = (k - (len(agent_names) - 1) / 2) * 0.015 * _span(pos)
        numbers: dict[tuple[str, str], list[int]] = {}
        for i, step in enumerate(policy.moves.get(agent, []), start=1):
            numbers.setdefault((step.source, step.target), []).append(i)
        for (source, target), steps in numbers.items():
            (x1, y1), (x2, y2) = pos[source], pos[target]
            ax.annotate("", xy=(x2 + offset, y2 + offset), xytext=(x1 + offset, y1 + offset),
                        arrowprops=dict(arrowstyle="->", color=color, lw=2, shrinkA=12, shrinkB=12), zorder=2)
            # the order of the agent's moves (and repeats) on the arrow: "1", "2, 5"
            ax.text(x1 + (x2 - x1) * 0.4 + offset, y1 + (y2 - y1) * 0.4 + offset, ", ".join(map(str, steps)),
                    fontsize=7, color=color, ha="center", va="center", zorder=5,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=color, lw=0.6))
        if numbers:
            ax.plot([], [], color=color, lw=2, label=f"{agent} ({plural(len(policy.moves[agent]), 'move')})")
        else:
            ax.plot([], [], ls="", label=f"{agent} stays at {starts[agent]}")
    for n in g.nodes:
        x, y = pos[n]
        ax.scatter([x], [y], s=520, color="#ffffff" if n in used else "#bbbbbb", edgecolors="#333333", zorder=3)
        ax.text(x, y, n, ha="center", va="center", fontsize=8, zorder=4, color="#000000" if n in used else "#555555")
    ax.legend(fontsize=8, frameon=False, loc="lower right")
    run = "the most likely run" if not policy.deterministic_run else "its run"
    ax.set_title(f"{title}: routes of the selected policy, {run}\n(numbers: the order of each agent's moves; "
                 "grey: never entered)", fontsize=9)
    if takeovers:
        fig.text(0.02, 0.01, "\n".join(takeovers), fontsize=7, ha="left", va="bottom")
        fig.subplots_adjust(bottom=0.04 + 0.035 * len(takeovers))
    ax.set_axis_off()
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.1)
    return fig


def _cell(x, y, color) -> Rectangle:
    return Rectangle((x - 0.5, y - 0.5), 1, 1, facecolor=color, edgecolor="none", zorder=0)


def _span(pos) -> float:
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    return max(max(xs) - min(xs), max(ys) - min(ys), 1e-9)


def graph_picture(g: nx.MultiDiGraph, domain: Domain) -> tuple[bytes, bytes]:
    """(PNG, SVG) bytes of the graph: zones shaded, risky routes in red, flags and starts marked."""
    return _save(graph_figure(g, domain))


def graph_figure(g: nx.MultiDiGraph, domain: Domain) -> Figure:
    """graph_picture's figure: a route with risk in red, one that can damage a robot dashed (risk and damage
    are different things: a damage-only route is not drawn as risky), each agent type's own values beside the
    route's; the legend lists what is drawn."""
    pos = layout(g, domain)
    fig, ax = _figure(7, 5.5)
    zone_colors = ["#f4a6a6", "#a6c8f4", "#b8e0a6", "#f4dca6", "#d7b8f0"]
    node_color = []
    for n in g.nodes:
        zones = g.nodes[n]["zones"]
        node_color.append(zone_colors[[z.name for z in domain.zones].index(zones[0]) % len(zone_colors)]
                          if zones else "#e8e8e8")
    pairs = {}
    drawn = {"risky": False, "damaging": False}
    for u, v, data in g.edges(data=True):
        pairs.setdefault(tuple(sorted((u, v))), []).append(data)
    for (u, v), datas in sorted(pairs.items()):
        risky = any(d["risk"] > 0 or any(t["risk"] > 0 for t in d["by_type"].values()) for d in datas)
        damaging = any(d["damage"] > 0 or any(t["damage"] > 0 for t in d["by_type"].values()) for d in datas)
        drawn["risky"] |= risky
        drawn["damaging"] |= damaging
        one_way = not (g.has_edge(u, v) and g.has_edge(v, u))
        if one_way and not g.has_edge(u, v):
            u, v = v, u
        (x1, y1), (x2, y2) = pos[u], pos[v]
        ax.annotate("", xy=(x2, y2), xytext=(x1, y1),
                    arrowprops=dict(arrowstyle="->" if one_way else "-", color="#c0392b" if risky else "#555555",
                                    lw=1.6 if risky or damaging else 1.0, ls="--" if damaging else "-",
                                    shrinkA=14, shrinkB=14))
        text = _route_label(g, u, v)
        if text:
            ax.text((x1 + x2) / 2, (y1 + y2) / 2, text, fontsize=6, ha="center", va="center",
                    color="#333333", bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
    xs = [pos[n][0] for n in g.nodes]
    ys = [pos[n][1] for n in g.nodes]
    ax.scatter(xs, ys, s=620, c=node_color, edgecolors="#333333", zorder=3)
    for n in g.nodes:
        x, y = pos[n]
        ax.text(x, y, n, ha="center", va="center", fontsize=8, zorder=4)
        marks = []
        if g.nodes[n]["flags"]:
            marks.append(f"\u2691{len(g.nodes[n]['flags'])}")
        if g.nodes[n]["starts"]:
            marks.append("start: " + ",".join(g.nodes[n]["starts"]))
        if marks:
            dx, dy = _free_direction(g, pos, n)
            ax.annotate("\n".join(marks), (x, y), textcoords="offset points", xytext=(dx * 14, dy * 14),
                        fontsize=6, zorder=4,
                    ha="left" if dx > 0.3 else ("right" if dx < -0.3 else "center"),
                    va="bottom" if dy > 0.3 else ("top" if dy < -0.3 else "center"),
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
    handles = [Line2D([], [], marker="o", ls="", color=zone_colors[i % len(zone_colors)], markeredgecolor="#333",
                          label=f"zone {z.name}") for i, z in enumerate(domain.zones)]
    if drawn["risky"]:
        handles.append(Line2D([], [], color="#c0392b", label="risky route"))
    if drawn["damaging"]:
        handles.append(Line2D([], [], color="#555555", ls="--", label="can damage a robot"))
    if handles:
        ax.legend(handles=handles, loc="lower right", fontsize=7, frameon=False)
    ax.set_title(domain.name, fontsize=10)
    ax.set_axis_off()
    ax.margins(0.15)
    return fig


def _values_text(d: dict) -> str:
    bits = [f"{c} {v}" for c, v in sorted(d["costs"].items())]
    if d["risk"]:
        bits.append(f"risk {d['risk']}")
    if d["damage"]:
        bits.append(f"dmg {d['damage']}")
    return ", ".join(bits)


def _cost_text(d: dict) -> str:
    """A route's values, then each agent type's own where they differ (an override in brackets, or the type's
    multipliers): "battery 8, risk 0.1 [heavy: battery 16]"."""
    text = _values_text(d)
    base = {"costs": d["costs"], "risk": d["risk"], "damage": d["damage"]}
    own = [f"{t}: {_values_text(v) or 'free'}" for t, v in sorted(d.get("by_type", {}).items())
           if {"costs": v["costs"], "risk": v["risk"], "damage": v["damage"]} != base]
    return text + (f" [{'; '.join(own)}]" if own else "")


def _route_label(g: nx.MultiDiGraph, u: str, v: str) -> str:
    """A route's costs; when its two directions differ, each direction says which it is ("S→A: ...")."""
    forward = sorted({_cost_text(d) for d in g.get_edge_data(u, v, default={}).values()} - {""})
    backward = sorted({_cost_text(d) for d in g.get_edge_data(v, u, default={}).values()} - {""})
    if not forward and not backward:
        return ""
    if forward == backward or not backward:
        return "\n".join(forward) if len(forward) <= 2 else f"{len(forward)} routes"
    if not forward:
        return "\n".join(backward) if len(backward) <= 2 else f"{len(backward)} routes"
    if len(forward) + len(backward) > 4:
        return f"{len(forward) + len(backward)} routes"
    return "\n".join([f"{u}\u2192{v}: {t}" for t in forward] + [f"{v}\u2192{u}: {t}" for t in backward])


def _free_direction(g: nx.MultiDiGraph, pos: dict, n: str) -> tuple[float, float]:
    """The unit direction, among eight, farthest from every route leaving `n`: where a label beside the
    node covers no route (below, when nothing is in the way)."""
    x, y = pos[n]
    angles = [math.atan2(pos[m][1] - y, pos[m][0] - x) for m in set(g.successors(n)) | set(g.predecessors(n))
              if m != n]
    candidates = [-math.pi / 2, -math.pi / 4, -3 * math.pi / 4, 0.0, math.pi, math.pi / 4, 3 * math.pi / 4,
                  math.pi / 2]

    def clearance(a: float) -> float:
        return min((abs(math.remainder(a - b, 2 * math.pi)) for b in angles), default=math.pi)

    best = max(candidates, key=lambda a: (round(clearance(a), 6), -candidates.index(a)))
    return math.cos(best), math.sin(best)
