"""Golden cases: what `amarlc compile` writes for a case, up to (not including) building the model."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from helpers import ROOT

# the files a case pins; anything else in its folder is an input (mission, domain, map)
OUTPUTS = ("model.prism", "model.jani", "properties.props", "error.txt")


@dataclass(frozen=True)
class Case:
    name: str
    folder: Path
    mission: str  # relative to the repository root, as a user would type it there
    encoding: str = "compact"


def load_case(folder: Path) -> Case:
    data = tomllib.loads((folder / "case.toml").read_text(encoding="utf-8"))
    mission = data["mission"]
    if not (ROOT / mission).exists():  # a case's own input, beside case.toml
        mission = str((folder / mission).relative_to(ROOT))
    return Case(folder.name, folder, mission, data.get("encoding", "compact"))


def case_outputs(case: Case) -> dict[str, str]:
    """The files amarlc writes for the case, as the pipeline lists them before building the model
    (`pipeline.prepared_files`: model.prism and model.jani only for domain missions), or error.txt with the exit
    code and the rendered diagnostics of a mission with mistakes. Run from the repository root, so that paths
    print as a user would see them there."""
    from amarlc.diagnostics import AmarlcError, render_all
    from amarlc.pipeline import CompileOptions, prepare, prepared_files

    try:
        compiled = prepare(Path(case.mission), CompileOptions(encoding=case.encoding))
    except AmarlcError as exc:
        return {"error.txt": "exit 2\n" + render_all(exc.diagnostics) + "\n"}
    return {name: text for name, text in prepared_files(compiled).items() if name in OUTPUTS}
