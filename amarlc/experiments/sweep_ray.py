"""Sweep seeds as Ray tasks (`amarlc sweep --ray ADDRESS`), for the optional extra `amarlc[ray]`.

A task trains one seed with `run.train_seed` in a temporary folder on whichever node runs it (no
shared file system is needed): it receives the run's `run.json`, `world.npz` and the seed's
checkpoint, if any (its tables and the metrics so far), and streams back each checkpoint as it is
written (the tables, and the metrics' rows added since the last one) and then the final tables,
which this process writes into the run folder. So a seed trained on Ray leaves the same files, byte
for byte, as one trained locally, and a killed sweep resumes from the last checkpoint that reached it.
"""

from __future__ import annotations

import queue
import tempfile
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from amarlc.diagnostics import AmarlcError, UserError
from amarlc.experiments import run
from amarlc.experiments.sweep import OnDone, OnEpisode, Task
from amarlc.output import write_at, write_atomic

INSTALL = "pip install 'amarlc[ray]' (here, and on every node of the cluster)"


class RayError(UserError):
    """Ray is missing or unreachable, the cluster runs another amarlc, or a Ray task failed."""

    code = "E0807"


def versions() -> dict[str, str]:
    """What decides the numbers a seed gives: a cluster whose nodes differ would not repeat them."""
    import numba
    import numpy

    from amarlc import __version__

    return {"amarlc": __version__, "numpy": numpy.__version__, "numba": numba.__version__}


def require_ray():
    """The ray module, or a RayError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RayError("--ray needs Ray, an optional extra of amarlc", f"install it: {INSTALL}") from None
    return ray


def _signature(path: Path) -> tuple[int, int, int] | None:
    """What changes when a checkpoint is replaced (inode, time, size); None while there is none."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def train_remote(run_json: bytes, world: bytes, checkpoint: bytes | None, seed: int,
                 checkpoint_metrics: bytes | None = None):
    """A Ray generator task: the worker's versions, then ("episode", e, checkpoint bytes or None, metrics or None)
    as the seed advances, then ("tables", bytes). `checkpoint_metrics`: the seed's `checkpoints/seed-K.metrics`
    beside `checkpoint`; a message's metrics (offset, bytes): what the checkpoint in it added to that file, from
    byte `offset` (amarlc.output.write_at)."""
    import numpy as np

    yield ("versions", versions())
    with tempfile.TemporaryDirectory(prefix="amarlc-seed-") as tmp:
        folder = Path(tmp)
        (folder / "run.json").write_bytes(run_json)
        (folder / "world.npz").write_bytes(world)
        ck, ck_metrics = run.checkpoint_paths(folder, seed)
        shipped = [0]  # the episode of the last checkpoint the sweep holds
        if checkpoint is not None:
            ck.parent.mkdir()
            ck.write_bytes(checkpoint)
            ck_metrics.write_bytes(checkpoint_metrics or b"")
            with np.load(ck, allow_pickle=False) as z:
                shipped[0] = int(z["episode"]) if "metrics" not in z.files else 0
        messages: queue.Queue = queue.Queue()
        sent = [_signature(ck)]

        def progress(_, episode: int) -> None:  # in the training thread, after each chunk of episodes
            # a checkpoint is written every few seconds, progress is told 4 times a second: read the files only
            # when the checkpoint was replaced since the last message (written atomically: a new inode each
            # time), right after it was written at this episode, its metrics' file then `episode` rows long
            now = _signature(ck)
            if now is not None and now != sent[0]:
                row = ck_metrics.stat().st_size // episode
                with open(ck_metrics, "rb") as f:
                    f.seek(shipped[0] * row)
                    added = (shipped[0] * row, f.read())
                messages.put(("episode", episode, ck.read_bytes(), added))
                shipped[0] = episode
            else:
                messages.put(("episode", episode, None, None))
            sent[0] = now

        def work() -> None:
            try:
                run.train_seed(folder, seed, progress)
                messages.put(("tables", (folder / "tables" / f"seed-{seed}.npz").read_bytes()))
            except BaseException as exc:  # noqa: BLE001 - handed to the generator, which raises it to the sweep
                messages.put(("error", exc))

        worker = threading.Thread(target=work, daemon=True)
        worker.start()
        while True:
            message = messages.get()
            if message[0] == "error":
                raise message[1]
            yield message
            if message[0] == "tables":
                break
        worker.join()


