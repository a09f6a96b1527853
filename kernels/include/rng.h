/* Counter-based random numbers (Philox4x32-10 from Random123, shipped with pyopencl).
 * A draw is keyed by (seed, stream) and counted by (index, step, dim), so results do not
 * depend on the device, the work-group size or the batch a work-item belongs to. */
#ifndef WSPD_RNG_H
#define WSPD_RNG_H

#include <pyopencl-random123/philox.cl>

/* Four uniforms in [0, 1) for (seed, stream, index, step, dim). */
inline float4 uniform4(uint seed, uint stream, uint index, uint step, uint dim)
{
    philox4x32_key_t k = {{seed, stream}};
    philox4x32_ctr_t c = {{index, step, dim, 0x9e3779b9u}};
    philox4x32_ctr_t r = philox4x32(c, k);
    /* top 24 bits -> exactly representable floats in [0, 1) */
    const float s = 1.0f / 16777216.0f;
    return (float4)((r.v[0] >> 8) * s, (r.v[1] >> 8) * s, (r.v[2] >> 8) * s, (r.v[3] >> 8) * s);
}

/* A choice between two options of weights wl, wr >= 0 (not both 0) by a uniform u of
 * uniform4 (a multiple of 2^-24 in [0, 1)): left with probability pl, the share of left rounded
 * up to a multiple of 2^-24, so that the probability recorded in *p (pl, or 1 - pl) is exactly
 * the one of the draw, and an option of weight > 0 is drawn with probability >= 2^-24 (a share
 * below half an ulp of the sum would otherwise never be drawn while its recorded probability is
 * not 0). Returns 1 for left. */
inline int choose_left(float wl, float wr, float u, float *p)
{
    const float grid = 16777216.0f;                       /* 2^24 */
    float pl = wl > 0.0f ? fmax(ceil(wl / (wl + wr) * grid), 1.0f) / grid : 0.0f;
    pl = wr > 0.0f ? fmin(pl, (grid - 1.0f) / grid) : 1.0f;
    int left = u < pl;
    *p = left ? pl : 1.0f - pl;
    return left;
}

#endif
