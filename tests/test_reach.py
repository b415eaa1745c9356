"""The search engine's estimate walks the domain's plain adjacency (Domain.movement) rather than networkx's graph
(networkx took longer to import than the estimate takes): the same locations, for every agent of every shipped
domain."""

from __future__ import annotations

import networkx as nx
from helpers import EXAMPLES

from amarlc.front.domain import reachable
from amarlc.pipeline import describe_model, load_mission


def test_every_agent_reaches_what_networkx_says_it_reaches():
    compared = 0
    for mission in sorted(EXAMPLES.glob("*/mission.req")):
        d = load_mission(mission, describe_model).domain
        if d is None:
            continue
        for a in d.agents:
            t = d.type_of(a)
            assert reachable(d.movement(t), a.start) == nx.descendants(d.movement_graph(t), a.start) | {a.start}
            compared += 1
    assert compared > 10
