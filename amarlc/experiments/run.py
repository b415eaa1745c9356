"""Training and evaluation runs: seeds, checkpoints, parallel processes and the files they leave.

A run folder holds `run.json` (what was run), `world.npz` (the learners' world, so `evaluate`
needs nothing else), `checkpoints/seed-K.npz` while a seed trains (its tables and next episode, each
written atomically) with `checkpoints/seed-K.metrics` (the metrics so far, extended at each checkpoint),
then `tables/seed-K.npz` (the learned tables), `metrics.csv`, `summary.json` and
`curves.png`. `amarlc evaluate` adds `evaluation.json`. Its marker lists these names (RUN_FILES): a
new run replaces the folder only when it holds nothing else (docs/files.md).
"""

from __future__ import annotations

import csv
import io
import json
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from amarlc import __version__
from amarlc.diagnostics import AmarlcError, Diagnostic, UserError
from amarlc.experiments.masks import compile_masks, mission_bounds, table_bounds
from amarlc.front.mission import Mission
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import (
    LoopInputs,
    Tables,
    loop_inputs,
    metric_columns,
    run_chunk,
    state_keys,
    width_of,
)
from amarlc.marl.interface import ALGORITHMS, NO_MASKS, quiet_watch
from amarlc.marl.world import NoMasksError, World, WorldError, build_world
from amarlc.masks import MaskTable
from amarlc.output import (MARKER, check_destination, dumps, locked, marker_text, owned_by_marker, remove_temporaries,
                           write_at, write_atomic, write_folder, write_npz)

FORMAT = "amarlc-run/1"
# every file amarlc writes into a run folder: what its marker lists
RUN_FILES = ("run.json", "world.npz", "metrics.csv", "summary.json", "curves.png", "evaluation.json",
             "checkpoints/seed-*.npz", "checkpoints/seed-*.metrics", "tables/seed-*.npz",
             # partial policy reuse (reuse.py) and adaptive runs (adapt.py)
             "reuse.json", "reuse/seed-*.npz", "route.json", "adaptations.jsonl", "adapt/*.json", "adapt/*.domain",
             "adapt/cache/*.json", "adapt/seed-*/*", "adapt/seed-*/rev-*/*")


class RunError(UserError):
    """A run cannot start or resume (said in words a user can act on)."""

    code = "E0803"


# --- setting up ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Setup:
    """What a run starts from: the learners' world (masks attached), and where the masks came from."""

    world: World
    mission_name: str
    mission_file: str
    masks: str  # a MaskMode, or "none"
    masks_source: str | None
    policy: dict | None
    inputs: tuple[str, ...] = ()  # every file the run read: its folder must hold none of them
    table: MaskTable | None = None  # the masks' table (an adaptive run puts it on the true world)


def set_up(mission_path: str | Path | Mission, masks, mode: str, say: Callable[[str], None] = lambda s: None,
           out: Path | None = None) -> Setup:
    """The world of a mission (a file, or a Mission already read), with the masks of `masks` (a file or a
    MaskTable), or of a fresh compile (masks None), or none (mode "none"; a given mask file then only supplies
    the bounds). `out`: the run folder to be written, checked against the mission's inputs before the masks
    are compiled."""
    from amarlc.front.mission import load_mission
    from amarlc.masks import MaskFileError, MaskTable, load

    def no_models(path, span, constants):
        raise AmarlcError(Diagnostic(f"the mission uses an existing model ('{path}'), not a domain: the runner "
                                     "needs a domain to build the learners' world", span,
                                     hint="train on a mission whose `uses` names a .domain file", code="E0802"))

    if isinstance(mission_path, Mission):
        mission, mission_path = mission_path, mission_path.file
    else:
        mission = load_mission(mission_path, no_models)
    if mission.domain is None:
        raise WorldError(f"'{mission_path}' uses an existing model, not a domain: the runner needs a domain")
    from amarlc.pipeline import input_files

    inputs = (*input_files(mission), *([str(masks)] if isinstance(masks, (str, Path)) else []))
    if out is not None:
        check_destination(out, inputs)
    table, source, bounds, policy = None, None, None, None
    if isinstance(masks, MaskTable):
        table, source = masks, "given"
    elif masks is not None:
        try:
            table = load(masks)
        except MaskFileError as exc:
            raise AmarlcError.of(str(exc), "E0801") from None
        source = str(masks)
    elif mode != NO_MASKS:
        say(f"compiling {mission_path} for its masks (use --masks FILE to reuse a mask file)")
        compiled = compile_masks(mission)
        if compiled.table is None:
            raise NoMasksError(f"no masks for {mission_path}: {compiled.problem}",
                               "train without them (--no-masks), or state a trade-off the mission can deploy")
        table, source, bounds, policy = compiled.table, "compiled", compiled.bounds, compiled.policy
    if bounds is None and table is not None and table.document is not None:
        bounds, policy = table_bounds(table), table.document.get("policy")
    if bounds is None:
        bounds = mission_bounds(mission)
    world = build_world(mission, table, mode, bounds)
    return Setup(world, mission.name, str(mission_path), mode, source, policy, inputs, table)


