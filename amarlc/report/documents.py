"""The JSON documents a compile leaves: results.json, pareto.json, policies/*.json, and the explanation
of `amarlc explain --json`."""

from __future__ import annotations

from typing import TYPE_CHECKING

from amarlc import __version__, storm
from amarlc.front.mission import Mission, Requirement
from amarlc.output import dumps
from amarlc.report.terminal import verdict_rule
from amarlc.synthesis.policy import policy_document

if TYPE_CHECKING:
    from amarlc.synthesis import Synthesised
    from amarlc.synthesis.front import Front, TwoJudgements, Vertex
    from amarlc.synthesis.policy import ReadablePolicy
    from amarlc.verify import RequirementResult

# the documents' formats: each has a JSON Schema beside this module (results.schema.json, pareto.schema.json);
# docs/files.md says what may change within a version
RESULTS_FORMAT = "amarlc-results/1"
PARETO_FORMAT = "amarlc-pareto/1"
RANDOMISED_NOT_COMPUTED = {"status": "not computed (needs two objectives and one bound on the second)"}


def results_document(s: Synthesised) -> dict:
    """results.json: the model, every requirement's value and verdict, the policy to deploy (or not)."""
    m = s.mission
    results = s.results
    whole = [f for f in s.fronts if f.selection is None]  # fronts no policy is selected from: each reported whole
    deployed = {j.requirement: j for j in s.front.judged} if s.front is not None else {}
    return {
        "format": RESULTS_FORMAT,
        "amarlc": __version__,
        "storm": storm.storm_version(),
        "mission": {"name": m.name, "file": m.file, **s.prepared.source.document()},
        "model": model_entry(s),
        "requirements": [requirement_entry(r, deployed.get(r.requirement.id)) for r in results],
        **({"policy": policy_entry(s.front)} if s.front is not None else {}),
        **({"pareto": [f.document() for f in whole]} if whole else {}),
        "summary": {
            "satisfied": sum(1 for r in results if r.satisfied is True),
            "failed": sum(1 for r in results if r.satisfied is False),
            "queries": sum(1 for r in results if r.satisfied is None and not r.error and r.requirement.checked),
            "errors": sum(1 for r in results if r.error),
        },
    }


def model_entry(s: Synthesised) -> dict:
    """The model's size as Storm built it, or (when the search engine answered without building it) its
    estimate and the states the search explored; which engine answered."""
    stats = s.stats
    out = {"states": stats.states, "transitions": stats.transitions, "choices": stats.choices,
           "engine": stats.engine, "encoding": s.prepared.encoding, "build_seconds": round(stats.build_seconds, 3)}
    if stats.estimate is not None and stats.estimate.bound:
        out["estimate"] = stats.estimate.document()
    if stats.explored is not None:
        out["search_explored"] = stats.explored
    return out


def _checks(v: Vertex) -> dict:
    return {rid: {"value": value, "satisfied": ok} for rid, (value, ok) in v.checks.items()}


def policy_entry(front: Front) -> dict:
    if not front.deploy:
        return {"selected": None, "verdict": "do not deploy", "diagnosis": list(front.diagnosis)}
    v = front.vertex(front.selected)
    return {"selected": v.id, "verdict": "deploy", "values": dict(v.values), "file": f"policies/{v.id}.json",
            "requirements": _checks(v), "method": front.method}  # requirements: Storm on the policy's chain


