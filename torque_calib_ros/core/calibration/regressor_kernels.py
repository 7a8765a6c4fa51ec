"""
The links' regressor along gravity as a compiled loop: link_inertia._links_along, the same bits.

The joint fit of the links (core.calibration.bilinear) passes over the (M, n, 6, 4 B)
regressor several times; held whole it is 0.9 GB at 100 000 samples of the 6-joint arm,
and numpy forms it with one 3 x 3 by 3 x 4 B BLAS product per sample and sensor. This
loop forms any block of it in one pass, so it is formed again a block at a time instead
of kept. The joint fit's answer moves by 5e-8 (relative) when the regressor's rounding
changes at all, so every value here is the bit numpy's form gives (checked by
test/test_core_link_inertia.py): the same products and sums in the same order, and the
3-term rotations as the fused multiply-adds OpenBLAS's matrix product uses for them.
"""
from numba.core import types
from numba.extending import intrinsic
import numpy as np

from torque_calib_ros.core.compiled import kernel
from torque_calib_ros.core.model.load_kernel import cross, times_t


@intrinsic
def _fma(typingctx, a, b, c):
    """Return a * b + c rounded once (LLVM's fma: the instruction, or exact in software)."""
    def codegen(context, builder, signature, args):
        return builder.fma(*args)
    return types.float64(types.float64, types.float64, types.float64), codegen


@kernel
def _fused_dot3(a0, a1, a2, b0, b1, b2):
    """Return a . b as the matrix product's kernel sums it: a fused multiply-add a term."""
    # From an accumulator at +0, as the kernel's: a first product of -0 comes out +0.
    return _fma(a2, b2, _fma(a1, b1, _fma(a0, b0, 0.0)))


@kernel
def links_into(sensor_rot, sensor_pos, body_rot, body_pos, carries, g, out):
    """
    Write link_inertia._links_along's (m, n, 6, 4 B) into out, for one gravity vector g.

    sensor_rot (m, n, 3, 3), sensor_pos (m, n, 3), body_rot (m, B, 3, 3), body_pos (m, B,
    3), carries (B, n), g (3,).
    """
    m, n = sensor_pos.shape[0], sensor_pos.shape[1]
    bodies = body_pos.shape[1]
    terms = np.empty((3, 4 * bodies))
    for s in range(m):
        for b in range(bodies):
            c = cross((body_pos[s, b, 0], body_pos[s, b, 1], body_pos[s, b, 2]), g)
            for r in range(3):
                terms[r, 4 * b] = c[r]
            for k in range(3):
                c = cross((body_rot[s, b, 0, k], body_rot[s, b, 1, k], body_rot[s, b, 2, k]), g)
                for r in range(3):
                    terms[r, 4 * b + 1 + k] = c[r]
        for i in range(n):
            rot = sensor_rot[s, i]
            lever = cross((sensor_pos[s, i, 0], sensor_pos[s, i, 1], sensor_pos[s, i, 2]), g)
            # A sensor's rotation's transpose on gravity and on the lever's moment.
            forces, shifts = times_t(rot, g), times_t(rot, lever)
            for r in range(3):
                force, shift = forces[r], shifts[r]
                for b in range(bodies):
                    carried = carries[b, i]
                    for c in range(4 * b, 4 * b + 4):
                        torque = _fused_dot3(rot[0, r], rot[1, r], rot[2, r], terms[0, c],
                                             terms[1, c], terms[2, c])
                        if c == 4 * b:
                            out[s, i, r, c] = force * carried
                            out[s, i, 3 + r, c] = (torque - shift) * carried
                        else:
                            out[s, i, r, c] = 0.0 * carried
                            out[s, i, 3 + r, c] = torque * carried