# --- one seed --------------------------------------------------------------------------------------


def initial_tables(folder: Path, seed: int, algo: str, w: World) -> Tables:
    """A seed's tables before its first episode: what partial policy reuse copied or the route potential wrote
    (reuse/seed-K.npz, written by `amarlc.experiments.reuse.write_plan` or `route.write_plan`), else empty ones."""
    path = folder / "reuse" / f"seed-{seed}.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as z:
            return Tables.from_arrays(algo, z)
    return Tables(algo, width_of(w, algo))


def npz(arrays: dict[str, np.ndarray], compress: bool = True, level: int | None = None) -> bytes:
    from amarlc.output import npz_bytes

    return npz_bytes(arrays, compress, level)


# zlib's level for a seed's final tables (tables/seed-K.npz): the arrays are the results, not the zip's bytes, and
# level 1 compresses them in a third of the default level's time for files 1.2-1.7 times as large (issue 26,
# docs/runner.md); stored uncompressed they would be 7-10 times as large again
TABLES_LEVEL = 1


def checkpoint_paths(folder: Path, seed: int) -> tuple[Path, Path]:
    """A seed's checkpoint (`seed-K.npz`: its tables and the next episode, written whole) and the metrics of its
    episodes so far (`seed-K.metrics`), in `folder`/checkpoints."""
    return folder / "checkpoints" / f"seed-{seed}.npz", folder / "checkpoints" / f"seed-{seed}.metrics"


# seed-K.metrics: the metrics' rows, episode after episode, each row its columns (metric_columns) as little-endian
# float64, with no header: the checkpoint says how many rows are the seed's (rows past them are a killed write's)
METRICS_DTYPE = np.dtype("<f8")


def write_checkpoint_metrics(path: Path, metrics: np.ndarray, start: int, stop: int) -> None:
    """Rows start..stop-1 of `metrics` into `path` at their place (rows before `start` are there already), the
    file cut after them, flushed to disk: before the checkpoint that counts them is written, so that a kill at any
    moment leaves the rows the last checkpoint counts."""
    write_at(path, start * metrics.shape[1] * METRICS_DTYPE.itemsize,
             np.ascontiguousarray(metrics[start:stop], METRICS_DTYPE).tobytes())


def read_checkpoint_metrics(path: Path, episodes: int, cols: int) -> np.ndarray:
    """The first `episodes` rows of a seed's checkpointed metrics, or a RunError when the file holds fewer."""
    try:
        rows = np.fromfile(path, METRICS_DTYPE, count=episodes * cols)
    except OSError as exc:
        raise RunError(f"'{path}' cannot be read ({exc.strerror or exc}): the checkpoint beside it counts "
                       f"{episodes} episodes", "train the run again without --resume") from None
    if len(rows) < episodes * cols:
        raise RunError(f"'{path}' holds {len(rows) // max(cols, 1)} episodes' metrics, the checkpoint beside it "
                       f"{episodes}: the checkpoint is damaged", "train the run again without --resume")
    return rows.reshape(episodes, cols)


