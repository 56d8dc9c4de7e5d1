// SPDX-License-Identifier: MIT
// node_width's 4- and 8-wide walks (compiled for AVX2; called only where the CPU has it).
#include "node_width_walk.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace tritrace::bench {

namespace {

/// Four children, laid out as Boxes expects: bounds[8 * axis + i] child i's lower bound,
/// bounds[8 * axis + 4 + i] its upper.
struct alignas(16) Bvh4Node {
    float bounds[24];
    NodeRef child[4];
};
static_assert(sizeof(Bvh4Node) == 112);

/// The 8-wide nodes of a tree built with max_children = 4, as 4-wide nodes (same indices).
std::vector<Bvh4Node> to_4_wide(const Bvh& bvh) {
    std::vector<Bvh4Node> out(bvh.nodes().size());
    for (std::size_t n = 0; n < out.size(); ++n) {
        const Bvh8Node& src = bvh.nodes()[n];
        for (int i = 4; i < 8; ++i)
            if (!src.child[i].empty())
                throw std::runtime_error("node_width: a node has more than 4 children");
        for (int k = 0; k < 3; ++k)
            for (int i = 0; i < 4; ++i) {
                out[n].bounds[8 * k + i] = src.lo(k, i);
                out[n].bounds[8 * k + 4 + i] = src.hi(k, i);
            }
        for (int i = 0; i < 4; ++i)
            out[n].child[i] = src.child[i];
    }
    return out;
}

using Boxes4 = Boxes<Bvh4Node, 4>;
using Boxes8 = Boxes<Bvh8Node, 8>;

/// A leaf whose triangles share at most 8 distinct vertices, each stored once (axis by axis),
/// with each triangle's corners as indices into them: the watertight test shears each vertex
/// once, then gathers the corners of all (up to 8) triangles into 8 lanes. 160 bytes, against
/// 160 or 320 for the leaf's one or two packets.
struct alignas(32) IndexedLeaf {
    float v[3][8];
    std::uint8_t corner[3][8];
    std::uint32_t prim[8];
    std::uint32_t count;
};
static_assert(sizeof(IndexedLeaf) == 160);

/// Leaves of an 8-wide tree in the indexed form where they fit (at most 8 triangles and 8
/// distinct vertices), else the library's packets.
struct IndexedLeaves {
    const TriPacket4* packets;
    std::vector<std::uint32_t> by_first_packet; // index into `leaves`, or kNone
    std::vector<IndexedLeaf> leaves;
    static constexpr std::uint32_t kNone = 0xFFFFFFFFu;

