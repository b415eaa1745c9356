"""A mission over a user's own PRISM or JANI model (`uses model`), checked on that model directly: the `Source`
of every stage's questions about such an input (verify/source.py says what each stage asks)."""

from __future__ import annotations

from pathlib import Path

from amarlc import storm
from amarlc.diagnostics import Span, UserError, error
from amarlc.front.mission import Mission, ModelInfo
from amarlc.verify.source import SearchInput, Source, Vocabulary
from amarlc.verify.values import Checked, ModelSize

CONTINUOUS = {"ctmc": "CTMC", "ma": "Markov automaton"}  # model types Storm's dd engine does not check


def describe_model(path: Path, span: Span, constants: dict[str, str] | None = None) -> ModelInfo:
    """What the front end needs to know of a user's own model (`uses model`): Storm parses it."""
    try:
        mf = storm.load_model_file(path, constants)
    except ValueError as exc:
        raise error(f"cannot use model '{path}': {exc}", span, code="E0601") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read model '{path}': {exc}", span, code="E0002") from None
    return ModelInfo(str(path), mf.kind, mf.model_type, mf.labels, mf.rewards, mf.variables,
                     constant_values=mf.constants, types=mf.types)


class ModelSource(Source):
    """The user's model file as Storm parses it, its constants defined."""

    def __init__(self, mission: Mission, model_file: storm.ModelFile):
        self.mission = mission
        self.model = mission.model  # what the front end read of it (ModelInfo)
        self.model_file = model_file

    @staticmethod
    def load(mission: Mission) -> ModelSource:
        return ModelSource(mission, storm.load_model_file(mission.model.path, dict(mission.model.constants)))

    # --- the model
    @property
    def encoding(self) -> str:
        return "user model"

    @property
    def label(self) -> str:
        return f"model {self.model.path}"

    @property
    def model_name(self) -> str:
        return self.model.path

    def description(self) -> storm.ModelDescription:
        return self.model_file.description

    def vocabulary(self, description: storm.ModelDescription) -> Vocabulary:
        """The names the front end read from the file: JANI's transient variables as labels and rewards, a
        PRISM model's formulas among the variables."""
        return Vocabulary(frozenset(self.model.labels) | {"init", "deadlock"}, frozenset(self.model.rewards),
                          frozenset(self.model.names))

    @property
    def checked_against(self) -> str:
        constants = ",".join(f"{k}={v}" for k, v in dict(self.model.constants).items())
        return f"the mission's own model, {Path(self.model.path).name}" + (
            f" (with -const {constants})" if constants else "")

    # --- verification
    def search_input(self) -> tuple[SearchInput | None, str]:
        return None, "the mission uses its own model"

    def size_advice(self) -> list[str]:
        consts = sorted(dict(self.model.constants))
        given = f" (the mission sets {', '.join(consts)})" if consts else ""
        return [f"make the model smaller: smaller constants{given} or narrower variable ranges in "
                f"{Path(self.model.path).name}"]

    def check_engine(self, engine: str) -> None:
        if engine == "dd" and self.model.model_type in CONTINUOUS:
            raise UserError(f"Storm's dd engine does not check a {CONTINUOUS[self.model.model_type]}",
                            hint="use --engine sparse (the default)")

    @property
    def may_deadlock(self) -> bool:
        return True  # a user's model may leave states without commands

    # --- synthesis
    def has_front(self) -> bool:
        from amarlc.synthesis.model_front import pareto_requirements  # the synthesis stage, when it is asked of

        return bool(pareto_requirements(self.mission))

    @property
    def no_front(self) -> str:
        return ("the mission uses an existing model and states no trade-off: policies are synthesised for its "
                "trade-offs ('Trade off ... against ...')")

    def synthesise(self, checked: Checked, progress):
        from amarlc.synthesis import synthesise_model

        return synthesise_model(checked, progress)

    # --- the output folder and the reports
    def document(self) -> dict:
        return {"model": self.model.path}

    def mission_markdown(self, synthesised) -> list[str]:
        return [f"The requirements are checked on the model `{self.model.path}` (`uses model`).", ""]

    def model_markdown(self, size: ModelSize) -> list[str]:
        s = size
        return ["## Model", "", f"`{self.model.path}`: {s.states:,} states, {s.transitions:,} transitions, "
                f"{s.choices:,} choices ({s.engine} engine). Files: `properties.props`, `results.json`, "
                "`policies/`.", ""]
