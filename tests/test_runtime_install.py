"""The masks runtime installs alone (`pip install ./runtime`, the `amarlc-masks` distribution) with numpy
as its only dependency, and a learner can load a mask table and run a monitor with it: no Storm, numba,
matplotlib, Lark, Jinja or networkx installed or imported."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap

import pytest
from helpers import EXAMPLES, ROOT

HEAVY = ("stormpy", "numba", "matplotlib", "lark", "jinja2", "networkx", "typer")

SCRIPT = textwrap.dedent("""
    import sys
    from amarlc.masks import load
    table = load(sys.argv[1])
    monitor = table.monitor("strict")
    agent = table.agents[0]
    mask = monitor.mask(agent)
    allowed = [a for a, ok in zip(table.actions[agent], mask) if ok]
    assert allowed, "the first agent may do nothing at the start"
    monitor.step(agent, allowed[0])
    from amarlc.masks import explore_ground, ground_test  # the ground checks load without PettingZoo
    heavy = sorted(m for m in sys.modules if m.split(".")[0] in {heavy})
    print("allowed", allowed[0], "heavy", heavy)
""")


@pytest.mark.slow
def test_the_runtime_installs_alone_with_numpy_only(tmp_path):
    # build from a copy of runtime/ and amarlc/masks/, so the repository gets no build/ folder
    shutil.copytree(ROOT / "runtime", tmp_path / "src" / "runtime",
                    ignore=shutil.ignore_patterns("build", "*.egg-info"))
    shutil.copytree(ROOT / "amarlc" / "masks", tmp_path / "src" / "amarlc" / "masks",
                    ignore=shutil.ignore_patterns("__pycache__"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", str(tmp_path / "src" / "runtime")], check=True)
    listed = subprocess.run([str(python), "-m", "pip", "list", "--format=freeze"], capture_output=True, text=True,
                            check=True).stdout.lower()
    installed = {line.split("==")[0] for line in listed.splitlines()}
    assert "amarlc-masks" in installed and "numpy" in installed
    assert not installed & {h.replace("_", "-") for h in HEAVY} and "amarlc" not in installed
    script = tmp_path / "learner.py"
    script.write_text(SCRIPT.replace("{heavy}", repr(set(HEAVY))))
    out = subprocess.run([str(python), str(script), str(EXAMPLES / "map-a" / "masks.json")], capture_output=True,
                         text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("heavy []"), out.stdout
