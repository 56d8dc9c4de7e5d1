// SPDX-License-Identifier: MIT
// Bvh: build (SAH + collapse), run-time choice of the traversal code, refit and statistics.
#include "collapse.h"
#include "sah_builder.h"
#include "traverse.h"

#include <tritrace/accel/bvh.h>
#include <tritrace/core/hash.h>
#include <tritrace/core/timer.h>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace tritrace {

namespace {

bool cpu_has(SimdPath p) noexcept {
#if defined(TT_HAVE_X86_SIMD)
    __builtin_cpu_init();
    switch (p) {
    case SimdPath::Scalar:
        return true;
    case SimdPath::Avx2:
        return __builtin_cpu_supports("avx2");
    case SimdPath::Avx512:
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("avx512f") &&
               __builtin_cpu_supports("avx512vl");
    }
    return false;
#else
    return p == SimdPath::Scalar;
#endif
}

detail::TraverseFn traverse_fn(SimdPath p) noexcept {
#if defined(TT_HAVE_X86_SIMD)
    if (p == SimdPath::Avx512)
        return detail::traverse_avx512;
    if (p == SimdPath::Avx2)
        return detail::traverse_avx2;
#endif
    (void)p;
    return detail::traverse_scalar;
}

detail::TraceOneFn trace_one_fn(SimdPath p) noexcept {
#if defined(TT_HAVE_X86_SIMD)
    if (p == SimdPath::Avx512)
        return detail::trace_one_avx512;
    if (p == SimdPath::Avx2)
        return detail::trace_one_avx2;
#endif
    (void)p;
    return detail::trace_one_scalar;
}

/// A valid ray whose direction is shorter than detail::kShortDirection in every component: the
/// walks refuse it (a miss), and it is traced again as scaled() (below).
bool short_direction(const Ray& r) noexcept {
    constexpr float s = detail::kShortDirection;
    return std::abs(r.dir.x) < s && std::abs(r.dir.y) < s && std::abs(r.dir.z) < s &&
           is_valid(r); // (the first test fails for nearly every ray: a miss pays one compare)
}

/// The same ray with its direction scaled by 2^k so that its longest component lies in
/// [1, 2), and its t interval by 2^-k: every product and quotient of the watertight test scales
/// exactly, so t' 2^k is the t of the ray as given (docs/robustness.md: short directions).
Ray scaled(const Ray& r, int& k) noexcept {
    const float m = std::max({std::abs(r.dir.x), std::abs(r.dir.y), std::abs(r.dir.z)});
    int e = 0;
    std::frexp(m, &e); // m = f 2^e, f in [0.5, 1)
    k = 1 - e;
    Ray s = r;
    s.dir = {std::ldexp(r.dir.x, k), std::ldexp(r.dir.y, k), std::ldexp(r.dir.z, k)};
    s.t_min = std::ldexp(r.t_min, -k);
    s.t_max = std::ldexp(r.t_max, -k);
    return s;
}

/// The hit of scaled()'s ray for the ray as given; one whose t overflows (beyond the float
/// range) is a miss, as where the unscaled test's own arithmetic overflows.
Hit unscaled(Hit h, int k) noexcept {
    if (h.found())
        h.t = std::ldexp(h.t, k);
    return std::isfinite(h.t) ? h : Hit{};
}

} // namespace

bool simd_path_supported(SimdPath path) noexcept {
    return cpu_has(path);
}

SimdPath default_simd_path() noexcept {
    static const SimdPath chosen = [] {
        if (const char* env = std::getenv("TT_SIMD")) {
            for (SimdPath p : {SimdPath::Scalar, SimdPath::Avx2, SimdPath::Avx512})
                if (to_string(p) == env && cpu_has(p))
                    return p;
        }
        // The AVX-512 path traces single rays with the AVX2 code (AVX-512 code measured slower
        // there) and coherent batches as 16-ray groups (up to 2x the AVX2 packets).
        for (SimdPath p : {SimdPath::Avx512, SimdPath::Avx2})
            if (cpu_has(p))
                return p;
        return SimdPath::Scalar;
    }();
    return chosen;
}

