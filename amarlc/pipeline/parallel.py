"""Jobs run side by side in forked processes while the caller goes on: what `compile` uses for its pictures
(each process loads matplotlib and draws one picture while the other draws another and the parent writes the
documents). A forked child inherits everything the job needs (the front, the policies, the domain), so nothing
is sent to it; it sends back its result, pickled. Where the platform does not fork, or a child fails, the job
runs in the caller, with the same result: the pictures' bytes do not depend on the process that draws them."""

from __future__ import annotations

import os
import pickle
from typing import Callable, TypeVar

T = TypeVar("T")


def side_by_side(jobs: list[Callable[[], T]]) -> Callable[[], list[T]]:
    """Start every job; the returned function waits for them and gives their results in order."""
    if not jobs or not hasattr(os, "fork"):
        return lambda: [job() for job in jobs]
    started = [_start(job) for job in jobs]

    def collect() -> list[T]:
        return [_finish(job, child) for job, child in zip(jobs, started)]

    return collect


def _start(job: Callable[[], T]) -> tuple[int, int] | None:
    """(pid, read end of its pipe), or None when the job could not be forked (it then runs in the caller)."""
    try:
        read, write = os.pipe()
        pid = os.fork()
    except OSError:
        return None
    if pid == 0:  # the child: run the job, send its result, leave without running the parent's exit handlers
        os.close(read)
        code = 0
        try:
            data = pickle.dumps(job(), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException:  # noqa: BLE001 - the parent runs the job again and reports what fails
            data, code = b"", 1
        try:
            with os.fdopen(write, "wb") as out:
                out.write(data)
        finally:
            os._exit(code)
    os.close(write)
    return pid, read


def _finish(job: Callable[[], T], child: tuple[int, int] | None) -> T:
    if child is None:
        return job()
    pid, read = child
    with os.fdopen(read, "rb") as pipe:
        data = pipe.read()
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0 or not data:
        return job()
    return pickle.loads(data)
