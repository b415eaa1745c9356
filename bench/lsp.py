"""Latency of the language server over stdio: a 500-line mission over a 200-location domain, 200 realistic edits.

Prints the time from each `didChange` to the `publishDiagnostics` of that version (p50, p95), the latency of
completion requests, of edits to the domain itself, and, as the baseline in the same run, what reading the
whole mission once takes (`read_mission`, what the server would do on every edit without its incremental
reader). Goals on this machine: p95 under 100 ms for diagnostics and under 50 ms for completion.

    python bench/lsp.py [--edits 200]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

from lsprotocol import types
from pygls.lsp.client import LanguageClient

SENTENCES = [
    "{a} shall eventually be at {l}.",
    "{a} shall never be in an irradiated zone with probability at least 0.9.",
    "Whenever {a} is at {l}, eventually {b} is at {m} within 20 steps with probability at least 0.8.",
    "The expected battery until {a} is at {l} shall be at most 50.",
    "No robot shall ever be damaged with probability at least 0.95.",
    "After {a} is at {l}, it is always the case that {b} is in zone safe.",
    "What is the maximum probability that {a} is at {l} holds within 30 steps?",
    "The probability that {a} has visited {l} shall be at least 0.5.",
    "Between {a} is at {l} and {a} is at {m}, it is never the case that {b} is at {k}.",
    "The expected time until the mission is complete shall be at most 400.",
]


def domain_text(n: int = 200) -> str:
    rnd = random.Random(0)
    locs = [f"l{i}" for i in range(n)]
    out = ['domain "Big patrol"', "", "# 200 locations in a ring with chords"]
    out += ["locations " + " ".join(locs[i:i + 20]) for i in range(0, n, 20)]
    out += ["kind patrol point: " + " ".join(locs[::5]), "zone irradiated: " + " ".join(locs[3::17]),
            "zone safe: " + " ".join(locs[1::13]), "cost battery", "cost time", "", "agent type robot",
            "agent type heavy: battery * 2, avoids l0 l1", "agent r0: robot at l2", "agent r1: robot at l3",
            "agent h0: heavy at l4", "agents must move", ""]
    for i in range(n):
        risk = f", risk 0.0{rnd.randint(1, 9)}" if i % 7 == 0 else ""
        out.append(f"route l{i} <-> l{(i + 1) % n}: battery {rnd.randint(1, 9)}, time {rnd.randint(1, 5)}{risk}")
    for i in range(0, n, 3):
        j = (i * 7 + 11) % n
        if abs(i - j) > 1:
            out.append(f"route c{i}: l{i} -> l{j}: battery {rnd.randint(1, 9)}")
    out.append("flags at " + " ".join(locs[10::40]))
    return "\n".join(out) + "\n"


def mission_text(lines: int = 500) -> str:
    rnd = random.Random(1)
    out = ["# A big generated mission for bench/lsp.py", 'mission "Big patrol" uses "big.domain"', "",
           "G1: Every patrol point shall be visited at least once.",
           "G2: No location shall be visited more than 3 times.", ""]
    i = 0
    while len(out) < lines:
        i += 1
        s = rnd.choice(SENTENCES).format(a=rnd.choice(["r0", "r1", "h0"]), b=rnd.choice(["r0", "r1"]),
                                         l=f"l{rnd.randrange(200)}", m=f"l{rnd.randrange(200)}",
                                         k=f"l{rnd.randrange(200)}")
        out.append(f"R{i}: {s}")
        if i % 10 == 0:
            out.append("")
    return "\n".join(out) + "\n"


class Document:
    """The client's copy of a document, edited as an editor would: by ranges."""

    def __init__(self, text: str):
        self.lines = text.split("\n")

    def edit(self, line: int, start: int, end: int, new: str) -> types.TextDocumentContentChangePartial:
        old = self.lines[line]
        replaced = old[:start] + new + old[end:]
        self.lines[line:line + 1] = replaced.split("\n")
        return types.TextDocumentContentChangePartial(
            range=types.Range(start=types.Position(line=line, character=start),
                              end=types.Position(line=line, character=end)), text=new)


def realistic_edits(doc: Document, count: int, rnd: random.Random):
    """Typing a word into a requirement letter by letter, deleting it again, retyping a location, breaking a
    line and joining it back, and starting a new requirement in the middle: (line, start, end, text) each."""
    plans = []
    while len(plans) < count:
        line = rnd.randrange(6, len(doc.lines) - 2)
        text = doc.lines[line]
        if not text.startswith("R"):
            continue
        kind = rnd.choice(["word", "location", "newline", "requirement"])
        if kind == "word":
            at = text.index(":") + 2
            for k, ch in enumerate("eventually "):
                plans.append((line, at + k, at + k, ch))
            for k in range(len("eventually "), 0, -1):
                plans.append((line, at + k - 1, at + k, ""))
        elif kind == "location":
            at = text.find(" l")
            if at < 0:
                continue
            end = at + 2
            while end < len(text) and text[end].isdigit():
                end += 1
            plans.append((line, at + 1, end, ""))
            for k, ch in enumerate("l77"):
                plans.append((line, at + 1 + k, at + 1 + k, ch))
        elif kind == "newline":
            plans.append((line, len(text), len(text), "\n"))
            plans.append(("join", line))
        else:
            new = "R999: r0 shall eventually be at l5."
            plans.append((line, len(text), len(text), "\n"))
            for k, ch in enumerate(new):
                plans.append((line + 1, k, k, ch))
            plans.append(("drop", line + 1))
    return plans[:count]


