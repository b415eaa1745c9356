"""`amarlc sweep SWEEP.toml`: a grid of training runs, on local processes or a Ray cluster, resumable.

A sweep folder holds `sweep.json` (every run the folder is for, and a digest of each mission's
files), `sweep.toml` (the sweep file last run), `masks/<mission>.json` (masks compiled once per
mission, for all its runs), `runs/<run>/` (ordinary run folders: `amarlc evaluate` and `compare`
work on them), and at the end `summary.md` (the table `amarlc compare` prints, over every run) and
`curves.png` (the overlay `amarlc compare --picture` draws).

The unit of work is one seed of one run (`run.train_seed`, deterministic per seed), so a run's
files are the same byte for byte whichever executor trained its seeds, in whatever order. A run
whose seeds all have their tables is finished with `run.finish`; a rerun skips finished runs,
resumes the others from their checkpoints, and refuses a sweep file that would change or drop a
run the folder already holds (it may add runs).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Protocol

from amarlc import __version__
from amarlc.diagnostics import AmarlcError, Collector
from amarlc.experiments import run
from amarlc.experiments.masks import compile_masks
from amarlc.experiments.report import comparison_picture, comparison_rows, markdown_table
from amarlc.experiments.sweep_file import MissionEntry, RunSpec, Sweep
from amarlc.marl.interface import NO_MASKS
from amarlc.marl.world import NoMasksError
from amarlc.masks.modes import MaskMode
from amarlc.output import check_destination, dumps, locked, remove_temporaries, write_atomic, write_folder

FORMAT = "amarlc-sweep/1"
MASKED = tuple(MaskMode)
# everything a sweep writes into its folder (the marker's list; each run folder has its own marker too)
SWEEP_FILES = ("sweep.json", "sweep.toml", "summary.md", "curves.png", "masks/*.json", "runs/*/.amarlc-output",
               *(f"runs/*/{name}" for name in run.RUN_FILES))

@dataclass(frozen=True)
class Task:
    """One seed of one run: what an executor trains (`run.train_seed`)."""

    run: RunSpec
    folder: Path
    seed: int


OnEpisode = Callable[[Task, int], None]
OnDone = Callable[[Task], None]


class Executor(Protocol):
    """Trains tasks; calls on_episode as a seed advances and on_done once its final tables are in its folder."""

    def __call__(self, tasks: list[Task], on_episode: OnEpisode, on_done: OnDone) -> None: ...


@dataclass(frozen=True)
class Plan:
    """A checked sweep, before any work: the worlds known without compiling, each mission's digest, every
    input file, and each run's state in the folder ("finished", "started" or "new")."""

    sweep: Sweep
    setups: Mapping[tuple[str, str], run.Setup]  # (mission, mode) -> Setup
    digests: Mapping[str, str]  # mission -> sha256 over its files (mission, domain, map, matrix, masks)
    inputs: tuple[str, ...]
    status: Mapping[str, str]  # run name -> state

    def folder(self, spec: RunSpec) -> Path:
        return self.sweep.out / "runs" / spec.name


# --- checking, before any work -------------------------------------------------------------------------


def plan(sweep: Sweep) -> Plan:
    """Check every mission (and given mask file) and the sweep folder, building the worlds that need no
    compile; one AmarlcError with every mistake found."""
    c = Collector()
    setups: dict[tuple[str, str], run.Setup] = {}
    digests: dict[str, str] = {}
    inputs: list[str] = [sweep.file]
    for m in sweep.missions:
        runs = [r for r in sweep.runs if r.mission == m.name]
        modes = sorted({r.mode for r in runs}, key=(NO_MASKS, *MASKED).index)
        now = [mode for mode in modes if mode == NO_MASKS or m.masks is not None] or [NO_MASKS]
        try:
            for mode in now:
                setups[(m.name, mode)] = run.set_up(m.file, m.masks, mode)
        except AmarlcError as exc:
            c.extend(exc.diagnostics)
            continue
        mission_inputs = setups[(m.name, now[0])].inputs
        inputs.extend(mission_inputs)
        digests[m.name] = _digest(mission_inputs)
        c.extend(_key_problems(setups, runs))
    c.raise_if_errors()
    status = {}
    for spec in sweep.runs:
        folder = sweep.out / "runs" / spec.name
        status[spec.name] = ("finished" if finished(folder, spec.seeds) else
                             "started" if (folder / "run.json").exists() else "new")
    p = Plan(sweep, setups, digests, tuple(dict.fromkeys(inputs)), status)
    _check_folder(p)
    return p