void Bvh::set_simd_path(SimdPath path) {
    if (!cpu_has(path))
        throw std::invalid_argument("Bvh::set_simd_path: " + std::string(to_string(path)) +
                                    " is not supported by this build or CPU");
    path_ = path;
}

Bvh Bvh::build(const TriangleMesh& mesh, const BvhBuildConfig& config) {
    Timer timer;
    if (mesh.triangle_count() >= kInvalidPrim)
        throw std::length_error("Bvh::build: too many triangles");
    // Boxes of the triangles that can be hit, in parallel; degenerate ones are left out.
    const std::size_t n = mesh.triangle_count();
    const bool presplitting = config.quality == BuildQuality::Medium && config.presplit_budget > 0;
    LargeVector<detail::PrimRef> refs;
    // Room for pre-splitting's pieces, so that adding them moves nothing (pages of the room
    // that stays unused are never touched).
    if (presplitting)
        refs.reserve(n + static_cast<std::size_t>(double(config.presplit_budget) * double(n)) + 1);
    refs.resize(n);
    std::atomic<bool> any_degenerate{false}, any_sliver{false}, bad_index{false};
    const detail::PresplitTest presplit = detail::PresplitTest::from_sample(mesh, presplitting);
    const std::size_t vertices = mesh.vertex_count();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
        bool degenerate = false, slivers = false;
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
            // The indices are checked here rather than in a serial pass of their own (mesh
            // .validate(), which then names the first bad triangle).
            const auto& tri = mesh.triangles[i];
            if (tri[0] >= vertices || tri[1] >= vertices || tri[2] >= vertices) {
                bad_index.store(true, std::memory_order_relaxed);
                continue;
            }
            const auto c = mesh.corners(i);
            const Vec3 lo = min(min(c[0], c[1]), c[2]), hi = max(max(c[0], c[1]), c[2]);
            // The mark: degenerate ones are left out (no ray can hit them), long diagonal
            // slivers pre-split.
            const bool skip = is_degenerate(c[0], c[1], c[2]);
            const bool sliver = !skip && presplit.wants(c, lo, hi);
            refs[i] = {{lo.x, lo.y, lo.z},
                       static_cast<std::uint32_t>(i),
                       {hi.x, hi.y, hi.z},
                       skip     ? detail::kMarkDegenerate
                       : sliver ? detail::kMarkSliver
                                : 0u};
            degenerate |= skip;
            slivers |= sliver;
        }
        if (degenerate)
            any_degenerate.store(true, std::memory_order_relaxed);
        if (slivers)
            any_sliver.store(true, std::memory_order_relaxed);
    });
    if (bad_index)
        mesh.validate(); // throws, naming the triangle
    if (any_degenerate)  // a serial pass over all references, only where it is needed
        refs.erase(std::remove_if(
                       refs.begin(), refs.end(),
                       [](const detail::PrimRef& r) { return r.mark == detail::kMarkDegenerate; }),
                   refs.end());

    const std::size_t left_out = n - refs.size();
    if (any_sliver) // (clears the marks)
        detail::presplit_refs(refs, mesh, config.presplit_budget);
    const double prep_ms = timer.elapsed_ms();
    detail::Bvh2 bvh2 = detail::build_sah_bvh2(refs, config, &mesh);
    LargeVector<detail::PrimRef>().swap(refs); // the tree keeps the ids: free the pages now
    const double sah_ms = timer.elapsed_ms();
    // The mesh's hash (for save/load) is serial; it runs beside the collapse, whose 8-wide
    // nodes are made by one thread.
    detail::WideBvh wide;
    std::uint64_t hash = 0;
    tbb::parallel_invoke(
        [&] { wide = detail::collapse_to_bvh8(std::move(bvh2), mesh, config.max_children); },
        [&] { hash = mesh_hash(mesh); });
    const double collapse_ms = timer.elapsed_ms();
    Bvh out;
    out.nodes_ = std::move(wide.nodes);
    out.packets_ = std::move(wide.packets);
    out.root_ = wide.root;
    out.mesh_hash_ = hash;
    out.triangle_count_ = static_cast<std::uint32_t>(n);
    out.config_ = config;
    out.config_.progress = nullptr;
    out.left_out_ = static_cast<std::uint32_t>(left_out);
    out.build_times_ = {prep_ms, sah_ms - prep_ms, collapse_ms - sah_ms};
    out.update_traversal_hints();
    return out;
}

