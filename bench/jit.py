"""The runner's loop compiled cold (an empty numba cache in a temporary folder, as on a clean clone): the CPU
seconds of the whole compile and of numba's slowest passes, and of the copy propagation's analysis, numba's own
(`ir_utils.copy_propagate`) against amarlc's on bit sets (`amarlc.jit.available_copies`), which must agree.

    python bench/jit.py            # one episode of map A with strict masks: about 2.5 minutes of CPU
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = r"""
import sys, time, tempfile, collections
from pathlib import Path
from numba.core import ir_utils
from amarlc import jit
T = collections.defaultdict(float)
theirs_too = jit.propagate_copies
def both(blocks, typemap, calltypes):
    c0 = time.process_time()
    theirs, _ = ir_utils.copy_propagate(blocks, typemap)
    c1 = time.process_time()
    mine = jit.available_copies(blocks, typemap)
    T["numba's analysis"] += c1 - c0
    T["the bit sets'"] += time.process_time() - c1
    assert mine == theirs, "the two analyses differ"
    theirs_too(blocks, typemap, calltypes)
jit.propagate_copies = both
from amarlc.experiments import run
from amarlc.marl.config import TrainConfig
from amarlc.marl import loop
ex = Path(sys.argv[1]) / "examples" / "map-a"
setup = run.set_up(ex / "mission.req", ex / "masks.json", "strict")
folder = Path(tempfile.mkdtemp()) / "run"
run.start(folder, setup, "iql", TrainConfig(episodes=1), [0], False)
c0, w0 = time.process_time(), time.perf_counter()
run.train(folder, [0])
print(f"compile and one episode: {time.process_time() - c0:.1f} s CPU, {time.perf_counter() - w0:.1f} s wall")
for name, seconds in T.items():
    print(f"  copy propagation, {name}: {seconds:.1f} s CPU")
(cres,) = loop.run_episodes.overloads.values()
passes = [(k, v.run) for p in cres.metadata["pipeline_times"].values() for k, v in p.items()]
total = sum(s for _, s in passes)
print("  numba's slowest passes (the copy propagation's includes numba's analysis, run here to compare):")
for k, s in sorted(passes, key=lambda kv: -kv[1])[:8]:
    print(f"    {k}: {100 * s / total:.0f} %")
"""


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        subprocess.run([sys.executable, "-c", _CHILD, str(ROOT)], env=env, check=True)


if __name__ == "__main__":
    main()