FIRST_CHUNK = 32  # episodes in a seed's first call into the loop; then as many as take CHUNK_SECONDS
CHUNK_SECONDS = 0.25  # at most, between two returns to Python (progress, the checkpoint clock)


@dataclass(frozen=True)
class Prepared:
    """What every seed of a run reads before its first episode (run.json, world.npz, the loop's inputs): read
    once per run by a batch, once per seed otherwise."""

    world: World
    config: TrainConfig
    algo: str
    inputs: LoopInputs

    @classmethod
    def of(cls, folder: Path) -> "Prepared":
        run = json.loads((folder / "run.json").read_text())
        with np.load(folder / "world.npz", allow_pickle=False) as z:
            w = World.from_arrays(z)
        config = TrainConfig.from_dict(run["config"])
        return cls(w, config, run["algorithm"], loop_inputs(w, run["algorithm"], config))


class Stopped(Exception):
    """A seed stopped between two chunks because its batch was told to stop (another seed failed, or Ctrl-C)."""


def train_seed(folder: Path, seed: int, progress: Callable[[int, int], None] | None = None,
               chunk: int | None = None, prepared: Prepared | None = None, stop=None) -> np.ndarray | None:
    """Train one seed of the run in `folder`, from its checkpoint if there is one.

    The loop runs in chunks of episodes (`chunk`, else FIRST_CHUNK and then as many as took about CHUNK_SECONDS,
    or a quarter of `checkpoint_seconds` when that is shorter); after a chunk the seed writes a checkpoint when
    `checkpoint_seconds` have passed since the last one (0: after every chunk), then calls `progress`. Where the
    chunks end changes nothing in the numbers: every episode reseeds the generator. `prepared`: the run's
    `Prepared` (read from the folder when None); `stop` (a threading.Event): when set, the seed raises `Stopped`
    after its current chunk (and its checkpoint, if one is due). A checkpoint is the tables and the next episode
    (`checkpoints/seed-K.npz`, written whole); the metrics of the episodes since the last one are added to
    `checkpoints/seed-K.metrics` first, so that no checkpoint grows with the run. Returns the seed's metrics
    (what its final tables hold), or None when it had finished before."""
    import time

    p = prepared if prepared is not None else Prepared.of(folder)
    w, config, algo, inputs = p.world, p.config, p.algo, p.inputs
    cols = len(metric_columns(w))
    ck, ck_metrics = checkpoint_paths(folder, seed)
    final = folder / "tables" / f"seed-{seed}.npz"
    if final.exists():
        if progress:
            progress(seed, config.episodes)
        return None
    metrics = np.zeros((config.episodes, cols))
    e = kept = 0  # the next episode; the metrics' rows already in ck_metrics
    if ck.exists():
        with np.load(ck, allow_pickle=False) as z:
            tables = Tables.from_arrays(algo, z)
            e = int(z["episode"])
            if "metrics" in z.files:  # a checkpoint of an amarlc before ck_metrics: the metrics inside it
                metrics[:e] = z["metrics"]
            else:
                metrics[:e] = read_checkpoint_metrics(ck_metrics, e, cols)
                kept = e
    else:
        tables = initial_tables(folder, seed, algo, w)
    if progress:
        progress(seed, e)
    every = config.checkpoint_seconds
    budget = min(CHUNK_SECONDS, every / 4) if every > 0 else CHUNK_SECONDS  # seconds per chunk
    size = chunk or FIRST_CHUNK
    saved = time.monotonic()
    while e < config.episodes:
        if stop is not None and stop.is_set():
            raise Stopped(seed)
        stop_at = min(config.episodes, e + size)
        began = time.monotonic()
        run_chunk(inputs, tables, seed, e, stop_at, True, metrics[e:stop_at])
        now = time.monotonic()
        if chunk is None:  # about `budget` seconds next time, at most doubling
            size = max(1, min(2 * size, int((stop_at - e) * budget / max(now - began, 1e-6))))
        e = stop_at
        if e < config.episodes and (now - saved >= every or (stop is not None and stop.is_set())):
            # the new episodes' metrics, then the tables: a checkpoint's file is as large as the tables, whatever
            # the episodes so far
            write_checkpoint_metrics(ck_metrics, metrics, kept, e)
            kept = e
            write_npz(ck, {**tables.arrays(), "episode": np.array(e)}, False)
            saved = time.monotonic()
        if progress:
            progress(seed, e)
    write_npz(final, {**tables.arrays(), "metrics": metrics, "seed": np.array(seed)}, level=TABLES_LEVEL)
    ck.unlink(missing_ok=True)
    ck_metrics.unlink(missing_ok=True)
    return metrics


