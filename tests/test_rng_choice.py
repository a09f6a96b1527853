"""rng.h's choose_left: the probability a draw records is the probability of the draw itself,
on the grid of 2^24 uniforms uniform4 gives, and every option of weight > 0 can be drawn
(issue 39, item 15: a child below half an ulp of its sibling's weight was never drawn while its
recorded probability was not 0)."""
import warnings

import numpy as np
import pyopencl as cl
import pytest

from wspd_cl.device.opencl import base_build_options

SOURCE = """
#include "rng.h"
__kernel void choose(__global const float *wl, __global const float *wr,
                     __global const float *u, __global int *left, __global float *p)
{
    int i = get_global_id(0);
    float q;
    left[i] = choose_left(wl[i], wr[i], u[i], &q);
    p[i] = q;
}
"""
GRID = 2.0 ** 24


@pytest.fixture()
def choose(ctx_factory):
    ctx = ctx_factory()
    queue = cl.CommandQueue(ctx)
    with warnings.catch_warnings():      # a build log's notes are not errors
        warnings.simplefilter("ignore", cl.CompilerWarning)
        prg = cl.Program(ctx, SOURCE).build(options=list(base_build_options(ctx.devices[0])))

    def run(wl, wr, u):
        wl, wr, u = (np.ascontiguousarray(np.broadcast_to(np.float32(x), np.shape(u)))
                     for x in (wl, wr, u))
        mf = cl.mem_flags
        bufs = [cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=a) for a in (wl, wr, u)]
        left = np.empty(len(u), np.int32)
        p = np.empty(len(u), np.float32)
        out = [cl.Buffer(ctx, mf.WRITE_ONLY, left.nbytes), cl.Buffer(ctx, mf.WRITE_ONLY, p.nbytes)]
        prg.choose(queue, (len(u),), None, *bufs, *out)
        cl.enqueue_copy(queue, left, out[0])
        cl.enqueue_copy(queue, p, out[1])
        return left.astype(bool), p.astype(np.float64)
    return run


@pytest.mark.parametrize("wl, wr", [(1e-9, 1.0), (1.0, 1e-9), (0.3, 0.7), (1.0, 0.0), (0.0, 2.0),
                                    (1e-30, 1e30), (5.0, 5.0)])
def test_the_recorded_probability_is_the_draws(choose, wl, wr):
    """Over the 2^24 grid, the left option is drawn for exactly pl * 2^24 of the uniforms, and
    every draw records pl (left) or 1 - pl (right)."""
    k = np.arange(0, 2 ** 24, 97, dtype=np.float64)
    k = np.unique(np.concatenate([k, [0, 1, 2, 2 ** 24 - 1]]))
    u = (k / GRID).astype(np.float32)
    left, p = choose(wl, wr, u)
    pl = p[left][0] if left.any() else 1 - p[~left][0]
    assert np.all(p[left] == pl) and np.all(p[~left] == 1 - pl)
    m = pl * GRID
    assert m == round(m)                              # a multiple of 2^-24
    assert np.array_equal(left, k < m)                # left exactly for the first m uniforms
    if wl > 0:
        assert pl >= 1 / GRID                         # drawable
        share = wl / (wl + wr)
        assert pl >= min(share, 1 - 1 / GRID) and pl - share <= 1 / GRID + 1e-7 * share
    else:
        assert pl == 0
    if wr > 0:
        assert pl <= 1 - 1 / GRID
