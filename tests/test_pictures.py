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


# --- the runs' pictures (amarlc train, compare, sweep) ----------------------------------------------------------


def _metrics(seeds: int, episodes: int, rng, risk: float = 0.1, flat: bool = False):
    import numpy as np

    from amarlc.marl.interface import METRICS

    cols = list(METRICS)
    m = np.zeros((seeds, episodes, len(cols)))
    m[..., cols.index("battery")] = 50 + (0 if flat else rng.normal(0, 8, (seeds, episodes)))
    m[..., cols.index("risk")] = 0.0 if flat else np.clip(rng.normal(risk, 0.05, (seeds, episodes)), 0, None)
    m[..., cols.index("goals")] = 4.0
    return m, cols


def test_a_comparison_of_twelve_runs_gives_each_its_own_style_a_smoothed_mean_and_the_legend_outside():
    """12 runs (3 algorithms x 4 mask modes) on a 10-colour cycle repeated colours and covered the data: each
    run now has a style of its own (colour: algorithm, dash: mode), a smoothed mean with its band, and the
    legend sits beside the axes."""
    import numpy as np

    from amarlc.experiments.report import comparison_figure

    rng = np.random.default_rng(0)
    runs = []
    for algorithm in ("iql", "teamq", "wolf"):
        for mode in ("strict", "any-order", "permissive", "none"):
            m, cols = _metrics(3, 400, rng)
            runs.append((f"{algorithm} {mode}", 0.2, m, cols, algorithm, mode))
    fig = comparison_figure(runs, "twelve runs")
    battery, risk = fig.axes[:2]
    lines = [ln for ln in battery.get_lines()]
    assert len(lines) == 12
    assert len({(ln.get_color(), ln.get_linestyle(), ln.get_marker()) for ln in lines}) == 12
    assert battery.get_legend() is None and risk.get_legend() is None and len(fig.legends) == 1
    assert len(battery.collections) == 12  # a band per run
    raw = runs[0][2][..., runs[0][3].index("battery")].mean(axis=0)
    drawn = lines[0].get_ydata()
    assert np.abs(np.diff(drawn)).sum() < 0.5 * np.abs(np.diff(raw)).sum()  # smoothed, not the raw zigzag
    assert abs(drawn.mean() - raw.mean()) < 1.0


def test_flat_learning_curves_get_an_axis_from_zero_without_an_offset():
    import types

    import numpy as np

    from amarlc.experiments.report import curves_figure

    m, cols = _metrics(2, 50, np.random.default_rng(1), flat=True)
    world = types.SimpleNamespace(risk_bound=math.inf, route_damage=np.zeros((2, 3)))
    run = {"masks": "strict", "algorithm": "iql", "mission": {"name": "flat"}}
    fig = curves_figure(run, world, m, cols)
    risk = next(ax for ax in fig.axes if ax.get_ylabel() == "cumulative risk")
    assert risk.get_ylim() == (0.0, 1.0)
    battery = next(ax for ax in fig.axes if ax.get_ylabel() == "battery left (team)")
    assert battery.get_ylim()[0] == 0.0 and battery.get_ylim()[1] >= 50
    fig.canvas.draw()
    assert all(ax.yaxis.get_offset_text().get_text() == "" for ax in fig.axes)
    assert "agents damaged" not in [ax.get_ylabel() for ax in fig.axes]


def test_a_world_that_can_damage_a_robot_gets_a_panel_of_damaged_agents():
    import types

    import numpy as np

    from amarlc.experiments.report import curves_figure

    m, cols = _metrics(2, 50, np.random.default_rng(2))
    m[..., cols.index("damaged")] = (np.arange(50) % 3 == 0)
    world = types.SimpleNamespace(risk_bound=0.2, route_damage=np.array([[0.0, 0.5]]))
    fig = curves_figure({"masks": "none", "algorithm": "iql", "mission": {"name": "d"}}, world, m, cols)
    damaged = next(ax for ax in fig.axes if ax.get_ylabel() == "agents damaged")
    assert damaged.get_lines()[0].get_ydata().max() > 0


# --- the domain's pictures on a world that can damage a robot ------------------------------------------------

TAKEOVER = """domain "takeover"
locations s a b c
cost battery
agent type robot
agent type heavy: battery * 2
agent r1: robot at s
agent r2: heavy at s
agents may stop
route s -> a: battery 1, damage 0.3
route a -> c: battery 1
route s -> b: battery 3, risk 0.1
route b -> c: battery 3 [heavy: battery 1]
flags at c
"""


def _takeover(tmp_path, objectives: str = "R1: Minimise the expected battery until the mission is complete.\n"):
    from amarlc.pipeline import verify

    (tmp_path / "d.domain").write_text(TAKEOVER)
    (tmp_path / "m.req").write_text('mission "takeover" uses "d.domain"\n'
                                    "G1: At least 1 of the 1 flags shall be collected.\n" + objectives)
    return verify(prepare(tmp_path / "m.req", CompileOptions(pictures=False)))


def test_a_one_vertex_front_lists_only_the_markers_it_draws(tmp_path):
    s = _takeover(tmp_path)
    assert len(s.front.vertices) == 1 and s.front.vertices[0].safe
    fig = pictures.pareto_figure(s.front, "takeover")
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["selected: P1", "meets every requirement"]


def test_the_fronts_axis_says_flags_where_the_mission_says_flags(tmp_path):
    s = _takeover(tmp_path, "T1: Trade off flags against battery.\n")
    fig = pictures.pareto_figure(s.front, "takeover")
    assert fig.axes[0].get_xlabel() == "flags collected (maximise)"
    assert fig.axes[0].get_ylabel() == "battery (minimise)"


def test_the_graph_draws_damage_apart_from_risk_and_each_types_own_values(tmp_path):
    from matplotlib.text import Annotation

    s = _takeover(tmp_path)
    g = abstraction_graph(s.mission.domain)
    assert pictures._route_label(g, "b", "c") == "battery 3 [heavy: battery 1]"
    assert pictures._route_label(g, "s", "a") == "battery 1, dmg 0.3 [heavy: battery 2, dmg 0.3]"
    fig = pictures.graph_figure(g, s.mission.domain)
    ax = fig.axes[0]
    arrows = {}
    for a in ax.texts:
        if isinstance(a, Annotation) and a.arrow_patch is not None:
            arrows[(a.xyann, a.xy)] = a.arrow_patch
    pos = layout(g, s.mission.domain)
    damage_only = arrows[(tuple(pos["s"]), tuple(pos["a"]))]
    risky = arrows[(tuple(pos["s"]), tuple(pos["b"]))]
    assert damage_only.get_linestyle() == "--" and damage_only.get_edgecolor()[:3] != risky.get_edgecolor()[:3]
    assert risky.get_linestyle() == "-"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["risky route", "can damage a robot"]


def test_the_routes_say_who_takes_over_after_damage(tmp_path):
    from amarlc.synthesis.policy import after_damage

    s = _takeover(tmp_path)
    policy = s.policies[s.front.selected]
    said = after_damage(policy)
    assert said == ["if r1 is damaged on s -> a (p 0.3): r2: s -> b -> c; then the mission is complete"]
    fig = pictures.routes_figure(s.mission.domain, policy, "takeover")
    assert said[0] in [t.get_text() for t in fig.texts]
    assert "the most likely run" in fig.axes[0].get_title()