def _worker(args):
    folder, seed, queue = args
    train_seed(Path(folder), seed, (lambda s, e: queue.put((s, e))) if queue is not None else None)
    return seed


# --- the whole run ---------------------------------------------------------------------------------


@contextmanager
def using(folder: Path) -> Iterator[None]:
    """Hold the run folder for one command (training or evaluating), after removing the temporaries a killed
    command left; a RunError when another amarlc holds it."""
    try:
        with locked(folder, wait=False):
            remove_temporaries(folder)
            yield
    except BlockingIOError:
        raise RunError(f"another amarlc is training or evaluating in '{folder}'",
                       "wait for it to end, or use another folder") from None


def start(folder: Path, setup: Setup, algo: str, config: TrainConfig, seeds: list[int], resume: bool) -> None:
    """Create the run folder, replacing an earlier run's only when amarlc wrote everything in it (or check that
    it is the same run when resuming)."""
    if algo not in ALGORITHMS:
        raise RunError(f"unknown algorithm {algo!r} (choose {', '.join(ALGORITHMS)})")
    state_keys(setup.world, algo)  # refuses a state space too large, before anything is written
    run = {
        "format": FORMAT, "amarlc": __version__, "algorithm": algo, "config": config.to_dict(), "seeds": seeds,
        "mission": {"name": setup.mission_name, "file": setup.mission_file}, "masks": setup.masks,
        "masks_source": setup.masks_source, "policy": setup.policy, "world": setup.world.kind,
        "agents": setup.world.agents, "bounds": setup.world.bound_names,
    }
    world_bytes = npz(setup.world.arrays())
    if resume:
        if not (folder / "run.json").exists():
            raise RunError(f"nothing to resume in '{folder}' (no run.json)")
        old, _ = read_run(folder)
        same = {k: old.get(k) for k in ("algorithm", "config", "seeds", "masks")} == \
            {k: run[k] for k in ("algorithm", "config", "seeds", "masks")}
        if not same or (folder / "world.npz").read_bytes() != world_bytes:
            raise RunError(f"'{folder}' holds a different run (algorithm, hyperparameters, seeds, masks or world "
                           "differ); resume with the same options, or train into another folder")
        owned = owned_by_marker(folder)
        if owned is not None and owned != RUN_FILES:  # an older amarlc's list: name the files this one adds
            write_atomic(folder / MARKER, marker_text(RUN_FILES))
        return
    files = {"world.npz": world_bytes, "run.json": dumps(run)}
    if not folder.is_dir():
        write_folder(folder, files, setup.inputs, RUN_FILES)
        return
    with using(folder):  # not while another amarlc trains in it
        write_folder(folder, files, setup.inputs, RUN_FILES)


def train(folder: Path, seeds: list[int], jobs: int = 1, progress: Callable[[int, int], None] | None = None,
          batch: bool = False) -> dict:
    """Train every seed (in `jobs` processes, or with `batch` as one batch in this process: `jobs` threads, the
    compiled loop running without Python's lock), then write metrics.csv, summary.json and the curves."""
    with using(folder):
        return _train(folder, seeds, jobs, progress, batch)