def percentile(values: list[float], p: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(round(p / 100 * (len(values) - 1))))]


async def run(edits: int) -> None:
    folder = Path(tempfile.mkdtemp(prefix="amarlc-bench-lsp-"))
    (folder / "big.domain").write_text(domain_text())
    mission = folder / "mission.req"
    mission.write_text(mission_text())
    uri = mission.as_uri()
    domain_uri = (folder / "big.domain").as_uri()

    published: dict[tuple[str, int | None], float] = {}
    waiting: dict[tuple[str, int], asyncio.Future] = {}
    client = LanguageClient("bench", "1")

    @client.feature(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    def diagnostics(params: types.PublishDiagnosticsParams):
        key = (params.uri, params.version)
        published[key] = time.perf_counter()
        future = waiting.pop(key, None)
        if future is not None and not future.done():
            future.set_result(len(params.diagnostics))

    await client.start_io(sys.executable, "-m", "amarlc.lsp")
    await client.initialize_async(types.InitializeParams(capabilities=types.ClientCapabilities(),
                                                         root_uri=folder.as_uri(),
                                                         initialization_options={"deepCheck": False}))
    client.initialized(types.InitializedParams())

    async def change(doc_uri: str, version: int, change: types.TextDocumentContentChangePartial) -> float:
        future = asyncio.get_running_loop().create_future()
        waiting[(doc_uri, version)] = future
        start = time.perf_counter()
        client.text_document_did_change(types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=doc_uri, version=version),
            content_changes=[change]))
        await asyncio.wait_for(future, 60)
        return (published[(doc_uri, version)] - start) * 1000

    text = mission.read_text()
    start = time.perf_counter()
    future = asyncio.get_running_loop().create_future()
    waiting[(uri, 0)] = future
    client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
        uri=uri, language_id="amarl-mission", version=0, text=text)))
    await asyncio.wait_for(future, 120)
    opened = (time.perf_counter() - start) * 1000

    doc = Document(text)
    rnd = random.Random(5)
    latencies, completions = [], []
    version = 0
    for plan in realistic_edits(Document(text), edits, rnd):
        version += 1
        if plan[0] == "join":
            line = plan[1]
            c = types.TextDocumentContentChangePartial(
                range=types.Range(start=types.Position(line=line, character=len(doc.lines[line])),
                                  end=types.Position(line=line + 1, character=0)), text="")
            doc.lines[line:line + 2] = [doc.lines[line] + doc.lines[line + 1]]
        elif plan[0] == "drop":
            line = plan[1]
            c = types.TextDocumentContentChangePartial(
                range=types.Range(start=types.Position(line=line - 1, character=len(doc.lines[line - 1])),
                                  end=types.Position(line=line, character=len(doc.lines[line]))), text="")
            del doc.lines[line]
        else:
            c = doc.edit(*plan)
        latencies.append(await change(uri, version, c))
        if version % 4 == 0:
            line = rnd.randrange(6, len(doc.lines) - 1)
            column = len(doc.lines[line]) // 2
            t = time.perf_counter()
            await client.text_document_completion_async(types.CompletionParams(
                text_document=types.TextDocumentIdentifier(uri=uri),
                position=types.Position(line=line, character=column)))
            completions.append((time.perf_counter() - t) * 1000)

    # the domain itself, open and edited (each edit reads the 200-location domain again)
    domain_doc = Document((folder / "big.domain").read_text())
    future = asyncio.get_running_loop().create_future()
    waiting[(domain_uri, 0)] = future
    client.text_document_did_open(types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(
        uri=domain_uri, language_id="amarl-domain", version=0, text="\n".join(domain_doc.lines))))
    await asyncio.wait_for(future, 120)
    domain_latencies = []
    for k in range(20):
        line = 30 + k
        at = domain_doc.lines[line].index("battery ") + len("battery ")
        domain_latencies.append(await change(domain_uri, k + 1, domain_doc.edit(line, at, at + 1, str(k % 9 + 1))))
    await client.shutdown_async(None)
    client.exit(None)

    from amarlc.front.mission import read_mission

    full = []
    for _ in range(3):
        t = time.perf_counter()
        read_mission(mission, "\n".join(doc.lines))
        full.append((time.perf_counter() - t) * 1000)
    baseline = statistics.median(full)
    p50, p95 = percentile(latencies, 50), percentile(latencies, 95)
    print(f"mission: {len(text.splitlines())} lines, domain: 200 locations; {len(latencies)} edits over stdio")
    print(f"open (first reading, domain included): {opened:.0f} ms")
    print(f"didChange -> publishDiagnostics: p50 {p50:.1f} ms, p95 {p95:.1f} ms, max {max(latencies):.1f} ms "
          f"(goal: p95 < 100 ms)")
    print(f"completion: p50 {percentile(completions, 50):.1f} ms, p95 {percentile(completions, 95):.1f} ms "
          f"over {len(completions)} requests (goal: p95 < 50 ms)")
    print(f"domain edits (200 locations read again): p50 {percentile(domain_latencies, 50):.0f} ms, "
          f"p95 {percentile(domain_latencies, 95):.0f} ms")
    print(f"baseline, read_mission of the whole mission in-process: median {baseline:.0f} ms "
          f"({baseline / p50:.0f} x the p50 above)")
    print("load average during the run (1, 5, 15 min): " + ", ".join(f"{x:.1f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} cores")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--edits", type=int, default=200)
    asyncio.run(run(parser.parse_args().edits))
