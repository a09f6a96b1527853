/* The lit tree (wspd_cl/structures/wspd_lit_tree.py) as the kernels read it, shared by wspd-lit and wspd-tiles.
 *
 * lit_nodes: 4 float4 per node (64 bytes, one cache line), nodes in depth-first
 * preorder (node 0 = root; the subtree of x is [x, skip), its children x + 1 and skip(x + 1)):
 *   [0] box lo.xyz, w = as_float(skip)
 *   [1] box hi.xyz, w = as_float(exact): 1 when the node's VPLs share one position and one
 *       normal (a leaf, or coincident VPLs), so its representative is exact
 *   [2] normal cone: unit axis, cosine of the widened half-angle (-1: none; bounds.h)
 *   [3] summed RGB intensity, w = as_float(representative slot)
 * VPLs in slot order (vpl_pos, vpl_normal). */
#ifndef WSPD_LIT_TREE_H
#define WSPD_LIT_TREE_H

#include "shading.h"

typedef struct {
    __global const float4 *node, *vpl_pos, *vpl_normal;
} LitTree;

#define LIT_LO(t, x) ((t).node[4 * (x)])
#define LIT_HI(t, x) ((t).node[4 * (x) + 1])
#define LIT_CONE(t, x) ((t).node[4 * (x) + 2])
#define LIT_POWER(t, x) ((t).node[4 * (x) + 3])

/* U: the luminance of the unoccluded estimate of a fixed cut (top: its top_size nodes, each by
 * its representative) at s. */
inline float cut_estimate(const ShadingPoint *s, LitTree t, __global const int *top,
                          int top_size, float dmin2)
{
    float u = 0.0f;
    for (int k = 0; k < top_size; ++k) {
        float4 pw = LIT_POWER(t, top[k]);
        int rep = as_int(pw.w);
        u += luminance(unoccluded_contribution(s, t.vpl_pos[rep].xyz, t.vpl_normal[rep].xyz,
                                               pw.xyz, dmin2));
    }
    return u;
}

#endif