def _train(folder: Path, seeds: list[int], jobs: int, progress: Callable[[int, int], None] | None,
           batch: bool = False) -> dict:
    trained: dict[int, np.ndarray] = {}  # the metrics of the seeds trained in this process
    if jobs <= 1 or len(seeds) == 1:
        prepared = Prepared.of(folder)
        for s in seeds:
            m = train_seed(folder, s, progress, prepared=prepared)
            if m is not None:
                trained[s] = m
    elif batch:
        trained = _train_batch(folder, seeds, jobs, progress)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager:
            queue = manager.Queue() if progress else None
            with ProcessPoolExecutor(min(jobs, len(seeds)), mp_context=ctx) as pool:
                futures = [pool.submit(_worker, (str(folder), s, queue)) for s in seeds]
                while True:
                    done, pending = wait(futures, timeout=0.2)
                    while queue is not None and not queue.empty():
                        progress(*queue.get())
                    if not pending:
                        break
                try:
                    for f in futures:
                        f.result()
                except BrokenProcessPool:
                    raise RunError(f"a training process died (killed, or out of memory); the finished "
                                   f"checkpoints are kept: resume with --resume -o {folder}") from None
    return finish(folder, trained)


def _train_batch(folder: Path, seeds: list[int], jobs: int, progress: Callable[[int, int], None] | None
                 ) -> dict[int, np.ndarray]:
    """The seeds in `jobs` threads of this process: no process to start, no second load of numba's cache, the
    run's files and the loop's inputs read once; the loop releases Python's lock (`nogil`), so the threads run
    on as many cores as the machine gives this process. A seed's numbers are its own (the loop's generator is
    an array of its own call, and every episode reseeds it). When a seed fails, or the wait is interrupted
    (Ctrl-C), the other seeds stop after their current chunk, each writing its checkpoint, and no new seed starts:
    `--resume` continues them. Returns the metrics of the seeds it trained."""
    import threading
    from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait

    prepared = Prepared.of(folder)
    lock, stop = threading.Lock(), threading.Event()
    # what `finish` draws with (matplotlib: a third of a second to import), imported while the seeds train: a core
    # the seeds leave idle (numba's cache loading, the last seeds) does it; the import takes Python's lock, which
    # the loop does not hold
    threading.Thread(target=_import_pictures, daemon=True).start()

    def report(seed: int, e: int) -> None:
        with lock:
            progress(seed, e)

    def one(seed: int) -> np.ndarray | None:
        if stop.is_set():
            return None
        try:
            return train_seed(folder, seed, report if progress else None, prepared=prepared, stop=stop)
        except BaseException:
            stop.set()  # before this thread takes the next seed
            raise

    pool = ThreadPoolExecutor(min(jobs, len(seeds)))
    futures = [pool.submit(one, s) for s in seeds]
    try:
        done, _ = wait(futures, return_when=FIRST_EXCEPTION)
        for f in futures:  # the first failure, in seed order among those that failed
            if f in done and f.exception() is not None and not isinstance(f.exception(), Stopped):
                raise f.exception()
    finally:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
    return {s: m for s, m in zip(seeds, (f.result() for f in futures)) if m is not None}


def _import_pictures() -> None:
    try:
        import amarlc.experiments.report  # noqa: F401
    except Exception:  # pragma: no cover - `finish` imports it again and says what is wrong
        pass


def read_run(folder: Path) -> tuple[dict, World]:
    """run.json and world.npz of a run folder, or a RunError saying what is wrong with it."""
    if not (folder / "run.json").exists():
        raise RunError(f"'{folder}' is not a training run (no run.json): train into it first")
    try:
        run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        if run.get("format") != FORMAT:
            raise ValueError(f"format {run.get('format')!r}, not {FORMAT}")
        with np.load(folder / "world.npz", allow_pickle=False) as z:
            w = World.from_arrays(z)
    except (OSError, ValueError, KeyError, AttributeError, TypeError) as exc:
        raise RunError(f"'{folder}' holds a damaged training run ({type(exc).__name__}: {exc}); train it again") \
            from None
    return run, w


