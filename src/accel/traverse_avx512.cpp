// SPDX-License-Identifier: MIT
// AVX-512 traversal: coherent batches as 16-ray groups (frustum or packet walks, below);
// incoherent batches go to the AVX2 code. Single rays (trace_one_avx512) run the AVX2 file's
// tests compiled here: the same 256-bit operations, with AVX-512VL's 32 vector registers
// (fewer spills; 3-4% faster for primary rays, the same within 2% for the others, measured
// interleaved). Compiled with -mavx512f -mavx512vl; entered only when the CPU reports both
// (bvh.cpp).
#include "traverse.h"

#include <immintrin.h>

// GCC 12's AVX-512 intrinsics start from _mm512_undefined_ps(), which -Wmaybe-uninitialized
// (or, depending on inlining, -Wuninitialized) reports once they are inlined into loops (GCC
// bug 105593); the values are always defined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace tritrace::detail {
namespace {

#include "traverse_impl.h"
#include "traverse_x86.h"

// The keys of a node's entered children, for push_all_but_nearest() and order_far_to_near()
// below (asm text shared by both): TT_KEYS makes them, the entry distances' bits, sign
// cleared, with the child index in their 3 low bits (as ints they order as the distances, bar
// the 3 bits and -0 = +0; the robust walk's negative distances are only misordered, which
// costs time, not hits): %[a] holds them, %[b] the same with -1 for the other lanes, %[d] the
// distances' bits (in: %[dist], 8 floats, and %[m], the children). TT_SORT sorts %[b] far to
// near (descending) by Batcher's odd-even merge network of 8 in one register, using %[a],
// %[y], %[i] and %[kt]: each layer compares lane pairs (partners by a shuffle into %[y]) and
// gives the upper lane of each pair the smaller key. Pairs: (0,1)(2,3)(4,5)(6,7);
// (0,2)(1,3)(4,6)(5,7); (1,2)(5,6); (0,4)(1,5)(2,6)(3,7); (2,4)(3,5); (1,2)(3,4)(5,6).
// clang-format off
#define TT_LAYER(perm, n, src, dst)                                                                \
    perm "\n\t"                                                                                    \
    "kmovw 2*" #n "+%[upper], %[kt]\n\t"                                                           \
    "vpmaxsd %[y], %[" #src "], %[" #dst "]\n\t"                                                   \
    "vpminsd %[y], %[" #src "], %[" #dst "]%{%[kt]%}\n\t"
#define TT_KEYS                                                                                    \
    "vmovdqu32 %[dist], %[d]\n\t"                                                                  \
    "vpandd %[keep]%{1to8%}, %[d], %[a]\n\t"                                                       \
    "vpord %[lane], %[a], %[a]\n\t"                                                                \
    "vpternlogd $0xFF, %[b], %[b], %[b]\n\t"                                                       \
    "vmovdqa32 %[a], %[b]%{%[m]%}\n\t"
#define TT_SORT                                                                                    \
    TT_LAYER("vpshufd $0xB1, %[b], %[y]", 0, b, a)                                                 \
    TT_LAYER("vpshufd $0x4E, %[a], %[y]", 1, a, b)                                                 \
    TT_LAYER("vpshufd $0xD8, %[b], %[y]", 2, b, a)                                                 \
    TT_LAYER("vpermq $0x4E, %[a], %[y]", 3, a, b)                                                  \
    TT_LAYER("vpermq $0xD8, %[b], %[y]", 4, b, a)                                                  \
    TT_LAYER("vmovdqa32 %[perm6], %[i]\n\tvpermd %[a], %[i], %[y]", 5, a, b)
// clang-format on

/// The constants TT_KEYS and TT_SORT read, as asm memory operands (not registers: the walks
/// need theirs).
struct SortConstants {
    alignas(32) static constexpr std::int32_t lane[8] = {0, 1, 2, 3, 4, 5, 6, 7};
    alignas(32) static constexpr std::int32_t perm6[8] = {0, 2, 1, 4, 3, 6, 5, 7};
    static constexpr std::uint16_t upper[6] = {0xAA, 0xCC, 0x44, 0xF0, 0x30, 0x54};
    static constexpr std::int32_t keep = 0x7FFFFFF8, idx = 7, max = 0x7FFFFFFF;
};
#define TT_SORT_INPUTS                                                                             \
    [keep] "m"(SortConstants::keep), [idx] "m"(SortConstants::idx),                                \
        [lane] "m"(SortConstants::lane), [perm6] "m"(SortConstants::perm6),                        \
        [upper] "m"(SortConstants::upper)

/// The single-ray tests, for single rays and the rays a packet walk hands to single-ray walks:
/// the same as the AVX2 file's.
struct Ops : X86PacketOps {
    /// Closest-hit walks' 3-8 children (bits of `mask`): pushes all but the nearest far to near
    /// and returns the nearest one's ref (traverse_impl.h), without a branch: the keys sorted
    /// by TT_SORT beside a min-reduction that finds the nearest, so the next node's
    /// load need not wait for the sort. Eight entries are written, of which the first
    /// popcount(mask) - 1 count. (Soup rays +19-21%, diffuse bounces +3-9%, primary rays
    /// -1..+8% over the insertion sort, measured interleaved on the single-ray walk; any-hit
    /// walks push unsorted, which measured faster than any vector push.)
    /// Inline asm, not intrinsics: written with intrinsics (the same instructions) the sort
    /// made GCC 12 keep the walk's ray constants in memory (primary rays -5..-12%).
    static std::uint32_t push_all_but_nearest(StackEntry* stack, int& sp, const Bvh8Node& node,
                                              const float* dist, unsigned mask) {
        static_assert(sizeof(StackEntry) == 8 && offsetof(StackEntry, dist) == 4);
        static_assert(sizeof(NodeRef) == 4 && sizeof(node.child) == 32);
        StackEntry* out = stack + sp;
        const __mmask16 m = static_cast<__mmask16>(mask);
        std::uint32_t nearest;
        __mmask16 kt;
        __m256i d, a, b, y, i, z;
        // clang-format off
        asm(TT_KEYS
            // the nearest: the smallest key (INT_MAX where no child is entered), beside the sort
            "vpbroadcastd %[kmax], %[z]\n\t"
            "vmovdqa32 %[a], %[z]%{%[m]%}\n\t"
            "vpshufd $0x4E, %[z], %[y]\n\t"
            "vpminsd %[y], %[z], %[z]\n\t"
            "vpshufd $0xB1, %[z], %[y]\n\t"
            "vpminsd %[y], %[z], %[z]\n\t"
            "vpermq $0x4E, %[z], %[y]\n\t"
            "vpminsd %[y], %[z], %[z]\n\t"
            "vmovd %x[z], %[near]\n\t"
            TT_SORT
            // the entries {child ref, entry distance} in key order
            "vpandd %[idx]%{1to8%}, %[b], %[i]\n\t"
            "vpermd %[child], %[i], %[a]\n\t"
            "vpermd %[d], %[i], %[y]\n\t"
            "vpunpckldq %[y], %[a], %[b]\n\t"
            "vpunpckhdq %[y], %[a], %[i]\n\t"
            "vshufi64x2 $0, %[i], %[b], %[y]\n\t"
            "vmovdqu32 %[y], (%[p])\n\t"
            "vshufi64x2 $3, %[i], %[b], %[y]\n\t"
            "vmovdqu32 %[y], 32(%[p])"
            : "=m"(*reinterpret_cast<StackEntry(*)[8]>(out)), [d] "=&v"(d), [a] "=&v"(a),
              [b] "=&v"(b), [y] "=&v"(y), [i] "=&v"(i), [z] "=&v"(z), [kt] "=&Yk"(kt),
              [near] "=&r"(nearest)
            : [dist] "m"(*reinterpret_cast<const float(*)[8]>(dist)), [child] "m"(node.child),
              [m] "Yk"(m), [p] "r"(out), [kmax] "m"(SortConstants::max), TT_SORT_INPUTS);
        // clang-format on
        sp += __builtin_popcount(mask) - 1;
        return node.child[nearest & 7].bits;
    }

