"""`amarlc train` as a value: the options of one training run, checked together before any work, and
the run they ask for (a plain run, partial policy reuse, or an adaptive run).

The command line only turns its flags into a `TrainRequest` and prints what `train` returns, so its
messages and exit codes are the request's (E0004 for options that do not go together).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, ContextManager

from amarlc.diagnostics import AmarlcError
from amarlc.experiments import run
from amarlc.front.mission import Mission
from amarlc.marl.config import TrainConfig
from amarlc.marl.interface import NO_MASKS
from amarlc.masks import MaskMode, MaskTable

Progress = Callable[[int, int], None]  # (seed, episodes done)


@dataclass(frozen=True)
class TrainRequest:
    """The options of `amarlc train`; constructing one checks that they go together (an AmarlcError E0004,
    or a ConfigError for a hyperparameter) and nothing else: the files are checked by `train`."""

    mission: Path | Mission  # a file, or a Mission already read (amarlc.api)
    algo: str = "iql"
    episodes: int | None = None  # None: TrainConfig's
    seeds: int = 5
    first_seed: int = 0
    masks: Path | MaskTable | None = None  # a mask file or folder, or a table in memory (amarlc.api)
    no_masks: bool = False
    mode: MaskMode = MaskMode.strict
    jobs: int = 1
    batch: bool = False  # the seeds in `jobs` threads of this process, not processes (run.train)
    resume: bool = False
    force: bool = False
    settings: tuple[str, ...] = ()  # --set name=value
    reuse: Path | None = None
    reuse_as: str = "values"  # what --reuse writes into the corresponding entries (reuse.REUSE_AS)
    route_potential: bool = False  # every state starts at its route potential (route.py), without --reuse
    adapt: bool = False
    world: Path | None = None
    out: Path | None = None
    example: str = "mission"  # the default folder's name: runs/<example>-<algo>...

    def __post_init__(self):
        if self.adapt != (self.world is not None):
            raise AmarlcError.of("--adapt and --world go together: --adapt --world TRUE.domain (or TRUE.map)", "E0004")
        if (self.adapt or self.reuse is not None) and (self.no_masks or self.mode is not MaskMode.strict):
            raise AmarlcError.of("--adapt and --reuse work on the selected policy's strict masks: drop --no-masks "
                                 "and --mode", "E0004")
        if self.adapt and (self.resume or self.reuse is not None):
            raise AmarlcError.of("--adapt does not resume a killed run, nor start from --reuse", "E0004")
        if self.reuse_as != "values" and self.reuse is None:
            raise AmarlcError.of("--reuse-as says how to reuse an earlier run: give it with --reuse OLD_RUN", "E0004")
        if self.route_potential and (self.reuse is not None or self.adapt or self.resume):
            raise AmarlcError.of("--route-potential starts a new run without --reuse (with it: --reuse-as "
                                 "policy-route), --adapt or --resume", "E0004")
        if self.route_potential and (self.no_masks or self.mode is not MaskMode.strict):
            raise AmarlcError.of("--route-potential follows the selected policy's strict masks: drop --no-masks "
                                 "and --mode", "E0004")
        if self.route_potential and self.config.reuse_exploit == 0:
            raise AmarlcError.of("--route-potential explores none of the states it writes, which needs "
                                 "reuse_exploit=1 (its default with --route-potential)", "E0004")
        if self.reuse_as in ("policy", "policy-route") and self.config.reuse_exploit == 0:
            raise AmarlcError.of(f"--reuse-as {self.reuse_as} follows the old greedy policy where values were "
                                 f"copied, which needs reuse_exploit=1 (its default with --reuse-as {self.reuse_as})",
                                 "E0004")
        if self.seeds < 1 or self.jobs < 1:
            raise AmarlcError.of("--seeds and --jobs must be at least 1", "E0004")
        self.config  # a hyperparameter TrainConfig refuses is refused now

    @property
    def config(self) -> TrainConfig:
        base = {"episodes": self.episodes} if self.episodes is not None else {}
        if self.reuse_as in ("policy", "policy-route") or self.route_potential:
            base["reuse_exploit"] = 1  # the old greedy policy is followed only where nothing explores
        return TrainConfig.with_settings(list(self.settings), **base)

    @property
    def mask_mode(self) -> str:
        """How the masks apply: a MaskMode, or "none" (--no-masks)."""
        return NO_MASKS if self.no_masks else MaskMode(self.mode)

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.seeds))

    @property
    def folder(self) -> Path:
        """-o, else runs/<example>-<algo>, then -<mode> for a mode other than strict, or -no-masks, and
        -adapt or -reuse."""
        if self.out is not None:
            return self.out
        suffix = "-no-masks" if self.no_masks else ("" if self.mode is MaskMode.strict else f"-{self.mode}")
        suffix += "-adapt" if self.adapt else ("-reuse" if self.reuse is not None else
                                               "-route" if self.route_potential else "")
        return Path("runs") / f"{self.example}-{self.algo}{suffix}"


def train(request: TrainRequest, say: Callable[[str], None], bar: Callable[[list[int], int], ContextManager[Progress]],
          echo: Callable[[str], None]) -> dict:
    """Check the files, prepare the world (compiling the masks when no mask file is given), write the run
    folder and train every seed; returns summary.json's content. `say`: progress lines; `bar(seeds,
    episodes)`: a context giving the per-seed progress callback; `echo`: what the run says on stdout
    before its summary (what reuse copied, the adaptations)."""
    target, config, seeds = request.folder, request.config, request.seed_list
    if request.resume:
        if not (target / "run.json").exists():
            raise run.RunError(f"nothing to resume in '{target}' (no run.json)")
    else:
        from amarlc.output import check_destination

        if (target / "summary.json").exists() and not request.force:
            raise run.RunError(f"'{target}' holds a finished run (summary.json): pass --force to replace it, or "
                               "choose another folder with -o")
        # before any work (compiling the masks can take minutes); run.set_up checks the domain's files
        given = (request.mission, request.masks, request.reuse, request.world)
        check_destination(target, [path for path in given if isinstance(path, (str, Path))])
        if request.reuse is not None:
            run.read_run(request.reuse)  # a folder that is no run is refused before the masks are compiled
    setup = run.set_up(request.mission, request.masks, request.mask_mode, say, None if request.resume else target)
    if request.adapt:
        from amarlc.experiments import adapt as adaptive

        state, setup = adaptive.set_up_adaptive(request.mission, request.world, setup)
        run.start(target, setup, request.algo, config, seeds, False)
        adaptive.write_setup(target, state, request.world)
        with bar(seeds, config.episodes) as progress:
            summary = adaptive.train(target, seeds, request.jobs, progress)
        echo(adaptive.summary_text(target))
        return summary
    planned = None
    if request.reuse is not None and not request.resume:  # the old run is read (and refused) before anything is written
        from amarlc.experiments import reuse as partial

        planned = partial.plan(request.reuse, setup.world, request.algo, seeds, request.reuse_as, config)
    routed = None
    if request.route_potential:  # refused (a learner or mission it does not model) before anything is written
        from amarlc.experiments import route

        routed = route.plan(setup.world, request.algo, config)
    run.start(target, setup, request.algo, config, seeds, request.resume)
    if planned is not None:
        partial.write_plan(target, *planned)
        echo(partial.summary_text(planned[0]))
    if routed is not None:
        route.write_plan(target, *routed, seeds)
        echo(route.summary_text(routed[0]))
    with bar(seeds, config.episodes) as progress:
        return run.train(target, seeds, request.jobs, progress, request.batch)