detail::BvhView Bvh::traversal_view() const noexcept {
    return {nodes_.data(),
            packets_.data(),
            root_.bits,
            hints_.beam_limit,
            {hints_.center[0], hints_.center[1], hints_.center[2]},
            hints_.radius,
            hints_.leaf_overlap,
            incoherent_};
}

Hit Bvh::intersect(const Ray& ray, Query q) const noexcept {
    const detail::TraceOneFn trace = trace_one_fn(path_);
    const Hit hit = trace(traversal_view(), ray, q);
    // The rare case first: testing found() first was a jump on hit or miss, mispredicted on
    // every set that mixes them.
    if (!short_direction(ray) || hit.found()) [[likely]]
        return hit;
    int k = 0;
    const Ray s = scaled(ray, k);
    return unscaled(trace(traversal_view(), s, q), k);
}

Hit Bvh::intersect_counted(const Ray& ray, Query q, WorkCounts& counts) const noexcept {
    Hit hit;
    std::uint32_t c[2];
    const detail::BvhView view = traversal_view();
    int k = 0;
    const bool rescale = short_direction(ray);
    const Ray r = rescale ? scaled(ray, k) : ray;
    detail::traverse_scalar_counted(view, &r, &hit, c, 1, q);
    counts.nodes = c[0];
    counts.packets = c[1];
    return unscaled(hit, k);
}

void Bvh::intersect(std::span<const Ray> rays, std::span<Hit> hits, Query q) const {
    if (rays.size() != hits.size())
        throw std::invalid_argument("Bvh::intersect: rays and hits differ in size");
    const detail::BvhView view = traversal_view();
    // In chunks (a multiple of the paths' own 1024-ray chunks, so the same groups and streams
    // form), so that the look for short directions among the misses finds rays and hits
    // still in cache.
    constexpr std::size_t kChunk = 4096;
    for (std::size_t c = 0; c < rays.size(); c += kChunk) {
        const std::size_t end = std::min(rays.size(), c + kChunk);
        traverse_fn(path_)(view, rays.data() + c, hits.data() + c, end - c, q);
        for (std::size_t i = c; i < end; ++i) // the walks' misses for short directions
            // (short_direction first, as in the single-ray call: its first compare fails for
            // nearly every ray, where found() first is a jump on hit or miss)
            if (short_direction(rays[i]) && !hits[i].found()) [[unlikely]] {
                int k = 0;
                const Ray s = scaled(rays[i], k);
                hits[i] = unscaled(trace_one_fn(path_)(view, s, q), k);
            }
    }
}

bool Bvh::misses_hittable_triangles(const TriangleMesh& mesh) {
    if (left_out_ == 0)
        return false;
    // Which triangles the packets hold (High's spatial splits hold some in several lanes).
    const std::size_t n = mesh.triangle_count();
    std::vector<std::uint8_t> stored(n, 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, packets_.size(), 1024),
                      [&](const auto& r) {
                          for (std::size_t i = r.begin(); i < r.end(); ++i)
                              for (std::uint32_t prim : packets_[i].prim)
                                  if (prim != kInvalidPrim)
                                      std::atomic_ref<std::uint8_t>(stored[prim])
                                          .store(1, std::memory_order_relaxed);
                      });
    std::atomic<bool> found{false};
    std::atomic<std::size_t> missing{0};
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
        std::size_t m = 0;
        for (std::size_t i = r.begin(); i < r.end(); ++i)
            if (!stored[i]) {
                ++m;
                const auto c = mesh.corners(i);
                if (!is_degenerate(c[0], c[1], c[2]))
                    found.store(true, std::memory_order_relaxed);
            }
        missing.fetch_add(m, std::memory_order_relaxed);
    });
    left_out_ = static_cast<std::uint32_t>(missing.load()); // known from now on (after load())
    return found;
}