    /// Closest-hit streams' children (bits of `mask`, at least 3 there): their indices far to
    /// near in order[0, popcount(mask)), by TT_SORT. (Diffuse batches +1..12% over the
    /// insertion sort: the 110K engine +9%, sphereflake +8%, soup +12%; for 2 children too,
    /// three scenes lost 3-4%.)
    static void order_far_to_near(const float* dist, unsigned mask, std::uint32_t order[8]) {
        const __mmask16 m = static_cast<__mmask16>(mask);
        __mmask16 kt;
        __m256i d, a, b, y, i;
        // clang-format off
        asm(TT_KEYS TT_SORT
            "vpandd %[idx]%{1to8%}, %[b], %[i]\n\t"
            "vmovdqu32 %[i], %[out]"
            : [out] "=m"(*reinterpret_cast<std::uint32_t(*)[8]>(order)), [d] "=&v"(d),
              [a] "=&v"(a), [b] "=&v"(b), [y] "=&v"(y), [i] "=&v"(i), [kt] "=&Yk"(kt)
            : [dist] "m"(*reinterpret_cast<const float(*)[8]>(dist)), [m] "Yk"(m),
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

// ---- 16-ray groups (AVX-512) ----------------------------------------------------------------
// Sixteen consecutive rays of a batch that share a direction octant and the watertight test's
// permutation (and have t_min >= 0) are set up together, with the single-ray arithmetic lane by
// lane, and walk the tree as one group:
//  * closest-hit queries with a narrow beam (at most Bvh::update_traversal_hints' beam_limit
//    wide): a frustum walk (traverse_x86.h), where each node is tested once, against the
//    interval hull of the group's origins and inverse directions;
//  * wider beams (for any-hit queries up to kPacketBeam limits, fewer where leaves overlap): a
//    packet walk, where each child box is tested against every ray by the single-ray box test
//    and the rays that reach it go on together; a lone live ray finishes as a single-ray walk
//    from where it is;
//  * wider any-hit beams: octant streams (trace_range_groups), as packets measured slower.
// Leaves test each triangle against the group's live rays with exactly the single-ray watertight
// arithmetic. A ray's closest hit is therefore the single-ray one bit for bit (the minimum over
// a superset of the same genuine hits; ties go to the lower id). Any-hit walks take each ray's
// entered children in the single-ray walk's order and stop at its first hit, the single-ray one.

// A packet walk continues its live rays as single-ray walks once fewer than kSingleBelow are
// left, or kSingleBelowWide for closest-hit beams wider than kWideBeam limits, which split up
// within the first few levels (primary rays over a 2M-triangle terrain: 1.14x with 8 rather
// than 2; narrower beams lose with 8: 0.9x on the sphereflake, whose beams are 1-4 limits).
constexpr int kSingleBelow = 2;
constexpr int kSingleBelowWide = 8;
constexpr float kWideBeam = 4.0f;
// Any-hit beams wider than kPacketBeam limits, divided by BvhView::leaf_overlap, go to streams.
// Where leaves overlap (the soup: its leaf boxes fill the scene box 35 times over), a group's
// rays cross different leaves, and streams win even at narrow beams (the soup's shadow rays,
// whose groups' beams are 0.25-2 limits, gain 21-23% with all groups on streams; the surfaces'
// overlaps, below 1, leave their choice as it was).
constexpr float kPacketBeam = 1.0f;
/// The widest any-hit beam a packet walk takes, in BvhView::beam_limit units (the rule above).
inline float any_hit_packet_beam(const BvhView& bvh) {
    return kPacketBeam / bvh.leaf_overlap;
}
// Nodes and leaves that at most kFewLanes live lanes of a group reach are tested ray by ray
// (each lane against the node's eight boxes at once, as a stream's rays) and four rays at a
// time (against a packet's four triangles), instead of one pass over all sixteen lanes per box
// or triangle. (Against no such switch: camera rays of the icoblob +9%, sphereflake +7%,
// suzanne +4%, the soup's shadow rays +5%; with 16, every node and leaf, the bunny's camera
// rays lost 16% and its shadow rays 9%.)
constexpr int kFewLanes = 8;
// (1 limit: packets 1.5x streams on the 3.7K-triangle bunny, 1.06x on the 110K engine, equal on
// the million-triangle scenes; at 4 limits they lost 10-20% there)

struct Group16 {
    __m512 ox, oy, oz, tmin, tmax;    // per lane
    __m512 dx, dy, dz, ix, iy, iz;    // directions and their inverses
    __m512 nx, ny, nz, fx, fy, fz;    // inverse directions for entries and exits (inv_near/far)
    __m512 okx, oky, okz, sx, sy, sz; // the watertight test's ray constants
    int near_off[3];                  // the same for every lane
    int kx, ky, kz;
    unsigned valid; // lanes with a valid ray (the others miss)
};

struct Best16 {
    __m512 t, u, v;
    __m512i prim;
};

/// A group's best hits as arrays, for the code that updates them lane by lane.
struct BestLanes {
    alignas(64) float t[16], u[16], v[16];
    alignas(64) std::uint32_t prim[16];

    explicit BestLanes(const Best16& b) {
        _mm512_store_ps(t, b.t);
        _mm512_store_ps(u, b.u);
        _mm512_store_ps(v, b.v);
        _mm512_store_si512(prim, b.prim);
    }
    void store(Best16& b) const {
        b.t = _mm512_load_ps(t);
        b.u = _mm512_load_ps(u);
        b.v = _mm512_load_ps(v);
        b.prim = _mm512_load_si512(prim);
    }
};

// Bitwise float operations without AVX-512DQ (only F and VL are required).
inline __m512 and_ps(__m512 a, __m512 b) {
    return _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(a), _mm512_castps_si512(b)));
}
inline __m512 or_ps(__m512 a, __m512 b) {
    return _mm512_castsi512_ps(_mm512_or_si512(_mm512_castps_si512(a), _mm512_castps_si512(b)));
}
inline __m512 andnot_ps(__m512 a, __m512 b) { // ~a & b
    return _mm512_castsi512_ps(_mm512_andnot_si512(_mm512_castps_si512(a), _mm512_castps_si512(b)));
}

inline __m512 pick(int k, __m512 x, __m512 y, __m512 z) {
    return k == 0 ? x : k == 1 ? y : z;
}

/// rays[0..16) field by field: lane l of out[f] is float f of ray l (origin, t_min, direction,
/// t_max), by two 8x8 transposes in registers (with 8 gathers of 16 lanes instead, whole
/// coherent batches ran up to 1.6x slower on the AMD machine of docs/benchmarks.md).
inline void load_rays16(const Ray* rays, __m512 out[8]) {
    __m256 lo[8], hi[8];
    load_rays8(rays, lo);
    load_rays8(rays + 8, hi);
    for (int f = 0; f < 8; ++f)
        out[f] = _mm512_castpd_ps(_mm512_insertf64x4(
            _mm512_castpd256_pd512(_mm256_castps_pd(lo[f])), _mm256_castps_pd(hi[f]), 1));
}

/// Loads and sets up 16 rays; false unless the valid ones are coherent as described above.
inline bool make_group16(const Ray* rays, Group16& G) {
    __m512 f[8];
    load_rays16(rays, f);
    G.ox = f[0];
    G.oy = f[1];
    G.oz = f[2];
    G.tmin = f[3];
    const __m512 dx = G.dx = f[4];
    const __m512 dy = G.dy = f[5];
    const __m512 dz = G.dz = f[6];
    G.tmax = f[7];
    const __m512 zero = _mm512_setzero_ps();
    // setup_ray's validity, lane by lane.
    auto finite = [&](__m512 x) {
        return _mm512_cmp_ps_mask(_mm512_sub_ps(x, x), zero, _CMP_EQ_OQ);
    };
    unsigned valid = finite(G.ox) & finite(G.oy) & finite(G.oz) & finite(dx) & finite(dy) &
                     finite(dz) & _mm512_cmp_ps_mask(G.tmin, G.tmax, _CMP_LE_OQ);
    const __m512 short_dir = _mm512_set1_ps(kShortDirection);
    auto short_axis = [&](__m512 d) {
        return _mm512_cmp_ps_mask(_mm512_abs_ps(d), short_dir, _CMP_LT_OQ);
    };
    valid &= ~(short_axis(dx) & short_axis(dy) & short_axis(dz));
    G.valid = valid;
    if (!valid || (_mm512_cmp_ps_mask(G.tmin, zero, _CMP_GE_OQ) & valid) != valid)
        return false;
    // A direction component of exactly 0 (an infinite inverse in setup_ray) goes ray by ray:
    // the frustum and packet tests are not written for 0 * inf.
    if ((_mm512_cmp_ps_mask(dx, zero, _CMP_EQ_OQ) | _mm512_cmp_ps_mask(dy, zero, _CMP_EQ_OQ) |
         _mm512_cmp_ps_mask(dz, zero, _CMP_EQ_OQ)) &
        valid)
        return false;
    // One octant and one dominant axis for all valid lanes.
    const __m512i izero = _mm512_setzero_si512();
    const unsigned neg[3] = {_mm512_cmplt_epi32_mask(_mm512_castps_si512(dx), izero) & valid,
                             _mm512_cmplt_epi32_mask(_mm512_castps_si512(dy), izero) & valid,
                             _mm512_cmplt_epi32_mask(_mm512_castps_si512(dz), izero) & valid};
    for (int k = 0; k < 3; ++k)
        if (neg[k] != 0 && neg[k] != valid)
            return false;
    const __m512 sign = _mm512_set1_ps(-0.0f);
    const __m512 ax = andnot_ps(sign, dx), ay = andnot_ps(sign, dy), az = andnot_ps(sign, dz);
    const unsigned xy = _mm512_cmp_ps_mask(ax, ay, _CMP_GT_OQ),
                   xz = _mm512_cmp_ps_mask(ax, az, _CMP_GT_OQ),
                   yz = _mm512_cmp_ps_mask(ay, az, _CMP_GT_OQ);
    const unsigned z0 = xy & xz & valid, z1 = ~xy & yz & valid;
    const int kz = z0 == valid ? 0 : z1 == valid ? 1 : (z0 | z1) == 0 ? 2 : -1;
    if (kz < 0)
        return false;
    G.kz = kz;
    G.kx = kz == 2 ? 0 : kz + 1;
    G.ky = G.kx == 2 ? 0 : G.kx + 1;
    if (neg[kz]) {
        const int k = G.kx;
        G.kx = G.ky;
        G.ky = k;
    }
    for (int k = 0; k < 3; ++k)
        G.near_off[k] = neg[k] ? 8 : 0;
    // Inverse directions with |d| clamped to >= 1e-30, sign kept (setup_ray).
    const __m512 tiny = _mm512_set1_ps(1e-30f), one = _mm512_set1_ps(1.0f);
    auto inverse = [&](__m512 d, __m512 a) {
        const __mmask16 small = _mm512_cmp_ps_mask(a, tiny, _CMP_LT_OQ);
        const __m512 clamped = _mm512_mask_blend_ps(small, d, or_ps(and_ps(d, sign), tiny));
        return _mm512_div_ps(one, clamped);
    };
    const __m512 ix = G.ix = inverse(dx, ax), iy = G.iy = inverse(dy, ay),
                 iz = G.iz = inverse(dz, az);
    const __m512 down = _mm512_set1_ps(kSlackDown), up = _mm512_set1_ps(kSlackUp);
    G.nx = _mm512_mul_ps(ix, down);
    G.ny = _mm512_mul_ps(iy, down);
    G.nz = _mm512_mul_ps(iz, down);
    G.fx = _mm512_mul_ps(ix, up);
    G.fy = _mm512_mul_ps(iy, up);
    G.fz = _mm512_mul_ps(iz, up);
    const __m512 dkz = pick(G.kz, dx, dy, dz);
    G.sx = _mm512_div_ps(pick(G.kx, dx, dy, dz), dkz);
    G.sy = _mm512_div_ps(pick(G.ky, dx, dy, dz), dkz);
    G.sz = _mm512_div_ps(one, dkz);
    G.okx = pick(G.kx, G.ox, G.oy, G.oz);
    G.oky = pick(G.ky, G.ox, G.oy, G.oz);
    G.okz = pick(G.kz, G.ox, G.oy, G.oz);
    return true;
}

/// The smallest and largest of the lanes in `m` (+inf and -inf when none). (Not GCC 12's
/// _mm512_mask_reduce_*, whose header trips -Wmaybe-uninitialized.)
inline float lane_min(__m512 v, unsigned m) {
    const __m512 x =
        _mm512_mask_blend_ps(static_cast<__mmask16>(m), _mm512_set1_ps(__builtin_inff()), v);
    const __m256 a =
        _mm256_min_ps(_mm512_castps512_ps256(x),
                      _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(x), 1)));
    __m128 b = _mm_min_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
    b = _mm_min_ps(b, _mm_movehl_ps(b, b));
    b = _mm_min_ss(b, _mm_shuffle_ps(b, b, 1));
    return _mm_cvtss_f32(b);
}
inline float lane_max(__m512 v, unsigned m) {
    return -lane_min(_mm512_sub_ps(_mm512_setzero_ps(), v), m); // negation is exact
}