    /// The watertight test of one ray against leaf `L`'s triangles in 8 lanes, with every
    /// vertex's sheared coordinates as the packet test computes them (so the same bits).
    static unsigned test8(const IndexedLeaf& L, const Setup& s, float t_max, float t[8], float u[8],
                          float v[8]) {
        const int kx = static_cast<int>(s.off[0] / 16), ky = static_cast<int>(s.off[1] / 16),
                  kz = static_cast<int>(s.off[2] / 16);
        const __m256 a_kx = _mm256_sub_ps(_mm256_load_ps(L.v[kx]), _mm256_set1_ps(s.org[kx]));
        const __m256 a_ky = _mm256_sub_ps(_mm256_load_ps(L.v[ky]), _mm256_set1_ps(s.org[ky]));
        const __m256 a_kz = _mm256_sub_ps(_mm256_load_ps(L.v[kz]), _mm256_set1_ps(s.org[kz]));
        const __m256 X = _mm256_sub_ps(a_kx, _mm256_mul_ps(_mm256_set1_ps(s.sx), a_kz));
        const __m256 Y = _mm256_sub_ps(a_ky, _mm256_mul_ps(_mm256_set1_ps(s.sy), a_kz));
        __m256 cx[3], cy[3], cz[3];
        for (int c = 0; c < 3; ++c) {
            const __m256i idx = _mm256_cvtepu8_epi32(
                _mm_loadl_epi64(reinterpret_cast<const __m128i*>(L.corner[c])));
            cx[c] = _mm256_permutevar8x32_ps(X, idx);
            cy[c] = _mm256_permutevar8x32_ps(Y, idx);
            cz[c] = _mm256_permutevar8x32_ps(a_kz, idx);
        }
        __m256 U = _mm256_sub_ps(_mm256_mul_ps(cx[2], cy[1]), _mm256_mul_ps(cy[2], cx[1]));
        __m256 V = _mm256_sub_ps(_mm256_mul_ps(cx[0], cy[2]), _mm256_mul_ps(cy[0], cx[2]));
        __m256 W = _mm256_sub_ps(_mm256_mul_ps(cx[1], cy[0]), _mm256_mul_ps(cy[1], cx[0]));
        const unsigned valid = (1u << L.count) - 1;
        const __m256 zero = _mm256_setzero_ps();
        const unsigned zm = valid & static_cast<unsigned>(_mm256_movemask_ps(_mm256_or_ps(
                                        _mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_EQ_OQ),
                                                     _mm256_cmp_ps(V, zero, _CMP_EQ_OQ)),
                                        _mm256_cmp_ps(W, zero, _CMP_EQ_OQ))));
        __m256 outside;
        if (zm) { // an edge function exactly 0 in float: those lanes again in double
            alignas(32) float f[9][8];
            const __m256 regs[9] = {cx[0], cy[0], cx[1], cy[1], cx[2], cy[2], U, V, W};
            for (int i = 0; i < 9; ++i)
                _mm256_store_ps(f[i], regs[i]);
            edge_functions_double(f, zm);
            U = _mm256_load_ps(f[6]);
            V = _mm256_load_ps(f[7]);
            W = _mm256_load_ps(f[8]);
            const __m256 neg = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_LT_OQ),
                                                         _mm256_cmp_ps(V, zero, _CMP_LT_OQ)),
                                            _mm256_cmp_ps(W, zero, _CMP_LT_OQ));
            const __m256 pos = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_GT_OQ),
                                                         _mm256_cmp_ps(V, zero, _CMP_GT_OQ)),
                                            _mm256_cmp_ps(W, zero, _CMP_GT_OQ));
            outside = _mm256_and_ps(neg, pos);
        } else {
            outside = _mm256_or_ps(_mm256_xor_ps(U, V), _mm256_xor_ps(U, W));
        }
        const unsigned inside = valid & ~static_cast<unsigned>(_mm256_movemask_ps(outside));
        if (!inside)
            return 0;
        const __m256 sz = _mm256_set1_ps(s.sz);
        const __m256 det = _mm256_add_ps(_mm256_add_ps(U, V), W);
        const __m256 T = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(U, _mm256_mul_ps(sz, cz[0])),
                                                     _mm256_mul_ps(V, _mm256_mul_ps(sz, cz[1]))),
                                       _mm256_mul_ps(W, _mm256_mul_ps(sz, cz[2])));
        const __m256 inv = _mm256_div_ps(_mm256_set1_ps(1.0f), det);
        const __m256 tt = _mm256_mul_ps(T, inv);
        const __m256 abs_det = _mm256_andnot_ps(_mm256_set1_ps(-0.0f), det);
        const __m256 ok = _mm256_and_ps(
            _mm256_and_ps(_mm256_cmp_ps(abs_det, zero, _CMP_GT_OQ),
                          _mm256_cmp_ps(abs_det, _mm256_set1_ps(__builtin_inff()), _CMP_LT_OQ)),
            _mm256_and_ps(_mm256_cmp_ps(tt, _mm256_set1_ps(s.t_min), _CMP_GE_OQ),
                          _mm256_cmp_ps(tt, _mm256_set1_ps(t_max), _CMP_LE_OQ)));
        const unsigned mask = inside & static_cast<unsigned>(_mm256_movemask_ps(ok));
        if (mask) {
            _mm256_storeu_ps(t, tt);
            _mm256_storeu_ps(u, _mm256_mul_ps(V, inv));
            _mm256_storeu_ps(v, _mm256_mul_ps(W, inv));
        }
        return mask;
    }

    template <bool AnyHit, bool Count>
    bool test(NodeRef leaf, const Setup& s, float& best_t, Hit& hit, Counts* counts) const {
        const std::uint32_t i = by_first_packet[leaf.first_packet()];
        if (i == kNone)
            return PacketLeaves{packets}.test<AnyHit, Count>(leaf, s, best_t, hit, counts);
        if constexpr (Count)
            ++counts->packets;
        const IndexedLeaf& L = leaves[i];
        float t[8], u[8], v[8];
        return take_hits<AnyHit>(test8(L, s, best_t, t, u, v), t, u, v, L.prim, best_t, hit);
    }
};

} // namespace

struct WideIndexed {
    IndexedLeaves leaves;
    std::size_t leaf_count = 0;
};

