"""What a notebook shows (amarlc.api's values' `_repr_html_`): tables as HTML, pictures inline (SVG as it is,
PNG as a data URL), and the rows behind each table, so that `to_pandas()` is the table the notebook shows.

Plain strings only: no IPython, no pandas here. The pictures are report/pictures.py's, drawn when shown.
"""

from __future__ import annotations

import base64
import html
from typing import Iterable, Mapping, Sequence

from amarlc.diagnostics import render_all
from amarlc.front.mission import Mission
from amarlc.report.documents import explanation_document
from amarlc.report.terminal import format_value, verdict_rule
from amarlc.synthesis import Synthesised
from amarlc.synthesis.front import Front
from amarlc.synthesis.model_front import ModelFront
from amarlc.synthesis.policy import ReadablePolicy

Row = Mapping[str, object]


def table(rows: Sequence[Row], caption: str | None = None, columns: Sequence[str] | None = None) -> str:
    """Rows (column -> value) as an HTML table; values as the terminal prints them."""
    names = list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))
    head = "".join(f"<th style='text-align:left'>{html.escape(n)}</th>" for n in names)
    body = "".join("<tr>" + "".join(f"<td style='text-align:left'>{_cell(r.get(n))}</td>" for n in names) + "</tr>"
                   for r in rows)
    cap = f"<caption style='text-align:left'><b>{html.escape(caption)}</b></caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _cell(value: object) -> str:
    if isinstance(value, float) or value is None or isinstance(value, bool):
        return html.escape(format_value(value))
    return html.escape(str(value))


def paragraph(text: str) -> str:
    return f"<p>{html.escape(text)}</p>"


def preformatted(text: str) -> str:
    return f"<pre>{html.escape(text)}</pre>"


def svg(data: bytes) -> str:
    """An SVG document inline (its XML prologue dropped)."""
    text = data.decode("utf-8")
    start = text.find("<svg")
    return f"<div>{text[start:] if start >= 0 else text}</div>"


def png(data: bytes, alt: str) -> str:
    return (f"<div><img alt='{html.escape(alt, quote=True)}' "
            f"src='data:image/png;base64,{base64.b64encode(data).decode('ascii')}'/></div>")


def join(parts: Iterable[str]) -> str:
    return "<div>" + "".join(parts) + "</div>"


# --- the compiler's values ---------------------------------------------------------------------------------------


def verdict(r) -> str:
    """A requirement result's verdict as the terminal table says it."""
    if r.error:
        return "ERROR"
    if not r.requirement.checked:
        return "later"
    if r.satisfied is None:
        return "query"
    return "holds" if r.satisfied else "FAILS"


def results_rows(s: Synthesised) -> list[dict[str, object]]:
    """One row per requirement: ID, verdict, value, the sentence, Storm's formula."""
    return [{"id": r.requirement.id, "verdict": verdict(r), "value": r.value, "satisfied": r.satisfied,
             "requirement": r.requirement.text, "formula": r.requirement.formula or ""} for r in s.results]


def results_html(s: Synthesised) -> str:
    stats = s.stats
    size = (f"{stats.states:,} states, {stats.transitions:,} transitions" if stats.states is not None
            else stats.text())
    caption = f"{s.mission.name} ({s.prepared.source.label}, {stats.engine} engine; {size})"
    rows = [{k: v for k, v in r.items() if k != "satisfied"} for r in results_rows(s)]
    parts = [table(rows, caption)]
    warnings = [*s.mission.warnings, *s.checked.warnings]
    if warnings:
        parts.append(preformatted(render_all(warnings)))
    front = s.front
    if front is not None:
        parts.append(paragraph(f"selected policy: {front.selected} (deploy)" if front.deploy else
                               "do not deploy: " + "; ".join(front.diagnosis)))
    return join(parts)


def front_rows(front: Front | ModelFront) -> list[dict[str, object]]:
    """One row per vertex: its ID, its objectives' values, whether every requirement holds on its chain."""
    rows: list[dict[str, object]] = []
    if isinstance(front, Front):
        for v in front.vertices:
            rows.append({"policy": v.id, **{o.name: v.values[o.name] for o in front.objectives},
                         "selected": v.id == front.selected,
                         "requirements": "all hold" if v.safe else "fails " + ", ".join(v.failed)})
    else:
        for mv in front.vertices:
            rows.append({"policy": mv.id, **{f"objective {i}": x for i, x in enumerate(mv.values, 1)},
                         "requirements": "all hold" if mv.safe else "fails " + ", ".join(mv.failed)})
    return rows


def front_html(front: Front | ModelFront, picture: bytes | None) -> str:
    if isinstance(front, Front):
        caption = ("Pareto front: " + ", ".join(f"{o.direction} {o.name}" for o in front.objectives)
                   + f" ({len(front.vertices)} vertices)")
        tail = (f"selected: {front.selected}" if front.deploy else "do not deploy: " + "; ".join(front.diagnosis))
    else:
        caption = f"Pareto front of {front.requirement}: " + "; ".join(
            f"{i}. {o.formula}" for i, o in enumerate(front.objectives, 1))
        tail = front.no_policy or ""
    parts = [svg(picture)] if picture is not None else []
    parts += [table(front_rows(front), caption), paragraph(tail) if tail else ""]
    return join(parts)


def policy_rows(policy: ReadablePolicy) -> list[dict[str, object]]:
    """One row per agent: the locations it enters in order, its moves along the most likely run."""
    return [{"agent": agent, "route": " → ".join(policy.partition.get(agent, [])),
             "moves": len(policy.moves.get(agent, [])),
             "risk": sum(step.risk for step in policy.moves.get(agent, []))}
            for agent in dict.fromkeys([*policy.partition, *policy.moves])]


def policy_html(vid: str, policy: ReadablePolicy, picture: bytes | None) -> str:
    caption = f"policy {vid}, per agent (the most likely run)"
    parts = [table(policy_rows(policy), caption)]
    if picture is not None:
        parts.append(svg(picture))
    return join(parts)


def explanation_rows(mission: Mission) -> list[dict[str, object]]:
    """One row per requirement: its reading (pattern, scope), Storm's formula, when it holds, the read-back."""
    doc = explanation_document(mission)["requirements"]
    by_id = {r.id: r for r in mission.requirements}
    return [{"id": d["id"], "text": d["text"], "pattern": (d.get("pattern") or d["kind"]).replace("_", " "),
             "scope": (d.get("scope") or "").replace("_", " "), "formula": d["formula"] or "",
             "verdict": verdict_rule(by_id[d["id"]]), "reads": d["readback"]} for d in doc]


def explanation_html(mission: Mission) -> str:
    return table(explanation_rows(mission), f"{mission.name}: how each requirement was read")
