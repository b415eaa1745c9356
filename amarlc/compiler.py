"""The pipeline behind `amarlc compile` and `amarlc check`: mission -> model -> Storm -> results."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import __version__, storm
from .diagnostics import AmarlcError, BackendError, Diagnostic, Span, did_you_mean
from .encode.emit import emit_jani, emit_prism
from .encode.mdp import ENCODINGS, EncodedModel, encode
from .mission import Mission, Requirement, load_mission
from .output import dumps, write_folder

TOLERANCE = 1e-9  # a probability this close to 1 counts as 1 (Storm's sound results carry bounds)

# words of Storm's property language that are not model identifiers
STORM_WORDS = set("""P R T S LRA Pmin Pmax Rmin Rmax Tmin Tmax min max F G X U W C I multi filter forall exists
    argmin argmax count sum avg print values true false quantile Cdiscount""".split())


@dataclass(frozen=True)
class CompileOptions:
    """Every knob of a compile run (the CLI options map one-to-one onto these)."""

    encoding: str = "compact"
    """'compact' (no more state than the mission needs) or 'thesis' (the layout of the thesis's models)."""
    engine: str = "sparse"
    """Storm engine: 'sparse' (explicit; needed for schedulers) or 'dd' (symbolic, for very large models)."""
    dd_memory_mb: int = 4096
    """Memory Sylvan may reserve for the dd engine (Storm's default; too little aborts large models)."""
    pictures: bool = True
    """Draw the abstraction graph (PNG and SVG)."""


@dataclass(frozen=True)
class RequirementResult:
    requirement: Requirement
    value: float | bool | None
    satisfied: bool | None
    seconds: float
    lower: float | None = None
    upper: float | None = None
    error: str | None = None


@dataclass
class Compiled:
    mission: Mission
    options: CompileOptions
    encoded: EncodedModel
    prism_text: str
    properties_text: str
    stats: storm.ModelStats | None = None
    results: list[RequirementResult] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        if any(r.error for r in self.results):
            return 3
        if any(r.satisfied is False for r in self.results):
            return 1
        return 0

    def results_document(self) -> dict:
        s = self.stats
        return {
            "amarlc": __version__,
            "storm": storm.storm_version(),
            "mission": {"name": self.mission.name, "file": self.mission.file, "domain": self.mission.domain.file},
            "model": {
                "states": s.states, "transitions": s.transitions, "choices": s.choices, "engine": s.engine,
                "encoding": self.encoded.encoding, "build_seconds": round(s.build_seconds, 3),
            },
            "requirements": [
                {
                    "id": r.requirement.id,
                    "text": r.requirement.text,
                    "kind": r.requirement.kind,
                    "formula": r.requirement.formula,
                    "value": r.value,
                    "satisfied": r.satisfied,
                    "check_seconds": round(r.seconds, 3),
                    **({"bounds": [r.lower, r.upper]} if r.lower is not None and r.upper is not None else {}),
                    **({"note": r.requirement.note} if r.requirement.note else {}),
                    **({"error": r.error} if r.error else {}),
                }
                for r in self.results
            ],
            "summary": {
                "satisfied": sum(1 for r in self.results if r.satisfied is True),
                "failed": sum(1 for r in self.results if r.satisfied is False),
                "queries": sum(1 for r in self.results if r.satisfied is None and not r.error),
                "errors": sum(1 for r in self.results if r.error),
            },
        }


def prepare(mission_path: str | Path, options: CompileOptions) -> Compiled:
    """Parse, resolve and encode; validate every property with Storm's parser. No model is built."""
    if options.encoding not in ENCODINGS:
        raise ValueError(options.encoding)
    mission = load_mission(mission_path)
    encoded = encode(mission, options.encoding)
    prism_text = emit_prism(encoded.ir)
    props_text = properties_file(mission, encoded)
    return Compiled(mission, options, encoded, prism_text, props_text)


def verify(compiled: Compiled, progress: Callable[[str], None] | None = None) -> Compiled:
    """Build the model once for all properties and check each requirement with Storm."""
    say = progress or (lambda _msg: None)
    program = storm.parse_prism(compiled.prism_text)
    properties = parse_requirements(compiled.mission, program)
    say(f"building the model ({compiled.options.engine} engine) ...")
    built = storm.build(program, properties, compiled.options.engine, compiled.options.dd_memory_mb)
    compiled.stats = built.stats
    s = built.stats
    say(f"model: {s.states:,} states, {s.transitions:,} transitions, built in {s.build_seconds:.1f} s")
    for req, prop in zip(compiled.mission.requirements, properties):
        say(f"checking {req.id}: {req.formula}")
        res = storm.check(built, prop)
        compiled.results.append(RequirementResult(req, res.value, verdict(req, res), res.seconds, res.lower,
                                                  res.upper, res.error))
    return compiled


def verdict(req: Requirement, res: storm.CheckResult) -> bool | None:
    if res.error or res.value is None:
        return None
    if req.verdict == "one":
        return isinstance(res.value, float) and res.value >= 1 - TOLERANCE
    if req.verdict == "bool":
        return bool(res.value)
    return None


def parse_requirements(mission: Mission, program) -> list:
    """Every requirement's formula parsed by Storm; a user's PCTL that Storm rejects is a located error."""
    diags: list[Diagnostic] = []
    props = []
    labels = set(storm.program_labels(program)) | {"init", "deadlock"}
    rewards = set(storm.program_rewards(program))
    variables = set(storm.program_variables(program))
    for req in mission.requirements:
        try:
            props.append(storm.parse_property(program, req.formula))
        except storm.PropertySyntaxError as exc:
            if req.kind != "pctl":
                raise BackendError(f"internal error: Storm rejected the formula amarlc generated for {req.id}: "
                                   f"{req.formula}: {exc.message}") from None
            diags.append(pctl_syntax_diagnostic(req, exc, variables | labels))
            continue
        if req.kind == "pctl":
            diags.extend(pctl_name_diagnostics(req, labels, rewards))
    if diags:
        raise AmarlcError(diags)
    return props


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
                              code="E-pctl")
    offset = exc.position if exc.position is not None else 0
    return Diagnostic(f"requirement {req.id}: Storm cannot parse this property: {exc.message}",
                      _formula_span(req, offset), hint="see the property syntax in docs/requirements.md",
                      code="E-pctl")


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
                                      hint=did_you_mean(name, rewards) or f"reward structures: {', '.join(sorted(rewards))}",
                                      code="E-pctl"))
        elif name not in labels:
            out.append(Diagnostic(f"requirement {req.id}: the model has no label \"{name}\"",
                                  _formula_span(req, start, len(name) + 2),
                                  hint=did_you_mean(name, labels) or f"labels: {', '.join(sorted(labels))}",
                                  code="E-pctl"))
    return out


def properties_file(mission: Mission, encoded: EncodedModel) -> str:
    from .encode.emit import environment

    return environment().get_template("properties.props.j2").render(
        title=mission.name, version=__version__, properties=mission.requirements)


def output_files(compiled: Compiled) -> dict[str, bytes | str]:
    """Everything `amarlc compile` writes, by relative path."""
    from .graph import abstraction_graph, draw, graph_json

    mission = compiled.mission
    files: dict[str, bytes | str] = {
        "model.prism": compiled.prism_text,
        "model.jani": emit_jani(compiled.encoded.ir, f"{mission.name}: generated by amarlc from {mission.file}"),
        "properties.props": compiled.properties_text,
        "results.json": dumps(compiled.results_document()),
    }
    g = abstraction_graph(mission.domain)
    files["graph.json"] = graph_json(g)
    if compiled.options.pictures:
        png, svg = draw(g, mission.domain)
        files["graph.png"] = png
        files["graph.svg"] = svg
    return files


def compile_to(mission_path: str | Path, out: str | Path, options: CompileOptions,
               progress: Callable[[str], None] | None = None) -> Compiled:
    compiled = verify(prepare(mission_path, options), progress)
    write_folder(Path(out), output_files(compiled))
    return compiled
