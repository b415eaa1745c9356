"""The pictures `compile` draws in a forked process (report/painter.py) are the pictures drawn in line, byte for
byte; a job the process cannot take is drawn in the parent, which raises what drawing raises."""

from __future__ import annotations

import threading

import pytest

from amarlc.pipeline import CompileOptions, compile_to, output_files, prepare, verify
from amarlc.report.painter import Inline, Painter


def test_jobs_are_answered_by_the_process_in_any_order_of_asking():
    painter = Painter((("first", sorted, ([3, 1, 2],)),))
    try:
        painter.submit("power", pow, 2, 10)
        painter.submit("power", pow, 3, 3)  # the same key: the same job, not asked again
        assert painter.result("power") == 1024
        assert painter.result("first") == [1, 2, 3]
        assert painter._answers.keys() == {"first", "power"}  # both came from the process
    finally:
        painter.close()


def test_a_job_the_process_cannot_take_is_drawn_here():
    painter = Painter()
    try:
        painter.submit("lock", len, [threading.Lock()])  # does not pickle
        painter.submit("fails", int, "not a number")
        assert painter.result("lock") == 1
        with pytest.raises(ValueError, match="not a number"):  # the parent's own error, as drawing in line gives
            painter.result("fails")
        painter._process.kill()
        painter._process.join()
        painter.submit("after", abs, -4)  # the process is gone: drawn here
        assert painter.result("after") == 4
    finally:
        painter.close()


def _mission(tmp_path):
    from test_pictures import TAKEOVER

    (tmp_path / "d.domain").write_text(TAKEOVER)
    (tmp_path / "m.req").write_text('mission "takeover" uses "d.domain"\n'
                                    "G1: At least 1 of the 1 flags shall be collected.\n"
                                    "T1: Trade off flags against battery.\n")
    return tmp_path / "m.req"


def test_compile_draws_the_pictures_drawing_in_line_gives(tmp_path):
    mission = _mission(tmp_path)
    compile_to(mission, tmp_path / "out", CompileOptions())
    synthesised = verify(prepare(mission, CompileOptions()))
    inline = output_files(synthesised, Inline())
    pictures = sorted(name for name in inline if name.endswith((".png", ".svg")))
    assert pictures == ["graph.png", "graph.svg", "pareto.png", "pareto.svg", "routes.png", "routes.svg"]
    painter = Painter()
    try:
        drawn = output_files(synthesised, painter)
        # every picture came from the process: the front went without Storm's schedulers, which do not pickle
        assert {key: ok for key, (ok, _) in painter._answers.items()} == {"prepared": True, "source": True,
                                                                          "front 0": True}
    finally:
        painter.close()
    assert drawn.keys() == inline.keys()
    for name in pictures + ["model.prism", "model.jani", "graph.json", "properties.props"]:
        assert drawn[name] == inline[name], name
        written = (tmp_path / "out" / name).read_bytes()
        assert written == (inline[name] if isinstance(inline[name], bytes) else inline[name].encode()), name


def test_a_process_that_gives_no_answer_does_not_hold_the_command_up(monkeypatch):
    """A stuck process (here: a job that sleeps far longer than the wait) is given up on, and the job done here."""
    import time

    from amarlc.report import painter as module

    monkeypatch.setattr(module, "ANSWER_SECONDS", 0.5)
    painter = Painter()
    try:
        painter.submit("stuck", time.sleep, 600)
        painter.submit("after", abs, -4)
        began = time.monotonic()
        assert painter.result("after") == 4  # behind the stuck job: drawn here once the wait is over
        assert time.monotonic() - began < 30 and not painter._process.is_alive()
    finally:
        painter.close()