def _key_problems(setups: Mapping[tuple[str, str], run.Setup], runs: list[RunSpec]) -> list:
    """A learners' state space too large for the runner's keys, once per world and algorithm."""
    out, seen = [], set()
    for r in runs:
        setup = setups.get((r.mission, r.mode))
        if setup is None or (r.mission, r.mode, r.algorithm) in seen:
            continue
        seen.add((r.mission, r.mode, r.algorithm))
        try:
            run.state_keys(setup.world, r.algorithm)
        except AmarlcError as exc:
            out.extend(exc.diagnostics)
    return out


def _digest(paths) -> str:
    """sha256 over the contents of the files (a folder: every file in it), in no particular order of paths, so
    moving the files keeps the digest and editing any of them changes it."""
    parts = []
    for given in paths:
        p = Path(given)
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        parts.extend(hashlib.sha256(f.read_bytes()).hexdigest() for f in files)
    return hashlib.sha256("\n".join(sorted(parts)).encode()).hexdigest()


def finished(folder: Path, seeds) -> bool:
    """Every seed's tables, and every file `run.finish` writes."""
    return all((folder / "tables" / f"seed-{s}.npz").exists() for s in seeds) and \
        all((folder / f).exists() for f in ("metrics.csv", "summary.json", "curves.png"))


def _document(p: Plan) -> dict:
    s = p.sweep
    return {"format": FORMAT, "amarlc": __version__, "name": s.title,
            "missions": {m.name: {"file": m.file, "masks": m.masks, "digest": p.digests[m.name]} for m in s.missions},
            "runs": [r.document() for r in s.runs]}


def _check_folder(p: Plan) -> None:
    """Refuse a folder amarlc may not write into, and one whose sweep this file would change rather than
    extend (a run or a mission's files differ, or a run is gone)."""
    out = p.sweep.out
    record = out / "sweep.json"
    if not record.exists():
        check_destination(out, p.inputs)
        return
    here = os.path.abspath(out)
    for given in p.inputs:
        if os.path.abspath(given).startswith(here + os.sep):
            raise run.RunError(f"the sweep folder '{out}' holds '{given}', an input of this sweep",
                               "keep missions, domains and mask files outside the sweep folder")
    try:
        old = json.loads(record.read_text(encoding="utf-8"))
        if old.get("format") != FORMAT:
            raise ValueError(f"format {old.get('format')!r}, not {FORMAT}")
        old_runs = {r["name"]: r for r in old["runs"]}
        old_digests = {name: m["digest"] for name, m in old["missions"].items()}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise run.RunError(f"'{record}' is damaged ({type(exc).__name__}: {exc})",
                           "sweep into another folder (-o)") from None
    new = json.loads(dumps(_document(p)))
    new_runs = {r["name"]: r for r in new["runs"]}
    gone = [n for n in old_runs if n not in new_runs]
    changed = [n for n in old_runs if n in new_runs and new_runs[n] != old_runs[n]]
    edited = [m for m, d in old_digests.items() if m in p.digests and p.digests[m] != d and
              any(r["mission"] == m for r in old_runs.values())]
    hint = ("a sweep folder only grows: a changed sweep file may add runs (missions, algorithms, modes, "
            "hyperparameter values) but not change or drop the runs it holds; sweep into another folder (-o)")
    if edited:
        raise run.RunError(f"the files of mission '{edited[0]}' changed since its runs in '{out}' were trained", hint)
    if changed or gone:
        which = changed or gone
        more = f" (and {len(which) - 1} more)" if len(which) > 1 else ""
        verb = "would change (its seeds or hyperparameters differ)" if changed else "is no longer in the sweep file"
        raise run.RunError(f"run '{which[0]}' of '{out}' {verb}{more}", hint)


def plan_text(p: Plan) -> str:
    """The runs and their states (what `--dry-run` prints)."""
    counts = {k: sum(1 for v in p.status.values() if v == k) for k in ("finished", "started", "new")}
    seeds = sum(len(r.seeds) for r in p.sweep.runs)
    lines = [f"{len(p.sweep.runs)} run(s), {seeds} seed(s) in all, in {p.sweep.out}: {counts['finished']} finished, "
             f"{counts['started']} to resume, {counts['new']} new"]
    word = {"finished": "finished", "started": "resume", "new": "new"}
    lines += [f"  {word[p.status[r.name]]:8s}  {r.name}  (seeds {', '.join(map(str, r.seeds))})" for r in p.sweep.runs]
    return "\n".join(lines)