std::shared_ptr<const WideIndexed> make_indexed_leaves(const Bvh& bvh8) {
    auto w = std::make_shared<WideIndexed>();
    IndexedLeaves& L = w->leaves;
    L.packets = bvh8.packets().data();
    L.by_first_packet.assign(bvh8.packets().size(), IndexedLeaves::kNone);
    for (const Bvh8Node& n : bvh8.nodes())
        for (const NodeRef c : n.child) {
            if (c.empty() || !c.is_leaf())
                continue;
            ++w->leaf_count;
            IndexedLeaf leaf{};
            int verts = 0;
            std::uint32_t count = 0;
            bool fits = c.packet_count() <= 2;
            for (std::uint32_t k = 0; fits && k < c.packet_count(); ++k) {
                const TriPacket4& pk = L.packets[c.first_packet() + k];
                for (int lane = 0; fits && lane < 4; ++lane) {
                    if (pk.prim[lane] == kInvalidPrim)
                        continue;
                    for (int corner = 0; fits && corner < 3; ++corner) {
                        const float p[3] = {pk.p[corner][0][lane], pk.p[corner][1][lane],
                                            pk.p[corner][2][lane]};
                        auto same = [&](int a) { // bit for bit
                            const float q[3] = {leaf.v[0][a], leaf.v[1][a], leaf.v[2][a]};
                            return std::memcmp(p, q, sizeof p) == 0;
                        };
                        int at = 0;
                        while (at < verts && !same(at))
                            ++at;
                        if (at == verts) {
                            if (verts == 8) {
                                fits = false;
                                break;
                            }
                            for (int k2 = 0; k2 < 3; ++k2)
                                leaf.v[k2][verts] = p[k2];
                            ++verts;
                        }
                        leaf.corner[corner][count] = static_cast<std::uint8_t>(at);
                    }
                    leaf.prim[count++] = pk.prim[lane];
                }
            }
            if (!fits)
                continue;
            leaf.count = count;
            L.by_first_packet[c.first_packet()] = static_cast<std::uint32_t>(L.leaves.size());
            L.leaves.push_back(leaf);
        }
    return w;
}

std::size_t indexed_count(const WideIndexed& w) {
    return w.leaves.leaves.size();
}
std::size_t leaf_count(const WideIndexed& w) {
    return w.leaf_count;
}

Hit trace_8_indexed(const WideIndexed& w, const Bvh& bvh8, const Ray& ray, Query q,
                    Counts* counts) {
    return walk_query<Boxes8>(bvh8.nodes().data(), w.leaves, bvh8.root(), ray, q, counts);
}

namespace {

/// Eight children whose boxes are stored as 8-bit steps of a power of two (per axis) above the
/// node's lower corner (Ylitie, Karras and Laine 2017; Embree's compressed nodes): 104 bytes
/// used, two cache lines where the library's float node takes four. q[axis][0][i] is child i's
/// lower plane, q[axis][1][i] its upper; origin + q * scale, in float (the product is exact),
/// never lies inside the child's box, so a ray's box test with these planes is conservative.
struct alignas(64) QNode8 {
    float origin[3];
    float scale[3]; // powers of two
    NodeRef child[8];
    std::uint8_t q[3][2][8];
    std::uint32_t valid; // bit i: child i is not empty
};
static_assert(sizeof(QNode8) == 128);

/// The plane `q` of an axis as the walk computes it.
float dequantize(float origin, float scale, int q) {
    return origin + static_cast<float>(q) * scale;
}

/// The 8-wide nodes quantised (same indices and child references).
std::vector<QNode8> quantize(const Bvh& bvh) {
    std::vector<QNode8> out(bvh.nodes().size());
    for (std::size_t n = 0; n < out.size(); ++n) {
        const Bvh8Node& src = bvh.nodes()[n];
        QNode8& dst = out[n];
        dst = QNode8{};
        for (int i = 0; i < 8; ++i) {
            dst.child[i] = src.child[i];
            if (!src.child[i].empty())
                dst.valid |= 1u << i;
        }
        for (int k = 0; k < 3; ++k) {
            float lo = __builtin_inff(), hi = -__builtin_inff();
            for (int i = 0; i < 8; ++i)
                if (!src.child[i].empty()) {
                    lo = std::min(lo, src.lo(k, i));
                    hi = std::max(hi, src.hi(k, i));
                }
            if (!(lo <= hi)) // no child
                lo = hi = 0;
            // The smallest power of two whose 255 steps from lo reach hi (in float).
            int e = 0;
            std::frexp((hi - lo) / 255.0f, &e);
            float scale = std::ldexp(1.0f, std::max(e, -126));
            while (dequantize(lo, scale, 255) < hi)
                scale *= 2;
            if (!std::isfinite(scale) || !std::isfinite(lo))
                throw std::runtime_error("node_width: a node's box is too large to quantise");
            dst.origin[k] = lo;
            dst.scale[k] = scale;
            for (int i = 0; i < 8; ++i) {
                if (src.child[i].empty()) {
                    dst.q[k][0][i] = 255;
                    dst.q[k][1][i] = 0;
                    continue;
                }
                const float clo = src.lo(k, i), chi = src.hi(k, i);
                int ql = std::clamp(static_cast<int>(std::floor((clo - lo) / scale)), 0, 255);
                while (ql > 0 && dequantize(lo, scale, ql) > clo)
                    --ql;
                int qh = std::clamp(static_cast<int>(std::ceil((chi - lo) / scale)), 0, 255);
                while (qh < 255 && dequantize(lo, scale, qh) < chi)
                    ++qh;
                if (dequantize(lo, scale, ql) > clo || dequantize(lo, scale, qh) < chi)
                    throw std::runtime_error("node_width: a box does not quantise");
                dst.q[k][0][i] = static_cast<std::uint8_t>(ql);
                dst.q[k][1][i] = static_cast<std::uint8_t>(qh);
            }
        }
    }
    return out;
}

/// The box test of a QNode8: its planes dequantised as dequantize() does, then the library's
/// slab test (Boxes8's operations).
struct QBoxes8 {
    using Node = QNode8;
    static constexpr int kWidth = 8;

