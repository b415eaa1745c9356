"""A client of amarlc.api as a user writes one: a type checker must find nothing wrong here or in amarlc/api.py
(tests/test_api.py runs mypy on both). Never run: it is only type-checked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import amarlc.api as amarlc


def story(folder: Path) -> float:
    seen: list[object] = []
    mission: amarlc.Mission = amarlc.read(folder / "mission.req")
    again: amarlc.Mission = amarlc.read(text=Path(mission.file).read_text(), domain=mission.domain)
    explanation: amarlc.Explanation = amarlc.explain(again)
    document: dict[str, object] = explanation.document()
    results: amarlc.Results = amarlc.check(mission, engine="sparse", max_states=100_000, storm_check=False)
    holds: bool = results.holds
    front: amarlc.Front | None = results.front
    if front is not None:
        values: dict[str, dict[str, float]] = front.values()
        picture: bytes | None = front.svg()
        seen += [values, picture]
    policy: amarlc.Policy | None = results.policy
    if policy is not None:
        routes: dict[str, list[str]] = policy.routes
        seen.append(routes)
    table: amarlc.MaskTable = results.masks()
    written: Path = results.write(folder / "out")
    run: amarlc.Run = amarlc.train(mission, masks=table, episodes=10, seeds=1, settings={"alpha": 0.1})
    risk: np.ndarray = run.curve("risk")
    baseline: amarlc.Run = amarlc.train(mission, mode="none", episodes=10, seeds=1, progress=False)
    evaluation: amarlc.Evaluation = amarlc.evaluate(run, episodes=10)
    comparison: amarlc.Comparison = amarlc.compare(evaluation, baseline)
    html: str = comparison._repr_html_()
    try:
        amarlc.read(text="mission")
    except amarlc.AmarlcError as exc:
        errors: list[amarlc.Diagnostic] = exc.diagnostics
        text: str = exc.rendered()
        seen += [errors, text]
    seen += [document, holds, written, html]
    return float(risk.mean()) + float(evaluation.metrics.mean())
