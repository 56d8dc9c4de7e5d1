// SPDX-License-Identifier: MIT
// Private to bench/node_width8.cpp and node_width16.cpp: one walk for any node width, and what it
// shares between the widths (the set-up and the library's 4-triangle watertight test). In an
// unnamed namespace: the two files are compiled for different instruction sets, and neither may
// link the other's copies.
#pragma once

#include "node_width.h"

#include <immintrin.h>

#include <cmath>
#include <cstdint>
#include <utility>

namespace tritrace::bench {

namespace {

constexpr float kSlackDown = 1.0f - 1.0f / (1 << 20); // as the library's walks (traverse_impl.h)
constexpr float kSlackUp = 1.0f + 1.0f / (1 << 20);
constexpr std::uint32_t kLeafBit = NodeRef::kLeafBit;

/// What the walk needs of a ray: setup_ray's values (traverse_impl.h) for t_min >= 0.
struct Setup {
    float org[3], inv_near[3], inv_far[3];
    int sign[3]; // 1 where the direction is negative
    std::ptrdiff_t off[3];
    float sx, sy, sz, t_min, t_max;
};

bool setup(const Ray& r, Setup& s) {
    if (!is_valid(r) || !(r.t_min >= 0))
        return false;
    for (int k = 0; k < 3; ++k) {
        float d = r.dir[k];
        const bool neg = std::signbit(d);
        if (d != 0 && std::fabs(d) < 1e-30f)
            d = neg ? -1e-30f : 1e-30f;
        const float inv = 1.0f / d;
        s.org[k] = r.org[k];
        s.inv_near[k] = inv * kSlackDown;
        s.inv_far[k] = inv * kSlackUp;
        s.sign[k] = neg ? 1 : 0;
    }
    const float ax = std::fabs(r.dir.x), ay = std::fabs(r.dir.y), az = std::fabs(r.dir.z);
    const int kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
    if (r.dir[kz] < 0)
        std::swap(kx, ky);
    s.sx = r.dir[kx] / r.dir[kz];
    s.sy = r.dir[ky] / r.dir[kz];
    s.sz = 1.0f / r.dir[kz];
    s.off[0] = kx * 16;
    s.off[1] = ky * 16;
    s.off[2] = kz * 16;
    s.t_min = r.t_min;
    s.t_max = r.t_max;
    return true;
}

/// The watertight tests' fallback: in the lanes of `lanes`, U, V, W (rows 6-8 of `f`) again in
/// double from the sheared corners ax, ay, bx, by, cx, cy (rows 0-5), as the library does.
template <int N>
void edge_functions_double(float (&f)[9][N], unsigned lanes) {
    for (int l = 0; l < N; ++l)
        if (lanes & (1u << l)) {
            const double dax = f[0][l], day = f[1][l], dbx = f[2][l], dby = f[3][l], dcx = f[4][l],
                         dcy = f[5][l];
            f[6][l] = static_cast<float>(dcx * dby - dcy * dbx);
            f[7][l] = static_cast<float>(dax * dcy - day * dcx);
            f[8][l] = static_cast<float>(dbx * day - dby * dax);
        }
}

/// The library's rule for the hits of one leaf test (bit l of `m`: lane l hit at t[l]): the
/// closest, ties to the lower id; true when an any-hit walk is over.
template <bool AnyHit>
bool take_hits(unsigned m, const float* t, const float* u, const float* v,
               const std::uint32_t* prim, float& best_t, Hit& hit) {
    while (m) {
        const int l = __builtin_ctz(m);
        m &= m - 1;
        if (t[l] < best_t || (t[l] == best_t && prim[l] < hit.prim)) {
            best_t = t[l];
            hit = {t[l], u[l], v[l], prim[l]};
            if constexpr (AnyHit)
                return true;
        }
    }
    return false;
}

/// The library's 4-lane watertight test (X86PacketOps::packet), operation for operation.
unsigned packet_test(const TriPacket4& p, const Setup& s, float t_max, float t[4], float u[4],
                     float v[4]) {
    const char* base = reinterpret_cast<const char*>(p.p);
    auto at = [base](std::ptrdiff_t o) {
        return _mm_load_ps(reinterpret_cast<const float*>(base + o));
    };
    constexpr std::ptrdiff_t kCorner = sizeof p.p[0];
    const __m128 okx = _mm_set1_ps(s.org[s.off[0] / 16]), oky = _mm_set1_ps(s.org[s.off[1] / 16]),
                 okz = _mm_set1_ps(s.org[s.off[2] / 16]);
    const __m128 sx = _mm_set1_ps(s.sx), sy = _mm_set1_ps(s.sy), sz = _mm_set1_ps(s.sz);
    __m128 a[3][3]; // corner, permuted axis
    for (int c = 0; c < 3; ++c) {
        a[c][0] = _mm_sub_ps(at(c * kCorner + s.off[0]), okx);
        a[c][1] = _mm_sub_ps(at(c * kCorner + s.off[1]), oky);
        a[c][2] = _mm_sub_ps(at(c * kCorner + s.off[2]), okz);
    }
    const __m128 ax = _mm_sub_ps(a[0][0], _mm_mul_ps(sx, a[0][2]));
    const __m128 ay = _mm_sub_ps(a[0][1], _mm_mul_ps(sy, a[0][2]));
    const __m128 bx = _mm_sub_ps(a[1][0], _mm_mul_ps(sx, a[1][2]));
    const __m128 by = _mm_sub_ps(a[1][1], _mm_mul_ps(sy, a[1][2]));
    const __m128 cx = _mm_sub_ps(a[2][0], _mm_mul_ps(sx, a[2][2]));
    const __m128 cy = _mm_sub_ps(a[2][1], _mm_mul_ps(sy, a[2][2]));
    __m128 U = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
    __m128 V = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
    __m128 W = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
    const __m128 zero = _mm_setzero_ps();
    const int zm = _mm_movemask_ps(
        _mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(U, zero), _mm_cmpeq_ps(V, zero)), _mm_cmpeq_ps(W, zero)));
    __m128 outside;
    if (zm) { // an edge function exactly 0 in float: those lanes again in double
        alignas(16) float f[9][4];
        const __m128 regs[9] = {ax, ay, bx, by, cx, cy, U, V, W};
        for (int i = 0; i < 9; ++i)
            _mm_store_ps(f[i], regs[i]);
        edge_functions_double(f, static_cast<unsigned>(zm));
        U = _mm_load_ps(f[6]);
        V = _mm_load_ps(f[7]);
        W = _mm_load_ps(f[8]);
        const __m128 neg = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(U, zero), _mm_cmplt_ps(V, zero)),
                                     _mm_cmplt_ps(W, zero));
        const __m128 pos = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(U, zero), _mm_cmpgt_ps(V, zero)),
                                     _mm_cmpgt_ps(W, zero));
        outside = _mm_and_ps(neg, pos);
    } else {
        outside = _mm_or_ps(_mm_xor_ps(U, V), _mm_xor_ps(U, W));
    }
    if (_mm_movemask_ps(outside) == 0xF)
        return 0;
    const __m128 det = _mm_add_ps(_mm_add_ps(U, V), W);
    const __m128 T = _mm_add_ps(
        _mm_add_ps(_mm_mul_ps(U, _mm_mul_ps(sz, a[0][2])), _mm_mul_ps(V, _mm_mul_ps(sz, a[1][2]))),
        _mm_mul_ps(W, _mm_mul_ps(sz, a[2][2])));
    const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), det);
    const __m128 tt = _mm_mul_ps(T, inv);
    const __m128 abs_det = _mm_andnot_ps(_mm_set1_ps(-0.0f), det);
    __m128 ok =
        _mm_andnot_ps(outside, _mm_and_ps(_mm_cmpgt_ps(abs_det, zero),
                                          _mm_cmplt_ps(abs_det, _mm_set1_ps(__builtin_inff()))));
    ok = _mm_and_ps(ok, _mm_and_ps(_mm_cmpge_ps(tt, _mm_set1_ps(s.t_min)),
                                   _mm_cmple_ps(tt, _mm_set1_ps(t_max))));
    const unsigned mask = static_cast<unsigned>(_mm_movemask_ps(ok));
    if (mask) {
        _mm_storeu_ps(t, tt);
        _mm_storeu_ps(u, _mm_mul_ps(V, inv));
        _mm_storeu_ps(v, _mm_mul_ps(W, inv));
    }
    return mask;
}

