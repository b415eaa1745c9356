"""Plain-text tables of results, for the terminal."""

from __future__ import annotations

import math
import textwrap
from typing import TYPE_CHECKING, Mapping, Sequence

from amarlc.front.mission import Mission, Requirement
from amarlc.front.requirements.base import Probability
from amarlc.ir.english import plural

if TYPE_CHECKING:  # the synthesis stage (numpy): `amarlc explain` prints without it
    from amarlc.synthesis import Synthesised
    from amarlc.synthesis.front import Front
    from amarlc.synthesis.model_front import ModelFront
    from amarlc.synthesis.policy import ReadablePolicy
    from amarlc.verify import RequirementResult


def format_value(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "infinity"
        if value == int(value) and abs(value) < 1e12:
            return str(int(value))
        return f"{value:.6g}"
    return str(value)


def results_table(synthesised: Synthesised) -> str:
    """Every requirement's verdict and value, the model's size, and the front when there is one."""
    m = synthesised.mission
    s = synthesised.stats
    built = (f"model: {s.states:,} states, {s.transitions:,} transitions, {s.choices:,} choices; built in "
             f"{s.build_seconds:.2f} s" if s.states is not None and s.build_seconds else
             f"model: {s.text()}; the search explored {s.explored or 0:,} states")
    lines = [
        f"{m.name}  ({synthesised.prepared.source.label}, {s.engine} engine)",
        built,
        "",
    ]
    rows = [("ID", "verdict", "value", "requirement / formula")]
    for r in synthesised.results:
        if r.error:
            verdict = "ERROR"
        elif not r.requirement.checked:
            verdict = "later"
        elif r.satisfied is None:
            verdict = "query"
        else:
            verdict = "holds" if r.satisfied else "FAILS"
        rows.append((r.requirement.id, verdict, format_value(r.value), r.requirement.text))
        if r.requirement.formula:
            rows.append(("", "", "", r.requirement.formula))
        if r.engine == "search":
            on_run = f"; Storm on its run: {format_value(r.recheck.value)}" if r.recheck is not None else ""
            rows.append(("", "", "", f"search: {r.method}{on_run}"))
        for note in r.notes:
            rows.append(("", "", "", f"note: {note}"))
        if r.error:
            rows.append(("", "", "", f"Storm: {r.error}"))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    for row in rows:
        head = "  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths))
        text_width = max(30, 100 - len(head))
        wrapped = textwrap.wrap(row[3], text_width) or [""]
        lines.append(f"{head}  {wrapped[0]}".rstrip())
        for extra in wrapped[1:]:
            lines.append(" " * (len(head) + 2) + extra)
    held = sum(1 for r in synthesised.results if r.satisfied is True)
    failed = sum(1 for r in synthesised.results if r.satisfied is False)
    queries = sum(1 for r in synthesised.results if r.satisfied is None and not r.error and r.requirement.checked)
    errors = sum(1 for r in synthesised.results if r.error)
    lines.append("")
    summary = (f"{plural(held, 'holds', 'hold')}, {plural(failed, 'fails', 'fail')}, "
               f"{plural(queries, 'query', 'queries')}")
    if errors:
        summary += f", {errors} could not be checked"
    lines.append(summary)
    for f in synthesised.fronts:
        lines += ["", front_text(f, synthesised.policies, synthesised.results)]
    return "\n".join(lines)


def front_text(f: Front | ModelFront, policies: Mapping[str, ReadablePolicy],
               results: Sequence[RequirementResult] = ()) -> str:
    """A front as a table: the one a policy is selected from with that policy, or a trade-off reported whole."""
    return front_table(f, policies, results) if f.selection is not None else model_front_table(f)


def model_front_table(f: ModelFront) -> str:
    """A trade-off of a user's model: Storm's front, the vertex policies and their re-checks, or why none."""
    names = [f"{i}. {o.formula}" for i, o in enumerate(f.objectives, 1)]
    lines = [f"Pareto front of {f.requirement}: " + "  ".join(names)]
    if f.storm_points:
        lines.append(f"  Storm's front ({plural(len(f.storm_points), 'vertex', 'vertices')}, "
                     f"{f.storm_seconds:.2f} s): " + "  ".join(
                         "(" + ", ".join(format_value(x) for x in p) + ")" for p in f.storm_points))
    else:
        lines.append(f"  Storm's front: {f.storm_status}")
    if f.vertices:
        rows = [["policy"] + [f"objective {i}" for i in range(1, len(f.objectives) + 1)]
                + ["requirements", "Storm's front", "written as"]]
        for v in f.vertices:
            front = "-" if v.on_storm_front is None else ("a vertex" if v.on_storm_front else "not a vertex")
            shape = (f"{plural(len(v.choices), 'state')} -> action" if v.memory == 1 else
                     "randomised" if v.memory < 0 else f"{v.memory} memory states")
            rows.append(["  " + v.id] + [format_value(x) for x in v.values]
                        + ["all hold" if v.safe else "fails " + ", ".join(v.failed), front, shape])
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        for r in rows:
            lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        lines.append(f"  policies by {f.method.split(' (')[0]}; each re-checked on the chain it induces "
                     f"(policies/{f.requirement}-P1.json, ...)")
    elif f.no_policy:
        for text in textwrap.wrap(f"no policy: {f.no_policy}", 96, initial_indent="  ", subsequent_indent="    "):
            lines.append(text)
    return "\n".join(lines)


def front_table(f: Front, policies: Mapping[str, ReadablePolicy], results: Sequence[RequirementResult] = ()) -> str:
    """The Pareto front, the selected policy and its routes, or why nothing can be deployed."""
    from amarlc.synthesis.front import NOT_ASKED

    objs = f.objectives
    over = ("policies ending the mission with probability 1, costs until it is over" if f.stochastic else
            "policies completing the mission with probability 1")
    lines = [f"Pareto front ({', '.join(o.direction + ' ' + o.name for o in objs)}; {over}): "
             f"{plural(len(f.vertices), 'vertex', 'vertices')} in {f.seconds:.2f} s"]
    asked = any(v.storm_check is not None for v in f.vertices)  # Storm's curve check: with --storm-check
    rows = [["policy"] + [o.name for o in objs] + ["requirements"] + (["Storm's curve"] if asked else [])]
    for v in f.vertices:
        status = [v.storm_check.status if v.storm_check is not None else ""] if asked else []
        rows.append([("* " if v.id == f.selected else "  ") + v.id] + [format_value(v.values[o.name]) for o in objs]
                    + ["all hold" if v.safe else "fails " + ", ".join(v.failed)] + status)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    if "inner approximation" in f.method:
        lines.append("note: " + f.method.split("; ", 1)[1])
    if f.deploy:
        lines.append(f"selected: {f.selected} (deploy)")
        from amarlc.synthesis.policy import describe

        lines += ["  " + line for line in describe(policies[f.selected])]
        if f.judged:
            by_id = {r.requirement.id: r for r in results}
            text = (f"on the deployed policy {f.selected}, unlike under each requirement's own best policy: " +
                    ", ".join(f"{j.requirement} {format_value(j.deployed)} ({_verdict(j.deployed_satisfied)}; "
                              f"{own_value(j, by_id)})" for j in f.judged))
            lines += textwrap.wrap(text, 96, initial_indent="  ", subsequent_indent="    ")
    else:
        lines.append("DO NOT DEPLOY:")
        lines += ["  " + line for line in f.diagnosis]
    rnd = f.randomised
    if rnd is not None and rnd.hull is not None:
        storm = "the vertices' convex hull; --storm-check asks Storm too" if rnd.storm == NOT_ASKED else \
            f"Storm: {format_value(rnd.storm)}"
        lines.append(f"randomised policies could reach {rnd.objective.name} {format_value(rnd.hull)} ({storm})")
    return "\n".join(lines)


def exact_value(value: float) -> str:
    """As format_value, with every digit the number needs (a bound of 0.9000001 is no 0.9: a value of 0.9 fails it)."""
    text = format_value(value)
    return text if float(text) == value else f"{value:.15g}"


def open_interval(r: RequirementResult | None) -> str:
    """", the optimum in [lo, hi]" for a row whose value is a found policy's and not a proven optimum (the search
    left the interval open), else "" (Storm's rows: their bounds are its precision's)."""
    if r is None or r.engine != "search" or r.lower is None or r.upper is None or isinstance(r.value, bool):
        return ""
    lo, hi = float(r.lower), float(r.upper)
    if lo == hi or abs(hi - lo) <= 1e-6 * max(1.0, abs(lo), abs(hi)):
        return ""
    return f", the optimum in [{format_value(lo)}, {format_value(hi)}]"


def own_caveat(r: RequirementResult | None) -> str:
    """What a requirement's own value is where it is not its best policy's: "a found policy's, the optimum in [lo,
    hi]" where the search left the optimum open (the deployed policy may do better), "over every policy" (the worst
    policy's value) for a requirement for every policy; else ""."""
    interval = open_interval(r)
    if interval:
        return f"a found policy's{interval}"
    if r is not None and r.requirement.reading is not None and r.requirement.reading.quantifier == "forall":
        return "over every policy"
    return ""


def own_value(j, results: Mapping[str, RequirementResult]) -> str:
    """A requirement's value under its own policy, beside the deployed policy's."""
    caveat = own_caveat(results.get(j.requirement))
    return f"own {format_value(j.own)}, {caveat}" if caveat else f"own best {format_value(j.own)}"


def _verdict(ok: bool | None) -> str:
    return "query" if ok is None else ("holds" if ok else "FAILS")


def verdict_rule(req: Requirement) -> str:
    """When the requirement holds, in words."""
    if req.verdict == "one":
        return "holds when the value is 1"
    if req.verdict == "bool":
        return "holds when Storm says true"
    if req.verdict == "bound":
        if req.reading is not None and req.reading.probability == Probability.TRIGGER:
            return "holds when the value is 1"
        words = {">=": "at least", ">": "greater than", "<=": "at most", "<": "less than"}[req.bound.op]
        return f"holds when the value is {words} {exact_value(float(req.bound.value))}"
    if not req.checked:
        return "for the synthesis stage"
    return "a query: reported, not judged"


def explanation_text(mission: Mission) -> str:
    """Per requirement: ID, text, pattern and scope, readings, formula, read-back."""
    lines = [f"{mission.name}: {plural(len(mission.requirements), 'requirement')}", ""]
    for req in mission.requirements:
        lines.append(f"{req.id}: {req.text}")
        if req.reading is not None:
            r = req.reading
            prob = {"run": "probability over the whole run", "trigger": "probability for every trigger occurrence",
                    "none": "no probability"}[r.probability]
            pol = {"exists": "there is a policy", "forall": "for every policy", "query": "optimum over policies",
                   "none": "policies: not applicable"}[r.quantifier]
            lines.append(f"  pattern:  {r.pattern.replace('_', ' ')}, scope {r.scope.replace('_', ' ')}; {prob}; {pol}")
        else:
            lines.append(f"  kind:     {req.kind}")
        if req.formula:
            lines.append(f"  formula:  {req.formula}  ({verdict_rule(req)})")
        for text in textwrap.wrap(req.readback, 96, initial_indent="  reads:    ", subsequent_indent="            "):
            lines.append(text)
        if req.note:
            for text in textwrap.wrap(req.note, 96, initial_indent="  note:     ", subsequent_indent="            "):
                lines.append(text)
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
