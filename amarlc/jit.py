"""How amarlc's compiled loops (the runner's `marl/loop.py`, the search engine's `search/kernel.py`) are
compiled: numba's nopython pipeline with one more pass, copy propagation.

Why: the loops are written as small helpers (`inline="always"`) over plain arrays, and numba inlines
a helper by assigning each argument to a new variable; every such copy of an array counts a
reference (an atomic increment and decrement per array per call), which cost the runner's loop
half its speed (bench/runner.py). Propagating the copies after type inference, as numba's parallel
passes do, makes the helpers free: the inlined code uses the caller's arrays directly. (numba does
not inline a call with more than 30 arguments: CPython passes those as a tuple.)
"""

from __future__ import annotations

from numba import njit

try:  # numba's compiler internals (there since 0.50, checked on 0.68); without them: plain njit, slower, same values
    from numba.core import ir_utils
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.compiler_machinery import FunctionPass, register_pass
    from numba.core.typed_passes import NopythonTypeInference

    INTERNALS = all(hasattr(ir_utils, n) for n in ("copy_propagate", "apply_copy_propagate", "get_name_var_table"))
except ImportError:  # pragma: no cover - a numba without these modules
    INTERNALS = False

LoopCompiler = None
if INTERNALS:

    @register_pass(mutates_CFG=False, analysis_only=False)
    class PropagateCopies(FunctionPass):
        """Replace every use of a copy (`b = a` of the same type) by its source."""

        _name = "amarlc_propagate_copies"

        def __init__(self):
            FunctionPass.__init__(self)

        def run_pass(self, state):
            blocks = state.func_ir.blocks
            copies, _ = ir_utils.copy_propagate(blocks, state.typemap)
            ir_utils.apply_copy_propagate(blocks, copies, ir_utils.get_name_var_table(blocks), state.typemap,
                                          state.calltypes)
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
