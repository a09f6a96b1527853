/* Shading with octree clusters: the WSPD query and the octree-cut ablation. */
#include "shading.h"

typedef struct {
    ShadingPoint s;
    float3 sum;
    uint rays, clusters;
    float dmin2, eps;
    __global const float4 *vpl_pos, *vpl_normal, *vpl_intensity;
    __global const int4 *link;
    __global const float4 *power;
    __global const float4 *nodes;
    int occluder;                 /* bvh.h: any_hit's occluder cache */
} VisitState;

/* Shadow-tests a light at x (normal nx) whose unoccluded contribution is c. */
inline void add_if_visible(VisitState *st, float3 c, float3 x, float3 nx)
{
    if (c.x + c.y + c.z <= 0.0f)
        return;
    ++st->rays;
    if (visible(&st->s, x, nx, st->eps, st->nodes, &st->occluder))
        st->sum += c;
}

/* One cluster. A leaf (VPLs at one position) is exact: its VPLs with equal normals (consecutive
 * slots) share one shadow ray. An inner node is its representative VPL carrying the node's total
 * intensity, with one shadow ray. */
inline void visit(VisitState *st, int x)
{
    int4 l = st->link[x];
    ++st->clusters;
    if (l.y == x + 1) {
        float3 x0 = st->vpl_pos[l.z].xyz, n0 = st->vpl_normal[l.z].xyz;
        float3 c = (float3)(0.0f);
        for (int k = l.z; k < l.w; ++k) {
            float3 nk = st->vpl_normal[k].xyz;
            if (any(nk != n0)) {
                add_if_visible(st, c, x0, n0);
                c = (float3)(0.0f);
                n0 = nk;
            }
            c += unoccluded_contribution(&st->s, x0, nk, st->vpl_intensity[k].xyz, st->dmin2);
        }
        add_if_visible(st, c, x0, n0);
    } else {
        float4 pw = st->power[x];
        int rep = as_int(pw.w);
        float3 xr = st->vpl_pos[rep].xyz, nr = st->vpl_normal[rep].xyz;
        add_if_visible(st, unoccluded_contribution(&st->s, xr, nr, pw.xyz, st->dmin2), xr, nr);
    }
}

#include "wspd_query.h"

/* One work-item per pixel of [offset, offset + global size). VPLs in octree slot order.
 * cut = 0: WSPD query; cut = 1: octree cut. Writes radiance, shadow rays and clusters per pixel. */
__kernel void shade_octree(int offset, int n_pixels, int cut, float sep_eps,
                           __global const float4 *g_pos, __global const float4 *g_normal,
                           __global const float4 *g_albedo, __global const float4 *g_emission,
                           __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                           __global const float4 *vpl_intensity,
                           __global const float4 *ball, __global const int4 *link,
                           __global const float4 *power, __global const int *partner_offsets,
                           __global const int *partners,
                           float dmin2, float ray_eps,
                           __global const float4 *nodes,
                           __global float4 *out, __global uint *rays, __global uint *clusters)
{
    int i = offset + get_global_id(0);
    if (i >= n_pixels)
        return;
    VisitState st;
    st.s = load_shading_point(g_pos, g_normal, g_albedo, i);
    st.sum = (float3)(0.0f);
    st.rays = 0;
    st.clusters = 0;
    st.dmin2 = dmin2;
    st.eps = ray_eps;
    st.vpl_pos = vpl_pos; st.vpl_normal = vpl_normal; st.vpl_intensity = vpl_intensity;
    st.link = link; st.power = power; st.nodes = nodes; st.occluder = -1;
    if (st.s.hit) {
        Octree t = {ball, link, power, partner_offsets, partners};
        if (cut)
            octree_cut_query(t, st.s.pos, sep_eps, &st);
        else
            wspd_query(t, st.s.pos, sep_eps, &st);
    }
    out[i] = (float4)(g_emission[i].xyz + st.sum, 0.0f);
    rays[i] = st.rays;
    clusters[i] = st.clusters;
}
