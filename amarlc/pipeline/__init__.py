"""The pipeline behind `amarlc compile`, `check`, `pareto` and `explain`: prepare -> verify -> synthesise ->
write, and the files an output folder gets. Preparing a mission gives it its Source (verify/source.py): the
model its domain encodes (domain.py) or the user's own model file (model.py); every later stage asks that
Source what depends on the kind of input."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable

from amarlc import __version__
from amarlc.front.mission import Mission, load_mission
from amarlc.options import CompileOptions
from amarlc.output import check_destination, dumps, write_folder
from amarlc.pipeline.model import ModelSource, describe_model
from amarlc.verify.properties import parse_requirements
from amarlc.verify.source import Source
from amarlc.verify.values import Prepared

if TYPE_CHECKING:  # the later stages are imported by the functions that run them: `explain` needs none of them
    from amarlc.pipeline.domain import DomainSource
    from amarlc.synthesis import Synthesised

# CompileOptions and parse_requirements are offered here too: callers of the pipeline need nothing else
__all__ = ["CompileOptions", "DomainSource", "ModelSource", "compile_to", "describe_model", "explain",
           "explain_mission", "input_files", "output_files", "parse_requirements", "prepare", "prepare_mission",
           "prepared_files", "properties_file", "source_of", "verify", "write_to"]

Progress = Callable[[str], None]


def __getattr__(name: str):
    if name == "DomainSource":  # imported on first use (PEP 562): the encoder is loaded for domains only
        from amarlc.pipeline.domain import DomainSource

        return DomainSource
    raise AttributeError(f"module 'amarlc.pipeline' has no attribute '{name}'")


def source_of(mission: Mission, options: CompileOptions) -> Source:
    """The mission's Source: the one place that asks which kind of input a mission has. A user's model is
    loaded (Storm parses it, its constants defined); a domain is encoded."""
    if mission.model is not None:
        return ModelSource.load(mission)
    from amarlc.pipeline.domain import DomainSource  # the encoder: a user's model does not need it

    return DomainSource.encode(mission, options.encoding)


def properties_file(source: Source) -> str:
    """properties.props: every checked requirement's property, for Storm, with what to check them against."""
    from amarlc.encode.emit import environment  # jinja2: `explain` writes no file and does not load it

    mission = source.mission
    return environment().get_template("properties.props.j2").render(
        title=mission.name, version=__version__, properties=mission.requirements, against=source.checked_against)


def prepare(mission_path: str | Path, options: CompileOptions, sources=None) -> Prepared:
    """Parse, resolve and encode (or load the user's model). No model is built. `sources` (a
    `front.reader.Sources`) gives the files' texts or a Domain value for a domain file (None: the disk)."""
    return prepare_mission(load_mission(mission_path, describe_model, sources), options)


def prepare_mission(mission: Mission, options: CompileOptions) -> Prepared:
    """Encode a mission that has been read (or load the user's model). No model is built."""
    if mission.model is None:  # the encoding is the encoder's: a user's model has none (and loads no encoder)
        from amarlc.encode.mdp import ENCODINGS

        if options.encoding not in ENCODINGS:
            raise ValueError(options.encoding)
    source = source_of(mission, options)
    return Prepared(mission, options, source, properties_file)


def input_files(mission: Mission) -> tuple[str, ...]:
    """Every file a run of the mission reads: the mission, its domain and the matrix or map it imports, or
    its model (an output folder must hold none of them)."""
    return tuple(dict.fromkeys((mission.file, *mission.inputs())))


def verify(prepared: Prepared, progress: Progress | None = None) -> Synthesised:
    """Build the model once for all properties and check each requirement with Storm; then, when the
    mission states a trade-off or objectives, synthesise and re-verify its Pareto-optimal policies."""
    from amarlc.synthesis import synthesise, wanted
    from amarlc.verify import verify as check_requirements

    policies = wanted(prepared)
    return synthesise(check_requirements(prepared, policies, progress), progress)


def explain(mission_path: str | Path, options: CompileOptions) -> Prepared:
    """Translate and have Storm parse every formula; nothing is built or checked."""
    return explain_mission(load_mission(mission_path, describe_model), options)


def explain_mission(mission: Mission, options: CompileOptions) -> Prepared:
    """`explain` of a mission that has been read (amarlc.api's `explain`)."""
    prepared = prepare_mission(mission, options)
    description = prepared.description()
    parse_requirements(prepared.mission, description, prepared.source.vocabulary(description))
    return prepared


