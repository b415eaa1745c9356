"""The abstraction graph: locations and routes with every attribute, as networkx, JSON and a picture."""

from __future__ import annotations

import io
import json
from fractions import Fraction

import networkx as nx

from .domain import Domain


def _num(q: Fraction) -> float | int:
    q = Fraction(q)
    return int(q) if q.denominator == 1 else float(q)


def abstraction_graph(domain: Domain) -> nx.MultiDiGraph:
    """Nodes are locations, edges are directed routes keyed by route key; attributes are plain numbers."""
    g = nx.MultiDiGraph(name=domain.name)
    starts: dict[str, list[str]] = {}
    for a in domain.agents:
        starts.setdefault(a.start, []).append(a.name)
    for loc in domain.locations:
        g.add_node(
            loc.name,
            index=loc.index,
            zones=[z.name for z in domain.zones if loc.name in z.locations],
            kinds=[k.name for k in domain.kinds if loc.name in k.locations],
            flags=[f.name for f in domain.flags_at(loc.name)],
            starts=starts.get(loc.name, []),
            avoided_by=[t.name for t in domain.agent_types if loc.name in t.avoids],
        )
    for r in domain.routes:
        per_type = {}
        for t in domain.agent_types:
            if not (domain.may_enter(t, r.source) and domain.may_enter(t, r.target)):
                continue
            a = domain.attributes_for(r, t)
            per_type[t.name] = {"costs": {c: _num(v) for c, v in a.costs}, "risk": _num(a.risk),
                                "damage": _num(a.damage), "reward": _num(a.reward)}
        a = r.attributes
        g.add_edge(
            r.source, r.target, key=r.key,
            name=r.name,
            costs={c: _num(v) for c, v in a.costs},
            risk=_num(a.risk), damage=_num(a.damage), reward=_num(a.reward),
            by_type=per_type,
            origin=r.origin,
            line=r.span.line,
        )
    return g


def graph_json(g: nx.MultiDiGraph) -> str:
    data = nx.node_link_data(g, edges="links")
    data["links"] = sorted(data["links"], key=lambda e: (e["source"], e["target"], e["key"]))
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def _layout(g: nx.MultiDiGraph, domain: Domain) -> dict:
    grid = domain.grid
    if grid is not None:
        pos = {}
        for room in grid.rooms:
            rows = [c[0] for c in room.cells]
            cols = [c[1] for c in room.cells]
            pos[room.name] = (sum(cols) / len(cols), -sum(rows) / len(rows))
        return pos
    simple = nx.Graph()
    simple.add_nodes_from(sorted(g.nodes, key=lambda n: g.nodes[n]["index"]))
    simple.add_edges_from(sorted({tuple(sorted((u, v))) for u, v in g.edges()}))
    if simple.number_of_nodes() <= 2:
        return {n: (i, 0) for i, n in enumerate(simple.nodes)}
    return nx.spring_layout(simple, seed=7, iterations=200)


def draw(g: nx.MultiDiGraph, domain: Domain) -> tuple[bytes, bytes]:
    """(PNG, SVG) bytes of the graph: zones shaded, risky routes in red, flags and starts marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["svg.hashsalt"] = "amarlc"
    pos = _layout(g, domain)
    fig, ax = plt.subplots(figsize=(7, 5.5), dpi=110)
    zone_colors = ["#f4a6a6", "#a6c8f4", "#b8e0a6", "#f4dca6", "#d7b8f0"]
    node_color = []
    for n in g.nodes:
        zones = g.nodes[n]["zones"]
        node_color.append(zone_colors[[z.name for z in domain.zones].index(zones[0]) % len(zone_colors)]
                          if zones else "#e8e8e8")
    pairs = {}
    for u, v, data in g.edges(data=True):
        pairs.setdefault(tuple(sorted((u, v))), []).append(data)
    for (u, v), datas in sorted(pairs.items()):
        risky = any(d["risk"] > 0 or d["damage"] > 0 for d in datas)
        one_way = not (g.has_edge(u, v) and g.has_edge(v, u))
        if one_way and not g.has_edge(u, v):
            u, v = v, u
        (x1, y1), (x2, y2) = pos[u], pos[v]
        ax.annotate("", xy=(x2, y2), xytext=(x1, y1),
                    arrowprops=dict(arrowstyle="->" if one_way else "-", color="#c0392b" if risky else "#555555",
                                    lw=1.6 if risky else 1.0, shrinkA=14, shrinkB=14))
        label = []
        for d in datas:
            bits = [f"{c} {v_}" for c, v_ in sorted(d["costs"].items())]
            if d["risk"]:
                bits.append(f"risk {d['risk']}")
            if d["damage"]:
                bits.append(f"dmg {d['damage']}")
            if bits:
                label.append(", ".join(bits))
        uniq = sorted(set(label))
        if uniq and len(uniq) <= 2:
            ax.text((x1 + x2) / 2, (y1 + y2) / 2, " / ".join(uniq), fontsize=6, ha="center", va="center",
                    color="#333333", bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))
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
            ax.text(x, y - 0.06 * (max(ys) - min(ys) + 1), " ".join(marks), ha="center", va="top", fontsize=6, zorder=4)
    handles = [plt.Line2D([], [], marker="o", ls="", color=zone_colors[i % len(zone_colors)], markeredgecolor="#333",
                          label=f"zone {z.name}") for i, z in enumerate(domain.zones)]
    handles.append(plt.Line2D([], [], color="#c0392b", label="risky route"))
    ax.legend(handles=handles, loc="lower right", fontsize=7, frameon=False)
    ax.set_title(domain.name, fontsize=10)
    ax.set_axis_off()
    ax.margins(0.15)
    fig.tight_layout()
    png, svg = io.BytesIO(), io.BytesIO()
    fig.savefig(png, format="png", metadata={"Software": None})
    fig.savefig(svg, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    return png.getvalue(), svg.getvalue()
