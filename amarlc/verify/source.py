"""The seam between the kinds of input: what every stage needs from the model a mission is checked on.

A mission is checked on the model its domain encodes or on a user's own model file (`uses model`). What differs
between the two is asked of the mission's `Source`, built once by `pipeline.prepare` (amarlc/pipeline/domain.py
and amarlc/pipeline/model.py implement it); no stage asks which kind of input it has. The verification stage
asks for the model Storm parses, the names its diagnostics suggest, the search engine's problem, the size
bound and what to change when the model is too large; the synthesis stage for the fronts and policies; the
output folder and the reports for the files and the paragraphs that describe the input.

The methods for the later stages take and return those stages' values (a `Checked`, a `Synthesised`), which
this module, below them, does not import.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from amarlc import storm
from amarlc.front.mission import Mission, Requirement

if TYPE_CHECKING:  # the same layer, the encoder and the search engine (imported when used): annotations only
    from amarlc.encode.mdp import EncodedModel
    from amarlc.search.engine import Run
    from amarlc.search.estimate import Size
    from amarlc.search.problem import Problem
    from amarlc.search.recheck import RunChain
    from amarlc.verify.values import Checked, ModelSize

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Vocabulary:
    """The names a model declares, for the diagnostics of a user's PCTL (a did-you-mean on a typo)."""

    labels: frozenset[str]  # with Storm's own "init" and "deadlock"
    rewards: frozenset[str]
    variables: frozenset[str]  # variables, constants (and a PRISM model's formulas, where known)

    @staticmethod
    def of(description: storm.ModelDescription) -> Vocabulary:
        """The names a PRISM program declares, as Storm parses it."""
        return Vocabulary(frozenset(storm.program_labels(description)) | {"init", "deadlock"},
                          frozenset(storm.program_rewards(description)),
                          frozenset(storm.program_variables(description)))


@dataclass(frozen=True)
class SearchInput:
    """What the search engine works on: the mission's graph, and the generated model its runs are composed with
    for Storm to re-check them."""

    problem: Problem
    encoded: EncodedModel
    model_text: str  # the generated PRISM text

    def count(self, limit: int, bound: int) -> Size:
        """The whole model's reachable states, counted on the graph up to `limit` (with damage, the graph is only
        the relaxation: the static bound stays)."""
        from amarlc.search.estimate import Size, count

        if self.problem.damage:
            return Size(bound)
        return count(self.problem, self.encoded, limit, bound)

    def recheck(self, runs: tuple[Run, ...], requirements: list[Requirement],
                progress: Progress | None = None) -> tuple[RunChain, ...]:
        """Every run built by Storm (the run composed with the model) and every requirement checked on it."""
        from amarlc.search.recheck import recheck_all

        return recheck_all(self.model_text, self.encoded.ir, runs, requirements, progress)


class Source(ABC):
    """What the stages need from the kind of input: the model a domain encodes, or a user's model file."""

    mission: Mission

    # --- the model ------------------------------------------------------------------------------------------

    @property
    @abstractmethod
    def encoding(self) -> str:
        """How the model came to be: the encoding ("compact", "thesis"), or "user model" (results.json)."""

    @property
    def prism_text(self) -> str | None:
        """The generated PRISM model (None: amarlc generated none)."""
        return None

    @property
    @abstractmethod
    def label(self) -> str:
        """The model in the terminal's title line: "compact encoding", "model die.prism"."""

    @property
    @abstractmethod
    def model_name(self) -> str:
        """The model in a warning's sentence: "the model", or the user's file."""

    @abstractmethod
    def description(self) -> storm.ModelDescription:
        """The model as Storm parses it."""

    @abstractmethod
    def vocabulary(self, description: storm.ModelDescription) -> Vocabulary:
        """The names the model declares, for the diagnostics of a user's PCTL."""

    @property
    @abstractmethod
    def checked_against(self) -> str:
        """What properties.props says its properties are checked against (the end of a sentence)."""

    # --- verification ---------------------------------------------------------------------------------------

    @abstractmethod
    def search_input(self) -> tuple[SearchInput | None, str]:
        """The search engine's problem, or None and why it cannot take the mission."""

    def size_bound(self) -> int:
        """An upper bound on the model's states before it is built, from its variables (0: none known)."""
        return 0

    def size_advice(self) -> list[str]:
        """What to change in the input when the model is too large (before the advice every input gets)."""
        return []

    def check_engine(self, engine: str) -> None:
        """Refuse an engine Storm cannot use on this model (a UserError), before anything is built."""

    @property
    def may_deadlock(self) -> bool:
        """Whether the model may have states without commands (a generated model has none: every over state
        loops on `end`), whose rewards Storm counts its own way."""
        return False

    # --- synthesis -------------------------------------------------------------------------------------------

    @abstractmethod
    def has_front(self) -> bool:
        """Whether the mission says what a Pareto front is of (a trade-off; on a domain, also objectives to
        minimise or maximise)."""

    @property
    @abstractmethod
    def no_front(self) -> str:
        """Why there is no front when the mission states none, in one clause."""

    @abstractmethod
    def synthesise(self, checked: Checked, progress: Progress):
        """The synthesis stage on this input: a `synthesis.Synthesised` (its fronts, policies, masks)."""

    # --- the output folder and the reports ------------------------------------------------------------------

    def files(self) -> dict[str, str]:
        """The files the input adds to an output folder, by relative path (a generated model, its graph)."""
        return {}

    def pictures(self) -> dict[str, bytes | str]:
        """The pictures of the input in an output folder (matplotlib is loaded only when they are drawn)."""
        return {}

    @abstractmethod
    def document(self) -> dict:
        """What results.json's mission entry says the mission reads: its domain or its model."""

    @abstractmethod
    def mission_markdown(self, synthesised) -> list[str]:
        """report.md's lines about the input, under "## Mission"."""

    @abstractmethod
    def model_markdown(self, size: ModelSize) -> list[str]:
        """report.md's "## Model" section: the model's size and the files describing it."""


__all__ = ["Progress", "SearchInput", "Source", "Vocabulary"]
