"""The background half of the language server: `amarlc check` (or `explain`) of one mission in its own
process, reporting on stdout one JSON object a line, so that the server never waits on Storm and survives
whatever happens to it (a Storm error, running out of memory, being killed).

    python -m amarlc.lsp.worker check|explain MISSION [--memory-mb N]

Lines: {"progress": text}, then {"results": [...]} (check: each requirement's entry of results.json) or
{"diagnostics": [...]} (the mission's mistakes, as the CLI reports them; explain reports [] when there are none),
or {"internal": text} for amarlc's or Storm's own failure.
"""

from __future__ import annotations

import json
import sys

from amarlc.diagnostics import AmarlcError, Diagnostic


def _say(**message) -> None:
    sys.stdout.write(json.dumps(message) + "\n")
    sys.stdout.flush()


def diagnostic_document(d: Diagnostic) -> dict:
    s = d.span
    return {"message": d.message, "severity": d.severity, "hint": d.hint, "code": d.code, "notes": list(d.notes),
            "span": None if s is None else [s.file, s.line, s.column, s.end_line, s.end_column]}


def run(mode: str, mission: str) -> int:
    from amarlc.pipeline import CompileOptions, explain, prepare, verify
    from amarlc.report.documents import results_document

    try:
        if mode == "explain":
            explain(mission, CompileOptions(pictures=False))
            _say(diagnostics=[])
            return 0
        options = CompileOptions(pictures=False, policies=False, masks=False)
        synthesised = verify(prepare(mission, options), lambda message: _say(progress=message))
        _say(results=results_document(synthesised)["requirements"])
        return 0
    except AmarlcError as exc:
        _say(diagnostics=[diagnostic_document(d) for d in exc.diagnostics])
        return 2
    except MemoryError:
        _say(internal="out of memory")
        return 3
    except Exception as exc:  # noqa: BLE001 - reported to the server, which shows it
        _say(internal=f"{type(exc).__name__}: {exc}")
        return 3


def main(argv: list[str]) -> int:
    mode, mission, *rest = argv
    if rest[:1] == ["--memory-mb"]:
        import resource

        limit = int(rest[1]) * 2 ** 20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    return run(mode, mission)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