def read_summary(folder: Path) -> dict:
    """summary.json of a finished run, or a RunError saying why there is none."""
    if not (folder / "summary.json").exists():
        raise RunError(f"'{folder}' is not a finished training run (no summary.json)")
    try:
        s = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        s["final"], s["safety"], s["battery_depletion"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunError(f"'{folder}/summary.json' is damaged ({exc}); train the run again") from None
    return s


def load_metrics(folder: Path, run: dict | None = None, w: World | None = None,
                 known: dict[int, np.ndarray] | None = None) -> tuple[list[int], np.ndarray, list[str]]:
    """Every seed's metrics, from its final tables (`run` and `w`: already read; `known`: seeds' metrics already
    in memory, what their final tables hold, which are then not read again)."""
    if run is None or w is None:
        run, w = read_run(folder)
    per_seed = []
    for s in run["seeds"]:
        if known is not None and s in known:
            per_seed.append(known[s])
            continue
        with np.load(folder / "tables" / f"seed-{s}.npz", allow_pickle=False) as z:
            per_seed.append(np.array(z["metrics"]))
    return run["seeds"], np.stack(per_seed), metric_columns(w)


def finish(folder: Path, trained: dict[int, np.ndarray] | None = None) -> dict:
    """metrics.csv, summary.json and curves.png of a run whose seeds have all finished (`trained`: the metrics of
    seeds trained in this process, which are not read back from their tables)."""
    from amarlc.experiments.report import curves_picture, summary

    run, w = read_run(folder)
    seeds, m, cols = load_metrics(folder, run, w, trained)
    write_atomic(folder / "metrics.csv", metrics_csv(seeds, m, cols))
    summ = summary(run, w, m, cols)
    write_atomic(folder / "summary.json", dumps(summ))
    write_atomic(folder / "curves.png", curves_picture(run, w, m, cols))
    checkpoints = folder / "checkpoints"
    if checkpoints.exists() and not any(checkpoints.iterdir()):
        checkpoints.rmdir()
    return summ


def _fmt(x: float) -> str:
    if float(x).is_integer():
        return str(int(x))
    return f"{x:.6g}"


def _distinct_texts(values: np.ndarray) -> tuple[list[str], np.ndarray]:
    """A column's distinct values as `_fmt` writes them, and each row's index among them (a learned policy
    repeats its battery and reward: each distinct value is formatted once), in the order first met
    (`csv_rows.distinct_values`)."""
    from amarlc.experiments.csv_rows import distinct_values

    first, where = distinct_values(np.ascontiguousarray(values, np.float64))
    return [_fmt(x) for x in values[first].tolist()], where


def metrics_csv(seeds: list[int], m: np.ndarray, cols: list[str]) -> bytes:
    """metrics.csv: a header, then a row per seed and episode (`seed, episode, *cols`, each value as `_fmt`
    writes it). Not a Python call per value (which took about a third as long as the loop's episodes): a compiled
    loop writes the rows (`csv_rows`), printing the columns of whole numbers itself (`_whole`) and copying the
    others' texts, each of their distinct values formatted once (`_distinct_texts`)."""
    from amarlc.experiments.csv_rows import csv_rows

    head = io.StringIO()
    csv.writer(head, lineterminator="\n").writerow(["seed", "episode", *cols])
    out = [head.getvalue().encode()]
    E, C = m.shape[1], m.shape[2]
    if E == 0:
        return out[0]
    for si, s in enumerate(seeds):
        rows = np.ascontiguousarray(m[si])
        whole = np.zeros(C, np.bool_)
        where = np.zeros((C, 1), np.int64)
        texts: list[str] = []
        first = np.zeros(C, np.int64)
        widest = 0  # the most bytes a row's columns take
        for c in range(C):
            values = np.ascontiguousarray(rows[:, c])
            if _whole(values):
                whole[c] = True
                widest += max(len(str(int(values.min()))), len(str(int(values.max())))) + 1
                continue
            if where.shape[1] != E:
                where = np.zeros((C, E), np.int64)
            distinct, where[c] = _distinct_texts(values)
            first[c] = len(texts)
            sep = "\n" if c == C - 1 else ","
            texts.extend(t + sep for t in distinct)
            widest += max(map(len, distinct)) + 1
        encoded = [t.encode() for t in texts]
        lengths = np.array([len(b) for b in encoded], np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        text = np.frombuffer(b"".join(encoded), np.uint8) if encoded else np.zeros(0, np.uint8)
        out.append(csv_rows(np.frombuffer(f"{s},".encode(), np.uint8), rows, whole, where, first, starts, lengths,
                            text, widest))
    return b"".join(out)  # the rows' arrays joined as they are (no copy of each to bytes first)


def _whole(values: np.ndarray) -> bool:
    """Whether every value is a whole number that `_fmt` writes as `str(int(x))` and int64 holds exactly (finite,
    under 2^53 in size): such a column is printed by `csv_rows` itself."""
    if not len(values) or not np.isfinite(values).all():
        return False
    return bool(np.abs(values).max() < 2.0 ** 53 and (values == np.floor(values)).all())


# --- evaluation ----------------------------------------------------------------------------------


def evaluate(folder: Path, episodes: int = 10_000) -> dict:
    """Run every seed's final greedy policy (no exploration, no learning) for `episodes` episodes; writes
    evaluation.json and returns what it holds."""
    return evaluate_metrics(folder, episodes)[0]


def evaluate_metrics(folder: Path, episodes: int = 10_000) -> tuple[dict, np.ndarray, list[str]]:
    """`evaluate`, with every seed's episodes' metrics: (evaluation.json's content, an array of shape (seeds,
    episodes, columns), the columns' names)."""
    from amarlc.experiments.report import evaluation

    run, w = read_run(folder)
    algo = run["algorithm"]
    config = TrainConfig.from_dict(run["config"])
    inputs = loop_inputs(w, algo, config)
    cols = metric_columns(w)
    per_seed = []
    routes: dict[str, dict[str, list[str]]] = {}
    for s in run["seeds"]:
        path = folder / "tables" / f"seed-{s}.npz"
        if not path.exists():
            raise RunError(f"seed {s} has not finished training in '{folder}' (resume it with --resume)")
        with np.load(path, allow_pickle=False) as z:
            tables = Tables.from_arrays(algo, z)
        w_s, inputs_s = _seed_world(folder, s, w, inputs, algo, config)
        m = np.zeros((episodes, len(cols)))
        trace = np.zeros((config.max_steps + 1, w.n_agents), np.int64)
        # evaluation episodes draw from seeds of their own (1,000,000 + seed), never the training's
        run_chunk(inputs_s, tables, 1_000_000 + s, 0, episodes, False, m, trace)
        per_seed.append(m)
        routes[str(s)] = routes_of(w_s, trace)
    metrics = np.stack(per_seed)
    result = evaluation(run, w, metrics, cols, episodes)
    result["routes_first_episode"] = routes
    with using(folder):
        write_atomic(folder / "evaluation.json", dumps(result))
    return result, metrics, cols


def _seed_world(folder: Path, seed: int, w: World, inputs: LoopInputs, algo: str, config: TrainConfig
                ) -> tuple[World, LoopInputs]:
    """The world a seed ended in: an adaptive run's seed has masks of its own (adapt/seed-K/world.npz, with the
    backup constraints still in force); every other run's seeds share the run's world."""
    path = folder / "adapt" / f"seed-{seed}" / "world.npz"
    if not path.exists():
        return w, inputs
    with np.load(path, allow_pickle=False) as z:
        mine, veto = World.from_arrays(z), np.array(z["veto"], np.int8)
    watch = quiet_watch(mine.n_agents, mine.succ.shape[1], mine.route_target.shape[1])._replace(veto=veto)
    return mine, loop_inputs(mine, algo, config, watch)


def routes_of(w: World, trace: np.ndarray) -> dict[str, list[str]]:
    """Each agent's locations in order (its start, then every arrival) in a traced episode."""
    out = {}
    for i, agent in enumerate(w.agents):
        seq: list[str] = []
        for node in trace[:, i]:
            if node < 0:
                break
            name = w.locations[int(w.node_loc[i, int(node)])]
            if not seq or seq[-1] != name:
                seq.append(name)
        out[agent] = seq
    return out
