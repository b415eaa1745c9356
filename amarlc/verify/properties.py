"""Every checked requirement's property parsed by Storm before anything is built: a user's PCTL that Storm
rejects, or that names a label or reward the model lacks, is a located error in the mission file."""

from __future__ import annotations

import re

from amarlc import storm
from amarlc.diagnostics import AmarlcError, Diagnostic, InternalError, Span, did_you_mean
from amarlc.front.mission import Mission, Requirement, RequirementKind
from amarlc.front.requirements.base import StateFilter
from amarlc.verify.source import Vocabulary

# words of Storm's property language that are not model identifiers
STORM_WORDS = set("""P R T S LRA Pmin Pmax Rmin Rmax Tmin Tmax min max F G X U W C I multi filter forall exists
    argmin argmax count sum avg print values true false quantile Cdiscount""".split())


def parse_requirements(mission: Mission, description: storm.ModelDescription,
                       vocabulary: Vocabulary | None = None) -> list[storm.Property]:
    """Every checked requirement's formula parsed by Storm; a user's PCTL that Storm rejects is a located error.
    `vocabulary`: the names the diagnostics suggest (the Source's; default: those the description declares)."""
    diags: list[Diagnostic] = []
    props = []
    names = vocabulary if vocabulary is not None else Vocabulary.of(description)
    labels, rewards, variables = set(names.labels), set(names.rewards), set(names.variables)
    for req in mission.requirements:
        if not req.checked:
            continue
        try:
            props.append(requirement_property(description, req.formula, req.over))
        except storm.PropertySyntaxError as exc:
            if req.kind != RequirementKind.PCTL:  # amarlc wrote it, {expressions} included (the front end checks them)
                raise InternalError(f"internal error: Storm rejected the formula amarlc generated for {req.id}: "
                                    f"{req.formula}: {exc.message}") from None
            diags.append(pctl_syntax_diagnostic(req, exc, variables | labels))
            continue
        if req.kind == RequirementKind.PCTL:
            diags.extend(pctl_name_diagnostics(req, labels, rewards))
    if diags:
        raise AmarlcError(mission.lines.quote(diags))
    return props


def requirement_property(description: storm.ModelDescription, formula: str, over: StateFilter | None
                         ) -> storm.Property:
    """A requirement's formula parsed by Storm; a value over a set of states (Storm's filter(op, formula, states),
    which stormpy would not apply) as its formula aggregated over the states where the set's state formula holds."""
    prop = storm.parse_property(description, formula)
    if over is None:
        return prop
    return storm.over_states(prop, over.op, storm.parse_property(description, over.states_text))


def _formula_span(req: Requirement, offset: int, length: int = 1) -> Span:
    base = req.formula_span or req.span
    return Span(base.file, base.line, base.column + offset, base.line, base.column + offset + length)


def pctl_syntax_diagnostic(req: Requirement, exc: storm.PropertySyntaxError, known: set[str]) -> Diagnostic:
    # a name Storm does not know is the commonest mistake; Storm only says "expecting <basic path formula>"
    for m in _identifiers(req.formula):
        name = m.group(0)
        if name not in STORM_WORDS and name not in known and not name.isdigit():
            return Diagnostic(f"requirement {req.id}: '{name}' is not a variable, constant or label of the model",
                              _formula_span(req, m.start(), len(name)),
                              hint=did_you_mean(name, known) or
                              f"the model's variables and labels: {', '.join(sorted(known)[:12])}; labels are "
                              "written in quotes, e.g. \"done\"",
                              code="E0602")
    if "=>" in req.formula:
        at = req.formula.index("=>")
        return Diagnostic(f"requirement {req.id}: Storm's property language has no '=>'",
                          _formula_span(req, at, 2), hint="write !a | b, or state it in English ('Whenever a, ...')",
                          code="E0602")
    offset = exc.position if exc.position is not None else 0
    return Diagnostic(f"requirement {req.id}: Storm cannot parse this property: {exc.message}",
                      _formula_span(req, offset), hint="see the property syntax in docs/requirements.md",
                      code="E0602")


def _identifiers(formula: str):
    masked = re.sub(r'"[^"]*"', lambda m: " " * len(m.group(0)), formula)
    return re.finditer(r"(?<![\w.])[A-Za-z_][A-Za-z0-9_]*", masked)


def pctl_name_diagnostics(req: Requirement, labels: set[str], rewards: set[str]) -> list[Diagnostic]:
    """Storm parses unknown labels and reward names and only fails when checking; catch them here."""
    out = []
    for m in re.finditer(r'(\{\s*)?"([^"]*)"', req.formula):
        name = m.group(2)
        start = m.start(2) - 1
        if m.group(1) is not None:
            if name not in rewards:
                out.append(Diagnostic(f"requirement {req.id}: the model has no reward structure \"{name}\"",
                                      _formula_span(req, start, len(name) + 2),
                                      hint=did_you_mean(name, rewards) or
                                      f"reward structures: {', '.join(sorted(rewards))}", code="E0603"))
        elif name not in labels:
            out.append(Diagnostic(f"requirement {req.id}: the model has no label \"{name}\"",
                                  _formula_span(req, start, len(name) + 2),
                                  hint=did_you_mean(name, labels) or f"labels: {', '.join(sorted(labels))}",
                                  code="E0603"))
    return out