@dataclass
class Ray:
    """Seeds as Ray tasks on the cluster at `address` ("auto": the one this machine belongs to; "local": a Ray
    instance started for this sweep alone; None: the connection this process already has), at most `jobs`
    at a time (default: the cluster's CPUs)."""

    address: str | None
    jobs: int | None = None

    def __post_init__(self):
        self.ray = require_ray()

    def __call__(self, tasks: list[Task], on_episode: OnEpisode, on_done: OnDone) -> None:
        if not tasks:
            return
        ray = self.ray
        started = self._connect()
        try:
            self._run(ray, tasks, on_episode, on_done)
        finally:
            if started:
                ray.shutdown()

    def _connect(self) -> bool:
        import logging

        ray = self.ray
        if ray.is_initialized():
            return False
        options = {"log_to_driver": False, "logging_level": logging.WARNING}
        try:
            if self.address == "local":
                ray.init(num_cpus=self.jobs, include_dashboard=False, **options)
            else:
                ray.init(address=self.address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise RayError(f"cannot reach a Ray cluster at '{self.address}': {exc}",
                           "start one (ray start --head), give its address (host:6379 or ray://host:10001), or use "
                           "--ray local") from None
        return True

    def _run(self, ray, tasks: list[Task], on_episode: OnEpisode, on_done: OnDone) -> None:
        remote = ray.remote(num_cpus=1)(train_remote)
        limit = self.jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
        here = versions()
        worlds: dict[Path, object] = {}
        waiting = deque(tasks)
        running: dict[object, Task] = {}
        try:
            while waiting or running:
                while waiting and len(running) < limit:
                    t = waiting.popleft()
                    if t.folder not in worlds:
                        worlds[t.folder] = ray.put((t.folder / "world.npz").read_bytes())
                    ck, ck_metrics = run.checkpoint_paths(t.folder, t.seed)
                    there = ck.exists()
                    running[remote.remote((t.folder / "run.json").read_bytes(), worlds[t.folder],
                                          ck.read_bytes() if there else None, t.seed,
                                          ck_metrics.read_bytes() if there and ck_metrics.exists() else None)] = t
                ready, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
                for stream in ready:
                    t = running[stream]
                    try:
                        message = ray.get(next(stream))
                    except StopIteration:
                        raise RayError(f"the Ray task of seed {t.seed} of {t.run.name} ended without its tables") \
                            from None
                    except ray.exceptions.RayError as exc:
                        raise _failure(ray, exc, t) from None
                    if message[0] == "versions" and message[1] != here:
                        raise RayError(f"the Ray cluster runs {_show(message[1])}, this machine {_show(here)}: its "
                                       "numbers would not be this machine's", f"install the same versions: {INSTALL}")
                    ck, ck_metrics = run.checkpoint_paths(t.folder, t.seed)
                    if message[0] == "episode":
                        if message[2] is not None:  # the metrics first, as run.train_seed writes them
                            write_at(ck_metrics, *message[3])
                            write_atomic(ck, message[2])
                        on_episode(t, message[1])
                    elif message[0] == "tables":
                        write_atomic(t.folder / "tables" / f"seed-{t.seed}.npz", message[1])
                        ck.unlink(missing_ok=True)
                        ck_metrics.unlink(missing_ok=True)
                        del running[stream]
                        on_done(t)
        finally:
            for stream in running:
                try:
                    ray.cancel(stream, force=True)
                except Exception:  # noqa: BLE001 - cancelling is best effort; the tasks' results are dropped
                    pass


def _show(v: dict[str, str]) -> str:
    return ", ".join(f"{k} {x}" for k, x in v.items())


def _failure(ray, exc, t: Task) -> BaseException:
    """What a failed Ray task means to the user: their mistake as it is, a worker without amarlc, or a
    crashed worker or node (the sweep resumes)."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, AmarlcError):
        return cause
    if isinstance(cause, ImportError):
        return RayError(f"the Ray workers cannot import amarlc ({cause})", f"install it on every node: {INSTALL}")
    if isinstance(exc, ray.exceptions.RayTaskError) and isinstance(cause, Exception):
        return cause  # amarlc's own failure inside the task: reported as an internal error
    return RayError(f"the Ray task of seed {t.seed} of {t.run.name} failed: {type(exc).__name__}: {exc}",
                    "finished seeds and checkpoints are kept: run the sweep again to resume")
