"""examples/notebooks/search-rescue.ipynb: stored without outputs (and as make.py writes it), and run whole in
a Jupyter kernel (nbclient), every cell without an error; its asserts check the story (the masks keep the risk
bound, the free learners do not)."""

from __future__ import annotations

import json
import time

import pytest
from helpers import EXAMPLES

NOTEBOOKS = EXAMPLES / "notebooks"
NOTEBOOK = NOTEBOOKS / "search-rescue.ipynb"


def test_the_stored_notebook_has_no_outputs():
    nb = json.loads(NOTEBOOK.read_text(encoding="utf-8"))
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code
    for cell in code:
        assert cell["outputs"] == [] and cell["execution_count"] is None, cell["source"]
    assert all(not c.get("attachments") for c in nb["cells"])


def test_the_stored_notebook_is_what_make_writes():
    nbformat = pytest.importorskip("nbformat")
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_notebook", NOTEBOOKS / "make.py")
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    assert nbformat.writes(make.notebook()).rstrip("\n") == NOTEBOOK.read_text(encoding="utf-8").rstrip("\n")


@pytest.mark.slow
def test_the_notebook_runs():
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    start = time.monotonic()
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    seconds = time.monotonic() - start
    print(f"the notebook ran in {seconds:.1f} s")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    html = [o["data"]["text/html"] for o in outputs if o.output_type == "execute_result" and "text/html" in o["data"]]
    assert sum("<svg" in h for h in html) >= 2  # the front and the routes, inline
    assert sum("data:image/png" in h for h in html) >= 2  # learning curves
    printed = "".join(o.get("text", "") for o in outputs if o.output_type == "stream" and o.name == "stdout")
    assert "story.req:4:25: error[E0501]" in printed  # the misspelt mission's located error
    assert "episodes over the risk bound: masked 0 %" in printed
