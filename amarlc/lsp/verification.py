"""Running the worker (`amarlc.lsp.worker`) from the server: asynchronously, its progress lines passed on as
they come, cancellable (the process is killed), and every way it can end turned into an `Outcome`."""

from __future__ import annotations

import asyncio
import json
import signal
import sys
from dataclasses import dataclass, field
from typing import Callable

from amarlc.diagnostics import Diagnostic, Span


@dataclass(frozen=True)
class Outcome:
    """How a background run ended: results (check), diagnostics (the mission has mistakes; [] for a clean
    explain), or failed (Storm or amarlc failed, the process ran out of memory or was killed: `message`)."""

    kind: str  # "results" | "diagnostics" | "failed"
    results: tuple[dict, ...] = ()
    diagnostics: tuple[Diagnostic, ...] = ()
    message: str = ""


def _diagnostic(doc: dict) -> Diagnostic:
    span = doc.get("span")
    return Diagnostic(doc["message"], Span(*span) if span else None, doc["severity"], doc.get("hint"), doc["code"],
                      tuple(doc.get("notes", ())))


@dataclass
class Worker:
    """Starts workers; `command` is how (a test may point it elsewhere)."""

    command: list[str] = field(default_factory=lambda: [sys.executable, "-m", "amarlc.lsp.worker"])
    memory_mb: int | None = None

    async def run(self, mode: str, mission: str, progress: Callable[[str], None]) -> Outcome:
        args = [*self.command, mode, mission]
        if self.memory_mb:
            args += ["--memory-mb", str(self.memory_mb)]
        proc = await asyncio.create_subprocess_exec(*args, stdin=asyncio.subprocess.DEVNULL,
                                                    stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
        errors = asyncio.ensure_future(proc.stderr.read())
        outcome: Outcome | None = None
        try:
            async for raw in proc.stdout:
                try:
                    message = json.loads(raw)
                except ValueError:
                    continue
                if "progress" in message:
                    progress(str(message["progress"]))
                elif "results" in message:
                    outcome = Outcome("results", tuple(message["results"]))
                elif "diagnostics" in message:
                    outcome = Outcome("diagnostics", diagnostics=tuple(_diagnostic(d) for d in message["diagnostics"]))
                elif "internal" in message:
                    outcome = Outcome("failed", message=str(message["internal"]))
            code = await proc.wait()
        except BaseException:  # cancelled (or the server is going down): the worker goes too
            if proc.returncode is None:
                proc.kill()
            await proc.stdout.read()  # to the end of its pipes, so that nothing of it is left open
            await errors
            await proc.wait()
            raise
        stderr = (await errors).decode("utf-8", "replace").strip()
        if outcome is not None:
            return outcome
        if code < 0:
            name = signal.Signals(-code).name if -code in signal.Signals._value2member_map_ else str(-code)
            return Outcome("failed", message=f"the check was killed ({name})")
        tail = stderr.splitlines()[-1] if stderr else f"exit code {code}"
        return Outcome("failed", message=f"the check stopped without a result: {tail}")
