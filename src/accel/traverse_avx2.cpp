// SPDX-License-Identifier: MIT
// AVX2 traversal: 8 child boxes per instruction, 4 triangles per SSE instruction. Compiled with
// -mavx2; entered only when the CPU reports AVX2 (bvh.cpp).
#include "traverse.h"

#include <immintrin.h>

namespace tritrace::detail {
namespace {

#include "traverse_impl.h"
#include "traverse_x86.h"

struct Ops : X86PacketOps {
    static unsigned node(const Bvh8Node& n, const RayRegs& g, const RayPre& r, float t_max, float dist[8]) {
        const float* base = &n.lo_x[0];
        const __m256 tnx = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + r.near_off[0]), g.ox), g.ix);
        const __m256 tfx = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 8 - r.near_off[0]), g.ox), g.ix);
        const __m256 tny = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 16 + r.near_off[1]), g.oy), g.iy);
        const __m256 tfy = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 24 - r.near_off[1]), g.oy), g.iy);
        const __m256 tnz = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 32 + r.near_off[2]), g.oz), g.iz);
        const __m256 tfz = _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(base + 40 - r.near_off[2]), g.oz), g.iz);
        __m256 e_near = _mm256_max_ps(_mm256_max_ps(tnx, tny), tnz);
        __m256 e_far = _mm256_min_ps(_mm256_min_ps(tfx, tfy), tfz);
        e_near = _mm256_min_ps(_mm256_mul_ps(e_near, g.down), _mm256_mul_ps(e_near, g.up));
        e_far = _mm256_max_ps(_mm256_mul_ps(e_far, g.down), _mm256_mul_ps(e_far, g.up));
        const __m256 t_near = _mm256_max_ps(e_near, g.tmin8);
        const __m256 t_far = _mm256_min_ps(e_far, _mm256_set1_ps(t_max));
        _mm256_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ)));
    }
};

} // namespace

void traverse_avx2(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count, Query q) noexcept {
    trace_range<Ops>(bvh, rays, hits, count, q);
}

} // namespace tritrace::detail
