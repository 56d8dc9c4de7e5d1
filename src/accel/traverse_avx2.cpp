// SPDX-License-Identifier: MIT
// AVX2 traversal: 8 child boxes per instruction, 4 triangles per SSE instruction. Compiled with
// -mavx2; entered only when the CPU reports AVX2 (bvh.cpp).
#include "traverse.h"

#include <immintrin.h>

namespace tritrace::detail {
namespace {

#include "traverse_impl.h"
#include "traverse_x86.h"

// The AVX-512 file's TT_KEYS and TT_SORT (see there) with AVX2 blends instead of mask
// registers: TT_KEYS also leaves in %[i] the lanes of the entered children (from %[mask]);
// TT_SORT's layers blend with immediates.
// clang-format off
#define TT_LAYER(perm, upper, src, dst)                                                            \
    perm "\n\t"                                                                                    \
    "vpmaxsd %[y], %[" #src "], %[i]\n\t"                                                          \
    "vpminsd %[y], %[" #src "], %[y]\n\t"                                                          \
    "vpblendd $" #upper ", %[y], %[i], %[" #dst "]\n\t"
#define TT_KEYS                                                                                    \
    "vmovd %[mask], %x[i]\n\t"                                                                     \
    "vpbroadcastd %x[i], %[i]\n\t"                                                                 \
    "vpand %[bit], %[i], %[i]\n\t"                                                                 \
    "vpcmpeqd %[bit], %[i], %[i]\n\t"                                                              \
    "vmovdqu %[dist], %[d]\n\t"                                                                    \
    "vpbroadcastd %[keep], %[a]\n\t"                                                               \
    "vpand %[d], %[a], %[a]\n\t"                                                                   \
    "vpor %[lane], %[a], %[a]\n\t"                                                                 \
    "vpcmpeqd %[b], %[b], %[b]\n\t"                                                                \
    "vpblendvb %[i], %[a], %[b], %[b]\n\t"
#define TT_SORT                                                                                    \
    TT_LAYER("vpshufd $0xB1, %[b], %[y]", 0xAA, b, a)                                              \
    TT_LAYER("vpshufd $0x4E, %[a], %[y]", 0xCC, a, b)                                              \
    TT_LAYER("vpshufd $0xD8, %[b], %[y]", 0x44, b, a)                                              \
    TT_LAYER("vpermq $0x4E, %[a], %[y]", 0xF0, a, b)                                               \
    TT_LAYER("vpermq $0xD8, %[b], %[y]", 0x30, b, a)                                               \
    TT_LAYER("vmovdqa %[perm6], %[i]\n\tvpermd %[a], %[i], %[y]", 0x54, a, b)
// clang-format on

/// The constants TT_KEYS and TT_SORT read, as asm memory operands.
struct SortConstants {
    alignas(32) static constexpr std::int32_t lane[8] = {0, 1, 2, 3, 4, 5, 6, 7};
    alignas(32) static constexpr std::int32_t bit[8] = {1, 2, 4, 8, 16, 32, 64, 128};
    alignas(32) static constexpr std::int32_t perm6[8] = {0, 2, 1, 4, 3, 6, 5, 7};
    static constexpr std::int32_t keep = 0x7FFFFFF8, idx = 7, max = 0x7FFFFFFF;
};
#define TT_SORT_INPUTS                                                                             \
    [keep] "m"(SortConstants::keep), [idx] "m"(SortConstants::idx),                                \
        [lane] "m"(SortConstants::lane), [bit] "m"(SortConstants::bit),                            \
        [perm6] "m"(SortConstants::perm6)

struct Ops : X86PacketOps {
    /// Closest-hit walks' 3-8 children: as the AVX-512 file's push_all_but_nearest (see there).
    static std::uint32_t push_all_but_nearest(StackEntry* stack, int& sp, const Bvh8Node& node,
                                              const float* dist, unsigned mask) {
        static_assert(sizeof(StackEntry) == 8 && offsetof(StackEntry, dist) == 4);
        static_assert(sizeof(NodeRef) == 4 && sizeof(node.child) == 32);
        StackEntry* out = stack + sp;
        std::uint32_t nearest;
        __m256i d, a, b, y, i, z;
        // clang-format off
        asm(TT_KEYS
            // the nearest: the smallest key (INT_MAX where not entered), beside the sort
            "vpbroadcastd %[kmax], %[z]\n\t"
            "vpblendvb %[i], %[a], %[z], %[z]\n\t"
            "vpshufd $0x4E, %[z], %[y]\n\t"
            "vpminsd %[y], %[z], %[z]\n\t"
            "vpshufd $0xB1, %[z], %[y]\n\t"
            "vpminsd %[y], %[z], %[z]\n\t"
            "vpermq $0x4E, %[z], %[y]\n\t"
            "vpminsd %[y], %[z], %[z]\n\t"
            "vmovd %x[z], %[near]\n\t"
            TT_SORT
            // the entries {child ref, entry distance} in key order
            "vpbroadcastd %[idx], %[i]\n\t"
            "vpand %[b], %[i], %[i]\n\t"
            "vpermd %[child], %[i], %[a]\n\t"
            "vpermd %[d], %[i], %[y]\n\t"
            "vpunpckldq %[y], %[a], %[b]\n\t"
            "vpunpckhdq %[y], %[a], %[i]\n\t"
            "vperm2i128 $0x20, %[i], %[b], %[y]\n\t"
            "vmovdqu %[y], (%[p])\n\t"
            "vperm2i128 $0x31, %[i], %[b], %[y]\n\t"
            "vmovdqu %[y], 32(%[p])"
            : "=m"(*reinterpret_cast<StackEntry(*)[8]>(out)), [d] "=&x"(d), [a] "=&x"(a),
              [b] "=&x"(b), [y] "=&x"(y), [i] "=&x"(i), [z] "=&x"(z), [near] "=&r"(nearest)
            : [dist] "m"(*reinterpret_cast<const float(*)[8]>(dist)), [child] "m"(node.child),
              [mask] "r"(mask), [p] "r"(out), [kmax] "m"(SortConstants::max), TT_SORT_INPUTS);
        // clang-format on
        sp += __builtin_popcount(mask) - 1;
        return node.child[nearest & 7].bits;
    }

    /// Closest-hit streams' children: as the AVX-512 file's order_far_to_near (see there).
    static void order_far_to_near(const float* dist, unsigned mask, std::uint32_t order[8]) {
        __m256i d, a, b, y, i;
        // clang-format off
        asm(TT_KEYS TT_SORT
            "vpbroadcastd %[idx], %[i]\n\t"
            "vpand %[b], %[i], %[i]\n\t"
            "vmovdqu %[i], %[out]"
            : [out] "=m"(*reinterpret_cast<std::uint32_t(*)[8]>(order)), [d] "=&x"(d),
              [a] "=&x"(a), [b] "=&x"(b), [y] "=&x"(y), [i] "=&x"(i)
            : [dist] "m"(*reinterpret_cast<const float(*)[8]>(dist)), [mask] "r"(mask),
              TT_SORT_INPUTS);
        // clang-format on
    }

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
