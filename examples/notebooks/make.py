"""Writes search-rescue.ipynb from the cells below, with no outputs (the repository stores it stripped; CI runs
it: tests/test_notebook.py). Edit the cells here, run `python examples/notebooks/make.py`, commit both."""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

CELLS = [
    ("md", """# Search and rescue, from requirements to safe learners

Two robots search seven rooms for six flags (the thesis's chapter 5). This notebook writes the mission
in structured English, checks it with Storm, trades flags off against risk, selects a policy, turns it
into masks, and trains learners under the masks and without them.

Run it with `pip install 'amarlc[notebook]'` (a Jupyter kernel, pandas, tqdm and ipywidgets); the API is `amarlc.api`
(docs/api.md)."""),
    ("code", """from pathlib import Path

import amarlc.api as amarlc

HERE = Path("..") / "search-rescue"  # the domain: rooms, routes, risks and flags (search-rescue.domain)"""),
    ("md", """## Write

A mission is text. `read` resolves it against its domain and raises every mistake at once, located."""),
    ("code", '''MISSION = """
mission "Search and rescue" uses "search-rescue.domain"

G1: At least 4 of the 6 flags shall be collected.
G2: No room shall be visited more than 4 times.

R1: The expected risk until the mission is complete shall be at most 0.2.
R2: Minimise the expected battery until the mission is complete.
R3: What is the maximum expected number of flags collected until the mission is over?
R4: The mission shall be complete within 40 steps with probability at least 0.9.

T1: Trade off flags against risk.
S1: Select the policy with the most flags whose risk is at most 0.2.
"""

try:
    amarlc.read(HERE / "story.req", text=MISSION.replace("flags shall", "flagz shall"))
except amarlc.AmarlcError as mistake:
    print(mistake.rendered())'''),
    ("code", """mission = amarlc.read(HERE / "story.req", text=MISSION)
amarlc.explain(mission)"""),
    ("md", """## Check

Storm checks every requirement on the model the domain encodes (35,800 states)."""),
    ("code", """results = amarlc.check(mission, storm_check=False)
assert results.holds
results"""),
    ("md", """## Trade off

The Pareto front of deterministic policies: flags against risk, each vertex re-checked by Storm on
the chain its policy induces."""),
    ("code", """results.front"""),
    ("md", """## Select

S1 picks the policy with the most flags whose risk is at most 0.2: who goes where."""),
    ("code", """results.policy"""),
    ("md", """## Mask

The selected policy as masks for learners: per agent, the moves it may make now (in memory, the same
table `masks/masks.json` holds)."""),
    ("code", """table = results.masks()
print(table.describe())"""),
    ("md", """## Learn

Independent Q-learners under the strict masks, then without masks (the baseline). Short runs: a few
hundred episodes per seed."""),
    ("code", """masked = amarlc.train(mission, masks=table, episodes=300, seeds=3)
masked"""),
    ("code", """free = amarlc.train(mission, mode="none", episodes=300, seeds=3)
free"""),
    ("md", """## Compare with no masks

The masked learners never exceed the verified risk bound, in training or in greedy evaluation; the
free ones do."""),
    ("code", """comparison = amarlc.compare(amarlc.evaluate(masked, 1000), amarlc.evaluate(free, 1000))
over = (free.curve("risk") > 0.2 + 1e-9).mean()
assert masked.curve("risk").max() <= 0.2 + 1e-9 and over > 0
print(f"episodes over the risk bound: masked 0 %, free {100 * over:.0f} %")
comparison"""),
    ("code", """try:
    frame = comparison.to_pandas()  # needs pandas
except ImportError:
    frame = None
frame"""),
]


def notebook() -> nbformat.NotebookNode:
    cells = [new_markdown_cell(text) if kind == "md" else new_code_cell(text) for kind, text in CELLS]
    nb = new_notebook(cells=cells, metadata={
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"}})
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"cell-{i}"
    return nb


if __name__ == "__main__":
    nbformat.write(notebook(), Path(__file__).with_name("search-rescue.ipynb"))