# --- doing it ------------------------------------------------------------------------------------------


def execute(p: Plan, executor: Executor, progress: "Progress") -> str:
    """Compile the masks still needed (once per mission), train every unfinished seed, finish each run as its
    last seed ends, then write summary.md and curves.png over every run; returns the table."""
    s = p.sweep
    if not (s.out / "sweep.json").exists():
        write_folder(s.out, {"sweep.json": dumps(_document(p)), "sweep.toml": Path(s.file).read_bytes()},
                     p.inputs, SWEEP_FILES)
    try:
        with locked(s.out, wait=False):
            write_atomic(s.out / "sweep.json", dumps(_document(p)))
            write_atomic(s.out / "sweep.toml", Path(s.file).read_bytes())
            todo = [r for r in s.runs if p.status[r.name] != "finished"]
            setups = _setups(p, todo, progress)
            tasks = _start(p, todo, setups)
            _train(p, todo, tasks, executor, progress)
            return _summarise(p)
    except BlockingIOError:
        raise run.RunError(f"another amarlc sweep is running in '{s.out}'", "wait for it to end, or use another -o") \
            from None


def _setups(p: Plan, todo: list[RunSpec], progress: "Progress") -> dict[tuple[str, str], run.Setup]:
    """Every world the unfinished runs need: masks compiled once per mission (kept in masks/<mission>.json)."""
    setups = dict(p.setups)
    c = Collector()
    for m in p.sweep.missions:
        runs = [r for r in todo if r.mission == m.name]
        modes = sorted({r.mode for r in runs if (m.name, r.mode) not in setups}, key=MASKED.index)
        if not modes:
            continue
        masks = _compiled_masks(p, m, sum(r.mode != NO_MASKS for r in runs), progress)
        for mode in modes:
            setups[(m.name, mode)] = run.set_up(m.file, masks, mode)
        c.extend(_key_problems(setups, runs))
    c.raise_if_errors()
    return setups


def _compiled_masks(p: Plan, m: MissionEntry, runs: int, progress: "Progress") -> Path:
    """masks/<mission>.json: the mission's masks, compiled once for all its runs (and kept for a rerun)."""
    path = p.sweep.out / "masks" / f"{m.name}.json"
    if not path.exists():
        progress.say(f"compiling {m.file} for its masks (once, for its {runs} run(s))")
        compiled = compile_masks(m.file)
        if compiled.table is None:
            raise NoMasksError(f"no masks for {m.file}: {compiled.problem}")
        write_atomic(path, dumps(compiled.document))
    return path


def _start(p: Plan, todo: list[RunSpec], setups) -> list[Task]:
    """Create (or reopen, checking it is the same run) every unfinished run's folder; its seeds still to train."""
    tasks = []
    for r in todo:
        folder = p.folder(r)
        again = (folder / "run.json").exists()
        run.start(folder, setups[(r.mission, r.mode)], r.algorithm, r.config, list(r.seeds), again)
        remove_temporaries(folder)
        tasks += [Task(r, folder, seed) for seed in r.seeds if not (folder / "tables" / f"seed-{seed}.npz").exists()]
    return tasks


def _train(p: Plan, todo: list[RunSpec], tasks: list[Task], executor: Executor, progress: "Progress") -> None:
    left = {r.name: 0 for r in todo}
    for t in tasks:
        left[t.run.name] += 1
    progress.begin(sum(t.run.config.episodes for t in tasks), len(p.sweep.runs), len(p.sweep.runs) - len(todo))

    def done(t: Task) -> None:
        progress.episode(t, t.run.config.episodes)
        left[t.run.name] -= 1
        if not left[t.run.name]:
            run.finish(t.folder)
            progress.run_finished(t.run.name)

    try:
        for r in todo:
            if not left[r.name]:  # every seed trained before a kill; only run.finish was missing
                run.finish(p.folder(r))
                progress.run_finished(r.name)
        executor(tasks, progress.episode, done)
    finally:
        progress.end()


