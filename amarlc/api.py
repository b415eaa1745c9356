"""amarlc as a Python library: the public API (docs/api.md). Everything else in the package is private.

    import amarlc.api as amarlc

    mission = amarlc.read("examples/search-rescue/mission.req")   # or read(text=..., domain=...)
    amarlc.explain(mission)                                       # how each requirement was read
    results = amarlc.check(mission, storm_check=False)            # Storm: every requirement, the front, a policy
    results.front, results.policy                                 # the trade-off, the selected policy per agent
    table = results.masks()                                       # amarlc.masks.MaskTable, in memory
    run = amarlc.train(mission, masks=table, episodes=300, seeds=3)
    run.metrics                                                   # (seeds, episodes, columns), numpy
    amarlc.evaluate(run)

The values returned hold the compiler's own frozen values (`Results.value` is the pipeline's `Synthesised`,
`Front.value` the synthesis stage's front, ...), and show themselves in Jupyter (`_repr_html_`: tables, the
front and the routes as inline SVG, learning curves); `to_pandas()` gives the shown table as a DataFrame when
pandas is installed. Nothing is printed: a mistake raises `AmarlcError`, whose `diagnostics` are located
(file, line, column, code) and whose `str` is their rendering. Training shows a progress bar (tqdm.auto) when
tqdm is installed and `progress` is left on.

The command line calls the same functions of the pipeline and the experiments as these (pipeline.prepare_mission,
verify, write_to, explain_mission; experiments.train.train, run.evaluate_metrics): there is no second path.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from amarlc import __version__
from amarlc.diagnostics import AmarlcError, Diagnostic
from amarlc.front.domain import Domain
from amarlc.front.mission import Mission
from amarlc.masks import MaskTable
from amarlc.options import DD_MEMORY_MB, STORM_TIMEOUT

if TYPE_CHECKING:
    import pandas

    from amarlc.front.reader import Sources
    from amarlc.synthesis import Synthesised
    from amarlc.synthesis.front import Front as StageFront
    from amarlc.synthesis.model_front import ModelFront
    from amarlc.synthesis.policy import ReadablePolicy
    from amarlc.verify import Prepared, RequirementResult

__all__ = ["AmarlcError", "Comparison", "Diagnostic", "Domain", "Evaluation", "Explanation", "Front", "MaskTable",
           "Mission", "Policy", "Results", "Run", "__version__", "check", "compare", "evaluate", "explain", "read",
           "train"]

_MASK_MODES = ("strict", "any-order", "permissive", "none")


def _to_pandas(rows: Sequence[Mapping[str, object]]) -> pandas.DataFrame:
    try:
        import pandas
    except ImportError:
        raise ImportError("to_pandas() needs pandas: pip install pandas") from None
    return pandas.DataFrame([dict(r) for r in rows])


# --- reading -----------------------------------------------------------------------------------------------------


def read(path: str | Path | None = None, *, text: str | None = None, domain: str | Path | Domain | None = None,
         domain_text: str | None = None) -> Mission:
    """A mission, read and resolved with its domain (or its user's model): every independent error is raised at
    once, as one `AmarlcError` with located diagnostics.

    `path`: the mission file; with `text`, the mission's text as if it were that file (default `mission.req` in
    the current folder: its `uses` and the domain's imports are found from that folder). The domain the
    mission's `uses` names can be replaced: by another domain file (`domain`, a path), a `Domain` value
    (`domain`, e.g. `read(...).domain` of another mission), or a text (`domain_text`, read as the named file,
    its imports found from there). A user's PRISM/JANI model is the file the mission names (Storm reads files)."""
    from amarlc.front.mission import read_mission
    from amarlc.front.reader import DISK, Reader
    from amarlc.pipeline import describe_model

    if text is None and path is None:
        raise ValueError("read() needs a mission: a path, or text=")
    if domain is not None and domain_text is not None:
        raise ValueError("give the domain as a path or value (domain=) or as text (domain_text=), not both")
    file = Path(path) if path is not None else Path("mission.req")
    sources: Sources = DISK
    if isinstance(domain, (str, Path)):
        result = Reader(DISK).domain(domain)
        if result.domain is None or any(d.severity == "error" for d in result.diagnostics):
            raise AmarlcError([d for d in result.diagnostics if d.severity == "error"] or result.diagnostics)
        domain = result.domain
    if domain is not None or domain_text is not None:
        sources = _GivenDomain(domain, domain_text)
    return read_mission(file, text, describe_model, sources).checked()


@dataclass(frozen=True)
class _GivenDomain:
    """The disk, except for the domain file a mission names: a Domain value, or a text read as that file."""

    value: Domain | None
    text_: str | None

    def text(self, path: Path, what: str, span: Any) -> str | Diagnostic:
        from amarlc.front.reader import DISK

        if self.text_ is not None and what == "domain file":
            return self.text_
        return DISK.text(path, what, span)

    def domain(self, path: Path) -> Domain | None:
        return self.value


# --- explaining --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Explanation:
    """How each requirement was read (`amarlc explain`): pattern and scope, Storm's formula (parsed by Storm),
    when it holds, an English read-back. `value`: the prepared mission (nothing built or checked)."""

    value: Prepared

    @property
    def mission(self) -> Mission:
        return self.value.mission

    def document(self) -> dict[str, Any]:
        """What `amarlc explain --json` prints."""
        from amarlc.report.documents import explanation_document

        return explanation_document(self.mission)

    def rows(self) -> list[dict[str, object]]:
        from amarlc.report.html import explanation_rows

        return explanation_rows(self.mission)

    def to_pandas(self) -> pandas.DataFrame:
        return _to_pandas(self.rows())

    def __str__(self) -> str:
        from amarlc.report.terminal import explanation_text

        return explanation_text(self.mission)

    def _repr_html_(self) -> str:
        from amarlc.report.html import explanation_html

        return explanation_html(self.mission)


def _mission(mission: Mission | str | Path) -> Mission:
    return mission if isinstance(mission, Mission) else read(mission)


def explain(mission: Mission | str | Path, *, encoding: str = "compact") -> Explanation:
    """Translate every requirement of a mission (a `Mission`, or a mission file to `read`) and have Storm parse
    each formula; nothing is built or checked."""
    from amarlc.options import CompileOptions
    from amarlc.pipeline import explain_mission

    return Explanation(explain_mission(_mission(mission), CompileOptions(encoding=encoding, pictures=False)))


# --- checking ----------------------------------------------------------------------------------------------------


def check(mission: Mission | str | Path, *, engine: str = "auto", encoding: str = "compact",
          max_states: int | None = None, memory_mb: int | None = None, dd_memory_mb: int = DD_MEMORY_MB,
          policies: bool = True, masks: bool = True, storm_check: bool = True, storm_timeout: float = STORM_TIMEOUT,
          mask_policy: str | None = None, progress: Callable[[str], None] | None = None) -> Results:
    """Check every requirement of a mission (a `Mission`, or a mission file to `read`) with Storm (or the search
    engine, Storm re-checking its runs: `engine`, as `--engine`), within the limits (`max_states`, `memory_mb`,
    `dd_memory_mb`); then, when the mission states a trade-off or objectives and `policies` is on, its Pareto
    front of deterministic policies, each re-checked on its induced chain, the selected one and (with `masks`)
    its masks. `storm_check`: also ask Storm's multi-objective engine whether each vertex is on its Pareto curve
    (slow; off gives the same front). `mask_policy`: the vertex to make masks from instead of the selected one.
    `progress`: called with each progress line (nothing is printed)."""
    from amarlc.options import CompileOptions
    from amarlc.pipeline import prepare_mission, verify

    options = CompileOptions(encoding=encoding, engine=engine, max_states=max_states, memory_mb=memory_mb,
                             dd_memory_mb=dd_memory_mb, policies=policies, masks=masks, storm_check=storm_check,
                             storm_timeout=storm_timeout, mask_policy=mask_policy)
    return Results(verify(prepare_mission(_mission(mission), options), progress))


@dataclass(frozen=True)
class Results:
    """A checked mission: every requirement's value and verdict, its fronts and policies, its masks.
    `value`: the pipeline's own frozen value (`amarlc.synthesis.Synthesised`)."""

    value: Synthesised

    @property
    def mission(self) -> Mission:
        return self.value.mission

    @property
    def requirements(self) -> tuple[RequirementResult, ...]:
        """Each requirement's result (`requirement`, `value`, `satisfied`, `error`, ...), in the mission's order."""
        return self.value.results

    @property
    def warnings(self) -> tuple[Diagnostic, ...]:
        """The mission's warnings and the checks' (what the command line prints on stderr), located."""
        return (*self.value.mission.warnings, *self.value.checked.warnings)

    @property
    def holds(self) -> bool:
        """Every requirement holds and, when the mission states a trade-off, a policy is selected (exit 0)."""
        return self.value.exit_code == 0

    @property
    def fronts(self) -> tuple[Front, ...]:
        """Every front (a domain's, or each trade-off of a user's model)."""
        return tuple(Front(f, self.value) for f in self.value.fronts)

    @property
    def front(self) -> Front | None:
        """The front a policy is selected from, or None (no trade-off, or `policies=False`)."""
        f = self.value.front
        return Front(f, self.value) if f is not None else None

    @property
    def policy(self) -> Policy | None:
        """The selected policy, per agent (None: no front, or "do not deploy")."""
        f = self.value.front
        return self.policy_of(f.selected) if f is not None and f.selected is not None else None

    def policy_of(self, vertex: str) -> Policy:
        """The policy of a vertex of the front ("P1", ...)."""
        if vertex not in self.value.policies:
            raise AmarlcError.of(f"no policy {vertex!r} on the front (it has {', '.join(self.value.policies)})",
                                 "E0004")
        return Policy(vertex, self.value.policies[vertex], self.value)

    def masks(self) -> MaskTable:
        """The selected policy's masks as the runtime reads them (what masks/masks.json holds), in memory; an
        `AmarlcError` saying why when there are none (the verdict is "do not deploy", no trade-off, ...)."""
        from amarlc.synthesis.masks import masks_document

        m = self.value.masks
        if m is None:
            why = self.value.mask_problem or "masks were not asked for (check(..., masks=False))"
            raise AmarlcError.of(f"no masks: {why}", "E0805")
        return MaskTable.from_document(masks_document(m))

    def document(self) -> dict[str, Any]:
        """results.json's content."""
        from amarlc.report.documents import results_document

        return results_document(self.value)

    def files(self) -> dict[str, bytes | str]:
        """Every file `write` writes, by relative path (what `amarlc compile` writes)."""
        from amarlc.pipeline import output_files

        return output_files(self.value)

    def write(self, folder: str | Path) -> Path:
        """Write what `amarlc compile` writes into `folder` (atomically, refusing a folder that holds anything
        amarlc did not write or any input of the mission; docs/files.md); returns the folder."""
        from amarlc.pipeline import write_to

        write_to(self.value, folder)
        return Path(folder)

    def rows(self) -> list[dict[str, object]]:
        from amarlc.report.html import results_rows

        return results_rows(self.value)

    def to_pandas(self) -> pandas.DataFrame:
        """One row per requirement: id, verdict, value, satisfied, requirement, formula."""
        return _to_pandas(self.rows())

    def __str__(self) -> str:
        from amarlc.report.terminal import results_table

        return results_table(self.value)

    def _repr_html_(self) -> str:
        from amarlc.report.html import results_html

        return results_html(self.value)


@dataclass(frozen=True)
class Front:
    """A Pareto front of deterministic policies, each vertex re-checked on its induced chain. `value`: the
    synthesis stage's front (`amarlc.synthesis.front.Front`, or a user's model's `ModelFront`)."""

    value: StageFront | ModelFront
    results: Synthesised = field(repr=False)

    @property
    def vertices(self) -> tuple[str, ...]:
        return tuple(v.id for v in self.value.vertices)

    @property
    def selected(self) -> str | None:
        """The selected vertex (None: "do not deploy", or a front reported whole)."""
        return getattr(self.value, "selected", None)

    def values(self) -> dict[str, dict[str, float]]:
        """Each vertex's objectives' values on its chain: {"P1": {"flags": 4.0, "risk": 0.1}, ...}."""
        from amarlc.synthesis.front import Front as StageFront

        f = self.value
        if isinstance(f, StageFront):
            return {v.id: {o.name: float(v.values[o.name]) for o in f.objectives} for v in f.vertices}
        return {v.id: {f"objective {i}": float(x) for i, x in enumerate(v.values, 1)} for v in f.vertices}

    def svg(self) -> bytes | None:
        """The front drawn as pareto.svg is (None: a trade-off of a user's model, reported as a table)."""
        from amarlc.synthesis.front import Front as StageFront

        if not isinstance(self.value, StageFront) or not self.value.vertices:
            return None
        from amarlc.report.pictures import pareto_picture

        return pareto_picture(self.value, self.results.mission.name)[1]

    def document(self) -> dict[str, Any]:
        """pareto.json's content (a front with a selection), or the front as results.json reports it whole."""
        from amarlc.report.documents import pareto_document
        from amarlc.synthesis.front import Front as StageFront

        return pareto_document(self.value) if isinstance(self.value, StageFront) else self.value.document(full=True)

    def rows(self) -> list[dict[str, object]]:
        from amarlc.report.html import front_rows

        return front_rows(self.value)

    def to_pandas(self) -> pandas.DataFrame:
        return _to_pandas(self.rows())

    def __str__(self) -> str:
        from amarlc.report.terminal import front_text

        return front_text(self.value, self.results.policies)

    def _repr_html_(self) -> str:
        from amarlc.report.html import front_html

        return front_html(self.value, self.svg())


@dataclass(frozen=True)
class Policy:
    """A vertex's policy read back per agent: the locations each enters, its moves along the most likely run.
    `value`: the synthesis stage's `ReadablePolicy`."""

    id: str
    value: ReadablePolicy
    results: Synthesised = field(repr=False)

    @property
    def routes(self) -> dict[str, list[str]]:
        """Per agent, the locations it enters, in order."""
        return {agent: list(locations) for agent, locations in self.value.partition.items()}

    def document(self) -> dict[str, Any]:
        """policies/<id>.json's policy part."""
        from amarlc.synthesis.policy import policy_document

        return dict(policy_document(self.value))

    def svg(self) -> bytes | None:
        """The routes drawn as routes.svg is (None: a user's model, which has no domain to draw)."""
        domain = self.results.mission.domain
        if domain is None:
            return None
        from amarlc.report.pictures import routes_picture

        return routes_picture(domain, self.value, self.results.mission.name)[1]

    def rows(self) -> list[dict[str, object]]:
        from amarlc.report.html import policy_rows

        return policy_rows(self.value)

    def to_pandas(self) -> pandas.DataFrame:
        return _to_pandas(self.rows())

    def _repr_html_(self) -> str:
        from amarlc.report.html import policy_html

        return policy_html(self.id, self.value, self.svg())


# --- learning ----------------------------------------------------------------------------------------------------


@contextmanager
def _bar(seeds: list[int], episodes: int, show: bool) -> Iterator[Callable[[int, int], None]]:
    """A progress bar over seeds x episodes (tqdm.auto: a widget in a notebook, stderr elsewhere), or nothing."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        show = False
    if not show:
        yield lambda seed, episode: None
        return
    done = dict.fromkeys(seeds, 0)
    with tqdm(total=len(seeds) * episodes, unit="episode", desc="training", leave=False) as bar:
        def update(seed: int, episode: int) -> None:
            bar.update(episode - done[seed])
            done[seed] = episode

        yield update


@dataclass(frozen=True, eq=False)  # compared by identity: it holds arrays
class Run:
    """A finished training run: its folder (run.json, metrics.csv, summary.json, ...: docs/files.md), every
    seed's per-episode metrics as an array of shape (seeds, episodes, columns), and summary.json's content."""

    folder: Path
    seeds: tuple[int, ...]
    columns: tuple[str, ...]
    metrics: np.ndarray
    summary: dict[str, Any]
    _temporary: object = field(default=None, repr=False, compare=False)  # a TemporaryDirectory kept with the run

    def curve(self, column: str) -> np.ndarray:
        """One metric per seed and episode: shape (seeds, episodes) ("battery", "risk", "goals", ...)."""
        if column not in self.columns:
            raise AmarlcError.of(f"no metric {column!r} (the run has {', '.join(self.columns)})", "E0004")
        return self.metrics[:, :, self.columns.index(column)]

    @property
    def label(self) -> str:
        from amarlc.experiments.report import comparison_rows

        return str(comparison_rows([self.summary], [None])[0]["run"])

    def picture(self) -> bytes:
        """The learning curves as curves.png draws them (mean and spread over seeds), PNG bytes."""
        from amarlc.experiments import run
        from amarlc.experiments.report import curves_picture

        run_doc, world = run.read_run(self.folder)
        return curves_picture(run_doc, world, self.metrics, list(self.columns))

    def rows(self) -> list[dict[str, object]]:
        from amarlc.experiments.report import comparison_rows

        return comparison_rows([self.summary], [None])

    def to_pandas(self) -> pandas.DataFrame:
        """Every seed's metrics per episode, one row each: seed, episode, then the columns."""
        rows = [{"seed": s, "episode": e, **dict(zip(self.columns, map(float, self.metrics[i, e])))}
                for i, s in enumerate(self.seeds) for e in range(self.metrics.shape[1])]
        return _to_pandas(rows)

    def __str__(self) -> str:
        from amarlc.experiments.report import summary_text

        return summary_text(self.summary)

    def _repr_html_(self) -> str:
        from amarlc.report import html

        return html.join([html.table(self.rows(), f"training run: {self.label}"),
                          html.png(self.picture(), "learning curves")])


def train(mission: Mission | str | Path, *, masks: MaskTable | Results | str | Path | None = None, mode: str = "strict",
          algo: str = "iql", episodes: int | None = None, seeds: int = 5, first_seed: int = 0,
          settings: Mapping[str, object] | None = None, jobs: int = 1, out: str | Path | None = None,
          progress: bool = True) -> Run:
    """Train tabular learners (`algo`: "iql", "teamq", "wolf") in the domain of a mission (a `Mission`, or a
    mission file to `read`) for `episodes` per
    seed (seeds `first_seed`, ...), as `amarlc train` does: under the masks of `masks` (a `MaskTable`, the
    `Results` of `check`, a mask file or folder; None: the mission is compiled for them) in `mode` ("strict",
    "any-order", "permissive"), or without masks (`mode="none"`, the unconstrained baseline; its bounds are
    still checked and reported). `settings`: hyperparameters by name (docs/runner.md). The run's files go into
    `out` (None: a temporary folder, removed with the returned Run). `progress`: a tqdm bar when tqdm is
    installed."""
    from amarlc.experiments.train import TrainRequest
    from amarlc.experiments.train import train as train_run
    from amarlc.masks import MaskMode

    if mode not in _MASK_MODES:
        raise AmarlcError.of(f"unknown mask mode {mode!r} (choose {', '.join(_MASK_MODES)})", "E0004")
    if isinstance(masks, Results):
        masks = masks.masks()
    temporary = None
    if out is None:
        temporary = tempfile.TemporaryDirectory(prefix="amarlc-run-")
        out = Path(temporary.name) / "run"
    folder = Path(out)
    request = TrainRequest(mission=_mission(mission), algo=algo, episodes=episodes, seeds=seeds, first_seed=first_seed,
                           masks=Path(masks) if isinstance(masks, str) else masks, no_masks=mode == "none",
                           mode=MaskMode.strict if mode == "none" else MaskMode(mode), jobs=jobs,
                           settings=tuple(f"{k}={v}" for k, v in (settings or {}).items()), out=folder)
    summary = train_run(request, lambda line: None, lambda s, e: _bar(s, e, progress), lambda line: None)
    return _loaded(folder, summary, temporary)


def _loaded(folder: Path, summary: dict[str, Any], temporary: object = None) -> Run:
    from amarlc.experiments import run

    seeds, metrics, columns = run.load_metrics(folder)
    return Run(folder, tuple(seeds), tuple(columns), metrics, summary, temporary)


@dataclass(frozen=True, eq=False)  # compared by identity: it holds arrays
class Evaluation:
    """Every seed's final greedy policy run without exploration or learning (`amarlc evaluate`): means,
    deviations, completion and violation rates (`summary`: evaluation.json's content), and each episode's
    metrics as an array of shape (seeds, episodes, columns)."""

    run: Run = field(repr=False)
    columns: tuple[str, ...]
    metrics: np.ndarray
    summary: dict[str, Any]

    def curve(self, column: str) -> np.ndarray:
        """One metric per seed and episode: shape (seeds, episodes)."""
        if column not in self.columns:
            raise AmarlcError.of(f"no metric {column!r} (the evaluation has {', '.join(self.columns)})", "E0004")
        return self.metrics[:, :, self.columns.index(column)]

    def rows(self) -> list[dict[str, object]]:
        """One row per metric: its mean and standard deviation over every seed's episodes."""
        return [{"metric": c, "mean": float(self.metrics[:, :, k].mean()), "sd": float(self.metrics[:, :, k].std())}
                for k, c in enumerate(self.columns)]

    def to_pandas(self) -> pandas.DataFrame:
        return _to_pandas(self.rows())

    def __str__(self) -> str:
        from amarlc.experiments.report import evaluation_text

        return evaluation_text(self.summary)

    def _repr_html_(self) -> str:
        from amarlc.report import html

        return html.join([html.table(self.rows(), f"greedy evaluation: {self.run.label}"),
                          html.preformatted(str(self))])


def evaluate(run: Run | str | Path, episodes: int = 10_000) -> Evaluation:
    """Run every seed's final greedy policy for `episodes` episodes (no exploration, no learning), as `amarlc
    evaluate` does (it writes evaluation.json into the run's folder)."""
    from amarlc.experiments import run as runs

    if episodes < 1:
        raise AmarlcError.of("episodes must be at least 1", "E0004")
    if not isinstance(run, Run):
        folder = Path(run)
        summary = runs.read_summary(folder)
        run = _loaded(folder, summary)
    result, metrics, columns = runs.evaluate_metrics(run.folder, episodes)
    return Evaluation(run, tuple(columns), metrics, result)


@dataclass(frozen=True, eq=False)  # compared by identity: it holds arrays
class Comparison:
    """Several runs side by side (`amarlc compare`): the thesis's Table 4.3 per run, and their mean curves."""

    runs: tuple[Run, ...]
    evaluations: tuple[Evaluation | None, ...]

    def rows(self) -> list[dict[str, object]]:
        from amarlc.experiments.report import comparison_rows

        return comparison_rows([r.summary for r in self.runs],
                               [e.summary if e is not None else None for e in self.evaluations])

    def to_pandas(self) -> pandas.DataFrame:
        return _to_pandas(self.rows())

    def picture(self) -> bytes:
        """The runs' mean curves (battery, risk) overlaid, as `amarlc compare --picture` draws them (PNG)."""
        from amarlc.experiments.report import comparison_picture

        curves = []
        for r in self.runs:
            bound = r.summary["safety"]["risk_bound"]
            curves.append((r.label, bound if bound is not None else float("inf"), r.metrics, list(r.columns)))
        return comparison_picture(curves, self.runs[0].summary["mission"])

    def __str__(self) -> str:
        from amarlc.experiments.report import markdown_table

        return markdown_table(self.rows())

    def _repr_html_(self) -> str:
        from amarlc.report import html

        return html.join([html.table(self.rows(), "runs compared"), html.png(self.picture(), "mean curves")])


def compare(*runs: Run | Evaluation) -> Comparison:
    """Runs side by side, as `amarlc compare` prints them; an `Evaluation` adds its greedy figures to its run."""
    if not runs:
        raise AmarlcError.of("compare() needs at least one run", "E0004")
    return Comparison(tuple(r.run if isinstance(r, Evaluation) else r for r in runs),
                      tuple(r if isinstance(r, Evaluation) else None for r in runs))

