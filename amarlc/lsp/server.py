"""The pygls glue: the protocol's messages to `project`, `features` and `verification`, and diagnostics
published per file.

Diagnostics are published when a file is opened, changed or saved: for a mission, its own and its domain's
(in the domain file, its maps and matrices); for a domain, its own and those of the open missions using it.
A change is read at once (coalesced when several arrive together); the checks that need Storm (`amarlc
explain`: the encoding and Storm's parse of every formula) run in a background process when a mission is
opened or saved, and `amarlc.verify` runs `amarlc check` there. No handler lets an exception out: a request
that fails is answered with nothing and the failure is logged.
"""

from __future__ import annotations

import asyncio
import functools
import importlib
import logging
import os
import stat
import sys
import threading
import traceback
import uuid
from pathlib import Path

from lsprotocol import types
from pygls.lsp.server import LanguageServer
from pygls.uris import to_fs_path

from amarlc import __version__
from amarlc.lsp import features
from amarlc.lsp.convert import SOURCE, Lines, diagnostic, uri_of
from amarlc.lsp.project import Project, Related, kind_of, norm
from amarlc.lsp.verification import Outcome, Worker

VERIFY = "amarlc.verify"
log = logging.getLogger("amarlc.lsp")


class AmarlcServer(LanguageServer):
    def __init__(self) -> None:
        super().__init__("amarlc", __version__)
        self.project = Project()
        self.index = features.Index(self.project)
        self.worker = Worker()
        self.deep_check = True
        self.roots: list[str] = []
        self.verified: dict[str, dict[str, dict]] = {}  # mission -> requirement ID -> its results.json entry
        self._published: dict[str, tuple] = {}  # uri -> what was last published there
        self._pending: set[str] = set()
        self._tasks: dict[tuple[str, str], asyncio.Task] = {}  # (mode, mission) -> the worker's task

    # --- files ---------------------------------------------------------------------------------------------------
    @property
    def encoding(self) -> str:
        return self.workspace.position_encoding or types.PositionEncodingKind.Utf16

    def lines(self, path: str) -> Lines:
        return Lines(self.project.text(path) or "", self.encoding)

    def document_changed(self, uri: str) -> None:
        path = _path(uri)
        self.project.set_buffer(path, self.workspace.get_text_document(uri).source)
        self.index.forget(path)
        if not self._pending:
            asyncio.get_running_loop().call_soon(self._flush)
        self._pending.add(path)

    def _flush(self) -> None:
        pending, self._pending = self._pending, set()
        for path in sorted(pending):
            self.refresh(path)

    def refresh(self, path: str) -> None:
        """Publish the diagnostics of a file and of every file its change affects."""
        try:
            files = self._affected(path)
            for file in files:
                self.publish(file)
        except Exception:  # noqa: BLE001 - a bug of ours must not take the server down
            self.report_failure(f"reading {path}")

    def _affected(self, path: str) -> list[str]:
        project = self.project
        kind = kind_of(path)
        if kind == "mission":
            domain = project.domain_path(path)
            return [path] + ([domain, *self._imports(domain)] if domain else [])
        domains = [path] if kind == "domain" else project.domains_importing(path)
        out = [path] if kind == "map" else []
        for d in domains:
            out += [d, *self._imports(d)]
            out += [m for m in project.buffers if kind_of(m) == "mission" and project.domain_path(m) == d]
        return list(dict.fromkeys(out))

    def _imports(self, domain: str) -> list[str]:
        """The files a domain imports and those its diagnostics are in (a map's errors are published there)."""
        found = [f for f in self.project.domain_diagnostics(domain) if f != norm(domain)]
        return list(dict.fromkeys(found + self.project.imports_of(domain)))

    def diagnostics_of(self, path: str) -> list[Related]:
        project = self.project
        kind = kind_of(path)
        if kind == "mission":
            return project.mission_diagnostics(path)[path]
        if kind == "domain":
            return project.domain_diagnostics(path)[path]
        out: list[Related] = []
        for d in project.domains_importing(path):
            out += project.domain_diagnostics(d).get(norm(path), [])
        return out

    def publish(self, path: str) -> None:
        items = self.diagnostics_of(path)
        results = self._verdicts(path) if kind_of(path) == "mission" else []
        doc = self.workspace.text_documents.get(uri_of(path))
        version = doc.version if doc is not None else None
        key = (tuple(items), tuple(results), version, self.project.text(path))
        uri = uri_of(path)
        if self._published.get(uri) == key:
            return
        self._published[uri] = key
        lines = self.lines(path)
        out = []
        for item in items:
            d = diagnostic(item.diagnostic, lines)
            if item.elsewhere is not None:
                where = Lines(self.project.text(item.elsewhere.file) or "", self.encoding)
                d.related_information = [types.DiagnosticRelatedInformation(
                    location=types.Location(uri=uri_of(item.elsewhere.file), range=where.range(item.elsewhere)),
                    message=item.diagnostic.message.split(": ", 1)[-1])]
            out.append(d)
        out += results
        self.text_document_publish_diagnostics(types.PublishDiagnosticsParams(uri=uri, diagnostics=out,
                                                                              version=version))

    def _verdicts(self, path: str) -> list[types.Diagnostic]:
        """The last verification's verdicts as information diagnostics, for requirements whose text is the one
        verified."""
        verified = self.verified.get(path)
        if not verified:
            return []
        mission = self.project.mission(path).result.mission
        if mission is None:
            return []
        lines = self.lines(path)
        out = []
        for req in mission.requirements:
            entry = verified.get(req.id)
            if entry is None or entry.get("text") != req.text:
                continue
            span = mission.spans.get(req.id) or req.span
            value = features.format_value(entry.get("value"))
            message = f"{req.id} {features.verdict_of(entry)}: value {value}"
            if entry.get("error"):
                message += f" (Storm: {entry['error']})"
            out.append(types.Diagnostic(range=lines.range(span), message=message, source=f"{SOURCE} verify",
                                        code="verified", severity=types.DiagnosticSeverity.Information))
        return out

    def report_failure(self, what: str) -> None:
        text = traceback.format_exc()
        log.error("amarlc lsp: %s failed\n%s", what, text)
        self.window_log_message(types.LogMessageParams(type=types.MessageType.Error,
                                                       message=f"amarlc: {what} failed (a bug in amarlc):\n{text}"))

    # --- background runs -------------------------------------------------------------------------------------
    def start_deep_check(self, path: str) -> None:
        """`amarlc explain` of a saved mission in the background: the checks that need the encoding and Storm."""
        if not self.deep_check or kind_of(path) != "mission":
            return
        key = ("explain", path)
        old = self._tasks.get(key)
        if old is not None:
            old.cancel()
        self._tasks[key] = asyncio.ensure_future(self._deep_check(path))

    async def _deep_check(self, path: str) -> None:
        text = self.project.text(path) or ""
        try:
            disk = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError, ValueError):
            return
        if disk != text:
            return
        outcome = await self.worker.run("explain", path, lambda _message: None)
        if outcome.kind == "diagnostics":
            self.project.deep[path] = (text, outcome.diagnostics)
            self.refresh(path)
        elif outcome.kind == "failed":
            self.window_log_message(types.LogMessageParams(type=types.MessageType.Warning,
                                                           message=f"amarlc: checking {path}: {outcome.message}"))

    async def verify(self, path: str) -> dict:
        """`amarlc check` of a mission in a background process, with work-done progress; cancellable."""
        key = ("check", path)
        old = self._tasks.get(key)
        if old is not None:
            old.cancel()
        task = asyncio.ensure_future(self._verify(path))
        self._tasks[key] = task
        try:
            return await task
        except asyncio.CancelledError:
            task.cancel()
            raise

    async def _verify(self, path: str) -> dict:
        name = Path(path).name
        buffer = self.project.buffers.get(norm(path))
        try:
            disk = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            return self._verification_failed(name, None, f"cannot read the file: {exc}")
        if buffer is not None and buffer != disk:
            self.window_show_message(types.ShowMessageParams(
                type=types.MessageType.Warning, message=f"amarlc: verifying {name} as saved (unsaved changes are "
                                                        "not checked)"))
        token = str(uuid.uuid4())
        progress = self._progress_supported()
        if progress:
            try:
                await self.work_done_progress.create_async(token)
            except Exception:  # noqa: BLE001 - a client that refuses progress still gets the results
                progress = False
        if progress:
            self.work_done_progress.begin(token, types.WorkDoneProgressBegin(
                title=f"amarlc: verifying {name}", cancellable=True, message="starting"))
            cancelled = self.work_done_progress.tokens.get(token)
            me = asyncio.current_task()
            if cancelled is not None:
                loop = asyncio.get_running_loop()
                cancelled.add_done_callback(lambda f: f.cancelled() and loop.call_soon_threadsafe(me.cancel))

        def report(message: str) -> None:
            if progress:
                self.work_done_progress.report(token, types.WorkDoneProgressReport(message=message))

        try:
            outcome = await self.worker.run("check", path, report)
        except asyncio.CancelledError:
            if progress:
                self.work_done_progress.end(token, types.WorkDoneProgressEnd(message="cancelled"))
            return {"status": "cancelled"}
        return self._verified(path, name, outcome, token if progress else None)

    def _verified(self, path: str, name: str, outcome: Outcome, token: str | None) -> dict:
        if outcome.kind == "results":
            entries = {e["id"]: {**e, "from": "verified in the editor"} for e in outcome.results}
            self.verified[path] = entries
            counts = {v: 0 for v in ("holds", "FAILS", "query", "could not be checked", "for the synthesis stage")}
            for e in entries.values():
                counts[features.verdict_of(e)] += 1
            summary = f"{counts['holds']} hold, {counts['FAILS']} fail, {counts['query']} queries"
            if counts["could not be checked"]:
                summary += f", {counts['could not be checked']} could not be checked"
            if token:
                self.work_done_progress.end(token, types.WorkDoneProgressEnd(message=summary))
            self.refresh(path)
            self._refresh_inlay_hints()
            return {"status": "verified", "summary": summary,
                    "requirements": [{"id": e["id"], "verdict": features.verdict_of(e), "value": e.get("value")}
                                     for e in outcome.results]}
        if outcome.kind == "diagnostics":
            self.project.deep[path] = (self.project.text(path) or "", outcome.diagnostics)
            self.refresh(path)
            message = f"{name} has mistakes: see its diagnostics"
            if token:
                self.work_done_progress.end(token, types.WorkDoneProgressEnd(message=message))
            self.window_show_message(types.ShowMessageParams(type=types.MessageType.Error,
                                                             message=f"amarlc: {message}"))
            return {"status": "mistakes", "diagnostics": [d.message for d in outcome.diagnostics]}
        return self._verification_failed(name, token, outcome.message)

    def _verification_failed(self, name: str, token: str | None, message: str) -> dict:
        if token:
            self.work_done_progress.end(token, types.WorkDoneProgressEnd(message=f"failed: {message}"))
        self.window_show_message(types.ShowMessageParams(type=types.MessageType.Error,
                                                         message=f"amarlc: verifying {name} failed: {message}"))
        return {"status": "failed", "message": message}

    def _progress_supported(self) -> bool:
        window = self.client_capabilities.window
        return bool(window and window.work_done_progress)

    def _refresh_inlay_hints(self) -> None:
        workspace = self.client_capabilities.workspace
        if workspace and workspace.inlay_hint and workspace.inlay_hint.refresh_support:
            self.workspace_inlay_hint_refresh(None)