/// The width of the group's beam where it leaves the scene, in units of BvhView::beam_limit:
/// the largest distance of an origin from the first valid ray's, plus the largest distance of a
/// unit direction from its direction times the distance travelled. (For a row of pixels, the
/// first ray is at one end, so these are the spreads of origins and directions; measured
/// against one ray they take 3 lane reductions rather than 13.)
inline float group_beam(const Group16& G, const BvhView& bvh) {
    const unsigned m = G.valid;
    const __m512i first = _mm512_set1_epi32(__builtin_ctz(m));
    const __m512 org[3] = {G.ox, G.oy, G.oz};
    const __m512 dx = G.dx, dy = G.dy, dz = G.dz;
    const __m512 len2 = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)),
                                      _mm512_mul_ps(dz, dz));
    const __m512 rlen = _mm512_rsqrt14_ps(len2); // approximate: only a heuristic
    const __m512 unit[3] = {_mm512_mul_ps(dx, rlen), _mm512_mul_ps(dy, rlen),
                            _mm512_mul_ps(dz, rlen)};
    const __m512 sign = _mm512_set1_ps(-0.0f);
    auto from_first = [&](__m512 v) { // |v - v[first]| per lane
        return andnot_ps(sign, _mm512_sub_ps(v, _mm512_permutexvar_ps(first, v)));
    };
    __m512 width = _mm512_setzero_ps(), spread = _mm512_setzero_ps(), c2 = _mm512_setzero_ps();
    for (int k = 0; k < 3; ++k) {
        width = _mm512_max_ps(width, from_first(org[k]));
        spread = _mm512_max_ps(spread, from_first(unit[k]));
        const __m512 d = _mm512_sub_ps(org[k], _mm512_set1_ps(bvh.center[k]));
        c2 = _mm512_add_ps(c2, _mm512_mul_ps(d, d));
    }
    const __m512 reach =
        _mm512_min_ps(_mm512_mul_ps(G.tmax, _mm512_mul_ps(len2, rlen)),
                      _mm512_add_ps(_mm512_sqrt_ps(c2), _mm512_set1_ps(bvh.radius)));
    return (lane_max(width, m) + lane_max(spread, m) * lane_max(reach, m)) / bvh.beam_limit;
}

