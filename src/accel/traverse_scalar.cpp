// SPDX-License-Identifier: MIT
// Portable traversal: the reference every SIMD path must match bit for bit.
#include "traverse.h"

namespace tritrace::detail {
namespace {

#include "traverse_impl.h"

struct Ops {
    static bool prepare(const float ray[8], RayPre& p) { return setup_ray(ray, p); }
    struct RayRegs {};
    static RayRegs setup(const RayPre&) { return {}; }

    template <bool Robust>
    static unsigned node(const Bvh8Node& n, const RayRegs&, const RayPre& r, float t_max,
                         float dist[8]) {
        const float* base = n.bounds;
        unsigned mask = 0;
        for (int i = 0; i < 8; ++i) {
            float tn[3], tf[3];
            for (int k = 0; k < 3; ++k) {
                const float* lo = base + 16 * k; // lo_k; hi_k follows 8 floats later
                tn[k] = (lo[r.near_off[k] + i] - r.org[k]) * (Robust ? r.inv[k] : r.inv_near[k]);
                tf[k] =
                    (lo[(8 - r.near_off[k]) + i] - r.org[k]) * (Robust ? r.inv[k] : r.inv_far[k]);
            }
            float e_near = max_f(max_f(tn[0], tn[1]), tn[2]);
            float e_far = min_f(min_f(tf[0], tf[1]), tf[2]);
            if constexpr (Robust) {
                e_near = min_f(e_near * kSlackDown, e_near * kSlackUp);
                e_far = max_f(e_far * kSlackDown, e_far * kSlackUp);
            }
            const float t_near = max_f(e_near, r.t_min);
            const float t_far = min_f(e_far, t_max);
            dist[i] = t_near;
            mask |= (t_near <= t_far ? 1u : 0u) << i;
        }
        return mask;
    }

    static unsigned packet(const TriPacket4& p, const RayRegs&, const RayPre& r, float t_max,
                           float t[4], float u[4], float v[4]) {
        unsigned mask = 0;
        for (int l = 0; l < 4; ++l) {
            // a = p0 - org, per component, then sheared: exactly WatertightKernel<float>.
            const float a_kx = p.p[0][r.kx][l] - r.org[r.kx], a_ky = p.p[0][r.ky][l] - r.org[r.ky],
                        a_kz = p.p[0][r.kz][l] - r.org[r.kz];
            const float b_kx = p.p[1][r.kx][l] - r.org[r.kx], b_ky = p.p[1][r.ky][l] - r.org[r.ky],
                        b_kz = p.p[1][r.kz][l] - r.org[r.kz];
            const float c_kx = p.p[2][r.kx][l] - r.org[r.kx], c_ky = p.p[2][r.ky][l] - r.org[r.ky],
                        c_kz = p.p[2][r.kz][l] - r.org[r.kz];
            const float ax = a_kx - r.sx * a_kz, ay = a_ky - r.sy * a_kz;
            const float bx = b_kx - r.sx * b_kz, by = b_ky - r.sy * b_kz;
            const float cx = c_kx - r.sx * c_kz, cy = c_ky - r.sy * c_kz;
            float U = cx * by - cy * bx, V = ax * cy - ay * cx, W = bx * ay - by * ax;
            if (U == 0 || V == 0 || W == 0)
                edge_functions_double(ax, ay, bx, by, cx, cy, U, V, W);
            const bool neg = U < 0 || V < 0 || W<0, pos = U> 0 || V > 0 || W > 0;
            const float det = U + V + W;
            const float T = U * (r.sz * a_kz) + V * (r.sz * b_kz) + W * (r.sz * c_kz);
            const float inv = 1.0f / det;
            t[l] = T * inv;
            u[l] = V * inv;
            v[l] = W * inv;
            const bool ok = !(neg && pos) && abs_f(det) > 0 && abs_f(det) < __builtin_inff() &&
                            t[l] >= r.t_min && t[l] <= t_max;
            mask |= (ok ? 1u : 0u) << l;
        }
        return mask;
    }
};

} // namespace

void traverse_scalar(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                     Query q) noexcept {
    trace_range<Ops>(bvh, rays, hits, count, q);
}

void traverse_scalar_counted(const BvhView& bvh, const Ray* rays, Hit* hits, std::uint32_t* counts,
                             std::size_t count, Query q) noexcept {
    for (std::size_t i = 0; i < count; ++i) {
        float r[8];
        __builtin_memcpy(r, &rays[i], sizeof r);
        float tuv[3];
        std::uint32_t prim;
        WorkCounts c{0, 0};
        if (q == Query::AnyHit)
            trace_one<Ops, true, true>(bvh, r, tuv, prim, &c);
        else
            trace_one<Ops, false, true>(bvh, r, tuv, prim, &c);
        hits[i] = Hit{tuv[0], tuv[1], tuv[2], prim};
        counts[2 * i] = c.nodes;
        counts[2 * i + 1] = c.packets;
    }
}

Hit trace_one_scalar(const BvhView& bvh, const Ray& ray, Query q) noexcept {
    return trace_single<Ops>(bvh, ray, q);
}

} // namespace tritrace::detail