def _path(uri: str) -> str:
    return norm(to_fs_path(uri) or uri)


def guarded(default=None):
    """A handler that answers `default` (and logs) instead of failing."""

    def wrap(fn):
        @functools.wraps(fn)
        def run(ls: AmarlcServer, params):
            try:
                return fn(ls, params)
            except features.RenameRefused:
                raise
            except Exception:  # noqa: BLE001 - every request is answered
                ls.report_failure(fn.__name__)
                return default() if callable(default) else default

        return run

    return wrap


def build() -> AmarlcServer:
    """The server with its handlers: the session's life, the documents, the requests on a position, the
    commands."""
    server = AmarlcServer()
    _lifecycle(server)
    _documents(server)
    _requests(server)
    _commands(server)
    return server


def _lifecycle(server: AmarlcServer) -> None:
    """initialize (the client's options and workspace folders), initialized, shutdown."""

    @server.feature(types.INITIALIZE)
    def initialize(ls: AmarlcServer, params: types.InitializeParams):
        options = params.initialization_options if isinstance(params.initialization_options, dict) else {}
        ls.deep_check = bool(options.get("deepCheck", True))
        if options.get("memoryMB"):
            ls.worker.memory_mb = int(options["memoryMB"])
        if isinstance(options.get("worker"), list):
            ls.worker.command = [str(a) for a in options["worker"]]
        folders = [f.uri for f in params.workspace_folders or []] or ([params.root_uri] if params.root_uri else [])
        ls.roots = [_path(u) for u in folders] or [norm(Path.cwd())]

    @server.feature(types.INITIALIZED)
    def initialized(ls: AmarlcServer, params: types.InitializedParams):
        """Load what hovering a requirement needs (the report, which brings Storm) while the user starts typing."""
        threading.Thread(target=importlib.import_module, args=("amarlc.report.terminal",), daemon=True).start()

    @server.feature(types.SHUTDOWN)
    def shutdown(ls: AmarlcServer, params):
        """Background checks end with the server (their processes are killed)."""
        for task in ls._tasks.values():
            task.cancel()