/// The interval hull of the valid lanes, for the frustum walk.
inline RayHull make_hull16(const Group16& G) {
    const unsigned m = G.valid;
    const __m512 inv[3] = {G.ix, G.iy, G.iz};
    const __m512 org[3] = {G.ox, G.oy, G.oz};
    RayHull H;
    for (int k = 0; k < 3; ++k) {
        H.o_lo[k] = _mm256_set1_ps(lane_min(org[k], m));
        H.o_hi[k] = _mm256_set1_ps(lane_max(org[k], m));
        H.i_lo[k] = _mm256_set1_ps(lane_min(inv[k], m));
        H.i_hi[k] = _mm256_set1_ps(lane_max(inv[k], m));
    }
    H.tmin = lane_min(G.tmin, m);
    return H;
}

/// hull_node_with for a group, with a mask compare.
inline unsigned hull_node(const Bvh8Node& n, const RayHull& H, const Group16& G, float t_max,
                          float near[8]) {
    return hull_node_with(n, H, G.near_off, t_max, near, [](__m256 a, __m256 b) {
        return static_cast<unsigned>(_mm256_cmp_ps_mask(a, b, _CMP_LE_OQ));
    });
}

/// Child `c`'s box against every ray of the group by the single-ray (non-robust) box test:
/// the lanes that enter it before their best hit, and their entry distances.
inline unsigned group_child(const Bvh8Node& n, int c, const Group16& G, __m512 best_t,
                            __m512& t_near) {
    const float* b = n.bounds + c;
    const __m512 tnx = _mm512_mul_ps(_mm512_sub_ps(_mm512_set1_ps(b[G.near_off[0]]), G.ox), G.nx);
    const __m512 tfx =
        _mm512_mul_ps(_mm512_sub_ps(_mm512_set1_ps(b[8 - G.near_off[0]]), G.ox), G.fx);
    const __m512 tny =
        _mm512_mul_ps(_mm512_sub_ps(_mm512_set1_ps(b[16 + G.near_off[1]]), G.oy), G.ny);
    const __m512 tfy =
        _mm512_mul_ps(_mm512_sub_ps(_mm512_set1_ps(b[24 - G.near_off[1]]), G.oy), G.fy);
    const __m512 tnz =
        _mm512_mul_ps(_mm512_sub_ps(_mm512_set1_ps(b[32 + G.near_off[2]]), G.oz), G.nz);
    const __m512 tfz =
        _mm512_mul_ps(_mm512_sub_ps(_mm512_set1_ps(b[40 - G.near_off[2]]), G.oz), G.fz);
    t_near = _mm512_max_ps(_mm512_max_ps(_mm512_max_ps(tnx, tny), tnz), G.tmin);
    const __m512 t_far = _mm512_min_ps(_mm512_min_ps(_mm512_min_ps(tfx, tfy), tfz), best_t);
    return _mm512_cmp_ps_mask(t_near, t_far, _CMP_LE_OQ);
}

/// The lanes in `zm` of the edge functions U, V, W recomputed in double from the sheared corners
/// (as WatertightKernel<float> does where a float one is exactly 0).
inline void redo_in_double(unsigned zm, __m512 ax, __m512 ay, __m512 bx, __m512 by, __m512 cx,
                           __m512 cy, __m512& U, __m512& V, __m512& W) {
    alignas(64) float axs[16], ays[16], bxs[16], bys[16], cxs[16], cys[16], us[16], vs[16], ws[16];
    _mm512_store_ps(axs, ax);
    _mm512_store_ps(ays, ay);
    _mm512_store_ps(bxs, bx);
    _mm512_store_ps(bys, by);
    _mm512_store_ps(cxs, cx);
    _mm512_store_ps(cys, cy);
    _mm512_store_ps(us, U);
    _mm512_store_ps(vs, V);
    _mm512_store_ps(ws, W);
    for (int l = 0; l < 16; ++l)
        if (zm & (1u << l))
            edge_functions_double(axs[l], ays[l], bxs[l], bys[l], cxs[l], cys[l], us[l], vs[l],
                                  ws[l]);
    U = _mm512_load_ps(us);
    V = _mm512_load_ps(vs);
    W = _mm512_load_ps(ws);
}

/// The corners of 16 ray-triangle pairs, translated to each lane's ray origin and permuted to
/// its (kx, ky, kz): a[k] is corner 0's axis k, etc.
struct Corners16 {
    __m512 a[3], b[3], c[3];
};

/// The 16 lanes' ray constants for the watertight test.
struct Rays16 {
    __m512 sx, sy, sz, tmin, tmax;
};