def requirement_entry(r: RequirementResult, deployed: TwoJudgements | None = None) -> dict:
    """A requirement's value under its own best policy, and (`deployed`) on the deployed policy when they
    differ."""
    req = r.requirement
    out = {
        "id": req.id,
        "text": req.text,
        "kind": req.kind,
        "formula": req.formula,
        "value": r.value,
        "satisfied": r.satisfied,
        "check_seconds": round(r.seconds, 3),
        "readback": req.readback,
    }
    out.update(explanation(req))
    if req.divisor:  # an average per step: Storm's value of `formula` divided by the horizon's length
        out["divided_by"] = float(req.divisor)
    if deployed is not None:
        out["deployed_policy"] = deployed.document()
    if r.engine:
        out["engine"] = r.engine
    if r.solver:
        out["solver"] = r.solver
    if r.method:
        out["method"] = r.method
    if r.engine == "search":
        out["storm_recheck"] = r.recheck.document() if r.recheck is not None else {
            "status": "nothing to re-check: the answer is by construction or by exhausting the graph"}
    if r.lower is not None and r.upper is not None:
        out["bounds"] = [r.lower, r.upper]
    if r.initial is not None:
        out["initial_states"] = r.initial.document()
    if r.state_set is not None:
        out["state_set"] = r.state_set.document()
    notes = [n for n in [req.note, *r.notes] if n]
    if notes:
        out["note"] = "; ".join(notes)
    if not req.checked:
        out["checked"] = False
    if r.error:
        out["error"] = r.error
    return out


def explanation(req: Requirement) -> dict:
    """The reading of a requirement, for results.json and `amarlc explain --json`."""
    out: dict = {}
    if req.reading is not None:
        out["pattern"] = req.reading.pattern
        out["scope"] = req.reading.scope
        out["probability_reading"] = {"run": "over the whole run", "trigger": "for every trigger occurrence",
                                      "none": "no probability"}[req.reading.probability]
        out["policies"] = {"exists": "there is a policy", "forall": "for every policy",
                           "query": "optimum over policies", "none": "not applicable"}[req.reading.quantifier]
    if req.bound is not None:
        out["bound"] = {"op": req.bound.op, "value": float(req.bound.value)}
    if req.over is not None:  # a value over a set of states (Storm's filter)
        out["over_states"] = {"aggregate": {"min": "least", "max": "greatest", "avg": "average"}[req.over.op],
                              "states": req.over.states_text}
    if req.details:
        out["details"] = req.details
    return out


def explanation_document(mission: Mission) -> dict:
    """`amarlc explain --json`: per requirement its reading, formula, verdict rule and read-back."""
    return {"mission": mission.name, "requirements": [
        {"id": r.id, "text": r.text, "kind": r.kind, "formula": r.formula, "readback": r.readback,
         "verdict": verdict_rule(r), **({"note": r.note} if r.note else {}), **explanation(r)}
        for r in mission.requirements]}


def pareto_document(front: Front) -> dict:
    """pareto.json: the objectives, every vertex with its evidence, the selection and its outcome."""
    return {
        "format": PARETO_FORMAT,
        "objectives": [{"name": o.name, "formula": front.formula(o), "direction": o.direction}
                       for o in front.objectives],
        "constraints": list(front.constraints),
        "vertices": [
            {"id": v.id, "values": dict(v.values), "weights": list(v.weights), "policy": v.id, "safe": v.safe,
             "fails": v.failed, "storm_check": v.storm_check.document() if v.storm_check is not None else {}}
            for v in front.vertices],
        "selected": front.selected,
        "selection": front.selection.document(),
        "randomised": front.randomised.document() if front.randomised is not None else RANDOMISED_NOT_COMPUTED,
        "diagnosis": list(front.diagnosis),
        "seconds": round(front.seconds, 3),
        "method": front.method,
        "model": "model.prism",
        # a mission that can fail: the probability of completing against costs until the mission is over
        **({"stochastic": True} if front.stochastic else {}),
    }


def vertex_document(v: Vertex, policy: ReadablePolicy) -> dict:
    """policies/P1.json: the vertex's values, its re-checked requirements, and the policy read back."""
    return {"id": v.id, "values": dict(v.values), "weights": list(v.weights), "safe": v.safe,
            "requirements": _checks(v), **policy_document(policy)}


def synthesis_documents(front: Front, policies: dict[str, ReadablePolicy]) -> dict[str, str]:
    """pareto.json and policies/*.json, by relative path."""
    files = {"pareto.json": dumps(pareto_document(front))}
    for v in front.vertices:
        files[f"policies/{v.id}.json"] = dumps(vertex_document(v, policies[v.id]))
    return files