def _documents(server: AmarlcServer) -> None:
    """A document opened, changed, saved or closed: read again, diagnostics published, a deep check started."""

    @server.feature(types.TEXT_DOCUMENT_DID_OPEN)
    @guarded()
    def did_open(ls: AmarlcServer, params: types.DidOpenTextDocumentParams):
        ls.document_changed(params.text_document.uri)
        ls.start_deep_check(_path(params.text_document.uri))

    @server.feature(types.TEXT_DOCUMENT_DID_CHANGE)
    @guarded()
    def did_change(ls: AmarlcServer, params: types.DidChangeTextDocumentParams):
        ls.document_changed(params.text_document.uri)

    @server.feature(types.TEXT_DOCUMENT_DID_SAVE)
    @guarded()
    def did_save(ls: AmarlcServer, params: types.DidSaveTextDocumentParams):
        path = _path(params.text_document.uri)
        ls.project.saved(path)
        ls.index.forget(path)
        ls.refresh(path)
        ls.start_deep_check(path)

    @server.feature(types.TEXT_DOCUMENT_DID_CLOSE)
    @guarded()
    def did_close(ls: AmarlcServer, params: types.DidCloseTextDocumentParams):
        path = _path(params.text_document.uri)
        ls.project.close(path)
        ls.index.forget(path)
        if kind_of(path) == "mission":  # its diagnostics go with it; a domain's stay (missions use it)
            ls._published.pop(params.text_document.uri, None)
            ls.text_document_publish_diagnostics(types.PublishDiagnosticsParams(uri=params.text_document.uri,
                                                                                diagnostics=[]))
        else:  # the file as saved is what the missions using it read now
            ls.refresh(path)