/// The watertight test in 16 lanes, operation for operation as WatertightKernel<float> and the
/// 4-lane packet test: the lanes of `active` that hit with t in [tmin, tmax], their t in `t`,
/// and (where some lane hits) u and v. EarlyOut: return as soon as no lane is inside the three
/// edges, which pays for coherent rays (a group's lanes pass or fail together, so the jump is
/// predicted) and not for incoherent ones (the four-ray leaf tests of streams: shadow batches
/// +3..7%, diffuse +1.5..4% without it).
template <bool EarlyOut = true>
inline unsigned watertight16(const Corners16& k, const Rays16& r, unsigned active, __m512& t,
                             __m512& u, __m512& v) {
    const __m512 ax = _mm512_sub_ps(k.a[0], _mm512_mul_ps(r.sx, k.a[2]));
    const __m512 ay = _mm512_sub_ps(k.a[1], _mm512_mul_ps(r.sy, k.a[2]));
    const __m512 bx = _mm512_sub_ps(k.b[0], _mm512_mul_ps(r.sx, k.b[2]));
    const __m512 by = _mm512_sub_ps(k.b[1], _mm512_mul_ps(r.sy, k.b[2]));
    const __m512 cx = _mm512_sub_ps(k.c[0], _mm512_mul_ps(r.sx, k.c[2]));
    const __m512 cy = _mm512_sub_ps(k.c[1], _mm512_mul_ps(r.sy, k.c[2]));
    __m512 U = _mm512_sub_ps(_mm512_mul_ps(cx, by), _mm512_mul_ps(cy, bx));
    __m512 V = _mm512_sub_ps(_mm512_mul_ps(ax, cy), _mm512_mul_ps(ay, cx));
    __m512 W = _mm512_sub_ps(_mm512_mul_ps(bx, ay), _mm512_mul_ps(by, ax));
    const __m512 zero = _mm512_setzero_ps();
    const unsigned zm =
        (static_cast<unsigned>(_mm512_cmp_ps_mask(U, zero, _CMP_EQ_OQ)) |
         _mm512_cmp_ps_mask(V, zero, _CMP_EQ_OQ) | _mm512_cmp_ps_mask(W, zero, _CMP_EQ_OQ)) &
        active;
    unsigned inside;
    if (zm) { // rare: an edge function exactly 0 in float; redo those lanes in double
        redo_in_double(zm, ax, ay, bx, by, cx, cy, U, V, W);
        const unsigned neg = static_cast<unsigned>(_mm512_cmp_ps_mask(U, zero, _CMP_LT_OQ)) |
                             _mm512_cmp_ps_mask(V, zero, _CMP_LT_OQ) |
                             _mm512_cmp_ps_mask(W, zero, _CMP_LT_OQ);
        const unsigned pos = static_cast<unsigned>(_mm512_cmp_ps_mask(U, zero, _CMP_GT_OQ)) |
                             _mm512_cmp_ps_mask(V, zero, _CMP_GT_OQ) |
                             _mm512_cmp_ps_mask(W, zero, _CMP_GT_OQ);
        inside = ~(neg & pos) & active;
    } else { // no zero: all of one sign is the same sign bit (as the 4-lane test)
        const __m512i iu = _mm512_castps_si512(U);
        const __m512i mixed = _mm512_or_si512(_mm512_xor_si512(iu, _mm512_castps_si512(V)),
                                              _mm512_xor_si512(iu, _mm512_castps_si512(W)));
        inside = _mm512_testn_epi32_mask(mixed, _mm512_set1_epi32(INT32_MIN)) & active;
    }
    if (EarlyOut && !inside)
        return 0;
    const __m512 det = _mm512_add_ps(_mm512_add_ps(U, V), W);
    const __m512 T = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(U, _mm512_mul_ps(r.sz, k.a[2])),
                                                 _mm512_mul_ps(V, _mm512_mul_ps(r.sz, k.b[2]))),
                                   _mm512_mul_ps(W, _mm512_mul_ps(r.sz, k.c[2])));
    const __m512 inv = _mm512_div_ps(_mm512_set1_ps(1.0f), det);
    t = _mm512_mul_ps(T, inv);
    const __m512 abs_det = _mm512_abs_ps(det); // 0 < |det| < inf, as WatertightKernel
    const unsigned ok = _mm512_cmp_ps_mask(abs_det, zero, _CMP_GT_OQ) &
                        _mm512_cmp_ps_mask(abs_det, _mm512_set1_ps(__builtin_inff()), _CMP_LT_OQ) &
                        _mm512_cmp_ps_mask(t, r.tmin, _CMP_GE_OQ) &
                        _mm512_cmp_ps_mask(t, r.tmax, _CMP_LE_OQ) & inside;
    if (ok) {
        u = _mm512_mul_ps(V, inv);
        v = _mm512_mul_ps(W, inv);
    }
    return ok;
}

/// One triangle (lane `tri` of `pk`) against the lanes in `active`; updates `best` where it is
/// closer (ties to the lower id) and returns those lanes.
inline unsigned group_triangle(const TriPacket4& pk, int tri, const Group16& G, unsigned active,
                               Best16& best) {
    const int axis[3] = {G.kx, G.ky, G.kz};
    const __m512 org[3] = {G.okx, G.oky, G.okz};
    Corners16 k;
    for (int i = 0; i < 3; ++i) {
        k.a[i] = _mm512_sub_ps(_mm512_set1_ps(pk.p[0][axis[i]][tri]), org[i]);
        k.b[i] = _mm512_sub_ps(_mm512_set1_ps(pk.p[1][axis[i]][tri]), org[i]);
        k.c[i] = _mm512_sub_ps(_mm512_set1_ps(pk.p[2][axis[i]][tri]), org[i]);
    }
    __m512 tt, u, v;
    const __mmask16 ok = static_cast<__mmask16>(
        watertight16(k, Rays16{G.sx, G.sy, G.sz, G.tmin, best.t}, active, tt, u, v));
    if (!ok)
        return 0;
    const __m512i prim = _mm512_set1_epi32(static_cast<int>(pk.prim[tri]));
    const __mmask16 closer = _mm512_mask_cmp_ps_mask(ok, tt, best.t, _CMP_LT_OQ) |
                             (_mm512_mask_cmp_ps_mask(ok, tt, best.t, _CMP_EQ_OQ) &
                              _mm512_cmplt_epu32_mask(prim, best.prim));
    best.t = _mm512_mask_mov_ps(best.t, closer, tt);
    best.u = _mm512_mask_mov_ps(best.u, closer, u);
    best.v = _mm512_mask_mov_ps(best.v, closer, v);
    best.prim = _mm512_mask_mov_epi32(best.prim, closer, prim);
    return closer;
}

// ---- four rays against a packet's four triangles ---------------------------------------------
// A leaf reached by only a few rays of a group or stream tests them four at a time: ray q of the
// four in lanes 4q..4q+3 against the packet's four triangles, one watertight16 per packet
// instead of one per triangle (or per ray).

/// The next (up to) four rays of `m` (not empty), taken from it: their ids in `ray` (the first
/// repeated where fewer), lane l of the result holding ray[l / 4]; `active` gets their lanes.
inline __m512i take_four(std::uint32_t& m, int ray[4], unsigned& active) {
    ray[0] = __builtin_ctz(m); // m is not empty
    m &= m - 1;
    __m512i ids = _mm512_set1_epi32(ray[0]);
    active = 0xF;
    for (int q = 1; q < 4; ++q) {
        const __mmask16 quarter = static_cast<__mmask16>(0xFu << (4 * q));
        if (m) {
            ray[q] = __builtin_ctz(m);
            m &= m - 1;
            active |= quarter;
            ids = _mm512_mask_set1_epi32(ids, quarter, ray[q]);
        } else {
            ray[q] = ray[0];
        }
    }
    return ids;
}

/// Lane l: lane (or stream column entry) ids[l] of v (16 lanes) or col (32 floats).
inline __m512 lanes_of(__m512 v, __m512i ids) {
    return _mm512_permutexvar_ps(ids, v);
}
inline __m512 lanes_of(const float* col, __m512i ids) {
    return _mm512_permutex2var_ps(_mm512_loadu_ps(col), ids, _mm512_loadu_ps(col + 16));
}
inline __m512i lanes_of(const std::int32_t* col, __m512i ids) {
    return _mm512_permutex2var_epi32(_mm512_loadu_si512(col), ids, _mm512_loadu_si512(col + 16));
}

/// The hits of one four-ray pass (lanes `ok`; t, u, v per lane) into per-ray results: the
/// closest (ties to the lower id), or for any-hit queries each ray's first in lane order.
/// Returns the rays (bits of their ids) whose result changed.
template <bool AnyHit>
inline std::uint32_t merge_four(unsigned ok, __m512 t, __m512 u, __m512 v, const int ray[4],
                                const TriPacket4& pk, float* best_t, float* best_u, float* best_v,
                                std::uint32_t* best_prim) {
    alignas(64) float ts[16], us[16], vs[16];
    _mm512_store_ps(ts, t);
    _mm512_store_ps(us, u);
    _mm512_store_ps(vs, v);
    std::uint32_t changed = 0;
    while (ok) {
        const int l = __builtin_ctz(ok);
        const int i = ray[l >> 2];
        const std::uint32_t prim = pk.prim[l & 3];
        if constexpr (AnyHit)
            ok &= ~(0xFu << (l & ~3)); // the ray's other lanes
        else
            ok &= ok - 1;
        if (AnyHit || ts[l] < best_t[i] || (ts[l] == best_t[i] && prim < best_prim[i])) {
            best_t[i] = ts[l];
            best_u[i] = us[l];
            best_v[i] = vs[l];
            best_prim[i] = prim;
            changed |= 1u << i;
        }
    }
    return changed;
}