Bvh::RefitResult Bvh::refit(const TriangleMesh& mesh) {
    if (mesh.triangle_count() != triangle_count_)
        throw std::invalid_argument(
            "Bvh::refit: the mesh has " + std::to_string(mesh.triangle_count()) +
            " triangles, the BVH was built over " + std::to_string(triangle_count_));
    mesh.validate();
    // The tree has no place for a triangle the build left out (it was degenerate then): if one
    // can be hit now, only a new tree gives the moved mesh's hits.
    if (misses_hittable_triangles(mesh)) {
        const SimdPath path = path_;
        const IncoherentRays incoherent = incoherent_;
        *this = build(mesh, config_);
        path_ = path;
        incoherent_ = incoherent;
        return RefitResult::Rebuilt;
    }
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, packets_.size(), 1024), [&](const auto& r) {
            for (std::size_t i = r.begin(); i < r.end(); ++i)
                for (int lane = 0; lane < 4; ++lane)
                    if (packets_[i].prim[lane] != kInvalidPrim) {
                        const std::uint32_t prim = packets_[i].prim[lane];
                        const auto c = mesh.corners(prim);
                        // A triangle that became degenerate keeps its lane but can no longer hit.
                        if (is_degenerate(c[0], c[1], c[2])) {
                            detail::clear_packet_lane(packets_[i], lane);
                            packets_[i].prim[lane] = prim; // keep the id for later refits
                            continue;
                        }
                        detail::set_packet_lane(packets_[i], lane, prim, mesh);
                    }
        });
    auto leaf_box = [&](NodeRef ref) {
        Aabb b;
        for (std::uint32_t k = 0; k < ref.packet_count(); ++k) {
            const TriPacket4& pk = packets_[ref.first_packet() + k];
            for (int lane = 0; lane < 4; ++lane)
                for (int v = 0; v < 3; ++v) {
                    const Vec3 p{pk.p[v][0][lane], pk.p[v][1][lane], pk.p[v][2][lane]};
                    if (is_finite(p))
                        b.extend(p);
                }
        }
        return b;
    };
    auto node_box = [&](const Bvh8Node& n) {
        Aabb b;
        for (int i = 0; i < 8; ++i)
            if (!n.child[i].empty()) {
                b.extend(Vec3{n.lo(0, i), n.lo(1, i), n.lo(2, i)});
                b.extend(Vec3{n.hi(0, i), n.hi(1, i), n.hi(2, i)});
            }
        return b;
    };
    // Children come after their parents, so a backward sweep sees every child box updated.
    for (std::size_t i = nodes_.size(); i-- > 0;) {
        Bvh8Node& n = nodes_[i];
        for (int c = 0; c < 8; ++c) {
            if (n.child[c].empty())
                continue;
            Aabb b =
                n.child[c].is_leaf() ? leaf_box(n.child[c]) : node_box(nodes_[n.child[c].node()]);
            if (b.empty()) { // every triangle under it became degenerate: a box no ray enters
                b = Aabb{};
            }
            n.lo(0, c) = b.lo.x;
            n.lo(1, c) = b.lo.y;
            n.lo(2, c) = b.lo.z;
            n.hi(0, c) = b.hi.x;
            n.hi(1, c) = b.hi.y;
            n.hi(2, c) = b.hi.z;
        }
    }
    mesh_hash_ = mesh_hash(mesh);
    update_traversal_hints();
    return RefitResult::Refitted;
}