def _summarise(p: Plan) -> str:
    """summary.md (the table `amarlc compare` prints, one row per run, named by its folder) and curves.png."""
    summaries, evaluations, curves = [], [], []
    for r in p.sweep.runs:
        folder = p.folder(r)
        s = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        summaries.append(s)
        ev = folder / "evaluation.json"
        evaluations.append(json.loads(ev.read_text(encoding="utf-8")) if ev.exists() else None)
        _, m, cols = run.load_metrics(folder)
        bound = s["safety"]["risk_bound"]
        curves.append((r.name, float("inf") if bound is None else bound, m, cols, s["algorithm"], s["masks"]))
    rows = comparison_rows(summaries, evaluations)
    for row, r in zip(rows, p.sweep.runs):
        row["run"] = r.name
    table = markdown_table(rows)
    write_atomic(p.sweep.out / "summary.md", table + "\n")
    write_atomic(p.sweep.out / "curves.png", comparison_picture(curves, p.sweep.title))
    return table


# --- local processes -----------------------------------------------------------------------------------

_QUEUE = None


def _init_worker(queue, parent: int) -> None:
    """A worker process: report progress on `queue`, and die with the sweep (a killed sweep must leave no
    process writing into its folder)."""
    global _QUEUE
    _QUEUE = queue
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (Linux)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        os._exit(1)


def _train_task(folder: str, seed: int, index: int) -> int:
    run.train_seed(Path(folder), seed, lambda _, e: _QUEUE.put((index, e)))
    return index


@dataclass(frozen=True)
class Local:
    """Seeds trained in `jobs` local processes (1: in this process)."""

    jobs: int = 1

    def __call__(self, tasks: list[Task], on_episode: OnEpisode, on_done: OnDone) -> None:
        if self.jobs <= 1 or len(tasks) <= 1:
            for t in tasks:
                run.train_seed(t.folder, t.seed, lambda _, e, t=t: on_episode(t, e))
                on_done(t)
            return
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        ctx = mp.get_context("spawn")
        queue = ctx.Queue()
        with ProcessPoolExecutor(min(self.jobs, len(tasks)), mp_context=ctx, initializer=_init_worker,
                                 initargs=(queue, os.getpid())) as pool:
            pending = {pool.submit(_train_task, str(t.folder), t.seed, i) for i, t in enumerate(tasks)}
            try:
                while pending:
                    done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                    while not queue.empty():
                        i, e = queue.get()
                        on_episode(tasks[i], e)
                    for f in done:
                        on_done(tasks[f.result()])
            except BrokenProcessPool:
                raise run.RunError("a training process died (killed, or out of memory)",
                                   "finished seeds and checkpoints are kept: run the sweep again to resume") from None
            finally:
                pool.shutdown(cancel_futures=True)


# --- what it says while it works -----------------------------------------------------------------------


class Progress:
    """On stderr: a live bar on a terminal ("bar"), one line per finished run for logs ("lines"), or nothing."""

    def __init__(self, style: str = "quiet"):
        self.style = style
        self.bar = None
        self.seen: dict[tuple[str, int], int] = {}
        self.started = time.monotonic()

    @classmethod
    def auto(cls, asked: bool | None) -> "Progress":
        """`asked` None: a bar on an interactive stderr, else nothing; True: a bar or lines; False: nothing."""
        if asked is False:
            return cls()
        if sys.stderr.isatty():
            return cls("bar")
        return cls("lines" if asked else "quiet")

    def say(self, message: str) -> None:
        if self.style != "quiet":
            print(f"amarlc: {message}", file=sys.stderr, flush=True)

    def begin(self, episodes: int, runs: int, finished: int) -> None:
        self.runs, self.finished = runs, finished
        if finished:
            self.say(f"{finished} of {runs} run(s) finished before; training the others")
        if self.style == "bar":
            try:
                from rich.console import Console
                from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn
            except ImportError:
                self.style = "lines"
                return
            self.bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                                TimeRemainingColumn(), console=Console(stderr=True), transient=True)
            self.bar.start()
            self.episodes = self.bar.add_task("episodes", total=episodes)
            self.run_task = self.bar.add_task("runs", total=runs, completed=finished)

    def episode(self, task: Task, episode: int) -> None:
        key = (task.run.name, task.seed)
        self.seen[key] = episode
        if self.bar is not None:
            self.bar.update(self.episodes, completed=sum(self.seen.values()))

    def run_finished(self, name: str) -> None:
        self.finished += 1
        if self.bar is not None:
            self.bar.update(self.run_task, completed=self.finished)
        elif self.style == "lines":
            self.say(f"run {self.finished}/{self.runs} finished: {name} ({time.monotonic() - self.started:.0f} s)")

    def end(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
