"""Pictures (and the generated model's files) made beside the pipeline, in a forked process. matplotlib's
import and drawing were half of `amarlc compile` on search-rescue (1.5 s of 3.2 s); the parent spends that time
counting, building and waiting on Storm, so a process forked once the mission is prepared writes the model's
files (PRISM, JANI, graph.json), imports matplotlib and draws the domain's graph meanwhile, and the front's
pictures while the parent writes the documents. It calls the same functions (report/pictures.py, the Source's
`files`), so the files are the same; a job it cannot take (its arguments do not pickle, it failed, the process
is gone) is done again in the parent, which then raises what doing it raises.

`Inline` has the same two methods and draws at once (`amarlc.api`, a mission without pictures)."""

from __future__ import annotations

import multiprocessing as mp
import pickle
import queue
import sys
import threading
from typing import Any, Callable

Job = tuple[Callable[..., Any], tuple]
ANSWER_SECONDS = 120  # an answer takes a second or two (a few pictures); past this the parent draws it itself


def source_pictures(source) -> dict[str, bytes | str]:
    """The Source's pictures (a domain's graph.png and graph.svg)."""
    return source.pictures()


def front_pictures(front, domain, policy, title: str) -> dict[str, bytes | str]:
    """pareto.png and .svg for a front, routes.png and .svg for its shown policy."""
    from amarlc.report import pictures as draw  # matplotlib: loaded only when pictures are drawn

    files: dict[str, bytes | str] = {}
    files["pareto.png"], files["pareto.svg"] = draw.pareto_picture(front, title)
    files["routes.png"], files["routes.svg"] = draw.routes_picture(domain, policy, title)
    return files


class Inline:
    """Draws each job when it is submitted."""

    def __init__(self) -> None:
        self._done: dict[str, Any] = {}

    def submit(self, key: str, fn: Callable[..., Any], *args) -> None:
        if key not in self._done:
            self._done[key] = fn(*args)

    def result(self, key: str) -> Any:
        return self._done[key]

    def close(self) -> None:
        pass


class _Dropping(pickle.Pickler):
    """Pickles a job without Storm's objects (schedulers, models: they do not pickle, and no picture reads
    them); a picture that did read one fails in the process and is drawn again in the parent."""

    def reducer_override(self, obj):
        if type(obj).__module__.startswith("stormpy"):
            return type(None), ()
        return NotImplemented


def _dumps(value) -> bytes:
    import io

    out = io.BytesIO()
    _Dropping(out, protocol=pickle.HIGHEST_PROTOCOL).dump(value)
    return out.getvalue()


class Painter:
    """Jobs done in order by one forked process, which imports matplotlib once its first jobs are done; each job
    has a key, and a job submitted again under its key is the same job. `first` (key, function, arguments) are
    given to the process by the fork itself (never pickled): the jobs that can start at once."""

    def __init__(self, first: tuple[tuple[str, Callable[..., Any], tuple], ...] = ()) -> None:
        sys.stdout.flush()  # the process must not write the parent's buffered output a second time
        sys.stderr.flush()
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve, args=(child, [job[1:] for job in first]), daemon=True)
        self._process.start()
        child.close()
        self._jobs: dict[str, Job] = {}
        self._sent: list[str] = []  # the jobs the process answers, in its order
        self._answers: dict[str, tuple[bool, Any]] = {}
        self._broken = False
        for key, fn, args in first:
            self._jobs[key] = (fn, args)
            self._sent.append(key)

    def submit(self, key: str, fn: Callable[..., Any], *args) -> None:
        if key in self._jobs:
            return
        self._jobs[key] = (fn, args)
        if self._broken:
            return
        try:
            payload = _dumps((fn, args))
        except Exception:  # noqa: BLE001 - arguments that do not pickle: drawn here
            return
        try:
            self._conn.send_bytes(payload)
            self._sent.append(key)
        except OSError:
            self._broken = True

    def result(self, key: str) -> Any:
        """The job's value: the process's answer, or the job drawn here when the process has none (or gives
        none within ANSWER_SECONDS: a process stuck for any reason never holds the command up for good)."""
        while key in self._sent and key not in self._answers and not self._broken:
            waiting = self._sent[len(self._answers)]  # answers come in the order the jobs were sent
            try:
                if not self._conn.poll(ANSWER_SECONDS):
                    raise OSError("no answer")
                self._answers[waiting] = pickle.loads(self._conn.recv_bytes())
            except (EOFError, OSError, pickle.UnpicklingError):
                self._broken = True
                if self._process.is_alive():
                    self._process.kill()
                    self._process.join(5)
        ok, value = self._answers.get(key, (False, None))
        if ok:
            return value
        fn, args = self._jobs[key]
        return fn(*args)

    def close(self) -> None:
        """Stop the process (its answers are collected, or no longer wanted)."""
        self._conn.close()
        if self._process.is_alive():
            self._process.kill()
        self._process.join(5)


def _serve(conn, first: list[Job]) -> None:
    """The forked process: jobs come in on a thread (the parent never waits to send), answers go out in order."""
    jobs: queue.SimpleQueue = queue.SimpleQueue()
    for job in first:
        jobs.put(job)

    def receive() -> None:
        try:
            while True:
                jobs.put(pickle.loads(conn.recv_bytes()))
        except Exception:  # noqa: BLE001 - the parent closed its end (or is gone): nothing more to draw
            jobs.put(None)

    threading.Thread(target=receive, daemon=True).start()
    warm = False
    while True:
        if not warm and jobs.empty():  # nothing to do yet: matplotlib, for the pictures to come
            warm = True
            try:
                from amarlc.report import pictures  # noqa: F401 - matplotlib, imported while the parent works
            except Exception:  # noqa: BLE001 - each job then fails here and is drawn in the parent, which says why
                pass
        job = jobs.get()
        if job is None:
            break
        fn, args = job
        try:
            answer = pickle.dumps((True, fn(*args)), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # noqa: BLE001 - the parent draws it again and raises what drawing raises
            answer = pickle.dumps((False, None))
        try:
            conn.send_bytes(answer)
        except OSError:
            return
