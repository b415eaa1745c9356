"""How amarlc's compiled loops (the runner's `marl/loop.py`, the search engine's `search/kernel.py`) are
compiled: numba's nopython pipeline with one more pass, copy propagation.

Why: the loops are written as small helpers (`inline="always"`) over plain arrays, and numba inlines
a helper by assigning each argument to a new variable; every such copy of an array counts a
reference (an atomic increment and decrement per array per call), which cost the runner's loop
half its speed (bench/runner.py). Propagating the copies after type inference, as numba's parallel
passes do, makes the helpers free: the inlined code uses the caller's arrays directly. (numba does
not inline a call with more than 30 arguments: CPython passes those as a tuple.)

The pass is numba's own (`ir_utils.copy_propagate`, then `apply_copy_propagate`), its analysis computed on bit
sets (`available_copies`: the same copies, numba's compared every copy with every block, a fifth of the runner
loop's first compile; tests/test_jit.py checks the two agree).
"""

from __future__ import annotations

import numpy as np
from numba import njit

try:  # numba's compiler internals (there since 0.50, checked on 0.68); without them: plain njit, slower, same values
    from numba.core import ir_utils
    from numba.core.analysis import compute_cfg_from_blocks
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.compiler_machinery import FunctionPass, register_pass
    from numba.core.typed_passes import NopythonTypeInference

    INTERNALS = all(hasattr(ir_utils, n) for n in ("copy_propagate", "apply_copy_propagate", "get_name_var_table",
                                                   "get_block_copies", "copy_propagate_extensions"))
except ImportError:  # pragma: no cover - a numba without these modules
    INTERNALS = False


def available_copies(blocks, typemap):
    """ir_utils.copy_propagate's `in_copies`, the copies (lhs, rhs) available on entry to each block: the same data
    flow equations and the same fixed-point iteration, on bit sets over the function's copies (numba's sets of
    pairs, compared with every block, cost the runner's loop half a minute)."""
    cfg = compute_cfg_from_blocks(blocks)
    entry = cfg.entry_point()
    gen_copies, extra_kill = ir_utils.get_block_copies(blocks, typemap)
    copies = sorted({c for s in gen_copies.values() for c in s})
    number = {c: k for k, c in enumerate(copies)}
    mentions: dict = {}  # variable -> the copies it is the lhs or the rhs of
    for k, (lhs, rhs) in enumerate(copies):
        mentions[lhs] = mentions.get(lhs, 0) | 1 << k
        mentions[rhs] = mentions.get(rhs, 0) | 1 << k

    def bits(pairs):
        out = 0
        for c in pairs:
            out |= 1 << number[c]
        return out

    def mentioning(names):
        out = 0
        for name in names:
            out |= mentions.get(name, 0)
        return out

    gen = {label: bits(gen_copies[label]) for label in blocks}
    # killed: every copy of a variable the block kills outright, and every copy (not its own) of one it assigns
    kill = {label: mentioning(extra_kill[label]) | (mentioning({l for l, _ in gen_copies[label]}) & ~gen[label])
            for label in blocks}
    into = {label: (1 << len(copies)) - 1 for label in blocks}
    into[entry] = 0
    out = {label: gen[label] | (into[label] & ~kill[label]) for label in blocks}
    out[entry] = gen[entry]
    preds = {label: [p for p, _ in cfg.predecessors(label)] for label in blocks}
    changed = True
    while changed:
        changed = False
        for label in blocks:
            if label == entry:
                continue
            x = out[preds[label][0]]
            for p in preds[label]:
                x &= out[p]
            into[label] = x
            o = gen[label] | (x & ~kill[label])
            if o != out[label]:
                out[label], changed = o, True
    size = (len(copies) + 7) // 8
    return {label: {copies[k] for k in np.flatnonzero(np.unpackbits(
        np.frombuffer(x.to_bytes(size, "little"), np.uint8), bitorder="little"))} for label, x in into.items()}


def propagate_copies(blocks, typemap, calltypes):
    """Replace every use of a copy (`b = a` of the same type) by its source: numba's copy propagation
    (`ir_utils.copy_propagate`, then `apply_copy_propagate`), its analysis by `available_copies`; numba's own
    where the IR holds statements with their own copy rules (parfors, which these loops never make)."""
    own = tuple(ir_utils.copy_propagate_extensions)
    if any(isinstance(stmt, own) for block in blocks.values() for stmt in block.body):
        copies, _ = ir_utils.copy_propagate(blocks, typemap)
    else:
        copies = available_copies(blocks, typemap)
    ir_utils.apply_copy_propagate(blocks, copies, ir_utils.get_name_var_table(blocks), typemap, calltypes)


LoopCompiler = None
if INTERNALS:

    @register_pass(mutates_CFG=False, analysis_only=False)
    class PropagateCopies(FunctionPass):
        """Replace every use of a copy (`b = a` of the same type) by its source."""

        _name = "amarlc_propagate_copies"

        def __init__(self):
            FunctionPass.__init__(self)

        def run_pass(self, state):
            propagate_copies(state.func_ir.blocks, state.typemap, state.calltypes)
            return True

    class LoopCompiler(CompilerBase):  # noqa: F811 - defined where numba has the internals
        """numba's nopython pipeline, with `PropagateCopies` right after type inference."""

        def define_pipelines(self):
            pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.add_pass_after(PropagateCopies, NopythonTypeInference)
            pm.finalize()
            return [pm]


def loop_jit(fn):
    """njit(cache=True, nogil=True) with LoopCompiler: for a loop that inlines its helpers (plain njit where numba
    lacks the internals the pass uses: the same values, about half the speed). Without Python's lock, so that
    threads run loops side by side (`experiments.run`'s batches of seeds)."""
    if LoopCompiler is None:  # pragma: no cover
        return njit(cache=True, nogil=True)(fn)
    return njit(cache=True, nogil=True, pipeline_class=LoopCompiler)(fn)
