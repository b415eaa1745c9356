"""Storm's multi-objective (numerical) queries, in forked processes: such a query may not terminate,
and Storm offers no safe per-call timeout (its alarm either kills the interpreter or returns 0). Several
queries run side by side, each with its own time limit; a forked child shares the built model."""

from __future__ import annotations

import multiprocessing as mp
import time

import stormpy

from amarlc.diagnostics import InternalError
from amarlc.storm.build import Built
from amarlc.storm.errors import first_line
from amarlc.storm.model_file import ModelDescription


def _work(built: Built, program: ModelDescription, text: str, child) -> None:
    try:
        prop = stormpy.parse_property(text, program)
        env = stormpy.environments.sound()
        env.modelchecker().multi().precision = stormpy.Rational("1/100000")
        result = stormpy.model_checking(built.model, prop, environment=env)
        if not result.is_quantitative():  # the constraints cannot be met together
            child.send(("ok", float("nan")))
        else:
            child.send(("ok", float(result.get_value(built.model.initial_states[0]))))
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        child.send(("error", first_line(exc)))


def numerical_multi(built: Built, program: ModelDescription, text: str, timeout: float) -> float | None:
    """The value of a numerical `multi(...)` query in the initial state: None on timeout, NaN when the
    constraints cannot be met together."""
    return numerical_multi_many(built, program, [text], timeout, 1)[0]


def numerical_multi_many(built: Built, program: ModelDescription, texts: list[str], timeout: float,
                         jobs: int) -> list[float | None]:
    """Several queries, at most `jobs` at a time, each given `timeout` seconds (None: no answer in time)."""
    ctx = mp.get_context("fork")
    results: list[float | None] = [None] * len(texts)
    pending = list(range(len(texts)))
    running: dict[int, tuple] = {}
    while pending or running:
        while pending and len(running) < max(1, jobs):
            i = pending.pop(0)
            parent, child = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_work, args=(built, program, texts[i], child), daemon=True)
            proc.start()
            running[i] = (proc, parent, time.monotonic() + timeout)
        for i, (proc, parent, deadline) in list(running.items()):
            if parent.poll(0.05):
                status, value = parent.recv()
                proc.join(5)
                del running[i]
                if status == "error":
                    for other, _, _ in running.values():
                        other.kill()
                    raise InternalError(f"Storm's multi-objective query failed: {value}")
                results[i] = value
            elif time.monotonic() > deadline or not proc.is_alive():
                proc.kill()
                proc.join(5)
                del running[i]
    return results