    static __m256 plane(const std::uint8_t* q, float origin, float scale) {
        const __m256 f = _mm256_cvtepi32_ps(
            _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(q))));
        return _mm256_add_ps(_mm256_set1_ps(origin), _mm256_mul_ps(f, _mm256_set1_ps(scale)));
    }

    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[8]) {
        __m256 t_near = _mm256_set1_ps(s.t_min), t_far = _mm256_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const __m256 lo = plane(n.q[k][s.sign[k]], n.origin[k], n.scale[k]);
            const __m256 hi = plane(n.q[k][1 - s.sign[k]], n.origin[k], n.scale[k]);
            const __m256 o = _mm256_set1_ps(s.org[k]);
            const __m256 a = _mm256_mul_ps(_mm256_sub_ps(lo, o), _mm256_set1_ps(s.inv_near[k]));
            const __m256 b = _mm256_mul_ps(_mm256_sub_ps(hi, o), _mm256_set1_ps(s.inv_far[k]));
            t_near = _mm256_max_ps(a, t_near);
            t_far = _mm256_min_ps(b, t_far);
        }
        _mm256_storeu_ps(dist, t_near);
        return n.valid &
               static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ)));
    }
};

} // namespace

struct Quantized8 {
    std::vector<QNode8> nodes;
};

std::shared_ptr<const Quantized8> make_quantized_8(const Bvh& bvh8) {
    auto w = std::make_shared<Quantized8>();
    w->nodes = quantize(bvh8);
    return w;
}

std::size_t node_bytes(const Quantized8& w) {
    return w.nodes.size() * sizeof(QNode8);
}

Hit trace_8_quantized(const Quantized8& w, const Bvh& bvh8, const Ray& ray, Query q,
                      Counts* counts) {
    return walk_query<QBoxes8>(w.nodes.data(), PacketLeaves{bvh8.packets().data()}, bvh8.root(),
                               ray, q, counts);
}

struct Wide4 {
    std::vector<Bvh4Node> nodes;
};

std::shared_ptr<const Wide4> make_4_wide(const Bvh& bvh4) {
    auto w = std::make_shared<Wide4>();
    w->nodes = to_4_wide(bvh4);
    return w;
}

std::size_t node_bytes(const Wide4& w) {
    return w.nodes.size() * sizeof(Bvh4Node);
}

Hit trace_4(const Wide4& w, const Bvh& bvh4, const Ray& ray, Query q, Counts* counts) {
    return walk_query<Boxes4>(w.nodes.data(), PacketLeaves{bvh4.packets().data()}, bvh4.root(), ray,
                              q, counts);
}

Hit trace_8(const Bvh& bvh8, const Ray& ray, Query q, Counts* counts) {
    return walk_query<Boxes8>(bvh8.nodes().data(), PacketLeaves{bvh8.packets().data()}, bvh8.root(),
                              ray, q, counts);
}

} // namespace tritrace::bench