/// The rays in `m` (not empty) against the `count` packets at `pk`, four at a time, into the
/// per-ray results best_t/u/v/prim (indexed by ray id; best_t is also each ray's t_max).
/// `rays(ids, org, r)` gives lane l the constants of ray ids[l] (origin along kx, ky, kz, and
/// the shear, t_min and t_max in `r`), `tmax(ids)` their t_max again after a hit lowered some,
/// and `corners(p, org, c)` the packet's corners,
/// translated by `org` and permuted to each lane's axes. Any-hit: a ray stops at its first hit.
/// Returns the rays whose result changed.
template <bool AnyHit, class Rays, class TMax, class Corners>
inline std::uint32_t four_ray_leaf(const TriPacket4* pk, std::uint32_t count, std::uint32_t m,
                                   Rays&& rays, TMax&& tmax, Corners&& corners, float* best_t,
                                   float* best_u, float* best_v, std::uint32_t* best_prim) {
    std::uint32_t changed = 0;
    do {
        int ray[4];
        unsigned lanes;
        const __m512i ids = take_four(m, ray, lanes);
        __m512 org[3];
        Rays16 r;
        rays(ids, org, r);
        for (std::uint32_t k = 0; k < count && lanes; ++k) {
            Corners16 c;
            corners(pk[k], org, c);
            __m512 t, u, v;
            const unsigned ok = watertight16<false>(c, r, lanes, t, u, v);
            if (!ok)
                continue;
            const std::uint32_t now =
                merge_four<AnyHit>(ok, t, u, v, ray, pk[k], best_t, best_u, best_v, best_prim);
            changed |= now;
            if constexpr (AnyHit) {
                for (int q = 0; q < 4; ++q)
                    if (now >> ray[q] & 1)
                        lanes &= ~(0xFu << (4 * q));
            } else {
                r.tmax = tmax(ids);
            }
        }
    } while (m);
    return changed;
}

/// The AVX-512 path's stream leaves: a leaf reached by two or more rays of an octant stream
/// (traverse_x86.h) tests them four at a time. Each ray keeps its own permutation (an octant
/// stream mixes dominant axes): a lane's corner coordinates come from the packet's 12 floats of
/// that corner by one permute with the lane's axis indices (diffuse batches: the bunny +3..5%,
/// the engine +2%, the others within 1%).
struct StreamOps : Ops {
    /// The rays in `m` (two or more, none in `done`) against the `count` packets at `pk`, as
    /// trace_stream's own leaf loop: lowers s.t_max and sets best_u/v/prim where a hit is
    /// closer, or for any-hit queries records a ray's first hit and adds it to `done`.
    template <bool AnyHit>
    static void stream_leaf(const TriPacket4* pk, std::uint32_t count, StreamRays& s,
                            std::uint32_t m, float* best_u, float* best_v, std::uint32_t* best_prim,
                            std::uint32_t& done) {
        const __m512i tri = _mm512_set_epi32(3, 2, 1, 0, 3, 2, 1, 0, 3, 2, 1, 0, 3, 2, 1, 0);
        __m512i axis[3];
        auto rays = [&](__m512i ids, __m512 org[3], Rays16& r) {
            for (int i = 0; i < 3; ++i) {
                org[i] = lanes_of(s.ok[i], ids);
                axis[i] = _mm512_add_epi32(lanes_of(s.axis4[i], ids), tri);
            }
            r.sx = lanes_of(s.shear[0], ids);
            r.sy = lanes_of(s.shear[1], ids);
            r.sz = lanes_of(s.shear[2], ids);
            r.tmin = lanes_of(s.t_min, ids);
            r.tmax = lanes_of(s.t_max, ids);
        };
        auto tmax = [&](__m512i ids) { return lanes_of(s.t_max, ids); };
        auto corners = [&](const TriPacket4& p, const __m512 org[3], Corners16& c) {
            // A corner's 12 floats (x, y, z of four triangles) and the 4 after them, which no
            // index selects (the next corner's, or the ids: inside the packet).
            const __m512 pa = _mm512_loadu_ps(&p.p[0][0][0]), pb = _mm512_loadu_ps(&p.p[1][0][0]),
                         pc = _mm512_loadu_ps(&p.p[2][0][0]);
            for (int i = 0; i < 3; ++i) {
                c.a[i] = _mm512_sub_ps(_mm512_permutexvar_ps(axis[i], pa), org[i]);
                c.b[i] = _mm512_sub_ps(_mm512_permutexvar_ps(axis[i], pb), org[i]);
                c.c[i] = _mm512_sub_ps(_mm512_permutexvar_ps(axis[i], pc), org[i]);
            }
        };
        const std::uint32_t changed = four_ray_leaf<AnyHit>(pk, count, m, rays, tmax, corners,
                                                            s.t_max, best_u, best_v, best_prim);
        if constexpr (AnyHit)
            done |= changed;
    }
};

/// A leaf's packets against the few rays of a group in `active`, four at a time (in the 16-ray
/// group test, below, each triangle costs a pass over 16 lanes however few rays are live); as
/// group_leaf. One permutation for the group: each corner axis is broadcast per 128-bit block.
template <bool AnyHit>
inline unsigned group_leaf_few(const BvhView& bvh, std::uint32_t ref, const Group16& G,
                               unsigned active, Best16& best) {
    BestLanes b(best);
    const int axis[3] = {G.kx, G.ky, G.kz};
    auto rays = [&](__m512i ids, __m512 org[3], Rays16& r) {
        org[0] = lanes_of(G.okx, ids);
        org[1] = lanes_of(G.oky, ids);
        org[2] = lanes_of(G.okz, ids);
        r.sx = lanes_of(G.sx, ids);
        r.sy = lanes_of(G.sy, ids);
        r.sz = lanes_of(G.sz, ids);
        r.tmin = lanes_of(G.tmin, ids);
        r.tmax = lanes_of(_mm512_load_ps(b.t), ids);
    };
    auto tmax = [&](__m512i ids) { return lanes_of(_mm512_load_ps(b.t), ids); };
    auto corners = [&](const TriPacket4& p, const __m512 org[3], Corners16& c) {
        for (int i = 0; i < 3; ++i) {
            c.a[i] = _mm512_sub_ps(_mm512_broadcast_f32x4(_mm_load_ps(p.p[0][axis[i]])), org[i]);
            c.b[i] = _mm512_sub_ps(_mm512_broadcast_f32x4(_mm_load_ps(p.p[1][axis[i]])), org[i]);
            c.c[i] = _mm512_sub_ps(_mm512_broadcast_f32x4(_mm_load_ps(p.p[2][axis[i]])), org[i]);
        }
    };
    const std::uint32_t changed =
        four_ray_leaf<AnyHit>(bvh.packets + (ref & ((1u << 27) - 1)), ((ref >> 27) & 0xFu) + 1,
                              active, rays, tmax, corners, b.t, b.u, b.v, b.prim);
    if (changed)
        b.store(best);
    return changed;
}

