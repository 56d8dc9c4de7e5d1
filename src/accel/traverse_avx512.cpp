// SPDX-License-Identifier: MIT
// AVX-512 traversal: the AVX2 box test with AVX-512VL mask compares (no movemask round trip).
// Compiled with -mavx512f -mavx512vl; entered only when the CPU reports both (bvh.cpp).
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
            return static_cast<unsigned>(_mm256_cmp_ps_mask(a, b, _CMP_LE_OQ));
        });
    }
};

} // namespace

void traverse_avx512(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                     Query q) noexcept {
    trace_range_packets<Ops>(bvh, rays, hits, count, q);
}

} // namespace tritrace::detail
