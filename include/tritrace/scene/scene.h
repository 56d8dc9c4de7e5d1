// SPDX-License-Identifier: MIT
// Scene: a mesh plus the accelerator built over it; what every tool traces against.
#pragma once

#include <tritrace/accel/build_config.h>
#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/kernels.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace tritrace {

class Bvh;

/// Which acceleration structure answers queries.
enum class AccelKind { Bvh, BruteForce };

constexpr std::string_view to_string(AccelKind a) noexcept {
    return a == AccelKind::Bvh ? "bvh" : "brute";
}
constexpr std::optional<AccelKind> parse_accel_kind(std::string_view s) noexcept {
    if (s == "bvh")
        return AccelKind::Bvh;
    if (s == "brute")
        return AccelKind::BruteForce;
    return std::nullopt;
}

struct SceneOptions {
    AccelKind accel = AccelKind::Bvh;
    KernelKind kernel = KernelKind::Watertight;
    /// With the BVH: a file to load the built BVH from when it matches this mesh (Bvh::load
    /// checks version and mesh hash), or else to build and save it to (atomically). Empty: build.
    std::string bvh_cache;
    /// How the BVH is built (BuildQuality: Fast, Medium, or High with spatial splits).
    BuildQuality bvh_quality = BuildQuality::Medium;
};

/// "fast", "medium", "high" -> BuildQuality; nullopt otherwise.
inline std::optional<BuildQuality> parse_build_quality(std::string_view s) {
    if (s == "fast")
        return BuildQuality::Fast;
    if (s == "medium")
        return BuildQuality::Medium;
    if (s == "high")
        return BuildQuality::High;
    return std::nullopt;
}

namespace detail {
/// What an accelerator provides to Scene. Implementations live in src/scene/.
class Accelerator {
public:
    virtual ~Accelerator() = default;
    virtual Hit intersect(const Ray& ray, Query q) const noexcept = 0;
    /// A range of rays on the calling thread; the default loops over intersect().
    virtual void intersect(std::span<const Ray> rays, std::span<Hit> hits, Query q) const {
        for (std::size_t i = 0; i < rays.size(); ++i)
            hits[i] = intersect(rays[i], q);
    }
    /// Bytes of the structure: nodes, triangle records and indices (not the mesh itself).
    virtual std::size_t memory_bytes() const noexcept = 0;
    /// The BVH the queries walk, or nullptr for accelerators without one.
    virtual const Bvh* bvh() const noexcept { return nullptr; }
    std::string cache_status; ///< see Scene::bvh_cache_status()
};
} // namespace detail

/// A mesh and its accelerator. Construction builds the accelerator (in parallel where it can);
/// afterwards every query is const, noexcept and safe to call from any number of threads.
/// Invalid rays (see is_valid()) miss. Results are identical for any thread count.
class Scene {
public:
    /// Takes the mesh; throws std::out_of_range if a triangle indexes a missing vertex.
    explicit Scene(TriangleMesh mesh, const SceneOptions& options = {});
    ~Scene();
    Scene(Scene&&) noexcept;
    Scene& operator=(Scene&&) noexcept;

    const TriangleMesh& mesh() const noexcept { return mesh_; }
    /// The BVH the queries walk, or nullptr (brute force).
    const Bvh* bvh() const noexcept { return accel_->bvh(); }
    const SceneOptions& options() const noexcept { return options_; }
    /// Wall-clock milliseconds the accelerator took to build.
    double build_ms() const noexcept { return build_ms_; }
    std::size_t accel_memory_bytes() const noexcept { return accel_->memory_bytes(); }
    /// What happened to SceneOptions::bvh_cache: "", "loaded", "built and saved", or
    /// "built; not loaded: ..." / "built; not saved: ..." with the reason.
    const std::string& bvh_cache_status() const noexcept { return accel_->cache_status; }

    /// Closest hit in [t_min, t_max] (Query::Closest), or any hit there (Query::AnyHit).
    Hit intersect(const Ray& ray, Query q = Query::Closest) const noexcept {
        return accel_->intersect(ray, q);
    }
    /// True when anything is hit in [t_min, t_max].
    bool occluded(const Ray& ray) const noexcept {
        return accel_->intersect(ray, Query::AnyHit).found();
    }

    /// Batch queries, multi-threaded with work split dynamically; hits[i] answers rays[i].
    /// Throws std::invalid_argument when the spans differ in size.
    void intersect(std::span<const Ray> rays, std::span<Hit> hits, Query q = Query::Closest) const;
    /// occluded[i] = 1 when rays[i] is blocked, else 0.
    void occluded(std::span<const Ray> rays, std::span<std::uint8_t> occluded) const;
    /// The batch query on the calling thread only, for callers that run their own parallel
    /// loop (it uses the packet paths the parallel one does). The spans must be the same size.
    void intersect_serial(std::span<const Ray> rays, std::span<Hit> hits,
                          Query q = Query::Closest) const {
        accel_->intersect(rays, hits.first(rays.size()), q);
    }

    /// Every surface crossing in [t_min, t_max], appended to `hits` sorted by t (ties by prim);
    /// returns how many were appended. A ray through a shared edge or vertex crosses the surface
    /// once, so the triangles there (hits at the same t, within float rounding, on triangles that
    /// share a corner position) are reported once, by the lowest-t, lowest-id one. Uses the
    /// scene's kernel; thread-safe. Invalid rays append nothing.
    std::size_t intersect_all(const Ray& ray, std::vector<Hit>& hits) const;
    /// Whether `point` is inside the mesh, by the winding number along three fixed, skewed
    /// directions (majority vote; each crossing counts +1 or -1 by which side it enters).
    /// Meaningful for closed meshes oriented consistently (either way); a point on the surface
    /// may go either way. Non-finite points are outside; so is every point when memory runs out.
    bool contains(const Vec3& point) const noexcept;
    /// The signed number of times the surface winds around `point` seen along `dir`: the sum,
    /// over intersect_all() crossings from `point`, of +1 where the ray leaves through a
    /// triangle's front (dot(dir, normal) > 0) and -1 where it enters. For a closed,
    /// consistently oriented mesh: +1 inside (outward normals), -1 inside (inward), 0 outside.
    int winding_number(const Vec3& point, const Vec3& dir) const;

private:
    std::size_t collect_crossings(const Ray& ray, std::vector<Hit>& hits) const;
    std::size_t merge_crossings(const Ray& ray, std::vector<Hit>& hits, std::size_t first,
                                int* winding) const;

    TriangleMesh mesh_;
    SceneOptions options_;
    std::unique_ptr<detail::Accelerator> accel_;
    double build_ms_ = 0;
    float extent_ = 0; ///< largest |coordinate| of the mesh bounds: the scale of float rounding
};

} // namespace tritrace