def position_request(fn, default=None):
    """A handler of a request on a document: called with the document's path and lines, guarded."""

    @guarded(default)
    def run(ls: AmarlcServer, params):
        path = _path(params.text_document.uri)
        return fn(ls, path, ls.lines(path), params)

    run.__name__ = fn.__name__
    return run


def _requests(server: AmarlcServer) -> None:
    """The requests on a position of a document, answered by features.py."""

    @server.feature(types.TEXT_DOCUMENT_COMPLETION, types.CompletionOptions(trigger_characters=[" ", ":"]))
    @position_request
    def completion(ls, path, lines, params: types.CompletionParams):
        return features.completion(ls.project, ls.index, path, lines, params.position)

    @server.feature(types.TEXT_DOCUMENT_HOVER)
    @position_request
    def hover(ls, path, lines, params: types.HoverParams):
        return features.hover(ls.project, ls.index, path, lines, params.position, ls.verified.get(path, {}),
                              ls.roots)

    @server.feature(types.TEXT_DOCUMENT_DEFINITION)
    @position_request
    def definition(ls, path, lines, params: types.DefinitionParams):
        return features.definition(ls.project, ls.index, path, lines, params.position, ls.encoding)

    @server.feature(types.TEXT_DOCUMENT_REFERENCES)
    @position_request
    def references(ls, path, lines, params: types.ReferenceParams):
        return features.references(ls.project, ls.index, path, lines, params.position,
                                   params.context.include_declaration, ls.roots, ls.encoding)

    @server.feature(types.TEXT_DOCUMENT_PREPARE_RENAME)
    @position_request
    def prepare_rename(ls, path, lines, params: types.PrepareRenameParams):
        return features.prepare_rename(ls.index, path, lines, params.position)

    @server.feature(types.TEXT_DOCUMENT_RENAME)
    @position_request
    def rename(ls, path, lines, params: types.RenameParams):
        return features.rename(ls.project, ls.index, path, lines, params.position, params.new_name, ls.roots,
                               ls.encoding)

    @server.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    @position_request
    def document_symbols(ls, path, lines, params: types.DocumentSymbolParams):
        return features.document_symbols(ls.project, ls.index, path, lines)

    @server.feature(types.TEXT_DOCUMENT_CODE_ACTION,
                    types.CodeActionOptions(code_action_kinds=[types.CodeActionKind.QuickFix]))
    @position_request
    def code_action(ls, path, lines, params: types.CodeActionParams):
        return features.code_actions(ls.project, path, lines, params.context.diagnostics, ls.encoding)

    @server.feature(types.TEXT_DOCUMENT_SEMANTIC_TOKENS_FULL,
                    types.SemanticTokensLegend(token_types=features.TOKEN_TYPES, token_modifiers=[]))
    @position_request
    def semantic_tokens(ls, path, lines, params: types.SemanticTokensParams):
        return features.semantic_tokens(ls.project, ls.index, path, lines)

    @server.feature(types.TEXT_DOCUMENT_FORMATTING)
    @position_request
    def formatting(ls, path, lines, params: types.DocumentFormattingParams):
        return features.formatting(path, lines)

    @server.feature(types.TEXT_DOCUMENT_INLAY_HINT)
    @position_request
    def inlay_hint(ls, path, lines, params: types.InlayHintParams):
        return features.inlay_hints(ls.project, path, lines, ls.verified.get(path, {}))


