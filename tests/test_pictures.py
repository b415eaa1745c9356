"""Pictures a domain expert cannot misread: each route's direction says which cost is whose, marks sit
where no route leaves the node, fronts of one vertex get axes that do not reach below zero."""

from __future__ import annotations

import math

from helpers import EXAMPLES

from amarlc.encode.graph import abstraction_graph, layout
from amarlc.pipeline import CompileOptions, prepare
from amarlc.report import pictures


def _graph(example):
    domain = prepare(EXAMPLES / example / "mission.req", CompileOptions()).mission.domain
    g = abstraction_graph(domain)
    return g, layout(g, domain), domain


def test_a_route_whose_directions_differ_says_which_is_which():
    g, _, _ = _graph("search-rescue")
    label = pictures._route_label(g, "A", "S")
    assert "A\u2192S: battery 7, risk 0.1" in label and "S\u2192A: battery 8, risk 0.1" in label
    assert pictures._route_label(g, "E", "F") == "battery 8, risk 0.1"  # the same both ways: said once


def test_marks_beside_a_node_cover_none_of_its_routes():
    g, pos, _ = _graph("search-rescue")
    for n in g.nodes:
        dx, dy = pictures._free_direction(g, pos, n)
        x, y = pos[n]
        for m in set(g.successors(n)) | set(g.predecessors(n)):
            a = math.atan2(pos[m][1] - y, pos[m][0] - x)
            assert abs(math.remainder(math.atan2(dy, dx) - a, 2 * math.pi)) >= math.pi / 8 - 1e-9, (n, m)


def test_a_single_vertex_front_has_no_negative_axis():
    fig = pictures.new_figure()
    ax = fig.subplots()
    ax.scatter([4.0], [0.2])
    pictures._no_negative_axis(ax, [4.0], [0.2], single=True)
    assert ax.get_xlim()[0] >= 0 and ax.get_ylim()[0] >= 0 and ax.get_ylim()[1] > 0.2
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 0.0])
    pictures._no_negative_axis(ax, [0.0, 1.0], [0.0, 0.0], single=False)
    assert ax.get_ylim() == (0.0, 1.0)  # an all-zero quantity: from 0, not centred on 0


def test_the_report_counts_routes_and_directions_lists_types_and_warns_about_step_bounds(tmp_path):
    from amarlc.pipeline import verify
    from amarlc.report.markdown import report_markdown

    (tmp_path / "d.domain").write_text('domain "d"\nlocations a b c\ncost battery\n'
                                       'agent type light: battery * 0.5\nagent type heavy: battery * 2\n'
                                       'agent l1: light at a\nagent h1: heavy at a\n'
                                       'route a <-> b: battery 1\nroute b <-> c: battery 1\nroute a -> c: battery 3\n')
    (tmp_path / "m.req").write_text('mission "m" uses "d.domain"\nG1: Every location shall be visited at least once.\n'
                                    'R1: The mission shall be complete within 9 steps with probability at least 0.5.\n')
    text = report_markdown(verify(prepare(tmp_path / "m.req", CompileOptions(policies=False))))
    assert "3 routes (5 directions)" in text
    assert "light (battery \u00d7 0.5): l1" in text and "heavy (battery \u00d7 2): h1" in text
    assert "counts the moves of all agents" in text