/// W floats as a GCC vector (a dependent vector_size is not honoured in a template's typedef).
template <int W>
struct FloatVec;
template <>
struct FloatVec<4> {
    typedef float type __attribute__((vector_size(16)));
};
template <>
struct FloatVec<8> {
    typedef float type __attribute__((vector_size(32)));
};
template <>
struct FloatVec<16> {
    typedef float type __attribute__((vector_size(64)));
};

/// The box test of a node of W children laid out as the library's (bounds[2 * W * axis + i]
/// child i's lower bound, bounds[2 * W * axis + W + i] its upper), with the library's operations
/// in W lanes: in SSE, AVX or AVX-512 registers by the width and the file's instruction set.
/// Bit i set when child i's box overlaps [t_min, t_max], dist[i] its entry.
template <class NodeT, int W>
struct Boxes {
    using Node = NodeT;
    static constexpr int kWidth = W;
    using V = typename FloatVec<W>::type;

    static V load(const float* p) {
        V v;
        __builtin_memcpy(&v, p, sizeof v);
        return v;
    }

    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[W]) {
        V t_near = V{} + s.t_min, t_far = V{} + t_max;
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 2 * W * k + W * s.sign[k]; // the near planes
            const float* hi = n.bounds + 2 * W * k + W - W * s.sign[k];
            const V a = (load(lo) - s.org[k]) * s.inv_near[k];
            const V b = (load(hi) - s.org[k]) * s.inv_far[k];
            t_near = a > t_near ? a : t_near; // maxps / minps, NaN giving the second operand
            t_far = b < t_far ? b : t_far;
        }
        __builtin_memcpy(dist, &t_near, sizeof t_near);
        if constexpr (W == 4)
            return static_cast<unsigned>(_mm_movemask_ps(_mm_cmple_ps(
                __builtin_bit_cast(__m128, t_near), __builtin_bit_cast(__m128, t_far))));
        else if constexpr (W == 8)
            return static_cast<unsigned>(
                _mm256_movemask_ps(_mm256_cmp_ps(__builtin_bit_cast(__m256, t_near),
                                                 __builtin_bit_cast(__m256, t_far), _CMP_LE_OQ)));
        else
            return _mm512_cmp_ps_mask(__builtin_bit_cast(__m512, t_near),
                                      __builtin_bit_cast(__m512, t_far), _CMP_LE_OQ);
    }
};

