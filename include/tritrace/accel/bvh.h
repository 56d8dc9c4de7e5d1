// SPDX-License-Identifier: MIT
// Bvh: an 8-wide BVH over a triangle mesh with SIMD traversal chosen at run time.
#pragma once

#include <tritrace/accel/build_config.h>
#include <tritrace/accel/bvh_node.h>
#include <tritrace/core/error.h>
#include <tritrace/core/memory.h>
#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace tritrace {

namespace detail {
struct BvhView; // src/accel/traverse.h
}

/// Which traversal code runs. Every path gives bit-identical hits (see docs/architecture.md).
enum class SimdPath { Scalar, Avx2, Avx512 };

constexpr std::string_view to_string(SimdPath p) noexcept {
    return p == SimdPath::Scalar ? "scalar" : p == SimdPath::Avx2 ? "avx2" : "avx512";
}
/// True when this build contains the path and this CPU can run it.
bool simd_path_supported(SimdPath path) noexcept;
/// The fastest supported path, unless the environment variable TT_SIMD names another
/// ("scalar", "avx2", "avx512"), which is then used if supported.
SimdPath default_simd_path() noexcept;

/// Shape and size of a built BVH.
struct BvhStats {
    std::size_t nodes = 0;     ///< 8-wide inner nodes
    std::size_t leaves = 0;    ///< leaf references
    std::size_t packets = 0;   ///< 4-triangle packets
    std::size_t triangles = 0; ///< triangle references stored: degenerate triangles are left
                               ///< out, High's spatial splits store some twice
    std::size_t max_depth = 0; ///< in wide nodes, the root counts 1
    double sah_cost = 0; ///< expected node + packet tests for a random ray hitting the root box
    std::size_t memory_bytes = 0; ///< nodes + packets
};

/// Where the last build's time went, in milliseconds.
struct BvhBuildTimes {
    double prepare_ms = 0;  ///< validation and triangle boxes
    double sah_ms = 0;      ///< the binary SAH tree
    double collapse_ms = 0; ///< 8-wide nodes and triangle packets
};

/// An 8-wide BVH with leaves of 4-triangle packets and the watertight ray-triangle test
/// (Woop et al. 2013). Built by top-down binned SAH into a binary tree, then collapsed.
/// Queries are const, noexcept and thread-safe; their results are bit-identical to
/// BruteForce<WatertightKernel, float> (same t, u, v; ties in t go to the lower triangle id),
/// whatever the SIMD path or thread count.
class Bvh {
public:
    /// An empty BVH: every query misses.
    Bvh() = default;

    /// Builds over `mesh` (validated first: throws std::out_of_range on a bad index). Degenerate
    /// triangles are left out, as no ray can hit them. Parallel; throws BuildCancelled if the
    /// progress callback asks to stop.
    static Bvh build(const TriangleMesh& mesh, const BvhBuildConfig& config = {});

    /// Closest hit (or, with Query::AnyHit, the first hit found) in [t_min, t_max]. The any-hit
    /// walk's order is fixed by the tree, so its hit is the same for single rays and batches, on
    /// every SIMD path and thread count.
    Hit intersect(const Ray& ray, Query q = Query::Closest) const noexcept;
    bool occluded(const Ray& ray) const noexcept { return intersect(ray, Query::AnyHit).found(); }
    /// The same for a range of rays, on the calling thread (Scene splits batches across threads).
    /// Throws std::invalid_argument when the spans differ in size.
    void intersect(std::span<const Ray> rays, std::span<Hit> hits, Query q = Query::Closest) const;

    /// Work done by one query: 8-wide nodes whose boxes were tested, and 4-triangle packets.
    struct WorkCounts {
        std::uint32_t nodes = 0, packets = 0;
    };
    /// intersect() on the portable path, also reporting the work (for heat maps and tuning;
    /// the same on every path, as they visit nodes in the same order).
    Hit intersect_counted(const Ray& ray, Query q, WorkCounts& counts) const noexcept;

    /// What refit() did.
    enum class RefitResult {
        Refitted, ///< the tree was kept, its boxes and triangles updated
        Rebuilt,  ///< built anew: a triangle left out of the tree can now be hit
    };
    /// Recomputes triangle data and boxes after vertices moved; the topology (triangle list)
    /// must be the one built from. The tree is kept, so its quality falls with large motion.
    /// A triangle that was degenerate when the tree was built is not in it; if such a triangle
    /// is no longer degenerate, refit() builds the tree anew (with the settings of the build,
    /// or the default ones for a loaded BVH), so the hits stay those of the moved mesh.
    /// Throws std::invalid_argument when the mesh differs in triangle count.
    RefitResult refit(const TriangleMesh& mesh);

    /// Writes the BVH to a versioned binary file (atomically).
    Expected<void> save(const std::string& path) const;
    /// Reads a file written by save(); fails unless magic, version, sizes and the hash of `mesh`
    /// match, so a BVH is never used with a mesh it was not built for.
    static Expected<Bvh> load(const std::string& path, const TriangleMesh& mesh);

    BvhStats stats() const;
    const BvhBuildTimes& build_times() const noexcept { return build_times_; }
    std::size_t memory_bytes() const noexcept {
        return nodes_.size() * sizeof(Bvh8Node) + packets_.size() * sizeof(TriPacket4);
    }
    std::span<const Bvh8Node> nodes() const noexcept { return nodes_; }
    std::span<const TriPacket4> packets() const noexcept { return packets_; }
    NodeRef root() const noexcept { return root_; }

    SimdPath simd_path() const noexcept { return path_; }
    /// Chooses the traversal code; throws std::invalid_argument if it is not supported here.
    void set_simd_path(SimdPath path);
    IncoherentRays incoherent_rays() const noexcept { return incoherent_; }
    /// Chooses how batches trace incoherent closest-hit rays (the x86 paths; the portable one
    /// walks every ray alone).
    void set_incoherent_rays(IncoherentRays way) noexcept { incoherent_ = way; }

    /// 64-bit hash (hash_bytes, core/hash.h) of the mesh's vertex and triangle counts, vertices
    /// and triangles, as stored by save().
    static std::uint64_t mesh_hash(const TriangleMesh& mesh) noexcept;

private:
    /// What traversal reads, with the coherent-packet hints derived from the tree.
    struct TraversalHints {
        float beam_limit = 0, center[3] = {0, 0, 0}, radius = 0;
        float leaf_overlap = 1; ///< the leaf boxes' total volume over the root box's, >= 1
    };
    void update_traversal_hints() noexcept;
    /// True when a triangle that is not in the tree is not degenerate in `mesh`; counts the
    /// triangles not in the tree into left_out_.
    bool misses_hittable_triangles(const TriangleMesh& mesh);
    /// The arrays and hints the per-ISA traversal code reads.
    detail::BvhView traversal_view() const noexcept;

    LargeVector<Bvh8Node> nodes_;
    LargeVector<TriPacket4> packets_;
    NodeRef root_;
    std::uint64_t mesh_hash_ = 0;
    std::uint32_t triangle_count_ = 0; ///< of the mesh built from, degenerate ones included
    SimdPath path_ = default_simd_path();
    IncoherentRays incoherent_ = IncoherentRays::Auto;
    BvhBuildConfig config_;      ///< of the build, without its progress callback (refit)
    std::uint32_t left_out_ = 0; ///< triangles not in the tree; kUnknown after load()
    static constexpr std::uint32_t kUnknown = 0xFFFFFFFFu;
    BvhBuildTimes build_times_;
    TraversalHints hints_;
};

} // namespace tritrace