/// A leaf's triangles against the lanes in `active`; returns the lanes whose best hit changed.
/// Any-hit: stops at the first hit of every lane.
template <bool AnyHit>
inline unsigned group_leaf(const BvhView& bvh, std::uint32_t ref, const Group16& G, unsigned active,
                           Best16& best) {
    if (__builtin_popcount(active) <= kFewLanes)
        return group_leaf_few<AnyHit>(bvh, ref, G, active, best);
    const std::uint32_t first = ref & ((1u << 27) - 1);
    const std::uint32_t count = ((ref >> 27) & 0xFu) + 1;
    unsigned changed = 0;
    for (std::uint32_t k = 0; k < count; ++k) {
        const TriPacket4& pk = bvh.packets[first + k];
        for (int tri = 0; tri < 4; ++tri) {
            if (pk.prim[tri] == kInvalidPrim)
                continue;
            const unsigned hit = group_triangle(pk, tri, G, active, best);
            changed |= hit;
            if constexpr (AnyHit) {
                active &= ~hit;
                if (!active)
                    return changed;
            }
        }
    }
    return changed;
}

/// The frustum walk of a group with a narrow beam, for closest hits. (For any-hit queries it
/// measured slower than the packet walk: 2.3x slower on a dense triangle soup, as the group
/// cannot follow each ray's own way down to its first hit.)
void trace_hull16(const BvhView& bvh, const Group16& G, const RayHull& H, Best16& best) {
    const unsigned active = G.valid;
    walk_hull(
        bvh, lane_max(best.t, active),
        [&](const Bvh8Node& node, float far, float dist[8]) {
            return hull_node(node, H, G, far, dist);
        },
        [&](std::uint32_t ref, float far) {
            return group_leaf<false>(bvh, ref, G, active, best) ? lane_max(best.t, active) : far;
        });
}

/// Continues the lanes in `lanes` as single-ray walks from `from`, merging their results.
template <class Ops, bool AnyHit>
void finish_single(const BvhView& bvh, const Ray* rays, std::uint32_t from, unsigned lanes,
                   Best16& best) {
    BestLanes b(best);
    while (lanes) {
        const int l = __builtin_ctz(lanes);
        lanes &= lanes - 1;
        float r[8];
        __builtin_memcpy(r, &rays[l], sizeof r);
        Walker<Ops> w;
        typename Ops::RayRegs regs;
        if (!w.resume(r, from, b.t[l], b.u[l], b.v[l], b.prim[l], regs))
            continue;
        while (w.template step<AnyHit, false, false>(bvh, nullptr, regs)) {
        }
        b.t[l] = w.best_t;
        b.u[l] = w.best_u;
        b.v[l] = w.best_v;
        b.prim[l] = w.best_prim;
    }
    b.store(best);
}

struct GroupEntry {
    std::uint32_t ref;
    std::uint32_t mask;
    float dist; // the smallest entry distance of its lanes
};

/// The packet walk of a coherent group with a wide beam.
template <class Ops, bool AnyHit>
void trace_packet16(const BvhView& bvh, const Ray* rays, const Group16& G, Best16& best,
                    int single_below) {
    unsigned done = 0; // any-hit lanes that have their hit
    GroupEntry stack[kStackSize];
    alignas(64) float near[kStackSize][16]; // the lanes' entry distances of each stack entry
    int sp = 0;
    std::uint32_t ref = bvh.root;
    unsigned mask = G.valid;
    // The lanes' box constants as a stream's columns, for nodes reached by few lanes: each
    // lane then tests the node's eight boxes at once (stream_node) instead of each box
    // costing a pass over all sixteen lanes.
    StreamRays S;
    _mm512_storeu_ps(S.org[0], G.ox);
    _mm512_storeu_ps(S.org[1], G.oy);
    _mm512_storeu_ps(S.org[2], G.oz);
    _mm512_storeu_ps(S.inv_near[0], G.nx);
    _mm512_storeu_ps(S.inv_near[1], G.ny);
    _mm512_storeu_ps(S.inv_near[2], G.nz);
    _mm512_storeu_ps(S.inv_far[0], G.fx);
    _mm512_storeu_ps(S.inv_far[1], G.fy);
    _mm512_storeu_ps(S.inv_far[2], G.fz);
    _mm512_storeu_ps(S.t_min, G.tmin);
    for (;;) {
        if (__builtin_popcount(mask) < single_below) {
            finish_single<Ops, AnyHit>(bvh, rays, ref, mask, best);
            if constexpr (AnyHit)
                done |= _mm512_cmpneq_epu32_mask(best.prim, _mm512_set1_epi32(-1)) & mask;
        } else if (ref & kLeafBit) {
            const unsigned changed = group_leaf<AnyHit>(bvh, ref, G, mask, best);
            if constexpr (AnyHit) {
                done |= changed;
                if (done == G.valid)
                    return;
            }
        } else {
            // The entered children nearest last, with their lanes and the lanes' entry
            // distances: each box against all 16 lanes, or (at most kFewLanes live) each live
            // lane against the eight boxes, whose entries then keep the nearest lane's distance
            // for all (a lower bound, so the pop test stays conservative).
            const Bvh8Node& node = node_at(bvh, ref);
            GroupEntry kids[8];
            __m512 kid_near[8];
            int nk = 0;
            auto add = [&](int c, unsigned m, float dist, __m512 t_near) {
                const GroupEntry e{node.child[c].bits, m, dist};
                int j = nk++;
                if constexpr (!AnyHit)
                    while (j > 0 && kids[j - 1].dist < e.dist) {
                        kids[j] = kids[j - 1];
                        kid_near[j] = kid_near[j - 1];
                        --j;
                    }
                kids[j] = e;
                kid_near[j] = t_near;
            };
            if (__builtin_popcount(mask) <= kFewLanes) {
                _mm512_storeu_ps(S.t_max, best.t);
                __m256 dist;
                alignas(32) std::uint32_t child_rays[8];
                alignas(32) float child_dist[8];
                _mm256_store_si256(reinterpret_cast<__m256i*>(child_rays),
                                   stream_node<!AnyHit>(node, S, G.near_off, mask, &dist));
                if constexpr (!AnyHit)
                    _mm256_store_ps(child_dist, dist);
                for (int c = 0; c < 8; ++c)
                    if (child_rays[c]) {
                        const float d = AnyHit ? 0.0f : child_dist[c];
                        add(c, child_rays[c], d, _mm512_set1_ps(d));
                    }
            } else {
                for (int c = 0; c < 8; ++c) {
                    if (node.child[c].bits == kEmptyRef)
                        continue;
                    __m512 t_near;
                    const unsigned m = group_child(node, c, G, best.t, t_near) & mask;
                    if (m)
                        add(c, m, AnyHit ? 0.0f : lane_min(t_near, m), t_near);
                }
            }
            if (nk > 0) {
                for (int i = 0; i + 1 < nk; ++i) {
                    if constexpr (!AnyHit)
                        _mm512_store_ps(near[sp], kid_near[i]);
                    stack[sp++] = kids[i];
                }
                ref = kids[nk - 1].ref;
                mask = kids[nk - 1].mask;
                continue;
            }
        }
        // Pop the next entry that a live ray can still reach before its best hit.
        for (;;) {
            if (sp == 0)
                return;
            --sp;
            unsigned m = stack[sp].mask & ~done;
            if constexpr (!AnyHit)
                m &= _mm512_cmp_ps_mask(_mm512_load_ps(near[sp]), best.t, _CMP_LE_OQ);
            if (m) {
                ref = stack[sp].ref;
                mask = m;
                break;
            }
        }
    }
}

