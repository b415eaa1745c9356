"""report.md: what was asked, what was found, what to deploy or not, for the domain expert."""

from __future__ import annotations

import re

from amarlc.ir.english import plural
from amarlc.report.terminal import format_value
from amarlc.synthesis import Synthesised
from amarlc.synthesis.front import objective_formula
from amarlc.synthesis.policy import describe

_STEP_BOUND = re.compile(r"\b[FGU]\s*<=?\s*\d|\[C\s*<=?\s*\d")


def _row(cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def report_markdown(synthesised: Synthesised) -> str:
    m = synthesised.mission
    s = synthesised.stats
    front = synthesised.front
    out = [f"# {m.name}", ""]
    if front is None and synthesised.model_fronts:
        verdict = (f"{plural(len(synthesised.model_fronts), 'trade-off')} of the model, with Storm's Pareto front "
                   "and, where weighted sums apply, a re-checked policy per vertex (below)")
    elif front is None:
        verdict = "no trade-off or objective is stated, so no policy was synthesised"
    elif front.deploy:
        verdict = f"**deploy policy {front.selected}**: it meets every requirement, re-checked by Storm on the " \
                  "Markov chain it induces"
    else:
        verdict = "**do not deploy**: no policy meets the requirements"
    out += [f"Verdict: {verdict}.", ""]
    if front is not None and not front.deploy:
        out += [f"- {line}" for line in front.diagnosis] + [""]

    out += ["## Mission", ""]
    if m.domain is None and m.model is not None:
        out += [f"The requirements are checked on the model `{m.model.path}` (`uses model`).", ""]
    if m.domain is not None:
        d = m.domain
        routes = {(tuple(sorted((r.source, r.target))), r.name) for r in d.routes}
        out.append(f"Domain `{d.file}`: {plural(len(d.locations), 'location')}, {plural(len(routes), 'route')} "
                   f"({plural(len(d.routes), 'direction')}), "
                   f"{plural(len(d.agents), 'agent')} ({', '.join(f'{a.name} at {a.start}' for a in d.agents)}), "
                   f"{plural(len(d.flags), 'flag')}; agents {'may stop' if d.agents_may_stop else 'must move'}.")
        types = [t for t in d.agent_types if not t.implicit]
        if types:
            described = []
            for t in types:
                factors = ", ".join(f"{k} \u00d7 {float(v):g}" for k, v in sorted(t.factors.items()))
                members = ", ".join(a.name for a in d.agents if a.type == t.name) or "no agent"
                described.append(f"{t.name}" + (f" ({factors})" if factors else "") + f": {members}")
            out.append("")
            out.append("Agent types: " + "; ".join(described) + ".")
        if any(_STEP_BOUND.search(r.requirement.formula or "") for r in synthesised.results):
            out.append("")
            out.append("Note: a step bound (\"within k steps\") counts the moves of all agents together, one move "
                       "per step: the model has no notion of agents moving at the same time.")
        out.append("")
        goals = [g for g in m.goals]
        if goals:
            out.append("Goals (the mission is complete when they hold; caps restrict the model):")
            out.append("")
            out += [f"- {g.id}: {g.text}" for g in goals]
            out.append("")
    out += ["## Requirements", ""]
    out.append(_row(["ID", "requirement", "formula", "value", "verdict", "answered by"]))
    out.append(_row(["---"] * 6))
    for r in synthesised.results:
        req = r.requirement
        verdict = "ERROR" if r.error else ("later" if not req.checked else
                                          ("query" if r.satisfied is None else ("holds" if r.satisfied else "FAILS")))
        by = r.engine
        if r.engine == "search":
            by = f"search: {r.method}" + (f"; Storm on its run: {format_value(r.recheck.value)}"
                                          if r.recheck is not None else "")
        out.append(_row([req.id, req.text, f"`{req.formula}`" if req.formula else "", format_value(r.value), verdict,
                         by]))
    out.append("")
    if s.states is not None and s.build_seconds:
        size = (f"{s.states:,} states, {s.transitions:,} transitions, {s.choices:,} choices ("
                f"{synthesised.prepared.encoding} encoding, {s.engine} engine), built in {s.build_seconds:.2f} s.")
    else:
        size = (f"{s.text()} ({synthesised.prepared.encoding} encoding); not built: the search engine answered "
                f"on the mission's graph, exploring {s.explored or 0:,} states, and Storm re-checked every run it "
                "reported.")
    if synthesised.encoded is None:
        out += ["## Model", "", f"`{m.model.path}`: {s.states:,} states, {s.transitions:,} transitions, "
                f"{s.choices:,} choices ({s.engine} engine). Files: `properties.props`, `results.json`, "
                "`policies/`.", ""]
        out += model_fronts_markdown(synthesised)
        return "\n".join(out) + "\n"
    out += ["## Model", "", f"{size} Files: `model.prism`, `model.jani`, `properties.props`.", ""]
    if front is None:
        return "\n".join(out) + "\n"

    out += ["## Pareto front", ""]
    objectives = ", ".join(f"{o.direction}imise `{objective_formula(o)}`" for o in front.objectives)
    out.append(f"Objectives: {objectives}. "
               f"Over policies that complete the mission with probability 1 (`{front.constraints[0]}`). "
               f"{plural(len(front.vertices), 'vertex', 'vertices')}, each a deterministic policy, found by "
               f"dichotomic weighted-sum search ({front.method}) in {front.seconds:.2f} s.")
    out.append("")
    header = ["policy"] + [o.name for o in front.objectives] + ["meets every requirement", "fails", "Storm's curve"]
    out.append(_row(header))
    out.append(_row(["---"] * len(header)))
    for v in front.vertices:
        mark = f"**{v.id}**" if v.id == front.selected else v.id
        check = v.storm_check
        storm = check.status if check is not None else ""
        if check is not None and check.storm is not None:
            storm += f" ({format_value(check.storm)})"
        out.append(_row([mark] + [format_value(v.values[o.name]) for o in front.objectives]
                        + ["yes" if v.safe else "no", ", ".join(v.failed), storm]))
    out += ["", "![Pareto front](pareto.png)", ""]
    out += [f"Selection: {front.selection.text}", ""]
    rnd = front.randomised
    if rnd is not None and rnd.hull is not None:
        det = rnd.deterministic
        out.append(f"With randomised policies the best {rnd.objective.name} under {rnd.bound.name} "
                   f"{rnd.bound.op} {float(rnd.bound.value):g} is {format_value(rnd.hull)} on the convex "
                   f"front (Storm's multi-objective query: {format_value(rnd.storm)})"
                   + (f"; the selected deterministic policy has {format_value(det)}." if det is not None else "."))
        out.append("")
    if front.selected:
        v = front.vertex(front.selected)
        pol = synthesised.policies[v.id]
        out += [f"## Selected policy {v.id}", ""]
        out += ["Per agent, in order (the most likely run):", "", "```"] + describe(pol) + ["```", ""]
        if not pol.deterministic_run:
            out.append("Moves have probabilistic outcomes (damage); `policies/" + v.id + ".json` holds the "
                       "whole automaton over outcomes.")
            out.append("")
        out.append("Task partition: " + "; ".join(f"{a} serves {', '.join(locs) or 'nothing'}"
                                                  for a, locs in pol.partition.items()) + ".")
        out += ["", "Every requirement re-checked on the Markov chain the policy induces:", ""]
        out.append(_row(["ID", "value", "verdict"]))
        out.append(_row(["---"] * 3))
        for rid, (value, ok) in v.checks.items():
            out.append(_row([rid, format_value(value), "query" if ok is None else ("holds" if ok else "FAILS")]))
        out += ["", "![Routes](routes.png)", ""]
    return "\n".join(out) + "\n"


def model_fronts_markdown(synthesised: Synthesised) -> list[str]:
    """The trade-offs of a user's model: Storm's front, the vertex policies with their re-checks, or why none."""
    out: list[str] = []
    for f in synthesised.model_fronts:
        out += [f"## Pareto front of {f.requirement}", "", f"Storm's Pareto query: `{f.query}`.", ""]
        if f.storm_points:
            out.append(f"Storm's front ({plural(len(f.storm_points), 'vertex', 'vertices')}, "
                       f"{f.storm_seconds:.2f} s; points between vertices need randomised policies):")
            out.append("")
            out.append(_row([f"`{o.formula}`" for o in f.objectives]))
            out.append(_row(["---"] * len(f.objectives)))
            out += [_row([format_value(x) for x in p]) for p in f.storm_points]
        else:
            out.append(f"Storm's front: {f.storm_status}.")
        out.append("")
        if not f.vertices:
            out += [f"No policy: {f.no_policy}.", ""]
            continue
        out += [f"Policies at the vertices, by {f.method}; each re-checked on the Markov chain it induces; "
                "`policies/` holds each as state valuations -> action labels:", ""]
        header = ["policy"] + [f"`{o.formula}`" for o in f.objectives] + ["meets every requirement", "fails",
                                                                           "on Storm's front"]
        out.append(_row(header))
        out.append(_row(["---"] * len(header)))
        for v in f.vertices:
            on = "-" if v.on_storm_front is None else ("yes" if v.on_storm_front else "no")
            out.append(_row([v.id] + [format_value(x) for x in v.values] + ["yes" if v.safe else "no",
                                                                            ", ".join(v.failed), on]))
        out.append("")
    return out