void Bvh::update_traversal_hints() noexcept {
    hints_ = {};
    if (root_.empty() || root_.is_leaf())
        return;
    // The mean largest extent of a leaf box: a coherent packet pays off while its beam is no
    // wider than a few leaves (the factor was measured on bench/compare_embree's scenes).
    constexpr float kLeavesPerBeam = 2.0f;
    double sum = 0, volume = 0;
    std::size_t leaves = 0;
    Aabb root;
    for (const Bvh8Node& n : nodes_)
        for (int i = 0; i < 8; ++i)
            if (n.child[i].is_leaf() && !n.child[i].empty() && n.lo(0, i) <= n.hi(0, i)) {
                const double dx = n.hi(0, i) - n.lo(0, i), dy = n.hi(1, i) - n.lo(1, i),
                             dz = n.hi(2, i) - n.lo(2, i);
                sum += std::max({dx, dy, dz});
                volume += dx * dy * dz;
                ++leaves;
            }
    const Bvh8Node& r = nodes_[root_.node()];
    for (int i = 0; i < 8; ++i)
        if (!r.child[i].empty() && r.lo(0, i) <= r.hi(0, i)) {
            root.extend(Vec3{r.lo(0, i), r.lo(1, i), r.lo(2, i)});
            root.extend(Vec3{r.hi(0, i), r.hi(1, i), r.hi(2, i)});
        }
    if (leaves == 0 || root.empty())
        return;
    const Vec3 c = root.center();
    const float radius = 0.5f * length(root.extent());
    if (!std::isfinite(radius))
        return;
    hints_.beam_limit = kLeavesPerBeam * static_cast<float>(sum / double(leaves));
    // How many times over the leaves' boxes fill the root box: well below 1 for a surface
    // (0.007-0.24 on the benchmark's meshes), 35 for a soup of long thin triangles, whose
    // large, mostly empty leaf boxes overlap everywhere. A flat root box has no volume: 1.
    const Vec3 e = root.extent();
    const double root_volume = double(e.x) * double(e.y) * double(e.z);
    const double overlap = volume / root_volume;
    hints_.leaf_overlap = root_volume > 0 && std::isfinite(overlap) && overlap > 1
                              ? static_cast<float>(std::min(overlap, 1e30))
                              : 1.0f;
    hints_.center[0] = c.x;
    hints_.center[1] = c.y;
    hints_.center[2] = c.z;
    hints_.radius = radius;
}

BvhStats Bvh::stats() const {
    BvhStats s;
    s.nodes = nodes_.size();
    s.packets = packets_.size();
    s.memory_bytes = memory_bytes();
    for (const TriPacket4& pk : packets_)
        for (std::uint32_t p : pk.prim)
            s.triangles += p != kInvalidPrim;
    if (root_.empty())
        return s;
    // SAH cost: sum over nodes of P(hit | root hit) * cost, with P = area ratio.
    auto area = [](const Bvh8Node& n, int i) {
        const float dx = n.hi(0, i) - n.lo(0, i), dy = n.hi(1, i) - n.lo(1, i),
                    dz = n.hi(2, i) - n.lo(2, i);
        return double(dx) * dy + double(dy) * dz + double(dz) * dx;
    };
    struct Item {
        NodeRef ref;
        double area;
        std::size_t depth;
    };
    double root_area = 0;
    if (!root_.is_leaf()) {
        const Bvh8Node& r = nodes_[root_.node()];
        Aabb b;
        for (int i = 0; i < 8; ++i)
            if (!r.child[i].empty()) {
                b.extend(Vec3{r.lo(0, i), r.lo(1, i), r.lo(2, i)});
                b.extend(Vec3{r.hi(0, i), r.hi(1, i), r.hi(2, i)});
            }
        root_area = b.half_area();
    }
    std::vector<Item> stack{{root_, root_area, 1}};
    while (!stack.empty()) {
        const Item it = stack.back();
        stack.pop_back();
        const double p = root_area > 0 ? it.area / root_area : 1.0;
        s.max_depth = std::max(s.max_depth, it.depth);
        if (it.ref.is_leaf()) {
            ++s.leaves;
            s.sah_cost += p * it.ref.packet_count();
            continue;
        }
        s.sah_cost += p;
        const Bvh8Node& n = nodes_[it.ref.node()];
        for (int i = 0; i < 8; ++i)
            if (!n.child[i].empty())
                stack.push_back(
                    {n.child[i], area(n, i), it.depth + (n.child[i].is_leaf() ? 0 : 1)});
    }
    return s;
}

std::uint64_t Bvh::mesh_hash(const TriangleMesh& mesh) noexcept {
    const std::uint64_t counts[2] = {mesh.vertex_count(), mesh.triangle_count()};
    std::uint64_t h = hash_bytes(counts, sizeof counts);
    h = hash_bytes(mesh.vertices.data(), mesh.vertices.size() * sizeof(Vec3), h);
    return hash_bytes(mesh.triangles.data(), mesh.triangles.size() * sizeof(mesh.triangles[0]), h);
}

} // namespace tritrace