def compile_to(mission_path: str | Path, out: str | Path, options: CompileOptions,
               progress: Progress | None = None) -> Synthesised:
    """Compile a mission into the folder `out`, which is checked before any work: before the mission is read
    (against the mission file), then before anything is encoded or built (against every input)."""
    check_destination(Path(out), [mission_path])
    mission = load_mission(mission_path, describe_model)
    inputs = input_files(mission)
    check_destination(Path(out), inputs)
    prepared = prepare_mission(mission, options)
    painter = _painter(prepared)
    try:
        synthesised = verify(prepared, progress)
        write_folder(Path(out), output_files(synthesised, painter), inputs)
    finally:
        painter.close()
    return synthesised


def _painter(prepared: Prepared):
    """Where `compile` makes its pictures and the prepared files: a forked process (report/painter.py) that writes
    the generated model's files, imports matplotlib and draws the Source's pictures while Storm works; in line for
    a user's model (no files to write, no pictures but the front's) or without pictures."""
    from amarlc.report.painter import Inline, Painter, source_pictures

    if not prepared.options.pictures or prepared.mission.domain is None:
        return Inline()
    return Painter((("prepared", prepared_files, (prepared,)), ("source", source_pictures, (prepared.source,))))


def write_to(synthesised: Synthesised, out: str | Path) -> None:
    """Write what `compile_to` writes for a mission already verified into the folder `out` (amarlc.api's
    `Results.write`), the folder checked against every input first."""
    inputs = input_files(synthesised.mission)
    check_destination(Path(out), inputs)
    write_folder(Path(out), output_files(synthesised), inputs)


def prepared_files(prepared: Prepared) -> dict[str, str]:
    """What an output folder gets from the prepared mission alone, before anything is built: properties.props
    and what the Source adds (a generated model in PRISM and JANI, its graph). The golden cases pin these."""
    return {"properties.props": prepared.properties_text, **prepared.source.files()}


def output_files(s: Synthesised, painter=None) -> dict[str, bytes | str]:
    """Everything `amarlc compile` writes, by relative path: the prepared files; results.json; the Source's
    pictures; each front's documents (and pictures); the masks; and report.md, which explains the generated
    model and the fronts (with neither, results.json says everything). `painter` (report/painter.py) draws the
    pictures, in a forked process while the documents are written (`compile_to`'s); None: here, in line."""
    from amarlc.report.documents import results_document
    from amarlc.report.markdown import report_markdown
    from amarlc.report.painter import Inline, front_pictures, source_pictures
    from amarlc.synthesis.masks import mask_files

    source = s.prepared.source
    pictures = s.prepared.options.pictures
    painter = Inline() if painter is None else painter
    drawn = []  # the pictures, drawn while the documents are written
    if pictures:
        drawn.append("source")
        painter.submit("source", source_pictures, source)
        for i, front in enumerate(s.fronts):
            if front.selection is not None and front.vertices:  # the front a policy is selected from
                shown = front.selected or front.vertices[0].id
                drawn.append(f"front {i}")
                painter.submit(f"front {i}", front_pictures, front, s.mission.domain, s.policies[shown],
                               s.mission.name)
    painter.submit("prepared", prepared_files, s.prepared)
    files: dict[str, bytes | str] = dict(painter.result("prepared"))
    generated = files.keys() - {"properties.props"}  # the Source's files: a generated model, its graph
    files["results.json"] = dumps(results_document(s))
    for front in s.fronts:
        files.update(_front_files(s, front))
    if s.masks is not None:
        files.update(mask_files(s.masks))
    if generated or s.fronts:
        files["report.md"] = report_markdown(s)
    for key in drawn:
        files.update(painter.result(key))
    return files


def _front_files(s: Synthesised, front) -> dict[str, bytes | str]:
    """A front's files: for the front a policy is selected from, pareto.json and policies/P1.json, ... (its
    picture and the shown policy's routes are drawn by output_files); for a front reported whole,
    policies/<requirement>-P1.json, ..."""
    from amarlc.report.documents import synthesis_documents

    if front.selection is None:
        return {path: dumps(doc) for path, doc in front.files().items()}
    return dict(synthesis_documents(front, s.policies))
