"""Code-generation hints for the lane kernel's SIMD step (numba intrinsics, no arithmetic).

``simd_frame()`` at the top of a jitted function asks LLVM, for that function only, to

* align its stack frame to 64 bytes in the prologue (``alignstack(64)``).  The SIMD step
  keeps about 90 per-lane values live and spills some of them; its spill slots assume an
  aligned frame, but numba's callers pass whatever alignment the thread's stack had, which
  address-space randomisation varies per process.  With a 32-byte vector spilled across a
  cache line the step ran 20 % slower in about half of the processes (34-43 M lane-steps/s
  from run to run on the same code); with the aligned frame every run measured the fast case.
* prefer the widest vectors the host offers (``"prefer-vector-width"="512"``).  LLVM's tuning
  for several AVX-512 CPUs prefers 256-bit vectors by default; on a host without 512-bit
  vectors the attribute changes nothing (LLVM never uses an instruction set the host lacks,
  numba still targets the host CPU).  Strict IEEE arithmetic is the same at any width, so the
  lanes stay bit-identical to the scalar kernel.

Measurements: docs/explanation/scale.md (2026-12-15).
"""

from numba import types
from numba.core.extending import intrinsic

FRAME_ALIGNMENT = 64
VECTOR_BITS = 512           # a preference: LLVM caps it at what the host has


@intrinsic
def simd_frame(typingctx):
    """Mark the calling function: 64-byte aligned frame, widest vectors (see module)."""
    def codegen(context, builder, signature, args):
        attrs = builder.function.attributes
        # llvmlite prints a function's attribute list only when its set is non-empty; numba
        # functions never unwind (errors are return codes), so nounwind is true anyway.
        attrs.add('nounwind')
        attrs.alignstack = FRAME_ALIGNMENT
        # String attributes, which llvmlite's set does not list: added to the set directly.
        set.add(attrs, f'"prefer-vector-width"="{VECTOR_BITS}"')
        set.add(attrs, f'"min-legal-vector-width"="{VECTOR_BITS}"')
        return context.get_dummy_value()
    return types.none(), codegen
