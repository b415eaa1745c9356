"""The `amarlc` command line.

Exit codes: 0 every requirement holds (and, when the mission states a trade-off, a policy is
selected); 1 some requirement fails, the verdict is "do not deploy", or `amarlc masks` finds no
masks; 2 a mistake in the input or the options, reported with its code; 3 amarlc's own failure, or
Storm could not check a requirement; 130 interrupted.
"""

from __future__ import annotations

import functools
import os
import sys
import traceback
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import typer

from amarlc import __version__
from amarlc.console import SETTINGS, AmarlcCommand, AmarlcGroup, Colour, colour_enabled, colour_verdicts
from amarlc.diagnostics import AmarlcError, Diagnostic, InternalError, read_input, render, render_all
from amarlc.masks.modes import MaskMode
from amarlc.options import DD_MEMORY_MB, STORM_TIMEOUT, CompileOptions

if TYPE_CHECKING:  # the stages are imported by the commands that use them, so `amarlc --help` stays quick
    from amarlc.front.mission import Mission
    from amarlc.synthesis import Synthesised

app = typer.Typer(cls=AmarlcGroup, no_args_is_help=True, pretty_exceptions_enable=False,
                  context_settings={"help_option_names": ["-h", "--help"]},
                  help="amarlc: from mission requirements to verified abstract models (Storm), safe policies and "
                       "masks.")


def _show_version(value: bool) -> None:
    if value:
        from amarlc import storm

        typer.echo(f"amarlc {__version__} ({storm.storm_version()})")
        raise typer.Exit(0)


@app.callback()
def _global_options(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_show_version,
                                 help="Print the versions of amarlc and Storm and exit."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="No progress and no notes on stderr (errors and "
                               "warnings are still printed)."),
    verbose: bool = typer.Option(False, "-v", "--verbose", help="Progress and notes on stderr, also when it is "
                                 "not a terminal."),
    progress: bool = typer.Option(False, "--progress", help="Progress on stderr also when it is piped or "
                                  "redirected (never with --quiet)."),
    color: Colour = typer.Option(Colour.auto, "--color", help="Colour verdicts: auto (on a terminal, unless "
                                 "NO_COLOR is set), always, never."),
) -> None:
    """amarlc: from mission requirements to verified abstract models (Storm), safe policies and masks."""
    SETTINGS.quiet, SETTINGS.verbose, SETTINGS.progress, SETTINGS.colour = quiet, verbose and not quiet, progress, color


class Encoding(str, Enum):
    compact = "compact"
    thesis = "thesis"


class Engine(str, Enum):
    auto = "auto"
    sparse = "sparse"
    dd = "dd"
    search = "search"


def _fail(exc: BaseException, debug: bool) -> int:
    """Say what went wrong and return the exit code: 2 for the user's mistakes (located diagnostics), 3 for
    amarlc's own (with the sentence asking to report it)."""
    from amarlc.masks import MaskFileError

    if isinstance(exc, MaskFileError):  # the masks runtime is a leaf: it raises plain ValueErrors
        exc = AmarlcError.of(str(exc), "E0801")
    if isinstance(exc, AmarlcError):
        typer.echo(render_all(exc.diagnostics), err=True)
        return 2
    if isinstance(exc, KeyboardInterrupt):
        typer.echo("amarlc: interrupted", err=True)
        return 130
    what = str(exc) if isinstance(exc, InternalError) else f"{type(exc).__name__}: {exc}"
    typer.echo(f"amarlc: internal error[{InternalError.code}]: {what}\n"
               "This is a bug in amarlc, not in your input; please report it (rerun with --debug for details).",
               err=True)
    if debug:
        traceback.print_exc()
    return 3