/// Writes a group's results to hits[0..16) (lanes without a hit, or without a valid ray: t =
/// inf, u = v = 0, no prim) by a register transpose into four 4-hit stores.
inline void store_hits16(const Best16& best, unsigned valid, Hit* hits) {
    static_assert(sizeof(Hit) == 16);
    const __mmask16 hit = static_cast<__mmask16>(
        valid &
        _mm512_cmpneq_epu32_mask(best.prim, _mm512_set1_epi32(static_cast<int>(kInvalidPrim))));
    const __m512 t = _mm512_mask_blend_ps(hit, _mm512_set1_ps(__builtin_inff()), best.t);
    const __m512 u = _mm512_maskz_mov_ps(hit, best.u);
    const __m512 v = _mm512_maskz_mov_ps(hit, best.v);
    const __m512 p = _mm512_castsi512_ps(
        _mm512_mask_blend_epi32(hit, _mm512_set1_epi32(static_cast<int>(kInvalidPrim)), best.prim));
    // Within each 128-bit block (rays 4b..4b+3): x[j] holds ray 4b+j's t, u, v, prim.
    const __m512d tu_lo = _mm512_castps_pd(_mm512_unpacklo_ps(t, u)),
                  tu_hi = _mm512_castps_pd(_mm512_unpackhi_ps(t, u)),
                  vp_lo = _mm512_castps_pd(_mm512_unpacklo_ps(v, p)),
                  vp_hi = _mm512_castps_pd(_mm512_unpackhi_ps(v, p));
    const __m512 x0 = _mm512_castpd_ps(_mm512_unpacklo_pd(tu_lo, vp_lo)),
                 x1 = _mm512_castpd_ps(_mm512_unpackhi_pd(tu_lo, vp_lo)),
                 x2 = _mm512_castpd_ps(_mm512_unpacklo_pd(tu_hi, vp_hi)),
                 x3 = _mm512_castpd_ps(_mm512_unpackhi_pd(tu_hi, vp_hi));
    // Gather block b of x0..x3 into one register: rays 4b..4b+3 in order.
    const __m512 a01 = _mm512_shuffle_f32x4(x0, x1, _MM_SHUFFLE(1, 0, 1, 0)),
                 a23 = _mm512_shuffle_f32x4(x2, x3, _MM_SHUFFLE(1, 0, 1, 0)),
                 b01 = _mm512_shuffle_f32x4(x0, x1, _MM_SHUFFLE(3, 2, 3, 2)),
                 b23 = _mm512_shuffle_f32x4(x2, x3, _MM_SHUFFLE(3, 2, 3, 2));
    float* out = reinterpret_cast<float*>(hits);
    _mm512_storeu_ps(out, _mm512_shuffle_f32x4(a01, a23, _MM_SHUFFLE(2, 0, 2, 0)));
    _mm512_storeu_ps(out + 16, _mm512_shuffle_f32x4(a01, a23, _MM_SHUFFLE(3, 1, 3, 1)));
    _mm512_storeu_ps(out + 32, _mm512_shuffle_f32x4(b01, b23, _MM_SHUFFLE(2, 0, 2, 0)));
    _mm512_storeu_ps(out + 48, _mm512_shuffle_f32x4(b01, b23, _MM_SHUFFLE(3, 1, 3, 1)));
}

/// Sixteen rays as one group when they are coherent (and, for any-hit queries, their beam is
/// narrow enough); false, with nothing traced, otherwise.
template <class Ops>
bool trace_group16(const BvhView& bvh, const Ray* rays, Hit* hits, Query q) {
    Group16 G;
    if (!make_group16(rays, G))
        return false;
    Best16 best{_mm512_mask_blend_ps(static_cast<__mmask16>(G.valid), _mm512_setzero_ps(), G.tmax),
                _mm512_setzero_ps(), _mm512_setzero_ps(),
                _mm512_set1_epi32(static_cast<int>(kInvalidPrim))};
    const float beam = group_beam(G, bvh);
    if (q == Query::Closest && beam <= 1.0f)
        trace_hull16(bvh, G, make_hull16(G), best);
    else if (q == Query::AnyHit && !(beam <= any_hit_packet_beam(bvh)))
        return false;
    else if (q == Query::AnyHit)
        trace_packet16<Ops, true>(bvh, rays, G, best, kSingleBelow);
    else
        trace_packet16<Ops, false>(bvh, rays, G, best,
                                   beam > kWideBeam ? kSingleBelowWide : kSingleBelow);
    store_hits16(best, G.valid, hits);
    return true;
}

/// A batch: 16-ray groups where the rays are coherent; groups of one octant and permutation
/// that still cannot be one (a ray with t_min < 0, say) take the AVX2 file's 8-ray packets for
/// their closest hits; all other rays are gathered, a thousand at a time, into octant streams
/// (traverse_x86.h), which measured 1.35-1.6x the single-ray rate on the benchmark's shadow
/// rays and 1.03-1.57x on its diffuse bounces, or for their closest hits into interleaved
/// single-ray walks where those are faster (trace_incoherent: 1.25-1.4x on the terrain).
template <class Ops>
void trace_range_groups(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                        Query q) {
    if (bvh.root == kEmptyRef || count < 16) {
        traverse_avx2(bvh, rays, hits, count, q);
        return;
    }
    constexpr std::size_t kChunk = 1024;
    std::uint32_t rest[kChunk];
    // Any-hit groups whose first and last origins lie farther apart along some axis than the
    // widest beam a packet walk takes have at least that beam (group_beam), so they go to the
    // streams without the group's set-up.
    const float packet_width = any_hit_packet_beam(bvh) * bvh.beam_limit;
    for (std::size_t c = 0; c < count; c += kChunk) {
        const std::size_t end = c + kChunk < count ? c + kChunk : count;
        std::size_t n_rest = 0;
        std::size_t i = c;
        for (; i + 16 <= end; i += 16) {
            // Incoherent rays (diffuse bounces) mostly differ in octant already at the first,
            // middle or last ray: those skip the vector set-up.
            const int key = coherence_key(rays[i]);
            bool mixed = key != coherence_key(rays[i + 7]) || key != coherence_key(rays[i + 15]);
            if (q == Query::AnyHit && !mixed) {
                const auto &a = rays[i].org, &b = rays[i + 15].org;
                mixed = abs_f(b.x - a.x) > packet_width || abs_f(b.y - a.y) > packet_width ||
                        abs_f(b.z - a.z) > packet_width;
            }
            if (!mixed && trace_group16<Ops>(bvh, rays + i, hits + i, q))
                continue;
            if (q == Query::Closest && !mixed)
                traverse_avx2(bvh, rays + i, hits + i, 16, q);
            else if (q == Query::Closest && similar_directions(rays[i], rays[i + 15]))
                trace_range<Ops>(bvh, rays + i, hits + i, 16, q); // see similar_directions
            else
                for (std::uint32_t l = 0; l < 16; ++l)
                    rest[n_rest++] = static_cast<std::uint32_t>(i - c) + l;
        }
        for (; i < end; ++i) // the last few rays
            rest[n_rest++] = static_cast<std::uint32_t>(i - c);
        if (n_rest)
            trace_incoherent<StreamOps, Ops>(bvh, rays + c, hits + c, rest, n_rest, q);
    }
}

} // namespace

void traverse_avx512(const BvhView& bvh, const Ray* rays, Hit* hits, std::size_t count,
                     Query q) noexcept {
    trace_range_groups<Ops>(bvh, rays, hits, count, q);
}

Hit trace_one_avx512(const BvhView& bvh, const Ray& ray, Query q) noexcept {
    return trace_single<Ops>(bvh, ray, q);
}

} // namespace tritrace::detail
