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
    template <bool Robust>
    static unsigned node(const Bvh8Node& n, const RayRegs& g, const RayPre& r, float t_max,
                         float dist[8]) {
        return node_with<Robust>(n, g, r, t_max, dist, [](__m256 a, __m256 b) {
            return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(a, b, _CMP_LE_OQ)));
        });
    }
};

} // namespace

void traverse_avx2(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                   Query q) noexcept {
    trace_range_packets<Ops>(bvh, rays, hits, count, q);
}

Hit trace_one_avx2(const BvhView& bvh, const Ray& ray, Query q) noexcept {
    return trace_single<Ops>(bvh, ray, q);
}

} // namespace tritrace::detail
