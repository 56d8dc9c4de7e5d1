// SPDX-License-Identifier: MIT
// node_width's 4- and 8-wide walks (compiled for AVX2; called only where the CPU has it).
#include "node_width_walk.h"

#include <stdexcept>
#include <vector>

namespace tritrace::bench {

namespace {

/// Four children: bounds[8 * axis + i] child i's lower bound, bounds[8 * axis + 4 + i] its upper.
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

/// The box tests: bit i set when child i's box overlaps [t_min, t_max], dist[i] its entry.
struct Boxes4 {
    using Node = Bvh4Node;
    static constexpr int kWidth = 4;
    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[4]) {
        __m128 t_near = _mm_set1_ps(s.t_min), t_far = _mm_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 8 * k + 4 * s.sign[k]; // the near planes
            const float* hi = n.bounds + 8 * k + 4 - 4 * s.sign[k];
            const __m128 o = _mm_set1_ps(s.org[k]);
            t_near = _mm_max_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_load_ps(lo), o), _mm_set1_ps(s.inv_near[k])), t_near);
            t_far = _mm_min_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_load_ps(hi), o), _mm_set1_ps(s.inv_far[k])), t_far);
        }
        _mm_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm_movemask_ps(_mm_cmple_ps(t_near, t_far)));
    }
};

struct Boxes8 {
    using Node = Bvh8Node;
    static constexpr int kWidth = 8;
    static unsigned test(const Node& n, const Setup& s, float t_max, float dist[8]) {
        __m256 t_near = _mm256_set1_ps(s.t_min), t_far = _mm256_set1_ps(t_max);
        for (int k = 0; k < 3; ++k) {
            const float* lo = n.bounds + 16 * k + 8 * s.sign[k];
            const float* hi = n.bounds + 16 * k + 8 - 8 * s.sign[k];
            const __m256 o = _mm256_set1_ps(s.org[k]);
            t_near = _mm256_max_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(lo), o), _mm256_set1_ps(s.inv_near[k])),
                t_near);
            t_far = _mm256_min_ps(
                _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(hi), o), _mm256_set1_ps(s.inv_far[k])),
                t_far);
        }
        _mm256_storeu_ps(dist, t_near);
        return static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(t_near, t_far, _CMP_LE_OQ)));
    }
};

} // namespace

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
    return walk_query<Boxes4>(w.nodes.data(), bvh4.packets().data(), bvh4.root(), ray, q, counts);
}

Hit trace_8(const Bvh& bvh8, const Ray& ray, Query q, Counts* counts) {
    return walk_query<Boxes8>(bvh8.nodes().data(), bvh8.packets().data(), bvh8.root(), ray, q,
                              counts);
}

} // namespace tritrace::bench
