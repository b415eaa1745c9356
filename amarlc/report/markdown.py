"""report.md: what was asked, what was found, what to deploy or not, for the domain expert."""

from __future__ import annotations

from typing import Mapping, Sequence

from amarlc.ir.english import plural
from amarlc.report.terminal import format_value, open_interval, own_caveat
from amarlc.synthesis import Synthesised
from amarlc.synthesis.front import NOT_ASKED, Front, objective_formula
from amarlc.synthesis.model_front import ModelFront
from amarlc.synthesis.policy import ReadablePolicy, describe
from amarlc.verify import RequirementResult


def _row(cells) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def report_markdown(synthesised: Synthesised) -> str:
    """report.md: the verdict, the mission and its requirements, the model (the parts about the input are its
    Source's), and each front: the one a policy is selected from, or each trade-off reported whole."""
    s = synthesised
    source = s.prepared.source
    out = [f"# {s.mission.name}", ""]
    out += verdict_markdown(s)
    out += ["## Mission", ""] + source.mission_markdown(s)
    out += requirements_markdown(s)
    out += source.model_markdown(s.stats)
    for front in s.fronts:
        out += selected_front_markdown(front, s.policies, s.results) if front.selection is not None else \
            whole_front_markdown(front)
    return "\n".join(out) + "\n"


def verdict_markdown(s: Synthesised) -> list[str]:
    """Deploy which policy, do not deploy (and why), or what the fronts are."""
    front = s.front
    if front is None and s.fronts:
        verdict = (f"{plural(len(s.fronts), 'trade-off')} of the model, with Storm's Pareto front "
                   "and, where weighted sums apply, a re-checked policy per vertex (below)")
    elif front is None:
        verdict = "no trade-off or objective is stated, so no policy was synthesised"
    elif front.deploy:
        verdict = f"**deploy policy {front.selected}**: it meets every requirement, re-checked by Storm on the " \
                  "Markov chain it induces"
    else:
        verdict = "**do not deploy**: no policy meets the requirements"
    out = [f"Verdict: {verdict}.", ""]
    if front is not None and not front.deploy:
        out += [f"- {line}" for line in front.diagnosis] + [""]
    return out


def requirements_markdown(s: Synthesised) -> list[str]:
    """Every requirement: its text, formula, value, verdict and what answered it."""
    out = ["## Requirements", ""]
    out.append(_row(["ID", "requirement", "formula", "value", "verdict", "answered by"]))
    out.append(_row(["---"] * 6))
    for r in s.results:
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
    return out


def selected_front_markdown(front: Front, policies: Mapping[str, ReadablePolicy],
                            results: Sequence[RequirementResult] = ()) -> list[str]:
    """The front a policy is selected from: its vertices with their evidence, the selection, what randomised
    policies could reach, and the selected policy."""
    out: list[str] = []
    out += ["## Pareto front", ""]
    objectives = ", ".join(f"{o.direction}imise `{front.formula(o)}`" for o in front.objectives)
    over = ("policies that end the mission (complete or stuck) with probability 1, a mission that can fail"
            if front.stochastic else "policies that complete the mission with probability 1")
    out.append(f"Objectives: {objectives}. "
               f"Over {over} (`{front.constraints[0]}`). "
               f"{plural(len(front.vertices), 'vertex', 'vertices')}, each a deterministic policy, found by "
               f"dichotomic weighted-sum search ({front.method}) in {front.seconds:.2f} s.")
    out.append("")
    asked = any(v.storm_check is not None for v in front.vertices)  # Storm's curve check: with --storm-check
    header = ["policy"] + [o.name for o in front.objectives] + ["meets every requirement", "fails"] + (
        ["Storm's curve"] if asked else [])
    out.append(_row(header))
    out.append(_row(["---"] * len(header)))
    for v in front.vertices:
        mark = f"**{v.id}**" if v.id == front.selected else v.id
        check = v.storm_check
        storm = check.status if check is not None else ""
        if check is not None and check.storm is not None:
            storm += f" ({format_value(check.storm)})"
        out.append(_row([mark] + [format_value(v.values[o.name]) for o in front.objectives]
                        + ["yes" if v.safe else "no", ", ".join(v.failed)] + ([storm] if asked else [])))
    out += ["", "![Pareto front](pareto.png)", ""]
    out += [f"Selection: {front.selection.text}", ""]
    rnd = front.randomised
    if rnd is not None and rnd.hull is not None:
        det = rnd.deterministic
        out.append(f"With randomised policies the best {rnd.objective.name} under {rnd.bound.name} "
                   f"{rnd.bound.op} {float(rnd.bound.value):g} is {format_value(rnd.hull)} on the convex "
                   f"front (Storm's multi-objective query: "
                   f"{'not asked; `--storm-check` asks it' if rnd.storm == NOT_ASKED else format_value(rnd.storm)})"
                   + (f"; the selected deterministic policy has {format_value(det)}." if det is not None else "."))
        out.append("")
    if front.selected:
        v = front.vertex(front.selected)
        pol = policies[v.id]
        out += [f"## Selected policy {v.id}", ""]
        out += ["Per agent, in order (the most likely run):", "", "```"] + describe(pol) + ["```", ""]
        if not pol.deterministic_run:
            out.append("Moves have probabilistic outcomes (damage); `policies/" + v.id + ".json` holds the "
                       "whole automaton over outcomes.")
            out.append("")
        out.append("Task partition: " + "; ".join(f"{a} serves {', '.join(locs) or 'nothing'}"
                                                  for a, locs in pol.partition.items()) + ".")
        out += ["", "Every requirement re-checked on the Markov chain the policy induces:", ""]
        own = {j.requirement: j for j in front.judged}
        out.append(_row(["ID", "value", "verdict", "under its own best policy"]))
        out.append(_row(["---"] * 4))
        by_id = {r.requirement.id: r for r in results}
        for rid, (value, ok) in v.checks.items():
            j = own.get(rid)
            caveat = own_caveat(by_id.get(rid))
            alone = "" if j is None else (f"{format_value(j.own)} (" + ("query" if j.own_satisfied is None else
                                          "holds" if j.own_satisfied else "fails")
                                          + (f"; {caveat}" if caveat else "") + ")")
            out.append(_row([rid, format_value(value), "query" if ok is None else ("holds" if ok else "FAILS"), alone]))
        if front.judged:
            out += ["", "Each requirement's own row above the front is its value under its own best policy (what "
                        "'there is a policy' asks); where that differs from the deployed policy's, the last column "
                        "gives it: " + ", ".join(j.requirement for j in front.judged) + "."]
            found = [j.requirement for j in front.judged if open_interval(by_id.get(j.requirement))]
            if found:
                out[-1] += (f" For {', '.join(found)} the search left the optimum open: the value is the policy it "
                            "found, with the interval it proved (the deployed policy may do better).")
        out += ["", "![Routes](routes.png)", ""]
    return out


def whole_front_markdown(f: ModelFront) -> list[str]:
    """A trade-off reported whole (a user's model's): Storm's front, the vertex policies with their re-checks, or
    why there are none."""
    out: list[str] = []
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
        return out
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