/// The library's leaves: runs of 4-triangle packets, each tested by packet_test. True when an
/// any-hit walk is over.
struct PacketLeaves {
    const TriPacket4* packets;

    template <bool AnyHit, bool Count>
    bool test(NodeRef leaf, const Setup& s, float& best_t, Hit& hit, Counts* counts) const {
        for (std::uint32_t k = 0; k < leaf.packet_count(); ++k) {
            const TriPacket4& pk = packets[leaf.first_packet() + k];
            if constexpr (Count)
                ++counts->packets;
            float t[4], u[4], v[4];
            const unsigned m = packet_test(pk, s, best_t, t, u, v);
            if (take_hits<AnyHit>(m, t, u, v, pk.prim, best_t, hit))
                return true;
        }
        return false;
    }
};

/// One ray through the tree, nearest child first; the library's rules for hits (closest, ties
/// to the lower id; any-hit: the first). With Count, the node and packet visits.
template <class Boxes, bool AnyHit, bool Count, class Leaves>
Hit walk(const typename Boxes::Node* nodes, const Leaves& leaves, NodeRef root, const Ray& ray,
         Counts* counts) {
    Hit hit;
    Setup s;
    if (root.empty() || !setup(ray, s))
        return hit;
    struct Entry {
        std::uint32_t ref;
        float dist;
    };
    Entry stack[1024];
    int sp = 0;
    float best_t = s.t_max;
    std::uint32_t ref = root.bits;
    for (;;) {
        if (ref & kLeafBit) {
            if (leaves.template test<AnyHit, Count>(NodeRef{ref}, s, best_t, hit, counts))
                return hit;
        } else {
            const auto& node = nodes[NodeRef{ref}.node()]; // (the same division for every width)
            if constexpr (Count)
                ++counts->nodes;
            float dist[Boxes::kWidth];
            unsigned m = Boxes::test(node, s, best_t, dist);
            const int base = sp;
            while (m) { // far to near, so that the nearest is popped first
                const int i = __builtin_ctz(m);
                m &= m - 1;
                const Entry e{node.child[i].bits, dist[i]};
                int j = sp++;
                while (j > base && stack[j - 1].dist < e.dist) {
                    stack[j] = stack[j - 1];
                    --j;
                }
                stack[j] = e;
            }
        }
        for (;;) {
            if (sp == 0)
                return hit;
            const Entry& e = stack[--sp];
            if (AnyHit || e.dist <= best_t) {
                ref = e.ref;
                break;
            }
        }
    }
}

/// walk() for query `q`, counting the visits into `counts` when it is not null.
template <class Boxes, class Leaves>
Hit walk_query(const typename Boxes::Node* nodes, const Leaves& leaves, NodeRef root,
               const Ray& ray, Query q, Counts* counts) {
    const bool any = q == Query::AnyHit;
    if (counts)
        return any ? walk<Boxes, true, true>(nodes, leaves, root, ray, counts)
                   : walk<Boxes, false, true>(nodes, leaves, root, ray, counts);
    return any ? walk<Boxes, true, false>(nodes, leaves, root, ray, nullptr)
               : walk<Boxes, false, false>(nodes, leaves, root, ray, nullptr);
}

} // namespace
} // namespace tritrace::bench