def command(name: str):
    """Register a command; its whole body runs inside the one place where failures become messages and exit
    codes (typer.Exit passes through)."""

    def register(fn):
        @functools.wraps(fn)
        def run(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except (typer.Exit, typer.Abort):
                raise
            except BaseException as exc:  # noqa: BLE001 - every failure becomes a message and an exit code
                raise typer.Exit(_fail(exc, bool(kwargs.get("debug")))) from None

        return app.command(name, cls=AmarlcCommand)(run)

    return register


def _warnings(mission: Mission) -> None:
    """The mission's warnings, on stderr."""
    for w in mission.warnings:
        typer.echo(render(w), err=True)


def _progress(message: str) -> None:
    """Progress lines for long runs on an interactive stderr (stdout stays the result); notes about a large
    model (its size, the engine chosen, what is skipped) on stderr even when it is not a terminal."""
    from amarlc.verify import NOTICE

    if SETTINGS.shows_progress(sys.stderr) or (message.startswith(NOTICE) and SETTINGS.shows_notes()):
        typer.echo(f"amarlc: {message}", err=True)


def _report(synthesised: Synthesised, as_json: bool, footer: str | None = None) -> None:
    """Print the warnings, then results.json or the table, and exit with the verdict's code."""
    from amarlc.output import dumps
    from amarlc.report.documents import results_document
    from amarlc.report.terminal import results_table

    _warnings(synthesised.mission)
    for w in synthesised.checked.warnings:
        typer.echo(render(w), err=True)
    if as_json:
        typer.echo(dumps(results_document(synthesised)), nl=False)
    else:
        table = results_table(synthesised)
        typer.echo(colour_verdicts(table) if colour_enabled(sys.stdout) else table, color=colour_enabled(sys.stdout))
        if footer:
            typer.echo(footer)
    raise typer.Exit(synthesised.exit_code)


def default_out(mission: Path) -> Path:
    """out/<example>: the mission's folder for a file named mission.req, else the file's stem (never a name
    that would make it out/ itself or its parent)."""
    folder = Path(os.path.abspath(mission)).parent  # the same folder however the path was typed (., .., ./)
    name = folder.name if mission.stem == "mission" and folder.name else mission.stem
    return Path("out") / (name if name not in ("", ".", "..") else "mission")


def _options(encoding: Encoding, engine: Engine = Engine.auto, **options) -> CompileOptions:
    """The compile options of a command: its own options by name, CompileOptions' defaults for the rest."""
    return CompileOptions(encoding=encoding.value, engine=engine.value, **options)


EncodingOpt = typer.Option(Encoding.compact, "--encoding", help="compact: no more state than the mission needs; "
                           "thesis: the layout of the thesis's models.")
EngineOpt = typer.Option(Engine.auto, "--engine", help="auto: Storm's sparse engine up to 250,000 states, the "
                         "search engine above (deterministic domains; Storm re-checks its runs and answers the "
                         "rest); sparse, dd: Storm only (explicit, symbolic); search: the search engine wherever "
                         "it answers.")
MaxStatesOpt = typer.Option(None, "--max-states", min=1, help="The most states Storm may build (default: what "
                            "--memory allows); a larger model is refused before it is built.")
MemoryOpt = typer.Option(None, "--memory", min=256, help="MB of memory amarlc may use (default: 80 % of what the "
                         "machine has available).")
DebugOpt = typer.Option(False, "--debug", help="Show Python tracebacks for internal errors.")
DdMemoryOpt = typer.Option(DD_MEMORY_MB, "--dd-memory", help="MB of memory Sylvan may reserve (dd engine).")
PoliciesOpt = typer.Option(True, "--policies/--no-policies",
                           help="Synthesise the Pareto front and its policies (when the mission states a trade-off).")
StormCheckOpt = typer.Option(False, "--storm-check/--no-storm-check",
                             help="Also ask Storm's multi-objective engine whether each vertex is on its Pareto "
                                  "curve and what randomised policies could reach (cross-checks of amarlc's own "
                                  "answers; each query within --storm-timeout). Off by default: they can take "
                                  "minutes.")
StormTimeoutOpt = typer.Option(STORM_TIMEOUT, "--storm-timeout", help="Seconds each multi-objective query may take "
                               "(the mission's own, and --storm-check's).")


@command("compile")
def compile_command(
    mission: Path = typer.Argument(..., help="The mission file (*.req)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output folder (default: out/<example>)."),
    encoding: Encoding = EncodingOpt,
    engine: Engine = EngineOpt,
    pictures: bool = typer.Option(True, "--pictures/--no-pictures", help="Draw the graph, the front and the routes."),
    as_json: bool = typer.Option(False, "--json", help="Print results.json instead of the table."),
    dd_memory: int = DdMemoryOpt,
    policies: bool = PoliciesOpt,
    storm_check: bool = StormCheckOpt,
    storm_timeout: float = StormTimeoutOpt,
    max_states: Optional[int] = MaxStatesOpt,
    memory: Optional[int] = MemoryOpt,
    debug: bool = DebugOpt,
) -> None:
    """Compile a mission and print the results. Writes into OUT: model.prism, model.jani,
    properties.props, graph.json/png/svg, results.json, report.md; with a trade-off also pareto.json,
    pareto.png/svg, policies/<id>.json, routes.png/svg and masks/masks.json, masks.npz (see
    docs/files.md)."""
    from amarlc.pipeline import compile_to

    target = out or default_out(mission)
    options = _options(encoding, engine, pictures=pictures, dd_memory_mb=dd_memory, policies=policies,
                       storm_check=storm_check, storm_timeout=storm_timeout, max_states=max_states, memory_mb=memory)
    _report(compile_to(mission, target, options, _progress), as_json, f"wrote {target}/")


@command("masks")
def masks_command(
    target: Path = typer.Argument(..., help="A mission (*.req) to compile, or a masks.json / masks.npz / output "
                                  "folder to read."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Output folder when compiling (default: "
                                       "out/<example>)."),
    show: bool = typer.Option(False, "--show", help="After compiling a mission, also print the masks per "
                              "agent (a mask file or folder given to read is always printed)."),
    policy: Optional[str] = typer.Option(None, "--policy", help="Make the masks from this vertex of the front "
                                         "(default: the selected policy)."),
    explore: int = typer.Option(0, "--explore", help="Explore this many random episodes inside the masks and "
                                "print the most any episode accumulated."),
    check_ground: Optional[str] = typer.Option(None, "--check-ground", metavar="ENV", help="Check that the "
                                               "guarantee holds at the ground level: 'grid' (amarlc's grid of the "
                                               "mask file, every trace), or your PettingZoo environment as "
                                               "module:factory or file.py:factory (docs/masks.md). Exit 1 if not."),
    encoding: Encoding = EncodingOpt,
    engine: Engine = EngineOpt,
    storm_check: bool = StormCheckOpt,
    max_states: Optional[int] = MaxStatesOpt,
    memory: Optional[int] = MemoryOpt,
    debug: bool = DebugOpt,
) -> None:
    """Write the masks of the selected policy (masks/masks.json and masks.npz, with everything `compile`
    writes), or read a mask file; --show prints them per agent."""
    from amarlc.masks import load

    if target.suffix == ".req":
        from amarlc.pipeline import compile_to

        dest = out or default_out(target)
        synthesised = compile_to(target, dest, _options(encoding, engine, storm_check=storm_check, mask_policy=policy,
                                                        max_states=max_states, memory_mb=memory), _progress)
        _warnings(synthesised.mission)
        if synthesised.masks is None:  # the verdict, not a mistake in the input: exit 1, with the code of its cause
            typer.echo(render(Diagnostic(f"no masks: {synthesised.mask_problem}", None, code="E0805")), err=True)
            raise typer.Exit(1)
        typer.echo(f"wrote {dest}/masks/masks.json and masks.npz")
        table = load(dest / "masks" / "masks.json")
    else:
        if not target.exists():
            raise AmarlcError(Diagnostic(f"no such file or folder: '{target}'", None,
                                         hint="give a mission (*.req), a masks.json or masks.npz, or an output "
                                              "folder", code="E0001"))
        table = load(target)
    if show or target.suffix != ".req":
        typer.echo(table.describe())
    if explore:
        from amarlc.masks.world import explore as run

        for mode in (MaskMode.strict, MaskMode.permissive):
            if mode.budgets and table.budget is None:
                continue
            e = run(table, mode, episodes=explore, seed=0)
            most = ", ".join(f"{q} {e.most(q):g}" for q in table.quantities)
            typer.echo(f"{mode}: {explore:,} random episodes inside the masks; the most any accumulated: {most}")
    if check_ground is not None:
        from amarlc.masks.ground_check import check_ground as check

        try:
            text, ok = check(table, check_ground)
        except ValueError as exc:
            raise AmarlcError.of(f"--check-ground: {exc}", "E0808") from None
        typer.echo(text)
        if not ok:
            raise typer.Exit(1)
    if target.suffix == ".req":
        raise typer.Exit(synthesised.exit_code)


@command("check")
def check_command(
    mission: Path = typer.Argument(..., help="The mission file (*.req)."),
    encoding: Encoding = EncodingOpt,
    engine: Engine = EngineOpt,
    as_json: bool = typer.Option(False, "--json", help="Print results.json to stdout."),
    dd_memory: int = DdMemoryOpt,
    max_states: Optional[int] = MaxStatesOpt,
    memory: Optional[int] = MemoryOpt,
    debug: bool = DebugOpt,
) -> None:
    """Check a mission's requirements (Storm, or the search engine with Storm re-checking its runs; see
    --engine) and print the results; writes nothing."""
    from amarlc.pipeline import prepare, verify

    options = _options(encoding, engine, pictures=False, dd_memory_mb=dd_memory, policies=False, masks=False,
                       max_states=max_states, memory_mb=memory)
    _report(verify(prepare(mission, options), _progress), as_json)


@command("pareto")
def pareto_command(
    mission: Path = typer.Argument(..., help="The mission file (*.req)."),
    encoding: Encoding = EncodingOpt,
    as_json: bool = typer.Option(False, "--json", help="Print pareto.json instead of the table."),
    engine: Engine = EngineOpt,
    storm_check: bool = StormCheckOpt,
    storm_timeout: float = StormTimeoutOpt,
    max_states: Optional[int] = MaxStatesOpt,
    memory: Optional[int] = MemoryOpt,
    debug: bool = DebugOpt,
) -> None:
    """Compute the Pareto front of the mission's trade-off, with a re-verified policy per vertex, and print
    it as a table with the selected policy; writes nothing."""
    from amarlc.output import dumps
    from amarlc.pipeline import prepare, verify
    from amarlc.report.documents import pareto_document
    from amarlc.report.terminal import front_text
    from amarlc.synthesis import wanted, why_no_front

    prepared = prepare(mission, _options(encoding, engine, pictures=False, storm_check=storm_check,
                                         storm_timeout=storm_timeout, masks=False, max_states=max_states,
                                         memory_mb=memory))
    if not wanted(prepared):  # before building anything
        _warnings(prepared.mission)
        raise AmarlcError.of(why_no_front(prepared), "E0005")
    synthesised = verify(prepared, _progress)
    _warnings(synthesised.mission)
    front = synthesised.front  # the front a policy is selected from: pareto.json; else each front whole
    if as_json:
        doc = pareto_document(front) if front is not None else \
            {"fronts": [f.document(full=True) for f in synthesised.fronts]}
        typer.echo(dumps(doc), nl=False)
    else:
        typer.echo("\n\n".join(front_text(f, synthesised.policies, synthesised.results) for f in synthesised.fronts))
    raise typer.Exit(synthesised.exit_code)


@command("explain")
def explain_command(
    mission: Path = typer.Argument(..., help="The mission file (*.req)."),
    encoding: Encoding = EncodingOpt,
    as_json: bool = typer.Option(False, "--json", help="Print the explanation as JSON."),
    debug: bool = DebugOpt,
) -> None:
    """Show how each requirement was read: pattern and scope, probability reading, policies, the Storm
    formula, and an English read-back of that formula. Nothing is built or checked."""
    from amarlc.pipeline import explain

    prepared = explain(mission, _options(encoding, pictures=False))
    _warnings(prepared.mission)
    if as_json:  # results.json's module needs the synthesis stage's values: imported only for --json
        from amarlc.output import dumps
        from amarlc.report.documents import explanation_document

        typer.echo(dumps(explanation_document(prepared.mission)), nl=False)
    else:
        from amarlc.report.terminal import explanation_text

        typer.echo(explanation_text(prepared.mission))


class Algorithm(str, Enum):
    iql = "iql"
    teamq = "teamq"
    wolf = "wolf"


class ReuseAs(str, Enum):
    values = "values"
    potential = "potential"
    policy = "policy"
    policy_route = "policy-route"


class _Bar:
    """A progress bar over seeds x episodes on an interactive stderr (rich), silent otherwise."""

    def __init__(self, seeds: list[int], episodes: int):
        self.done = {s: 0 for s in seeds}
        self.total = len(seeds) * episodes
        self.progress = None
        if SETTINGS.shows_progress(sys.stderr):
            try:
                from rich.console import Console
                from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

                self.progress = Progress("[progress.description]{task.description}", BarColumn(),
                                         MofNCompleteColumn(), TimeRemainingColumn(),
                                         console=Console(stderr=True), transient=True)
            except ImportError:
                self.progress = None

    def __enter__(self):
        if self.progress:
            self.progress.start()
            self.task = self.progress.add_task("episodes", total=self.total)
        return self

    def __call__(self, seed: int, episode: int) -> None:
        self.done[seed] = episode
        if self.progress:
            self.progress.update(self.task, completed=sum(self.done.values()))

    def __exit__(self, *exc):
        if self.progress:
            self.progress.stop()


@command("train")
def train_command(
    mission: Path = typer.Argument(..., help="The mission file (*.req); its domain becomes the learners' world."),
    algo: Algorithm = typer.Option(Algorithm.iql, "--algo", help="iql: independent Q-learning; teamq: Team-Q "
                                   "(joint actions); wolf: WoLF-PHC."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes per seed (default 300)."),
    seeds: int = typer.Option(5, "--seeds", help="Independent runs (seeds 0..K-1, or from --first-seed)."),
    first_seed: int = typer.Option(0, "--first-seed", help="The first seed."),
    masks: Optional[Path] = typer.Option(None, "--masks", help="A masks.json / masks.npz / output folder to use "
                                         "instead of compiling the mission."),
    no_masks: bool = typer.Option(False, "--no-masks", help="The unconstrained baseline: learners explore freely "
                                  "(bounds are still checked and reported)."),
    mode: MaskMode = typer.Option(MaskMode.strict, "--mode", help="strict: the policy's moves in its order; "
                                  "any-order: the policy's crossings in any order that can still make them all; "
                                  "permissive: per-route crossing budgets, any order."),
    jobs: int = typer.Option(1, "--jobs", help="Seeds trained in parallel processes."),
    batch: bool = typer.Option(False, "--batch", help="With --jobs J: the seeds as one batch in this process, J "
                               "threads at a time (no processes to start, numba's cache loaded once; the same "
                               "numbers as one seed after another). Faster than processes; faster than one "
                               "after another where the machine has cores to spare (docs/runner.md)."),
    resume: bool = typer.Option(False, "--resume", help="Continue a killed run in OUT from its checkpoints."),
    force: bool = typer.Option(False, "--force", help="Replace the finished run in OUT (without it, a finished "
                               "run is never replaced)."),
    settings: list[str] = typer.Option([], "--set", help="A hyperparameter, name=value (repeatable); see "
                                       "docs/runner.md."),
    reuse: Optional[Path] = typer.Option(None, "--reuse", help="An earlier run (strict masks) to start from: the "
                                         "learned values where its selected policy and this mission's agree "
                                         "(partial policy reuse, docs/adapt.md)."),
    reuse_as: ReuseAs = typer.Option(ReuseAs.values, "--reuse-as", help="With --reuse, what the corresponding "
                                     "entries start from: values (Algorithm 6: the old values); potential (each "
                                     "state's old value as a shaping potential); policy (the old greedy policy, "
                                     "followed there: sets reuse_exploit=1); policy-route (that policy, every "
                                     "state's values raised by a route potential, IQL; explores nowhere)."),
    route_potential: bool = typer.Option(False, "--route-potential", help="Start every state at its route "
                                         "potential: each agent's own value in the model of its masked moves "
                                         "(shaping; IQL; explores nowhere: sets reuse_exploit=1). With --reuse: "
                                         "--reuse-as policy-route."),
    adapt: bool = typer.Option(False, "--adapt", help="Learn in the world of --world while the masks come from the "
                               "mission's own domain; notice where they differ, re-verify, switch masks "
                               "(docs/adapt.md)."),
    world: Optional[Path] = typer.Option(None, "--world", help="With --adapt: the true world, a .domain (or a .map "
                                         "standing for the mission domain's map)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Run folder (default: runs/<example>-<algo>, "
                                       "then -<mode> for a mode other than strict, or -no-masks, -reuse, -adapt)."),
    debug: bool = DebugOpt,
) -> None:
    """Train tabular learners under the masks of the mission's selected policy (or without, --no-masks);
    write metrics.csv, the learned tables, summary.json and learning curves into OUT."""
    from amarlc.experiments.report import summary_text
    from amarlc.experiments.train import TrainRequest, train

    request = TrainRequest(mission=mission, algo=algo.value, episodes=episodes, seeds=seeds, first_seed=first_seed,
                           masks=masks, no_masks=no_masks, mode=mode, jobs=jobs, batch=batch, resume=resume,
                           force=force, settings=tuple(settings), reuse=reuse, reuse_as=reuse_as.value,
                           route_potential=route_potential, adapt=adapt, world=world, out=out,
                           example=default_out(mission).name)
    summary = train(request, _progress, _Bar, typer.echo)
    typer.echo(summary_text(summary))
    typer.echo(f"wrote {request.folder}/")


@command("reuse")
def reuse_command(
    old_run: Path = typer.Argument(..., help="A run folder written by `amarlc train` (strict masks)."),
    mission: Path = typer.Argument(..., help="The new mission (*.req)."),
    masks: Optional[Path] = typer.Option(None, "--masks", help="The new mission's masks.json / masks.npz / output "
                                         "folder, instead of compiling it."),
    show: bool = typer.Option(False, "--show", help="Also print which mask states are paired where (the "
                              "low-level states whose values are copied)."),
    debug: bool = DebugOpt,
) -> None:
    """Compare an old run's selected policy with a new mission's, per agent (Algorithm 6), and say what
    `amarlc train NEW --reuse OLD` would copy for each seed; trains nothing, writes nothing."""
    from amarlc.experiments import reuse as partial
    from amarlc.experiments import run

    old, _ = run.read_run(old_run)
    setup = run.set_up(mission, masks, MaskMode.strict, _progress)
    doc, _ = partial.plan(old_run, setup.world, old["algorithm"], list(old["seeds"]))
    typer.echo(partial.summary_text(doc))
    if show:
        typer.echo(partial.stages_text(doc))


@command("evaluate")
def evaluate_command(
    run_folder: Path = typer.Argument(..., help="A run folder written by `amarlc train`."),
    episodes: int = typer.Option(10_000, "--episodes", help="Greedy episodes per seed."),
    as_json: bool = typer.Option(False, "--json", help="Print evaluation.json instead of the text."),
    debug: bool = DebugOpt,
) -> None:
    """Run the final greedy policies of every seed (no exploration, no learning) and report means,
    deviations, the completion rate and the violation rate; writes OUT/evaluation.json."""
    from amarlc.experiments import run
    from amarlc.experiments.report import evaluation_text
    from amarlc.output import dumps

    if episodes < 1:
        raise AmarlcError.of("--episodes must be at least 1", "E0004")
    result = run.evaluate(run_folder, episodes)
    typer.echo(dumps(result) if as_json else evaluation_text(result), nl=not as_json)


@command("compare")
def compare_command(
    runs: list[Path] = typer.Argument(..., help="Run folders written by `amarlc train`."),
    picture: Optional[Path] = typer.Option(None, "--picture", help="Also draw the runs' mean curves "
                                           "(battery, risk) into this PNG."),
    debug: bool = DebugOpt,
) -> None:
    """A table of several runs (the thesis's Table 4.3: final battery and risk, last battery depletion,
    spread across seeds, episodes over a bound, and the greedy evaluation when there is one), as Markdown."""
    import json

    from amarlc.experiments import run
    from amarlc.experiments.report import comparison_picture, comparison_rows, markdown_table
    from amarlc.output import check_file_destination, write_atomic

    if picture:
        check_file_destination(picture, b"\x89PNG\r\n\x1a\n", "PNG picture")
    summaries, evaluations, curves = [], [], []
    for folder in runs:
        if not (folder / "summary.json").exists():
            raise run.RunError(f"'{folder}' is not a finished training run (no summary.json)")
        try:
            s = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
            s["final"], s["safety"], s["battery_depletion"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise run.RunError(f"'{folder}/summary.json' is damaged ({exc}); train the run again") from None
        summaries.append(s)
        ev = folder / "evaluation.json"
        evaluations.append(json.loads(ev.read_text()) if ev.exists() else None)
        if picture:
            _, m, cols = run.load_metrics(folder)
            bound = s["safety"]["risk_bound"]
            curves.append((comparison_rows([s], [None])[0]["run"], bound if bound is not None else
                           float("inf"), m, cols, s["algorithm"], s["masks"]))
    if picture:
        write_atomic(picture, comparison_picture(curves, summaries[0]["mission"]))
    typer.echo(markdown_table(comparison_rows(summaries, evaluations)))


@command("sweep")
def sweep_command(
    sweep_file: Path = typer.Argument(..., help="The sweep file (*.toml): missions x algorithms x mask modes x "
                                      "hyperparameters, each run with every seed (docs/runner.md, Sweeps)."),
    out: Optional[Path] = typer.Option(None, "-o", "--out", help="Sweep folder (default: the file's `out`, else "
                                       "runs/<file name>)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", help="Seeds trained at once: local processes (default 1), "
                                       "or Ray tasks (default: the cluster's CPUs)."),
    ray: Optional[str] = typer.Option(None, "--ray", help="Train on a Ray cluster: its address (host:6379, "
                                      "ray://host:10001), auto (the cluster this machine is in), or local (a Ray "
                                      "instance for this sweep alone). Needs pip install 'amarlc[ray]'."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Check the sweep file and its folder, list the runs "
                                 "(finished, to resume, new) and stop."),
    progress: Optional[bool] = typer.Option(None, "--progress/--no-progress", help="Progress on stderr (default: "
                                            "a bar on a terminal, nothing otherwise; --progress: a line per run)."),
    debug: bool = DebugOpt,
) -> None:
    """Train a grid of runs: every mission, algorithm, mask mode and hyperparameter combination with every
    seed, into OUT/runs/<run>/ (run folders); resumable (finished runs are kept, the others resume from their
    checkpoints); ends with OUT/summary.md (the `compare` table over every run) and OUT/curves.png."""
    from amarlc.experiments import sweep
    from amarlc.experiments.sweep_file import read_sweep

    if jobs is not None and jobs < 1:
        raise AmarlcError.of("--jobs must be at least 1", "E0004")
    if ray is not None:
        from amarlc.experiments.sweep_ray import Ray

        executor = Ray(ray, jobs)  # says how to install Ray before any work
    else:
        executor = sweep.Local(jobs or 1)
    planned = sweep.plan(read_sweep(sweep_file, out))
    if dry_run:
        typer.echo(sweep.plan_text(planned))
        return
    table = sweep.execute(planned, executor, sweep.Progress.auto(progress))
    typer.echo(table)
    typer.echo(f"wrote {planned.sweep.out}/ (runs/, summary.md, curves.png)")


@command("lsp")
def lsp_command(debug: bool = DebugOpt) -> None:
    """Run the language server for missions, domains and maps on stdin/stdout (see docs/editing.md)."""
    from amarlc.lsp.server import main as serve

    serve()


@command("fmt")
def fmt_command(
    files: list[Path] = typer.Argument(..., help="Missions (*.req) and domains (*.domain) to format in place."),
    check: bool = typer.Option(False, "--check", help="Change nothing; list the files that are not formatted and "
                               "exit with 1 if there are any."),
    debug: bool = DebugOpt,
) -> None:
    """Format missions and domains in place: one space between words, statements at the margin, continuation
    lines indented, comments kept (the language server formats the same way). A file with syntax errors is
    refused (the errors are printed, located) and no file is changed."""
    from amarlc.front.format import format_text, syntax_errors

    kinds = {".req": "mission", ".domain": "domain"}
    unformatted, errors, texts = [], [], {}
    for file in files:
        kind = kinds.get(file.suffix.lower())
        if kind is None:
            raise AmarlcError.of(f"'{file}' is not a mission (*.req) or a domain (*.domain); maps are not "
                                 "formatted (their spaces are walls)", "E0004")
        text = read_input(file, f"{kind} file", None)  # as `check` reads it (and with its messages)
        if isinstance(text, Diagnostic):
            raise AmarlcError(text)
        broken = syntax_errors(kind, text, str(file))
        if broken:
            errors += broken
            continue
        formatted = format_text(kind, text)
        if formatted is None:
            raise InternalError(f"formatting '{file}' would change how it reads; it was left as it is")
        if formatted != text:
            unformatted.append(file)
            texts[file] = formatted
    if errors:  # nothing is written: the files that parse wait until the others are mended
        raise AmarlcError(errors)
    if not check:
        for file in unformatted:
            file.write_text(texts[file], encoding="utf-8")
    for file in unformatted:
        typer.echo(f"{'would format' if check else 'formatted'} {file}")
    if check and unformatted:
        raise typer.Exit(1)


@command("version")
def version_command() -> None:
    """Print the versions of amarlc and Storm."""
    from amarlc import storm

    typer.echo(f"amarlc {__version__} ({storm.storm_version()})")


def main() -> None:
    """The console script: typer's own failures (outside any command) are reported the same way."""
    try:
        app()
    except SystemExit as exc:
        code = exc.code
    except BaseException as exc:  # noqa: BLE001 - the last resort: a message and an exit code, no traceback
        code = _fail(exc, "--debug" in sys.argv)
    else:
        code = 0
    _exit(code)


def _exit(code) -> None:
    """End the process as `sys.exit(code)` would, without tearing the interpreter down: the exit handlers run and
    the output is flushed, then the process ends (finalising numba's, Storm's and numpy's modules took 0.3 s of
    every `compile`). With a thread still running, without CPython's exit handlers, or under a profiler or tracer
    (`python -m cProfile`, coverage: they write their results as the interpreter ends), it is `sys.exit`."""
    import atexit
    import threading

    run_handlers = getattr(atexit, "_run_exitfuncs", None)
    if (run_handlers is None or threading.active_count() > 1 or sys.getprofile() is not None
            or sys.gettrace() is not None):
        sys.exit(code)
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:  # as sys.exit: a message on stderr, status 1
        print(code, file=sys.stderr)
        status = 1
    run_handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: as Python's own exit, status 120
            status = status or 120
    os._exit(status)