def _commands(server: AmarlcServer) -> None:
    """amarlc.verify: `amarlc check` of a mission in the background worker."""

    @server.command(VERIFY)
    async def verify(ls: AmarlcServer, *args):
        """Arguments: the mission's URI (or a {"uri": ...} object)."""
        uri = args[0]["uri"] if args and isinstance(args[0], dict) else (args[0] if args else None)
        if not isinstance(uri, str) or kind_of(_path(uri)) != "mission":
            ls.window_show_message(types.ShowMessageParams(type=types.MessageType.Error,
                                                           message="amarlc.verify needs the URI of a mission (*.req)"))
            return {"status": "failed", "message": "not a mission"}
        try:
            return await ls.verify(_path(uri))
        except asyncio.CancelledError:
            raise
        except Exception:  # noqa: BLE001 - reported, never fatal
            ls.report_failure("verification")
            return {"status": "failed", "message": "internal error"}


def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    server = build()
    try:
        asyncio.run(_serve_pipe(server))
    except _NotAPipe:  # stdin is a file: pygls' own reader (a thread per read)
        server.start_io()
    except BrokenPipeError:
        log.error("amarlc lsp: the connection to the client is lost")
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        server.shutdown()


class _NotAPipe(Exception):
    pass


async def _serve_pipe(server: AmarlcServer) -> None:
    """Serve on stdin/stdout with stdin read by the event loop, not by pygls' reader thread: messages that
    arrived together are handled together (a burst of changes is read once), with no thread hop per line."""
    try:
        from pygls.io_ import StdoutWriter, run_async
    except ImportError as exc:  # another pygls layout
        raise _NotAPipe from exc
    mode = os.fstat(sys.stdin.fileno()).st_mode
    if not (stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)):  # a file, a terminal, /dev/null
        raise _NotAPipe
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader(limit=2 ** 20)
    try:
        await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin.buffer)
    except (ValueError, OSError) as exc:
        raise _NotAPipe from exc
    server._stop_event = threading.Event()
    server.protocol.set_writer(StdoutWriter(sys.stdout.buffer))
    await run_async(stop_event=server._stop_event, reader=reader, protocol=server.protocol, logger=log,
                    error_handler=server.report_server_error)


__all__ = ["AmarlcServer", "build", "main", "VERIFY"]
