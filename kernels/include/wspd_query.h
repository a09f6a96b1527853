/* Cluster queries over the compressed octree of the VPLs (wspd_cl/structures/octree.py, wspd_cl/structures/wspd_pairs.py).
 *
 * The including file defines `VisitState` and `inline void visit(VisitState *st, int node)`,
 * called once for every cluster of the answer: the clusters of one query partition the VPLs.
 *
 * Octree buffers, nodes in depth-first preorder (node 0 = root):
 *   ball     float4 per node: centre.xyz, radius (0 for a leaf = one distinct position)
 *   link     int4 per node:   parent (-1 at the root), skip (first node after the subtree; a leaf
 *                             has skip == node + 1), first and end slot of its VPLs
 *   power    float4 per node: summed RGB intensity, w = as_float(representative slot)
 *   partner_offsets (nodes + 1) / partners: the WSPD pairs of each node (CSR)
 */
#ifndef WSPD_QUERY_H
#define WSPD_QUERY_H

typedef struct {
    __global const float4 *ball;
    __global const int4 *link;
    __global const float4 *power;
    __global const int *partner_offsets;
    __global const int *partners;
} Octree;

inline int is_leaf(Octree t, int x) { return t.link[x].y == x + 1; }

/* {q} and node x well separated: 2 r < eps (|q - c| - r). */
inline int separated_from_point(Octree t, int x, float3 q, float eps)
{
    float4 b = t.ball[x];
    return 2.0f * b.w < eps * (distance(q, b.xyz) - b.w);
}

/* Approximate nearest distinct VPL position: descend to the child whose ball is nearest. */
inline int nearest_leaf(Octree t, float3 q)
{
    int x = 0;
    while (!is_leaf(t, x)) {
        int end = t.link[x].y, best = x + 1;
        float best_d = INFINITY, best_c = INFINITY;
        for (int c = x + 1; c < end; c = t.link[c].y) {
            float4 b = t.ball[c];
            float dc = distance(q, b.xyz);
            float d = fmax(dc - b.w, 0.0f);
            if (d < best_d || (d == best_d && dc < best_c)) {
                best_d = d; best_c = dc; best = c;
            }
        }
        x = best;
    }
    return x;
}

/* Top-down in the subtree of root: a node well separated from {q} (or a leaf) is a cluster,
 * any other is refined into its children. Stackless, through the skip indices. */
inline void refine_from(Octree t, int root, float3 q, float eps, VisitState *st)
{
    int end = t.link[root].y;
    int x = root;
    while (x < end) {
        if (is_leaf(t, x) || separated_from_point(t, x, q, eps)) {
            visit(st, x);
            x = t.link[x].y;
        } else {
            x = x + 1;                                  /* first child */
        }
    }
}

/* The WSPD query (Bus et al.): borrow the clustering of q's approximate nearest VPL p. The
 * partners of the nodes on p's leaf-to-root path, with p's own leaf, partition the VPLs; each
 * partner B is a cluster when it is well separated from {q}, and is refined against {q}
 * otherwise. (Bus et al. accept B untested when dist(p, B) > |p - q| / eps, their Lemma 1; in
 * float32 about 0.1 % of the clusters so accepted failed the {q} test, and for eps > 1 one could
 * hold q. Testing every partner costs one distance each: refine_from tests B first.) */
inline void wspd_query(Octree t, float3 q, float eps, VisitState *st)
{
    int leaf = nearest_leaf(t, q);
    visit(st, leaf);
    for (int a = leaf; a >= 0; a = t.link[a].x) {
        int end = t.partner_offsets[a + 1];
        for (int k = t.partner_offsets[a]; k < end; ++k)
            refine_from(t, t.partners[k], q, eps, st);
    }
}

/* The ablation: the same {q}-versus-node test from the root, without precomputed pairs. */
inline void octree_cut_query(Octree t, float3 q, float eps, VisitState *st)
{
    refine_from(t, 0, q, eps, st);
}

#endif
