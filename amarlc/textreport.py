"""Plain-text tables of results, for the terminal."""

from __future__ import annotations

import math
import textwrap


def format_value(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "infinity"
        if value == int(value) and abs(value) < 1e12:
            return str(int(value))
        return f"{value:.6g}"
    return str(value)


def results_table(compiled) -> str:
    m = compiled.mission
    s = compiled.stats
    lines = [
        f"{m.name}  ({compiled.encoded.encoding} encoding, {s.engine} engine)",
        f"model: {s.states:,} states, {s.transitions:,} transitions, {s.choices:,} choices; built in "
        f"{s.build_seconds:.2f} s",
        "",
    ]
    rows = [("ID", "verdict", "value", "requirement / formula")]
    for r in compiled.results:
        if r.error:
            verdict = "ERROR"
        elif r.satisfied is None:
            verdict = "query"
        else:
            verdict = "holds" if r.satisfied else "FAILS"
        rows.append((r.requirement.id, verdict, format_value(r.value), r.requirement.text))
        rows.append(("", "", "", r.requirement.formula))
        if r.error:
            rows.append(("", "", "", f"Storm: {r.error}"))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    for row in rows:
        head = "  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths))
        text_width = max(30, 100 - len(head))
        wrapped = textwrap.wrap(row[3], text_width) or [""]
        lines.append(f"{head}  {wrapped[0]}".rstrip())
        for extra in wrapped[1:]:
            lines.append(" " * (len(head) + 2) + extra)
    held = sum(1 for r in compiled.results if r.satisfied is True)
    failed = sum(1 for r in compiled.results if r.satisfied is False)
    queries = sum(1 for r in compiled.results if r.satisfied is None and not r.error)
    errors = sum(1 for r in compiled.results if r.error)
    lines.append("")
    summary = f"{held} hold, {failed} fail, {queries} queries"
    if errors:
        summary += f", {errors} could not be checked"
    lines.append(summary)
    return "\n".join(lines)
